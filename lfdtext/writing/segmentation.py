"""Cutting a teaching session into strokes where the pen is lifted (difference method).

Li, Yang & Giannetti record the pen tip's pose while a person guides the
robot, lifting the pen after every stroke. The height trace ``z`` alone then
tells the strokes apart: its first difference (eq 4 with a unit step),

.. math:: d_i = z_{i+1} - z_i,

is large only while the pen moves up or down, and the gap indicator
``xi_i = sign(|d_i| - theta)`` (eqs 5-6) is +1 exactly there. The samples
between two such transitions are either on the pad (a stroke) or in the air.
Here a stroke is a run of samples at the contact level of the trace; two runs
are separated by a pen lift only if ``xi = +1`` somewhere between them (so a
noisy dip does not cut a stroke), and the ends of each run are trimmed where
the pen still moves sharply or is above the run's contact level.

Units: the paper gives ``theta = 0.5`` without a unit; the KUKA controller
reports positions in millimetres, so we read it as 0.5 mm per sample. Here
heights are in metres, so the default threshold is ``5e-4`` m per sample
(0.5 mm; 5 cm/s at 100 Hz). (The paper's eq 5 writes the indicator on a
second difference ``y''``, while its text describes the first difference of
``z``; we follow the text.) Samples next to a sharp step count as moving, so
an ideal step trace loses one sample at each end of a stroke.
"""
from __future__ import annotations

import warnings

import numpy as np

from lfdtext.validation import check_array, check_float, check_int

__all__ = ["DEFAULT_THRESHOLD", "difference_indicator", "segment_strokes"]

#: Default threshold on ``|z[i+1] - z[i]|`` in metres per sample (the paper's 0.5 read as mm).
DEFAULT_THRESHOLD = 5e-4


def difference_indicator(z: np.ndarray, threshold: float | None = None) -> np.ndarray:
    """The gap indicator ``sign(|z_{i+1} - z_i| - theta)`` of eqs 4-6, shape (n - 1,)."""
    z = check_array(z, "z", ndim=1, min_rows=2)
    theta = DEFAULT_THRESHOLD if threshold is None else check_float(
        threshold, "threshold", minimum=0.0, strict_minimum=True)
    return np.sign(np.abs(np.diff(z)) - theta)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as (start, stop) slices."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(m))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def segment_strokes(
    z: np.ndarray,
    threshold: float | None = None,
    *,
    contact_band: float | None = None,
    min_length: int = 3,
) -> list[tuple[int, int]]:
    """Pen-down strokes of a height trace, in order, as ``(start, stop)`` index pairs.

    Parameters
    ----------
    z : array_like of shape (n,)
        Height of the pen tip above the pad (or world Z over a level pad), in
        metres, sampled at a fixed rate.
    threshold : float, optional
        ``theta`` of eq 5 in metres per sample (default
        :data:`DEFAULT_THRESHOLD` = 0.5 mm, the paper's 0.5 read as mm).
    contact_band : float, optional
        Samples count as touching the pad when they are within this height
        (m) of the contact level (the trace's 2nd percentile). Default: 5 %
        of the lift height, at most 1 mm, at least six times the noise level
        estimated from the differences. This also trims a slow
        (gentle) touch-down whose differences stay below ``threshold``.
    min_length : int, default 3
        Shorter quiet runs are discarded as noise.

    Returns
    -------
    list of (int, int)
        ``z[start:stop]`` is one stroke; strokes are in writing order.

    Warns
    -----
    UserWarning
        If no difference exceeds the threshold (no pen lift): the whole trace
        is returned as one stroke.

    Raises
    ------
    ValueError
        If ``z`` is empty, not 1-D or holds NaN or infinity.
    """
    z = check_array(z, "z", ndim=1, min_rows=1)
    min_length = check_int(min_length, "min_length", minimum=1)
    n = z.size
    if n < 2:
        warnings.warn("z has a single sample: returning it as one stroke", UserWarning, stacklevel=2)
        return [(0, n)]
    xi = difference_indicator(z, threshold)
    jumps = xi > 0
    if not jumps.any():
        warnings.warn("no pen lift found (no |difference| above the threshold): "
                      "returning the whole trace as one stroke", UserWarning, stacklevel=2)
        return [(0, n)]
    lo, hi = np.percentile(z, [2.0, 98.0])
    # noise level from the differences (robust: median absolute deviation)
    d = np.diff(z)
    sigma = 1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0)
    band = max(min(0.05 * (hi - lo), 1e-3), 6.0 * sigma) if contact_band is None else check_float(
        contact_band, "contact_band", minimum=0.0, strict_minimum=True)
    moving = np.zeros(n, dtype=bool)
    moving[:-1] |= jumps
    moving[1:] |= jumps
    touching = z <= lo + band
    # pen-down candidates: runs at the contact level; a gap between two runs is
    # a pen lift only if the pen moved sharply in it (xi = +1), else the runs merge
    runs = _runs(touching)
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and not moving[merged[-1][1]:a].any():
            merged[-1][1] = b
        else:
            merged.append([a, b])
    out = []
    for a, b in merged:
        # drop the ends where the pen is still moving sharply, then the samples
        # above the run's own contact level (a slow touch-down)
        while a < b and moving[a]:
            a += 1
        while b > a and moving[b - 1]:
            b -= 1
        if b - a < min_length:
            continue
        level = np.median(z[a:b])
        on = np.flatnonzero(z[a:b] <= level + 4.0 * max(sigma, 1e-5))
        if on.size:
            a, b = a + int(on[0]), a + int(on[-1]) + 1
        if b - a >= min_length:
            out.append((a, b))
    return out
