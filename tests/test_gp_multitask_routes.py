"""The rotated-basis Cholesky route of MultiTaskGP against dense Kronecker algebra.

The oracle is the dense ``nm x nm`` covariance ``K^f (x) K^x + D (x) I``,
factored or inverted by numpy/scipy directly.
"""
import numpy as np
import pytest
import scipy.linalg
from threadpoolctl import threadpool_info, threadpool_limits

from lfdtext import MultiTaskGP
from lfdtext.gp import multitask
from lfdtext.gp._common import _cho_solve_vector, _half_solve, _potrf
from lfdtext.gp.multitask import _rotated_cholesky
from lfdtext.kernels import se_ard


def _problem(n=40, m=4, p=3, seed=0, rank=None, n_test=17):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, p))
    Xt = rng.normal(size=(n_test, p))
    A = rng.normal(size=(m, rank or m))
    Kf = A @ A.T + (0.0 if rank else 0.05) * np.eye(m)
    Y = np.sin(X @ rng.normal(size=(p, m))) + 0.1 * rng.normal(size=(n, m))
    ls = rng.uniform(0.7, 1.5, p)
    noise = rng.uniform(0.01, 0.1, m)
    return X, Y, Xt, ls, Kf, noise


def test_factors_reproduce_blocks_and_dense_inverse(dense_multitask):
    X, Y, Xt, ls, Kf, noise = _problem()
    n, m = Y.shape
    Kx = se_ard(X, X, ls)
    lf, P, F = _rotated_cholesky(Kx, Kf, noise)
    C_inv = np.zeros((n * m, n * m))
    for i in range(m):
        L = np.tril(F[i].T)
        np.testing.assert_allclose(L @ L.T, lf[i] * Kx + np.eye(n), atol=1e-12)
        Bi = np.linalg.inv(lf[i] * Kx + np.eye(n))
        C_inv += np.kron(np.outer(P[:, i], P[:, i]), Bi)
    C = dense_multitask(X, Y, Xt, ls, Kf, noise)[3]
    np.testing.assert_allclose(C_inv, np.linalg.inv(C), atol=1e-9)


@pytest.mark.parametrize("threads", [1, 2])
def test_predictions_match_dense_route(threads, dense_multitask):
    X, Y, Xt, ls, Kf, noise = _problem(seed=1)
    with threadpool_limits(threads, user_api="blas"):
        mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                         optimize=False, normalize=False).fit(X, Y)
        mean, std = mt.predict(Xt, return_std=True)
    m2, s2, lml, _ = dense_multitask(X, Y, Xt, ls, Kf, noise)
    np.testing.assert_allclose(mean, m2, atol=1e-10, rtol=0)
    np.testing.assert_allclose(std, s2, atol=1e-10, rtol=0)
    assert mt.log_marginal_likelihood_ == pytest.approx(lml, abs=1e-9)


def test_rank_deficient_task_covariance_matches_dense_route(dense_multitask):
    # K^f of rank 2 among 4 tasks: two rotated blocks are the identity
    X, Y, Xt, ls, Kf, noise = _problem(seed=2, rank=2)
    mt = MultiTaskGP(length_scale=ls, task_covariance=Kf + 1e-12 * np.eye(4),
                     noise_variance=noise, optimize=False, normalize=False).fit(X, Y)
    mean, std = mt.predict(Xt, return_std=True)
    m2, s2, lml, _ = dense_multitask(X, Y, Xt, ls, Kf + 1e-12 * np.eye(4), noise)
    np.testing.assert_allclose(mean, m2, atol=1e-10, rtol=0)
    np.testing.assert_allclose(std, s2, atol=1e-10, rtol=0)
    assert mt.log_marginal_likelihood_ == pytest.approx(lml, abs=1e-8)


def test_learned_model_conditions_like_dense_route(dense_multitask):
    X, Y, Xt, *_ = _problem(n=30, m=3, seed=3)
    mt = MultiTaskGP(n_restarts=0, max_iter=30, random_state=0).fit(X, Y)
    Xs, Ys = mt._x_scale(X), mt._y_scale(Y)
    m2, s2, lml, _ = dense_multitask(Xs, Ys, mt._x_scale(Xt), mt.length_scale_, mt.task_covariance_,
                            mt.noise_variance_)
    mean, std = mt.predict(Xt, return_std=True)
    np.testing.assert_allclose(mean, m2 * mt._y_scale.std + mt._y_scale.mean, atol=1e-10)
    np.testing.assert_allclose(std, s2 * mt._y_scale.std, atol=1e-10)
    assert mt.log_marginal_likelihood_ == pytest.approx(lml, abs=1e-8)


def test_fit_and_predict_restore_the_callers_thread_setting():
    X, Y, Xt, ls, Kf, noise = _problem(seed=4)
    with threadpool_limits(2, user_api="blas"):
        before = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
        mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                         optimize=False).fit(X, Y)
        mt.predict(Xt, return_std=True)
        after = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    assert after == before


def test_fused_solves_and_log_determinant_match_numpy_on_each_block():
    X, Y, Xt, ls, Kf, noise = _problem(seed=5)
    n, m = Y.shape
    Kx = se_ard(X, X, ls)
    lf, P, F, beta, logdet = _rotated_cholesky(Kx, Kf, noise, Y)
    lf2, P2, F2 = _rotated_cholesky(Kx, Kf, noise)
    np.testing.assert_array_equal(F, F2)
    Z = Y @ P
    for i in range(m):
        B = lf[i] * Kx + np.eye(n)
        np.testing.assert_allclose(beta[:, i], np.linalg.solve(B, Z[:, i]), rtol=1e-10, atol=1e-12)
    blocks = sum(np.linalg.slogdet(lf[i] * Kx + np.eye(n))[1] for i in range(m))
    assert logdet == pytest.approx(blocks, rel=1e-12)


def test_blocks_give_the_same_bits_whatever_the_number_of_workers():
    X, Y, Xt, ls, Kf, noise = _problem(n=150, m=5, seed=6)
    Kx = se_ard(X, X, ls)
    lf, P, F, beta, logdet = _rotated_cholesky(Kx, Kf, noise, Y, n_workers=1)
    lf2, P2, F2, beta2, logdet2 = _rotated_cholesky(Kx, Kf, noise, Y, n_workers=2)
    for i in range(len(F)):
        np.testing.assert_array_equal(np.tril(F[i].T), np.tril(F2[i].T))
    np.testing.assert_array_equal(beta, beta2)
    assert logdet == logdet2


def test_predictions_are_identical_on_one_and_two_blas_threads():
    # large enough for fit and predict to use two threads (m n^3 / 3 and
    # m n^2 n* above multitask._MIN_THREADED_FLOPS); m odd, so that the
    # variances' solves are split by test points
    X, Y, Xt, ls, Kf, noise = _problem(n=300, m=5, seed=7, n_test=41)
    assert 5 * 300 ** 2 * 41 > multitask._MIN_THREADED_FLOPS
    out = []
    for threads in (1, 2):
        with threadpool_limits(threads, user_api="blas"):
            mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                             optimize=False).fit(X, Y)
            out.append(mt.predict(Xt, return_std=True) + (mt.log_marginal_likelihood_,))
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("m", [3, 11])
def test_eigen_route_matches_dense_route(m, monkeypatch, dense_multitask):
    # force the eigendecomposition of K^x whatever the number of tasks
    monkeypatch.setattr(multitask, "_EIGEN_ROUTE_MIN_TASKS", 1)
    X, Y, Xt, ls, Kf, noise = _problem(n=35, m=m, seed=8)
    mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                     optimize=False, normalize=False).fit(X, Y)
    assert mt._chol is None
    mean, std = mt.predict(Xt, return_std=True)
    m2, s2, lml, _ = dense_multitask(X, Y, Xt, ls, Kf, noise)
    np.testing.assert_allclose(mean, m2, atol=1e-10, rtol=0)
    np.testing.assert_allclose(std, s2, atol=1e-10, rtol=0)
    assert mt.log_marginal_likelihood_ == pytest.approx(lml, abs=1e-9)


def test_many_tasks_take_the_eigen_route_whatever_the_threads():
    for m, eigen in ((multitask._EIGEN_ROUTE_MIN_TASKS - 1, False),
                     (multitask._EIGEN_ROUTE_MIN_TASKS, True)):
        X, Y, Xt, ls, Kf, noise = _problem(n=30, m=m, seed=9)
        for threads in (1, 2):
            with threadpool_limits(threads, user_api="blas"):
                mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                                 optimize=False).fit(X, Y)
            assert (mt._chol is None) is eigen


def test_gil_free_lapack_calls_match_scipy():
    rng = np.random.default_rng(10)
    G = rng.normal(size=(30, 30))
    A = G @ G.T + 30 * np.eye(30)
    L = scipy.linalg.cholesky(A, lower=True)
    b = rng.normal(size=30)
    B = rng.normal(size=(30, 4))
    F = A.copy()
    assert _potrf(F.T) == 0
    np.testing.assert_allclose(np.tril(F.T), L, rtol=1e-13, atol=1e-13)
    x = b.copy()
    _cho_solve_vector(F.T, x)
    np.testing.assert_allclose(x, scipy.linalg.cho_solve((L, True), b), rtol=1e-12, atol=1e-14)
    V = np.asfortranarray(B)
    _half_solve(F.T, V)
    np.testing.assert_allclose(V, scipy.linalg.solve_triangular(L, B, lower=True),
                               rtol=1e-12, atol=1e-14)
    # LAPACK reports the order of the first non-positive leading minor
    N = np.diag([1.0, 2.0, -1.0, 3.0])
    assert _potrf(N.T) == 3


def test_gil_free_lapack_calls_reject_unsuitable_arrays():
    A = np.eye(4, order="F")
    with pytest.raises(ValueError, match="a must be"):
        _potrf(np.ones((4, 5))[:, :4])  # rows not contiguous in memory
    with pytest.raises(ValueError, match="a must be"):
        _potrf(np.eye(4, dtype=np.float32))
    with pytest.raises(ValueError, match="x must be a vector of 4"):
        _cho_solve_vector(A, np.ones(3))
    with pytest.raises(ValueError, match="b must have 4 rows"):
        _half_solve(A, np.ones((3, 2), order="F"))
