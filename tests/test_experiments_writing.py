"""The writing experiment end to end, at the default scale (what the chapters show)."""
import numpy as np
import pytest

from lfdtext.datasets import POEM_GENERATED, POEM_TAUGHT, load_hanzi
from lfdtext.experiments import registry, run_experiment
from lfdtext.experiments.writing import SETTINGS


@pytest.fixture(scope="module")
def result():
    return run_experiment("writing", scale="default")


def test_registered():
    assert "writing" in registry()


def test_segmentation_tables(result):
    n_strokes = sum(len(s) for s in load_hanzi(POEM_TAUGHT).values())
    acc = result.data["accuracy"]
    assert acc["count_ok"] and acc["found"] == SETTINGS["default"]["repeats"] * n_strokes
    rows = result.tables["segmentation"].rows
    assert [r[0] for r in rows] == list(POEM_TAUGHT)
    assert all(r[1] == r[2] for r in rows)
    assert max(r[3] for r in rows) <= 100.0 and max(r[4] for r in rows) <= 50.0  # ms at 100 Hz
    ok, total = result.data["segmentation_all_correct"]
    assert total == 20 * SETTINGS["default"]["check_repeats"] and ok == total


def test_components_and_distances(result):
    comp = result.tables["components"].rows
    assert [r[0] for r in comp] == list(SETTINGS["default"]["components"])
    # one Gaussian gives a straight line: clearly further from the repeats' mean than 20
    assert comp[0][1] > 10 * comp[-1][1]
    rows = result.tables["distances"].rows
    assert [r[0] for r in rows[:10]] == list(POEM_GENERATED) and rows[10][:2] == ["台", "parts"]
    means = np.array([r[3] for r in rows])
    assert np.all(np.isfinite(means)) and np.all(means > 0) and means[:10].mean() < 5.0
    assert result.tables["library"].rows[0] == ["horizontal", max(result.data["library"].counts_.values())]
    assert "characters" in result.figures
