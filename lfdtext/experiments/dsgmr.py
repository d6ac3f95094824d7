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

The GMRs are trained on every ``FIT_EVERY``-th time step. Every measure is
kept per data set (seeds 0, 1, ...; 10 at the default scale), so that the
chapter reads each comparison as a mean with its interval over the data sets.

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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Iterable, Sequence

import numpy as np

from lfdtext.dsgmr import (attractor_path, lqr_track, simulate, stiffness_profile,
                           virtual_attractor)
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._figures import pyplot
from lfdtext.gmr import GMR
from lfdtext.planar import hermite_path, min_jerk
from lfdtext.robot.workspace import WritingPad, default_pad
from lfdtext.validation import check_array, check_float, check_int

if TYPE_CHECKING:
    from lfdtext.robot.impedance import ImpedanceResult

__all__ = ["SETTINGS", "CONTROLLERS", "ROBOT_CONTROLLERS", "push_demos", "Controllers",
           "fit_controllers", "push_force", "return_time", "pad_origin", "to_pad",
           "robot_gains", "RobotSetup", "RobotRuns", "robot_push_test", "RobotPushData",
           "PushExample", "PushData", "compute", "tables", "figures", "run"]

#: Experiment settings per scale.
SETTINGS: dict[str, dict[str, Any]] = {
    "default": dict(n_sets=10, n_demos=8,
                    push_times=tuple(np.round(np.arange(0.1, 1.71, 0.2), 2)),
                    robot_sets=1, robot_push_times=()),
    "full": dict(n_sets=20, n_demos=16,
                 push_times=tuple(np.round(np.arange(0.1, 1.76, 0.05), 2)),
                 robot_sets=10, robot_push_times=tuple(np.round(np.arange(0.1, 1.71, 0.2), 2))),
}
"""``n_sets`` data sets (seeds 0, 1, ...) for the point mass, 10 at the default
scale so that every comparison rests on 10 draws; the first ``robot_sets`` of
them are also run on the iiwa (one at the default scale, for its cost: about
5 s a data set), pushed at ``EARLY``, ``LATE`` and at ``robot_push_times``."""

N_STEPS, DURATION = 200, 2.0
N_COMPONENTS = 12
#: The GMRs are trained on every ``FIT_EVERY``-th time step of the
#: demonstrations (they are evaluated at every step). Chosen for cost, not by
#: result: on data set 0, one fit on all 200 steps took 1.7 s and stopped at
#: ``max_iter=300`` unconverged, on every second step 0.32 s (converged after
#: 124 iterations).
FIT_EVERY = 2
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
    T = np.tile(t[::FIT_EVERY], len(X))[:, None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)       # EM convergence at max_iter
        return GMR(N_COMPONENTS, max_iter=300, random_state=seed).fit(
            T, X[:, ::FIT_EVERY].reshape(-1, X.shape[-1]))


@dataclass(frozen=True)
class Controllers:
    """The three controllers fitted to one data set (:func:`fit_controllers`).

    Attributes
    ----------
    mean : ndarray of shape (T, 2)
        The positions' GMR mean.
    cov : ndarray of shape (T, 2, 2)
        The positions' GMR covariance.
    K_P, K_V : ndarray of shape (T, 2, 2)
        Gains of the variable-stiffness spring along the movement.
    t_run : ndarray of shape (T + H,)
        Times of a run: the movement, then ``HOLD`` seconds holding the mean
        end point (at rest the attractor is the position itself).
    target : dict of str to ndarray of shape (T + H, 2)
        Per controller, the path it follows over ``t_run`` (the attractor for
        the springs, the positions' mean for the LQR).
    cov_run : ndarray of shape (T + H, 2, 2)
        The positions' covariance over ``t_run`` (the LQR's weights).
    gains : dict of str to (ndarray, ndarray)
        Per spring, ``K_P`` and ``K_V`` over ``t_run``, each (T + H, 2, 2).
    """

    mean: np.ndarray
    cov: np.ndarray
    K_P: np.ndarray
    K_V: np.ndarray
    t_run: np.ndarray
    target: dict[str, np.ndarray]
    cov_run: np.ndarray
    gains: dict[str, tuple[np.ndarray, np.ndarray]]


def fit_controllers(t: np.ndarray, X: np.ndarray, seed: int = 0) -> Controllers:
    """Attractor paths, gains and covariances of the three controllers (:class:`Controllers`).

    ``t`` (T,) and ``X`` (M, T, 2) are the demonstrations of :func:`push_demos`.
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

    def hold(a: np.ndarray) -> np.ndarray:
        return np.concatenate([a, np.repeat(a[-1:], n_hold, axis=0)])

    def rest(a: np.ndarray) -> np.ndarray:
        # at rest the attractor is the position itself: hold the mean end point
        # (the attractors' last points carry the noise of second differences)
        return np.concatenate([a, np.repeat(mean[-1:], n_hold, axis=0)])

    eye = np.broadcast_to(np.eye(2), (t.size + n_hold, 2, 2))
    return Controllers(
        mean=mean, cov=cov, K_P=K_P, K_V=K_V, t_run=t[0] + dt * np.arange(t.size + n_hold),
        target={CONTROLLERS[0]: rest(target_var), CONTROLLERS[1]: rest(target_fixed),
                CONTROLLERS[2]: rest(mean)},
        cov_run=hold(cov),
        gains={CONTROLLERS[0]: (hold(K_P), hold(K_V)),
               CONTROLLERS[1]: (K_FIXED * eye, k_v * eye)})


def _run(name: str, fitted: Controllers, dt: float, force: np.ndarray | None) -> np.ndarray:
    x0 = fitted.mean[0]
    if name == CONTROLLERS[2]:
        return lqr_track(fitted.target[name], fitted.cov_run, dt, CONTROL_COST, x0=x0,
                         force=force)[0]
    K_P, K_V = fitted.gains[name]
    return simulate(fitted.target[name], K_P, K_V, dt, x0=x0, force=force)[0]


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


@dataclass(frozen=True)
class RobotRuns:
    """The push test of one data set on the iiwa (:func:`robot_push_test`; lengths in m).

    Attributes
    ----------
    t : ndarray of shape (N,)
        The simulation times (s).
    X : ndarray of shape (M, T, 3)
        The demonstrations on the pad.
    mean : ndarray of shape (T, 3)
        Their mean.
    K_P : ndarray of shape (T, 3, 3)
        The variable spring's stiffness on the robot (N/m).
    free : dict of str to ImpedanceResult
        Per spring, the undisturbed run.
    pushed : dict of str to dict of float to ImpedanceResult
        Per spring and push time, the pushed run.
    peak, returns : dict of str to ndarray of shape (n_push,)
        Per spring, peak deviation from the undisturbed run (m) and return time (s).
    nominal_rmse : dict of str to float
        Per spring, RMSE of the undisturbed pen tip to the demonstrations' mean.
    point_mass_rmse : dict of str to float
        Per spring, RMSE of the undisturbed pen tip to the point mass's run put
        on the pad, over the whole run (NaN-free; empty without ``point_mass``).
    orientation_error : float
        Largest tilt of the pen from the held orientation over all runs (rad).
    """

    t: np.ndarray
    X: np.ndarray
    mean: np.ndarray
    K_P: np.ndarray
    free: dict[str, ImpedanceResult]
    pushed: dict[str, dict[float, ImpedanceResult]]
    peak: dict[str, np.ndarray]
    returns: dict[str, np.ndarray]
    nominal_rmse: dict[str, float]
    point_mass_rmse: dict[str, float]
    orientation_error: float


@dataclass(frozen=True)
class RobotPushData:
    """The push test on the iiwa over the first ``robot_sets`` data sets (lengths in m).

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
    example : RobotRuns or None
        The first data set's runs (None when no data set runs on the robot).
    """

    push_times: np.ndarray
    peak: dict[str, np.ndarray]
    returns: dict[str, np.ndarray]
    nominal_rmse: dict[str, np.ndarray]
    point_mass_rmse: dict[str, np.ndarray]
    orientation_error: np.ndarray
    example: RobotRuns | None

    @property
    def n_sets(self) -> int:
        """How many data sets ran on the robot."""
        return int(self.orientation_error.size)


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
        q = inverse_kinematics(self.sim.arm, x0, orientations=self.pad.pen_orientation())
        return q[0] if isinstance(q, tuple) else q


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, -1))))


def _robot_pushes(robot: RobotSetup, free: ImpedanceResult, push_times: np.ndarray,
                  go: Callable[..., ImpedanceResult]
                  ) -> tuple[dict[float, ImpedanceResult], np.ndarray, np.ndarray]:
    """Each push of ``push_times`` on one spring: the runs, peak deviations and return times."""
    pad = robot.pad
    uv_free = pad.to_pad(free.x)[0]
    runs: dict[float, ImpedanceResult] = {}
    peak, ret = np.empty(len(push_times)), np.empty(len(push_times))
    for j, tp in enumerate(push_times):
        f2 = push_force(uv_free, free.t, tp)
        d2 = f2[np.flatnonzero(np.any(f2 != 0, axis=1))[0]] / PUSH_FORCE
        F = ROBOT_PUSH_FORCE * (d2[0] * pad.u_axis + d2[1] * pad.v_axis)
        pushed = go(F, (tp - 1e-9, tp + PUSH_DURATION - 1e-9))
        dev = np.linalg.norm(pushed.x - free.x, axis=1)
        peak[j] = dev.max()
        ret[j] = return_time(dev, free.t, tp + PUSH_DURATION)
        runs[float(tp)] = pushed
    return runs, peak, ret


def robot_push_test(robot: RobotSetup, t: np.ndarray, X: np.ndarray, fitted: Controllers,
                    push_times: Any, point_mass: dict[str, np.ndarray] | None = None
                    ) -> RobotRuns:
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
    Returns the runs and their measures (:class:`RobotRuns`).
    """
    pad = robot.pad
    push_times = check_array(push_times, "push_times", ndim=1)
    origin = pad_origin(fitted.mean)
    t_run = fitted.t_run
    mean_w = to_pad(X.mean(axis=0), origin, pad)
    q0 = robot.start(to_pad(fitted.mean[:1], origin, pad)[0])
    R_pen = pad.pen_orientation()
    free, pushed, peak, returns = {}, {}, {}, {}
    nominal, to_point_mass = {}, {}
    worst, K_var = 0.0, np.empty(0)
    for c in ROBOT_CONTROLLERS:
        path = to_pad(fitted.target[c], origin, pad)
        K, V = robot_gains(*fitted.gains[c], pad)
        if c == ROBOT_CONTROLLERS[0]:
            K_var = K[:t.size]

        def go(force: Any = None, window: Any = None, path: np.ndarray = path,
               K: np.ndarray = K, V: np.ndarray = V) -> ImpedanceResult:
            return robot.controller.simulate(t_run, path, K, V, q_init=q0,
                                             velocity=np.zeros_like(path), orientation=R_pen,
                                             force=force, window=window)

        free[c] = go()
        nominal[c] = _rmse(free[c].at(t), mean_w)
        if point_mass is not None:
            to_point_mass[c] = _rmse(free[c].at(t_run), to_pad(point_mass[c], origin, pad))
        pushed[c], peak[c], returns[c] = _robot_pushes(robot, free[c], push_times, go)
        worst = max([worst, float(free[c].orientation_error.max())]
                    + [float(r.orientation_error.max()) for r in pushed[c].values()])
    return RobotRuns(t=free[ROBOT_CONTROLLERS[0]].t,
                     X=np.stack([to_pad(x, origin, pad) for x in X]), mean=mean_w, K_P=K_var,
                     free=free, pushed=pushed, peak=peak, returns=returns,
                     nominal_rmse=nominal, point_mass_rmse=to_point_mass,
                     orientation_error=worst)


@dataclass(frozen=True)
class PushExample:
    """The first data set, for the figures.

    Attributes
    ----------
    t : ndarray of shape (T,)
    X : ndarray of shape (M, T, 2)
        The demonstrations.
    fitted : Controllers
    free : dict of str to ndarray of shape (T + H, 2)
        Per controller, the undisturbed run.
    pushed : dict of str to dict of float to ndarray of shape (T + H, 2)
        Per controller, the runs pushed at ``EARLY`` and ``LATE``.
    demo_var : ndarray of shape (T,)
        The demonstrations' total variance (trace of their sample covariance).
    """

    t: np.ndarray
    X: np.ndarray
    fitted: Controllers
    free: dict[str, np.ndarray]
    pushed: dict[str, dict[float, np.ndarray]]
    demo_var: np.ndarray


@dataclass(frozen=True)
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
    example : PushExample
        First data set: demonstrations, fitted controllers, undisturbed and
        pushed runs at ``EARLY`` and ``LATE`` for the figures.
    robot : RobotPushData
        The push test on the iiwa (:func:`robot_push_test`) of the first
        ``robot_sets`` data sets.
    """

    scale: str
    push_times: np.ndarray
    peak: dict[str, np.ndarray]
    returns: dict[str, np.ndarray]
    final: dict[str, np.ndarray]
    nominal_rmse: dict[str, np.ndarray]
    variance_stiffness: np.ndarray
    example: PushExample
    robot: RobotPushData

    @property
    def n_sets(self) -> int:
        """How many data sets the point mass ran on."""
        return int(self.variance_stiffness.size)


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    ra = np.argsort(np.argsort(a)).astype(float)
    rb = np.argsort(np.argsort(b)).astype(float)
    return float(np.corrcoef(ra, rb)[0, 1])


def _demo_variance(X: np.ndarray) -> np.ndarray:
    d = X - X.mean(axis=0)
    return np.trace(np.einsum("mti,mtj->tij", d, d) / (len(X) - 1), axis1=1, axis2=2)


def _point_mass_set(t: np.ndarray, X: np.ndarray, fitted: Controllers, times: np.ndarray,
                    ) -> tuple[dict[str, np.ndarray], dict[str, dict[float, np.ndarray]],
                               dict[str, np.ndarray]]:
    """One data set's push test on the point mass.

    Returns the undisturbed runs, the runs pushed at ``EARLY`` and ``LATE``,
    and per controller a (4, n_push) array: nominal RMSE (broadcast), peak
    deviation, deviation at the end of the movement and return time.
    """
    dt = t[1] - t[0]
    demo_mean = X.mean(axis=0)
    free: dict[str, np.ndarray] = {}
    pushed: dict[str, dict[float, np.ndarray]] = {}
    measures: dict[str, np.ndarray] = {}
    for c in CONTROLLERS:
        free[c] = _run(c, fitted, dt, None)
        pushed[c] = {}
        m = np.empty((4, times.size))
        m[0] = _rmse(free[c][:t.size], demo_mean)
        for j, tp in enumerate(times):
            run = _run(c, fitted, dt, push_force(free[c], fitted.t_run, tp))
            dev = np.linalg.norm(run - free[c], axis=1)
            m[1:, j] = dev.max(), dev[t.size - 1], return_time(dev, fitted.t_run,
                                                                tp + PUSH_DURATION)
            if tp in (EARLY, LATE):
                pushed[c][float(tp)] = run
        measures[c] = m
    return free, pushed, measures


def _robot_data(robot: RobotSetup | None, sets: list[tuple[np.ndarray, np.ndarray, Controllers,
                                                            dict[str, np.ndarray]]],
                times: np.ndarray) -> RobotPushData:
    """The push test on the robot of the data sets ``sets`` (t, X, fitted, free runs)."""
    outs = [robot_push_test(robot, t, X, fitted, times, {c: free[c] for c in ROBOT_CONTROLLERS})
            for t, X, fitted, free in sets] if robot is not None else []
    n = len(outs)

    def stack(key: str, shape: tuple[int, ...]) -> dict[str, np.ndarray]:
        return {c: np.array([getattr(o, key)[c] for o in outs], dtype=float).reshape(shape)
                for c in ROBOT_CONTROLLERS}

    return RobotPushData(push_times=times, peak=stack("peak", (n, times.size)),
                         returns=stack("returns", (n, times.size)),
                         nominal_rmse=stack("nominal_rmse", (n,)),
                         point_mass_rmse=stack("point_mass_rmse", (n,)),
                         orientation_error=np.array([o.orientation_error for o in outs],
                                                    dtype=float),
                         example=outs[0] if outs else None)


def compute(scale: str = "default", progress: bool = False) -> PushData:
    """Run the push test at ``scale`` (see :data:`SETTINGS`)."""
    cfg = SETTINGS[check_scale(scale)]
    n_sets = cfg["n_sets"]
    times = np.array(sorted(set(cfg["push_times"]) | {EARLY, LATE}), dtype=float)
    n_robot = min(cfg["robot_sets"], n_sets)
    measures = {c: np.empty((4, n_sets, times.size)) for c in CONTROLLERS}
    rho = np.empty(n_sets)
    robot_sets = []
    sets: Iterable[int] = range(n_sets)
    if progress:
        from tqdm import tqdm
        sets = tqdm(sets, desc="push-test data sets")
    example = None
    for s in sets:
        t, X = push_demos(cfg["n_demos"], seed=s)
        fitted = fit_controllers(t, X, seed=s)
        demo_var = _demo_variance(X)
        rho[s] = _spearman(demo_var, np.trace(fitted.K_P, axis1=1, axis2=2))
        free, pushed, m = _point_mass_set(t, X, fitted, times)
        for c in CONTROLLERS:
            measures[c][:, s] = m[c]
        if s == 0:
            example = PushExample(t=t, X=X, fitted=fitted, free=free, pushed=pushed,
                                  demo_var=demo_var)
        if s < n_robot:
            robot_sets.append((t, X, fitted, free))
    assert example is not None
    r_times = np.array(sorted(set(cfg["robot_push_times"]) | {EARLY, LATE}), dtype=float)
    robot = _robot_data(RobotSetup() if n_robot else None, robot_sets, r_times)
    return PushData(scale=scale, push_times=times,
                    nominal_rmse={c: m[0, :, 0].copy() for c, m in measures.items()},
                    peak={c: m[1] for c, m in measures.items()},
                    final={c: m[2] for c, m in measures.items()},
                    returns={c: m[3] for c, m in measures.items()},
                    variance_stiffness=rho, example=example, robot=robot)


def _at(push_times: np.ndarray, tp: float) -> int:
    return int(np.flatnonzero(np.isclose(push_times, tp))[0])


def _push_columns(unit: str) -> tuple[list[str], dict[str, str]]:
    columns = ["controller", "rmse", "peak_early", "return_early", "peak_late", "return_late"]
    labels = {"rmse": f"undisturbed RMSE{unit}",
              "peak_early": f"peak, push at {EARLY:g} s{unit}",
              "return_early": f"return, push at {EARLY:g} s [s]",
              "peak_late": f"peak, push at {LATE:g} s{unit}",
              "return_late": f"return, push at {LATE:g} s [s]"}
    return columns, labels


def _sets(n: int) -> str:
    return "one data set" if n == 1 else f"{n} data sets"


def tables(data: PushData) -> dict[str, Table]:
    """Push early and late per controller; undisturbed tracking error."""
    e, l = _at(data.push_times, EARLY), _at(data.push_times, LATE)
    rows: list[Sequence[Any]] = [
        [c, float(data.nominal_rmse[c].mean()),
         float(data.peak[c][:, e].mean()), float(data.returns[c][:, e].mean()),
         float(data.peak[c][:, l].mean()), float(data.returns[c][:, l].mean())]
        for c in CONTROLLERS]
    columns, labels = _push_columns("")
    main = Table(columns, rows, labels=labels, name="tbl-dsgmr-push",
                 caption=f"Push test on the point mass ({PUSH_FORCE:g} N for "
                         f"{PUSH_DURATION:g} s on a unit mass, normal to the path): means "
                         f"over {_sets(data.n_sets)} of the undisturbed RMSE to the "
                         f"demonstrations' mean, the peak deviation and the time to return "
                         f"within {RETURN_FRACTION:.0%} of the peak.")
    out = {"push": main}
    rb = data.robot
    if rb.n_sets:
        e, l = _at(rb.push_times, EARLY), _at(rb.push_times, LATE)
        rows = [[c, 1e3 * float(rb.nominal_rmse[c].mean()),
                 1e3 * float(rb.peak[c][:, e].mean()), float(rb.returns[c][:, e].mean()),
                 1e3 * float(rb.peak[c][:, l].mean()), float(rb.returns[c][:, l].mean())]
                for c in ROBOT_CONTROLLERS]
        columns, labels = _push_columns(" [mm]")
        labels["controller"] = "spring"
        out["robot_push"] = Table(
            columns, rows, labels=labels, name="tbl-dsgmr-robot-push",
            caption=f"Push test on the iiwa ({ROBOT_PUSH_FORCE:g} N for {PUSH_DURATION:g} s "
                    f"at the pen tip, in the pad plane, normal to the path): "
                    f"{'values of' if rb.n_sets == 1 else 'means over'} "
                    f"{_sets(rb.n_sets)}, measured as on the point mass.")
    return out


#: Short names of the controllers in the figures.
SHORT = {CONTROLLERS[0]: "variable stiffness", CONTROLLERS[1]: "fixed stiffness",
         CONTROLLERS[2]: "LQR"}
_PUSH_COLOURS = ((EARLY, "tab:red"), (LATE, "tab:green"))
_LEGEND = 9                                 # pt: the smallest text of the book's figures


def figures(data: PushData) -> dict[str, Any]:
    """The figures of the chapter, each at most three panels wide (7.5 in)."""
    figs = {"paths": plot_paths(data), "stiffness": plot_stiffness(data),
            "push_paths": plot_push_paths(data), "push_deviation": plot_push_deviation(data),
            "return_times": plot_return_times(data)}
    if data.robot.example is not None:
        figs["robot_path"] = plot_robot_path(data.robot.example)
        figs["robot_push"] = plot_robot_push(data.robot.example, data.example.t)
    return figs


def _on_pad(x: np.ndarray) -> np.ndarray:
    """World points (..., 3) on the book's pad as pad coordinates (..., 2) in mm."""
    return 1e3 * default_pad().to_pad(x.reshape(-1, 3))[0].reshape(*x.shape[:-1], 2)


def plot_robot_path(ex: RobotRuns) -> Any:
    """The variable spring's pen tip on the pad, undisturbed and pushed."""
    fig, ax = pyplot().subplots(figsize=(7.5, 2.9))
    for x in _on_pad(ex.X):
        ax.plot(x[:, 0], x[:, 1], color="0.8", lw=0.8)
    var = ROBOT_CONTROLLERS[0]
    ax.plot(*_on_pad(ex.free[var].x).T, "k", lw=1.2, label="undisturbed")
    for tp, col in _PUSH_COLOURS:
        ax.plot(*_on_pad(ex.pushed[var][tp].x).T, color=col, lw=1, label=f"pushed at {tp} s")
    ax.set(xlabel="u on the pad [mm]", ylabel="v on the pad [mm]", aspect="equal")
    ax.legend(fontsize=_LEGEND, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    return fig


def plot_robot_push(ex: RobotRuns, t: np.ndarray) -> Any:
    """Deviation of the pen tip after each push; stiffness and spread on the pad."""
    fig, axes = pyplot().subplots(1, 2, figsize=(7.5, 3.3))
    ax = axes[0]
    for c, ls in zip(ROBOT_CONTROLLERS, ("-", "--")):
        for tp, col in _PUSH_COLOURS:
            dev = 1e3 * np.linalg.norm(ex.pushed[c][tp].x - ex.free[c].x, axis=1)
            ax.plot(ex.t, dev, color=col, ls=ls, lw=1, label=f"{c.split('(')[1].split()[0]}, {tp} s")
    ax.set(xlabel="t [s]", ylabel="deviation [mm]")
    ax.legend(fontsize=_LEGEND)
    ax = axes[1]
    R = default_pad().rotation[:, :2]
    k = np.linalg.eigvalsh(np.einsum("ia,tij,jb->tab", R, ex.K_P, R))
    ax.semilogy(t, k[:, 0], color="tab:blue", label="$K_P$, soft axis")
    ax.semilogy(t, k[:, 1], color="tab:blue", ls=":", label="$K_P$, stiff axis")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("stiffness [N/m]", color="tab:blue")
    ax2 = ax.twinx()
    sd = np.sqrt(np.sum(np.var(ex.X, axis=0, ddof=1), axis=-1))
    ax2.semilogy(t, 1e3 * sd, color="0.4", ls="--", label="spread")
    ax2.set_ylabel("spread of the demos [mm]")
    for tp, col in _PUSH_COLOURS:
        ax.axvline(tp, color=col, lw=0.8)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=_LEGEND, loc="center left")
    fig.tight_layout()
    return fig


def plot_paths(data: PushData) -> Any:
    """Demonstrations, their GMR mean and the variable spring's attractor path."""
    ex = data.example
    fig, ax = pyplot().subplots(figsize=(7.5, 3.0))
    for x in ex.X:
        ax.plot(x[:, 0], x[:, 1], color="0.6", lw=0.8)
    ax.plot(ex.fitted.mean[:, 0], ex.fitted.mean[:, 1], "k", lw=1.5, label="GMR mean")
    ax.plot(*ex.fitted.target[CONTROLLERS[0]].T, color="tab:purple", lw=1.0,
            label="attractor path\n(variable stiffness)")
    ax.set(xlabel="x", ylabel="y", aspect="equal")
    ax.legend(fontsize=_LEGEND, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    return fig


def plot_stiffness(data: PushData) -> Any:
    """Spread of the demonstrations and stiffness along the movement."""
    ex = data.example
    fig, axes = pyplot().subplots(1, 2, figsize=(7.5, 3.0), sharex=True)
    sd = np.sqrt(np.linalg.eigvalsh(ex.fitted.cov))
    ax = axes[0]
    ax.semilogy(ex.t, sd[:, 1], color="tab:orange", label="GMR σ, wide axis")
    ax.semilogy(ex.t, sd[:, 0], color="tab:orange", ls=":", label="GMR σ, narrow axis")
    ax.semilogy(ex.t, np.sqrt(ex.demo_var), color="0.4", ls="--", label="demos: √total var.")
    ax.set(xlabel="t [s]", ylabel="spread")
    ax.legend(fontsize=_LEGEND)
    kp = np.linalg.eigvalsh(ex.fitted.K_P)
    ax = axes[1]
    ax.semilogy(ex.t, kp[:, 0], color="tab:blue", label="soft axis")
    ax.semilogy(ex.t, kp[:, 1], color="tab:blue", ls=":", label="stiff axis")
    ax.set(xlabel="t [s]", ylabel="stiffness $k_i$")
    ax.legend(fontsize=_LEGEND)
    fig.tight_layout()
    return fig


def plot_push_paths(data: PushData) -> Any:
    """Pushed and undisturbed runs of each controller in the plane."""
    ex = data.example
    fig, axes = pyplot().subplots(1, 3, figsize=(7.5, 2.9), sharex=True, sharey=True)
    for ax, c in zip(axes, CONTROLLERS):
        for x in ex.X:
            ax.plot(x[:, 0], x[:, 1], color="0.85", lw=0.8)
        ax.plot(*ex.free[c].T, "k", lw=1.2, label="undisturbed")
        for tp, col in _PUSH_COLOURS:
            ax.plot(*ex.pushed[c][tp].T, color=col, lw=1, label=f"push at {tp} s")
        ax.set(title=SHORT[c], xlabel="x")
    axes[0].set_ylabel("y")
    axes[0].legend(fontsize=_LEGEND, loc="lower right")
    fig.tight_layout()
    return fig


def plot_push_deviation(data: PushData) -> Any:
    """Deviation from the undisturbed run over time, per controller."""
    ex = data.example
    t = ex.fitted.t_run
    fig, axes = pyplot().subplots(1, 3, figsize=(7.5, 2.6), sharex=True, sharey=True)
    for ax, c in zip(axes, CONTROLLERS):
        for tp, col in _PUSH_COLOURS:
            ax.plot(t, np.linalg.norm(ex.pushed[c][tp] - ex.free[c], axis=1), color=col,
                    label=f"push at {tp} s")
            ax.axvspan(tp, tp + PUSH_DURATION, color=col, alpha=0.2)
        ax.set(title=SHORT[c], xlabel="t [s]")
    axes[0].set_ylabel("deviation")
    axes[0].legend(fontsize=_LEGEND)
    fig.tight_layout()
    return fig


def plot_return_times(data: PushData) -> Any:
    """Mean return time and peak deviation against the time of the push, per controller."""
    fig, axes = pyplot().subplots(1, 2, figsize=(7.5, 3.0), sharex=True)
    for c in CONTROLLERS:
        r = data.returns[c].mean(axis=0)
        axes[0].plot(data.push_times, np.where(np.isfinite(r), r, np.nan), "o-", ms=3,
                     label=SHORT[c])
        axes[1].plot(data.push_times, data.peak[c].mean(axis=0), "o-", ms=3, label=SHORT[c])
    axes[0].set(xlabel="time of the push [s]", ylabel="return time [s]")
    axes[1].set(xlabel="time of the push [s]", ylabel="peak deviation", yscale="log")
    axes[0].legend(fontsize=_LEGEND)
    fig.tight_layout()
    return fig


@register("dsgmr", "DS-GMR: stiffness from variability and a push test on a 2-D point mass "
                   "and on the iiwa")
def run(scale: str = "default", progress: bool = False) -> Result:
    """Compute, tabulate and plot the push test."""
    data = compute(scale, progress)
    return Result(tables=tables(data), figures=figures(data), data=data)
