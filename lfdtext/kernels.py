"""Covariance functions for Gaussian-process regression.

Only the squared-exponential kernel with automatic relevance determination
(ARD) is needed by the book:

.. math::

    k(x, x') = s^2 \\exp\\Big(-\\tfrac12 \\sum_{d=1}^{p} (x_d - x'_d)^2 / \\ell_d^2\\Big).

Besides the Gram matrix, marginal-likelihood gradients need the contraction
``sum_ij W_ij dK_ij / d log l_d`` for a symmetric weight matrix ``W``; it is
computed here with two matrix products instead of ``p`` dense ``n x n``
derivative matrices.
"""
from __future__ import annotations

import numpy as np

__all__ = ["squared_distances", "se_ard", "se_ard_log_length_scale_grad"]


def squared_distances(X1: np.ndarray, X2: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances between the rows of ``X1`` and ``X2``.

    Parameters
    ----------
    X1 : ndarray of shape (n1, p)
    X2 : ndarray of shape (n2, p)

    Returns
    -------
    ndarray of shape (n1, n2)
        Non-negative (rounding below zero is clipped).
    """
    sq1 = np.einsum("ij,ij->i", X1, X1)
    sq2 = np.einsum("ij,ij->i", X2, X2)
    d2 = sq1[:, None] + sq2[None, :] - 2.0 * (X1 @ X2.T)
    np.maximum(d2, 0.0, out=d2)
    return d2


def se_ard(X1: np.ndarray, X2: np.ndarray, length_scale: np.ndarray,
           variance: float = 1.0) -> np.ndarray:
    """Squared-exponential ARD Gram matrix ``K[i, j] = k(X1[i], X2[j])``.

    Parameters
    ----------
    X1 : ndarray of shape (n1, p)
    X2 : ndarray of shape (n2, p)
    length_scale : ndarray of shape (p,) or float
        One length scale per input dimension (or one for all).
    variance : float, default 1.0
        Signal variance ``s^2``.

    Returns
    -------
    ndarray of shape (n1, n2)
    """
    ls = np.broadcast_to(np.asarray(length_scale, dtype=float), (X1.shape[1],))
    d2 = squared_distances(X1 / ls, X2 / ls)
    d2 *= -0.5
    np.exp(d2, out=d2)
    if variance != 1.0:
        d2 *= variance
    return d2


def se_ard_log_length_scale_grad(X: np.ndarray, KW: np.ndarray,
                                 length_scale: np.ndarray) -> np.ndarray:
    """``sum_ij (K*W)_ij * dlog K_ij / dlog l_d`` for every dimension ``d``.

    For the SE-ARD kernel ``dK_ij / dlog l_d = K_ij (x_id - x_jd)^2 / l_d^2``.
    With ``M = K * W`` symmetric,
    ``sum_ij M_ij (x_id - x_jd)^2 = 2 (1^T M x_d^2 - x_d^T M x_d)``.

    Parameters
    ----------
    X : ndarray of shape (n, p)
        The training inputs of the Gram matrix.
    KW : ndarray of shape (n, n)
        Elementwise product of the Gram matrix and a symmetric weight matrix.
    length_scale : ndarray of shape (p,)

    Returns
    -------
    ndarray of shape (p,)
    """
    rows = KW.sum(axis=1)
    quad = np.einsum("ij,ij->j", X, KW @ X)
    return 2.0 * (rows @ (X * X) - quad) / np.asarray(length_scale) ** 2
