"""Stroke types and the learned stroke library.

Li, Yang & Giannetti group the strokes of the taught characters into nine
types. :func:`classify_stroke` assigns a type from a stroke's geometry alone
(the directions of its straight runs and where it turns), so any character's
medians can be typed, including the ones never taught.

:class:`StrokeLibrary` merges all taught repeats of a type into one
generalised stroke: each repeat is normalised (turned and scaled so that it
runs from (0, 0) to (1, 0)), the repeats are put on a common time axis by dynamic time
warping, a time-driven GMR (time in, pen position out) is fitted to all of
them, and a :class:`~lfdtext.dmp.DMP` is fitted to the GMR's mean path, ready
to be generalised to a new start, goal and size. The hooks found at the ends
of the taught strokes (:func:`lfdtext.writing.compound.split_stroke`) are
generalised the same way into one more primitive, ``hook_``, for the
compound strokes of :func:`lfdtext.writing.composition.compose_character`.

One shape per type is an average over repeats that bend differently (a
short 撇 is nearly straight, a long one curves), so the library also keeps a
primitive per *context*: the type and the bin (:data:`BEND_EDGES`) of the
stroke's bend, :func:`stroke_bend`, the signed largest distance of the stroke
from its chord over the chord's length. A context with at least
``min_context_repeats`` taught repeats gets a primitive of its own, learned
as the type's is from those repeats only;
:meth:`StrokeLibrary.primitive_for_stroke` picks the primitive of a target
stroke's context, else of the nearest taught bin towards the straight one,
else the type's, and :meth:`StrokeLibrary.bent_primitive` bends a primitive
to a target's bend (the writer does so where the two differ).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lfdtext.align import arclength, dtw_align, resample
from lfdtext.base import BaseEstimator, SaveLoadMixin, check_is_fitted
from lfdtext.dmp import DMP, similarity_matrix
from lfdtext.gmr import GMR
from lfdtext.persistence import SavedState, check_values, json_safe_params, save_metadata
from lfdtext.validation import check_array, check_float, check_int, check_random_state
from lfdtext.writing.compound import HOOK, split_stroke

__all__ = [
    "STROKE_TYPES",
    "STROKE_NAMES",
    "HOOK",
    "classify_stroke",
    "check_strokes",
    "stroke_extent",
    "BEND_EDGES",
    "stroke_bend",
    "bend_bin",
    "StrokeLibrary",
    "StrokePrimitive",
]

#: The nine stroke types of the taught half of the poem, in the paper's terms.
STROKE_TYPES = (
    "horizontal", "vertical", "left-falling", "right-falling", "cross-folding",
    "left-folding", "point", "vertical-folding", "vertical-hooking",
)
#: Chinese names of the types.
STROKE_NAMES = {
    "horizontal": "横", "vertical": "竖", "left-falling": "撇", "right-falling": "捺",
    "cross-folding": "横折", "left-folding": "撇折", "point": "点",
    "vertical-folding": "竖折", "vertical-hooking": "竖钩",
}
#: If a type was never taught, the types tried instead, in order.
FALLBACKS = {
    "horizontal": ("cross-folding", "right-falling"),
    "vertical": ("vertical-hooking", "vertical-folding", "left-falling"),
    "left-falling": ("vertical", "point"),
    "right-falling": ("point", "horizontal"),
    "cross-folding": ("horizontal", "vertical-folding"),
    "left-folding": ("left-falling", "vertical-folding"),
    "point": ("right-falling", "left-falling"),
    "vertical-folding": ("vertical-hooking", "vertical"),
    "vertical-hooking": ("vertical", "vertical-folding"),
}

_SHORT = 200.0  # glyph units (box 1024): shorter straight strokes are points


def _angle(v: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(v[1], v[0])))


def _straight_runs(P: np.ndarray, turn: float = 40.0) -> list[tuple[np.ndarray, float]]:
    """Split a polyline where it turns by more than ``turn`` degrees: (direction, length) per run."""
    d = np.diff(P, axis=0)
    d = d[np.linalg.norm(d, axis=1) > 0]
    if len(d) == 0:
        return [(np.zeros(2), 0.0)]
    turns = (np.diff(np.degrees(np.arctan2(d[:, 1], d[:, 0]))) + 180.0) % 360.0 - 180.0
    starts = np.concatenate([[0], np.flatnonzero(np.abs(turns) > turn) + 1, [len(d)]])
    sums = [np.sum(d[a:b], axis=0) for a, b in zip(starts[:-1], starts[1:])]
    return [(r, float(np.linalg.norm(r))) for r in sums]


def _resampled_rows(P: np.ndarray, n: int, rows: list[int]) -> np.ndarray:
    """``resample_arclength(P, n)[rows]`` (the same arithmetic), without the other rows."""
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.concatenate([[True], seg > 0])
    u = np.linspace(0.0, s[-1], n)[rows]
    return np.column_stack([np.interp(u, s[keep], P[keep, k]) for k in range(P.shape[1])])


def classify_stroke(points: np.ndarray) -> str:
    """The stroke type of a median (glyph frame, y up), one of :data:`STROKE_TYPES`.

    Parameters
    ----------
    points : array_like of shape (n, 2)
        Stroke centre line from start to end, glyph units (1024 box).

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If ``points`` is not (n, 2) with n >= 2, holds NaN or infinity, or
        has zero length (all points coincide): such a stroke has no type.
    """
    P = check_array(points, "points", ndim=2, n_columns=2, min_rows=2)
    length = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    if not length > 1e-12 * max(1.0, float(np.abs(P).max())):
        raise ValueError("points must describe a stroke of non-zero length; all "
                         f"{P.shape[0]} points coincide")
    runs = [r for r in _straight_runs(P) if r[1] > 0.06 * length] or _straight_runs(P)[:1]
    # the brush's entry: a short dab before the stroke proper
    if len(runs) > 1 and (runs[0][1] < 0.12 * length or (
            runs[0][1] < 0.25 * length and -75.0 <= _angle(runs[0][0]) <= -15.0)):
        runs = runs[1:]
    R = _resampled_rows(P, 50, [34, 49])  # rows -16 and -1 of resample_arclength(P, 50)
    a_end = _angle(R[1] - R[0])  # direction over the last 30 % of the length
    first, last = runs[0], runs[-1]
    a1 = _angle(first[0])

    def horizontal(a: float) -> bool:
        return -25.0 <= a <= 30.0

    def down(a: float) -> bool:
        return -150.0 <= a <= -30.0

    def vertical(a: float) -> bool:
        return -110.0 <= a <= -68.0

    if len(runs) == 1:
        if horizontal(a1):
            return "horizontal"
        if vertical(a1) and length >= 110.0:
            return "left-falling" if a_end < -118.0 and a1 < -95.0 else "vertical"
        if -70.0 < a1 < -15.0:
            return "point" if length < 350.0 else "right-falling"
        if a1 < -100.0 or a1 > 150.0:
            return "left-falling" if length >= 150.0 else "point"
        return "point"
    rest = runs[1:]
    a_last = _angle(last[0])
    if horizontal(a1) and first[1] > 0.25 * length and any(down(_angle(r[0])) for r in rest):
        return "cross-folding"
    if down(a1) and 45.0 <= a_last <= 135.0 and last[1] < 0.35 * length:
        # ends with an upward flick
        chord = P[-1] - P[0]
        return "vertical-folding" if chord[0] > 0.3 * length else "vertical-hooking"
    if vertical(a1) or (down(a1) and first[1] > 0.5 * length and -125 <= a1 <= -55):
        if any(-45.0 <= _angle(r[0]) <= 45.0 and r[1] > 0.2 * length for r in rest):
            return "vertical-folding"
        if last[1] < 0.35 * length and (a_last > 30.0 or a_last < -150.0 or a_last > 90.0):
            return "vertical-hooking"
        return "vertical"
    if -170.0 <= a1 <= -100.0 and any(-20.0 <= _angle(r[0]) <= 60.0 for r in rest):
        return "left-folding"
    if length < _SHORT:
        return "point"
    if horizontal(a1):
        return "horizontal"
    if a1 < -115.0 or a1 > 150.0:
        return "left-falling"
    if -65.0 < a1 < -25.0:
        return "right-falling"
    return "vertical"


#: Edges of the bend bins (:func:`stroke_bend`): signed distance from the chord over its length.
BEND_EDGES = (-0.25, -0.15, -0.08, -0.03, 0.03, 0.08, 0.15, 0.25)


def stroke_bend(points: Any) -> float:
    """Signed bend of a stroke: its largest distance from its chord, over the chord's length.

    The stroke is turned and scaled so that its chord runs from (0, 0) to
    (1, 0) (the normalisation of the library's repeats); the bend is the
    ``y`` of the point farthest from the x axis, positive to the left of the
    direction of writing. A straight stroke has bend 0, a half circle
    written anticlockwise +0.5.

    Parameters
    ----------
    points : array_like of shape (n, 2)
        Stroke from start to end (glyph units).

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``points`` is not (n, 2) with n >= 2, not finite, or its start
        and end coincide (no chord to measure against).
    """
    P = check_array(points, "points", ndim=2, n_columns=2, min_rows=2)
    chord = P[-1] - P[0]
    c2 = float(chord @ chord)
    if not c2 > 0.0:
        raise ValueError("points must have distinct start and end points to measure a bend")
    r = P - P[0]
    # signed distance from the chord line, over the chord's length: cross(chord, r) / |chord|^2
    y = (chord[0] * r[:, 1] - chord[1] * r[:, 0]) / c2
    return float(y[int(np.argmax(np.abs(y)))])


def bend_bin(points: Any) -> int:
    """Index of the bin of :data:`BEND_EDGES` that holds :func:`stroke_bend` of ``points``.

    0 for a bend below the first edge, ``len(BEND_EDGES)`` above the last;
    a bend on an edge goes to the bin above it.
    """
    return int(np.searchsorted(BEND_EDGES, stroke_bend(points), side="right"))


def check_strokes(strokes: Sequence[np.ndarray], kinds: Sequence[str] | None = None
                  ) -> tuple[list[np.ndarray], list[str]]:
    """Checked copies of taught strokes and their kinds (classified when ``kinds`` is None).

    Raises
    ------
    ValueError
        If there is no stroke, a stroke is not (n, 2) with n >= 2 finite
        points, ``kinds`` has another length or names a kind not in
        :data:`STROKE_TYPES`.
    """
    if len(strokes) == 0:
        raise ValueError("strokes must hold at least one stroke")
    S = [check_array(s, f"strokes[{i}]", ndim=2, n_columns=2, min_rows=2)
         for i, s in enumerate(strokes)]
    kinds = [classify_stroke(s) for s in S] if kinds is None else list(kinds)
    if len(kinds) != len(S):
        raise ValueError(f"kinds must have {len(S)} entries, got {len(kinds)}")
    bad = sorted(set(kinds) - set(STROKE_TYPES))
    if bad:
        raise ValueError(f"kinds must be among {STROKE_TYPES}, got {bad}")
    return S, kinds


def stroke_extent(points: np.ndarray, floor: float = 0.25) -> np.ndarray:
    """Size of a stroke for scaling: its bounding-box sides, floored at ``floor`` times the larger.

    A straight stroke has an (almost) empty side; the floor keeps the scaling
    of that side proportionate instead of dividing by nearly zero.
    """
    P = np.asarray(points, dtype=float)
    ext = np.ptp(P, axis=0)
    return np.maximum(ext, floor * max(float(ext.max()), 1e-9))


@dataclass
class StrokePrimitive:
    """A generalised stroke of one type.

    Attributes
    ----------
    kind : str
        Stroke type.
    t : ndarray of shape (n,)
        Time grid (s).
    path : ndarray of shape (n, 2)
        GMR mean path in glyph units, starting at the origin, with the mean size.
    repeats : ndarray of shape (n_repeats, n, 2)
        The normalised, time-aligned repeats: each turned and scaled so that
        it runs from (0, 0) to (1, 0).
    chord : float
        Mean start-to-end distance of the repeats (glyph units); ``path``
        ends at ``(chord, 0)``.
    dmp : DMP
        Fitted to ``path``.
    """

    kind: str
    t: np.ndarray
    path: np.ndarray
    repeats: np.ndarray
    chord: float
    dmp: DMP

    def generate(self, start: np.ndarray, goal: np.ndarray,
                 duration: float | None = None) -> np.ndarray:
        """The stroke generalised to a new start and goal (glyph units); (n, 2).

        The DMP's similarity scaling turns and resizes the stroke so that its
        start-to-goal chord becomes the new one.
        """
        return self.dmp.rollout(start=start, goal=goal, duration=duration)[1]


class StrokeLibrary(SaveLoadMixin, BaseEstimator):
    """One generalised stroke (GMR over aligned repeats, then a DMP) per stroke type.

    Parameters
    ----------
    n_components : int, default 20
        Gaussians of the time-driven GMR (the paper uses 20); at most
        ``n_points // 3`` are used, so that each Gaussian covers a few samples
        of the time axis.
    n_points : int, default 100
        Samples per normalised repeat and per generalised stroke.
    n_basis : int, default 40
        Basis functions of each type's DMP.
    dmp_variant : {"ijspeert", "munzer"}, default "ijspeert"
    random_state : None, int or numpy.random.Generator
        Seed of the GMRs' EM initialisation.
    min_context_repeats : int, default 4
        Taught repeats a context (type x bend bin, :func:`bend_bin`) needs
        for a primitive of its own; 0 learns no context primitives (one per
        type only, as :meth:`primitive_for` always uses).

    Attributes
    ----------
    primitives_ : dict of str -> StrokePrimitive
    counts_ : dict of str -> int
        Number of taught repeats of each type.
    hook_ : StrokePrimitive or None
        The hook (kind :data:`~lfdtext.writing.compound.HOOK`), generalised
        from the final pieces of the taught strokes that
        :func:`~lfdtext.writing.compound.split_stroke` marks as hooks; None
        if no taught stroke ends in a hook.
    hook_count_ : int
        Number of taught hooks.
    contexts_ : dict of (str, int) -> StrokePrimitive
        The primitive of each context ``(type, bend bin)`` taught at least
        ``min_context_repeats`` times (learned after the types' and the
        hook's, so these do not depend on ``min_context_repeats``).
    context_counts_ : dict of (str, int) -> int
        Number of taught repeats of each context that has a primitive.

    Notes
    -----
    Fits the mixture of Eqs. (1)-(3) of Li, Yang & Giannetti (2019) by EM
    (their Eqs. (14)-(20)) to the aligned repeats of each type, and conditions
    it on time; book: chapter
    :doc:`DMPs learned from repeated strokes </notebooks/dmp_strokes>`, eq.
    :math:numref:`eq-writing-gmm`.
    """

    def __init__(self, n_components: int = 20, *, n_points: int = 100, n_basis: int = 40,
                 dmp_variant: str = "ijspeert",
                 random_state: int | np.random.Generator | None = None,
                 min_context_repeats: int = 4) -> None:
        self.n_components = n_components
        self.n_points = n_points
        self.n_basis = n_basis
        self.dmp_variant = dmp_variant
        self.random_state = random_state
        self.min_context_repeats = min_context_repeats

    def fit(self, strokes: Sequence[np.ndarray], kinds: Sequence[str] | None = None,
            durations: Sequence[float] | None = None) -> "StrokeLibrary":
        """Group the taught strokes by type and generalise each group.

        Parameters
        ----------
        strokes : sequence of array_like, each (n_k, 2)
            Taught strokes in glyph units, sampled in time (as recorded).
        kinds : sequence of str, optional
            Their types (default: :func:`classify_stroke` of each).
        durations : sequence of float, optional
            Their durations in seconds (default 1 s each).

        Returns
        -------
        self
        """
        check_int(self.n_components, "n_components", minimum=1)
        check_int(self.n_points, "n_points", minimum=10)
        check_int(self.n_basis, "n_basis", minimum=2)
        min_ctx = check_int(self.min_context_repeats, "min_context_repeats", minimum=0)
        rng = check_random_state(self.random_state)
        S, kinds = check_strokes(strokes, kinds)
        seconds = np.ones(len(S)) if durations is None else check_array(
            durations, "durations", ndim=1)
        self.primitives_: dict[str, StrokePrimitive] = {}
        self.counts_: dict[str, int] = {}
        for kind in STROKE_TYPES:
            members = [i for i, k in enumerate(kinds) if k == kind]
            if not members:
                continue
            self.primitives_[kind] = self._fit_kind(
                kind, [S[i] for i in members], np.asarray(seconds)[members], rng)
            self.counts_[kind] = len(members)
        # hooks: the final pieces of the taught strokes that end in a flick
        hooks, hook_durations = [], []
        for i, P in enumerate(S):
            if len(P) < 4 or not np.ptp(P, axis=0).any():
                continue
            sp = split_stroke(P)
            if sp.hook:
                hooks.append(sp.pieces[-1])
                hook_durations.append(float(seconds[i]) * (len(sp.pieces[-1]) - 1) / (len(P) - 1))
        hooks_ok = [j for j, h in enumerate(hooks) if len(h) >= 3]
        self.hook_count_ = len(hooks_ok)
        self.hook_ = (self._fit_kind(HOOK, [hooks[j] for j in hooks_ok],
                                     np.asarray(hook_durations)[hooks_ok], rng)
                      if hooks_ok else None)
        # contexts: type x bend bin, for the bins taught often enough
        self.contexts_: dict[tuple[str, int], StrokePrimitive] = {}
        self.context_counts_: dict[tuple[str, int], int] = {}
        if min_ctx > 0:
            groups: dict[tuple[str, int], list[int]] = {}
            for i, (P, kind) in enumerate(zip(S, kinds)):
                if np.any(P[-1] != P[0]):
                    groups.setdefault((kind, bend_bin(P)), []).append(i)
            for key in sorted(groups):
                members = groups[key]
                if len(members) >= min_ctx:
                    self.contexts_[key] = self._fit_kind(
                        key[0], [S[i] for i in members], np.asarray(seconds)[members], rng)
                    self.context_counts_[key] = len(members)
        return self

    def _fit_kind(self, kind: str, members: Sequence[np.ndarray], durations: np.ndarray,
                  rng: np.random.Generator) -> StrokePrimitive:
        """Normalise, align and generalise the taught repeats of one kind (see the class)."""
        n = self.n_points
        tg = np.linspace(0.0, 1.0, n)
        # turn and scale each repeat so that its chord runs from (0, 0) to (1, 0)
        chords = np.array([P[-1] - P[0] for P in members])
        normed = [resample(P - P[0], n) @ similarity_matrix(chords[j], np.array([1.0, 0.0])).T
                  for j, P in enumerate(members)]
        lengths = np.array([len(P) for P in members])
        ref = int(np.argsort(lengths)[len(lengths) // 2])
        aligned = dtw_align(normed[ref], normed) if len(normed) > 1 else np.array(normed)
        X = np.tile(tg, len(members))[:, None]
        Y = aligned.reshape(-1, 2)
        k = min(self.n_components, max(1, n // 3))
        gmr = GMR(k, random_state=rng, reg_covar=1e-6, tol=1e-4, max_iter=300).fit(X, Y)
        mean = gmr.predict(tg[:, None])
        chord = float(np.linalg.norm(chords, axis=1).mean())
        path = (mean - mean[0]) * chord
        t = tg * float(np.mean(durations))
        return StrokePrimitive(kind, t, path, aligned, chord, self._make_dmp(t, path))

    def primitive_for(self, kind: str) -> StrokePrimitive:
        """The primitive of ``kind``, or of the nearest taught type (see :data:`FALLBACKS`).

        ``kind`` may also be :data:`HOOK`: the hook primitive, or the
        ``"point"`` one (and its fallbacks) if no hook was taught.
        """
        check_is_fitted(self, "primitives_")
        if kind == HOOK:
            hook = getattr(self, "hook_", None)
            if hook is not None:
                return hook
            kind = "point"
        if kind not in STROKE_TYPES:
            raise ValueError(f"kind must be one of {STROKE_TYPES} or {HOOK!r}, got {kind!r}")
        for k in (kind, *FALLBACKS[kind]):
            if k in self.primitives_:
                return self.primitives_[k]
        return next(iter(self.primitives_.values()))


    def primitive_for_stroke(self, points: Any, kind: str | None = None) -> StrokePrimitive:
        """The primitive of a target stroke's context, else of its type (:meth:`primitive_for`).

        Parameters
        ----------
        points : array_like of shape (n, 2)
            The target stroke (or piece of a stroke), glyph units.
        kind : str, optional
            Its type (default :func:`classify_stroke` of ``points``);
            :data:`HOOK` always gives the hook primitive.

        Returns
        -------
        StrokePrimitive
            The primitive of ``(kind, bend_bin(points))`` if that context was
            taught often enough; else of the nearest taught bin of the same
            type between the stroke's bin and the straight (middle) bin, so
            that a stroke bent more than any taught one is written with the
            most bent taught shape, never with one bent the other way; else
            :meth:`primitive_for` ``(kind)``.

        Raises
        ------
        ValueError
            If ``points`` is not an (n, 2) finite array, or ``kind`` is unknown.
        """
        check_is_fitted(self, "primitives_")
        P = check_array(points, "points", ndim=2, n_columns=2, min_rows=2)
        kind = classify_stroke(P) if kind is None else kind
        contexts = getattr(self, "contexts_", {})
        if kind != HOOK and contexts and np.any(P[-1] != P[0]):
            b, straight = bend_bin(P), len(BEND_EDGES) // 2
            # the stroke's own bin, else the nearest taught one on the way to the straight bin
            for k in range(b, straight + (1 if b <= straight else -1), 1 if b <= straight else -1):
                prim = contexts.get((kind, k))
                if prim is not None:
                    return prim
        return self.primitive_for(kind)

    def bent_primitive(self, prim: StrokePrimitive, bend: float) -> StrokePrimitive:
        """``prim`` with its path bent to the signed bend ``bend`` (:func:`stroke_bend`).

        The primitive's mean path ``p(u)`` (in its own frame, the chord ``c``
        along +x) gains a chord-normal offset shaped as a half sine along its
        arclength fraction ``u``,

        ``p'(u) = p(u) + (bend - b) c sin(pi u) n``,

        with ``b`` the path's own bend and ``n`` the unit normal to the left
        of the direction of writing, and a new DMP is fitted to ``p'`` as to
        any taught path. The ends stay where they were. On a straight path
        the offset is the whole shape, so the result bends by exactly
        ``bend``; on a bent one, by ``bend`` to within how far the bump's
        peak (mid-path) lies from the path's own farthest point. Only the
        target's bend, the one number the context lookup of
        :meth:`primitive_for_stroke` uses too, enters; never its points.

        Parameters
        ----------
        prim : StrokePrimitive
            A primitive, typically the one :meth:`primitive_for_stroke`
            returns for a target stroke.
        bend : float
            The wanted bend (chords; positive to the left).

        Returns
        -------
        StrokePrimitive
            A new primitive of the same kind, time grid, repeats and chord,
            with the bent path and its DMP; ``prim`` is left as it was.

        Raises
        ------
        TypeError
            If ``prim`` is not a :class:`StrokePrimitive` or ``bend`` not a
            real number.
        ValueError
            If ``bend`` is not finite, or ``prim``'s path has fewer than two
            points or no chord (start and end coincide).

        Notes
        -----
        Implements the bend warp of the book, chapter
        :doc:`Writing new characters </notebooks/writing_new_characters>`, equation
        :math:numref:`eq-write-bend`. The new DMP is fitted to the
        bent path as to a demonstration, its forcing term by regression on
        the basis functions (Ijspeert et al. 2013), by the library's own
        fitting (the same settings as its taught primitives).

        References
        ----------
        Ijspeert, A. J., Nakanishi, J., Hoffmann, H., Pastor, P. and Schaal,
        S. (2013). Dynamical movement primitives: learning attractor models
        for motor behaviors. *Neural Computation* 25(2), 328-373.
        """
        if not isinstance(prim, StrokePrimitive):
            raise TypeError(f"prim must be a StrokePrimitive, got {type(prim).__name__}")
        bend = check_float(bend, "bend")
        path = check_array(prim.path, "prim.path", ndim=2, n_columns=2, min_rows=2)
        chord = path[-1] - path[0]
        c = float(np.linalg.norm(chord))
        if not c > 0.0:
            raise ValueError("prim.path must have distinct start and end points to be bent")
        s = arclength(path)
        u = s / s[-1]
        normal = np.array([-chord[1], chord[0]]) / c  # left of the direction of writing
        bent = path + ((bend - stroke_bend(path)) * c * np.sin(np.pi * u))[:, None] * normal
        t = np.array(prim.t, dtype=float)
        return StrokePrimitive(prim.kind, t, bent, np.array(prim.repeats, dtype=float),
                               float(prim.chord), self._make_dmp(t, bent))

    def _make_dmp(self, t: np.ndarray, path: np.ndarray) -> DMP:
        # the one place that turns a generalised path into its DMP (fit and load agree)
        return DMP(self.n_basis, variant=self.dmp_variant, scaling="similarity").fit(t, path)

    _fitted_attribute = "primitives_"

    def save(self, path: str | os.PathLike, *, metadata: dict | None = None) -> Path:
        """Write the fitted library to an ``.npz`` file (no pickle) atomically,
        see :meth:`lfdtext.base.SaveLoadMixin.save`.

        Each primitive (and the hook, if one was taught) is stored as its time
        grid, mean path, aligned repeats and chord; its DMP is fitted again from the path on :meth:`load`
        (deterministic, so the loaded DMP is the saved one).

        Parameters
        ----------
        path : str or path-like
        metadata : dict, optional
            Plain JSON values stored beside the parameters (e.g. a cache key)
            and returned by :meth:`load` as ``metadata_``.

        Returns
        -------
        pathlib.Path
            The file written.
        """
        return super().save(path, metadata=metadata)

    def _state(self, *, metadata: dict | None = None) -> tuple[dict[str, np.ndarray], dict]:
        meta = save_metadata(metadata)
        arrays: dict[str, np.ndarray] = {}
        hook = getattr(self, "hook_", None)
        stored = dict(self.primitives_, **({HOOK: hook} if hook is not None else {}))
        for kind, prim in stored.items():
            arrays[f"{kind}.t"] = prim.t
            arrays[f"{kind}.path"] = prim.path
            arrays[f"{kind}.repeats"] = prim.repeats
            arrays[f"{kind}.chord"] = np.array(prim.chord)
        contexts = getattr(self, "contexts_", {})
        for (kind, b), prim in contexts.items():
            for a in ("t", "path", "repeats"):
                arrays[f"{kind}@{b}.{a}"] = getattr(prim, a)
            arrays[f"{kind}@{b}.chord"] = np.array(prim.chord)
        params = {"estimator": json_safe_params(self.get_params()),
                  "kinds": list(self.primitives_), "counts": dict(self.counts_),
                  "contexts": [[k, int(b), int(self.context_counts_[(k, b)])]
                               for (k, b) in contexts],
                  "hook_count": int(getattr(self, "hook_count_", 0)) if hook is not None else 0,
                  "metadata": meta}
        return arrays, params

    @classmethod
    def _from_state(cls, state: SavedState) -> "StrokeLibrary":
        """The library of a file written by :meth:`save` (``load`` then gives it
        ``metadata_``, the ``metadata`` given to :meth:`save`).

        Refuses unknown stroke types, missing or unexpected arrays, arrays of
        the wrong shape or with non-finite or huge values, counts that
        disagree with the stored repeats, time grids not increasing from 0.
        """
        params = state.params
        arrays = {name: state.raw(name) for name in state.names()}
        try:
            lib = state.build(cls, params["estimator"])
            kinds, counts, meta = params["kinds"], params["counts"], params["metadata"]
            n_hooks = params.get("hook_count", 0)
            ctx = params.get("contexts", [])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"damaged parameters ({type(exc).__name__}: {exc})") from None
        if not isinstance(kinds, list) or not kinds or not set(kinds) <= set(STROKE_TYPES):
            raise ValueError("the stroke kinds must be a non-empty list among "
                             f"{STROKE_TYPES}, got {kinds!r}")
        if not isinstance(counts, dict) or set(counts) != set(kinds) or not all(
                isinstance(c, int) and c >= 1 for c in counts.values()):
            raise ValueError("counts must give a positive integer for each kind")
        if not isinstance(meta, dict):
            raise ValueError("metadata must be a JSON object")
        if not isinstance(n_hooks, int) or isinstance(n_hooks, bool) or n_hooks < 0:
            raise ValueError(f"hook_count must be a non-negative integer, got {n_hooks!r}")
        ctx_ok = isinstance(ctx, list) and all(
            isinstance(e, list) and len(e) == 3 and e[0] in STROKE_TYPES
            and all(isinstance(x, int) and not isinstance(x, bool) for x in e[1:])
            and 0 <= e[1] <= len(BEND_EDGES) and e[2] >= 1 for e in ctx)
        if not ctx_ok or len({(e[0], e[1]) for e in ctx}) != len(ctx):
            raise ValueError("contexts must be distinct [kind, bend bin, count] entries "
                             f"with a kind among {STROKE_TYPES}, a bin in 0..{len(BEND_EDGES)} "
                             "and a positive count")
        n = check_int(lib.n_points, "n_points", minimum=10)
        check_int(lib.n_basis, "n_basis", minimum=2)
        stored = list(kinds) + ([HOOK] if n_hooks else [])
        counts = dict(counts, **({HOOK: n_hooks} if n_hooks else {}))
        ctx_names = {f"{k}@{b}": (k, b) for k, b, _ in ctx}
        stored += list(ctx_names)
        counts.update({f"{k}@{b}": c for k, b, c in ctx})
        expected = {f"{k}.{a}" for k in stored for a in ("t", "path", "repeats", "chord")}
        if set(arrays) != expected:
            raise ValueError(f"arrays {sorted(set(arrays) ^ expected)} are missing "
                             "or unexpected")
        lib.primitives_, lib.counts_ = {}, {}
        lib.hook_, lib.hook_count_ = None, 0
        lib.contexts_, lib.context_counts_ = {}, {}
        for k in stored:
            t, P, R, chord = (arrays[f"{k}.{a}"].astype(float)
                              for a in ("t", "path", "repeats", "chord"))
            shapes_ok = (t.shape == (n,) and P.shape == (n, 2) and R.shape == (counts[k], n, 2)
                         and chord.shape == ())
            if not shapes_ok:
                raise ValueError(f"the arrays of {k!r} have shapes {t.shape}, {P.shape}, "
                                 f"{R.shape}, {chord.shape}; expected ({n},), ({n}, 2), "
                                 f"({counts[k]}, {n}, 2), ()")
            for a, name in zip((t, P, R, chord), ("t", "path", "repeats", "chord")):
                check_values(a, f"{k}.{name}")
            if not (float(chord) > 0.0 and t[0] == 0.0 and np.all(np.diff(t) > 0)):
                raise ValueError(f"{k!r} needs a positive chord and a time grid "
                                 "increasing from 0")
            prim = StrokePrimitive(ctx_names[k][0] if k in ctx_names else k, t, P, R, float(chord),
                                   lib._make_dmp(t, P))
            if k in ctx_names:
                lib.contexts_[ctx_names[k]] = prim
                lib.context_counts_[ctx_names[k]] = counts[k]
            elif k == HOOK:
                lib.hook_, lib.hook_count_ = prim, n_hooks
            else:
                lib.primitives_[k] = prim
                lib.counts_[k] = counts[k]
        lib.metadata_ = meta
        return lib
