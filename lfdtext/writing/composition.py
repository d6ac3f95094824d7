"""Writing new characters from learned strokes, and measuring how close they come.

For each stroke of a target character (its Make Me a Hanzi medians give the
layout), the primitive of the stroke's type is generalised by its DMP to the
target stroke's start and goal (turned and resized by the similarity that maps
the primitive's chord onto the target's) (:func:`compose_character`). A
compound stroke is cut at its corners and each piece is written with the
primitive of its own type (a final flick with the hook primitive), the
pieces' DMPs overlapping across the corners (:func:`compose_stroke`, built on
:mod:`lfdtext.writing.compound`). With compound strokes, each stroke or piece
is written by the primitive of its context, the type and how much it bends
(:meth:`~lfdtext.writing.strokes.StrokeLibrary.primitive_for_stroke`), where
the library has one, bent to the stroke's own bend where the two differ
(:meth:`~lfdtext.writing.strokes.StrokeLibrary.bent_primitive`). The paper
also reuses whole components: 台's upper part is 去's lower part and its
lower part is 四's outer part, moved and resized (:func:`compose_from_parts`).
:func:`stroke_distance` compares a generated stroke with the reference median.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from lfdtext.datasets import load_hanzi_medians
from lfdtext.dmp import DMP
from lfdtext.validation import check_array, check_float
from lfdtext.align import resample_arclength
from lfdtext.align import arclength
from lfdtext.writing.compound import HOOK, StrokePieces, sequence_dmps, split_stroke
from lfdtext.writing.strokes import (StrokeLibrary, StrokePrimitive, classify_stroke,
                                     stroke_bend)

__all__ = ["BEND_WARP_MIN", "COMPONENT_REUSE", "GeneratedCharacter", "compose_character", "compose_stroke",
           "piece_primitives", "split_for_writing",
           "component_parts", "compose_from_parts", "stroke_distance", "character_distance"]

#: 台 from taught parts: (source character, its strokes) -> target strokes of 台.
COMPONENT_REUSE = {
    "台": [("去", (3, 4), (0, 1)), ("四", (0, 1, 4), (2, 3, 4))],
}


@dataclass
class GeneratedCharacter:
    """A character written from learned strokes (glyph units).

    Attributes
    ----------
    char : str
    strokes : list of ndarray, each (n, 2)
    kinds : list of str
        The type used for each stroke (after any fallback); for a compound
        stroke the types of its pieces joined by ``"+"`` (e.g.
        ``"horizontal+vertical+hook"``).
    reference : list of ndarray
        The character's medians.
    method : str
        ``"types"`` or ``"parts"``.
    pieces : list of list of str, optional
        Per stroke, the types of its pieces (one entry for a simple stroke);
        None if the character was written without compound strokes.
    """

    char: str
    strokes: list
    kinds: list
    reference: list
    method: str = "types"
    pieces: list | None = None


#: Types of :data:`~lfdtext.writing.strokes.STROKE_TYPES` that turn (a piece cut between corners
#: classified as one of these turns only at its rounded ends).
_TURNING = ("cross-folding", "left-folding", "vertical-folding", "vertical-hooking")


def _piece_kind(piece: np.ndarray) -> str:
    """The simple type of a piece between corners: of the piece, or of its chord if that turns."""
    kind = classify_stroke(piece)
    return classify_stroke(piece[[0, -1]]) if kind in _TURNING else kind


def split_for_writing(median: np.ndarray) -> StrokePieces:
    """The pieces :func:`compose_stroke` writes a stroke in.

    :func:`lfdtext.writing.compound.split_stroke`, except for a stroke of a
    turning type (横折, 撇折, 竖折, 竖钩 as :func:`classify_stroke` types
    it) in which no corner is found because it turns round: it is cut at its
    apex, the point farthest from its chord, into two pieces (none of them a
    hook).

    Raises
    ------
    ValueError
        As :func:`~lfdtext.writing.compound.split_stroke`.
    """
    m = check_array(median, "median", ndim=2, n_columns=2, min_rows=2)
    sp = split_stroke(m)
    if len(sp.pieces) > 1 or classify_stroke(m) not in _TURNING:
        return sp
    u = m[-1] - m[0]
    r = m - m[0]
    i = int(np.argmax(np.abs(u[0] * r[:, 1] - u[1] * r[:, 0])))
    s = arclength(m)
    if not (0 < i < len(m) - 1 and 0.0 < s[i] < s[-1]):
        return sp
    return StrokePieces(np.array([s[i]]), [m[:i + 1], m[i:]], False)


def compose_stroke(median: np.ndarray, library: StrokeLibrary, *, overlap: float = 0.6,
                   dt: float = 0.005) -> tuple[np.ndarray, list[str]]:
    """Write one stroke, as a chain of primitives if it has corners.

    The median is cut at its corners (:func:`split_for_writing`). A stroke
    without corners is the primitive of its context (type and bend,
    :meth:`~lfdtext.writing.strokes.StrokeLibrary.primitive_for_stroke`)
    generalised to its start and goal, after bending it to the stroke's own
    bend if the two differ by at least :data:`BEND_WARP_MIN` (a bin spans a
    range of bends, and an untaught bin falls back on a less bent one;
    :meth:`~lfdtext.writing.strokes.StrokeLibrary.bent_primitive`; only the
    bend, one number, is taken from the target, never its points), and so
    is a piece's. Otherwise each piece is written by
    the DMP of its own context (:func:`classify_stroke` of the piece, or of its chord if
    that gives a turning type, since a piece runs from corner to corner; a
    final hook by the library's hook primitive), from its start corner to its end corner, in a
    time proportional to the square root of its chord over the primitive's
    (longer pieces are written faster, as a hand does), and the pieces are
    joined by :func:`lfdtext.writing.compound.sequence_dmps`.

    Parameters
    ----------
    median : array_like of shape (n, 2)
        The stroke's centre line (glyph units).
    library : StrokeLibrary
        Fitted.
    overlap : float, default 0.6
        Passed to :func:`~lfdtext.writing.compound.sequence_dmps`.
    dt : float, default 0.005
        Sampling period (s) of the joined pieces.

    Returns
    -------
    points : ndarray of shape (N, 2)
    kinds : list of str
        The primitive used for each piece.

    Raises
    ------
    ValueError
        If ``median`` is not (n, 2) with n >= 2, not finite or of zero
        length, or ``overlap`` is not in [0, 1).
    """
    overlap = check_float(overlap, "overlap", minimum=0.0)
    if overlap >= 1.0:
        raise ValueError(f"overlap must be in [0, 1), got {overlap:g}")
    m = check_array(median, "median", ndim=2, n_columns=2, min_rows=2)
    sp = split_for_writing(m)
    if len(sp.pieces) == 1:
        prim = _piece_primitive(m, library, classify_stroke(m))
        return prim.generate(m[0], m[-1]), [prim.kind]
    prims, W, T = piece_primitives(sp, library, dt=dt)
    seq = sequence_dmps([p.dmp for p in prims], W, T, overlap=overlap, dt=dt)
    return seq.y, [p.kind for p in prims]


#: Smallest difference of bends (:func:`~lfdtext.writing.strokes.stroke_bend`, in chords) between
#: a stroke or piece and the primitive found for it, for which :func:`compose_stroke` bends the
#: primitive (:meth:`~lfdtext.writing.strokes.StrokeLibrary.bent_primitive`); half the width of
#: the straight bend bin (:data:`~lfdtext.writing.strokes.BEND_EDGES`).
BEND_WARP_MIN = 0.03


def _piece_primitive(piece: np.ndarray, library: StrokeLibrary, kind: str | None = None
                     ) -> StrokePrimitive:
    """The primitive that writes a stroke or a piece (not a hook) with compound strokes.

    The primitive of the piece's context
    (:meth:`~lfdtext.writing.strokes.StrokeLibrary.primitive_for_stroke`:
    its own bend bin's, else a less bent bin's, else the type's), bent to the
    piece's bend (:meth:`~lfdtext.writing.strokes.StrokeLibrary.bent_primitive`)
    if the two bends differ by at least :data:`BEND_WARP_MIN`. A library
    without context primitives, or a closed piece, gets the plain lookup.
    """
    kind = _piece_kind(piece) if kind is None else kind
    prim = library.primitive_for_stroke(piece, kind)
    contexts = getattr(library, "contexts_", {})
    if not contexts or not np.any(piece[-1] != piece[0]):
        return prim
    target = stroke_bend(piece)
    if abs(target - stroke_bend(prim.path)) < BEND_WARP_MIN:
        return prim
    return library.bent_primitive(prim, target)


def piece_primitives(pieces: StrokePieces, library: StrokeLibrary, *, dt: float = 0.005
                     ) -> tuple[list, np.ndarray, np.ndarray]:
    """The primitive, waypoints and durations with which :func:`compose_stroke` writes pieces.

    Parameters
    ----------
    pieces : StrokePieces
        A stroke cut by :func:`lfdtext.writing.compound.split_stroke`.
    library : StrokeLibrary
        Fitted.
    dt : float, default 0.005
        Sampling period (s); no duration is shorter than four samples.

    Returns
    -------
    primitives : list of StrokePrimitive
        One per piece: the hook primitive for a final hook (if the library
        has one), else the primitive of the piece's context (simple type and
        bend, :meth:`~lfdtext.writing.strokes.StrokeLibrary.primitive_for_stroke`),
        bent to the piece's bend (:meth:`~lfdtext.writing.strokes.StrokeLibrary.bent_primitive`)
        if the bends differ by at least :data:`BEND_WARP_MIN`.
    waypoints : ndarray of shape (n_pieces + 1, 2)
        The stroke's start, its corners and its end.
    durations : ndarray of shape (n_pieces,)
        ``T_i = T_k sqrt(c_i / c_k)`` for a piece of chord ``c_i`` written
        with a primitive of duration ``T_k`` and chord ``c_k``.
    """
    if not isinstance(pieces, StrokePieces):
        raise TypeError(f"pieces must be a StrokePieces, got {type(pieces).__name__}")
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    prims = []
    for k, piece in enumerate(pieces.pieces):
        last_hook = pieces.hook and k == len(pieces.pieces) - 1
        if last_hook and getattr(library, "hook_", None) is not None:
            prims.append(library.primitive_for(HOOK))
        else:
            prims.append(_piece_primitive(piece, library))
    W = np.vstack([p[0] for p in pieces.pieces] + [pieces.pieces[-1][-1]])
    chords = np.linalg.norm(np.diff(W, axis=0), axis=1)
    T = np.array([p.t[-1] * np.sqrt(max(c, 1e-9) / p.chord) for p, c in zip(prims, chords)])
    return prims, W, np.maximum(T, 4.0 * dt)


def compose_character(char: str, library: StrokeLibrary,
                      medians: Sequence[np.ndarray] | None = None, *, compound: bool = True,
                      overlap: float = 0.6) -> GeneratedCharacter:
    """Write ``char`` with the library's primitives, one per stroke of its medians.

    Parameters
    ----------
    char : str
    library : StrokeLibrary
        Fitted.
    medians : sequence of array_like, optional
        The character's medians (default: from ``data/hanzi``).
    compound : bool, default True
        Write strokes with corners as chains of primitives
        (:func:`compose_stroke`). ``False`` writes every stroke with the one
        primitive of its type, generalised to the stroke's start and goal.
    overlap : float, default 0.6
        Overlap of the pieces of a compound stroke (see
        :func:`lfdtext.writing.compound.sequence_dmps`).

    Raises
    ------
    ValueError
        If ``char`` has no stroke data.
    TypeError
        If ``compound`` is not a bool.

    Notes
    -----
    A stroke written with one primitive is moved onto its start and goal by
    the similarity of equation :math:numref:`eq-write-similarity`; a compound stroke is cut
    at the corners of equation :math:numref:`eq-compound-turn` and its pieces are joined by
    equation :math:numref:`eq-compound-join`; book: chapter
    :doc:`Writing new characters </notebooks/writing_new_characters>`.
    """
    if not isinstance(compound, (bool, np.bool_)):
        raise TypeError(f"compound must be True or False, got {compound!r}")
    ref = load_hanzi_medians(char) if medians is None else [np.asarray(m, float) for m in medians]
    strokes, kinds, pieces = [], [], []
    for m in ref:
        if compound:
            points, used = compose_stroke(m, library, overlap=overlap)
            strokes.append(points)
            kinds.append("+".join(used))
            pieces.append(used)
        else:
            prim = library.primitive_for(classify_stroke(m))
            strokes.append(prim.generate(m[0], m[-1]))
            kinds.append(prim.kind)
    return GeneratedCharacter(char, strokes, kinds, ref, "types", pieces if compound else None)


def component_parts(char: str, parts: Sequence | None = None) -> Sequence:
    """``parts`` if given, else the component reuse :data:`COMPONENT_REUSE` defines for ``char``.

    Raises
    ------
    ValueError
        If ``parts`` is None and no reuse is defined for ``char``.
    """
    if parts is not None:
        return parts
    if char not in COMPONENT_REUSE:
        raise ValueError(f"char: no component reuse is defined for {char!r} "
                         f"(known: {sorted(COMPONENT_REUSE)}); pass parts")
    return COMPONENT_REUSE[char]


def compose_from_parts(char: str, taught: dict[str, Sequence[np.ndarray]],
                       parts: Sequence[tuple[str, Sequence[int], Sequence[int]]] | None = None,
                       *, n_basis: int = 40) -> GeneratedCharacter:
    """Write ``char`` from components of taught characters.

    Each source component is mapped onto the bounding box of the target
    component (from the target's medians) by a per-axis scaling and a shift;
    every source stroke is generalised there by a DMP fitted to it (new start
    and goal, forcing term scaled by the same factors).

    Parameters
    ----------
    char : str
    taught : dict of str -> list of ndarray
        The taught (segmented) strokes of each source character, glyph units.
    parts : sequence of (source char, source strokes, target strokes), optional
        Default :data:`COMPONENT_REUSE` ``[char]``.
    """
    ref = load_hanzi_medians(char)
    parts = component_parts(char, parts)
    if not isinstance(taught, dict):
        raise TypeError(f"taught must be a dict of character -> strokes, got {type(taught).__name__}")
    strokes: list = [None] * len(ref)
    for src, s_idx, t_idx in parts:
        if src not in taught:
            raise ValueError(f"taught has no strokes of {src!r}")
        if len(s_idx) != len(t_idx):
            raise ValueError(f"parts: {src!r} gives {len(s_idx)} strokes for {len(t_idx)} targets")
        if max(s_idx) >= len(taught[src]) or max(t_idx) >= len(ref):
            raise ValueError(f"parts: stroke index out of range for {src!r} or {char!r}")
        S = [check_array(taught[src][i], f"taught[{src!r}][{i}]", ndim=2, n_columns=2, min_rows=2)
             for i in s_idx]
        Tm = [ref[i] for i in t_idx]
        s_lo, s_hi = np.min(np.vstack(S), 0), np.max(np.vstack(S), 0)
        t_lo, t_hi = np.min(np.vstack(Tm), 0), np.max(np.vstack(Tm), 0)
        a = (t_hi - t_lo) / np.maximum(s_hi - s_lo, 1e-9)
        for P, ti in zip(S, t_idx):
            t = np.linspace(0.0, 1.0, len(P))
            dmp = DMP(n_basis, scaling="none").fit(t, P)
            strokes[ti] = dmp.rollout(start=(P[0] - s_lo) * a + t_lo,
                                      goal=(P[-1] - s_lo) * a + t_lo, scale=a)[1]
    missing = [i for i, s in enumerate(strokes) if s is None]
    if missing:
        raise ValueError(f"parts leave strokes {missing} of {char!r} unwritten")
    return GeneratedCharacter(char, strokes, ["part"] * len(ref), ref, "parts")


def _point_to_polyline(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Distance of each point of P to the polyline Q, both (n, 2); (len(P),).

    The x and y offsets to every segment are kept as two (len(P), len(Q) - 1)
    arrays and the square root is taken once per point, after the minimum
    (7 times faster than offsets of shape (len(P), len(Q) - 1, 2) and their norm).
    """
    a, ab = Q[:-1], np.diff(Q, axis=0)
    L2 = np.maximum(ab[:, 0] ** 2 + ab[:, 1] ** 2, 1e-300)
    px = P[:, 0, None] - a[None, :, 0]
    py = P[:, 1, None] - a[None, :, 1]
    u = np.clip((px * ab[:, 0] + py * ab[:, 1]) / L2, 0.0, 1.0)
    px -= u * ab[:, 0]
    py -= u * ab[:, 1]
    return np.sqrt(np.min(px * px + py * py, axis=1))


def stroke_distance(generated: np.ndarray, reference: np.ndarray, *, box: float = 1024.0,
                    n: int = 100) -> tuple[float, float]:
    """Mean and maximum distance between two strokes, in % of the character box.

    Both strokes are resampled to ``n`` points along their length; each point
    is measured to the other polyline, in both directions (the maximum is the
    Hausdorff distance).

    Notes
    -----
    Implements the book's stroke distances (the paper reports none); book:
    chapter :doc:`Writing new characters </notebooks/writing_new_characters>`, equation
    :math:numref:`eq-write-distance`.
    """
    G = resample_arclength(check_array(generated, "generated", ndim=2, n_columns=2), n)
    R = resample_arclength(check_array(reference, "reference", ndim=2, n_columns=2), n)
    d = np.concatenate([_point_to_polyline(G, R), _point_to_polyline(R, G)])
    return float(100.0 * d.mean() / box), float(100.0 * d.max() / box)


def character_distance(gen: GeneratedCharacter) -> tuple[float, float]:
    """Mean (over strokes) of the mean distance and maximum of the maximum distance, in %."""
    d = np.array([stroke_distance(g, r) for g, r in zip(gen.strokes, gen.reference)])
    return float(d[:, 0].mean()), float(d[:, 1].max())
