"""Saving and loading models as plain .npz files."""
from __future__ import annotations

import json

import numpy as np
import pytest

from lfdtext import GMM, GMR
from lfdtext.persistence import FORMAT_VERSION, json_safe_params, load_model, save_model


def data(seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, 200)
    X = np.column_stack([x, np.cos(3 * x)])
    Y = np.column_stack([np.sin(4 * x), x ** 2]) + 0.02 * rng.normal(size=(200, 2))
    return X, Y


def test_gmm_round_trip(tmp_path):
    X, Y = data()
    g = GMM(3, random_state=0, reg_covar=1e-5, max_iter=300).fit(np.hstack([X, Y]))
    path = tmp_path / "gmm.npz"
    g.save(path)
    h = GMM.load(path)
    for name in ("weights_", "means_", "covariances_", "precisions_cholesky_",
                 "covariances_cholesky_"):
        np.testing.assert_array_equal(getattr(g, name), getattr(h, name))
    assert (h.n_iter_, h.converged_, h.lower_bound_) == (g.n_iter_, g.converged_, g.lower_bound_)
    assert h.get_params() == g.get_params()
    Z = np.hstack([X, Y])
    np.testing.assert_array_equal(g.score_samples(Z), h.score_samples(Z))


def test_gmr_round_trip(tmp_path):
    X, Y = data(1)
    for model in (GMR(4, random_state=0, cov_type="phi2", max_iter=300).fit(X, Y[:, 0]),
                  GMR.from_gmm(GMM(3, random_state=0, max_iter=300).fit(np.hstack([X, Y])),
                               [3, 0], [2])):
        path = tmp_path / "gmr.npz"
        model.save(path)
        back = GMR.load(path)
        assert back.get_params() == model.get_params()
        np.testing.assert_array_equal(back.in_dims_, model.in_dims_)
        np.testing.assert_array_equal(back.out_dims_, model.out_dims_)
        assert back.output_1d_ == model.output_1d_
        Xq = X[:10] if model.n_features_in_ == 2 else X[:10, [1, 0]]
        m1, c1 = model.predict(Xq, return_cov=True)
        m2, c2 = back.predict(Xq, return_cov=True)
        np.testing.assert_array_equal(m1, m2)
        np.testing.assert_array_equal(c1, c2)


def test_from_parameters_model_round_trip(tmp_path):
    g = GMM.from_parameters([0.3, 0.7], [[0.0, 1.0], [2.0, 3.0]], [np.eye(2), 2 * np.eye(2)])
    g.save(tmp_path / "p.npz")
    h = GMM.load(tmp_path / "p.npz")
    assert np.isnan(h.lower_bound_) and h.n_iter_ == 0
    np.testing.assert_array_equal(h.means_, g.means_)


def test_kind_is_checked(tmp_path):
    X, Y = data()
    GMR(2, random_state=0, max_iter=300).fit(X, Y).save(tmp_path / "gmr.npz")
    with pytest.raises(ValueError, match="GMR"):
        GMM.load(tmp_path / "gmr.npz")
    GMM(2, random_state=0, max_iter=300).fit(X).save(tmp_path / "gmm.npz")
    with pytest.raises(ValueError, match="GMM"):
        GMR.load(tmp_path / "gmm.npz")


def test_foreign_and_future_files_are_rejected(tmp_path):
    np.savez(tmp_path / "other.npz", a=np.arange(3))
    with pytest.raises(ValueError, match="not an lfdtext model"):
        GMM.load(tmp_path / "other.npz")
    save_model(tmp_path / "new.npz", "GMM", {"a": np.zeros(2)}, {})
    with np.load(tmp_path / "new.npz") as f:
        contents = dict(f)
    contents["__version__"] = np.array(FORMAT_VERSION + 1)
    np.savez(tmp_path / "new.npz", **contents)
    with pytest.raises(ValueError, match="version"):
        load_model(tmp_path / "new.npz", "GMM")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="path"):
        GMM.load(tmp_path / "junk.npz")


def test_file_is_plain_npz_without_pickle(tmp_path):
    g = GMM.from_parameters([1.0], [[0.0]], [[[1.0]]], random_state=np.random.default_rng(0))
    g.save(tmp_path / "g.npz")
    with np.load(tmp_path / "g.npz", allow_pickle=False) as f:
        assert str(f["__format__"]) == "lfdtext-model"
        assert str(f["__kind__"]) == "GMM"
        params = json.loads(str(f["__params__"]))
        assert all(f[name].dtype != object for name in f.files)
    # A Generator cannot be stored: it is saved as None.
    assert params["random_state"] is None and params["n_components"] == 1


def test_save_model_rejects_reserved_and_object_arrays(tmp_path):
    with pytest.raises(ValueError, match="reserved"):
        save_model(tmp_path / "a.npz", "GMM", {"__kind__": np.zeros(1)}, {})
    with pytest.raises(ValueError, match="object"):
        save_model(tmp_path / "a.npz", "GMM", {"x": np.array([None, 1])}, {})


def test_json_safe_params():
    out = json_safe_params({"a": np.int64(3), "b": np.random.default_rng(), "c": "kmeans"})
    assert out == {"a": 3, "b": None, "c": "kmeans"}
    assert isinstance(out["a"], int)


def test_incomplete_files_raise_value_error(tmp_path):
    g = GMM.from_parameters([0.4, 0.6], [[0.0], [1.0]], [[[1.0]], [[2.0]]])
    g.save(tmp_path / "g.npz")
    with np.load(tmp_path / "g.npz") as f:
        contents = dict(f)
    # a model file without its covariances
    partial = {k: v for k, v in contents.items() if k != "covariances"}
    np.savez(tmp_path / "partial.npz", **partial)
    with pytest.raises(ValueError, match=r"partial.npz': array 'covariances' missing"):
        GMM.load(tmp_path / "partial.npz")
    # a header without its version entry
    headless = {k: v for k, v in contents.items() if k != "__version__"}
    np.savez(tmp_path / "headless.npz", **headless)
    with pytest.raises(ValueError, match="not an lfdtext model"):
        GMM.load(tmp_path / "headless.npz")
    X, Y = data()
    GMR(2, random_state=0, max_iter=300).fit(X, Y).save(tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz") as f:
        contents = {k: v for k, v in dict(f).items() if k != "in_dims"}
    np.savez(tmp_path / "r2.npz", **contents)
    with pytest.raises(ValueError, match="r2.npz': array 'in_dims' missing"):
        GMR.load(tmp_path / "r2.npz")
    # a missing file names the path
    with pytest.raises(ValueError, match="nowhere"):
        GMM.load(tmp_path / "nowhere.npz")


# ---------------------------------------------------------------- quantum models
def test_qgmm_round_trip(tmp_path):
    from lfdtext import QGMM

    X, Y = data(2)
    Z = np.hstack([X, Y])
    q = QGMM(3, gamma=1.5, random_state=0, max_iter=200).fit(Z)
    q.save(tmp_path / "q.npz")
    back = QGMM.load(tmp_path / "q.npz")
    assert back.get_params() == q.get_params()
    for name in ("weights_", "means_", "covariances_", "log_likelihood_history_"):
        np.testing.assert_array_equal(getattr(back, name), getattr(q, name))
    assert (back.n_iter_, back.converged_, back.monotone_) == (q.n_iter_, q.converged_,
                                                               q.monotone_)
    np.testing.assert_array_equal(back.score_samples(Z), q.score_samples(Z))
    np.testing.assert_array_equal(back.predict_proba(Z), q.predict_proba(Z))
    with pytest.raises(ValueError, match="holds a QGMM model, not a GMM"):
        GMM.load(tmp_path / "q.npz")


@pytest.mark.parametrize("how", ["fit", "from_gmm"])
def test_qgmr_save_load_gives_identical_predictions(tmp_path, how):
    from lfdtext import QGMR

    X, Y = data(3)
    if how == "fit":
        model = QGMR(4, gamma=2.0, random_state=0, max_iter=300).fit(X, Y)
    else:
        gmm = GMM(4, random_state=0, max_iter=300).fit(np.hstack([X, Y]))
        model = QGMR.from_gmm(gmm, [0, 1], [2, 3], gamma=0.7, cov_type="exact")
    model.save(tmp_path / "qr.npz")
    back = QGMR.load(tmp_path / "qr.npz")
    assert back.get_params() == model.get_params()
    assert type(back.gmm_) is type(model.gmm_)
    Xq = np.random.default_rng(4).uniform(-0.2, 1.2, size=(300, 2))   # batch path (> 8 rows)
    m1, c1 = model.predict(Xq, return_cov=True)
    m2, c2 = back.predict(Xq, return_cov=True)
    np.testing.assert_array_equal(m1, m2)
    np.testing.assert_array_equal(c1, c2)
    for x in Xq[:5]:
        a, b = model.predict_one(x, return_cov=True), back.predict_one(x, return_cov=True)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
    with pytest.raises(ValueError, match="holds a QGMR model, not a GMR"):
        GMR.load(tmp_path / "qr.npz")


# ---------------------------------------------------------------- damaged files
def _tampered(tmp_path, model, **changes):
    """Save ``model``, rewrite some entries of its file, return the new path."""
    model.save(tmp_path / "orig.npz")
    with np.load(tmp_path / "orig.npz") as f:
        contents = dict(f)
    contents.update(changes)
    path = tmp_path / "tampered.npz"
    np.savez(path, **contents)
    return path


def _fitted_gmm():
    X, Y = data()
    return GMM(3, random_state=0, max_iter=300).fit(np.hstack([X, Y]))


@pytest.mark.parametrize("entry, value, problem", [
    ("weights", np.array([-0.2, 0.6, 0.6]), "weights must be non-negative"),
    ("weights", np.array([0.2, 0.2, 0.2]), "weights must sum to 1"),
    ("weights", np.array([np.nan, 0.5, 0.5]), "weights must be finite|NaN"),
    ("means", np.zeros((2, 4)), "means must have 3 rows"),
    ("covariances", np.zeros((3, 4, 3)), r"covariances must have shape \(3, 4, 4\)"),
    ("covariances", -np.broadcast_to(np.eye(4), (3, 4, 4)), "positive definite"),
    ("n_iter", np.array([1, 2]), "n_iter must be a numeric scalar"),
])
def test_gmm_load_validates_the_arrays(tmp_path, entry, value, problem):
    path = _tampered(tmp_path, _fitted_gmm(), **{entry: value})
    with pytest.raises(ValueError, match=problem) as info:
        GMM.load(path)
    assert "tampered.npz" in str(info.value)


def test_negative_weights_do_not_load_silently(tmp_path):
    # the case a reader met: a file whose weights were edited to be negative
    g = _fitted_gmm()
    w = g.weights_.copy()
    w[0], w[1] = -w[0], w[1] + 2.0 * w[0]     # still sums to one
    with pytest.raises(ValueError, match="tampered.npz.*non-negative"):
        GMM.load(_tampered(tmp_path, g, weights=w))


def test_truncated_file_is_a_value_error_naming_the_file(tmp_path):
    g = _fitted_gmm()
    g.save(tmp_path / "g.npz")
    raw = (tmp_path / "g.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="cut.npz.*BadZipFile.*truncated"):
        GMM.load(tmp_path / "cut.npz")


def test_damaged_json_header_is_a_value_error(tmp_path):
    g = _fitted_gmm()
    path = _tampered(tmp_path, g, __params__=np.array('{"n_components": 3,'))
    with pytest.raises(ValueError, match="tampered.npz.*damaged header.*JSON"):
        GMM.load(path)
    path = _tampered(tmp_path, g, __params__=np.array("[1, 2]"))
    with pytest.raises(ValueError, match="not a JSON object"):
        GMM.load(path)
    path = _tampered(tmp_path, g, __params__=np.array('{"no_such_param": 1}'))
    with pytest.raises(ValueError, match="tampered.npz.*parameter header does not fit GMM"):
        GMM.load(path)
    path = _tampered(tmp_path, g, __params__=np.array('{"n_components": 2}'))
    with pytest.raises(ValueError, match="n_components=2 disagrees with the 3 saved weights"):
        GMM.load(path)
    path = _tampered(tmp_path, g, __kind__=np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="damaged header.*__kind__"):
        GMM.load(path)


def test_wrong_kind_names_the_file_and_both_kinds(tmp_path):
    g = _fitted_gmm()
    path = _tampered(tmp_path, g, __kind__=np.array("GMR"))
    with pytest.raises(ValueError, match="tampered.npz' holds a GMR model, not a GMM"):
        GMM.load(path)


@pytest.mark.parametrize("entry, value, problem", [
    ("in_dims", np.array([0, 7]), r"in_dims must hold distinct dimensions in \[0, 4\)"),
    ("in_dims", np.array([0.5]), "in_dims must be a non-empty 1-D integer array"),
    ("out_dims", np.array([1, 2]), "share dimensions"),
    ("output_1d", np.array(True), "more than one output"),
    ("gmm_weights", np.array([0.5, 0.7]), "weights must sum to 1"),
    ("gmm_means", np.zeros((2, 3)), r"covariances must have shape \(2, 3, 3\)"),
])
def test_gmr_load_validates_the_arrays(tmp_path, entry, value, problem):
    X, Y = data()
    model = GMR(2, random_state=0, max_iter=300).fit(X, Y)
    path = _tampered(tmp_path, model, **{entry: value})
    with pytest.raises(ValueError, match=problem) as info:
        GMR.load(path)
    assert "tampered.npz" in str(info.value)


def test_qgmr_load_validates_the_mixture_kind(tmp_path):
    from lfdtext import QGMR

    X, Y = data()
    model = QGMR(2, random_state=0, max_iter=300).fit(X, Y)
    model.save(tmp_path / "orig.npz")
    with np.load(tmp_path / "orig.npz") as f:
        contents = dict(f)
    params = json.loads(str(contents["__params__"]))
    params["gmm_kind"] = "TPGMM"
    contents["__params__"] = np.array(json.dumps(params))
    np.savez(tmp_path / "kind.npz", **contents)
    with pytest.raises(ValueError, match="kind.npz.*joint mixture kind 'TPGMM'"):
        QGMR.load(tmp_path / "kind.npz")


def test_atomic_write_gives_the_file_the_mode_open_would(tmp_path):
    """The temporary file is private (mkstemp); the file renamed from it is not."""
    import os
    from lfdtext.persistence import atomic_write

    old = os.umask(0o027)
    try:
        path = atomic_write(tmp_path / "f.bin", lambda fh: fh.write(b"x"))
        with open(tmp_path / "direct.bin", "wb") as fh:
            fh.write(b"x")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == (tmp_path / "direct.bin").stat().st_mode & 0o777 == 0o640
