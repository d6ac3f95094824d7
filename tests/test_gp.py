"""Tests of lfdtext.gp: GPR against scikit-learn, MultiTaskGP against dense Kronecker algebra."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from lfdtext import GPR, MultiTaskGP, nmse
from lfdtext.base import NotFittedError
from lfdtext.datasets import load_sarcos
from lfdtext.gp import (
    CholeskyError,
    gpr_neg_log_marginal_likelihood,
    jittered_cholesky,
    multitask_neg_log_marginal_likelihood,
)
from lfdtext.gp.multitask import _unpack_multitask
from lfdtext.kernels import se_ard, squared_distances


def _data(n=40, p=3, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, p))
    f1 = np.sin(2 * X[:, 0]) + 0.5 * X[:, 1]
    f2 = np.cos(X[:, 1]) * X[:, 2]
    Y = np.column_stack([f1, -0.8 * f1 + 0.3 * f2, f2]) + 0.05 * rng.normal(size=(n, 3))
    return X, Y


def _central_diff(f, x, h=1e-5):
    g = np.empty_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        g[i] = (f(x + e) - f(x - e)) / (2 * h)
    return g


# --------------------------------------------------------------------------- kernel
def test_se_ard_matches_explicit_loop():
    rng = np.random.default_rng(1)
    A, B = rng.normal(size=(5, 3)), rng.normal(size=(4, 3))
    ls = np.array([0.5, 1.0, 2.0])
    K = se_ard(A, B, ls, 2.5)
    for i in range(5):
        for j in range(4):
            r2 = np.sum(((A[i] - B[j]) / ls) ** 2)
            assert K[i, j] == pytest.approx(2.5 * np.exp(-0.5 * r2), rel=1e-12)
    assert np.all(squared_distances(A, A)[np.diag_indices(5)] >= 0)


# --------------------------------------------------------------------------- GPR vs sklearn
def test_gpr_fixed_hyperparameters_match_sklearn():
    X, Y = _data()
    y = Y[:, 0]
    Xt = np.random.default_rng(5).normal(size=(30, 3))
    ls, sf2, sn2 = np.array([0.7, 1.3, 2.0]), 1.7, 0.03
    ours = GPR(length_scale=ls, signal_variance=sf2, noise_variance=sn2,
               optimize=False, normalize=False).fit(X, y)
    ref = GaussianProcessRegressor(
        ConstantKernel(sf2, "fixed") * RBF(ls, "fixed"), alpha=sn2, optimizer=None,
        normalize_y=False).fit(X, y)
    m1, s1 = ours.predict(Xt, return_std=True)
    m2, s2 = ref.predict(Xt, return_std=True)
    np.testing.assert_allclose(m1, m2, atol=1e-8, rtol=0)
    np.testing.assert_allclose(s1, s2, atol=1e-8, rtol=0)
    assert ours.log_marginal_likelihood_ == pytest.approx(ref.log_marginal_likelihood_value_,
                                                          abs=1e-8)


def test_gpr_normalized_matches_sklearn_on_standardised_inputs():
    X, Y = _data(seed=2)
    X = X * np.array([3.0, 0.2, 10.0]) + 5.0
    y = 40.0 * Y[:, 1] + 7.0
    Xt = X[:10] + 0.1
    mu, sd = X.mean(0), X.std(0)
    ls, sf2, sn2 = np.array([0.9, 1.1, 1.5]), 1.2, 0.05
    ours = GPR(length_scale=ls, signal_variance=sf2, noise_variance=sn2,
               optimize=False, normalize=True).fit(X, y)
    ref = GaussianProcessRegressor(
        ConstantKernel(sf2, "fixed") * RBF(ls, "fixed"), alpha=sn2, optimizer=None,
        normalize_y=True).fit((X - mu) / sd, y)
    m1, s1 = ours.predict(Xt, return_std=True)
    m2, s2 = ref.predict((Xt - mu) / sd, return_std=True)
    np.testing.assert_allclose(m1, m2, atol=1e-8 * np.abs(y).max(), rtol=0)
    np.testing.assert_allclose(s1, s2, atol=1e-8 * np.abs(y).max(), rtol=0)


@pytest.mark.filterwarnings("ignore:The optimal value found")
def test_gpr_optimised_likelihood_no_worse_than_sklearn():
    X, Y = _data(n=50, seed=3)
    y = Y[:, 0]
    b = (1e-5, 1e5)
    ours = GPR(length_scale=1.0, signal_variance=1.0, noise_variance=1.0, n_init=4,
               normalize=False, length_scale_bounds=b, signal_variance_bounds=b,
               noise_variance_bounds=b, random_state=0).fit(X, y)
    ref = GaussianProcessRegressor(
        ConstantKernel(1.0, b) * RBF(np.ones(3), b) + WhiteKernel(1.0, b),
        n_restarts_optimizer=3, normalize_y=False, random_state=0).fit(X, y)
    assert ours.log_marginal_likelihood_ >= ref.log_marginal_likelihood_value_ - 1e-6
    # the learned model also predicts like sklearn's (same optimum)
    Xt = np.random.default_rng(0).normal(size=(20, 3))
    np.testing.assert_allclose(ours.predict(Xt), ref.predict(Xt), atol=1e-3)


def _sklearn_random_starts_data():
    """The data of scikit-learn's own ``test_random_starts``."""
    rng = np.random.RandomState(0)
    X = rng.randn(25, 2) * 2 - 1
    y = np.sin(X).sum(axis=1) + np.sin(3 * X).sum(axis=1) + rng.normal(scale=0.1, size=25)
    return X, y


@pytest.mark.filterwarnings("ignore:The optimal value found")
def test_gpr_restarts_do_as_well_as_sklearn_restarts():
    # scikit-learn's test_random_starts problem and bounds, 4 restarts, seeds 0-9:
    # the best log marginal likelihood found, averaged over the seeds, is at
    # least scikit-learn's (restarts near the start found the best optimum in
    # 1 of 10 seeds and averaged 3 below scikit-learn)
    X, y = _sklearn_random_starts_data()
    kernel = (ConstantKernel(1.0, (1e-2, 1e2)) * RBF([1.0, 1.0], [(1e-4, 1e2)] * 2)
              + WhiteKernel(1e-5, (1e-5, 1e1)))
    ours, ref = [], []
    for seed in range(10):
        m = GPR(length_scale=[1.0, 1.0], signal_variance=1.0, noise_variance=1e-5, n_init=5,
                normalize=False, length_scale_bounds=(1e-4, 1e2),
                signal_variance_bounds=(1e-2, 1e2), noise_variance_bounds=(1e-5, 1e1),
                random_state=seed).fit(X, y)
        ours.append(float(m.log_marginal_likelihood_))
        gp = GaussianProcessRegressor(kernel, n_restarts_optimizer=4, random_state=seed).fit(X, y)
        ref.append(gp.log_marginal_likelihood_value_)
        # our optimum, scored by scikit-learn's likelihood, is the one we report
        theta = np.log(np.concatenate([[m.signal_variance_], m.length_scale_,
                                       [m.noise_variance_]]))
        assert gp.log_marginal_likelihood(theta) == pytest.approx(ours[-1], abs=1e-6)
    assert np.mean(ours) >= np.mean(ref) - 0.5
    assert max(ours) >= max(ref) - 1e-3                 # the best optimum is found


def test_gpr_restart_starts_are_drawn_inside_the_bounds():
    from lfdtext.gp._common import _restart_starts
    lo, hi = np.log([1e-2, 1e-3, 1e-6]), np.log([1e3, 1e3, 10.0])
    theta0 = np.zeros(3)
    starts = _restart_starts(theta0, lo, hi, 2001, np.random.default_rng(0))
    assert len(starts) == 2001 and starts[0] is theta0
    S = np.array(starts[1:])
    assert np.all(S >= lo) and np.all(S <= hi)
    # uniform in log space: mean and spread of a uniform on [lo, hi]
    assert np.all(np.abs(S.mean(0) - (lo + hi) / 2) < 0.05 * (hi - lo))
    np.testing.assert_allclose(S.std(0), (hi - lo) / np.sqrt(12), rtol=0.05)
    # unbounded coordinates keep the start
    lo2, hi2 = np.array([-1.0, -np.inf]), np.array([1.0, np.inf])
    S2 = np.array(_restart_starts(np.array([0.0, 0.7]), lo2, hi2, 6, np.random.default_rng(1)))
    np.testing.assert_array_equal(S2[:, 1], 0.7)
    assert len(set(S2[:, 0])) == 6


@pytest.mark.filterwarnings("ignore:The optimal value found")
@pytest.mark.parametrize("joint", [0, 1, 6])
def test_gpr_reaches_sklearn_likelihood_on_sarcos_from_the_same_start(joint):
    # scikit-learn's default problem (start s^2 = 1, l = 1, sigma_n^2 = 0.1,
    # box [1e-5, 1e5], one L-BFGS-B start, standardised data) posed to both;
    # our optimum is scored by scikit-learn's own likelihood. (On these draws
    # GPR's own start l = sqrt(p) ends lower on joints 1 and 7, and its box
    # l <= 1e3 costs 0.01 on joint 2: the test needs the same problem.)
    X, Y = load_sarcos()
    idx = np.random.default_rng(joint).choice(len(X), 150, replace=False)
    X, y = X[idx], Y[idx, joint]
    Xs = (X - X.mean(0)) / X.std(0)
    b = (1e-5, 1e5)
    ours = GPR(length_scale=1.0, signal_variance=1.0, noise_variance=0.1, n_init=1,
               length_scale_bounds=b, signal_variance_bounds=b, noise_variance_bounds=b,
               random_state=0).fit(X, y)
    ref = GaussianProcessRegressor(
        ConstantKernel(1.0, b) * RBF(np.ones(X.shape[1]), b) + WhiteKernel(0.1, b),
        normalize_y=True, random_state=0).fit(Xs, y)
    theta = np.log(np.concatenate([[ours.signal_variance_], ours.length_scale_,
                                   [ours.noise_variance_]]))
    lml_ours = ref.log_marginal_likelihood(theta)
    assert ours.log_marginal_likelihood_ == pytest.approx(lml_ours, abs=1e-8)
    assert lml_ours >= ref.log_marginal_likelihood_value_ - 1e-3


def test_gpr_two_dimensional_target_is_independent_fits():
    X, Y = _data(n=30, seed=4)
    both = GPR(n_init=1, random_state=0).fit(X, Y[:, :2])
    one = GPR(n_init=1, random_state=0).fit(X, Y[:, 1])
    assert both.predict(X).shape == (30, 2)
    np.testing.assert_allclose(both.predict(X[:5])[:, 1], one.predict(X[:5]), atol=1e-10)
    np.testing.assert_allclose(both.length_scale_[1], one.length_scale_)
    assert both.length_scale_.shape == (2, 3) and np.ndim(one.signal_variance_) == 0


def test_gpr_interpolates_a_smooth_function():
    rng = np.random.default_rng(6)
    X = rng.uniform(-3, 3, size=(60, 1))
    y = np.sin(X[:, 0])
    g = GPR(random_state=0).fit(X, y)
    Xt = np.linspace(-2.5, 2.5, 50)[:, None]
    assert np.max(np.abs(g.predict(Xt) - np.sin(Xt[:, 0]))) < 1e-2
    assert g.noise_variance_ < 1e-3


# --------------------------------------------------------------------------- gradients
def test_gpr_gradient_matches_finite_differences():
    X, Y = _data(n=25, seed=7)
    theta = np.array([0.1, -0.3, 0.5, 0.2, np.log(0.05)])
    f = lambda t: gpr_neg_log_marginal_likelihood(t, X, Y[:, 0])[0]
    _, g = gpr_neg_log_marginal_likelihood(theta, X, Y[:, 0])
    np.testing.assert_allclose(g, _central_diff(f, theta), rtol=1e-5, atol=1e-6)


def test_multitask_gradient_matches_finite_differences():
    X, Y = _data(n=25, seed=8)
    rng = np.random.default_rng(0)
    theta = rng.normal(scale=0.5, size=3 + 6 + 3)
    f = lambda t: multitask_neg_log_marginal_likelihood(t, X, Y)[0]
    _, g = multitask_neg_log_marginal_likelihood(theta, X, Y)
    np.testing.assert_allclose(g, _central_diff(f, theta), rtol=1e-5, atol=1e-6)


# --------------------------------------------------------------------------- multi-task vs dense
def test_multitask_matches_dense_kronecker(like_dense):
    X, Y = _data(n=30, seed=9)
    Xt = np.random.default_rng(1).normal(size=(15, 3))
    ls = np.array([0.8, 1.4, 1.1])
    A = np.array([[1.0, 0.0, 0.0], [-0.7, 0.5, 0.0], [0.2, 0.3, 0.6]])
    Kf = A @ A.T
    noise = np.array([0.01, 0.05, 0.002])
    mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                     optimize=False, normalize=False).fit(X, Y)
    like_dense(mt, X, Y, Xt, ls, Kf, noise, atol=1e-8, lml_atol=1e-8)


def test_multitask_objective_matches_dense_likelihood(dense_multitask):
    X, Y = _data(n=20, seed=10)
    theta = np.random.default_rng(2).normal(scale=0.4, size=3 + 6 + 3)
    ls, Lf, noise = _unpack_multitask(theta, 3, 3)
    _, _, lml, _ = dense_multitask(X, Y, X[:2], ls, Lf @ Lf.T, noise)
    value, _ = multitask_neg_log_marginal_likelihood(theta, X, Y)
    assert value == pytest.approx(-lml, abs=1e-8)


def test_multitask_with_diagonal_task_covariance_is_independent_gprs():
    X, Y = _data(n=30, seed=11)
    ls = np.array([1.0, 0.6, 1.5])
    kf = np.array([1.5, 0.7, 2.0])
    noise = np.array([0.02, 0.1, 0.05])
    mt = MultiTaskGP(length_scale=ls, task_covariance=np.diag(kf), noise_variance=noise,
                     optimize=False, normalize=False).fit(X, Y)
    mean, std = mt.predict(X[:8] + 0.05, return_std=True)
    for k in range(3):
        g = GPR(length_scale=ls, signal_variance=kf[k], noise_variance=noise[k],
                optimize=False, normalize=False).fit(X, Y[:, k])
        mk, sk = g.predict(X[:8] + 0.05, return_std=True)
        np.testing.assert_allclose(mean[:, k], mk, atol=1e-9)
        np.testing.assert_allclose(std[:, k], sk, atol=1e-9)


def test_multitask_learns_task_correlation_and_improves_likelihood():
    X, Y = _data(n=60, seed=12)
    Z = np.column_stack([Y[:, 0], -2.0 * Y[:, 0] + 0.01 * np.random.default_rng(0).normal(size=60)])
    init = MultiTaskGP(optimize=False).fit(X, Z)
    mt = MultiTaskGP(n_init=2, random_state=0).fit(X, Z)
    assert mt.log_marginal_likelihood_ > init.log_marginal_likelihood_
    assert mt.task_correlation_[0, 1] < -0.95
    np.testing.assert_allclose(np.diag(mt.task_correlation_), 1.0)
    # the fitted covariance is PSD and equals its Cholesky product
    np.testing.assert_allclose(mt.task_covariance_, mt.task_cholesky_ @ mt.task_cholesky_.T)


def test_multitask_transfers_between_tasks():
    """A task observed through a correlated one predicts better than alone (fixed noise)."""
    rng = np.random.default_rng(13)
    X = rng.uniform(-3, 3, size=(40, 1))
    f = np.sin(X[:, 0])
    Y = np.column_stack([f + 0.05 * rng.normal(size=40), 0.5 * f + 0.3 * rng.normal(size=40)])
    Xt = np.linspace(-3, 3, 100)[:, None]
    mt = MultiTaskGP(random_state=0, n_init=2).fit(X, Y)
    err = nmse(0.5 * np.sin(Xt[:, 0]), mt.predict(Xt)[:, 1])
    alone = GPR(random_state=0).fit(X, Y[:, 1])
    err_alone = nmse(0.5 * np.sin(Xt[:, 0]), alone.predict(Xt))
    assert err < err_alone


# --------------------------------------------------------------------------- Cholesky, nMSE
def test_jittered_cholesky_rescues_a_singular_psd_matrix():
    v = np.arange(1.0, 6.0)
    A = np.outer(v, v)  # rank one
    L, jitter = jittered_cholesky(A)
    assert jitter > 0
    np.testing.assert_allclose(L @ L.T, A + jitter * np.eye(5), atol=1e-10)
    L0, j0 = jittered_cholesky(np.eye(3))
    assert j0 == 0.0 and np.allclose(L0, np.eye(3))


def test_jittered_cholesky_raises_clearly():
    with pytest.raises(CholeskyError, match="not positive definite"):
        jittered_cholesky(np.diag([2.0, -1.0]), "my matrix")
    with pytest.raises(CholeskyError, match="NaN"):
        jittered_cholesky(np.array([[1.0, np.nan], [np.nan, 1.0]]))
    assert issubclass(CholeskyError, ValueError)


def test_nmse_closed_forms():
    rng = np.random.default_rng(0)
    y = rng.normal(size=(50, 2)) * [1.0, 10.0]
    np.testing.assert_allclose(nmse(y, np.broadcast_to(y.mean(0), y.shape)), [1.0, 1.0])
    np.testing.assert_allclose(nmse(y, y), [0.0, 0.0])
    assert nmse(y[:, 0], y[:, 0] + 1.0) == pytest.approx(1.0 / y[:, 0].var())
    with pytest.raises(ValueError, match="same shape"):
        nmse(y, y[:, 0])
    with pytest.raises(ValueError, match="constant"):
        nmse(np.ones(5), np.zeros(5))


# --------------------------------------------------------------------------- contract & bad input
@pytest.mark.parametrize("cls", [GPR, MultiTaskGP])
def test_bad_inputs_raise(cls):
    X, Y = _data(n=20)
    bad = X.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="X contains NaN"):
        cls(optimize=False).fit(bad, Y)
    with pytest.raises(ValueError, match="row counts differ"):
        cls(optimize=False).fit(X, Y[:-1])
    with pytest.raises(NotFittedError):
        cls().predict(X)
    model = cls(optimize=False).fit(X, Y)
    with pytest.raises(ValueError, match="3 column"):
        model.predict(X[:, :2])
    with pytest.raises(ValueError, match="n_init"):
        cls(n_init=0).fit(X, Y)
    with pytest.raises(ValueError, match="noise_variance"):
        cls(noise_variance=-1.0).fit(X, Y)
    with pytest.raises(ValueError, match="length_scale"):
        cls(length_scale=[1.0, 2.0]).fit(X, Y)
    with pytest.raises(ValueError, match="low < high"):
        cls(noise_variance_bounds=(1.0, 0.1)).fit(X, Y)
    with pytest.raises(TypeError, match="optimize"):
        cls(optimize="yes").fit(X, Y)


def test_multitask_bad_task_covariance():
    X, Y = _data(n=20)
    with pytest.raises(ValueError, match="positive definite"):
        MultiTaskGP(task_covariance=-np.eye(3), optimize=False).fit(X, Y)
    with pytest.raises(ValueError, match="task_covariance"):
        MultiTaskGP(task_covariance=np.eye(2), optimize=False).fit(X, Y)
    with pytest.raises(ValueError, match="Y must be 2-D"):
        MultiTaskGP(optimize=False).fit(X, Y[:, 0])


def test_inputs_not_modified_and_params_round_trip():
    X, Y = _data(n=20)
    X0, Y0 = X.copy(), Y.copy()
    g = GPR(n_init=1, max_iter=20, random_state=0).fit(X, Y)
    mt = MultiTaskGP(n_init=1, max_iter=20, random_state=0).fit(X, Y)
    g.predict(X)
    mt.predict(X, return_std=True)
    np.testing.assert_array_equal(X, X0)
    np.testing.assert_array_equal(Y, Y0)
    assert g.get_params()["max_iter"] == 20
    assert "max_iter=20" in repr(mt)
    assert mt.set_params(n_init=4) is mt and mt.n_init == 4


def test_fits_are_reproducible():
    X, Y = _data(n=25, seed=14)
    a = MultiTaskGP(n_init=3, max_iter=30, random_state=3).fit(X, Y).predict(X)
    b = MultiTaskGP(n_init=3, max_iter=30, random_state=3).fit(X, Y).predict(X)
    np.testing.assert_array_equal(a, b)
