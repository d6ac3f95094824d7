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
    assert "3.142" in md
    t.to_csv(tmp_path / "t.csv")
    assert (tmp_path / "t.csv").read_text().splitlines() == ["K,bic", "1,3.14159", "2,2.5"]
    assert t.column("K") == [1, 2]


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


@register("_test-echo", "an experiment used by the tests")
def _echo(scale="default", progress=False):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1 if scale == "default" else 2])
    return Result(tables={"echo": Table(["scale"], [[scale]])}, figures={"line": fig})


def test_registry_and_run(tmp_path):
    assert "_test-echo" in registry()
    res = run_experiment("_test-echo", scale="full")
    assert res.tables["echo"].rows == [["full"]]
    written = res.save(tmp_path)
    assert {p.name for p in written} == {"echo.csv", "echo.md", "line.png"}
    with pytest.raises(ValueError, match="name"):
        run_experiment("no-such-experiment")
    with pytest.raises(ValueError, match="scale"):
        run_experiment("_test-echo", scale="medium")


def test_cli_reproduce_and_list(tmp_path, capsys):
    assert cli.main(["list"]) == 0
    assert "_test-echo" in capsys.readouterr().out
    assert cli.main(["reproduce", "_test-echo", "--full", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| full |" in out
    assert (tmp_path / "line.png").is_file()
    assert cli.main(["reproduce", "nope"]) == 2
