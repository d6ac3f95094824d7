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

**Refinement to the contact.** The difference method alone places the cuts a
few samples off: pad noise of the order of ``theta`` makes isolated differences exceed it next to a stroke's
ends, so the trimmed run stops short of the real contact, and a short stroke
can vanish altogether. After the difference method has found a stroke, each of
its two cuts is therefore moved to the contact: outwards over every
neighbouring sample that is still within the pad band (height at most
``contact_tolerance`` above the stroke's median height, or above the pad's
overall median height if that is higher), then inwards past any
sample above it. The search never crosses the highest point of the lift on
either side, so two strokes cannot merge. ``refine=False`` returns the
difference method's cuts unchanged (the paper's procedure); :func:`boundary_errors`
reports the signed error of either against a known truth.

The method is that of C. Li, C. Yang and C. Giannetti, "Segmentation and
generalisation for writing skills transfer from humans to robots", Cognitive
Computation and Systems 1(1), 20-25, 2019; eqs 4-6.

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
from typing import Any

import numpy as np

from lfdtext.validation import check_array, check_float, check_int

__all__ = ["DEFAULT_THRESHOLD", "boundary_errors", "difference_indicator", "segment_strokes"]

#: Default threshold on ``|z[i+1] - z[i]|`` in metres per sample (the paper's 0.5 read as mm).
DEFAULT_THRESHOLD = 5e-4


def difference_indicator(z: np.ndarray, threshold: float | None = None) -> np.ndarray:
    """The gap indicator ``sign(|z_{i+1} - z_i| - theta)`` of Li, Yang & Giannetti (2019), eqs 4-6; shape (n - 1,).

    Notes
    -----
    Implements Eqs. (4)-(6) of Li, Yang & Giannetti (2019); book: chapter
    :doc:`Teaching with pen lifts </notebooks/writing_segmentation>`, eqs.
    :math:numref:`eq-writing-difference` and :math:numref:`eq-writing-gap`.
    """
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
    refine: bool = True,
    contact_tolerance: float | None = None,
) -> list[tuple[int, int]]:
    """Pen-down strokes of a height trace, in order, as ``(start, stop)`` index pairs.

    The difference method of Li, Yang & Giannetti (2019), eqs 4-6, finds the strokes; with
    ``refine=True`` each cut is then moved to the contact (see the module
    notes).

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
        Shorter strokes are discarded as noise.
    refine : bool, default True
        Move each cut of the difference method to the contact. ``False``
        returns the difference method's own cuts.
    contact_tolerance : float, optional
        Pad band of the refinement (``refine=True``): a sample is on the
        pad when it is at most this height (m) above the stroke's median
        height. Default: 3.5 times the pad noise (standard deviation)
        estimated from the differences of consecutive samples near the
        contact level (at least 9 micrometres).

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
        If ``z`` is empty, not 1-D or holds NaN or infinity, or a threshold,
        band or tolerance is not a finite number > 0.
    TypeError
        If ``refine`` is not a bool.

    See Also
    --------
    boundary_errors : signed start and stop errors against a known truth.

    Notes
    -----
    Cuts a trace with the indicator of Eqs. (4)-(6) of Li, Yang & Giannetti
    (2019); book: chapter :doc:`Teaching with pen lifts </notebooks/writing_segmentation>`, eqs.
    :math:numref:`eq-writing-difference` and :math:numref:`eq-writing-gap`.
    """
    z = check_array(z, "z", ndim=1, min_rows=1)
    min_length = check_int(min_length, "min_length", minimum=1)
    if not isinstance(refine, (bool, np.bool_)):
        raise TypeError(f"refine must be a bool, got {type(refine).__name__}")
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
    if contact_tolerance is None:
        tol, pad_level = _pad_tolerance(z, d, lo, sigma)
    else:
        tol = check_float(contact_tolerance, "contact_tolerance", minimum=0.0, strict_minimum=True)
        pad_level = float(np.median(z[touching]))
    found = _difference_cuts(z, touching, moving, sigma)
    if not refine:
        return [(a, b) for a, b, _, _ in found if b - a >= min_length]
    return _refine_cuts(z, found, pad_level, tol, min_length)


def _pad_tolerance(z: np.ndarray, d: np.ndarray, lo: float, sigma: float) -> tuple[float, float]:
    """Pad band of the refinement and the pad's level, from the noise of the
    samples near the contact level ``lo`` (``d``: the differences of ``z``;
    ``sigma``: their global noise level).

    The pad noise comes from the differences between consecutive samples
    near the contact level only (the lifts inflate the global estimate); the
    band shrinks with the estimate until it settles (median absolute
    deviation); the tolerance then uses the standard deviation of the
    differences within the settled band.
    """
    sigma_pad, dp = sigma, d
    for _ in range(10):
        near = z <= lo + 6.0 * max(sigma_pad, 2.5e-6)
        both = near[:-1] & near[1:]
        if both.sum() < 8:
            break
        dp = d[both]
        new = 1.4826 * np.median(np.abs(dp - np.median(dp))) / np.sqrt(2.0)
        if new >= sigma_pad * (1.0 - 1e-3):
            break
        sigma_pad = new
    spread = float(np.std(dp)) / np.sqrt(2.0) if dp.size >= 8 else sigma_pad
    tol = 3.5 * max(min(spread, 2.0 * sigma_pad), 2.5e-6)
    pad_level = float(np.median(z[near])) if near.any() else float(lo)
    return tol, pad_level


def _difference_cuts(z: np.ndarray, touching: np.ndarray, moving: np.ndarray,
                     sigma: float) -> list[tuple[int, int, int, int]]:
    """The difference method's strokes as ``(start, stop, run_start, run_stop)``.

    Pen-down candidates are the runs at the contact level (``touching``); a
    gap between two runs is a pen lift only if the pen moved sharply in it
    (``moving``, xi = +1), else the runs merge. Each cut then drops the ends
    where the pen is still moving sharply, then the samples above the run's
    own contact level.
    """
    merged: list[list[int]] = []
    for a, b in _runs(touching):
        if merged and not moving[merged[-1][1]:a].any():
            merged[-1][1] = b
        else:
            merged.append([a, b])
    found = []
    for ra, rb in merged:
        a, b = ra, rb
        while a < b and moving[a]:
            a += 1
        while b > a and moving[b - 1]:
            b -= 1
        if b > a:
            level = np.median(z[a:b])
            on = np.flatnonzero(z[a:b] <= level + 4.0 * max(sigma, 1e-5))
            if on.size:
                a, b = a + int(on[0]), a + int(on[-1]) + 1
        found.append((a, b, ra, rb))
    return found


def _refine_cuts(z: np.ndarray, found: list[tuple[int, int, int, int]], pad_level: float,
                 tol: float, min_length: int) -> list[tuple[int, int]]:
    """Each cut of :func:`_difference_cuts` moved to the contact (samples at
    most ``tol`` above the stroke's level), never past the lift's highest
    point; strokes shorter than ``min_length`` are dropped."""
    n = z.size
    out = []
    for i, (a, b, ra, rb) in enumerate(found):
        left = 0 if i == 0 else found[i - 1][3] + int(np.argmax(z[found[i - 1][3]:ra])) + 1
        right = n if i == len(found) - 1 else rb + int(np.argmax(z[rb:found[i + 1][2]]))
        seed = (a, b) if b > a else (ra, rb)
        # a few noisy samples give a poor median: never below the pad's overall level
        level = max(float(np.median(z[seed[0]:seed[1]])), pad_level)
        inside = z <= level + tol
        a, b = seed
        while a > left and inside[a - 1]:
            a -= 1
        while b < right and inside[b]:
            b += 1
        while a < b and not inside[a]:
            a += 1
        while b > a and not inside[b - 1]:
            b -= 1
        if b - a >= min_length:
            out.append((a, b))
    return out


def boundary_errors(segments: Any, truth: Any) -> tuple[np.ndarray, np.ndarray]:
    """Signed start and stop errors of detected strokes, in samples.

    Parameters
    ----------
    segments : sequence of (int, int)
        Detected strokes, e.g. from :func:`segment_strokes`.
    truth : sequence of (int, int)
        The true strokes, in the same order.

    Returns
    -------
    start_error, stop_error : ndarray of int, shape (n_strokes,)
        ``detected - true`` for each stroke's first sample and its end
        (``stop``, exclusive). A negative start error means the stroke is
        detected early (it begins with samples before the contact); a
        negative stop error means it ends early (pen-down samples lost).
        Divide by the sampling rate for seconds.

    Raises
    ------
    ValueError
        If the two lists do not have the same number of strokes, or are not
        sequences of (start, stop) pairs with ``start <= stop``.

    Notes
    -----
    Scores the cuts found with Eqs. (4)-(6) of Li, Yang & Giannetti (2019)
    against a known truth; book: chapter
    :doc:`Teaching with pen lifts </notebooks/writing_segmentation>`, section
    *How accurate is it?* (after eq. :math:numref:`eq-writing-gap`).
    """
    arrs = []
    for name, value in (("segments", segments), ("truth", truth)):
        arr = np.asarray(value)
        if arr.size == 0:
            arr = np.zeros((0, 2), dtype=np.int64)
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise ValueError(f"{name} must be a sequence of (start, stop) pairs, got shape {arr.shape}")
        if not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"{name} must hold integer sample indices, got dtype {arr.dtype}")
        if np.any(arr[:, 1] < arr[:, 0]):
            raise ValueError(f"{name} has a stroke whose stop precedes its start")
        arrs.append(arr.astype(np.int64))
    found, true = arrs
    if found.shape[0] != true.shape[0]:
        raise ValueError(f"segments has {found.shape[0]} stroke(s) but truth has "
                         f"{true.shape[0]}: errors need one detected stroke per true stroke")
    err = found - true
    return err[:, 0], err[:, 1]
