"""Cartesian impedance control of the pen tip of the iiwa in MuJoCo.

The pen tip behaves like a spring-damper about a commanded path
(Hogan, 1985): the joint torques are

.. math::

    \\tau = J_p^\\top\\big(K_P(t)(x^* - x) + K_V(t)(\\dot x^* - \\dot x)\\big)
          + J_r^\\top\\big(k_R\\, e_R - D_R\\,\\omega\\big)
          + N^\\top \\tau_0 + b(q, \\dot q)
          \\;[+\\, J^\\top \\Lambda\\, (\\ddot x^*, 0)], \\tag{1}

with ``J = (J_p; J_r)`` the pen tip's 6 x 7 Jacobian, ``K_P(t)`` and
``K_V(t)`` full symmetric 3 x 3 matrices (e.g. from
:func:`lfdtext.dsgmr.stiffness_profile`), ``e_R`` the orientation error to a
fixed orientation held by a rotational stiffness ``k_R``, ``b`` MuJoCo's
gravity and Coriolis forces (``qfrc_bias``), ``Lambda = (J M^{-1} J^T)^{-1}``
the operational-space inertia (Khatib, 1987), and ``N^T = I - J^T Lambda J
M^{-1}`` the dynamically consistent projector of a posture torque ``tau_0``
into the null space of the task (the iiwa has one redundant joint). The
bracketed feed-forward term is optional.

At rest under a constant external force ``F`` at the pen tip the torque
balance, premultiplied by ``Lambda J M^{-1}`` (which annihilates the
null-space torque), leaves ``K_P (x^* - x) + F = 0`` and ``e_R = 0``: the
tip is deflected by exactly

.. math::

    x - x^* = K_P^{-1} F, \tag{2}

whatever the pose, the closed form the tests check.

References
----------
Hogan, N. (1985). Impedance control: an approach to manipulation. Part I:
Theory. *Journal of Dynamic Systems, Measurement, and Control*, 107(1), 1-7.

Khatib, O. (1987). A unified approach for motion and force control of robot
manipulators: the operational space formulation. *IEEE Journal on Robotics
and Automation*, 3(1), 43-53.

The equation numbers (1)-(2) are this module's own. Book: chapter
:doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`, eq. :math:numref:`eq-ds-impedance`.
"""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")   # as lfdtext.robot.simulation, before mujoco loads

from dataclasses import dataclass, field  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from lfdtext._extras import require  # noqa: E402
from lfdtext.robot.model import FLANGE_FRAME, TOOL_FRAME  # noqa: E402
from lfdtext.robot.simulation import MujocoArm  # noqa: E402
from lfdtext.validation import check_array, check_float  # noqa: E402

mujoco = require("mujoco", "robot")   # an ImportError naming the extra if missing

__all__ = ["CartesianImpedance", "ImpedanceResult"]


@dataclass
class ImpedanceResult:
    """Outcome of :meth:`CartesianImpedance.simulate`, one row per physics step.

    Attributes
    ----------
    t : ndarray of shape (N,)
        Simulation times (s), every ``timestep`` from the first reference
        time, up to the first one at or after the last reference time.
    x : ndarray of shape (N, 3)
        Pen-tip positions (m).
    x_ref : ndarray of shape (N, 3)
        The commanded path ``x*`` at those times (linearly interpolated).
    q, v : ndarray of shape (N, nq)
        Joint positions and velocities.
    tau : ndarray of shape (N, nq)
        Commanded joint torques (after clipping to the effort limits).
    force : ndarray of shape (N, 3)
        External force applied at the pen tip (N).
    orientation_error : ndarray of shape (N,)
        Angle (rad) between the tool's orientation and the one held.
    """

    t: np.ndarray
    x: np.ndarray
    x_ref: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    force: np.ndarray
    orientation_error: np.ndarray
    extra: dict = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """Distance of the pen tip from the commanded path, shape (N,) (m)."""
        return np.linalg.norm(self.x - self.x_ref, axis=1)

    def at(self, t: Any) -> np.ndarray:
        """Pen-tip positions linearly interpolated at times ``t`` (T,), shape (T, 3)."""
        tq = check_array(t, "t", ndim=1)
        if tq.min() < self.t[0] - 1e-12 or tq.max() > self.t[-1] + 1e-12:
            raise ValueError(f"t must lie within [{self.t[0]}, {self.t[-1]}] s")
        return np.column_stack([np.interp(tq, self.t, self.x[:, i]) for i in range(3)])


def _gains(value: Any, name: str, n: int, *, definite: bool) -> np.ndarray:
    """A (3, 3) or (n, 3, 3) array of symmetric matrices, positive (semi)definite."""
    G = check_array(value, name, ndim=(2, 3))
    if G.shape == (3, 3):
        G = np.broadcast_to(G, (n, 3, 3))
    if G.shape != (n, 3, 3):
        raise ValueError(f"{name} must have shape (3, 3) or ({n}, 3, 3), got {G.shape}")
    if not np.allclose(G, np.swapaxes(G, 1, 2), rtol=1e-9, atol=1e-9 * max(1.0, np.abs(G).max())):
        raise ValueError(f"{name} must hold symmetric matrices")
    lo = np.linalg.eigvalsh(G).min()
    if (definite and lo <= 0.0) or (not definite and lo < -1e-9 * max(1.0, np.abs(G).max())):
        kind = "positive definite" if definite else "positive semidefinite"
        raise ValueError(f"{name} must hold {kind} matrices (an eigenvalue is {lo:.3g})")
    return G


def _rotation_error(R_des: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-frame rotation vector ``sin(theta) n`` taking ``R`` towards ``R_des``:
    half the sum of the cross products of their columns, ``vee(R_des R^T - R R_des^T) / 2``."""
    S = R_des @ R.T
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors (without the overhead of :func:`numpy.cross`)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


class CartesianImpedance:
    """A spring-damper at the pen tip of a :class:`~lfdtext.robot.simulation.MujocoArm`.

    Parameters
    ----------
    sim : MujocoArm
        The simulated arm; its model and data are used (and its data
        overwritten) by :meth:`simulate`.
    rotational_stiffness : float, default 50.0
        ``k_R`` (N m/rad) holding the tool's orientation.
    rotational_damping : float, default 1.0
        Damping ratio of the orientation spring: ``D_R = 2 zeta sqrt(k_R)
        Lambda_R^{1/2}``, with ``Lambda_R`` the rotational operational-space
        inertia at the current configuration (the pen axis has a very small
        inertia, so a fixed damping would be too much there or too little
        elsewhere).
    nullspace_stiffness, nullspace_damping : float, default 10.0 and 2.0
        Gains (N m/rad, N m s/rad) of the posture torque
        ``tau_0 = k_n (q_posture - q) - d_n qdot``, projected into the null
        space of the pen tip's task.
    feedforward : bool, default False
        Add the operational-space feed-forward ``J^T Lambda (xddot*, 0)``.

    Notes
    -----
    Implements the torque law Eq. (1) of :mod:`lfdtext.robot.impedance`
    (Hogan, 1985; Khatib, 1987); book: chapter
    :doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`, eq.
    :math:numref:`eq-ds-impedance`.
    """

    def __init__(self, sim: MujocoArm, *, rotational_stiffness: float = 50.0,
                 rotational_damping: float = 1.0, nullspace_stiffness: float = 10.0,
                 nullspace_damping: float = 2.0, feedforward: bool = False) -> None:
        self.sim = sim
        self.rotational_stiffness = rotational_stiffness
        self.rotational_damping = rotational_damping
        self.nullspace_stiffness = nullspace_stiffness
        self.nullspace_damping = nullspace_damping
        self.feedforward = feedforward

    def __repr__(self) -> str:
        return (f"CartesianImpedance({self.sim!r}, rotational_stiffness="
                f"{self.rotational_stiffness}, rotational_damping={self.rotational_damping}, "
                f"nullspace_stiffness={self.nullspace_stiffness}, nullspace_damping="
                f"{self.nullspace_damping}, feedforward={self.feedforward})")

    def _check_params(self) -> tuple[float, float, float, float]:
        if not isinstance(self.sim, MujocoArm):
            raise TypeError(f"sim must be a MujocoArm, got {type(self.sim).__name__}")
        if not isinstance(self.feedforward, (bool, np.bool_)):
            raise TypeError(f"feedforward must be a bool, got {type(self.feedforward).__name__}")
        return (check_float(self.rotational_stiffness, "rotational_stiffness", minimum=0.0),
                check_float(self.rotational_damping, "rotational_damping", minimum=0.0),
                check_float(self.nullspace_stiffness, "nullspace_stiffness", minimum=0.0),
                check_float(self.nullspace_damping, "nullspace_damping", minimum=0.0))

    def simulate(self, t: Any, path: Any, stiffness: Any, damping: Any, *, q_init: Any,
                 velocity: Any = None, acceleration: Any = None, orientation: Any = None,
                 posture: Any = None, force: Any = None, window: Any = None
                 ) -> ImpedanceResult:
        """Simulate the arm under the impedance law (1) along a commanded path.

        The simulation runs at the arm's time step from ``t[0]`` until
        ``t[-1]`` is reached (the last step may pass it by less than a time
        step, holding the last reference); the path, its velocity and
        acceleration, and the gains are linearly interpolated between the
        reference times (a convex combination of symmetric positive definite
        matrices stays so).

        Parameters
        ----------
        t : array_like of shape (T,)
            Increasing reference times (s), any spacing.
        path : array_like of shape (T, 3)
            Commanded pen-tip positions ``x*`` (m), e.g. a DS-GMR attractor
            path.
        stiffness : array_like of shape (3, 3) or (T, 3, 3)
            ``K_P`` (N/m), symmetric positive definite.
        damping : array_like of shape (3, 3) or (T, 3, 3)
            ``K_V`` (N s/m), symmetric positive semidefinite.
        q_init : array_like of shape (nq,)
            Initial joint configuration (at rest unless the arm's data say
            otherwise: the joint velocities start at zero).
        velocity : array_like of shape (T, 3), optional
            ``xdot*``; default the finite differences of ``path``
            (:func:`numpy.gradient`). Pass zeros for a DS-GMR attractor,
            whose spring acts on the velocity alone (``-K_V xdot``).
        acceleration : array_like of shape (T, 3), optional
            ``xddot*`` for the feed-forward (default: finite differences of
            ``velocity``); used only if ``feedforward`` is set.
        orientation : array_like of shape (3, 3), optional
            Tool orientation to hold (default: the one at ``q_init``).
        posture : array_like of shape (nq,), optional
            Null-space posture (default ``q_init``).
        force : array_like of shape (3,), optional
            External force (N) applied at the pen tip (through MuJoCo's
            ``xfrc_applied`` on the flange body, with the moment that moves
            its point of application from the body's centre of mass to the
            tip).
        window : (float, float), optional
            The force acts for ``window[0] <= t < window[1]``; default: all
            along.

        Returns
        -------
        ImpedanceResult

        Raises
        ------
        RuntimeError
            If the simulation diverges.

        Notes
        -----
        Implements Eq. (1) of :mod:`lfdtext.robot.impedance`; book: chapter
        :doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`, eq.
        :math:numref:`eq-ds-impedance`.
        """
        gains = self._check_params()
        sim = self.sim
        m, d, nq = sim.model, sim.data, sim.nq
        tr, X, Kp, Kv, V, A = self._reference(t, path, stiffness, damping, velocity,
                                              acceleration)
        q0, qp, F, (w0, w1) = _check_loads(q_init, posture, force, window, nq)
        ts, (Xs, Vs, Kps, Kvs, As) = _physics_rate(
            tr, float(m.opt.timestep), X, V, np.asarray(Kp), np.asarray(Kv), A)
        on = (ts >= w0) & (ts < w1)

        mujoco.mj_resetData(m, d)
        d.qpos[:] = q0
        mujoco.mj_forward(m, d)
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, TOOL_FRAME)
        R_des = d.site_xmat[site].reshape(3, 3).copy() if orientation is None else \
            check_array(orientation, "orientation", ndim=2, n_columns=3)
        if R_des.shape != (3, 3) or not np.allclose(R_des.T @ R_des, np.eye(3), atol=1e-6) \
                or np.linalg.det(R_des) < 0:
            raise ValueError("orientation must be a 3 x 3 rotation matrix")
        logs = _run_impedance(sim, gains, ts, (Xs, Vs, Kps, Kvs, As), on, F, R_des, qp)
        d.xfrc_applied[:] = 0.0
        return ImpedanceResult(t=ts, x_ref=Xs, **logs,
                               extra={"orientation": R_des, "posture": qp})

    def _reference(self, t: Any, path: Any, stiffness: Any, damping: Any, velocity: Any,
                   acceleration: Any) -> tuple:
        """The checked reference of :meth:`simulate`: times, path, gains, velocity
        and acceleration (``None`` without feed-forward)."""
        tr = check_array(t, "t", ndim=1, min_rows=2)
        if np.any(np.diff(tr) <= 0):
            raise ValueError("t must be strictly increasing")
        T = tr.size
        X = check_array(path, "path", ndim=2, n_columns=3)
        if X.shape[0] != T:
            raise ValueError(f"path must have {T} rows (one per time), got {X.shape[0]}")
        Kp = _gains(stiffness, "stiffness", T, definite=True)
        Kv = _gains(damping, "damping", T, definite=False)
        V = np.gradient(X, tr, axis=0) if velocity is None else \
            check_array(velocity, "velocity", ndim=2, n_columns=3)
        A = None
        if self.feedforward:
            A = np.gradient(V, tr, axis=0) if acceleration is None else \
                check_array(acceleration, "acceleration", ndim=2, n_columns=3)
        for name, arr in (("velocity", V), ("acceleration", A)):
            if arr is not None and arr.shape[0] != T:
                raise ValueError(f"{name} must have {T} rows (one per time), got {arr.shape[0]}")
        return tr, X, Kp, Kv, V, A


def _check_loads(q_init: Any, posture: Any, force: Any, window: Any, nq: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float]]:
    """The checked start, null-space posture, external force and its time
    window of :meth:`CartesianImpedance.simulate`."""
    q0 = check_array(q_init, "q_init", ndim=1)
    if q0.shape != (nq,):
        raise ValueError(f"q_init must have {nq} entries, got shape {q0.shape}")
    qp = q0.copy() if posture is None else check_array(posture, "posture", ndim=1)
    if qp.shape != (nq,):
        raise ValueError(f"posture must have {nq} entries, got shape {qp.shape}")
    F = np.zeros(3) if force is None else check_array(force, "force", ndim=1)
    if F.shape != (3,):
        raise ValueError(f"force must have 3 entries, got shape {F.shape}")
    if window is None:
        return q0, qp, F, (-np.inf, np.inf)
    w = np.asarray(window, dtype=float)
    if w.shape != (2,) or np.isnan(w).any() or not w[0] < w[1]:
        raise ValueError(f"window must be two times (start, stop) with start < stop, "
                         f"got {window!r}")
    return q0, qp, F, (float(w[0]), float(w[1]))


def _physics_rate(tr: np.ndarray, dt: float, *series: np.ndarray | None
                  ) -> tuple[np.ndarray, list]:
    """Times every ``dt`` from ``tr[0]`` until ``tr[-1]`` is covered, and each
    of ``series`` (rows at ``tr``; ``None`` passes through) linearly
    interpolated at them."""
    T = tr.size
    n = int(np.ceil((tr[-1] - tr[0]) / dt - 1e-9)) + 1       # the last step covers t[-1]
    ts = tr[0] + dt * np.arange(n)
    j = np.clip(np.searchsorted(tr, ts, side="right") - 1, 0, T - 2)
    a = np.clip((ts - tr[j]) / (tr[j + 1] - tr[j]), 0.0, 1.0)

    def lerp(Z: np.ndarray) -> np.ndarray:
        shape = (-1,) + (1,) * (Z.ndim - 1)
        return (1 - a).reshape(shape) * Z[j] + a.reshape(shape) * Z[j + 1]

    return ts, [None if Z is None else lerp(Z) for Z in series]


def _run_impedance(sim: MujocoArm, gains: tuple[float, float, float, float], ts: np.ndarray,
                   ref: tuple, on: np.ndarray, F: np.ndarray, R_des: np.ndarray,
                   qp: np.ndarray) -> dict:
    """Step the simulation under the impedance law (1) along the reference
    ``ref = (x*, xdot*, K_P, K_V, xddot* or None)`` at the times ``ts``;
    returns the logs, as :class:`ImpedanceResult` fields."""
    k_r, zeta_r, k_n, d_n = gains
    Xs, Vs, Kps, Kvs, As = ref
    m, d, nq = sim.model, sim.data, sim.nq
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, TOOL_FRAME)
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, FLANGE_FRAME)
    lim = sim.arm.effort_limit
    n = ts.size
    x_log = np.empty((n, 3))
    q_log = np.empty((n, nq))
    v_log = np.empty((n, nq))
    tau_log = np.empty((n, nq))
    f_log = np.zeros((n, 3))
    rot_log = np.empty(n)
    J = np.zeros((6, nq))
    Jp, Jr = J[:3], J[3:]                                     # views, C-contiguous
    MinvJ = np.empty((6, nq))
    sk = np.sqrt(k_r)
    for i in range(n):
        mujoco.mj_step1(m, d)           # kinematics, inertia, bias forces at (q, qdot)
        q, qd = d.qpos, d.qvel
        x = d.site_xpos[site]
        R = d.site_xmat[site].reshape(3, 3)
        mujoco.mj_jacSite(m, d, Jp, Jr, site)
        mujoco.mj_solveM(m, d, MinvJ, J)                      # rows of (M^-1 J^T)^T
        Ainv = J @ MinvJ.T                                    # J M^-1 J^T
        Lam = np.linalg.inv(Ainv)                             # operational-space inertia
        xd = Jp @ qd
        w = Jr @ qd
        e_r = _rotation_error(R_des, R)
        lr, Ur = np.linalg.eigh(np.linalg.inv(Ainv[3:, 3:]))
        D_r = 2.0 * zeta_r * sk * (Ur * np.sqrt(np.maximum(lr, 0.0))) @ Ur.T
        wrench = np.concatenate([Kps[i] @ (Xs[i] - x) + Kvs[i] @ (Vs[i] - xd),
                                 k_r * e_r - D_r @ w])
        if As is not None:
            wrench += Lam[:, :3] @ As[i]
        tau0 = k_n * (qp - q) - d_n * qd
        null = tau0 - J.T @ (Lam @ (MinvJ @ tau0))            # N^T tau_0
        tau = J.T @ wrench + null + d.qfrc_bias
        np.clip(tau, -lim, lim, out=tau)
        d.qfrc_applied[:] = tau
        d.xfrc_applied[:] = 0.0
        if on[i]:
            d.xfrc_applied[body, :3] = F
            d.xfrc_applied[body, 3:] = _cross(x - d.xipos[body], F)
            f_log[i] = F
        x_log[i] = x
        q_log[i] = q
        v_log[i] = qd
        tau_log[i] = tau
        rot_log[i] = np.arcsin(min(float(np.linalg.norm(e_r)), 1.0))
        mujoco.mj_step2(m, d)
        if not np.all(np.isfinite(d.qpos)):
            raise RuntimeError(f"simulation diverged at t = {ts[i]:.3f} s; lower the "
                               "gains or the time step")
    return {"x": x_log, "q": q_log, "v": v_log, "tau": tau_log, "force": f_log,
            "orientation_error": rot_log}
