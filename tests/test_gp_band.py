"""The band reduction and banded solves behind MultiTaskGP's band route, against scipy."""
import numpy as np
import pytest
import scipy.linalg

from lfdtext.gp._band import (apply_q, band_cholesky, band_reduction_available, band_solve,
                              reduce_to_band)

pytestmark = pytest.mark.skipif(not band_reduction_available(),
                                reason="the loaded LAPACK has no dsytrd_sy2sb")


def _spd(n, seed):
    G = np.random.default_rng(seed).normal(size=(n, n))
    return G @ G.T / n + 0.1 * np.eye(n)


def _dense(band):
    kd1, n = band.shape
    B = np.zeros((n, n))
    for d in range(kd1):
        rows = np.arange(d, n)
        B[rows, rows - d] = band[d, :n - d]
        B[rows - d, rows] = band[d, :n - d]
    return B


@pytest.mark.parametrize("n, kd", [(9, 1), (40, 6), (130, 64), (65, 64)])
def test_reduction_is_an_orthogonal_similarity(n, kd):
    A = _spd(n, n + kd)
    A0 = A.copy()
    band, tau = reduce_to_band(A, kd)
    assert band.shape == (kd + 1, n) and tau.shape == (n - kd,)
    B = _dense(band)
    # eigenvalues are kept (scipy's own symmetric eigensolver as the oracle)
    np.testing.assert_allclose(np.linalg.eigvalsh(B), scipy.linalg.eigvalsh(A0), atol=1e-12)
    Qt = np.asfortranarray(np.eye(n))
    apply_q(A, tau, Qt, transpose=True)
    Q = Qt.T
    np.testing.assert_allclose(Q.T @ Q, np.eye(n), atol=1e-13)
    np.testing.assert_allclose(Q @ B @ Q.T, A0, atol=1e-12)
    Z = np.random.default_rng(1).normal(size=(n, 3))
    W = np.asfortranarray(Z)
    apply_q(A, tau, W, transpose=False)
    np.testing.assert_allclose(W, Q @ Z, atol=1e-12)
    w = np.ascontiguousarray(Z[:, 0])
    apply_q(A, tau, w, transpose=True)
    np.testing.assert_allclose(w, Q.T @ Z[:, 0], atol=1e-12)


def test_banded_cholesky_and_solves_match_scipy():
    n, kd = 60, 5
    band, _ = reduce_to_band(_spd(n, 3), kd)
    band = 2.0 * band
    band[0] += 1.0
    factor = np.array(band, order="F")
    assert band_cholesky(factor) == 0
    np.testing.assert_allclose(factor, scipy.linalg.cholesky_banded(band, lower=True),
                               rtol=1e-12, atol=1e-14)
    B = np.random.default_rng(4).normal(size=(n, 4))
    X = np.asfortranarray(B)
    band_solve(factor, X)
    np.testing.assert_allclose(X, scipy.linalg.cho_solve_banded((factor, True), B),
                               rtol=1e-11, atol=1e-13)
    H = np.asfortranarray(B)
    band_solve(factor, H, half=True)
    L = np.tril(np.linalg.cholesky(_dense(band)))
    np.testing.assert_allclose(H, scipy.linalg.solve_triangular(L, B, lower=True),
                               rtol=1e-10, atol=1e-12)
    # LAPACK reports the order of the first non-positive leading minor
    bad = np.zeros((2, 4), order="F")
    bad[0] = [1.0, 2.0, -1.0, 3.0]
    assert band_cholesky(bad) == 3


def test_bad_arguments_are_refused():
    A = _spd(10, 5)
    with pytest.raises(ValueError, match="kd"):
        reduce_to_band(A.copy(), 10)
    with pytest.raises(ValueError, match="kd"):
        reduce_to_band(A.copy(), 0)
    with pytest.raises(ValueError, match="C-ordered square"):
        reduce_to_band(np.asfortranarray(A[:, :9]), 2)
    work = A.copy()
    band, tau = reduce_to_band(work, 3)
    with pytest.raises(ValueError, match="Z must have 10 rows"):
        apply_q(work, tau, np.zeros((9, 2), order="F"), transpose=True)
    with pytest.raises(ValueError, match="unit row stride"):
        apply_q(work, tau, np.zeros((10, 2)), transpose=True)
    with pytest.raises(ValueError, match="B must have 10 rows"):
        band_solve(np.asfortranarray(band), np.zeros(9))
