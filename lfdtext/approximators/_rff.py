"""Incremental random-features regularised least squares (iRFRLS)."""
from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.linalg import solve_triangular

from lfdtext.approximators._base import MixtureOfLinearModels
from lfdtext.base import check_n_features
from lfdtext.validation import check_float, check_int, check_random_state

__all__ = ["IRFRLS"]


def _scale_gamma(Xa: np.ndarray) -> float:
    """``1 / (d * mean column variance)`` of ``Xa`` (1 / d for constant columns)."""
    v = float(np.mean(np.var(Xa, axis=0)))
    return 1.0 / (Xa.shape[1] * (v if v > 0.0 else 1.0))


class IRFRLS(MixtureOfLinearModels):
    """Random Fourier features with recursive ridge regression ([1]_, Eq. 13; [2]_, [3]_).

    ``f(x) = sum_e w_e cos(omega_e^T x + phi_e)`` with ``omega_e ~ N(0, 2 gamma I)``
    and ``phi_e ~ U(0, 2 pi)`` drawn once (Rahimi & Recht's features of the
    Gaussian kernel ``exp(-gamma ||x - x'||^2)``, without the ``sqrt(2/E)``
    factor, as [1]_, Eq. 13 writes them). The weights minimise
    ``lambda ||w||^2 + ||y - Phi w||^2`` ([1]_, Eq. 8). Learning is
    incremental: the upper Cholesky factor ``R`` of ``lambda I + Phi^T Phi``
    (starting from ``sqrt(lambda) I``) is updated with every new block of
    rows ``Phi_new`` by the QR factorisation of ``[R; Phi_new]`` (the
    Givens/QR update of Gijsberts & Metta [3]_, a rank-k Cholesky update in
    ``O((E + k) E^2)``), and ``Phi^T y`` is accumulated; ``fit`` factors
    ``lambda I + Phi^T Phi`` directly (Cholesky). With a numeric ``gamma``,
    ``fit`` and any sequence of ``partial_fit`` calls over the same rows give
    the same weights (up to round-off); ``gamma="scale"`` is set by the rows
    that draw the features (all of them for ``fit``, the first block for
    ``partial_fit``).

    Parameters
    ----------
    n_features : int, default 50
        Number ``E`` of random features (the paper's ``D``).
    gamma : float or "scale", default "scale"
        Kernel parameter ``> 0``: the frequencies have variance ``2 gamma``.
        ``"scale"`` is ``1 / (d_in * v)`` with ``v`` the mean variance of the
        input columns of the data that draw the features (those of ``fit``,
        or of the first ``partial_fit``), so that a typical pair of inputs
        is about one kernel width apart whatever their units.

        Why these defaults (seeds 0-9, mean and std): on the book's
        one-dimensional case, ``sin(2 pi x) exp(-x)`` on 200 evenly spaced
        ``x`` in [0, 1] with noise 0.02, the RMS error against the noiseless
        function on 500 new points was 0.136 (0.061) with the former
        defaults ``gamma = 1``, 20 features; 0.0073 (0.0042) with ``"scale"``
        (here 12) and 20 features; 0.0038 (0.0008) with 50 and 0.0035
        (0.0006) with 100. On scikit-learn's regression check data (200
        standardised samples, 10 inputs, a linear target) the training R^2
        was 0.09 (0.03) with the former defaults, and with ``"scale"``
        0.43 (0.05) for 20 features, 0.69 (0.04, lowest 0.64) for 50 and
        0.85 (0.02) for 100: 50 is the smallest of these that fits both.
    regularization : float, default 0.1
        Ridge penalty ``lambda > 0`` (strictly: the factor starts as
        ``sqrt(lambda) I``).
    random_state : None, int or numpy.random.Generator
        Draws the frequencies and phases.

    Attributes
    ----------
    frequencies_ : ndarray of shape (E, d_in)
    phases_ : ndarray of shape (E,)
    offsets_ : ndarray of shape (E, d_out)
        The weights ``w``.
    cholesky_ : ndarray of shape (E, E)
        Upper factor ``R`` with ``R^T R = lambda I + Phi^T Phi``.
    phi_y_ : ndarray of shape (E, d_out)
        ``Phi^T y`` accumulated so far.
    n_samples_seen_ : int

    Notes
    -----
    Implements Eqs. (13) and (8) of Munzer, Stulp & Sigaud (2014); book: chapter
    :doc:`One family of function approximators </notebooks/approximators>`, eq.
    :math:numref:`eq-fa-irfrls`.

    References
    ----------
    .. [1] Munzer, T., Stulp, F. and Sigaud, O. (2014). Non-linear regression
       algorithms for motor skill acquisition: a comparison. *JFPDA*.
    .. [2] Rahimi, A. and Recht, B. (2008). Random features for large-scale
       kernel machines. *NIPS* 20.
    .. [3] Gijsberts, A. and Metta, G. (2011). Incremental learning of robot
       dynamics using random features. *ICRA*.
    """

    _basis = "cosine"
    _normalized = False
    _blocks = ("offsets", "positions", "shapes")
    _state_attributes = ("cholesky_", "phi_y_", "n_samples_seen_")

    _size_param = "n_features"

    def __init__(self, n_features: int = 50, *, gamma: float | str = "scale",
                 regularization: float = 0.1,
                 random_state: int | np.random.Generator | None = None) -> None:
        self.n_features = n_features
        self.gamma = gamma
        self.regularization = regularization
        self.random_state = random_state

    def _check_params(self, Xa: np.ndarray | None = None) -> tuple[int, float | None, float]:
        """``(E, gamma, lambda)``; ``gamma="scale"`` is resolved on ``Xa`` (None without it)."""
        E = check_int(self.n_features, "n_features", minimum=1)
        if isinstance(self.gamma, str) and self.gamma == "scale":
            g = None if Xa is None else _scale_gamma(Xa)
        else:
            g = check_float(self.gamma, "gamma", minimum=0.0, strict_minimum=True)
        lam = check_float(self.regularization, "regularization", minimum=0.0,
                          strict_minimum=True)
        return E, g, lam

    def features(self, X: Any) -> np.ndarray:
        """``cos(X omega^T + phi)``, shape (N, E)."""
        Xa = self._check_X(X)
        return np.cos(Xa @ self.frequencies_.T + self.phases_)

    def _start(self, Xa: np.ndarray, n_out: int, out1d: bool) -> None:
        d = Xa.shape[1]
        E, g, lam = self._check_params(Xa)
        assert g is not None   # "scale" is resolved on Xa
        rng = check_random_state(self.random_state)
        omega = rng.normal(0.0, math.sqrt(2.0 * g), size=(E, d))
        phi = rng.uniform(0.0, 2.0 * math.pi, size=E)
        self._set_representation(offsets=np.zeros((E, n_out)), positions=phi, shapes=omega,
                                 n_features=d, n_outputs=n_out, output_1d=out1d)
        self.cholesky_ = math.sqrt(lam) * np.eye(E)
        self.phi_y_ = np.zeros((E, n_out))
        self.n_samples_seen_ = 0

    def _update(self, Xa: np.ndarray, ya: np.ndarray) -> None:
        Phi = np.cos(Xa @ self.frequencies_.T + self.phases_)
        # numpy's stub types every mode's result as (Q, R); mode "r" gives R alone
        stacked = np.vstack([self.cholesky_, Phi])
        R: np.ndarray = np.linalg.qr(stacked, mode="r")  # type: ignore[assignment]
        R *= np.where(np.diag(R) < 0.0, -1.0, 1.0)[:, None]   # unique factor: positive diagonal
        self._set_state(R, self.phi_y_ + Phi.T @ ya, self.n_samples_seen_ + Xa.shape[0])

    def _set_state(self, R: np.ndarray, phi_y: np.ndarray, n_seen: int) -> None:
        """Keep the factor ``R`` and ``Phi^T y``, and solve ``R^T R w = Phi^T y`` for the weights."""
        self.cholesky_ = R
        self.phi_y_ = phi_y
        self.n_samples_seen_ = n_seen
        tmp = solve_triangular(R, phi_y, trans="T", lower=False)
        self.offsets_ = solve_triangular(R, tmp, lower=False)

    def fit(self, X: Any, y: Any) -> "IRFRLS":
        """Draw new features and learn the weights from all rows at once.

        Parameters
        ----------
        X : array_like of shape (N, d_in) or (N,)
        y : array_like of shape (N,) or (N, d_out)

        Returns
        -------
        self
        """
        Xa, ya, out1d = self._check_training_data(X, y, self)
        self._start(Xa, ya.shape[1], out1d)
        # all rows at once: the factor of lambda I + Phi^T Phi directly (the
        # same unique factor the QR updates of partial_fit build)
        Phi = np.cos(Xa @ self.frequencies_.T + self.phases_)
        G = Phi.T @ Phi
        G[np.diag_indices_from(G)] += float(self.regularization)
        self._set_state(np.linalg.cholesky(G).T, Phi.T @ ya, Xa.shape[0])
        return self

    def partial_fit(self, X: Any, y: Any) -> "IRFRLS":
        """Update the weights with more rows (the first call draws the features).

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
            If the shapes differ from earlier calls, or the model's
            parameters were replaced by :meth:`with_parameter_vector` (its
            recursive state no longer matches them; call ``fit``).
        """
        Xa, ya, out1d = self._check_training_data(X, y, self)
        if not hasattr(self, "n_basis_"):
            self._start(Xa, ya.shape[1], out1d)
        elif not hasattr(self, "cholesky_"):
            raise ValueError("this IRFRLS has no recursive state (its parameters were set by "
                             "with_parameter_vector, or it was loaded without it); call fit")
        else:
            check_n_features(self, Xa)
            if ya.shape[1] != self.n_outputs_:
                raise ValueError(f"y must have {self.n_outputs_} column(s) as in earlier calls, "
                                 f"got {ya.shape[1]}")
            E, _, _ = self._check_params()
            if E != self.n_basis_:
                raise ValueError(f"n_features changed from {self.n_basis_} to {E} since the "
                                 "first call; call fit to start again")
        self._update(Xa, ya)
        return self

    def _extra_arrays(self) -> dict[str, np.ndarray]:
        if not hasattr(self, "cholesky_"):
            return {}
        return {"cholesky": self.cholesky_, "phi_y": self.phi_y_,
                "n_samples_seen": np.array(self.n_samples_seen_)}

    def _load_extra(self, arrays: dict[str, np.ndarray]) -> None:
        if not arrays:
            return
        E, o = self.n_basis_, self.n_outputs_
        if arrays["cholesky"].shape != (E, E) or arrays["phi_y"].shape != (E, o):
            raise ValueError("the recursive state has inconsistent shapes")
        self.cholesky_ = arrays["cholesky"].astype(float)
        self.phi_y_ = arrays["phi_y"].astype(float)
        self.n_samples_seen_ = int(arrays["n_samples_seen"])
