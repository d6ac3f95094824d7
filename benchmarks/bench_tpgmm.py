"""Speed of lfdtext.tpgmm, against a plain GMM timed in the same run.

1. TP-GMM EM (P = 2 frames, D = 3, K = 10, exactly 100 iterations, k-means++
   start) against ``lfdtext.GMM`` on the stacked local views (N, P D), the
   same samples with one big Gaussian per component: ratio TP-GMM / GMM.
2. TP-GMR reproduction of a 200-step time-driven trajectory for new frames
   (P = 2, K = 10, D = 3: time and a 2-D position), median time per call of
   ``TPGMR.predict`` in both orders (target <= 1 ms for the default
   order, the other for information), and the time of
   building the world-frame regressor once (``TPGMR.gmr``) and predicting
   200 steps from it.

``main()`` returns the figures as :class:`timing.Figure` objects;
``run_all.py`` runs this file in the default environment and with one BLAS
thread. Usage: ``python benchmarks/bench_tpgmm.py``.
"""
from __future__ import annotations

import time
import warnings

import numpy as np
from timing import Figure, best_of_pair, print_figures

from lfdtext import GMM
from lfdtext.mixture import ConvergenceWarning
from lfdtext.planar import rotation_2d
from lfdtext.tpgmm import TPGMM, TPGMR, local_views, time_frames


def _reaching(n_demos: int, n_steps: int, seed: int = 0):
    """Time-driven two-frame demonstrations [t, x, y] (start frame, end frame)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n_steps)
    h0, h1 = 2 * t**3 - 3 * t**2 + 1, -2 * t**3 + 3 * t**2
    g0, g1 = t**3 - 2 * t**2 + t, t**3 - t**2
    X, A, b = [], [], []
    for _ in range(n_demos):
        a0, a1 = rng.uniform(-np.pi, np.pi, 2)
        p0, p1 = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2) + [3.0, 0.0]
        y = (np.outer(h0, p0) + np.outer(h1, p1) + np.outer(g0, rotation_2d(a0)[:, 0])
             + np.outer(g1, rotation_2d(a1)[:, 0]) + 0.01 * rng.normal(size=(n_steps, 2)))
        X.append(np.column_stack([t, y]))
        Af, bf = time_frames(np.array([rotation_2d(a0), rotation_2d(a1)]), np.array([p0, p1]))
        A.append(Af)
        b.append(bf)
    return t, np.array(X), np.array(A), np.array(b)


def _median_time(fn, calls: int) -> float:
    fn()
    times = np.empty(calls)
    for j in range(calls):
        t0 = time.perf_counter()
        fn()
        times[j] = time.perf_counter() - t0
    return float(np.median(times))


def main(n_demos: int = 20, n_steps: int = 200) -> list[Figure]:
    t, X, A, b = _reaching(n_demos, n_steps)
    n = n_demos * n_steps
    Z = local_views(X.reshape(n, 3), np.repeat(A, n_steps, axis=0), np.repeat(b, n_steps, axis=0))
    stacked = np.ascontiguousarray(np.swapaxes(Z, 0, 1)).reshape(n, -1)

    def tp_fit():
        TPGMM(10, max_iter=100, tol=0.0, random_state=0).fit(X, A, b)

    def gmm_fit():
        GMM(10, max_iter=100, tol=0.0, random_state=0).fit(stacked)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        tp_fit(), gmm_fit()
        t_tp, t_gmm = best_of_pair(tp_fit, gmm_fit, 3)

    model = TPGMR(10, in_dims=[0], init="time", max_iter=500, random_state=0).fit(X, A, b)
    other = TPGMR(10, in_dims=[0], order="gmr-then-product", init="time", max_iter=500,
                  random_state=0).fit(X, A, b)
    newA, newb = _reaching(1, n_steps, seed=1)[2:]
    nA, nb = newA[0], newb[0]
    t_pg = _median_time(lambda: model.predict(t, nA, nb), 300)
    t_gp = _median_time(lambda: other.predict(t, nA, nb), 300)
    t_cov = _median_time(lambda: model.predict(t, nA, nb, return_cov=True), 300)
    t_build = _median_time(lambda: model.gmr(nA, nb), 300)
    reg = model.gmr(nA, nb)
    t_batch = _median_time(lambda: reg.predict(t[:, None]), 300)

    out = [
        Figure(f"TPGMM EM {n}x3, P=2, K=10, 100 it", t_tp, unit="s"),
        Figure(f"GMM EM on stacked views {n}x6", t_gmm, unit="s"),
        Figure("TPGMM EM / GMM EM (stacked)", t_tp / t_gmm),
        Figure("TPGMR predict 200 steps, P=2, K=10, D=3", t_pg * 1e3, "<= 1", "ms"),
        Figure("TPGMR predict 200 steps, gmr-then-product", t_gp * 1e3, unit="ms"),
        Figure("TPGMR predict 200 steps with covariances", t_cov * 1e3, unit="ms"),
        Figure("TPGMR.gmr(A, b): world regressor build", t_build * 1e3, unit="ms"),
        Figure("GMR.predict 200 steps from it", t_batch * 1e3, unit="ms"),
    ]
    print_figures(out)
    return out


if __name__ == "__main__":
    main()
