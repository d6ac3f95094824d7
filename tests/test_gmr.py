"""Tests of lfdtext.GMR against the gmr library, OLS and explicit mixture moments."""
from __future__ import annotations

import warnings

import gmr as gmr_lib
import numpy as np
import pytest
from gmm_params import random_gmm_params as _random_gmm_params
from hypothesis import given, settings, strategies as st
from scipy.stats import multivariate_normal
from sklearn.base import clone
from sklearn.metrics import r2_score

from lfdtext import GMM, GMR
from lfdtext.base import NotFittedError
from lfdtext.mixture import ConvergenceWarning


def random_gmm_params(k, d, seed):
    return _random_gmm_params(k, d, seed, mean_scale=2.0)


def explicit_conditional_moments(w, mu, cov, i, o, x):
    """Mixture mean/covariance of y | x by plain loops and explicit inverses."""
    k = len(w)
    h = np.array([w[j] * multivariate_normal(mu[j, i], cov[j][np.ix_(i, i)]).pdf(x)
                  for j in range(k)])
    h /= h.sum()
    ms, Ss = [], []
    for j in range(k):
        S = cov[j]
        gain = S[np.ix_(o, i)] @ np.linalg.inv(S[np.ix_(i, i)])
        ms.append(mu[j, o] + gain @ (x - mu[j, i]))
        Ss.append(S[np.ix_(o, o)] - gain @ S[np.ix_(i, o)])
    mean = sum(h[j] * ms[j] for j in range(k))
    second = sum(h[j] * (Ss[j] + np.outer(ms[j], ms[j])) for j in range(k))
    exact = second - np.outer(mean, mean)
    phi2 = sum(h[j] ** 2 * Ss[j] for j in range(k))
    return h, mean, exact, phi2, np.array(ms)


def sine_data(n=300, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, n)
    return x, np.sin(2 * np.pi * x) + 0.05 * rng.normal(size=n)


# ------------------------------------------------------------ oracles
@pytest.mark.parametrize("i, o", [([0], [1, 2]), ([0, 2], [1]), ([3, 1], [0, 2]), ([2], [0])])
def test_means_equal_gmr_library(i, o):
    w, mu, cov = random_gmm_params(4, 4, seed=1)
    X = np.random.default_rng(2).normal(scale=2.0, size=(300, len(i)))
    ours = GMR.from_gmm(GMM.from_parameters(w, mu, cov), i, o).predict(X)
    # gmr predicts the complement of `indices` in increasing order.
    keep = sorted(set(range(4)) - set(i))
    ref = gmr_lib.GMM(4, priors=w, means=mu, covariances=cov).predict(np.array(i), X)
    ref = ref[:, [keep.index(d) for d in o]]
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-10)


def test_moments_equal_explicit_loops():
    w, mu, cov = random_gmm_params(3, 4, seed=3)
    i, o = [1, 3], [0, 2]
    g = GMM.from_parameters(w, mu, cov)
    exact = GMR.from_gmm(g, i, o, cov_type="exact")
    phi2 = GMR.from_gmm(g, i, o, cov_type="phi2")
    X = np.random.default_rng(4).normal(scale=2.0, size=(25, 2))
    m_e, c_e = exact.predict(X, return_cov=True)
    m_p, c_p = phi2.predict(X, return_cov=True)
    H = exact.responsibilities(X)
    A, b = exact.local_models_
    for n, x in enumerate(X):
        h, mean, ce, cp, ms = explicit_conditional_moments(w, mu, cov, i, o, x)
        np.testing.assert_allclose(H[n], h, atol=1e-10)
        np.testing.assert_allclose(m_e[n], mean, atol=1e-10)
        np.testing.assert_allclose(m_p[n], mean, atol=1e-10)
        np.testing.assert_allclose(c_e[n], ce, atol=1e-10)
        np.testing.assert_allclose(c_p[n], cp, atol=1e-10)
        np.testing.assert_allclose(A @ x + b, ms, atol=1e-10)


def test_exact_covariance_by_monte_carlo():
    """Sample y from the conditional mixture directly and compare moments."""
    w, mu, cov = random_gmm_params(2, 2, seed=5)
    model = GMR.from_gmm(GMM.from_parameters(w, mu, cov), [0], [1])
    x = np.array([0.3])
    m, c = model.predict(x[None], return_cov=True)
    h, _, _, _, ms = explicit_conditional_moments(w, mu, cov, [0], [1], x)
    rng = np.random.default_rng(0)
    n = 400_000
    lab = rng.choice(2, size=n, p=h)
    sd = np.sqrt(model.conditional_covariances_[:, 0, 0])
    y = ms[lab, 0] + sd[lab] * rng.standard_normal(n)
    assert m[0, 0] == pytest.approx(y.mean(), abs=5 * y.std() / np.sqrt(n))
    assert c[0, 0, 0] == pytest.approx(y.var(), rel=0.01)


def test_one_component_is_ordinary_least_squares():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(400, 2))
    Y = X @ np.array([[1.0, -2.0], [0.5, 0.3]]) + np.array([0.2, -1.0])
    Y += 0.1 * rng.normal(size=Y.shape)
    model = GMR(1, reg_covar=0.0).fit(X, Y)
    design = np.column_stack([X, np.ones(len(X))])
    coef, *_ = np.linalg.lstsq(design, Y, rcond=None)
    Xq = rng.normal(size=(50, 2))
    np.testing.assert_allclose(model.predict(Xq), np.column_stack([Xq, np.ones(50)]) @ coef,
                               atol=1e-10)
    A, b = model.local_models_
    np.testing.assert_allclose(A[0], coef[:2].T, atol=1e-10)
    np.testing.assert_allclose(b[0], coef[2], atol=1e-10)
    resid = Y - design @ coef
    np.testing.assert_allclose(model.conditional_covariances_[0], resid.T @ resid / len(X),
                               atol=1e-10)
    _, c = model.predict(Xq, return_cov=True)
    np.testing.assert_allclose(c, np.broadcast_to(resid.T @ resid / len(X), c.shape), atol=1e-10)


def test_sine_regression_is_accurate():
    x, y = sine_data()
    model = GMR(8, n_init=3, random_state=0).fit(x, y)
    xq = np.linspace(0.05, 0.95, 50)
    pred = model.predict(xq)
    assert pred.shape == (50,)
    assert np.sqrt(np.mean((pred - np.sin(2 * np.pi * xq)) ** 2)) < 0.1


# ------------------------------------------------------------ fast path, shapes
@pytest.mark.parametrize("cov_type", ["exact", "phi2"])
def test_predict_one_equals_batch(cov_type):
    w, mu, cov = random_gmm_params(5, 5, seed=7)
    model = GMR.from_gmm(GMM.from_parameters(w, mu, cov), [0, 1, 4], [2, 3], cov_type=cov_type)
    X = np.random.default_rng(8).normal(size=(10, 3))
    M, C = model.predict(X, return_cov=True)
    for n, x in enumerate(X):
        np.testing.assert_allclose(model.predict_one(x), M[n], atol=1e-12)
        m1, c1 = model.predict_one(list(x), return_cov=True)
        np.testing.assert_allclose(m1, M[n], atol=1e-12)
        np.testing.assert_allclose(c1, C[n], atol=1e-12)
    for bad in ("0.1 0.2 0.3", ["0.1", "0.2", "0.3"], None, [1j, 0.0, 0.0]):
        with pytest.raises(TypeError, match="x must be 3 real number"):
            model.predict_one(bad)


def test_shapes_for_1d_and_2d_data():
    x, y = sine_data(100)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        m1 = GMR(3, random_state=0).fit(x, y)
        m2 = GMR(3, random_state=0).fit(x[:, None], y[:, None])
    assert m1.predict(x).shape == (100,)
    assert m2.predict(x[:, None]).shape == (100, 1)
    np.testing.assert_allclose(m1.predict(x), m2.predict(x)[:, 0])
    mean, cov = m1.predict(x[:5], return_cov=True)
    assert mean.shape == (5,) and cov.shape == (5, 1, 1)
    assert m1.predict_one(0.3).shape == (1,)
    assert m1.responsibilities(x).shape == (100, 3)
    assert (m1.n_features_in_, m1.n_outputs_) == (1, 1)
    np.testing.assert_array_equal(m1.in_dims_, [0])
    np.testing.assert_array_equal(m1.out_dims_, [1])


def test_far_away_inputs_never_nan():
    w, mu, cov = random_gmm_params(3, 3, seed=9)
    model = GMR.from_gmm(GMM.from_parameters(w, mu, cov), [0, 1], [2])
    far = np.array([[1e4, -1e4], [1e8, 3e7], [-50.0, 80.0]])
    m, c = model.predict(far, return_cov=True)
    H = model.responsibilities(far)
    assert np.all(np.isfinite(m)) and np.all(np.isfinite(c)) and np.all(np.isfinite(H))
    logH = model.log_responsibilities(far)
    assert np.all(logH <= 0.0) and not np.any(np.isnan(logH))
    np.testing.assert_allclose(np.exp(logH), H)
    np.testing.assert_allclose(H.sum(axis=1), 1.0)
    for x, row in zip(far, m):
        np.testing.assert_allclose(model.predict_one(x), row, rtol=1e-9)


def test_responsibilities_match_gmm_condition():
    w, mu, cov = random_gmm_params(4, 3, seed=10)
    g = GMM.from_parameters(w, mu, cov)
    model = GMR.from_gmm(g, [2], [0, 1])
    x = np.array([0.4])
    c = g.condition([2], x)
    np.testing.assert_allclose(model.responsibilities(x[None])[0], c.weights_, atol=1e-12)
    np.testing.assert_allclose(model.predict(x[None])[0], c.weights_ @ c.means_, atol=1e-12)


# ------------------------------------------------------------ invariance (hypothesis)
@settings(max_examples=25, deadline=None, database=None)
@given(seed=st.integers(0, 10_000), k=st.integers(1, 4), d=st.integers(2, 4),
       data=st.data())
def test_component_permutation_invariance(seed, k, d, data):
    w, mu, cov = random_gmm_params(k, d, seed)
    perm = np.array(data.draw(st.permutations(range(k))))
    n_in = data.draw(st.integers(1, d - 1))
    g1 = GMM.from_parameters(w, mu, cov)
    g2 = GMM.from_parameters(w[perm], mu[perm], cov[perm])
    X = np.random.default_rng(seed + 1).normal(scale=2.0, size=(15, d))
    np.testing.assert_allclose(g1.score_samples(X), g2.score_samples(X), rtol=1e-10, atol=1e-10)
    i, o = list(range(n_in)), list(range(n_in, d))
    for cov_type in ("exact", "phi2"):
        r1 = GMR.from_gmm(g1, i, o, cov_type=cov_type)
        r2 = GMR.from_gmm(g2, i, o, cov_type=cov_type)
        m1, c1 = r1.predict(X[:, i], return_cov=True)
        m2, c2 = r2.predict(X[:, i], return_cov=True)
        np.testing.assert_allclose(m1, m2, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(c1, c2, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(r1.responsibilities(X[:, i])[:, perm],
                                   r2.responsibilities(X[:, i]), atol=1e-10)


# ------------------------------------------------------------ contract
def test_deterministic_and_inputs_unchanged():
    x, y = sine_data(200)
    xc, yc = x.copy(), y.copy()
    a = GMR(4, random_state=1).fit(x, y)
    b = GMR(4, random_state=1).fit(x, y)
    np.testing.assert_array_equal(a.gmm_.means_, b.gmm_.means_)
    np.testing.assert_array_equal(a.predict(x), b.predict(x))
    q = x[:20].copy()
    a.predict(q, return_cov=True)
    a.predict_one(q[:1])
    np.testing.assert_array_equal(x, xc)
    np.testing.assert_array_equal(y, yc)
    np.testing.assert_array_equal(q, x[:20])
    assert a.get_params()["n_components"] == 4 and a.cov_type == "exact"


def test_sklearn_clone_and_params_round_trip():
    x, y = sine_data(200)
    model = GMR(5, n_init=2, max_iter=200, tol=1e-5, reg_covar=1e-5, init="kmeans",
                random_state=2, cov_type="phi2")
    c = clone(model)
    assert c is not model and c.get_params() == model.get_params()
    assert not hasattr(c, "gmm_")
    assert GMR(**model.get_params()).get_params() == model.get_params()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        a, b = model.fit(x, y), clone(model).fit(x, y)
    np.testing.assert_array_equal(a.predict(x, return_cov=True)[1],
                                  b.predict(x, return_cov=True)[1])
    # set_params changes the covariance form of an already fitted model
    _, c_phi2 = a.predict(x[:5], return_cov=True)
    _, c_exact = a.set_params(cov_type="exact").predict(x[:5], return_cov=True)
    assert np.all(c_exact[:, 0, 0] >= c_phi2[:, 0, 0])


def test_score_is_r2_of_sklearn():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(300, 2))
    Y = np.column_stack([np.sin(X[:, 0]) + X[:, 1], X[:, 0] * X[:, 1]])
    Y += 0.1 * rng.normal(size=Y.shape)
    model = GMR(4, random_state=0, max_iter=300).fit(X, Y)
    Xt = rng.normal(size=(100, 2))
    Yt = np.column_stack([np.sin(Xt[:, 0]) + Xt[:, 1], Xt[:, 0] * Xt[:, 1]])
    assert model.score(Xt, Yt) == pytest.approx(r2_score(Yt, model.predict(Xt)), abs=1e-12)
    x, y = sine_data(200)
    m1 = GMR(6, random_state=0, n_init=2).fit(x, y)
    assert m1.score(x, y) == pytest.approx(r2_score(y, m1.predict(x)), abs=1e-12)
    assert m1.score(x, y) > 0.95
    with pytest.raises(ValueError, match="Y"):
        model.score(Xt, Yt[:, :1])
    with pytest.raises(ValueError, match="row counts"):
        model.score(Xt, Yt[:-1])


class _GMMWithExtra(GMM):
    """A mixture subclass with a parameter that GMR does not take."""

    def __init__(self, n_components, *, extra=1.0, n_init=1, max_iter=100, tol=1e-6,
                 reg_covar=1e-6, init="kmeans++", random_state=None):
        super().__init__(n_components, n_init=n_init, max_iter=max_iter, tol=tol,
                         reg_covar=reg_covar, init=init, random_state=random_state)
        self.extra = extra


def test_from_gmm_ignores_parameters_gmr_does_not_take():
    w, mu, cov = random_gmm_params(3, 3, seed=4)
    g = _GMMWithExtra.from_parameters(w, mu, cov, extra=5.0, reg_covar=1e-4)
    model = GMR.from_gmm(g, [0], [1, 2])
    assert "extra" not in model.get_params() and model.reg_covar == 1e-4
    ref = GMR.from_gmm(GMM.from_parameters(w, mu, cov), [0], [1, 2])
    Xq = np.random.default_rng(0).normal(size=(10, 1))
    np.testing.assert_allclose(model.predict(Xq), ref.predict(Xq), atol=1e-12)


def test_from_gmm_copies_the_model():
    g = GMM.from_parameters(*random_gmm_params(2, 3, seed=0))
    model = GMR.from_gmm(g, [0], [1, 2])
    before = model.predict(np.array([[0.5]]))
    g.means_[:] = 100.0
    np.testing.assert_array_equal(model.predict(np.array([[0.5]])), before)


# ------------------------------------------------------------ bad inputs
def test_bad_inputs():
    x, y = sine_data(50)
    with pytest.raises(ValueError, match="row counts"):
        GMR(2).fit(x, y[:-1])
    with pytest.raises(ValueError, match="Y"):
        GMR(2).fit(x, np.where(np.arange(50) == 3, np.nan, y))
    with pytest.raises(ValueError, match="X"):
        GMR(2).fit(np.zeros((50, 2, 2)), y)
    with pytest.raises(ValueError, match="X"):
        GMR(2).fit(np.zeros((0, 1)), np.zeros((0, 1)))
    with pytest.raises(ValueError, match="cov_type"):
        GMR(2, cov_type="diag").fit(x, y)
    with pytest.raises(ValueError, match="n_components"):
        GMR(51).fit(x, y)
    model = GMR(2, random_state=0).fit(np.column_stack([x, x ** 2]), y)
    with pytest.raises(ValueError, match="X"):
        model.predict(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="X"):
        model.predict(np.zeros(2))
    with pytest.raises(ValueError, match="X"):
        model.predict(np.array([[np.inf, 0.0]]))
    with pytest.raises(ValueError, match="x"):
        model.predict_one([0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="x"):
        model.predict_one([np.nan, 1.0])
    g = GMM.from_parameters(*random_gmm_params(2, 3, seed=0))
    with pytest.raises(ValueError, match="in_dims and out_dims"):
        GMR.from_gmm(g, [0, 1], [1, 2])
    with pytest.raises(ValueError, match="out_dims"):
        GMR.from_gmm(g, [0], [3])
    with pytest.raises(ValueError, match="cov_type"):
        GMR.from_gmm(g, [0], [1], cov_type="full")
    with pytest.raises(TypeError, match="gmm"):
        GMR.from_gmm("not a gmm", [0], [1])


def test_zero_column_inputs_are_rejected():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="Y must have at least one column"):
        GMR(2).fit(rng.normal(size=(50, 1)), np.zeros((50, 0)))
    with pytest.raises(ValueError, match="X must have at least one column"):
        GMR(2).fit(np.zeros((50, 0)), rng.normal(size=50))


@pytest.mark.parametrize("offset", [0.0, 1e4, 1e7])
def test_exact_covariance_is_accurate_far_from_the_origin(offset):
    """The exact covariance must not lose the small spread to cancellation when
    the outputs sit far from zero (here the spread is 1e-4, the offset 1e7)."""
    w = np.array([0.3, 0.7])
    mu = np.array([[0.0, offset, -offset], [1.0, offset + 0.01, -offset + 0.02]])
    base = np.diag([1.0, 1e-4, 4e-4])
    base[1, 2] = base[2, 1] = 1e-4
    cov = np.stack([base, 2.0 * base])
    i, o = [0], [1, 2]
    model = GMR.from_gmm(GMM.from_parameters(w, mu, cov), i, o)
    X = np.array([[-0.3], [0.4], [0.9]])
    _, C = model.predict(X, return_cov=True)
    for n, x in enumerate(X):
        _, _, exact, _, _ = explicit_conditional_moments(w, mu - [0.0, offset, -offset], cov,
                                                         i, o, x)
        # shifting the outputs does not change their covariance
        np.testing.assert_allclose(C[n], exact, rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(model.predict_one(x, return_cov=True)[1], exact,
                                   rtol=1e-6, atol=1e-12)


def test_not_fitted():
    with pytest.raises(NotFittedError):
        GMR(2).predict(np.zeros((2, 1)))
    with pytest.raises(NotFittedError):
        GMR(2).predict_one([0.0])
