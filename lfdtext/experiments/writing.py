"""The writing experiment (Li, Yang & Giannetti 2019), end to end.

1. Synthesise the teaching session of the poem's first half (the iiwa guided
   over the pad, encoders recorded) and segment it by the pen lifts.
2. Check the segmentation on all 20 characters of the poem.
3. Learn the stroke library (DTW + time-driven GMR per type, then DMPs) and
   measure how the number of Gaussians changes the generalised strokes.
4. Write the second half from the library (and 台 from taught components) and
   measure each stroke's distance to the reference median, in % of the box.
5. Choose a teaching set that covers the stroke contexts of the 3,500 most
   common characters (greedy set cover), teach it on top of the poem and
   measure both libraries on characters drawn at random from all 9,574
   (:func:`compute_teaching`).
6. Compare how every writer moves the poem's untaught second half (speed
   profile, dimensionless jerk) with demonstrations of it
   (:func:`compute_kinematics`).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Sequence, TypedDict

import numpy as np
from tqdm import tqdm

from lfdtext.datasets import POEM_GENERATED, POEM_TAUGHT, hanzi_archive
from lfdtext.experiments import (Result, Table, check_scale, mean_interval, register,
                                 use_cjk_font)
from lfdtext.experiments._figures import pyplot
from lfdtext.align import resample_arclength
from lfdtext.planar import min_jerk
from lfdtext.validation import check_float
from lfdtext.writing import (STROKE_TYPES, StrokeLibrary, boundary_errors, character_distance,
                             compose_character, compose_from_parts, learn_from_session,
                             segment_strokes, stroke_distance, synthesize_session)
from lfdtext.writing.composition import GeneratedCharacter, split_for_writing
from lfdtext.writing.compound import HOOK
from lfdtext.writing.playback import TaughtStrokes
from lfdtext.writing.strokes import stroke_bend
from lfdtext.writing.kinematics import log_dimensionless_jerk, profile_distance, speed_profile
from lfdtext.writing.teaching import (TeachingSet, choose_teaching_set, learn_teaching_library,
                                      medians_of)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from lfdtext.writing.demonstrations import TeachingSession

__all__ = ["SETTINGS", "LIBRARY_VARIANTS", "BASELINE", "QUALITY_WRITERS", "WritingData",
           "TeachingData", "QualityRow", "WorstRow", "run", "compute", "compute_teaching",
           "quality_over_characters", "corner_skeleton", "skeleton_character", "quality_rows",
           "tables", "figures", "characters_figure", "quality_figure", "worst_figure",
           "segmentation_accuracy", "timed_skeleton", "choose_jerk_smoothing", "KinematicsRow",
           "KinematicsData", "compute_kinematics", "KINEMATICS_SEED", "SMOOTHING_SEED",
           "SMOOTHING_GRID"]

class WritingSettings(TypedDict):
    """One scale's settings of the Part IV experiments (:data:`SETTINGS`)."""

    repeats: int
    components: tuple[int, ...]
    check_repeats: int
    quality_chars: int
    quality_seed: int
    n_common: int
    min_share: float
    n_worst: int


SETTINGS: dict[str, WritingSettings] = {
    "default": {"repeats": 2, "components": (1, 3, 8, 20), "check_repeats": 1,
                "quality_chars": 200, "quality_seed": 0, "n_common": 3500, "min_share": 1e-4,
                "n_worst": 20},
    "full": {"repeats": 3, "components": (1, 3, 5, 8, 12, 20, 30), "check_repeats": 3,
             "quality_chars": 1000, "quality_seed": 0, "n_common": 3500, "min_share": 1e-4,
             "n_worst": 20},
}

#: The libraries measured over all characters: name -> (teaching set, compound strokes).
LIBRARY_VARIANTS = {
    "poem, one primitive per stroke": ("poem", False),
    "poem": ("poem", True),
    "extended": ("extended", True),
}
#: The writer without learned primitives given what the compound writers take from the
#: target median: each stroke's corners and the bend of every piece between them.
BASELINE = "corners and bends, no primitives"
#: Every writer measured over all characters, in the order of the tables.
QUALITY_WRITERS = (*LIBRARY_VARIANTS, BASELINE)


def corner_skeleton(median: Any, n: int = 40) -> np.ndarray:
    """A stroke drawn from its median's corners and bends alone, without any primitive.

    The median is cut as the compound writer cuts it
    (:func:`lfdtext.writing.composition.split_for_writing`); every piece is
    replaced by its chord bent by a half sine to the piece's own bend
    (:func:`lfdtext.writing.strokes.stroke_bend`), ``p(u) = w_i + u c +
    beta |c| sin(pi u) n`` with ``c`` the chord, ``n`` its unit normal to the
    left and ``u`` in [0, 1] (the bend of equation :math:numref:`eq-write-bend`
    applied to a straight line). The pieces share their corners.

    Parameters
    ----------
    median : array_like of shape (m, 2)
    n : int, default 40
        Points per piece.

    Returns
    -------
    ndarray of shape (n_pieces * (n - 1) + 1, 2)
    """
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 2:
        raise ValueError(f"n must be an int >= 2, got {n!r}")
    u = np.linspace(0.0, 1.0, n)
    out: list[np.ndarray] = []
    for piece in split_for_writing(median).pieces:
        path = _bent_chord(piece, u)
        out.append(path if not out else path[1:])
    return np.vstack(out)


def _bent_chord(piece: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``p(u) = w + u c + beta |c| sin(pi u) n`` of :func:`corner_skeleton` for one piece."""
    c = piece[-1] - piece[0]
    length = float(np.hypot(*c))
    beta = stroke_bend(piece) if length > 0.0 else 0.0
    normal = np.array([-c[1], c[0]]) / length if length > 0.0 else np.zeros(2)
    w = u[:, None]
    return piece[0] + w * c + beta * length * np.sin(np.pi * w) * normal


def timed_skeleton(median: Any, *, dt: float = 0.005, box: float = 1024.0) -> np.ndarray:
    """:func:`corner_skeleton` with a time law: each piece by minimum jerk, at rest on the corners.

    Every piece's bent chord is run through from rest at its start corner to
    rest at its end corner with the minimum-jerk profile along its length
    (Flash & Hogan 1985), as a robot follows waypoints without a learned
    primitive, in ``sqrt(c / box)`` seconds for a chord ``c`` (longer pieces
    faster, as the compound writer's,
    :func:`lfdtext.writing.composition.piece_primitives`).

    Parameters
    ----------
    median : array_like of shape (m, 2)
    dt : float, default 0.005
        Sampling period (s), the compound writer's.
    box : float, default 1024
        Side of the character box (glyph units).

    Returns
    -------
    ndarray of shape (N, 2)
        Positions at equal time steps ``dt``.

    References
    ----------
    Flash, T. and Hogan, N. (1985). The coordination of arm movements: an
    experimentally confirmed mathematical model. *Journal of Neuroscience*
    5(7), 1688-1703.
    """
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    box = check_float(box, "box", minimum=0.0, strict_minimum=True)
    u = np.linspace(0.0, 1.0, 200)
    out: list[np.ndarray] = []
    for piece in split_for_writing(median).pieces:
        chord = float(np.hypot(*(piece[-1] - piece[0])))
        n = max(int(round(np.sqrt(chord / box) / dt)), 5) + 1
        path = resample_arclength(_bent_chord(piece, u), progress=min_jerk(np.linspace(0, 1, n)))
        out.append(path if not out else path[1:])
    return np.vstack(out)


def skeleton_character(char: str, medians: list[np.ndarray]) -> GeneratedCharacter:
    """``char`` with every stroke a :func:`corner_skeleton` of its median."""
    strokes = [corner_skeleton(m) for m in medians]
    return GeneratedCharacter(char, strokes, ["skeleton"] * len(strokes),
                              [np.asarray(m, float) for m in medians], "types")


#: Seed of the demonstrations of the poem's second half the writers' kinematics are compared
#: with (the teaching session has seed 0, the segmentation check seeds from 100).
KINEMATICS_SEED = 200
#: Seed of the recordings of the taught half on which the jerk's smoothing is chosen
#: (:func:`choose_jerk_smoothing`); the chapter reports nothing else of them.
SMOOTHING_SEED = 300
#: Smoothings tried by :func:`choose_jerk_smoothing`, smallest first (fractions of the
#: movement's duration, :func:`lfdtext.writing.kinematics.log_dimensionless_jerk`).
SMOOTHING_GRID = (0.0, 0.005, 0.01, 0.015, 0.02, 0.03, 0.04)


def _recorded_strokes(session: "TeachingSession") -> list[np.ndarray]:
    """The designed pen path of every stroke of ``session`` (before the sensors' noise)."""
    truth = session.truth
    return [truth.uv[truth.label == k] for k in range(len(session.stroke_char))]


def choose_jerk_smoothing(grid: Sequence[float] = SMOOTHING_GRID, *, tolerance: float = 0.1,
                          random_state: int = SMOOTHING_SEED) -> tuple[float, tuple[float, ...]]:
    """The least smoothing of the jerk at which a recording's value does not depend on its rate.

    The taught half of the poem is synthesised once at 100 Hz and once at 400
    Hz (the same movements, ``random_state``); for each smoothing of ``grid``
    every stroke's :func:`~lfdtext.writing.kinematics.log_dimensionless_jerk`
    (equation :math:numref:`eq-write-jerk` of the book) is computed at both rates. The spread of a smoothing is the larger
    magnitude of the 10th and the 90th percentile, over the strokes, of the
    change from 100 to 400 Hz; the first smoothing whose spread is below
    ``tolerance`` is chosen. With the defaults the spreads are 4.6, 1.9,
    0.52, 0.42, 0.23, 0.039 and 0.026 over :data:`SMOOTHING_GRID`, so 0.03 (3 %
    of the movement) is chosen; ``tolerance=0.1`` is well below the
    differences of 0.66 to 0.76 between the library writers' and the
    baseline's jerk that the chapter reads.

    Returns
    -------
    smoothing : float
        The chosen one (the last of ``grid`` if none qualifies).
    spread : tuple of float
        The spread of every smoothing of ``grid``.
    """
    tolerance = check_float(tolerance, "tolerance", minimum=0.0, strict_minimum=True)
    rec = {rate: _recorded_strokes(synthesize_session(POEM_TAUGHT, robot=False, rate=rate,
                                                      random_state=random_state))
           for rate in (100.0, 400.0)}
    spread = []
    for sm in grid:
        change = [log_dimensionless_jerk(b, smoothing=sm) - log_dimensionless_jerk(a, smoothing=sm)
                  for a, b in zip(rec[100.0], rec[400.0])]
        spread.append(float(np.max(np.abs(np.percentile(change, [10, 90])))))
    ok = [sm for sm, sp in zip(grid, spread) if sp < tolerance]
    return (float(ok[0]) if ok else float(grid[-1])), tuple(spread)


@dataclass(frozen=True)
class KinematicsRow:
    """One stroke of the poem's second half as one writer moves it.

    Attributes
    ----------
    writer : str
        One of :data:`QUALITY_WRITERS`.
    char : str
    stroke : int
        Its number in the character, from 1.
    pieces : int
        Pieces the compound writers cut it into (1: no corner).
    profile : float
        RMS difference of its speed profile from the demonstrations'
        (:func:`~lfdtext.writing.kinematics.profile_distance`, in peak
        speeds), averaged over the demonstrations.
    jerk : float
        Its log dimensionless jerk
        (:func:`~lfdtext.writing.kinematics.log_dimensionless_jerk`).
    demo_jerk : float
        The demonstrations' log dimensionless jerk, averaged.
    """

    writer: str
    char: str
    stroke: int
    pieces: int
    profile: float
    jerk: float
    demo_jerk: float


@dataclass(frozen=True)
class KinematicsData:
    """What :func:`compute_kinematics` returns.

    Attributes
    ----------
    chars : str
        The characters measured (the poem's second half, untaught).
    repeats, seed : int
        Demonstrations of each character, and their seed.
    smoothing : float
        Of the jerk, from :func:`choose_jerk_smoothing`.
    smoothing_spread : tuple of float
        The spread of every smoothing of :data:`SMOOTHING_GRID`.
    rows : tuple of KinematicsRow
        Every stroke, writer by writer.
    profile, jerk_gap, jerk : dict of str -> ndarray of shape (len(chars),)
        Per writer, per character, the mean over its strokes of the speed
        profile's RMS difference, of the absolute difference of the log
        jerk from the demonstrations', and of the log jerk itself (``jerk``
        also has the key ``"demonstrations"``).
    """

    chars: str
    repeats: int
    seed: int
    smoothing: float
    smoothing_spread: tuple[float, ...]
    rows: tuple[KinematicsRow, ...]
    profile: dict[str, np.ndarray]
    jerk_gap: dict[str, np.ndarray]
    jerk: dict[str, np.ndarray]


def _kinematics_writers(data: "WritingData", extended: StrokeLibrary
                        ) -> dict[str, list[GeneratedCharacter]]:
    """The second half as written by every writer of :data:`QUALITY_WRITERS`."""
    med = medians_of(POEM_GENERATED)
    return {"poem, one primitive per stroke": [compose_character(c, data.library, med[c],
                                                                 compound=False)
                                               for c in POEM_GENERATED],
            "poem": list(data.generated),
            "extended": [compose_character(c, extended, med[c]) for c in POEM_GENERATED],
            BASELINE: [GeneratedCharacter(c, [timed_skeleton(m) for m in med[c]],
                                          ["skeleton"] * len(med[c]), list(med[c]))
                       for c in POEM_GENERATED]}


def compute_kinematics(data: "WritingData", extended: StrokeLibrary, *, repeats: int = 2,
                       random_state: int = KINEMATICS_SEED) -> KinematicsData:
    """How every writer moves the untaught second half, against its demonstrations.

    The second half of the poem is demonstrated ``repeats`` times
    (:func:`lfdtext.writing.synthesize_session`, without the robot, seed
    ``random_state``); the designed pen path of each stroke, before the
    sensors' noise, is the demonstration. Each writer's stroke (the library
    writers' DMP rollouts, the baseline's :func:`timed_skeleton`) is compared
    with the demonstrations of the same stroke by the RMS difference of the
    speed profiles and by its log dimensionless jerk, smoothed as
    :func:`choose_jerk_smoothing` chooses.
    """
    smoothing, spread = choose_jerk_smoothing()
    session = synthesize_session(POEM_GENERATED, robot=False, repeats=repeats,
                                 random_state=random_state)
    demos: dict[tuple[int, int], list[np.ndarray]] = {}
    for k, P in enumerate(_recorded_strokes(session)):
        demos.setdefault((int(session.stroke_char[k]), int(session.stroke_number[k])), []).append(P)
    demo_kin = {key: ([speed_profile(P) for P in Ps],
                      float(np.mean([log_dimensionless_jerk(P, smoothing=smoothing) for P in Ps])))
                for key, Ps in demos.items()}
    rows = []
    for name, gens in _kinematics_writers(data, extended).items():
        for i, g in enumerate(gens):
            for k, P in enumerate(g.strokes):
                profiles, demo_jerk = demo_kin[(i, k)]
                p = speed_profile(P)
                rows.append(KinematicsRow(
                    name, g.char, k + 1, len(split_for_writing(g.reference[k]).pieces),
                    float(np.mean([profile_distance(p, q) for q in profiles])),
                    log_dimensionless_jerk(P, smoothing=smoothing), demo_jerk))
    return KinematicsData(POEM_GENERATED, repeats, random_state, smoothing, spread, tuple(rows),
                          *_kinematics_per_character(rows))


def _kinematics_per_character(rows: Sequence[KinematicsRow]
                              ) -> tuple[dict[str, np.ndarray], ...]:
    """Per writer and character, the means over its strokes (see :class:`KinematicsData`)."""
    profile: dict[str, np.ndarray] = {}
    gap: dict[str, np.ndarray] = {}
    jerk: dict[str, np.ndarray] = {}
    for name in dict.fromkeys(r.writer for r in rows):
        mine = [r for r in rows if r.writer == name]
        per = [[r for r in mine if r.char == c] for c in POEM_GENERATED]
        profile[name] = np.array([np.mean([r.profile for r in rs]) for rs in per])
        gap[name] = np.array([np.mean([abs(r.jerk - r.demo_jerk) for r in rs]) for rs in per])
        jerk[name] = np.array([np.mean([r.jerk for r in rs]) for rs in per])
    first = [[r for r in rows if r.writer == rows[0].writer and r.char == c] for c in POEM_GENERATED]
    jerk["demonstrations"] = np.array([np.mean([r.demo_jerk for r in rs]) for rs in first])
    return profile, gap, jerk


def segmentation_accuracy(session: "TeachingSession", segments: Sequence[tuple[int, int]]
                          ) -> dict[str, Any]:
    """Compare detected strokes with the session's ground truth, stroke by stroke.

    Parameters
    ----------
    session : TeachingSession
        Its ``true_strokes`` are the pen-down intervals as written.
    segments : sequence of (int, int)
        Detected strokes, e.g. from :func:`lfdtext.writing.segment_strokes`.

    Returns
    -------
    dict
        ``true`` and ``found`` (stroke counts) and ``count_ok`` (they agree).
        If they agree, also, per stroke (arrays in writing order):
        ``start_err`` and ``stop_err``, the signed errors of
        :func:`lfdtext.writing.boundary_errors` in samples (detected minus
        true: a negative start is early, a negative stop loses pen-down
        samples); ``kept``, the fraction of the true stroke's samples inside
        the detected one; ``extra``, the number of detected samples outside
        the true stroke (before its contact or after its lift).
    """
    truth = np.asarray(session.true_strokes, dtype=np.int64).reshape(-1, 2)
    found = np.asarray(segments, dtype=np.int64).reshape(-1, 2)
    same = len(found) == len(truth)
    out: dict[str, Any] = {"true": len(truth), "found": len(found), "count_ok": same}
    if same:
        start_err, stop_err = boundary_errors(found, truth)
        overlap = np.maximum(np.minimum(found[:, 1], truth[:, 1]) - np.maximum(found[:, 0], truth[:, 0]), 0)
        out.update(start_err=start_err, stop_err=stop_err,
                   kept=overlap / np.maximum(truth[:, 1] - truth[:, 0], 1),
                   extra=(found[:, 1] - found[:, 0]) - overlap)
    return out


@dataclass(frozen=True)
class WritingData:
    """What :func:`compute` returns.

    Attributes
    ----------
    settings : dict
        ``SETTINGS[scale]``.
    session : TeachingSession
        The taught half of the poem, recorded on the robot.
    segments : list of (start, stop)
        Its strokes found by the difference method, each cut refined to the
        contact (:func:`lfdtext.writing.segment_strokes`).
    accuracy : dict
        :func:`segmentation_accuracy` of ``segments`` (signed errors in samples).
    segmentation_all : list of (character, strokes, runs correct, runs)
        The stroke count found on all 20 characters, without the robot.
    segmentation_all_correct : (int, int)
        Runs with the right count, and runs, over all 20 characters.
    taught : TaughtStrokes
        The strokes learned from the session.
    libraries : dict of int to StrokeLibrary
        One library per number of Gaussians K.
    component_scores : dict of int to (float, float, float)
        Per K: RMS of the horizontal primitive to its repeats' mean (unit
        size), mean and max distance of the generated strokes (% of the box),
        written with one primitive per stroke (``compound=False``).
    library : StrokeLibrary
        The library used for the second half (K = 20).
    generated : list of GeneratedCharacter
        The second half of the poem, from the library.
    parts : GeneratedCharacter
        台 composed from taught components.
    """

    settings: WritingSettings
    session: "TeachingSession"
    segments: list[tuple[int, int]]
    accuracy: dict[str, Any]
    segmentation_all: list[tuple[str, int, int, int]]
    segmentation_all_correct: tuple[int, int]
    taught: TaughtStrokes
    libraries: dict[int, StrokeLibrary]
    component_scores: dict[int, tuple[float, float, float]]
    library: StrokeLibrary
    generated: list[GeneratedCharacter]
    parts: GeneratedCharacter
    teaching: "TeachingData | None" = None


@dataclass(frozen=True)
class QualityRow:
    """One writer over the characters drawn (% of the box).

    Attributes
    ----------
    writer : str
        One of :data:`QUALITY_WRITERS`.
    mean_median, mean_p90, mean_p99 : float
        Median, 90th and 99th percentile over the characters of the mean
        distance of a character's strokes.
    worst_median, worst_p90, worst_p99 : float
        The same of the character's worst-stroke Hausdorff distance.
    within5, within10 : float
        Share (%) of the characters whose worst stroke is within 5 (10) % of the box.
    """

    writer: str
    mean_median: float
    mean_p90: float
    mean_p99: float
    worst_median: float
    worst_p90: float
    worst_p99: float
    within5: float
    within10: float


@dataclass(frozen=True)
class WorstRow:
    """One of the characters a writer draws worst.

    Attributes
    ----------
    writer : str
    rank : int
        1 for the worst.
    char : str
    worst : float
        Hausdorff distance of its worst stroke (% of the box).
    mean : float
        Mean distance of its strokes (% of the box).
    stroke : int
        Number (from 1) of its worst stroke.
    written_with : str
        The types that wrote that stroke, joined by ``"+"``.
    """

    writer: str
    rank: int
    char: str
    worst: float
    mean: float
    stroke: int
    written_with: str


def quality_rows(mean: dict[str, np.ndarray], worst: dict[str, np.ndarray]
                 ) -> tuple[QualityRow, ...]:
    """:class:`QualityRow` of every writer from its per-character distances."""
    rows = []
    for name in mean:
        m, w = mean[name], worst[name]
        pm, pw = np.percentile(m, [50, 90, 99]), np.percentile(w, [50, 90, 99])
        rows.append(QualityRow(writer=name, mean_median=float(pm[0]), mean_p90=float(pm[1]),
                               mean_p99=float(pm[2]), worst_median=float(pw[0]),
                               worst_p90=float(pw[1]), worst_p99=float(pw[2]),
                               within5=float(100.0 * np.mean(w <= 5.0)),
                               within10=float(100.0 * np.mean(w <= 10.0))))
    return tuple(rows)


def _worst_rows(worst_generated: dict[str, tuple[GeneratedCharacter, ...]]
                ) -> tuple[WorstRow, ...]:
    rows = []
    for name, gens in worst_generated.items():
        for r, g in enumerate(gens, start=1):
            d = np.array([stroke_distance(s, m) for s, m in zip(g.strokes, g.reference)])
            k = int(np.argmax(d[:, 1]))
            rows.append(WorstRow(name, r, g.char, float(d[:, 1].max()), float(d[:, 0].mean()),
                                 k + 1, g.kinds[k]))
    return tuple(rows)


@dataclass(frozen=True)
class TeachingData:
    """What :func:`compute_teaching` returns.

    Attributes
    ----------
    teaching_set : TeachingSet
        The poem's half plus the characters the greedy cover adds.
    library : StrokeLibrary
        Learned from the extended teaching (the poem's session plus one
        session per page of added characters).
    taught : TaughtStrokes
        All segmented strokes of the extended teaching.
    chars : str
        The characters drawn at random (seeded) from all of ``data/hanzi``.
    mean, worst : dict of str -> ndarray of shape (len(chars),)
        Per writer of :data:`QUALITY_WRITERS`: the mean distance of each
        character's strokes and its worst stroke's Hausdorff distance (% of
        the box, :func:`lfdtext.writing.character_distance`).
    worst_generated : dict of str -> tuple of GeneratedCharacter
        Per library variant, the ``n_worst`` characters with the largest
        worst-stroke distance, worst first.
    quality : tuple of QualityRow
        One per writer (:func:`quality_rows`).
    worst_rows : tuple of WorstRow
        The characters of ``worst_generated``, writer by writer, worst first.
    kinematics : KinematicsData
        How every writer moves the poem's second half against its
        demonstrations (:func:`compute_kinematics`).
    """

    teaching_set: TeachingSet
    library: StrokeLibrary
    taught: TaughtStrokes
    chars: str
    mean: dict[str, np.ndarray]
    worst: dict[str, np.ndarray]
    worst_generated: dict[str, tuple[GeneratedCharacter, ...]]
    quality: tuple[QualityRow, ...]
    worst_rows: tuple[WorstRow, ...]
    kinematics: KinematicsData

    def quality_of(self, writer: str) -> QualityRow:
        """The :class:`QualityRow` of ``writer``."""
        for row in self.quality:
            if row.writer == writer:
                return row
        raise KeyError(f"no writer {writer!r}; the writers are {QUALITY_WRITERS}")


@register("writing", "pen-lift segmentation, GMR/DMP stroke library and new characters (Li et al. 2019)")
def run(scale: str = "default", progress: bool = False, teaching: bool = True) -> Result:
    """Run the writing experiment at ``scale`` ("default" or "full").

    ``teaching=False`` leaves out step 5 (the extended teaching set and the
    quality over all characters), which the chapters before *Writing new
    characters* do not show.
    """
    data = compute(scale, progress, teaching=teaching)
    return Result(tables=tables(data), figures=figures(data), data=data)


def compute(scale: str = "default", progress: bool = False, teaching: bool = True) -> WritingData:
    """Teach, segment, learn the library and write the second half (the numbers behind :func:`tables`)."""
    if not isinstance(teaching, bool):
        raise TypeError(f"teaching must be True or False, got {teaching!r}")
    cfg = SETTINGS[check_scale(scale)]
    bar = tqdm(total=4, disable=not progress, desc="writing")

    # 1. teaching session and its segmentation
    session = synthesize_session(POEM_TAUGHT, repeats=cfg["repeats"], random_state=0)
    segs = segment_strokes(session.height)
    acc = segmentation_accuracy(session, segs)
    bar.update()

    # 2. segmentation on all 20 characters (without the robot, check_repeats noise seeds each)
    seg_all: list[tuple[str, int, int, int]] = []
    n_ok = n_all = 0
    for c in POEM_TAUGHT + POEM_GENERATED:
        oks = []
        for seed in range(cfg["check_repeats"]):
            s = synthesize_session(c, robot=False, random_state=100 + seed)
            a = segmentation_accuracy(s, segment_strokes(s.height))
            oks.append(a["count_ok"])
            n_ok += a["count_ok"]
            n_all += 1
        seg_all.append((c, len(s.true_strokes), int(sum(oks)), len(oks)))
    bar.update()

    # 3. stroke library and the number of Gaussians
    taught = learn_from_session(session)
    libs: dict[int, StrokeLibrary] = {}
    scores: dict[int, tuple[float, float, float]] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # EM convergence notes for the small K
        for K in cfg["components"]:
            lib = StrokeLibrary(K, random_state=0).fit(taught.strokes, taught.kinds, taught.durations)
            libs[K] = lib
            # the nine-type library on its own: one primitive per stroke, as in the paper
            gen = [compose_character(c, lib, compound=False) for c in POEM_GENERATED]
            d = np.array([character_distance(g) for g in gen])
            prim = lib.primitives_["horizontal"]
            scores[K] = (float(np.sqrt(np.mean(np.sum((prim.repeats.mean(0) - (prim.path / prim.chord)) ** 2, -1)))),
                         float(d[:, 0].mean()), float(d[:, 1].max()))
    lib = libs[20] if 20 in libs else libs[max(libs)]
    bar.update()

    # 4. composition of the second half
    generated = [compose_character(c, lib) for c in POEM_GENERATED]
    parts = compose_from_parts("台", taught.by_char())
    bar.update()
    bar.close()
    data = WritingData(settings=cfg, session=session, segments=segs, accuracy=acc,
                       segmentation_all=seg_all, segmentation_all_correct=(n_ok, n_all),
                       taught=taught, libraries=libs, component_scores=scores, library=lib,
                       generated=generated, parts=parts)
    if teaching:
        data = replace(data, teaching=compute_teaching(data, progress=progress))
    return data


def quality_over_characters(chars: str, libraries: dict, medians: dict | None = None,
                            progress: bool = False) -> tuple[dict, dict]:
    """Mean distance and worst-stroke Hausdorff distance of every character, per library.

    Parameters
    ----------
    chars : str
    libraries : dict of str -> (StrokeLibrary, bool)
        The library and whether it writes compound strokes
        (``compose_character(..., compound=)``).
    medians : dict, optional
        The characters' medians (default: read with
        :func:`lfdtext.writing.teaching.medians_of`).

    Returns
    -------
    mean, worst : dict of str -> ndarray of shape (len(chars),)
        In % of the box (:func:`lfdtext.writing.character_distance`).
    """
    med = medians_of(chars) if medians is None else medians
    mean, worst = {}, {}
    for name, (lib, compound) in libraries.items():
        d = np.array([character_distance(compose_character(c, lib, med[c], compound=compound))
                      for c in tqdm(chars, disable=not progress, desc=name, leave=False)])
        mean[name], worst[name] = d[:, 0], d[:, 1]
    return mean, worst


def compute_teaching(data: WritingData, progress: bool = False) -> TeachingData:
    """Step 5: the measured teaching set, its library, and both libraries over all characters.

    The extended library is learned from ``data.session`` (the poem's half,
    as recorded) plus one synthesised session per page of the characters the
    cover adds, with the same repeats. The characters are drawn without
    replacement from all of ``data/hanzi`` with the scale's seed.
    """
    cfg = data.settings
    ts = choose_teaching_set(cfg["n_common"], min_share=cfg["min_share"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # EM convergence notes
        ext, ext_taught = learn_teaching_library(ts, repeats=cfg["repeats"], random_state=0,
                                                 poem_session=data.session)
    everything = hanzi_archive()[0]
    rng = np.random.default_rng(cfg["quality_seed"])
    chars = "".join(rng.choice(everything, cfg["quality_chars"], replace=False))
    med = medians_of(chars)
    libs = {"poem": data.library, "extended": ext}
    variants = {name: (libs[which], compound) for name, (which, compound) in LIBRARY_VARIANTS.items()}
    mean, worst = quality_over_characters(chars, variants, med, progress)
    d = np.array([character_distance(skeleton_character(c, med[c])) for c in chars])
    mean[BASELINE], worst[BASELINE] = d[:, 0], d[:, 1]
    worst_gen = {}
    for name, (lib, compound) in variants.items():
        order = np.argsort(-worst[name], kind="stable")[:cfg["n_worst"]]
        worst_gen[name] = tuple(compose_character(chars[i], lib, med[chars[i]],
                                                  compound=compound) for i in order)
    return TeachingData(teaching_set=ts, library=ext, taught=ext_taught, chars=chars, mean=mean,
                        worst=worst, worst_generated=worst_gen, quality=quality_rows(mean, worst),
                        worst_rows=_worst_rows(worst_gen),
                        kinematics=compute_kinematics(data, ext))


def tables(data: WritingData) -> dict[str, Table]:
    """Segmentation (session and all characters), effect of K, the library, the distances."""
    cfg, session, acc = data.settings, data.session, data.accuracy
    out: dict[str, Table] = {}
    ms = 1000.0 / session.rate
    rows = []
    for i, c in enumerate(session.text):
        k = np.flatnonzero(session.stroke_char == i)
        if acc["count_ok"]:
            s0, s1 = acc["start_err"][k] * ms, acc["stop_err"][k] * ms
            rows.append([c, len(k), len(k), float(s0.min()), float(s0.max()), float(s1.min()),
                         float(s1.max()), float(100.0 * acc["kept"][k].min())])
        else:
            rows.append([c, len(k), None, None, None, None, None, None])
    out["segmentation"] = Table(
        ["character", "strokes (true)", "strokes (found)", "start error min (ms)", "start error max (ms)",
         "stop error min (ms)", "stop error max (ms)", "pen-down samples kept, min (%)"],
        rows, caption=f"Segmentation of the teaching session ({cfg['repeats']} repeats, "
                      f"{len(session.t)} samples at {session.rate:g} Hz): per character, over all "
                      "repeats; signed errors in ms, detected minus true (negative: early); "
                      "a dash where the stroke count is wrong",
        labels={"strokes (true)": "strokes", "strokes (found)": "found",
                "start error min (ms)": "start min", "start error max (ms)": "start max",
                "stop error min (ms)": "stop min", "stop error max (ms)": "stop max",
                "pen-down samples kept, min (%)": "kept, min (%)"},
        formats={c: ".0f" for c in ("start error min (ms)", "start error max (ms)",
                                    "stop error min (ms)", "stop error max (ms)",
                                    "pen-down samples kept, min (%)")},
        name="tbl-writing-seg")
    out["segmentation_all"] = Table(["character", "strokes", "runs correct", "runs"],
                                    [list(r) for r in data.segmentation_all],
                                    caption="Stroke count found on all 20 characters",
                                    name="tbl-writing-seg-all")
    out["components"] = Table(
        ["K", "horizontal: RMS to repeat mean (unit size)", "generated: mean dist (%)", "generated: max dist (%)"],
        [[K, *v] for K, v in data.component_scores.items()],
        caption="Effect of the number of Gaussians of the time-driven GMR (the second half "
                "written with one primitive per stroke)",
        labels={"horizontal: RMS to repeat mean (unit size)":
                "horizontal stroke: RMS to the repeats' mean (chords)",
                "generated: mean dist (%)": "characters: mean distance (%)",
                "generated: max dist (%)": "characters: largest distance (%)"},
        name="tbl-dmp-components")
    out["library"] = Table(["type", "repeats taught"],
                           [[k, data.library.counts_.get(k, 0)] for k in STROKE_TYPES],
                           caption="Stroke library: taught repeats per type",
                           name="tbl-dmp-library")
    rows = []
    for g in data.generated + [data.parts]:
        m, M = character_distance(g)
        rows.append([g.char, g.method, len(g.strokes), m, M])
    out["distances"] = Table(["character", "method", "strokes", "mean dist (%)", "max dist (%)"],
                             rows, name="tbl-write-distances",
                             caption="Generated strokes against the reference medians "
                                     "(% of the character box)")
    if data.teaching is not None:
        out.update(_teaching_tables(data))
    return out


def _teaching_tables(data: WritingData) -> dict[str, Table]:
    """The teaching set, the coverage of stroke kinds and the quality over all characters."""
    td = data.teaching
    if td is None:
        raise ValueError("data: the teaching step was not run (compute(..., teaching=True))")
    ts = td.teaching_set
    rank = {c: i + 1 for i, c in enumerate(ts.common)}
    by_poem = _seen_by(ts, ts.taught)
    seen = set(by_poem)
    rows = []
    for c in ts.added:
        new = [e for e, chars in ts.covered_by.items() if e not in seen and c in chars]
        seen.update(new)
        n_taught = sum(1 for k in td.taught.chars if k == c)
        rows.append([c, rank[c], n_taught // data.session.repeats,
                     len(new), float(100.0 * sum(ts.share[e] for e in new))])
    out = {"teaching_set": Table(
        ["character", "frequency rank", "strokes", "new contexts", "their share of strokes (%)"],
        rows, name="tbl-write-teaching-set",
        caption=f"Characters added to the poem's half by the greedy cover of the "
                      f"{len(ts.elements)} stroke contexts of the {len(ts.common):,} most common "
                      "characters, in the order chosen")}
    kind_share: dict = {}
    n_ctx: dict = {}
    cov_poem: dict = {}
    cov_ext: dict = {}
    for e in ts.elements:
        k = e[0] if ts.context else e
        n_ctx[k] = n_ctx.get(k, 0) + 1
        cov_poem[k] = cov_poem.get(k, 0) + (e in by_poem)
        cov_ext[k] = cov_ext.get(k, 0) + bool(ts.covered_by[e])
    for e, sh in ts.share.items():
        k = e[0] if ts.context else e
        kind_share[k] = kind_share.get(k, 0.0) + sh
    poem_lib, ext_lib = data.library, td.library
    rows = [[k, float(100.0 * kind_share.get(k, 0.0)), n_ctx.get(k, 0), cov_poem.get(k, 0),
             cov_ext.get(k, 0), poem_lib.counts_.get(k, 0), ext_lib.counts_.get(k, 0)]
            for k in STROKE_TYPES]
    rows.append([HOOK, None, 0, 0, 0, int(getattr(poem_lib, "hook_count_", 0)),
                 int(getattr(ext_lib, "hook_count_", 0))])
    out["kind_coverage"] = Table(
        ["kind", "share of strokes (%)", "contexts", "covered by the poem", "covered by the extended set",
         "repeats taught: poem", "repeats taught: extended"],
        rows, name="tbl-write-kind-coverage",
        caption=f"Coverage of stroke kinds in the {len(ts.common):,} most common characters "
                "(share: frequency-weighted; contexts: kind x size x direction with at least "
                f"{100 * data.settings['min_share']:g} % of the strokes; hooks are the final "
                "pieces of compound strokes and have no share of their own, hence the dash)")
    out.update(_quality_tables(data))
    return out


def _quality_tables(data: WritingData) -> dict[str, Table]:
    """The writers over all characters drawn, and the characters drawn worst."""
    td = data.teaching
    if td is None:
        raise ValueError("data: the teaching step was not run (compute(..., teaching=True))")
    n = f"{len(td.chars):,} characters drawn at random (seed {data.settings['quality_seed']})"
    out = {"quality": Table(
        ["writer", "mean dist: median (%)", "worst stroke: median (%)",
         "worst stroke: 90th pct (%)", "worst stroke: 99th pct (%)",
         "worst stroke <= 5 % (% of characters)", "worst stroke <= 10 % (% of characters)"],
        [[r.writer, r.mean_median, r.worst_median, r.worst_p90, r.worst_p99, r.within5,
          r.within10] for r in td.quality], name="tbl-write-quality",
        caption=f"Every writer over {n} from data/hanzi: per character, the mean distance of "
                "its strokes and its worst stroke's Hausdorff distance (% of the box), "
                "against the median the writer was given")}
    out["quality_mean"] = Table(
        ["writer", "mean dist: median (%)", "mean dist: 90th pct (%)", "mean dist: 99th pct (%)"],
        [[r.writer, r.mean_median, r.mean_p90, r.mean_p99] for r in td.quality],
        name="tbl-write-quality-mean",
        caption=f"The mean distance of the characters' strokes over the same {n}: its tail")
    out["worst"] = Table(["library", "rank", "character", "worst stroke (%)", "mean dist (%)",
                          "worst stroke number", "written with"],
                         [[r.writer, r.rank, r.char, r.worst, r.mean, r.stroke, r.written_with]
                          for r in td.worst_rows], name="tbl-write-worst",
                         caption=f"The {data.settings['n_worst']} characters drawn worst by "
                                 "each library")
    out.update(_kinematics_tables(td.kinematics))
    return out


def _kinematics_tables(kin: KinematicsData) -> dict[str, Table]:
    """Speed profile and jerk of every writer against the demonstrations, with intervals."""
    n = f"the {len(kin.chars)} characters of the poem's second half"
    rows = []
    for name in QUALITY_WRITERS:
        p, g = mean_interval(kin.profile[name]), mean_interval(kin.jerk_gap[name])
        rows.append([name, p.mean, p.low, p.high, g.mean, g.low, g.high])
    out = {"kinematics": Table(
        ["writer", "speed profile", "speed profile low", "speed profile high", "jerk gap",
         "jerk gap low", "jerk gap high"], rows, name="tbl-write-kinematics",
        labels={"speed profile": "speed profile: RMS difference", "speed profile low": "low",
                "speed profile high": "high", "jerk gap": "log jerk: difference",
                "jerk gap low": "low", "jerk gap high": "high"},
        caption=f"How each writer moves {n} against {kin.repeats} demonstrations of each "
                f"(seed {kin.seed}), per character the mean over its strokes, with the 95 % "
                "interval (low, high) over the characters: the RMS difference of the speed "
                "profiles (in peak speeds) and the absolute difference of the log "
                "dimensionless jerk")}
    rows = []
    for name in ("demonstrations", *QUALITY_WRITERS):
        j = mean_interval(kin.jerk[name])
        rows.append([name, j.mean, j.low, j.high])
    out["kinematics_jerk"] = Table(
        ["writer", "log jerk", "log jerk low", "log jerk high"], rows,
        name="tbl-write-kinematics-jerk",
        labels={"log jerk": "log dimensionless jerk", "log jerk low": "low",
                "log jerk high": "high"},
        caption=f"The log dimensionless jerk of the strokes of {n} (smoothed over "
                f"{100 * kin.smoothing:g} % of each movement), per character the mean over "
                "its strokes, with the 95 % interval over the characters; a minimum-jerk "
                "movement along a straight line has ln 720 = 6.58 over its whole duration")
    return out


def _seen_by(ts: TeachingSet, chars: str) -> set:
    """The elements of ``ts`` held by at least one of ``chars``."""
    return {e for e, holders in ts.covered_by.items() if any(c in chars for c in holders)}


def figures(data: WritingData) -> dict[str, Any]:
    """Fig. 6 of the paper: taught and generated characters; the quality over all characters."""
    out = {"characters": characters_figure(data.taught, data.generated)}
    if data.teaching is not None:
        out["quality"] = quality_figure(data.teaching)
        out["worst"] = worst_figure(data.teaching)
    return out


def quality_figure(teaching: TeachingData, threshold: float = 5.0) -> "Figure":
    """Histograms of the worst-stroke Hausdorff distance, one per writer."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.4, 3.4))
    top = max(float(w.max()) for w in teaching.worst.values())
    bins = np.linspace(0.0, top * 1.02, 41)
    for k, (name, w) in enumerate(teaching.worst.items()):
        ax.hist(w, bins=bins, histtype="step", lw=1.8, color=f"C{k}",
                ls="--" if name == BASELINE else "-",
                label=f"{name} ({100 * np.mean(w <= threshold):.0f} % within {threshold:g} %)")
    ax.axvline(threshold, color="k", ls=":", lw=1)
    ax.set_xlabel("worst stroke of the character, Hausdorff distance (% of the box)")
    ax.set_ylabel("characters")
    ax.legend(fontsize=9)
    fig.tight_layout()
    plt.close(fig)
    return fig


def _row_of_characters(ax: Any, gens: Any, labels: list[str], colour: str,
                       with_reference: bool = True, step: float = 1100.0) -> None:
    """Characters side by side in one axes, each labelled above."""
    for j, (g, label) in enumerate(zip(gens, labels)):
        dx = j * step
        if with_reference:
            for m in g.reference:
                ax.plot(m[:, 0] + dx, m[:, 1], color="0.8", lw=2.5, solid_capstyle="round")
        for st in g.strokes:
            ax.plot(st[:, 0] + dx, st[:, 1], colour, lw=1.0)
        ax.text(dx + 512, 950, label, ha="center", fontsize=9)
    ax.set_xlim(-40, step * 10)
    ax.set_ylim(-124, 1120)
    ax.set_aspect("equal")
    ax.set_axis_off()


def worst_figure(teaching: TeachingData,
                 variants: tuple[str, ...] = ("poem", "extended")) -> "Figure":
    """The worst-drawn characters of each library (red) over their reference medians (grey)."""
    plt = pyplot()
    use_cjk_font()
    per_row = 10
    rows = [(name, teaching.worst_generated[name][i:i + per_row]) for name in variants
            for i in range(0, len(teaching.worst_generated[name]), per_row)]
    fig, axes = plt.subplots(len(rows), 1, figsize=(7.4, 0.78 * len(rows) + 0.1),
                             squeeze=False)
    for ax, (name, gens) in zip(axes[:, 0], rows):
        labels = [f"{max(stroke_distance(s, m)[1] for s, m in zip(g.strokes, g.reference)):.0f} %"
                  for g in gens]
        _row_of_characters(ax, gens, labels, "C3")
        ax.text(-80, 400, name, ha="right", va="center", fontsize=9)
    fig.subplots_adjust(left=0.1, right=0.99, top=0.99, bottom=0.01, hspace=0.08)
    plt.close(fig)
    return fig


def characters_figure(taught: TaughtStrokes,
                      generated: Sequence[GeneratedCharacter]) -> "Figure":
    """Fig 6 of the paper: taught characters (top row) and generated ones (bottom row)."""
    plt = pyplot()
    use_cjk_font()
    by_char = taught.by_char()
    fig, axes = plt.subplots(2, 1, figsize=(7.4, 1.9))
    recorded = [GeneratedCharacter(c, by_char[c], [], [], "types") for c in POEM_TAUGHT]
    _row_of_characters(axes[0], recorded, list(POEM_TAUGHT), "k", with_reference=False)
    _row_of_characters(axes[1], generated, [g.char for g in generated], "C3")
    for ax, label in zip(axes, ("taught", "generated")):
        ax.text(-80, 400, label, ha="right", va="center", fontsize=9)
    fig.subplots_adjust(left=0.1, right=0.99, top=0.99, bottom=0.01, hspace=0.08)
    plt.close(fig)  # kept in Result.figures; not shown by every notebook that runs the experiment
    return fig
