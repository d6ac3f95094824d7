"""Single-task GP regression with a squared-exponential ARD kernel (:class:`GPR`).
"""
from __future__ import annotations

from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import solve_triangular

from lfdtext._threads import with_single_blas_thread
from lfdtext.base import (BaseEstimator, RegressorMixin, SaveLoadMixin, check_is_fitted,
                          check_n_features)
from lfdtext.gaussian import LOG_2PI as _LOG_2PI
from lfdtext.kernels import se_ard, se_ard_log_length_scale_grad
from lfdtext.validation import check_array, check_float, check_int, check_random_state
from lfdtext.gp._state import gpr_from_state, gpr_state
from lfdtext.gp._common import (
    _check_bounds,
    _check_training_data,
    _cho_inverse,
    _cho_solve,
    _initial_length_scale,
    jittered_cholesky,
    _minimise,
    _restart_starts,
    _Standardiser,
)

__all__ = ["gpr_neg_log_marginal_likelihood", "GPR"]

def gpr_neg_log_marginal_likelihood(theta: np.ndarray, X: np.ndarray,
                                    y: np.ndarray) -> tuple[float, np.ndarray]:
    """Negative log marginal likelihood of a SE-ARD GP and its gradient.

    Parameters
    ----------
    theta : ndarray of shape (p + 2,)
        ``[log l_1, ..., log l_p, log s^2, log sigma_n^2]``.
    X : ndarray of shape (n, p)
    y : ndarray of shape (n,)

    Returns
    -------
    value : float
        ``y^T C^{-1} y / 2 + log|C| / 2 + n log(2 pi) / 2`` with
        ``C = K + sigma_n^2 I`` (eq. 10).
    grad : ndarray of shape (p + 2,)
        Derivatives with respect to ``theta``:
        ``-tr((alpha alpha^T - C^{-1}) dC/dtheta_j) / 2``.

    Notes
    -----
    Implements Eqs. (5.8)-(5.9) of Rasmussen & Williams (2006) for the
    marginal distribution of Eq. (10) of Yeung & Zhang (2009); book: chapter
    :doc:`Gaussian process regression </notebooks/gaussian_processes>`, eqs.
    :math:numref:`eq-gp-marginal`, :math:numref:`eq-gp-lml` and
    :math:numref:`eq-gp-lml-grad`.
    """
    n, p = X.shape
    ls = np.exp(theta[:p])
    sf2 = float(np.exp(theta[p]))
    sn2 = float(np.exp(theta[p + 1]))
    K = se_ard(X, X, ls, sf2)
    C = K.copy()
    C.flat[:: n + 1] += sn2
    L, _ = jittered_cholesky(C, "the training covariance K + sigma_n^2 I")
    alpha = _cho_solve(L, y)
    value = 0.5 * float(y @ alpha) + float(np.sum(np.log(np.diag(L)))) + 0.5 * n * _LOG_2PI
    W = np.outer(alpha, alpha)
    W -= _cho_inverse(L)
    KW = K * W
    grad = np.empty(p + 2)
    grad[:p] = -0.5 * se_ard_log_length_scale_grad(X, KW, ls)
    grad[p] = -0.5 * float(KW.sum())
    grad[p + 1] = -0.5 * sn2 * float(np.trace(W))
    return value, grad


class GPR(SaveLoadMixin, RegressorMixin, BaseEstimator):
    """Gaussian-process regression with a squared-exponential ARD kernel.

    Parameters
    ----------
    length_scale : float or array_like of shape (p,), optional
        Initial (or, with ``optimize=False``, fixed) length scales, in the
        units of the standardised inputs when ``normalize=True``. By default
        ``sqrt(p)``, so that a typical pair of standardised inputs is about
        one length scale apart.
    signal_variance : float, default 1.0
        Initial or fixed signal variance ``s^2``.
    noise_variance : float, default 0.1
        Initial or fixed noise variance ``sigma_n^2``.
    optimize : bool, default True
        Learn the hyperparameters by maximising the log marginal likelihood.
    n_init : int, default 3
        Optimiser runs (at least 1): the first from the initial
        hyperparameters, each further one from log-hyperparameters drawn
        uniformly inside the bounds (log-uniform hyperparameters, as
        scikit-learn draws its restarts); the best run is kept. The
        measurement that chose this draw is in
        ``lfdtext.gp._common._restart_starts``.
    max_iter : int, default 200
        L-BFGS-B iterations per run.
    normalize : bool, default True
        Standardise inputs and outputs (column-wise) before fitting.
    length_scale_bounds : pair of float, default (1e-2, 1e3)
        Box constraint of every length scale for the optimiser.
    signal_variance_bounds : pair of float, default (1e-3, 1e3)
        Box constraint of the signal variance.
    noise_variance_bounds : pair of float, default (1e-6, 10.0)
        Box constraint of the noise variance.
    random_state : None, int or numpy.random.Generator
        Seeds the starts after the first.

    Attributes
    ----------
    length_scale_ : ndarray of shape (p,) or (m, p)
    signal_variance_ : float or ndarray of shape (m,)
    noise_variance_ : float or ndarray of shape (m,)
    log_marginal_likelihood_ : float or ndarray of shape (m,)
        At the learned hyperparameters, for the (standardised) training data.
    jitter_ : float or ndarray of shape (m,)
        Absolute value added to the diagonal of ``K + sigma_n^2 I`` (in the
        standardised units) so that it could be factorised; 0 when none was
        needed. The posterior is that of a noise variance of
        ``noise_variance_ + jitter_``.
    n_features_in_ : int
    n_outputs_ : int
        1 for a 1-D target.

    Notes
    -----
    A 2-D target of shape (n, m) is treated as ``m`` independent GPs, each
    with its own hyperparameters. ``predict(..., return_std=True)`` returns
    the standard deviation of the latent function ``f(x*)`` (eq. 11), not of
    a noisy observation.

    Implements Eqs. (9)-(11) of Yeung & Zhang (2009) with the kernel of
    :func:`lfdtext.kernels.se_ard`; book: chapter
    :doc:`Gaussian process regression </notebooks/gaussian_processes>`, eqs.
    :math:numref:`eq-gp-f-prior`, :math:numref:`eq-gp-marginal` and :math:numref:`eq-gp-predict`,
    and the learner of eq. :math:numref:`eq-gp-regression`.
    """

    _tag_overrides = {"target_tags.multi_output": True}  # for scikit-learn's tooling

    def __init__(self, length_scale: ArrayLike | None = None, *, signal_variance: float = 1.0,
                 noise_variance: float = 0.1, optimize: bool = True, n_init: int = 3,
                 max_iter: int = 200, normalize: bool = True,
                 length_scale_bounds: tuple[float, float] = (1e-2, 1e3),
                 signal_variance_bounds: tuple[float, float] = (1e-3, 1e3),
                 noise_variance_bounds: tuple[float, float] = (1e-6, 10.0),
                 random_state: int | np.random.Generator | None = None) -> None:
        self.length_scale = length_scale
        self.signal_variance = signal_variance
        self.noise_variance = noise_variance
        self.optimize = optimize
        self.n_init = n_init
        self.max_iter = max_iter
        self.normalize = normalize
        self.length_scale_bounds = length_scale_bounds
        self.signal_variance_bounds = signal_variance_bounds
        self.noise_variance_bounds = noise_variance_bounds
        self.random_state = random_state

    @with_single_blas_thread
    def fit(self, X: Any, y: Any) -> "GPR":
        """Learn the hyperparameters (if ``optimize``) and condition on the data.

        Parameters
        ----------
        X : array_like of shape (n, p)
        y : array_like of shape (n,) or (n, m)

        Returns
        -------
        self

        Notes
        -----
        The fit runs numpy's and scipy's BLAS on one thread and restores the
        caller's thread setting afterwards: the search is many small
        factorisations, which threaded BLAS slows down several times.
        """
        X, y = _check_training_data(X, y, self)
        n, p = X.shape
        ls0 = _initial_length_scale(self.length_scale, p)
        sf0 = check_float(self.signal_variance, "signal_variance", minimum=0.0, strict_minimum=True)
        sn0 = check_float(self.noise_variance, "noise_variance", minimum=0.0, strict_minimum=True)
        n_init = check_int(self.n_init, "n_init", minimum=1)
        max_iter = check_int(self.max_iter, "max_iter", minimum=1)
        if not isinstance(self.optimize, bool):
            raise TypeError("optimize must be a bool")
        if not isinstance(self.normalize, bool):
            raise TypeError("normalize must be a bool")
        lsb = _check_bounds(self.length_scale_bounds, "length_scale_bounds")
        sfb = _check_bounds(self.signal_variance_bounds, "signal_variance_bounds")
        snb = _check_bounds(self.noise_variance_bounds, "noise_variance_bounds")
        rng = check_random_state(self.random_state)

        Y = y.reshape(n, -1)
        m = Y.shape[1]
        self._x_scale = _Standardiser(X, self.normalize)
        self._y_scale = _Standardiser(Y, self.normalize)
        Xs = self._x_scale(X)
        Ys = self._y_scale(Y)

        bounds = [tuple(np.log(lsb))] * p + [tuple(np.log(sfb)), tuple(np.log(snb))]
        lo = np.array([b[0] for b in bounds])
        hi = np.array([b[1] for b in bounds])
        theta0 = np.clip(np.log(np.concatenate([ls0, [sf0, sn0]])), lo, hi)

        thetas = np.empty((m, p + 2))
        for j in range(m):
            if self.optimize:
                starts = _restart_starts(theta0, lo, hi, n_init, rng)
                thetas[j], _ = _minimise(gpr_neg_log_marginal_likelihood, starts, bounds,
                                         max_iter, (Xs, Ys[:, j]))
            else:
                thetas[j] = np.log(np.concatenate([ls0, [sf0, sn0]]))

        self._X = Xs
        self._chol, self._alpha, lml = [], [], np.empty(m)
        jitter = np.zeros(m)
        for j in range(m):
            th = thetas[j]
            C = se_ard(Xs, Xs, np.exp(th[:p]), float(np.exp(th[p])))
            C.flat[:: n + 1] += float(np.exp(th[p + 1]))
            L, jitter[j] = jittered_cholesky(C, "the training covariance K + sigma_n^2 I")
            a = _cho_solve(L, Ys[:, j])
            self._chol.append(L)
            self._alpha.append(a)
            lml[j] = -(0.5 * Ys[:, j] @ a + np.sum(np.log(np.diag(L))) + 0.5 * n * _LOG_2PI)
        return self._set_fitted(thetas, lml, jitter, y.ndim == 1)

    def _set_fitted(self, thetas: np.ndarray, lml: np.ndarray, jitter: np.ndarray,
                    single: bool) -> "GPR":
        """The fitted attributes from the log hyperparameters (m, p + 2) of each output
        (``fit`` and ``load`` agree); one output's as scalars when ``single``."""
        p = thetas.shape[1] - 2
        self._thetas = thetas
        self.n_features_in_ = p
        self.n_outputs_ = 1 if single else thetas.shape[0]
        length_scale = np.exp(thetas[:, :p])
        signal, noise = np.exp(thetas[:, p]), np.exp(thetas[:, p + 1])
        self.length_scale_ = length_scale[0] if single else length_scale
        self.signal_variance_: float | np.ndarray = float(signal[0]) if single else signal
        self.noise_variance_: float | np.ndarray = float(noise[0]) if single else noise
        self.log_marginal_likelihood_: float | np.ndarray = float(lml[0]) if single else lml
        self.jitter_: float | np.ndarray = float(jitter[0]) if single else jitter
        self._single = single
        return self

    @overload
    def predict(self, X: Any, return_std: Literal[False] = ...) -> np.ndarray: ...
    @overload
    def predict(self, X: Any, return_std: Literal[True]
                ) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def predict(self, X: Any, return_std: bool = ...
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def predict(self, X: Any, return_std: bool = False
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Posterior mean (and standard deviation) of the latent function, eq. (11).

        Parameters
        ----------
        X : array_like of shape (n*, p)
        return_std : bool, default False

        Returns
        -------
        mean : ndarray of shape (n*,) or (n*, m)
        std : ndarray of the same shape, if ``return_std``

        Notes
        -----
        Implements Eq. (11) of Yeung & Zhang (2009); book: chapter
        :doc:`Gaussian process regression </notebooks/gaussian_processes>`, eq.
        :math:numref:`eq-gp-predict`.
        """
        check_is_fitted(self, "length_scale_")
        X = check_array(X, "X", ndim=2)
        check_n_features(self, X)
        Xs = self._x_scale(X)
        p = self.n_features_in_
        m = len(self._alpha)
        mean = np.empty((X.shape[0], m))
        std = np.empty((X.shape[0], m)) if return_std else None
        for j in range(m):
            th = self._thetas[j]
            sf2 = float(np.exp(th[p]))
            Ks = se_ard(Xs, self._X, np.exp(th[:p]), sf2)
            mean[:, j] = Ks @ self._alpha[j]
            if std is not None:
                V = solve_triangular(self._chol[j], Ks.T, lower=True, check_finite=False)
                std[:, j] = np.sqrt(np.maximum(sf2 - np.einsum("ij,ij->j", V, V), 0.0))
        mean = mean * self._y_scale.std + self._y_scale.mean
        if self._single:
            mean = mean[:, 0]
        if std is None:
            return mean
        std = std * self._y_scale.std
        return mean, (std[:, 0] if self._single else std)

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "length_scale_"

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        return gpr_state(self)

    @classmethod
    def _from_state(cls, state: Any) -> "GPR":
        """Rebuild from saved arrays (checks: :mod:`lfdtext.gp._state`)."""
        return gpr_from_state(cls, state)
