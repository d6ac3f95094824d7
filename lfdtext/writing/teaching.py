"""Choosing what to teach: a measured teaching set beyond the poem.

The poem's first half shows the robot ten characters. Which further
characters should a teacher demonstrate so that every kind of stroke of the
3,500 most common characters has been seen at least once? This module
answers with a greedy set cover (Chvátal 1979 [1]_):

* every stroke of a character gets a *context*: its type from the geometric
  classifier :func:`~lfdtext.writing.strokes.classify_stroke`, a rough size
  (the start-to-end chord as a share of the box) and a rough direction of that
  chord (:func:`stroke_context`). A character is the set of its strokes'
  contexts;
* the universe is the set of contexts that occur in the common characters,
  each weighted by how often it is written (the character frequencies of
  ``data/charfreq``, :func:`load_char_frequencies`);
* :func:`greedy_set_cover` repeatedly picks the character that covers the
  most not-yet-covered contexts per stroke it costs to demonstrate
  (:func:`choose_teaching_set`).

Why contexts and not the nine types alone: the taught half of the poem already
holds all nine types, so a cover over types adds nothing. The library learns a
type's shape from repeats normalised to a unit chord and writes a target
stroke by turning and stretching that shape onto the target's chord
(book: chapter :doc:`Writing new characters </notebooks/writing_new_characters>`, eq.
:math:numref:`eq-write-similarity`). How a
stroke bends relative to its chord changes with its size and direction (a
short left-falling stroke is nearly straight, a long one curves; a
horizontal stroke that rises is drawn differently from a level one), so
demonstrations that span the sizes and directions the library will be asked
to write let it interpolate between examples instead of extrapolating from
the poem's few.

:func:`teaching_sessions` synthesises the sessions of a teaching set, page by
page, as the poem's is synthesised (:func:`~lfdtext.writing.demonstrations.synthesize_session`),
and :func:`learn_teaching_library` segments them and fits the
:class:`~lfdtext.writing.strokes.StrokeLibrary`.

References
----------
.. [1] V. Chvátal, "A greedy heuristic for the set-covering problem",
   *Mathematics of Operations Research* 4(3), 233-235, 1979.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Hashable, Iterable, Mapping, Sequence, TypeVar

import numpy as np

from lfdtext.datasets import POEM_TAUGHT, data_path, hanzi_archive
from lfdtext.validation import check_array, check_float, check_int
from lfdtext.writing.compound import HOOK, split_stroke
from lfdtext.writing.demonstrations import TeachingSession, synthesize_session
from lfdtext.writing.playback import TaughtStrokes, learn_from_session
from lfdtext.writing.strokes import StrokeLibrary, classify_stroke

__all__ = [
    "BOX",
    "LENGTH_EDGES",
    "N_DIRECTIONS",
    "TEACHING_SETS",
    "TeachingSet",
    "load_char_frequencies",
    "medians_of",
    "stroke_kinds",
    "stroke_context",
    "stroke_contexts",
    "greedy_set_cover",
    "choose_teaching_set",
    "teaching_sessions",
    "learn_teaching_library",
    "teaching_library",
]

#: Side of the character box in glyph units (Make Me a Hanzi).
BOX = 1024.0
#: Edges of the size bins: chord length as a share of the box (short, medium, long).
LENGTH_EDGES = (0.2, 0.45)
#: Number of direction sectors of the chord (45 degrees each, centred on the axes).
N_DIRECTIONS = 8
#: Names of the stroke libraries :func:`teaching_library` can learn.
TEACHING_SETS = ("poem", "extended")


def load_char_frequencies(n: int | None = None) -> tuple[str, np.ndarray]:
    """Characters of ``data/hanzi`` by decreasing frequency, and their counts.

    The counts are derived from the word counts of jieba 0.42.1's lexicon (MIT
    licence); ``data/charfreq/README.md`` gives the derivation.

    Parameters
    ----------
    n : int, optional
        Keep the ``n`` most frequent (default: all 7,884 listed).

    Returns
    -------
    chars : str
        The characters, most frequent first.
    counts : ndarray of int64, shape (len(chars),)

    Raises
    ------
    ValueError
        If ``n`` is not a positive integer.
    """
    if n is not None:
        n = check_int(n, "n", minimum=1)
    path = data_path("charfreq/char_freq.tsv")
    with open(path, encoding="utf-8") as fh:
        rows = [line.rstrip("\n").split("\t") for line in fh.readlines()[1:]]
    rows = rows if n is None else rows[:n]
    return "".join(r[1] for r in rows), np.array([int(r[2]) for r in rows], dtype=np.int64)


def medians_of(chars: Iterable[str]) -> dict[str, list[np.ndarray]]:
    """Stroke medians of many characters, read from ``data/hanzi/medians.npz`` in one pass.

    Same values as :func:`lfdtext.datasets.load_hanzi_medians` character by
    character, without reopening the archive for each.

    Raises
    ------
    ValueError
        If a character has no stroke data.
    """
    wanted = list(dict.fromkeys(chars))
    for c in wanted:
        if not isinstance(c, str) or len(c) != 1:
            raise ValueError(f"chars must hold single characters, got {c!r}")
    known, cs, ps, pts = hanzi_archive()
    idx = np.searchsorted(known, np.array(wanted, dtype=known.dtype)) if wanted else np.array([], int)
    out = {}
    for c, i in zip(wanted, idx):
        if i >= known.size or known[i] != c:
            raise ValueError(f"chars: {c!r} has no stroke data in data/hanzi/medians.npz")
        out[c] = [pts[ps[s]:ps[s + 1]].astype(float) for s in range(cs[i], cs[i + 1])]
    return out


def _medians(char: str, medians: Sequence[np.ndarray] | None) -> list[np.ndarray]:
    if medians is not None:
        return [check_array(m, f"medians[{i}]", ndim=2, n_columns=2, min_rows=2)
                for i, m in enumerate(medians)]
    if not isinstance(char, str) or len(char) != 1:
        raise ValueError(f"char must be a single character, got {char!r}")
    return medians_of(char)[char]


def stroke_kinds(char: str, medians: Sequence[np.ndarray] | None = None, *,
                 compound: bool = False) -> list[str]:
    """The type of each stroke of ``char``, in writing order.

    Each is one of :data:`~lfdtext.writing.strokes.STROKE_TYPES`, from
    :func:`~lfdtext.writing.strokes.classify_stroke` of its median; with
    ``compound`` a stroke with corners gets the types of its pieces
    (:func:`~lfdtext.writing.compound.split_stroke`, a final flick being
    :data:`~lfdtext.writing.compound.HOOK`) joined by ``"+"``, as
    :func:`~lfdtext.writing.composition.compose_character` names them
    (e.g. ``"horizontal+vertical+hook"``).

    Parameters
    ----------
    char : str
        A character with data in ``data/hanzi``.
    medians : sequence of array_like, optional
        Its medians, if already at hand (glyph units, y up).
    compound : bool, default False

    Raises
    ------
    ValueError
        If ``char`` has no stroke data, or a median is not an (n, 2) array of
        a stroke of non-zero length.
    TypeError
        If ``compound`` is not a bool.
    """
    if not isinstance(compound, bool):
        raise TypeError(f"compound must be True or False, got {compound!r}")
    ref = _medians(char, medians)
    if not compound:
        return [classify_stroke(m) for m in ref]
    out = []
    for m in ref:
        sp = split_stroke(m)
        if len(sp.pieces) == 1:
            out.append(classify_stroke(m))
            continue
        names = [classify_stroke(p) for p in sp.pieces]
        if sp.hook:
            names[-1] = HOOK
        out.append("+".join(names))
    return out


def stroke_context(points: np.ndarray) -> tuple[str, int, int]:
    """``(type, size bin, direction bin)`` of one stroke median.

    The size bin is 0, 1 or 2 as the start-to-end chord is shorter than 20 %,
    shorter than 45 % or at least 45 % of the box (:data:`LENGTH_EDGES`). The
    direction bin is the chord's direction in 45-degree sectors counted
    anticlockwise from the +x axis, sector 0 centred on it (0: right, 6: down,
    5: down-left, 7: down-right; the glyph frame has y up).

    Raises
    ------
    ValueError
        As :func:`~lfdtext.writing.strokes.classify_stroke`.
    """
    P = check_array(points, "points", ndim=2, n_columns=2, min_rows=2)
    kind = classify_stroke(P)
    chord = P[-1] - P[0]
    size = int(np.searchsorted(LENGTH_EDGES, float(np.hypot(*chord)) / BOX, side="right"))
    angle = float(np.degrees(np.arctan2(chord[1], chord[0])))
    sector = int(((angle + 180.0 / N_DIRECTIONS) % 360.0) // (360.0 / N_DIRECTIONS))
    return kind, size, sector % N_DIRECTIONS


def stroke_contexts(char: str, medians: Sequence[np.ndarray] | None = None
                    ) -> list[tuple[str, int, int]]:
    """:func:`stroke_context` of each stroke of ``char``, in writing order."""
    return [stroke_context(m) for m in _medians(char, medians)]


_Key = TypeVar("_Key", bound=Hashable)
_Element = TypeVar("_Element", bound=Hashable)


def greedy_set_cover(sets: Mapping[_Key, Iterable[_Element]],
                     universe: Iterable[_Element] | None = None, *,
                     costs: Mapping[_Key, float] | None = None,
                     weights: Mapping[_Element, float] | None = None,
                     covered: Iterable[_Element] = ()) -> list[_Key]:
    """Chvátal's greedy weighted set cover: the keys of ``sets`` chosen, in order.

    At each step the set with the most uncovered elements per unit of cost is
    taken; ties go to the set whose new elements weigh most, then to the set
    listed first in ``sets``. The total cost is at most H(d) times the
    optimum, d being the size of the largest set and H(d) = 1 + 1/2 + ... +
    1/d <= ln d + 1 ([1]_, Theorem).

    Parameters
    ----------
    sets : mapping of key -> iterable of elements
        The candidate sets; their order breaks the last ties.
    universe : iterable of elements, optional
        What must be covered (default: the union of ``sets``).
    costs : mapping of key -> float, optional
        Positive cost of each set (default 1 each).
    weights : mapping of element -> float, optional
        Non-negative weight of each element, for the ties (default 1 each).
    covered : iterable of elements, default ()
        Elements already covered (e.g. by what was taught before).

    Returns
    -------
    list
        Keys of the chosen sets, in the order chosen.

    Raises
    ------
    ValueError
        If some element of the universe is in no set (named), if a cost is
        not positive and finite or a weight negative or not finite, or if
        ``costs`` misses a key of ``sets``.
    TypeError
        If ``sets``, ``costs`` or ``weights`` is not a mapping.

    References
    ----------
    .. [1] V. Chvátal, "A greedy heuristic for the set-covering problem",
       *Mathematics of Operations Research* 4(3), 233-235, 1979.
    """
    if not isinstance(sets, Mapping):
        raise TypeError(f"sets must be a mapping of key -> elements, got {type(sets).__name__}")
    for name, m in (("costs", costs), ("weights", weights)):
        if m is not None and not isinstance(m, Mapping):
            raise TypeError(f"{name} must be a mapping, got {type(m).__name__}")
    keys = list(sets)
    members = [set(sets[k]) for k in keys]
    union = set().union(*members) if members else set()
    target = union if universe is None else set(universe)
    target -= set(covered)
    missing = target - union
    if missing:
        raise ValueError(f"universe: no set holds {sorted(missing, key=repr)[:10]}"
                         f"{' ...' if len(missing) > 10 else ''}")
    if not target:
        return []
    elements = sorted(target, key=repr)
    col = {e: j for j, e in enumerate(elements)}
    M = np.zeros((len(keys), len(elements)), dtype=bool)
    for i, s in enumerate(members):
        M[i, [col[e] for e in s if e in col]] = True
    if costs is None:
        c = np.ones(len(keys))
    else:
        absent = [k for k in keys if k not in costs]
        if absent:
            raise ValueError(f"costs must give every key of sets a cost; missing {absent[:10]}")
        c = np.array([float(costs[k]) for k in keys])
        if not (np.all(np.isfinite(c)) and np.all(c > 0)):
            raise ValueError("costs must be positive and finite")
    w = np.ones(len(elements)) if weights is None else np.array(
        [float(weights.get(e, 0.0)) for e in elements])
    if not (np.all(np.isfinite(w)) and np.all(w >= 0)):
        raise ValueError("weights must be non-negative and finite")
    open_ = np.ones(len(elements), dtype=bool)
    chosen: list[_Key] = []
    order = np.arange(len(keys))
    while open_.any():
        gain = M[:, open_].sum(axis=1)
        ratio = gain / c
        wgain = M[:, open_].astype(float) @ w[open_]
        # largest ratio, then largest weight gain, then first listed
        best = int(np.lexsort((order, -wgain, -ratio))[0])
        chosen.append(keys[best])
        open_ &= ~M[best]
    return chosen


@dataclass
class TeachingSet:
    """What :func:`choose_teaching_set` returns.

    Attributes
    ----------
    chars : str
        The characters to demonstrate: ``taught`` first, then ``added``.
    taught : str
        Characters counted as already demonstrated (the poem's first half by default).
    added : str
        The characters the greedy cover adds, in the order chosen.
    common : str
        The ``n_common`` most frequent characters the cover is for.
    elements : list
        The universe: stroke contexts (or types) to cover, most frequent first.
    share : dict
        Element -> its share of all strokes written in common text (each
        common character's strokes weighted by its frequency).
    covered_by : dict
        Element -> the characters of ``chars`` that hold it.
    covered_share : float
        Share of all strokes of common text whose element is covered by ``chars``.
    taught_share : float
        The same for ``taught`` alone.
    n_strokes : int
        Strokes of ``chars`` (one demonstration of each character).
    context : bool
        Whether elements are contexts or types.
    """

    chars: str
    taught: str
    added: str
    common: str
    elements: list
    share: dict
    covered_by: dict
    covered_share: float
    taught_share: float
    n_strokes: int
    context: bool


@lru_cache(maxsize=4)
def _data_elements(chars: str, context: bool, stamp: tuple) -> tuple[tuple, ...]:
    """Stroke elements of each of ``chars`` from the shipped medians, memoised per process.

    ``stamp`` is the medians file's (size, modification time), so a changed
    file is never answered from the memo.
    """
    med = medians_of(chars)
    if context:
        return tuple(tuple(stroke_contexts(c, med[c])) for c in chars)
    return tuple(tuple(stroke_kinds(c, med[c])) for c in chars)


def choose_teaching_set(n_common: int = 3500, *, taught: str = POEM_TAUGHT, context: bool = True,
                        min_share: float = 1e-4, cost: str = "strokes") -> TeachingSet:
    """The characters to demonstrate so that the common characters' strokes are all covered.

    Parameters
    ----------
    n_common : int, default 3500
        Cover the stroke elements of this many most frequent characters
        (:func:`load_char_frequencies`); candidates are drawn from them too.
    taught : str, default the poem's first half
        Characters already demonstrated: their elements count as covered and
        they head :attr:`TeachingSet.chars`. ``""`` starts from nothing.
    context : bool, default True
        Cover stroke contexts (:func:`stroke_context`: type x size x
        direction); False covers the nine types only.
    min_share : float, default 1e-4
        Leave out of the universe elements that make up less than this share
        of the strokes written in common text (0 keeps every element, down to
        a single stroke of a rare character).
    cost : {"strokes", "unit"}, default "strokes"
        Cost of demonstrating a character: its number of strokes (the time
        it takes), or 1 per character.

    Returns
    -------
    TeachingSet

    Raises
    ------
    ValueError
        If ``n_common`` is not a positive integer (at most the number of
        listed characters), ``min_share`` is not in [0, 1), ``cost`` is
        unknown, or ``taught`` has characters without data.
    TypeError
        If ``taught`` is not a string or ``context`` not a bool.

    Notes
    -----
    The greedy rule is :func:`greedy_set_cover` with the characters in order
    of frequency (so ties go to the more frequent character) and the
    elements weighted by their frequency share (so among characters that
    cover equally many new elements per stroke, the one covering the more
    often written ones wins).
    """
    n_all = load_char_frequencies()[0]
    n_common = check_int(n_common, "n_common", minimum=1, maximum=len(n_all))
    min_share = check_float(min_share, "min_share", minimum=0.0, maximum=1.0)
    if min_share >= 1.0:
        raise ValueError(f"min_share must be < 1, got {min_share}")
    if cost not in ("strokes", "unit"):
        raise ValueError(f"cost must be 'strokes' or 'unit', got {cost!r}")
    if not isinstance(taught, str):
        raise TypeError(f"taught must be a string of characters, got {type(taught).__name__}")
    if not isinstance(context, bool):
        raise TypeError(f"context must be a bool, got {type(context).__name__}")
    common, counts = load_char_frequencies(n_common)
    taught = "".join(dict.fromkeys(taught))
    med = medians_of(common + taught)

    chars = "".join(dict.fromkeys(common + taught))
    stat = data_path("hanzi/medians.npz").stat()
    elems = dict(zip(chars, map(list, _data_elements(chars, context, (stat.st_size, stat.st_mtime_ns)))))
    mass: dict = {}
    for c, f in zip(common, counts / counts.sum()):
        for e in elems[c]:
            mass[e] = mass.get(e, 0.0) + float(f)
    total = sum(mass.values())
    share = {e: m / total for e, m in sorted(mass.items(), key=lambda kv: (-kv[1], repr(kv[0])))}
    universe = [e for e, s in share.items() if s >= min_share]
    pre = set().union(*(set(elems[c]) for c in taught)) if taught else set()
    candidates = {c: set(elems[c]) for c in common if c not in taught}
    costs = {c: float(len(med[c])) if cost == "strokes" else 1.0 for c in candidates}
    added = "".join(greedy_set_cover(candidates, universe, costs=costs, weights=share,
                                     covered=pre))
    chars = taught + added
    have = set().union(*(set(elems[c]) for c in chars)) if chars else set()
    covered_by = {e: "".join(c for c in chars if e in elems[c]) for e in universe}
    return TeachingSet(
        chars=chars, taught=taught, added=added, common=common, elements=universe, share=share,
        covered_by=covered_by, covered_share=float(sum(s for e, s in share.items() if e in have)),
        taught_share=float(sum(s for e, s in share.items() if e in pre)),
        n_strokes=int(sum(len(med[c]) for c in chars)), context=context)


def teaching_sessions(chars: str, *, per_page: int = 10, repeats: int = 2, robot: bool = True,
                      random_state: int = 0) -> list[TeachingSession]:
    """Synthesise the teaching of ``chars``, one session per page of ``per_page`` characters.

    Each page is laid out and recorded as the poem's half is (rows of five
    characters on the pad, the whole page written ``repeats`` times,
    :func:`~lfdtext.writing.demonstrations.synthesize_session`); page ``p``
    is seeded with ``random_state + p``.

    Raises
    ------
    ValueError
        If ``chars`` is empty or has characters without data, or an integer
        argument is out of range.
    """
    if not isinstance(chars, str) or not chars:
        raise ValueError(f"chars must be a non-empty string of characters, got {chars!r}")
    per_page = check_int(per_page, "per_page", minimum=1)
    repeats = check_int(repeats, "repeats", minimum=1)
    seed = check_int(random_state, "random_state", minimum=0)
    medians_of(chars)  # a clear error before any synthesis
    return [synthesize_session(chars[a:a + per_page], repeats=repeats, robot=robot,
                               random_state=seed + p)
            for p, a in enumerate(range(0, len(chars), per_page))]


def learn_teaching_library(chars: str | TeachingSet, *, n_components: int = 20, repeats: int = 2,
                           per_page: int = 10, robot: bool = True, random_state: int = 0,
                           poem_session: TeachingSession | None = None
                           ) -> tuple[StrokeLibrary, TaughtStrokes]:
    """Teach ``chars`` (synthesised sessions), segment them and fit the stroke library.

    Parameters
    ----------
    chars : str or TeachingSet
        The characters to demonstrate (a :class:`TeachingSet` gives its ``chars``).
    n_components, random_state : int
        Of the :class:`~lfdtext.writing.strokes.StrokeLibrary` (and the sessions' seeds).
    repeats, per_page, robot :
        Of :func:`teaching_sessions`.
    poem_session : TeachingSession, optional
        An already recorded session of the first characters of ``chars``
        (e.g. the poem's half): used for them instead of synthesising them again.

    Returns
    -------
    library : StrokeLibrary
    taught : TaughtStrokes
        All segmented strokes, pooled over the pages.

    Raises
    ------
    ValueError
        If a page is segmented into another number of strokes than it has,
        or as :func:`teaching_sessions`.
    """
    if isinstance(chars, TeachingSet):
        chars = chars.chars
    if not isinstance(chars, str) or not chars:
        raise ValueError(f"chars must be a non-empty string or a TeachingSet, got {chars!r}")
    sessions = []
    rest = chars
    if poem_session is not None:
        if not isinstance(poem_session, TeachingSession):
            raise TypeError("poem_session must be a TeachingSession, got "
                            f"{type(poem_session).__name__}")
        if not chars.startswith(poem_session.text):
            raise ValueError(f"poem_session writes {poem_session.text!r}, which does not start "
                             f"chars {chars[:20]!r}")
        sessions.append(poem_session)
        rest = chars[len(poem_session.text):]
    if rest:
        sessions += teaching_sessions(rest, per_page=per_page, repeats=repeats, robot=robot,
                                      random_state=random_state + 1)
    parts = [learn_from_session(s) for s in sessions]
    pooled = TaughtStrokes(*[sum((getattr(p, f) for p in parts), []) for f in
                             ("segments", "strokes", "chars", "numbers", "kinds", "durations")])
    lib = StrokeLibrary(n_components, random_state=random_state).fit(
        pooled.strokes, pooled.kinds, pooled.durations)
    return lib, pooled


def teaching_library(teach: str = "extended", *, n_components: int = 20, repeats: int = 2,
                     random_state: int = 0, n_common: int = 3500, min_share: float = 1e-4
                     ) -> tuple[StrokeLibrary, TaughtStrokes]:
    """The stroke library learned from a named teaching set.

    ``"poem"`` is the poem's first half alone
    (:func:`~lfdtext.writing.playback.default_library`); ``"extended"`` adds
    the characters of :func:`choose_teaching_set` ``(n_common, min_share=min_share)``.

    Raises
    ------
    ValueError
        If ``teach`` is not one of :data:`TEACHING_SETS`.
    """
    if teach not in TEACHING_SETS:
        raise ValueError(f"teach must be one of {TEACHING_SETS}, got {teach!r}")
    poem = synthesize_session(POEM_TAUGHT, repeats=repeats, random_state=random_state)
    if teach == "poem":
        chars = POEM_TAUGHT
    else:
        chars = choose_teaching_set(n_common, min_share=min_share).chars
    return learn_teaching_library(chars, n_components=n_components, repeats=repeats,
                                  random_state=random_state, poem_session=poem)

