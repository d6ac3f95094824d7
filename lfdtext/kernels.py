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

from typing import Any

import numpy as np

__all__ = ["squared_distances", "se_ard", "se_ard_log_length_scale_grad"]


def _check_scales(length_scale: Any, p: int) -> np.ndarray:
    """Length scales as a (p,) array of finite positive numbers, or raise."""
    try:
        ls = np.asarray(length_scale, dtype=float)
    except (TypeError, ValueError):
        raise TypeError("length_scale must be a positive number or an array of them, "
                        f"got {type(length_scale).__name__}") from None
    if ls.ndim > 1 or (ls.ndim == 1 and ls.size not in (1, p)):
        raise ValueError(f"length_scale must be a number or have {p} entries (one per "
                         f"input dimension), got shape {ls.shape}")
    if not np.all(np.isfinite(ls)) or np.any(ls <= 0.0):
        raise ValueError(f"length_scale must be finite and > 0, got {ls.tolist()}")
    return np.broadcast_to(ls.reshape(-1), (p,))


def _check_variance(variance: Any) -> float:
    """The signal variance as a finite positive float, or raise."""
    try:
        v = float(variance)
    except (TypeError, ValueError):
        raise TypeError(f"variance must be a positive number, got {type(variance).__name__}"
                        ) from None
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"variance must be finite and > 0, got {v}")
    return v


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

    Raises
    ------
    ValueError
        If a length scale or the variance is NaN, infinite, zero or negative,
        if ``length_scale`` has neither one nor ``p`` entries, or if ``X1``
        and ``X2`` are not 2-D with the same number of columns.

    Notes
    -----
    Implements Eq. (5.1) of Rasmussen & Williams (2006) with a diagonal
    metric, the squared-exponential covariance of Yeung & Zhang (2009,
    footnote 2); book: chapter :doc:`Gaussian process regression </notebooks/gaussian_processes>`,
    eq. :math:numref:`eq-gp-se-ard`, and the Gram matrix ``K`` of eq. :math:numref:`eq-gp-f-prior`.
    """
    X1 = np.asarray(X1, dtype=float)
    X2 = np.asarray(X2, dtype=float)
    if X1.ndim != 2 or X2.ndim != 2 or X1.shape[1] != X2.shape[1]:
        raise ValueError("X1 and X2 must be 2-D with the same number of columns, "
                         f"got shapes {X1.shape} and {X2.shape}")
    ls = _check_scales(length_scale, X1.shape[1])
    variance = _check_variance(variance)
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

    Notes
    -----
    The length-scale part of Eq. (5.9) of Rasmussen & Williams (2006); book:
    chapter :doc:`Gaussian process regression </notebooks/gaussian_processes>`, eq.
    :math:numref:`eq-gp-lml-grad`.
    """
    rows = KW.sum(axis=1)
    quad = np.einsum("ij,ij->j", X, KW @ X)
    return 2.0 * (rows @ (X * X) - quad) / np.asarray(length_scale) ** 2
