"""Tests of the QGMR experiment (lfdtext.experiments.qgmr_trajectories)."""
from __future__ import annotations

import numpy as np
import pytest

from lfdtext import GMM
from lfdtext.experiments import registry
from lfdtext.experiments import qgmr_trajectories as qt
from lfdtext.quantum import QGMR


def test_registered():
    assert "qgmr-experiments" in registry()


def test_rollout_matches_closed_form_and_detects_divergence():
    dt = 0.1
    q0 = np.array([1.0, -2.0])
    path, div = qt.rollout(lambda q: -q, q0, 30, dt, np.full(2, -10.0), np.full(2, 10.0))
    assert not div
    np.testing.assert_allclose(path, q0 * (1 - dt) ** np.arange(30)[:, None], rtol=1e-12)
    path, div = qt.rollout(lambda q: 5 * q, q0, 100, dt, np.full(2, -10.0), np.full(2, 10.0))
    assert div and np.isnan(path[-1]).all() and np.all(np.abs(path[0]) > 0)


def test_velocities_replay_the_data_under_euler():
    q = np.cumsum(np.random.default_rng(0).normal(size=(50, 3)), axis=0)
    v = qt._velocities(q, 0.05)
    np.testing.assert_allclose(q[:-1] + 0.05 * v[:-1], q[1:], rtol=1e-12, atol=1e-12)


def test_figure8_demonstrations_follow_the_pad_path():
    demos, dt, arm, pad = qt.figure8_demonstrations(2, 5.0, n_loops=1, random_state=0)
    assert dt == pytest.approx(0.2) and len(demos) == 2
    for q in demos:
        assert q.shape[1] == 7 and np.all(arm.within_limits(q))
        uv, lift = pad.to_pad(arm.forward_kinematics(q)[0])
        assert np.abs(lift).max() < 1e-4                      # pen on the pad
        assert 0.18 < np.ptp(uv[:, 0]) < 0.22 and 0.08 < np.ptp(uv[:, 1]) < 0.12
    assert demos[0].shape != demos[1].shape or not np.allclose(demos[0], demos[1])


def test_aligned_mse_forgives_delay_but_not_shape_or_divergence():
    t = np.linspace(0.0, 2 * np.pi, 200)
    ref = np.column_stack([np.sin(t), np.sin(2 * t)])
    late = np.column_stack([np.sin(t - 0.3), np.sin(2 * (t - 0.3))])
    late[t < 0.3] = ref[0]                                    # waits, then follows the path
    assert qt._mse(late, ref) > 0.02
    assert qt._mse_aligned(late, ref) < 0.1 * qt._mse(late, ref)   # only the unfinished end counts
    hold = np.repeat(ref[:1], 200, axis=0)                    # DTW cannot help a path that stays put
    assert qt._mse_aligned(hold, ref) == pytest.approx(qt._mse(hold, ref), rel=1e-12)
    small = 0.5 * ref                                         # wrong shape stays wrong
    assert qt._mse_aligned(small, ref) > 0.1 * qt._mse(small, ref)
    diverged = late.copy()
    diverged[150:] = np.nan
    assert qt._mse_aligned(diverged, ref) == np.inf


def test_active_joints_drop_only_constant_joints():
    class FakeArm:
        def forward_kinematics(self, Q):
            return Q[:, :3] + Q[:, 3:6], None
    rng = np.random.default_rng(3)
    demos = [np.column_stack([rng.normal(size=(20, 6)), np.full(20, 0.7)]) for _ in range(2)]
    reduced, full, fk = qt._active_joints(demos, FakeArm())
    assert all(d.shape == (20, 6) for d in reduced)
    np.testing.assert_array_equal(full(reduced[1]), demos[1])
    np.testing.assert_allclose(fk(reduced[0]), demos[0][:, :3] + demos[0][:, 3:6])


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_collapse_detector():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(200, 2))
    V = X @ np.array([[0.0, 1.0], [-1.0, 0.0]])
    cov = np.tile(np.eye(4), (3, 1, 1))
    same = GMM.from_parameters(np.full(3, 1 / 3), np.zeros((3, 4)), cov)
    spread = GMM.from_parameters(np.full(3, 1 / 3), rng.normal(scale=2.0, size=(3, 4)), cov)
    assert qt._collapsed(QGMR.from_gmm(same, [0, 1], [2, 3]), X, V)
    joint = GMM(4, random_state=0).fit(np.hstack([X, V]))
    assert not qt._collapsed(QGMR.from_gmm(joint, [0, 1], [2, 3], gamma=0.0), X, V)
    assert spread.n_components_ == 3


def test_lgpr_fits_a_smooth_field():
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, size=(200, 2))
    Y = np.column_stack([np.sin(2 * X[:, 0]), X[:, 0] * X[:, 1]])
    model = qt.LGPR(3).fit(X, Y)
    err = np.mean((model.predict(X) - Y) ** 2) / np.var(Y)
    assert err < 0.05


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_run_small(monkeypatch):
    monkeypatch.setitem(qt.SETTINGS, "default", {"Q": [3], "Q_multi": [3], "n_seeds": 2,
                                                  "noise": 0.01})
    result = qt.run("default")
    assert set(result.tables) == {"table2", "per_q", "table4", "table3", "noise"}
    t2 = result.tables["table2"]
    assert len(t2.rows) == 4 and t2.column("task") == ["figure8", "figure8", "letter", "letter"]
    for r in result.data["evals"].values():
        assert r["hold"] > 0 and r["mse"]["GMR"].shape == (1, 2)
        assert np.all(np.isfinite(r["mse"]["GMR"]) | r["diverged"]["GMR"])
    assert result.tables["table2"].rows[0][-1].startswith("0.00037")   # published, cited
