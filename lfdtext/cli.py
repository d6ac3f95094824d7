"""The ``lfdtext`` command line.

``lfdtext list`` names the experiments; ``lfdtext reproduce CHAPTER [--full]
[--out DIR]`` runs one and writes its tables (CSV, Markdown) and figures (PNG).
Chapters that run a grid of sessions (``pibb``) also take ``--jobs N`` and
``--dask tcp://host:8786`` and keep their finished sessions in ``DIR/sessions``,
so an interrupted run continues where it stopped. ``lfdtext write TEXT`` lets the
iiwa write (``--html``, ``--svg``, ``--png`` save the animation, the pen path and a
figure); the learned stroke library is cached on disk (``--cache-dir``, ``--no-cache``).
A long text flows onto lines and pages; ``--trajectory out.csv`` saves the joint
trajectory, re-timed so that the arm's joint limits hold (``--rate``, ``--margin``,
``--ramp-time``, ``--time-scaling``), ``--pages DIR`` one trajectory per page and ``--speed-figure`` the
joint speeds against the limits. The text is planned, re-timed and written one page at a
time, so that memory stays that of a page however long the text. ``lfdtext teach FILE --out
LIB.npz`` learns a hand's letters from recorded ink (InkML or JSON, as the book's recorder
page writes them); ``lfdtext write TEXT --library LIB.npz`` then writes with those letters,
laid out, timed and saved as the characters are.

Errors: a mistake in the command line (an option out of its range, stated in ``--help``; an
output in a folder that does not exist or cannot be written, onto a folder, or with an
ending it cannot have; a character without stroke data; a text the arm cannot reach; more
work than :data:`MAX_ROWS`; an ink file that cannot be read, a letter with too few samples, a
letter the library lacks) is one line on stderr naming the option, with exit status 2,
found before anything is planned where it can be. Outputs are written to temporary files
beside them and renamed only when every output of the run is complete; on any failure none
is left. Any other failure is an internal error: one line and exit status 1, or its
traceback with ``LFDTEXT_DEBUG=1`` in the environment.
"""
from __future__ import annotations

import argparse
import contextlib
import inspect
import json
import os
import shutil
import sys
import tempfile
import time
import warnings
from dataclasses import replace
from typing import Any, Callable, NoReturn, Sequence

import numpy as np

from lfdtext.datasets import load_hanzi_medians
from lfdtext.experiments import registry, run_experiment
from lfdtext.persistence import new_file_mode
from lfdtext.robot import IKError, default_pad, glyph_to_pad, iiwa
from lfdtext.robot.timing import (JointLimits, TimedTrajectory, binding_limit, iiwa_limits,
                                  plot_joint_speeds,
                                  time_scale, trajectory_header, trajectory_metadata,
                                  write_trajectory_rows)
from lfdtext.robot.workspace import GLYPH_CENTRE
from lfdtext.writing import LibraryCacheWarning, cached_library, character_distance
from lfdtext.writing.composition import GeneratedCharacter, compose_character
from lfdtext.writing.hands import LETTER_SIDE, LetterLibrary, letter_characters
from lfdtext.writing.ink import read_ink
from lfdtext.writing.layout import TextLayout, layout_text
from lfdtext.writing.playback import WritingPlan, iter_page_plans
from lfdtext.writing.teaching import TEACHING_SETS

__all__ = ["main"]


def _cmd_list(args: argparse.Namespace) -> int:
    for name, (summary, _) in registry().items():
        print(f"{name:28s} {summary}")
    return 0


def _experiment_options(run: Callable, args: argparse.Namespace, out: str) -> dict:
    """The generic options (``--jobs``, ``--dask``, the session cache) that ``run`` accepts.

    An experiment that runs a grid of sessions through :func:`lfdtext.sweep.run_grid`
    takes ``n_jobs``, ``dask_address`` and ``cache_dir``; the cache is the folder
    ``sessions`` of the output folder, so a rerun continues an interrupted grid.
    Raises ValueError if an option is given to an experiment that does not take it.
    """
    accepted = set(inspect.signature(run).parameters)
    options: dict = {}
    if args.jobs is not None:
        if args.jobs == 0 or args.jobs < -1:
            raise ValueError(f"--jobs must be a positive number or -1, got {args.jobs}")
        options["n_jobs"] = args.jobs
    if args.dask is not None:
        options["dask_address"] = args.dask
    refused = sorted(k for k in options if k not in accepted)
    if refused:
        flags = {"n_jobs": "--jobs", "dask_address": "--dask"}
        raise ValueError(f"{args.chapter} does not run a grid of sessions; it takes no "
                         + ", ".join(flags[k] for k in refused))
    if "cache_dir" in accepted:
        options["cache_dir"] = os.path.join(out, "sessions")
    return options


def _cmd_reproduce(args: argparse.Namespace) -> int:
    os.environ.setdefault("MPLBACKEND", "Agg")   # before any figure is drawn
    reg = registry()
    chapter = args.chapter if args.chapter in reg else args.chapter.replace("-", "_")
    if chapter not in reg:
        print(f"lfdtext: unknown chapter {args.chapter!r}; choose one of: "
              + ", ".join(reg), file=sys.stderr)
        return 2
    scale = "full" if args.full else "default"
    out = args.out or os.path.join("reproduce", chapter, scale)
    _check_out_folder(out)
    try:
        options = _experiment_options(reg[chapter][1], args, out)
    except ValueError as exc:
        print(f"lfdtext: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    if options:
        result = reg[chapter][1](scale=scale, progress=True, **options)
    else:
        result = run_experiment(chapter, scale=scale, progress=True)
    written = result.save(out)
    for name, table in result.tables.items():
        print(f"\n{table.caption or name}\n{table.to_markdown(book=False)}")
    print(f"\nwrote {len(written)} files to {out} in {time.perf_counter() - t0:.1f} s")
    return 0


#: Ranges (inclusive) of the numeric options of ``lfdtext write``: option, low, high, unit, why.
WRITE_RANGES = {
    "rate": ("--rate", 1.0, 1000.0, "Hz", "the iiwa's FRI interface takes one command per "
             "millisecond at the most"),
    "ramp_time": ("--ramp-time", 0.05, 5.0, "s", "a plausible span for a limit the data "
                  "sheet does not state"),
    "char_size": ("--char-size", 0.01, 0.19, "m", "a larger box does not fit on the A4 pad "
                  "less its 10 mm margins"),
    "pen_speed": ("--pen-speed", 0.005, 0.5, "m/s", "a hand writes at a few cm/s; at 0.005 a "
                  "full page takes at least 7 min"),
}
#: Most rows a trajectory CSV of ``lfdtext write`` may have: 20 million rows of about 270
#: bytes are 5 GB (55 hours of motion at 100 Hz; 10,000 characters at 100 Hz are 8.7 million).
MAX_ROWS = 20_000_000
#: Most characters of a text for the outputs that hold the whole text in memory at once
#: (--html, --png, --speed-figure); the trajectory and pages are written page by page.
MAX_WHOLE_TEXT = 300
#: File name endings each output accepts.
OUTPUT_SUFFIXES = {"--trajectory": (".csv",), "--svg": (".svg",), "--html": (".html", ".htm"),
                   "--png": (".png", ".pdf", ".svg"), "--speed-figure": (".png", ".pdf", ".svg"),
                   "--out": (".npz",)}


class UsageError(ValueError):
    """A mistake in the command line: an option's value, or an output that cannot be written."""


def _range_help(key: str, default: float) -> str:
    flag, lo, hi, unit, why = WRITE_RANGES[key]
    return f"(default {default:g} {unit}; from {lo:g} to {hi:g} {unit}: {why})"


def _check_write_options(args: argparse.Namespace) -> None:
    """UsageError naming the ``lfdtext write`` option whose value is out of its range."""
    for key, (flag, lo, hi, unit, why) in WRITE_RANGES.items():
        value = getattr(args, key)
        if not lo <= value <= hi:   # NaN fails too
            raise UsageError(f"{flag} must be from {lo:g} to {hi:g} {unit} ({why}), got {value:g}")
    if not 0 < args.margin <= 1:
        raise UsageError(f"--margin must be in (0, 1] (the fraction of the limits used), "
                         f"got {args.margin:g}")


def _probe_folder(flag: str, folder: str) -> None:
    """UsageError unless ``folder`` exists and a file can be created in it."""
    if not os.path.isdir(folder):
        raise UsageError(f"{flag}: the folder {folder!r} does not exist")
    try:
        fd, probe = tempfile.mkstemp(prefix=".lfdtext-probe.", dir=folder)
    except OSError as exc:
        raise UsageError(f"{flag}: cannot write in the folder {folder!r} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def _check_out_folder(out: str) -> None:
    """UsageError unless ``out`` is a folder, or can be made inside a writable one."""
    if os.path.exists(out) and not os.path.isdir(out):
        raise UsageError(f"--out: {out!r} is a file, not a folder")
    parent = os.path.abspath(out)
    while not os.path.isdir(parent):   # the nearest existing folder: the rest is created
        if os.path.exists(parent):
            raise UsageError(f"--out: {parent!r} is a file, not a folder")
        parent = os.path.dirname(parent)
    _probe_folder("--out", parent)


def _check_file_output(flag: str, path: str) -> list[str]:
    """UsageError unless ``path`` can become the output ``flag``; the files it will write."""
    suffix = os.path.splitext(path)[1].lower()
    if os.path.isdir(path):
        raise UsageError(f"{flag}: {path!r} is a folder, not a file name")
    if suffix not in OUTPUT_SUFFIXES[flag]:
        raise UsageError(f"{flag}: {path!r} has the ending {suffix or '(none)'!r}; "
                         f"use {' or '.join(OUTPUT_SUFFIXES[flag])}")
    _probe_folder(flag, os.path.dirname(os.path.abspath(path)))
    files = [path]
    if flag == "--trajectory":   # its metadata goes beside it
        side = os.path.splitext(path)[0] + ".json"
        if os.path.isdir(side):
            raise UsageError(f"{flag}: the metadata file {side!r} beside it is a folder")
        files.append(side)
    return files


def _check_write_outputs(args: argparse.Namespace) -> None:
    """UsageError naming the first output option that cannot be written, before any work."""
    claimed: dict[str, str] = {}
    for flag in ("--trajectory", "--svg", "--png", "--html", "--speed-figure", "--pages"):
        path = getattr(args, flag[2:].replace("-", "_"))
        if path is None:
            continue
        if flag == "--pages":
            if os.path.exists(path) and not os.path.isdir(path):
                raise UsageError(f"--pages: {path!r} is a file, not a folder")
            _probe_folder(flag, path if os.path.isdir(path)
                          else os.path.dirname(os.path.abspath(path)))
            files = [path]
        else:
            files = _check_file_output(flag, path)
        for f in files:
            key = os.path.realpath(f)
            if key in claimed:
                raise UsageError(f"{flag} and {claimed[key]} both name {f!r}")
            claimed[key] = flag


def _check_work(args: argparse.Namespace, layout: TextLayout, medians: dict) -> None:
    """UsageError if the run would exceed its budget, before anything is learned or planned.

    The planned pen path lasts at least ``length / pen speed + 0.9 s`` per stroke
    (a stroke's start-up, its pauses, the lift and the touch-down; the length is
    that of the character's medians, which the written strokes follow) and 5 s
    per change of page; the re-timing only slows it down, so that times
    ``--rate`` is about the least number of the trajectory's rows.
    """
    whole = {"--html": args.html, "--png": args.png, "--speed-figure": args.speed_figure}
    for flag, value in whole.items():
        if value is not None and len(layout.chars) > MAX_WHOLE_TEXT:
            raise UsageError(f"{flag} holds the whole text at once and takes at most "
                             f"{MAX_WHOLE_TEXT} characters, got {len(layout.chars)}; "
                             "write the text in parts")
    if not (args.trajectory or args.pages or args.speed_figure):
        return
    per_char = {c: sum(float(np.linalg.norm(np.diff(glyph_to_pad(m, layout.char_size), axis=0),
                                            axis=1).sum()) for m in ms) for c, ms in medians.items()}
    length = sum(per_char[c] for c in layout.chars)
    n_strokes = sum(len(medians[c]) for c in layout.chars)
    seconds = length / args.pen_speed + 0.9 * n_strokes + 5.0 * (layout.n_pages - 1)
    rows = seconds * args.rate
    if rows > MAX_ROWS:
        raise UsageError(f"--rate {args.rate:g} Hz over the at least {seconds:.0f} s of motion "
                         f"this text takes at --pen-speed {args.pen_speed:g} m/s gives at least "
                         f"{rows:.3g} trajectory rows, more than the {MAX_ROWS:,} allowed; "
                         "lower --rate or write the text in parts")


class _Staged:
    """The output files of one run: each written to a temporary file beside it, renamed at the end.

    Nothing reaches an output path before :meth:`commit`, which fsyncs and
    renames every file; if a rename fails there, the outputs already renamed
    are removed again. :meth:`discard` removes the temporary files and any
    folder made for the run.
    """

    def __init__(self) -> None:
        self._files: list[tuple[str, str]] = []
        self._made: list[str] = []
        self._mode = new_file_mode()   # what open() would have given the file

    def file(self, target: str) -> str:
        """A new temporary file in the folder of ``target``, with its ending (for matplotlib)."""
        folder, name = os.path.split(os.path.abspath(target))
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=os.path.splitext(name)[1] or ".tmp",
                                   dir=folder)
        os.close(fd)
        os.chmod(tmp, self._mode)
        self._files.append((tmp, target))
        return tmp

    def folder(self, target: str) -> str:
        """``target``, made for this run if it does not exist."""
        if not os.path.isdir(target):
            os.mkdir(target)
            self._made.append(target)
        return target

    def commit(self) -> None:
        done = []
        try:
            for tmp, target in self._files:
                fd = os.open(tmp, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
                os.replace(tmp, target)
                done.append(target)
        except BaseException:
            for target in done:
                os.unlink(target)
            self.discard()
            raise
        self._files, self._made = [], []

    def discard(self) -> None:
        for tmp, _ in self._files:
            if os.path.exists(tmp):
                os.unlink(tmp)
        for folder in reversed(self._made):
            try:
                os.rmdir(folder)
            except OSError:
                pass
        self._files, self._made = [], []


class _SvgFile:
    """The pen path on the pad as SVG, page by page: one polyline per stroke, in mm (y down).

    The pages of a long text are drawn side by side, each shifted right by the
    pad's width and 20 mm. The polylines go to a scratch file as they come; the
    header, which needs their extent, is written before them at the end.
    """

    def __init__(self, staged: _Staged, path: str, pad_width: float = 0.297) -> None:
        self.tmp = staged.file(path)
        self.body = tempfile.TemporaryFile("w+", encoding="utf-8",
                                           dir=os.path.dirname(self.tmp))
        self.shift = pad_width * 1000.0 + 20.0
        self.lo, self.hi = np.full(2, np.inf), np.full(2, -np.inf)

    def add(self, part: WritingPlan) -> None:
        assert part.page is not None   # iter_page_plans numbers the pages
        uv = part.path.uv * 1000.0
        label = part.path.label
        for k in np.unique(label[label >= 0]):
            idx = np.flatnonzero(label == k)
            S = uv[idx[0]:idx[-1] + 1] + [self.shift * part.page[idx[0]], 0.0]
            self.lo, self.hi = np.minimum(self.lo, S.min(axis=0)), np.maximum(self.hi, S.max(axis=0))
            coords = " ".join(f"{u:.3f},{-v:.3f}" for u, v in S)
            self.body.write(f'<polyline points="{coords}"/>\n')

    def close(self) -> None:
        lo, hi = self.lo - 5.0, self.hi + 5.0
        w, h = hi - lo
        with open(self.tmp, "w", encoding="utf-8") as fh:
            fh.write('<?xml version="1.0" encoding="UTF-8"?>\n'
                     f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.2f}mm" height="{h:.2f}mm" '
                     f'viewBox="{lo[0]:.3f} {-hi[1]:.3f} {w:.3f} {h:.3f}">\n'
                     '<g fill="none" stroke="black" stroke-width="0.8" stroke-linecap="round" '
                     'stroke-linejoin="round">\n')
            self.body.seek(0)
            shutil.copyfileobj(self.body, fh)
            fh.write("</g>\n</svg>\n")
        self.body.close()


def _save_png(gen: list[GeneratedCharacter], path: str, per_row: int = 10) -> None:
    """Each written character (upper row) above its reference medians (lower row), ``per_row`` a line."""
    # lazy: matplotlib costs about half a second to import and only --png needs it
    import matplotlib.pyplot as plt

    from lfdtext.experiments._fonts import use_cjk_font

    cjk = use_cjk_font() is not None
    n = len(gen)
    deck = 2 if any(g.reference for g in gen) else 1   # taught letters have no reference row
    cols, lines = min(n, per_row), -(-n // per_row)
    fig, axes = plt.subplots(deck * lines, cols, figsize=(1.6 * cols + 0.4, 1.7 * deck * lines),
                             squeeze=False)
    for ax in axes[-deck:, n % cols:].ravel() if n % cols else ():
        ax.set_axis_off()   # the unused boxes of a short last line
    for i, g in enumerate(gen):
        top, j = deck * (i // per_row), i % per_row
        rows = ((top, g.strokes, "C0"), (top + 1, g.reference, "0.35"))[:deck]
        for row, strokes, colour in rows:
            ax = axes[row, j]
            for S in strokes:
                ax.plot(S[:, 0], S[:, 1], color=colour, lw=2.0, solid_capstyle="round")
            ax.set_xlim(0, 1024)
            ax.set_ylim(-124, 900)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
        axes[top, j].set_title(g.char if cjk or g.char.isascii() else f"U+{ord(g.char):04X}",
                               fontsize=9)
    for top in range(0, deck * lines, deck):
        axes[top, 0].set_ylabel("written")
        if deck == 2:
            axes[top + 1, 0].set_ylabel("reference")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _timed(part: WritingPlan, limits: JointLimits, args: argparse.Namespace
           ) -> tuple[TimedTrajectory, dict[str, np.ndarray]]:
    """One page's plan re-timed within the joint limits, and its pen_down and page columns."""
    traj = time_scale(part.q, part.dt, limits, margin=args.margin, rate=args.rate,
                      method=args.time_scaling)
    k = np.clip(np.rint(traj.source_time / part.dt).astype(int), 0, len(part.q) - 1)
    assert part.page is not None   # iter_page_plans numbers the pages
    return traj, {"pen_down": part.pen_down[k].astype(int), "page": part.page[k]}


def _write_csv(staged: _Staged, path: str, traj: TimedTrajectory, columns: dict, meta: dict, *,
               totals: dict | None = None) -> None:
    """A trajectory CSV and its JSON beside it, each to a staged temporary file."""
    header = trajectory_header(traj.q.shape[1], columns)
    with open(staged.file(path), "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(header) + "\n")
        write_trajectory_rows(fh, traj, columns=columns)
    _write_json(staged, path, traj, header, meta, totals)


def _write_json(staged: _Staged, path: str, traj: TimedTrajectory, header: list, meta: dict,
                totals: dict | None) -> None:
    info = trajectory_metadata(traj, header, **(totals or {}))
    info.update(meta)
    with open(staged.file(os.path.splitext(path)[0] + ".json"), "w", encoding="utf-8") as fh:
        json.dump(info, fh, indent=1)


class _Totals:
    """Durations and peak ratios over the pages of a trajectory written page by page."""

    def __init__(self) -> None:
        self.rows, self.samples, self.dt = 0, 0, 0.0
        self.rv: np.ndarray | None = None
        self.ra: np.ndarray | None = None
        self.last: TimedTrajectory | None = None

    def add(self, part: WritingPlan, traj: TimedTrajectory) -> None:
        rv, ra = traj.peak_ratios()
        self.rv = rv if self.rv is None else np.maximum(self.rv, rv)
        self.ra = ra if self.ra is None else np.maximum(self.ra, ra)
        self.samples, self.dt = self.samples + len(part.q), part.dt
        self.rows, self.last = self.rows + len(traj.t), traj

    @property
    def duration_before(self) -> float:
        """Planned duration (s): the pages follow each other one planned sample apart."""
        return (self.samples - 1) * self.dt

    @property
    def duration(self) -> float:
        assert self.last is not None, "no page was added"
        return (self.rows - 1) / self.last.rate

    def as_metadata(self) -> dict:
        return {"duration_before": self.duration_before, "duration": self.duration,
                "peak_ratios": (self.rv, self.ra)}


def _joined(trajs: list, starts: list) -> TimedTrajectory:
    """Trajectories timed page by page laid end to end on one grid (for the speed figure)."""
    first = trajs[0]
    rows = sum(len(tr.t) for tr in trajs)
    src = np.concatenate([tr.source_time + s0 for tr, s0 in zip(trajs, starts)])
    pieces = [(a + s0, b + s0, k) for tr, s0 in zip(trajs, starts) for a, b, k in tr.pieces]
    q, qd, qdd = (np.vstack([getattr(tr, name) for tr in trajs]) for name in ("q", "qd", "qdd"))
    return TimedTrajectory(np.arange(rows) / first.rate, q, qd, qdd, src, pieces,
                           first.rate, first.margin, first.limits,
                           starts[-1] + trajs[-1].duration_before)


def _metadata(args: argparse.Namespace) -> dict:
    return {"text": args.text, "char_size_m": args.char_size, "pen_speed_m_s": args.pen_speed,
            "time_scaling": args.time_scaling, "letter_library": args.library,
            "columns_note": "pen_down: 1 while the pen is on the pad; page: the sheet "
                            "written on (from 0), it changes while the arm holds still "
                            "clear of the pad"}


def _stream_pages(args: argparse.Namespace, layout: TextLayout, gen: list, staged: _Staged,
                  stack: contextlib.ExitStack) -> dict:
    """Plan the text page by page, re-time each page and write it out as it comes.

    Only one page's plan and trajectory are held at a time, except for the
    outputs that need the whole text (``--html``, ``--speed-figure``).
    """
    timed = bool(args.trajectory or args.pages or args.speed_figure)
    limits = iiwa_limits(ramp_time=args.ramp_time) if timed else None
    free = None if limits is None else replace(limits, velocity=np.full(7, np.inf),
                                               acceleration=np.full(7, np.inf))
    meta = _metadata(args)
    svg = _SvgFile(staged, args.svg) if args.svg else None
    csv = None
    if args.trajectory:
        csv = stack.enter_context(open(staged.file(args.trajectory), "w", encoding="utf-8",
                                       newline=""))
    pages = staged.folder(args.pages) if args.pages else None
    run: dict[str, Any] = {"totals": _Totals(), "q": [], "traj": [], "planned": [],
                           "start": [], "samples": 0, "pages": 0, "seconds": 0.0,
                           "meta": meta, "svg": svg}
    for part in iter_page_plans(gen, layout, speed=args.pen_speed):
        assert part.page is not None   # iter_page_plans numbers the pages
        p = int(part.page[0])
        run["start"].append(run["samples"] * part.dt)
        run["samples"] += len(part.q)
        run["pages"], run["dt"] = run["pages"] + 1, part.dt
        if svg is not None:
            svg.add(part)
        if args.html:
            run["q"].append(part.q)
        if limits is None:   # not timed
            continue
        t1 = time.perf_counter()
        traj, columns = _timed(part, limits, args)
        run["seconds"] += time.perf_counter() - t1
        totals = run["totals"]
        if csv is not None:
            if totals.rows == 0:
                csv.write(",".join(trajectory_header(traj.q.shape[1], columns)) + "\n")
            write_trajectory_rows(csv, traj, columns=columns, first_row=totals.rows)
            run["header"] = trajectory_header(traj.q.shape[1], columns)
        totals.add(part, traj)
        if pages is not None:
            _write_csv(staged, os.path.join(pages, f"page-{p + 1:02d}.csv"), traj, columns,
                       {**meta, "page": p + 1})
        if args.speed_figure:
            run["traj"].append(traj)
            run["planned"].append(time_scale(part.q, part.dt, free, rate=args.rate))
    return run


def _finish(args: argparse.Namespace, gen: list, staged: _Staged, run: dict) -> list[str]:
    """Write the outputs that need the whole text or its totals; what was written, for the user."""
    saved = []
    if run["svg"] is not None:
        run["svg"].close()
        saved.append(f"pen path in {args.svg}")
    if args.png:
        _save_png(gen, staged.file(args.png))
        saved.append(f"figure in {args.png}")
    if args.html:
        # lazy: the animation loads meshcat, which only --html needs
        from lfdtext.robot.animation import animate

        animate(iiwa(), np.vstack(run["q"]), run["dt"], staged.file(args.html), pad=default_pad(),
                title="".join(g.char for g in gen))
        saved.append(f"animation in {args.html}")
    totals = run["totals"]
    if args.trajectory:
        _write_json(staged, args.trajectory, totals.last, run["header"], run["meta"],
                    totals.as_metadata())
        json_path = os.path.splitext(args.trajectory)[0] + ".json"
        saved.append(f"trajectory in {args.trajectory} (metadata {json_path})")
    if args.pages:
        saved.append(f"{run['pages']} page trajectories in {args.pages}")
    if args.speed_figure:
        import matplotlib.pyplot as plt   # lazy: only the figure needs matplotlib

        traj = _joined(run["traj"], run["start"])
        fig = plot_joint_speeds(traj, traj.limits, planned=_joined(run["planned"], run["start"]))
        fig.savefig(staged.file(args.speed_figure), dpi=120)
        plt.close(fig)
        saved.append(f"joint speeds in {args.speed_figure}")
    return saved


def _report_timing(args: argparse.Namespace, run: dict) -> None:
    totals = run["totals"]
    if totals.last is None:
        return
    joint, kind = binding_limit(totals.rv, totals.ra)
    peak = (totals.rv if kind == "velocity" else totals.ra)[joint]
    slowdown = totals.duration / totals.duration_before if totals.duration_before > 0 else 1.0
    print(f"trajectory within the joint limits: {totals.duration:.1f} s "
          f"({slowdown:.2f} x the planned {totals.duration_before:.1f} s), "
          f"joint {joint + 1} at {100 * peak:.0f} % of its {kind} limit "
          f"(margin {args.margin:g}), {totals.rows} samples, re-timed in {run['seconds']:.1f} s")


def _compose_letters(args: argparse.Namespace, t0: float
                     ) -> tuple[TextLayout, list[GeneratedCharacter]]:
    """``_compose`` for ``--library``: the text written with the letters of a taught hand."""
    try:
        library = LetterLibrary.load(args.library)
    except ValueError as exc:
        raise UsageError(f"--library: {exc}") from None
    try:
        layout = layout_text(args.text, char_size=args.char_size)   # checks the text
        library.check_taught("".join(layout.chars))   # names the letters not taught
    except ValueError as exc:
        raise UsageError(f"TEXT: {str(exc).removeprefix('text: ')}") from None
    gen = letter_characters(library, layout.chars)
    _check_work(args, layout, {g.char: g.strokes for g in gen})   # the strokes stand for medians
    print(f"letter library {args.library} ready in {time.perf_counter() - t0:.1f} s "
          f"({len(library.letters_)} letters: {''.join(sorted(library.letters_))})")
    return layout, gen


def _compose(args: argparse.Namespace, t0: float) -> tuple[TextLayout, list[GeneratedCharacter]]:
    """The text's layout (checked with the size of the work) and its characters written."""
    if args.library is not None:
        return _compose_letters(args, t0)
    try:
        layout = layout_text(args.text, char_size=args.char_size)   # checks the text
        # a character without data fails before any learning
        medians = {c: load_hanzi_medians(c) for c in dict.fromkeys(layout.chars)}
    except ValueError as exc:
        raise UsageError(f"TEXT: {exc}") from None
    _check_work(args, layout, medians)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LibraryCacheWarning)
        library = cached_library(args.cache_dir, use_cache=not args.no_cache,
                                 teach=args.teach or "poem")
    for w in caught:   # a rebuilt cache is news for the user, not a traceback
        print(f"lfdtext write: {w.message}", file=sys.stderr)
    print(f"stroke library ready in {time.perf_counter() - t0:.1f} s")
    return layout, [compose_character(c, library) for c in layout.chars]


def _check_library_options(args: argparse.Namespace) -> None:
    """UsageError naming an option of the Chinese stroke library given with ``--library``."""
    if args.library is None:
        return
    given = {"--teach": args.teach is not None, "--cache-dir": args.cache_dir is not None,
             "--no-cache": args.no_cache}
    for flag, on in given.items():
        if on:
            raise UsageError(f"{flag} chooses the Chinese stroke library and has no use with "
                             f"--library (the letters come from {args.library!r})")


def _report_characters(gen: list) -> None:
    """One line per written character: its strokes and, for a Chinese one, its distance."""
    for g in gen:
        if not g.reference:   # a taught letter has no reference medians
            print(f"{g.char}: {len(g.strokes)} strokes, a taught letter")
            continue
        m, M = character_distance(g)
        print(f"{g.char}: {len(g.strokes)} strokes, distance to the medians mean {m:.2f} %, "
              f"max {M:.2f} % of the box")


def _cmd_write(args: argparse.Namespace) -> int:
    """``lfdtext write``: every check first, then the text page by page, the outputs renamed last."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    t0 = time.perf_counter()
    _check_write_options(args)
    _check_library_options(args)
    _check_write_outputs(args)
    if args.cache_dir is not None and os.path.exists(args.cache_dir) \
            and not os.path.isdir(args.cache_dir):
        raise UsageError(f"--cache-dir: {args.cache_dir!r} is a file, not a folder")
    layout, gen = _compose(args, t0)
    staged = _Staged()
    try:
        try:
            with contextlib.ExitStack() as stack:
                run = _stream_pages(args, layout, gen, staged, stack)
        except IKError as exc:   # a character the arm cannot reach: the text or --char-size
            raise UsageError(str(exc)) from None
        saved = _finish(args, gen, staged, run)
        staged.commit()
    except BaseException:
        staged.discard()
        raise
    print(f"planned {run['samples'] * run['dt'] - run['dt']:.1f} s of writing on "
          f"{run['pages']} page(s) ({run['samples']} joint samples)")
    _report_timing(args, run)
    _report_characters(gen)
    where = "".join(f", {s}" for s in saved)
    print(f"wrote {len(gen)} character(s) in {time.perf_counter() - t0:.1f} s{where}")
    return 0


def _cmd_teach(args: argparse.Namespace) -> int:
    """``lfdtext teach``: read the ink, learn one primitive per letter, save the library."""
    t0 = time.perf_counter()
    _check_file_output("--out", args.out)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            samples = read_ink(args.file)   # its errors name the file
        except ValueError as exc:
            raise UsageError(f"FILE: {exc}") from None
        try:
            library = LetterLibrary().fit(samples)
        except ValueError as exc:   # names the letter with too few samples
            raise UsageError(f"FILE {args.file!r}: {exc}") from None
    for w in caught:   # samples left out, channels dropped: news for the user
        print(f"lfdtext teach: {w.message}", file=sys.stderr)
    for label, prim in library.letters_.items():
        print(f"{label}: learned from {prim.n_samples} samples, {len(prim.paths)} strokes")
    written = library.save(args.out)
    print(f"wrote {len(library.letters_)} letters to {written} in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (the usage is left to ``--help``)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="lfdtext", description=__doc__.splitlines()[0],
                epilog="A mistake in the command line is reported in one line with exit status 2, "
                       "before any output is written; an unexpected failure in one line with "
                       "exit status 1 (LFDTEXT_DEBUG=1 shows its traceback).")
    sub = p.add_subparsers(dest="command", required=True)
    sp = sub.add_parser("list", help="list the reproducible experiments")
    sp.set_defaults(func=_cmd_list)
    sp = sub.add_parser("reproduce", help="run one chapter's experiment")
    sp.add_argument("chapter", help="chapter name, as its notebook (see 'lfdtext list')")
    sp.add_argument("--full", action="store_true", help="run at the paper's full scale")
    sp.add_argument("--out", default=None, help="output folder (default reproduce/CHAPTER/SCALE)")
    sp.add_argument("--jobs", type=int, default=None, metavar="N",
                    help="run a chapter's grid of sessions on N processes (-1: all cores)")
    sp.add_argument("--dask", default=None, metavar="ADDRESS",
                    help="run a chapter's grid of sessions on a Dask scheduler "
                         "(e.g. tcp://host:8786)")
    sp.set_defaults(func=_cmd_reproduce)
    _add_write_parser(sub)
    _add_teach_parser(sub)
    return p


def _add_teach_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    sp = sub.add_parser("teach", help="learn a hand's letters from recorded ink, for "
                                      "'lfdtext write --library'")
    sp.add_argument("file", metavar="FILE",
                    help="the recorded samples: InkML (.inkml, .xml, as the book's recorder "
                         "page writes them) or the package's JSON form (.json); at least 2 "
                         "samples of each letter")
    sp.add_argument("--out", required=True, metavar="LIB.npz",
                    help="the letter library to write (.npz), replaced only by a complete file")
    sp.set_defaults(func=_cmd_teach)


def _add_write_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    sp = sub.add_parser("write", help="let the iiwa write characters from the learned strokes")
    sp.add_argument("text", help="characters to write (any of the 9,574 in data/hanzi)")
    sp.add_argument("--html", default=None,
                    help=f"save the meshcat animation to this .html file (texts of up to "
                         f"{MAX_WHOLE_TEXT} characters)")
    sp.add_argument("--svg", default=None, help="save the pen path on the pad (mm) to this .svg file")
    sp.add_argument("--png", default=None,
                    help="save a figure of the written text beside the reference medians "
                         f"(.png, .pdf or .svg; texts of up to {MAX_WHOLE_TEXT} characters)")
    sp.add_argument("--cache-dir", default=None, metavar="DIR",
                    help="folder of the learned stroke library (default $XDG_CACHE_HOME/lfdtext "
                         "or ~/.cache/lfdtext)")
    sp.add_argument("--no-cache", action="store_true",
                    help="learn the stroke library afresh; read and write no cache file")
    sp.add_argument("--teach", choices=TEACHING_SETS, default=None,
                    help="teaching set the stroke library is learned from: the poem's first half "
                         "(default poem) or the extended set that covers the stroke contexts of "
                         "common characters (its first run takes a few minutes; then it is cached)")
    sp.add_argument("--library", default=None, metavar="LIB.npz",
                    help="write TEXT with the letters of this hand, taught by 'lfdtext teach', "
                         "instead of the Chinese strokes: each letter fills its box as a "
                         "character does and follows the same pen path, timing and outputs "
                         "(--png shows no reference row, the report no distance); a letter the "
                         "library lacks is refused, and so are --teach, --cache-dir and "
                         "--no-cache, which choose the Chinese library")
    sp.add_argument("--char-size", type=float, default=0.045, metavar="M",
                    help="side of a character box on the pad in m " + _range_help("char_size", 0.045)
                         + "; sets how many characters fit on a line and lines on a page")
    sp.add_argument("--pen-speed", type=float, default=0.06, metavar="M/S",
                    help="mean writing speed of the pen " + _range_help("pen_speed", 0.06))
    sp.add_argument("--trajectory", default=None, metavar="CSV",
                    help="save the joint trajectory (t, q1..q7, qd1..qd7, qdd1..qdd7, pen_down, "
                         "page; s, rad, rad/s, rad/s^2) to this .csv file, written page by page, "
                         "its metadata (limits, margin, units, version) beside it as JSON; at most "
                         f"{MAX_ROWS:,} rows")
    sp.add_argument("--pages", default=None, metavar="DIR",
                    help="save one trajectory per page (page-01.csv, ...) in this folder")
    sp.add_argument("--rate", type=float, default=100.0, metavar="HZ",
                    help="sampling rate of the saved trajectory " + _range_help("rate", 100.0))
    sp.add_argument("--margin", type=float, default=0.9,
                    help="fraction in (0, 1] of the joint speed and acceleration limits the "
                         "trajectory may use (default 0.9)")
    sp.add_argument("--ramp-time", type=float, default=0.5, metavar="S",
                    help="acceleration limit as the time a joint may take to reach its "
                         "data-sheet speed " + _range_help("ramp_time", 0.5))
    sp.add_argument("--time-scaling", choices=("profile", "uniform"), default="profile",
                    help="slow down only where a limit binds (profile, default) or each "
                         "piece between pauses as a whole (uniform)")
    sp.add_argument("--speed-figure", default=None, metavar="PNG",
                    help="save a figure of the joint speeds and accelerations against the limits "
                         f"(.png, .pdf or .svg; texts of up to {MAX_WHOLE_TEXT} characters)")
    sp.set_defaults(func=_cmd_write)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lfdtext`` console script.

    Returns 0 on success and 2 for a mistake in the command line (a bad value,
    an output that cannot be written, a character without stroke data, a text
    the arm cannot reach), reported in one line on stderr before any output is
    written. Any other failure is reported in one line with status 1 (130 when
    interrupted) and the outputs of the run are removed; with the environment
    variable ``LFDTEXT_DEBUG=1`` it is raised with its traceback instead.
    """
    args = build_parser().parse_args(argv)
    where = f"lfdtext {args.command}"
    try:
        return int(args.func(args))
    except UsageError as exc:
        print(f"{where}: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{where}: interrupted; no output of this run was kept", file=sys.stderr)
        return 130
    except Exception as exc:
        if os.environ.get("LFDTEXT_DEBUG") == "1":
            raise
        print(f"{where}: internal error, {type(exc).__name__}: {_one_line(exc)} "
              "(set LFDTEXT_DEBUG=1 to see the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
