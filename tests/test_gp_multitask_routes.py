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
def test_predictions_match_dense_route(threads, like_dense):
    X, Y, Xt, ls, Kf, noise = _problem(seed=1)
    with threadpool_limits(threads, user_api="blas"):
        mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                         optimize=False, normalize=False).fit(X, Y)
        like_dense(mt, X, Y, Xt, ls, Kf, noise)


def test_rank_deficient_task_covariance_matches_dense_route(like_dense):
    # K^f of rank 2 among 4 tasks: two rotated blocks are the identity
    X, Y, Xt, ls, Kf, noise = _problem(seed=2, rank=2)
    Kf = Kf + 1e-12 * np.eye(4)
    mt = MultiTaskGP(length_scale=ls, task_covariance=Kf,
                     noise_variance=noise, optimize=False, normalize=False).fit(X, Y)
    like_dense(mt, X, Y, Xt, ls, Kf, noise, lml_atol=1e-8)


def test_learned_model_conditions_like_dense_route(dense_multitask):
    X, Y, Xt, *_ = _problem(n=30, m=3, seed=3)
    mt = MultiTaskGP(n_init=1, max_iter=30, random_state=0).fit(X, Y)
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


@pytest.mark.parametrize("m", [3, 11])
def test_eigen_route_matches_dense_route(m, monkeypatch, like_dense):
    # force the eigendecomposition of K^x whatever the number of tasks
    monkeypatch.setattr(multitask, "_conditioning_route", lambda n, m: "eigen")
    X, Y, Xt, ls, Kf, noise = _problem(n=35, m=m, seed=8)
    mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                     optimize=False, normalize=False).fit(X, Y)
    assert mt._route == "eigen"
    like_dense(mt, X, Y, Xt, ls, Kf, noise)


def _small_bands(monkeypatch, width=6):
    # the band route on problems small enough for the dense oracle: a narrow
    # band, so that many reflectors and several panels are exercised
    monkeypatch.setattr(multitask, "_band_width", lambda n: width)
    monkeypatch.setattr(multitask, "_BAND_ROUTE_MIN_ROWS", 2 * width)
    monkeypatch.setattr(multitask, "_TEST_PIECE", 5)


@pytest.mark.parametrize("m, rank, n_test", [(4, None, 17), (7, None, 1), (11, None, 23),
                                              (5, 2, 12)])
def test_band_route_matches_dense_route(m, rank, n_test, monkeypatch, like_dense):
    _small_bands(monkeypatch)
    X, Y, Xt, ls, Kf, noise = _problem(n=45, m=m, seed=11, rank=rank, n_test=n_test)
    if rank:
        Kf = Kf + 1e-12 * np.eye(m)
    mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                     optimize=False, normalize=False).fit(X, Y)
    assert mt._route == "band"
    like_dense(mt, X, Y, Xt, ls, Kf, noise, lml_atol=1e-8)


def test_band_factors_reproduce_every_block(monkeypatch):
    X, Y, Xt, ls, Kf, noise = _problem(n=50, m=4, seed=12)
    n, m = Y.shape
    Kx = se_ard(X, X, ls)
    Kx0 = Kx.copy()
    lf, P, (A, tau, factors), beta, logdet = multitask._band_factors(Kx, Kf, noise, Y, kd=7)
    np.testing.assert_array_equal(Kx, Kx0)  # not overwritten unless asked
    Q = np.asfortranarray(np.eye(n))
    multitask.apply_q(A, tau, Q, transpose=False)
    for i in range(m):
        L = np.zeros((n, n))
        for d in range(8):
            rows = np.arange(d, n)
            L[rows, rows - d] = factors[i].T[d, :n - d]
        np.testing.assert_allclose(Q @ L @ L.T @ Q.T, lf[i] * Kx + np.eye(n), atol=1e-12)
        np.testing.assert_allclose(beta[:, i], np.linalg.solve(lf[i] * Kx + np.eye(n),
                                                               (Y @ P)[:, i]), rtol=1e-10, atol=1e-12)
    blocks = sum(np.linalg.slogdet(lf[i] * Kx + np.eye(n))[1] for i in range(m))
    assert logdet == pytest.approx(blocks, rel=1e-12)


def test_band_factors_give_the_same_bits_whatever_the_number_of_workers():
    X, Y, Xt, ls, Kf, noise = _problem(n=150, m=5, seed=6)
    Kx = se_ard(X, X, ls)
    one = multitask._band_factors(Kx, Kf, noise, Y, kd=16, n_workers=1)
    two = multitask._band_factors(Kx, Kf, noise, Y, kd=16, n_workers=2)
    for a, b in zip(one[2], two[2]):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(one[3], two[3])
    assert one[4] == two[4]


@pytest.mark.parametrize("m, route", [(3, "cholesky"), (5, "band")])
def test_predictions_are_identical_on_one_and_two_blas_threads(m, route):
    # large enough for fit and predict to use two threads (m n^3 / 3 and
    # m n^2 n* above multitask._MIN_THREADED_FLOPS); m odd, so that the
    # Cholesky route's variance solves are split by test points
    X, Y, Xt, ls, Kf, noise = _problem(n=300, m=m, seed=7, n_test=141)
    assert m * 300 ** 2 * 141 > multitask._MIN_THREADED_FLOPS
    out = []
    for threads in (1, 2):
        with threadpool_limits(threads, user_api="blas"):
            mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                             optimize=False).fit(X, Y)
            assert mt._route == route
            out.append(mt.predict(Xt, return_std=True) + (mt.log_marginal_likelihood_,))
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)


def test_the_route_depends_on_the_sizes_alone(monkeypatch):
    rows = multitask._BAND_ROUTE_MIN_ROWS
    cases = [(rows, 3, "cholesky"), (rows, 4, "band"), (rows, 12, "band"),
             (rows - 1, 4, "cholesky"), (rows - 1, 9, "cholesky"), (rows - 1, 10, "eigen")]
    for n, m, route in cases:
        X, Y, Xt, ls, Kf, noise = _problem(n=n, m=m, seed=9, n_test=3)
        for threads in (1, 2):
            with threadpool_limits(threads, user_api="blas"):
                mt = MultiTaskGP(length_scale=ls, task_covariance=Kf, noise_variance=noise,
                                 optimize=False).fit(X, Y)
            assert mt._route == route, (n, m, threads)
    # a LAPACK without the band reduction: the other two routes
    monkeypatch.setattr(multitask, "band_reduction_available", lambda: False)
    assert multitask._conditioning_route(rows, 4) == "cholesky"
    assert multitask._conditioning_route(rows, 10) == "eigen"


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
