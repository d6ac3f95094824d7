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

References
----------
Arthur, D. and Vassilvitskii, S. (2007). k-means++: the advantages of careful
seeding. *Proceedings of the ACM-SIAM Symposium on Discrete Algorithms*.

Bishop, C. M. (2006). *Pattern Recognition and Machine Learning*. Springer
(EM for Gaussian mixtures: Sec. 9.2.2; conditioning: Eqs. (2.81)-(2.82)).

Dempster, A. P., Laird, N. M. and Rubin, D. B. (1977). Maximum likelihood from
incomplete data via the EM algorithm. *Journal of the Royal Statistical
Society B* 39(1), 1-38.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from lfdtext._em import BaseMixture, ConvergenceWarning, _logsumexp
from lfdtext.base import check_is_fitted
from lfdtext.gaussian import Gaussian, _log_gaussian_prec, _log_normalisers
from lfdtext.validation import check_array, check_indices, check_int, check_random_state

__all__ = ["GMM", "ConvergenceWarning"]


# ---------------------------------------------------------------- the model
class GMM(BaseMixture):
    """Gaussian mixture model with full covariances, fitted by EM.

    Parameters
    ----------
    n_components : int, default 8
        Number of Gaussian components ``K`` (``1 <= K <= n_samples``). The
        default is the canonical case's choice: on the letters2d
        demonstrations of G, S and C as ``(t, x, y)`` points (every 4th
        step), the mean BIC over 3 seeds for K = 1-6, 8, 10, 12 and 15 is
        lowest at K = 8 for all three letters (G: -4350 against -4130 at
        K = 6 and -4333 at K = 10; S: -5083 against -4942 and -5071; C: -4706
        against -4688 and -4675).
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

    The EM loop, restarts, convergence bookkeeping, checks and persistence
    are those of ``lfdtext._em.BaseMixture``, shared with
    :class:`lfdtext.quantum.QGMM`; this class fills its hooks with the classical
    E-step (the posterior of Bishop, 2006, Eq. (9.23)) and score.

    Implements Eq. (1) of Chatzis et al. (2012) and Eqs. (9.23)-(9.26) of
    Bishop (2006); book: chapter :doc:`Gaussian mixture models </notebooks/gmm>`, eqs.
    :math:numref:`eq-gmm-density` (the model),
    :math:numref:`eq-estep` and :math:numref:`eq-mstep` (EM in :meth:`fit`) and
    :math:numref:`eq-kmeanspp` (the
    default ``init="kmeans++"``).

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

    def __init__(self, n_components: int = 8, *, n_init: int = 1, max_iter: int = 100,
                 tol: float = 1e-6, reg_covar: float = 1e-6, init: str = "kmeans++",
                 random_state: int | np.random.Generator | None = None) -> None:
        self.n_components = n_components
        self.n_init = n_init
        self.max_iter = max_iter
        self.tol = tol
        self.reg_covar = reg_covar
        self.init = init
        self.random_state = random_state

    # ------------------------------------------------------------ fitting
    # ------------------------------------------------------------ hooks
    def _e_step(self, X: np.ndarray, log_weights: np.ndarray, means: np.ndarray,
                prec: np.ndarray) -> tuple[np.ndarray, float]:
        """Log posterior responsibilities and the mean log-likelihood per sample."""
        log_prob = _log_gaussian_prec(X, means, prec)
        log_prob += log_weights
        norm = _logsumexp(log_prob, axis=1)
        log_prob -= norm[:, None]
        return log_prob, float(norm.mean())

    def _score_samples(self, X: np.ndarray) -> np.ndarray:
        return _logsumexp(self._weighted_log_prob(X), axis=1)

    def _responsibilities(self, X: np.ndarray) -> np.ndarray:
        return np.exp(self._log_posterior(X, self._weighted_log_prob(X)))

    def fit(self, X: Any, y: Any = None) -> "GMM":
        """Estimate the mixture's parameters from the rows of ``X`` by EM.

        Implements Eqs. (9.23)-(9.26) of Bishop (2006); book: chapter
        :doc:`Gaussian mixture models </notebooks/gmm>`,
        eqs. :math:numref:`eq-estep` and :math:numref:`eq-mstep`, whose alternation never decreases
        eq. :math:numref:`eq-loglik` (eq. :math:numref:`eq-monotone`).

        Parameters
        ----------
        X : array_like of shape (N, D)
            Training points (finite values; not modified).
        y : ignored
            Accepted so that the mixture fits in a scikit-learn ``Pipeline``.

        Returns
        -------
        GMM
            ``self``, fitted.
        """
        return super().fit(X)

    def predict(self, X: Any) -> np.ndarray:
        """Most probable component of every row of ``X``; shape (N,)."""
        X = self._check_X(X)
        return np.argmax(self._log_posterior(X, self._weighted_log_prob(X)), axis=1)

    def bic(self, X: Any) -> float:
        """Bayesian information criterion ``-2 log L + p log N`` (lower is better).

        Notes
        -----
        Implements Eq. (9) of Chatzis et al. (2012); book: chapter
        :doc:`Gaussian mixture models </notebooks/gmm>`,
        eq. :math:numref:`eq-bic`.
        """
        X = self._check_X(X)
        n = X.shape[0]
        return float(-2.0 * self.score(X) * n + self.n_parameters() * np.log(n))

    def aic(self, X: Any) -> float:
        """Akaike information criterion ``-2 log L + 2 p`` (lower is better).

        Notes
        -----
        Eq. (9) of Chatzis et al. (2012) with the penalty ``2 p`` in place of
        ``p log N``; book: chapter :doc:`Gaussian mixture models </notebooks/gmm>`, the text
        after eq. :math:numref:`eq-bic`.
        """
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

    def condition(self, in_dims: Any, x: Any) -> "GMM":
        """The mixture over the other dimensions given ``x[in_dims] = x``.

        For every component, with ``i`` the conditioning and ``o`` the
        remaining dimensions (in increasing order), Eqs. (2.81)-(2.82) of
        Bishop (2006) (computed by :meth:`lfdtext.gaussian.Gaussian.condition`),

        .. math::

            \\mu_{o|i} = \\mu_o + \\Sigma_{oi}\\Sigma_{ii}^{-1}(x - \\mu_i),\\quad
            \\Sigma_{o|i} = \\Sigma_{oo} - \\Sigma_{oi}\\Sigma_{ii}^{-1}\\Sigma_{io},

        and the weights become ``pi_k N(x | mu_i, Sigma_ii) / sum_j (...)``.
        Implements Eqs. (4) and (7) of Chatzis et al. (2012); book: chapter
        :doc:`Gaussian mixture regression </notebooks/gmr>`, eq. :math:numref:`eq-gmr-density`.

        Parameters
        ----------
        in_dims : sequence of int
            Conditioning dimensions (at least one dimension must remain).
        x : array_like of shape (len(in_dims),)
            The conditioning point.

        Returns
        -------
        GMM
            A mixture over ``D - len(in_dims)`` dimensions.
        """
        check_is_fitted(self, "weights_")
        d = self.n_features_in_
        i = check_indices(in_dims, "in_dims", d)
        if i.size == d:
            raise ValueError("in_dims must leave at least one dimension to condition")
        o = np.setdiff1d(np.arange(d), i)
        xv = check_array(x, "x", ndim=(0, 1), min_rows=0).reshape(-1)
        if xv.size != i.size:
            raise ValueError(f"x must have {i.size} value(s) (one per in_dims), got {xv.size}")
        joint = Gaussian._trusted(self.means_, self.covariances_)
        means, covs, z, L = joint._condition(i, o, xv)
        log_w = (np.log(self.weights_) - 0.5 * np.einsum("ka,ka->k", z, z)
                 + _log_normalisers(L))                  # log pi_k N(x | mu_i, Sigma_ii)
        weights = np.exp(log_w - _logsumexp(log_w))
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
