"""Radial basis function network (RBFN): fixed Gaussians, ridge weights."""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lfdtext.approximators._base import (MixtureOfLinearModels, check_grid_params,
                                         grid_centers_widths)

__all__ = ["RBFN"]


class RBFN(MixtureOfLinearModels):
    """Radial basis function network: ``f(x) = sum_e w_e g_e(x)`` ([1]_, Eqs. 11-12).

    As in the paper's Table 1 the Gaussians are *not* normalised and each
    local model is a constant (its offset ``b_e = w_e``). The centres lie on
    a regular grid over the range of the training inputs, neighbouring
    Gaussians crossing at height ``intersection``; the weights solve the
    ridge problem ``min ||y - G w||^2 + lambda ||w||^2`` ([1]_, Eq. 8).

    Parameters
    ----------
    n_basis : "auto", int or sequence of int, default "auto"
        Basis functions per input dimension. ``"auto"`` is 10 per dimension
        for up to 3 inputs and fewer beyond (2 per dimension from 7 inputs
        on), so that the grid stays within 1024 functions; see
        :class:`lfdtext.approximators.LWR`.
    intersection : float, default 0.5
        Height in (0, 1) at which neighbouring Gaussians cross.
    regularization : float, default 1e-6
        Ridge penalty ``lambda >= 0``.

    Attributes
    ----------
    centers_, widths_, offsets_ (the weights), slopes_ (zeros), priors_ (ones),
    n_basis_, n_features_in_, n_outputs_, output_1d_

    Notes
    -----
    Implements Eqs. (11), (12) and (8) of Munzer, Stulp & Sigaud (2014); book: chapter
    :doc:`One family of function approximators </notebooks/approximators>`, eq.
    :math:numref:`eq-fa-rbfn`.

    References
    ----------
    .. [1] Munzer, T., Stulp, F. and Sigaud, O. (2014). Non-linear regression
       algorithms for motor skill acquisition: a comparison. *JFPDA*.
    """

    _normalized = False
    _blocks = ("offsets", "positions", "shapes")

    def __init__(self, n_basis: int | Sequence[int] | str = "auto", *, intersection: float = 0.5,
                 regularization: float = 1e-6) -> None:
        self.n_basis = n_basis
        self.intersection = intersection
        self.regularization = regularization

    def features(self, X: Any) -> np.ndarray:
        """The Gaussian activations ``g_e(x_n)``, shape (N, E)."""
        Xa = self._check_X(X)
        sig = np.diagonal(self.widths_, axis1=1, axis2=2)
        diff = Xa[:, None, :] - self.centers_[None, :, :]
        return np.exp(-0.5 * np.sum((diff / sig[None]) ** 2, axis=-1))

    def fit(self, X: Any, y: Any) -> "RBFN":
        """Place the Gaussians and solve the ridge problem for their weights.

        Parameters
        ----------
        X : array_like of shape (N, d_in) or (N,)
        y : array_like of shape (N,) or (N, d_out)

        Returns
        -------
        self
        """
        Xa, ya, out1d = self._check_training_data(X, y, self)
        d = Xa.shape[1]
        h, lam = check_grid_params(self, d)
        C, W = grid_centers_widths(Xa, self.n_basis, h)
        sig = np.diagonal(W, axis1=1, axis2=2)
        G = np.exp(-0.5 * np.sum(((Xa[:, None, :] - C[None]) / sig[None]) ** 2, axis=-1))
        try:
            w = _ridge(G, ya, lam)
        except np.linalg.LinAlgError:
            raise ValueError("the normal equations are singular; use regularization > 0") from None
        self._set_representation(offsets=w, positions=C, shapes=W, n_features=d,
                                 n_outputs=ya.shape[1], output_1d=out1d)
        return self


def _ridge(G: np.ndarray, y: np.ndarray, lam: float) -> np.ndarray:
    """Ridge weights ``(G^T G + lam I)^{-1} G^T y``.

    With fewer samples than basis functions (a large grid over many inputs)
    and ``lam > 0`` the same weights come from the N x N system,
    ``G^T (G G^T + lam I)^{-1} y``, at O(N^2 M) cost instead of O(M^3).
    """
    n, m = G.shape
    if lam > 0 and n < m:
        K = G @ G.T
        K[np.diag_indices_from(K)] += lam
        return G.T @ np.linalg.solve(K, y)
    A = G.T @ G
    A[np.diag_indices_from(A)] += lam
    return np.linalg.solve(A, G.T @ y)
