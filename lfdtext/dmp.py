"""Discrete dynamic movement primitives (DMPs).

A DMP drives each dimension of a movement with a critically damped spring
towards the goal ``g`` and bends the path with a learned forcing term that is
a function of a phase variable, not of time:

.. math::

    \\tau \\dot z = \\alpha\\,(\\beta\\,(g - y) - z) + S\\, h(t)\\, f(x(t)), \\qquad
    \\tau \\dot y = z, \\qquad
    f(x) = \\frac{\\sum_i w_i\\, \\psi_i(x)}{\\sum_i \\psi_i(x)},\\quad
    \\psi_i(x) = \\exp(-h_i (x - c_i)^2).

Two phase/gating systems are available:

``variant="ijspeert"``
    The exponential canonical system ``tau dx/dt = -alpha_s x`` (phase from 1
    down to ``exp(-alpha_s)``), with the gating equal to the phase, ``h = x``
    (Ijspeert et al. 2013; eqs 7-13 of Li, Yang & Giannetti 2019).
``variant="munzer"``
    A linear phase ``x = min(t / tau, 1)`` and a sigmoid gating
    ``h(t) = 1 / (1 + exp(alpha_h (t / tau - 1)))`` (Kulvicius et al. 2012, as
    used by Munzer, Stulp & Sigaud, eqs 1-4), which gives evenly spread
    regression inputs.

The spatial scaling ``S`` maps the forcing term learned for the demonstrated
start and goal onto a new start and goal. ``scaling="diagonal"`` is the
classic per-dimension factor ``(g' - y0') / (g - y0)``; it divides by zero
when a demonstration ends where it started (handled: the factor falls back to
1) and mirrors a dimension whose displacement changes sign. ``"similarity"``
rotates and scales the whole displacement vector instead, so a stroke
generalised to a new direction is turned, never mirrored. ``"none"`` keeps
the learned forcing unchanged. An explicit ``scale`` passed to
:meth:`DMP.rollout` overrides all three.

The forcing term is fitted by ridge least squares on the normalised radial
basis functions (``forcing="ls"``) or, as Li et al. do for several
demonstrations, by Gaussian mixture regression from the phase to the forcing
values of all demonstrations (``forcing="gmr"``, using :class:`lfdtext.gmr.GMR`).

Rollouts integrate the linear transformation system exactly between samples
(zero-order hold of the forcing term at the step's midpoint), batched over
any number of starts and goals.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import expm

from lfdtext.base import BaseEstimator, check_is_fitted
from lfdtext.validation import check_array, check_float, check_int, check_random_state

__all__ = ["DMP", "similarity_matrix"]

_VARIANTS = ("ijspeert", "munzer")
_SCALINGS = ("diagonal", "similarity", "none")
_FORCINGS = ("ls", "gmr")


def similarity_matrix(d_from: np.ndarray, d_to: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Rotation-and-scaling matrix ``M`` with ``M @ d_from = d_to``.

    The rotation acts in the plane spanned by the two vectors (identity on its
    orthogonal complement). If either vector is (numerically) zero the
    identity is returned: a movement that ends where it starts has no
    direction to turn.

    Parameters
    ----------
    d_from, d_to : ndarray of shape (D,)
    tol : float
        Norms below ``tol`` count as zero.

    Returns
    -------
    ndarray of shape (D, D)
    """
    a = np.asarray(d_from, dtype=float)
    b = np.asarray(d_to, dtype=float)
    D = a.size
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < tol or nb < tol:
        return np.eye(D)
    if D == 1:
        return np.array([[b[0] / a[0]]])
    u, v = a / na, b / nb
    c = float(np.clip(u @ v, -1.0, 1.0))
    if c > 1.0 - 1e-15:
        R = np.eye(D)
    elif c < -1.0 + 1e-12:
        # half turn in the plane of u and any unit vector w orthogonal to u
        e = np.eye(D)[int(np.argmin(np.abs(u)))]
        w = e - (e @ u) * u
        w /= np.linalg.norm(w)
        R = np.eye(D) - 2.0 * np.outer(u, u) - 2.0 * np.outer(w, w)
    else:
        K = np.outer(v, u) - np.outer(u, v)
        R = np.eye(D) + K + (K @ K) / (1.0 + c)
    return (nb / na) * R


class DMP(BaseEstimator):
    """Discrete dynamic movement primitive, one transformation system per dimension.

    Parameters
    ----------
    n_basis : int, default 30
        Number of normalised radial basis functions of the forcing term.
    alpha : float, default 25.0
        Damping gain of the transformation system (``c`` in Li et al.'s eq 10).
    beta : float, optional
        Stiffness ratio; default ``alpha / 4`` (critical damping). The spring
        constant of Li et al.'s eq 10 is ``k = alpha * beta``.
    variant : {"ijspeert", "munzer"}, default "ijspeert"
        Exponential phase gated by itself, or linear phase with sigmoid gating.
    alpha_s : float, default 4.6
        Decay rate of the exponential phase (``variant="ijspeert"``); the phase
        ends at ``exp(-alpha_s)`` (0.01 by default).
    alpha_h : float, default 10.0
        Steepness of the sigmoid gating (``variant="munzer"``).
    scaling : {"diagonal", "similarity", "none"}, default "diagonal"
        How a new start and goal scale the forcing term (see the module notes).
    forcing : {"ls", "gmr"}, default "ls"
        Fit the forcing term by ridge least squares on the basis functions, or
        by Gaussian mixture regression over all demonstrations.
    n_components : int, default 10
        Number of Gaussians when ``forcing="gmr"``.
    reg : float, default 1e-8
        Ridge penalty (relative to the mean diagonal of the normal equations).
    random_state : None, int or numpy.random.Generator
        Seed for the GMR's EM initialisation (``forcing="gmr"`` only).

    Attributes
    ----------
    start_, goal_ : ndarray of shape (n_dims,)
        Start and goal of the (mean) demonstration.
    tau_ : float
        Duration of the demonstrations in seconds.
    dt_ : float
        Their mean sampling period.
    n_dims_ : int
    centers_, widths_ : ndarray of shape (n_basis,)
        Basis-function centres and widths in phase units.
    weights_ : ndarray of shape (n_basis, n_dims)
        Forcing-term weights (``forcing="ls"``).
    gmr_ : lfdtext.gmr.GMR
        Phase-to-forcing regression (``forcing="gmr"``).
    n_demos_ : int
    """

    def __init__(
        self,
        n_basis: int = 30,
        *,
        alpha: float = 25.0,
        beta: float | None = None,
        variant: str = "ijspeert",
        alpha_s: float = 4.6,
        alpha_h: float = 10.0,
        scaling: str = "diagonal",
        forcing: str = "ls",
        n_components: int = 10,
        reg: float = 1e-8,
        random_state: Any = None,
    ) -> None:
        self.n_basis = n_basis
        self.alpha = alpha
        self.beta = beta
        self.variant = variant
        self.alpha_s = alpha_s
        self.alpha_h = alpha_h
        self.scaling = scaling
        self.forcing = forcing
        self.n_components = n_components
        self.reg = reg
        self.random_state = random_state

    # ------------------------------------------------------------------ helpers
    def _check_params(self) -> None:
        check_int(self.n_basis, "n_basis", minimum=2)
        check_float(self.alpha, "alpha", minimum=0.0, strict_minimum=True)
        if self.beta is not None:
            check_float(self.beta, "beta", minimum=0.0, strict_minimum=True)
        if self.variant not in _VARIANTS:
            raise ValueError(f"variant must be one of {_VARIANTS}, got {self.variant!r}")
        check_float(self.alpha_s, "alpha_s", minimum=0.0, strict_minimum=True)
        check_float(self.alpha_h, "alpha_h", minimum=0.0, strict_minimum=True)
        if self.scaling not in _SCALINGS:
            raise ValueError(f"scaling must be one of {_SCALINGS}, got {self.scaling!r}")
        if self.forcing not in _FORCINGS:
            raise ValueError(f"forcing must be one of {_FORCINGS}, got {self.forcing!r}")
        check_int(self.n_components, "n_components", minimum=1)
        check_float(self.reg, "reg", minimum=0.0)

    @property
    def _beta(self) -> float:
        return self.alpha / 4.0 if self.beta is None else float(self.beta)

    def phase(self, t: np.ndarray, tau: float | None = None) -> np.ndarray:
        """Phase ``x(t)`` of the canonical system for times ``t`` (seconds).

        Parameters
        ----------
        t : array_like
            Times since the start of the movement.
        tau : float, optional
            Movement duration (default: the demonstrations' ``tau_``).
        """
        tau = self.tau_ if tau is None else tau
        t = np.asarray(t, dtype=float)
        if self.variant == "ijspeert":
            return np.exp(-self.alpha_s * t / tau)
        return np.minimum(t / tau, 1.0)

    def gating(self, t: np.ndarray, tau: float | None = None) -> np.ndarray:
        """Gating ``h(t)`` that fades the forcing term out (the phase itself, or a sigmoid)."""
        tau = self.tau_ if tau is None else tau
        t = np.asarray(t, dtype=float)
        if self.variant == "ijspeert":
            return np.exp(-self.alpha_s * t / tau)
        return 1.0 / (1.0 + np.exp(self.alpha_h * (t / tau - 1.0)))

    def basis(self, x: np.ndarray) -> np.ndarray:
        """Normalised radial basis functions at phases ``x``; shape (len(x), n_basis)."""
        check_is_fitted(self, "centers_")
        x = np.asarray(x, dtype=float).reshape(-1)
        logits = -self.widths_[None, :] * (x[:, None] - self.centers_[None, :]) ** 2
        logits -= logits.max(axis=1, keepdims=True)
        psi = np.exp(logits)
        return psi / psi.sum(axis=1, keepdims=True)

    def _make_basis(self) -> None:
        n = self.n_basis
        if self.variant == "ijspeert":
            # centres evenly spaced in time, hence geometrically in phase
            centers = np.exp(-self.alpha_s * np.linspace(0.0, 1.0, n))
        else:
            centers = np.linspace(0.0, 1.0, n)
        gaps = np.abs(np.diff(centers))
        gaps = np.append(gaps, gaps[-1])
        self.centers_ = centers
        self.widths_ = 0.5 / gaps**2

    def _scale_matrix(self, d_from: np.ndarray, d_to: np.ndarray) -> np.ndarray:
        if self.scaling == "none":
            return np.eye(d_from.size)
        if self.scaling == "similarity":
            return similarity_matrix(d_from, d_to, tol=1e-9 * self._amplitude)
        small = np.abs(d_from) <= 1e-6 * self._amplitude
        s = np.where(small, 1.0, d_to / np.where(small, 1.0, d_from))
        return np.diag(s)

    @property
    def _amplitude(self) -> float:
        return max(float(self.amplitude_), 1e-300)

    def _forcing_ref(self, t: np.ndarray, tau: float) -> np.ndarray:
        """Forcing term (demonstration frame, gating applied) at times t; (len(t), D)."""
        x = self.phase(t, tau)
        gate = self.gating(t, tau)[:, None]
        if self.forcing == "ls":
            return gate * (self.basis(x) @ self.weights_)
        return gate * self.gmr_.predict(x[:, None])

    # ---------------------------------------------------------------- fitting
    def fit(self, t: np.ndarray, Y: np.ndarray) -> "DMP":
        """Learn the forcing term from one or several demonstrations.

        Parameters
        ----------
        t : array_like of shape (T,)
            Strictly increasing sample times (seconds), shared by all
            demonstrations.
        Y : array_like of shape (T,), (T, D) or (n_demos, T, D)
            Positions. Several demonstrations must share the time grid (align
            them first, e.g. with :func:`lfdtext.align.dtw_align`); each keeps
            its own start and goal, and is mapped onto the mean start and goal
            with the chosen ``scaling`` before the forcing terms are pooled.

        Returns
        -------
        self
        """
        self._check_params()
        t = check_array(t, "t", ndim=1, min_rows=3)
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        Y = check_array(Y, "Y", ndim=(1, 2, 3), min_rows=1)
        if Y.ndim == 1:
            Y = Y[None, :, None]
        elif Y.ndim == 2:
            Y = Y[None]
        n_demos, T, D = Y.shape
        if T != t.size:
            raise ValueError(f"Y must have {t.size} samples along its time axis (len(t)), got {T}")
        tt = t - t[0]
        tau = float(tt[-1])
        yd = np.gradient(Y, tt, axis=1, edge_order=2)
        ydd = np.gradient(yd, tt, axis=1, edge_order=2)
        starts, goals = Y[:, 0, :], Y[:, -1, :]
        F = tau**2 * ydd - self.alpha * (self._beta * (goals[:, None, :] - Y) - tau * yd)

        self.n_dims_ = D
        self.n_demos_ = n_demos
        self.tau_ = tau
        self.dt_ = tau / (T - 1)
        self.start_ = starts.mean(axis=0)
        self.goal_ = goals.mean(axis=0)
        self.amplitude_ = float(np.max(np.ptp(Y, axis=1))) if T > 1 else 0.0
        self._make_basis()
        d_ref = self.goal_ - self.start_
        F_ref = np.empty_like(F)
        for k in range(n_demos):
            S = self._scale_matrix(d_ref, goals[k] - starts[k])
            F_ref[k] = np.linalg.lstsq(S, F[k].T, rcond=None)[0].T
        x = self.phase(tt, tau)
        gate = self.gating(tt, tau)
        if self.forcing == "ls":
            Phi = gate[:, None] * self.basis(x)  # (T, n_basis)
            A = n_demos * (Phi.T @ Phi)
            A[np.diag_indices_from(A)] += self.reg * max(np.trace(A) / A.shape[0], 1e-300)
            b = Phi.T @ F_ref.sum(axis=0)
            self.weights_ = np.linalg.solve(A, b)
        else:
            from lfdtext.gmr import GMR  # models may depend on models, never the reverse

            X_in = np.tile(x, n_demos)[:, None]
            Y_out = (F_ref / gate[None, :, None]).reshape(-1, D)
            self.gmr_ = GMR(self.n_components,
                            random_state=check_random_state(self.random_state)).fit(X_in, Y_out)
        return self

    # ---------------------------------------------------------------- rollout
    def rollout(
        self,
        start: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        duration: float | None = None,
        dt: float | None = None,
        scale: Any = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate the DMP from ``start`` towards ``goal``.

        Parameters
        ----------
        start, goal : array_like of shape (D,) or (B, D), optional
            New start and goal (default: the demonstrated ones). Giving a
            batch of ``B`` starts and/or goals rolls out ``B`` movements at once.
        duration : float, optional
            Movement duration ``tau`` in seconds (default ``tau_``). The path
            is unchanged; only its speed changes.
        dt : float, optional
            Output sampling period (default ``dt_``). The last sample is at
            ``duration`` (rounded to the grid).
        scale : float, array_like of shape (D,) or (D, D), optional
            Explicit spatial scaling of the forcing term, overriding
            ``scaling`` (e.g. a target's size over the demonstration's size).

        Returns
        -------
        t : ndarray of shape (n,)
        Y : ndarray of shape (n, D), or (B, n, D) for a batch
        """
        check_is_fitted(self, "tau_")
        D = self.n_dims_
        batched = False
        starts = self.start_ if start is None else check_array(start, "start", ndim=(1, 2))
        goals = self.goal_ if goal is None else check_array(goal, "goal", ndim=(1, 2))
        for name, arr in (("start", starts), ("goal", goals)):
            if arr.shape[-1] != D:
                raise ValueError(f"{name} must have {D} value(s) per movement, got shape {arr.shape}")
            batched |= arr.ndim == 2
        starts = np.atleast_2d(starts)
        goals = np.atleast_2d(goals)
        if starts.shape[0] != goals.shape[0] and 1 not in (starts.shape[0], goals.shape[0]):
            raise ValueError(f"start and goal batch sizes differ: {starts.shape[0]} and {goals.shape[0]}")
        B = max(starts.shape[0], goals.shape[0])
        starts = np.broadcast_to(starts, (B, D))
        goals = np.broadcast_to(goals, (B, D))
        tau = self.tau_ if duration is None else check_float(
            duration, "duration", minimum=0.0, strict_minimum=True)
        dt = self.dt_ * tau / self.tau_ if dt is None else check_float(
            dt, "dt", minimum=0.0, strict_minimum=True)
        n = int(round(tau / dt)) + 1
        if n < 2:
            raise ValueError(f"dt={dt:g} must be smaller than duration={tau:g}")
        t = np.arange(n) * dt

        if scale is not None:
            S = np.asarray(scale, dtype=float)
            if S.ndim == 0:
                S = S * np.eye(D)
            elif S.shape == (D,):
                S = np.diag(S)
            elif S.shape != (D, D):
                raise ValueError(f"scale must be a number, shape ({D},) or ({D}, {D}), got {S.shape}")
            if not np.all(np.isfinite(S)):
                raise ValueError("scale contains NaN or infinity")
            S = np.broadcast_to(S, (B, D, D))
        else:
            d_ref = self.goal_ - self.start_
            S = np.stack([self._scale_matrix(d_ref, goals[b] - starts[b]) for b in range(B)])

        # exact discretisation of d/dt [e, z] = A [e, z] + [0, f / tau], e = y - g
        a, bta = self.alpha, self._beta
        M = np.zeros((3, 3))
        M[0, 1] = 1.0 / tau
        M[1, 0] = -a * bta / tau
        M[1, 1] = -a / tau
        M[1, 2] = 1.0 / tau
        E = expm(M * dt)
        Ad, Bd = E[:2, :2], E[:2, 2]
        f_ref = self._forcing_ref(t[:-1] + 0.5 * dt, tau)  # (n-1, D)
        f = np.einsum("bij,nj->bni", S, f_ref)  # (B, n-1, D)
        e = starts - goals  # (B, D)
        z = np.zeros((B, D))
        Y = np.empty((B, n, D))
        Y[:, 0] = starts
        for k in range(n - 1):
            e, z = (Ad[0, 0] * e + Ad[0, 1] * z + Bd[0] * f[:, k],
                    Ad[1, 0] * e + Ad[1, 1] * z + Bd[1] * f[:, k])
            Y[:, k + 1] = goals + e
        return t, (Y if batched else Y[0])
