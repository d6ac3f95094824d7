"""The TP-GMM chapter's experiment (lfdtext.experiments.tpgmm) at default scale.

Oracles: the closed-form Hermite curve (end points and end tangents), the
frames' block structure, a hand-built path for the largest step, and the
readings the chapter makes of the default run (which frame matters when,
and where the two orders of TP-GMR differ).
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from lfdtext.experiments import registry
from lfdtext.experiments import tpgmm as ex


def test_registered():
    assert registry()["tpgmm"][1] is ex.run


def test_bad_scale():
    with pytest.raises(ValueError, match="scale"):
        ex.compute("huge")


def test_ideal_reach_end_points_and_tangents():
    t = np.linspace(0.0, 1.0, 2001)
    p0, p1 = np.array([-0.8, 0.1, 0.3]), np.array([0.7, -0.2, 2.0])
    x = ex.ideal_reach(p0, p1, t)
    np.testing.assert_allclose(x[0], p0[:2], atol=1e-12)
    np.testing.assert_allclose(x[-1], p1[:2], atol=1e-12)
    v0 = (x[1] - x[0]) / (t[1] - t[0])
    v1 = (x[-1] - x[-2]) / (t[1] - t[0])
    np.testing.assert_allclose(v0, ex.TANGENT * np.array([np.cos(0.3), np.sin(0.3)]), atol=1e-2)
    np.testing.assert_allclose(v1, ex.TANGENT * np.array([np.cos(2.0), np.sin(2.0)]), atol=1e-2)


def test_pose_frames_are_time_driven_rotations():
    A, b = ex.pose_frames(np.array([[[0.5, -1.0, np.pi / 2]]]))
    np.testing.assert_allclose(A[0, 0], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(b[0, 0], [0.0, 0.5, -1.0])


def test_max_step():
    path = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])
    assert ex.max_step(path) == pytest.approx(5.0)
    assert ex.max_step(np.stack([path, path / 5])).tolist() == pytest.approx([5.0, 1.0])


def test_demonstrations_run_from_frame_to_frame():
    data = ex.reaching_demos(seed=3)
    assert data.X.shape == (ex.N_DEMOS, ex.N_STEPS, 2)
    assert ex.reaching_demos(n_steps=50, seed=3).X.shape == (ex.N_DEMOS, 50, 2)
    tol = 5 * ex.NOISE
    np.testing.assert_allclose(data.X[:, 0], data.poses[:, 0, :2], atol=tol)
    np.testing.assert_allclose(data.X[:, -1], data.poses[:, 1, :2], atol=tol)
    dev = np.abs(data.X - data.ideal).max()
    assert 0.005 < dev < 2 * ex.DEVIATION


def test_tables_and_figures(result):
    tabs = result.tables
    cfg = ex.SETTINGS["default"]
    assert set(tabs) == {"reaching", "reaching_k_sweep", "reaching_demos_sweep", "clustering"}
    assert tabs["clustering"].column("data set") == list(cfg.cluster_sets)
    assert tabs["reaching"].column("method") == list(ex.METHODS)
    cfg = ex.SETTINGS["default"]
    assert tabs["reaching_k_sweep"].column("K") == list(cfg.k_values)
    assert cfg.n_sets >= 10 and not set(cfg.validation_sets) & set(range(cfg.n_sets))
    for name, t in tabs.items():
        vals = np.array([v for r in t.rows for v in r if isinstance(v, float)])
        assert np.all(np.isfinite(vals))
        assert np.all(vals >= 0) if name == "clustering" else np.all(vals > 0)
    # the table holds the means over the data sets of the per-set values
    d = result.data
    for m, row in zip(ex.METHODS, tabs["reaching"].rows):
        assert row[1] == pytest.approx(d.held_out[m].mean(axis=1).mean())
        assert row[2] == pytest.approx(np.median(d.new_inside[m], axis=1).mean())
    assert set(result.figures) == {"reaching", "orders", "relevance", "local_views"}


def test_the_start_frame_rules_the_beginning_and_the_target_frame_the_end(result):
    r = result.data.relevance
    np.testing.assert_allclose(r.sum(axis=1), 1.0, atol=1e-12)
    assert r[0, 0] > 0.9 and r[-1, 1] > 0.75
    t = result.data.example.t
    cross = np.flatnonzero(np.diff(np.sign(r[:, 0] - 0.5)))
    assert cross.size == 1 and 0.4 < t[cross[0]] < 0.8     # one hand-over, mid-movement


def test_product_first_jumps_where_gmr_per_frame_does_not(result):
    s = result.data.step_inside
    first, per_frame = ex.TP_METHODS
    assert np.median(s[first]) > 2 * np.median(s[per_frame])
    i = ex.order_example_index(result.data)
    o = result.data.orders
    # the frames agree on every component's time; their product moves it
    np.testing.assert_allclose(o.frames_time[i, 0], o.frames_time[i, 1], atol=1e-12)
    shift = np.abs(o.product_time[i, :, 0] - o.frames_time[i, 0, :, 0]).max()
    assert shift > 0.1


def test_per_frame_order_beats_product_first_outside_the_range(result):
    d = result.data
    first, per_frame = ex.TP_METHODS
    assert np.all(d.per_set("step", first) > d.per_set("step", per_frame))
    assert d.per_set("outside", per_frame).mean() < d.per_set("outside", first).mean()
    assert d.order_choice.chosen == "gmr-then-product"


def test_both_orders_read_one_fitted_mixture():
    train = ex.reaching_demos(n_steps=60, seed=2)
    models = ex.fit_orders(train, 3, seed=0)
    a, b = (m.tpgmm_ for m in models.values())
    np.testing.assert_array_equal(a.weights_, b.weights_)
    # a separate fit of the product-first order gives the same model (EM ignores the order)
    A, bb = train.frames()
    alone = ex.TPGMR(n_components=3, in_dims=[0], order="product-then-gmr", max_iter=300,
                     random_state=0).fit(train.data(), A, bb)
    nA, nb = ex.pose_frames(train.poses[:1])
    np.testing.assert_allclose(models["product-then-gmr"].predict(train.t, nA[0], nb[0]),
                               alone.predict(train.t, nA[0], nb[0]), atol=1e-10)


def test_clustering_rows(result):
    row = result.data.clustering[0]
    assert row.data_set == 0 and 0 <= row.stacked_phase <= 1
    assert len(result.data.clustering) >= 10


def test_per_set_rejects_unknown_setting(result):
    with pytest.raises(ValueError, match="setting"):
        result.data.per_set("sideways", ex.METHODS[0])
