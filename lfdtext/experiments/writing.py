"""The writing experiment (Li, Yang & Giannetti 2019), end to end.

1. Synthesise the teaching session of the poem's first half (the iiwa guided
   over the pad, encoders recorded) and segment it by the pen lifts.
2. Check the segmentation on all 20 characters of the poem.
3. Learn the stroke library (DTW + time-driven GMR per type, then DMPs) and
   measure how the number of Gaussians changes the generalised strokes.
4. Write the second half from the library (and 台 from taught components) and
   measure each stroke's distance to the reference median, in % of the box.
"""
from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from tqdm import tqdm

from lfdtext.datasets import POEM_GENERATED, POEM_TAUGHT, load_hanzi
from lfdtext.experiments import Result, Table, register
from lfdtext.writing import (STROKE_TYPES, StrokeLibrary, character_distance, compose_character,
                             compose_from_parts, learn_from_session, segment_strokes,
                             synthesize_session)

__all__ = ["SETTINGS", "run", "segmentation_accuracy"]

SETTINGS = {
    "default": {"repeats": 2, "components": (1, 3, 8, 20), "check_repeats": 1},
    "full": {"repeats": 3, "components": (1, 3, 5, 8, 12, 20, 30), "check_repeats": 3},
}


def segmentation_accuracy(session, segments) -> dict[str, Any]:
    """Compare detected strokes with the session's ground truth."""
    truth = np.array(session.true_strokes)
    found = np.array(segments) if len(segments) else np.zeros((0, 2), int)
    same = len(found) == len(truth)
    out = {"true": len(truth), "found": len(found), "count_ok": same}
    if same:
        err = found - truth
        out.update(start_err=np.abs(err[:, 0]), stop_err=np.abs(err[:, 1]))
    return out


@register("writing", "pen-lift segmentation, GMR/DMP stroke library and new characters (Li et al. 2019)")
def run(scale: str = "default", progress: bool = False) -> Result:
    """Run the writing experiment at ``scale`` ("default" or "full")."""
    cfg = SETTINGS[scale]
    res = Result()
    bar = tqdm(total=5, disable=not progress, desc="writing")

    # 1. teaching session and its segmentation
    session = synthesize_session(POEM_TAUGHT, repeats=cfg["repeats"], random_state=0)
    segs = segment_strokes(session.height)
    acc = segmentation_accuracy(session, segs)
    ms = 1000.0 / session.rate
    rows = []
    for i, c in enumerate(session.text):
        k = np.flatnonzero(session.stroke_char == i)
        if acc["count_ok"]:
            rows.append([c, len(k), len(k), float(acc["start_err"][k].max() * ms),
                         float(acc["stop_err"][k].max() * ms)])
        else:
            rows.append([c, len(k), "?", float("nan"), float("nan")])
    res.tables["segmentation"] = Table(
        ["character", "strokes (true)", "strokes (found)", "max start error (ms)", "max stop error (ms)"],
        rows, caption=f"Segmentation of the teaching session ({cfg['repeats']} repeats, "
                      f"{len(session.t)} samples at {session.rate:g} Hz): per character, over all repeats")
    bar.update()

    # 2. segmentation on all 20 characters (without the robot, three noise seeds)
    rows = []
    n_ok = n_all = 0
    for c in POEM_TAUGHT + POEM_GENERATED:
        oks = []
        for seed in range(cfg["check_repeats"]):
            s = synthesize_session(c, robot=False, random_state=100 + seed)
            a = segmentation_accuracy(s, segment_strokes(s.height))
            oks.append(a["count_ok"])
            n_ok += a["count_ok"]
            n_all += 1
        rows.append([c, len(s.true_strokes), int(sum(oks)), len(oks)])
    res.tables["segmentation_all"] = Table(["character", "strokes", "runs correct", "runs"], rows,
                                           caption="Stroke count found on all 20 characters")
    res.data["segmentation_all_correct"] = (n_ok, n_all)
    bar.update()

    # 3. stroke library and the number of Gaussians
    taught = learn_from_session(session)
    libs = {}
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # EM convergence notes for the small K
        for K in cfg["components"]:
            lib = StrokeLibrary(K, random_state=0).fit(taught.strokes, taught.kinds, taught.durations)
            libs[K] = lib
            gen = [compose_character(c, lib) for c in POEM_GENERATED]
            d = np.array([character_distance(g) for g in gen])
            prim = lib.primitives_["horizontal"]
            rows.append([K, float(np.sqrt(np.mean(np.sum((prim.repeats.mean(0) - (prim.path / prim.chord)) ** 2, -1)))),
                         float(d[:, 0].mean()), float(d[:, 1].max())])
    res.tables["components"] = Table(
        ["K", "horizontal: RMS to repeat mean (unit size)", "generated: mean dist (%)", "generated: max dist (%)"],
        rows, caption="Effect of the number of Gaussians of the time-driven GMR")
    lib = libs[20] if 20 in libs else libs[max(libs)]
    res.tables["library"] = Table(["type", "repeats taught"],
                                  [[k, lib.counts_.get(k, 0)] for k in STROKE_TYPES],
                                  caption="Stroke library: taught repeats per type")
    bar.update()

    # 4. composition of the second half
    generated = [compose_character(c, lib) for c in POEM_GENERATED]
    parts = compose_from_parts("台", taught.by_char())
    rows = []
    for g in generated + [parts]:
        m, M = character_distance(g)
        rows.append([g.char, g.method, len(g.strokes), m, M])
    res.tables["distances"] = Table(["character", "method", "strokes", "mean dist (%)", "max dist (%)"],
                                    rows, caption="Generated strokes against the reference medians "
                                                  "(% of the character box)")
    bar.update()
    res.data.update(session=session, segments=segs, accuracy=acc, taught=taught, libraries=libs,
                    library=lib, generated=generated, parts=parts)
    res.figures["characters"] = characters_figure(taught, generated)
    bar.update()
    bar.close()
    return res


def characters_figure(taught, generated):
    """Fig 6 of the paper: taught characters (top rows) and generated ones (bottom rows)."""
    import matplotlib.pyplot as plt

    ref = load_hanzi()
    by_char = taught.by_char()
    fig, axes = plt.subplots(4, 5, figsize=(9, 7.6))
    for k, c in enumerate(POEM_TAUGHT):
        ax = axes.flat[k]
        for s in by_char[c]:
            ax.plot(s[:, 0], s[:, 1], "k", lw=2.2, solid_capstyle="round")
        ax.set_title(f"taught {k + 1}", fontsize=8)
    for k, g in enumerate(generated):
        ax = axes.flat[10 + k]
        for m in ref[g.char]:
            ax.plot(m[:, 0], m[:, 1], color="0.8", lw=5, solid_capstyle="round")
        for s in g.strokes:
            ax.plot(s[:, 0], s[:, 1], "C3", lw=2.0, solid_capstyle="round")
        ax.set_title(f"generated {k + 11}", fontsize=8)
    for ax in axes.flat:
        ax.set_xlim(0, 1024)
        ax.set_ylim(-124, 900)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle("Taught (black, as recorded) and generated (red, over the reference in grey)")
    fig.tight_layout()
    plt.close(fig)  # kept in Result.figures; not shown by every notebook that runs the experiment
    return fig
