"""How a stroke is moved, not only where: its speed profile and its smoothness.

A written stroke is a path sampled at equal time steps. Two measures compare
how it is moved with how a demonstrator moves, whatever the size and the
duration of either:

* :func:`speed_profile` -- the speed over the movement, against time
  normalised to [0, 1] and divided by its peak; :func:`profile_distance` is
  the RMS difference of two such profiles (in units of the peak speed);
* :func:`log_dimensionless_jerk` -- the logarithm of the dimensionless
  squared jerk of Hogan & Sternad (2009), ``ln(T^5 / L^2 * int |x'''|^2
  dt)`` over the movement's duration ``T`` and path length ``L``; 720 (ln
  6.58) for a minimum-jerk movement along a straight line, more for a less
  smooth one.

The samples are interpolated by a quintic spline (so a quintic movement is
represented exactly) and the movement is the part of the record between the
first and the last time its speed reaches ``onset`` times the peak speed,
so that the rests before and after a stroke do not count.

References
----------
Hogan, N. and Sternad, D. (2009). Sensitivity of smoothness measures to
movement duration, amplitude, and arrests. *Journal of Motor Behavior*
41(6), 529-534.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.ndimage import gaussian_filter1d

from lfdtext.validation import check_array, check_float, check_int

__all__ = ["speed_profile", "profile_distance", "log_dimensionless_jerk"]

#: Evaluation points of the spline per sample interval (integrals by the trapezoid rule).
_OVERSAMPLE = 8


def _movement(points: Any, onset: Any, smoothing: Any = 0.0
              ) -> tuple[Any, float, float, np.ndarray, np.ndarray]:
    """The spline of ``points`` over unit time, the movement's interval and a fine grid on it.

    With ``smoothing`` > 0 the samples are first smoothed by a Gaussian whose
    standard deviation is that fraction of the movement's duration (found on
    the samples as given), and the movement is found again. Returns the
    spline, the movement's start and end time, the fine time grid between
    them and the speed on that grid.
    """
    P = check_array(points, "points", ndim=2, min_rows=6)
    onset = check_float(onset, "onset", minimum=0.0)
    smoothing = check_float(smoothing, "smoothing", minimum=0.0)
    if onset >= 1.0:
        raise ValueError(f"onset must be in [0, 1), got {onset:g}")
    if not np.ptp(P, axis=0).any():
        raise ValueError("points: the stroke does not move (all samples are the same point)")
    t = np.linspace(0.0, 1.0, len(P))
    fine = np.linspace(0.0, 1.0, _OVERSAMPLE * (len(P) - 1) + 1)
    spline, a, b = _spline_and_interval(t, P, fine, onset)
    if smoothing > 0.0:
        sigma = smoothing * float(fine[b] - fine[a]) * (len(P) - 1)
        P = gaussian_filter1d(P, sigma, axis=0, mode="nearest")
        spline, a, b = _spline_and_interval(t, P, fine, onset)
    speed = np.linalg.norm(spline.derivative(1)(fine[a:b + 1]), axis=1)
    return spline, float(fine[a]), float(fine[b]), fine[a:b + 1], speed


def _spline_and_interval(t: np.ndarray, P: np.ndarray, fine: np.ndarray, onset: float
                         ) -> tuple[Any, int, int]:
    """The quintic spline through ``P`` at ``t``, and the indices into ``fine`` of the
    first and the last time its speed reaches ``onset`` times its peak."""
    spline = make_interp_spline(t, P, k=5)
    speed = np.linalg.norm(spline.derivative(1)(fine), axis=1)
    peak = float(speed.max())
    if not peak > 0.0:
        raise ValueError("points: the stroke does not move (all samples are the same point)")
    moving = np.flatnonzero(speed >= onset * peak)
    a, b = int(moving[0]), int(moving[-1])
    if b - a < 2:
        raise ValueError(f"points: the movement above {onset:g} of the peak speed spans fewer "
                         "than three evaluation points; give more samples or a lower onset")
    return spline, a, b


def speed_profile(points: Any, *, n: int = 101, onset: float = 0.05) -> np.ndarray:
    """The speed of a stroke over its movement, in normalised time and divided by its peak.

    Parameters
    ----------
    points : array_like of shape (N, D), N >= 6
        Positions at equal time steps (the unit of time does not matter).
    n : int, default 101
        Points of the profile, at evenly spaced normalised times from 0 to 1.
    onset : float, default 0.05
        The movement runs from the first to the last time the speed reaches
        this fraction of its peak (the rests around a stroke are left out);
        0 keeps the whole record. 5 % of the peak speed is the usual
        criterion of movement onset; it was fixed beforehand, not tuned.

    Returns
    -------
    ndarray of shape (n,)
        Speed over peak speed, 1 at the peak.

    Raises
    ------
    ValueError
        If ``points`` is not (N, D) with N >= 6 and finite, the stroke does
        not move, ``n`` < 2 or ``onset`` not in [0, 1).
    """
    n = check_int(n, "n", minimum=2)
    spline, a, b, _, speed = _movement(points, onset)
    v = np.linalg.norm(spline.derivative(1)(np.linspace(a, b, n)), axis=1)
    return np.asarray(v / speed.max())


def profile_distance(a: Any, b: Any) -> float:
    """RMS difference of two speed profiles of :func:`speed_profile` (the same ``n``).

    Raises
    ------
    ValueError
        If the profiles are not 1-D, finite and of the same length.
    """
    p = check_array(a, "a", ndim=1, min_rows=2)
    q = check_array(b, "b", ndim=1, min_rows=2)
    if p.shape != q.shape:
        raise ValueError(f"a and b must have the same length, got {p.shape[0]} and {q.shape[0]}")
    return float(np.sqrt(np.mean((p - q) ** 2)))


def log_dimensionless_jerk(points: Any, *, onset: float = 0.05, smoothing: float = 0.0) -> float:
    """``ln(T^5 / L^2 * int |x'''(t)|^2 dt)`` over a stroke's movement (Hogan & Sternad 2009).

    ``T`` is the movement's duration and ``L`` its path length, so the value
    depends neither on the stroke's size nor on its speed. A minimum-jerk
    movement along a straight line gives ln 720 = 6.58 with ``onset=0``;
    pauses, corners and wobbles raise it.

    Parameters
    ----------
    points : array_like of shape (N, D), N >= 6
        Positions at equal time steps.
    onset : float, default 0.05
        As for :func:`speed_profile`.
    smoothing : float, default 0
        Standard deviation of a Gaussian smoothing of the samples, as a
        fraction of the movement's duration (0: none, right for a smooth
        movement such as a DMP rollout: 12 samples of a minimum-jerk movement
        give ln 720 to within 0.002). The jerk of a path interpolated
        between the vertices of a polyline is set by its kinks and grows
        with the sampling rate; enough smoothing makes it a property of the
        movement again. How much is enough is measured on the data at hand:
        the chapter *Writing new characters* of the book takes the least
        that makes the value of a recording independent of its rate.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        As :func:`speed_profile`, or if ``smoothing`` is < 0.

    Notes
    -----
    Implements equation :math:numref:`eq-write-jerk` of the book, chapter
    :doc:`Writing new characters </notebooks/writing_new_characters>`.
    """
    spline, a, b, fine, speed = _movement(points, onset, smoothing)
    jerk = spline.derivative(3)(fine)
    squared = np.trapezoid(np.sum(jerk ** 2, axis=1), fine)
    length = np.trapezoid(speed, fine)
    return float(np.log((b - a) ** 5 / length ** 2 * squared))
