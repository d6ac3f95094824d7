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
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from lfdtext.datasets import POEM_GENERATED, POEM_TAUGHT, hanzi_archive, load_hanzi
from lfdtext.experiments import Result, Table, check_scale, register, use_cjk_font
from lfdtext.experiments._figures import pyplot
from lfdtext.writing import (STROKE_TYPES, StrokeLibrary, boundary_errors, character_distance,
                             compose_character, compose_from_parts, learn_from_session,
                             segment_strokes, stroke_distance, synthesize_session)
from lfdtext.writing.compound import HOOK
from lfdtext.writing.teaching import (TeachingSet, choose_teaching_set, learn_teaching_library,
                                      medians_of)

__all__ = ["SETTINGS", "LIBRARY_VARIANTS", "WritingData", "TeachingData", "run", "compute",
           "compute_teaching", "quality_over_characters", "tables", "figures",
           "characters_figure", "quality_figure", "worst_figure", "segmentation_accuracy"]

SETTINGS = {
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


def segmentation_accuracy(session, segments) -> dict[str, Any]:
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


@dataclass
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

    settings: dict
    session: Any
    segments: list
    accuracy: dict
    segmentation_all: list
    segmentation_all_correct: tuple
    taught: Any
    libraries: dict
    component_scores: dict
    library: Any
    generated: list
    parts: Any
    teaching: "TeachingData | None" = None


@dataclass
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
        Per library variant (:data:`LIBRARY_VARIANTS`): the mean distance of
        each character's strokes and its worst stroke's Hausdorff distance
        (% of the box, :func:`lfdtext.writing.character_distance`).
    worst_generated : dict of str -> list of GeneratedCharacter
        Per variant, the ``n_worst`` characters with the largest worst-stroke
        distance, worst first.
    """

    teaching_set: TeachingSet
    library: Any
    taught: Any
    chars: str
    mean: dict
    worst: dict
    worst_generated: dict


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
    seg_all = []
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
    libs = {}
    scores = {}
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
        data.teaching = compute_teaching(data, progress=progress)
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
    worst_gen = {}
    for name, (lib, compound) in variants.items():
        order = np.argsort(-worst[name], kind="stable")[:cfg["n_worst"]]
        worst_gen[name] = [compose_character(chars[i], lib, med[chars[i]], compound=compound)
                           for i in order]
    return TeachingData(teaching_set=ts, library=ext, taught=ext_taught, chars=chars, mean=mean,
                        worst=worst, worst_generated=worst_gen)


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
            rows.append([c, len(k), "?", *[float("nan")] * 5])
    out["segmentation"] = Table(
        ["character", "strokes (true)", "strokes (found)", "start error min (ms)", "start error max (ms)",
         "stop error min (ms)", "stop error max (ms)", "pen-down samples kept, min (%)"],
        rows, caption=f"Segmentation of the teaching session ({cfg['repeats']} repeats, "
                      f"{len(session.t)} samples at {session.rate:g} Hz): per character, over all "
                      "repeats; signed errors, detected minus true (negative: early)")
    out["segmentation_all"] = Table(["character", "strokes", "runs correct", "runs"],
                                    [list(r) for r in data.segmentation_all],
                                    caption="Stroke count found on all 20 characters")
    out["components"] = Table(
        ["K", "horizontal: RMS to repeat mean (unit size)", "generated: mean dist (%)", "generated: max dist (%)"],
        [[K, *v] for K, v in data.component_scores.items()],
        caption="Effect of the number of Gaussians of the time-driven GMR (the second half "
                "written with one primitive per stroke)")
    out["library"] = Table(["type", "repeats taught"],
                           [[k, data.library.counts_.get(k, 0)] for k in STROKE_TYPES],
                           caption="Stroke library: taught repeats per type")
    rows = []
    for g in data.generated + [data.parts]:
        m, M = character_distance(g)
        rows.append([g.char, g.method, len(g.strokes), m, M])
    out["distances"] = Table(["character", "method", "strokes", "mean dist (%)", "max dist (%)"],
                             rows, caption="Generated strokes against the reference medians "
                                           "(% of the character box)")
    if data.teaching is not None:
        out.update(_teaching_tables(data))
    return out


def _teaching_tables(data: WritingData) -> dict[str, Table]:
    """The teaching set, the coverage of stroke kinds and the quality over all characters."""
    td = data.teaching
    ts = td.teaching_set
    rank = {c: i + 1 for i, c in enumerate(ts.common)}
    by_poem = _seen_by(ts, ts.taught)
    seen = set(by_poem)
    rows = []
    for c in ts.added:
        new = [e for e, chars in ts.covered_by.items() if e not in seen and c in chars]
        seen.update(new)
        rows.append([c, rank[c], sum(1 for k in td.taught.chars if k == c) // data.session.repeats,
                     len(new), float(100.0 * sum(ts.share[e] for e in new))])
    out = {"teaching_set": Table(
        ["character", "frequency rank", "strokes", "new contexts", "their share of strokes (%)"],
        rows, caption=f"Characters added to the poem's half by the greedy cover of the "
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
    rows.append([HOOK, float("nan"), 0, 0, 0, int(getattr(poem_lib, "hook_count_", 0)),
                 int(getattr(ext_lib, "hook_count_", 0))])
    out["kind_coverage"] = Table(
        ["kind", "share of strokes (%)", "contexts", "covered by the poem", "covered by the extended set",
         "repeats taught: poem", "repeats taught: extended"],
        rows, caption=f"Coverage of stroke kinds in the {len(ts.common):,} most common characters "
                      "(share: frequency-weighted; contexts: kind x size x direction with at least "
                      f"{100 * data.settings['min_share']:g} % of the strokes; hooks are the final "
                      "pieces of compound strokes and have no share of their own)")
    rows = []
    for name in td.mean:
        m, w = td.mean[name], td.worst[name]
        rows.append([name, *[float(v) for v in np.percentile(m, [50, 90, 99])],
                     *[float(v) for v in np.percentile(w, [50, 90, 99])],
                     float(100.0 * np.mean(w <= 5.0)), float(100.0 * np.mean(w <= 10.0))])
    out["quality"] = Table(
        ["library", "mean dist: median (%)", "mean dist: 90th pct (%)", "mean dist: 99th pct (%)",
         "worst stroke: median (%)", "worst stroke: 90th pct (%)", "worst stroke: 99th pct (%)",
         "characters with worst stroke <= 5 % (%)", "characters with worst stroke <= 10 % (%)"],
        rows, caption=f"Quality over {len(td.chars):,} characters drawn at random (seed "
                      f"{data.settings['quality_seed']}) from data/hanzi: per character, the mean "
                      "distance of its strokes and its worst stroke's Hausdorff distance (% of the box)")
    rows = []
    for name, gens in td.worst_generated.items():
        for r, g in enumerate(gens, start=1):
            d = np.array([stroke_distance(s, m) for s, m in zip(g.strokes, g.reference)])
            k = int(np.argmax(d[:, 1]))
            rows.append([name, r, g.char, float(d[:, 1].max()), float(d[:, 0].mean()), k + 1, g.kinds[k]])
    out["worst"] = Table(["library", "rank", "character", "worst stroke (%)", "mean dist (%)",
                          "worst stroke number", "written with"], rows,
                         caption=f"The {data.settings['n_worst']} characters drawn worst by each library")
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


def quality_figure(teaching: TeachingData, threshold: float = 5.0):
    """Histograms of the worst-stroke Hausdorff distance, one per library variant."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.2))
    top = max(float(w.max()) for w in teaching.worst.values())
    bins = np.linspace(0.0, top * 1.02, 41)
    for k, (name, w) in enumerate(teaching.worst.items()):
        ax.hist(w, bins=bins, histtype="step", lw=1.8, color=f"C{k}",
                label=f"{name} ({100 * np.mean(w <= threshold):.0f} % within {threshold:g} %)")
    ax.axvline(threshold, color="k", ls=":", lw=1)
    ax.set_xlabel("worst stroke of the character, Hausdorff distance (% of the box)")
    ax.set_ylabel("characters")
    ax.set_title(f"{len(teaching.chars):,} characters drawn at random")
    ax.legend(fontsize=8)
    fig.tight_layout()
    plt.close(fig)
    return fig


def worst_figure(teaching: TeachingData, variants: tuple = ("poem", "extended")):
    """The worst-drawn characters of each library (red) over their reference medians (grey)."""
    plt = pyplot()
    use_cjk_font()
    n = max(len(teaching.worst_generated[v]) for v in variants)
    cols = 10
    rows_per = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows_per * len(variants), cols, figsize=(cols * 0.95, rows_per * len(variants) * 1.1),
                             squeeze=False)
    for v, name in enumerate(variants):
        for k in range(rows_per * cols):
            ax = axes[v * rows_per + k // cols, k % cols]
            ax.set_xticks([]); ax.set_yticks([])
            ax.set_xlim(0, 1024); ax.set_ylim(-124, 900); ax.set_aspect("equal")
            gens = teaching.worst_generated[name]
            if k >= len(gens):
                ax.axis("off")
                continue
            g = gens[k]
            for m in g.reference:
                ax.plot(m[:, 0], m[:, 1], color="0.8", lw=3, solid_capstyle="round")
            for s in g.strokes:
                ax.plot(s[:, 0], s[:, 1], "C3", lw=1.2)
            worst = max(stroke_distance(s, m)[1] for s, m in zip(g.strokes, g.reference))
            ax.set_title(f"{worst:.0f} %", fontsize=6)
        axes[v * rows_per, 0].set_ylabel(name, fontsize=7)
    fig.suptitle("Worst drawn characters, worst first (red: written; grey: reference)", fontsize=9)
    fig.tight_layout()
    plt.close(fig)
    return fig


def characters_figure(taught, generated):
    """Fig 6 of the paper: taught characters (top rows) and generated ones (bottom rows)."""
    plt = pyplot()

    use_cjk_font()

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
