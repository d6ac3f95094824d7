"""Every mistake on the ``lfdtext write`` command line: one line naming the option, exit 2, no output."""
from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lfdtext.cli as cli
import lfdtext.writing.playback as playback
from lfdtext.cli import main
from lfdtext.writing import cached_library
from lfdtext.writing.composition import compose_character
from lfdtext.writing.layout import layout_text


@pytest.fixture(scope="module")
def library():
    return cached_library()


@pytest.fixture()
def spied_library(monkeypatch, library):
    """The cached library handed to the command without reading the cache again."""
    monkeypatch.setattr(cli, "cached_library", lambda *a, **k: library)
    return library


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _one_line_error(err: str, flag: str) -> None:
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err and flag in err, err


def _setup(tmp_path: Path) -> None:
    (tmp_path / "out.csv").mkdir()          # a folder where a file is asked for
    (tmp_path / "file").write_text("x")     # a file where a folder is asked for


MISTAKES = [
    # outputs into a folder that does not exist
    (["--trajectory", "{d}/missing/t.csv"], "--trajectory"),
    (["--svg", "{d}/missing/p.svg"], "--svg"),
    (["--png", "{d}/missing/p.png"], "--png"),
    (["--speed-figure", "{d}/missing/s.png"], "--speed-figure"),
    (["--html", "{d}/missing/a.html"], "--html"),
    (["--pages", "{d}/missing/pages"], "--pages"),
    # onto a folder, and a folder onto a file
    (["--trajectory", "{d}/out.csv"], "--trajectory"),
    (["--svg", "{d}"], "--svg"),
    (["--png", "{d}"], "--png"),
    (["--speed-figure", "{d}"], "--speed-figure"),
    (["--pages", "{d}/file"], "--pages"),
    # into a folder no file can be made in (even by root)
    (["--trajectory", "/proc/t.csv"], "--trajectory"),
    (["--svg", "/proc/p.svg"], "--svg"),
    (["--png", "/sys/p.png"], "--png"),
    (["--speed-figure", "/proc/s.png"], "--speed-figure"),
    # endings the output cannot have
    (["--png", "{d}/x.xyz"], "--png"),
    (["--speed-figure", "{d}/x"], "--speed-figure"),
    (["--svg", "{d}/x.png"], "--svg"),
    (["--trajectory", "{d}/t.json"], "--trajectory"),
    (["--html", "{d}/a.txt"], "--html"),
    # two outputs on one file
    (["--svg", "{d}/a.svg", "--png", "{d}/a.svg"], "--png"),
    (["--trajectory", "{d}/t.csv", "--pages", "{d}/t.csv"], "--pages"),
    # numbers out of their ranges
    (["--rate", "20000"], "--rate"),
    (["--rate", "1e9"], "--rate"),
    (["--rate", "0.5"], "--rate"),
    (["--rate", "nan"], "--rate"),
    (["--rate", "-5"], "--rate"),
    (["--pen-speed", "1e-7"], "--pen-speed"),
    (["--pen-speed", "inf"], "--pen-speed"),
    (["--ramp-time", "0"], "--ramp-time"),
    (["--ramp-time", "1e6"], "--ramp-time"),
    (["--char-size", "0.5"], "--char-size"),
    (["--char-size", "1e-4"], "--char-size"),
    (["--margin", "0"], "--margin"),
    (["--margin", "1.5"], "--margin"),
    (["--margin", "nan"], "--margin"),
]


@pytest.mark.parametrize("extra, flag", MISTAKES, ids=[" ".join(m[0]) for m in MISTAKES])
def test_a_mistake_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, monkeypatch,
                                                          extra, flag):
    _setup(tmp_path)
    before = _files(tmp_path)
    monkeypatch.setattr(cli, "cached_library", lambda *a, **k: pytest.fail("checked too late"))
    argv = ["write", "十", "--trajectory", str(tmp_path / "t.csv")] if flag != "--trajectory" \
        else ["write", "十"]
    argv += [a.format(d=tmp_path) for a in extra]
    assert main(argv) == 2
    out = capsys.readouterr()
    _one_line_error(out.err, flag)
    assert out.err.startswith("lfdtext write: ")
    assert _files(tmp_path) == before


@pytest.mark.parametrize("extra, flag", [(["--rate", "abc"], "--rate"),
                                         (["--time-scaling", "fast"], "--time-scaling"),
                                         (["--bogus"], "--bogus")])
def test_a_value_argparse_refuses_is_one_line_too(capsys, extra, flag):
    with pytest.raises(SystemExit) as exc:
        main(["write", "十", *extra])
    assert exc.value.code == 2
    _one_line_error(capsys.readouterr().err, flag)


@pytest.mark.parametrize("text, what", [("", "TEXT"), ("   ", "TEXT"), ("十a", "'a'")])
def test_a_text_without_characters_or_data(tmp_path, capsys, text, what):
    assert main(["write", text, "--trajectory", str(tmp_path / "t.csv")]) == 2
    _one_line_error(capsys.readouterr().err, what)
    assert _files(tmp_path) == []


def test_the_size_of_the_work_is_checked_before_learning(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cli, "cached_library",
                        lambda *a, **k: pytest.fail("learned before the budget was checked"))
    monkeypatch.setattr(cli, "MAX_ROWS", 1000)   # "十" at 1 kHz: two strokes, at least 1.8 s
    assert main(["write", "十", "--trajectory", str(tmp_path / "t.csv"), "--rate", "1000"]) == 2
    _one_line_error(capsys.readouterr().err, "--rate")
    monkeypatch.setattr(cli, "MAX_WHOLE_TEXT", 1)
    for flag, name in (("--png", "p.png"), ("--html", "a.html"), ("--speed-figure", "s.png")):
        assert main(["write", "十人", flag, str(tmp_path / name)]) == 2
        _one_line_error(capsys.readouterr().err, flag)
    assert _files(tmp_path) == []


def test_a_late_failure_removes_the_outputs_already_made(tmp_path, capsys, monkeypatch,
                                                         spied_library):
    """The speed figure is drawn last: when it fails, the CSV and SVG written before it go too."""
    def broken(*args, **kwargs):
        raise RuntimeError("figure\nbroken")

    monkeypatch.setattr(cli, "plot_joint_speeds", broken)
    (tmp_path / "t.csv").write_text("an older file\n")
    argv = ["write", "十", "--trajectory", str(tmp_path / "t.csv"), "--svg", str(tmp_path / "p.svg"),
            "--pages", str(tmp_path / "pages"), "--speed-figure", str(tmp_path / "s.png"),
            "--rate", "20"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    _one_line_error(err, "RuntimeError")
    assert "internal error" in err and "LFDTEXT_DEBUG" in err and "figure broken" in err
    assert _files(tmp_path) == ["t.csv"] and (tmp_path / "t.csv").read_text() == "an older file\n"
    monkeypatch.setenv("LFDTEXT_DEBUG", "1")   # an internal error keeps its traceback on demand
    with pytest.raises(RuntimeError, match="broken"):
        main(argv)
    assert _files(tmp_path) == ["t.csv"]


def test_the_console_script_exits_2_with_one_line(tmp_path):
    cmd = [sys.executable, "-m", "lfdtext.cli", "write", "十", "--png", str(tmp_path / "x.xyz")]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "MPLBACKEND": "Agg"})
    assert run.returncode == 2 and run.stdout == ""
    _one_line_error(run.stderr, "--png")
    assert _files(tmp_path) == []


def test_the_ranges_are_in_the_help(capsys):
    with pytest.raises(SystemExit):
        main(["write", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for flag, lo, hi, unit, _ in cli.WRITE_RANGES.values():
        assert f"from {lo:g} to {hi:g} {unit}" in text, flag


def test_a_long_text_is_planned_and_timed_one_page_at_a_time(tmp_path, capsys, monkeypatch,
                                                            spied_library, library):
    """Each call of the re-timing gets one page; the CSV's time column rises sample by sample."""
    text = "一二三十人八九七" * 15   # 120 characters, 8 pages
    layout = layout_text(text)
    calls = []
    real = cli.time_scale

    def spy(q, *args, **kwargs):
        calls.append(len(q))
        return real(q, *args, **kwargs)

    monkeypatch.setattr(cli, "time_scale", spy)
    out, pages = tmp_path / "long.csv", tmp_path / "pages"
    assert main(["write", text, "--trajectory", str(out), "--pages", str(pages), "--rate", "10"]) == 0
    assert len(calls) == layout.n_pages >= 8
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))[1:]
    t = np.array([r[0] for r in rows], dtype=float)
    assert len(set(r[0] for r in rows)) == len(rows)   # no two times print alike
    np.testing.assert_allclose(np.diff(t), 0.1, atol=1e-9)
    assert len(rows) == sum(1 for _ in _page_rows(pages))
    assert max(calls) < 2.0 * sum(calls) / len(calls)   # a page, never the text
    # the planner solves the IK of a page only when it is reached
    gen = [compose_character(c, library) for c in layout.chars]
    solved = []
    real_plan = playback.plan_writing
    monkeypatch.setattr(playback, "plan_writing",
                        lambda chars, **kw: solved.append(len(chars)) or real_plan(chars, **kw))
    parts = playback.iter_page_plans(gen, layout)
    assert solved == []
    first = next(parts)
    assert solved == [len(layout.on_page(0))] and np.all(first.page == 0)


def _page_rows(folder: Path):
    for f in sorted(folder.glob("page-*.csv")):
        with open(f, newline="") as fh:
            yield from list(csv.reader(fh))[1:]


@pytest.mark.parametrize("where", ["a file", "under a file"])
def test_reproduce_checks_its_output_folder_first(tmp_path, capsys, monkeypatch, where):
    """`lfdtext reproduce --out` onto or under a file: one line, exit 2, before any run."""
    ran = []
    monkeypatch.setattr(cli, "run_experiment", lambda *a, **k: ran.append(a))
    target = tmp_path / "taken"
    target.write_text("x")
    out = target if where == "a file" else target / "sub"
    assert main(["reproduce", "gmm", "--out", str(out)]) == 2
    _one_line_error(capsys.readouterr().err, "--out")
    assert not ran and _files(tmp_path) == ["taken"]


def test_reproduce_writes_its_files_whole(tmp_path):
    """Result.save goes through temporary files: only the named files are left."""
    from lfdtext.experiments import Result, Table

    table = Table(["a", "b"], [[1, 2.5], [3, 4.0]], caption="t")
    written = Result({"t": table}, {}).save(tmp_path / "new" / "deep")
    assert sorted(p.name for p in written) == ["t.csv", "t.md"]
    assert sorted(p.name for p in (tmp_path / "new" / "deep").iterdir()) == ["t.csv", "t.md"]
    assert (tmp_path / "new" / "deep" / "t.csv").read_bytes() == b"a,b\r\n1,2.5\r\n3,4.0\r\n"
