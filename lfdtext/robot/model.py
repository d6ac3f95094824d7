"""The KUKA LBR iiwa 7-DOF arm as a Pinocchio model with batched kinematics and dynamics.

Every rigid-body quantity comes from Pinocchio (forward kinematics, Jacobians,
RNEA, CRBA); this module only loads the model, adds a pen-tip frame, and loops
over batches of states into preallocated arrays. A joint friction model
(viscous damping from the URDF plus smooth Coulomb friction) and Gaussian sensor
noise turn rigid-body torques into realistic "measured" torques.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lfdtext._extras import require
from lfdtext.datasets import iiwa_model_dir, iiwa_urdf_path
from lfdtext.validation import (check_float, check_per_joint, check_random_state,
                                check_rows)

pin = require("pinocchio", "robot")   # an ImportError naming the extra if missing

__all__ = ["Arm", "iiwa", "DEFAULT_COULOMB", "FLANGE_FRAME", "TOOL_FRAME"]

#: Coulomb friction levels (N m) used by default, decreasing towards the wrist.
DEFAULT_COULOMB = np.array([2.0, 2.0, 1.5, 1.5, 1.0, 0.6, 0.4])

#: Name of the last link (the flange the pen is mounted on).
FLANGE_FRAME = "lbr_iiwa_link_7"

#: Name of the operational frame added at the pen tip.
TOOL_FRAME = "pen_tip"

_REFERENCES = {
    "world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    "local": pin.ReferenceFrame.LOCAL,
    "world": pin.ReferenceFrame.WORLD,
}


class Arm:
    """A fixed-base serial arm described by a URDF, with a tool frame.

    Use :func:`iiwa` to get the book's KUKA LBR iiwa. All state-taking methods
    accept either a batch, shape ``(N, 7)``, or a single configuration, shape
    ``(7,)``, and return batched or unbatched results accordingly.

    Parameters
    ----------
    urdf_path : str or Path
        The robot description.
    model_dir : str or Path
        Folder the URDF's mesh paths are relative to.
    pen_length : float, default 0.12
        Offset (m) of the tool frame ``"pen_tip"`` from the flange along the
        last link's z axis.
    mass_scale : float or array of shape (nq,), default 1.0
        Factor applied to each moving link's mass and rotational inertia (the
        centre of mass is kept); values other than 1 give a deliberately wrong
        model.
    coulomb : float or array of shape (nq,), optional
        Coulomb friction level per joint (N m); default :data:`DEFAULT_COULOMB`.
    friction_eps : float, default 0.02
        Velocity scale (rad/s) of the smooth sign ``tanh(v / friction_eps)``
        used for Coulomb friction.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    visual_model, collision_model : pinocchio.GeometryModel
    nq : int
    joint_names, frame_names : list of str
    lower, upper : ndarray of shape (nq,)
        Joint position limits (rad).
    velocity_limit, effort_limit, damping : ndarray of shape (nq,)
        From the URDF (rad/s, N m, N m s/rad).
    coulomb : ndarray of shape (nq,)
    tool_frame : str
    """

    def __init__(
        self,
        urdf_path: str | Path,
        model_dir: str | Path,
        *,
        pen_length: float = 0.12,
        mass_scale: float | np.ndarray = 1.0,
        coulomb: float | np.ndarray | None = None,
        friction_eps: float = 0.02,
    ) -> None:
        self.urdf_path = Path(urdf_path)
        self.model_dir = Path(model_dir)
        self.pen_length = check_float(pen_length, "pen_length", minimum=0.0)
        self.friction_eps = check_float(friction_eps, "friction_eps", minimum=0.0,
                                        strict_minimum=True)
        model, collision_model, visual_model = pin.buildModelsFromUrdf(
            str(self.urdf_path), package_dirs=[str(self.model_dir)]
        )
        self.nq = int(model.nq)
        self.mass_scale = check_per_joint(mass_scale, "mass_scale", self.nq)
        if np.any(self.mass_scale <= 0):
            raise ValueError(f"mass_scale must be > 0, got {self.mass_scale}")
        for j in range(1, model.njoints):
            s = float(self.mass_scale[j - 1])
            if s != 1.0:
                inertia = model.inertias[j]
                model.inertias[j] = pin.Inertia(
                    s * inertia.mass, inertia.lever.copy(), s * inertia.inertia
                )
        flange = model.getFrameId(FLANGE_FRAME)
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, self.pen_length]))
        model.addFrame(
            pin.Frame(TOOL_FRAME, model.frames[flange].parentJoint, flange,
                      model.frames[flange].placement * placement, pin.FrameType.OP_FRAME)
        )
        self.model = model
        self.data = model.createData()
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.tool_frame = TOOL_FRAME
        self.joint_names = [str(n) for n in model.names[1:]]
        self.frame_names = [str(f.name) for f in model.frames]
        self.lower = np.array(model.lowerPositionLimit, dtype=float)
        self.upper = np.array(model.upperPositionLimit, dtype=float)
        self.velocity_limit = np.array(model.velocityLimit, dtype=float)
        self.effort_limit = np.array(model.effortLimit, dtype=float)
        self.damping = np.array(model.damping, dtype=float)
        self.coulomb = check_per_joint(DEFAULT_COULOMB if coulomb is None else coulomb,
                                       "coulomb", self.nq)

    # ------------------------------------------------------------------ copies
    def with_mass_scale(self, scale: float | np.ndarray) -> "Arm":
        """A new arm whose link masses and inertias are multiplied by ``scale``.

        The scale composes with this arm's own ``mass_scale``; everything else
        (pen length, friction) is kept.
        """
        scale = check_per_joint(scale, "scale", self.nq)
        if np.any(scale <= 0):
            raise ValueError(f"scale must be > 0, got {scale}")
        return Arm(self.urdf_path, self.model_dir, pen_length=self.pen_length,
                   mass_scale=self.mass_scale * scale, coulomb=self.coulomb,
                   friction_eps=self.friction_eps)

    def copy(self) -> "Arm":
        """An independent copy (own Pinocchio model and data)."""
        return self.with_mass_scale(1.0)

    def __repr__(self) -> str:
        extra = "" if np.all(self.mass_scale == 1) else f", mass_scale={self.mass_scale.tolist()}"
        return f"Arm({self.urdf_path.name!r}, nq={self.nq}, pen_length={self.pen_length}{extra})"

    # --------------------------------------------------------------- helpers
    def frame_id(self, frame: str) -> int:
        """Pinocchio index of a frame, or ``ValueError`` naming ``frame``."""
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            raise ValueError(f"frame must be one of {self.frame_names}, got {frame!r}")
        return int(self.model.getFrameId(frame))

    def check_configurations(self, q: Any, name: str = "q") -> np.ndarray:
        """Validate joint states: an (N, nq) finite float array (a (nq,) row is promoted)."""
        return check_rows(q, name, self.nq)[0]

    def within_limits(self, q: Any, tol: float = 0.0) -> np.ndarray:
        """Boolean (N,) (or scalar) telling whether each configuration is inside the limits."""
        Q, single = check_rows(q, "q", self.nq)
        ok = np.all((Q >= self.lower - tol) & (Q <= self.upper + tol), axis=1)
        return ok[0] if single else ok

    def neutral(self) -> np.ndarray:
        """The middle of the joint ranges."""
        return 0.5 * (self.lower + self.upper)

    def _states(self, **arrays: Any) -> tuple[list[np.ndarray], bool]:
        out, flags = [], []
        for name, value in arrays.items():
            arr, single = check_rows(value, name, self.nq)
            out.append(arr)
            flags.append(single)
        rows = {name: a.shape[0] for name, a in zip(arrays, out)}
        if len(set(rows.values())) > 1:
            detail = ", ".join(f"{n} has {r}" for n, r in rows.items())
            raise ValueError(f"row counts differ: {detail}")
        return out, all(flags)

    # ------------------------------------------------------------- kinematics
    def forward_kinematics(self, q: Any, frame: str = TOOL_FRAME) -> tuple[np.ndarray, np.ndarray]:
        """Position and orientation of ``frame`` in the world.

        Parameters
        ----------
        q : array_like of shape (N, nq) or (nq,)
        frame : str, default "pen_tip"
            Any name in :attr:`frame_names`.

        Returns
        -------
        positions : ndarray of shape (N, 3) or (3,)
        rotations : ndarray of shape (N, 3, 3) or (3, 3)

        Notes
        -----
        The product of joint transforms along the chain (Featherstone, 2008);
        book: chapter :doc:`The robot </notebooks/robot>`, Eqs. :math:numref:`eq-robot-fk` and,
        for the pen tip,
        :math:numref:`eq-robot-tip`.
        """
        fid = self.frame_id(frame)
        Q, single = check_rows(q, "q", self.nq)
        model, data = self.model, self.data
        pos = np.empty((Q.shape[0], 3))
        rot = np.empty((Q.shape[0], 3, 3))
        for i, qi in enumerate(Q):
            pin.forwardKinematics(model, data, qi)
            oMf = pin.updateFramePlacement(model, data, fid)
            pos[i] = oMf.translation
            rot[i] = oMf.rotation
        return (pos[0], rot[0]) if single else (pos, rot)

    def jacobian(self, q: Any, frame: str = TOOL_FRAME,
                 reference: str = "world_aligned") -> np.ndarray:
        """Geometric Jacobian of ``frame``: rows 0:3 linear, 3:6 angular velocity.

        Parameters
        ----------
        q : array_like of shape (N, nq) or (nq,)
        frame : str, default "pen_tip"
        reference : {"world_aligned", "local", "world"}
            Pinocchio's ``LOCAL_WORLD_ALIGNED`` (frame origin velocity and
            angular velocity in world axes), ``LOCAL`` or ``WORLD``.

        Returns
        -------
        ndarray of shape (N, 6, nq) or (6, nq)
        """
        fid = self.frame_id(frame)
        if reference not in _REFERENCES:
            raise ValueError(f"reference must be one of {sorted(_REFERENCES)}, got {reference!r}")
        ref = _REFERENCES[reference]
        Q, single = check_rows(q, "q", self.nq)
        out = np.empty((Q.shape[0], 6, self.nq))
        for i, qi in enumerate(Q):
            out[i] = pin.computeFrameJacobian(self.model, self.data, qi, fid, ref)
        return out[0] if single else out

    # --------------------------------------------------------------- dynamics
    def inverse_dynamics(self, q: Any, v: Any, a: Any) -> np.ndarray:
        """Rigid-body joint torques ``M(q) a + C(q, v) v + g(q)`` (Pinocchio's RNEA).

        No friction or damping is included; see :meth:`friction`.

        Parameters
        ----------
        q, v, a : array_like of shape (N, nq) or (nq,)
            Joint positions (rad), velocities (rad/s), accelerations (rad/s^2).

        Returns
        -------
        ndarray of shape (N, nq) or (nq,)

        Notes
        -----
        The first three terms of Eq. (1) of Yeung & Zhang (2009); book:
        chapter :doc:`Rigid-body dynamics of a 7-DOF arm </notebooks/rigid_body_dynamics>`, eq.
        :math:numref:`eq-rbd-dynamics`,
        and chapter :doc:`Gaussian process regression </notebooks/gaussian_processes>`, eq.
        :math:numref:`eq-gp-rbd`.
        """
        (Q, V, A), single = self._states(q=q, v=v, a=a)
        tau = self._rnea_batch(Q, V, A)
        return tau[0] if single else tau

    def _rnea_batch(self, Q: np.ndarray, V: np.ndarray, A: np.ndarray) -> np.ndarray:
        """RNEA over validated (N, nq) arrays, in one call into Pinocchio's C++ batch loop."""
        n = Q.shape[0]
        if n < 32:  # not worth the batch set-up (a model pool costs ~20 us)
            out = np.empty((n, self.nq))
            for i in range(n):
                out[i] = pin.rnea(self.model, self.data, Q[i], V[i], A[i])
            return out
        # a fresh single-thread pool each call, so later edits of self.model count
        pool = pin.ModelPool(self.model, 1)
        out = np.empty((n, self.nq))
        # (nq, N) Fortran-ordered views of C-ordered (N, nq) arrays: no copies
        pin.rneaInParallel(1, pool, Q.T, V.T, A.T, out.T)
        return out

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)`` (Pinocchio's CRBA, symmetrised).

        Returns
        -------
        ndarray of shape (N, nq, nq) or (nq, nq)

        Notes
        -----
        ``M`` of Eq. (1) of Yeung & Zhang (2009); book: chapter
        :doc:`Rigid-body dynamics of a 7-DOF arm </notebooks/rigid_body_dynamics>`, eq.
        :math:numref:`eq-rbd-dynamics`.
        """
        Q, single = check_rows(q, "q", self.nq)
        out = np.empty((Q.shape[0], self.nq, self.nq))
        for i, qi in enumerate(Q):
            M = pin.crba(self.model, self.data, qi)
            out[i] = np.triu(M) + np.triu(M, 1).T
        return out[0] if single else out

    def gravity(self, q: Any) -> np.ndarray:
        """Gravity torques ``g(q)``.

        Returns
        -------
        ndarray of shape (N, nq) or (nq,)

        Notes
        -----
        ``tau_g`` of Eq. (1) of Yeung & Zhang (2009); book: chapter
        :doc:`Rigid-body dynamics of a 7-DOF arm </notebooks/rigid_body_dynamics>`, eq.
        :math:numref:`eq-rbd-dynamics`.
        """
        Q, single = check_rows(q, "q", self.nq)
        out = np.empty((Q.shape[0], self.nq))
        for i, qi in enumerate(Q):
            out[i] = pin.computeGeneralizedGravity(self.model, self.data, qi)
        return out[0] if single else out

    def coriolis(self, q: Any, v: Any) -> np.ndarray:
        """Coriolis and centrifugal torques ``C(q, v) v``.

        Returns
        -------
        ndarray of shape (N, nq) or (nq,)

        Notes
        -----
        ``tau_v`` of Eq. (1) of Yeung & Zhang (2009); book: chapter
        :doc:`Rigid-body dynamics of a 7-DOF arm </notebooks/rigid_body_dynamics>`, eq.
        :math:numref:`eq-rbd-dynamics`.
        """
        (Q, V), single = self._states(q=q, v=v)
        out = np.empty((Q.shape[0], self.nq))
        for i in range(Q.shape[0]):
            nle = pin.nonLinearEffects(self.model, self.data, Q[i], V[i])
            out[i] = nle - pin.computeGeneralizedGravity(self.model, self.data, Q[i])
        return out[0] if single else out

    def friction(self, v: Any) -> np.ndarray:
        """Joint friction torques ``damping * v + coulomb * tanh(v / friction_eps)``.

        The viscous part is the URDF damping (the same term MuJoCo applies); the
        Coulomb part uses ``tanh`` as a smooth sign with velocity scale
        :attr:`friction_eps` (0.02 rad/s by default), so friction is a
        continuous function of the velocity.

        Parameters
        ----------
        v : array_like of shape (N, nq) or (nq,)

        Returns
        -------
        ndarray, same shape as ``v``

        Notes
        -----
        ``tau_f`` of Eq. (1) of Yeung & Zhang (2009), in the model of the
        book's chapter :doc:`Rigid-body dynamics of a 7-DOF arm </notebooks/rigid_body_dynamics>`,
        eq. :math:numref:`eq-rbd-friction`; also the last term of eq. :math:numref:`eq-gp-rbd` in
        chapter :doc:`Gaussian process regression </notebooks/gaussian_processes>`.
        """
        V, single = check_rows(v, "v", self.nq)
        out = self.damping * V + self.coulomb * np.tanh(V / self.friction_eps)
        return out[0] if single else out

    def measured_torques(self, q: Any, v: Any, a: Any, noise_std: float | np.ndarray = 0.2,
                         friction: bool = True, random_state: Any = None) -> np.ndarray:
        """Torques a joint torque sensor would report: RNEA + friction + Gaussian noise.

        Parameters
        ----------
        q, v, a : array_like of shape (N, nq) or (nq,)
        noise_std : float or array of shape (nq,), default 0.2
            Standard deviation (N m) of independent Gaussian sensor noise.
        friction : bool, default True
            Whether to add :meth:`friction`.
        random_state : None, int or numpy.random.Generator

        Returns
        -------
        ndarray of shape (N, nq) or (nq,)
        """
        (Q, V, A), single = self._states(q=q, v=v, a=a)
        std = check_per_joint(noise_std, "noise_std", self.nq)
        rng = check_random_state(random_state)
        tau = self._rnea_batch(Q, V, A)
        if friction:
            tau += self.damping * V + self.coulomb * np.tanh(V / self.friction_eps)
        if np.any(std > 0):
            tau += std * rng.standard_normal(tau.shape)
        return tau[0] if single else tau


def iiwa(pen_length: float = 0.12, mass_scale: float | np.ndarray = 1.0,
         coulomb: float | np.ndarray | None = None, friction_eps: float = 0.02) -> Arm:
    """The KUKA LBR iiwa 7-DOF arm from ``data/robots/kuka_iiwa`` (BSD-2, via pybullet_data).

    Parameters
    ----------
    pen_length : float, default 0.12
        Distance (m) from the flange to the pen tip along link 7's z axis.
    mass_scale : float or array of shape (7,), default 1.0
        Scale on link masses and inertias (1 = the URDF's values).
    coulomb : float or array of shape (7,), optional
        Coulomb friction levels (N m); default :data:`DEFAULT_COULOMB`.
    friction_eps : float, default 0.02
        Velocity scale (rad/s) of the smooth Coulomb sign.

    Returns
    -------
    Arm
        A fresh object each call (nothing is shared between calls).

    Examples
    --------
    >>> arm = iiwa()
    >>> p, R = arm.forward_kinematics(np.zeros(7), frame="lbr_iiwa_link_7")
    >>> np.round(p, 3).tolist()
    [0.0, 0.0, 1.261]
    """
    return Arm(iiwa_urdf_path(), iiwa_model_dir(), pen_length=pen_length,
               mass_scale=mass_scale, coulomb=coulomb, friction_eps=friction_eps)
