"""Joint limits of the iiwa and the time-scaling of a joint path so that a real arm can run it.

A planned joint path (one configuration per sample of its pen path) says where
the joints go, not how fast a real LBR iiwa may take them there. This module
gives the arm's limits and re-times the path so that they hold, changing only
the timing: the arm visits the same configurations in the same order.

* :func:`identify_variant` tells which LBR iiwa the model's link lengths describe;
* :func:`iiwa_limits` collects its position, speed and acceleration limits;
* :func:`time_scale` slows the path down where it would exceed them (a
  path-speed profile, or each piece between pauses as a whole), never speeds
  it up, and samples the result at a fixed rate;
* :func:`save_trajectory` writes a CSV file and a JSON file of its metadata
  (:func:`write_trajectory_rows` and :func:`trajectory_metadata` write a long
  trajectory part by part);
* :func:`plot_joint_speeds` draws the joint speeds and accelerations against
  the limits (matplotlib is imported only when it is called).

The URDF's joint speed limits (10 rad/s, 573 deg/s) are placeholders; the
data sheet of the arm gives the real ones [1]_. The data sheet gives no joint
acceleration limit, so the one used is stated: by default each joint may reach
its top speed in ``ramp_time`` = 0.5 s, i.e. ``a_max = v_max / 0.5 s``.

References
----------
.. [1] KUKA Roboter GmbH, "LBR iiwa 7 R800, LBR iiwa 14 R820: Specifications",
   Spez LBR iiwa V7, 2016 (axis data: range of motion and speed with rated
   payload, maximum torque).
"""
from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from lfdtext import __version__
from lfdtext._extras import require
from lfdtext.persistence import atomic_write
from lfdtext.robot.model import Arm, iiwa
from lfdtext.validation import check_array, check_float, check_int, check_per_joint

pin = require("pinocchio", "robot")   # an ImportError naming the extra if missing

__all__ = ["IIWA_DATASHEET", "MAX_SAMPLES", "JointLimits", "identify_variant", "iiwa_limits",
           "TimedTrajectory", "time_scale", "binding_limit", "trajectory_header", "time_digits",
           "write_trajectory_rows", "trajectory_metadata", "save_trajectory", "plot_joint_speeds"]

#: Axis data of the two LBR iiwa variants from KUKA's data sheet: the distances (m)
#: base to axis 2, axis 2 to 4 and axis 4 to 6, range of motion (deg, +/-), speed with
#: rated payload (deg/s) and maximum torque (N m), axes A1 to A7.
IIWA_DATASHEET = {
    "LBR iiwa 14 R820": {
        "links": (0.360, 0.420, 0.400),
        "range_deg": (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0),
        "speed_deg_s": (85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0),
        "torque_nm": (320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0),
    },
    "LBR iiwa 7 R800": {
        "links": (0.340, 0.400, 0.400),
        "range_deg": (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0),
        "speed_deg_s": (98.0, 98.0, 100.0, 130.0, 140.0, 180.0, 180.0),
        "torque_nm": (176.0, 176.0, 110.0, 110.0, 110.0, 40.0, 40.0),
    },
}

#: Most samples :func:`time_scale` returns by default: 5,000,000 samples of the seven
#: joints' positions, velocities and accelerations are about 0.9 GB (14 h at 100 Hz).
MAX_SAMPLES = 5_000_000


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits of an arm (rad, rad/s, rad/s^2), with where each comes from.

    Attributes
    ----------
    lower, upper : ndarray of shape (nq,)
        Position limits (rad).
    velocity : ndarray of shape (nq,)
        Speed limits (rad/s).
    acceleration : ndarray of shape (nq,)
        Acceleration limits (rad/s^2).
    variant : str
        The arm the values belong to.
    sources : dict of str
        For ``"position"``, ``"velocity"`` and ``"acceleration"``: where the values come from.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    variant: str = ""
    sources: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The limits as plain lists (for JSON), with units and sources."""
        return {"variant": self.variant,
                "lower_rad": self.lower.tolist(), "upper_rad": self.upper.tolist(),
                "velocity_rad_s": self.velocity.tolist(),
                "acceleration_rad_s2": self.acceleration.tolist(),
                "sources": dict(self.sources)}


def _joint_distances(arm: Arm) -> np.ndarray:
    """Distances (m) base to joint 2, joint 2 to 4 and 4 to 6 at the zero configuration."""
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, np.zeros(arm.nq))
    p = np.array([data.oMi[j].translation for j in range(1, arm.model.njoints)])
    base = np.array(data.oMi[0].translation)
    return np.array([np.linalg.norm(p[1] - base), np.linalg.norm(p[3] - p[1]),
                     np.linalg.norm(p[5] - p[3])])


def identify_variant(arm: Arm | None = None, *, tol: float = 0.005) -> str:
    """The LBR iiwa variant of :data:`IIWA_DATASHEET` whose link lengths the model has.

    Parameters
    ----------
    arm : Arm, optional
        Default :func:`~lfdtext.robot.model.iiwa`.
    tol : float, default 0.005
        Largest difference (m) allowed between a measured and a listed length.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If ``arm`` has not seven joints or its lengths match no variant.
    """
    arm = iiwa() if arm is None else arm
    tol = check_float(tol, "tol", minimum=0.0, strict_minimum=True)
    if arm.nq != 7:
        raise ValueError(f"arm must have 7 joints (an LBR iiwa), got {arm.nq}")
    d = _joint_distances(arm)
    err = {name: float(np.max(np.abs(d - np.array(v["links"]))))
           for name, v in IIWA_DATASHEET.items()}
    best = min(err, key=err.__getitem__)
    if err[best] > tol:
        raise ValueError(f"arm's link lengths {np.round(d, 4).tolist()} m match no LBR iiwa "
                         f"variant of the data sheet ({', '.join(IIWA_DATASHEET)})")
    return best


def iiwa_limits(arm: Arm | None = None, *, acceleration: Any = None,
                ramp_time: float = 0.5) -> JointLimits:
    """Position, speed and acceleration limits of the iiwa the model describes.

    Position limits are the model's, tightened to the data sheet's ranges if
    those are narrower; speed limits are the data sheet's [1]_ wherever the
    model's (the URDF's placeholder 10 rad/s) are higher.

    Parameters
    ----------
    arm : Arm, optional
        Default :func:`~lfdtext.robot.model.iiwa`.
    acceleration : float or array_like of shape (7,), optional
        Joint acceleration limits (rad/s^2). Default ``velocity / ramp_time``.
    ramp_time : float, default 0.5
        Time (s) in which a joint may reach its top speed, when
        ``acceleration`` is not given.

    Returns
    -------
    JointLimits

    References
    ----------
    .. [1] KUKA Roboter GmbH, "LBR iiwa 7 R800, LBR iiwa 14 R820: Specifications",
       Spez LBR iiwa V7, 2016.
    """
    arm = iiwa() if arm is None else arm
    ramp_time = check_float(ramp_time, "ramp_time", minimum=0.0, strict_minimum=True)
    variant = identify_variant(arm)
    sheet = IIWA_DATASHEET[variant]
    span = np.deg2rad(sheet["range_deg"])
    lower = np.maximum(arm.lower, -span)
    upper = np.minimum(arm.upper, span)
    v_sheet = np.deg2rad(sheet["speed_deg_s"])
    velocity = np.minimum(arm.velocity_limit, v_sheet)
    src_v = (f"data sheet of the {variant}, speed with rated payload"
             if np.all(velocity == v_sheet) else "model (URDF) and data sheet, the lower")
    if acceleration is None:
        acc = velocity / ramp_time
        src_a = f"stated: top speed reached in {ramp_time:g} s (the data sheet gives none)"
    else:
        acc = check_per_joint(acceleration, "acceleration", arm.nq)
        if np.any(acc <= 0):
            raise ValueError(f"acceleration must be > 0, got {acc}")
        src_a = "given"
    sources = {"position": f"model (URDF), equal to the data sheet of the {variant}"
               if np.allclose(lower, arm.lower) and np.allclose(upper, arm.upper)
               else f"data sheet of the {variant}",
               "velocity": src_v, "acceleration": src_a,
               "data_sheet": "KUKA Roboter GmbH, LBR iiwa 7 R800, LBR iiwa 14 R820: "
                             "Specifications (Spez LBR iiwa V7, 2016)"}
    return JointLimits(lower, upper, velocity, np.asarray(acc, float), variant, sources)


@dataclass
class TimedTrajectory:
    """A joint trajectory sampled at a fixed rate, with its velocities and accelerations.

    Attributes
    ----------
    t : ndarray of shape (M,)
        Time (s), ``t[i] = i / rate``.
    q, qd, qdd : ndarray of shape (M, nq)
        Joint positions (rad), velocities (rad/s), accelerations (rad/s^2).
    source_time : ndarray of shape (M,)
        The time of the original path each sample corresponds to (non-decreasing).
    pieces : list of (float, float, float)
        Each piece of the original path between rests: its start and stop time
        in the original path and its stretch factor (1 where no limit binds).
    rate : float
    margin : float
        Fraction of the velocity and acceleration limits the trajectory may use.
    limits : JointLimits
    duration_before : float
        Duration (s) of the path as planned.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    source_time: np.ndarray
    pieces: list
    rate: float
    margin: float
    limits: JointLimits
    duration_before: float

    @property
    def duration(self) -> float:
        """Duration (s) after the time-scaling."""
        return float(self.t[-1])

    @property
    def slowdown(self) -> float:
        """``duration / duration_before``: how much the limits stretch the path."""
        return self.duration / self.duration_before if self.duration_before > 0 else 1.0

    def peak_ratios(self) -> tuple[np.ndarray, np.ndarray]:
        """Per joint, the peak ``|qd| / velocity limit`` and ``|qdd| / acceleration limit``."""
        return (np.abs(self.qd).max(axis=0) / self.limits.velocity,
                np.abs(self.qdd).max(axis=0) / self.limits.acceleration)

    def binding(self) -> tuple[int, str]:
        """The joint (0-based) that comes closest to a limit, and which limit (``"velocity"``/``"acceleration"``)."""
        return binding_limit(*self.peak_ratios())


def _rest_runs(q: np.ndarray, tol: float) -> list[tuple[int, int, bool]]:
    """Maximal runs ``(a, b, moving)`` of sample intervals ``a..b-1`` that move or stand still."""
    moving = np.any(np.abs(np.diff(q, axis=0)) > tol, axis=1)
    edges = np.flatnonzero(np.diff(moving.astype(np.int8))) + 1
    starts = np.r_[0, edges]
    stops = np.r_[edges, len(moving)]
    return [(int(a), int(b), bool(moving[a])) for a, b in zip(starts, stops)]


def _spline_peaks(cs: CubicSpline) -> tuple[np.ndarray, np.ndarray]:
    """Exact maxima over the spline's span of ``|s'|`` and ``|s''|`` per column."""
    c = cs.c                      # (4, n_intervals, nq): c0 x^3 + c1 x^2 + c2 x + c3
    h = np.diff(cs.x)[:, None]
    d1_ends = np.maximum(np.abs(c[2]), np.abs(3 * c[0] * h**2 + 2 * c[1] * h + c[2]))
    with np.errstate(divide="ignore", invalid="ignore"):
        xv = -c[1] / (3 * c[0])   # vertex of the quadratic s'
    inside = np.isfinite(xv) & (xv > 0) & (xv < h)
    xv = np.where(inside, xv, 0.0)
    d1_vertex = np.where(inside, np.abs(3 * c[0] * xv**2 + 2 * c[1] * xv + c[2]), 0.0)
    d2 = np.maximum(np.abs(2 * c[1]), np.abs(6 * c[0] * h + 2 * c[1]))   # s'' is linear
    return np.maximum(d1_ends, d1_vertex).max(axis=0), d2.max(axis=0)


class _Uniform:
    """Timing of a piece run ``k`` times slower than planned: ``s(t) = tau0 + t / k``."""

    def __init__(self, tau0: float, tau1: float, k: float) -> None:
        self.tau0, self.span, self.k = tau0, tau1 - tau0, k

    @property
    def duration(self) -> float:
        return self.span * self.k

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.clip(t, 0.0, self.duration)
        return self.tau0 + t / self.k, np.full_like(t, 1.0 / self.k), np.zeros_like(t)


class _Profile:
    """Timing of a piece by a path-speed profile: ``s(t)`` piecewise quadratic, slowed ``k`` times."""

    def __init__(self, t_grid: np.ndarray, s_grid: np.ndarray, sd_grid: np.ndarray) -> None:
        self.h = CubicHermiteSpline(t_grid, s_grid, sd_grid)
        self.k = 1.0

    @property
    def duration(self) -> float:
        return float(self.h.x[-1]) * self.k

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = np.clip(t / self.k, 0.0, self.h.x[-1])
        return self.h(u), self.h(u, 1) / self.k, self.h(u, 2) / self.k**2


#: the timing of one moving piece
_Timing = _Uniform | _Profile


def _speed_profile(cs: CubicSpline, tau: np.ndarray, vm: np.ndarray, am: np.ndarray) -> _Profile:
    """The fastest path speed ``sdot <= 1`` (never faster than planned) within the limits.

    On the grid ``tau`` of path times, ``x = sdot^2`` obeys the speed limits
    ``|q'| sdot <= vm`` and the acceleration limits ``|q' sddot + q'' sdot^2| <= am``
    with ``sddot`` constant between grid points (``x_{i+1} = x_i + 2 ds u_i``): a
    backward pass keeps every point slow enough to brake in time, a forward
    pass accelerates as fast as allowed [1]_.

    References
    ----------
    .. [1] Pham, Q.-C. (2014). A general, fast, and robust implementation of the
       time-optimal path parameterization algorithm. IEEE Transactions on
       Robotics, 30(6), 1533-1540.
    """
    A, B = cs(tau, 1), cs(tau, 2)
    absA = np.abs(A)
    with np.errstate(divide="ignore"):
        cap = np.minimum(np.min((vm / absA) ** 2, axis=1), np.min(am / np.abs(B), axis=1))
    x = np.minimum(cap, 1.0).tolist()
    # at grid point i, joint j allows -g_ij - r_ij x <= sddot <= g_ij - r_ij x
    active = absA > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        G = np.where(active, am / absA, np.inf).tolist()
        R = np.where(active, B / np.where(active, A, 1.0), 0.0).tolist()
    ds = np.diff(tau).tolist()
    for i in range(len(tau) - 2, -1, -1):       # brake in time for what follows
        xi = x[i + 1]
        lo = max(-g - r * xi for g, r in zip(G[i + 1], R[i + 1]))
        x[i] = min(x[i], max(xi - 2 * ds[i] * lo, 0.0))
    for i in range(len(tau) - 1):                # accelerate no faster than allowed
        xi = x[i]
        hi = min(g - r * xi for g, r in zip(G[i], R[i]))
        x[i + 1] = min(x[i + 1], max(xi + 2 * ds[i] * hi, 0.0))
    x = np.array(x)
    ds = np.diff(tau)
    sd = np.sqrt(np.maximum(x, 1e-8))   # a pause at sdot = 0 would take forever
    t_grid = np.r_[0.0, np.cumsum(2 * ds / (sd[:-1] + sd[1:]))]
    return _Profile(t_grid, tau, sd)


def _peak_ratio(cs: CubicSpline, timing: "_Profile", vm: np.ndarray, am: np.ndarray) -> float:
    """Largest ``|qd| / vm`` or ``sqrt(|qdd| / am)`` of a timed piece.

    Checked at both ends and seven inner points of every interval of its
    speed profile (the path acceleration jumps at the grid points).
    """
    x = timing.h.x
    frac = np.r_[1e-9, np.arange(1, 8) / 8.0, 1.0 - 1e-9]
    u = (x[:-1, None] + np.diff(x)[:, None] * frac).ravel()
    s, sd, sdd = timing(u * timing.k)
    d1, d2 = cs(s, 1), cs(s, 2)
    rv = np.max(np.abs(d1 * sd[:, None]) / vm)
    ra = np.max(np.abs(d2 * sd[:, None] ** 2 + d1 * sdd[:, None]) / am)
    return max(float(rv), float(np.sqrt(ra)))


#: Checks of a profile-timed piece at its own output samples before it falls back to a
#: uniform slow-down (whose spline bound holds at every instant). On the book's poem and
#: on 1,000 characters of it at 100 Hz no piece needed more than three.
_SETTLE_TRIES = 8


def _piece_ratio(timing: _Timing, cs: CubicSpline, rate: float, vm: np.ndarray,
                 am: np.ndarray) -> float:
    """Largest ``|qd| / vm`` or ``sqrt(|qdd| / am)`` at every output sample a piece can get.

    A piece's samples are ``i / rate`` from its own start (pieces start on the
    output grid, :func:`_piece_starts`), up to one past its end (clipped to its
    end). Besides the velocities and accelerations at the samples, the first
    and second differences of the sampled positions (with the rest before the
    piece) are checked, which is what a controller that takes the positions
    sees: where the piece comes to rest between two samples, they show an
    acceleration the samples themselves miss.
    """
    t = np.arange(int(np.ceil(timing.duration * rate - 1e-9)) + 2) / rate
    s, sd, sdd = timing(t)
    d1 = cs(s, 1)
    rv = np.max(np.abs(d1 * sd[:, None]) / vm)
    ra = np.max(np.abs(cs(s, 2) * sd[:, None] ** 2 + d1 * sdd[:, None]) / am)
    pos = cs(np.r_[s[0], s])
    fv = np.max(np.abs(np.diff(pos, axis=0)) * rate / vm)
    fa = np.max(np.abs(np.diff(pos, 2, axis=0)) * rate**2 / am)
    return max(float(rv), float(np.sqrt(ra)), float(fv), float(np.sqrt(fa)))


def _uniform_factor(cs: CubicSpline, vm: np.ndarray, am: np.ndarray) -> float:
    """The smallest uniform slow-down that keeps the spline within the limits at every instant."""
    p1, p2 = _spline_peaks(cs)
    return max(1.0, float(np.max(p1 / vm)), float(np.sqrt(np.max(p2 / am))))


def _settle(timing: _Timing, cs: CubicSpline, tau: np.ndarray, rate: float, vm: np.ndarray,
            am: np.ndarray) -> _Timing:
    """The piece's timing slowed until every one of its output samples keeps the limits.

    Each piece is checked on its own samples only, so that slowing one piece
    never moves the samples of another. A profile timing that does not settle
    in :data:`_SETTLE_TRIES` checks, or settles slower than the uniform one,
    is replaced by the uniform one, which holds by construction.
    """
    uniform = _Uniform(tau[0], tau[-1], _uniform_factor(cs, vm, am))
    for _ in range(_SETTLE_TRIES):
        if timing.duration >= uniform.duration:
            break
        worst = _piece_ratio(timing, cs, rate, vm, am)
        if worst <= 1.0 + 1e-9:
            return timing
        timing.k *= worst * 1.005
    return uniform


def _piece_starts(pieces: list, rate: float) -> tuple[np.ndarray, int]:
    """The output sample each piece starts at, and the number of output samples.

    Each piece starts on the output grid, at the first sample after the piece
    before it has ended, so that its samples are the same whatever came before
    and a moving piece is never cut short. The wait of less than one sample
    this adds after a move is taken from the rest that follows it (a rest ends
    when it would have ended without the waits, but holds at least one
    sample), so the waits do not add up along the path.
    """
    first = np.empty(len(pieces), dtype=np.int64)
    planned_end, ready = 0.0, 0.0
    for p, (timing, cs, _, _) in enumerate(pieces):
        planned_end += timing.duration
        first[p] = int(np.ceil(ready * rate - 1e-9))
        if cs is None:   # a rest: it may end early to take up the waits before it
            ready = max(planned_end, (first[p] + 1) / rate)
        else:
            ready = first[p] / rate + timing.duration
    return first, int(np.ceil(max(ready, planned_end) * rate - 1e-9)) + 1


def _sample(pieces: list, rate: float, nq: int) -> tuple:
    """Positions, velocities, accelerations at ``rate`` of the timed pieces laid end to end."""
    first, n_out = _piece_starts(pieces, rate)
    stops = np.r_[first[1:], n_out]
    t = np.arange(n_out) / rate
    qo, qdo, qddo = np.empty((n_out, nq)), np.zeros((n_out, nq)), np.zeros((n_out, nq))
    src = np.empty(n_out)
    for p in np.flatnonzero(stops > first):
        timing, cs, q_rest, _ = pieces[p]
        m = slice(first[p], stops[p])
        s, sd, sdd = timing(np.arange(stops[p] - first[p]) / rate)   # past its end a piece stays there
        src[m] = s
        if cs is None:
            qo[m] = q_rest
        else:
            d1 = cs(s, 1)
            qo[m] = cs(s)
            qdo[m] = d1 * sd[:, None]
            qddo[m] = cs(s, 2) * sd[:, None] ** 2 + d1 * sdd[:, None]
    return t, qo, qdo, qddo, src


def time_scale(q: Any, dt: float, limits: JointLimits | None = None, *, margin: float = 0.9,
               rate: float = 100.0, method: str = "profile",
               rest_tol: float = 1e-10, max_samples: int = MAX_SAMPLES) -> TimedTrajectory:
    """Re-time a joint path so that the joint position, velocity and acceleration limits hold.

    The path is cut where it stands still (runs of equal samples, e.g. the
    pauses before and after each stroke) into pieces that start and end at
    rest. Each piece is interpolated by a cubic spline ``s(tau)`` in its
    original time ``tau``, with zero end velocities, and given a new timing
    ``tau(t)``; the joint velocity is then ``s' taudot`` and the acceleration
    ``s'' taudot^2 + s' tauddot``. Only the timing changes: every sample of
    the original path is passed through, in order, and no part of the path is
    run faster than planned.

    ``method="uniform"`` slows each piece that would exceed ``margin`` times
    a limit uniformly, by the smallest factor that brings it within::

        k = max(1, max_j |s'_j| / (m v_j), sqrt(max_j |s''_j| / (m a_j))),

    since running it ``k`` times slower divides velocities by ``k`` and
    accelerations by ``k^2``. ``method="profile"`` (default) slows down
    only where needed: the path speed ``taudot <= 1`` is the fastest that
    keeps the limits at every sample of the path (a time-optimal path
    parameterisation, [1]_), and a piece whose check between the samples
    still finds an excess is slowed uniformly by the remaining factor.

    Every piece starts on the output grid (the wait of less than one sample
    is spent at rest) and is checked at its own output samples, each piece
    on its own: a piece that exceeds a limit there is slowed again, and one
    that still does after a few checks is slowed uniformly instead (its
    spline bound holds at every instant). The cost is linear in the length
    of the path.

    Parameters
    ----------
    q : array_like of shape (N, nq)
        Joint path (rad), sampled every ``dt`` seconds.
    dt : float
        Sampling interval (s) of ``q``.
    limits : JointLimits, optional
        Default :func:`iiwa_limits` of the book's arm.
    margin : float in (0, 1], default 0.9
        Fraction of the velocity and acceleration limits that may be used.
    rate : float, default 100
        Output sampling rate (Hz).
    method : {"profile", "uniform"}, default "profile"
    rest_tol : float, default 1e-10
        Largest joint change (rad) between samples counted as standing still.
    max_samples : int, default :data:`MAX_SAMPLES`
        Most output samples allowed; the planned duration times ``rate`` is
        checked against it before anything is allocated.

    Returns
    -------
    TimedTrajectory

    Raises
    ------
    ValueError
        For bad arguments, if ``q`` leaves the position limits, or if the
        planned duration times ``rate`` exceeds ``max_samples``.

    References
    ----------
    .. [1] Pham, Q.-C. (2014). A general, fast, and robust implementation of the
       time-optimal path parameterization algorithm. IEEE Transactions on
       Robotics, 30(6), 1533-1540.
    """
    limits = iiwa_limits() if limits is None else limits
    if not isinstance(limits, JointLimits):
        raise TypeError(f"limits must be a JointLimits, got {type(limits).__name__}")
    Q = check_array(q, "q", ndim=2, n_columns=len(limits.velocity), min_rows=2)
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    margin = check_float(margin, "margin", minimum=0.0, strict_minimum=True, maximum=1.0)
    rate = check_float(rate, "rate", minimum=0.0, strict_minimum=True)
    rest_tol = check_float(rest_tol, "rest_tol", minimum=0.0)
    max_samples = check_int(max_samples, "max_samples", minimum=2)
    planned = (len(Q) - 1) * dt * rate
    if planned > max_samples:
        raise ValueError(f"rate: {rate:g} Hz over the {(len(Q) - 1) * dt:g} s of the path asks "
                         f"for at least {planned:.3g} samples, more than max_samples = "
                         f"{max_samples:,}; lower the rate or time the path in parts")
    if method not in ("profile", "uniform"):
        raise ValueError(f"method must be 'profile' or 'uniform', got {method!r}")
    below = Q < limits.lower
    above = Q > limits.upper
    if np.any(below | above):
        i, j = np.argwhere(below | above)[0]
        raise ValueError(f"q[{i}] has joint {j + 1} at {Q[i, j]:.4f} rad, outside its position "
                         f"limits [{limits.lower[j]:.4f}, {limits.upper[j]:.4f}]")
    vm = margin * limits.velocity
    am = margin * limits.acceleration

    # the pieces of the path in order: (timing, spline or None, rest pose or None, original times)
    pieces = []
    for a, b, moving in _rest_runs(Q, rest_tol):
        tau = np.arange(a, b + 1) * dt
        if moving:
            cs = CubicSpline(tau, Q[a:b + 1], axis=0, bc_type="clamped")
            timing: _Timing
            if method == "uniform":
                timing = _Uniform(tau[0], tau[-1], _uniform_factor(cs, vm, am))
            else:
                timing = _speed_profile(cs, tau, vm, am)
                excess = _peak_ratio(cs, timing, vm, am)
                if excess > 1.0:
                    timing.k *= excess * (1.0 + 1e-6)
            pieces.append((_settle(timing, cs, tau, rate, vm, am), cs, None, tau))
        else:
            pieces.append((_Uniform(tau[0], tau[-1], 1.0), None, Q[a], tau))
    t, qo, qdo, qddo, src = _sample(pieces, rate, Q.shape[1])
    if np.any(qo < limits.lower) or np.any(qo > limits.upper):
        raise ValueError("the interpolated joint path leaves the position limits; "
                         "keep q further inside them")
    summary = [(float(p[3][0]), float(p[3][-1]),
                p[0].duration / (p[3][-1] - p[3][0])) for p in pieces]
    return TimedTrajectory(t, qo, qdo, qddo, src, summary, rate, margin, limits,
                           (len(Q) - 1) * dt)


def binding_limit(rv: np.ndarray, ra: np.ndarray) -> tuple[int, str]:
    """The joint (0-based) and limit (``"velocity"``/``"acceleration"``) with the largest peak ratio."""
    if rv.max() >= ra.max():
        return int(np.argmax(rv)), "velocity"
    return int(np.argmax(ra)), "acceleration"


def trajectory_header(nq: int, columns: Any = ()) -> list[str]:
    """Column names of a trajectory CSV: ``t, q1.., qd1.., qdd1..`` and the extra ``columns``."""
    return (["t"] + [f"q{j + 1}" for j in range(nq)] + [f"qd{j + 1}" for j in range(nq)]
            + [f"qdd{j + 1}" for j in range(nq)] + list(columns))


def time_digits(rate: float) -> int:
    """Decimals of the time column that keep samples ``1 / rate`` apart distinct: 4 up to 100 Hz."""
    rate = check_float(rate, "rate", minimum=0.0, strict_minimum=True)
    return max(4, int(np.ceil(np.log10(rate))) + 2)


def write_trajectory_rows(fh: Any, traj: TimedTrajectory, *, columns: dict | None = None,
                          first_row: int = 0) -> int:
    """Append the samples of ``traj`` to an open text file as CSV rows (no header).

    Parameters
    ----------
    fh : file opened for writing text
    traj : TimedTrajectory
    columns : dict of str to array_like of shape (M,), optional
        Extra integer columns, in the order of the header.
    first_row : int, default 0
        Number of rows already written: the time column is
        ``(first_row + i) / rate``, so that trajectories timed part by part
        follow each other on one grid.

    Returns
    -------
    int
        ``first_row`` plus the rows written.
    """
    if not isinstance(traj, TimedTrajectory):
        raise TypeError(f"traj must be a TimedTrajectory, got {type(traj).__name__}")
    first_row = check_int(first_row, "first_row", minimum=0)
    extra = []
    for name, values in ({} if columns is None else dict(columns)).items():
        v = np.asarray(values)
        if v.shape != traj.t.shape:
            raise ValueError(f"columns[{name!r}] must have {len(traj.t)} entries, got shape {v.shape}")
        extra.append(v.astype(np.int64))
    nq = traj.q.shape[1]
    t = (first_row + np.arange(len(traj.t))) / traj.rate
    body = np.column_stack([t, traj.q, traj.qd, traj.qdd] + extra)
    fmt = [f"%.{time_digits(traj.rate)}f"] + ["%.9f"] * (3 * nq) + ["%d"] * len(extra)
    np.savetxt(fh, body, fmt=fmt, delimiter=",")
    return first_row + len(t)


def trajectory_metadata(traj: TimedTrajectory, header: list, *, duration_before: float | None = None,
                        duration: float | None = None, peak_ratios: tuple | None = None) -> dict:
    """The JSON metadata of a trajectory CSV: units, rate, margin, limits, durations, peaks.

    ``duration_before``, ``duration`` and ``peak_ratios`` (velocity, acceleration
    fractions per joint) default to those of ``traj``; a trajectory written in
    parts passes the totals and the peaks over all parts.
    """
    rv, ra = traj.peak_ratios() if peak_ratios is None else map(np.asarray, peak_ratios)
    joint, kind = binding_limit(rv, ra)
    extra = header[1 + 3 * traj.q.shape[1]:]
    return {"package": "lfdtext", "version": __version__,
            "columns": list(header),
            "units": {"t": "s", "q": "rad", "qd": "rad/s", "qdd": "rad/s^2",
                      **{name: "integer" for name in extra}},
            "rate_hz": traj.rate, "margin": traj.margin,
            "limits": traj.limits.as_dict(),
            "duration_planned_s": traj.duration_before if duration_before is None else duration_before,
            "duration_s": traj.duration if duration is None else duration,
            "peak_velocity_fraction": rv.tolist(), "peak_acceleration_fraction": ra.tolist(),
            "binding": {"joint": joint + 1, "limit": kind}}


def save_trajectory(path: str | os.PathLike, traj: TimedTrajectory, *,
                    columns: dict | None = None, metadata: dict | None = None) -> tuple[str, str]:
    """Write ``traj`` to a CSV file and its metadata to a JSON file beside it.

    The CSV has one header row, ``t, q1..q7, qd1..qd7, qdd1..qdd7`` followed
    by the names of ``columns``, and one row per sample; the time column has
    enough decimals (:func:`time_digits`) that no two samples print alike.
    The JSON file (same name, suffix ``.json``) gives the units, the rate,
    the margin, the limits used and where they come from, the durations and
    the package version. Each file is written to a temporary file in its
    folder and renamed (:func:`lfdtext.persistence.atomic_write`).

    Parameters
    ----------
    path : path-like
        The CSV file.
    traj : TimedTrajectory
    columns : dict of str to array_like of shape (M,), optional
        Extra integer columns (e.g. ``pen_down``, ``page``).
    metadata : dict, optional
        Extra entries for the JSON file.

    Returns
    -------
    (str, str)
        Paths of the CSV and JSON files.
    """
    if not isinstance(traj, TimedTrajectory):
        raise TypeError(f"traj must be a TimedTrajectory, got {type(traj).__name__}")
    columns = {} if columns is None else dict(columns)
    header = trajectory_header(traj.q.shape[1], columns)
    path = os.fspath(path)

    def write_csv(fh: IO[bytes]) -> None:
        text = io.TextIOWrapper(fh, encoding="utf-8", newline="")
        text.write(",".join(header) + "\n")
        write_trajectory_rows(text, traj, columns=columns)
        text.flush()
        text.detach()

    atomic_write(path, write_csv)
    meta = trajectory_metadata(traj, header)
    meta.update(metadata or {})
    side = os.path.splitext(path)[0] + ".json"
    atomic_write(side, lambda fh: fh.write(json.dumps(meta, indent=1).encode("utf-8")))
    return path, side


def plot_joint_speeds(traj: TimedTrajectory, limits: JointLimits | None = None, *,
                      planned: TimedTrajectory | None = None) -> Any:
    """Figure of each joint's speed and acceleration as a fraction of its limit.

    Parameters
    ----------
    traj : TimedTrajectory
    limits : JointLimits, optional
        Default ``traj.limits``.
    planned : TimedTrajectory, optional
        The same path at its planned timing (e.g. ``time_scale`` with
        infinite limits), drawn in grey: at each point of the path, the
        largest fraction of a limit the planned timing would ask for.

    Returns
    -------
    matplotlib.figure.Figure
    """
    # lazy: drawing is the only part of the robot layer that needs matplotlib
    plt = require("matplotlib.pyplot", "plot")

    if not isinstance(traj, TimedTrajectory):
        raise TypeError(f"traj must be a TimedTrajectory, got {type(traj).__name__}")
    limits = traj.limits if limits is None else limits
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 5.0), sharex=True)
    for ax, values, lim, name in ((axes[0], "qd", limits.velocity, "speed"),
                                  (axes[1], "qdd", limits.acceleration, "acceleration")):
        if planned is not None:   # what the planned timing asks at the same point of the path
            need = (np.abs(getattr(planned, values)) / lim).max(axis=1)
            ax.plot(traj.t, np.interp(traj.source_time, planned.source_time, need),
                    color="0.6", lw=0.8, label="as planned (largest joint)")
        frac = np.abs(getattr(traj, values)) / lim
        for j in range(frac.shape[1]):
            ax.plot(traj.t, frac[:, j], lw=0.8, label=f"joint {j + 1}")
        ax.axhline(1.0, color="k", lw=1.0)
        ax.axhline(traj.margin, color="k", lw=0.8, ls="--")
        ax.set_ylabel(f"|joint {name}| / limit")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(ncol=4, fontsize=7, loc="upper right")
    joint, kind = traj.binding()
    axes[0].set_title(f"{limits.variant}: {traj.duration:.1f} s (planned {traj.duration_before:.1f} s), "
                      f"joint {joint + 1} closest to its {kind} limit", fontsize=9)
    fig.tight_layout()
    return fig
