"""``lfdtext teach`` learns a hand from recorded ink; ``lfdtext write --library`` writes with it."""
from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

from lfdtext.cli import LETTER_SIDE, main
from lfdtext.robot import default_pad, iiwa
from lfdtext.writing.hands import LetterLibrary, letters2d_samples
from lfdtext.writing.ink import write_ink


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _one_line_error(err: str, *names: str) -> None:
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err, err
    for name in names:
        assert name in err, err


@pytest.fixture(scope="module")
def taught(tmp_path_factory) -> Path:
    """A library taught from the tablet recordings of L, F and D, through the command."""
    d = tmp_path_factory.mktemp("hand")
    ink = d / "lfd.inkml"
    write_ink(ink, letters2d_samples("LFD"))
    assert main(["teach", str(ink), "--out", str(d / "lfd.npz")]) == 0
    return d / "lfd.npz"


def _polylines(svg: Path) -> list[np.ndarray]:
    text = svg.read_text()
    return [np.array([[float(v) for v in p.split(",")] for p in m.split()])
            for m in re.findall(r'<polyline points="([^"]+)"', text)]


def test_teach_reports_each_letter_and_saves_a_loadable_library(tmp_path, capsys):
    ink = tmp_path / "lfd.json"
    samples = letters2d_samples("LF")
    write_ink(ink, samples)
    lib = tmp_path / "lf.npz"
    assert main(["teach", str(ink), "--out", str(lib)]) == 0
    out = capsys.readouterr().out.splitlines()
    counts = {c: sum(s.label == c for s in samples) for c in "LF"}
    for c in "LF":
        assert f"{c}: learned from {counts[c]} samples, 1 strokes" in out
    loaded = LetterLibrary.load(lib)
    assert sorted(loaded.letters_) == ["F", "L"]
    assert _files(tmp_path) == ["lf.npz", "lfd.json"]


def test_write_with_a_taught_hand_draws_one_path_per_stroke(taught, tmp_path, capsys):
    svg, png = tmp_path / "fld.svg", tmp_path / "fld.png"
    assert main(["write", "FLD", "--library", str(taught), "--svg", str(svg), "--png",
                 str(png)]) == 0
    assert png.stat().st_size > 0
    out = capsys.readouterr().out
    assert "distance" not in out and "F: 1 strokes, a taught letter" in out
    paths = _polylines(svg)
    lib = LetterLibrary.load(taught)
    assert len(paths) == sum(len(lib.letters_[c].paths) for c in "FLD") == 3
    # the letters side by side, left to right, each with its larger side LETTER_SIDE/1024 of the
    # 45 mm box (the pen path rounds nothing: a few tenths of a mm of the rollout's extent)
    lefts = [P[:, 0].min() for P in paths]
    assert lefts == sorted(lefts)
    for c, P in zip("FLD", paths):
        roll = lib.generate(c)[0]
        side = float(np.max(np.ptp(roll, axis=0)))
        np.testing.assert_allclose(np.ptp(P, axis=0), np.ptp(roll, axis=0) / side
                                   * 45.0 * LETTER_SIDE / 1024.0, atol=0.5)


def test_write_with_a_taught_hand_saves_a_timed_trajectory(taught, tmp_path):
    out = tmp_path / "lf.csv"
    assert main(["write", "LF", "--library", str(taught), "--trajectory", str(out),
                 "--rate", "20"]) == 0
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    assert rows[0][0] == "t" and rows[0][-2:] == ["pen_down", "page"]
    assert np.all(np.diff(data[:, 0]) > 0)
    np.testing.assert_allclose(np.diff(data[:, 0]), 1 / 20, atol=1e-4)
    # the pen, by forward kinematics of the saved joints, touches the pad while pen_down says so
    uv, height = default_pad().to_pad(iiwa().forward_kinematics(data[:, 1:8])[0])
    down = data[:, -2] == 1
    assert down.any() and np.all(np.abs(height[down]) < 2e-3)
    assert (tmp_path / "lf.json").exists()


def _recorder_inkml(samples: list[tuple[str, list[np.ndarray]]]) -> str:
    """An InkML file laid out as the book's recorder page writes it (recorder.js, inkml())."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>', '<ink xmlns="http://www.w3.org/2003/InkML">',
           "  <traceFormat>", '    <channel name="X" type="decimal" units="px"/>',
           '    <channel name="Y" type="decimal" units="px"/>',
           '    <channel name="T" type="decimal" units="s"/>',
           '    <channel name="F" type="decimal"/>', "  </traceFormat>"]
    k = 0
    for label, traces in samples:
        out += ["  <traceGroup>", f'    <annotation type="truth">{label}</annotation>']
        for tr in traces:
            pts = ", ".join(f"{x:.2f} {y:.2f} {t:.4f} {f:.3f}" for x, y, t, f in tr)
            out.append(f'    <trace id="t{k}">{pts}</trace>')
            k += 1
        out.append("  </traceGroup>")
    return "\n".join(out + ["</ink>", ""])


def _stroke(a, b, t0: float, rng, n: int = 30) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)[:, None]
    xy = (1 - s) * np.asarray(a, float) + s * np.asarray(b, float) + rng.normal(0, 0.5, (n, 2))
    return np.column_stack([xy, t0 + 0.02 * np.arange(n), np.full(n, 0.5)])


def test_teach_from_the_recorders_inkml(tmp_path, capsys):
    rng = np.random.default_rng(3)
    samples = []
    for j in range(2):   # two samples each: a T of two strokes, an L of one (px, y up)
        dx = 7.0 * j
        samples.append(("T", [_stroke((10 + dx, 100), (90 + dx, 100), 0.0, rng),
                              _stroke((50 + dx, 100), (50 + dx, 10), 1.0, rng)]))
        samples.append(("L", [np.vstack([_stroke((20, 100), (20, 10), 0.0, rng),
                                         _stroke((20, 10), (70, 10), 0.6, rng)[1:]])]))
    ink = tmp_path / "my-hand.inkml"
    ink.write_text(_recorder_inkml(samples))
    lib = tmp_path / "my-hand.npz"
    assert main(["teach", str(ink), "--out", str(lib)]) == 0
    out = capsys.readouterr().out
    assert "T: learned from 2 samples, 2 strokes" in out
    assert "L: learned from 2 samples, 1 strokes" in out
    svg = tmp_path / "tl.svg"
    assert main(["write", "TL T", "--library", str(lib), "--svg", str(svg)]) == 0
    paths = _polylines(svg)
    assert len(paths) == 5
    # the T's bar is horizontal and its stem vertical, as taught
    bar, stem = np.ptp(paths[0], axis=0), np.ptp(paths[1], axis=0)
    assert bar[0] > 5 * bar[1] and stem[1] > 5 * stem[0]


def _teach_mistakes(d: Path) -> list[tuple[list[str], tuple[str, ...]]]:
    one = [s for s in letters2d_samples("LF") if s.label == "L"] + letters2d_samples("F")[:1]
    write_ink(d / "one-f.inkml", one)
    (d / "broken.inkml").write_text("<ink><trace>1 2, 3</trace>")
    (d / "folder.npz").mkdir()
    good = str(d / "one-f.inkml")
    return [
        (["teach", good, "--out", str(d / "lib.npz")], ("'F'", "at least 2")),
        (["teach", str(d / "broken.inkml"), "--out", str(d / "lib.npz")], ("FILE", "broken.inkml")),
        (["teach", str(d / "absent.inkml"), "--out", str(d / "lib.npz")], ("FILE", "absent.inkml")),
        (["teach", str(d / "one-f.txt"), "--out", str(d / "lib.npz")], ("FILE", ".inkml")),
        (["teach", good, "--out", str(d / "missing" / "lib.npz")], ("--out", "does not exist")),
        (["teach", good, "--out", str(d / "folder.npz")], ("--out", "folder")),
        (["teach", good, "--out", str(d / "lib.pkl")], ("--out", ".npz")),
    ]


def test_teach_mistakes_are_one_line_with_exit_2_and_leave_nothing(tmp_path, capsys):
    cases = _teach_mistakes(tmp_path)
    before = _files(tmp_path)
    for argv, names in cases:
        assert main(argv) == 2, argv
        captured = capsys.readouterr()
        _one_line_error(captured.err, *names)
        assert _files(tmp_path) == before, argv


def test_write_library_mistakes_are_one_line_with_exit_2_and_leave_nothing(taught, tmp_path,
                                                                        capsys):
    svg = str(tmp_path / "x.svg")
    lib = str(taught)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    cases = [
        (["write", "FLAX", "--library", lib, "--svg", svg], ("TEXT", "'AX'", "DFL")),
        (["write", "FL", "--library", str(tmp_path / "none.npz"), "--svg", svg], ("--library",)),
        (["write", "FL", "--library", str(tmp_path / "junk.npz"), "--svg", svg], ("--library",)),
        (["write", "FL", "--library", lib, "--teach", "poem", "--svg", svg], ("--teach",)),
        (["write", "FL", "--library", lib, "--no-cache", "--svg", svg], ("--no-cache",)),
        (["write", "FL", "--library", lib, "--cache-dir", str(tmp_path), "--svg", svg],
         ("--cache-dir",)),
        (["write", "FL", "--library", lib, "--svg", str(tmp_path / "missing" / "x.svg")],
         ("--svg",)),
    ]
    before = _files(tmp_path)
    for argv, names in cases:
        assert main(argv) == 2, argv
        _one_line_error(capsys.readouterr().err, *names)
        assert _files(tmp_path) == before, argv
