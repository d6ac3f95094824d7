"""The machinery every Gaussian mixture shares: EM's loop, once.

:class:`BaseMixture` runs the alternation of E- and M-steps from a hard
initial clustering, the ``n_init`` restarts, the convergence test and the
bookkeeping (``n_iter_``, ``converged_``, ``lower_bound_``,
:class:`ConvergenceWarning`), checks the data and the fitted state, and saves
and loads the parameters. A concrete mixture fills three declared hooks:

``_e_step(X, log_weights, means, prec) -> (log_resp, mean_score)``
    the (log) responsibilities of the training points and the per-sample
    score the convergence test watches;
``_score_samples(X) -> (N,)``
    the per-sample log-likelihood of a checked ``X`` (fitted parameters);
``_responsibilities(X) -> (N, K)``
    the responsibilities of a checked ``X`` (fitted parameters).

The M-step (weighted means and covariances) is the same for every mixture of
the book: :class:`lfdtext.mixture.GMM` uses it with the classical posterior (EM,
Dempster et al., 1977) and :class:`lfdtext.quantum.QGMM` with the quantum
responsibilities (the estimators (24)-(26) of Chatzis et al., 2012).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Self

import numpy as np

from lfdtext.base import (BaseEstimator, DensityMixin, SaveLoadMixin, check_has_features,
                          check_is_fitted, check_n_features)
from lfdtext.gaussian import (_log_gaussian_prec, _precision_cholesky, cholesky_factors,
                              normalise_log_rows)
from lfdtext.persistence import SavedState, check_spd, check_weights, json_safe_params
from lfdtext.validation import (check_array, check_float, check_int, check_magnitude,
                                check_random_state)

__all__ = ["BaseMixture", "ConvergenceWarning", "mixture_parameters"]

_INITS = ("kmeans++", "kmeans", "random")
_EPS = 10.0 * np.finfo(np.float64).eps


class ConvergenceWarning(UserWarning):
    """EM stopped at ``max_iter`` before the log-likelihood settled to ``tol``."""


# ---------------------------------------------------------------- helpers
def _logsumexp(a: np.ndarray, axis: int = -1, keepdims: bool = False) -> np.ndarray:
    """``log(sum(exp(a)))`` along ``axis``, shifted by the maximum for stability.

    Equivalent to :func:`scipy.special.logsumexp` for real arrays, without its
    generic-array dispatch (which costs more than the arithmetic for the
    (N, K) arrays of EM). Rows that are all ``-inf`` give ``-inf``.
    """
    top = np.max(a, axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    out = np.log(np.sum(np.exp(a - top), axis=axis, keepdims=True)) + top
    return out if keepdims else np.squeeze(out, axis=axis)


#: Largest (components, samples, features) block of the M-step's stacked products
#: (2**21 numbers, 16 MB).
_SCATTER_BLOCK = 2 ** 21


def _m_step(X: np.ndarray, resp: np.ndarray, reg_covar: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights, means and covariances maximising the expected log-likelihood.

    Implements the M-step of EM, which is also the estimators (24)-(26) of
    Chatzis et al. (2012) when ``resp`` holds quantum responsibilities. A
    component whose responsibilities have (almost) vanished keeps a tiny
    positive weight, a finite mean and ``reg_covar`` on its diagonal, so the
    next E-step stays finite.
    """
    n, d = X.shape
    nk = resp.sum(axis=0) + _EPS
    means = (resp.T @ X) / nk[:, None]
    k = means.shape[0]
    covs = np.empty((k, d, d))
    # the weighted scatter matrices of a block of components in one stacked product
    # (the same products, slice by slice, as a loop over the components, so the
    # same results), blocks of at most _SCATTER_BLOCK numbers of (K, N, D) at a time
    step = max(1, _SCATTER_BLOCK // max(1, n * d))
    for j in range(0, k, step):
        block = slice(j, j + step)
        diff = X[None, :, :] - means[block, None, :]
        covs[block] = np.matmul(np.swapaxes(resp[:, block].T[:, :, None] * diff, 1, 2), diff)
    covs /= nk[:, None, None]
    diag = np.arange(d)
    covs[:, diag, diag] += reg_covar
    weights = nk / nk.sum()
    return weights, means, covs


def _hard_responsibilities(labels: np.ndarray, X: np.ndarray, centers: np.ndarray,
                           k: int) -> np.ndarray:
    """One-hot responsibilities from cluster labels; no cluster is left empty.

    An empty cluster takes the point lying farthest from its own centre among
    clusters that have more than one member.
    """
    labels = labels.copy()
    n = X.shape[0]
    counts = np.bincount(labels, minlength=k)
    if np.any(counts == 0):
        dist = np.sum((X - centers[labels]) ** 2, axis=1)
        for j in np.flatnonzero(counts == 0):
            movable = counts[labels] > 1
            if not np.any(movable):
                break
            cand = np.where(movable, dist, -np.inf)
            i = int(np.argmax(cand))
            counts[labels[i]] -= 1
            labels[i] = j
            counts[j] += 1
            dist[i] = 0.0
    resp = np.zeros((n, k))
    resp[np.arange(n), labels] = 1.0
    return resp


def initial_responsibilities(X: np.ndarray, k: int, rng: np.random.Generator,
                             init: str) -> np.ndarray:
    """Hard (one-hot) starting responsibilities, shape (N, K).

    ``"kmeans++"`` assigns each point to the nearest of ``K`` k-means++ seeds
    (Arthur & Vassilvitskii, 2007); ``"kmeans"`` runs k-means from such seeds;
    ``"random"`` uses ``K`` distinct data points drawn uniformly as centres.
    """
    # imported here: scipy.cluster takes about a third of a second to import,
    # and only fitting needs it (a loaded model, e.g. lfdtext write's cached
    # stroke library, never does)
    from scipy.cluster.vq import kmeans2, vq

    n = X.shape[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # kmeans2 warns about empty clusters
        if init == "kmeans++":
            # With iter=1 kmeans2 draws k-means++ seeds and assigns every
            # point to its nearest seed; those labels are all we use.
            centers, labels = kmeans2(X, k, iter=1, minit="++", rng=rng)
        elif init == "kmeans":
            centers, labels = kmeans2(X, k, iter=20, minit="++", rng=rng)
            labels = vq(X, centers, check_finite=False)[0]
        else:  # "random"
            centers = X[rng.choice(n, size=k, replace=False)]
            labels = vq(X, centers, check_finite=False)[0]
    return _hard_responsibilities(np.asarray(labels, dtype=np.intp), X, centers, k)


def mixture_parameters(weights: Any, means: Any, covariances: Any, *, tidy: bool = True
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checked copies of mixture parameters; raises ValueError naming the
    argument and the problem.

    Used by ``from_parameters`` and by ``load`` (a model file is input too).
    With ``tidy`` (the default) the weights are renormalised to sum exactly
    to one and the covariances symmetrised; ``load`` passes ``tidy=False`` so
    that a saved model comes back bit for bit.
    """
    w = check_array(weights, "weights", ndim=1)
    k = w.shape[0]
    if np.any(w < 0):
        raise ValueError("weights must be non-negative")
    total = w.sum()
    if abs(total - 1.0) > 1e-8:
        raise ValueError(f"weights must sum to 1 (within 1e-8), got sum {total!r}")
    if tidy:
        w = w / total
    mu = check_array(means, "means", ndim=2)
    if mu.shape[0] != k:
        raise ValueError(f"means must have {k} rows (one per weight), got {mu.shape[0]}")
    d = mu.shape[1]
    cov = check_array(covariances, "covariances", ndim=3)
    if cov.shape != (k, d, d):
        raise ValueError(f"covariances must have shape {(k, d, d)}, got {cov.shape}")
    asym = np.abs(cov - np.swapaxes(cov, 1, 2)).max()
    scale = max(np.abs(cov).max(), np.finfo(float).tiny)
    if asym > 1e-8 * scale:
        raise ValueError("covariances must be symmetric")
    if tidy:
        cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    return w, mu, cov


@dataclass
class _Run:
    """One EM run: final score, parameters, iterations and the score history."""

    score: float
    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    n_iter: int
    converged: bool
    history: list[float] = field(default_factory=list)


# ---------------------------------------------------------------- the base
class BaseMixture(SaveLoadMixin, DensityMixin, BaseEstimator):
    """Base of the Gaussian mixtures: EM loop, restarts, checks, persistence.

    Not used directly; see :class:`lfdtext.mixture.GMM` and :class:`lfdtext.quantum.QGMM`.
    Subclasses define ``__init__`` (with at least ``n_components``,
    ``n_init``, ``max_iter``, ``tol``, ``reg_covar``, ``init`` and
    ``random_state``) and the hooks listed in the module docstring; they may
    extend ``_finish_fit(run)`` to keep more of the kept run.
    """

    # parameters every subclass's ``__init__`` sets
    n_components: int
    n_init: int
    max_iter: int
    tol: float
    reg_covar: float
    init: str
    random_state: int | np.random.Generator | None

    # ------------------------------------------------------------ hooks
    def _e_step(self, X: np.ndarray, log_weights: np.ndarray, means: np.ndarray,
                prec: np.ndarray) -> tuple[np.ndarray, float]:
        raise NotImplementedError

    def _score_samples(self, X: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _responsibilities(self, X: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _check_extra_params(self) -> None:
        """Validate subclass parameters before fitting (none by default)."""

    def _finish_fit(self, run: _Run) -> None:
        """Set attributes from the kept run beyond the common ones (none by default)."""

    # ------------------------------------------------------------ fitting
    def _check_init(self) -> str:
        if not isinstance(self.init, str) or self.init not in _INITS:
            raise ValueError(f"init must be one of {list(_INITS)}, got {self.init!r}")
        return self.init

    def _weighted_log_prob(self, X: np.ndarray) -> np.ndarray:
        """``log pi_k + log N(x_n | mu_k, Sigma_k)`` of a checked ``X``; (N, K)."""
        return (_log_gaussian_prec(X, self.means_, self.precisions_cholesky_)
                + np.log(self.weights_))

    def _log_posterior(self, X: np.ndarray, log_prob: np.ndarray) -> np.ndarray:
        """Normalised rows of the weighted log-densities ``log_prob`` of ``X``.

        A point so far away that every density underflows goes wholly to
        the component nearest in Mahalanobis distance, the limit of the
        posterior (:func:`lfdtext.gaussian.normalise_log_rows`).
        """
        prec = self.precisions_cholesky_
        with np.errstate(divide="ignore"):
            log_w = np.log(self.weights_)
        return normalise_log_rows(log_prob, X, prec,
                                  np.einsum("kd,kde->ke", self.means_, prec), log_w)

    def _em_run(self, X: np.ndarray, k: int, rng: np.random.Generator, init: str,
                max_iter: int, tol: float, reg: float) -> _Run:
        resp = initial_responsibilities(X, k, rng, init)
        weights, means, covs = _m_step(X, resp, reg)
        prec = _precision_cholesky(cholesky_factors(covs, "covariances (during EM)"))
        log_resp, ll = self._e_step(X, np.log(weights), means, prec)
        history = [ll]
        converged = False
        n_iter = 0
        for n_iter in range(1, max_iter + 1):
            weights, means, covs = _m_step(X, np.exp(log_resp), reg)
            prec = _precision_cholesky(cholesky_factors(covs, "covariances (during EM)"))
            previous = ll
            log_resp, ll = self._e_step(X, np.log(weights), means, prec)
            history.append(ll)
            if abs(ll - previous) < tol:
                converged = True
                break
        return _Run(ll, weights, means, covs, n_iter, converged, history)

    def fit(self, X: Any, y: Any = None) -> Self:
        """Estimate the mixture's parameters from the rows of ``X``.

        Parameters
        ----------
        X : array_like of shape (N, D)
            Training points (finite values; not modified).
        y : ignored
            Accepted so that the mixture fits in a scikit-learn ``Pipeline``.

        Returns
        -------
        self
            Fitted.
        """
        X = check_array(X, "X", ndim=2)
        n = X.shape[0]
        check_has_features(X)
        check_magnitude(X, "X")
        with np.errstate(over="ignore", invalid="ignore"):
            spread = np.sum((X - X.mean(axis=0)) ** 2)
        if not np.isfinite(spread):
            raise ValueError("X is too large in magnitude: its squared deviations overflow "
                             "float64; rescale X")
        k = check_int(self.n_components, "n_components", minimum=1)
        if k > n:
            raise ValueError(
                f"n_components must be <= the number of samples in X ({n}), got {k}"
            )
        n_init = check_int(self.n_init, "n_init", minimum=1)
        max_iter = check_int(self.max_iter, "max_iter", minimum=1)
        tol = check_float(self.tol, "tol", minimum=0.0)
        reg = check_float(self.reg_covar, "reg_covar", minimum=0.0)
        init = self._check_init()
        self._check_extra_params()
        rng = check_random_state(self.random_state)

        best: _Run | None = None
        for _ in range(n_init):
            run = self._em_run(X, k, rng, init, max_iter, tol, reg)
            if best is None or run.score > best.score:
                best = run
        assert best is not None
        self._set_parameters(best.weights, best.means, best.covariances)
        self.n_iter_ = int(best.n_iter)
        self.converged_ = bool(best.converged)
        self.lower_bound_ = float(best.score)
        self._finish_fit(best)
        if not best.converged:
            warnings.warn(
                f"EM did not converge in max_iter={max_iter} iterations (tol={tol}); "
                "increase max_iter or tol",
                ConvergenceWarning,
                stacklevel=2,
            )
        return self

    def _set_parameters(self, weights: np.ndarray, means: np.ndarray,
                        covariances: np.ndarray) -> None:
        self.weights_ = np.array(weights, dtype=np.float64)
        self.means_ = np.array(means, dtype=np.float64)
        self.covariances_ = np.array(covariances, dtype=np.float64)
        self.covariances_cholesky_ = cholesky_factors(self.covariances_, "covariances")
        self.precisions_cholesky_ = _precision_cholesky(self.covariances_cholesky_)
        self.n_features_in_ = int(self.means_.shape[1])

    @classmethod
    def from_parameters(cls, weights: Any, means: Any, covariances: Any,
                        **params: Any) -> Self:
        """A ready-to-use mixture with the given parameters (no fitting).

        Parameters
        ----------
        weights : array_like of shape (K,)
            Non-negative mixing weights summing to one within 1e-8 (they are
            renormalised to sum exactly to one).
        means : array_like of shape (K, D)
        covariances : array_like of shape (K, D, D)
            Symmetric positive definite matrices.
        **params
            Other constructor parameters (``random_state``, ``reg_covar``, ...).
        """
        w, mu, cov = mixture_parameters(weights, means, covariances)
        params = dict(params)
        params["n_components"] = w.shape[0]
        model = cls(**params)
        model._set_parameters(w, mu, cov)
        model.n_iter_ = 0
        model.converged_ = False
        model.lower_bound_ = float("nan")
        return model

    # ------------------------------------------------------------ densities
    def _check_X(self, X: Any, name: str = "X") -> np.ndarray:
        check_is_fitted(self, "weights_")
        X = check_array(X, name, ndim=2)
        check_n_features(self, X, name)
        return X

    def score_samples(self, X: Any) -> np.ndarray:
        """Log-likelihood of every row of ``X``; shape (N,).

        Notes
        -----
        For :class:`lfdtext.mixture.GMM`: implements Eq. (1) of Chatzis et al. (2012),
        evaluated by log-sum-exp; book: chapter
        :doc:`Gaussian mixture models </notebooks/gmm>`, eqs. :math:numref:`eq-gmm-density` and
        :math:numref:`eq-logsumexp`. :class:`lfdtext.quantum.QGMM` overrides it.
        """
        return self._score_samples(self._check_X(X))

    def score(self, X: Any, y: Any = None) -> float:
        """Mean log-likelihood per sample of the rows of ``X`` (``y`` is ignored).

        Notes
        -----
        For :class:`lfdtext.mixture.GMM`: implements Eq. (16) of Li et al. (2019)
        divided by ``N``; book: chapter :doc:`Gaussian mixture models </notebooks/gmm>`, eq.
        :math:numref:`eq-loglik`.
        """
        return float(np.mean(self.score_samples(X)))

    def predict_proba(self, X: Any) -> np.ndarray:
        """Component responsibilities of every row of ``X``; shape (N, K).

        Notes
        -----
        For :class:`lfdtext.mixture.GMM`: implements Eq. (9.23) of Bishop (2006), the
        E-step; book: chapter :doc:`Gaussian mixture models </notebooks/gmm>`, eq.
        :math:numref:`eq-estep`. :class:`lfdtext.quantum.QGMM`
        overrides it.
        """
        return self._responsibilities(self._check_X(X))

    def predict(self, X: Any) -> np.ndarray:
        """Component with the largest responsibility for every row; shape (N,)."""
        return np.argmax(self.predict_proba(X), axis=1)

    def n_parameters(self) -> int:
        """Free parameters: ``K - 1 + K D + K D (D + 1) / 2``."""
        check_is_fitted(self, "weights_")
        k, d = self.means_.shape
        return int(k - 1 + k * d + k * d * (d + 1) // 2)

    @property
    def n_components_(self) -> int:
        """Number of components of the fitted model."""
        check_is_fitted(self, "weights_")
        return int(self.weights_.shape[0])

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "weights_"

    def _state_arrays(self) -> dict[str, np.ndarray]:
        """The fitted arrays (also saved, under a prefix, inside a GMR's file)."""
        return {
            "weights": self.weights_,
            "means": self.means_,
            "covariances": self.covariances_,
            "n_iter": np.array(self.n_iter_),
            "converged": np.array(self.converged_),
            "lower_bound": np.array(self.lower_bound_),
        }

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        return self._state_arrays(), json_safe_params(self.get_params())

    def _restore_extra(self, state: SavedState) -> None:
        """Restore subclass attributes written by ``_state_arrays`` (none by default)."""

    @classmethod
    def _from_state(cls, state: SavedState) -> Self:
        """Rebuild a model from saved arrays, validating them as ``fit`` validates data.

        Raises ValueError (without the file name; :meth:`load` adds it).
        """
        model = state.build(cls)
        raw = [state.array(n) for n in ("weights", "means", "covariances")]
        w, mu, cov = mixture_parameters(*raw, tidy=False)
        check_weights(w, state.prefix + "weights")
        check_spd(cov, state.prefix + "covariances")
        state.agrees("n_components", w.shape[0], f"the {w.shape[0]} saved weights")
        model._set_parameters(w, mu, cov)
        model.n_iter_ = state.scalar("n_iter", int, minimum=0)
        model.converged_ = state.scalar("converged", bool)
        model.lower_bound_ = state.scalar("lower_bound", float, allow_nan=True)
        model._restore_extra(state)
        return model
