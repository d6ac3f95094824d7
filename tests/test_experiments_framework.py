"""The experiment registry, result tables and the command line."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import pytest

from lfdtext import cli
from lfdtext.experiments import Result, Table, get_scale, register, registry, run_experiment


def test_table_markdown_and_csv(tmp_path):
    t = Table(["K", "bic"], [[1, 3.14159], [2, 2.5]], caption="BIC")
    md = t.to_markdown()
    assert md.splitlines()[0] == "| K | bic |"
    assert "3.14 |" in md
    t.to_csv(tmp_path / "t.csv")
    assert (tmp_path / "t.csv").read_text().splitlines() == ["K,bic", "1,3.14159", "2,2.5"]
    assert t.column("K") == [1, 2]


def test_table_typesetting():
    t = Table(["n", "sigma"], [[1, 2.349e-8], [2, 0.49081], [3, None], [4, 1234.5]],
              labels={"sigma": "$\\Sigma_0$"}, caption="Errors", name="tbl-errors")
    md = t.to_markdown(with_caption=True)
    assert md.startswith("::::{table} Errors\n:name: tbl-errors\n")
    assert "| n | $\\Sigma_0$ |" in md
    assert "$2.35 \\times 10^{-8}$" in md and "| 0.491 |" in md and "| — |" in md
    assert "| 1.23e+03 |" not in md and "$1.23 \\times 10^{3}$" in md
    plain = t.to_markdown(with_caption=True, book=False)
    assert "| n | sigma |" in plain and "2.35e-08" in plain and "{table}" not in plain


def test_table_folds_long_tables_and_refuses_nan():
    t = Table(["i"], [[i] for i in range(20)], max_rows=5)
    md = t.to_markdown()
    shown, folded = md.split(":::{dropdown} All 20 rows")
    assert shown.count("\n| ") == 6 and folded.count("\n| ") == 22
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match="row 1: a cell holds"):
            Table(["x"], [[1.0], [bad]]).to_markdown()
    with pytest.raises(ValueError, match="labels"):
        Table(["x"], labels={"y": "Y"})


def test_table_row_length_checked():
    with pytest.raises(ValueError, match="rows"):
        Table(["a", "b"], [[1]])


def test_scale_from_environment(monkeypatch):
    monkeypatch.delenv("LFDTEXT_SCALE", raising=False)
    assert get_scale() == "default"
    monkeypatch.setenv("LFDTEXT_SCALE", "full")
    assert get_scale() == "full"
    monkeypatch.setenv("LFDTEXT_SCALE", "huge")
    with pytest.raises(ValueError, match="LFDTEXT_SCALE"):
        get_scale()


@register("_test_echo", "an experiment used by the tests")
def _echo(scale="default", progress=False):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1 if scale == "default" else 2])
    return Result(tables={"echo": Table(["scale"], [[scale]])}, figures={"line": fig})


def test_registry_and_run(tmp_path):
    assert "_test_echo" in registry()
    res = run_experiment("_test_echo", scale="full")
    assert run_experiment("-test-echo").tables["echo"].rows == [["default"]]   # "-" for "_"
    assert res.tables["echo"].rows == [["full"]]
    written = res.save(tmp_path)
    assert {p.name for p in written} == {"echo.csv", "echo.md", "line.png"}
    with pytest.raises(ValueError, match="name"):
        run_experiment("no-such-experiment")
    with pytest.raises(ValueError, match="scale"):
        run_experiment("_test_echo", scale="medium")


def test_cli_reproduce_and_list(tmp_path, capsys):
    assert cli.main(["list"]) == 0
    assert "_test_echo" in capsys.readouterr().out
    assert cli.main(["reproduce", "_test_echo", "--full", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| full |" in out
    assert (tmp_path / "line.png").is_file()
    assert cli.main(["reproduce", "nope"]) == 2


def test_chapter_names_are_the_notebooks_names():
    """One name per chapter: every registered experiment is a notebook of the book and a module."""
    from pathlib import Path

    import lfdtext.experiments as ex

    root = Path(__file__).resolve().parents[1]
    notebooks = {p.stem for p in (root / "notebooks").glob("*.ipynb")}
    for name, (_, fn) in registry().items():
        if name.startswith("_"):
            continue
        rule = "one name per chapter: notebook, module, CLI name and test file"
        assert fn.__module__ == f"{ex.__name__}.{name}", f"{name} is registered by {fn.__module__} ({rule})"
        # writing: the three chapters of Part IV share one experiment
        assert name == "writing" or name in notebooks, f"no notebooks/{name}.ipynb ({rule})"
        assert (root / "tests" / f"test_experiments_{name}.py").is_file(), (
            f"no tests/test_experiments_{name}.py ({rule})")
        mod = __import__(fn.__module__, fromlist=["compute", "tables"])
        assert callable(mod.compute) and callable(mod.tables), name


def test_importing_the_experiments_sets_up_nothing():
    import subprocess
    import sys

    code = ("import sys, matplotlib as m; r = dict(m.rcParams); import lfdtext.experiments as e; "
            "e.registry(); print('matplotlib.pyplot' in sys.modules, 'mujoco' in sys.modules, "
            "dict(m.rcParams) == r)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False", "True"]
