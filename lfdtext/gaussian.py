"""Multivariate Gaussian log-densities through Cholesky factors.

Every mixture model in the book (GMM, GMR, QGMM, TP-GMM) evaluates
``log N(x | mu_k, Sigma_k)`` for many points and components. Doing it in the
log domain with the Cholesky factor ``L_k`` (``Sigma_k = L_k L_k^T``) is both
stable and fast:

.. math::

    \\log \\mathcal N(x\\mid\\mu,\\Sigma) = -\\tfrac12 \\lVert L^{-1}(x-\\mu)\\rVert^2
        - \\sum_i \\log L_{ii} - \\tfrac D2 \\log 2\\pi .
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular

__all__ = ["cholesky_factors", "log_gaussian_density", "log_gaussian_densities"]

_LOG_2PI = np.log(2.0 * np.pi)


def cholesky_factors(covariances: np.ndarray, name: str = "covariances") -> np.ndarray:
    """Lower Cholesky factors of a stack of covariance matrices, shape (K, D, D).

    Raises
    ------
    ValueError
        If a matrix is not symmetric positive definite or not finite.
    """
    try:
        chol = np.linalg.cholesky(covariances)
    except np.linalg.LinAlgError:
        raise ValueError(
            f"{name} must be symmetric positive definite; increase reg_covar or check the data"
        ) from None
    if not np.all(np.isfinite(chol)):   # LAPACK passes NaN and infinity through silently
        raise ValueError(f"{name} must be finite (the matrices hold NaN or infinity)")
    return chol


def log_gaussian_density(X: np.ndarray, mean: np.ndarray, chol: np.ndarray) -> np.ndarray:
    """``log N(x_n | mean, L L^T)`` for the rows of ``X`` (N, D); returns (N,)."""
    diff = X - mean
    z = solve_triangular(chol, diff.T, lower=True, check_finite=False)
    maha = np.einsum("dn,dn->n", z, z)
    log_det = 2.0 * np.sum(np.log(np.diag(chol)))
    return -0.5 * (maha + log_det + X.shape[1] * _LOG_2PI)


def log_gaussian_densities(X: np.ndarray, means: np.ndarray, chols: np.ndarray) -> np.ndarray:
    """``log N(x_n | mu_k, L_k L_k^T)`` for all rows and components; returns (N, K)."""
    n, k = X.shape[0], means.shape[0]
    out = np.empty((n, k))
    for j in range(k):
        out[:, j] = log_gaussian_density(X, means[j], chols[j])
    return out
