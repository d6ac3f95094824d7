"""Chapter "Rigid-body dynamics of a 7-DOF arm": Pinocchio against MuJoCo on the
same URDF, the size of each term of the dynamics equation, and synthetic
inverse-dynamics data sets compared with the real SARCOS data.

Everything is computed from :mod:`lfdtext.robot` (Pinocchio) and
:class:`lfdtext.robot.MujocoArm` (MuJoCo); the SARCOS statistics come from
:func:`lfdtext.datasets.load_sarcos`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from lfdtext.datasets import load_sarcos
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.robot import iiwa, inverse_dynamics_dataset
from lfdtext.validation import check_float, check_int, check_random_state

if TYPE_CHECKING:
    from lfdtext.robot.model import Arm

__all__ = ["SETTINGS", "RigidBodyDynamicsData", "random_states", "agreement", "term_magnitudes",
           "torque_statistics", "compute", "tables", "run"]

#: Sizes per scale: random states for the agreement check, data-set rows.
SETTINGS = {
    "default": {"n_states": 300, "n_samples": 6000},
    "full": {"n_states": 5000, "n_samples": 44484},  # the size of SARCOS' training set
}

#: Seed of every random draw in this chapter.
SEED = 20090601


def random_states(arm: Any, n: int, max_velocity: float = 2.0, max_acceleration: float = 8.0,
                  random_state: Any = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform random joint states inside the position limits.

    Parameters
    ----------
    arm : Arm
    n : int
        Number of states.
    max_velocity, max_acceleration : float
        Velocities and accelerations are uniform in ``[-max, max]`` (rad/s, rad/s^2).
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    q, v, a : ndarray of shape (n, nq)
    """
    n = check_int(n, "n", minimum=1)
    vmax = check_float(max_velocity, "max_velocity", minimum=0.0)
    amax = check_float(max_acceleration, "max_acceleration", minimum=0.0)
    rng = check_random_state(random_state)
    q = rng.uniform(arm.lower, arm.upper, size=(n, arm.nq))
    v = rng.uniform(-vmax, vmax, size=(n, arm.nq))
    a = rng.uniform(-amax, amax, size=(n, arm.nq))
    return q, v, a


def agreement(arm: Any, mj: Any, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> Table:
    """Largest differences between Pinocchio and MuJoCo over the given states.

    MuJoCo's ``mj_inverse`` adds the URDF joint damping ``d * v``, so it is
    compared with Pinocchio's RNEA plus that term; gravity is ``mj_inverse`` at
    zero velocity and acceleration.

    Returns
    -------
    Table
        Columns: quantity, max abs difference, unit, scale of the quantity
        (max abs value, for reference).
    """
    n = q.shape[0]
    zero = np.zeros_like(q)
    rows = []
    tau_pin = arm.inverse_dynamics(q, v, a) + arm.damping * v
    tau_mj = mj.inverse(q, v, a)
    rows.append(["inverse dynamics (RNEA + damping v vs mj_inverse)",
                 float(np.max(np.abs(tau_pin - tau_mj))), "N m", float(np.max(np.abs(tau_mj)))])
    g_pin, g_mj = arm.gravity(q), mj.inverse(q, zero, zero)
    rows.append(["gravity torques g(q)", float(np.max(np.abs(g_pin - g_mj))), "N m",
                 float(np.max(np.abs(g_mj)))])
    M_pin, M_mj = arm.mass_matrix(q), mj.mass_matrix(q)
    rows.append(["mass matrix M(q)", float(np.max(np.abs(M_pin - M_mj))), "kg m^2",
                 float(np.max(np.abs(M_mj)))])
    for frame, label in (("lbr_iiwa_link_7", "link 7"), (arm.tool_frame, "pen tip")):
        p_pin, R_pin = arm.forward_kinematics(q, frame=frame)
        p_mj, R_mj = mj.forward_kinematics(q, frame=frame)
        rows.append([f"FK position, {label}", float(np.max(np.linalg.norm(p_pin - p_mj, axis=1))),
                     "m", float(np.max(np.linalg.norm(p_mj, axis=1)))])
        rows.append([f"FK rotation matrix, {label}", float(np.max(np.abs(R_pin - R_mj))),
                     "-", 1.0])
    return Table(["quantity", "max abs difference", "unit", "max abs value"], rows,
                 labels={"max abs difference": "largest difference",
                         "max abs value": "largest value compared"},
                 formats={"max abs difference": ".1e", "max abs value": ".3g"},
                 caption=f"Pinocchio against MuJoCo on the same URDF, {n} random states",
                 name="tbl-rbd-agreement")


def term_magnitudes(arm: Any, X: np.ndarray) -> Table:
    """RMS (N m) per joint of each term of the dynamics equation over a data set.

    Terms: inertial ``M(q) a``, Coriolis/centrifugal ``C(q, v) v``, gravity
    ``g(q)`` and friction, computed separately with Pinocchio.
    """
    nq = arm.nq
    q, v, a = X[:, :nq], X[:, nq:2 * nq], X[:, 2 * nq:]
    Mq = arm.mass_matrix(q)
    terms = {
        "M(q) a": np.einsum("nij,nj->ni", Mq, a),
        "C(q,v) v": arm.coriolis(q, v),
        "g(q)": arm.gravity(q),
        "friction": arm.friction(v),
    }
    rows = [[f"joint {j + 1}", *[float(np.sqrt(np.mean(t[:, j] ** 2))) for t in terms.values()]]
            for j in range(nq)]
    shown = {"M(q) a": r"$\mathbf M\ddot\theta$", "C(q,v) v": r"$\tau_v$",
             "g(q)": r"$\tau_g$", "friction": r"$\tau_f$"}
    return Table(["joint", *[f"RMS {k} [N m]" for k in terms]], rows,
                 labels={f"RMS {k} [N m]": f"RMS {v} (N m)" for k, v in shown.items()},
                 caption=f"Size of each term of the dynamics equation over {X.shape[0]} samples",
                 name="tbl-rbd-terms")


def torque_statistics(Y_rigid: np.ndarray, Y_measured: np.ndarray, Y_sarcos: np.ndarray) -> Table:
    """Per-joint torque standard deviations: ours (rigid, measured) and SARCOS."""
    rows = [[f"joint {j + 1}", float(Y_rigid[:, j].std()), float(Y_measured[:, j].std()),
             float(Y_sarcos[:, j].std()), float(np.abs(Y_sarcos[:, j]).max())]
            for j in range(Y_rigid.shape[1])]
    return Table(["joint", "iiwa rigid-body std [N m]", "iiwa measured std [N m]",
                  "SARCOS std [N m]", "SARCOS max abs [N m]"], rows,
                 labels={"iiwa rigid-body std [N m]": "iiwa rigid-body std (N m)",
                         "iiwa measured std [N m]": "iiwa measured std (N m)",
                         "SARCOS std [N m]": "SARCOS std (N m)",
                         "SARCOS max abs [N m]": "SARCOS largest (N m)"},
                 caption="Torque spread per joint: synthetic iiwa data against the real "
                         "SARCOS test set", name="tbl-rbd-sarcos")


@dataclass(frozen=True)
class RigidBodyDynamicsData:
    """What :func:`compute` returns.

    Attributes
    ----------
    settings : dict
        ``SETTINGS[scale]``.
    arm : Arm
        The iiwa model.
    agreement : Table
        :func:`agreement` of Pinocchio and MuJoCo over the random states (made
        while the MuJoCo model is open).
    q, v, a : ndarray (n_states, 7)
        The random states.
    X, Y : ndarray
        Synthetic inverse-dynamics data set: ``[q, v, a]`` rows and measured torques.
    Y_rigid : ndarray
        Rigid-body torques of the same rows.
    t : ndarray
        Time within each excitation trajectory.
    Y_sarcos : ndarray
        Torques of the SARCOS test set.
    """

    settings: dict[str, int]
    arm: "Arm"
    agreement: Table
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    Y_rigid: np.ndarray
    t: np.ndarray
    Y_sarcos: np.ndarray


@register("rigid_body_dynamics",
          "Pinocchio vs MuJoCo agreement on the iiwa; synthetic inverse-dynamics data vs SARCOS")
def run(scale: str = "default", progress: bool = False) -> Result:
    """Agreement table, term magnitudes and data-set statistics.

    Parameters
    ----------
    scale : {"default", "full"}
        ``"full"`` uses 5000 random states and a data set the size of SARCOS'
        training set (44,484 rows).
    progress : bool, default False

    Returns
    -------
    Result
        Tables ``agreement``, ``terms``, ``torque_std``; ``data`` is the
        :class:`RigidBodyDynamicsData` of :func:`compute`.
    """
    data = compute(scale, progress)
    return Result(tables=tables(data), data=data)


def compute(scale: str = "default", progress: bool = False) -> RigidBodyDynamicsData:
    """Random states compared in both libraries, and the synthetic data set."""
    # lazy: MuJoCo (with its GL set-up) is loaded only by the experiments that simulate
    from lfdtext.robot.simulation import MujocoArm   # lazy: it loads MuJoCo

    cfg = SETTINGS[check_scale(scale)]
    rng = np.random.default_rng(SEED)
    steps = tqdm(total=2, disable=not progress, desc="rigid_body_dynamics")

    arm = iiwa()
    mj = MujocoArm(arm)
    try:
        q, v, a = random_states(arm, cfg["n_states"], random_state=rng)
        agree = agreement(arm, mj, q, v, a)
    finally:
        mj.close()
    steps.update()

    X, Y, t = inverse_dynamics_dataset(arm, cfg["n_samples"], dt=0.01, noise_std=0.2,
                                       friction=True, random_state=rng, return_time=True)
    nq = arm.nq
    Y_rigid = arm.inverse_dynamics(X[:, :nq], X[:, nq:2 * nq], X[:, 2 * nq:])
    _, Y_sarcos = load_sarcos()
    steps.update()
    steps.close()
    return RigidBodyDynamicsData(settings=dict(cfg), arm=arm, agreement=agree, q=q, v=v, a=a,
                                 X=X, Y=Y, Y_rigid=Y_rigid, t=t, Y_sarcos=Y_sarcos)


def tables(data: RigidBodyDynamicsData) -> dict[str, Table]:
    """Tables ``agreement``, ``terms`` and ``torque_std``."""
    return {"agreement": data.agreement, "terms": term_magnitudes(data.arm, data.X),
            "torque_std": torque_statistics(data.Y_rigid, data.Y, data.Y_sarcos)}
