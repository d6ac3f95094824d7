"""The chapter :doc:`Learning from real hands </notebooks/real_hands>`: a letter library
learned from human handwriting, judged against held-out people.

The data are the 340 tablet recordings of the 26 letters in ``data/letters2d``
(:func:`lfdtext.writing.hands.letters2d_samples`). For each split seed, every
letter's demonstrations are split at random into taught (about three
quarters) and held out (:data:`HELD_OUT_SHARE`, at least two); a
:class:`~lfdtext.writing.hands.LetterLibrary` learns from the taught ones of
all 26 letters, and each letter it generates is compared with each held-out
demonstration of that letter. Beside it are two plain baselines learned from
the same taught demonstrations, the mean after time alignment
(:func:`aligned_mean`) and one taught demonstration replayed (a random one per
split and letter), and the spread of the people themselves: each held-out
demonstration against every other demonstration of its letter.

Every curve, generated or human, is put into its own unit box (lower left
corner at the origin, larger side 1) and resampled evenly along its length
(:func:`unit_curve`, :data:`CURVE_POINTS` points); the distances
(:func:`curve_distances`) are then the symmetric dynamic-time-warping
distance (the chapter's Eq. :math:numref:`eq-rh-dtw`) and the Hausdorff
distance, both in % of the box's larger side.

The library's design (shape from a GMR over the fraction of length, timing
from the mean progress) was chosen on splits drawn with the seeds of
:data:`DESIGN_SEEDS`; the reported splits use other seeds (:data:`SETTINGS`).

The chapter also writes a sentence with the library learned from all 340
demonstrations on the pad, laid out as ``lfdtext write --library`` lays out
letters, and re-times it within the iiwa's joint limits as ``lfdtext write
--trajectory`` does (:func:`write_on_pad`).
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from tqdm import tqdm

from lfdtext.align import resample, resample_arclength
from lfdtext.datasets import LETTERS
from lfdtext.experiments import (Result, Table, check_scale, mean_interval,
                                 paired_difference, register)
from lfdtext.experiments._figures import closed, pyplot
from lfdtext.experiments._stats import Interval, PairedDifference
from lfdtext.robot import iiwa
from lfdtext.robot.model import Arm
from lfdtext.robot.timing import JointLimits, TimedTrajectory, iiwa_limits, time_scale
from lfdtext.robot.workspace import GLYPH_CENTRE
from lfdtext.writing.composition import GeneratedCharacter
from lfdtext.writing.hands import (LETTER_SIDE, LetterLibrary, letter_characters,
                                   letters2d_samples, unit_box)
from lfdtext.writing.ink import InkSample
from lfdtext.writing.layout import TextLayout, layout_text
from lfdtext.writing.playback import WritingPlan, iter_page_plans

__all__ = ["Settings", "SETTINGS", "DESIGN_SEEDS", "HELD_OUT_SHARE", "CURVE_POINTS", "ALIGN_POINTS",
           "KINDS", "METHODS", "unit_curve", "pair_costs", "dtw_distance",
           "hausdorff_distance", "curve_distances", "warp_onto", "aligned_mean",
           "split_demonstrations", "HumanDistances", "human_distances", "HeldOutScores",
           "LetterRow", "Headline", "Example", "PadWriting", "RealHandsData",
           "held_out_scores", "letter_rows", "headline",
           "write_on_pad", "compute", "tables", "figures", "run"]

@dataclass(frozen=True)
class Settings:
    """One scale of the chapter: the split seeds, the sentence and the animated word."""

    seeds: tuple[int, ...]
    sentence: str
    word: str


#: The chapter's settings by scale.
SETTINGS = {
    "default": Settings(tuple(range(100, 110)), "LEARN\nFROM\nHANDS", "HAND"),
    "full": Settings(tuple(range(100, 130)), "LEARN\nFROM\nHANDS", "HAND"),
}
#: Split seeds the library's design was chosen on; never among the reported ones.
DESIGN_SEEDS = (1,)
#: Share of each letter's demonstrations held out in a split (at least two are): a
#: quarter, which leaves 8 to 12 taught per letter.
HELD_OUT_SHARE = 0.25
#: Points of a curve resampled evenly along its length for the distances. The letters of
#: ``data/letters2d`` are 2.84 box sides long on average (4.16 at most), so neighbouring
#: points are 2.9 % of the side apart on average, and sampling moves a Hausdorff distance
#: by at most half that spacing (2.1 % for the longest letter).
CURVE_POINTS = 100
#: Time samples each demonstration (200 at 10 ms) is reduced to before the time
#: alignment of the aligned mean: every other one, which halves the alignment's cost.
ALIGN_POINTS = 100
#: The writers compared, in table order; "GMR path" is the library's mean path before its
#: DMP is fitted (a diagnostic: what the primitive's fit changes).
METHODS = ("library", "aligned mean", "replay", "GMR path")
#: The writers and the people (each held-out demonstration against the others).
KINDS = METHODS + ("human",)


# --------------------------------------------------------------------------
# distances between curves
# --------------------------------------------------------------------------
def unit_curve(strokes: Sequence[np.ndarray], n: int = CURVE_POINTS) -> np.ndarray:
    """The strokes' points (XY columns, in writing order) in their unit box, resampled
    evenly along their length to ``n`` points; shape (n, 2)."""
    lo, side = unit_box(strokes)
    P = np.concatenate([np.asarray(s, dtype=float)[:, :2] for s in strokes])
    return resample_arclength((P - lo) / side, n)


def pair_costs(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Point-to-point distances of paired curves: ``A`` (P, n, 2), ``B`` (P, m, 2) ->
    (P, n, m)."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    if A.ndim != 3 or B.ndim != 3 or A.shape[0] != B.shape[0] or A.shape[2] != B.shape[2]:
        raise ValueError(f"A and B must be (P, n, d) and (P, m, d) stacks of curves, "
                         f"got {A.shape} and {B.shape}")
    return np.linalg.norm(A[:, :, None, :] - B[:, None, :, :], axis=3)


def _cumulative(C: np.ndarray) -> np.ndarray:
    """Symmetric DTW cumulative cost of each (n, m) cost matrix of ``C`` (P, n, m).

    ``D[i, j] = min(D[i-1, j-1] + 2 c[i, j], D[i-1, j] + c[i, j], D[i, j-1] + c[i, j])``,
    filled one anti-diagonal at a time for all P matrices at once.
    """
    P, n, m = C.shape
    D = np.full((P, n + 1, m + 1), np.inf)
    D[:, 0, 0] = 0.0
    for k in range(2, n + m + 1):
        i = np.arange(max(1, k - m), min(n, k - 1) + 1)
        j = k - i
        c = C[:, i - 1, j - 1]
        D[:, i, j] = np.minimum(D[:, i - 1, j - 1] + 2.0 * c,
                                np.minimum(D[:, i - 1, j], D[:, i, j - 1]) + c)
    # the first pair is reached from the empty start by a diagonal step of weight 2
    return D


def dtw_distance(C: np.ndarray) -> np.ndarray:
    """Symmetric DTW distance of each cost matrix of ``C`` (P, n, m): the least
    weighted sum of paired distances (diagonal steps count twice), over ``n + m``.

    Sakoe and Chiba's symmetric form, normalised by ``n + m``: two curves
    of ``n`` points whose points are ``d`` apart pair by pair are at most ``d``
    apart (exactly ``d`` when no other pairing is closer, as for two parallel
    segments).
    """
    C = np.asarray(C, dtype=float)
    if C.ndim != 3 or min(C.shape[1:]) < 1:
        raise ValueError(f"C must be a (P, n, m) stack of cost matrices, got {C.shape}")
    D = _cumulative(C)
    return D[:, -1, -1] / (C.shape[1] + C.shape[2])


def hausdorff_distance(C: np.ndarray) -> np.ndarray:
    """Symmetric Hausdorff distance of each cost matrix of ``C`` (P, n, m)."""
    C = np.asarray(C, dtype=float)
    return np.maximum(C.min(axis=2).max(axis=1), C.min(axis=1).max(axis=1))


def curve_distances(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DTW and Hausdorff distances (in % of the unit box's side) of paired unit curves."""
    C = pair_costs(A, B)
    return 100.0 * dtw_distance(C), 100.0 * hausdorff_distance(C)


def warp_onto(reference: np.ndarray, sequences: np.ndarray) -> np.ndarray:
    """Each sequence of ``sequences`` (P, m, d) warped onto the time axis of
    ``reference`` (n, d) by the symmetric DTW path: every reference sample gets
    the mean of the samples paired with it. Returns (P, n, d)."""
    R = np.asarray(reference, dtype=float)
    S = np.asarray(sequences, dtype=float)
    P, n, m = S.shape[0], R.shape[0], S.shape[1]
    C = pair_costs(np.broadcast_to(R, (P,) + R.shape), S)
    D = _cumulative(C)
    sums, counts = np.zeros((P, n, R.shape[1])), np.zeros((P, n))
    rows = np.arange(P)
    i, j = np.full(P, n), np.full(P, m)
    active = np.ones(P, dtype=bool)
    while active.any():
        sums[rows[active], i[active] - 1] += S[rows[active], j[active] - 1]
        counts[rows[active], i[active] - 1] += 1.0
        c = C[rows, np.maximum(i - 1, 0), np.maximum(j - 1, 0)]
        options = np.stack([D[rows, i - 1, j - 1] + c, D[rows, i - 1, j], D[rows, i, j - 1]])
        step = np.argmin(options, axis=0)
        done = (i == 1) & (j == 1)
        di = np.where(step == 2, 0, 1)
        dj = np.where(step == 1, 0, 1)
        i, j = np.where(done, i, i - di), np.where(done, j, j - dj)
        active &= ~done
    return sums / counts[:, :, None]


def aligned_mean(demos: np.ndarray, reference: int) -> np.ndarray:
    """The mean of ``demos`` (P, T, 2) after warping each onto ``demos[reference]``."""
    return warp_onto(demos[reference], demos).mean(axis=0)


# --------------------------------------------------------------------------
# the held-out evaluation
# --------------------------------------------------------------------------
def split_demonstrations(n: int, rng: np.random.Generator,
                         share: float = HELD_OUT_SHARE) -> tuple[np.ndarray, np.ndarray]:
    """Indices (taught, held out) of ``n`` demonstrations, ``max(2, round(share n))`` held out."""
    if n < 4:
        raise ValueError(f"n: at least 4 demonstrations are needed to split, got {n}")
    held = max(2, int(round(share * n)))
    perm = rng.permutation(n)
    return np.sort(perm[held:]), np.sort(perm[:held])


@dataclass(frozen=True)
class HumanDistances:
    """The demonstrations of one letter and their distances to one another.

    Attributes
    ----------
    letter : str
    samples : tuple of InkSample
    curves : ndarray (n, CURVE_POINTS, 2)
        Each demonstration's unit curve.
    series : ndarray (n, ALIGN_POINTS, 2)
        Each demonstration in its unit box, in time (for the aligned mean).
    dtw, hausdorff : ndarray (n, n)
        Between every two demonstrations (% of the side; zero diagonal).
    """

    letter: str
    samples: tuple[InkSample, ...]
    curves: np.ndarray
    series: np.ndarray
    dtw: np.ndarray
    hausdorff: np.ndarray


def human_distances(samples: Sequence[InkSample]) -> HumanDistances:
    """:class:`HumanDistances` of the single-stroke samples of one letter."""
    curves = np.array([unit_curve(s.traces) for s in samples])
    series = []
    for s in samples:
        lo, side = unit_box(s.traces)
        series.append(resample((s.traces[0][:, :2] - lo) / side, ALIGN_POINTS))
    n = len(samples)
    a, b = np.triu_indices(n, 1)
    dtw, haus = curve_distances(curves[a], curves[b])
    D, H = np.zeros((n, n)), np.zeros((n, n))
    D[a, b] = D[b, a] = dtw
    H[a, b] = H[b, a] = haus
    return HumanDistances(samples[0].label, tuple(samples), curves, np.array(series), D, H)


@dataclass(frozen=True)
class HeldOutScores:
    """Per split and letter, the median distance of each kind to the held-out demonstrations.

    Attributes
    ----------
    letters : str
    seeds : tuple of int
        The split seeds (none of :data:`DESIGN_SEEDS`).
    n_held : ndarray of int (n_letters,)
        Demonstrations held out per letter.
    dtw, hausdorff : ndarray (len(KINDS), n_splits, n_letters)
        Median over the held-out demonstrations (and, for ``"human"``, over the
        other demonstrations each is compared with), % of the side.
    fit_seconds : float
        Time spent learning the libraries (all splits).
    seconds : float
        Time of the whole evaluation.
    """

    letters: str
    seeds: tuple[int, ...]
    n_held: np.ndarray
    dtw: np.ndarray
    hausdorff: np.ndarray
    fit_seconds: float
    seconds: float

    def median(self, kind: str, metric: str = "dtw") -> np.ndarray:
        """(n_splits, n_letters) medians of ``kind`` (one of :data:`KINDS`)."""
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        if metric not in ("dtw", "hausdorff"):
            raise ValueError(f"metric must be 'dtw' or 'hausdorff', got {metric!r}")
        return getattr(self, metric)[KINDS.index(kind)]


@dataclass(frozen=True)
class Example:
    """One letter of the first split: the writers' curves and the held-out demonstrations."""

    letter: str
    library: np.ndarray
    aligned_mean: np.ndarray
    replay: np.ndarray
    gmr_path: np.ndarray
    held_out: tuple[np.ndarray, ...]


def _writer_curves(lib: LetterLibrary, human: HumanDistances, taught: np.ndarray,
                   rng: np.random.Generator) -> np.ndarray:
    """(len(METHODS), CURVE_POINTS, 2): the library's letter, the aligned mean, a replayed
    demonstration and the library's GMR path."""
    sub = human.dtw[np.ix_(taught, taught)]
    medoid = int(np.argmin(sub.sum(axis=1)))
    mean = aligned_mean(human.series[taught], medoid)
    replay = human.curves[taught[rng.integers(len(taught))]]
    return np.array([unit_curve(lib.generate(human.letter)), unit_curve([mean]), replay,
                     unit_curve(lib.primitive(human.letter).paths)])


def _one_split(humans: Sequence[HumanDistances], seed: int, examples: bool
               ) -> tuple[np.ndarray, np.ndarray, float, list[Example]]:
    """(2, len(KINDS), n_letters) medians of one split, its fit time and its examples."""
    rng = np.random.default_rng(seed)
    splits = [split_demonstrations(len(h.samples), rng) for h in humans]
    taught = [s for h, (t, _) in zip(humans, splits) for s in (h.samples[k] for k in t)]
    t0 = time.perf_counter()
    lib = LetterLibrary().fit(taught)
    fit = time.perf_counter() - t0
    out = np.zeros((2, len(KINDS), len(humans)))
    shown = []
    for col, (h, (t, held)) in enumerate(zip(humans, splits)):
        writers = _writer_curves(lib, h, t, rng)
        A = np.repeat(writers, len(held), axis=0)
        B = np.tile(h.curves[held], (len(METHODS), 1, 1))
        for m, d in enumerate(curve_distances(A, B)):
            out[m, :len(METHODS), col] = np.median(d.reshape(len(METHODS), -1), axis=1)
        others = ~np.eye(len(h.samples), dtype=bool)[held]
        out[0, -1, col] = np.median(h.dtw[held][others])
        out[1, -1, col] = np.median(h.hausdorff[held][others])
        if examples:
            shown.append(Example(h.letter, writers[0], writers[1], writers[2], writers[3],
                                 tuple(h.curves[held])))
    return out[0], out[1], fit, shown


def held_out_scores(seeds: Sequence[int], letters: str = "".join(LETTERS), progress: bool = False
                    ) -> tuple[HeldOutScores, tuple[Example, ...]]:
    """The held-out evaluation over the splits of ``seeds`` (see the module docstring).

    Returns the scores and the examples of the first split.

    Raises
    ------
    ValueError
        If a seed is one of :data:`DESIGN_SEEDS` (the design was chosen on
        those splits) or ``seeds`` is empty.
    """
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("seeds must hold at least one split seed")
    used = sorted(set(seeds) & set(DESIGN_SEEDS))
    if used:
        raise ValueError(f"seeds: {used} drew the splits the library's design was chosen on; "
                         f"report on other seeds")
    t0 = time.perf_counter()
    samples = letters2d_samples(letters)
    humans = [human_distances([s for s in samples if s.label == c]) for c in letters.upper()]
    dtw = np.zeros((len(KINDS), len(seeds), len(humans)))
    haus = np.zeros_like(dtw)
    fit, examples = 0.0, []
    for k, seed in enumerate(tqdm(seeds, desc="splits", disable=not progress)):
        dtw[:, k], haus[:, k], seconds, shown = _one_split(humans, seed, examples=k == 0)
        fit += seconds
        examples += shown
    n_held = np.array([max(2, int(round(HELD_OUT_SHARE * len(h.samples)))) for h in humans])
    scores = HeldOutScores(letters.upper(), seeds, n_held, dtw, haus, fit,
                           time.perf_counter() - t0)
    return scores, tuple(examples)


@dataclass(frozen=True)
class LetterRow:
    """One letter's row of the held-out table: means over the splits of the medians (%)."""

    letter: str
    n_demos: int
    n_held: int
    library_dtw: float
    aligned_mean_dtw: float
    replay_dtw: float
    human_dtw: float
    library_hausdorff: float
    aligned_mean_hausdorff: float
    replay_hausdorff: float
    human_hausdorff: float
    gmr_path_dtw: float
    gmr_path_hausdorff: float
    splits_within: int

    @property
    def within(self) -> bool:
        """Whether the library's letter lies within the human spread (DTW, mean over splits)."""
        return self.library_dtw <= self.human_dtw


def letter_rows(scores: HeldOutScores, n_demos: Sequence[int]) -> tuple[LetterRow, ...]:
    """A :class:`LetterRow` per letter."""
    rows = []
    for col, c in enumerate(scores.letters):
        vals = {f"{kind.replace(' ', '_').lower()}_{metric}": float(scores.median(kind, metric)[:, col]
                                                            .mean())
                for kind in KINDS for metric in ("dtw", "hausdorff")}
        within = int(np.sum(scores.median("library")[:, col]
                            <= scores.median("human")[:, col]))
        rows.append(LetterRow(c, int(n_demos[col]), int(scores.n_held[col]),
                              splits_within=within, **vals))
    return tuple(rows)


@dataclass(frozen=True)
class Headline:
    """Over the splits: the mean over letters of each kind's median, and paired differences.

    Attributes
    ----------
    mean_dtw, mean_hausdorff : dict of str to Interval
        By kind (:data:`KINDS`).
    versus_dtw, versus_hausdorff : dict of str to PairedDifference
        The library minus each other kind, split by split.
    within_per_split : Interval
        Letters within the human spread (DTW) per split.
    """

    mean_dtw: dict[str, Interval]
    mean_hausdorff: dict[str, Interval]
    versus_dtw: dict[str, PairedDifference]
    versus_hausdorff: dict[str, PairedDifference]
    within_per_split: Interval


def headline(scores: HeldOutScores) -> Headline:
    """The :class:`Headline` of ``scores`` (needs at least 10 splits)."""
    per = {m: {k: scores.median(k, m).mean(axis=1) for k in KINDS} for m in ("dtw", "hausdorff")}
    means = {m: {k: mean_interval(v) for k, v in per[m].items()} for m in per}
    versus = {m: {k: paired_difference(per[m]["library"], per[m][k]) for k in KINDS[1:]}
              for m in per}
    within = np.sum(scores.median("library") <= scores.median("human"), axis=1)
    return Headline(means["dtw"], means["hausdorff"], versus["dtw"], versus["hausdorff"],
                    mean_interval(within.astype(float)))


# --------------------------------------------------------------------------
# writing on the pad
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class PadWriting:
    """A text written on the pad and re-timed within the joint limits.

    Attributes
    ----------
    text : str
    layout : TextLayout
    characters : tuple of GeneratedCharacter
    plans : tuple of WritingPlan
        One per page, timed by the pen speed.
    trajectories : tuple of TimedTrajectory
        Each plan re-timed within ``margin`` of ``limits``.
    limits : JointLimits
    margin : float
    peak_velocity, peak_acceleration : ndarray (7,)
        Largest share of each joint's limit over the pages.
    peak_speed : ndarray (7,)
        Largest joint speed (rad/s) over the pages.
    """

    text: str
    layout: TextLayout
    characters: tuple[GeneratedCharacter, ...]
    plans: tuple[WritingPlan, ...]
    trajectories: tuple[TimedTrajectory, ...]
    limits: JointLimits
    margin: float
    peak_velocity: np.ndarray
    peak_acceleration: np.ndarray
    peak_speed: np.ndarray

    @property
    def planned_seconds(self) -> float:
        """Duration of the plans, timed by the pen speed (s)."""
        return float(sum((len(p.q) - 1) * p.dt for p in self.plans))

    @property
    def seconds(self) -> float:
        """Duration of the re-timed trajectories (s)."""
        return float(sum(tr.duration for tr in self.trajectories))


def write_on_pad(library: LetterLibrary, text: str, *, char_size: float = 0.045,
                 pen_speed: float = 0.06, margin: float = 0.9, rate: float = 100.0,
                 ramp_time: float = 0.5, arm: Arm | None = None) -> PadWriting:
    """Lay ``text`` out on the pad, plan it page by page and re-time each page.

    The defaults are those of ``lfdtext write`` (``--char-size``,
    ``--pen-speed``, ``--margin``, ``--rate``, ``--ramp-time``).
    """
    library.check_taught(text)
    arm = iiwa() if arm is None else arm
    layout = layout_text(text, char_size=char_size)
    chars = letter_characters(library, layout.chars)
    limits = iiwa_limits(arm, ramp_time=ramp_time)
    plans = tuple(iter_page_plans(chars, layout, arm=arm, speed=pen_speed))
    trajs = tuple(time_scale(p.q, p.dt, limits, margin=margin, rate=rate) for p in plans)
    rv = np.max([tr.peak_ratios()[0] for tr in trajs], axis=0)
    ra = np.max([tr.peak_ratios()[1] for tr in trajs], axis=0)
    speed = np.max([np.abs(tr.qd).max(axis=0) for tr in trajs], axis=0)
    return PadWriting(text, layout, tuple(chars), plans, trajs, limits, margin, rv, ra, speed)


# --------------------------------------------------------------------------
# the chapter
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class RealHandsData:
    """What :func:`compute` returns.

    Attributes
    ----------
    scale : str
    scores : HeldOutScores
    rows : tuple of LetterRow
    headline : Headline
    examples : tuple of Example
        Every letter of the first split.
    library : LetterLibrary
        Learned from all 340 demonstrations (writes the sentence and the word).
    sentence, word : PadWriting
        The sentence written on the pad, and the word the chapter animates.
    seconds : float
        Time of the whole computation.
    """

    scale: str
    scores: HeldOutScores
    rows: tuple[LetterRow, ...]
    headline: Headline
    examples: tuple[Example, ...]
    library: LetterLibrary
    sentence: PadWriting
    word: PadWriting
    seconds: float


def compute(scale: str = "default", progress: bool = False) -> RealHandsData:
    """The held-out evaluation, the library of all demonstrations and the writing on the pad."""
    settings = SETTINGS[check_scale(scale)]
    t0 = time.perf_counter()
    scores, examples = held_out_scores(settings.seeds, progress=progress)
    samples = letters2d_samples()
    n_demos = [sum(s.label == c for s in samples) for c in scores.letters]
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # every letter is written in one stroke
        library = LetterLibrary().fit(samples)
    arm = iiwa()
    sentence = write_on_pad(library, settings.sentence, arm=arm)
    word = write_on_pad(library, settings.word, arm=arm)
    return RealHandsData(scale, scores, letter_rows(scores, n_demos), headline(scores),
                         examples, library, sentence, word, time.perf_counter() - t0)


def tables(data: RealHandsData) -> dict[str, Table]:
    """The held-out table (DTW and Hausdorff) and the headline over the splits."""
    n = len(data.scores.seeds)
    dtw = Table(["letter", "demos", "library", "aligned mean", "replay", "human",
                 "splits within"],
                [[r.letter, r.n_demos, r.library_dtw, r.aligned_mean_dtw, r.replay_dtw,
                  r.human_dtw, r.splits_within] for r in data.rows],
                caption=f"DTW distance to the held-out demonstrations, % of the letter's box "
                        f"side: per letter, the median over its held-out demonstrations, "
                        f"averaged over {n} splits (seeds {data.scores.seeds[0]}–"
                        f"{data.scores.seeds[-1]}). 'human': each held-out demonstration "
                        f"against every other one of its letter; 'splits within': splits "
                        f"in which the library's median is at most the human one.",
                name="tbl-real-hands-dtw")
    haus = Table(["letter", "library", "aligned mean", "replay", "human"],
                 [[r.letter, r.library_hausdorff, r.aligned_mean_hausdorff,
                   r.replay_hausdorff, r.human_hausdorff] for r in data.rows],
                 caption=f"Hausdorff distance to the held-out demonstrations, % of the "
                         f"letter's box side; as the DTW table, over the same {n} splits.",
                 name="tbl-real-hands-hausdorff")
    h = data.headline
    summary = Table(["writer", "DTW", "DTW low", "DTW high", "Hausdorff", "Hausdorff low",
                     "Hausdorff high"],
                    [[k, h.mean_dtw[k].mean, h.mean_dtw[k].low, h.mean_dtw[k].high,
                      h.mean_hausdorff[k].mean, h.mean_hausdorff[k].low,
                      h.mean_hausdorff[k].high] for k in KINDS],
                    caption=f"Mean over the 26 letters of the median distance to the held-out "
                            f"demonstrations (% of the box side), with its 95 % interval "
                            f"(low, high) over {n} splits.",
                    name="tbl-real-hands-summary")
    w = data.sentence
    speeds = Table(["joint", "peak speed (rad/s)", "speed limit (rad/s)", "% of speed limit",
                    "% of acceleration limit"],
                   [[j + 1, _zero(w.peak_speed[j]), float(w.limits.velocity[j]),
                     _zero(100 * w.peak_velocity[j]), _zero(100 * w.peak_acceleration[j])]
                    for j in range(len(w.peak_speed))],
                   caption=f"The sentence re-timed within {100 * w.margin:.0f} % of the joint limits "
                           f"(speeds from the data sheet of the {w.limits.variant}, "
                           f"accelerations stated): each joint's peak speed and its peak "
                           f"share of the two limits (0: a joint that does not move, below "
                           f"1e-9).",
                   name="tbl-real-hands-speeds")
    return {"held_out_dtw": dtw, "held_out_hausdorff": haus, "summary": summary,
            "joint_speeds": speeds}


def _zero(x: float) -> float:
    """``x``, or 0 where it is a rounding error (below 1e-9 in size)."""
    return 0.0 if abs(float(x)) < 1e-9 else float(x)


def plot_examples(examples: Sequence[Example], letters: str) -> Any:
    """The library's letters (and the aligned mean) over the held-out demonstrations,
    three letters to a row."""
    plt = pyplot()
    chosen = [e for c in letters for e in examples if e.letter == c]
    rows = -(-len(chosen) // 3)
    fig, axes = plt.subplots(rows, 3, figsize=(6.6, 2.4 * rows + 0.4), squeeze=False)
    for ax in axes.ravel()[len(chosen):]:
        ax.set_visible(False)
    for ax, e in zip(axes.ravel(), chosen):
        for k, H in enumerate(e.held_out):
            ax.plot(H[:, 0], H[:, 1], color="0.6", lw=1.2,
                    label="held-out demonstrations" if k == 0 else None)
        ax.plot(e.aligned_mean[:, 0], e.aligned_mean[:, 1], "C0--", lw=1.2,
                label="aligned mean")
        ax.plot(e.library[:, 0], e.library[:, 1], "C3", lw=2, label="library")
        ax.set_title(e.letter, fontsize=11)
        ax.set_aspect("equal")
        ax.set_xlim(-0.1, 1.1)
        ax.set_ylim(-0.1, 1.1)
        ax.set_xticks([])
        ax.set_yticks([])
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=10, loc="lower center", ncol=3, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return fig


def plot_pad(writing: PadWriting) -> Any:
    """The pen's path on the pad (mm): strokes dark, pen lifts light."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    for plan in writing.plans:
        uv, label = 1000 * plan.path.uv, plan.path.label
        down = np.where(label >= 0, 1.0, np.nan)
        ax.plot(uv[:, 0], uv[:, 1], color="0.8", lw=0.8)
        ax.plot(uv[:, 0] * down, uv[:, 1] * down, "k", lw=1.6)
    ax.set_aspect("equal")
    ax.set_xlabel("pad u (mm)", fontsize=10)
    ax.set_ylabel("pad v (mm)", fontsize=10)
    ax.tick_params(labelsize=9)
    return fig


def figures(data: RealHandsData) -> dict[str, Any]:
    return closed({"examples": plot_examples(data.examples, "BQSUXI"),
                   "pad": plot_pad(data.sentence)})


@register("real_hands", "a letter library learned from 340 human demonstrations, "
                        "judged against held-out people")
def run(scale: str = "default", progress: bool = False) -> Result:
    data = compute(scale, progress)
    return Result(tables=tables(data), figures=figures(data), data=data)

