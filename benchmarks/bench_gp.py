"""Speed of lfdtext.MultiTaskGP / lfdtext.GPR against dense algebra and scikit-learn.

Run with ``python benchmarks/bench_gp.py [--all-joints] [--sizes N ...]`` (three
to five minutes, most of it the dense n = 2000 reference and scikit-learn).
Every reference is timed in the same run, on the same data:

1. Multi-task inference with fixed hyperparameters, m = 7 tasks, n = 500,
   1000 and 2000 training points (random 21-dimensional inputs, as SARCOS
   has), 200 test points, the same hyperparameters at every size:
   ``MultiTaskGP.fit`` + ``predict`` against a dense Cholesky of the
   ``nm x nm`` covariance ``C = K^f (x) K^x + D (x) I``. Figures per size:
   the speed-up dense / ours for the posterior mean and for mean + standard
   deviation, the flop limit ``m^2`` of that speed-up, the achieved fraction
   of the limit (target >= 0.8) and the largest difference between the two
   routes' predictions (target <= 1e-10).

   Flop model (leading terms; ``n*`` test points). Dense route: the
   factorisation of ``C`` costs ``(nm)^3 / 3``; the variances take a
   triangular solve of ``C``'s factor against the ``nm x m n*`` right-hand
   sides ``K^f (x) K_*^T``: ``(nm)^2 m n* = m^3 n^2 n*``. The rotated
   basis: the whitened task covariance ``D^{-1/2} K^f D^{-1/2}`` is
   diagonalised (``O(m^3)``) and ``C`` becomes block-diagonal with blocks
   ``lf_i K^x + I``. Factored one by one (the Cholesky route) they cost
   ``m n^3 / 3``, and the variances ``m`` triangular solves against
   ``K_*^T``, ``m n^2 n*``: the ratio of the leading terms is the
   limit ``m^2 = 49``, for the mean and for mean + std, at every size. It
   is reached only if the ``n x n`` factorisations run at the flop rate of
   the dense ``nm x nm`` one and the lower-order work is negligible.

   ``MultiTaskGP`` at m = 7 takes the band route instead (from four tasks
   on): one orthogonal reduction ``K^x = Q B Q^T`` to half-bandwidth
   ``kd`` (LAPACK ``dsytrd_sy2sb``, ``4/3 n^3``, nearly all level-3 BLAS)
   serves every block, ``lf_i K^x + I = Q (lf_i B + I) Q^T``; the blocks
   then cost ``n kd^2`` each (``dpbtrf``), the mean two applications of
   ``Q`` to ``n x m`` arrays, and the variances one application of ``Q^T``
   to ``K_*^T`` (``2 n^2 n*``) and ``m`` banded solves (``2 n kd n*``
   each). Its leading term is ``4/3 n^3`` against the Cholesky route's
   ``7/3 n^3``, so its own limit is ``m^3 / 4 = 86`` for the mean, 1.75
   times ``m^2``: its fraction of ``m^2`` can exceed 1. Both are printed:
   the headline figures are for ``MultiTaskGP`` as a user gets it, and the
   Cholesky route, timed in the same rounds by forcing it, has its own
   figures.

   What is compared, so that the ratio measures algorithms and not set-up:
   the dense route runs at its best. ``C`` is factored in place (its
   transpose is a Fortran-ordered view of the same symmetric matrix;
   ``cho_factor(C)`` would first copy it, 1.6 GB at n = 2000), the
   variances of all tasks come from one solve against the stacked
   right-hand sides, and where BLAS has several threads it is also run on
   one thread and the faster of the two is kept (a threaded factorisation
   slows down more than a single-threaded one when other work shares the
   cores, and ours must not gain from that). Ours runs as a user gets it.
   The band reduction runs on one BLAS thread (threaded, its result changes
   in the last bits with the thread count, and at n = 500 and 1000 two
   threads were no faster); the banded blocks and the variances' solves
   run side by side on as many Python threads as BLAS may use (the LAPACK
   calls release the GIL). In the default environment the dense
   factorisation uses both cores while the reduction uses one, which is
   why the default-environment fractions are lower at n <= 1000. Each size
   runs several rounds, ours (best of three calls) then dense (one call),
   and prints the range of the per-round fractions beside the best-of
   figure, and the fraction in processor time (robust to other work on a
   one-thread run; with several threads it compares total work, not
   speed).

   Where the rest of the limit goes. "Factorisations alone" times the
   Cholesky route's ``m`` block factorisations by themselves against the
   dense factorisation of the same round, and "band reduction alone" the
   reduction by itself: the fractions of the limit that the flop rates
   allow, whatever else is done. With OpenBLAS on one thread ``dpotrf``
   runs at about 20-30 Gflop/s at n = 500 against 30-40 at nm = 3500, so
   the factorisations alone reach only 0.5-0.75 of the limit at n <= 1000;
   a recursive factorisation written on top of BLAS ran no faster, and
   numpy's OpenBLAS no faster than scipy's. The band reduction alone
   reaches about 1.0-1.2 of ``m^2`` at n = 500. The rest is lower-order
   work that does not shrink as the factorisations do: the kernel matrices
   (an exponential per entry), the applications of ``Q`` and the banded
   factorisations and solves (level-2 BLAS, one right-hand side at a time
   inside LAPACK). At n = 500 that work costs about as much as the
   reduction itself, which keeps the posterior mean near 0.6 of the limit
   there.

   The eigendecomposition route (diagonalise ``K^x`` once, as the
   hyperparameter search does for its gradient) is printed for comparison:
   LAPACK ``syevd`` spends ``4/3 n^3`` in a tridiagonal reduction that is
   half matrix-vector products, then ``2 n^3`` more on the eigenvectors.

   Dense ``C`` at n = 2000 is 14000 x 14000 (1.6 GB; its factorisation is
   0.9 Tflop, 15-35 s on the two-core machine this was written on), so the
   largest size stays affordable.
2. Hyperparameter learning on SARCOS (n = 300 and n = 600 rows drawn from
   the training pool, standardised inputs): ``GPR`` (one GP per joint,
   SE-ARD, analytic gradients, no restarts) against scikit-learn's
   ``GaussianProcessRegressor`` with ``ConstantKernel * RBF(ARD) +
   WhiteKernel`` (no restarts, ``normalize_y``): one optimiser start each,
   and both are posed the same problem, scikit-learn's default one: the
   start ``s^2 = 1``, ``l = 1`` for every input, ``sigma_n^2 = 0.1`` and the
   box ``[1e-5, 1e5]`` for every hyperparameter. (``GPR``'s own default
   start is ``l = sqrt(p)`` with ``l <= 1e3``; from there L-BFGS-B can end
   in another optimum, as on joint 1 at n = 600, seed 0: log marginal
   likelihood 69.49 against 71.21 and nMSE 0.0553 against 0.0520. Its nMSE
   ratio is printed for information.) Figures: the ratio ours / sklearn of
   the fit time (target <= 0.2, in the default environment as under one
   thread: ``GPR.fit`` limits BLAS to one thread itself), the ratio of the
   mean nMSE on the 1000 held-out rows (target <= 1.05; the median over
   ``--draws`` training draws, seeds 0, 1, ...) and the log marginal
   likelihood of our final hyperparameters minus scikit-learn's, both
   evaluated by ``gpr_neg_log_marginal_likelihood`` on the same
   standardised data: the median over joints and draws (target >= -0.01:
   no systematic shortfall), the worst and the best for information. From
   the same start the two L-BFGS-B paths, whose objectives differ only in
   rounding, still part now and then on this many-optima surface: over
   five n = 600 draws and seven joints (35 fits) ours ended 0.11 and 0.41
   below scikit-learn twice, 0.28 above once, and within 0.01 on the other
   32, where both were checked to be stationary points that scikit-learn's
   optimiser, restarted there, does not leave. scikit-learn takes up to a
   minute per joint at n = 600, so by default the first joint is compared;
   ``--all-joints`` runs all seven.
"""
from __future__ import annotations

import argparse
import time
import warnings
from contextlib import contextmanager

import numpy as np
from timing import Figure, print_figures
from scipy.linalg import cho_factor, cho_solve, solve_triangular


def _clock() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _since(start: tuple[float, float]) -> tuple[float, float]:
    """Wall and processor seconds (all threads of the process) since ``start``."""
    wall, cpu = _clock()
    return wall - start[0], cpu - start[1]


def _best(fn, repeat: int) -> tuple[float, float]:
    """Best wall time of ``repeat`` calls of ``fn`` and the smallest processor time."""
    wall = cpu = np.inf
    for _ in range(repeat):
        start = _clock()
        fn()
        w, c = _since(start)
        wall, cpu = min(wall, w), min(cpu, c)
    return wall, cpu


def _dense_predict(X, Y, Xt, ls, Kf, noise):
    """Dense route; returns mean, std and (wall, processor) seconds to the mean and to mean + std.

    Written to run the dense algebra at its best: ``C`` is factored in place
    (it is symmetric, so its transpose is a Fortran-ordered view of the same
    matrix; ``cho_factor(C)`` would first copy it into Fortran order,
    1.6 GB at n = 2000) and the variances of all ``m`` tasks come from one
    triangular solve against the stacked right-hand sides
    ``K^f (x) K_*^T`` (the same flops as one solve per task, at a better rate).
    """
    from lfdtext.kernels import se_ard

    start = _clock()
    n, m = Y.shape
    Kx = se_ard(X, X, ls)
    C = np.kron(Kf, Kx)
    del Kx
    C[np.diag_indices_from(C)] += np.repeat(noise, n)
    factor_start = time.perf_counter()
    L = cho_factor(C.T, lower=True, overwrite_a=True, check_finite=False)
    _dense_predict.factor_seconds = time.perf_counter() - factor_start
    alpha = cho_solve(L, Y.T.reshape(-1), check_finite=False)
    Ks = se_ard(Xt, X, ls)
    mean = (Ks @ alpha.reshape(m, n).T) @ Kf  # mean[:, k] = (K^f[:, k]^T (x) K_*) alpha
    to_mean = _since(start)
    V = solve_triangular(L[0], np.kron(Kf, Ks.T), lower=True, overwrite_b=True,
                         check_finite=False)
    quad = np.einsum("ij,ij->j", V, V).reshape(m, len(Xt)).T
    std = np.sqrt(np.maximum(np.diag(Kf)[None, :] - quad, 0.0))
    return mean, std, to_mean, _since(start)


def _eigen_route_mean(X, Y, Xt, ls, Kf, noise):
    """The eigendecomposition route for comparison: eigendecomposition of K^x, posterior mean.

    One BLAS thread, as the hyperparameter search runs it.
    """
    from lfdtext._threads import single_blas_thread
    from lfdtext.gp.multitask import _kron_factors
    from lfdtext.kernels import se_ard

    with single_blas_thread():
        lx, Ux, lf, P, S = _kron_factors(se_ard(X, X, ls), Kf, noise, overwrite_kx=True)
        alpha = Ux @ (((Ux.T @ Y) @ P) * (1.0 / S)) @ P.T
    return (se_ard(Xt, X, ls) @ alpha) @ Kf


def _blocks_factor_seconds(X, ls, Kf, noise) -> float:
    """Wall time of the ``m`` block factorisations alone, spread as ``MultiTaskGP.fit`` spreads them."""
    from lfdtext._threads import single_blas_thread
    from lfdtext.gp._common import _map_blocks, _potrf
    from lfdtext.gp.multitask import _n_workers, _task_rotation
    from lfdtext.kernels import se_ard

    m, n = len(Kf), len(X)
    Kx = se_ard(X, X, ls)
    lf, _ = _task_rotation(Kf, noise)
    F = np.empty((m, n, n))
    for i in range(m):
        np.multiply(Kx, lf[i], out=F[i])
        F[i].reshape(-1)[::n + 1] += 1.0
    n_workers = _n_workers()
    start = time.perf_counter()
    with single_blas_thread():
        _map_blocks(lambda i: _potrf(F[i].T), range(m), n_workers)
    return time.perf_counter() - start


def _band_reduction_seconds(X, ls) -> float:
    """Wall time of the band reduction of ``K^x`` alone, as ``MultiTaskGP.fit`` runs it."""
    from lfdtext._threads import single_blas_thread
    from lfdtext.gp._band import reduce_to_band
    from lfdtext.gp.multitask import _band_width
    from lfdtext.kernels import se_ard

    Kx = se_ard(X, X, ls)
    start = time.perf_counter()
    with single_blas_thread():
        reduce_to_band(Kx, _band_width(len(X)))
    return time.perf_counter() - start


@contextmanager
def _forced_route(route: str):
    """Make ``MultiTaskGP.fit`` condition by ``route`` inside the block, to time it."""
    from lfdtext.gp import multitask

    chosen = multitask._conditioning_route
    multitask._conditioning_route = lambda n, m: route
    try:
        yield
    finally:
        multitask._conditioning_route = chosen


def bench_multitask(n: int, m: int = 7, n_test: int = 200, rounds: int | None = None
                    ) -> list[Figure]:
    from lfdtext import MultiTaskGP
    from lfdtext._threads import blas_thread_count, single_blas_thread

    rng = np.random.default_rng(0)
    p = 21
    X = rng.normal(size=(n, p))
    Xt = rng.normal(size=(n_test, p))
    # hyperparameters drawn from their own stream: the same at every n
    hp = np.random.default_rng(1)
    A = hp.normal(size=(m, m)) / np.sqrt(m)
    Kf = A @ A.T + 0.1 * np.eye(m)
    W = hp.normal(size=(p, m)) / np.sqrt(p)
    Y = np.sin(X @ W) + 0.1 * rng.normal(size=(n, m))
    ls = np.full(p, 4.0)
    noise = np.linspace(0.01, 0.1, m)
    model = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                        optimize=False, normalize=False)
    limit = float(m * m)
    threaded = blas_thread_count() > 1
    from lfdtext.gp.multitask import _conditioning_route

    route = _conditioning_route(n, m)
    if rounds is None:
        rounds = 2 if n >= 2000 else 3
    # rounds of (ours, dense) timed one after the other, so that the load of
    # the shared machine weighs on both sides of each ratio alike; ours is
    # the best of three calls per round, the dense route runs once per round
    frac_mean, frac_std, cpu_mean, cpu_std, rate_ratio = [], [], [], [], []
    chol_mean, chol_std, band_alone = [], [], []
    best = dict(mean=np.inf, std=np.inf, dmean=np.inf, dstd=np.inf)
    for _ in range(rounds):
        w_mean, c_mean = _best(lambda: model.fit(X, Y).predict(Xt), 3)
        w_std, c_std = _best(lambda: model.fit(X, Y).predict(Xt, return_std=True), 3)
        with _forced_route("cholesky"):
            wc_mean, _ = _best(lambda: model.fit(X, Y).predict(Xt), 3)
            wc_std, _ = _best(lambda: model.fit(X, Y).predict(Xt, return_std=True), 3)
        dm, ds, (wd_mean, cd_mean), (wd_std, cd_std) = _dense_predict(X, Y, Xt, ls, Kf, noise)
        if threaded:
            # the dense route at its best: a threaded factorisation can be
            # slower than a single-threaded one when other work shares the
            # cores, and ours must not gain from that
            with single_blas_thread():
                _, _, (w1, c1), (w2, c2) = _dense_predict(X, Y, Xt, ls, Kf, noise)
            factor_one_thread = _dense_predict.factor_seconds
            wd_mean, cd_mean = min(wd_mean, w1), min(cd_mean, c1)
            wd_std, cd_std = min(wd_std, w2), min(cd_std, c2)
        t_factor_dense = _dense_predict.factor_seconds
        if threaded:
            t_factor_dense = min(t_factor_dense, factor_one_thread)
        t_factor_blocks = min(_blocks_factor_seconds(X, ls, Kf, noise) for _ in range(3))
        rate_ratio.append(t_factor_dense / t_factor_blocks / limit)
        band_alone.append(t_factor_dense / min(_band_reduction_seconds(X, ls) for _ in range(3))
                          / limit)
        frac_mean.append(wd_mean / w_mean / limit)
        frac_std.append(wd_std / w_std / limit)
        cpu_mean.append(cd_mean / c_mean / limit)
        cpu_std.append(cd_std / c_std / limit)
        chol_mean.append(wd_mean / wc_mean / limit)
        chol_std.append(wd_std / wc_std / limit)
        best = dict(mean=min(best["mean"], w_mean), std=min(best["std"], w_std),
                    dmean=min(best["dmean"], wd_mean), dstd=min(best["dstd"], wd_std))
    t_eig, _ = _best(lambda: _eigen_route_mean(X, Y, Xt, ls, Kf, noise), 2)
    om, osd = model.fit(X, Y).predict(Xt, return_std=True)
    diff_mean = float(np.max(np.abs(om - dm)))
    diff_std = float(np.max(np.abs(osd - ds)))
    diff_eig = float(np.max(np.abs(_eigen_route_mean(X, Y, Xt, ls, Kf, noise) - dm)))
    s_mean, s_std = best["dmean"] / best["mean"], best["dstd"] / best["std"]
    s_eig = best["dmean"] / t_eig

    def span(values):
        return f"{min(values):5.3f}-{max(values):5.3f}"

    print(f"n={n}, m={m}, n*={n_test}  (flop limit of dense / ours: m^2 = {limit:.0f}; "
          f"{rounds} rounds)")
    print(f"  posterior mean: ours {best['mean']:8.3f} s   dense {best['dmean']:8.3f} s   "
          f"dense/ours = {s_mean:6.1f}x = {s_mean / limit:5.3f} of the limit "
          f"(rounds {span(frac_mean)}; processor time {span(cpu_mean)})")
    print(f"  mean + std:     ours {best['std']:8.3f} s   dense {best['dstd']:8.3f} s   "
          f"dense/ours = {s_std:6.1f}x = {s_std / limit:5.3f} of the limit "
          f"(rounds {span(frac_std)}; processor time {span(cpu_std)})")
    print(f"  route taken by MultiTaskGP.fit: {route}")
    print(f"  Cholesky route (m blocks): mean {span(chol_mean)}, mean + std {span(chol_std)} "
          f"of the limit, round by round")
    print(f"  factorisations alone (m blocks against the dense one): {span(rate_ratio)} of the "
          f"limit (the flop-rate ratio n against nm); the Cholesky route's mean reaches "
          f"{span([f / r for f, r in zip(chol_mean, rate_ratio)])} of that, round by round")
    print(f"  band reduction alone against the dense factorisation: {span(band_alone)} of the "
          f"limit (its own flop limit is m^3 / 4 = {m ** 3 / 4:.0f}, {m ** 3 / 4 / limit:.2f} "
          f"of m^2)")
    print(f"  eigen route, mean: {t_eig:8.3f} s   dense/eigen = {s_eig:6.1f}x "
          f"= {s_eig / limit:5.3f} of the limit")
    print(f"  max |difference| to dense: mean {diff_mean:.2e}, std {diff_std:.2e}, "
          f"eigen-route mean {diff_eig:.2e}")
    tag = f"MTGP n={n}"
    return [
        Figure(f"{tag} mean: dense / ours", s_mean),
        Figure(f"{tag} mean + std: dense / ours", s_std),
        Figure(f"{tag} flop limit m^2", limit),
        Figure(f"{tag} mean: fraction of limit", s_mean / limit, ">= 0.8"),
        Figure(f"{tag} mean + std: fraction of limit", s_std / limit, ">= 0.8"),
        Figure(f"{tag} mean: fraction of limit, worst round", min(frac_mean)),
        Figure(f"{tag} mean + std: fraction of limit, worst round", min(frac_std)),
        Figure(f"{tag} mean: fraction of limit in processor time", max(cpu_mean)),
        Figure(f"{tag} Cholesky route mean: fraction of limit", max(chol_mean)),
        Figure(f"{tag} Cholesky route mean + std: fraction of limit", max(chol_std)),
        Figure(f"{tag} factorisations alone: fraction of limit", max(rate_ratio)),
        Figure(f"{tag} band reduction alone: fraction of limit", max(band_alone)),
        Figure(f"{tag} eigen route mean: fraction of limit", s_eig / limit),
        Figure(f"{tag} max |mean difference|", diff_mean, "<= 1e-10"),
        Figure(f"{tag} max |std difference|", diff_std, "<= 1e-10"),
    ]


def _sarcos_draw(X, Y, pool, test, joints, n, draw, box):
    """One training draw: fit ours and scikit-learn's GP per joint from the same start and box.

    Returns a dict of fit times, per-joint nMSE (ours, scikit-learn, ours at
    :class:`GPR`'s own default start and box), per-joint log marginal
    likelihoods of the two final hyperparameter vectors (both evaluated by
    :func:`gpr_neg_log_marginal_likelihood` on the same standardised data)
    and per-joint optimiser iterations.
    """
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
    from scipy.optimize import minimize

    from lfdtext import GPR, nmse
    from lfdtext.gp import gpr_neg_log_marginal_likelihood

    idx = np.random.default_rng(draw).choice(pool, n, replace=False)
    Xtr, Ytr = X[idx], Y[idx][:, joints]
    mu, sd = Xtr.mean(0), Xtr.std(0)
    Xs = (Xtr - mu) / sd
    Ys = (Ytr - Ytr.mean(0)) / Ytr.std(0)
    p = X.shape[1]

    # the problem scikit-learn poses by default, posed to both: standardised
    # inputs and targets, start s^2 = 1, l = 1 (every input), sigma_n^2 = 0.1,
    # every hyperparameter in [1e-5, 1e5], one L-BFGS-B start
    t0 = time.perf_counter()
    ours = GPR(length_scale=1.0, signal_variance=1.0, noise_variance=0.1, n_init=1,
               length_scale_bounds=box, signal_variance_bounds=box, noise_variance_bounds=box,
               random_state=0).fit(Xtr, Ytr)
    t_ours = time.perf_counter() - t0
    e_ours = nmse(Y[test][:, joints], ours.predict(X[test]))

    iters = []

    def lbfgsb(objective, theta0, bounds):  # scikit-learn's own call, counting iterations
        res = minimize(objective, theta0, method="L-BFGS-B", jac=True, bounds=bounds)
        iters.append(int(res.nit))
        return res.x, res.fun

    t0 = time.perf_counter()
    refs = []
    for j in range(len(joints)):
        kernel = ConstantKernel(1.0, box) * RBF(np.ones(p), box) + WhiteKernel(0.1, box)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            refs.append(GaussianProcessRegressor(kernel, normalize_y=True, optimizer=lbfgsb,
                                                 random_state=0).fit(Xs, Ytr[:, j]))
    t_ref = time.perf_counter() - t0  # fit time only, as for ours
    e_ref = nmse(Y[test][:, joints], np.column_stack([r.predict((X[test] - mu) / sd)
                                                      for r in refs]))

    # GPR as a user gets it: its own start (l = sqrt(p)) and box, one start
    default = GPR(n_init=1, random_state=0).fit(Xtr, Ytr)
    e_default = nmse(Y[test][:, joints], default.predict(X[test]))

    lml_ours, lml_ref = np.empty(len(joints)), np.empty(len(joints))
    for j, ref in enumerate(refs):
        th = ref.kernel_.theta  # log [s^2, l_1..l_p, sigma_n^2]
        th_ref = np.concatenate([th[1:p + 1], th[:1], th[p + 1:]])
        th_ours = np.log(np.concatenate([ours.length_scale_[j], [ours.signal_variance_[j],
                                                                 ours.noise_variance_[j]]]))
        lml_ref[j] = -gpr_neg_log_marginal_likelihood(th_ref, Xs, Ys[:, j])[0]
        lml_ours[j] = -gpr_neg_log_marginal_likelihood(th_ours, Xs, Ys[:, j])[0]
    return dict(t_ours=t_ours, t_ref=t_ref, e_ours=e_ours, e_ref=e_ref, e_default=e_default,
                lml_ours=lml_ours, lml_ref=lml_ref, iters_ref=iters)


def bench_sarcos(joints: list[int], n: int, draws: int = 1) -> list[Figure]:
    from lfdtext.datasets import sarcos_split

    X, Y, pool, test = sarcos_split()
    box = (1e-5, 1e5)
    runs = [_sarcos_draw(X, Y, pool, test, joints, n, d, box) for d in range(draws)]
    t_ours = sum(r["t_ours"] for r in runs)
    t_ref = sum(r["t_ref"] for r in runs)
    ratios = np.array([r["e_ours"].mean() / r["e_ref"].mean() for r in runs])
    default_ratios = np.array([r["e_default"].mean() / r["e_ref"].mean() for r in runs])
    gap = np.array([r["lml_ours"] - r["lml_ref"] for r in runs])  # (draws, joints)
    print(f"SARCOS n={n}, joints {[j + 1 for j in joints]}, {draws} draw(s) "
          f"(seeds 0..{draws - 1}); both from l = 1, s^2 = 1, sigma_n^2 = 0.1 "
          "in [1e-5, 1e5], one start")
    print(f"  fit time:  ours {t_ours:7.2f} s   sklearn {t_ref:7.2f} s   "
          f"ours/sklearn = {t_ours / t_ref:5.3f}  (target <= 0.2)")
    for d, r in enumerate(runs):
        print(f"  draw {d}: nMSE ours    " + " ".join(f"{v:.4f}" for v in r["e_ours"])
              + f"   mean {r['e_ours'].mean():.4f}")
        print("          nMSE sklearn " + " ".join(f"{v:.4f}" for v in r["e_ref"])
              + f"   mean {r['e_ref'].mean():.4f}")
        print("          nMSE ours at GPR's default start " + " ".join(
            f"{v:.4f}" for v in r["e_default"]) + f"   mean {r['e_default'].mean():.4f}")
        print("          LML ours     " + " ".join(f"{v:.3f}" for v in r["lml_ours"]))
        print("          LML sklearn  " + " ".join(f"{v:.3f}" for v in r["lml_ref"])
              + f"   (sklearn iterations {r['iters_ref']})")
    print(f"  nMSE ours/sklearn: median {np.median(ratios):.4f} over the draws "
          f"(range {ratios.min():.4f}-{ratios.max():.4f}); at GPR's default start "
          f"{np.median(default_ratios):.4f} "
          f"({default_ratios.min():.4f}-{default_ratios.max():.4f})")
    print(f"  LML ours - sklearn (one formula): median {np.median(gap):+.2e}, "
          f"worst {gap.min():+.2e}, best {gap.max():+.2e}")
    return [
        Figure(f"SARCOS n={n} fit: ours / sklearn", t_ours / t_ref, "<= 0.2"),
        Figure(f"SARCOS n={n} fit time ours", t_ours / draws, unit="s"),
        Figure(f"SARCOS n={n} fit time sklearn", t_ref / draws, unit="s"),
        Figure(f"SARCOS n={n} mean nMSE ours",
               float(np.median([r["e_ours"].mean() for r in runs]))),
        Figure(f"SARCOS n={n} mean nMSE sklearn",
               float(np.median([r["e_ref"].mean() for r in runs]))),
        Figure(f"SARCOS n={n} nMSE: ours / sklearn", float(np.median(ratios)), "<= 1.05"),
        Figure(f"SARCOS n={n} LML ours - sklearn, median over joints and draws",
               float(np.median(gap)), ">= -0.01"),
        Figure(f"SARCOS n={n} LML ours - sklearn, worst joint and draw", float(gap.min())),
        Figure(f"SARCOS n={n} LML ours - sklearn, best joint and draw", float(gap.max())),
        Figure(f"SARCOS n={n} nMSE at GPR's default start / sklearn",
               float(np.median(default_ratios))),
    ]


def main(argv: list[str] | None = None) -> list[Figure]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--all-joints", action="store_true",
                        help="compare all 7 SARCOS joints (sklearn takes several minutes)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[500, 1000, 2000],
                        help="training-set sizes of the multi-task comparison")
    parser.add_argument("--draws", type=int, default=1,
                        help="SARCOS training draws (seeds 0, 1, ...) per size; nMSE ratio is "
                             "the median over them")
    parser.add_argument("--no-sarcos", action="store_true",
                        help="skip the SARCOS hyperparameter-learning comparison")
    args = parser.parse_args(argv if argv is not None else [])
    out = []
    for n in args.sizes:
        out += bench_multitask(n)
    if args.no_sarcos:
        print_figures(out)
        return out
    joints = list(range(7)) if args.all_joints else [0]
    for n in (300, 600):
        out += bench_sarcos(joints, n, args.draws)
    print_figures(out)
    return out


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
