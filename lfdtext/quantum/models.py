"""The quantum-statistical mixture and regression models: QGMM and QGMR.

:class:`QGMM` is a sibling of :class:`lfdtext.mixture.GMM`: both run the EM loop of
``lfdtext._em.BaseMixture``, this one with the quantum
responsibilities (Eq. (27) of Chatzis et al., 2012) in the E-step and the
approximate likelihood (23) as its score. :class:`QGMR` is
:class:`lfdtext.gmr.GMR` with the quantum weights (33) in place of the classical
responsibilities.

References
----------
Chatzis, S. P., Korkinof, D. and Demiris, Y. (2012). A quantum-statistical
approach toward robot learning by demonstration. *IEEE Transactions on
Robotics* 28(6), 1371-1381.
"""
from __future__ import annotations

from typing import Any, Literal, overload

import numpy as np

from lfdtext._em import BaseMixture, _Run
from lfdtext.gaussian import _log_gaussian_prec
from lfdtext.gmr import GMR
from lfdtext.mixture import GMM
from lfdtext.quantum._solvers import one_point_weights, solve
from lfdtext.validation import check_finite_result, check_float

__all__ = ["QGMM", "QGMR"]


# ---------------------------------------------------------------- QGMM
def _floored(d: np.ndarray) -> np.ndarray:
    """Log-weighted densities with ``-inf`` (a density that underflowed, or a
    zero weight) raised to ``-1e300``, a C-ordered copy.

    The responsibilities (27) tend to zero for such a component either way;
    the solvers of :mod:`lfdtext.quantum._secular` need finite diagonals.
    """
    return np.ascontiguousarray(np.where(np.isneginf(d), -1e300, d))


class QGMM(BaseMixture):
    """Quantum Gaussian mixture model (Chatzis et al., 2012, Sec. IV).

    The likelihood of a point is approximated by Eq. (23) of Chatzis et al.
    (2012), ``p(x) ~ tr exp(A(x)) / tr exp(-Psi)`` with
    ``-Psi = diag(log pi - gamma) + gamma 1 1^T``; it is not normalised (the
    approximation drops the exact normalising integral) and equals the GMM
    likelihood at ``gamma = 0``. Training alternates the quantum
    responsibilities (27) with the weighted estimators (24)-(26) (EM's
    M-step); unlike EM, these updates are not guaranteed to increase (23):
    the history is kept in ``log_likelihood_history_`` and ``monotone_``
    tells whether it never decreased (beyond ``1e-9`` per sample).

    Parameters
    ----------
    n_components : int, default 8
        The default of :class:`lfdtext.mixture.GMM`, so that the quantum and
        the classical model compare at equal ``K`` by default. No measurement
        singles out another value: on the letters2d demonstrations of G, S
        and C (time to position, each demonstration held out in turn) QGMR
        training with ``gamma=2`` ends with one effective component for every
        K in 4-12 (held-out RMS 0.2221, 0.1627 and 0.2038, those of a single
        Gaussian), the collapse the chapter describes.
    gamma : float, default 2.0
        Off-diagonal entry of the density-matrix exponent (the paper's value
        is 2).
    n_init : int, default 1
        Training runs from different initialisations (at least 1); the one
        of highest final score (23) is kept.
    max_iter : int, default 100
        Maximum iterations of (24)-(27) per run.
    tol : float, default 1e-6
        Training stops when the mean of log (23) per sample changes by less.
    reg_covar : float, default 1e-6
        Added to the diagonal of every covariance.
    init : {"kmeans++", "kmeans", "random"}, default "kmeans++"
        First responsibilities, as for :class:`lfdtext.mixture.GMM`.
    random_state : None, int or numpy.random.Generator
        Seed of the initialisation.

    Attributes
    ----------
    weights_, means_, covariances_, covariances_cholesky_, precisions_cholesky_
        As for :class:`lfdtext.mixture.GMM`.
    n_iter_, converged_ : int, bool
        As for :class:`lfdtext.mixture.GMM`.
    lower_bound_ : float
        Mean log (23) per training sample at the end.
    log_likelihood_history_ : ndarray
        Mean log (23) per sample after initialisation and after every
        iteration of the kept run (empty for :meth:`from_parameters`).
    monotone_ : bool
        Whether ``log_likelihood_history_`` never decreased.

    Notes
    -----
    There is no ``sample``, ``condition`` or ``marginal``: (23) is not a
    normalised density. To sample or condition the same Gaussians classically,
    build ``lfdtext.GMM.from_parameters(q.weights_, q.means_, q.covariances_)``;
    to regress with the quantum weights use :class:`QGMR`. :meth:`bic` and
    :meth:`aic` refuse (see there).
    """

    def __init__(self, n_components: int = 8, *, gamma: float = 2.0, n_init: int = 1,
                 max_iter: int = 100, tol: float = 1e-6, reg_covar: float = 1e-6,
                 init: str = "kmeans++",
                 random_state: int | np.random.Generator | None = None) -> None:
        self.n_components = n_components
        self.gamma = gamma
        self.n_init = n_init
        self.max_iter = max_iter
        self.tol = tol
        self.reg_covar = reg_covar
        self.init = init
        self.random_state = random_state

    def _gamma(self) -> float:
        return check_float(self.gamma, "gamma")

    def _log_normaliser(self, log_weights: np.ndarray) -> float:
        """``log tr exp(-Psi)`` (denominator of Eqs. (23) and (31))."""
        return float(solve(log_weights[None, :], self._gamma())[1][0])

    # ------------------------------------------------------------ hooks
    def _check_extra_params(self) -> None:
        self._gamma()

    def _e_step(self, X: np.ndarray, log_weights: np.ndarray, means: np.ndarray,
                prec: np.ndarray) -> tuple[np.ndarray, float]:
        """Quantum responsibilities (27) and the mean log (23) per sample."""
        d = _log_gaussian_prec(X, means, prec) + log_weights
        resp, lt = solve(d, self._gamma())
        ll = float(np.mean(lt)) - self._log_normaliser(log_weights)
        with np.errstate(divide="ignore"):
            return np.log(resp), ll

    def _finish_fit(self, run: _Run) -> None:
        hist = np.array(run.history)
        self.log_likelihood_history_ = hist
        self.monotone_ = bool(np.all(np.diff(hist) >= -1e-9))

    def _score_samples(self, X: np.ndarray) -> np.ndarray:
        # C order, as the public functions' input checks give (the solvers'
        # row sums then round exactly as there)
        d = np.ascontiguousarray(self._weighted_log_prob(X))
        lost = ~np.isfinite(d.max(axis=1))   # every density underflows: log (23) is -inf
        out = np.full(d.shape[0], -np.inf)
        if not np.all(lost):
            out[~lost] = (solve(_floored(d[~lost]), self._gamma())[1]
                          - self._log_normaliser(np.log(self.weights_)))
        return out

    def _responsibilities(self, X: np.ndarray) -> np.ndarray:
        raw = self._weighted_log_prob(X)
        lost = ~np.isfinite(raw.max(axis=1))
        d = _floored(raw)
        if not np.any(lost):
            return solve(d, self._gamma())[0]
        # points so far away that every density underflows: the diagonal of
        # A(x) then dominates the coupling, and the responsibilities tend to
        # the one-hot vector of the nearest component, as for the GMM
        full = np.empty_like(d)
        full[lost] = np.exp(self._log_posterior(X[lost], raw[lost]))
        if not np.all(lost):
            full[~lost] = solve(np.ascontiguousarray(d[~lost]), self._gamma())[0]
        return full

    # ------------------------------------------------------------ public
    def fit(self, X: Any, y: Any = None) -> "QGMM":
        """Fit by the estimators (24)-(27) of Chatzis et al. (2012) from the
        GMM's initialisation.

        Implements Eqs. (24)-(27) of Chatzis et al. (2012); book: chapter
        :doc:`From GMR to QGMR </notebooks/qgmr>`, eqs. :math:numref:`eq-q-resp` and
        :math:numref:`eq-q-mstep`.

        Parameters
        ----------
        X : array_like of shape (N, D)
        y : ignored
            Accepted so that the mixture fits in a scikit-learn ``Pipeline``.

        Returns
        -------
        QGMM
            ``self``, fitted.
        """
        return super().fit(X)

    def score_samples(self, X: Any) -> np.ndarray:
        """Log of the approximate likelihood (23) of every row; shape (N,).

        Not normalised: see the class docstring. Implements Eq. (23) of
        Chatzis et al. (2012); book: chapter :doc:`From GMR to QGMR </notebooks/qgmr>`, eq.
        :math:numref:`eq-q-approx`.
        """
        return super().score_samples(X)

    def predict_proba(self, X: Any) -> np.ndarray:
        """Quantum responsibilities (27) of every row; shape (N, K)."""
        return super().predict_proba(X)

    def bic(self, X: Any) -> float:
        """Refused: an information criterion needs a normalised likelihood.

        (23) omits the normalising integral ``int tr exp(A(x)) dx``, which has
        no closed form and depends on the parameters and on ``gamma``;
        ``-2 log (23) + p log N`` would therefore compare models on a scale
        that moves with them (and changes with ``gamma`` at fixed
        parameters), so its minimum would not mean what BIC means. Rather
        than return such a number, this raises. For a criterion on the same
        Gaussians with the classical (normalised) likelihood use
        ``lfdtext.GMM.from_parameters(q.weights_, q.means_, q.covariances_).bic(X)``.

        Raises
        ------
        NotImplementedError
            Always.
        """
        raise NotImplementedError(
            "QGMM.bic is not defined: the approximate likelihood (23) is not normalised, so "
            "an information criterion computed from it is not comparable between models; "
            "use lfdtext.GMM.from_parameters(q.weights_, q.means_, q.covariances_).bic(X) "
            "for the classical likelihood of the same Gaussians"
        )

    def aic(self, X: Any) -> float:
        """Refused, for the reason given in :meth:`bic`.

        Raises
        ------
        NotImplementedError
            Always.
        """
        raise NotImplementedError(
            "QGMM.aic is not defined: the approximate likelihood (23) is not normalised "
            "(see QGMM.bic); use lfdtext.GMM.from_parameters(...).aic(X) instead"
        )

    @classmethod
    def from_parameters(cls, weights: Any, means: Any, covariances: Any,
                        **params: Any) -> "QGMM":
        """A ready-to-use QGMM with the given parameters (no fitting).

        As :meth:`lfdtext.mixture.GMM.from_parameters`; ``gamma`` may be among ``params``.
        """
        model = super().from_parameters(weights, means, covariances, **params)
        model._gamma()
        model.log_likelihood_history_ = np.empty(0)
        model.monotone_ = True
        return model

    # ------------------------------------------------------------ persistence
    def _state_arrays(self) -> dict[str, np.ndarray]:
        arrays = super()._state_arrays()
        arrays["log_likelihood_history"] = np.asarray(
            getattr(self, "log_likelihood_history_", np.empty(0)), dtype=np.float64)
        return arrays

    def _restore_extra(self, state: Any) -> None:
        self._gamma()
        hist = (state.array("log_likelihood_history", ndim=1)
                if state.has("log_likelihood_history") else np.empty(0))
        self.log_likelihood_history_ = hist
        self.monotone_ = bool(np.all(np.diff(hist) >= -1e-9))


# ---------------------------------------------------------------- QGMR
class QGMR(GMR):
    """Quantum-statistical Gaussian mixture regression (Chatzis et al., 2012).

    The local linear models ``A_k x + b_k`` and conditional covariances
    ``S_k`` are those of :class:`lfdtext.gmr.GMR` (Eqs. (29) and (30) of
    Chatzis et al., 2012); only the weights change: ``phi_k(x)`` are the
    quantum responsibilities (33) of the QGMM of the inputs (31)-(32),

    .. math::

        \\hat y(x) = \\sum_k \\phi_k(x)\\,(A_k x + b_k),\\qquad
        \\hat\\Sigma(x) = \\sum_k \\phi_k(x)^2 S_k .

    Implements Eqs. (29), (30) and (33) of Chatzis et al. (2012); book:
    chapter :doc:`From GMR to QGMR </notebooks/qgmr>`, eqs. :math:numref:`eq-q-phi` and
    :math:numref:`eq-q-predict`.

    Parameters
    ----------
    n_components : int, default 8
        The default of :class:`lfdtext.mixture.GMM`, so that the quantum and
        the classical model compare at equal ``K`` by default. No measurement
        singles out another value: on the letters2d demonstrations of G, S
        and C (time to position, each demonstration held out in turn) QGMR
        training with ``gamma=2`` ends with one effective component for every
        K in 4-12 (held-out RMS 0.2221, 0.1627 and 0.2038, those of a single
        Gaussian), the collapse the chapter describes.
    gamma : float, default 2.0
        Off-diagonal coupling used both in training (27) and in prediction
        (33).
    n_init : int, default 1
        EM runs from different initialisations (at least 1); the best is
        kept. Passed to :class:`QGMM` when fitting the joint model.
    max_iter : int, default 100
        Maximum EM iterations per run. Passed to :class:`QGMM` when fitting the
        joint model.
    tol : float, default 1e-6
        Convergence threshold on the mean log-likelihood per sample. Passed
        to :class:`QGMM` when fitting the joint model.
    reg_covar : float, default 1e-6
        Added to the diagonal of every covariance. Passed to :class:`QGMM` when
        fitting the joint model.
    init : {"kmeans++", "kmeans", "random"}, default "kmeans++"
        First responsibilities. Passed to :class:`QGMM` when fitting the joint model.
    random_state : None, int or numpy.random.Generator
        Seed of the initialisation. Passed to :class:`QGMM` when fitting the joint
        model.
    cov_type : {"phi2", "exact"}, default "phi2"
        ``"phi2"`` is the paper's (30); ``"exact"`` the covariance of the
        mixture ``sum_k phi_k N(m_k(x), S_k)``.

    Attributes
    ----------
    gmm_ : QGMM or GMM
        The joint mixture (a :class:`QGMM` after :meth:`fit`; whatever was
        passed to :meth:`from_gmm`).
    Others as for :class:`lfdtext.gmr.GMR`.
    """

    def __init__(self, n_components: int = 8, *, gamma: float = 2.0, n_init: int = 1,
                 max_iter: int = 100, tol: float = 1e-6, reg_covar: float = 1e-6,
                 init: str = "kmeans++",
                 random_state: int | np.random.Generator | None = None,
                 cov_type: str = "phi2") -> None:
        super().__init__(n_components, n_init=n_init, max_iter=max_iter, tol=tol,
                         reg_covar=reg_covar, init=init, random_state=random_state,
                         cov_type=cov_type)
        self.gamma = gamma

    def fit(self, X: Any, Y: Any) -> "QGMR":
        """Fit the joint QGMM on ``[X, Y]`` by (24)-(27); precompute the local models.

        Parameters
        ----------
        X : array_like of shape (N, D_in) or (N,)
        Y : array_like of shape (N, D_out) or (N,)

        Returns
        -------
        QGMR
            ``self``, fitted.
        """
        check_float(self.gamma, "gamma")
        return super().fit(X, Y)

    @classmethod
    def from_gmm(cls, gmm: BaseMixture, in_dims: Any, out_dims: Any, *,
                 gamma: float = 2.0, cov_type: str = "phi2") -> "QGMR":
        """A QGMR from an existing GMM or QGMM (e.g. one fitted by classical EM).

        Parameters
        ----------
        gmm : GMM or QGMM
            Copied; its parameters are used as they are.
        in_dims, out_dims : sequence of int
            Input and output dimensions, as for :meth:`lfdtext.gmr.GMR.from_gmm`.
        gamma : float, default 2.0
            Coupling of the prediction weights (33).
        cov_type : {"phi2", "exact"}, default "phi2"

        Returns
        -------
        QGMR
        """
        g = check_float(gamma, "gamma")
        model = super().from_gmm(gmm, in_dims, out_dims, cov_type=cov_type)
        model.gamma = g
        return model

    _fit_kind = "QGMM"

    @classmethod
    def _mixture_kinds(cls) -> dict[str, type[BaseMixture]]:
        return {"GMM": GMM, "QGMM": QGMM}

    def _weights(self, X: np.ndarray) -> np.ndarray:
        """Quantum weights (33) of the rows of a checked ``X``; shape (N, K).

        The log-weighted input densities are those of :class:`lfdtext.gmr.GMR`
        (its ``_log_densities``, already shifted per row to maximum 0;
        ``exp(A + cI)`` only rescales, so any per-row shift gives the same
        weights).
        """
        gamma = check_float(self.gamma, "gamma")
        return solve(_floored(self._log_densities(X)), gamma, shifted=True)[0]

    def _log_h(self, X: np.ndarray) -> np.ndarray:
        """Log of the quantum weights (33)."""
        with np.errstate(divide="ignore"):
            return np.log(self._weights(X))

    @overload
    def predict(self, X: Any, return_cov: Literal[False] = ...) -> np.ndarray: ...
    @overload
    def predict(self, X: Any, return_cov: Literal[True]
                ) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def predict(self, X: Any, return_cov: bool = ...
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def predict(self, X: Any, return_cov: bool = False
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Conditional mean (and covariance) with the quantum weights (33).

        Implements Eqs. (29), (30) and (33) of Chatzis et al. (2012); same
        arguments and shapes as :meth:`lfdtext.gmr.GMR.predict`, with
        ``phi_k(x)`` in place of the classical responsibilities. Book:
        chapter :doc:`From GMR to QGMR </notebooks/qgmr>`, eqs. :math:numref:`eq-q-phi`,
        :math:numref:`eq-q-predict` and, with
        ``cov_type="exact"``, :math:numref:`eq-q-exact-cov`.
        """
        Xa = self._check_X(X)
        out = self._predict_from_weights(Xa, self._weights(Xa), return_cov)
        check_finite_result(out, "X", Xa)
        return out

    @overload
    def predict_one(self, x: Any, return_cov: Literal[False] = ...) -> np.ndarray: ...
    @overload
    def predict_one(self, x: Any, return_cov: Literal[True]
                    ) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def predict_one(self, x: Any, return_cov: bool = ...
                    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def predict_one(self, x: Any, return_cov: bool = False
                    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Prediction for a single input point (see :meth:`lfdtext.gmr.GMR.predict_one`)."""
        lp, M = self._one_point_parts(x)
        if lp.min() == -np.inf:   # a far point (or a zero weight): the solver needs finite logs
            lp = np.where(np.isneginf(lp), -1e300, lp)
        h = one_point_weights(lp, check_float(self.gamma, "gamma"))
        return self._one_point_moments(h, M, return_cov)
