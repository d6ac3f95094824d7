"""The chapter :doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`: a push test on a
2-D point mass and on the iiwa.

Demonstrations reach one fixed target pose from starts that are scattered
around a nominal start (position and heading), so that they vary much at
the beginning and agree at the end (:func:`push_demos`). From them:

``DS-GMR (variable stiffness)``
    a time-driven :class:`lfdtext.gmr.GMR` on the positions gives their mean
    and covariance ``Sigma(t)``; the stiffness ``K_P(t)`` grows with the
    precision ``Sigma(t)^{-1}`` inside ``[K_MIN, K_MAX]`` and
    ``K_V = 2 sqrt(K_P)`` (:func:`lfdtext.dsgmr.stiffness_profile`, log
    scaling); every demonstration's virtual attractor under those gains
    (:func:`lfdtext.dsgmr.virtual_attractor`) is learnt by a second GMR,
    whose mean is the attractor path the spring-damper follows
    (:func:`lfdtext.dsgmr.simulate`);
``DS-GMR (fixed stiffness)``
    the same with ``k_P = K_FIXED`` and ``k_V = 2 sqrt(k_P)`` all along;
``LQR (minimal intervention)``
    the point mass tracking the positions' GMR mean with a finite-horizon
    LQR whose tracking cost is weighed by ``Sigma(t)^{-1}``
    (:func:`lfdtext.dsgmr.lqr_track`).

Each controller runs once undisturbed from the mean start and once for
each push: a force pulse of ``PUSH_FORCE`` for ``PUSH_DURATION`` seconds,
normal to the undisturbed path, starting at one of the push times. The
*deviation* is the distance between the pushed and the undisturbed run
(so that it measures the response to the push alone); the *return time*
is the time from the end of the pulse until the deviation stays below
``RETURN_FRACTION`` of its peak (:func:`return_time`). Every run goes on
for ``HOLD`` seconds after the movement, holding the mean end point, so
that a late push has time to die out. The undisturbed runs are also compared
with the demonstrations' mean (RMSE).

On the robot (:func:`robot_push_test`), the first ``robot_sets`` data sets
are put on the book's pad (``ROBOT_SCALE`` m per unit) and the two DS-GMR
springs drive the pen tip of the simulated iiwa through the Cartesian
impedance controller :class:`lfdtext.robot.impedance.CartesianImpedance`,
with the point mass's gains times a nominal tip mass ``ROBOT_MASS`` in the
pad plane and ``ROBOT_K_NORMAL`` along its normal; pushes of
``ROBOT_PUSH_FORCE`` at the pen tip, in the pad plane and normal to the
path, are measured as for the point mass.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfdtext.dsgmr import (attractor_path, lqr_track, simulate, stiffness_profile,
                           virtual_attractor)
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._figures import pyplot
from lfdtext.gmr import GMR
from lfdtext.planar import hermite_path, min_jerk
from lfdtext.robot.workspace import WritingPad, default_pad
from lfdtext.validation import check_array, check_float, check_int

__all__ = ["SETTINGS", "CONTROLLERS", "ROBOT_CONTROLLERS", "push_demos", "fit_controllers",
           "push_force", "return_time", "pad_origin", "to_pad", "robot_gains", "RobotSetup",
           "robot_push_test", "RobotPushData", "PushData", "compute", "tables", "figures", "run"]

#: Experiment settings per scale.
SETTINGS: dict[str, dict[str, Any]] = {
    "default": dict(n_sets=3, n_demos=8, push_times=tuple(np.round(np.arange(0.1, 1.71, 0.2), 2)),
                    robot_sets=1, robot_push_times=()),
    "full": dict(n_sets=20, n_demos=16, push_times=tuple(np.round(np.arange(0.1, 1.76, 0.05), 2)),
                 robot_sets=4, robot_push_times=tuple(np.round(np.arange(0.1, 1.71, 0.2), 2))),
}
"""``robot_sets`` of the data sets are also run on the iiwa, pushed at ``EARLY``,
``LATE`` and at ``robot_push_times``."""

N_STEPS, DURATION = 200, 2.0
N_COMPONENTS = 12
START = np.array([-1.0, 0.0, 0.0])          # nominal start pose (x, y, heading)
TARGET = np.array([1.0, 0.0, np.pi / 2])    # the target pose, the same for every demonstration
START_SD, HEADING_SD, NOISE = 0.15, np.radians(20.0), 0.002
REACH_TANGENT = 1.5                         # length of the reach's Hermite tangents
K_MIN, K_MAX = 20.0, 500.0
HOLD = 1.0                                  # s: the controllers hold the end point this long
K_FIXED = 100.0
CONTROL_COST = 1e-3
PUSH_FORCE, PUSH_DURATION = 20.0, 0.05
EARLY, LATE = 0.3, 1.5                      # the push times of the chapter's table
RETURN_FRACTION = 0.1
CONTROLLERS = ("DS-GMR (variable stiffness)", "DS-GMR (fixed stiffness)",
               "LQR (minimal intervention)")


def push_demos(n_demos: int = 8, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Demonstrations from scattered starts to one target: times (T,) and paths (M, T, 2).

    Each is the cubic Hermite reach of :func:`lfdtext.planar.hermite_path`
    (tangents of length ``REACH_TANGENT``), run through in ``DURATION``
    with a minimum-jerk timing (at rest at both ends), from a start drawn around
    ``START`` (standard deviations ``START_SD`` in position, ``HEADING_SD``
    in heading) to ``TARGET``, plus white noise of ``NOISE``.
    """
    n_demos = check_int(n_demos, "n_demos", minimum=2)
    rng = np.random.default_rng(seed)
    tau = np.linspace(0.0, 1.0, N_STEPS)
    s = min_jerk(tau)          # minimum-jerk timing
    X = np.empty((n_demos, N_STEPS, 2))
    for m in range(n_demos):
        start = START + np.array([rng.normal(0, START_SD), rng.normal(0, START_SD),
                                  rng.normal(0, HEADING_SD)])
        X[m] = hermite_path(start, TARGET, s, REACH_TANGENT)
    X += rng.normal(scale=NOISE, size=X.shape)
    return DURATION * tau, X


def _time_gmr(t: np.ndarray, X: np.ndarray, seed: int) -> GMR:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)       # EM convergence at max_iter
        return GMR(N_COMPONENTS, max_iter=300, random_state=seed).fit(
            np.tile(t, len(X))[:, None], X.reshape(-1, X.shape[-1]))


def fit_controllers(t: np.ndarray, X: np.ndarray, seed: int = 0) -> dict[str, Any]:
    """Attractor paths, gains and covariances of the three controllers.

    Returns a dict with ``mean`` and ``cov`` (the positions' GMR, (T, 2),
    (T, 2, 2)), ``K_P`` and ``K_V`` (T, 2, 2) of the variable-stiffness
    spring, ``t_run`` (T + H,) the times of a run (the movement, then
    ``HOLD`` seconds holding the mean end point: at rest the attractor is
    the position itself), and per controller, over
    ``t_run``, the path it follows in ``target`` (the attractor for the
    springs, the positions' mean for the LQR) and, for the springs, its
    gains in ``gains``.
    """
    dt = t[1] - t[0]
    mean, cov = attractor_path(_time_gmr(t, X, seed), t)
    K_P, K_V = stiffness_profile(cov, K_MIN, K_MAX, scaling="log")
    Y = np.stack([virtual_attractor(x, dt, K_P, K_V) for x in X])
    target_var = attractor_path(_time_gmr(t, Y, seed), t)[0]
    k_v = 2.0 * np.sqrt(K_FIXED)
    Y0 = np.stack([virtual_attractor(x, dt, K_FIXED, k_v) for x in X])
    target_fixed = attractor_path(_time_gmr(t, Y0, seed), t)[0]
    n_hold = int(round(HOLD / dt))
    hold = lambda a: np.concatenate([a, np.repeat(a[-1:], n_hold, axis=0)])
    # at rest the attractor is the position itself: hold the mean end point
    # (the attractors' last points carry the noise of second differences)
    rest = lambda a: np.concatenate([a, np.repeat(mean[-1:], n_hold, axis=0)])
    eye = np.broadcast_to(np.eye(2), (t.size + n_hold, 2, 2))
    return dict(mean=mean, cov=cov, K_P=K_P, K_V=K_V,
                t_run=t[0] + dt * np.arange(t.size + n_hold),
                target={CONTROLLERS[0]: rest(target_var), CONTROLLERS[1]: rest(target_fixed),
                        CONTROLLERS[2]: rest(mean)},
                cov_run=hold(cov),
                gains={CONTROLLERS[0]: (hold(K_P), hold(K_V)),
                       CONTROLLERS[1]: (K_FIXED * eye, k_v * eye)})


def _run(name: str, fitted: dict[str, Any], dt: float, force: np.ndarray | None) -> np.ndarray:
    x0 = fitted["mean"][0]
    if name == CONTROLLERS[2]:
        return lqr_track(fitted["target"][name], fitted["cov_run"], dt, CONTROL_COST, x0=x0,
                         force=force)[0]
    K_P, K_V = fitted["gains"][name]
    return simulate(fitted["target"][name], K_P, K_V, dt, x0=x0, force=force)[0]


def push_force(path: np.ndarray, t: np.ndarray, t_push: float) -> np.ndarray:
    """A pulse of ``PUSH_FORCE`` over ``PUSH_DURATION`` from ``t_push``, normal to
    ``path`` (T, 2) at that time (to its left); returns (T, 2)."""
    path = check_array(path, "path", ndim=2)
    t_push = check_float(t_push, "t_push", minimum=float(t[0]), maximum=float(t[-1]))
    j = int(np.searchsorted(t, t_push - 1e-12))
    v = np.gradient(path, t, axis=0)[j]
    normal = np.array([-v[1], v[0]]) / max(np.linalg.norm(v), 1e-12)
    on = (t >= t_push - 1e-12) & (t < t_push + PUSH_DURATION - 1e-12)
    f = np.zeros_like(path)
    f[on] = PUSH_FORCE * normal
    return f


def return_time(deviation: np.ndarray, t: np.ndarray, t_release: float,
                fraction: float = RETURN_FRACTION) -> float:
    """Time from ``t_release`` until ``deviation`` (T,) stays below ``fraction`` of its peak.

    ``inf`` if the deviation is above that level at the last step.
    """
    dev = check_array(deviation, "deviation", ndim=1)
    if dev.shape != t.shape:
        raise ValueError(f"deviation must have shape {t.shape}, got {dev.shape}")
    fraction = check_float(fraction, "fraction", minimum=0.0, maximum=1.0, strict_minimum=True)
    level = fraction * dev.max()
    above = np.flatnonzero(dev > level)
    if above.size == 0:
        return 0.0
    last = above[-1]
    if last == dev.size - 1:
        return float("inf")
    return max(float(t[last + 1] - t_release), 0.0)


# ------------------------------------------------------------------ the robot
#: Metres on the pad per unit of the point-mass plane (the stroke is about 10 cm long).
ROBOT_SCALE = 0.05
#: Nominal apparent mass (kg) of the pen tip. The robot's gains are the point
#: mass's times this mass, so that a tip of that mass has the closed loop of
#: the point mass (the iiwa's apparent mass at the pad is 3 to 9 kg,
#: depending on the direction).
ROBOT_MASS = 5.0
#: Stiffness (N/m) along the pad's normal, the same for both springs.
ROBOT_K_NORMAL = ROBOT_MASS * K_MAX
ROBOT_PUSH_FORCE = 10.0                     # N, for PUSH_DURATION, in the pad plane
ROBOT_CONTROLLERS = CONTROLLERS[:2]


def pad_origin(mean: np.ndarray) -> np.ndarray:
    """The point of the point-mass plane put at the pad's centre: the centre
    of the box around the mean path ``mean`` (T, 2)."""
    mean = check_array(mean, "mean", ndim=2, n_columns=2)
    return 0.5 * (mean.min(axis=0) + mean.max(axis=0))


def to_pad(x: Any, origin: np.ndarray, pad: WritingPad) -> np.ndarray:
    """Points (T, 2) of the point-mass plane as world points (T, 3) on ``pad``:
    pad coordinates ``ROBOT_SCALE (x - origin)``, through
    :meth:`lfdtext.robot.workspace.WritingPad.to_world`."""
    return pad.to_world(ROBOT_SCALE * (check_array(x, "x", ndim=2, n_columns=2) - origin))


def robot_gains(K2: Any, V2: Any, pad: WritingPad) -> tuple[np.ndarray, np.ndarray]:
    """Point-mass gains (T, 2, 2) of the pad plane as the robot's (T, 3, 3), N/m and N s/m.

    In the pad's ``(u, v)`` plane the gains are ``ROBOT_MASS`` times the point
    mass's (so ``K_V = 2 sqrt(ROBOT_MASS K_P)``); along the normal the
    stiffness is ``ROBOT_K_NORMAL``, critically damped for ``ROBOT_MASS``; the
    matrices are rotated into the world by the pad's rotation.
    """
    K2 = check_array(K2, "K2", ndim=3)
    V2 = check_array(V2, "V2", ndim=3)
    if K2.shape[1:] != (2, 2) or V2.shape != K2.shape:
        raise ValueError(f"K2 and V2 must both have shape (T, 2, 2), got {K2.shape} and {V2.shape}")
    K = np.zeros((K2.shape[0], 3, 3))
    V = np.zeros_like(K)
    K[:, :2, :2] = ROBOT_MASS * K2
    V[:, :2, :2] = ROBOT_MASS * V2
    K[:, 2, 2] = ROBOT_K_NORMAL
    V[:, 2, 2] = 2.0 * np.sqrt(ROBOT_MASS * ROBOT_K_NORMAL)
    R = pad.rotation
    return R @ K @ R.T, R @ V @ R.T


@dataclass
class RobotPushData:
    """The push test on the iiwa (lengths in m).

    Attributes
    ----------
    push_times : ndarray of shape (n_push,)
    peak, returns : dict of str to ndarray of shape (n_sets, n_push)
        Per spring (:data:`ROBOT_CONTROLLERS`): peak deviation of the pen tip
        from its undisturbed run (m) and return time (s).
    nominal_rmse : dict of str to ndarray of shape (n_sets,)
        RMSE of the undisturbed pen tip to the demonstrations' mean on the pad (m).
    point_mass_rmse : dict of str to ndarray of shape (n_sets,)
        RMSE of the undisturbed pen tip to the same spring's point-mass run
        put on the pad (m), over the whole run: what the arm changes.
    orientation_error : ndarray of shape (n_sets,)
        Largest tilt of the pen from the held orientation over all runs (rad).
    example : dict
        First data set: times, demonstrations on the pad, gains and the runs.
    """

    push_times: np.ndarray
    peak: dict[str, np.ndarray] = field(default_factory=dict)
    returns: dict[str, np.ndarray] = field(default_factory=dict)
    nominal_rmse: dict[str, np.ndarray] = field(default_factory=dict)
    point_mass_rmse: dict[str, np.ndarray] = field(default_factory=dict)
    orientation_error: np.ndarray | None = None
    example: dict[str, Any] = field(default_factory=dict)


class RobotSetup:
    """The simulated iiwa (without dry friction), the book's pad and the impedance
    controller at the pen tip, built once for all runs."""

    def __init__(self) -> None:
        from lfdtext.robot.impedance import CartesianImpedance
        from lfdtext.robot.simulation import MujocoArm
        self.pad = default_pad()
        self.sim = MujocoArm(coulomb=False)
        self.controller = CartesianImpedance(self.sim)

    def start(self, x0: np.ndarray) -> np.ndarray:
        """Joint configuration with the pen tip at ``x0`` (3,), perpendicular to the pad."""
        from lfdtext.robot.ik import inverse_kinematics
        return inverse_kinematics(self.sim.arm, x0, orientations=self.pad.pen_orientation())


def robot_push_test(robot: RobotSetup, t: np.ndarray, X: np.ndarray, fitted: dict[str, Any],
                    push_times: Any, point_mass: dict[str, np.ndarray] | None = None
                    ) -> dict[str, Any]:
    """The push test of one data set on the iiwa, for both DS-GMR springs.

    The demonstrations (M, T, 2), their fitted controllers
    (:func:`fit_controllers`) and attractor paths are put on the pad
    (:func:`to_pad`, :func:`robot_gains`); the pen tip starts at rest at the
    mean start (inverse kinematics, pen perpendicular to the pad) and
    follows each attractor under
    :class:`lfdtext.robot.impedance.CartesianImpedance` (``xdot* = 0``, as in
    the spring of Eq. (1) of :mod:`lfdtext.dsgmr`), once undisturbed and once
    per push: ``ROBOT_PUSH_FORCE`` at the pen tip for ``PUSH_DURATION`` from
    each push time, in the pad plane, normal to the undisturbed path.
    ``point_mass`` (optional) holds each spring's undisturbed point-mass run
    (``t_run`` rows, 2 columns), to measure how far the robot's tip is from it.

    Returns
    -------
    dict
        ``t`` (the simulation times), ``X`` (the demonstrations on the pad,
        (M, T, 3)), ``mean`` (their mean, (T, 3)), ``K_P`` (the variable
        spring's robot stiffness, (T, 3, 3)), ``runs`` (per spring: ``None``
        and each push time to an :class:`~lfdtext.robot.impedance.ImpedanceResult`),
        ``peak``, ``returns`` (per spring, (n_push,)), ``nominal_rmse`` (per
        spring), ``point_mass_rmse`` (per spring, m; only with ``point_mass``) and
        ``orientation_error`` (rad).
    """
    pad = robot.pad
    origin = pad_origin(fitted["mean"])
    t_run = fitted["t_run"]
    Xw = np.stack([to_pad(x, origin, pad) for x in X])
    mean_w = to_pad(X.mean(axis=0), origin, pad)
    q0 = robot.start(to_pad(fitted["mean"][:1], origin, pad)[0])
    R_pen = pad.pen_orientation()
    out: dict[str, Any] = dict(X=Xw, mean=mean_w, runs={}, peak={}, returns={},
                               nominal_rmse={}, point_mass_rmse={}, orientation_error=0.0)
    for c in ROBOT_CONTROLLERS:
        path = to_pad(fitted["target"][c], origin, pad)
        K, V = robot_gains(*fitted["gains"][c], pad)
        if c == ROBOT_CONTROLLERS[0]:
            out["K_P"] = K[:t.size]

        def go(force=None, window=None):
            return robot.controller.simulate(t_run, path, K, V, q_init=q0,
                                             velocity=np.zeros_like(path), orientation=R_pen,
                                             force=force, window=window)

        free = go()
        out["t"] = free.t
        out["nominal_rmse"][c] = float(np.sqrt(np.mean(np.sum((free.at(t) - mean_w) ** 2, -1))))
        if point_mass is not None:
            pm = to_pad(point_mass[c], origin, pad)
            out["point_mass_rmse"][c] = float(np.sqrt(np.mean(np.sum((free.at(t_run) - pm) ** 2,
                                                                     -1))))
        uv_free = pad.to_pad(free.x)[0]
        runs = {None: free}
        peak, ret = np.empty(len(push_times)), np.empty(len(push_times))
        worst = float(free.orientation_error.max())
        for j, tp in enumerate(push_times):
            f2 = push_force(uv_free, free.t, tp)
            d2 = f2[np.flatnonzero(np.any(f2 != 0, axis=1))[0]] / PUSH_FORCE
            F = ROBOT_PUSH_FORCE * (d2[0] * pad.u_axis + d2[1] * pad.v_axis)
            pushed = go(F, (tp - 1e-9, tp + PUSH_DURATION - 1e-9))
            dev = np.linalg.norm(pushed.x - free.x, axis=1)
            peak[j] = dev.max()
            ret[j] = return_time(dev, free.t, tp + PUSH_DURATION)
            worst = max(worst, float(pushed.orientation_error.max()))
            runs[tp] = pushed
        out["runs"][c], out["peak"][c], out["returns"][c] = runs, peak, ret
        out["orientation_error"] = max(out["orientation_error"], worst)
    return out


@dataclass
class PushData:
    """The experiment's numbers.

    Attributes
    ----------
    scale : str
    push_times : ndarray of shape (n_push,)
    peak, returns, final : dict of str to ndarray of shape (n_sets, n_push)
        Per controller: peak deviation, return time (s, ``inf`` when the
        point had not returned by the end of the hold phase) and the
        deviation at the end of the movement.
    nominal_rmse : dict of str to ndarray of shape (n_sets,)
        RMSE of the undisturbed run to the demonstrations' mean.
    variance_stiffness : ndarray of shape (n_sets,)
        Spearman rank correlation, along the movement, between the
        demonstrations' total variance (trace of their sample covariance)
        and the trace of ``K_P(t)``.
    example : dict
        First data set: demonstrations, fitted controllers, undisturbed and
        pushed runs at ``EARLY`` and ``LATE`` for the figures.
    robot : RobotPushData
        The push test on the iiwa (:func:`robot_push_test`) of the first
        ``robot_sets`` data sets.
    """

    scale: str
    push_times: np.ndarray
    peak: dict[str, np.ndarray] = field(default_factory=dict)
    returns: dict[str, np.ndarray] = field(default_factory=dict)
    final: dict[str, np.ndarray] = field(default_factory=dict)
    nominal_rmse: dict[str, np.ndarray] = field(default_factory=dict)
    variance_stiffness: np.ndarray | None = None
    example: dict[str, Any] = field(default_factory=dict)
    robot: RobotPushData | None = None


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    ra = np.argsort(np.argsort(a)).astype(float)
    rb = np.argsort(np.argsort(b)).astype(float)
    return float(np.corrcoef(ra, rb)[0, 1])


def compute(scale: str = "default", progress: bool = False) -> PushData:
    """Run the push test at ``scale`` (see :data:`SETTINGS`)."""
    cfg = SETTINGS[check_scale(scale)]
    n_sets = cfg["n_sets"]
    times = np.array(sorted(set(cfg["push_times"]) | {EARLY, LATE}), dtype=float)
    res = PushData(scale=scale, push_times=times)
    for c in CONTROLLERS:
        res.peak[c] = np.empty((n_sets, times.size))
        res.returns[c] = np.empty((n_sets, times.size))
        res.final[c] = np.empty((n_sets, times.size))
        res.nominal_rmse[c] = np.empty(n_sets)
    res.variance_stiffness = np.empty(n_sets)
    n_robot = min(cfg["robot_sets"], n_sets)
    r_times = np.array(sorted(set(cfg["robot_push_times"]) | {EARLY, LATE}), dtype=float)
    robot = RobotSetup() if n_robot else None
    res.robot = RobotPushData(push_times=r_times, orientation_error=np.empty(n_robot))
    for c in ROBOT_CONTROLLERS:
        res.robot.peak[c] = np.empty((n_robot, r_times.size))
        res.robot.returns[c] = np.empty((n_robot, r_times.size))
        res.robot.nominal_rmse[c] = np.empty(n_robot)
        res.robot.point_mass_rmse[c] = np.empty(n_robot)
    sets = range(n_sets)
    if progress:
        from tqdm import tqdm
        sets = tqdm(sets, desc="push-test data sets")
    for s in sets:
        t, X = push_demos(cfg["n_demos"], seed=s)
        dt = t[1] - t[0]
        fitted = fit_controllers(t, X, seed=s)
        demo_mean = X.mean(axis=0)
        demo_var = np.trace(np.einsum("mti,mtj->tij", X - demo_mean, X - demo_mean)
                            / (len(X) - 1), axis1=1, axis2=2)
        res.variance_stiffness[s] = _spearman(demo_var, np.trace(fitted["K_P"], axis1=1,
                                                                 axis2=2))
        runs: dict[str, dict[Any, np.ndarray]] = {}
        t_run = fitted["t_run"]
        for c in CONTROLLERS:
            free = _run(c, fitted, dt, None)
            err = free[:t.size] - demo_mean
            res.nominal_rmse[c][s] = float(np.sqrt(np.mean(np.sum(err ** 2, -1))))
            runs[c] = {None: free}
            for j, tp in enumerate(times):
                f = push_force(free, t_run, tp)
                pushed = _run(c, fitted, dt, f)
                dev = np.linalg.norm(pushed - free, axis=1)
                res.peak[c][s, j] = dev.max()
                res.final[c][s, j] = dev[t.size - 1]
                res.returns[c][s, j] = return_time(dev, t_run, tp + PUSH_DURATION)
                if tp in (EARLY, LATE):
                    runs[c][tp] = pushed
        if s == 0:
            res.example = dict(t=t, X=X, fitted=fitted, runs=runs, demo_var=demo_var)
        if s < n_robot:
            out = robot_push_test(robot, t, X, fitted, r_times,
                                  {c: runs[c][None] for c in ROBOT_CONTROLLERS})
            for c in ROBOT_CONTROLLERS:
                res.robot.point_mass_rmse[c][s] = out["point_mass_rmse"][c]
                res.robot.peak[c][s] = out["peak"][c]
                res.robot.returns[c][s] = out["returns"][c]
                res.robot.nominal_rmse[c][s] = out["nominal_rmse"][c]
            res.robot.orientation_error[s] = out["orientation_error"]
            if s == 0:
                res.robot.example = out
    return res


def _at(data: PushData, tp: float) -> int:
    return int(np.flatnonzero(np.isclose(data.push_times, tp))[0])


def tables(data: PushData) -> dict[str, Table]:
    """Push early and late per controller; undisturbed tracking error."""
    e, l = _at(data, EARLY), _at(data, LATE)
    rows = []
    for c in CONTROLLERS:
        rows.append([c, float(data.nominal_rmse[c].mean()),
                     float(data.peak[c][:, e].mean()), float(np.median(data.returns[c][:, e])),
                     float(data.peak[c][:, l].mean()), float(np.median(data.returns[c][:, l]))])
    main = Table(["controller", "undisturbed RMSE to the demos' mean",
                  f"push at {EARLY} s: peak deviation", f"push at {EARLY} s: return time [s]",
                  f"push at {LATE} s: peak deviation", f"push at {LATE} s: return time [s]"],
                 rows, caption=f"Push test ({PUSH_FORCE:g} N for {PUSH_DURATION:g} s on a unit "
                               f"mass, normal to the path; mean peak, median return time to "
                               f"{RETURN_FRACTION:.0%} of the peak over the data sets)")
    out = {"push": main}
    rb = data.robot
    if rb is not None and rb.orientation_error.size:
        e, l = (int(np.flatnonzero(np.isclose(rb.push_times, tp))[0]) for tp in (EARLY, LATE))
        rows = [[c, 1e3 * float(rb.nominal_rmse[c].mean()),
                 1e3 * float(rb.peak[c][:, e].mean()), float(np.median(rb.returns[c][:, e])),
                 1e3 * float(rb.peak[c][:, l].mean()), float(np.median(rb.returns[c][:, l]))]
                for c in ROBOT_CONTROLLERS]
        out["robot_push"] = Table(
            ["spring", "undisturbed RMSE to the demos' mean [mm]",
             f"push at {EARLY} s: peak deviation [mm]", f"push at {EARLY} s: return time [s]",
             f"push at {LATE} s: peak deviation [mm]", f"push at {LATE} s: return time [s]"],
            rows, caption=f"Push test on the iiwa ({ROBOT_PUSH_FORCE:g} N for "
                          f"{PUSH_DURATION:g} s at the pen tip, in the pad plane, normal to the "
                          f"path; mean peak, median return time to {RETURN_FRACTION:.0%} of the "
                          f"peak over {rb.orientation_error.size} data set(s))")
    return out


def figures(data: PushData) -> dict[str, Any]:
    """Stiffness against the demonstrations' variance, and the pushes (point mass and robot)."""
    figs = {"stiffness": plot_stiffness(data), "push": plot_push(data),
            "return_times": plot_return_times(data)}
    if data.robot is not None and data.robot.example:
        figs["robot"] = plot_robot(data)
    return figs


def plot_robot(data: PushData):
    """The push test on the iiwa: the pen tip on the pad, its deviation, and the stiffness."""
    plt = pyplot()

    ex = data.robot.example
    pad = default_pad()
    fig = plt.figure(figsize=(12, 7.5))
    grid = fig.add_gridspec(2, 2, height_ratios=(1, 1.6))
    axes = [fig.add_subplot(grid[0, :]), fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])]
    to_uv = lambda x: 1e3 * pad.to_pad(x.reshape(-1, 3))[0].reshape(*x.shape[:-1], 2)
    ax = axes[0]
    for x in to_uv(ex["X"]):
        ax.plot(x[:, 0], x[:, 1], color="0.8", lw=0.8)
    var = ROBOT_CONTROLLERS[0]
    runs = ex["runs"][var]
    ax.plot(*to_uv(runs[None].x).T, "k", lw=1.2, label="pen tip, undisturbed")
    for tp, col in ((EARLY, "tab:red"), (LATE, "tab:green")):
        ax.plot(*to_uv(runs[tp].x).T, color=col, lw=1, label=f"pushed at {tp} s")
    ax.set(xlabel="u on the pad [mm]", ylabel="v on the pad [mm]", aspect="equal",
           title="variable stiffness on the pad")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax = axes[1]
    t = ex["t"]
    for c, ls in zip(ROBOT_CONTROLLERS, ("-", "--")):
        free = ex["runs"][c][None].x
        for tp, col in ((EARLY, "tab:red"), (LATE, "tab:green")):
            dev = 1e3 * np.linalg.norm(ex["runs"][c][tp].x - free, axis=1)
            ax.plot(t, dev, color=col, ls=ls, lw=1,
                    label=f"{c.split('(')[1][:-1]}, push at {tp} s")
    for tp, col in ((EARLY, "tab:red"), (LATE, "tab:green")):
        ax.axvspan(tp, tp + PUSH_DURATION, color=col, alpha=0.2)
    ax.set(xlabel="t [s]", ylabel="deviation of the pen tip [mm]",
           title="deviation from the undisturbed run")
    ax.legend(fontsize=7)
    ax = axes[2]
    ts = data.example["t"]
    R = pad.rotation[:, :2]
    k = np.linalg.eigvalsh(np.einsum("ia,tij,jb->tab", R, ex["K_P"], R))
    ax.semilogy(ts, k[:, 0], color="tab:blue", label="K_P in the pad plane, soft")
    ax.semilogy(ts, k[:, 1], color="tab:blue", ls=":", label="K_P in the pad plane, stiff")
    ax.set(xlabel="t [s]", ylabel="stiffness [N/m]", title="stiffness and spread on the pad")
    ax.set_ylabel("stiffness [N/m]", color="tab:blue")
    ax2 = ax.twinx()
    Xw = ex["X"]
    sd = np.sqrt(np.sum(np.var(Xw, axis=0, ddof=1), axis=-1))
    ax2.semilogy(ts, 1e3 * sd, color="0.4", ls="--", label="demos: √(total variance)")
    ax2.set_ylabel("spread of the demonstrations [mm]")
    for tp, col in ((EARLY, "tab:red"), (LATE, "tab:green")):
        ax.axvline(tp, color=col, lw=0.8)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="center left")
    fig.tight_layout()
    return fig


def plot_stiffness(data: PushData):
    """Demonstrations and attractor path; variance and stiffness along the movement."""
    plt = pyplot()

    ex = data.example
    t, X, fitted = ex["t"], ex["X"], ex["fitted"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
    for x in X:
        axes[0].plot(x[:, 0], x[:, 1], color="0.6", lw=0.8)
    axes[0].plot(fitted["mean"][:, 0], fitted["mean"][:, 1], "k", lw=1.5, label="GMR mean")
    axes[0].plot(*fitted["target"][CONTROLLERS[0]].T, color="tab:purple", lw=1.2,
                 label="attractor path (variable stiffness)")
    axes[0].set(xlabel="x", ylabel="y", title="demonstrations, mean and attractor path")
    axes[0].legend(fontsize=8, loc="lower right")
    ax = axes[1]
    kp = np.linalg.eigvalsh(fitted["K_P"])
    sd = np.sqrt(np.linalg.eigvalsh(fitted["cov"]))
    ax.semilogy(t, sd[:, 1], color="tab:orange", label="GMR σ, wide direction")
    ax.semilogy(t, sd[:, 0], color="tab:orange", ls=":", label="GMR σ, narrow direction")
    ax.semilogy(t, np.sqrt(ex["demo_var"]), color="0.4", ls="--", label="demos: √(total variance)")
    ax.set(xlabel="t [s]", ylabel="spread")
    ax2 = ax.twinx()
    ax2.semilogy(t, kp[:, 0], color="tab:blue", label="K_P, soft direction")
    ax2.semilogy(t, kp[:, 1], color="tab:blue", ls=":", label="K_P, stiff direction")
    ax2.set_ylabel("stiffness", color="tab:blue")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="center left")
    ax.set_title("spread of the demonstrations and stiffness")
    fig.tight_layout()
    return fig


def plot_push(data: PushData):
    """Pushed and undisturbed runs, and the deviation over time, per controller."""
    plt = pyplot()

    ex = data.example
    t = ex["fitted"]["t_run"]
    fig, axes = plt.subplots(2, 3, figsize=(13, 6))
    for j, c in enumerate(CONTROLLERS):
        ax, axd = axes[0, j], axes[1, j]
        for x in ex["X"]:
            ax.plot(x[:, 0], x[:, 1], color="0.85", lw=0.8)
        free = ex["runs"][c][None]
        ax.plot(free[:, 0], free[:, 1], "k", lw=1.2, label="undisturbed")
        for tp, col in ((EARLY, "tab:red"), (LATE, "tab:green")):
            x = ex["runs"][c][tp]
            ax.plot(x[:, 0], x[:, 1], color=col, lw=1, label=f"push at {tp} s")
            axd.plot(t, np.linalg.norm(x - free, axis=1), color=col)
            axd.axvspan(tp, tp + PUSH_DURATION, color=col, alpha=0.2)
        ax.set(title=c, xlabel="x", ylabel="y" if j == 0 else None)
        axd.set(xlabel="t [s]", ylabel="deviation" if j == 0 else None)
    axes[0, 0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def plot_return_times(data: PushData):
    """Median return time against the time of the push, per controller."""
    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.5))
    for c in CONTROLLERS:
        r = np.median(data.returns[c], axis=0)
        axes[0].plot(data.push_times, np.where(np.isfinite(r), r, np.nan), "o-", ms=3, label=c)
        axes[1].plot(data.push_times, data.peak[c].mean(axis=0), "o-", ms=3, label=c)
    axes[0].set(xlabel="time of the push [s]", ylabel="return time [s]",
                title=f"back within {RETURN_FRACTION:.0%} of the peak deviation")
    axes[1].set(xlabel="time of the push [s]", ylabel="peak deviation", yscale="log",
                title="peak deviation")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


@register("dsgmr", "DS-GMR: stiffness from variability and a push test on a 2-D point mass "
                   "and on the iiwa")
def run(scale: str = "default", progress: bool = False) -> Result:
    """Compute, tabulate and plot the push test."""
    data = compute(scale, progress)
    return Result(tables=tables(data), figures=figures(data), data=data)
