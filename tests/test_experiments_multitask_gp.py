"""Tests of the multi-task GP chapter's experiment (SARCOS learning curves, iiwa control)."""
from __future__ import annotations

import numpy as np
import pytest

from lfdtext.datasets import sarcos_split
from lfdtext.experiments import registry, single_blas_thread
from lfdtext.experiments import multitask_gp as invdyn


def test_registered():
    assert registry()["multitask_gp"][1] is invdyn.run


def test_sarcos_split_is_fixed_and_disjoint():
    X, Y, pool, test = sarcos_split()
    assert X.shape == (4449, 21) and Y.shape == (4449, 7)
    assert len(test) == 1000 and len(pool) == 3449
    assert np.intersect1d(pool, test).size == 0
    assert np.array_equal(np.sort(np.concatenate([pool, test])), np.arange(4449))
    _, _, pool2, test2 = sarcos_split()
    np.testing.assert_array_equal(test, test2)
    with pytest.raises(ValueError, match="n_test"):
        sarcos_split(n_test=0)


def test_learning_curves_shapes_and_sanity():
    c = invdyn.learning_curves([40], 1, random_state=0)
    assert c.gpr.shape == (1, 1, 7) and c.mtgp.shape == (1, 1, 7)
    assert c.mtgp_diagonal.shape == (1, 1, 7) and c.repeats == 1
    assert np.all(np.isfinite(c.gpr)) and np.all(np.isfinite(c.mtgp))
    # even 40 examples beat predicting the mean torque on every joint
    assert np.all(c.gpr < 1.0) and np.all(c.mtgp < 1.0) and np.all(c.mtgp_diagonal < 1.0)
    R = c.task_correlation[0, 0]
    np.testing.assert_allclose(np.diag(R), 1.0)
    assert np.all(np.linalg.eigvalsh(R) > -1e-10)
    table = invdyn._table(c)
    assert table.column("joint") == list(range(1, 8))
    assert table.column("GPR") == [float(v) for v in c.gpr[0, 0]]
    assert len(table.columns) <= 7
    table.to_markdown()
    with pytest.raises(ValueError, match="repeats"):
        invdyn.learning_curves([40], 0)
    with pytest.raises(ValueError, match="at least 10 draws"):
        invdyn.size_comparisons(c)


def test_size_comparisons_against_scipy():
    """Means, paired differences and their intervals against scipy's t distribution."""
    from scipy import stats

    rng = np.random.default_rng(4)
    gpr = rng.uniform(0.05, 0.1, size=(2, 12, 7))
    mtgp = gpr * rng.uniform(0.8, 1.1, size=gpr.shape)
    diag = gpr * rng.uniform(0.9, 1.2, size=gpr.shape)
    c = invdyn.SarcosCurves(sizes=np.array([100, 200]), gpr=gpr, mtgp=mtgp,
                            mtgp_diagonal=diag, task_correlation=np.zeros((2, 12, 7, 7)))
    comps = invdyn.size_comparisons(c)
    assert [k.n for k in comps] == [100, 200]
    for i, k in enumerate(comps):
        d = mtgp[i].mean(1) - gpr[i].mean(1)
        half = stats.t.ppf(0.975, 11) * stats.sem(d)
        assert k.difference.difference.mean == pytest.approx(d.mean(), rel=1e-12)
        assert k.difference.difference.low == pytest.approx(d.mean() - half, rel=1e-9)
        assert k.difference.a_lower == int(np.sum(d < 0))
        e = mtgp[i].mean(1) - diag[i].mean(1)
        assert k.coupling.difference.mean == pytest.approx(e.mean(), rel=1e-12)
        f = diag[i].mean(1) - gpr[i].mean(1)
        assert k.lengths.difference.mean == pytest.approx(f.mean(), rel=1e-12)
        assert k.gpr.mean == pytest.approx(gpr[i].mean(), rel=1e-12)
    t = invdyn._comparison_table(comps)
    assert t.column("mtgp_lower") == [k.difference.a_lower for k in comps]
    assert len(t.columns) <= 7 and "multi-task − GPR" in t.to_markdown()


def test_simulated_torques_are_mujocos_own():
    """Independent checks: MuJoCo's forward dynamics under these torques gives
    the accelerations back, and away from zero velocity they are Pinocchio's
    rigid-body torques plus damping plus the full Coulomb level against the motion."""
    import mujoco

    from lfdtext.robot import MujocoArm, excitation_trajectory, iiwa

    arm = iiwa()
    _, q, v, a = excitation_trajectory(arm, 2.0, invdyn.IIWA_DT, random_state=3)
    with MujocoArm(arm) as sim:
        tau = invdyn.simulated_torques(sim, q, v, a)
        m, d = sim.model, sim.data
        for i in range(0, len(q), 25):
            d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q[i], v[i], tau[i]
            mujoco.mj_forward(m, d)
            np.testing.assert_allclose(d.qacc, a[i], atol=1e-8)
        with pytest.raises(ValueError, match="same number of rows"):
            invdyn.simulated_torques(sim, q, v, a[:-1])
    dry = tau - (arm.inverse_dynamics(q, v, a) + arm.damping * v)
    # never more than the Coulomb level (a soft constraint: near zero speed it
    # also depends on the acceleration) ...
    assert np.all(np.abs(dry) <= arm.coulomb + 1e-9)
    # ... and the full level against the motion once a joint moves fast (MuJoCo's
    # smoothing zone scales with the joint's inverse inertia: widest at the light wrist)
    fast = np.abs(v) > np.where(np.arange(7) < 6, 0.2, 1.0)
    np.testing.assert_allclose(dry[fast], (np.sign(v) * arm.coulomb)[fast], atol=1e-6)


def test_iiwa_dataset_rows_and_noise():
    from lfdtext.robot import MujocoArm, iiwa

    with MujocoArm(iiwa()) as sim:
        X, Y, traj = invdyn.iiwa_dataset(sim, 2, 1.5, noise_std=0.3, random_state=0)
        exact = invdyn.simulated_torques(sim, X[:, :7], X[:, 7:14], X[:, 14:])
        with pytest.raises(ValueError, match="noise_std"):
            invdyn.iiwa_dataset(sim, 1, 1.0, noise_std=-1.0)
    assert X.shape == (300, 21) and Y.shape == (300, 7)
    np.testing.assert_array_equal(traj, np.repeat([0, 1], 150))
    # two different excitation trajectories, each starting at its own state
    assert not np.allclose(X[0], X[150])
    noise = Y - exact
    assert abs(noise.std() - 0.3) < 0.03 and abs(noise.mean()) < 0.03


def test_iiwa_residual_learning_on_held_out_trajectories():
    models = invdyn.iiwa_residual_models(2, 1, 100, trajectory_duration=10.0, random_state=0)
    s = models.nmse
    # the held-out trajectory: 1000 rows of a trajectory no training row comes from
    assert models.X_test.shape == (1000, 21) and models.X_train.shape == (100, 21)
    np.testing.assert_array_equal(models.trajectory_test, 2)
    assert set(models.trajectory_train) <= {0, 1}
    gap = np.min(np.linalg.norm(models.X_test[:, None, :] - models.X_train[None], axis=2),
                 axis=1)
    assert gap.min() > 0.1                     # no training row next to a test row
    # learning the residual beats the nominal rigid-body model on every joint but the
    # gravity-dominated shoulder, and on average by an order of magnitude
    assert np.mean(s["nominal + GPR"]) < 0.2 * np.mean(s["nominal rigid body"])
    assert np.mean(s["nominal + multi-task GPR"]) < np.mean(s["nominal rigid body"])
    # the rigid-body model leaves the friction-dominated wrist (joints 5-7) unexplained
    assert np.all(s["nominal rigid body"][4:] > 0.9)
    # rows between training rows of the same trajectories are easier than new trajectories
    assert np.mean(models.nmse_seen["nominal + multi-task GPR"]) < np.mean(
        s["nominal + multi-task GPR"])
    with pytest.raises(ValueError, match="n_train"):
        invdyn.iiwa_residual_models(1, 1, 10_000, trajectory_duration=1.0)

    tr = invdyn.tracking_comparison(models, duration=0.6)
    res = tr.results
    assert set(res) == {"PD", "PD + exact rigid body", "PD + nominal rigid body",
                        "PD + nominal + GPR", "PD + nominal + multi-task GPR"}
    # a dynamics feed-forward term beats PD alone
    assert res["PD + exact rigid body"].ee_rms < res["PD"].ee_rms
    nm = invdyn._nmse_table(s)
    assert nm.column("joint")[-1] == "mean" and len(nm.columns) <= 7
    assert nm.column("nominal + GPR")[-1] == pytest.approx(np.mean(s["nominal + GPR"]))


def test_iiwa_draws_reuse_one_plant_like_fresh_ones():
    """Draws on one shared plant give what a fresh plant per draw gives."""
    s = dict(n_train_trajectories=1, n_test_trajectories=1, trajectory_duration=1.0,
             n_train=20, duration=0.2, n_init=1)
    draws, first, _ = invdyn.iiwa_draws([3, 4], s)
    assert list(draws.seeds) == [3, 4] and draws.own_velocity.shape == (2, 3)
    assert set(draws.ee_rms) == {"PD", "PD + exact rigid body", "PD + nominal rigid body",
                                 "PD + nominal + GPR", "PD + nominal + multi-task GPR"}
    for k, seed in enumerate([3, 4]):
        fresh = invdyn.iiwa_residual_models(1, 1, 20, trajectory_duration=1.0,
                                            random_state=np.random.default_rng([seed, 0]))
        for name, v in fresh.nmse.items():
            np.testing.assert_allclose(draws.nmse[name][k], v, rtol=1e-9)
    np.testing.assert_array_equal(first.X_train, invdyn.iiwa_residual_models(
        1, 1, 20, trajectory_duration=1.0, random_state=np.random.default_rng([3, 0])).X_train)
    with pytest.raises(ValueError, match="seeds"):
        invdyn.iiwa_draws([], s)


def test_iiwa_comparison_against_scipy():
    """The iiwa readings over draws against scipy's t interval and direct counts."""
    from scipy import stats

    rng = np.random.default_rng(5)
    D = 10
    models = ["nominal rigid body", "exact rigid body (no friction)", "nominal + GPR",
              "nominal + multi-task GPR"]
    ctrls = ["PD", "PD + exact rigid body", "PD + nominal rigid body", "PD + nominal + GPR",
             "PD + nominal + multi-task GPR"]
    nmse = {k: rng.uniform(0.01, 1.0, size=(D, 7)) for k in models}
    seen = {k: nmse[k] * rng.uniform(0.5, 1.0, size=(D, 7)) for k in models[2:]}
    ee = {k: rng.uniform(1e-3, 1e-2, size=D) for k in ctrls}
    draws = invdyn.IiwaDraws(seeds=np.arange(1, D + 1), nmse=nmse, nmse_seen=seen, ee_rms=ee,
                             joint_rms={k: np.zeros((D, 7)) for k in ctrls},
                             own_velocity=np.ones((D, 3), dtype=bool))
    c = invdyn.iiwa_comparison(draws)

    def t_interval(x):
        return stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))

    x = 1e3 * (ee["PD + nominal + GPR"] - ee["PD + nominal rigid body"])
    d = c.differences["gpr-nominal"]
    assert (d.difference.low, d.difference.high) == pytest.approx(t_interval(x), rel=1e-9)
    assert d.a_lower == int(np.sum(x < 0)) and d.n == D
    g, m = nmse["nominal + GPR"].mean(1), nmse["nominal + multi-task GPR"].mean(1)
    assert (c.ratio.low, c.ratio.high) == pytest.approx(t_interval(m / g), rel=1e-9)
    assert c.differences["nmse"].difference.mean == pytest.approx(np.mean(m - g), rel=1e-12)
    f = (m - seen["nominal + multi-task GPR"].mean(1)) - (g - seen["nominal + GPR"].mean(1))
    assert c.differences["flattery"].difference.mean == pytest.approx(f.mean(), rel=1e-12)
    assert c.nmse_seen["nominal + GPR"].mean == pytest.approx(seen["nominal + GPR"].mean())
    t = invdyn._draws_tracking_table(c, D)
    assert t.column("tool RMS (mm)") == pytest.approx([1e3 * ee[k].mean() for k in ctrls])
    assert len(t.columns) <= 7 and "10 draws" in t.caption
    n = invdyn._draws_nmse_table(c, D)
    assert n.column("seen")[:2] == [None, None] and len(n.columns) <= 7
    assert n.column("nMSE")[2] == pytest.approx(g.mean())
    with pytest.raises(ValueError):
        invdyn.iiwa_comparison(invdyn.IiwaDraws(
            seeds=np.arange(3), nmse={k: v[:3] for k, v in nmse.items()},
            nmse_seen={k: v[:3] for k, v in seen.items()}, ee_rms={k: v[:3] for k, v in ee.items()},
            joint_rms={}, own_velocity=np.ones((3, 3), dtype=bool)))


def test_full_scale_uses_the_rows_that_exist():
    """The chapter and book/reproducing.md say: no 10000-row run; --full draws
    its largest training set (n = 1100) from the 3449-row pool."""
    _, _, pool, _ = sarcos_split()
    full = invdyn.SETTINGS["full"]
    assert list(full["sizes"]) == list(range(100, 1200, 100))
    assert max(full["sizes"]) <= len(pool) < 10_000
    for scale, s in invdyn.IIWA_SETTINGS.items():
        rows = s["n_train_trajectories"] * round(s["trajectory_duration"] / invdyn.IIWA_DT)
        assert s["n_train"] <= rows, scale


# ------------------------------------------------------------------ the sweep runner
def test_learning_curves_are_the_same_on_one_and_two_workers_and_when_resumed(monkeypatch,
                                                                              tmp_path):
    """The SARCOS grid through lfdtext.sweep.run_grid: one worker, two joblib workers, and
    a run interrupted after one training set then resumed from its session files."""
    def curves(**kw):
        return invdyn.learning_curves([30, 40], 1, random_state=3, **kw)

    one = curves()
    two = curves(n_jobs=2)
    real, calls = invdyn.sarcos_session, []

    def interrupted(params, seed):
        if calls:
            raise RuntimeError("interrupted")
        calls.append(params)
        return real(params, seed)

    monkeypatch.setattr(invdyn, "sarcos_session", interrupted)   # where learning_curves looks
    with pytest.raises(RuntimeError, match="interrupted"):
        curves(cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*/*.npz"))) == 1
    monkeypatch.setattr(invdyn, "sarcos_session", lambda p, s: calls.append(p) or real(p, s))
    resumed = curves(cache_dir=tmp_path)
    assert len(calls) == 2 and len(list(tmp_path.glob("*/*.npz"))) == 2   # only the rest ran
    for other in (two, resumed):
        for key in ("sizes", "gpr", "mtgp", "mtgp_diagonal", "task_correlation"):
            np.testing.assert_array_equal(getattr(other, key), getattr(one, key))


def test_a_sarcos_session_is_the_two_models_fitted_on_its_rows():
    """One session against GPR and MultiTaskGP fitted here on the same rows and seed."""
    from lfdtext.gp import GPR, MultiTaskGP, nmse

    X, Y, pool, test = sarcos_split()
    rows = pool[:25]
    out = invdyn.sarcos_session(dict(n=25, repeat=0, rows=rows.tolist(), fit_seed=7,
                                     n_init=1), 0)
    with single_blas_thread():
        g = GPR(n_init=1, random_state=7).fit(X[rows], Y[rows])
        mt = MultiTaskGP(n_init=1, random_state=7).fit(X[rows], Y[rows])
        np.testing.assert_allclose(out["gpr"], nmse(Y[test], g.predict(X[test])), rtol=1e-10)
        np.testing.assert_allclose(out["mtgp"], nmse(Y[test], mt.predict(X[test])), rtol=1e-10)
        # seven GPs with the multi-task hyperparameters, K^f made diagonal: the dense formula
        from lfdtext.kernels import se_ard
        Xr, Yr = X[rows], Y[rows]
        Zr, Zt = ((A - Xr.mean(0)) / Xr.std(0) for A in (Xr, X[test]))   # standardised
        mu, sd = Yr.mean(0), Yr.std(0)
        dense = np.empty((len(test), 7))
        for k in range(7):
            K = mt.task_covariance_[k, k] * se_ard(Zr, Zr, mt.length_scale_)
            K[np.diag_indices_from(K)] += mt.noise_variance_[k]
            Ks = mt.task_covariance_[k, k] * se_ard(Zt, Zr, mt.length_scale_)
            dense[:, k] = mu[k] + sd[k] * (Ks @ np.linalg.solve(K, (Yr[:, k] - mu[k]) / sd[k]))
        np.testing.assert_allclose(out["mtgp_diagonal"], nmse(Y[test], dense), rtol=1e-6)
    np.testing.assert_allclose(out["task_correlation"], mt.task_correlation_, rtol=1e-10)
