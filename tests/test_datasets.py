"""Shipped data sets load, match their documented shapes, and are checksum-guarded."""
from __future__ import annotations

import importlib.resources
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from lfdtext import datasets


def test_letters2d_shapes_and_time_step():
    d = datasets.load_letters2d()
    assert len(d) == 26 * 3
    g = datasets.load_letters2d("g")
    assert g.shape == (13, 200, 2)
    # velocities are the finite differences of positions with dt = 0.01 s
    np.testing.assert_allclose(d["G_dx"], np.gradient(d["G_x"], datasets.LETTERS2D_DT, axis=1),
                               atol=1e-12)
    counts = [datasets.load_letters2d(c).shape[0] for c in datasets.LETTERS]
    assert sum(counts) == 340


def test_letters2d_bad_letter():
    with pytest.raises(ValueError, match="letter"):
        datasets.load_letters2d("AB")


def test_sarcos_columns():
    X, Y = datasets.load_sarcos()
    assert X.shape == (4449, 21) and Y.shape == (4449, 7)
    # documented torque means of the official test set
    np.testing.assert_allclose(Y.mean(0)[:4], [13.692, -24.354, 11.359, 27.475], atol=2e-3)


def test_hanzi_poem_strokes():
    h = datasets.load_hanzi()
    assert "".join(h) == datasets.POEM_TAUGHT + datasets.POEM_GENERATED
    counts = [len(h[c]) for c in h]
    assert counts == [1, 5, 2, 3, 7, 10, 7, 5, 4, 10, 9, 5, 4, 2, 10, 2, 2, 2, 8, 7]
    assert sum(counts) == 105
    for c in "一去":
        for a, b in zip(h[c], datasets.load_hanzi_medians(c)):
            np.testing.assert_array_equal(a, b)


def test_hanzi_unknown():
    with pytest.raises(ValueError, match="chars"):
        datasets.load_hanzi("A")
    with pytest.raises(ValueError, match="char"):
        datasets.load_hanzi_medians("A")
    with pytest.raises(ValueError, match="single character"):
        datasets.load_hanzi_medians("一去")


def test_iiwa_model_files():
    urdf = datasets.iiwa_urdf_path()
    assert urdf.name == "model.urdf" and "Redistribution and use" in urdf.read_text()[:4000]
    assert (datasets.iiwa_model_dir() / "meshes" / "link_7.obj").is_file()


@pytest.fixture
def data_copy(tmp_path, monkeypatch):
    dst = tmp_path / "data"
    shutil.copytree(datasets.data_dir(), dst)
    monkeypatch.setenv("LFDTEXT_DATA", str(dst))
    return dst


def test_corrupted_file_is_named(data_copy):
    f = data_copy / "sarcos" / "sarcos.npz"
    raw = bytearray(f.read_bytes())
    raw[1000] ^= 0xFF
    f.write_bytes(bytes(raw))
    with pytest.raises(datasets.DataFileError, match="sarcos.npz.*corrupted"):
        datasets.load_sarcos()


def test_missing_file_is_named(data_copy):
    (data_copy / "letters2d" / "letters2d.npz").unlink()
    with pytest.raises(datasets.DataFileError, match="letters2d.npz is missing"):
        datasets.load_letters2d()


def test_unknown_relative_path():
    with pytest.raises(ValueError, match="relative"):
        datasets.data_path("nope.npz")


def test_data_are_the_package_lfdtext_data(monkeypatch):
    """Without $LFDTEXT_DATA the files come from lfdtext.data, which in a checkout is data/."""
    monkeypatch.delenv("LFDTEXT_DATA", raising=False)
    repo_data = Path(__file__).resolve().parents[1] / "data"
    assert datasets.data_dir().resolve() == repo_data.resolve()
    assert datasets.data_path("sarcos/sarcos.npz").resolve() == (repo_data / "sarcos" / "sarcos.npz").resolve()
    for rel in datasets.CHECKSUMS:      # every recorded file is there and matches
        assert datasets.data_path(rel).is_file()


def test_environment_variable_overrides(data_copy):
    assert datasets.data_dir() == data_copy
    assert datasets.data_path("hanzi/poem.json") == data_copy / "hanzi" / "poem.json"


def test_data_inside_a_zip_archive_is_an_error(tmp_path, monkeypatch):
    monkeypatch.delenv("LFDTEXT_DATA", raising=False)
    archive = tmp_path / "lfdtext.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("lfdtext/data/__init__.py", "")
    monkeypatch.setattr(importlib.resources, "files",
                        lambda name: zipfile.Path(archive, "lfdtext/data/"))
    with pytest.raises(datasets.DataFileError, match="not on the file system.*LFDTEXT_DATA"):
        datasets.data_dir()
