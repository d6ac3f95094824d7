"""Letters learned from people's handwriting.

:class:`LetterLibrary` learns one primitive per letter from several written
samples of it (:class:`~lfdtext.writing.ink.InkSample`: real pen recordings,
such as the 2-D letters of :func:`lfdtext.datasets.load_letters2d` or the ink
of the book's recorder page). Per letter:

1. every sample is put into the letter's unit box: shifted so that the lower
   left corner of its bounding box is the origin, and scaled so that the
   box's larger side is 1;
2. the samples are grouped by their number of strokes, and the most common
   count is kept (a letter's samples written with another number of pen
   lifts are left out, with a :class:`LetterWarning`);
3. stroke by stroke, the shape and the timing are learned apart. The shape
   is a GMR from the fraction of the stroke's length to the pen position,
   fitted to every sample resampled evenly in length, so that the corners of
   samples written at different speeds fall together; the timing is the mean,
   over the samples, of the fraction of the length covered at each fraction
   of the duration. The GMR's mean shape, timed by that mean progress, is the
   letter's stroke, and a :class:`~lfdtext.dmp.DMP` fitted to it is the
   stroke's primitive, as the Chinese strokes of Part IV are learned
   (:class:`lfdtext.writing.strokes.StrokeLibrary`).

:meth:`LetterLibrary.generate` rolls the primitives out and places the letter
at any position and size; :meth:`LetterLibrary.write` lays out a text letter
by letter.
"""
from __future__ import annotations

import warnings
from collections import Counter
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from lfdtext.align import arclength, resample_arclength
from lfdtext.base import BaseEstimator, SaveLoadMixin, check_is_fitted
from lfdtext.datasets import LETTERS, LETTERS2D_DT, load_letters2d
from lfdtext.dmp import DMP
from lfdtext.gmr import GMR
from lfdtext.persistence import SavedState, json_safe_params
from lfdtext.validation import check_float, check_int, check_random_state
from lfdtext.writing.composition import GeneratedCharacter
from lfdtext.writing.ink import InkSample

__all__ = ["LetterWarning", "LetterPrimitive", "LetterLibrary", "letters2d_samples",
           "unit_box", "letter_characters", "LETTER_SIDE"]

#: Larger side, in glyph units (the box is 1024), of a taught letter written in its box: the
#: mean larger side of the medians of the poem's ten taught characters (830; from 734 to 907),
#: so that letters fill a box as the characters do.
LETTER_SIDE = 830.0


class LetterWarning(UserWarning):
    """Some samples of a letter were left out (another number of strokes)."""


def letters2d_samples(letters: str | None = None) -> list[InkSample]:
    """The tablet recordings of :func:`lfdtext.datasets.load_letters2d` as ink samples.

    One single-stroke sample per demonstration, with its time channel
    (``LETTERS2D_DT`` apart), labelled by its upper-case letter.
    """
    names = list(LETTERS if letters is None else letters.upper())
    out = []
    for name in names:
        demos = load_letters2d(name)
        t = np.arange(demos.shape[1]) * LETTERS2D_DT
        out += [InkSample(name, (np.column_stack([d, t]),), ("X", "Y", "T")) for d in demos]
    return out


def unit_box(traces: Sequence[np.ndarray]) -> tuple[np.ndarray, float]:
    """Lower left corner and larger side of the bounding box of ``traces`` (XY columns)."""
    pts = np.concatenate([np.asarray(tr)[:, :2] for tr in traces])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    side = float(np.max(hi - lo))
    if not side > 0:
        raise ValueError("a sample whose points all coincide has no size")
    return lo, side


@dataclass(frozen=True)
class LetterPrimitive:
    """A learned letter.

    Attributes
    ----------
    label : str
    paths : tuple of ndarray (n_points, 2)
        The GMR mean path of each stroke, in the letter's unit box.
    dmps : tuple of DMP
        Fitted to ``paths``, one per stroke.
    durations : ndarray of shape (n_strokes,)
        Mean duration of each stroke (s).
    width : float
        Mean width of the samples' boxes over their larger side.
    n_samples : int
        Samples the letter was learned from.
    """

    label: str
    paths: tuple[np.ndarray, ...]
    dmps: tuple[DMP, ...]
    durations: np.ndarray
    width: float
    n_samples: int

    def generate(self, origin: Any = (0.0, 0.0), size: float = 1.0) -> list[np.ndarray]:
        """The letter's strokes rolled out and placed: box corner ``origin``, larger side ``size``."""
        origin = np.asarray(origin, dtype=float)
        return [origin + size * d.rollout()[1] for d in self.dmps]


class LetterLibrary(SaveLoadMixin, BaseEstimator):
    """One primitive per letter, learned from written samples (see the module docstring).

    The letter's path is its shape run at the mean progress of its samples, Eq.
    :math:numref:`eq-rh-path` of the chapter :doc:`/notebooks/real_hands`.

    Parameters
    ----------
    n_components : int, default 8
        GMR components per stroke.
    n_points : int, default 100
        Samples per stroke after resampling in time.
    n_basis : int, default 30
        DMP basis functions per stroke.
    min_samples : int, default 2
        Fewest samples a letter is learned from; a label with fewer raises.
    random_state : int, Generator or None, default 0
        Seed of the GMRs' initialisation.

    Attributes
    ----------
    letters_ : dict of str to LetterPrimitive

    Notes
    -----
    :meth:`save` keeps each letter's mean paths, durations, width and sample
    count; :meth:`load` refits the DMPs to the paths, which gives the same
    primitives bit for bit (a DMP's fit is deterministic).
    """

    _fitted_attribute = "letters_"

    def __init__(self, n_components: int = 8, *, n_points: int = 100, n_basis: int = 30,
                 min_samples: int = 2,
                 random_state: int | np.random.Generator | None = 0) -> None:
        self.n_components = n_components
        self.n_points = n_points
        self.n_basis = n_basis
        self.min_samples = min_samples
        self.random_state = random_state

    def fit(self, samples: Sequence[InkSample]) -> "LetterLibrary":
        """Learn every label of ``samples``; returns self.

        Raises
        ------
        ValueError
            If ``samples`` is empty or holds something else than
            :class:`~lfdtext.writing.ink.InkSample`, a sample has no label,
            or a label has fewer than ``min_samples`` samples (naming it).
        """
        check_int(self.n_components, "n_components", minimum=1)
        check_int(self.n_points, "n_points", minimum=10, maximum=100_000)
        check_int(self.n_basis, "n_basis", minimum=2, maximum=10_000)
        least = check_int(self.min_samples, "min_samples", minimum=2)
        rng = check_random_state(self.random_state)
        groups = _by_label(samples)
        short = {k: len(v) for k, v in groups.items() if len(v) < least}
        if short:
            raise ValueError(f"samples: at least {least} samples of each letter are needed; "
                             f"too few of {short}")
        self.letters_ = {label: self._fit_letter(label, members, rng)
                         for label, members in sorted(groups.items())}
        return self

    def _fit_letter(self, label: str, members: list[InkSample],
                    rng: np.random.Generator) -> LetterPrimitive:
        counts = Counter(len(s.traces) for s in members)
        n_strokes = max(counts, key=lambda c: (counts[c], -c))
        kept = [s for s in members if len(s.traces) == n_strokes]
        if len(kept) < len(members):
            warnings.warn(f"letter {label!r}: {len(members) - len(kept)} of {len(members)} samples "
                          f"are left out (written in another number of strokes than "
                          f"{n_strokes})", LetterWarning, stacklevel=3)
        if len(kept) < self.min_samples:
            raise ValueError(f"samples: letter {label!r} has only {len(kept)} samples written in "
                             f"{n_strokes} strokes; at least {self.min_samples} are needed")
        boxes = [unit_box(s.traces) for s in kept]
        width = float(np.mean([_width(s, side) for s, (_, side) in zip(kept, boxes)]))
        paths, dmps, durations = [], [], []
        for k in range(n_strokes):
            strokes = [(s.traces[k][:, :2] - lo) / side for s, (lo, side) in zip(kept, boxes)]
            times = [_times(s, k) for s in kept]
            seconds = np.array([t[-1] - t[0] for t in times])
            path = self._mean_path(strokes, times, rng)
            paths.append(path)
            dmps.append(self._dmp(path, float(np.mean(seconds))))
            durations.append(float(np.mean(seconds)))
        return LetterPrimitive(label, tuple(paths), tuple(dmps), np.array(durations), width,
                               len(kept))

    def _mean_path(self, strokes: list[np.ndarray], times: list[np.ndarray],
                   rng: np.random.Generator) -> np.ndarray:
        """The strokes' mean shape, timed by their mean progress; (n_points, 2).

        Shape: a GMR from the fraction of the stroke's length to the pen
        position, fitted to every sample resampled evenly in length (so the
        corners of samples written at different speeds fall together).
        Timing: the mean over the samples of the fraction of length covered
        at each fraction of the stroke's duration.
        """
        n = self.n_points
        u = np.linspace(0.0, 1.0, n)
        shapes = np.array([resample_arclength(s, n) for s in strokes])
        k = min(self.n_components, max(1, n // 5))
        gmr = GMR(k, random_state=rng, reg_covar=1e-6, tol=1e-4, max_iter=300).fit(
            np.tile(u, len(shapes))[:, None], shapes.reshape(-1, 2))
        progress = np.mean([_progress(s, t, u) for s, t in zip(strokes, times)], axis=0)
        return gmr.predict(progress[:, None])

    def _dmp(self, path: np.ndarray, duration: float) -> DMP:
        # the one place that turns a mean stroke into its primitive (fit and load agree)
        t = np.linspace(0.0, duration, len(path))
        return DMP(self.n_basis, scaling="none").fit(t, path)

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays: dict[str, np.ndarray] = {}
        letters = []
        for i, (label, prim) in enumerate(self.letters_.items()):
            letters.append(label)
            arrays[f"{i}.paths"] = np.stack(prim.paths)
            arrays[f"{i}.durations"] = prim.durations
            arrays[f"{i}.width"] = np.array(prim.width)
            arrays[f"{i}.n_samples"] = np.array(prim.n_samples)
        return arrays, {"estimator": json_safe_params(self.get_params()), "letters": letters}

    @classmethod
    def _from_state(cls, state: SavedState) -> "LetterLibrary":
        """The library of a file written by :meth:`save`, every array checked."""
        lib = state.build(cls, state.param("estimator"))
        letters = state.param("letters")
        if not isinstance(letters, list) or not letters or not all(
                isinstance(c, str) and 0 < len(c) <= 64 for c in letters) \
                or len(set(letters)) != len(letters):
            raise ValueError(f"letters must be a list of distinct labels, got {letters!r}")
        n = check_int(lib.n_points, "n_points", minimum=10, maximum=100_000)
        check_int(lib.n_basis, "n_basis", minimum=2, maximum=10_000)
        lib.letters_ = {}
        for i, label in enumerate(letters):
            paths = state.array(f"{i}.paths", (None, n, 2))
            durations = state.positive(f"{i}.durations", (paths.shape[0],))
            if paths.shape[0] < 1:
                raise ValueError(f"{i}.paths: letter {label!r} has no strokes")
            width = state.scalar(f"{i}.width", minimum=0.0)
            count = state.scalar(f"{i}.n_samples", int, minimum=1)
            dmps = tuple(lib._dmp(P, d) for P, d in zip(paths, durations))
            lib.letters_[label] = LetterPrimitive(label, tuple(paths), dmps, durations, width,
                                                  count)
        return lib

    def generate(self, letter: str, origin: Any = (0.0, 0.0), size: float = 1.0
                 ) -> list[np.ndarray]:
        """The strokes of ``letter`` (see :meth:`LetterPrimitive.generate`).

        Raises
        ------
        ValueError
            If ``letter`` was not taught, naming the taught ones.
        """
        check_is_fitted(self, "letters_")
        size = check_float(size, "size", minimum=0.0, strict_minimum=True)
        return self.primitive(letter).generate(origin, size)

    def primitive(self, letter: str) -> LetterPrimitive:
        """The learned primitive of ``letter`` (a ValueError naming the taught letters if none)."""
        check_is_fitted(self, "letters_")
        if letter not in self.letters_:
            raise ValueError(f"letter {letter!r} was not taught; taught: "
                             f"{''.join(sorted(self.letters_))}")
        return self.letters_[letter]

    def check_taught(self, text: str) -> None:
        """Raise a ValueError unless ``text`` is a non-empty string of taught letters
        (and white space); the message names the letters that were not taught."""
        check_is_fitted(self, "letters_")
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"text must be a non-empty string, got {text!r}")
        missing = sorted({c for c in text if not c.isspace() and c not in self.letters_})
        if missing:
            raise ValueError(f"text: the letters {''.join(missing)!r} were not taught; taught: "
                             f"{''.join(sorted(self.letters_))}")

    def write(self, text: str, *, size: float = 1.0, spacing: float = 0.25,
              origin: Any = (0.0, 0.0)) -> list[list[np.ndarray]]:
        """Lay ``text`` out left to right: the strokes of each letter, in writing order.

        A letter's box is ``size`` high at most; letters are ``spacing`` x
        ``size`` apart and a space advances by one ``size``. Every letter of
        ``text`` must have been taught (a ValueError names those that were not).
        """
        check_is_fitted(self, "letters_")
        size = check_float(size, "size", minimum=0.0, strict_minimum=True)
        spacing = check_float(spacing, "spacing", minimum=0.0)
        self.check_taught(text)
        x, y0 = np.asarray(origin, dtype=float)
        out = []
        for c in text:
            if c.isspace():
                x += size
                continue
            prim = self.letters_[c]
            out.append(prim.generate((x, y0), size))
            x += size * (prim.width + spacing)
        return out


def _by_label(samples: Sequence[InkSample]) -> dict[str, list[InkSample]]:
    if isinstance(samples, InkSample) or not len(samples):
        raise ValueError("samples must be a non-empty sequence of InkSample")
    groups: dict[str, list[InkSample]] = {}
    for i, s in enumerate(samples):
        if not isinstance(s, InkSample):
            raise ValueError(f"samples[{i}] must be an InkSample, got {type(s).__name__}")
        if not s.label:
            raise ValueError(f"samples[{i}] has no label: each sample must say what it is")
        groups.setdefault(s.label, []).append(s)
    return groups


def _width(sample: InkSample, side: float) -> float:
    pts = np.concatenate([tr[:, 0] for tr in sample.traces])
    return float(np.ptp(pts)) / side


def _times(sample: InkSample, k: int) -> np.ndarray:
    """Times of stroke ``k``'s points (its time channel, else ``LETTERS2D_DT`` apart).

    A time channel that does not increase over the stroke is not used.
    """
    tr = sample.traces[k]
    if "T" in sample.channels:
        t = tr[:, sample.channels.index("T")]
        if t[-1] > t[0] and np.all(np.diff(t) >= 0):
            return t - t[0]
    return np.arange(len(tr)) * LETTERS2D_DT if len(tr) > 1 else np.array([0.0, LETTERS2D_DT])


def _progress(points: np.ndarray, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Fraction of the stroke's length covered at the fractions ``u`` of its duration."""
    if len(points) < 2:
        return u.copy()
    s = arclength(points)
    if s[-1] <= 0:
        return u.copy()
    return np.interp(u, (t - t[0]) / (t[-1] - t[0]), s / s[-1])


def letter_characters(library: "LetterLibrary", chars: Sequence[str]
                      ) -> list[GeneratedCharacter]:
    """Each letter of ``chars`` as a character in glyph units, for the Chinese pen path.

    The letter's strokes (rolled out in its unit box) are scaled so that their
    larger side is :data:`LETTER_SIDE` glyph units and centred in the glyph
    box; a letter has no reference medians. This is how ``lfdtext write
    --library`` lays out letters.
    """
    from lfdtext.robot.workspace import GLYPH_CENTRE

    done: dict[str, GeneratedCharacter] = {}
    for c in dict.fromkeys(chars):
        strokes = library.generate(c)
        pts = np.concatenate(strokes)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        scale = LETTER_SIDE / max(float(np.max(hi - lo)), 1e-12)
        glyph = [(S - (lo + hi) / 2) * scale + GLYPH_CENTRE for S in strokes]
        done[c] = GeneratedCharacter(c, glyph, ["letter"] * len(glyph), [], method="letter")
    return [done[c] for c in chars]
