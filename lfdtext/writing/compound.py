"""Compound strokes: corners, pieces, hooks, and DMP sequencing across the corners.

A compound stroke (横折钩, 竖弯钩, 横折弯钩, 斜钩, ...) is a chain of simple
strokes joined at its corners. :func:`find_corners` finds the turning points
of a stroke's centre line: the polyline is resampled evenly along its
length, and at each sample the turning angle between the chord over the
preceding and the chord over the following ``scale`` glyph units is measured;
its local maxima above ``threshold`` are the corners. Measuring the turn over
a length (not between neighbouring samples) makes the test insensitive to
the sampling of the line and to wiggles shorter than ``scale``.
:func:`split_stroke` cuts the stroke there, drops the corner of a short
entry dab (the brush's touch-down) and marks a short final piece that turns
sharply away from the stroke as a *hook* (:func:`is_hook`).

:func:`sequence_dmps` writes the pieces one after the other, each with its
own DMP from its start corner to its end corner, overlapping consecutive
pieces in time so that the pen passes each corner without stopping (book:
chapter :doc:`Writing new characters </notebooks/writing_new_characters>`, eq.
:math:numref:`eq-compound-join`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from lfdtext.align import arclength
from lfdtext.dmp import MAX_STEPS, DMP, _exact_step_maps, integrate_states
from lfdtext.planar import min_jerk, min_jerk_rate
from lfdtext.validation import check_array, check_float

__all__ = ["HOOK", "turning_angles", "find_corners", "is_hook", "split_stroke", "StrokePieces",
           "SequencedPath", "sequence_dmps"]

#: Name of the hook primitive (the short flick at the end of a stroke), 钩.
HOOK = "hook"


def _check_stroke(points: Any, name: str = "points") -> tuple[np.ndarray, np.ndarray]:
    P = check_array(points, name, ndim=2, n_columns=2, min_rows=2)
    s = arclength(P)
    if not s[-1] > 1e-12 * max(1.0, float(np.abs(P).max())):
        raise ValueError(f"{name} must describe a stroke of non-zero length; all "
                         f"{P.shape[0]} points coincide")
    return P, s


def _check_scales(scale: Any, threshold: Any) -> tuple[float, float]:
    scale = check_float(scale, "scale", minimum=0.0, strict_minimum=True)
    threshold = check_float(threshold, "threshold", minimum=0.0, strict_minimum=True)
    if threshold >= 180.0:
        raise ValueError(f"threshold must be an angle in degrees below 180, got {threshold:g}")
    return scale, threshold


def turning_angles(points: Any, *, scale: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """Signed turning angle (degrees) of a stroke over a length ``scale``, along its length.

    Parameters
    ----------
    points : array_like of shape (n, 2)
        Stroke centre line from start to end (glyph units, 1024 box).
    scale : float, default 60
        Length (glyph units) of the chords before and after each point; it is
        capped at a quarter of the stroke's length, so that a short stroke is
        still measured over several samples.

    Returns
    -------
    s : ndarray of shape (m,)
        Arc length of the samples (the polyline resampled every
        ``min(scale, length / 4) / 4`` units).
    theta : ndarray of shape (m,)
        Angle from the direction of the chord ``R(s) - R(s - w)`` to that of
        ``R(s + w) - R(s)`` (counter-clockwise positive, in (-180, 180]); the
        chords are shortened to what is left of the stroke near its ends, and
        ``theta`` is 0 at the two end samples.

    Raises
    ------
    ValueError
        If ``points`` is not (n, 2) with n >= 2, is not finite, has zero
        length, or ``scale`` is not a finite number > 0.

    Notes
    -----
    The turning angle over a window of length ``w`` is a discrete curvature
    (turn per length) integrated over ``2 w``; book: chapter
    :doc:`Writing new characters </notebooks/writing_new_characters>`, equation
    :math:numref:`eq-compound-turn`.
    """
    P, s = _check_stroke(points)
    scale = check_float(scale, "scale", minimum=0.0, strict_minimum=True)
    length = float(s[-1])
    w = min(scale, 0.25 * length)
    h = w / 4.0
    m = max(int(np.ceil(length / h)) + 1, 5)
    sg = np.linspace(0.0, length, m)
    keep = np.concatenate([[True], np.diff(s) > 0])
    R = np.column_stack([np.interp(sg, s[keep], P[keep, k]) for k in range(2)])
    k = max(int(round(w / (length / (m - 1)))), 1)
    i = np.arange(m)
    b = R - R[np.maximum(i - k, 0)]
    f = R[np.minimum(i + k, m - 1)] - R
    cross = b[:, 0] * f[:, 1] - b[:, 1] * f[:, 0]
    dot = np.einsum("ij,ij->i", b, f)
    theta = np.degrees(np.arctan2(cross, dot))
    theta[[0, -1]] = 0.0
    return sg, theta


def find_corners(points: Any, *, scale: float = 60.0, threshold: float = 45.0) -> np.ndarray:
    """Indices of the corners (turning points) of a stroke's centre line.

    A corner is a local maximum of the absolute turning angle
    (:func:`turning_angles`) of at least ``threshold`` degrees; of two
    candidates closer than ``scale`` along the stroke only the sharper is
    kept. Each corner is reported as the index of the input point nearest to
    it along the stroke (never the first or the last point). The turn is
    equation :math:numref:`eq-compound-turn` of the book's chapter
    :doc:`Writing new characters </notebooks/writing_new_characters>`.

    Parameters
    ----------
    points : array_like of shape (n, 2)
        Stroke centre line (glyph units), e.g. a Make Me a Hanzi median.
    scale : float, default 60
        Length (glyph units) over which the turn is measured; also the
        smallest distance between two corners.
    threshold : float, default 45
        Smallest turn (degrees, in (0, 180)) that makes a corner.

    Returns
    -------
    ndarray of int, shape (n_corners,)
        Increasing indices into ``points``.

    Raises
    ------
    ValueError
        If ``points`` is not (n, 2) with n >= 2, is not finite or has zero
        length; if ``scale`` is not > 0 or ``threshold`` not in (0, 180).
    """
    P, s = _check_stroke(points)
    scale, threshold = _check_scales(scale, threshold)
    idx = {int(np.argmin(np.abs(s - c))) for c in _corner_arclengths(P, scale, threshold)}
    return np.array(sorted(i for i in idx if 0 < i < len(P) - 1), dtype=np.int64)


def _corner_arclengths(P: np.ndarray, scale: float, threshold: float) -> np.ndarray:
    """Arc lengths of the corners of a checked polyline (see :func:`find_corners`)."""
    sg, theta = turning_angles(P, scale=scale)
    a = np.abs(theta)
    w = min(scale, 0.25 * float(sg[-1]))
    a[(sg < 0.5 * w) | (sg > sg[-1] - 0.5 * w)] = 0.0   # arms too short to measure a turn
    left = np.concatenate([[-np.inf], a[:-1]])
    right = np.concatenate([a[1:], [-np.inf]])
    cand = np.flatnonzero((a >= threshold) & (a >= left) & (a > right))
    kept: list[int] = []
    for c in cand[np.argsort(-a[cand], kind="stable")]:
        if all(abs(sg[c] - sg[j]) >= scale for j in kept):
            kept.append(int(c))
    # refine each corner to the apex: the point (a vertex of the polyline or a
    # sample) farthest from the chord joining the two arms' far ends
    s = arclength(P)
    out = []
    for c in kept:
        a_end, b_end = (np.array([np.interp(x, s, P[:, k]) for k in range(2)])
                        for x in (max(sg[c] - w, 0.0), min(sg[c] + w, sg[-1])))
        inner = (s > sg[c] - 0.5 * w) & (s < sg[c] + 0.5 * w)
        cand_s = np.concatenate([[sg[c]], s[inner]])
        cand_p = np.vstack([[np.interp(sg[c], s, P[:, k]) for k in range(2)], P[inner]])
        u = b_end - a_end
        r = cand_p - a_end
        dist = np.abs(u[0] * r[:, 1] - u[1] * r[:, 0])
        out.append(cand_s[int(np.argmax(dist))])
    return np.sort(np.array(out))


def _cut(P: np.ndarray, s: np.ndarray, a: float, b: float) -> np.ndarray:
    """The polyline between arc lengths ``a`` and ``b``, its ends interpolated."""
    inner = (s > a) & (s < b)
    ends = [np.array([np.interp(x, s, P[:, k]) for k in range(P.shape[1])]) for x in (a, b)]
    return np.vstack([ends[0], P[inner], ends[1]])


def is_hook(piece: Any, before: Any, *, max_ratio: float = 0.45, max_length: float = 260.0,
            min_length: float = 70.0, min_turn: float = 70.0) -> bool:
    """Whether ``piece``, the last piece of a stroke, is a hook after the piece ``before``.

    A hook is short (at most ``max_ratio`` times the length of ``before``
    and between ``min_length`` and ``max_length`` glyph units) and turns
    sharply away: the angle between the chord of ``before`` and that of
    ``piece`` is at least ``min_turn`` degrees. (Shorter final turns are the
    brush's press at the end of a stroke, not a flick.) Like the turn of
    equation :math:numref:`eq-compound-turn` of the book's chapter
    :doc:`Writing new characters </notebooks/writing_new_characters>`, the angle is measured
    between chords, not between neighbouring
    points.

    Raises
    ------
    ValueError
        If either piece is not (n, 2) with n >= 2, not finite or of zero
        length, or a bound is not a finite number > 0.
    """
    A, sa = _check_stroke(piece, "piece")
    B, sb = _check_stroke(before, "before")
    max_ratio = check_float(max_ratio, "max_ratio", minimum=0.0, strict_minimum=True)
    max_length = check_float(max_length, "max_length", minimum=0.0, strict_minimum=True)
    min_length = check_float(min_length, "min_length", minimum=0.0)
    min_turn = check_float(min_turn, "min_turn", minimum=0.0)
    ca, cb = A[-1] - A[0], B[-1] - B[0]
    na, nb = float(np.linalg.norm(ca)), float(np.linalg.norm(cb))
    if na == 0.0 or nb == 0.0:
        return False
    turn = np.degrees(np.arccos(np.clip(ca @ cb / (na * nb), -1.0, 1.0)))
    return bool(min_length <= sa[-1] <= min(max_ratio * sb[-1], max_length) and turn >= min_turn)


@dataclass
class StrokePieces:
    """A stroke cut at its corners.

    Attributes
    ----------
    corners : ndarray of shape (n_corners,)
        Arc lengths (glyph units from the stroke's start) of the cuts, after
        dropping an entry dab's corner.
    pieces : list of ndarray, each (n_k, 2)
        The stroke between consecutive cuts, the cut points interpolated on
        the polyline; consecutive pieces share the corner point.
    hook : bool
        The last piece is a hook (:func:`is_hook`).
    """

    corners: np.ndarray
    pieces: list
    hook: bool


def split_stroke(points: Any, *, scale: float = 60.0, threshold: float = 45.0,
                 coarse: float = 2.5, dab: float = 0.15, dab_scales: float = 1.5) -> StrokePieces:
    """Cut a stroke at its corners (:func:`find_corners`) and tell whether it ends in a hook.

    Corners are looked for at two scales: sharp ones over ``scale``, then,
    inside each piece, bends (a 竖弯 turning through a quarter circle) over
    ``coarse * scale``; each time the turn is equation :math:numref:`eq-compound-turn` of the
    book's chapter :doc:`Writing new characters </notebooks/writing_new_characters>`.

    Parameters
    ----------
    points : array_like of shape (n, 2)
    scale, threshold : float
        As for :func:`find_corners`.
    coarse : float, default 2.5
        Ratio of the second scale to the first (>= 1).
    dab : float, default 0.15
        A first piece shorter than ``dab`` times the stroke's length and
        shorter than ``dab_scales * scale`` is the brush's entry, not a piece
        of its own: its corner is dropped.
    dab_scales : float, default 1.5
        The longest entry dab, in units of ``scale`` (>= 0). Over the 3,500
        most common characters, the first pieces that the two conditions
        above let through fall into two groups: 4,252 presses down and to the
        right (the brush's touch-down), 99 % of them shorter than 79 glyph
        units, and 72 level ones (the 横 with which a narrow 月 begins its
        horizontal-fold-hook, as in 服), half of them longer than 117. At
        1.5 windows (90 units) 3 of the presses are cut off as pieces and 10
        of the level ones are merged; at 2.5 all 72 level ones were merged.

    Returns
    -------
    StrokePieces

    Raises
    ------
    ValueError
        As :func:`find_corners`, or if ``dab`` is not in [0, 1).
    """
    P, s = _check_stroke(points)
    dab = check_float(dab, "dab", minimum=0.0)
    dab_scales = check_float(dab_scales, "dab_scales", minimum=0.0)
    if dab >= 1.0:
        raise ValueError(f"dab must be a fraction of the stroke's length in [0, 1), got {dab:g}")
    coarse = check_float(coarse, "coarse", minimum=1.0)
    scale, threshold = _check_scales(scale, threshold)
    keep = np.concatenate([[True], np.diff(s) > 0])
    P, s = P[keep], s[keep]
    corners = _corner_arclengths(P, scale, threshold)
    cuts = np.concatenate([[0.0], corners, [s[-1]]])
    bends = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b - a > 2.0 * coarse * scale:
            piece = _cut(P, s, a, b)
            bends.extend(a + _corner_arclengths(piece, coarse * scale, threshold))
    bends = [x for x in bends if np.min(np.abs(cuts - x)) >= scale]
    corners = np.sort(np.concatenate([corners, bends]))
    if len(corners) and corners[0] < min(dab * s[-1], dab_scales * scale):
        corners = corners[1:]
    cuts = np.concatenate([[0.0], corners, [s[-1]]])
    pieces = [_cut(P, s, a, b) for a, b in zip(cuts[:-1], cuts[1:])]
    hook = len(pieces) > 1 and is_hook(pieces[-1], pieces[-2])
    return StrokePieces(corners, pieces, hook)


@dataclass
class SequencedPath:
    """Pieces written one after the other (:func:`sequence_dmps`).

    Attributes
    ----------
    t : ndarray of shape (N,)
        Time (s), evenly spaced by ``dt``.
    y : ndarray of shape (N, D)
        Pen position.
    v : ndarray of shape (N, D)
        Pen velocity, from the DMPs' velocity states (not differentiated).
    onsets : ndarray of shape (n_pieces,)
        Sample index at which each piece starts.
    """

    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    onsets: np.ndarray

    def join_speeds(self) -> np.ndarray:
        """How fast the pen passes each corner, relative to the speed of the pieces it joins.

        Per corner, the lowest pen speed between the speed peaks of the two
        pieces it joins, over the smaller of the two peaks; shape
        ``(n_pieces - 1,)``. Near 0: the pen stops on the corner.
        """
        speed = np.linalg.norm(self.v, axis=1)
        bounds = np.append(self.onsets, len(speed))
        peaks = [int(a + np.argmax(speed[a:max(b, a + 1)])) for a, b in zip(bounds[:-1], bounds[1:])]
        return np.array([speed[a:b + 1].min() / max(min(speed[a], speed[b]), 1e-300)
                         for a, b in zip(peaks[:-1], peaks[1:])])


def _rollout_states(dmp: DMP, start: np.ndarray, goal: np.ndarray, tau: float, dt: float,
                    n: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities of one DMP over ``n`` samples of ``dt`` (may run past ``tau``).

    The same exact discretisation as :meth:`lfdtext.dmp.DMP.rollout`, keeping
    the velocity state ``z / tau`` and integrating on after ``tau`` while the
    gated forcing term fades, so that the movement settles on its goal.
    """
    Ad, Bd = _exact_step_maps(dmp.alpha, dmp._beta, tau, dt)
    t_mid = np.arange(n - 1) * dt + 0.5 * dt
    S = dmp._scale_matrix(dmp.goal_ - dmp.start_, goal - start)
    f = dmp._forcing_ref(t_mid, tau) @ S.T
    e, z = integrate_states(Ad, Bd, start - goal, f)
    Y, V = goal + e, z / tau
    Y[0] = start
    return Y, V


def _check_length(T: np.ndarray, dt: float, settle: float) -> None:
    """Refuse, before anything is allocated, a sequence that could have more than
    :data:`lfdtext.dmp.MAX_STEPS` samples (its pieces end to end, settling included)."""
    bound = float(np.sum(T)) * (1.0 + settle) / dt + T.size + 1.0
    if not bound <= MAX_STEPS:
        raise ValueError(f"durations / dt = {float(np.sum(T)):g} s (x {1.0 + settle:g} with "
                         f"settle) / {dt:g} s allow up to {bound:.4g} samples; a sequence may "
                         f"have at most MAX_STEPS = {MAX_STEPS:.0e} (increase dt or shorten "
                         "the durations)")


def sequence_dmps(dmps: Sequence[DMP], waypoints: Any, durations: Any, *, overlap: float = 0.6,
                  dt: float = 0.005, settle: float = 0.5) -> SequencedPath:
    """Write a chain of pieces, each with its DMP, passing the corners without stopping.

    Piece ``i`` is the DMP ``dmps[i]`` rolled out from ``waypoints[i]`` to
    ``waypoints[i + 1]`` in ``durations[i]`` seconds (integrated on for
    ``settle * durations[i]`` more while it comes to rest on its goal). Each
    piece starts before the previous one has ended, ``overlap`` times the
    shorter of the two durations earlier, and the pen follows the sum of the
    pieces' displacements (eq. :math:numref:`eq-compound-join` of the book):

    .. math::

        y(t) = w_0 + \\sum_i \\big(y_i(t - t_i) - w_i\\big), \\qquad
        t_{i+1} = t_i + T_i - \\rho \\min(T_i, T_{i+1}),

    with ``y_i`` held at ``w_i`` before its onset and at ``w_{i+1}`` after
    it. (What a DMP lacks of its goal when it has settled, a small residual,
    is taken out of its piece along a minimum-jerk ramp, with zero slope at
    both ends, so that the pen ends exactly on the last waypoint.)

    Why superposition. Each DMP is a point-to-point movement that starts at
    rest (its velocity state is zero) and comes to rest on its goal, with
    position and velocity continuous in between. A sum of such movements is
    therefore continuous in position and velocity everywhere, whatever the
    overlap, and ends on the last waypoint; during an overlap the
    decelerating end of one piece and the accelerating start of the next
    add up, so the pen rounds the corner at speed instead of stopping on it.
    Each learned primitive is used as it is: nothing is refitted. The
    alternatives change the primitives: a DMP with a nonzero goal velocity
    passes its goal moving but needs a moving-goal formulation and
    refitting (Kober et al. 2010); starting the next DMP from the previous
    one's state (position and velocity) makes its transformation system
    respond to the inherited velocity, which needs an additional decaying
    term to avoid a jump in acceleration and an overshoot along the old
    direction (Nemec & Ude 2012). The superposition of overlapping
    point-to-point submovements is the classical account of how continuous
    hand movements are joined (Flash & Henis 1991), and Kulvicius et al.
    (2012) join DMPs for handwriting by letting the goal move on to the next
    waypoint before the previous one is reached, to a similar effect.

    Parameters
    ----------
    dmps : sequence of DMP
        Fitted, one per piece, all with the same number of dimensions D.
    waypoints : array_like of shape (n_pieces + 1, D)
        Start of the first piece, the corners, end of the last piece.
    durations : array_like of shape (n_pieces,)
        Duration ``T_i`` (s) of each piece, > 0.
    overlap : float, default 0.6
        ``rho`` in [0, 1): the fraction of the shorter of two consecutive
        durations by which they overlap (0: each piece waits for the
        previous one to stop on the corner). The stroke primitives learned
        from the taught strokes start and end slowly (the pen rests on the
        pad before and after a stroke), so a small overlap still nearly
        stops the pen on the corner; a large one cuts the corner.
    dt : float, default 0.005
        Sampling period (s), > 0 and shorter than every duration.
    settle : float, default 0.5
        Time (as a fraction of each piece's duration) for which a piece is
        integrated past its duration.

    Returns
    -------
    SequencedPath

    Raises
    ------
    ValueError
        If the numbers of DMPs, waypoints and durations disagree, a DMP is
        not fitted or has another dimension, an array is not finite, or a
        number is out of its range (each named).

    References
    ----------
    Kober, J., Mülling, K., Krömer, O., Lampert, C. H., Schölkopf, B. and
    Peters, J. (2010). Movement templates for learning of hitting and
    batting. *ICRA*, 853-858.

    Nemec, B. and Ude, A. (2012). Action sequencing using dynamic movement
    primitives. *Robotica* 30(5), 837-846.

    Flash, T. and Henis, E. (1991). Arm trajectory modifications during
    reaching towards visual targets. *Journal of Cognitive Neuroscience*
    3(3), 220-230.

    Kulvicius, T., Ning, K., Tamosiunaite, M. and Wörgötter, F. (2012).
    Joining movement sequences: modified dynamic movement primitives for
    robotics applications exemplified on handwriting. *IEEE Transactions on
    Robotics* 28(1), 145-157.

    Notes
    -----
    Implements the book's join of compound-stroke pieces; book: chapter
    :doc:`Writing new characters </notebooks/writing_new_characters>`, equation
    :math:numref:`eq-compound-join`.
    """
    if isinstance(dmps, DMP) or not isinstance(dmps, Sequence) or len(dmps) == 0:
        raise ValueError("dmps must be a non-empty sequence of fitted DMPs")
    for i, d in enumerate(dmps):
        if not isinstance(d, DMP):
            raise TypeError(f"dmps[{i}] must be a DMP, got {type(d).__name__}")
        if not hasattr(d, "tau_"):
            raise ValueError(f"dmps[{i}] is not fitted")
    n_p = len(dmps)
    W = check_array(waypoints, "waypoints", ndim=2)
    D = dmps[0].n_dims_
    if W.shape != (n_p + 1, D):
        raise ValueError(f"waypoints must have shape ({n_p + 1}, {D}) for {n_p} DMPs of {D} "
                         f"dimension(s), got {W.shape}")
    for i, d in enumerate(dmps):
        if d.n_dims_ != D:
            raise ValueError(f"dmps[{i}] has {d.n_dims_} dimension(s), dmps[0] has {D}")
    T = check_array(durations, "durations", ndim=1)
    if T.shape != (n_p,):
        raise ValueError(f"durations must have {n_p} entries, got {T.shape[0]}")
    if np.any(T <= 0):
        raise ValueError("durations must be > 0")
    rho = check_float(overlap, "overlap", minimum=0.0)
    if rho >= 1.0:
        raise ValueError(f"overlap must be in [0, 1), got {rho:g}")
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    if dt >= T.min():
        raise ValueError(f"dt={dt:g} must be shorter than every duration (shortest {T.min():g})")
    settle = check_float(settle, "settle", minimum=0.0)
    _check_length(T, dt, settle)
    steps = np.rint(T / dt).astype(np.int64)            # samples per piece's duration
    lag = np.rint(rho * np.minimum(T[:-1], T[1:]) / dt).astype(np.int64)
    onsets = np.concatenate([[0], np.cumsum(steps[:-1] - lag)]).astype(np.int64)
    lengths = steps + np.rint(settle * T / dt).astype(np.int64) + 1
    N = int(max(onsets[-1] + lengths[-1], (onsets + lengths).max()))
    Y = np.repeat(W[:1], N, axis=0)
    V = np.zeros((N, D))
    held = np.zeros((N + 1, D))    # jumps of the sum of the finished pieces' displacements
    for i, d in enumerate(dmps):
        yi, vi = _rollout_states(d, W[i], W[i + 1], steps[i] * dt, dt, int(lengths[i]))
        # the DMP's residual at its end, r, is taken out along a minimum-jerk ramp
        # (zero slope at both ends), so that the piece ends exactly on its waypoint
        u = np.linspace(0.0, 1.0, int(lengths[i]))
        r = yi[-1] - W[i + 1]
        yi = yi - min_jerk(u)[:, None] * r
        vi = vi - (min_jerk_rate(u) / ((lengths[i] - 1) * dt))[:, None] * r
        a, b = onsets[i], onsets[i] + lengths[i]
        Y[a:b] += yi - W[i]
        held[b] += yi[-1] - W[i]
        V[a:b] += vi
    Y += np.cumsum(held[:N], axis=0)   # each piece held at its end, in O(N) for all pieces
    return SequencedPath(np.arange(N) * dt, Y, V, onsets)
