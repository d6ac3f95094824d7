"""Inverse kinematics along Cartesian paths: damped least squares, warm-started point to point.

For each target the joint vector is refined by closed-loop steps

    dq = J^T (J J^T + lambda^2 I)^{-1} e  +  N (k_p (q_posture - q) + k_l g_limits(q)),

with ``J`` the task Jacobian (position rows, plus orientation rows when asked),
``e`` the task error, ``N = I - J^T (J J^T + lambda^2 I)^{-1} J`` the (damped)
null-space projector, and the result clamped inside the joint limits. Each
point starts from the previous point's solution, so a smooth Cartesian path
gives a smooth joint path.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lfdtext._extras import require
from lfdtext.robot.model import Arm
from lfdtext.validation import check_array, check_float, check_int, check_rows

pin = require("pinocchio", "robot")   # an ImportError naming the extra if missing


__all__ = ["IKError", "inverse_kinematics", "READY"]

#: A comfortable elbow-up start configuration (rad), pen pointing down in front of the base.
READY = np.array([0.0, 0.6, 0.0, -1.5, 0.0, 1.0, 0.0])


class IKError(ValueError):
    """A target could not be reached; ``index`` is its row in the path."""

    def __init__(self, message: str, index: int, error: float) -> None:
        super().__init__(message)
        self.index = index
        self.error = error


def _targets(value: Any, name: str, n: int, shape: tuple[int, ...]) -> np.ndarray | None:
    if value is None:
        return None
    arr = check_array(value, name, ndim=(len(shape), len(shape) + 1), min_rows=1)
    if arr.shape == shape:
        arr = np.broadcast_to(arr, (n, *shape))
    if arr.shape != (n, *shape):
        raise ValueError(f"{name} must have shape {shape} or {(n, *shape)}, got {arr.shape}")
    return arr


def inverse_kinematics(
    arm: "Arm",
    positions: Any,
    q0: Any = None,
    frame: str | None = None,
    orientations: Any = None,
    axes: Any = None,
    posture: Any = None,
    *,
    posture_gain: float = 0.05,
    limit_gain: float = 0.5,
    limit_margin: float = 0.02,
    damping: float = 1e-2,
    tol: float = 1e-6,
    rot_tol: float = 1e-5,
    max_iter: int = 200,
    max_step: float = 0.2,
    return_errors: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Joint configurations placing ``frame`` on a sequence of Cartesian targets.

    Parameters
    ----------
    arm : Arm
    positions : array_like of shape (N, 3) or (3,)
        World positions (m) of the frame origin, in path order.
    q0 : array_like of shape (nq,), optional
        Start configuration for the first point (default :data:`READY`, clipped
        into the limits).
    frame : str, optional
        Frame to place (default ``arm.tool_frame``, the pen tip).
    orientations : array_like of shape (N, 3, 3) or (3, 3), optional
        Full orientation targets (world rotation of the frame).
    axes : array_like of shape (N, 3) or (3,), optional
        Target direction of the frame's z axis only (e.g. a pen perpendicular
        to a pad, free to spin about itself). Not with ``orientations``.
    posture : array_like of shape (nq,) or (N, nq), optional
        Preferred configuration pursued in the task's null space.
    posture_gain : float, default 0.05
        Gain of the posture term per iteration (only if ``posture`` is given).
    limit_gain : float, default 0.5
        Gain of the joint-limit avoidance term (acts within 10% of the range
        from a limit).
    limit_margin : float, default 0.02
        Solutions are clamped at least this far (rad) inside the limits.
    damping : float, default 1e-2
        Damping ``lambda`` of the least-squares step.
    tol, rot_tol : float
        Convergence thresholds on the position error (m) and on the
        orientation error (rad).
    max_iter : int, default 200
        Iterations allowed per point.
    max_step : float, default 0.2
        Largest joint change (rad) per iteration.
    return_errors : bool, default False
        Also return the final position error of each point.

    Returns
    -------
    q : ndarray of shape (N, nq) or (nq,)
    errors : ndarray of shape (N,), only if ``return_errors``

    Raises
    ------
    IKError (a ValueError)
        If a target is not reached within ``max_iter`` iterations; the message
        names its index in ``positions``.

    Notes
    -----
    Each iteration is the damped least-squares (Levenberg-Marquardt) step of
    the book's equation :math:numref:`eq-robot-dls`, chapter
    :doc:`The robot </notebooks/robot>`, plus
    joint-limit avoidance and the optional posture in the null space of the
    task Jacobian.
    """
    P, single = check_rows(positions, "positions", 3)
    n, nq = P.shape[0], arm.nq
    frame = arm.tool_frame if frame is None else frame
    fid = arm.frame_id(frame)
    Rt, Zt, Qp = _orientation_targets(orientations, axes, posture, n, nq)
    opts = _Settings(
        posture_gain=check_float(posture_gain, "posture_gain", minimum=0.0),
        limit_gain=check_float(limit_gain, "limit_gain", minimum=0.0),
        limit_margin=check_float(limit_margin, "limit_margin", minimum=0.0),
        damping=check_float(damping, "damping", minimum=0.0),
        tol=check_float(tol, "tol", minimum=0.0, strict_minimum=True),
        rot_tol=check_float(rot_tol, "rot_tol", minimum=0.0, strict_minimum=True),
        max_iter=check_int(max_iter, "max_iter", minimum=1),
        max_step=check_float(max_step, "max_step", minimum=0.0, strict_minimum=True),
    )
    lo = arm.lower + opts.limit_margin
    hi = arm.upper - opts.limit_margin
    if np.any(lo >= hi):
        raise ValueError("limit_margin is larger than half a joint range")
    if q0 is None:
        q = np.clip(READY, lo, hi)
    else:
        q = check_array(q0, "q0", ndim=1)
        if q.shape != (nq,):
            raise ValueError(f"q0 must have {nq} entries, got shape {q.shape}")
        q = np.clip(q, lo, hi)

    n_rows = 3 + (3 if (Rt is not None or Zt is not None) else 0)
    out = np.empty((n, nq))
    errors = np.empty(n)
    e = np.empty(n_rows)
    J = np.empty((n_rows, nq))
    for i in range(n):
        q, err_p, err_r = _solve_point(
            arm, fid, q, P[i], None if Rt is None else Rt[i], None if Zt is None else Zt[i],
            None if Qp is None else Qp[i], opts, (lo, hi), e, J)
        if not (err_p <= opts.tol and err_r <= opts.rot_tol):
            what = f"position error {err_p:.3g} m" + (
                f", orientation error {err_r:.3g} rad" if n_rows == 6 else "")
            raise IKError(
                f"positions[{i}] is unreachable for frame {frame!r}: {what} after "
                f"{opts.max_iter} iterations (target {np.round(P[i], 4).tolist()})",
                index=i, error=err_p,
            )
        out[i] = q
        errors[i] = err_p
    if single:
        return (out[0], errors[:1]) if return_errors else out[0]
    return (out, errors) if return_errors else out


@dataclass(frozen=True)
class _Settings:
    """The checked options of :func:`inverse_kinematics`."""

    posture_gain: float
    limit_gain: float
    limit_margin: float
    damping: float
    tol: float
    rot_tol: float
    max_iter: int
    max_step: float


def _orientation_targets(orientations: Any, axes: Any, posture: Any, n: int, nq: int
                         ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """The checked rotation targets (N, 3, 3), unit axis targets (N, 3) and
    postures (N, nq) of :func:`inverse_kinematics`, each ``None`` if not given."""
    if orientations is not None and axes is not None:
        raise ValueError("orientations and axes cannot both be given")
    Rt = _targets(orientations, "orientations", n, (3, 3))
    if Rt is not None:
        bad = ~np.all(np.abs(np.einsum("nji,njk->nik", Rt, Rt) - np.eye(3)) < 1e-6, axis=(1, 2))
        if np.any(bad):
            raise ValueError(f"orientations[{int(np.argmax(bad))}] is not a rotation matrix")
    Zt = _targets(axes, "axes", n, (3,))
    if Zt is not None:
        norms = np.linalg.norm(Zt, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError("axes must be non-zero vectors")
        Zt = Zt / norms[:, None]
    return Rt, Zt, _targets(posture, "posture", n, (nq,))


def _axis_error(z: np.ndarray, zt: np.ndarray, Jw: np.ndarray, e: np.ndarray,
                J: np.ndarray) -> float:
    """Rotation error of the frame's z axis ``z`` to the target axis ``zt``.

    Writes the rotation vector turning ``z`` onto ``zt`` into ``e`` and the
    angular Jacobian ``Jw`` less its spin about ``z`` (which does not move
    the axis) into ``J``; returns the angle between the axes.
    """
    e[0] = z[1] * zt[2] - z[2] * zt[1]  # z x z_target: the axis's rotation error
    e[1] = z[2] * zt[0] - z[0] * zt[2]
    e[2] = z[0] * zt[1] - z[1] * zt[0]
    J[:] = Jw - z[:, None] * (z @ Jw)
    sin_a = float(np.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2))
    err_r = float(np.arctan2(sin_a, z @ zt))  # angle between the axes
    if sin_a > 1e-12:
        e *= err_r / sin_a  # rotation vector of that angle
    elif err_r > 1.0:  # exactly opposite: turn about any perpendicular axis
        perp = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
        e[:] = np.pi * perp / np.linalg.norm(perp)
    return err_r


def _task_error(arm: "Arm", fid: int, q: np.ndarray, target: np.ndarray,
                R_target: np.ndarray | None, z_target: np.ndarray | None, e: np.ndarray,
                J: np.ndarray) -> tuple[float, float]:
    """Task error ``e`` and Jacobian ``J`` of frame ``fid`` at ``q`` (written in
    place), and the position (m) and orientation (rad) errors."""
    model, data = arm.model, arm.data
    pin.computeJointJacobians(model, data, q)
    oMf = pin.updateFramePlacement(model, data, fid)
    e[:3] = target - oMf.translation
    Jf = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    J[:3] = Jf[:3]
    err_p = float(np.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2))
    err_r = 0.0
    if R_target is not None:
        e[3:] = pin.log3(R_target @ oMf.rotation.T)
        J[3:] = Jf[3:]
        err_r = float(np.linalg.norm(e[3:]))
    elif z_target is not None:
        err_r = _axis_error(oMf.rotation[:, 2], z_target, Jf[3:], e[3:], J[3:])
    return err_p, err_r


def _solve_point(arm: "Arm", fid: int, q: np.ndarray, target: np.ndarray,
                 R_target: np.ndarray | None, z_target: np.ndarray | None,
                 posture: np.ndarray | None, opts: _Settings,
                 limits: tuple[np.ndarray, np.ndarray], e: np.ndarray, J: np.ndarray
                 ) -> tuple[np.ndarray, float, float]:
    """Damped least-squares iterations from ``q`` onto one target; returns the
    configuration and its position and orientation errors."""
    lo, hi = limits
    band = 0.1 * (arm.upper - arm.lower)
    lam2 = opts.damping * opts.damping
    use_null = posture is not None and opts.posture_gain > 0
    for it in range(opts.max_iter + 1):
        err_p, err_r = _task_error(arm, fid, q, target, R_target, z_target, e, J)
        limit_push = np.maximum(band - (q - arm.lower), 0.0) - np.maximum(
            band - (arm.upper - q), 0.0)
        # secondary (null-space) terms act once per point, at its first
        # iteration; the following pure least-squares steps then remove the
        # small task error they leak through the damped projector
        secondary_now = it == 0 and (use_null or (opts.limit_gain > 0 and np.any(limit_push)))
        if err_p <= opts.tol and err_r <= opts.rot_tol and not secondary_now:
            break
        if it == opts.max_iter:
            break
        JJt = J @ J.T
        JJt[np.diag_indices(J.shape[0])] += lam2
        W = np.linalg.solve(JJt, np.column_stack([e, J]))  # (J J^T + l^2 I)^-1 [e, J]
        dq = J.T @ W[:, 0]
        if secondary_now:
            secondary = opts.limit_gain * limit_push
            if use_null:
                secondary = secondary + opts.posture_gain * (posture - q)
            dq += (np.eye(q.size) - J.T @ W[:, 1:]) @ secondary
        step = np.max(np.abs(dq))
        if step > opts.max_step:
            dq *= opts.max_step / step
        q = np.minimum(np.maximum(q + dq, lo), hi)
    return q, err_p, err_r
