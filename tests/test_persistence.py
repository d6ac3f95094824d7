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
        np.testing.assert_array_equal(back.in_idx_, model.in_idx_)
        np.testing.assert_array_equal(back.out_idx_, model.out_idx_)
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
    with pytest.raises(ValueError, match="incomplete GMM"):
        GMM.load(tmp_path / "partial.npz")
    # a header without its version entry
    headless = {k: v for k, v in contents.items() if k != "__version__"}
    np.savez(tmp_path / "headless.npz", **headless)
    with pytest.raises(ValueError, match="not an lfdtext model"):
        GMM.load(tmp_path / "headless.npz")
    X, Y = data()
    GMR(2, random_state=0, max_iter=300).fit(X, Y).save(tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz") as f:
        contents = {k: v for k, v in dict(f).items() if k != "in_idx"}
    np.savez(tmp_path / "r2.npz", **contents)
    with pytest.raises(ValueError, match="incomplete GMR"):
        GMR.load(tmp_path / "r2.npz")
    # a missing file names the path
    with pytest.raises(ValueError, match="nowhere"):
        GMM.load(tmp_path / "nowhere.npz")
