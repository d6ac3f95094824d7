"""Tests of lfdtext.quantum: quantum responsibilities, QGMM and QGMR.

Oracles: scipy.linalg.expm on small matrices, a closed form for K = 2, an
extended-precision Jacobi eigen-solver for widely spread log-densities, and
the classical GMM/GMR at gamma = 0.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg as sl
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import logsumexp, softmax
from scipy.stats import multivariate_normal

from lfdtext import GMM, GMR, QGMM, QGMR
from lfdtext.base import NotFittedError
from lfdtext.quantum import density_matrices, log_trace_exp, responsibilities

METHODS = ["secular", "eigh"]


def _matrix(d, gamma):
    d = np.asarray(d, dtype=float)
    A = np.full((d.size, d.size), float(gamma))
    np.fill_diagonal(A, d)
    return A


def _expm_oracle(d, gamma):
    d = np.asarray(d, dtype=float)
    E = sl.expm(_matrix(d, gamma) - d.max() * np.eye(d.size))
    return np.diag(E) / np.trace(E), d.max() + np.log(np.trace(E))


def _jacobi_oracle(d, gamma, sweeps=60):
    """Diagonal of exp(A)/tr exp(A) by cyclic Jacobi in extended precision."""
    A = _matrix(np.asarray(d) - np.max(d), gamma).astype(np.longdouble)
    k = A.shape[0]
    V = np.eye(k, dtype=np.longdouble)
    for _ in range(sweeps):
        off = np.sqrt(np.sum(np.triu(A, 1) ** 2))
        if off == 0:
            break
        for p in range(k - 1):
            for q in range(p + 1, k):
                if A[p, q] == 0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2 * A[p, q])
                if theta == 0:
                    t = 1
                elif abs(theta) > 1e150:
                    t = 1 / (2 * theta)
                else:
                    t = np.sign(theta) / (abs(theta) + np.sqrt(theta * theta + 1))
                c = 1 / np.sqrt(t * t + 1)
                s = t * c
                J = np.eye(k, dtype=np.longdouble)
                J[p, p] = J[q, q] = c
                J[p, q], J[q, p] = s, -s
                A = J.T @ A @ J
                V = V @ J
    lam = np.diag(A)
    w = np.exp(lam - lam.max())
    return (V * V) @ w / w.sum()


def _toy_gmm(k=4, d_in=2, d_out=2, seed=0):
    rng = np.random.default_rng(seed)
    d = d_in + d_out
    means = rng.normal(scale=2.0, size=(k, d))
    B = rng.normal(size=(k, d, d))
    covs = B @ np.swapaxes(B, 1, 2) / d + 0.2 * np.eye(d)
    w = rng.uniform(0.5, 1.5, size=k)
    return GMM.from_parameters(w / w.sum(), means, covs, random_state=seed)


# ---------------------------------------------------------------- responsibilities
@pytest.mark.parametrize("method", METHODS)
def test_gamma_zero_is_classical_posterior(method):
    rng = np.random.default_rng(1)
    d = rng.normal(scale=50.0, size=(40, 6))
    np.testing.assert_allclose(responsibilities(d, 0.0, method=method), softmax(d, axis=1),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(log_trace_exp(d, 0.0, method=method), logsumexp(d, axis=1),
                               rtol=1e-13)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("gamma", [1e-6, 0.3, 2.0, 7.0, -1.5])
def test_matches_expm(method, gamma):
    rng = np.random.default_rng(2)
    for k in (1, 2, 3, 5, 8):
        for scale in (1e-3, 0.5, 5.0, 60.0):
            d = rng.normal(scale=scale, size=k) + 17.0
            expect, log_tr = _expm_oracle(d, gamma)
            got = responsibilities(d, gamma, method=method)
            np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12)
            np.testing.assert_allclose(log_trace_exp(d, gamma, method=method), log_tr,
                                       rtol=1e-12)


def test_batch_equals_rows_and_methods_agree():
    rng = np.random.default_rng(3)
    d = rng.normal(scale=20.0, size=(300, 7))
    d[::7, 2] = d[::7, 5]          # exact ties
    d[::11] = 3.0                  # all components equal
    a = responsibilities(d, 2.0, method="secular")
    b = responsibilities(d, 2.0, method="eigh")
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    for i in (0, 7, 11, 50):
        np.testing.assert_allclose(a[i], _expm_oracle(d[i], 2.0)[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a[11], np.full(7, 1 / 7), rtol=0, atol=1e-13)


@pytest.mark.parametrize("spread", [1e2, 1e3, 1e4])
def test_two_components_closed_form_any_spread(spread):
    # exp of [[a, g], [g, b]]: diag/trace = 1/2 +- cos(theta) tanh(r) / 2
    for gamma in (0.5, 2.0):
        a, b = 0.0, -spread
        r = np.hypot((a - b) / 2, gamma)
        cos = (a - b) / (2 * r)
        second = 0.5 * (1 - cos * np.tanh(r))
        # stable form of 1 - cos: sin^2 / (1 + cos), sin = gamma / r
        second_stable = 0.5 * ((gamma / r) ** 2 / (1 + cos))
        for method in METHODS:
            got = responsibilities([a, b], gamma, method=method)
            assert np.all(np.isfinite(got))
            np.testing.assert_allclose(got[1], second_stable, rtol=1e-9)
            np.testing.assert_allclose(got[0], 1 - second, rtol=0, atol=1e-15)


def test_widely_spread_log_densities_match_extended_precision():
    rng = np.random.default_rng(4)
    for k in (3, 5):
        for _ in range(3):
            d = np.sort(rng.uniform(-1e4, 0.0, size=k))
            d[-1] = 0.0
            d[-2] = -rng.uniform(0, 3)        # a close competitor
            d = rng.permutation(d) + 1e4      # shifted: raw exp would overflow
            expect = _jacobi_oracle(d, 2.0).astype(float)
            got = responsibilities(d, 2.0, method="secular")
            assert np.all(np.isfinite(got))
            np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12)
            # the small entries are right relatively too (polynomial tails)
            small = expect < 1e-3
            np.testing.assert_allclose(got[small], expect[small], rtol=1e-9)
            assert np.isfinite(log_trace_exp(d, 2.0))


def test_quantum_tail_is_polynomial_not_exponential():
    # A component Delta nats below the best keeps weight ~ (gamma/Delta)^2,
    # where the classical posterior gives exp(-Delta).
    for delta in (100.0, 1000.0):
        phi = responsibilities([0.0, -delta], 2.0)
        assert phi[1] == pytest.approx((2.0 / delta) ** 2, rel=0.05)
        assert softmax([0.0, -delta])[1] < 1e-40


@pytest.mark.parametrize("method", METHODS)
def test_permutation_and_shift_invariance(method):
    rng = np.random.default_rng(5)
    d = rng.normal(scale=10.0, size=(50, 6))
    perm = rng.permutation(6)
    base = responsibilities(d, 2.0, method=method)
    np.testing.assert_allclose(responsibilities(d[:, perm], 2.0, method=method), base[:, perm],
                               rtol=0, atol=1e-12)
    shift = rng.normal(scale=1e3, size=(50, 1))
    np.testing.assert_allclose(responsibilities(d + shift, 2.0, method=method), base,
                               rtol=0, atol=1e-11)
    np.testing.assert_allclose(log_trace_exp(d + shift, 2.0, method=method),
                               log_trace_exp(d, 2.0, method=method) + shift[:, 0], rtol=1e-12)


def test_density_matrices_trace_one_psd_and_diagonal():
    rng = np.random.default_rng(6)
    d = rng.normal(scale=30.0, size=(100, 5))
    for gamma in (-1.0, 0.0, 0.5, 2.0, 10.0):
        rho = density_matrices(d, gamma)
        np.testing.assert_allclose(np.trace(rho, axis1=1, axis2=2), 1.0, rtol=0, atol=1e-13)
        np.testing.assert_allclose(rho, np.swapaxes(rho, 1, 2), rtol=0, atol=1e-15)
        assert np.linalg.eigvalsh(rho).min() > -1e-14
        np.testing.assert_allclose(np.diagonal(rho, axis1=1, axis2=2),
                                   responsibilities(d, gamma), rtol=0, atol=1e-12)
        np.testing.assert_allclose(rho[3], sl.expm(_matrix(d[3], gamma) - d[3].max() * np.eye(5))
                                   / np.trace(sl.expm(_matrix(d[3], gamma) - d[3].max()
                                                      * np.eye(5))), rtol=0, atol=1e-12)


def test_born_rule_example():
    # The four-state example of Sec. III: u = (1/2, 0, sqrt(3)/2, 0).
    u = np.array([0.5, 0.0, np.sqrt(3) / 2, 0.0])
    Phi = np.outer(u, u)
    assert np.trace(Phi) == pytest.approx(1.0)
    np.testing.assert_allclose(np.diag(Phi), [0.25, 0, 0.75, 0], atol=1e-15)
    assert u @ Phi @ u == pytest.approx(1.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-300, 300), min_size=1, max_size=7),
       st.floats(0.0, 20.0))
def test_property_rows_are_probabilities_matching_eigh(values, gamma):
    d = np.array(values)
    got = responsibilities(d, gamma, method="secular")
    assert np.all(got >= 0) and got.sum() == pytest.approx(1.0, abs=1e-13)
    np.testing.assert_allclose(got, responsibilities(d, gamma, method="eigh"),
                               rtol=0, atol=1e-11)


def test_inputs_not_modified():
    d = np.array([[0.0, -3.0, -3.0, 5.0]])
    keep = d.copy()
    responsibilities(d, 2.0)
    density_matrices(d, 2.0)
    np.testing.assert_array_equal(d, keep)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="log_weighted_densities"):
        responsibilities([[0.0, np.nan]], 2.0)
    with pytest.raises(ValueError, match="log_weighted_densities"):
        responsibilities(np.zeros((2, 2, 2)), 2.0)
    with pytest.raises(ValueError, match="log_weighted_densities"):
        responsibilities([[0.0, np.inf]], 2.0)
    with pytest.raises(TypeError, match="gamma"):
        responsibilities([0.0, 1.0], "2")
    with pytest.raises(ValueError, match="gamma"):
        responsibilities([0.0, 1.0], np.inf)
    with pytest.raises(ValueError, match="method"):
        responsibilities([0.0, 1.0], 2.0, method="fast")
    with pytest.raises(TypeError, match="log_weighted_densities"):
        responsibilities(None, 2.0)


# ---------------------------------------------------------------- QGMM
def test_qgmm_gamma_zero_is_gmm():
    rng = np.random.default_rng(7)
    X = np.vstack([rng.normal(loc=c, size=(80, 2)) for c in ((0, 0), (4, 1), (1, 5))])
    g = GMM(3, random_state=3).fit(X)
    q = QGMM(3, gamma=0.0, random_state=3).fit(X)
    np.testing.assert_allclose(q.means_, g.means_, rtol=0, atol=1e-10)
    np.testing.assert_allclose(q.covariances_, g.covariances_, rtol=0, atol=1e-10)
    np.testing.assert_allclose(q.score_samples(X), g.score_samples(X), rtol=1e-12)
    np.testing.assert_allclose(q.predict_proba(X), g.predict_proba(X), rtol=0, atol=1e-12)
    assert q.monotone_                         # EM never decreases the likelihood
    assert q.log_likelihood_history_.size == q.n_iter_ + 1


def test_qgmm_fits_and_records_history():
    rng = np.random.default_rng(8)
    X = np.vstack([rng.normal(loc=c, scale=0.5, size=(60, 2)) for c in ((0, 0), (4, 1))])
    q = QGMM(2, gamma=2.0, random_state=0, max_iter=200).fit(X)
    assert np.all(np.isfinite(q.log_likelihood_history_))
    assert q.lower_bound_ == pytest.approx(q.log_likelihood_history_[-1])
    assert q.lower_bound_ == pytest.approx(q.score(X), rel=1e-9)
    np.testing.assert_allclose(q.predict_proba(X).sum(axis=1), 1.0, atol=1e-12)
    # the estimators (24)-(26) are the M-step with the quantum responsibilities
    resp = q.predict_proba(X)
    assert q.weights_.sum() == pytest.approx(1.0)
    assert set(q.predict(X)) <= {0, 1}
    assert resp.min() > 0          # polynomial tails: nobody gets exactly zero
    assert q.get_params()["gamma"] == 2.0
    assert "gamma=" not in repr(QGMM(2)) and "gamma=3" in repr(QGMM(2, gamma=3))


def test_qgmm_shares_the_em_bookkeeping_of_gmm():
    # the loop, the stopping rule and the warning are the base class's: with
    # gamma = 0 the two siblings run the same iterations to the same numbers
    from lfdtext.mixture import ConvergenceWarning

    X = np.random.default_rng(21).normal(size=(120, 2))
    X[:60] += 4.0
    with pytest.warns(ConvergenceWarning):
        q = QGMM(3, gamma=0.0, max_iter=2, random_state=5).fit(X)
    with pytest.warns(ConvergenceWarning):
        g = GMM(3, max_iter=2, random_state=5).fit(X)
    assert (q.n_iter_, q.converged_) == (g.n_iter_, g.converged_) == (2, False)
    assert q.log_likelihood_history_.shape == (3,)      # initialisation + 2 iterations
    assert q.lower_bound_ == pytest.approx(g.lower_bound_, rel=1e-12)
    assert q.log_likelihood_history_[-1] == q.lower_bound_
    np.testing.assert_allclose(q.means_, g.means_, rtol=1e-12, atol=1e-12)
    assert not hasattr(q, "_history") and not hasattr(q, "_runs")


def test_qgmm_bad_inputs():
    with pytest.raises(TypeError, match="gamma"):
        QGMM(2, gamma="big").fit(np.zeros((10, 2)) + np.arange(10)[:, None])
    with pytest.raises(NotFittedError):
        QGMM(2).predict_proba(np.zeros((3, 2)))
    q = QGMM(1).fit(np.random.default_rng(0).normal(size=(20, 2)))
    with pytest.raises(ValueError, match="X"):
        q.score_samples(np.zeros((3, 3)))
    # a sibling of GMM, not a subclass that disables what it cannot do
    assert not isinstance(q, GMM)
    for name in ("sample", "condition", "marginal"):
        assert not hasattr(q, name)
    X = np.random.default_rng(1).normal(size=(20, 2))
    with pytest.raises(NotImplementedError, match="not normalised"):
        q.bic(X)
    with pytest.raises(NotImplementedError, match="not normalised"):
        q.aic(X)


# ---------------------------------------------------------------- QGMR
@pytest.mark.parametrize("cov_type", ["phi2", "exact"])
def test_qgmr_gamma_zero_equals_gmr(cov_type):
    gmm = _toy_gmm()
    X = np.random.default_rng(9).normal(scale=3.0, size=(200, 2))
    g = GMR.from_gmm(gmm, [0, 1], [2, 3], cov_type=cov_type)
    q = QGMR.from_gmm(gmm, [0, 1], [2, 3], gamma=0.0, cov_type=cov_type)
    mg, cg = g.predict(X, return_cov=True)
    mq, cq = q.predict(X, return_cov=True)
    np.testing.assert_allclose(mq, mg, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cq, cg, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q.responsibilities(X), g.responsibilities(X), rtol=0, atol=1e-12)
    for x in X[:5]:
        np.testing.assert_allclose(q.predict_one(x), g.predict_one(x), rtol=0, atol=1e-12)


def test_qgmr_prediction_formulas():
    gmm = _toy_gmm(k=5, seed=2)
    q = QGMR.from_gmm(gmm, [0, 1], [2, 3], gamma=2.0)
    X = np.random.default_rng(10).normal(scale=2.0, size=(30, 2))
    # independent construction: weights from the input-marginal QGMM (31)-(33)
    marg = gmm.marginal([0, 1])
    d = np.log(marg.weights_) + np.column_stack([
        multivariate_normal(marg.means_[j], marg.covariances_[j]).logpdf(X) for j in range(5)])
    phi = np.array([_expm_oracle(row, 2.0)[0] for row in d])
    np.testing.assert_allclose(q.responsibilities(X), phi, rtol=0, atol=1e-12)
    S = gmm.covariances_
    mu = gmm.means_
    mean = np.zeros((30, 2))
    cov = np.zeros((30, 2, 2))
    for j in range(5):
        A = S[j][2:, :2] @ np.linalg.inv(S[j][:2, :2])
        m = mu[j, 2:] + (X - mu[j, :2]) @ A.T                          # (29)
        Sc = S[j][2:, 2:] - A @ S[j][:2, 2:]
        mean += phi[:, j:j + 1] * m
        cov += (phi[:, j] ** 2)[:, None, None] * Sc                    # (30)
    mq, cq = q.predict(X, return_cov=True)
    np.testing.assert_allclose(mq, mean, rtol=0, atol=1e-10)
    np.testing.assert_allclose(cq, cov, rtol=0, atol=1e-10)
    for i in range(3):
        a, b = q.predict_one(X[i], return_cov=True)
        np.testing.assert_allclose(a, mean[i], atol=1e-10)
        np.testing.assert_allclose(b, cov[i], atol=1e-10)


def test_qgmr_fit_predict_and_contract():
    x = np.linspace(0, 1, 150)
    y = np.sin(2 * np.pi * x)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = QGMR(5, gamma=0.5, random_state=0, max_iter=300).fit(x, y)
    assert isinstance(model.gmm_, QGMM) and model.gmm_.gamma == 0.5
    pred = model.predict(x)
    assert pred.shape == (150,) and np.all(np.isfinite(pred))
    assert np.corrcoef(pred, y)[0, 1] > 0.9
    assert model.get_params()["gamma"] == 0.5
    assert model.set_params(gamma=1.0) is model and model.gamma == 1.0
    q0 = QGMR.from_gmm(model.gmm_, [0], [1])
    assert q0.gamma == 2.0                      # taken from the argument default


def test_qgmm_training_collapses_at_large_gamma_whatever_the_scaling():
    # Known degenerate behaviour of (24)-(27): with gamma = 2 the components of
    # this small 1-D data set are pulled onto the global mean. Full-covariance
    # log-density differences are affine invariant, so rescaling the data
    # (standardisation) gives the same fit.
    x = np.linspace(0, 1, 150)
    X = np.column_stack([x, np.sin(2 * np.pi * x)])
    fits = []
    for scale in (1.0, 10.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            q = QGMM(5, gamma=2.0, random_state=0, reg_covar=0.0).fit(X * scale)
        fits.append(q.means_ / scale)
    assert np.ptp(fits[0][:, 0]) < 1e-3                 # all means on one point
    np.testing.assert_allclose(fits[0], X.mean(axis=0)[None, :].repeat(5, 0), atol=1e-3)
    np.testing.assert_allclose(fits[0], fits[1], atol=1e-8)


def test_qgmr_bad_inputs():
    gmm = _toy_gmm()
    with pytest.raises(TypeError, match="gmm"):
        QGMR.from_gmm("not a gmm", [0], [1])
    with pytest.raises(TypeError, match="gamma"):
        QGMR.from_gmm(gmm, [0, 1], [2, 3], gamma="2")
    with pytest.raises(ValueError, match="in_dims"):
        QGMR.from_gmm(gmm, [0, 7], [2, 3])
    q = QGMR.from_gmm(gmm, [0, 1], [2, 3])
    with pytest.raises(ValueError, match="X"):
        q.predict(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="X"):
        q.predict([[0.0, np.nan]])
    with pytest.raises(ValueError, match="x"):
        q.predict_one([0.0, 1.0, 2.0])
    with pytest.raises(NotFittedError):
        QGMR(2).predict(np.zeros((2, 1)))
    with pytest.raises(ValueError, match="row counts"):
        QGMR(2).fit(np.zeros((5, 1)), np.zeros((4, 1)))
    X = np.zeros((3, 2))
    keep = X.copy()
    q.predict(X)
    np.testing.assert_array_equal(X, keep)


def test_qgmr_zero_column_inputs_are_rejected():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="Y must have at least one column"):
        QGMR(2).fit(rng.normal(size=(50, 1)), np.zeros((50, 0)))
    with pytest.raises(ValueError, match="X must have at least one column"):
        QGMR(2).fit(np.zeros((50, 0)), rng.normal(size=50))


@pytest.mark.parametrize("offset", [0.0, 1e4, 1e7])
def test_qgmr_exact_covariance_is_accurate_far_from_the_origin(offset):
    """As for GMR: the exact covariance of the quantum-weighted mixture must not
    lose the small spread of the local means (1e-4) to cancellation when the
    outputs sit far from zero."""
    w = np.array([0.3, 0.7])
    shift = np.array([0.0, offset, -offset])
    mu0 = np.array([[0.0, 0.0, 0.0], [1.0, 0.01, 0.02]])
    base = np.diag([1.0, 1e-4, 4e-4])
    base[1, 2] = base[2, 1] = 1e-4
    cov = np.stack([base, 2.0 * base])
    i, o = [0], [1, 2]
    model = QGMR.from_gmm(GMM.from_parameters(w, mu0 + shift, cov), i, o, gamma=2.0,
                          cov_type="exact")
    X = np.array([[-0.3], [0.4], [0.9]])
    _, C = model.predict(X, return_cov=True)
    for n, x in enumerate(X):
        # independent construction at offset 0 (shifting the outputs does not
        # change their covariance): weights (33) by expm, local models (29) by
        # explicit inverses, then the second moment minus the squared mean
        d = np.log(w) + np.array([multivariate_normal(mu0[j, i], cov[j][np.ix_(i, i)]).logpdf(x)
                                  for j in range(2)])
        phi = _expm_oracle(d, 2.0)[0]
        ms, Ss = [], []
        for j in range(2):
            gain = cov[j][np.ix_(o, i)] @ np.linalg.inv(cov[j][np.ix_(i, i)])
            ms.append(mu0[j, o] + gain @ (x - mu0[j, i]))
            Ss.append(cov[j][np.ix_(o, o)] - gain @ cov[j][np.ix_(i, o)])
        mean = sum(phi[j] * ms[j] for j in range(2))
        exact = sum(phi[j] * (Ss[j] + np.outer(ms[j], ms[j])) for j in range(2))
        exact = exact - np.outer(mean, mean)
        np.testing.assert_allclose(C[n], exact, rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(model.predict_one(x, return_cov=True)[1], exact,
                                   rtol=1e-6, atol=1e-12)


# ---------------------------------------------------------------- fast paths
def _hard_rows(rng, n, k):
    """Rows mixing wide spreads, clusters of close poles and exact ties."""
    d = rng.normal(scale=rng.choice([1e-3, 0.5, 5.0, 60.0, 1e3], size=(n, 1)), size=(n, k))
    if k > 1:
        d[::5, 1] = d[::5, 0]                               # exact ties
        c = d[1::5, : k // 2]                               # clusters of close poles
        d[1::5, : k // 2] = d[1::5, :1] + 1e-9 * rng.normal(size=c.shape)
        d[2::5] = np.sort(d[2::5], axis=1) * np.linspace(1, 40, k)   # widening gaps
    return d + rng.normal(scale=1e3, size=(n, 1))            # arbitrary row shifts


@pytest.fixture(params=["compiled", "numpy"])
def engine(request, monkeypatch):
    """Run a test with the compiled secular kernel and with the numpy paths."""
    from lfdtext.quantum import _kernel, _solvers

    if request.param == "compiled":
        if _kernel.kernel() is None:
            pytest.skip("numba is not installed")
    else:
        monkeypatch.setattr(_solvers, "_USE_KERNEL", False)
    return request.param


@pytest.mark.parametrize("gamma", [1e-6, 0.3, 2.0, 7.0])
@pytest.mark.parametrize("k", [2, 7, 20, 30])
def test_batched_secular_path_matches_eigh_on_hard_rows(gamma, k, engine):
    rng = np.random.default_rng(11 + k)
    d = _hard_rows(rng, 400, k)
    got = responsibilities(d, gamma, method="secular")
    np.testing.assert_allclose(got, responsibilities(d, gamma, method="eigh"), rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.sum(axis=1), 1.0, rtol=0, atol=1e-13)
    np.testing.assert_allclose(log_trace_exp(d, gamma, method="secular"),
                               log_trace_exp(d, gamma, method="eigh"), rtol=1e-12)


def test_batched_secular_path_in_blocks_equals_row_by_row(monkeypatch):
    import lfdtext.quantum._secular as quantum
    from lfdtext.quantum import _solvers

    monkeypatch.setattr(_solvers, "_USE_KERNEL", False)   # the numpy path's blocks

    rng = np.random.default_rng(12)
    d = rng.normal(scale=30.0, size=(quantum._FAST_BLOCK + 317, 6))
    whole = responsibilities(d, 2.0, method="secular")
    for i in (0, quantum._FAST_BLOCK - 1, quantum._FAST_BLOCK, d.shape[0] - 1):
        np.testing.assert_allclose(whole[i], _expm_oracle(d[i], 2.0)[0], rtol=0, atol=1e-12)


def test_batched_secular_path_falls_back_to_the_safe_solver(monkeypatch):
    # With no iteration allowed and a zero acceptance tolerance every root
    # fails the final check: the rows must come from the safeguarded solver.
    import lfdtext.quantum._secular as quantum
    from lfdtext.quantum import _solvers

    monkeypatch.setattr(_solvers, "_USE_KERNEL", False)   # the numpy fast path
    rng = np.random.default_rng(13)
    d = _hard_rows(rng, 60, 6)
    expect = responsibilities(d, 2.0, method="eigh")
    calls = []
    safe = quantum._secular_responsibilities

    def counting(s, gamma):
        calls.append(s.shape[0])
        return safe(s, gamma)

    monkeypatch.setattr(quantum, "_secular_responsibilities", counting)
    monkeypatch.setattr(quantum, "_FAST_MAX_ITER", 1)
    monkeypatch.setattr(quantum, "_FAST_ACCEPT", 0.0)
    got = responsibilities(d, 2.0, method="secular")
    assert sum(calls) > 0
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12)


def test_one_point_weights_match_eigh():
    from lfdtext.quantum._solvers import _eigh_responsibilities, _one_point_weights

    rng = np.random.default_rng(14)
    for k in (1, 2, 5, 20):
        for row in _hard_rows(rng, 30, k):
            for gamma in (1e-6, 2.0, 7.0):
                expect = _eigh_responsibilities((row - row.max())[None], gamma)[0][0]
                np.testing.assert_allclose(_one_point_weights(row, gamma), expect,
                                           rtol=0, atol=1e-12)
    assert _one_point_weights(np.zeros(3), -1.0) is None       # eigh handles gamma < 0


@pytest.mark.parametrize("cov_type", ["phi2", "exact"])
def test_qgmr_batch_and_one_point_predictions_agree(cov_type):
    gmm = _toy_gmm(k=6, seed=3)
    q = QGMR.from_gmm(gmm, [0, 1], [2, 3], gamma=2.0, cov_type=cov_type)
    X = np.random.default_rng(15).normal(scale=3.0, size=(40, 2))
    mean, cov = q.predict(X, return_cov=True)
    phi = q.responsibilities(X)
    # the mixture moments with the quantum weights, from the local models
    A, b = q.local_models_
    M = np.einsum("koi,ni->kno", A, X) + b[:, None, :]
    np.testing.assert_allclose(mean, np.einsum("nk,kno->no", phi, M), rtol=0, atol=1e-12)
    S = q.conditional_covariances_
    if cov_type == "exact":
        C = M - mean[None]
        expect = np.einsum("nk,kop->nop", phi, S) + np.einsum("nk,kno,knp->nop", phi, C, C)
    else:
        expect = np.einsum("nk,kop->nop", phi ** 2, S)
    np.testing.assert_allclose(cov, expect, rtol=0, atol=1e-12)
    for i in range(0, 40, 7):
        m1, c1 = q.predict_one(X[i], return_cov=True)
        np.testing.assert_allclose(m1, mean[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(c1, cov[i], rtol=0, atol=1e-12)


def test_batch_path_with_top_poles_tied_to_round_off():
    """A row met in QGMM training (two identical components on top, the rest
    up to 4.6e5 nats below): the batched secular path must not return NaN."""
    import scipy.linalg

    from lfdtext.quantum import responsibilities

    d = np.array([1.4448446666070192e+01, -1.7638659450835064e+04, -1.3677083264311077e+04,
                  -2.7085027889166202e+04, -9.5416557693723880e+03, 8.3327766402492216e+00,
                  -5.5741135899523644e+04, -7.2704847221357722e+03, -4.9577171685851543e+04,
                  -1.9388428973151003e+04, -9.4370017348272756e+02, -1.9206121517221090e+04,
                  -2.9142282441467574e+04, -4.1012391866543949e+03, -2.0901268891126590e+04,
                  -1.9603980250944111e+04, 1.4448446666070190e+01, -1.1198739475289660e+04,
                  -4.5937293740574858e+05, 1.2253504011846825e+01])
    A = np.diag(d - d.max() - 2.0) + 2.0
    E = np.diag(scipy.linalg.expm(A))
    expected = E / E.sum()
    for rows in (1, 40):
        got = responsibilities(np.tile(d, (rows, 1)), 2.0, method="secular")
        assert np.all(np.isfinite(got))
        # a tie this close is ill-conditioned for every method: batched eigh
        # differs from expm by 5e-12 here, so the bound is 1e-11
        np.testing.assert_allclose(got, np.tile(expected, (rows, 1)), rtol=0, atol=1e-11)


# ---------------------------------------------------------------- compiled kernel
def _needs_kernel():
    from lfdtext.quantum import _kernel

    if _kernel.kernel() is None:
        pytest.skip("numba is not installed")
    return _kernel


@pytest.mark.parametrize("k", [1, 2, 5, 20, 30])
def test_compiled_kernel_matches_expm_row_by_row(k):
    """Every row of a batch, and the same row alone, against scipy.linalg.expm."""
    _needs_kernel()
    rng = np.random.default_rng(20 + k)
    d = _hard_rows(rng, 60, k)
    for gamma in (0.3, 2.0, 7.0):
        got = responsibilities(d, gamma, method="secular")
        # (expm's own error in log tr reaches 1e-11 at gamma = 7, K = 20: the
        # log trace is checked against the eigh reference, as above)
        np.testing.assert_allclose(log_trace_exp(d, gamma, method="secular"),
                                   log_trace_exp(d, gamma, method="eigh"), rtol=1e-12)
        for i in range(d.shape[0]):
            expect = _expm_oracle(d[i], gamma)[0]
            np.testing.assert_allclose(got[i], expect, rtol=0, atol=1e-12)
            # one row alone gives the same bits as inside the batch
            one = responsibilities(d[i:i + 1], gamma, method="secular")[0]
            assert np.array_equal(one, got[i])


def test_compiled_kernel_on_mixture_rows_with_many_close_poles():
    """Rows of a 30-component overlapping mixture (many poles within 37 nats)."""
    _needs_kernel()
    gmm = _toy_gmm(k=30, d_in=2, d_out=2, seed=5)
    X = gmm.sample(300)[0][:, :2]
    q = QGMR.from_gmm(gmm, [0, 1], [2, 3], gamma=2.0)
    d = q._log_densities(X)
    assert np.median((d > -37.0).sum(axis=1)) >= 10
    got = q.responsibilities(X)
    for i in range(0, 300, 3):
        np.testing.assert_allclose(got[i], _expm_oracle(d[i], 2.0)[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(q.predict_one(X[i]), q.predict(X[i:i + 1])[0],
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("k, d_half", [(5, 2), (5, 7), (20, 2), (20, 7)])
def test_compiled_kernel_on_overlapping_mixtures(k, d_half):
    """Rows of strongly overlapping mixtures with random full covariances, the
    case of the rational approximation (many weighty eigenvalues, poles in
    random order): every row against scipy.linalg.expm, and alone as in the
    batch. The rows must really have several weighty eigenvalues."""
    _needs_kernel()
    rng = np.random.default_rng(40 + k + d_half)
    d = 2 * d_half
    B = rng.normal(size=(k, d, d))
    gmm = GMM.from_parameters(rng.dirichlet(np.full(k, 5.0)), 1.5 * rng.normal(size=(k, d)),
                              B @ np.swapaxes(B, 1, 2) / d + 0.1 * np.eye(d), random_state=0)
    X = gmm.sample(200)[0][:, :d_half]
    q = QGMR.from_gmm(gmm, range(d_half), range(d_half, d), gamma=2.0)
    s = q._log_densities(X)
    lam = np.linalg.eigvalsh(np.full((len(s), k, k), 2.0)
                             + np.einsum("ni,ij->nij", s - 2.0, np.eye(k)))
    assert np.median((lam > lam[:, -1:] - 37.0).sum(axis=1)) >= 3
    got = responsibilities(s, 2.0, method="secular")
    np.testing.assert_allclose(q.responsibilities(X), got, rtol=0, atol=1e-15)
    for i in range(0, len(X), 2):
        expect, log_tr = _expm_oracle(s[i], 2.0)
        np.testing.assert_allclose(got[i], expect, rtol=0, atol=1e-12)
        np.testing.assert_allclose(log_trace_exp(s[i:i + 1], 2.0, method="secular"), log_tr,
                                   rtol=1e-12)
        assert np.array_equal(responsibilities(s[i:i + 1], 2.0, method="secular")[0], got[i])


def test_compiled_kernel_rows_give_the_same_bits_at_any_position():
    """The kernel runs rows of the rational-approximation path in lockstep
    blocks: a row must give the same bits wherever it falls in a batch (full
    block, last partial block, between rows of the other paths) and alone,
    and every row must still match scipy.linalg.expm."""
    kernel = _needs_kernel()
    rng = np.random.default_rng(45)
    k = 5
    B = rng.normal(size=(k, 4, 4))
    gmm = GMM.from_parameters(rng.dirichlet(np.full(k, 5.0)), 1.5 * rng.normal(size=(k, 4)),
                              B @ np.swapaxes(B, 1, 2) / 4 + 0.1 * np.eye(4), random_state=0)
    X = gmm.sample(5 * kernel._LANES + 7)[0][:, :2]
    q = QGMR.from_gmm(gmm, [0, 1], [2, 3], gamma=2.0)
    d = np.vstack([q._log_densities(X), _hard_rows(rng, 40, k),
                   rng.normal(scale=40.0, size=(30, k))])          # separated rows
    ref = responsibilities(d, 2.0, method="secular")
    for seed in range(3):
        perm = np.random.default_rng(seed).permutation(d.shape[0])
        assert np.array_equal(responsibilities(d[perm], 2.0, method="secular"), ref[perm])
    for n in (1, 3, kernel._LANES - 1, kernel._LANES + 1):     # smaller blocks
        assert np.array_equal(responsibilities(d[:n], 2.0, method="secular"), ref[:n])
    for i in range(0, d.shape[0], 3):
        np.testing.assert_allclose(ref[i], _expm_oracle(d[i], 2.0)[0], rtol=0, atol=1e-12)
    # a long batch, the paths interleaved at random (every queue fills and
    # carries rows over), against the batched eigh reference on every row
    long = np.vstack([q._log_densities(gmm.sample(3000)[0][:, :2]),
                      rng.normal(scale=40.0, size=(1000, k))])
    long = long[rng.permutation(long.shape[0])]
    np.testing.assert_allclose(responsibilities(long, 2.0, method="secular"),
                               responsibilities(long, 2.0, method="eigh"), rtol=0, atol=1e-12)


def test_compiled_kernel_flags_rows_that_are_not_finite():
    """A NaN pole makes the kernel flag its row (for the numpy solver), and
    only that row."""
    kernel = _needs_kernel()
    rng = np.random.default_rng(23)
    s = np.vstack([rng.normal(size=(3, 6)), np.full((1, 6), -0.5)])
    s[1, 3] = np.nan
    s[3, :2] = 0.0                                 # an overlapping row, for the other path
    s[2, 0] = np.nan
    s -= np.nanmax(s, axis=1, keepdims=True)
    resp, lt, bad = kernel.responsibilities(s, 2.0)
    assert bad.tolist() == [False, True, True, False]
    for i in (0, 3):
        np.testing.assert_allclose(resp[i], _expm_oracle(s[i], 2.0)[0], rtol=0, atol=1e-12)


def test_compiled_kernel_is_deterministic():
    _needs_kernel()
    d = _hard_rows(np.random.default_rng(21), 500, 12)
    a = responsibilities(d, 2.0, method="secular")
    b = responsibilities(d.copy(), 2.0, method="secular")
    assert np.array_equal(a, b)


def test_compiled_kernel_flags_go_to_the_safe_solver(monkeypatch):
    """Rows the kernel flags as unconverged are recomputed by the numpy safe solver."""
    kernel = _needs_kernel()
    from lfdtext.quantum import _secular

    d = _hard_rows(np.random.default_rng(22), 40, 6)
    real = kernel.responsibilities

    def flag_half(s, gamma):
        resp, lt, bad = real(s, gamma)
        resp[::2] = np.nan             # garbage that must not survive
        bad[::2] = True
        return resp, lt, bad

    calls = []
    safe = _secular._secular_responsibilities

    def counting(s, gamma):
        calls.append(s.shape[0])
        return safe(s, gamma)

    monkeypatch.setattr(kernel, "responsibilities", flag_half)
    monkeypatch.setattr(_secular, "_secular_responsibilities", counting)
    got = responsibilities(d, 2.0, method="secular")
    assert calls == [20]
    np.testing.assert_allclose(got, responsibilities(d, 2.0, method="eigh"), rtol=0, atol=1e-12)


def test_compiled_kernel_without_a_writable_cache_directory(monkeypatch):
    """If numba cannot cache (read-only package and user cache), it compiles in memory."""
    _needs_kernel()
    import numba

    from lfdtext.quantum import _kernel

    real = numba.njit
    asked = []

    def njit(*args, **kwargs):
        asked.append(kwargs.get("cache"))
        if kwargs.get("cache"):
            raise RuntimeError("cannot cache function '_rows': no locator available")
        return real(*args, **kwargs)

    monkeypatch.setattr(numba, "njit", njit)
    fn = _kernel._compile()
    assert asked[0] is True and not any(asked[1:])
    d = _hard_rows(np.random.default_rng(23), 10, 5)
    s = np.ascontiguousarray(d - d.max(axis=1, keepdims=True))
    resp, lt, st = np.empty_like(s), np.empty(10), np.empty(10, np.int8)
    fn(s, 2.0, resp, lt, st)
    assert not st.any()
    for i in range(10):
        np.testing.assert_allclose(resp[i], _expm_oracle(d[i], 2.0)[0], rtol=0, atol=1e-12)


def test_everything_works_without_numba(monkeypatch):
    """Without numba installed the numpy solvers give the same answers."""
    import sys

    from lfdtext.quantum import _kernel

    monkeypatch.setitem(sys.modules, "numba", None)      # import numba -> ImportError
    monkeypatch.setattr(_kernel, "_TRIED", False)
    monkeypatch.setattr(_kernel, "_COMPILED", None)
    assert _kernel.kernel() is None
    d = _hard_rows(np.random.default_rng(24), 30, 7)
    got = responsibilities(d, 2.0)
    for i in range(30):
        np.testing.assert_allclose(got[i], _expm_oracle(d[i], 2.0)[0], rtol=0, atol=1e-12)
    q = QGMR.from_gmm(_toy_gmm(k=5, seed=6), [0, 1], [2, 3], gamma=2.0)
    x = np.array([0.3, -0.2])
    np.testing.assert_allclose(q.predict_one(x), q.predict(x[None])[0], rtol=0, atol=1e-12)


def test_rational_approximation_of_exp_on_the_negative_axis():
    """The stored poles and weights behind the compiled kernel's many-eigenvalue
    rows: _R0 + sum_m 2 Re(w_m / (z_m - x)) against numpy's exp on a fine grid
    of (-inf, 0] (and just above 0), so the constants are checked, not trusted."""
    from lfdtext.quantum import _kernel

    zr, zi, wr, wi = _kernel._NODES
    assert zr.shape == (7,) and np.all(zi > 0.0)
    z, w = zr + 1j * zi, wr + 1j * wi
    x = -np.concatenate([np.linspace(-1e-4, 1.0, 20001), np.linspace(1.0, 60.0, 200001),
                         np.logspace(0, 12, 20001), [np.inf]])
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = w[None, :] / (z[None, :] - x[:, None])
    terms[~np.isfinite(x)] = 0.0
    approx = _kernel._R0 + 2.0 * np.real(terms.sum(axis=1))
    np.testing.assert_allclose(approx, np.exp(x), rtol=0, atol=5e-14)
    # the approximation is not trivially exact: its error is of the stated size
    assert np.abs(approx - np.exp(x)).max() > 1e-14


@pytest.mark.parametrize("k", [2, 5, 20, 30])
def test_contour_diagonal_matches_expm(k):
    """The contour integral of the resolvent (Sherman-Morrison diagonal), run
    as plain Python, against scipy.linalg.expm, with the shift at the top
    eigenvalue and 1e-3, 0.5 and 0.6 nat above it, one shift per lane of a
    block (the result must not depend on the shift; the kernel takes an upper
    bound within 0.5 nat)."""
    from lfdtext.quantum import _kernel

    rng = np.random.default_rng(30 + k)
    for scale in (0.5, 3.0, 20.0):
        d = np.sort(rng.normal(scale=scale, size=k))
        for gamma in (0.3, 2.0):
            A = np.full((k, k), gamma) + np.diag(d - gamma)
            lam = np.linalg.eigvalsh(A)[-1]
            E = sl.expm(A - lam * np.eye(k))
            shifts = lam + np.array([0.0, 1e-3, 0.5, 0.6])
            m, lanes = _kernel._NODES[0].size, shifts.size
            # one lane per shift: poles p = d (the kernel's frame: A = diag(p -
            # gamma) + gamma 1 1^T) relative to shift + gamma
            e = d[:, None] - (shifts + gamma)[None, :]
            work = [np.empty((m, k, lanes)), np.empty((m, k, lanes)), np.empty((m, lanes)),
                    np.empty((m, lanes)), np.empty(lanes), np.empty(lanes)]
            acc, tr = np.empty((k, lanes)), np.empty(lanes)
            _kernel._contour_lanes(lanes, e, k, gamma, *_kernel._NODES, *work, acc, tr)
            for j, shift in enumerate(shifts):
                np.testing.assert_allclose(acc[:, j] / tr[j], np.diag(E) / np.trace(E),
                                           rtol=0, atol=1e-12)
                np.testing.assert_allclose(np.log(tr[j]) + shift, np.log(np.trace(E)) + lam,
                                           rtol=1e-12)
