"""Cost of QGMR prediction against GMR prediction on the same mixture.

Run with ``python benchmarks/bench_qgmr.py`` (about two minutes;
``--numpy`` runs the numpy solvers instead of the compiled secular kernel,
``--quick`` the issue's mixtures with fewer rounds). Both models share one
joint GMM (QGMR is built with ``QGMR.from_gmm``, so only the weights differ:
quantum responsibilities (33) instead of the classical posterior). Timed in
the same run, alternately:

1. batch predict of 10^4 points; target ratio QGMR / GMR <= 2.0 (the paper
   claims costs comparable to GMR);
2. one point, median over many calls of ``predict_one``; target <= 2.0;
3. for the trajectory mixture, the responsibilities alone: secular path /
   batched ``eigh`` path;
4. the time to import lfdtext and make a first ``QGMR.predict_one`` call in a
   fresh process, with the compiled kernel loaded from numba's cache and
   compiled from scratch (an empty cache directory).

``run_all.py`` runs this file in the default environment and with one BLAS
thread; both models always run in the same process, under the same setting.

The machine may be shared and noisy: each ratio is measured in several
rounds (each the best of five alternating runs, or a median over many
one-point calls) and the median over the rounds is reported, with the
range in brackets.

The cost of the exact quantum weights depends on how many components lie
within ~37 nats of the best one at a query point, so the mixtures are:

``trajectory``
    a GMM fitted by EM on a smooth 7-joint periodic trajectory with its
    velocities (every point is close to one to three components);
``K=k D->D sep`` / ``K=k D->D ovl``
    random mixtures with K in {5, 20, 30} components, D = 7 or 2 inputs and
    as many outputs, random full covariances ``B B^T / d + 0.1 I`` and
    random weights, with means spread widely (``sep``: components well
    separated) or narrowly (``ovl``: strongly overlapping); queries are
    samples of the mixture.
"""
from __future__ import annotations

import warnings

import numpy as np
from timing import Figure, best_of_pair, median_pair, print_figures


_ROUNDS = 5


def _summary(runs: list[tuple[float, float]]) -> tuple[float, float, float, float, float]:
    """Median times, median / min / max of the per-round ratios."""
    a = np.array(runs)
    ratios = a[:, 1] / a[:, 0]
    return (float(np.median(a[:, 0])), float(np.median(a[:, 1])), float(np.median(ratios)),
            float(ratios.min()), float(ratios.max()))


def _trajectory_gmm(rng: np.random.Generator):
    from lfdtext import GMM

    t = np.linspace(0.0, 6.0 * np.pi, 3000)
    a, b = rng.normal(size=7), rng.normal(size=7)
    phase = rng.uniform(0, 2 * np.pi, 7)
    q = 0.5 * a * np.sin(t[:, None] + phase) + 0.3 * b * np.sin(2 * t[:, None])
    dq = np.gradient(q, t, axis=0)
    X = np.hstack([q, dq]) + 0.01 * rng.normal(size=(t.size, 14))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gmm = GMM(20, random_state=0).fit(X)
    queries = X[rng.integers(0, t.size, 10_000), :7] + 0.01 * rng.normal(size=(10_000, 7))
    return gmm, queries


def _random_gmm(rng: np.random.Generator, k: int, d_half: int, spread: float):
    from lfdtext import GMM

    d = 2 * d_half
    B = rng.normal(size=(k, d, d))
    covs = B @ np.swapaxes(B, 1, 2) / d + 0.1 * np.eye(d)
    gmm = GMM.from_parameters(rng.dirichlet(np.full(k, 5.0)), spread * rng.normal(size=(k, d)),
                              covs, random_state=int(rng.integers(1 << 31)))
    return gmm, gmm.sample(10_000)[0][:, :d_half]


def _mixtures(rng: np.random.Generator, quick: bool):
    if not quick:
        yield "trajectory", 7, _trajectory_gmm(rng)
    for d_half in (7, 2):
        for k in (5, 20, 30):
            for tag, spread in (("sep", 20.0), ("ovl", 1.5)):
                yield f"K={k} {d_half}->{d_half} {tag}", d_half, _random_gmm(rng, k, d_half, spread)


_FIRST_CALL = """
import time
t0 = time.perf_counter()
import numpy as np
from lfdtext import GMM, QGMR
gmm = GMM.from_parameters(np.full(3, 1 / 3), np.arange(12.0).reshape(3, 4),
                          np.tile(np.eye(4), (3, 1, 1)))
q = QGMR.from_gmm(gmm, [0, 1], [2, 3])
t1 = time.perf_counter()
q.predict_one(np.zeros(2))
print(t1 - t0, time.perf_counter() - t1)
"""


def _first_call(cold: bool) -> tuple[float, float]:
    """Import time and first ``predict_one`` time in a fresh process."""
    import os
    import subprocess
    import sys
    import tempfile

    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as tmp:
        if cold:   # numba's cache in an empty directory: compile from scratch
            env["NUMBA_CACHE_DIR"] = tmp
        out = subprocess.run([sys.executable, "-c", _FIRST_CALL], env=env, check=True,
                             capture_output=True, text=True).stdout.split()
    return float(out[0]), float(out[1])


def main(argv: list[str] | None = None) -> list[Figure]:
    """Run the benchmarks, print a table and return the figures with their targets."""
    import argparse
    import sys

    parser = argparse.ArgumentParser(description="QGMR against GMR")
    parser.add_argument("--numpy", action="store_true",
                        help="numpy solvers instead of the compiled kernel")
    parser.add_argument("--quick", action="store_true", help="fewer rounds, no trajectory")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)

    from lfdtext import GMR, QGMR
    from lfdtext.quantum import _kernel, _solvers, responsibilities

    if args.numpy:
        _solvers._USE_KERNEL = False
    compiled = _solvers._USE_KERNEL and _kernel.kernel() is not None
    rounds = 3 if args.quick else _ROUNDS
    print(f"weights by: {'compiled secular kernel (numba)' if compiled else 'numpy solvers'}")
    rng = np.random.default_rng(0)
    out: list[Figure] = []
    print(f"{'case':38s} {'GMR':>11s} {'QGMR':>11s} {'ratio':>7s}")
    for name, dh, (gmm, Q) in _mixtures(rng, args.quick):
        g = GMR.from_gmm(gmm, range(dh), range(dh, 2 * dh), cov_type="phi2")
        q = QGMR.from_gmm(gmm, range(dh), range(dh, 2 * dh), gamma=2.0, cov_type="phi2")
        log_h = g._log_h(Q)
        near = float(np.mean((log_h - log_h.max(axis=1, keepdims=True) > -37.0).sum(axis=1)))
        g.predict(Q[:10])                      # first calls outside the timings
        q.predict(Q[:10])

        runs = [best_of_pair(lambda: g.predict(Q), lambda: q.predict(Q), repeat=5)
                for _ in range(rounds)]
        tg, tq, r, lo, hi = _summary(runs)
        out.append(Figure(f"{name}: predict 10^4 points, QGMR / GMR", r, "<= 2.0"))
        print(f"{name + ': predict 10^4 points':38s} {tg * 1e3:9.2f}ms {tq * 1e3:9.2f}ms "
              f"{r:7.2f}  [{lo:.2f}, {hi:.2f}]")

        x0 = Q[0]
        runs = [median_pair(lambda: g.predict_one(x0), lambda: q.predict_one(x0), 200)
                for _ in range(rounds)]
        tg1, tq1, r1, lo1, hi1 = _summary(runs)
        out.append(Figure(f"{name}: predict_one, QGMR / GMR", r1, "<= 2.0"))
        print(f"{name + ': predict_one':38s} {tg1 * 1e6:9.1f}us {tq1 * 1e6:9.1f}us "
              f"{r1:7.2f}  [{lo1:.2f}, {hi1:.2f}]")
        print(f"{'':38s} mean number of components within 37 nats: {near:.1f}")
        out.append(Figure(f"{name}: components within 37 nats (mean)", near))

        if name == "trajectory":
            ts, te = best_of_pair(lambda: responsibilities(log_h, 2.0, method="secular"),
                                  lambda: responsibilities(log_h, 2.0, method="eigh"), repeat=3)
            out.append(Figure(f"{name}: responsibilities, secular / eigh", ts / te))
            print(f"{name + ': weights, secular vs eigh':38s} {te * 1e3:9.2f}ms "
                  f"{ts * 1e3:9.2f}ms {ts / te:7.2f}   (columns: eigh, secular)")
    if compiled and not args.quick:
        for cold in (False, True):
            t_imp, t_first = _first_call(cold)
            label = "compiled now" if cold else "from cache"
            out.append(Figure(f"import lfdtext (kernel {label})", t_imp, unit="s"))
            out.append(Figure(f"first predict_one (kernel {label})", t_first, unit="s"))
            print(f"import lfdtext {t_imp:.2f} s, first predict_one {t_first:.2f} s "
                  f"(kernel {label})")
    print_figures(out)
    return out


if __name__ == "__main__":
    main()
