"""Speed of lfdtext.GMM / lfdtext.GMR against scikit-learn and the gmr library.

Run with ``python benchmarks/bench_gmm_gmr.py`` (about a minute). Every
reference is timed in the same run, on the same data, and only ratios
(ours / reference) are compared with the targets:

1. GMM fit, N=5000, D=6, K=10, exactly 100 EM iterations (tol=0) for both,
   both seeded by k-means++: ours / sklearn ``GaussianMixture``  (target <= 1).
2. GMR batch predict of 10^4 points: ours / ``gmr.GMM.predict``  (target <= 1).
3. GMR prediction for one point, median over many calls:
   ``gmr`` / ours  (target >= 40x faster).

Both sides of each comparison run in the same process, hence with the same
BLAS thread setting: ``run_all.py`` (``make bench``) runs this file twice, in
the default environment and with one BLAS thread; run directly, it uses the
environment it is started in.
"""
from __future__ import annotations

import warnings

import numpy as np
from timing import Figure, best_of_pair, median_pair, print_figures


def _data(n: int, d: int, k: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=4.0, size=(k, d))
    labels = rng.integers(k, size=n)
    mix = rng.normal(size=(k, d, d)) * 0.5
    return centres[labels] + np.einsum("nde,ne->nd", mix[labels], rng.normal(size=(n, d)))


def main() -> list[Figure]:
    """Run the three benchmarks, print a table and return the figures with their targets."""
    import gmr as gmr_lib
    from sklearn.exceptions import ConvergenceWarning as SkConvergenceWarning
    from sklearn.mixture import GaussianMixture

    from lfdtext import GMM, GMR
    from lfdtext.mixture import ConvergenceWarning

    X = _data(5000, 6, 10)
    rows = []

    # 1. EM fit with a fixed number of iterations.
    def ours_fit():
        GMM(10, max_iter=100, tol=0.0, init="kmeans++", random_state=0).fit(X)

    def sk_fit():
        GaussianMixture(10, max_iter=100, tol=0.0, init_params="k-means++",
                        reg_covar=1e-6, random_state=0).fit(X)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        warnings.simplefilter("ignore", SkConvergenceWarning)
        ours_fit(), sk_fit()  # warm-up
        t_ours, t_sk = best_of_pair(ours_fit, sk_fit, 3)
        gmm = GMM(10, max_iter=100, tol=0.0, random_state=0).fit(X)
    rows.append(("GMM fit 5000x6, K=10, 100 it", "sklearn", t_ours, t_sk, t_ours / t_sk,
                 "<= 1"))

    # 2. Batch prediction: condition on 3 dims, predict the other 3.
    in_dims, out_dims = [0, 1, 2], [3, 4, 5]
    model = GMR.from_gmm(gmm, in_dims, out_dims)
    ref = gmr_lib.GMM(10, priors=gmm.weights_, means=gmm.means_,
                      covariances=gmm.covariances_, random_state=0)
    Xq = _data(10_000, 6, 10, seed=1)[:, in_dims]
    diff = np.abs(model.predict(Xq) - ref.predict(np.array(in_dims), Xq)).max()
    t_ours, t_ref = best_of_pair(lambda: model.predict(Xq),
                                  lambda: ref.predict(np.array(in_dims), Xq), 9)
    rows.append(("GMR predict, 10^4 points", "gmr", t_ours, t_ref, t_ours / t_ref, "<= 1"))

    # 3. One point at a time.
    x = Xq[0]
    x2 = Xq[:1]
    idx = np.array(in_dims)
    for _ in range(200):
        model.predict_one(x)
    t_one, t_ref1 = median_pair(lambda: model.predict_one(x), lambda: ref.predict(idx, x2),
                                 1500, 3)
    t_one_batch, t_ref1b = median_pair(lambda: model.predict(x2), lambda: ref.predict(idx, x2),
                                        1000, 2)
    rows.append(("GMR one point: predict_one", "gmr", t_one, t_ref1, t_one / t_ref1,
                 "<= 1/40"))
    rows.append(("GMR one point: predict((1,D))", "gmr", t_one_batch, t_ref1b,
                 t_one_batch / t_ref1b, "(info)"))

    print(f"max |ours - gmr| over the batch: {diff:.2e}")
    print(f"{'benchmark':34s} {'reference':9s} {'ours':>11s} {'reference':>11s} "
          f"{'ours/ref':>9s} {'target':>8s}")
    for name, refname, a, b, r, target in rows:
        print(f"{name:34s} {refname:9s} {a * 1e3:9.4f}ms {b * 1e3:9.4f}ms {r:9.4f} {target:>8s}")
    figures = [
        Figure("GMM fit: ours / sklearn", rows[0][4], "<= 1"),
        Figure("GMR batch predict: ours / gmr", rows[1][4], "<= 1"),
        Figure("GMR one point predict_one: gmr / ours (speed-up)", 1.0 / rows[2][4], ">= 40"),
        Figure("GMR one point via predict((1,D)): gmr / ours", 1.0 / rows[3][4]),
        Figure("GMR batch max |ours - gmr|", diff),
    ]
    print_figures(figures)
    return figures


if __name__ == "__main__":
    main()
