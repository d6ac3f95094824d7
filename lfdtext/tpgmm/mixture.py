"""The task-parameterised mixture, Eq. (2) of :mod:`lfdtext.tpgmm`, and its EM."""
from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from lfdtext._em import _hard_responsibilities, initial_responsibilities
from lfdtext.base import BaseEstimator, SaveLoadMixin, check_is_fitted
from lfdtext.gaussian import Gaussian, product
from lfdtext.mixture import GMM, ConvergenceWarning
from lfdtext.persistence import SavedState, json_safe_params
from lfdtext.tpgmm.frames import _check_query_frames, _prepare
from lfdtext.validation import check_array, check_float, check_int, check_random_state

__all__ = ["TPGMM", "ConvergenceWarning"]

_INITS = ("kmeans++", "kmeans", "time")
_EPS = 10.0 * np.finfo(np.float64).eps


def _logsumexp(a: np.ndarray, axis: int = -1) -> np.ndarray:
    """``log(sum(exp(a)))`` along ``axis``, shifted by the maximum (all ``-inf`` gives ``-inf``)."""
    top = np.max(a, axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    return np.squeeze(np.log(np.sum(np.exp(a - top), axis=axis, keepdims=True)) + top, axis=axis)


# ---------------------------------------------------------------- EM pieces
def _frame_log_densities(Z: np.ndarray, means: np.ndarray, covs: np.ndarray) -> np.ndarray:
    """``sum_p log N(z_pn | mu_pk, Sigma_pk)``, the log of the product in Eq. (2); (N, K)."""
    lp = Gaussian(means[0], covs[0]).log_pdf(Z[0])         # (K, N)
    for p in range(1, Z.shape[0]):
        lp += Gaussian(means[p], covs[p]).log_pdf(Z[p])
    return lp.T


def _m_step(Z: np.ndarray, resp: np.ndarray, reg: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shared weights and per-frame means and covariances from responsibilities (N, K)."""
    p, n, d = Z.shape
    nk = resp.sum(axis=0) + _EPS
    means = np.matmul(resp.T, Z) / nk[:, None]               # (P, K, D)
    k = resp.shape[1]
    covs = np.empty((p, k, d, d))
    for f in range(p):              # centred sums, one BLAS product per frame and component
        for j in range(k):
            diff = Z[f] - means[f, j]
            covs[f, j] = (resp[:, j, None] * diff).T @ diff / nk[j]
    covs = 0.5 * (covs + np.swapaxes(covs, -1, -2))
    covs[..., np.arange(d), np.arange(d)] += reg
    return nk / nk.sum(), means, covs


#: half-width of the random shift of each inner bin boundary in the restarts of
#: ``init="time"``, as a fraction of a bin (bins keep at least 0.2 of a bin each)
_TIME_JITTER = 0.4


def _time_labels(lengths: list[int], k: int, rng: np.random.Generator | None = None
                 ) -> np.ndarray:
    """Split every demonstration's steps into ``k`` bins of its phase (label = bin).

    Without ``rng`` the bins are equal, step ``i`` of ``T`` going to bin
    ``floor(i k / T)``; with ``rng`` each inner boundary ``j / k`` is moved by
    a uniform draw of at most ``_TIME_JITTER / k`` (the same boundaries for
    every demonstration), so that restarts start from different phases.
    """
    if rng is None:
        return np.concatenate([(np.arange(t) * k) // t for t in lengths]).astype(np.intp)
    edges = (np.arange(1, k) + rng.uniform(-_TIME_JITTER, _TIME_JITTER, k - 1)) / k
    return np.concatenate([np.searchsorted(edges, np.arange(t) / t, side="right")
                           for t in lengths]).astype(np.intp)


# ---------------------------------------------------------------- the mixture
class TPGMM(SaveLoadMixin, BaseEstimator):
    """Task-parameterised Gaussian mixture model, fitted by EM over frames.

    Parameters
    ----------
    n_components : int, default 3
        Number of components ``K``. The default is the canonical case's
        choice: the reaching movements of the TP-GMM chapter
        (:mod:`lfdtext.experiments.tpgmm`, two frames, five data sets of four
        demonstrations, each demonstration reproduced from the other three),
        where TP-GMR in the default order (product, then GMR) had the
        lowest mean held-out RMSE at K = 3: 0.406, 0.350, 0.362, 0.411,
        0.415, 0.424 for K = 2, 3, 4, 5, 6, 8. (GMR in every frame, then the
        product, kept improving up to K = 6: 0.345, 0.325, 0.298, 0.285,
        0.274, 0.280.)
    n_init : int, default 1
        EM runs from different initialisations; the one of highest
        likelihood is kept. With ``init="time"`` the first run starts from
        equal bins and every further run from bins whose inner boundaries are
        moved at random by up to 0.4 of a bin; with the k-means inits every
        run draws new seeds. (On the canonical case described under
        ``init``, seed 0, five such starts ended within 0.0011 of each other
        in mean log-likelihood per sample, and ``n_init=5`` left the
        reproduction error of seeds 0-9 at 0.0050: equal bins already find
        the optimum there.)
    max_iter : int, default 100
    tol : float, default 1e-6
        EM stops when the mean log-likelihood per sample changes by less.
    reg_covar : float, default 1e-6
        Added to the diagonal of every frame covariance.
    init : {"time", "kmeans++", "kmeans"}, default "time"
        First responsibilities. ``"time"``: every demonstration's steps split
        into ``K`` equal bins of its phase, component ``k`` taking bin ``k`` of
        each (as Calinon's reference implementation starts its TP-GMMs);
        ``"kmeans++"``: nearest of ``K`` k-means++ seeds (``"kmeans"``: the
        clusters of k-means from them) on the concatenated local views of all
        frames, as :class:`lfdtext.mixture.GMM` does on its data. The
        k-means inits suit samples that are not sequences.

        Why ``"time"`` is the default: demonstrations are sequences, and on
        the canonical case -- a movement of size about 0.5 carried by one
        moving frame, plus one irrelevant frame whose origins vary with
        standard deviation 2 (five demonstrations of 100 steps, ``K = 6``,
        TP-GMR on time) -- k-means++ groups the samples by demonstration
        (the irrelevant frame's views dominate the distances) rather than by
        phase. Over 10 seeds (0-9) the root-mean-square error of reproducing
        the model's own training demonstrations was 1.33 (std 1.26) with
        ``"kmeans++"`` and 0.0050 (std 0.0001, the noise level 0.005) with
        ``"time"``, and on new frames 4.52 (std 2.32) against 0.0052
        (std 0.0001) (product-then-GMR order; GMR in every frame first:
        0.039 against 0.0050 on the training frames).
    random_state : None, int or numpy.random.Generator

    Attributes
    ----------
    weights_ : ndarray of shape (K,)
    means_ : ndarray of shape (P, K, D)
        ``mu_pk``, component ``k`` seen from frame ``p``.
    covariances_ : ndarray of shape (P, K, D, D)
    n_frames_ : int
    n_features_in_ : int
    n_iter_, converged_, lower_bound_
        As for :class:`lfdtext.mixture.GMM` (``lower_bound_`` is the mean
        log-likelihood (2) per sample).

    Notes
    -----
    With one frame that is the identity, Eq. (2) is a plain GMM, the local
    views are the data, and the initialisation draws from the generator
    exactly as :class:`lfdtext.mixture.GMM` does: ``TPGMM(K, init="kmeans++",
    random_state=s)`` and ``GMM(K, random_state=s)`` then run the same EM (the tests check the
    log-likelihoods agree to 1e-8). A ``ConvergenceWarning`` is issued when
    EM stops at ``max_iter``.

    References
    ----------
    Calinon, S. (2016). A tutorial on task-parameterized movement learning
    and retrieval. *Intelligent Service Robotics* 9(1), 1-29.

    Implements Eq. (2) of :mod:`lfdtext.tpgmm`; book: chapter
    :doc:`Task-parameterised Gaussian mixtures </notebooks/tpgmm>`, Eqs.
    :math:numref:`eq-tp-likelihood`,
    :math:numref:`eq-tp-estep` and :math:numref:`eq-tp-mstep`; :meth:`to_gmm` implements Eq.
    :math:numref:`eq-tp-world`.
    """

    def __init__(self, n_components: int = 3, *, n_init: int = 1, max_iter: int = 100,
                 tol: float = 1e-6, reg_covar: float = 1e-6, init: str = "time",
                 random_state: int | np.random.Generator | None = None) -> None:
        self.n_components = n_components
        self.n_init = n_init
        self.max_iter = max_iter
        self.tol = tol
        self.reg_covar = reg_covar
        self.init = init
        self.random_state = random_state

    # ------------------------------------------------------------ fitting
    def _initial_responsibilities(self, Z: np.ndarray, lengths: list[int], k: int,
                                  rng: np.random.Generator, init: str,
                                  restart: int = 0) -> np.ndarray:
        Y = np.ascontiguousarray(np.swapaxes(Z, 0, 1)).reshape(Z.shape[1], -1)
        if init == "time":     # equal bins first, jittered boundaries in the restarts
            labels = _time_labels(lengths, k, rng if restart > 0 else None)
            centers = np.stack([Y[labels == j].mean(axis=0) if np.any(labels == j)
                                else Y.mean(axis=0) for j in range(k)])
        else:                    # "kmeans++" or "kmeans", as for every mixture here
            return initial_responsibilities(Y, k, rng, init)
        return _hard_responsibilities(np.asarray(labels, dtype=np.intp), Y, centers, k)

    @staticmethod
    def _e_step(Z: np.ndarray, weights: np.ndarray, means: np.ndarray, covs: np.ndarray
                ) -> tuple[np.ndarray, float]:
        lp = _frame_log_densities(Z, means, covs) + np.log(weights)
        norm = _logsumexp(lp, axis=1)
        return lp - norm[:, None], float(norm.mean())

    def _em_run(self, Z: np.ndarray, lengths: list[int], k: int, rng: np.random.Generator,
                init: str, max_iter: int, tol: float, reg: float, restart: int = 0
                ) -> tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray], int, bool]:
        resp = self._initial_responsibilities(Z, lengths, k, rng, init, restart)
        params = _m_step(Z, resp, reg)
        log_resp, ll = self._e_step(Z, *params)
        converged, n_iter = False, 0
        for n_iter in range(1, max_iter + 1):
            params = _m_step(Z, np.exp(log_resp), reg)
            previous = ll
            log_resp, ll = self._e_step(Z, *params)
            if abs(ll - previous) < tol:
                converged = True
                break
        return ll, params, n_iter, converged

    def fit(self, X: Any, A: Any, b: Any) -> "TPGMM":
        """Fit Eq. (2) by EM on the local views of all frames.

        Parameters
        ----------
        X : array_like of shape (M, T, D), or list of M arrays (T_m, D)
            Demonstrations.
        A : array_like of shape (M, P, D, D) or (M, T, P, D, D), or a list
            of M arrays (P, D, D) or (T_m, P, D, D)
            Invertible frame matrices (fixed or time-varying).
        b : array_like of shape (M, P, D) or (M, T, P, D), or a list
            Frame origins.

        Returns
        -------
        TPGMM
            ``self``, fitted.
        """
        _, Z, lengths = _prepare(X, A, b)
        n = Z.shape[1]
        k = check_int(self.n_components, "n_components", minimum=1)
        if k > n:
            raise ValueError(f"n_components must be <= the number of samples ({n}), got {k}")
        n_init = check_int(self.n_init, "n_init", minimum=1)
        max_iter = check_int(self.max_iter, "max_iter", minimum=1)
        tol = check_float(self.tol, "tol", minimum=0.0)
        reg = check_float(self.reg_covar, "reg_covar", minimum=0.0)
        if not isinstance(self.init, str) or self.init not in _INITS:
            raise ValueError(f"init must be one of {list(_INITS)}, got {self.init!r}")
        if self.init == "time" and k > min(lengths):
            raise ValueError(f"init='time' needs n_components <= the shortest demonstration "
                             f"({min(lengths)} steps), got {k}; for samples that are not "
                             f"sequences use init='kmeans++'")
        rng = check_random_state(self.random_state)
        best: tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray], int, bool] | None = None
        for restart in range(n_init):
            run = self._em_run(Z, lengths, k, rng, self.init, max_iter, tol, reg, restart)
            if best is None or run[0] > best[0]:
                best = run
        assert best is not None
        ll, (weights, means, covs), n_iter, converged = best
        self._set_parameters(weights, means, covs)
        self.n_iter_ = int(n_iter)
        self.converged_ = bool(converged)
        self.lower_bound_ = float(ll)
        if not converged:
            warnings.warn(f"EM did not converge in max_iter={max_iter} iterations (tol={tol}); "
                          "increase max_iter or tol", ConvergenceWarning, stacklevel=2)
        return self

    def _set_parameters(self, weights: np.ndarray, means: np.ndarray, covs: np.ndarray) -> None:
        self.weights_ = np.array(weights, dtype=np.float64)
        self.means_ = np.array(means, dtype=np.float64)
        self.covariances_ = np.array(covs, dtype=np.float64)
        # one Gaussian per frame (batch K); raises for a non-SPD covariance
        self._local = [Gaussian(m, c) for m, c in zip(self.means_, self.covariances_)]
        self.n_frames_ = int(self.means_.shape[0])
        self.n_features_in_ = int(self.means_.shape[2])

    @classmethod
    def from_parameters(cls, weights: Any, means: Any, covariances: Any,
                        **params: Any) -> "TPGMM":
        """A ready-to-use model from weights (K,), means (P, K, D) and covariances
        (P, K, D, D) (no fitting)."""
        w = check_array(weights, "weights", ndim=1)
        if np.any(w < 0) or abs(w.sum() - 1.0) > 1e-8:
            raise ValueError("weights must be non-negative and sum to 1 (within 1e-8)")
        mu = check_array(means, "means", ndim=3)
        cov = check_array(covariances, "covariances", ndim=4)
        p, k, d = mu.shape
        if k != w.shape[0] or cov.shape != (p, k, d, d):
            raise ValueError(f"means must be (P, {w.shape[0]}, D) and covariances (P, K, D, D) "
                             f"to match, got {mu.shape} and {cov.shape}")
        if p == 0:
            raise ValueError("means must hold at least one frame (P >= 1)")
        params = dict(params)
        params["n_components"] = k
        model = cls(**params)
        model._set_parameters(w / w.sum(), mu, 0.5 * (cov + np.swapaxes(cov, -1, -2)))
        model.n_iter_, model.converged_, model.lower_bound_ = 0, False, float("nan")
        return model

    # ------------------------------------------------------------ densities
    def _views(self, X: Any, A: Any, b: Any) -> np.ndarray:
        check_is_fitted(self, "weights_")
        _, Z, _ = _prepare(X, A, b)
        if Z.shape[0] != self.n_frames_ or Z.shape[2] != self.n_features_in_:
            raise ValueError(f"the model has {self.n_frames_} frame(s) in D = "
                             f"{self.n_features_in_}, the data {Z.shape[0]} in D = {Z.shape[2]}")
        return Z

    def score_samples(self, X: Any, A: Any, b: Any) -> np.ndarray:
        """``log p(x_n)`` of Eq. (2) for every step of every demonstration,
        concatenated in order; shape (N,)."""
        Z = self._views(X, A, b)
        lp = _frame_log_densities(Z, self.means_, self.covariances_) + np.log(self.weights_)
        return _logsumexp(lp, axis=1)

    def score(self, X: Any, A: Any, b: Any) -> float:
        """Mean log-likelihood per sample."""
        return float(np.mean(self.score_samples(X, A, b)))

    def predict_proba(self, X: Any, A: Any, b: Any) -> np.ndarray:
        """Responsibilities of the components for every sample; shape (N, K)."""
        Z = self._views(X, A, b)
        return np.exp(self._e_step(Z, self.weights_, self.means_, self.covariances_)[0])

    def n_parameters(self) -> int:
        """Free parameters: ``K - 1 + P K (D + D (D + 1) / 2)``."""
        check_is_fitted(self, "weights_")
        p, k, d = self.means_.shape
        return int(k - 1 + p * k * (d + d * (d + 1) // 2))

    def bic(self, X: Any, A: Any, b: Any) -> float:
        """``-2 log L + n_parameters log N`` (lower is better)."""
        s = self.score_samples(X, A, b)
        return float(-2.0 * s.sum() + self.n_parameters() * np.log(s.size))

    # ------------------------------------------------------------ new frames
    def frame_gaussians(self, A: Any, b: Any) -> list[Gaussian]:
        """Every frame's components mapped to the world frame, ``mu -> A mu + b``,
        ``Sigma -> A Sigma A^T``: a list of P Gaussians with batch (K,), or
        (N, K) for frames of shape (N, P, D, D)."""
        check_is_fitted(self, "weights_")
        A, b, varying = _check_query_frames(A, b, self.n_frames_, self.n_features_in_)
        return self._frame_gaussians(A, b, varying)

    def _frame_gaussians(self, A: np.ndarray, b: np.ndarray, varying: bool) -> list[Gaussian]:
        out = []
        for p, g in enumerate(self._local):
            if varying:
                out.append(g.transform(A[:, p, None], b[:, p, None]))
            else:
                out.append(g.transform(A[p], b[p]))
        return out

    def product_gaussians(self, A: Any, b: Any) -> Gaussian:
        """The product (3) of the frames' world Gaussians, component by component:
        batch (K,) for fixed frames, (N, K) for frames given per step."""
        gs = self.frame_gaussians(A, b)
        return product(*gs)

    def to_gmm(self, A: Any, b: Any) -> GMM:
        """The world-frame GMM for new frames ``A`` (P, D, D), ``b`` (P, D), Eq. (3)."""
        g = self.product_gaussians(A, b)
        if g.mean.ndim != 2:
            raise ValueError("to_gmm needs fixed frames A (P, D, D) and b (P, D); for frames "
                             "that vary per step use product_gaussians")
        return GMM.from_parameters(self.weights_, g.mean, g.cov,
                                   random_state=self.random_state, reg_covar=self.reg_covar)

    def frame_gmm(self, p: int) -> GMM:
        """The mixture seen from frame ``p`` alone (weights shared), a :class:`lfdtext.mixture.GMM`."""
        check_is_fitted(self, "weights_")
        p = check_int(p, "p", minimum=0, maximum=self.n_frames_ - 1)
        return GMM.from_parameters(self.weights_, self.means_[p], self.covariances_[p])

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "weights_"
    #: names of the arrays of :meth:`_state_arrays`
    _STATE_NAMES = ("weights", "means", "covariances", "n_iter", "converged", "lower_bound")

    def _state_arrays(self) -> dict[str, np.ndarray]:
        return dict(zip(self._STATE_NAMES, (
            self.weights_, self.means_, self.covariances_, np.array(self.n_iter_),
            np.array(self.converged_), np.array(self.lower_bound_))))

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        return self._state_arrays(), json_safe_params(self.get_params())

    @classmethod
    def _from_state(cls, state: SavedState) -> "TPGMM":
        """Rebuild from saved arrays: weights (K,) non-negative summing to 1, means
        (P, K, D) and SPD covariances (P, K, D, D), K agreeing with ``n_components``."""
        model = state.build(cls)
        w = state.weights("weights")
        k = w.shape[0]
        state.agrees("n_components", k, f"the {k} saved weights")
        mu = state.array("means", (None, k, None))
        p, _, d = mu.shape
        if p == 0 or d == 0:
            raise ValueError(f"{state.prefix}means must hold at least one frame and one "
                             f"dimension, got shape {mu.shape}")
        cov = state.spd("covariances", (p, k, d, d))
        model._set_parameters(w, mu, cov)
        model.n_iter_ = state.scalar("n_iter", int, minimum=0)
        model.converged_ = state.scalar("converged", bool)
        model.lower_bound_ = state.scalar("lower_bound", float, allow_nan=True)
        return model
