"""Every public estimator through one save/load protocol: round trips and damaged files.

Each case fits a small model, saves it, loads it back and compares the
predictions bit for bit; then the file is damaged in the ways a disk, a
download or an editor damages files, and every damaged file must be
refused with one ValueError naming it.
"""
from __future__ import annotations

import io
import json
import os
import signal
import struct
import subprocess
import sys
import warnings
import zipfile

import numpy as np
import pytest

from lfdtext import GMM, GMR, QGMM, QGMR
from lfdtext import persistence
from lfdtext.approximators import GMRApproximator, IRFRLS, LWPR, LWR, PerOutput, RBFN
from lfdtext.dmp import DMP
from lfdtext.gp import GPR, LGPR, MultiTaskGP
from lfdtext.pibb import PIBB
from lfdtext.tpgmm import TPGMM, TPGMR, time_frames
from lfdtext.writing.hands import LetterLibrary, letters2d_samples
from lfdtext.writing.strokes import StrokeLibrary
from lfdtext.writing.tp_strokes import TPStrokeLibrary


# ---------------------------------------------------------------- small fits
def _rng(seed=0):
    return np.random.default_rng(seed)


def _xy(n=60, seed=0):
    rng = _rng(seed)
    x = rng.uniform(0, 1, n)
    X = np.column_stack([x, np.cos(3 * x)])
    Y = np.column_stack([np.sin(4 * x), x ** 2]) + 0.02 * rng.normal(size=(n, 2))
    return X, Y


def _rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _tp_data():
    rng = _rng(1)
    t = np.linspace(0, 1, 30)
    curve = np.column_stack([t, 0.3 * np.sin(np.pi * t)])
    X, A, b = [], [], []
    for _ in range(4):
        R, p = _rot(rng.uniform(-1, 1)), rng.normal(size=2)
        X.append(np.column_stack([t, curve @ R.T + p + 0.01 * rng.normal(size=(30, 2))]))
        Af, bf = time_frames(R[None], p[None])
        A.append(Af)
        b.append(bf)
    return np.array(X), np.array(A), np.array(b)


def _strokes():
    rng = _rng(5)
    t = np.linspace(0.0, 1.0, 60)
    c = np.column_stack([t + 0.1 * np.sin(2 * np.pi * t), 0.3 * np.sin(np.pi * t)])
    S, kinds = [], []
    for kind, turn in (("horizontal", 0.0), ("vertical", -np.pi / 2)):
        for _ in range(5):
            M = rng.uniform(100, 300) * _rot(turn + rng.uniform(-0.2, 0.2))
            S.append(rng.uniform(0, 400, 2) + c @ M.T)
            kinds.append(kind)
    return S, kinds


def _approx_data():
    x = np.linspace(0, 1, 80)
    return x, np.sin(5 * x)


def _fit_pibb():
    return PIBB(random_state=0).optimize(lambda th: np.sum((th - 0.5) ** 2, axis=-1),
                                         np.zeros(3), 1.0, n_updates=4)


_X, _Y = _xy()
_XQ = _xy(9, seed=7)[0]
_TP = _tp_data()
_T = np.linspace(0, 1, 50)
_TRAJ = np.column_stack([np.sin(3 * _T), _T ** 2])
_P0, _P1 = np.array([50.0, 80.0]), np.array([350.0, 480.0])

#: id -> (fit(), predict(model) -> tuple of arrays)
CASES = {
    "GMM": (lambda: GMM(3, random_state=0).fit(np.hstack([_X, _Y])),
            lambda m: (m.score_samples(np.hstack([_XQ, _Y[:9]])),)),
    "QGMM": (lambda: QGMM(2, random_state=0, max_iter=50).fit(np.hstack([_X, _Y])),
             lambda m: (m.score_samples(np.hstack([_XQ, _Y[:9]])),)),
    "GMR": (lambda: GMR(3, random_state=0).fit(_X, _Y),
            lambda m: m.predict(_XQ, return_cov=True)),
    "QGMR": (lambda: QGMR(3, random_state=0, max_iter=50).fit(_X, _Y),
             lambda m: m.predict(_XQ, return_cov=True)),
    "TPGMM": (lambda: TPGMM(3, random_state=0).fit(*_TP),
              lambda m: (m.score_samples(_TP[0][:1], _TP[1][:1], _TP[2][:1]),)),
    "TPGMR": (lambda: TPGMR(3, in_dims=[0], random_state=0).fit(*_TP),
              lambda m: m.predict(_TP[0][0][:, :1], _TP[1][0], _TP[2][0], return_cov=True)),
    "GPR": (lambda: GPR(random_state=0, n_init=1, max_iter=30).fit(_X, _Y),
            lambda m: m.predict(_XQ, return_std=True)),
    "MultiTaskGP": (lambda: MultiTaskGP(random_state=0, n_init=1, max_iter=30).fit(_X, _Y),
                    lambda m: m.predict(_XQ, return_std=True)),
    "LGPR": (lambda: LGPR(random_state=0, max_iter=20).fit(_X, _Y[:, 0]),
             lambda m: (m.predict(_XQ),)),
    "DMP": (lambda: DMP(10).fit(_T, _TRAJ), lambda m: m.rollout(goal=[1.0, 2.0])),
    "DMP-gmr": (lambda: DMP(10, forcing="gmr", n_components=3, random_state=0).fit(_T, _TRAJ),
                lambda m: m.rollout()),
    "DMP-approximator": (lambda: DMP(approximator=LWR(6)).fit(_T, _TRAJ),
                         lambda m: m.rollout()),
    "RBFN": (lambda: RBFN(8).fit(*_approx_data()), lambda m: (m.predict(_XQ[:, 0]),)),
    "LWR": (lambda: LWR(6).fit(*_approx_data()), lambda m: (m.predict(_XQ[:, 0]),)),
    "LWPR": (lambda: LWPR(random_state=0, n_iter=3).fit(*_approx_data()),
             lambda m: (m.predict(_XQ[:, 0]),)),
    "IRFRLS": (lambda: IRFRLS(10, random_state=0).fit(*_approx_data()),
               lambda m: (m.predict(_XQ[:, 0]),)),
    "GMRApproximator": (lambda: GMRApproximator(3, random_state=0).fit(*_approx_data()),
                        lambda m: (m.predict(_XQ[:, 0]),)),
    "PerOutput": (lambda: PerOutput(LWR(5)).fit(_X, _Y), lambda m: (m.predict(_XQ),)),
    "StrokeLibrary": (lambda: StrokeLibrary(6, random_state=0).fit(*_strokes()),
                      lambda m: (m.primitive_for("vertical").generate(_P0, _P1),)),
    "TPStrokeLibrary": (lambda: TPStrokeLibrary(3, n_points=60, random_state=0).fit(*_strokes()),
                        lambda m: (m.generate("horizontal", _P0, _P1),)),
    "LetterLibrary": (lambda: LetterLibrary(random_state=0).fit(letters2d_samples("C")),
                      lambda m: tuple(m.generate("C"))),
    "PIBBHistory": (_fit_pibb, lambda m: (m.means, m.covariances, m.mean_costs)),  # a PIBBHistory
}

_FITTED: dict = {}


def fitted(name):
    if name not in _FITTED:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _FITTED[name] = CASES[name][0]()
    return _FITTED[name]


def predictions(name, model):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = CASES[name][1](model)
    return [np.asarray(a) for a in (out if isinstance(out, tuple) else (out,))]


def _contents(path):
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def _rewrite(path, contents):
    np.savez(path, **contents)
    return path


def _params(contents):
    return json.loads(str(contents["__params__"]))


def _with_params(contents, params):
    return dict(contents, __params__=np.array(json.dumps(params)))


@pytest.fixture(params=sorted(CASES))
def case(request, tmp_path):
    name = request.param
    model = fitted(name)
    path = tmp_path / "model.npz"
    model.save(path)
    return name, model, path


# ---------------------------------------------------------------- round trips
def test_round_trip_is_bit_for_bit(case):
    name, model, path = case
    back = type(model).load(path)
    assert type(back) is type(model)
    if hasattr(model, "get_params") and name != "PerOutput":
        assert json.dumps(back.get_params(), default=repr) == json.dumps(
            model.get_params(), default=repr)
    for a, b in zip(predictions(name, model), predictions(name, back)):
        np.testing.assert_array_equal(a, b)


def test_save_does_not_change_the_model(case, tmp_path):
    name, model, path = case
    before = predictions(name, model)
    state_before = model._state()
    model.save(tmp_path / "again.npz")
    arrays, params = model._state()
    assert params == state_before[1]
    for k, v in state_before[0].items():
        np.testing.assert_array_equal(arrays[k], v)
    for a, b in zip(before, predictions(name, model)):
        np.testing.assert_array_equal(a, b)
    assert (tmp_path / "again.npz").read_bytes() == path.read_bytes()


def test_save_and_load_accept_the_same_names(case, tmp_path):
    name, model, _ = case
    written = model.save(tmp_path / "plain")
    assert written == tmp_path / "plain.npz" and written.is_file()
    back = type(model).load(tmp_path / "plain")
    for a, b in zip(predictions(name, model), predictions(name, back)):
        np.testing.assert_array_equal(a, b)
    buf = io.BytesIO()
    model.save(buf)
    buf.seek(0)
    type(model).load(buf)


def test_a_folder_is_refused(case, tmp_path):
    _, model, _ = case
    folder = tmp_path / "folder"
    folder.mkdir()
    with pytest.raises(ValueError, match="folder.*is a folder"):
        model.save(folder)
    with pytest.raises(ValueError, match="folder"):
        type(model).load(folder)


# ---------------------------------------------------------------- damaged files
def _refused(model, path, pattern=None):
    with pytest.raises(ValueError, match=pattern) as info:
        type(model).load(path)
    assert f"path: '{path}'" in str(info.value)
    return str(info.value)


def test_truncated_file_is_refused(case):
    _, model, path = case
    raw = path.read_bytes()
    for cut in (10, len(raw) // 2, len(raw) - 30):
        path.write_bytes(raw[:cut])
        _refused(model, path, "cannot read")


def _central_entries(raw):
    """Offsets of the central-directory entries of a zip archive."""
    out, at = [], raw.find(b"PK\x01\x02")
    while at >= 0:
        out.append(at)
        at = raw.find(b"PK\x01\x02", at + 4)
    return out


@pytest.mark.parametrize("where", ["version_needed", "local_signature", "compression",
                                   "central_size", "local_name_length"])
def test_damaged_zip_header_is_refused(case, where):
    _, model, path = case
    raw = bytearray(path.read_bytes())
    central = _central_entries(bytes(raw))[0]
    if where == "version_needed":          # central directory: version needed to extract
        raw[central + 6:central + 8] = struct.pack("<H", 0xFFFF)
    elif where == "local_signature":
        raw[0] ^= 0xFF
    elif where == "compression":           # an unknown compression method
        raw[central + 10:central + 12] = struct.pack("<H", 99)
    elif where == "central_size":          # uncompressed size of the first member
        raw[central + 24:central + 28] = struct.pack("<I", 3)
    else:
        raw[26:28] = struct.pack("<H", 0xFFF0)
    path.write_bytes(bytes(raw))
    _refused(model, path, "cannot read an lfdtext model")


def test_another_kind_is_refused(case):
    _, model, path = case
    c = _contents(path)
    c["__kind__"] = np.array("GMM" if type(model).__name__ != "GMM" else "GMR")
    _refused(model, _rewrite(path, c), "holds a .* model, not a")


def test_missing_and_extra_arrays_are_refused(case):
    _, model, path = case
    c = _contents(path)
    first = sorted(k for k in c if not k.startswith("__"))[0]
    _refused(model, _rewrite(path, {k: v for k, v in c.items() if k != first}), "missing")
    _refused(model, _rewrite(path, dict(c, stray=np.zeros(3))), "unexpected|stray")


def _float_arrays(c):
    return [k for k in sorted(c) if not k.startswith("__") and c[k].dtype.kind == "f"
            and c[k].size]


@pytest.mark.parametrize("value", [np.nan, np.inf, 1e300])
def test_non_finite_or_huge_values_are_refused(case, value):
    _, model, path = case
    c = _contents(path)
    for name in _float_arrays(c):
        if np.isnan(value) and name.endswith("lower_bound"):
            continue     # NaN is the lower bound of a model not fitted by EM
        a = c[name].copy()
        a.flat[a.size // 2] = value
        _refused(model, _rewrite(path, dict(c, **{name: a})))


def _huge_member(path, name):
    """Replace member ``name`` by an npy header declaring a (10^6, 10^6) array (few bytes)."""
    c = _contents(path)
    c.pop(name)
    np.savez(path, **c)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10 ** 6, 10 ** 6)})
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr(name + ".npy", header.getvalue() + b"\0" * 64)


def test_huge_declared_shape_is_refused_before_reading(case):
    _, model, path = case
    name = _float_arrays(_contents(path))[0]
    _huge_member(path, name)
    _refused(model, path, r"declares shape \(1000000, 1000000\)")


def test_declared_shape_must_match_the_stored_bytes(case):
    _, model, path = case
    c = _contents(path)
    name = _float_arrays(c)[0]
    c.pop(name)
    np.savez(path, **c)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (4,)})
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr(name + ".npy", header.getvalue() + b"\0" * 8)
    _refused(model, path, "holds 8")


# ------------------------------------------ values fit could not have produced
def _weights_up(a):
    return a * 1.5


def _negate_first(a):
    a = a.copy()
    a.flat[0], a.flat[1] = -a.flat[0], a.flat[1] + 2 * a.flat[0]   # same sum
    return a


def _not_pd(a):
    return -a


def _zero(a):
    return np.zeros_like(a)


def _zero_first_diag(a):
    a = a.copy()
    a[0, 0, 0] = 0.0
    return a


def _nudged(a):
    a = a.copy()
    a.flat[a.size // 2] += 0.1 * (1.0 + abs(a.flat[a.size // 2]))
    return a


#: (case, array, change, message)
INVALID = [
    ("GMM", "weights", _negate_first, "non-negative"),
    ("GMM", "weights", _weights_up, "sum to 1"),
    ("GMM", "covariances", _not_pd, "positive definite"),
    ("QGMM", "covariances", _not_pd, "positive definite"),
    ("GMR", "gmm_weights", _weights_up, "sum to 1"),
    ("GMR", "gmm_covariances", _not_pd, "positive definite"),
    ("TPGMM", "weights", _negate_first, "non-negative"),
    ("TPGMM", "weights", _weights_up, "sum to 1"),
    ("TPGMM", "covariances", _not_pd, "positive definite"),
    ("TPGMR", "tpgmm_weights", _weights_up, "sum to 1"),
    ("TPGMR", "tpgmm_covariances", _not_pd, "positive definite"),
    ("TPStrokeLibrary", "vertical.tpgmm_weights", _negate_first, "non-negative"),
    ("LWR", "param_priors", _negate_first, "non-negative"),
    ("LWR", "param_shapes", _zero, "positive diagonal"),
    ("RBFN", "param_shapes", _zero_first_diag, "positive diagonal"),
    ("LWPR", "param_shapes", _zero, "positive diagonal"),
    ("LWPR", "param_priors", _negate_first, "non-negative"),
    ("GMRApproximator", "param_priors", _weights_up, "sum to 1"),
    ("GMRApproximator", "param_priors", _negate_first, "non-negative"),
    ("GMRApproximator", "param_shapes", _zero, "positive diagonal"),
    ("PerOutput", "out1.param_shapes", _zero, "positive diagonal"),
    ("DMP-approximator", "approx0.param_priors", _negate_first, "non-negative"),
    ("DMP-gmr", "gmr_gmm_covariances", _not_pd, "positive definite"),
    ("GPR", "chol", _nudged, "Cholesky factor"),
    ("GPR", "y_std", _zero, "must be > 0"),
    ("MultiTaskGP", "task_cholesky", _zero, "positive definite"),
    ("MultiTaskGP", "noise_variance", _zero, "must be > 0"),
    ("LGPR", "centres", _nudged, "centres are not the means"),
    ("LGPR", "length_scale", _zero, "must be > 0"),
    ("PIBBHistory", "weights", _weights_up, "sum to 1"),
    ("PIBBHistory", "covariances", _not_pd, "positive semi-definite"),
]


@pytest.mark.parametrize("name, array, change, message", INVALID,
                         ids=[f"{c}-{a}-{f.__name__}" for c, a, f, _ in INVALID])
def test_values_fit_could_not_produce_are_refused(tmp_path, name, array, change, message):
    model = fitted(name)
    path = model.save(tmp_path / "model.npz")
    c = _contents(path)
    _refused(model, _rewrite(path, dict(c, **{array: change(c[array])})), message)


def _header(name, edit):
    def apply(params):
        edit(params)
        return params
    return name, apply


#: (case, edit of the JSON header, message): a header that disagrees with the arrays
HEADERS = [
    ("GMM", lambda p: p.update(n_components=10 ** 9), "disagrees with the 3 saved weights"),
    ("QGMM", lambda p: p.update(n_components=5), "disagrees"),
    ("GMR", lambda p: p["estimator"].update(n_components=10 ** 9), "disagrees"),
    ("GMR", lambda p: p["gmm"].update(n_components=7), "disagrees"),
    ("TPGMM", lambda p: p.update(n_components=10 ** 9), "disagrees with the 3 saved weights"),
    ("TPGMR", lambda p: p["estimator"].update(in_dims=[1]), "disagrees with the saved in_dims"),
    ("LWR", lambda p: p["params"].update(n_basis=9), "imply 9 basis functions"),
    ("RBFN", lambda p: p.update(n_outputs=3), "true only for one output"),
    ("IRFRLS", lambda p: p["params"].update(n_features=11), "imply 11 basis functions"),
    ("GMRApproximator", lambda p: p["params"].update(n_components=4), "imply 4"),
    ("PerOutput", lambda p: p.update(n_outputs=3), "n_outputs"),
    ("GPR", lambda p: p.update(single=True), "single"),
    ("MultiTaskGP", lambda p: p.update(route="eigen"), "factor_|missing"),
    ("LGPR", lambda p: p.update(single="yes"), "single"),
    ("DMP", lambda p: p["params"].update(n_basis=12), r"weights must have shape \(12, 2\)"),
    ("DMP", lambda p: p["params"].update(variant="spline"), "variant"),
    ("StrokeLibrary", lambda p: p["counts"].update(vertical=2), "shapes"),
    ("TPStrokeLibrary", lambda p: p.update(kinds=["loop"]), "stroke kinds"),
    ("GMM", lambda p: p.update(no_such_parameter=1), "does not fit GMM"),
]


@pytest.mark.parametrize("name, edit, message", HEADERS,
                         ids=[f"{h[0]}-{i}" for i, h in enumerate(HEADERS)])
def test_header_disagreeing_with_the_arrays_is_refused(tmp_path, name, edit, message):
    model = fitted(name)
    path = model.save(tmp_path / "model.npz")
    c = _contents(path)
    params = _params(c)
    edit(params)
    _refused(model, _rewrite(path, _with_params(c, params)), message)


# ---------------------------------------------------------------- atomic writes
def test_a_save_that_fails_midway_leaves_the_old_file(tmp_path, monkeypatch):
    old = fitted("GMM")
    path = old.save(tmp_path / "m.npz")
    before = path.read_bytes()

    def broken_savez(fh, **arrays):
        fh.write(b"PK\x03\x04 half of a model")
        raise OSError("disk full")

    monkeypatch.setattr(persistence.np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        fitted("GMR").save(path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["m.npz"]          # the temporary file is gone
    GMM.load(path)


def test_a_save_killed_midway_leaves_the_old_file(tmp_path):
    path = fitted("GMM").save(tmp_path / "m.npz")
    before = path.read_bytes()
    script = (
        "import os, signal, sys\n"
        "from lfdtext.persistence import atomic_write\n"
        "def write(fh):\n"
        "    fh.write(b'PK\\x03\\x04 part of a new model')\n"
        "    fh.flush()\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
        "atomic_write(sys.argv[1], write)\n"
    )
    proc = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True)
    assert proc.returncode == -signal.SIGKILL
    assert path.read_bytes() == before
    GMM.load(path)


def test_atomic_write_replaces_and_refuses_bad_destinations(tmp_path):
    target = tmp_path / "out.bin"
    assert persistence.atomic_write(target, lambda fh: fh.write(b"one")) == target
    persistence.atomic_write(target, lambda fh: fh.write(b"two"))
    assert target.read_bytes() == b"two" and os.listdir(tmp_path) == ["out.bin"]
    with pytest.raises(ValueError, match="does not exist"):
        persistence.atomic_write(tmp_path / "no" / "x.bin", lambda fh: None)
    with pytest.raises(ValueError, match="is a folder"):
        persistence.atomic_write(tmp_path, lambda fh: None)


def test_every_class_with_save_is_covered():
    import importlib
    import inspect
    import pkgutil

    import lfdtext
    from lfdtext.base import SaveLoadMixin

    found = set()
    for info in pkgutil.walk_packages(lfdtext.__path__, "lfdtext."):
        if ".experiments" in info.name or info.name.endswith(".cli"):
            continue
        module = importlib.import_module(info.name)
        for obj in vars(module).values():
            if inspect.isclass(obj) and issubclass(obj, SaveLoadMixin) \
                    and obj.__module__ == module.__name__ and obj is not SaveLoadMixin \
                    and obj.__name__ not in ("BaseMixture", "MixtureOfLinearModels"):
                found.add(obj.__name__)
    covered = {type(fitted(name)).__name__ for name in CASES}
    assert len(found) >= 20 and found <= covered, sorted(found - covered)


# ---------------------------------------------------------------- metadata
@pytest.mark.parametrize("name", ["StrokeLibrary", "TPStrokeLibrary"])
@pytest.mark.parametrize("metadata", ["key", ["key"], 3])
def test_metadata_that_is_no_dict_is_refused_and_nothing_is_written(name, metadata, tmp_path):
    model = fitted(name)
    path = tmp_path / "library.npz"
    with pytest.raises(TypeError, match=f"metadata must be a dict.*got {type(metadata).__name__}"):
        model.save(path, metadata=metadata)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["StrokeLibrary", "TPStrokeLibrary"])
def test_metadata_comes_back_as_saved(name, tmp_path):
    model = fitted(name)
    back = type(model).load(model.save(tmp_path / "library.npz", metadata={"key": "abc", "n": 3}))
    assert back.metadata_ == {"key": "abc", "n": 3}
