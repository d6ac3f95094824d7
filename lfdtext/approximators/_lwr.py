"""Locally weighted regression (LWR) with fixed normalised Gaussian bases."""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lfdtext.approximators._base import (MixtureOfLinearModels, check_grid_params,
                                         grid_centers_widths)

__all__ = ["LWR"]


_RCOND = 1e-10   # local problems less well conditioned get the minimum-norm solution


def _local_solve(G: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solve every ``G_e c_e = r_e``; ill-conditioned or singular ``G_e`` (symmetric
    positive semi-definite) by the pseudo-inverse (minimum-norm least squares)."""
    lam = np.linalg.eigvalsh(G)                                      # (E, d+1), ascending
    ok = lam[:, 0] > _RCOND * np.maximum(lam[:, -1], np.finfo(float).tiny)
    coef = np.empty(r.shape)
    if np.any(ok):
        coef[ok] = np.linalg.solve(G[ok], r[ok])
    if not np.all(ok):
        coef[~ok] = np.linalg.pinv(G[~ok], rcond=_RCOND, hermitian=True) @ r[~ok]
    return coef


class LWR(MixtureOfLinearModels):
    """Locally weighted regression: fixed normalised Gaussians, one line per basis.

    The centres lie on a regular grid over the range of the training inputs
    and do not move; neighbouring Gaussians cross at height
    ``intersection``. Each local line ``b_e + A_e (x - c_e)`` is fitted in
    closed form by weighted least squares with the basis' Gaussian
    activation ``g_e(x_n)`` as weight of sample ``n`` (Atkeson, Moore &
    Schaal [2]_), its slope penalised by ``regularization``:

    .. math::

        \\min_{b_e, A_e} \\sum_n g_e(x_n)\\,\\|y_n - b_e - A_e (x_n - c_e)\\|^2
        + \\lambda \\|A_e\\|_F^2 .

    The prediction blends the lines with the normalised activations
    ([1]_, Eq. 14 and Table 1).

    Parameters
    ----------
    n_basis : "auto", int or sequence of int, default "auto"
        Basis functions per input dimension (their grid has
        ``prod(n_basis)`` points). ``"auto"`` is 10 per dimension for up to
        3 inputs and fewer beyond, so that the grid stays within 1024
        functions (5 per dimension for 4 inputs, 4 for 5, 3 for 6, 2 from 7
        inputs on): 10 per dimension is the count the book's
        one-dimensional forcing terms use, and a grid of ``10**d`` functions
        cannot be fitted for more than a few inputs (10 inputs would need
        1e10; beyond 4 inputs it was refused). Measured with ``"auto"``:
        held-out R^2 of ``sin(2 w.x) + 0.5 w.x`` (unit random ``w``; 400
        training and 400 test points uniform in ``[-1, 1]^d``, noise 0.05;
        mean and std over seeds 0-9): LWR 1.000 (0.000), 0.999 (0.000),
        0.996 (0.001), 0.996 (0.000), 0.991 (0.001), 0.977 (0.003), 0.929
        (0.018) and 0.927 (0.008) for d = 1, 2, 3, 4, 5, 6, 8, 10; RBFN
        (constant local models, not normalised) 0.998, 0.986, 0.816, 0.376
        (std 0.40), 0.844, 0.443, 0.377 and 0.514 (std 0.16).
    intersection : float, default 0.5
        Height in (0, 1) at which neighbouring Gaussians cross; larger means
        wider, more overlapping bases.
    regularization : float, default 0.0
        Ridge penalty ``lambda >= 0`` on the slopes; as it grows each line
        tends to the weighted mean of its data (a constant).

    Attributes
    ----------
    centers_ : ndarray of shape (E, d_in)
    widths_ : ndarray of shape (E, d_in, d_in)
        Diagonal factors (standard deviations) of the Gaussians.
    offsets_ : ndarray of shape (E, d_out)
    slopes_ : ndarray of shape (E, d_out, d_in)
    priors_ : ndarray of shape (E,)
        All ones (LWR has no priors).
    n_basis_, n_features_in_, n_outputs_, output_1d_

    Notes
    -----
    Implements Eqs. (11), (14) and (6) of Munzer, Stulp & Sigaud (2014); book: chapter
    :doc:`One family of function approximators </notebooks/approximators>`, eqs.
    :math:numref:`eq-fa-lwr-activation` and :math:numref:`eq-fa-lwr-fit`.

    References
    ----------
    .. [1] Munzer, T., Stulp, F. and Sigaud, O. (2014). Non-linear regression
       algorithms for motor skill acquisition: a comparison. *JFPDA*.
    .. [2] Atkeson, C. G., Moore, A. W. and Schaal, S. (1997). Locally
       weighted learning. *Artificial Intelligence Review* 11, 11-73.

    Examples
    --------
    >>> import numpy as np
    >>> from lfdtext.approximators import LWR
    >>> x = np.linspace(0, 1, 200)
    >>> model = LWR(n_basis=8).fit(x, np.sin(2 * np.pi * x))
    >>> float(np.round(model.predict([0.25])[0], 1))
    1.0
    >>> model.parameter_vector(["offsets", "slopes"]).shape
    (16,)
    """

    _blocks = ("offsets", "slopes", "positions", "shapes")

    def __init__(self, n_basis: int | Sequence[int] | str = "auto", *, intersection: float = 0.5,
                 regularization: float = 0.0) -> None:
        self.n_basis = n_basis
        self.intersection = intersection
        self.regularization = regularization

    def fit(self, X: Any, y: Any) -> "LWR":
        """Place the bases over the range of ``X`` and fit every local line.

        Parameters
        ----------
        X : array_like of shape (N, d_in) or (N,)
        y : array_like of shape (N,) or (N, d_out)

        Returns
        -------
        self

        Raises
        ------
        ValueError
            For bad inputs or settings, or a constant input column.

        Notes
        -----
        A local problem that is singular or nearly so (a basis with fewer
        than ``d_in + 1`` samples effectively under it, or none, with
        ``regularization=0``) gets the minimum-norm least-squares line, the
        limit of the ridge solution as ``lambda -> 0``: a basis without data
        then predicts 0. Well-conditioned problems are solved exactly as
        written (reciprocal condition number above 1e-10).
        """
        Xa, ya, out1d = self._check_training_data(X, y, self)
        N, d = Xa.shape
        h, lam = check_grid_params(self, d)
        C, W = grid_centers_widths(Xa, self.n_basis, h)
        sig = np.diagonal(W, axis1=1, axis2=2)                        # (E, d)
        diff = Xa[None, :, :] - C[:, None, :]                          # (E, N, d)
        g = np.exp(-0.5 * np.sum((diff / sig[:, None, :]) ** 2, axis=-1))  # (E, N)
        Z = np.concatenate([np.ones((C.shape[0], N, 1)), diff], axis=-1)   # (E, N, d+1)
        G = np.einsum("en,eni,enj->eij", g, Z, Z)
        G[:, np.arange(1, d + 1), np.arange(1, d + 1)] += lam
        r = np.einsum("en,eni,no->eio", g, Z, ya)                      # (E, d+1, o)
        coef = _local_solve(G, r)
        if not np.all(np.isfinite(coef)):
            raise ValueError("the local fits are not finite; use regularization > 0")
        self._set_representation(offsets=coef[:, 0, :],
                                 slopes=np.swapaxes(coef[:, 1:, :], 1, 2),
                                 positions=C, shapes=W, n_features=d,
                                 n_outputs=ya.shape[1], output_1d=out1d)
        return self
