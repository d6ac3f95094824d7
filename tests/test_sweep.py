"""The grid runner (lfdtext.sweep): same rows whatever the engine and the number of workers,
resumable, corrupt files recomputed."""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from lfdtext import sweep
from lfdtext.sweep import expand_grid, run_grid, session_folder, session_key, session_seed

# the session functions below live in this test module: ship them to worker processes by value
cloudpickle = pytest.importorskip("cloudpickle")
cloudpickle.register_pickle_by_value(sys.modules[__name__])   # used by Dask and by joblib's loky


def noisy_session(params, seed):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(4) * params["scale"] + params["shift"]
    return {"mean": float(x.mean()), "curve": np.cumsum(x), "label": f"s{params['scale']}",
            "n": int(params["scale"] * 10)}


def counting_session(params, seed, log_dir, fail_after=None):
    """Like noisy_session, and leaves one file per call in ``log_dir``; with
    ``fail_after`` it raises once that many calls have been made."""
    log = Path(log_dir)
    done = len(list(log.glob("*.call")))
    if fail_after is not None and done >= fail_after:
        raise RuntimeError("interrupted")
    (log / f"{session_key(params)}.{done}.call").write_text("")
    return noisy_session(params, seed)


GRID = expand_grid({"scale": [0.5, 1.0, 2.0], "shift": [0.0, 3.0]}, repeats=2)
CODE_FINGERPRINT = sweep.code_fingerprint   # the real one, before the fixture below


@pytest.fixture(autouse=True)
def _frozen_fingerprint(monkeypatch):
    """The default fingerprint as at the start of each test, so that an edit of the tree
    while a test runs does not send its second run to another folder."""
    tag = CODE_FINGERPRINT()
    monkeypatch.setattr(sweep, "code_fingerprint", lambda: tag)


def same_rows(a, b):
    assert len(a) == len(b)
    for r, s in zip(a, b):
        assert r.keys() == s.keys()
        for k in r:
            if isinstance(r[k], np.ndarray):
                np.testing.assert_array_equal(r[k], s[k])
            else:
                assert r[k] == s[k] and type(r[k]) is type(s[k]), k


# ------------------------------------------------------------------ grid and seeds
def test_expand_grid():
    g = expand_grid({"a": [1, 2], "b": ["x", "y", "z"]})
    assert g[:3] == [{"a": 1, "b": "x"}, {"a": 1, "b": "y"}, {"a": 1, "b": "z"}] and len(g) == 6
    assert len(expand_grid({"a": [1, 2]}, repeats=3)) == 6
    assert expand_grid({"a": [1]}, repeats=2) == [{"a": 1, "repeat": 0}, {"a": 1, "repeat": 1}]
    with pytest.raises(ValueError, match="no values"):
        expand_grid({"a": []})
    with pytest.raises(ValueError, match="repeats"):
        expand_grid({"a": [1]}, repeats=0)
    with pytest.raises(ValueError, match="already an axis"):
        expand_grid({"repeat": [1]}, repeats=2)


def test_seeds_come_from_the_point_not_its_place():
    p = {"scale": 1.0, "shift": 0.0, "repeat": 1}
    assert session_seed(p) == session_seed(dict(reversed(list(p.items()))))
    assert session_seed(p) == session_seed({**p, "scale": np.float64(1.0)})
    assert session_seed(p) != session_seed({**p, "repeat": 0})
    assert session_seed(p, seed=0) != session_seed(p, seed=1)
    rows = run_grid(noisy_session, GRID, progress=False)
    shuffled = run_grid(noisy_session, GRID[::-1], progress=False)
    same_rows(rows, shuffled[::-1])
    assert len({r["seed"] for r in rows}) == len(GRID)


# ------------------------------------------------------------------ engines
def test_joblib_one_and_two_workers_identical(tmp_path):
    one = run_grid(noisy_session, GRID, n_jobs=1, progress=False)
    two = run_grid(noisy_session, GRID, n_jobs=2, progress=False)
    same_rows(one, two)
    assert one[0]["scale"] == 0.5 and one[0]["repeat"] == 0 and isinstance(one[0]["seed"], int)
    expected = noisy_session(GRID[3], session_seed(GRID[3]))
    np.testing.assert_array_equal(one[3]["curve"], expected["curve"])


def test_dask_local_cluster_identical_to_joblib(tmp_path):
    distributed = pytest.importorskip("distributed")
    ref = run_grid(noisy_session, GRID, n_jobs=1, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            rows = run_grid(noisy_session, GRID, client=client, progress=False,
                            cache_dir=tmp_path, fingerprint="t")
        # and by address, with the client opened and closed by run_grid
        again = run_grid(noisy_session, GRID, dask_address=cluster.scheduler_address,
                         progress=False)
    same_rows(ref, rows)
    same_rows(ref, again)
    assert len(list(session_folder(tmp_path, "t").glob("*.npz"))) == len(GRID)


# ------------------------------------------------------------------ resuming
@pytest.mark.parametrize("n_jobs", [1, 2])
def test_resume_after_an_interruption_recomputes_only_the_missing(tmp_path, n_jobs):
    from functools import partial

    cache, log = tmp_path / "cache", tmp_path / "log"
    log.mkdir()
    k = 5
    with pytest.raises(RuntimeError, match="interrupted"):
        run_grid(partial(counting_session, log_dir=log, fail_after=k), GRID, cache_dir=cache,
                 n_jobs=1, progress=False)
    assert len(list(session_folder(cache).glob("*.npz"))) == k
    assert not list(session_folder(cache).glob("*.tmp"))
    rows = run_grid(partial(counting_session, log_dir=log), GRID, cache_dir=cache,
                    n_jobs=n_jobs, progress=False)
    calls = list(log.glob("*.call"))
    assert len(calls) == len(GRID)                    # k before, len(GRID) - k now
    assert len({c.name.split(".")[0] for c in calls}) == len(GRID)   # none computed twice
    same_rows(rows, run_grid(noisy_session, GRID, progress=False))
    # a third run computes nothing and reads everything back unchanged
    rows3 = run_grid(partial(counting_session, log_dir=log, fail_after=0), GRID,
                     cache_dir=cache, progress=False)
    same_rows(rows, rows3)


def test_corrupt_files_are_detected_and_recomputed(tmp_path):
    from functools import partial

    log = tmp_path / "log"
    log.mkdir()
    ref = run_grid(noisy_session, GRID, cache_dir=tmp_path / "c", progress=False)
    files = {session_key(p): session_folder(tmp_path / "c") / f"{session_key(p)}.npz" for p in GRID}
    keys = list(files)
    data = files[keys[0]].read_bytes()
    files[keys[0]].write_bytes(data[: len(data) // 2])        # truncated
    files[keys[1]].write_bytes(b"not a zip file")             # garbage
    files[keys[2]].write_bytes(files[keys[3]].read_bytes())   # another point's result
    with pytest.warns(RuntimeWarning, match="corrupt session file"):
        rows = run_grid(partial(counting_session, log_dir=log), GRID, cache_dir=tmp_path / "c",
                        progress=False)
    same_rows(ref, rows)
    recomputed = {c.name.split(".")[0] for c in log.glob("*.call")}
    assert recomputed == set(keys[:3])


# ------------------------------------------------------------------ errors
def bad_result_session(params, seed):
    return [1, 2]


def clashing_session(params, seed):
    return {"scale": 1.0}


def object_session(params, seed):
    return {"x": {"nested": 1}}


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"session": bad_result_session}, TypeError, "must return a dict"),
    ({"session": clashing_session}, ValueError, "clash"),
    ({"grid": GRID + GRID[:1]}, ValueError, "repeated points"),
    ({"n_jobs": 0}, ValueError, "n_jobs"),
    ({"seed": -1}, ValueError, "seed"),
    ({"dask_address": "tcp://localhost:1", "client": object()}, ValueError, "not both"),
    ({"session": "f"}, TypeError, "callable"),
    ({"grid": [{"a": object()}]}, TypeError, "JSON"),
])
def test_errors(kwargs, exc, match):
    args = {"session": noisy_session, "grid": GRID, "progress": False, **kwargs}
    with pytest.raises(exc, match=match):
        run_grid(args.pop("session"), args.pop("grid"), **args)


def test_results_that_cannot_be_stored_are_rejected(tmp_path):
    with pytest.raises(TypeError, match="not a number, string or array"):
        run_grid(object_session, GRID[:1], cache_dir=tmp_path, progress=False)
    assert not [f for f in tmp_path.rglob("*") if f.is_file()]   # no file, not even a temporary one


def test_sessions_of_other_code_are_not_reused(tmp_path):
    """A session stored under another code fingerprint is recomputed, with a warning."""
    from functools import partial

    log = tmp_path / "log"
    log.mkdir()
    run_grid(noisy_session, GRID, cache_dir=tmp_path / "c", progress=False, fingerprint="old+1")
    old = session_folder(tmp_path / "c", "old+1")
    assert len(list(old.glob("*.npz"))) == len(GRID)
    with pytest.warns(RuntimeWarning, match="from other code"):
        rows = run_grid(partial(counting_session, log_dir=log), GRID, cache_dir=tmp_path / "c",
                        progress=False, fingerprint="new+2")
    assert len(list(log.glob("*.call"))) == len(GRID)      # every session computed again
    assert len(list(old.glob("*.npz"))) == len(GRID)       # the old ones left alone
    same_rows(rows, run_grid(noisy_session, GRID, progress=False))
    # the default fingerprint is the digest of this package's source
    from lfdtext.persistence import source_digest
    assert CODE_FINGERPRINT() == "src-" + source_digest()[:16]
    with pytest.raises(ValueError, match="fingerprint"):
        run_grid(noisy_session, GRID, cache_dir=tmp_path / "d", progress=False, fingerprint="")
    with pytest.raises(TypeError, match="fingerprint"):
        run_grid(noisy_session, GRID, cache_dir=tmp_path / "d", progress=False, fingerprint=3)


# ------------------------------------------------------------------ damaged session files
def _entries(path):
    with np.load(path, allow_pickle=False) as d:
        return {k: d[k] for k in d.files}


def _sha256_of(entries):
    """The documented checksum, computed here independently: sha256 over the entries in
    name order of ``name|dtype|shape|`` and the C-order bytes."""
    import hashlib
    h = hashlib.sha256()
    for name in sorted(entries):
        if name == "__sha256__":
            continue
        a = np.ascontiguousarray(entries[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode() + a.tobytes())
    return h.hexdigest()


def _resave(path, entries, fix_checksum):
    if fix_checksum:
        entries["__sha256__"] = np.asarray(_sha256_of(entries))
    with open(path, "wb") as fh:
        np.savez(fh, **entries)


def _result_entry(entries):
    """The name of the array entry holding the result 'curve' of noisy_session."""
    import json
    meta = json.loads(str(entries["__meta__"]))
    return dict(meta["result"])["curve"]["k"]


def _truncated(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _flipped_middle(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x55
    path.write_bytes(bytes(data))


def _zip_version_needed(path):
    data = bytearray(path.read_bytes())
    central = data.index(b"PK\x01\x02")
    data[central + 6:central + 8] = b"\xff\x00"      # "version needed to extract": 25.5
    path.write_bytes(bytes(data))


def _flipped_crc(path):
    data = bytearray(path.read_bytes())
    central = data.index(b"PK\x01\x02")
    data[central + 16] ^= 0xFF                        # the CRC-32 field of the first entry
    path.write_bytes(bytes(data))


def _altered_value(path):
    entries = _entries(path)
    name = _result_entry(entries)
    entries[name] = entries[name] + 1.0               # the stored checksum is left as it was
    _resave(path, entries, fix_checksum=False)


def _garbage(path):
    path.write_bytes(b"not a zip file" * 50)


def _empty(path):
    path.write_bytes(b"")


def _wrong_entry_type(path):
    entries = _entries(path)
    entries[_result_entry(entries)] = np.array(["a", "b"])   # strings where floats were,
    _resave(path, entries, fix_checksum=True)                 # with a checksum that matches


def _meta_not_a_string(path):
    entries = _entries(path)
    entries["__meta__"] = np.arange(3)
    _resave(path, entries, fix_checksum=True)


def _scalar_where_array(path):
    import json
    entries = _entries(path)
    meta = json.loads(str(entries["__meta__"]))
    described = dict(meta["result"])
    described["curve"].update(t="numpy", shape=[])   # a 4-vector described as a numpy scalar
    meta["result"] = [[k, v] for k, v in described.items()]
    entries["__meta__"] = np.asarray(json.dumps(meta))
    _resave(path, entries, fix_checksum=True)


def _symlink_elsewhere(path):
    target = path.parent.parent / "elsewhere.npz"
    target.write_bytes(path.read_bytes())
    path.unlink()
    path.symlink_to(target)


def _other_points_file(path):
    other = sorted(p for p in path.parent.glob("*.npz") if p != path)[0]
    path.write_bytes(other.read_bytes())


DAMAGE = [_truncated, _flipped_middle, _zip_version_needed, _flipped_crc, _altered_value, _garbage,
          _empty, _wrong_entry_type, _meta_not_a_string, _scalar_where_array, _symlink_elsewhere,
          _other_points_file]


@pytest.mark.parametrize("damage", DAMAGE, ids=lambda f: f.__name__.strip("_"))
def test_every_kind_of_damaged_session_is_named_and_recomputed(tmp_path, damage):
    from functools import partial

    cache, log = tmp_path / "c", tmp_path / "log"
    log.mkdir()
    ref = run_grid(noisy_session, GRID, cache_dir=cache, progress=False, fingerprint="t")
    key = session_key(GRID[4])
    path = session_folder(cache, "t") / f"{key}.npz"
    damage(path)
    with pytest.warns(RuntimeWarning, match=f"corrupt session file .*{key}"):
        rows = run_grid(partial(counting_session, log_dir=log), GRID, cache_dir=cache,
                        progress=False, fingerprint="t")
    same_rows(ref, rows)
    assert {c.name.split(".")[0] for c in log.glob("*.call")} == {key}   # only that one
    same_rows(ref, run_grid(partial(counting_session, log_dir=log, fail_after=0), GRID,
                            cache_dir=cache, progress=False, fingerprint="t"))   # repaired


def test_a_rewritten_file_with_its_true_checksum_is_accepted(tmp_path):
    """Control for the damage above: the checksum test computes the real checksum, so the
    files it rewrites are rejected for their types alone."""
    from functools import partial

    log = tmp_path / "log"
    log.mkdir()
    ref = run_grid(noisy_session, GRID, cache_dir=tmp_path / "c", progress=False, fingerprint="t")
    path = session_folder(tmp_path / "c", "t") / f"{session_key(GRID[4])}.npz"
    entries = _entries(path)
    assert str(entries["__sha256__"]) == _sha256_of(entries)
    _resave(path, entries, fix_checksum=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rows = run_grid(partial(counting_session, log_dir=log, fail_after=0), GRID,
                        cache_dir=tmp_path / "c", progress=False, fingerprint="t")
    same_rows(ref, rows)


# ------------------------------------------------------------------ fingerprints and folders
@pytest.mark.parametrize("bad", ["..", ".", "../x", "a/b", "/tmp/x", ".hidden", "a\\b", "a b",
                                 "a\x00b", "x" * 81, "", "é"])
def test_fingerprints_that_could_leave_the_cache_folder_are_refused(tmp_path, bad):
    cache = tmp_path / "cache"
    with pytest.raises(ValueError, match="fingerprint"):
        run_grid(noisy_session, GRID[:1], cache_dir=cache, progress=False, fingerprint=bad)
    with pytest.raises(ValueError, match="fingerprint"):
        session_folder(cache, bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == []       # nothing written anywhere


def test_a_session_folder_leading_outside_the_cache_is_refused(tmp_path):
    cache, outside = tmp_path / "cache", tmp_path / "outside"
    cache.mkdir()
    outside.mkdir()
    (cache / "t").symlink_to(outside, target_is_directory=True)
    with pytest.raises(ValueError, match="outside"):
        run_grid(noisy_session, GRID[:1], cache_dir=cache, progress=False, fingerprint="t")
    assert not list(outside.iterdir())
    from lfdtext.sweep import check_fingerprint
    assert check_fingerprint("src-0123abcd") == "src-0123abcd"
    with pytest.raises(TypeError, match="fingerprint"):
        check_fingerprint(b"t")


# ------------------------------------------------------------------ resumed == fresh, types too
def assert_identical(a, b, where="row"):
    """Same type and same value (bits for floats, dtype and shape for arrays), recursively."""
    assert type(a) is type(b), (where, type(a), type(b))
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), where
    elif isinstance(a, np.generic):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), where
    elif isinstance(a, float):
        assert np.float64(a).tobytes() == np.float64(b).tobytes(), where
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_identical(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            assert_identical(a[k], b[k], f"{where}[{k!r}]")
    else:
        assert a == b, where


def typed_session(params, seed):
    """Every kind of value the chapters' sessions return (see lfdtext.experiments.*.session)."""
    from lfdtext.experiments._sessions import model_bytes
    from lfdtext.mixture import GMM

    rng = np.random.default_rng(seed)
    X = rng.normal(size=(40, 2))
    g = GMM(2, random_state=0, max_iter=200, tol=1e-3).fit(X)
    return {
        "py_float": float(rng.normal()), "py_int": int(params["i"]) * 7, "py_bool": True,
        "py_str": f"run {params['i']} — ✓", "none": None, "nan": float("nan"),
        "inf": float("-inf"), "neg_zero": -0.0, "big_int": 2 ** 80 + params["i"],
        "f64": np.float64(rng.normal()), "f32": np.float32(rng.normal()), "i64": np.int64(-3),
        "u8": np.uint8(7), "np_bool": np.bool_(False), "bic": g.bic(X),
        "lower_bound": g.lower_bound_, "n_iter": g.n_iter_, "converged": g.converged_,
        "curve": rng.normal(size=5), "f32_array": rng.normal(size=(2, 3)).astype(np.float32),
        "zero_d": np.array(2.5), "empty": np.empty((0, 3)), "flags": rng.random(4) > 0.5,
        "names": np.array(["a", "bc"]), "fortran": np.asfortranarray(rng.normal(size=(3, 2))),
        "model": model_bytes(g), "list_of_floats": [float(v) for v in rng.normal(size=3)],
        "tuple_of_ints": (1, 2, 3), "empty_list": [], "mixed": [1, 2.0, "x", None, False],
        "nested": [np.arange(3), (np.float32(1.5), [np.int64(4), 5.0])],
        "list_of_arrays": [rng.normal(size=2), rng.normal(size=(1, 2))],
    }


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_resumed_rows_have_exactly_the_types_of_fresh_rows(tmp_path, n_jobs):
    grid = expand_grid({"i": [0, 1, 2]})
    fresh = run_grid(typed_session, grid, progress=False, n_jobs=n_jobs)
    first = run_grid(typed_session, grid, cache_dir=tmp_path, progress=False, fingerprint="t",
                     n_jobs=n_jobs)
    resumed = run_grid(bad_result_session, grid, cache_dir=tmp_path, progress=False,
                       fingerprint="t")           # nothing is computed: all read back
    for a, b, c in zip(fresh, first, resumed):
        assert_identical(a, b)
        assert_identical(a, c)
    assert resumed[0]["f32"].dtype == np.float32 and type(resumed[0]["zero_d"]) is np.ndarray
    # a model stored as bytes comes back as the same model (independent check: its own score)
    from lfdtext.experiments._sessions import model_from_bytes
    from lfdtext.mixture import GMM
    X = np.random.default_rng(resumed[1]["seed"]).normal(size=(40, 2))
    assert model_from_bytes(GMM, resumed[1]["model"]).bic(X) == fresh[1]["bic"]


def dict_session(params, seed):
    return {"x": {"nested": 1}}


def set_session(params, seed):
    return {"x": {1, 2}}


def object_array_session(params, seed):
    return {"x": np.array([None, 1], dtype=object)}


def int_key_session(params, seed):
    return {1: 2.0}


@pytest.mark.parametrize("session", [dict_session, set_session, object_array_session,
                                     object_session, int_key_session])
@pytest.mark.parametrize("cached", [False, True])
def test_results_that_could_not_come_back_identical_are_refused(tmp_path, session, cached):
    with pytest.raises(TypeError, match="not a number, string or array|keys must be str"):
        run_grid(session, GRID[:1], progress=False,
                 cache_dir=tmp_path / "c" if cached else None, fingerprint="t")
    assert not [f for f in tmp_path.rglob("*") if f.is_file()]


# ------------------------------------------------------------------ temporary files
def test_abandoned_temporaries_are_removed_and_live_ones_kept(tmp_path):
    import fcntl
    import os
    import time

    ref = run_grid(noisy_session, GRID[:2], cache_dir=tmp_path, progress=False, fingerprint="t")
    folder = session_folder(tmp_path, "t")
    old = time.time() - 120
    abandoned = folder / f".{session_key(GRID[0])}.npz.abc123.tmp"
    legacy = folder / f"{session_key(GRID[1])}.xyz.tmp"        # earlier versions' name
    live = folder / f".{session_key(GRID[1])}.npz.live01.tmp"
    young = folder / f".{session_key(GRID[0])}.npz.young1.tmp"
    for p in (abandoned, legacy, live, young):
        p.write_bytes(b"half a file")
    for p in (abandoned, legacy, live):
        os.utime(p, (old, old))
    with open(live, "rb") as held:
        fcntl.flock(held.fileno(), fcntl.LOCK_EX)              # a writer still at work
        rows = run_grid(noisy_session, GRID[:2], cache_dir=tmp_path, progress=False,
                        fingerprint="t")
        left = sorted(p.name for p in folder.glob("*.tmp"))
    assert left == sorted([live.name, young.name])
    same_rows(ref, rows)


SLOW_MODULE = '''
import os, time
import numpy as np

def session(params, seed):
    log = os.environ.get("SWEEP_TEST_LOG")
    if log and params["slow"]:
        open(os.path.join(log, f"{os.getpid()}.{params['i']}.pid"), "w").close()
        time.sleep(float(os.environ["SWEEP_TEST_SLEEP"]))
    rng = np.random.default_rng(seed)
    return {"x": float(rng.normal()), "curve": rng.normal(size=3), "f": np.float32(params["i"])}
'''

PARENT_SCRIPT = '''
import sys
sys.path.insert(0, sys.argv[1])
import sweepmod
from lfdtext.sweep import expand_grid, run_grid
grid = [{"i": i, "slow": i >= 4} for i in range(8)]
run_grid(sweepmod.session, grid, n_jobs=2, cache_dir=sys.argv[2], progress=False,
         fingerprint="t")
'''


def _children(pid):
    """Pids of the processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _running(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_kill_9_of_the_parent_ends_its_workers_and_the_sweep_resumes(tmp_path, monkeypatch):
    import os
    import signal
    import subprocess
    import time

    (tmp_path / "sweepmod.py").write_text(SLOW_MODULE)
    log, cache = tmp_path / "log", tmp_path / "cache"
    log.mkdir()
    env = {**os.environ, "SWEEP_TEST_LOG": str(log), "SWEEP_TEST_SLEEP": "60",
           "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-c", PARENT_SCRIPT, str(tmp_path), str(cache)],
                            env=env)
    children = []
    try:
        folder = session_folder(cache, "t")

        def ready():   # both workers in a slow session, the four fast ones written
            return len(list(log.glob("*.pid"))) == 2 and len(list(folder.glob("*.npz"))) == 4

        deadline = time.monotonic() + 120
        while not ready() and time.monotonic() < deadline:
            assert proc.poll() is None, "the sweep ended early"
            time.sleep(0.2)
        workers = {int(p.name.split(".")[0]) for p in log.glob("*.pid")}
        assert len(workers) == 2                     # both workers inside a slow session
        children = _children(proc.pid)
        assert workers <= set(children)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 5
        while any(_running(c) for c in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [c for c in children if _running(c)], "workers outlived their parent"
    finally:
        for pid in [proc.pid] + children:
            if _running(pid):
                os.kill(pid, signal.SIGKILL)
    # the four fast sessions were kept; resuming gives what a fresh run gives
    assert len(list(folder.glob("*.npz"))) == 4
    monkeypatch.syspath_prepend(str(tmp_path))
    import sweepmod
    grid = [{"i": i, "slow": i >= 4} for i in range(8)]
    resumed = run_grid(sweepmod.session, grid, cache_dir=cache, progress=False, fingerprint="t")
    fresh = run_grid(sweepmod.session, grid, progress=False)
    for a, b in zip(fresh, resumed):
        assert_identical(a, b)
    assert not list(folder.glob("*.tmp"))
