"""The chapter :doc:`Strokes and pads as frames </notebooks/tp_writing>`: task-parameterised
writing (experiments 3b, 3c).

3b. Strokes with two frames. The teaching session of the poem's first half
is segmented as in Part IV; the repeats of each stroke type are learned as a
time-driven TP-GMM seen from the stroke's start and end frames
(:class:`lfdtext.writing.tp_strokes.TPStrokeLibrary`), and the poem's second
half is written again with TP-GMR strokes, stroke by stroke from the
reference medians' start and end points, beside the DMP strokes of Part IV
(the same session, the same library settings as
:mod:`lfdtext.experiments.writing`). 台 is also composed from taught parts,
each part's strokes a TP-GMR learned from their own repeats. The distances
are :func:`lfdtext.writing.character_distance` (mean and maximum, % of the
character box). The frames' scaling by the stroke's length is compared with
frames that only turn.

3c. The pad as a frame. The tool path (pen tip, 3-D, pen lifts included)
of writing a line of the poem is demonstrated on pads at a few taught poses
(:func:`pad_pose`: centre, tilt, turn in the pad's plane) and learned as a
time-driven TP-GMM with the pad as its frame
(:func:`lfdtext.writing.tp_strokes.pad_frame`), alone or together with the
robot's base frame as a second candidate; the paths reproduced on new pads
(moved, turned, tilted to 30 degrees, and one far outside the taught poses)
are compared with the ideal character path on each pad, over
``n_draws`` independent teaching draws (demonstration noise and EM seed).

What each writer of the second half is given from the target median: its
stroke types (classified from the median) and every stroke's start and end;
the TP-GMR writer ``"target directions"`` also the directions in which each
median stroke leaves its start and reaches its end, and Part IV's DMP chains
the corners of each stroke and the bend of every piece (:data:`GIVEN`). The
frame variant is chosen on validation characters drawn from ``data/hanzi``
(``validation_seed``), never on the ten characters reported.
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from lfdtext.align import resample_arclength
from lfdtext.datasets import POEM_GENERATED, POEM_TAUGHT, hanzi_archive, load_hanzi_medians
from lfdtext.experiments import (Result, Table, check_scale, paired_difference, register,
                                 use_cjk_font)
from lfdtext.experiments._figures import closed, pyplot
from lfdtext.planar import rotation_2d
from lfdtext.robot import WritingPad, glyph_to_pad, iiwa, inverse_kinematics
from lfdtext.tpgmm import TPGMR, local_views, time_frames
from lfdtext.writing import (StrokeLibrary, character_distance, compose_character,
                             compose_from_parts, learn_from_session, pen_path, poem_layout,
                             synthesize_session)
from lfdtext.writing.composition import GeneratedCharacter
from lfdtext.writing.compound import find_corners, turning_angles
from lfdtext.writing.demonstrations import PenPath
from lfdtext.writing.playback import TaughtStrokes
from lfdtext.writing.strokes import classify_stroke
from lfdtext.writing.tp_strokes import (TPStrokeLibrary, compose_character_tp,
                                        compose_from_parts_tp, pad_frame, stroke_directions,
                                        stroke_frames)

__all__ = ["SETTINGS", "TPWritingSettings", "TAUGHT_POSES", "NEW_POSES", "pad_pose",
           "pad_demonstrations", "pad_path_error", "ideal_pad_path", "FRAME_VARIANTS",
           "PAD_MODELS", "WRITERS", "GIVEN", "FrameVariant", "PadDraws", "TPWritingData",
           "validation_characters", "compose_character_tp_ends", "corner_turns", "compute",
           "tables", "figures", "run", "plot_strokes", "plot_relevance", "plot_characters",
           "plot_pads"]

if TYPE_CHECKING:
    from matplotlib.figure import Figure


@dataclass(frozen=True)
class TPWritingSettings:
    """The sizes of one scale of the chapter.

    Attributes
    ----------
    repeats : int
        Repeats of the teaching session.
    k : int
        Components of each stroke type's TP-GMM.
    n_points : int
        Phases a stroke is resampled to.
    pad_text : str
        The characters written on the pads.
    n_taught : int
        Taught pad poses (the first of :data:`TAUGHT_POSES`).
    k_per_stroke : int
        Components of the pad models per stroke of ``pad_text``.
    rate : float
        Samples per second of the pad path.
    n_draws : int
        Independent teaching draws of the pad experiment (seeds 0, 1, ...).
    n_validation : int
        Validation characters the frame variant is chosen on.
    validation_seed : int
        Seed of their draw from ``data/hanzi``.
    """

    repeats: int
    k: int
    n_points: int
    pad_text: str
    n_taught: int
    k_per_stroke: int
    rate: float
    n_draws: int
    n_validation: int
    validation_seed: int


#: One character on four pads keeps ten teaching draws of the pad experiment within
#: the chapter's time (12 s for ten draws of 台 against 10 s for one draw of 亭台).
SETTINGS: dict[str, TPWritingSettings] = {
    "default": TPWritingSettings(repeats=2, k=8, n_points=60, pad_text="台", n_taught=4,
                                 k_per_stroke=8, rate=25.0, n_draws=10, n_validation=10,
                                 validation_seed=100),
    "full": TPWritingSettings(repeats=3, k=8, n_points=60, pad_text="亭台六七座", n_taught=5,
                              k_per_stroke=8, rate=25.0, n_draws=10, n_validation=30,
                              validation_seed=100),
}

#: Taught pad poses: (centre (m), tilt (deg), turn in the pad's plane (deg)).
TAUGHT_POSES = (
    ((0.60, 0.00, 0.25), 25.0, 0.0),
    ((0.55, 0.10, 0.22), 15.0, 10.0),
    ((0.62, -0.10, 0.28), 20.0, -10.0),
    ((0.58, 0.05, 0.30), 5.0, 5.0),
    ((0.64, 0.04, 0.24), 10.0, -5.0),
)
#: New pad poses for reproduction: name -> (centre, tilt, turn).
NEW_POSES = {
    "moved": ((0.57, -0.05, 0.26), 20.0, 0.0),
    "turned 25°": ((0.60, 0.00, 0.25), 25.0, 25.0),
    "tilted 30°": ((0.60, 0.00, 0.25), 30.0, 0.0),
    "far outside": ((0.45, 0.25, 0.15), 30.0, 45.0),
}
#: The stroke frames compared: (orientation, scaling).
FRAME_VARIANTS = (("tangent", "chord"), ("tangent", "none"), ("chord", "chord"),
                  ("chord", "none"))
#: The two models of the pad experiment: their frames.
PAD_MODELS = ("pad frame", "pad + base frames")
#: The writers of the second half, in the order of the tables.
WRITERS = ("DMP, one per stroke", "TP-GMR, chord frames", "TP-GMR, taught turns",
           "TP-GMR, target directions", "DMP chains (Part IV)")
#: What each writer is given from the target median, besides its stroke types.
GIVEN = {
    WRITERS[0]: "start and end of each stroke",
    WRITERS[1]: "start and end of each stroke",
    WRITERS[2]: "start and end of each stroke",
    WRITERS[3]: "start and end, and the directions at both ends",
    WRITERS[4]: "start and end, corners, bend of every piece",
}
CHAR_SIZE = 0.045


def pad_pose(centre: Any, tilt_deg: float, turn_deg: float) -> WritingPad:
    """A pad at ``centre``, tilted by ``tilt_deg`` and turned in its own plane by ``turn_deg``.

    The turn is about the pad's normal: the rotation of
    ``WritingPad(tilt=...)`` times a rotation about its third (normal) axis.
    """
    R = WritingPad(centre=centre, tilt=float(np.deg2rad(tilt_deg))).rotation
    c, s = np.cos(np.deg2rad(turn_deg)), np.sin(np.deg2rad(turn_deg))
    spin = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return WritingPad(centre=centre, rotation=R @ spin)


def _inside(pose: tuple[Any, float, float], taught: Sequence[tuple[Any, float, float]]
            ) -> bool:
    """Whether a pose lies inside the box of the taught poses (centre, tilt, turn)."""
    c = np.array([p[0] for p in taught])
    tilt = np.array([p[1] for p in taught])
    turn = np.array([p[2] for p in taught])
    x = np.asarray(pose[0])
    return bool(np.all((x >= c.min(0)) & (x <= c.max(0))) and tilt.min() <= pose[1] <= tilt.max()
                and turn.min() <= pose[2] <= turn.max())


def ideal_pad_path(text: str, rate: float) -> PenPath:
    """The ideal timed pen path of ``text`` on a pad (medians, poem layout), a PenPath."""
    centres = poem_layout(len(text), CHAR_SIZE, 5)
    strokes = [glyph_to_pad(m, CHAR_SIZE, centres[i]) for i, c in enumerate(text)
               for m in load_hanzi_medians(c)]
    return pen_path(strokes, rate=rate, speed=0.06, rounding=0.0)


def pad_demonstrations(ideal: PenPath, pads: Sequence[WritingPad], random_state: int = 0,
                       arm: Any = None,
                       encoder_noise: float = 2e-5) -> np.ndarray:
    """Tool paths ``[t, x, y, z]`` (M, T, 4) of writing the ideal path on each pad.

    Every demonstration keeps the ideal timing and varies the way a hand
    does, in the pad's plane: a small slant (1.5° sd) and size change (2 %),
    a shift (0.5 mm), a slow wobble (two sines along the path, 0.4 and
    0.3 mm) and the lift heights (10 %). With an ``arm`` the path is then
    recorded through the robot, as in the teaching session of Part IV:
    inverse kinematics with the pen perpendicular to the pad, joint-encoder
    noise (``encoder_noise`` rad), forward kinematics; without one, 0.1 mm
    of position noise is added instead.
    """
    rng = np.random.default_rng(random_state)
    t = ideal.t / ideal.t[-1]
    s = t[:, None]
    out = []
    for pad in pads:
        ang = np.deg2rad(1.5) * rng.standard_normal()
        k = 1.0 + 0.02 * rng.standard_normal()
        Rm = k * rotation_2d(ang)
        wob = (np.sin(3 * np.pi * s) * rng.normal(0.0, 4e-4, 2)
               + np.sin(7 * np.pi * s) * rng.normal(0.0, 3e-4, 2))
        uv = ideal.uv @ Rm.T + rng.normal(0.0, 5e-4, 2) + wob
        h = ideal.height * np.exp(0.1 * rng.standard_normal())
        w = pad.to_world(uv, h)
        if arm is None:
            w = w + 1e-4 * rng.standard_normal((len(t), 3))
        else:
            q = inverse_kinematics(arm, w, axes=pad.pen_axis)
            w = arm.forward_kinematics(q + encoder_noise * rng.standard_normal(q.shape))[0]
        out.append(np.column_stack([t, w]))
    return np.array(out)


def _pad_frames(pad: WritingPad, with_base: bool) -> tuple[np.ndarray, np.ndarray]:
    A, b = pad_frame(pad)
    if not with_base:
        return A[None], b[None]
    A0, b0 = time_frames(np.eye(3), np.zeros(3))
    return np.stack([A, A0]), np.stack([b, b0])


def pad_path_error(path: np.ndarray, pad: WritingPad, ideal: PenPath) -> tuple[float, float]:
    """RMS over the whole path and maximum over the pen-down samples of the
    distance (mm) between a world tool path (T, 3) and the ideal path on ``pad``."""
    uv, h = pad.to_pad(path)
    e = np.sqrt(np.sum((uv - ideal.uv) ** 2, axis=1) + (h - ideal.height) ** 2)
    down = ideal.label >= 0
    return float(1e3 * np.sqrt(np.mean(e ** 2))), float(1e3 * e[down].max())


def validation_characters(n: int, seed: int) -> str:
    """``n`` characters drawn at random (``seed``) from ``data/hanzi``, none of the poem's.

    The frame variant of the stroke models is chosen on them; the chapter
    reports only the ten characters of the poem's second half.
    """
    poem = set(POEM_TAUGHT + POEM_GENERATED)
    pool = [c for c in hanzi_archive()[0] if c not in poem]
    rng = np.random.default_rng(seed)
    return "".join(rng.choice(pool, n, replace=False))


def compose_character_tp_ends(char: str, library: TPStrokeLibrary,
                              medians: Sequence[np.ndarray] | None = None
                              ) -> GeneratedCharacter:
    """``char`` with TP-GMR strokes given only each median stroke's start and end.

    With ``orientation="tangent"`` the frames are the new chord turned by the
    type's mean turns learned from the taught repeats
    (:meth:`lfdtext.writing.tp_strokes.TPStrokeLibrary.generate` without
    directions): the same information from the target as one DMP per stroke
    (the stroke's type, read off the median, and its two ends).

    Parameters
    ----------
    char : str
    library : TPStrokeLibrary
        Fitted.
    medians : sequence of ndarray of shape (n, 2), optional
        The character's medians (default: from ``data/hanzi``).
    """
    if not isinstance(library, TPStrokeLibrary):
        raise TypeError(f"library must be a TPStrokeLibrary, got {type(library).__name__}")
    ref = load_hanzi_medians(char) if medians is None else [np.asarray(m, float)
                                                             for m in medians]
    strokes, kinds = [], []
    for m in ref:
        kind, _ = library.model_for(classify_stroke(m))
        strokes.append(library.generate(kind, m[0], m[-1]))
        kinds.append(kind)
    return GeneratedCharacter(char, strokes, kinds, ref, "tp-gmr")


def _largest_turn_near(points: np.ndarray, corner: np.ndarray, scale: float) -> float:
    s, theta = turning_angles(points, scale=scale)
    at = resample_arclength(points, progress=s / s[-1])
    near = np.linalg.norm(at - corner, axis=1) <= scale
    return float(np.abs(theta[near]).max()) if near.any() else 0.0


def corner_turns(generated: Sequence[GeneratedCharacter], *, scale: float = 60.0,
                 threshold: float = 45.0) -> np.ndarray:
    """The turn at every corner of the target medians and the written stroke's turn there.

    A corner is one of :func:`lfdtext.writing.compound.find_corners` of a
    median stroke; its turn is the largest absolute turning angle
    (:func:`lfdtext.writing.compound.turning_angles`, over ``scale`` glyph
    units) of the median within ``scale`` of the corner, and the written
    stroke's turn the same of the written stroke.

    Returns
    -------
    ndarray of shape (n_corners, 2)
        Degrees: the median's turn and the written stroke's, corner by corner
        in the order of the characters and strokes.
    """
    out = []
    for g in generated:
        for written, median in zip(g.strokes, g.reference):
            for i in find_corners(median, scale=scale, threshold=threshold):
                out.append((_largest_turn_near(median, median[i], scale),
                            _largest_turn_near(written, median[i], scale)))
    return np.array(out, dtype=float).reshape(-1, 2)


@dataclass(frozen=True)
class FrameVariant:
    """One choice of the stroke frames, its library and what it writes.

    Attributes
    ----------
    orientation, scaling : str
        As :class:`lfdtext.writing.tp_strokes.TPStrokeLibrary`.
    library : TPStrokeLibrary
    validation : ndarray of shape (n_validation,)
        Mean distance (% of the box) of every validation character, written
        with the target's directions.
    test : tuple of GeneratedCharacter
        The second half written with it (with the target's directions).
    """

    orientation: str
    scaling: str
    library: TPStrokeLibrary
    validation: np.ndarray
    test: tuple[GeneratedCharacter, ...]


@dataclass(frozen=True)
class PadDraws:
    """The pad experiment over independent teaching draws.

    Attributes
    ----------
    seeds : tuple of int
        Seed of each draw (demonstration noise and EM initialisation).
    rms : dict of (model, pose) -> ndarray of shape (n_draws,)
        RMS error (mm) of the path reproduced on each pad, per draw.
    max_down : dict of (model, pose) -> ndarray of shape (n_draws,)
        Largest pen-down error (mm), per draw.
    """

    seeds: tuple[int, ...]
    rms: dict[tuple[str, str], np.ndarray]
    max_down: dict[tuple[str, str], np.ndarray]


@dataclass(frozen=True)
class TPWritingData:
    """What :func:`compute` returns.

    Attributes
    ----------
    settings : TPWritingSettings
    taught : TaughtStrokes
        The segmented teaching session (as in Part IV).
    dmp_library : StrokeLibrary
        The DMP stroke library of Part IV (K = 20).
    tp_library : TPStrokeLibrary
        The library of the chosen frame variant.
    variants : tuple of FrameVariant
        Every choice of :data:`FRAME_VARIANTS`.
    chosen : tuple of (str, str)
        ``(orientation, scaling)`` of the variant with the lowest mean
        validation distance.
    validation_chars : str
    writers : dict of str -> tuple of GeneratedCharacter
        The second half by each writer of :data:`WRITERS`.
    corners : dict of str -> ndarray of shape (n_corners, 2)
        :func:`corner_turns` of each writer's second half.
    parts_dmp, parts_tp : GeneratedCharacter
        台 from taught parts, DMP chains and TP-GMR strokes.
    ideal : PenPath
        The ideal pen path of the pad text on a pad.
    taught_pads : tuple of WritingPad
    demos : ndarray of shape (M, T, 4)
        Tool paths on the taught pads (draw 0).
    pad_models : dict of str -> TPGMR
        The pad-frame model and the pad + base model (draw 0).
    new_pads : dict of str -> WritingPad
        The taught pads (``"taught 1"`` ...) and the new poses.
    inside : dict of str -> bool
        Whether each pose lies in the box of the taught poses.
    reproductions : dict of (model, pose) -> ndarray of shape (T, 3)
        Draw 0.
    pad_errors : dict of (model, pose) -> (rms mm, max mm)
        Draw 0.
    draws : PadDraws
    """

    settings: TPWritingSettings
    taught: TaughtStrokes
    dmp_library: StrokeLibrary
    tp_library: TPStrokeLibrary
    variants: tuple[FrameVariant, ...]
    chosen: tuple[str, str]
    validation_chars: str
    writers: dict[str, tuple[GeneratedCharacter, ...]]
    corners: dict[str, np.ndarray]
    parts_dmp: GeneratedCharacter
    parts_tp: GeneratedCharacter
    ideal: PenPath
    taught_pads: tuple[WritingPad, ...]
    demos: np.ndarray
    pad_models: dict[str, TPGMR]
    new_pads: dict[str, WritingPad]
    inside: dict[str, bool]
    reproductions: dict[tuple[str, str], np.ndarray]
    pad_errors: dict[tuple[str, str], tuple[float, float]]
    draws: PadDraws

    @property
    def dmp(self) -> tuple[GeneratedCharacter, ...]:
        """The second half by Part IV's DMP chains."""
        return self.writers[WRITERS[4]]

    @property
    def dmp_single(self) -> tuple[GeneratedCharacter, ...]:
        """The second half with one DMP primitive per stroke."""
        return self.writers[WRITERS[0]]

    @property
    def tp(self) -> tuple[GeneratedCharacter, ...]:
        """The second half by the chosen TP-GMR strokes with the target's directions."""
        return self.writers[WRITERS[3]]

    def variant(self, orientation: str, scaling: str) -> FrameVariant:
        """The frame variant ``(orientation, scaling)``."""
        for v in self.variants:
            if (v.orientation, v.scaling) == (orientation, scaling):
                return v
        raise KeyError(f"no frame variant ({orientation!r}, {scaling!r})")


@register("tp_writing", "strokes with start and end frames and the pad as a frame (TP-GMR)")
def run(scale: str = "default", progress: bool = False) -> Result:
    """Run the chapter's experiments at ``scale`` ("default" or "full")."""
    data = compute(scale, progress)
    return Result(tables=tables(data), figures=figures(data), data=data)


def _frame_variants(cfg: TPWritingSettings, taught: TaughtStrokes, validation: str
                    ) -> tuple[FrameVariant, ...]:
    out = []
    for orientation, scaling in FRAME_VARIANTS:
        lib = TPStrokeLibrary(cfg.k, n_points=cfg.n_points, scaling=scaling,
                              orientation=orientation, random_state=0).fit(
            taught.strokes, taught.kinds)
        val = np.array([character_distance(compose_character_tp(c, lib))[0]
                        for c in validation])
        out.append(FrameVariant(orientation, scaling, lib, val,
                                tuple(compose_character_tp(c, lib) for c in POEM_GENERATED)))
    return tuple(out)


def _second_half(cfg: TPWritingSettings, taught: TaughtStrokes, progress: bool = False
                 ) -> dict[str, Any]:
    """3b: the stroke libraries, the frame variants and the writers of the second half."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # EM convergence notes of the DMP library's GMRs
        dmp_lib = StrokeLibrary(20, random_state=0).fit(taught.strokes, taught.kinds,
                                                        taught.durations)
    validation = validation_characters(cfg.n_validation, cfg.validation_seed)
    variants = _frame_variants(cfg, taught, validation)
    best = min(variants, key=lambda v: float(v.validation.mean()))
    chord = next(v for v in variants if v.orientation == "chord" and v.scaling == best.scaling)
    writers = {
        WRITERS[0]: tuple(compose_character(c, dmp_lib, compound=False) for c in POEM_GENERATED),
        WRITERS[1]: tuple(compose_character_tp_ends(c, chord.library) for c in POEM_GENERATED),
        WRITERS[2]: tuple(compose_character_tp_ends(c, best.library) for c in POEM_GENERATED),
        WRITERS[3]: best.test,
        WRITERS[4]: tuple(compose_character(c, dmp_lib) for c in POEM_GENERATED),
    }
    parts_tp = compose_from_parts_tp("台", [taught.by_char(r) for r in range(cfg.repeats)],
                                     n_components=cfg.k, n_points=cfg.n_points,
                                     scaling=best.scaling, orientation=best.orientation,
                                     random_state=0)
    return {"dmp_library": dmp_lib, "tp_library": best.library, "variants": variants,
            "chosen": (best.orientation, best.scaling), "validation_chars": validation,
            "writers": writers,
            "corners": {name: corner_turns(g) for name, g in writers.items()},
            "parts_dmp": compose_from_parts("台", taught.by_char()), "parts_tp": parts_tp}


def _fit_pad_models(demos: np.ndarray, pads: Sequence[WritingPad], k: int, seed: int
                    ) -> dict[str, TPGMR]:
    models = {}
    for name, with_base in zip(PAD_MODELS, (False, True)):
        fr = [_pad_frames(p, with_base) for p in pads]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            models[name] = TPGMR(k, in_dims=[0], order="gmr-then-product",
                                 reg_covar=1e-8, max_iter=100, random_state=seed).fit(
                demos, np.array([a for a, _ in fr]), np.array([b for _, b in fr]))
    return models


def _reproduce(models: dict[str, TPGMR], new_pads: dict[str, WritingPad], t: np.ndarray,
               ideal: PenPath) -> tuple[dict[tuple[str, str], np.ndarray],
                                        dict[tuple[str, str], tuple[float, float]]]:
    reps, errs = {}, {}
    for m, model in models.items():
        for name, pad in new_pads.items():
            A, b = _pad_frames(pad, m != PAD_MODELS[0])
            y = np.asarray(model.predict(t, A, b))
            reps[m, name] = y
            errs[m, name] = pad_path_error(y, pad, ideal)
    return reps, errs


def _pads(cfg: TPWritingSettings, progress: bool = False) -> dict[str, Any]:
    """3c: the pad models over ``cfg.n_draws`` teaching draws; draw 0 kept whole."""
    ideal = ideal_pad_path(cfg.pad_text, cfg.rate)
    taught_poses = TAUGHT_POSES[:cfg.n_taught]
    pads = tuple(pad_pose(*p) for p in taught_poses)
    poses = {f"taught {i + 1}": p for i, p in enumerate(taught_poses)}
    poses.update(NEW_POSES)
    new_pads = {name: pad_pose(*p) for name, p in poses.items()}
    k = cfg.k_per_stroke * (int(ideal.label.max()) + 1)
    arm = iiwa()
    seeds = tuple(range(cfg.n_draws))
    rms: dict[tuple[str, str], list[float]] = {}
    mx: dict[tuple[str, str], list[float]] = {}
    for seed in tqdm(seeds, disable=not progress, desc="pad draws", leave=False):
        demos = pad_demonstrations(ideal, pads, random_state=seed, arm=arm)
        models = _fit_pad_models(demos, pads, k, seed)
        reps, errs = _reproduce(models, new_pads, demos[0, :, 0], ideal)
        for key, (r, m) in errs.items():
            rms.setdefault(key, []).append(r)
            mx.setdefault(key, []).append(m)
        if seed == seeds[0]:
            first = {"demos": demos, "pad_models": models, "reproductions": reps,
                     "pad_errors": errs}
    draws = PadDraws(seeds, {k_: np.array(v) for k_, v in rms.items()},
                     {k_: np.array(v) for k_, v in mx.items()})
    return {"ideal": ideal, "taught_pads": pads, "new_pads": new_pads,
            "inside": {name: _inside(p, taught_poses) for name, p in poses.items()},
            "draws": draws, **first}


def compute(scale: str = "default", progress: bool = False) -> TPWritingData:
    """Learn the stroke models, write the second half, and write on new pads."""
    cfg = SETTINGS[check_scale(scale)]
    bar = tqdm(total=2, disable=not progress, desc="tp_writing")
    session = synthesize_session(POEM_TAUGHT, repeats=cfg.repeats, random_state=0)
    taught = learn_from_session(session)
    half = _second_half(cfg, taught, progress)
    bar.update()
    pads = _pads(cfg, progress)
    bar.update()
    bar.close()
    return TPWritingData(settings=cfg, taught=taught, **half, **pads)


def _poses() -> dict[str, tuple[tuple[float, float, float], float, float]]:
    poses = {f"taught {i + 1}": p for i, p in enumerate(TAUGHT_POSES)}
    poses.update(NEW_POSES)
    return poses


def _distance_table(data: TPWritingData, column: int, name: str) -> Table:
    what = ("mean distance $d_{\\text{mean}}$" if column == 0
            else "largest distance $d_{\\max}$")
    d = {w: np.array([character_distance(g) for g in gens])[:, column]
         for w, gens in data.writers.items()}
    rows: list[Sequence[Any]] = [
        [g.char, len(g.strokes), *(float(d[w][i]) for w in WRITERS)]
        for i, g in enumerate(data.writers[WRITERS[0]])]
    rows.append(["mean", None, *(float(d[w].mean()) for w in WRITERS)])
    return Table(["character", "strokes", *WRITERS], rows, name=name,
                 caption=f"The second half written five ways: {what} to the reference "
                         f"medians (% of the character box); the writers differ in what "
                         f"they are given from the target ({{numref}}`tbl-tpw-writers`)")


def _pad_table(data: TPWritingData) -> Table:
    rows: list[Sequence[Any]] = []
    for pose in data.new_pads:
        a = data.draws.rms[PAD_MODELS[0], pose]
        b = data.draws.rms[PAD_MODELS[1], pose]
        diff = paired_difference(b, a)
        rows.append([pose, float(a.mean()), float(b.mean()), diff.difference.mean,
                     diff.difference.low, diff.difference.high, diff.n - diff.a_lower])
    n = len(data.draws.seeds)
    return Table(["pad pose", "pad frame: RMS (mm)", "pad + base: RMS (mm)",
                  "difference (mm)", "95 % low", "95 % high", f"base worse (of {n})"], rows,
                 name="tbl-tpw-pad-errors",
                 caption=f"Tool path of {data.settings.pad_text} reproduced on each pad "
                         f"against the ideal path on that pad: mean RMS over {n} teaching "
                         f"draws, the paired difference (pad + base minus pad frame) with "
                         f"its 95 % interval, and in how many draws the base frame made "
                         f"it worse")


def tables(data: TPWritingData) -> dict[str, Table]:
    """The stroke models, the writers, the distances, the frames, the pad poses and errors."""
    out: dict[str, Table] = {}
    lib = data.tp_library
    out["stroke_models"] = Table(
        ["type", "repeats taught", "components"],
        [[k, lib.counts_[k], m.tpgmm_.n_components] for k, m in lib.models_.items()],
        caption="TP-GMR stroke models: one per type, start and end frames",
        name="tbl-tpw-stroke-models")
    out["writers"] = Table(["writer", "given from the target median"],
                           [[w, GIVEN[w]] for w in WRITERS], name="tbl-tpw-writers",
                           caption="The five writers of the second half; every writer "
                                   "also uses each stroke's type, read off the median")
    out["distances"] = _distance_table(data, 0, "tbl-tpw-distances")
    out["distances_max"] = _distance_table(data, 1, "tbl-tpw-distances-max")
    scal: list[Sequence[Any]] = []
    for v in data.variants:
        d = np.array([character_distance(g) for g in v.test])
        scal.append([{"tangent": "start/end directions", "chord": "chord"}[v.orientation],
                     {"chord": "chord length", "none": "none"}[v.scaling],
                     "yes" if (v.orientation, v.scaling) == data.chosen else "no",
                     float(d[:, 0].mean()), float(d[:, 1].mean())])
    out["frames"] = Table(["frames turned along", "frames scaled by", "chosen",
                           "mean d_mean (%)", "mean d_max (%)"], scal,
                          labels={"mean d_mean (%)": "mean $d_{\\text{mean}}$ (%)",
                                  "mean d_max (%)": "mean $d_{\\max}$ (%)"},
                          name="tbl-tpw-frames",
                          caption=f"Four choices of the stroke frames, written with the "
                                  f"target's directions: the choice is made on "
                                  f"{len(data.validation_chars)} validation characters "
                                  f"not shown; the distances are those of the second half "
                                  f"(mean over its ten characters)")
    poses = _poses()
    out["pad_poses"] = Table(
        ["pad pose", "centre x (m)", "centre y (m)", "centre z (m)", "tilt (°)", "turn (°)",
         "inside taught range"],
        [[n, *poses[n][0], poses[n][1], poses[n][2], "yes" if data.inside[n] else "no"]
         for n in data.new_pads], name="tbl-tpw-pad-poses",
        caption="The pads: the taught poses and four new ones (the range is the box of "
                "the taught centres, tilts and turns)")
    out["pad_errors"] = _pad_table(data)
    return out


def figures(data: TPWritingData) -> dict[str, Any]:
    """Stroke views, frame relevance, the characters, the pads."""
    return closed({"strokes": plot_strokes(data), "relevance": plot_relevance(data),
                   "characters": plot_characters(data), "pads": plot_pads(data)})


_SHOWN = ("horizontal", "left-falling", "cross-folding", "vertical-hooking")
_SHOWN_STROKES = ("horizontal", "cross-folding", "vertical-hooking")


def plot_strokes(data: TPWritingData) -> "Figure":
    """Repeats of four stroke types seen from their start frames, and TP-GMR strokes
    for new start and end points."""
    plt = pyplot()
    lib = data.tp_library
    taught = data.taught
    kinds = [k for k in _SHOWN_STROKES if k in lib.models_]
    fig, axes = plt.subplots(2, len(kinds), figsize=(2.45 * len(kinds), 5.6))
    axes = np.atleast_2d(axes).reshape(2, -1)
    rng = np.random.default_rng(3)
    for j, kind in enumerate(kinds):
        members = [s for s, k in zip(taught.strokes, taught.kinds) if k == kind]
        ax = axes[0, j]
        for s in members:
            A, b = stroke_frames(s[0], s[-1])          # chord frames: the shape, normalised
            X = np.column_stack([np.zeros(len(s)), s])
            z = local_views(X, A, b)[0]
            ax.plot(z[:, 1], z[:, 2], color="0.6", lw=0.8)
        ax.plot([0, 1], [0, 0], "o", color="C0", ms=4)
        ax.set_title(f"{kind}: {len(members)} repeats\non the unit chord", fontsize=9)
        ax.set_xlim(-0.15, 1.15)
        ax.set_ylim(-0.6, 0.6)
        ax.set_aspect("equal")
        ax = axes[1, j]
        ref = members[0]
        for i in range(4):
            ang = rng.uniform(-0.5, 0.5)
            c = ref[-1] - ref[0]
            R = rotation_2d(ang)
            p0 = rng.uniform(200, 500, 2)
            p1 = p0 + rng.uniform(0.6, 1.4) * (R @ c)
            d0, d1 = stroke_directions(ref)
            y = lib.generate(kind, p0, p1, R @ d0, R @ d1)
            ax.plot(y[:, 0], y[:, 1], color=f"C{i}", lw=1.6)
            ax.plot(*p0, "o", color=f"C{i}", ms=4)
            ax.plot(*p1, "s", color=f"C{i}", ms=4)
        ax.set_title("TP-GMR, new start (o)\nand end (□)", fontsize=9)
        ax.set_aspect("equal")
    fig.tight_layout()
    return fig


def plot_relevance(data: TPWritingData) -> "Figure":
    """Each frame's share of the precision along the stroke, for four types."""
    plt = pyplot()
    lib = data.tp_library
    kinds = [k for k in _SHOWN if k in lib.models_]
    fig, ax = plt.subplots(figsize=(6.2, 3.2))
    t = np.linspace(0.0, 1.0, lib.n_points)
    for i, kind in enumerate(kinds):
        ref = next(s for s, k in zip(data.taught.strokes, data.taught.kinds) if k == kind)
        d0, d1 = stroke_directions(ref)
        A, b = stroke_frames(ref[0], ref[-1], start_direction=d0, end_direction=d1)
        r = lib.models_[kind].frame_relevance(t, A, b)
        ax.plot(t, r[:, 0], color=f"C{i}", label=kind)
    ax.axhline(0.5, color="0.7", lw=0.8)
    ax.set_xlabel("phase t")
    ax.set_ylabel("share of the start frame")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=9)
    fig.tight_layout()
    return fig


def plot_characters(data: TPWritingData) -> "Figure":
    """The second half by four writers, one row each, and 台 from parts in the last two."""
    plt = pyplot()
    use_cjk_font()
    shown = (WRITERS[0], WRITERS[2], WRITERS[3], WRITERS[4])
    extra = {WRITERS[3]: data.parts_tp, WRITERS[4]: data.parts_dmp}
    fig, axes = plt.subplots(len(shown), 1, figsize=(7.4, 0.72 * len(shown) + 0.2))
    step = 1100.0
    for row, (ax, name) in enumerate(zip(axes, shown)):
        gens = list(data.writers[name]) + ([extra[name]] if name in extra else [])
        for j, g in enumerate(gens):
            dx = j * step
            for m in g.reference:
                ax.plot(m[:, 0] + dx, m[:, 1], color="0.82", lw=2.5, solid_capstyle="round")
            for st in g.strokes:
                ax.plot(st[:, 0] + dx, st[:, 1], f"C{row}", lw=0.9)
            if row == 0 or j == len(POEM_GENERATED):
                label = g.char + (" (parts)" if g.method.startswith("parts") else "")
                ax.text(dx + 512, 960, label, ha="center", fontsize=9)
        ax.set_xlim(-40, step * (len(POEM_GENERATED) + 1))
        ax.set_ylim(-124, 1100)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.text(-60, 400, name.replace(", ", ",\n").replace(" (", "\n("), ha="right",
                va="center", fontsize=9)
    fig.subplots_adjust(left=0.17, right=0.99, top=0.99, bottom=0.01, hspace=0.05)
    return fig


def plot_pads(data: TPWritingData) -> "Figure":
    """Taught pads with their demonstrations, and the reproductions on the new pads."""
    plt = pyplot()
    fig = plt.figure(figsize=(7.4, 3.9))
    for col, (title, names) in enumerate((
            ("taught pads and demonstrations", None),
            ("new pads: TP-GMR with the pad frame", list(NEW_POSES)))):
        ax = fig.add_subplot(1, 2, col + 1, projection="3d")
        if names is None:
            items = [(p, d[:, 1:]) for p, d in zip(data.taught_pads, data.demos)]
        else:
            items = [(data.new_pads[n], data.reproductions[PAD_MODELS[0], n]) for n in names]
        for i, (pad, path) in enumerate(items):
            c = pad.corners()
            c = np.vstack([c, c[:1]])
            ax.plot(c[:, 0], c[:, 1], c[:, 2], color=f"C{i}", lw=0.8)
            down = data.ideal.label >= 0
            p = np.where(down[:, None], path, np.nan)
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=f"C{i}", lw=1.0)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.view_init(elev=30, azim=-165)   # from behind the robot, as the writer sees the pad
    fig.tight_layout()
    return fig
