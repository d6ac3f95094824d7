"""Tests of lfdtext.GMM against scikit-learn, scipy and closed forms."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from gmm_params import random_gmm_params as _random_gmm_params
from scipy.stats import multivariate_normal
from sklearn.base import clone
from sklearn.mixture import GaussianMixture
from sklearn.mixture._gaussian_mixture import _compute_precision_cholesky

from lfdtext import GMM
from lfdtext.base import NotFittedError
from lfdtext.mixture import ConvergenceWarning


def blobs(n_per=150, seed=0):
    rng = np.random.default_rng(seed)
    centres = np.array([[0.0, 0.0, 0.0], [4.0, 0.5, 1.0], [0.0, 5.0, -2.0], [3.0, 4.0, 3.0]])
    parts = []
    for j, c in enumerate(centres):
        A = rng.normal(size=(3, 3)) * (0.3 + 0.2 * j)
        parts.append(rng.normal(size=(n_per, 3)) @ A + c)
    return np.vstack(parts)


def random_gmm_params(k, d, seed):
    return _random_gmm_params(k, d, seed, mean_scale=3.0)


def mixture_logpdf(X, w, mu, cov):
    dens = sum(w[k] * multivariate_normal(mu[k], cov[k]).pdf(X) for k in range(len(w)))
    return np.log(dens)


# ------------------------------------------------------------ likelihood vs sklearn
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("k", [2, 4])
def test_fit_likelihood_at_least_sklearn(seed, k):
    X = blobs(seed=seed)
    ours = GMM(k, n_init=4, random_state=seed, tol=1e-8, max_iter=500).fit(X)
    sk = GaussianMixture(k, n_init=4, random_state=seed, tol=1e-8, max_iter=500,
                         reg_covar=1e-6).fit(X)
    assert ours.score(X) >= sk.score(X) - 1e-3
    assert ours.converged_
    assert ours.lower_bound_ == pytest.approx(ours.score(X), abs=1e-12)


def test_score_samples_equals_sklearn_for_same_parameters():
    w, mu, cov = random_gmm_params(3, 4, seed=5)
    ours = GMM.from_parameters(w, mu, cov)
    sk = GaussianMixture(3)
    sk.weights_, sk.means_, sk.covariances_ = w, mu, cov
    # sklearn's own precision factors, so that nothing of ours enters the oracle
    sk.precisions_cholesky_ = _compute_precision_cholesky(cov, "full")
    X = np.random.default_rng(1).normal(scale=3.0, size=(200, 4))
    np.testing.assert_allclose(ours.score_samples(X), sk.score_samples(X), rtol=0, atol=1e-10)
    np.testing.assert_allclose(ours.predict_proba(X), sk.predict_proba(X), rtol=0, atol=1e-10)
    np.testing.assert_array_equal(ours.predict(X), sk.predict(X))
    assert ours.bic(X) == pytest.approx(sk.bic(X), rel=1e-12)
    assert ours.aic(X) == pytest.approx(sk.aic(X), rel=1e-12)


def test_score_samples_equals_scipy():
    w, mu, cov = random_gmm_params(4, 3, seed=2)
    X = np.random.default_rng(3).normal(scale=2.0, size=(50, 3))
    got = GMM.from_parameters(w, mu, cov).score_samples(X)
    np.testing.assert_allclose(got, mixture_logpdf(X, w, mu, cov), rtol=1e-11, atol=1e-11)


def test_precision_and_covariance_factors():
    w, mu, cov = random_gmm_params(3, 3, seed=4)
    g = GMM.from_parameters(w, mu, cov)
    L, P = g.covariances_cholesky_, g.precisions_cholesky_
    np.testing.assert_allclose(L @ np.swapaxes(L, 1, 2), cov, atol=1e-12)
    np.testing.assert_allclose(P @ np.swapaxes(P, 1, 2), np.linalg.inv(cov), atol=1e-10)
    assert np.allclose(np.tril(P, -1), 0.0) and np.allclose(np.triu(L, 1), 0.0)


def test_n_parameters_formula():
    g = GMM.from_parameters(*random_gmm_params(5, 3, seed=0))
    assert g.n_parameters() == 4 + 15 + 5 * 6


# ------------------------------------------------------------ closed forms
def test_one_component_is_sample_mean_and_covariance():
    X = blobs()
    g = GMM(1, reg_covar=1e-4).fit(X)
    np.testing.assert_allclose(g.means_[0], X.mean(axis=0), atol=1e-12)
    expect = np.cov(X.T, bias=True) + 1e-4 * np.eye(3)
    np.testing.assert_allclose(g.covariances_[0], expect, atol=1e-12)
    assert g.weights_[0] == pytest.approx(1.0)


def test_em_never_decreases_likelihood():
    X = blobs(seed=3)
    values = []
    for it in range(1, 12):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            values.append(GMM(4, max_iter=it, tol=0.0, random_state=7).fit(X).lower_bound_)
    assert np.all(np.diff(values) >= -1e-12)


def test_condition_single_gaussian_closed_form():
    w, mu, cov = random_gmm_params(1, 4, seed=8)
    g = GMM.from_parameters(w, mu, cov)
    i, o = np.array([3, 1]), np.array([0, 2])
    x = np.array([0.4, -1.2])
    c = g.condition(i, x)
    S = cov[0]
    gain = S[np.ix_(o, i)] @ np.linalg.inv(S[np.ix_(i, i)])
    np.testing.assert_allclose(c.means_[0], mu[0, o] + gain @ (x - mu[0, i]), atol=1e-10)
    np.testing.assert_allclose(c.covariances_[0],
                               S[np.ix_(o, o)] - gain @ S[np.ix_(i, o)], atol=1e-10)
    assert c.weights_[0] == pytest.approx(1.0)


def test_condition_mixture_weights_and_density():
    """p(y | x) from condition() equals p(x, y) / p(x) from scipy densities."""
    w, mu, cov = random_gmm_params(3, 3, seed=9)
    g = GMM.from_parameters(w, mu, cov)
    i, x = [1], np.array([0.7])
    c = g.condition(i, x)
    marg = np.array([w[k] * multivariate_normal(mu[k, 1], cov[k, 1, 1]).pdf(0.7)
                     for k in range(3)])
    np.testing.assert_allclose(c.weights_, marg / marg.sum(), atol=1e-12)
    Y = np.random.default_rng(0).normal(size=(20, 2))
    joint = np.column_stack([Y[:, 0], np.full(20, 0.7), Y[:, 1]])
    expect = mixture_logpdf(joint, w, mu, cov) - np.log(marg.sum())
    np.testing.assert_allclose(c.score_samples(Y), expect, atol=1e-10)


def test_marginal_matches_scipy():
    w, mu, cov = random_gmm_params(3, 4, seed=10)
    idx = [2, 0]
    m = GMM.from_parameters(w, mu, cov).marginal(idx)
    X = np.random.default_rng(1).normal(size=(30, 2))
    expect = mixture_logpdf(X, w, mu[:, idx], cov[:, idx][:, :, idx])
    np.testing.assert_allclose(m.score_samples(X), expect, atol=1e-10)


def test_sample_moments_and_labels():
    w, mu, cov = random_gmm_params(3, 2, seed=11)
    g = GMM.from_parameters(w, mu, cov, random_state=0)
    X, labels = g.sample(200_000)
    assert X.shape == (200_000, 2) and labels.shape == (200_000,)
    np.testing.assert_allclose(np.bincount(labels, minlength=3) / 200_000, w, atol=5e-3)
    for k in range(3):
        Xk = X[labels == k]
        np.testing.assert_allclose(Xk.mean(axis=0), mu[k], atol=0.05 * np.sqrt(cov[k].max()) + 0.02)
        np.testing.assert_allclose(np.cov(Xk.T), cov[k], rtol=0.05, atol=0.05)
    X2, l2 = g.sample(10, random_state=3)
    X3, l3 = g.sample(10, random_state=3)
    np.testing.assert_array_equal(X2, X3)
    np.testing.assert_array_equal(l2, l3)


# ------------------------------------------------------------ robustness
def test_collapsing_components_stay_finite():
    rng = np.random.default_rng(0)
    X = np.repeat(rng.normal(size=(5, 2)), 20, axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        g = GMM(8, random_state=0, reg_covar=1e-6).fit(X)
    for a in (g.weights_, g.means_, g.covariances_, g.score_samples(X)):
        assert np.all(np.isfinite(a))
    assert g.weights_.sum() == pytest.approx(1.0)


def test_far_away_points_have_finite_responsibilities():
    g = GMM.from_parameters(*random_gmm_params(3, 2, seed=1))
    far = np.array([[1e6, -1e6], [5e3, 2e3]])
    p = g.predict_proba(far)
    assert np.all(np.isfinite(p))
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert np.all(np.isfinite(g.score_samples(far)))


@pytest.mark.parametrize("init", ["kmeans++", "kmeans", "random"])
def test_inits_are_deterministic_and_good(init):
    X = blobs(seed=2)
    a = GMM(4, init=init, random_state=3, n_init=2).fit(X)
    b = GMM(4, init=init, random_state=3, n_init=2).fit(X)
    for name in ("weights_", "means_", "covariances_"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.n_iter_ == b.n_iter_
    sk = GaussianMixture(4, n_init=4, random_state=0).fit(X)
    assert a.score(X) >= sk.score(X) - 0.05


def test_convergence_warning():
    with pytest.warns(ConvergenceWarning):
        g = GMM(3, max_iter=1, tol=0.0, random_state=0).fit(blobs())
    assert not g.converged_ and g.n_iter_ == 1
    assert issubclass(ConvergenceWarning, UserWarning)


def test_inputs_not_modified_and_params_unchanged():
    X = blobs()
    X_copy = X.copy()
    g = GMM(3, random_state=0)
    before = g.get_params()
    g.fit(X)
    g.score_samples(X)
    g.condition([0], X[0, :1])
    np.testing.assert_array_equal(X, X_copy)
    assert g.get_params() == before
    assert "GMM(n_components=3" in repr(g)


def test_sklearn_clone_and_params_round_trip():
    """sklearn.base.clone (which checks that __init__ stores its arguments
    unchanged) gives an unfitted copy that refits to the same model."""
    X = blobs()
    g = GMM(3, n_init=2, max_iter=50, tol=1e-5, reg_covar=1e-5, init="kmeans",
            random_state=4)
    c = clone(g)
    assert c is not g and c.get_params() == g.get_params()
    assert not hasattr(c, "weights_")
    rebuilt = GMM(**g.get_params())
    assert rebuilt.get_params() == g.get_params()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        a, b = g.fit(X), clone(g).fit(X)
    np.testing.assert_array_equal(a.means_, b.means_)
    assert g.set_params(n_components=2) is g and g.n_components == 2
    with pytest.raises(ValueError, match="n_comp"):
        g.set_params(n_comp=2)


def test_from_parameters_renormalises_and_copies():
    w, mu, cov = random_gmm_params(2, 2, seed=0)
    w_in = w * (1 + 5e-9)
    g = GMM.from_parameters(w_in, mu, cov)
    assert g.weights_.sum() == pytest.approx(1.0, abs=1e-15)
    mu[0, 0] = 99.0
    assert g.means_[0, 0] != 99.0


# ------------------------------------------------------------ bad inputs
@pytest.mark.parametrize(
    "X, params, match",
    [
        (np.array([[0.0, np.nan], [1.0, 2.0]]), {}, "X"),
        (np.array([[0.0, np.inf], [1.0, 2.0]]), {}, "X"),
        (np.zeros(10), {}, "X"),
        (np.zeros((0, 2)), {}, "X"),
        (np.zeros((3, 2, 1)), {}, "X"),
        (np.zeros((5, 0)), {}, "X must have at least one column"),
        (np.random.default_rng(0).normal(size=(50, 2)) * 1e160, {}, "X is too large"),
        (np.random.default_rng(0).normal(size=(5, 2)), {"n_components": 0}, "n_components"),
        (np.random.default_rng(0).normal(size=(5, 2)), {"n_components": 6}, "n_components"),
        (np.random.default_rng(0).normal(size=(5, 2)), {"init": "kmeans+"}, "init"),
        (np.random.default_rng(0).normal(size=(5, 2)), {"n_init": 0}, "n_init"),
        (np.random.default_rng(0).normal(size=(5, 2)), {"max_iter": 0}, "max_iter"),
        (np.random.default_rng(0).normal(size=(5, 2)), {"tol": -1.0}, "tol"),
        (np.random.default_rng(0).normal(size=(5, 2)), {"reg_covar": -1e-3}, "reg_covar"),
        (np.random.default_rng(0).normal(size=(5, 2)), {"random_state": -1}, "random_state"),
    ],
)
def test_bad_fit_inputs(X, params, match):
    p = {"n_components": 1} | params
    with pytest.raises(ValueError, match=match):
        GMM(**p).fit(X)


def test_bad_types():
    X = np.random.default_rng(0).normal(size=(5, 2))
    with pytest.raises(TypeError, match="n_components"):
        GMM(2.5).fit(X)
    with pytest.raises(TypeError, match="X"):
        GMM(1).fit(None)


def test_bad_inputs_after_fit():
    X = blobs()
    g = GMM(2, random_state=0).fit(X)
    with pytest.raises(ValueError, match="X"):
        g.score_samples(X[:, :2])
    with pytest.raises(ValueError, match="X"):
        g.predict_proba(np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="in_dims"):
        g.condition([0, 1, 2], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="in_dims"):
        g.condition([5], [0.0])
    with pytest.raises(ValueError, match="x"):
        g.condition([0], [0.0, 1.0])
    with pytest.raises(ValueError, match="idx"):
        g.marginal([0, 0])
    with pytest.raises(ValueError, match="n_samples"):
        g.sample(0)


def test_not_fitted():
    with pytest.raises(NotFittedError):
        GMM(2).score_samples(np.zeros((2, 2)))


@pytest.mark.parametrize(
    "w, mu, cov, match",
    [
        ([0.5, 0.6], np.zeros((2, 2)), np.stack([np.eye(2)] * 2), "weights"),
        ([-0.5, 1.5], np.zeros((2, 2)), np.stack([np.eye(2)] * 2), "weights"),
        ([0.5, 0.5], np.zeros((3, 2)), np.stack([np.eye(2)] * 2), "means"),
        ([0.5, 0.5], np.zeros((2, 2)), np.stack([np.eye(3)] * 2), "covariances"),
        ([0.5, 0.5], np.zeros((2, 2)), np.stack([np.eye(2), -np.eye(2)]), "covariances"),
        ([0.5, 0.5], np.zeros((2, 2)), np.stack([np.eye(2), [[1.0, 0.5], [0.0, 1.0]]]),
         "covariances"),
        ([0.5, np.nan], np.zeros((2, 2)), np.stack([np.eye(2)] * 2), "weights"),
    ],
)
def test_bad_from_parameters(w, mu, cov, match):
    with pytest.raises(ValueError, match=match):
        GMM.from_parameters(w, mu, cov)


def test_cholesky_factors_refuse_nonfinite_matrices():
    from lfdtext.gaussian import cholesky_factors

    bad = np.array([[[np.inf, 0.0], [0.0, 1.0]]])
    with pytest.raises(ValueError, match="covs"):
        cholesky_factors(bad, "covs")
    with pytest.raises(ValueError, match="covs"):
        cholesky_factors(np.array([[[np.nan, 0.0], [0.0, 1.0]]]), "covs")
    L = cholesky_factors(np.array([[[4.0, 2.0], [2.0, 2.0]]]))
    np.testing.assert_allclose(L[0], [[2.0, 0.0], [1.0, 1.0]])
