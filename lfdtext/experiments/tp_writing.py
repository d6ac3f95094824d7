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
are compared with the ideal character path on each pad.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from lfdtext.datasets import POEM_GENERATED, POEM_TAUGHT, load_hanzi_medians
from lfdtext.experiments import Result, Table, check_scale, register, use_cjk_font
from lfdtext.experiments._figures import closed, pyplot
from lfdtext.planar import rotation_2d
from lfdtext.robot import WritingPad, glyph_to_pad, iiwa, inverse_kinematics
from lfdtext.tpgmm import TPGMR, local_views, time_frames
from lfdtext.writing import (StrokeLibrary, character_distance, compose_character,
                             compose_from_parts, learn_from_session, pen_path, poem_layout,
                             synthesize_session)
from lfdtext.writing.tp_strokes import (TPStrokeLibrary, compose_character_tp,
                                        compose_from_parts_tp, pad_frame, stroke_directions,
                                        stroke_frames)

__all__ = ["SETTINGS", "TAUGHT_POSES", "NEW_POSES", "pad_pose", "pad_demonstrations",
           "pad_path_error", "ideal_pad_path", "FRAME_VARIANTS", "PAD_MODELS", "TPWritingData", "compute", "tables", "figures", "run",
           "plot_strokes", "plot_relevance", "plot_characters", "plot_pads"]

SETTINGS = {
    "default": {"repeats": 2, "k": 8, "n_points": 60, "pad_text": "亭台", "n_taught": 4,
                "k_per_stroke": 8, "rate": 25.0},
    "full": {"repeats": 3, "k": 8, "n_points": 60, "pad_text": "亭台六七座", "n_taught": 5,
             "k_per_stroke": 8, "rate": 25.0},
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
#: The stroke frames compared: (orientation, scaling); the first is the chapter's choice.
FRAME_VARIANTS = (("tangent", "chord"), ("tangent", "none"), ("chord", "chord"),
                  ("chord", "none"))
#: The two models of the pad experiment: their frames.
PAD_MODELS = ("pad frame", "pad + base frames")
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


def _inside(pose: tuple, taught: tuple) -> bool:
    """Whether a pose lies inside the box of the taught poses (centre, tilt, turn)."""
    c = np.array([p[0] for p in taught])
    tilt = np.array([p[1] for p in taught])
    turn = np.array([p[2] for p in taught])
    x = np.asarray(pose[0])
    return bool(np.all((x >= c.min(0)) & (x <= c.max(0))) and tilt.min() <= pose[1] <= tilt.max()
                and turn.min() <= pose[2] <= turn.max())


def ideal_pad_path(text: str, rate: float):
    """The ideal timed pen path of ``text`` on a pad (medians, poem layout), a PenPath."""
    centres = poem_layout(len(text), CHAR_SIZE, 5)
    strokes = [glyph_to_pad(m, CHAR_SIZE, centres[i]) for i, c in enumerate(text)
               for m in load_hanzi_medians(c)]
    return pen_path(strokes, rate=rate, speed=0.06, rounding=0.0)


def pad_demonstrations(ideal, pads, random_state: int = 0, arm: Any = None,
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


def pad_path_error(path: np.ndarray, pad: WritingPad, ideal) -> tuple[float, float]:
    """RMS over the whole path and maximum over the pen-down samples of the
    distance (mm) between a world tool path (T, 3) and the ideal path on ``pad``."""
    uv, h = pad.to_pad(path)
    e = np.sqrt(np.sum((uv - ideal.uv) ** 2, axis=1) + (h - ideal.height) ** 2)
    down = ideal.label >= 0
    return float(1e3 * np.sqrt(np.mean(e ** 2))), float(1e3 * e[down].max())


@dataclass
class TPWritingData:
    """What :func:`compute` returns.

    Attributes
    ----------
    settings : dict
        ``SETTINGS[scale]``.
    taught : TaughtStrokes
        The segmented teaching session (as in Part IV).
    dmp_library : StrokeLibrary
        The DMP stroke library of Part IV (K = 20).
    tp_library : TPStrokeLibrary
        One TP-GMR per stroke type, frames turned along the stroke's start
        and end directions and scaled by its chord length.
    variants : dict of (orientation, scaling) -> (TPStrokeLibrary, list of GeneratedCharacter)
        Every choice of :data:`FRAME_VARIANTS` and the second half written with it.
    dmp : list of GeneratedCharacter
        The second half with DMP strokes, as Part IV writes it (strokes with
        corners as chains of primitives).
    dmp_single : list of GeneratedCharacter
        With one DMP primitive per stroke (as the TP-GMR strokes are).
    tp : list of GeneratedCharacter
        The second half with TP-GMR strokes.
    parts_dmp, parts_tp : GeneratedCharacter
        台 from taught parts, DMP and TP-GMR strokes.
    ideal : PenPath
        The ideal pen path of the pad text on a pad.
    taught_pads : list of WritingPad
    demos : ndarray of shape (M, T, 4)
        Tool paths on the taught pads.
    pad_models : dict of str -> TPGMR
        The pad-frame model and the pad + base model.
    new_pads : dict of str -> WritingPad
        The taught pads (``"taught 1"`` ...) and the new poses.
    inside : dict of str -> bool
        Whether each pose lies in the box of the taught poses.
    reproductions : dict of (model, pose) -> ndarray (T, 3)
    pad_errors : dict of (model, pose) -> (rms mm, max mm)
    """

    settings: dict
    taught: Any
    dmp_library: Any
    tp_library: Any
    variants: dict
    dmp: list
    dmp_single: list
    tp: list
    parts_dmp: Any
    parts_tp: Any
    ideal: Any
    taught_pads: list
    demos: np.ndarray
    pad_models: dict
    new_pads: dict
    inside: dict
    reproductions: dict
    pad_errors: dict


@register("tp_writing", "strokes with start and end frames and the pad as a frame (TP-GMR)")
def run(scale: str = "default", progress: bool = False) -> Result:
    """Run the chapter's experiments at ``scale`` ("default" or "full")."""
    data = compute(scale, progress)
    return Result(tables=tables(data), figures=figures(data), data=data)


def compute(scale: str = "default", progress: bool = False) -> TPWritingData:
    """Learn the stroke models, write the second half, and write on new pads."""
    cfg = SETTINGS[check_scale(scale)]
    bar = tqdm(total=3, disable=not progress, desc="tp_writing")
    session = synthesize_session(POEM_TAUGHT, repeats=cfg["repeats"], random_state=0)
    taught = learn_from_session(session)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # EM convergence notes of the DMP library's GMRs
        dmp_lib = StrokeLibrary(20, random_state=0).fit(taught.strokes, taught.kinds,
                                                        taught.durations)
    variants = {}
    for orientation, scaling in FRAME_VARIANTS:
        lib = TPStrokeLibrary(cfg["k"], n_points=cfg["n_points"], scaling=scaling,
                              orientation=orientation, random_state=0).fit(
            taught.strokes, taught.kinds)
        variants[orientation, scaling] = (lib, [compose_character_tp(c, lib)
                                                for c in POEM_GENERATED])
    tp_lib, tp = variants[FRAME_VARIANTS[0]]
    bar.update()
    dmp = [compose_character(c, dmp_lib) for c in POEM_GENERATED]
    dmp_single = [compose_character(c, dmp_lib, compound=False) for c in POEM_GENERATED]
    parts_dmp = compose_from_parts("台", taught.by_char())
    parts_tp = compose_from_parts_tp("台", [taught.by_char(r) for r in range(cfg["repeats"])],
                                     n_components=cfg["k"], n_points=cfg["n_points"],
                                     random_state=0)
    bar.update()

    # 3c: the pad as a frame
    ideal = ideal_pad_path(cfg["pad_text"], cfg["rate"])
    taught_poses = TAUGHT_POSES[:cfg["n_taught"]]
    pads = [pad_pose(*p) for p in taught_poses]
    demos = pad_demonstrations(ideal, pads, random_state=0, arm=iiwa())
    n_strokes = int(ideal.label.max()) + 1
    k = cfg["k_per_stroke"] * n_strokes
    models = {}
    for name, with_base in zip(PAD_MODELS, (False, True)):
        fr = [_pad_frames(p, with_base) for p in pads]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            models[name] = TPGMR(k, in_dims=[0], order="gmr-then-product",
                                 reg_covar=1e-8, max_iter=100, random_state=0).fit(
                demos, np.array([a for a, _ in fr]), np.array([b for _, b in fr]))
    poses = {f"taught {i + 1}": p for i, p in enumerate(taught_poses)}
    poses.update(NEW_POSES)
    new_pads = {name: pad_pose(*p) for name, p in poses.items()}
    inside = {name: _inside(p, taught_poses) for name, p in poses.items()}
    t = demos[0, :, 0]
    reps, errs = {}, {}
    for m, model in models.items():
        for name, pad in new_pads.items():
            A, b = _pad_frames(pad, m != PAD_MODELS[0])
            y = model.predict(t, A, b)
            reps[m, name] = y
            errs[m, name] = pad_path_error(y, pad, ideal)
    bar.update()
    bar.close()
    return TPWritingData(settings=cfg, taught=taught, dmp_library=dmp_lib, tp_library=tp_lib,
                         variants=variants, dmp=dmp, dmp_single=dmp_single, tp=tp,
                         parts_dmp=parts_dmp, parts_tp=parts_tp, ideal=ideal,
                         taught_pads=pads, demos=demos, pad_models=models, new_pads=new_pads,
                         inside=inside, reproductions=reps, pad_errors=errs)


def tables(data: TPWritingData) -> dict[str, Table]:
    """The stroke models, the distance table, the scaling, the pad errors."""
    out: dict[str, Table] = {}
    lib = data.tp_library
    out["stroke_models"] = Table(
        ["type", "repeats taught", "components"],
        [[k, lib.counts_[k], m.tpgmm_.n_components] for k, m in lib.models_.items()],
        caption="TP-GMR stroke models: one per type, start and end frames")
    rows = []
    for g_d, g_s, g_t in zip(data.dmp + [data.parts_dmp], data.dmp_single + [data.parts_dmp],
                             data.tp + [data.parts_tp]):
        rows.append([g_d.char, "parts" if g_d.method == "parts" else "types",
                     len(g_d.strokes), *character_distance(g_d), *character_distance(g_s),
                     *character_distance(g_t)])
    rows.append(["mean", "types", "", *(float(np.mean([r[j] for r in rows[:-1]]))
                                        for j in range(3, 9))])
    out["distances"] = Table(
        ["character", "composed from", "strokes", "DMP (Part IV) d_mean (%)",
         "DMP (Part IV) d_max (%)", "DMP, one per stroke d_mean (%)",
         "DMP, one per stroke d_max (%)", "TP-GMR d_mean (%)", "TP-GMR d_max (%)"], rows,
        caption="Generated strokes against the reference medians (% of the character box)")
    scal = []
    for (orientation, scaling), (_, gens) in data.variants.items():
        d = np.array([character_distance(g) for g in gens])
        scal.append([{"tangent": "start/end directions", "chord": "chord"}[orientation],
                     {"chord": "chord length", "none": "none"}[scaling],
                     float(d[:, 0].mean()), float(d[:, 1].mean())])
    out["frames"] = Table(["frames turned along", "frames scaled by", "mean d_mean (%)",
                           "mean d_max (%)"], scal,
                          caption="TP-GMR strokes of the second half for four choices of "
                                  "the stroke frames (mean over the ten characters)")
    rows = []
    poses = {f"taught {i + 1}": p for i, p in enumerate(TAUGHT_POSES)}
    poses.update(NEW_POSES)
    for name in data.new_pads:
        c, tilt, turn = poses[name]
        r0 = data.pad_errors[PAD_MODELS[0], name]
        r1 = data.pad_errors[PAD_MODELS[1], name]
        rows.append([name, "(" + ", ".join(f"{v:.2f}" for v in c) + ")", tilt, turn,
                     "yes" if data.inside[name] else "no", *r0, *r1])
    out["pad_errors"] = Table(
        ["pad pose", "centre (m)", "tilt (°)", "turn (°)", "inside taught range",
         "pad frame: RMS (mm)", "pad frame: max pen-down (mm)",
         "pad + base: RMS (mm)", "pad + base: max pen-down (mm)"], rows,
        caption=f"Tool path reproduced on pads against the ideal path of "
                f"{data.settings['pad_text']} on each pad")
    return out


def figures(data: TPWritingData) -> dict[str, Any]:
    """Stroke views, frame relevance, the characters, the pads."""
    return closed({"strokes": plot_strokes(data), "relevance": plot_relevance(data),
                   "characters": plot_characters(data), "pads": plot_pads(data)})


_SHOWN = ("horizontal", "left-falling", "cross-folding", "vertical-hooking")


def plot_strokes(data: TPWritingData):
    """Repeats of four stroke types seen from their start frames, and TP-GMR strokes
    for new start and end points."""
    plt = pyplot()
    lib = data.tp_library
    taught = data.taught
    kinds = [k for k in _SHOWN if k in lib.models_]
    fig, axes = plt.subplots(2, len(kinds), figsize=(3.0 * len(kinds), 5.6))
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
        ax.set_title(f"{kind}: {len(members)} repeats\nturned and scaled onto (0,0)-(1,0)",
                     fontsize=9)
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
        ax.set_title("TP-GMR, new start (o) / end (□)", fontsize=9)
        ax.set_aspect("equal")
    fig.tight_layout()
    return fig


def plot_relevance(data: TPWritingData):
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
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_characters(data: TPWritingData):
    """The second half and 台 from parts: DMP strokes (top) and TP-GMR strokes (bottom)."""
    plt = pyplot()
    use_cjk_font()
    gens = [data.dmp + [data.parts_dmp], data.tp + [data.parts_tp]]
    n = len(gens[0])
    fig, axes = plt.subplots(2, n, figsize=(1.25 * n, 3.0))
    for row, (label, gs) in enumerate(zip(("DMP", "TP-GMR"), gens)):
        for j, g in enumerate(gs):
            ax = axes[row, j]
            for m in g.reference:
                ax.plot(m[:, 0], m[:, 1], color="0.82", lw=4, solid_capstyle="round")
            for s in g.strokes:
                ax.plot(s[:, 0], s[:, 1], "C3" if row else "C0", lw=1.4)
            ax.set_xlim(0, 1024)
            ax.set_ylim(-124, 900)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if j == 0:
                ax.set_ylabel(label)
            if row == 0:
                ax.set_title(g.char + (" (parts)" if g.method.startswith("parts") else ""),
                             fontsize=9)
    fig.tight_layout()
    return fig


def plot_pads(data: TPWritingData):
    """Taught pads with their demonstrations, and the reproductions on the new pads."""
    plt = pyplot()
    fig = plt.figure(figsize=(9.0, 4.4))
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
