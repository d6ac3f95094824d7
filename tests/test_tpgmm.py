"""Tests of lfdtext.tpgmm (TP-GMM, TP-GMR) against GMM, dense formulas and closed forms."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.stats import multivariate_normal
from sklearn.base import clone

from lfdtext import GMM
from lfdtext.base import NotFittedError
from lfdtext.mixture import ConvergenceWarning
from lfdtext.tpgmm import TPGMM, TPGMR, local_views, time_frames


def rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


T = 100
TIME = np.linspace(0.0, 1.0, T)
CURVE = np.stack([2.0 * TIME, 0.5 * np.sin(np.pi * TIME)], axis=1)   # in its own frame


def moving_curve(n_demos=5, noise=0.01, seed=0, irrelevant=True):
    """Demonstrations ``[t, R c(t) + p + noise]`` of one fixed curve ``c`` in a
    frame (R, p) that moves between demonstrations; optionally a second
    frame at a random pose that has nothing to do with the movement."""
    rng = np.random.default_rng(seed)
    X, A, b = [], [], []
    for _ in range(n_demos):
        R, p = rot(rng.uniform(-1.5, 1.5)), rng.normal(size=2)
        y = CURVE @ R.T + p + noise * rng.normal(size=(T, 2))
        X.append(np.column_stack([TIME, y]))
        Rs, ps = [R], [p]
        if irrelevant:
            Rs.append(rot(rng.uniform(-np.pi, np.pi)))
            ps.append(rng.normal(scale=2.0, size=2))
        Af, bf = time_frames(np.array(Rs), np.array(ps))
        A.append(Af)
        b.append(bf)
    return np.array(X), np.array(A), np.array(b)


def reaching(n_demos=6, noise=0.005, seed=0):
    """Start frame at the start point, end frame at the end point; the path is a
    cubic Hermite curve leaving along the start frame's x axis and arriving
    along the end frame's x axis."""
    rng = np.random.default_rng(seed)
    h0, h1 = 2 * TIME**3 - 3 * TIME**2 + 1, -2 * TIME**3 + 3 * TIME**2
    g0, g1 = TIME**3 - 2 * TIME**2 + TIME, TIME**3 - TIME**2
    X, A, b = [], [], []
    for _ in range(n_demos):
        a0, a1 = rng.uniform(-np.pi, np.pi, 2)
        p0, p1 = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2) + [3.0, 0.0]
        d0, d1 = rot(a0)[:, 0], rot(a1)[:, 0]
        y = np.outer(h0, p0) + np.outer(h1, p1) + np.outer(g0, d0) + np.outer(g1, d1)
        X.append(np.column_stack([TIME, y + noise * rng.normal(size=y.shape)]))
        Af, bf = time_frames(np.array([rot(a0), rot(a1)]), np.array([p0, p1]))
        A.append(Af)
        b.append(bf)
    return np.array(X), np.array(A), np.array(b)


def sheared_frames(seed, m=4, p=2, d=3):
    """Scaled and sheared (far from orthogonal) invertible frames."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, p, d, d)) + 2.0 * np.eye(d)
    A[..., 0, :] *= 5.0                 # strong scaling of one axis
    A[..., 1, 2] += 3.0                 # shear
    b = rng.normal(scale=2.0, size=(m, p, d))
    return A, b


def random_model(seed, p=2, k=3, d=3):
    rng = np.random.default_rng(seed)
    w = rng.dirichlet(np.ones(k))
    mu = rng.normal(size=(p, k, d))
    B = rng.normal(size=(p, k, d, d))
    cov = B @ np.swapaxes(B, -1, -2) + 0.2 * np.eye(d)
    return TPGMM.from_parameters(w, mu, cov)


def dense_product_gmm(model, A, b):
    """Eq. (3) by explicit dense inverses (the oracle)."""
    P, K, D = model.means_.shape
    means, covs = np.empty((K, D)), np.empty((K, D, D))
    for k in range(K):
        lam = np.zeros((D, D))
        eta = np.zeros(D)
        for p in range(P):
            S = A[p] @ model.covariances_[p, k] @ A[p].T
            Si = np.linalg.inv(S)
            lam += Si
            eta += Si @ (A[p] @ model.means_[p, k] + b[p])
        covs[k] = np.linalg.inv(lam)
        means[k] = covs[k] @ eta
    return model.weights_, means, covs


def dense_gmr(w, means, covs, i, o, x):
    """GMR mean and exact covariance for one point by dense formulas and scipy."""
    K = len(w)
    h = np.array([w[k] * multivariate_normal(means[k, i], covs[k][np.ix_(i, i)]).pdf(x)
                  for k in range(K)])
    h /= h.sum()
    ms, Ss = [], []
    for k in range(K):
        G = covs[k][np.ix_(o, i)] @ np.linalg.inv(covs[k][np.ix_(i, i)])
        ms.append(means[k, o] + G @ (x - means[k, i]))
        Ss.append(covs[k][np.ix_(o, o)] - G @ covs[k][np.ix_(i, o)])
    m = sum(h[k] * ms[k] for k in range(K))
    S = sum(h[k] * (Ss[k] + np.outer(ms[k] - m, ms[k] - m)) for k in range(K))
    return m, S


# ------------------------------------------------------------ one identity frame = GMM
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("k", [2, 4])
def test_one_identity_frame_equals_gmm(seed, k):
    rng = np.random.default_rng(seed)
    centres = np.array([[0, 0, 0], [4, 0.5, 1], [0, 5, -2], [3, 4, 3.0]])
    X = np.vstack([rng.normal(size=(60, 3)) @ rng.normal(size=(3, 3)) * 0.4 + c for c in centres])
    X = X[rng.permutation(len(X))]
    demos = X.reshape(4, 60, 3)
    A = np.broadcast_to(np.eye(3), (4, 1, 3, 3))
    b = np.zeros((4, 1, 3))
    # Same k-means++ seed path: the local views are the data themselves.
    tp = TPGMM(k, init="kmeans++", random_state=seed, tol=1e-10, max_iter=1000).fit(demos, A, b)
    gm = GMM(k, random_state=seed, tol=1e-10, max_iter=1000).fit(X)
    assert tp.lower_bound_ == pytest.approx(gm.lower_bound_, abs=1e-8)
    assert tp.score(demos, A, b) == pytest.approx(gm.score(X), abs=1e-8)
    np.testing.assert_allclose(tp.means_[0], gm.means_, atol=1e-6)
    np.testing.assert_allclose(tp.covariances_[0], gm.covariances_, atol=1e-6)
    assert tp.n_parameters() == gm.n_parameters()
    assert tp.bic(demos, A, b) == pytest.approx(gm.bic(X), rel=1e-10)


# ------------------------------------------------------------ densities, general frames
def test_score_samples_against_dense_local_views():
    model = random_model(3)
    A, b = sheared_frames(4, m=2)
    rng = np.random.default_rng(5)
    X = rng.normal(scale=3.0, size=(2, 20, 3))
    ours = model.score_samples(X, A, b)
    ref = []
    for m in range(2):
        for x in X[m]:
            tot = 0.0
            for k in range(3):
                dens = model.weights_[k]
                for p in range(2):
                    z = np.linalg.inv(A[m, p]) @ (x - b[m, p])
                    dens *= multivariate_normal(model.means_[p, k],
                                                model.covariances_[p, k]).pdf(z)
                tot += dens
            ref.append(np.log(tot))
    np.testing.assert_allclose(ours, ref, rtol=1e-10, atol=1e-10)


def test_local_views_solve():
    A, b = sheared_frames(1, m=1)
    X = np.random.default_rng(2).normal(size=(7, 3))
    Z = local_views(X, np.broadcast_to(A[0], (7,) + A[0].shape), b[0])
    ref = np.stack([[np.linalg.inv(A[0, p]) @ (x - b[0, p]) for x in X] for p in range(2)])
    np.testing.assert_allclose(Z, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_to_gmm_matches_dense_product_for_sheared_frames(seed):
    model = random_model(seed)
    A, b = sheared_frames(seed + 10, m=1)
    gmm = model.to_gmm(A[0], b[0])
    w, mu, cov = dense_product_gmm(model, A[0], b[0])
    np.testing.assert_allclose(gmm.weights_, w, rtol=1e-12)
    np.testing.assert_allclose(gmm.means_, mu, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(gmm.covariances_, cov, rtol=1e-9, atol=1e-12)
    # The orthogonal-only shortcut A Sigma^-1 A^T for the transformed precision
    # is far off on these frames (its determinant by orders of magnitude).
    wrong = np.linalg.inv(sum(A[0, p] @ np.linalg.inv(model.covariances_[p, 0]) @ A[0, p].T
                              for p in range(2)))
    assert abs(np.log(np.linalg.det(wrong) / np.linalg.det(cov[0]))) > 3.0


def test_predict_matches_dense_gmr_for_sheared_frames():
    model = random_model(7, k=3, d=3)
    A, b = sheared_frames(8, m=1)
    reg = TPGMR.from_tpgmm(model, [0])
    x = np.array([[-1.0], [0.3], [2.0]])
    mean, cov = reg.predict(x, A[0], b[0], return_cov=True)
    w, mu, S = dense_product_gmm(model, A[0], b[0])
    for n in range(3):
        m_ref, S_ref = dense_gmr(w, mu, S, [0], [1, 2], x[n])
        np.testing.assert_allclose(mean[n], m_ref, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(cov[n], S_ref, rtol=1e-8, atol=1e-10)
    # frames given per row (batched product and conditioning) agree with the fixed path
    mv, cv = reg.predict(x, np.repeat(A[:1], 3, 0), np.repeat(b[:1], 3, 0), return_cov=True)
    np.testing.assert_allclose(mv, mean, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(cv, cov, rtol=1e-9, atol=1e-12)


def test_gmr_then_product_matches_dense_per_frame_gmr():
    model = random_model(11, k=3, d=3)
    rng = np.random.default_rng(12)
    Rs = np.array([rng.normal(size=(2, 2)) + 2 * np.eye(2) for _ in range(2)])
    Rs[0, 0] *= 4.0                                    # scaled and sheared spatial part
    ps = rng.normal(size=(2, 2))
    A, b = time_frames(Rs, ps)
    reg = TPGMR.from_tpgmm(model, [0], order="gmr-then-product")
    x = np.array([[-0.5], [0.7]])
    mean, cov = reg.predict(x, A, b, return_cov=True)
    for n in range(2):
        lam, eta = np.zeros((2, 2)), np.zeros(2)
        for p in range(2):
            m, S = dense_gmr(model.weights_, model.means_[p], model.covariances_[p],
                             [0], [1, 2], x[n])
            Sw = Rs[p] @ S @ Rs[p].T
            lam += np.linalg.inv(Sw)
            eta += np.linalg.inv(Sw) @ (Rs[p] @ m + ps[p])
        np.testing.assert_allclose(cov[n], np.linalg.inv(lam), rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(mean[n], np.linalg.inv(lam) @ eta, rtol=1e-8, atol=1e-8)


def test_orders_agree_for_one_component():
    """With K = 1 the conditional of the product is the product of the
    conditionals (the input marginals are constants in y)."""
    X, A, b = reaching(seed=1)
    newA, newb = reaching(n_demos=1, seed=9)[1:]
    p1 = TPGMR(1, in_dims=[0], random_state=0).fit(X, A, b)
    p2 = TPGMR(1, in_dims=[0], order="gmr-then-product", random_state=0).fit(X, A, b)
    m1, c1 = p1.predict(TIME, newA[0], newb[0], return_cov=True)
    m2, c2 = p2.predict(TIME, newA[0], newb[0], return_cov=True)
    np.testing.assert_allclose(m1, m2, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(c1, c2, rtol=1e-8, atol=1e-12)


# ------------------------------------------------------------ EM behaviour
def test_em_log_likelihood_never_decreases():
    X, A, b = reaching(seed=2)
    scores = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        for it in range(1, 15):
            m = TPGMM(4, init="time", max_iter=it, tol=0.0).fit(X, A, b)
            scores.append(m.score(X, A, b))
    assert np.all(np.diff(scores) >= -1e-10)
    assert scores[-1] > scores[0]


def test_convergence_warning_and_flags():
    X, A, b = reaching(seed=3)
    with pytest.warns(ConvergenceWarning):
        m = TPGMM(4, init="time", max_iter=1, tol=0.0).fit(X, A, b)
    assert not m.converged_ and m.n_iter_ == 1
    m = TPGMM(4, init="time", max_iter=500).fit(X, A, b)
    assert m.converged_ and m.lower_bound_ == pytest.approx(m.score(X, A, b), abs=1e-12)


def test_time_initialisation_orders_components_by_phase():
    X, A, b = reaching(seed=4)
    m = TPGMM(5, init="time", max_iter=1, tol=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        m.fit(X, A, b)
    t_means = m.means_[0, :, 0]
    assert np.all(np.diff(t_means) > 0.1)


def test_finite_under_outliers():
    X, A, b = moving_curve(seed=5)
    X = X.copy()
    X[0, 10, 1:] = 1e6
    X[2, 50, 1:] = -1e6
    m = TPGMM(5, init="time").fit(X, A, b)
    for arr in (m.weights_, m.means_, m.covariances_):
        assert np.all(np.isfinite(arr))
    assert np.all(np.isfinite(m.score_samples(X, A, b)))


def test_time_varying_frames_equal_fixed_frames():
    X, A, b = reaching(seed=6)
    Av = np.repeat(A[:, None], T, axis=1)
    bv = np.repeat(b[:, None], T, axis=1)
    m1 = TPGMM(4, init="time").fit(X, A, b)
    m2 = TPGMM(4, init="time").fit(X, Av, bv)
    np.testing.assert_allclose(m1.means_, m2.means_, rtol=1e-12, atol=1e-12)
    m3 = TPGMM(4, init="time").fit(list(X), list(A), list(b))
    np.testing.assert_allclose(m1.covariances_, m3.covariances_, rtol=1e-12, atol=1e-14)


def test_time_restarts_start_from_different_phase_bins(monkeypatch):
    X, A, b = reaching(seed=8)
    starts = []
    original = TPGMM._initial_responsibilities

    def record(self, *args, **kwargs):
        resp = original(self, *args, **kwargs)
        starts.append(resp.argmax(axis=1))
        return resp

    monkeypatch.setattr(TPGMM, "_initial_responsibilities", record)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        TPGMM(4, n_init=5, random_state=0, max_iter=2).fit(X, A, b)
    assert len(starts) == 5
    # the first run: equal bins, step i of T in bin floor(4 i / T) for every demonstration
    np.testing.assert_array_equal(starts[0], np.tile(np.arange(T) * 4 // T, len(X)))
    for r, labels in enumerate(starts):
        per_demo = labels.reshape(len(X), T)
        assert np.all(per_demo == per_demo[0]), r                      # same phase bins
        assert np.all(np.diff(per_demo[0]) >= 0), r                    # ordered in time
        assert np.all(np.bincount(per_demo[0], minlength=4) >= 0.2 * T / 4), r
    distinct = {tuple(labels) for labels in starts}
    assert len(distinct) == 5                                           # restarts differ


def canonical_moving_frame_case(n_demos=5, noise=0.005, seed=0):
    """The canonical TP-GMR case: a curve of size about 0.5 carried by one frame
    that moves and turns between demonstrations, and a second frame, irrelevant
    to the movement, whose origins vary far more (standard deviation 2)."""
    rng = np.random.default_rng(seed)
    curve = np.stack([0.5 * TIME, 0.25 * np.sin(np.pi * TIME)], axis=1)
    X, A, b = [], [], []
    for _ in range(n_demos):
        R, p = rot(rng.uniform(-1.5, 1.5)), rng.normal(scale=0.5, size=2)
        X.append(np.column_stack([TIME, curve @ R.T + p + noise * rng.normal(size=(T, 2))]))
        Af, bf = time_frames(np.array([R, rot(rng.uniform(-np.pi, np.pi))]),
                             np.array([p, rng.normal(scale=2.0, size=2)]))
        A.append(Af)
        b.append(bf)
    return np.array(X), np.array(A), np.array(b)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("order", ["product-then-gmr", "gmr-then-product"])
def test_defaults_reproduce_the_canonical_moving_frame_case(seed, order):
    X, A, b = canonical_moving_frame_case(seed=seed)
    Xn, An, bn = canonical_moving_frame_case(seed=100 + seed)
    model = TPGMR(6, in_dims=[0], order=order, random_state=seed).fit(X, A, b)
    for data, frames_A, frames_b in ((X, A, b), (Xn, An, bn)):
        err = [model.predict(TIME, frames_A[m], frames_b[m]) - data[m][:, 1:]
               for m in range(len(data))]
        # independent expectation: the demonstrations are the curve plus noise
        # of standard deviation 0.005, so a model that learnt the curve in the
        # moving frame reproduces them to about that noise level
        assert np.sqrt(np.mean(np.square(err))) < 0.01


def test_determinism():
    X, A, b = reaching(seed=7)
    m1 = TPGMM(4, n_init=2, random_state=3).fit(X, A, b)
    m2 = TPGMM(4, n_init=2, random_state=3).fit(X, A, b)
    np.testing.assert_array_equal(m1.means_, m2.means_)
    np.testing.assert_array_equal(m1.covariances_, m2.covariances_)


# ------------------------------------------------------------ reproduction
@pytest.mark.parametrize("order", ["product-then-gmr", "gmr-then-product"])
def test_equivariance_under_a_common_affine_map(order):
    X, A, b = reaching(seed=8)
    newA, newb = reaching(n_demos=1, seed=21)[1:]
    C = np.array([[2.0, 0.7], [-0.3, 0.5]])          # scaled and sheared, invertible
    c = np.array([4.0, -3.0])
    Cf, cf = time_frames(C, c)
    Xc = X.copy()
    Xc[..., 1:] = X[..., 1:] @ C.T + c
    Ac, bc = Cf @ A, np.einsum("ij,mpj->mpi", Cf, b) + cf
    nA, nb = Cf @ newA[0], np.einsum("ij,pj->pi", Cf, newb[0]) + cf
    m0 = TPGMR(5, in_dims=[0], order=order, init="time", max_iter=1000).fit(X, A, b)
    m1 = TPGMR(5, in_dims=[0], order=order, init="time", max_iter=1000).fit(Xc, Ac, bc)
    y0, S0 = m0.predict(TIME, newA[0], newb[0], return_cov=True)
    y1, S1 = m1.predict(TIME, nA, nb, return_cov=True)
    np.testing.assert_allclose(y1, y0 @ C.T + c, rtol=0, atol=1e-8)
    np.testing.assert_allclose(S1, C @ S0 @ C.T, rtol=0, atol=1e-8)


@pytest.mark.parametrize("order", ["product-then-gmr", "gmr-then-product"])
def test_moving_frame_curve_reproduced_to_noise_level(order):
    noise = 0.01
    X, A, b = moving_curve(noise=noise, seed=9)
    model = TPGMR(8, in_dims=[0], order=order, init="time").fit(X, A, b)
    rng = np.random.default_rng(30)
    for _ in range(3):
        R, p = rot(rng.uniform(-3, 3)), rng.normal(scale=3.0, size=2)
        Af, bf = time_frames(np.array([R, rot(0.3)]), np.array([p, [5.0, 5.0]]))
        y = model.predict(TIME, Af, bf)
        rmse = np.sqrt(np.mean(np.sum((y - (CURVE @ R.T + p)) ** 2, axis=1)))
        assert rmse < noise
    share = model.frame_relevance(TIME, Af, bf)
    assert share.shape == (T, 2)
    np.testing.assert_allclose(share.sum(axis=1), 1.0)
    assert share[:, 0].min() > 0.95       # the curve's frame rules throughout


def test_frame_relevance_start_then_end():
    X, A, b = reaching(seed=10)
    model = TPGMR(5, in_dims=[0], init="time", max_iter=1000).fit(X, A, b)
    newA, newb = reaching(n_demos=1, seed=31)[1:]
    share = model.frame_relevance(TIME, newA[0], newb[0])
    assert share[0, 0] > 0.9 and share[-1, 1] > 0.9
    # by hand: trace share of the per-frame precisions, from the per-frame GMRs
    g = model.frame_gmrs_[1]
    _, S = g.predict(TIME[-1:], return_cov=True)
    R = newA[0, 1, 1:, 1:]
    tr1 = np.trace(np.linalg.inv(R @ S[0] @ R.T))
    g0 = model.frame_gmrs_[0]
    _, S0 = g0.predict(TIME[-1:], return_cov=True)
    R0 = newA[0, 0, 1:, 1:]
    tr0 = np.trace(np.linalg.inv(R0 @ S0[0] @ R0.T))
    assert share[-1, 1] == pytest.approx(tr1 / (tr0 + tr1), rel=1e-10)


# ------------------------------------------------------------ contract, persistence
def test_sklearn_contract_and_clone():
    m = TPGMR(4, in_dims=[0], order="gmr-then-product", random_state=2)
    c = clone(m)
    assert c.get_params() == m.get_params()
    assert TPGMM(3).get_params()["n_components"] == 3
    X, A, b = reaching(seed=11)
    assert m.fit(X, A, b) is m
    assert "TPGMR" in repr(m)
    with pytest.raises(NotFittedError):
        TPGMR(3, in_dims=[0]).predict(TIME, A[0], b[0])
    with pytest.raises(NotFittedError):
        TPGMM(3).to_gmm(A[0], b[0])


def test_inputs_not_modified():
    X, A, b = reaching(seed=12)
    X0, A0, b0 = X.copy(), A.copy(), b.copy()
    TPGMR(3, in_dims=[0], init="time").fit(X, A, b).predict(TIME, A[0], b[0])
    np.testing.assert_array_equal(X, X0)
    np.testing.assert_array_equal(A, A0)
    np.testing.assert_array_equal(b, b0)


def test_save_load_round_trip(tmp_path):
    X, A, b = reaching(seed=13)
    tp = TPGMM(4, init="time").fit(X, A, b)
    tp.save(tmp_path / "tp.npz")
    back = TPGMM.load(tmp_path / "tp.npz")
    np.testing.assert_array_equal(back.means_, tp.means_)
    assert back.get_params() == tp.get_params() and back.n_iter_ == tp.n_iter_
    reg = TPGMR(4, in_dims=[0], order="gmr-then-product", init="time").fit(X, A, b)
    reg.save(tmp_path / "reg.npz")
    r2 = TPGMR.load(tmp_path / "reg.npz")
    np.testing.assert_array_equal(r2.predict(TIME, A[0], b[0]), reg.predict(TIME, A[0], b[0]))
    assert r2.order == "gmr-then-product"
    with pytest.raises(ValueError, match="TPGMM"):
        TPGMR.load(tmp_path / "tp.npz")
    with np.load(tmp_path / "reg.npz", allow_pickle=False) as data:
        assert all(data[k].dtype != object for k in data.files)


# ------------------------------------------------------------ bad inputs
def test_bad_inputs():
    X, A, b = reaching(seed=14)
    sing = A.copy()
    sing[1, 0, 1] = sing[1, 0, 2] = 0.0
    with pytest.raises(ValueError, match="invertible"):
        TPGMM(3).fit(X, sing, b)
    with pytest.raises(ValueError, match="P >= 1"):
        TPGMM(3).fit(X, A[:, :0], b[:, :0])
    with pytest.raises(ValueError, match="same number of frames"):
        TPGMM(3).fit(list(X), [A[0], A[1, :1], A[2]] + list(A[3:]),
                     [b[0], b[1, :1], b[2]] + list(b[3:]))
    with pytest.raises(ValueError, match="shape"):
        TPGMM(3).fit(X, A[..., :2, :2], b[..., :2])
    with pytest.raises(ValueError, match="one entry per demonstration"):
        TPGMM(3).fit(X, A[:-1], b[:-1])
    Xn = X.copy()
    Xn[0, 3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        TPGMM(3).fit(Xn, A, b)
    An = A.copy()
    An[0, 0, 1, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        TPGMM(3).fit(X, An, b)
    with pytest.raises(ValueError, match="3-D"):
        TPGMM(3).fit(X[0], A, b)
    with pytest.raises(ValueError, match="n_components"):
        TPGMM(10_000).fit(X, A, b)
    with pytest.raises(ValueError, match="init"):
        TPGMM(3, init="bins").fit(X, A, b)
    with pytest.raises(ValueError, match="order"):
        TPGMR(3, in_dims=[0], order="both").fit(X, A, b)
    with pytest.raises(ValueError, match="in_dims"):
        TPGMR(3, in_dims=[0, 1, 2]).fit(X, A, b)
    with pytest.raises(ValueError, match="in_dims"):
        TPGMR(3, in_dims=[5]).fit(X, A, b)
    model = TPGMR(3, in_dims=[0], order="gmr-then-product", init="time").fit(X, A, b)
    with pytest.raises(ValueError, match="frame"):
        model.predict(TIME, A[0, :1], b[0, :1])
    mixing = A[0].copy()
    mixing[0, 1, 0] = 0.5                     # time leaks into space
    with pytest.raises(ValueError, match="block diagonal"):
        model.predict(TIME, mixing, b[0])
    with pytest.raises(ValueError, match="block diagonal"):
        model.frame_relevance(TIME, mixing, b[0])
    with pytest.raises(TypeError, match="TPGMM"):
        TPGMR.from_tpgmm(GMM(2), [0])
    with pytest.raises(ValueError, match="in_dims"):
        TPGMR.from_tpgmm(model.tpgmm_, [0, 1, 2])
    with pytest.raises(ValueError, match="invertible"):
        model.predict(TIME, np.zeros_like(A[0]), b[0])
    with pytest.raises(ValueError, match="one A and b per query row"):
        model.predict(TIME, A[:2], b[:2])
