"""The same iiwa URDF in MuJoCo: an independent dynamics check, a simulated plant, pictures.

:class:`MujocoArm` compiles ``arm.urdf_path`` with MuJoCo (through ``MjSpec``,
adding a pen-tip site, a pen, a floor and a light; none of them changes the
dynamics), applies the arm's mass scale and its Coulomb friction as MuJoCo
``frictionloss``, and disables contacts. MuJoCo applies the URDF joint damping
itself. It can

* compute inverse dynamics with ``mj_inverse`` (rigid body + damping), to
  compare with Pinocchio's RNEA;
* simulate tracking of a joint trajectory under PD control plus an optional
  feed-forward torque (the plant of the inverse-dynamics chapter);
* render offscreen images (``MUJOCO_GL=egl`` by default, or ``osmesa``).
"""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, Callable  # noqa: E402

import numpy as np  # noqa: E402

from lfdtext._extras import require  # noqa: E402
from lfdtext.robot.model import FLANGE_FRAME, TOOL_FRAME, Arm, iiwa  # noqa: E402
from lfdtext.robot.workspace import WritingPad  # noqa: E402
from lfdtext.validation import (  # noqa: E402
    check_array, check_float, check_int, check_per_joint, check_rows)

mujoco = require("mujoco", "robot")   # an ImportError naming the extra if missing

__all__ = ["MujocoArm", "TrackingResult", "DEFAULT_KP", "DEFAULT_KD"]

#: Default PD gains (N m/rad and N m s/rad), about critically damped for the
#: iiwa's joint inertias and stable with the 1 ms time step.
DEFAULT_KP = np.array([800.0, 800.0, 400.0, 400.0, 100.0, 60.0, 20.0])
DEFAULT_KD = np.array([50.0, 80.0, 25.0, 25.0, 2.5, 1.5, 0.3])


@dataclass
class TrackingResult:
    """Outcome of :meth:`MujocoArm.track`.

    Attributes
    ----------
    t : ndarray of shape (T,)
    q, v : ndarray of shape (T, nq)
        Simulated joint positions and velocities at the reference times.
    tau : ndarray of shape (T, nq)
        Commanded torque (PD + feed-forward) applied from each reference time on.
    feedforward : ndarray of shape (T, nq)
        The feed-forward part of ``tau`` (zeros without feed-forward).
    q_ref : ndarray of shape (T, nq)
    ee, ee_ref : ndarray of shape (T, 3)
        Tool-frame positions reached and wanted.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    feedforward: np.ndarray
    q_ref: np.ndarray
    ee: np.ndarray
    ee_ref: np.ndarray
    extra: dict = field(default_factory=dict)

    @property
    def joint_error(self) -> np.ndarray:
        """``q - q_ref``, shape (T, nq) (rad)."""
        return self.q - self.q_ref

    @property
    def joint_rms(self) -> np.ndarray:
        """RMS joint error per joint, shape (nq,) (rad)."""
        return np.sqrt(np.mean(self.joint_error ** 2, axis=0))

    @property
    def joint_max(self) -> np.ndarray:
        """Largest absolute joint error per joint, shape (nq,) (rad)."""
        return np.max(np.abs(self.joint_error), axis=0)

    @property
    def ee_error(self) -> np.ndarray:
        """Distance of the tool frame from where it should be, shape (T,) (m)."""
        return np.linalg.norm(self.ee - self.ee_ref, axis=1)

    @property
    def ee_rms(self) -> float:
        """RMS tool-frame position error (m)."""
        return float(np.sqrt(np.mean(self.ee_error ** 2)))

    @property
    def ee_max(self) -> float:
        """Largest tool-frame position error (m)."""
        return float(np.max(self.ee_error))

    def summary(self) -> dict[str, float]:
        """Scalar figures: mean joint RMS and max (rad), tool RMS and max (mm)."""
        return {
            "joint_rms_rad": float(np.mean(self.joint_rms)),
            "joint_max_rad": float(np.max(self.joint_max)),
            "ee_rms_mm": 1e3 * self.ee_rms,
            "ee_max_mm": 1e3 * self.ee_max,
        }


def _mj_inverse_rows(m: Any, d: Any, Q: np.ndarray, V: np.ndarray, A: np.ndarray
                     ) -> np.ndarray:
    """``mj_inverse`` torques of MuJoCo model ``m`` (using its data ``d``), row by row of
    the checked (N, nq) arrays ``Q, V, A``, with the model's options as they are."""
    out = np.empty_like(Q)
    for i in range(Q.shape[0]):
        d.qpos[:] = Q[i]
        d.qvel[:] = V[i]
        d.qacc[:] = A[i]
        mujoco.mj_inverse(m, d)
        out[i] = d.qfrc_inverse
    return out


class MujocoArm:
    """The arm's URDF compiled by MuJoCo, with contacts off and gravity on.

    Parameters
    ----------
    arm : Arm, str or Path, optional
        The Pinocchio arm to mirror (its URDF, pen length, mass scale and
        Coulomb levels are used), or a URDF path (a default :class:`Arm` is
        built from it). Default: :func:`lfdtext.robot.iiwa`.
    coulomb : bool, default True
        Set each joint's ``frictionloss`` to ``arm.coulomb`` (MuJoCo's dry
        friction, a soft constraint, close to but not the same as the
        ``tanh`` model of :meth:`Arm.friction`).
    timestep : float, default 0.001
        Physics time step (s).
    limits : bool, default True
        Keep the URDF joint limits active in simulation.
    pad : WritingPad, optional
        Show a writing pad in rendered images (no effect on dynamics).

    Attributes
    ----------
    arm : Arm
    model : mujoco.MjModel
    data : mujoco.MjData
    """

    def __init__(self, arm: Arm | str | Path | None = None, *, coulomb: bool = True,
                 timestep: float = 0.001, limits: bool = True,
                 pad: WritingPad | None = None) -> None:
        if arm is None:
            arm = iiwa()
        elif isinstance(arm, (str, Path)):
            arm = Arm(Path(arm), Path(arm).parent)
        elif not isinstance(arm, Arm):
            raise TypeError(f"arm must be an Arm or a URDF path, got {type(arm).__name__}")
        self.arm = arm
        self.timestep = check_float(timestep, "timestep", minimum=0.0, strict_minimum=True)
        self.coulomb = bool(coulomb)
        self.limits = bool(limits)
        self.pad = pad
        spec = mujoco.MjSpec.from_file(str(arm.urdf_path))
        spec.compiler.discardvisual = False  # keep the (mass-less) scenery geoms below
        names = [j.name for j in spec.joints]
        if names != arm.joint_names:
            raise ValueError(f"arm: joint order differs between Pinocchio {arm.joint_names} "
                             f"and MuJoCo {names}")
        for j, joint in enumerate(spec.joints):
            joint.frictionloss = float(arm.coulomb[j]) if coulomb else 0.0
        flange = spec.body(FLANGE_FRAME)
        flange.add_site(name=TOOL_FRAME, pos=[0.0, 0.0, arm.pen_length], size=[0.004, 0, 0],
                        rgba=[0.8, 0.1, 0.1, 1.0])
        if arm.pen_length > 0:
            flange.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                            size=[0.006, arm.pen_length / 2, 0], pos=[0, 0, arm.pen_length / 2],
                            rgba=[0.12, 0.12, 0.12, 1.0], contype=0, conaffinity=0,
                            density=0.0)
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.1],
                                rgba=[0.92, 0.92, 0.90, 1.0], contype=0, conaffinity=0)
        spec.worldbody.add_light(pos=[0.6, -1.0, 2.5], dir=[-0.2, 0.4, -1.0],
                                 diffuse=[0.8, 0.8, 0.8], castshadow=True)
        if pad is not None:
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(pad.rotation).reshape(-1))
            spec.worldbody.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[pad.size[0] / 2, pad.size[1] / 2, 0.002],
                pos=pad.centre - 0.002 * pad.normal, quat=quat,
                rgba=[0.98, 0.97, 0.93, 1.0], contype=0, conaffinity=0)
        model = spec.compile()
        # mass scale: the body moved by joint k gets the k-th factor (as in Arm)
        for k, s in enumerate(arm.mass_scale):
            body = int(model.jnt_bodyid[k])
            model.body_mass[body] *= float(s)
            model.body_inertia[body] *= float(s)
        model.opt.timestep = self.timestep
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        if not limits:
            model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, 1280)
        model.vis.global_.offheight = max(model.vis.global_.offheight, 960)
        self.model = model
        self.data = mujoco.MjData(model)
        self.nq = int(model.nq)
        self._site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TOOL_FRAME)
        self._renderers: dict[tuple[int, int], Any] = {}

    def __repr__(self) -> str:
        return (f"MujocoArm({self.arm!r}, coulomb={self.coulomb}, timestep={self.timestep}, "
                f"limits={self.limits})")

    # ----------------------------------------------------------- kinematics
    def forward_kinematics(self, q: Any, frame: str = TOOL_FRAME) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of a body (by name) or of the pen-tip site.

        Parameters
        ----------
        q : array_like of shape (N, nq) or (nq,)
        frame : str, default "pen_tip"
            ``"pen_tip"`` or a body name such as ``"lbr_iiwa_link_7"``.

        Returns
        -------
        positions : ndarray of shape (N, 3) or (3,)
        rotations : ndarray of shape (N, 3, 3) or (3, 3)
        """
        Q, single = check_rows(q, "q", self.nq)
        m, d = self.model, self.data
        if frame == TOOL_FRAME:
            idx, xpos, xmat = self._site, d.site_xpos, d.site_xmat
        else:
            idx = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, str(frame))
            if idx < 0:
                bodies = [m.body(i).name for i in range(m.nbody)]
                raise ValueError(f"frame must be {TOOL_FRAME!r} or one of {bodies}, got {frame!r}")
            xpos, xmat = d.xpos, d.xmat
        pos = np.empty((Q.shape[0], 3))
        rot = np.empty((Q.shape[0], 3, 3))
        for i, qi in enumerate(Q):
            d.qpos[:] = qi
            mujoco.mj_kinematics(m, d)
            pos[i] = xpos[idx]
            rot[i] = xmat[idx].reshape(3, 3)
        return (pos[0], rot[0]) if single else (pos, rot)

    # -------------------------------------------------------------- dynamics
    def inverse(self, q: Any, v: Any, a: Any) -> np.ndarray:
        """``mj_inverse`` torques: rigid body plus URDF damping (``damping * v``).

        Constraint forces (joint limits and ``frictionloss``) are switched off
        for the call, so this is directly comparable with
        ``arm.inverse_dynamics(q, v, a) + arm.damping * v``.

        Parameters
        ----------
        q, v, a : array_like of shape (N, nq) or (nq,)

        Returns
        -------
        ndarray of shape (N, nq) or (nq,)
        """
        (Q, V, A), single = self.arm._states(q=q, v=v, a=a)
        m, d = self.model, self.data
        saved = m.opt.disableflags
        m.opt.disableflags = saved | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        try:
            out = _mj_inverse_rows(m, d, Q, V, A)
        finally:
            m.opt.disableflags = saved
        return out[0] if single else out

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Dense joint-space inertia matrix from ``mj_fullM``, shape (N, nq, nq) or (nq, nq)."""
        Q, single = check_rows(q, "q", self.nq)
        m, d = self.model, self.data
        out = np.empty((Q.shape[0], self.nq, self.nq))
        M = np.empty((self.nq, self.nq))
        for i, qi in enumerate(Q):
            d.qpos[:] = qi
            mujoco.mj_fwdPosition(m, d)
            mujoco.mj_fullM(m, d, M)
            out[i] = M
        return out[0] if single else out

    # ------------------------------------------------------------ simulation
    def track(
        self,
        t: Any,
        q_ref: Any,
        v_ref: Any = None,
        a_ref: Any = None,
        kp: Any = None,
        kd: Any = None,
        feedforward: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None,
        *,
        feedforward_input: str = "reference",
        q_init: Any = None,
        v_init: Any = None,
    ) -> TrackingResult:
        """Simulate tracking of a joint trajectory with PD control plus feed-forward.

        The applied torque is ``tau_ff + kp (q_ref - q) + kd (v_ref - v)``,
        clipped to the effort limits. The PD part acts at every physics step on
        the linearly interpolated reference; the feed-forward part is held
        constant between reference samples (zero-order hold).

        Parameters
        ----------
        t : array_like of shape (T,)
            Evenly spaced reference times (s); their spacing must be a multiple
            of :attr:`timestep`.
        q_ref : array_like of shape (T, nq)
        v_ref, a_ref : array_like of shape (T, nq), optional
            Reference velocities and accelerations (default: finite differences
            of ``q_ref`` with :func:`numpy.gradient`).
        kp, kd : float or array of shape (nq,), optional
            PD gains (default :data:`DEFAULT_KP`, :data:`DEFAULT_KD`).
        feedforward : callable, optional
            ``feedforward(q, v, a) -> tau`` with (n, nq) arrays in and out,
            e.g. ``arm.inverse_dynamics`` or a learned model's prediction.
        feedforward_input : {"reference", "measured"}, default "reference"
            ``"reference"``: called once on the whole reference (batched).
            ``"measured"``: called at each reference sample on the simulated
            ``q``, ``v`` (one row) and the reference acceleration.
        q_init, v_init : array_like of shape (nq,), optional
            Initial state (default: the reference at ``t[0]``).

        Returns
        -------
        TrackingResult

        Notes
        -----
        Simulates the feed-forward computed-torque control law, the book's
        equation :math:numref:`eq-mt-ctc` in chapter
        :doc:`Multi-task GP regression for inverse dynamics </notebooks/multitask_gp>`.
        """
        t, n_sub, Qr, Vr, Ar = self._tracking_reference(t, q_ref, v_ref, a_ref)
        T = t.shape[0]
        kp = check_per_joint(DEFAULT_KP if kp is None else kp, "kp", self.nq)
        kd = check_per_joint(DEFAULT_KD if kd is None else kd, "kd", self.nq)
        if feedforward is not None and not callable(feedforward):
            raise TypeError("feedforward must be callable or None")
        if feedforward_input not in ("reference", "measured"):
            raise ValueError(f"feedforward_input must be 'reference' or 'measured', "
                             f"got {feedforward_input!r}")
        ff = np.zeros((T, self.nq))
        if feedforward is not None and feedforward_input == "reference":
            ff = np.asarray(feedforward(Qr.copy(), Vr.copy(), Ar.copy()), dtype=float)
            if ff.shape != (T, self.nq) or not np.all(np.isfinite(ff)):
                raise ValueError(f"feedforward must return finite torques of shape "
                                 f"{(T, self.nq)}, got {ff.shape}")
        measured = feedforward if feedforward_input == "measured" else None

        q0 = Qr[0] if q_init is None else check_array(q_init, "q_init", ndim=1)
        v0 = Vr[0] if v_init is None else check_array(v_init, "v_init", ndim=1)
        if q0.shape != (self.nq,) or v0.shape != (self.nq,):
            raise ValueError(f"q_init and v_init must have {self.nq} entries")

        # reference at physics rate: linear interpolation between samples
        frac = (np.arange(n_sub) / n_sub)[None, :, None]  # (1, n_sub, 1)
        nxt_q = np.vstack([Qr[1:], Qr[-1:]])
        nxt_v = np.vstack([Vr[1:], Vr[-1:]])
        Qf = (Qr[:, None, :] * (1 - frac) + nxt_q[:, None, :] * frac).reshape(-1, self.nq)
        Vf = (Vr[:, None, :] * (1 - frac) + nxt_v[:, None, :] * frac).reshape(-1, self.nq)
        q_log, v_log, tau_log = self._run_tracking(t, n_sub, Qf, Vf, Ar, kp, kd, ff, measured,
                                                   q0, v0)
        ee_ref = self.arm.forward_kinematics(Qr)[0]
        ee = self.arm.forward_kinematics(q_log)[0]
        return TrackingResult(t=t, q=q_log, v=v_log, tau=tau_log, feedforward=ff, q_ref=Qr,
                              ee=ee, ee_ref=ee_ref, extra={"kp": kp, "kd": kd, "n_sub": n_sub})

    def _tracking_reference(self, t: Any, q_ref: Any, v_ref: Any, a_ref: Any) -> tuple:
        """The checked reference of :meth:`track`: times, physics steps per
        sample, and positions, velocities and accelerations (T, nq)."""
        t = check_array(t, "t", ndim=1, min_rows=2)
        T = t.shape[0]
        dt_ref = float(t[1] - t[0])
        if dt_ref <= 0 or not np.allclose(np.diff(t), dt_ref, rtol=1e-6, atol=1e-12):
            raise ValueError("t must be evenly spaced and increasing")
        n_sub = int(round(dt_ref / self.timestep))
        if n_sub < 1 or abs(n_sub * self.timestep - dt_ref) > 1e-9 * max(1.0, dt_ref):
            raise ValueError(f"t: the spacing {dt_ref} s must be a multiple of the time step "
                             f"{self.timestep} s")
        Qr, _ = check_rows(q_ref, "q_ref", self.nq)
        if Qr.shape[0] != T:
            raise ValueError(f"q_ref must have {T} rows (one per time), got {Qr.shape[0]}")
        if v_ref is None:
            Vr = np.gradient(Qr, dt_ref, axis=0)
        else:
            Vr = check_rows(v_ref, "v_ref", self.nq)[0]
        if a_ref is None:
            Ar = np.gradient(Vr, dt_ref, axis=0)
        else:
            Ar = check_rows(a_ref, "a_ref", self.nq)[0]
        for name, arr in (("v_ref", Vr), ("a_ref", Ar)):
            if arr.shape[0] != T:
                raise ValueError(f"{name} must have {T} rows (one per time), got {arr.shape[0]}")
        return t, n_sub, Qr, Vr, Ar

    def _run_tracking(self, t: np.ndarray, n_sub: int, Qf: np.ndarray, Vf: np.ndarray,
                      Ar: np.ndarray, kp: np.ndarray, kd: np.ndarray, ff: np.ndarray,
                      measured: Callable | None, q0: np.ndarray, v0: np.ndarray) -> tuple:
        """Step the PD law plus feed-forward ``ff`` (filled in per sample by
        ``measured`` when given) from ``(q0, v0)`` along the physics-rate
        reference ``(Qf, Vf)``; returns the logged positions, velocities and
        torques, one row per reference sample."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = q0
        d.qvel[:] = v0
        mujoco.mj_forward(m, d)
        lim = self.arm.effort_limit
        low = -lim
        qpos, qvel, qfrc = d.qpos, d.qvel, d.qfrc_applied   # views of the simulator's state
        T = t.shape[0]
        q_log = np.empty((T, self.nq))
        v_log = np.empty((T, self.nq))
        tau_log = np.empty((T, self.nq))
        k = 0
        for i in range(T):
            q_log[i] = d.qpos
            v_log[i] = d.qvel
            if measured is not None:
                f = np.asarray(measured(d.qpos[None, :].copy(), d.qvel[None, :].copy(),
                                        Ar[i:i + 1].copy()), dtype=float).reshape(-1)
                if f.shape != (self.nq,) or not np.all(np.isfinite(f)):
                    raise ValueError("feedforward must return finite torques of shape (1, nq)")
                ff[i] = f
            ffi = ff[i]
            for _ in range(n_sub):
                tau = ffi + kp * (Qf[k] - qpos) + kd * (Vf[k] - qvel)
                np.maximum(tau, low, out=tau)     # np.clip(tau, low, lim), with less
                np.minimum(tau, lim, out=tau)     # overhead per physics step
                qfrc[:] = tau
                if _ == 0:
                    tau_log[i] = tau
                mujoco.mj_step(m, d)
                k += 1
            if not np.all(np.isfinite(d.qpos)):
                raise RuntimeError(f"simulation diverged at t = {t[i]:.3f} s; lower the gains "
                                   "or the time step")
        return q_log, v_log, tau_log

    # ------------------------------------------------------------- rendering
    def render(self, q: Any, width: int = 640, height: int = 480, *,
               lookat: Any = (0.35, 0.0, 0.45), distance: float = 2.0,
               azimuth: float = 145.0, elevation: float = -20.0,
               points: Any = None, point_radius: float = 0.004,
               point_rgba: Any = (0.85, 0.1, 0.1, 1.0)) -> np.ndarray:
        """An offscreen RGB image of the arm at configuration ``q``.

        Parameters
        ----------
        q : array_like of shape (nq,)
        width, height : int
            Image size in pixels (at most 1280 x 960).
        lookat, distance, azimuth, elevation
            Free camera: target point (m), distance (m), angles (degrees).
        points : array_like of shape (P, 3), optional
            World points drawn as small spheres (e.g. the traced path).
        point_radius : float
        point_rgba : 4 floats

        Returns
        -------
        ndarray of shape (height, width, 3), dtype uint8
        """
        Q, single = check_rows(q, "q", self.nq)
        if not single:
            raise ValueError(f"q must be a single configuration of shape ({self.nq},)")
        width = check_int(width, "width", minimum=16, maximum=self.model.vis.global_.offwidth)
        height = check_int(height, "height", minimum=16,
                           maximum=self.model.vis.global_.offheight)
        pts = None if points is None else check_array(points, "points", ndim=2, n_columns=3)
        m, d = self.model, self.data
        d.qpos[:] = Q[0]
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        key = (width, height)
        if key not in self._renderers:
            self._renderers[key] = mujoco.Renderer(m, height=height, width=width,
                                                   max_geom=10000)
        renderer = self._renderers[key]
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = check_array(lookat, "lookat", ndim=1)
        cam.distance = check_float(distance, "distance", minimum=0.0, strict_minimum=True)
        cam.azimuth = check_float(azimuth, "azimuth")
        cam.elevation = check_float(elevation, "elevation")
        renderer.update_scene(d, camera=cam)
        if pts is not None:
            scene = renderer.scene
            rgba = np.asarray(point_rgba, dtype=np.float32)
            size = np.array([point_radius, 0.0, 0.0])
            eye = np.eye(3).reshape(-1)
            for p in pts[: scene.maxgeom - scene.ngeom]:
                mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE,
                                    size, p, eye, rgba)
                scene.ngeom += 1
        return renderer.render().copy()

    def close(self) -> None:
        """Release the offscreen rendering contexts."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> "MujocoArm":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
