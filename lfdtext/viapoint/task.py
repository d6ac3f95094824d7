"""The via-point task: demonstration, DMP rollouts, cost (25) and its exact optimum.

See :mod:`lfdtext.viapoint` for the task and the two cost conventions.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from lfdtext.dmp import DMP, _exact_step_maps, _lower_toeplitz, _step_response
from lfdtext.validation import check_array, check_float

__all__ = ["ViapointTask", "ViapointOptimum", "AffineRollout", "cubic_demonstration",
           "check_not_below_optimum", "START", "GOAL", "VIAPOINT"]

START = (0.0, 0.1)
GOAL = (1.0, 0.9)
VIAPOINT = (0.3, 0.7)
_CONVENTIONS = ("per-step", "literal")
_LINEAR_BLOCKS = {"offsets", "slopes"}
#: Most samples of a task (``duration / dt + 1``): its exact responses are dense
#: (T, T) matrices (three of them, 200 MB each at this size), the right form for
#: the short fixed horizons of policy search, whose cost and exact optimum need
#: them whole.
MAX_TASK_STEPS = 5000


def cubic_demonstration(start: Any = START, goal: Any = GOAL, duration: float = 0.5,
                        dt: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The cubic demonstration at rest at both ends ([1]_, Sec. 5).

    ``y(t) = s + (g - s) (3 u^2 - 2 u^3)`` with ``u = t / duration``.

    Parameters
    ----------
    start, goal : array_like of shape (D,)
    duration : float, default 0.5
        Seconds, > 0.
    dt : float, default 0.01
        Sampling period, > 0 and at most ``duration``.

    Returns
    -------
    t : ndarray of shape (n,)
    Y, Yd, Ydd : ndarray of shape (n, D)
        Positions, velocities and accelerations (exact).

    Raises
    ------
    ValueError
        For start/goal of different lengths or non-finite, or a bad
        ``duration`` / ``dt``.

    References
    ----------
    .. [1] T. Munzer, F. Stulp and O. Sigaud, "Non-linear regression
       algorithms for motor skill acquisition: a comparison".
    """
    s = check_array(start, "start", ndim=1)
    g = check_array(goal, "goal", ndim=1)
    if s.shape != g.shape:
        raise ValueError(f"start and goal must have the same length, got {s.size} and {g.size}")
    duration = check_float(duration, "duration", minimum=0.0, strict_minimum=True)
    dt = check_float(dt, "dt", minimum=0.0, maximum=duration, strict_minimum=True)
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    u = (t / duration)[:, None]
    d = (g - s)[None, :]
    Y = s + d * (3 * u**2 - 2 * u**3)
    Yd = d * (6 * u - 6 * u**2) / duration
    Ydd = d * (6 - 12 * u) / duration**2
    return t, Y, Yd, Ydd


@dataclass(frozen=True)
class AffineRollout:
    """Rollouts affine in the parameters: ``Y = y0 + theta @ By``, ``Ydd = a0 + theta @ Ba``.

    Attributes
    ----------
    y0, a0 : ndarray of shape (T, D)
        Positions and accelerations at ``theta = 0``.
    By, Ba : ndarray of shape (P, T, D)
        Their derivatives with respect to each parameter.
    """

    y0: np.ndarray
    a0: np.ndarray
    By: np.ndarray
    Ba: np.ndarray

    @property
    def n_parameters(self) -> int:
        return int(self.By.shape[0])

    def __call__(self, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and accelerations, each (S, T, D), for ``thetas`` of shape (S, P)."""
        th = np.atleast_2d(np.asarray(thetas, dtype=float))
        if th.ndim != 2 or th.shape[1] != self.n_parameters:
            raise ValueError(f"thetas must have shape (S, {self.n_parameters}), got "
                             f"{np.shape(thetas)}")
        T, D = self.y0.shape
        # the offsets added over the flattened rollout: one long inner loop, not T S of D
        Y = (th @ self.By.reshape(self.n_parameters, -1) + self.y0.reshape(-1)).reshape(-1, T, D)
        A = (th @ self.Ba.reshape(self.n_parameters, -1) + self.a0.reshape(-1)).reshape(-1, T, D)
        return Y, A


@dataclass(frozen=True)
class ViapointOptimum:
    """The exact minimum of the via-point cost over an affine parameterisation.

    Attributes
    ----------
    cost : float
        The minimum (no rollout of this parameterisation costs less).
    theta : ndarray of shape (P,)
        A minimiser.
    index : int
        The sample at which the minimiser is closest to the via point.
    costs_per_index : ndarray of shape (T,)
        The optimum of the convex problem for each candidate via-point sample.
    """

    cost: float
    theta: np.ndarray
    index: int
    costs_per_index: np.ndarray


def check_not_below_optimum(costs: Any, optimum: float | ViapointOptimum, *,
                            rtol: float = 1e-9, atol: float = 1e-12) -> None:
    """Raise ``AssertionError`` if any cost is below the exact optimum (beyond round-off).

    Parameters
    ----------
    costs : array_like
        Costs reported by a run (any shape).
    optimum : float or ViapointOptimum
    rtol, atol : float
        Allowed round-off: a cost ``c`` fails when
        ``c < optimum - (atol + rtol * |optimum|)``.
    """
    opt = optimum.cost if isinstance(optimum, ViapointOptimum) else float(optimum)
    c = np.asarray(costs, dtype=float)
    slack = atol + rtol * abs(opt)
    bad = c < opt - slack
    if np.any(bad):
        raise AssertionError(
            f"{int(bad.sum())} cost(s) below the exact optimum {opt:.12g}: lowest "
            f"{float(c.min()):.12g}")


class ViapointTask:
    """The via-point task of [1]_ (Sec. 5, Eq. 25) for a DMP with ``tau = 0.5`` s.

    Parameters
    ----------
    convention : {"per-step", "literal"}, default "per-step"
        Acceleration term divided by the number of samples, or as printed
        (see the module notes).
    start, goal, viapoint : array_like of shape (D,)
        Default ``(0, 0.1)``, ``(1, 0.9)``, ``(0.3, 0.7)``.
    tau : float, default 0.5
        Duration of the demonstration and of the DMP's phase (s).
    duration : float, default 1.0
        Integration time (s); the goal term counts the samples at ``t >= tau``.
    dt : float, default 0.01
    alpha, beta, alpha_h : float
        DMP gains (:class:`lfdtext.dmp.DMP`, ``variant="munzer"``); ``beta``
        defaults to ``alpha / 4``.
    via_weight, acceleration_weight, goal_weight : float
        The weights 100, 1e-4 and 1 of eq 25.

    Attributes
    ----------
    t : ndarray of shape (T,)
        Sample times.
    t_hold : ndarray of shape (T,)
        ``t + dt / 2``: the forcing value of step ``k`` (from ``t[k]`` to
        ``t[k + 1]``) is the forcing term at ``t_hold[k]``.
    phase, gate : ndarray of shape (T,)
        Phase ``phi`` (the approximator's input) and gating ``h`` at ``t_hold``.

    Raises
    ------
    ValueError
        For an unknown ``convention``, start/goal/via point of different
        lengths or not finite, ``tau``, ``duration``, ``dt``, ``alpha``,
        ``beta`` or ``alpha_h`` not > 0, ``dt`` above ``tau`` or
        ``duration``, a negative weight, or more than ``MAX_TASK_STEPS``
        (5000) samples.

    Notes
    -----
    The cost is Eq. (25) of Munzer, Stulp & Sigaud (2014); book: chapter
    :doc:`Policy improvement with PIᴮᴮ </notebooks/pibb>`, eq.
    :math:numref:`eq-pibb-viapoint-cost`.

    References
    ----------
    .. [1] T. Munzer, F. Stulp and O. Sigaud, "Non-linear regression
       algorithms for motor skill acquisition: a comparison".
    """

    def __init__(self, convention: str = "per-step", *, start: Any = START, goal: Any = GOAL,
                 viapoint: Any = VIAPOINT, tau: float = 0.5, duration: float = 1.0,
                 dt: float = 0.01, alpha: float = 25.0, beta: float | None = None,
                 alpha_h: float = 10.0, via_weight: float = 100.0,
                 acceleration_weight: float = 1e-4, goal_weight: float = 1.0) -> None:
        if convention not in _CONVENTIONS:
            raise ValueError(f"convention must be one of {_CONVENTIONS}, got {convention!r}")
        self.convention = convention
        self.start = check_array(start, "start", ndim=1)
        self.goal = check_array(goal, "goal", ndim=1)
        self.viapoint = check_array(viapoint, "viapoint", ndim=1)
        D = self.start.size
        for name, arr in (("goal", self.goal), ("viapoint", self.viapoint)):
            if arr.size != D:
                raise ValueError(f"{name} must have {D} values like start, got {arr.size}")
        self.tau = check_float(tau, "tau", minimum=0.0, strict_minimum=True)
        self.duration = check_float(duration, "duration", minimum=0.0, strict_minimum=True)
        self.dt = check_float(dt, "dt", minimum=0.0, maximum=min(self.tau, self.duration),
                              strict_minimum=True)
        self.alpha = check_float(alpha, "alpha", minimum=0.0, strict_minimum=True)
        self.beta = self.alpha / 4.0 if beta is None else check_float(
            beta, "beta", minimum=0.0, strict_minimum=True)
        self.alpha_h = check_float(alpha_h, "alpha_h", minimum=0.0, strict_minimum=True)
        self.via_weight = check_float(via_weight, "via_weight", minimum=0.0)
        self.acceleration_weight = check_float(acceleration_weight, "acceleration_weight",
                                               minimum=0.0)
        self.goal_weight = check_float(goal_weight, "goal_weight", minimum=0.0)
        if not self.duration / self.dt + 1.0 <= MAX_TASK_STEPS:
            raise ValueError(f"duration / dt = {self.duration:g} / {self.dt:g} gives "
                             f"{self.duration / self.dt + 1.0:.4g} samples; a via-point task may "
                             f"have at most MAX_TASK_STEPS = {MAX_TASK_STEPS} (its responses are "
                             "dense (T, T) matrices)")
        n = int(round(self.duration / self.dt)) + 1
        self.t = np.arange(n) * self.dt
        shape = DMP(variant="munzer", alpha=self.alpha, beta=self.beta, alpha_h=self.alpha_h)
        # the forcing is held over each step at its value in the step's middle (as in
        # lfdtext.DMP), which makes the discretisation second order
        self.t_hold = self.t + 0.5 * self.dt
        self.phase = shape.phase(self.t_hold, self.tau)
        self.gate = shape.gating(self.t_hold, self.tau)
        self._after_goal = self.t >= self.tau - 1e-9 * self.dt
        self._build_response()

    # ------------------------------------------------------------ the plant
    @property
    def n_dims(self) -> int:
        return int(self.start.size)

    @property
    def n_steps(self) -> int:
        return int(self.t.size)

    def _build_response(self) -> None:
        """Exact discrete response of the transformation system to held forcing values."""
        tau, a, b, dt = self.tau, self.alpha, self.beta, self.dt
        T = self.n_steps
        Ad, Bd = _exact_step_maps(a, b, tau, dt)
        # free response of (e, z) = (y - g, z) from (start - g, 0): powers of
        # Ad; sample k feels f_j through the impulse response Ad^(k-1-j) Bd
        P, kernel = _step_response(Ad, Bd, T)  # (T, 2, 2) and (T - 1, 2)
        free = P[:, :, 0]                      # (T, 2): response to e_0 = 1, z_0 = 0
        Ge = np.zeros((T, T))
        Gz = np.zeros((T, T))
        Ge[1:, :-1] = _lower_toeplitz(kernel[:, 0])
        Gz[1:, :-1] = _lower_toeplitz(kernel[:, 1])
        e0 = self.start - self.goal            # (D,)
        self._y_free = self.goal + free[:, :1] * e0                 # (T, D)
        self._z_free = free[:, 1:] * e0
        # acceleration at sample k with the forcing value held from k on
        c = 1.0 / tau**2
        self._a_free = c * (-a * b * (self._y_free - self.goal) - a * self._z_free)
        self._Gy = Ge                                                # (T, T) on h*f
        self._Ga = c * (-a * b * Ge - a * Gz + np.eye(T))

    def rollout_forcing(self, F: Any) -> tuple[np.ndarray, np.ndarray]:
        """Positions and accelerations for forcing values ``f(phi(t))``.

        Parameters
        ----------
        F : array_like of shape (S, T, D) or (T, D)
            Ungated forcing values of each step (the approximator's output
            at :attr:`phase`); the gating is applied here. The acceleration
            at ``t[k]`` is that of the forcing held from ``t[k]`` on.

        Returns
        -------
        Y, Ydd : ndarray of shape (S, T, D) (or (T, D) for a 2-D ``F``)
        """
        Fa = np.asarray(F, dtype=float)
        single = Fa.ndim == 2
        Fa = Fa[None] if single else Fa
        T, D = self.n_steps, self.n_dims
        if Fa.ndim != 3 or Fa.shape[1:] != (T, D):
            raise ValueError(f"F must have shape (S, {T}, {D}) or ({T}, {D}), got {np.shape(F)}")
        if not np.all(np.isfinite(Fa)):
            raise ValueError("F contains NaN or infinity")
        # one (T, T) x (T, S D) product per output rather than S small ones
        S = Fa.shape[0]
        H = (self.gate[:, None, None] * Fa.transpose(1, 0, 2)).reshape(T, S * D)
        Y = self._Gy @ H
        Y += np.tile(self._y_free, (1, S))
        A = self._Ga @ H
        A += np.tile(self._a_free, (1, S))
        Y = np.ascontiguousarray(Y.reshape(T, S, D).transpose(1, 0, 2))
        A = np.ascontiguousarray(A.reshape(T, S, D).transpose(1, 0, 2))
        return (Y[0], A[0]) if single else (Y, A)

    # --------------------------------------------------------- imitation
    def demonstration(self) -> tuple[np.ndarray, np.ndarray]:
        """The cubic demonstration sampled at ``dt`` over ``tau``: ``t`` (n,), ``Y`` (n, D)."""
        t, Y, _, _ = cubic_demonstration(self.start, self.goal, self.tau, self.dt)
        return t, Y

    def forcing_targets(self) -> tuple[np.ndarray, np.ndarray]:
        """Regression data for the forcing term from the demonstration (Munzer et al., Eq. 4).

        Returns
        -------
        phase : ndarray of shape (n,)
            ``phi(t)`` at the demonstration's samples (0 ... 1).
        F : ndarray of shape (n, D)
            ``(tau^2 y'' - alpha (beta (g - y) - tau y')) / h(t)``, from the
            cubic's exact derivatives: the forcing that reproduces it.
        """
        t, Y, Yd, Ydd = cubic_demonstration(self.start, self.goal, self.tau, self.dt)
        F = self.tau**2 * Ydd - self.alpha * (self.beta * (self.goal - Y) - self.tau * Yd)
        shape = DMP(variant="munzer", alpha=self.alpha, beta=self.beta, alpha_h=self.alpha_h)
        return shape.phase(t, self.tau), F / shape.gating(t, self.tau)[:, None]

    # --------------------------------------------------------------- cost
    def _acc_scale(self) -> float:
        n = self.n_steps if self.convention == "per-step" else 1
        return self.acceleration_weight / n

    def cost_terms(self, Y: Any, Ydd: Any) -> dict[str, Any]:
        """The three terms of eq 25 for rollouts ``Y``, ``Ydd`` of shape (S, T, D) or (T, D).

        Returns
        -------
        dict with ``"via"``, ``"acceleration"``, ``"goal"`` and ``"total"``,
        each of shape (S,) (or scalars for 2-D inputs).
        """
        Ya = np.asarray(Y, dtype=float)
        Aa = np.asarray(Ydd, dtype=float)
        single = Ya.ndim == 2
        if single:
            Ya, Aa = Ya[None], Aa[None]
        T, D = self.n_steps, self.n_dims
        for name, arr in (("Y", Ya), ("Ydd", Aa)):
            if arr.ndim != 3 or arr.shape[1:] != (T, D):
                raise ValueError(f"{name} must have shape (S, {T}, {D}) or ({T}, {D}), got "
                                 f"{arr.shape}")
        if Ya.shape[0] != Aa.shape[0]:
            raise ValueError(f"Y and Ydd hold {Ya.shape[0]} and {Aa.shape[0]} rollouts")
        # the same numbers as the plain expressions, computed coordinate by coordinate (a
        # broadcast over the last axis of length D runs a loop of D per sample) and with
        # the square root after the minimum (monotone)
        q = np.zeros(Ya.shape[:2])
        for j in range(D):
            dj = Ya[..., j] - self.viapoint[j]
            dj *= dj
            q += dj
        via = self.via_weight * np.sqrt(q.min(-1))
        acc = self._acc_scale() * (Aa * Aa).sum(axis=(1, 2))
        G = Ya[:, self._after_goal]
        g = np.empty_like(G)
        for j in range(D):
            np.subtract(G[..., j], self.goal[j], out=g[..., j])
        g *= g
        goal = self.goal_weight * g.sum(axis=(1, 2))
        out = {"via": via, "acceleration": acc, "goal": goal, "total": via + acc + goal}
        return {k: float(v[0]) for k, v in out.items()} if single else out

    def cost(self, Y: Any, Ydd: Any) -> Any:
        """Total cost (eq 25) of rollouts; shape (S,) (a float for one rollout)."""
        return self.cost_terms(Y, Ydd)["total"]

    # ------------------------------------------------ parameterisations
    def affine_rollout(self, forcing: Callable[[np.ndarray], np.ndarray], n_parameters: int,
                       *, check: bool = True, random_state: int = 0) -> AffineRollout:
        """Probe a forcing parameterisation that is affine in ``theta``.

        Parameters
        ----------
        forcing : callable
            ``forcing(thetas)`` with ``thetas`` (S, P) returns the ungated
            forcing values (S, T, D) at :attr:`phase` (e.g.
            ``lambda th: model.predict_batch(task.phase, th, "offsets")`` for
            an approximator of :mod:`lfdtext.approximators`).
        n_parameters : int
        check : bool, default True
            Verify affinity at a random point (1e-8 relative).
        random_state : int

        Raises
        ------
        ValueError
            If the forcing values are not affine in ``theta`` (``check``),
            or have the wrong shape.
        """
        P = int(n_parameters)
        probes = np.vstack([np.zeros((1, P)), np.eye(P)])
        F = np.asarray(forcing(probes), dtype=float)
        T, D = self.n_steps, self.n_dims
        if F.shape != (P + 1, T, D):
            raise ValueError(f"forcing must return shape ({P + 1}, {T}, {D}) for {P + 1} "
                             f"parameter vectors, got {F.shape}")
        Y, A = self.rollout_forcing(F)
        lin = AffineRollout(y0=Y[0], a0=A[0], By=Y[1:] - Y[0], Ba=A[1:] - A[0])
        if check:
            th = np.random.default_rng(random_state).standard_normal((1, P))
            Y_true, _ = self.rollout_forcing(np.asarray(forcing(th), dtype=float))
            Y_lin, _ = lin(th)
            scale = max(1.0, float(np.abs(Y_true).max()))
            if np.abs(Y_true - Y_lin).max() > 1e-8 * scale:
                raise ValueError("the forcing values are not affine in the parameters; the "
                                 "exact optimum needs a linear selector (offsets, slopes)")
        return lin

    def approximator_rollout(self, model: Any, selector: Any) -> AffineRollout:
        """:meth:`affine_rollout` of a fitted approximator's linear parameter blocks.

        Parameters
        ----------
        model : approximator of :mod:`lfdtext.approximators`, fitted
            Mapping the phase to the forcing term (``D`` outputs).
        selector : str or sequence of str
            Blocks the forcing term is linear in (``"offsets"``, ``"slopes"``).

        Raises
        ------
        ValueError
            If the forcing term is not affine in the selected blocks.
        """
        return self.affine_rollout(lambda th: model.predict_batch(self.phase, th, selector),
                                   model.parameter_vector_size(selector))

    def exact_optimum(self, rollout: AffineRollout) -> ViapointOptimum:
        """The exact minimum of the cost over an affine parameterisation.

        For each sample ``i`` the cost with the via-point distance taken at
        ``i``, ``w ||E theta + e|| + ||R theta + r||^2``, is convex; its dual
        is the maximum of ``q0 + lam^T u0 - lam^T W lam / 4`` over
        ``||lam|| <= w`` (a two-variable trust-region problem, solved by its
        secular equation), where ``theta0`` minimises the quadratic alone,
        ``u0 = E theta0 + e``, ``W = E (R^T R)^{-1} E^T`` and
        ``theta = theta0 - (R^T R)^{-1} E^T lam / 2``. The minimum of eq 25
        is the smallest of these ``T`` optima, since
        ``min_theta min_i = min_i min_theta``.

        Parameters
        ----------
        rollout : AffineRollout
            From :meth:`affine_rollout`.

        Returns
        -------
        ViapointOptimum

        Raises
        ------
        ValueError
            If the quadratic part is singular in ``theta`` (a parameter that
            changes neither the accelerations nor the final positions).
        """
        P = rollout.n_parameters
        sa = np.sqrt(self._acc_scale())
        sg = np.sqrt(self.goal_weight)
        # quadratic part ||R theta + r||^2 (rows: accelerations, then positions after tau)
        R = np.concatenate([sa * rollout.Ba.reshape(P, -1),
                            sg * rollout.By[:, self._after_goal].reshape(P, -1)], axis=1).T
        r = np.concatenate([sa * rollout.a0.ravel(),
                            sg * (rollout.y0[self._after_goal] - self.goal).ravel()])
        Mq = R.T @ R
        try:
            Lq = np.linalg.cholesky(Mq)
        except np.linalg.LinAlgError:
            raise ValueError("the quadratic part of the cost is singular in these parameters") \
                from None

        def solve(B: np.ndarray) -> np.ndarray:
            return np.linalg.solve(Lq.T, np.linalg.solve(Lq, B))

        theta0 = -solve(R.T @ r)
        q0 = float(np.sum((R @ theta0 + r) ** 2))
        w = self.via_weight
        Ecols = rollout.By.transpose(1, 2, 0)              # (T, D, P): E_i
        e = rollout.y0 - self.viapoint                      # (T, D)
        u0 = e + Ecols @ theta0                             # (T, D)
        K = solve(Ecols.transpose(2, 0, 1).reshape(P, -1)).reshape(P, self.n_steps, -1)
        K = K.transpose(1, 0, 2)                            # (T, P, D): M^-1 E_i^T
        W = Ecols @ K                                       # (T, D, D)
        best = np.empty(self.n_steps)
        lams = np.empty_like(u0)
        for i in range(self.n_steps):
            lam = self._dual_trust_region(W[i], u0[i], w)
            lams[i] = lam
            best[i] = q0 + lam @ u0[i] - 0.25 * lam @ W[i] @ lam
        i = int(np.argmin(best))
        theta = theta0 - 0.5 * K[i] @ lams[i]
        Y, A = rollout(theta[None])
        primal = float(self.cost(Y, A)[0])
        # the primal cost of the minimiser may only be lower (the min over samples can pick
        # a closer sample than i); strong duality makes both equal up to round-off
        return ViapointOptimum(cost=min(primal, float(best[i])), theta=theta, index=i,
                               costs_per_index=best)

    @staticmethod
    def _dual_trust_region(W: np.ndarray, u0: np.ndarray, w: float) -> np.ndarray:
        """argmax of ``lam^T u0 - lam^T W lam / 4`` over ``||lam|| <= w`` (``W`` PSD, small)."""
        lam_w, V = np.linalg.eigh(0.5 * (W + W.T))
        lam_w = np.clip(lam_w, 0.0, None)
        ut = V.T @ u0
        # stationary point lam = 2 W^-1 u0 (if inside the ball): the via point is reached
        if np.all(lam_w > 1e-300):
            inner = 2.0 * ut / lam_w
            if np.linalg.norm(inner) <= w:
                return V @ inner
        if w == 0.0:
            return np.zeros_like(u0)

        # boundary: lam = (W/2 + mu I)^-1 u0 with ||lam|| = w, mu > 0 (monotone in mu)
        def norm(mu: float) -> float:
            return float(np.linalg.norm(ut / (0.5 * lam_w + mu)))

        lo, hi = 0.0, max(float(np.linalg.norm(ut)) / w, 1e-300)
        while norm(hi) > w:
            hi *= 2.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if norm(mid) > w:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-15 * hi:
                break
        mu = hi
        return V @ (ut / (0.5 * lam_w + mu))
