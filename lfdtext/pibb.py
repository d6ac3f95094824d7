"""Policy improvement through black-box optimisation (PIᴮᴮ).

PIᴮᴮ [1]_ is an evolution strategy over a Gaussian search distribution
``N(theta_mu, Sigma)`` on the policy parameters. One update draws ``K``
samples, evaluates their costs, maps each cost to a weight and moves the
distribution to the weighted average of the samples:

.. math::

    \\theta_k \\sim \\mathcal N(\\theta_\\mu, \\Sigma), \\qquad
    P_k \\propto \\exp\\Big(-h\\,\\frac{J_k - \\min_j J_j}{\\max_j J_j - \\min_j J_j}\\Big),
    \\qquad \\sum_k P_k = 1,

.. math::

    \\theta_\\mu^{new} = \\sum_k P_k\\, \\theta_k, \\qquad
    \\Sigma^{new} = \\sum_k P_k\\, (\\theta_k - \\theta_\\mu)(\\theta_k - \\theta_\\mu)^\\top,

eqs 20-24 of Munzer, Stulp & Sigaud [2]_. The weights are normalised to sum
to one (eq 22 as printed omits the normalisation, which eq 23 needs to be an
average), and the covariance update (24) is centred on the **old** mean
``theta_mu``, as printed: it measures how far the good samples lie from where
the search started, not their spread about the new mean.

Four ways of updating the exploration are offered (``covar_update``):

``"pibb"`` (default)
    eq 24 low-pass filtered, ``Sigma <- (1 - lr) Sigma + lr Sigma^new``, as
    the reference implementation dmpbbo's covariance adaptation offers (its
    ``learning_rate``), with ``lr = 0.1`` unless ``learning_rate`` says
    otherwise: the exploration follows the shape of the cost (it stretches
    along a valley and narrows across it) without collapsing within a few
    updates. ``learning_rate=1`` is eq 24 as printed.
``"printed"``
    eq 24 as printed (``lr = 1``). The weights concentrate on the few cheapest samples (with
    ``h = 10`` a sample whose cost is a tenth of the batch's range above the
    best already gets ``e^-1`` of its weight), so ``Sigma^new`` is the spread
    of a handful of samples about the old mean: of rank at most ``K`` and,
    in more than a few dimensions, smaller than ``Sigma`` at every update.
    The exploration then collapses geometrically, often long before the
    optimum is reached (``tests/test_pibb.py`` shows it on a quadratic).
    This is the behaviour of the published update, kept as such.
``"decay"``
    The mean is updated by eq 23 and the covariance is multiplied by
    ``decay**2`` (the exploration's standard deviation by ``decay``), as the
    reference implementation dmpbbo's covariance decay does.
``"fixed"``
    The mean is updated and the covariance is kept.

References
----------
.. [1] F. Stulp and O. Sigaud, "Robot skill learning: from reinforcement
   learning to evolution strategies", Paladyn, Journal of Behavioral
   Robotics 4(1), 2013.
.. [2] T. Munzer, F. Stulp and O. Sigaud, "Non-linear regression algorithms
   for motor skill acquisition: a comparison".
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from lfdtext.base import BaseEstimator, SaveLoadMixin
from lfdtext.persistence import check_psd, check_weights
from lfdtext.validation import check_array, check_float, check_int, check_random_state

__all__ = ["PIBB", "PIBBHistory", "cost_to_weights", "optimize_lockstep"]

_COVAR_UPDATES = ("pibb", "printed", "decay", "fixed")
_DEFAULT_DECAY = 0.9
_DEFAULT_LEARNING_RATE = 0.1
#: Most samples per update (a policy search draws tens of them).
MAX_SAMPLES = 10**6
#: Most values the recorded history of one run may hold (samples plus covariances,
#: 8 GB of float64).
MAX_HISTORY_VALUES = 10**9


def cost_to_weights(costs: Any, eliteness: float = 10.0) -> np.ndarray:
    """Normalised PIᴮᴮ weights of a batch of costs ([1]_, Eq. 22).

    Parameters
    ----------
    costs : array_like of shape (K,) or (U, K)
        Costs of ``K`` samples (of ``U`` updates at once for a 2-D array).
    eliteness : float, default 10
        ``h`` of eq 22, > 0: the larger, the more the weight concentrates on
        the cheapest samples.

    Returns
    -------
    ndarray of the same shape
        Weights in (0, 1] summing to one along the last axis. Equal costs
        get equal weights.

    Raises
    ------
    ValueError
        If ``costs`` is empty or holds NaN or infinity, or ``eliteness`` is
        not a finite number > 0.

    Notes
    -----
    Implements Eq. (22) of Munzer, Stulp & Sigaud (2014), normalised; book:
    chapter :doc:`Policy improvement with PIᴮᴮ </notebooks/pibb>`, eq.
    :math:numref:`eq-pibb-weights`.

    References
    ----------
    .. [1] T. Munzer, F. Stulp and O. Sigaud, "Non-linear regression
       algorithms for motor skill acquisition: a comparison".
    """
    J = check_array(costs, "costs", ndim=(1, 2))
    h = check_float(eliteness, "eliteness", minimum=0.0, strict_minimum=True)
    P = np.exp(-h * _relative_costs(J))   # in (0, 1]; the best sample has weight 1
    return P / P.sum(axis=-1, keepdims=True)


def _relative_costs(J: np.ndarray) -> np.ndarray:
    """``(J - min J) / (max J - min J)`` along the last axis, in [0, 1] (0 where all equal).

    Overflow-safe: the costs are first divided by the power of two at or
    above their largest magnitude (exact in binary floating point), so finite
    costs as large as ``+-1.7e308``, whose span itself overflows, still give
    the same ratios.
    """
    top = np.max(np.abs(J), axis=-1, keepdims=True)
    e = np.where(top > 1.0, np.frexp(top)[1], 0)
    Js = np.ldexp(J, -e)
    lo = Js.min(axis=-1, keepdims=True)
    span = Js.max(axis=-1, keepdims=True) - lo
    return (Js - lo) / np.where(span > 0.0, span, 1.0)


@dataclass(frozen=True)
class PIBBHistory(SaveLoadMixin):
    """Everything a PIᴮᴮ run went through.

    Attributes
    ----------
    means : ndarray of shape (n_updates + 1, P)
        The distribution's mean before each update, and after the last.
    covariances : ndarray of shape (n_updates + 1, P, P)
        Its covariance at the same moments.
    samples : ndarray of shape (n_updates, K, P)
        The samples of each update.
    costs : ndarray of shape (n_updates, K)
        Their costs.
    weights : ndarray of shape (n_updates, K)
        Their normalised weights (eq 22).
    mean_costs : ndarray of shape (n_updates + 1,)
        The cost of each mean in ``means`` (the learning curve).
    """

    means: np.ndarray
    covariances: np.ndarray
    samples: np.ndarray
    costs: np.ndarray
    weights: np.ndarray
    mean_costs: np.ndarray

    @property
    def n_updates(self) -> int:
        return int(self.samples.shape[0])

    @property
    def final_cost(self) -> float:
        """Cost of the final mean."""
        return float(self.mean_costs[-1])

    @property
    def exploration(self) -> np.ndarray:
        """Square root of the mean variance, ``sqrt(trace(Sigma) / P)``, per entry of ``means``."""
        P = self.means.shape[1]
        return np.sqrt(np.trace(self.covariances, axis1=1, axis2=2) / P)

    # ------------------------------------------------------------ persistence
    _NAMES = ("means", "covariances", "samples", "costs", "weights", "mean_costs")

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        return {name: getattr(self, name) for name in self._NAMES}, {}

    @classmethod
    def _from_state(cls, state: Any) -> "PIBBHistory":
        """The history of a file written by ``save``: shapes consistent with
        ``n_updates``, ``K`` and ``P``, covariances symmetric positive
        semi-definite, weights of each update non-negative summing to 1."""
        means = state.array("means", ndim=2)
        n1, P = means.shape
        if n1 == 0 or P == 0:
            raise ValueError(f"means must hold at least one mean of one entry, got {means.shape}")
        cov = state.array("covariances", (n1, P, P))
        samples = state.array("samples", (n1 - 1, None, P))
        K = samples.shape[1]
        costs = state.array("costs", (n1 - 1, K))
        weights = state.array("weights", (n1 - 1, K))
        mean_costs = state.array("mean_costs", (n1,))
        check_psd(cov, "covariances")
        for u in range(n1 - 1):
            check_weights(weights[u], f"weights[{u}]")
        return cls(means=means, covariances=cov, samples=samples, costs=costs,
                   weights=weights, mean_costs=mean_costs)


class PIBB(BaseEstimator):
    """PIᴮᴮ: reward-weighted averaging of Gaussian samples ([2]_, eqs 20-24).

    Parameters
    ----------
    n_samples : int, default 15
        Samples (rollouts) per update, ``2 <= K <= MAX_SAMPLES`` (10^6),
        checked by :meth:`optimize` before anything is allocated.
    eliteness : float, default 10
        ``h`` of the cost-to-weight map (eq 22), > 0.
    covar_update : {"pibb", "printed", "decay", "fixed"}, default "pibb"
        How the exploration changes (see the module notes): eq 24 with the old
        mean, low-pass filtered by ``learning_rate`` (``"pibb"``) or as printed
        (``"printed"``), a geometric decay, or none.
    decay : float, optional
        Factor on the exploration's standard deviation per update for
        ``covar_update="decay"`` (covariance times ``decay**2``), in (0, 1];
        default 0.9. Only valid with ``"decay"``.
    learning_rate : float, optional
        Weight ``lr`` in (0, 1] of eq 24's covariance in the filtered update
        ``Sigma <- (1 - lr) Sigma + lr Sigma^new`` for ``covar_update="pibb"``;
        default 0.1 (``1`` is eq 24 as printed). Only valid with ``"pibb"``.

        Why 0.1: on the quadratic ``||theta - 0.75||^2`` from ``theta0 = 0``,
        ``sigma0 = 1``, 15 samples, 200 updates, seeds 0-9, the final cost of
        the mean (mean, std over the 10 seeds) was, in 8 dimensions (start
        4.5): 1.48 (0.77) with eq 24 as printed, 0.011 (0.004) with
        ``lr = 0.05``, 7.9e-5 (2.2e-5) with 0.1, 2.3e-9 (6.8e-10) with 0.2;
        in 30 dimensions (start 16.9): 13.9 (1.7) printed, 1.37 (0.46) with
        0.05, 0.20 (0.12) with 0.1, 1.21 (0.46) with 0.2, 3.26 (1.47) with
        0.3; in 2 dimensions every rate from 0.05 reached 3e-5 or less. 0.1
        is the one rate that was never far from the best in all three.
    random_state : None, int or numpy.random.Generator
        Source of the samples. An int gives the same run at every call of
        :meth:`optimize`.

    Attributes
    ----------
    history_ : PIBBHistory
        The last run of :meth:`optimize`.
    mean_, covariance_ : ndarray
        The final search distribution.

    Notes
    -----
    Implements Eqs. (20)-(24) of Munzer, Stulp & Sigaud (2014) [2]_, the
    PIᴮᴮ of Stulp & Sigaud (2013) [1]_; book: chapter
    :doc:`Policy improvement with PIᴮᴮ </notebooks/pibb>`, eqs. :math:numref:`eq-pibb-sample`,
    :math:numref:`eq-pibb-weights`,
    :math:numref:`eq-pibb-mean` and :math:numref:`eq-pibb-covariance`.

    References
    ----------
    .. [1] F. Stulp and O. Sigaud, "Robot skill learning: from reinforcement
       learning to evolution strategies", Paladyn 4(1), 2013.
    .. [2] T. Munzer, F. Stulp and O. Sigaud, "Non-linear regression
       algorithms for motor skill acquisition: a comparison".
    """

    history_: PIBBHistory     # set by a run (annotations only: unfitted, they do not exist)
    mean_: np.ndarray
    covariance_: np.ndarray

    def __init__(self, n_samples: int = 15, *, eliteness: float = 10.0,
                 covar_update: str = "pibb", decay: float | None = None,
                 learning_rate: float | None = None,
                 random_state: int | np.random.Generator | None = None) -> None:
        self.n_samples = n_samples
        self.eliteness = eliteness
        self.covar_update = covar_update
        self.decay = decay
        self.learning_rate = learning_rate
        self.random_state = random_state

    # ------------------------------------------------------------------ checks
    def _check_params(self) -> float:
        """Check the settings; return the decay factor in effect (1 unless "decay")."""
        check_int(self.n_samples, "n_samples", minimum=2, maximum=MAX_SAMPLES)
        check_float(self.eliteness, "eliteness", minimum=0.0, strict_minimum=True)
        if self.covar_update not in _COVAR_UPDATES:
            raise ValueError(
                f"covar_update must be one of {_COVAR_UPDATES}, got {self.covar_update!r}")
        if self.covar_update != "pibb" and self.learning_rate is not None:
            raise ValueError(
                f"learning_rate is only used with covar_update='pibb', got "
                f"learning_rate={self.learning_rate!r} with covar_update={self.covar_update!r}")
        if self.covar_update != "decay":
            if self.decay is not None:
                raise ValueError(
                    f"decay is only used with covar_update='decay', got decay={self.decay!r} "
                    f"with covar_update={self.covar_update!r}")
            return 1.0
        if self.decay is None:
            return _DEFAULT_DECAY
        return check_float(self.decay, "decay", minimum=0.0, maximum=1.0, strict_minimum=True)

    @staticmethod
    def _check_sigma0(sigma0: Any, P: int) -> np.ndarray:
        if isinstance(sigma0, numbers.Real) and not isinstance(sigma0, bool):
            s = check_float(sigma0, "sigma0", minimum=0.0, strict_minimum=True)
            return s * np.eye(P)
        S = check_array(sigma0, "sigma0", ndim=(1, 2))
        if S.ndim == 1:
            if S.shape != (P,):
                raise ValueError(f"sigma0 as variances must have shape ({P},), got {S.shape}")
            if np.any(S <= 0.0):
                raise ValueError("sigma0's variances must all be > 0")
            return np.diag(S)
        if S.shape != (P, P):
            raise ValueError(f"sigma0 as a covariance must have shape ({P}, {P}), got {S.shape}")
        if not np.allclose(S, S.T, rtol=1e-12, atol=1e-14 * np.abs(S).max()):
            raise ValueError("sigma0 must be symmetric")
        if np.linalg.eigvalsh(S)[0] < -1e-12 * np.abs(S).max():
            raise ValueError("sigma0 must be positive semi-definite")
        return 0.5 * (S + S.T)

    @staticmethod
    def _evaluate(cost: Callable, thetas: np.ndarray) -> np.ndarray:
        out = cost(thetas)
        J = check_array(out, "cost's return value", ndim=(0, 1, 2), min_rows=0,
                        allow_nonfinite=True)
        if J.shape != (thetas.shape[0],):
            raise ValueError(
                f"cost must return one value per row of its (n, P) argument, i.e. shape "
                f"({thetas.shape[0]},), got shape {J.shape}")
        if not np.all(np.isfinite(J)):
            bad = np.flatnonzero(~np.isfinite(J))
            top = float(np.max(np.abs(thetas[bad[0]])))
            raise ValueError(
                f"cost returned NaN or infinity for {bad.size} of {J.size} parameter vectors "
                f"(the first has entries up to {top:.3g} in magnitude); check cost, or "
                f"theta0 and sigma0 if such parameters are out of its range")
        return J

    @staticmethod
    def _factor(S: np.ndarray) -> np.ndarray:
        """A square root ``L`` with ``L @ L.T == S`` (Cholesky; eigh for a singular ``S``)."""
        try:
            return np.linalg.cholesky(S)
        except np.linalg.LinAlgError:
            lam, V = np.linalg.eigh(S)
            return V * np.sqrt(np.clip(lam, 0.0, None))

    # ---------------------------------------------------------------- running
    def _start(self, theta0: Any, sigma0: Any, n_updates: int) -> "_Run":
        """Check the settings and the start; the state of a run before its first update."""
        decay = self._check_params()
        lr = (1.0 if self.covar_update == "printed" else _DEFAULT_LEARNING_RATE) \
            if self.learning_rate is None else check_float(
            self.learning_rate, "learning_rate", minimum=0.0, maximum=1.0, strict_minimum=True)
        mean = check_array(theta0, "theta0", ndim=1)
        P = mean.size
        n_updates = check_int(n_updates, "n_updates", minimum=1)
        history = n_updates * int(self.n_samples) * P + (n_updates + 1) * P * (P + 1)
        if history > MAX_HISTORY_VALUES:   # checked before Sigma (P, P) is built
            raise ValueError(f"n_updates={n_updates} updates of n_samples={self.n_samples} "
                             f"samples of {P} parameters need a history of {history:.4g} "
                             f"values; at most MAX_HISTORY_VALUES = {MAX_HISTORY_VALUES:.0e} "
                             "(fewer updates, samples or parameters)")
        Sigma = self._check_sigma0(sigma0, P)
        return _Run(self, mean, Sigma, check_random_state(self.random_state), n_updates,
                    decay, lr)

    def optimize(self, cost: Callable[[np.ndarray], Any], theta0: Any, sigma0: Any,
                 n_updates: int) -> PIBBHistory:
        """Run ``n_updates`` PIᴮᴮ updates from ``N(theta0, sigma0)``.

        Parameters
        ----------
        cost : callable
            ``cost(thetas)`` with ``thetas`` of shape (n, P) returns the ``n``
            costs (finite). All samples of an update, plus the current mean,
            are evaluated in one call, so a vectorised cost runs a whole
            update at once.
        theta0 : array_like of shape (P,)
            Initial mean (the imitation's parameters).
        sigma0 : float, array_like of shape (P,) or (P, P)
            Initial covariance ``Sigma^init``: a variance for every parameter
            (``sigma0 * I``), one variance per parameter, or a full covariance.
        n_updates : int
            Number of updates, >= 1.

        Returns
        -------
        PIBBHistory
            Also stored as ``history_``.

        Raises
        ------
        ValueError
            For an invalid setting (unknown ``covar_update``, ``decay`` given
            without ``covar_update="decay"``, ...), a ``theta0`` that is not a
            finite 1-D array, a ``sigma0`` of the wrong shape or not positive
            (semi-)definite, or a cost that does not return ``n`` finite values.
        TypeError
            If ``cost`` is not callable.
        """
        self._check_params()
        if not callable(cost):
            raise TypeError(f"cost must be callable, got {type(cost).__name__}")
        run = self._start(theta0, sigma0, n_updates).allocate()
        for _ in range(run.n_updates):
            thetas = run.draw()                                                      # eq 20
            run.update(self._evaluate(cost, np.vstack([run.mean[None], thetas])))   # eq 21
        return run.finish(self._evaluate(cost, run.mean[None])[0])


class _Run:
    """The state of one PIᴮᴮ run between its updates (:meth:`PIBB.optimize`)."""

    def __init__(self, search: PIBB, mean: np.ndarray, Sigma: np.ndarray,
                 rng: np.random.Generator, n_updates: int, decay: float, lr: float) -> None:
        self.search, self.mean, self.Sigma, self.rng = search, mean, Sigma, rng
        self.n_updates, self.decay, self.lr, self.u = n_updates, decay, lr, 0
        self.K, self.h = int(search.n_samples), float(search.eliteness)
        self.thetas = np.empty((self.K, mean.size))

    def allocate(self) -> "_Run":
        """The arrays of the history, filled by :meth:`draw` and :meth:`update`."""
        K, P, U = self.K, self.mean.size, self.n_updates
        self.means, self.covs = np.empty((U + 1, P)), np.empty((U + 1, P, P))
        self.samples, self.costs = np.empty((U, K, P)), np.empty((U, K))
        self.weights, self.mean_costs = np.empty((U, K)), np.empty(U + 1)
        return self

    def draw(self) -> np.ndarray:
        """The samples of the next update (eq 20), shape (K, P)."""
        self.means[self.u], self.covs[self.u] = self.mean, self.Sigma
        Z = self.rng.standard_normal((self.K, self.mean.size))
        self.thetas = self.mean + Z @ PIBB._factor(self.Sigma).T
        return self.thetas

    def update(self, J: np.ndarray) -> None:
        """One update from the costs of the mean and of the samples drawn, shape (K + 1,)."""
        u, thetas, mean = self.u, self.thetas, self.mean
        self.mean_costs[u] = J[0]
        J = J[1:]
        w = np.exp(-self.h * _relative_costs(J))                                    # eq 22
        w /= w.sum()
        self.samples[u], self.costs[u], self.weights[u] = thetas, J, w
        new_mean = w @ thetas                                                       # eq 23
        covar = self.search.covar_update
        if covar in ("pibb", "printed"):
            E = thetas - mean                                                       # old mean
            S24 = (E * w[:, None]).T @ E                                            # eq 24
            self.Sigma = (1.0 - self.lr) * self.Sigma + self.lr * 0.5 * (S24 + S24.T)
        elif covar == "decay":
            self.Sigma = (self.decay * self.decay) * self.Sigma
        self.mean = new_mean
        self.u += 1

    def finish(self, final_cost: float) -> PIBBHistory:
        """The history, once every update is done and the final mean costs ``final_cost``."""
        self.means[-1], self.covs[-1] = self.mean, self.Sigma
        self.mean_costs[-1] = final_cost
        search = self.search
        search.history_ = PIBBHistory(means=self.means, covariances=self.covs,
                                      samples=self.samples, costs=self.costs,
                                      weights=self.weights, mean_costs=self.mean_costs)
        search.mean_ = self.mean.copy()
        search.covariance_ = self.Sigma.copy()
        return search.history_


def optimize_lockstep(searches: Sequence[PIBB], cost: Callable[[np.ndarray], Any],
                      theta0: Any, sigma0: Any, n_updates: int, *,
                      sigma0s: Sequence[Any] | None = None) -> list[PIBBHistory]:
    """Run several independent PIᴮᴮ searches side by side, one cost call per update for all.

    The searches differ only in their random state. Each draws its samples
    from its own random state, as its :meth:`PIBB.optimize` would, and the
    updates of all of them are computed at once (batched products), as are
    the costs of all their samples (one call of ``cost`` per update). Each
    run is therefore the run :meth:`PIBB.optimize` gives, up to the rounding
    of the batched products (relative differences of order 1e-13 on the
    via-point task after 500 updates).

    Parameters
    ----------
    searches : sequence of PIBB
        ``R >= 1`` searches with the same settings but ``random_state``.
    cost : callable
        ``cost(thetas)`` with ``thetas`` of shape (R, n, P), run ``r``'s
        vectors in ``thetas[r]``, returns the (R, n) costs (finite).
    theta0 : array_like of shape (P,) or (R, P)
        The initial mean of every run, or of each.
    sigma0 : float, array_like of shape (P,) or (P, P)
        As for :meth:`PIBB.optimize`, common to all runs.
    n_updates : int
    sigma0s : sequence, optional
        One ``sigma0`` per search, in place of the common one.

    Returns
    -------
    list of PIBBHistory
        One per search (also its ``history_``, ``mean_`` and ``covariance_``).

    Raises
    ------
    TypeError
        If ``searches`` holds something else than PIBB, or ``cost`` is not callable.
    ValueError
        As :meth:`PIBB.optimize`, and if the searches' settings differ or
        ``theta0`` does not have one row per search.
    """
    searches = list(searches)
    if not searches or not all(isinstance(s, PIBB) for s in searches):
        raise TypeError("searches must be a non-empty sequence of PIBB")
    if not callable(cost):
        raise TypeError(f"cost must be callable, got {type(cost).__name__}")
    settings = [{k: v for k, v in s.get_params().items() if k != "random_state"}
                for s in searches]
    if any(st != settings[0] for st in settings[1:]):
        raise ValueError("searches must have the same settings (all but random_state)")
    th0 = check_array(theta0, "theta0", ndim=(1, 2))
    R = len(searches)
    if th0.ndim == 2 and th0.shape[0] != R:
        raise ValueError(f"theta0 must have one row per search ({R}), got shape {th0.shape}")
    if sigma0s is not None and len(sigma0s) != R:
        raise ValueError(f"sigma0s must hold one sigma0 per search ({R}), got {len(sigma0s)}")
    runs = [s._start(th0 if th0.ndim == 1 else th0[r],
                     sigma0 if sigma0s is None else sigma0s[r], n_updates)
            for r, s in enumerate(searches)]
    return _lockstep(runs, cost)


def _lockstep(runs: list[_Run], cost: Callable[[np.ndarray], Any]) -> list[PIBBHistory]:
    """The updates of :func:`optimize_lockstep`, batched over the runs (eqs 20-24)."""
    first, R = runs[0], len(runs)
    K, P, U, h, lr = first.K, first.mean.size, first.n_updates, first.h, first.lr
    covar = first.search.covar_update

    def costs(thetas: np.ndarray) -> np.ndarray:
        J = check_array(cost(thetas), "cost's return value", ndim=(0, 1, 2), min_rows=0,
                        allow_nonfinite=True)
        if J.shape != thetas.shape[:2]:
            raise ValueError(f"cost must return shape {thetas.shape[:2]} for thetas of shape "
                             f"{thetas.shape}, got shape {J.shape}")
        if not np.all(np.isfinite(J)):
            for r in range(R):
                PIBB._evaluate(lambda _: J[r], thetas[r])       # names the first bad one
        return J

    mean = np.array([run.mean for run in runs])                                # (R, P)
    Sigma = np.array([run.Sigma for run in runs])                              # (R, P, P)
    means, covs = np.empty((R, U + 1, P)), np.empty((R, U + 1, P, P))
    samples, weights = np.empty((R, U, K, P)), np.empty((R, U, K))
    all_costs, mean_costs = np.empty((R, U, K)), np.empty((R, U + 1))
    for u in range(U):
        means[:, u], covs[:, u] = mean, Sigma
        Z = np.stack([run.rng.standard_normal((K, P)) for run in runs])
        thetas = mean[:, None, :] + Z @ np.swapaxes(_factors(Sigma), 1, 2)       # eq 20
        J = costs(np.concatenate([mean[:, None, :], thetas], axis=1))           # eq 21
        mean_costs[:, u], J = J[:, 0], J[:, 1:]
        w = np.exp(-h * _relative_costs(J))                                      # eq 22
        w /= w.sum(axis=-1, keepdims=True)
        samples[:, u], all_costs[:, u], weights[:, u] = thetas, J, w
        new_mean = np.matmul(w[:, None, :], thetas)[:, 0]                         # eq 23
        if covar in ("pibb", "printed"):
            E = thetas - mean[:, None, :]                                         # old mean
            S24 = np.matmul(np.swapaxes(E * w[..., None], 1, 2), E)               # eq 24
            Sigma = (1.0 - lr) * Sigma + lr * 0.5 * (S24 + np.swapaxes(S24, 1, 2))
        elif covar == "decay":
            Sigma = (first.decay * first.decay) * Sigma
        mean = new_mean
    means[:, -1], covs[:, -1] = mean, Sigma
    mean_costs[:, -1] = costs(mean[:, None, :])[:, 0]
    out = []
    for r, run in enumerate(runs):
        run.means, run.covs, run.samples = means[r], covs[r], samples[r]
        run.costs, run.weights, run.mean_costs = all_costs[r], weights[r], mean_costs[r]
        run.mean, run.Sigma = mean[r], Sigma[r]
        out.append(run.finish(float(mean_costs[r, -1])))
    return out


def _factors(Sigma: np.ndarray) -> np.ndarray:
    """:meth:`PIBB._factor` of a stack of covariances (R, P, P)."""
    try:
        return np.linalg.cholesky(Sigma)
    except np.linalg.LinAlgError:
        return np.stack([PIBB._factor(S) for S in Sigma])
