"""Gaussian mixture models fitted by expectation-maximisation.

A :class:`GMM` with ``K`` full-covariance components models a density on
``R^D`` as

.. math::

    p(x) = \\sum_{k=1}^K \\pi_k \\, \\mathcal N(x \\mid \\mu_k, \\Sigma_k).

:meth:`GMM.fit` estimates ``(pi, mu, Sigma)`` by EM (Dempster et al., 1977)
started from k-means++ seeding (Arthur & Vassilvitskii, 2007). Everything is
computed in the log domain with Cholesky factors, so that responsibilities
of points far from every component are still well defined.

Besides fitting, a GMM can be conditioned on some of its dimensions
(:meth:`GMM.condition`, the step behind Gaussian mixture regression) and
marginalised (:meth:`GMM.marginal`); both return new GMMs.
"""
from __future__ import annotations

import os
import warnings
from typing import Any

import numpy as np
from scipy.cluster.vq import kmeans2, vq

from lfdtext.base import BaseEstimator, check_is_fitted
from lfdtext.gaussian import cholesky_factors
from lfdtext.persistence import json_safe_params, load_model, save_model
from lfdtext.validation import (
    check_array,
    check_float,
    check_indices,
    check_int,
    check_random_state,
)

__all__ = ["GMM", "ConvergenceWarning"]

_LOG_2PI = float(np.log(2.0 * np.pi))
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


def _triangular_inverse(chol: np.ndarray) -> np.ndarray:
    """Inverses of a stack of lower-triangular matrices, shape (K, D, D).

    One batched LAPACK call (``numpy.linalg.inv``) with the roundoff above
    the diagonal cleared; for the small matrices of mixture models this is
    far cheaper than one ``scipy.linalg.solve_triangular`` call per matrix.
    """
    return np.tril(np.linalg.inv(chol))


def _precision_cholesky(chol: np.ndarray) -> np.ndarray:
    """Upper factors ``P_k = L_k^{-T}`` so that ``Sigma_k^{-1} = P_k P_k^T``."""
    return np.ascontiguousarray(np.swapaxes(_triangular_inverse(chol), 1, 2))


def _log_gaussian_prec(X: np.ndarray, means: np.ndarray, prec_chol: np.ndarray) -> np.ndarray:
    """``log N(x_n | mu_k, Sigma_k)`` as an (N, K) array, from precision factors.

    With ``Sigma^{-1} = P P^T`` the Mahalanobis term is ``||(x - mu)^T P||^2``
    and ``-1/2 log|Sigma| = sum_i log P_ii``.
    """
    n, d = X.shape
    # (K, N, D): one small matrix product per component, batched by numpy.
    y = np.matmul(X, prec_chol)
    y -= np.einsum("kd,kde->ke", means, prec_chol)[:, None, :]
    maha = np.einsum("knd,knd->nk", y, y)
    half_log_det = np.log(np.diagonal(prec_chol, axis1=1, axis2=2)).sum(axis=1)
    return half_log_det - 0.5 * (maha + d * _LOG_2PI)


def _m_step(X: np.ndarray, resp: np.ndarray, reg_covar: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights, means and covariances maximising the expected log-likelihood.

    A component whose responsibilities have (almost) vanished keeps a tiny
    positive weight, a finite mean and ``reg_covar`` on its diagonal, so the
    next E-step stays finite.
    """
    n, d = X.shape
    nk = resp.sum(axis=0) + _EPS
    means = (resp.T @ X) / nk[:, None]
    k = means.shape[0]
    covs = np.empty((k, d, d))
    diag = np.arange(d)
    for j in range(k):
        diff = X - means[j]
        covs[j] = (resp[:, j, None] * diff).T @ diff / nk[j]
        covs[j][diag, diag] += reg_covar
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


# ---------------------------------------------------------------- the model
class GMM(BaseEstimator):
    """Gaussian mixture model with full covariances, fitted by EM.

    Parameters
    ----------
    n_components : int
        Number of Gaussian components ``K`` (``1 <= K <= n_samples``).
    n_init : int, default 1
        Number of EM runs from different initialisations; the run with the
        highest final log-likelihood is kept.
    max_iter : int, default 100
        Maximum number of EM iterations per run.
    tol : float, default 1e-6
        EM stops when the mean log-likelihood per sample changes by less than
        ``tol`` between two iterations.
    reg_covar : float, default 1e-6
        Added to the diagonal of every covariance matrix (keeps them positive
        definite when a component sits on few points).
    init : {"kmeans++", "kmeans", "random"}, default "kmeans++"
        How the first responsibilities are chosen: ``"kmeans++"`` assigns each
        point to the nearest of ``K`` k-means++ seeds; ``"kmeans"`` runs
        k-means (Lloyd's iterations, from k-means++ seeds) and uses its
        clusters; ``"random"`` assigns each point to the nearest of ``K``
        distinct data points drawn uniformly. Seeding and k-means use
        :func:`scipy.cluster.vq.kmeans2`.
    random_state : None, int or numpy.random.Generator
        Seed of the initialisation (and the default seed of :meth:`sample`).

    Attributes
    ----------
    weights_ : ndarray of shape (K,)
        Mixing weights ``pi_k`` (non-negative, sum to one).
    means_ : ndarray of shape (K, D)
    covariances_ : ndarray of shape (K, D, D)
    covariances_cholesky_ : ndarray of shape (K, D, D)
        Lower Cholesky factors ``L_k`` with ``Sigma_k = L_k L_k^T``.
    precisions_cholesky_ : ndarray of shape (K, D, D)
        Upper factors ``P_k = L_k^{-T}`` with ``Sigma_k^{-1} = P_k P_k^T``
        (the convention of scikit-learn's ``GaussianMixture``).
    n_iter_ : int
        EM iterations of the kept run (0 for :meth:`from_parameters`).
    converged_ : bool
        Whether the kept run reached ``tol`` (False for :meth:`from_parameters`).
    lower_bound_ : float
        Mean log-likelihood per sample of the training data under the final
        parameters (NaN for :meth:`from_parameters`).
    n_features_in_ : int
        Dimension ``D``.

    Notes
    -----
    One EM iteration is an M-step followed by an E-step; ``n_iter_`` counts
    them after the initial M-step from the hard k-means responsibilities, and
    the convergence test compares the mean log-likelihoods of two successive
    parameter sets. A component whose responsibilities vanish is kept with a
    tiny weight and ``reg_covar`` on its diagonal (no NaN can appear); with
    ``reg_covar=0`` a covariance that becomes singular raises ValueError.

    Subclasses (such as the quantum mixture of :mod:`lfdtext.quantum`) may
    replace the private hooks ``_e_step(X, log_weights, means, prec) ->
    (log_resp, mean_ll)``, ``_em_run`` and ``_weighted_log_prob``; their
    signatures are kept stable.

    Examples
    --------
    >>> import numpy as np
    >>> from lfdtext import GMM
    >>> rng = np.random.default_rng(0)
    >>> X = np.vstack([rng.normal(size=(100, 2)), rng.normal(size=(100, 2)) + 5.0])
    >>> gmm = GMM(2, random_state=0).fit(X)
    >>> gmm.means_.shape, gmm.converged_
    ((2, 2), True)
    """

    def __init__(self, n_components: int, *, n_init: int = 1, max_iter: int = 100,
                 tol: float = 1e-6, reg_covar: float = 1e-6, init: str = "kmeans++",
                 random_state: Any = None) -> None:
        self.n_components = n_components
        self.n_init = n_init
        self.max_iter = max_iter
        self.tol = tol
        self.reg_covar = reg_covar
        self.init = init
        self.random_state = random_state

    # ------------------------------------------------------------ fitting
    def _check_init(self) -> str:
        if not isinstance(self.init, str) or self.init not in _INITS:
            raise ValueError(f"init must be one of {list(_INITS)}, got {self.init!r}")
        return self.init

    def _initial_responsibilities(self, X: np.ndarray, k: int, rng: np.random.Generator,
                                  init: str) -> np.ndarray:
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

    def _e_step(self, X: np.ndarray, log_weights: np.ndarray, means: np.ndarray,
                prec: np.ndarray) -> tuple[np.ndarray, float]:
        log_prob = _log_gaussian_prec(X, means, prec)
        log_prob += log_weights
        norm = _logsumexp(log_prob, axis=1)
        log_prob -= norm[:, None]
        return log_prob, float(norm.mean())

    def _em_run(self, X: np.ndarray, k: int, rng: np.random.Generator, init: str,
                max_iter: int, tol: float, reg: float) -> tuple[Any, ...]:
        resp = self._initial_responsibilities(X, k, rng, init)
        weights, means, covs = _m_step(X, resp, reg)
        prec = _precision_cholesky(cholesky_factors(covs, "covariances (during EM)"))
        log_resp, ll = self._e_step(X, np.log(weights), means, prec)
        converged = False
        n_iter = 0
        for n_iter in range(1, max_iter + 1):
            weights, means, covs = _m_step(X, np.exp(log_resp), reg)
            prec = _precision_cholesky(cholesky_factors(covs, "covariances (during EM)"))
            previous = ll
            log_resp, ll = self._e_step(X, np.log(weights), means, prec)
            if abs(ll - previous) < tol:
                converged = True
                break
        return ll, weights, means, covs, n_iter, converged

    def fit(self, X: Any) -> "GMM":
        """Estimate the mixture's parameters from the rows of ``X`` by EM.

        Parameters
        ----------
        X : array_like of shape (N, D)
            Training points (finite values; not modified).

        Returns
        -------
        GMM
            ``self``, fitted.
        """
        X = check_array(X, "X", ndim=2)
        n = X.shape[0]
        if X.shape[1] == 0:
            raise ValueError(f"X must have at least one column, got shape {X.shape}")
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
        rng = check_random_state(self.random_state)

        best = None
        for _ in range(n_init):
            run = self._em_run(X, k, rng, init, max_iter, tol, reg)
            if best is None or run[0] > best[0]:
                best = run
        ll, weights, means, covs, n_iter, converged = best
        self._set_parameters(weights, means, covs)
        self.n_iter_ = int(n_iter)
        self.converged_ = bool(converged)
        self.lower_bound_ = float(ll)
        if not converged:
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
                        **params: Any) -> "GMM":
        """A ready-to-use GMM with the given parameters (no fitting).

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

        Returns
        -------
        GMM
        """
        w = check_array(weights, "weights", ndim=1)
        k = w.shape[0]
        if np.any(w < 0):
            raise ValueError("weights must be non-negative")
        total = w.sum()
        if abs(total - 1.0) > 1e-8:
            raise ValueError(f"weights must sum to 1 (within 1e-8), got sum {total!r}")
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
        cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
        params = dict(params)
        params["n_components"] = k
        model = cls(**params)
        model._set_parameters(w, mu, cov)
        model.n_iter_ = 0
        model.converged_ = False
        model.lower_bound_ = float("nan")
        return model

    # ------------------------------------------------------------ densities
    def _check_X(self, X: Any, name: str = "X") -> np.ndarray:
        check_is_fitted(self, "weights_")
        return check_array(X, name, ndim=2, n_columns=self.n_features_in_)

    def _weighted_log_prob(self, X: np.ndarray) -> np.ndarray:
        return (_log_gaussian_prec(X, self.means_, self.precisions_cholesky_)
                + np.log(self.weights_))

    def score_samples(self, X: Any) -> np.ndarray:
        """Log-density ``log p(x_n)`` of every row of ``X``; shape (N,)."""
        X = self._check_X(X)
        return _logsumexp(self._weighted_log_prob(X), axis=1)

    def score(self, X: Any) -> float:
        """Mean log-likelihood per sample of the rows of ``X``."""
        return float(np.mean(self.score_samples(X)))

    def predict_proba(self, X: Any) -> np.ndarray:
        """Posterior component probabilities (responsibilities); shape (N, K)."""
        X = self._check_X(X)
        lp = self._weighted_log_prob(X)
        return np.exp(lp - _logsumexp(lp, axis=1, keepdims=True))

    def predict(self, X: Any) -> np.ndarray:
        """Most probable component of every row of ``X``; shape (N,)."""
        X = self._check_X(X)
        return np.argmax(self._weighted_log_prob(X), axis=1)

    def n_parameters(self) -> int:
        """Free parameters: ``K - 1 + K D + K D (D + 1) / 2``."""
        check_is_fitted(self, "weights_")
        k, d = self.means_.shape
        return int(k - 1 + k * d + k * d * (d + 1) // 2)

    def bic(self, X: Any) -> float:
        """Bayesian information criterion ``-2 log L + p log N`` (lower is better)."""
        X = self._check_X(X)
        n = X.shape[0]
        return float(-2.0 * self.score(X) * n + self.n_parameters() * np.log(n))

    def aic(self, X: Any) -> float:
        """Akaike information criterion ``-2 log L + 2 p`` (lower is better)."""
        X = self._check_X(X)
        return float(-2.0 * self.score(X) * X.shape[0] + 2.0 * self.n_parameters())

    # ------------------------------------------------------------ sampling
    def sample(self, n_samples: int = 1, random_state: Any = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """Draw points from the mixture.

        Parameters
        ----------
        n_samples : int, default 1
        random_state : None, int or Generator
            Seed; ``None`` uses the model's ``random_state``.

        Returns
        -------
        X : ndarray of shape (n_samples, D)
        labels : ndarray of shape (n_samples,)
            The component each point was drawn from.
        """
        check_is_fitted(self, "weights_")
        n = check_int(n_samples, "n_samples", minimum=1)
        rng = check_random_state(self.random_state if random_state is None else random_state)
        cdf = np.cumsum(self.weights_)
        labels = np.minimum(np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right"),
                            self.n_components_ - 1)
        z = rng.standard_normal((n, self.n_features_in_))
        X = self.means_[labels] + np.einsum("nde,ne->nd", self.covariances_cholesky_[labels], z)
        return X, labels

    @property
    def n_components_(self) -> int:
        """Number of components of the fitted model."""
        check_is_fitted(self, "weights_")
        return int(self.weights_.shape[0])

    # ------------------------------------------------------------ structure
    def condition(self, in_idx: Any, x: Any) -> "GMM":
        """The mixture over the other dimensions given ``x[in_idx] = x``.

        For every component, with ``i`` the conditioning and ``o`` the
        remaining dimensions (in increasing order),

        .. math::

            \\mu_{o|i} = \\mu_o + \\Sigma_{oi}\\Sigma_{ii}^{-1}(x - \\mu_i),\\quad
            \\Sigma_{o|i} = \\Sigma_{oo} - \\Sigma_{oi}\\Sigma_{ii}^{-1}\\Sigma_{io},

        and the weights become ``pi_k N(x | mu_i, Sigma_ii) / sum_j (...)``.

        Parameters
        ----------
        in_idx : sequence of int
            Conditioning dimensions (at least one dimension must remain).
        x : array_like of shape (len(in_idx),)
            The conditioning point.

        Returns
        -------
        GMM
            A mixture over ``D - len(in_idx)`` dimensions.
        """
        check_is_fitted(self, "weights_")
        d = self.n_features_in_
        i = check_indices(in_idx, "in_idx", d)
        if i.size == d:
            raise ValueError("in_idx must leave at least one dimension to condition")
        o = np.setdiff1d(np.arange(d), i)
        xv = check_array(x, "x", ndim=(0, 1), min_rows=0).reshape(-1)
        if xv.size != i.size:
            raise ValueError(f"x must have {i.size} value(s) (one per in_idx), got {xv.size}")
        S = self.covariances_
        S_ii = S[:, i][:, :, i]
        S_oi = S[:, o][:, :, i]
        S_oo = S[:, o][:, :, o]
        L = cholesky_factors(S_ii, "covariances")
        Linv = _triangular_inverse(L)
        z = np.einsum("kab,kb->ka", Linv, xv - self.means_[:, i])   # L^-1 (x - mu_i)
        W = Linv @ np.swapaxes(S_oi, 1, 2)                            # L^-1 S_io
        means = self.means_[:, o] + np.einsum("kba,kb->ka", W, z)     # mu_o + S_oi S_ii^-1 (x - mu_i)
        covs = S_oo - np.swapaxes(W, 1, 2) @ W
        log_w = (np.log(self.weights_) - 0.5 * np.einsum("ka,ka->k", z, z)
                 - np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
                 - 0.5 * i.size * _LOG_2PI)
        weights = np.exp(log_w - _logsumexp(log_w))
        covs = 0.5 * (covs + np.swapaxes(covs, 1, 2))
        return type(self).from_parameters(weights, means, covs, **self.get_params())

    def marginal(self, idx: Any) -> "GMM":
        """The mixture over the dimensions ``idx`` (in the given order)."""
        check_is_fitted(self, "weights_")
        j = check_indices(idx, "idx", self.n_features_in_)
        return type(self).from_parameters(
            self.weights_, self.means_[:, j], self.covariances_[:, j][:, :, j],
            **self.get_params(),
        )

    # ------------------------------------------------------------ persistence
    def _state_arrays(self) -> dict[str, np.ndarray]:
        return {
            "weights": self.weights_,
            "means": self.means_,
            "covariances": self.covariances_,
            "n_iter": np.array(self.n_iter_),
            "converged": np.array(self.converged_),
            "lower_bound": np.array(self.lower_bound_),
        }

    @classmethod
    def _from_state(cls, arrays: dict[str, np.ndarray], params: dict[str, Any],
                    prefix: str = "") -> "GMM":
        model = cls(**params)
        model._set_parameters(arrays[prefix + "weights"], arrays[prefix + "means"],
                              arrays[prefix + "covariances"])
        model.n_iter_ = int(arrays[prefix + "n_iter"])
        model.converged_ = bool(arrays[prefix + "converged"])
        model.lower_bound_ = float(arrays[prefix + "lower_bound"])
        return model

    def save(self, path: str | os.PathLike) -> None:
        """Write the fitted model to ``path`` (a plain ``.npz``, see :mod:`lfdtext.persistence`)."""
        check_is_fitted(self, "weights_")
        save_model(path, "GMM", self._state_arrays(), json_safe_params(self.get_params()))

    @classmethod
    def load(cls, path: str | os.PathLike) -> "GMM":
        """Read a model written by :meth:`save`; raises ValueError for other kinds."""
        arrays, params = load_model(path, "GMM")
        try:
            return cls._from_state(arrays, params)
        except (KeyError, TypeError) as exc:
            raise ValueError(f"path: {path!r} is an incomplete GMM file ({exc!r})") from None
