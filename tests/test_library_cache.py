"""The stroke library cached on disk, and the files ``lfdtext write`` saves (SVG, PNG)."""
from __future__ import annotations

import shutil
import time
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from lfdtext.datasets import CHECKSUMS, DataFileError, data_dir, load_hanzi_medians
from lfdtext.writing import StrokeLibrary, library_cache
from lfdtext.writing.library_cache import (CACHE_FILE, LibraryCacheWarning, cached_library,
                                           default_cache_dir, library_key)

SETTINGS = {"n_components": 20, "repeats": 2, "random_state": 0}
SOURCE_DIGEST = library_cache.source_digest   # the real one, before the fixture below


@pytest.fixture(scope="module", autouse=True)
def _frozen_source():
    """The package's source digest as at the start of this module, so that an edit of the
    tree while the tests run does not make every cache file stale."""
    digest = SOURCE_DIGEST()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(library_cache, "source_digest", lambda: digest)
        yield


@pytest.fixture(scope="module")
def built(tmp_path_factory, poem_library):
    """A cache folder filled by a first (timed) call, and the library learned directly
    (``default_library()[0]``, shared by the session)."""
    folder = tmp_path_factory.mktemp("cache")
    t0 = time.perf_counter()
    first = cached_library(folder)
    elapsed = time.perf_counter() - t0
    direct = poem_library
    return folder, first, elapsed, direct


@pytest.fixture
def cache(built, tmp_path):
    """A private copy of the built cache folder."""
    folder = tmp_path / "cache"
    shutil.copytree(built[0], folder)
    return folder


@pytest.fixture
def learned(built, monkeypatch):
    """Replace the (slow) learning by the library learned once; count the calls."""
    calls = []

    def fake(**settings):
        calls.append(settings)
        return built[3], None

    monkeypatch.setattr(library_cache, "default_library", fake)
    return calls


def assert_same_library(a: StrokeLibrary, b: StrokeLibrary) -> None:
    assert list(a.primitives_) == list(b.primitives_) and a.counts_ == b.counts_
    for kind, pa in a.primitives_.items():
        pb = b.primitives_[kind]
        for name in ("t", "path", "repeats"):
            np.testing.assert_allclose(getattr(pa, name), getattr(pb, name), rtol=0, atol=1e-12)
        assert abs(pa.chord - pb.chord) <= 1e-12
        np.testing.assert_allclose(pa.dmp.weights_, pb.dmp.weights_, rtol=0, atol=1e-12)
        start, goal = np.array([100.0, 700.0]), np.array([600.0, 300.0])
        np.testing.assert_allclose(pa.generate(start, goal), pb.generate(start, goal),
                                   rtol=0, atol=1e-9)


def test_second_call_reads_the_cache(built):
    folder, first, t_first, direct = built
    assert (folder / CACHE_FILE).is_file()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        t0 = time.perf_counter()
        second = cached_library(folder)
        t_second = time.perf_counter() - t0
    assert t_second < 0.2 * t_first, (t_first, t_second)
    assert_same_library(second, first)
    assert_same_library(second, direct)   # the file holds what learning gives
    assert second.get_params() == direct.get_params()


def test_cache_file_is_written_atomically_and_only_once(cache, learned):
    (cache / CACHE_FILE).unlink()
    cached_library(cache)
    assert len(learned) == 1 and sorted(p.name for p in cache.iterdir()) == [CACHE_FILE]
    cached_library(cache)
    assert len(learned) == 1


@pytest.mark.parametrize("change", ["data", "settings", "version", "source"])
def test_stale_cache_is_rebuilt(cache, learned, monkeypatch, change):
    options = {}
    if change == "data":
        monkeypatch.setattr(library_cache, "CHECKSUMS",
                            {**CHECKSUMS, "hanzi/medians.npz": "0" * 64})
    elif change == "version":
        monkeypatch.setattr(library_cache, "__version__", "99.0")
    elif change == "source":
        monkeypatch.setattr(library_cache, "source_digest", lambda: "1" * 64)
    else:
        options = {"random_state": 1}
    with pytest.warns(LibraryCacheWarning, match="stale"):
        cached_library(cache, **options)
    assert len(learned) == 1 and learned[0] == {**SETTINGS, **options}
    saved = StrokeLibrary.load(cache / CACHE_FILE)
    # the key also names the library's context settings, at their defaults
    context = {"min_context_repeats": 4, "bend_edges": [-0.25, -0.15, -0.08, -0.03, 0.03, 0.08,
                                                        0.15, 0.25]}
    assert saved.metadata_["key"] == library_key({**SETTINGS, **options, **context})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cached_library(cache, **options)   # the rebuilt file is used from now on
    assert len(learned) == 1


def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _garbage(path):
    path.write_bytes(b"this is not an npz archive" * 100)


def _other_model(path):
    from lfdtext.gmr import GMR
    rng = np.random.default_rng(0)
    X = rng.normal(size=(60, 1))
    GMR(2, random_state=0, tol=1e-3).fit(X, np.hstack([X, -X])).save(path)


def _nan_array(path):
    with np.load(path, allow_pickle=False) as d:
        contents = {k: d[k] for k in d.files}
    contents["vertical.path"] = contents["vertical.path"].copy()
    contents["vertical.path"][5, 1] = np.nan
    np.savez(path, **contents)


def _wrong_shape(path):
    with np.load(path, allow_pickle=False) as d:
        contents = {k: d[k] for k in d.files}
    contents["point.repeats"] = contents["point.repeats"][:, :50]
    np.savez(path, **contents)


@pytest.mark.parametrize("damage", [_truncate, _garbage, _other_model, _nan_array, _wrong_shape])
def test_unusable_cache_is_rebuilt_with_a_warning(cache, learned, damage):
    path = cache / CACHE_FILE
    damage(path)
    with pytest.raises(ValueError):
        StrokeLibrary.load(path)
    with pytest.warns(LibraryCacheWarning, match="unusable"):
        lib = cached_library(cache)
    assert len(learned) == 1 and lib is not None
    assert_same_library(StrokeLibrary.load(path), lib)


def _zip_version_needed(path):
    data = bytearray(path.read_bytes())
    central = data.index(b"PK\x01\x02")
    data[central + 6:central + 8] = b"\xff\x00"     # "version needed to extract": 25.5
    path.write_bytes(bytes(data))


def _local_header_magic(path):
    data = bytearray(path.read_bytes())
    data[0:4] = b"PK\x07\x07"                        # signature of the first local header
    path.write_bytes(bytes(data))


def _central_crc(path):
    data = bytearray(path.read_bytes())
    central = data.index(b"PK\x01\x02")
    data[central + 16] ^= 0xFF                       # CRC-32 of the first entry
    path.write_bytes(bytes(data))


def _end_record(path):
    data = bytearray(path.read_bytes())
    end = data.rindex(b"PK\x05\x06")
    data[end + 16:end + 20] = b"\xff\xff\xff\x7f"   # offset of the central directory
    path.write_bytes(bytes(data))


def _empty(path):
    path.write_bytes(b"")


def _flipped_bytes(path):
    data = bytearray(path.read_bytes())
    for i in range(100, len(data), len(data) // 7):
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", [_zip_version_needed, _local_header_magic, _central_crc,
                                    _end_record, _empty, _flipped_bytes])
def test_damaged_zip_structure_is_rebuilt_not_a_traceback(cache, learned, damage):
    path = cache / CACHE_FILE
    damage(path)
    with pytest.warns(LibraryCacheWarning, match="unusable"):
        lib = cached_library(cache)
    assert len(learned) == 1
    assert_same_library(StrokeLibrary.load(path), lib)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cached_library(cache)                        # the rebuilt file is used from now on
    assert len(learned) == 1


SLOW_WRITER = r"""
import sys, time
from pathlib import Path
from lfdtext.persistence import atomic_write
from lfdtext.writing import library_cache


class SlowLibrary:   # writes like StrokeLibrary.save (atomic_write), and stops half-way
    def save(self, path, metadata=None):
        def write(fh):
            fh.write(b"PK\x03\x04" + bytes(4096))
            fh.flush()
            print("writing", flush=True)
            time.sleep(120)
        atomic_write(path, write)


library_cache._save_atomic(SlowLibrary(), Path(sys.argv[1]) / library_cache.CACHE_FILE, "key")
"""


def _temporaries(folder):
    return sorted(p.name for pattern in library_cache.TEMP_PATTERNS for p in folder.glob(pattern))


@pytest.mark.skipif(library_cache.fcntl is None, reason="advisory locks are POSIX")
def test_kill_9_while_writing_leaves_no_temporary_after_the_next_call(cache, learned, tmp_path):
    import os
    import signal
    import subprocess
    import sys

    out = tmp_path / "out.txt"
    with open(out, "w") as fh:
        proc = subprocess.Popen([sys.executable, "-c", SLOW_WRITER, str(cache)], stdout=fh)
    try:
        deadline = time.monotonic() + 60
        while "writing" not in out.read_text() and time.monotonic() < deadline:
            assert proc.poll() is None, "the writer ended early"
            time.sleep(0.1)
        assert len(_temporaries(cache)) == 1           # half a file, under a temporary name
        assert library_cache.remove_abandoned_temporaries(cache) == []   # its writer is alive
        assert len(_temporaries(cache)) == 1
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert len(_temporaries(cache)) == 1               # what kill -9 leaves
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lib = cached_library(cache)                    # the complete old file is still there
    assert _temporaries(cache) == [] and sorted(p.name for p in cache.iterdir()) == [CACHE_FILE]
    assert len(learned) == 0 and lib.primitives_


def test_temporaries_of_earlier_versions_are_removed(cache, learned):
    stale = [cache / ".stroke-library-abc123.npz", cache / f".{CACHE_FILE}.xyz789.tmp",
             cache / ".stroke-library-extended.npz.q1w2e3.tmp"]
    for p in stale:
        p.write_bytes(b"half")
    keep = cache / "notes.txt"
    keep.write_text("not ours")
    cached_library(cache)
    assert sorted(p.name for p in cache.iterdir()) == sorted([CACHE_FILE, keep.name])


def test_concurrent_builders_leave_one_valid_file_and_no_temporary(cache, learned):
    from concurrent.futures import ThreadPoolExecutor

    (cache / CACHE_FILE).unlink()
    with ThreadPoolExecutor(4) as pool:
        libs = list(pool.map(lambda _: cached_library(cache), range(8)))
    assert all(lib.primitives_ for lib in libs) and 1 <= len(learned) <= 8
    assert sorted(p.name for p in cache.iterdir()) == [CACHE_FILE]
    assert_same_library(StrokeLibrary.load(cache / CACHE_FILE), libs[0])


def test_no_cache_reads_and_writes_nothing(tmp_path, learned):
    folder = tmp_path / "c"
    cached_library(folder, use_cache=False)
    assert len(learned) == 1 and not folder.exists()


def test_unwritable_cache_folder_warns_and_still_returns_the_library(tmp_path, learned):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the folder should be")
    with pytest.warns(LibraryCacheWarning, match="could not be cached"):
        lib = cached_library(blocker / "sub")
    assert lib.primitives_


def test_default_cache_dir_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == tmp_path / "xdg" / "lfdtext"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache_dir() == tmp_path / "home" / ".cache" / "lfdtext"


def test_changed_data_file_is_an_error_even_with_a_cache(cache, tmp_path, monkeypatch):
    copy = tmp_path / "data"
    (copy / "hanzi").mkdir(parents=True)
    raw = bytearray((data_dir() / "hanzi" / "medians.npz").read_bytes())
    raw[-10] ^= 0xFF
    (copy / "hanzi" / "medians.npz").write_bytes(bytes(raw))
    monkeypatch.setenv("LFDTEXT_DATA", str(copy))
    with pytest.raises(DataFileError, match="sha256"):
        cached_library(cache)


def test_source_digest_follows_the_files(tmp_path, monkeypatch):
    import hashlib

    from lfdtext import persistence
    pkg = tmp_path / "lfdtext"
    (pkg / "writing").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "persistence.py").write_text("")
    monkeypatch.setattr(persistence, "__file__", str(pkg / "persistence.py"))
    oracle = hashlib.sha256(b"a.py" b"x = 1\n" b"persistence.py").hexdigest()
    assert persistence.source_digest() == oracle
    assert SOURCE_DIGEST is persistence.source_digest   # one digest for all caches
    (pkg / "a.py").write_text("x = 2\n")
    assert persistence.source_digest() != oracle


def test_library_key_rejects_bad_settings():
    with pytest.raises(TypeError, match="settings"):
        library_key([1, 2])


def test_write_saves_svg_and_png(cache, tmp_path, capsys):
    from lfdtext.cli import main
    from lfdtext.robot import glyph_to_pad
    from lfdtext.writing import poem_layout, write_text
    svg, png = tmp_path / "out.svg", tmp_path / "out.png"
    text = "十花"
    assert main(["write", text, "--svg", str(svg), "--png", str(png),
                 "--cache-dir", str(cache)]) == 0
    out = capsys.readouterr().out
    assert str(svg) in out and str(png) in out
    root = ET.parse(svg).getroot()
    ns = "{http://www.w3.org/2000/svg}"
    assert root.tag == f"{ns}svg" and root.get("width").endswith("mm")
    x0, y0, w, h = map(float, root.get("viewBox").split())
    lines = root.findall(f".//{ns}polyline")
    assert len(lines) == sum(len(load_hanzi_medians(c)) for c in text)
    # each polyline starts where that stroke starts on the pad (mm, y down), all inside the view
    gen, _ = write_text(text, library=cached_library(cache))
    centres = poem_layout(len(text))
    starts = [glyph_to_pad(s[:1], 0.045, centres[i])[0] * 1000.0
              for i, g in enumerate(gen) for s in g.strokes]
    for line, (u, v) in zip(lines, starts):
        pts = np.array([p.split(",") for p in line.get("points").split()], dtype=float)
        np.testing.assert_allclose(pts[0], [u, -v], atol=2e-3)
        assert np.all(pts >= [x0, y0]) and np.all(pts <= [x0 + w, y0 + h])
    head = png.read_bytes()[:8]
    assert head == b"\x89PNG\r\n\x1a\n"
    from matplotlib.image import imread
    img = imread(png)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
