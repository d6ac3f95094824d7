"""Local GP regression (:class:`LGPR`).
"""
from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lfdtext._threads import with_single_blas_thread
from lfdtext.base import (BaseEstimator, RegressorMixin, SaveLoadMixin, check_is_fitted,
                          check_n_features)
from lfdtext.kernels import se_ard
from lfdtext.validation import (check_array, check_finite_result, check_float, check_int,
                                check_random_state)
from lfdtext.gp._state import lgpr_from_state, lgpr_state
from lfdtext.gp._common import (
    _check_training_data,
    _cho_solve,
    jittered_cholesky,
    _minimise,
    _positive_vector,
    _Standardiser,
)
from lfdtext.gp.gpr import GPR, gpr_neg_log_marginal_likelihood

__all__ = ["LGPR"]

# --------------------------------------------------------------------------
# local GP regression (Nguyen-Tuong, Seeger and Peters)
# --------------------------------------------------------------------------
class LGPR(SaveLoadMixin, RegressorMixin, BaseEstimator):
    """Local Gaussian-process regression (LGP) of Nguyen-Tuong, Seeger and Peters.

    The inputs are standardised column-wise, then visited in the order
    given. A point joins the local model whose centre it activates most,
    if that activation

    .. math::

        w_k(x) = \\exp\\big(-\\tfrac12 \\textstyle\\sum_i (x_i - c_{k,i})^2 / l_i^2\\big)

    is at least ``w_gen``, and the centre ``c_k`` moves to the mean of the
    model's points; otherwise the point opens a new local model centred on
    itself ([1]_, Algorithm 1). Each local model is a GP with a
    squared-exponential ARD kernel and its own hyperparameters per output,
    fitted by maximising its log marginal likelihood (the objective of
    :func:`gpr_neg_log_marginal_likelihood`, L-BFGS-B from the shared
    initial values), on the targets less the local model's mean. A prediction
    is the average of the ``n_nearest`` most activated local means, weighted
    by their activations ([1]_, Algorithm 2):
    ``y(x) = sum_k w_k(x) y_k(x) / sum_k w_k(x)``.

    Parameters
    ----------
    w_gen : float, default 0.5
        Activation threshold in [0, 1] below which a point opens a new local
        model: 0 gives one model for all the data, values near 1 many small ones.
    n_nearest : int, default 4
        Number ``M`` of local models blended in a prediction.
    length_scale : float or array_like of shape (p,), optional
        Length scales ``l`` of the allocation metric and initial length scales
        of the local GPs, in standardised input units. By default a
        :class:`GPR` is fitted on at most ``n_hyper_samples`` random points:
        its hyperparameters (one set per output) start the local fits, and the
        metric takes, per input coordinate, the shortest of its length scales
        over the outputs.
    signal_variance : float, default 1.0
        Initial signal variance of the local GPs when ``length_scale`` is given.
    noise_variance : float, default 0.1
        Initial noise variance of the local GPs when ``length_scale`` is given.
    optimize : bool, default True
        Fit each local GP's hyperparameters by marginal likelihood. A local
        model with no more points than hyperparameters (``p + 2``) keeps the
        initial ones.
    max_iter : int, default 100
        L-BFGS-B iterations per local GP and output.
    n_hyper_samples : int, default 200
        Size of the random subset on which the default metric is learned.
    random_state : None, int or numpy.random.Generator
        Seeds that subset.

    Attributes
    ----------
    centres_ : ndarray of shape (K, p)
        Centres of the local models, in the original input units.
    length_scale_ : ndarray of shape (p,)
        The allocation metric's length scales (standardised input units).
    labels_ : ndarray of shape (n,)
        The local model each training point was put in.
    local_length_scale_ : ndarray of shape (K, m, p)
    local_signal_variance_, local_noise_variance_ : ndarray of shape (K, m)
        Each local GP's hyperparameters, per output (standardised units).
    n_local_models_ : int
    n_features_in_ : int
    n_outputs_ : int
        1 for a 1-D target.

    Notes
    -----
    The training data are given at once, so the local models are fitted
    after the allocation rather than updated point by point, and there is no
    cap on a local model's size (the paper's deletion of points from full
    models is not needed at the sizes used in the book). With ``w_gen = 0``
    there is one local model, and the prediction is that of :class:`GPR` on
    all the data.

    References
    ----------
    .. [1] D. Nguyen-Tuong, M. Seeger and J. Peters, "Local Gaussian process
       regression for real time online model learning and control", Advances
       in Neural Information Processing Systems 21, 2009.
    """

    _tag_overrides = {"target_tags.multi_output": True}  # for scikit-learn's tooling

    def __init__(self, w_gen: float = 0.5, *, n_nearest: int = 4,
                 length_scale: ArrayLike | None = None,
                 signal_variance: float = 1.0, noise_variance: float = 0.1,
                 optimize: bool = True, max_iter: int = 100, n_hyper_samples: int = 200,
                 random_state: int | np.random.Generator | None = None) -> None:
        self.w_gen = w_gen
        self.n_nearest = n_nearest
        self.length_scale = length_scale
        self.signal_variance = signal_variance
        self.noise_variance = noise_variance
        self.optimize = optimize
        self.max_iter = max_iter
        self.n_hyper_samples = n_hyper_samples
        self.random_state = random_state

    @with_single_blas_thread
    def fit(self, X: Any, y: Any) -> "LGPR":
        """Allocate the local models by ``w_gen`` and fit one GP in each.

        Parameters
        ----------
        X : array_like of shape (n, p)
        y : array_like of shape (n,) or (n, m)

        Returns
        -------
        self
        """
        X, y = _check_training_data(X, y, self)
        w_gen = check_float(self.w_gen, "w_gen", minimum=0.0)
        if w_gen > 1.0:
            raise ValueError(f"w_gen must be in [0, 1], got {w_gen!r}")
        check_int(self.n_nearest, "n_nearest", minimum=1)
        sf0 = check_float(self.signal_variance, "signal_variance", minimum=0.0, strict_minimum=True)
        sn0 = check_float(self.noise_variance, "noise_variance", minimum=0.0, strict_minimum=True)
        max_iter = check_int(self.max_iter, "max_iter", minimum=1)
        n_hyper = check_int(self.n_hyper_samples, "n_hyper_samples", minimum=2)
        if not isinstance(self.optimize, bool):
            raise TypeError("optimize must be a bool")
        rng = check_random_state(self.random_state)
        n, p = X.shape
        Y = y.reshape(n, -1)
        m = Y.shape[1]
        self._x_scale = _Standardiser(X, True)
        self._y_scale = _Standardiser(Y, True)
        Xs, Ys = self._x_scale(X), self._y_scale(Y)

        if self.length_scale is None:
            sub = rng.choice(n, size=min(n, n_hyper), replace=False)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                hyper = GPR(n_init=1, max_iter=max_iter, random_state=0).fit(Xs[sub], Ys[sub])
            theta_init = np.log(np.column_stack([
                np.atleast_2d(hyper.length_scale_), np.atleast_1d(hyper.signal_variance_),
                np.atleast_1d(hyper.noise_variance_)]))
            # a coordinate matters for the allocation if it matters for any output
            ls = np.min(np.atleast_2d(hyper.length_scale_), axis=0)
        else:
            ls = _positive_vector(self.length_scale, "length_scale", p)
            theta_init = np.tile(np.log(np.concatenate([ls, [sf0, sn0]])), (m, 1))

        labels = self._allocate(Xs, ls, w_gen)
        K = int(labels.max()) + 1
        bounds = [tuple(np.log((1e-2, 1e3)))] * p + [tuple(np.log((1e-3, 1e3))),
                                                     tuple(np.log((1e-6, 10.0)))]
        lo = np.array([b[0] for b in bounds])
        hi = np.array([b[1] for b in bounds])
        theta0 = np.clip(theta_init, lo, hi)
        thetas = np.empty((K, m, p + 2))
        self._local = []
        for k in range(K):
            Xk = Xs[labels == k]
            mean_k = Ys[labels == k].mean(axis=0)
            Rk = Ys[labels == k] - mean_k
            alphas = []
            for j in range(m):
                if self.optimize and Xk.shape[0] > p + 2:
                    thetas[k, j], _ = _minimise(gpr_neg_log_marginal_likelihood, [theta0[j]],
                                                bounds, max_iter, (Xk, Rk[:, j]))
                else:
                    thetas[k, j] = theta0[j]
                th = thetas[k, j]
                C = se_ard(Xk, Xk, np.exp(th[:p]), float(np.exp(th[p])))
                C.flat[:: Xk.shape[0] + 1] += float(np.exp(th[p + 1]))
                L, _ = jittered_cholesky(C, f"the covariance of local model {k}")
                alphas.append(_cho_solve(L, Rk[:, j]))
            self._local.append((Xk, mean_k, alphas))
        self._thetas = thetas
        self._centres_s = np.array([Xs[labels == k].mean(axis=0) for k in range(K)])
        self.centres_ = self._centres_s * self._x_scale.std + self._x_scale.mean
        self.length_scale_ = ls
        self.labels_ = labels
        self.local_length_scale_ = np.exp(thetas[:, :, :p])
        self.local_signal_variance_ = np.exp(thetas[:, :, p])
        self.local_noise_variance_ = np.exp(thetas[:, :, p + 1])
        self.n_local_models_ = K
        self.n_features_in_ = p
        self.n_outputs_ = 1 if y.ndim == 1 else m
        self._single = y.ndim == 1
        return self

    @staticmethod
    def _allocate(Xs: np.ndarray, ls: np.ndarray, w_gen: float) -> np.ndarray:
        """Algorithm 1 of Nguyen-Tuong et al.: the local model of every point, visited in order."""
        log_gen = np.log(w_gen) if w_gen > 0.0 else -np.inf
        Z = Xs / ls
        n = Z.shape[0]
        sums = np.zeros((n, Z.shape[1]))     # running sums of each model's points
        counts = np.zeros(n)
        labels = np.empty(n, dtype=int)
        K = 0
        for i in range(n):
            if K:
                c = sums[:K] / counts[:K, None]
                log_w = -0.5 * np.sum((Z[i] - c) ** 2, axis=1)
                k = int(np.argmax(log_w))
                if log_w[k] < log_gen:
                    k = K
            else:
                k = 0
            if k == K:
                K += 1
            sums[k] += Z[i]
            counts[k] += 1
            labels[i] = k
        return labels

    def activations(self, X: Any) -> np.ndarray:
        """Kernel activations ``w_k(x)`` of every local model (in [0, 1]).

        Parameters
        ----------
        X : array_like of shape (n*, p)

        Returns
        -------
        ndarray of shape (n*, K)
        """
        return np.exp(self._log_activations(self._checked(X)))

    def _checked(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "centres_")
        X = check_array(X, "X", ndim=2)
        check_n_features(self, X)
        return X

    def _log_activations(self, X: np.ndarray) -> np.ndarray:
        Z = self._x_scale(X) / self.length_scale_
        C = self._centres_s / self.length_scale_
        return -0.5 * ((Z[:, None, :] - C[None]) ** 2).sum(axis=2)

    def _far_log_activations(self, X: np.ndarray) -> np.ndarray:
        """Limit of the log-activations of points whose activations all underflow.

        The activations then fall off without bound relative to the nearest
        centre's (in length-scale units), so the nearest local model takes
        the whole weight: 0 for it, ``-inf`` for the others. Distances are
        compared after dividing each point and the centres by a power of two,
        which is exact and cannot overflow.
        """
        mean, std = self._x_scale.mean, self._x_scale.std
        C = self._centres_s * std + mean                  # centres in the data's units
        std = std * self.length_scale_
        top = np.maximum(np.abs(X).max(axis=1), np.abs(C).max(initial=1.0))
        e = np.where(top > 1.0, np.frexp(top)[1], 0)[:, None]
        diff = (np.ldexp(X, -e)[:, None, :] - np.ldexp(C[None], -e[:, :, None])) / std
        q = np.sum(diff * diff, axis=2)
        out = np.full(q.shape, -np.inf)
        out[np.arange(q.shape[0]), np.argmin(q, axis=1)] = 0.0
        return out

    def predict(self, X: Any) -> np.ndarray:
        """Activation-weighted average of the ``n_nearest`` most activated local GP means.

        Parameters
        ----------
        X : array_like of shape (n*, p)

        Returns
        -------
        ndarray of shape (n*,) or (n*, m)
        """
        X = self._checked(X)
        with np.errstate(over="ignore", invalid="ignore"):
            log_w = self._log_activations(X)
        lost = ~np.isfinite(log_w.max(axis=1))
        if np.any(lost):   # every activation underflows: far outside the data
            log_w[lost] = self._far_log_activations(X[lost])
        K = log_w.shape[1]
        M = min(int(self.n_nearest), K)
        near = np.argsort(-log_w, axis=1, kind="stable")[:, :M]          # (n*, M)
        lw = np.take_along_axis(log_w, near, axis=1)
        w = np.exp(lw - lw[:, :1])            # the largest is 1: no underflow far from the data
        w /= w.sum(axis=1, keepdims=True)
        Xs = self._x_scale(X)
        p = self.n_features_in_
        m = self._thetas.shape[1]
        out = np.zeros((X.shape[0], m))
        for k in np.unique(near):
            rows, slot = np.nonzero(near == k)
            Xk, mean_k, alphas = self._local[k]
            pred = np.empty((rows.size, m))
            for j in range(m):
                th = self._thetas[k, j]
                pred[:, j] = se_ard(Xs[rows], Xk, np.exp(th[:p]), float(np.exp(th[p]))) @ alphas[j]
            out[rows] += w[rows, slot][:, None] * (pred + mean_k)
        out = out * self._y_scale.std + self._y_scale.mean
        check_finite_result(out, "X", X)
        return out[:, 0] if self._single else out

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "centres_"

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        return lgpr_state(self)

    @classmethod
    def _from_state(cls, state: Any) -> "LGPR":
        """Rebuild from saved arrays (checks: :mod:`lfdtext.gp._state`)."""
        return lgpr_from_state(cls, state)
