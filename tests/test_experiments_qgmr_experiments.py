"""Tests of the QGMR experiment (lfdtext.experiments.qgmr_experiments)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from lfdtext import GMM, GMR
from lfdtext.experiments import registry
from lfdtext.experiments import qgmr_experiments as qt
from lfdtext.quantum import QGMR


def test_registered():
    assert registry()["qgmr_experiments"][1] is qt.run


def test_rollout_matches_closed_form_and_detects_divergence():
    dt = 0.1
    q0 = np.array([1.0, -2.0])
    path, div = qt.rollout(lambda q: -q, q0, 30, dt, np.full(2, -10.0), np.full(2, 10.0))
    assert not div
    np.testing.assert_allclose(path, q0 * (1 - dt) ** np.arange(30)[:, None], rtol=1e-12)
    path, div = qt.rollout(lambda q: 5 * q, q0, 100, dt, np.full(2, -10.0), np.full(2, 10.0))
    assert div and np.isnan(path[-1]).all() and np.all(np.abs(path[0]) > 0)
    # a NaN or infinite velocity stops the integration, in a finite and an open box
    for high in (10.0, np.inf):
        box = (np.full(2, -high), np.full(2, high))
        for bad in (np.nan, np.inf):
            path, div = qt.rollout(lambda q: np.array([bad, 0.0]), q0, 5, dt, *box)
            assert div and np.array_equal(path[0], q0) and np.isnan(path[1:]).all()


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
def test_collapse_detector_on_constructed_models():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(200, 2))
    V = X @ np.array([[0.0, 1.0], [-1.0, 0.0]])           # a rotation field, speed |x|
    cov = np.tile(np.eye(4), (3, 1, 1))
    # all means on one point: collapsed by the spread criterion
    same = GMM.from_parameters(np.full(3, 1 / 3), np.zeros((3, 4)), cov)
    assert qt.is_collapsed(QGMR.from_gmm(same, [0, 1], [2, 3]), X, V)
    # a good fit of the field is not collapsed
    joint = GMM(4, random_state=0).fit(np.hstack([X, V]))
    assert not qt.is_collapsed(QGMR.from_gmm(joint, [0, 1], [2, 3], gamma=0.0), X, V)
    # means spread like the data but velocities a tenth of the data's: collapsed by the speed criterion
    slow = GMM(4, random_state=0).fit(np.hstack([X, 0.1 * V]))
    assert np.std(slow.means_[:, :2], axis=0).min() > 0.05 * X.std(axis=0).max()
    assert qt.is_collapsed(GMR.from_gmm(slow, [0, 1], [2, 3]), X, V)


def test_mse_stats_and_best_q_by_hand():
    m = np.array([[1.0, 3.0, np.inf], [2.0, 2.0, 2.0], [0.5, np.inf, np.inf]])
    mean, sd, med, ndiv = qt.mse_stats(m[0])
    assert (mean, med, ndiv) == (2.0, 3.0, 1) and sd == pytest.approx(np.sqrt(2.0))
    assert qt.mse_stats(m[1]) == (2.0, 0.0, 2.0, 0)

    assert qt.choose_q(m, [4, 8, 12]) == 8      # no divergence beats a lower mean of survivors
    assert qt.choose_q(m[[0, 2]], [4, 12]) == 4  # then the fewest diverged


def test_student_t_pvalue_against_the_formula():
    rng = np.random.default_rng(5)
    a, b = rng.normal(1.0, 0.3, 9), rng.normal(1.4, 0.3, 9)
    a[2] = np.inf                                           # dropped in both samples
    ka, kb = np.delete(a, 2), np.delete(b, 2)
    n = ka.size
    pooled = ((n - 1) * ka.var(ddof=1) + (n - 1) * kb.var(ddof=1)) / (2 * n - 2)
    t = (ka.mean() - kb.mean()) / np.sqrt(pooled * 2 / n)
    p = 2 * stats.t.sf(abs(t), 2 * n - 2)
    assert qt.student_t_pvalue(a, b) == pytest.approx(p, rel=1e-10)
    assert np.isnan(qt.student_t_pvalue(a[:3], b[:3]))       # two finite pairs: no test


def test_full_scale_uses_the_papers_repetitions():
    full = qt.SETTINGS["full"]
    assert full["n_seeds"] == 20 and full["n_seeds_multi"] == 100     # Secs. V-A and V-B
    assert all(Q <= 20 for Q in full["Q"] + full["Q_multi"])


def test_q_is_chosen_on_ten_seeds_none_of_them_reported():
    for scale, cfg in qt.SETTINGS.items():
        assert cfg["n_validation"] >= 10, scale
        reported = set(range(max(cfg["n_seeds"], cfg["n_seeds_multi"])))
        validation = set(range(qt.VALIDATION_SEED0, qt.VALIDATION_SEED0 + cfg["n_validation"]))
        assert not reported & validation, scale


def test_human_like_demonstrations_vary_more_than_the_low_ones():
    from lfdtext.align import dtw_align
    spread = {}
    for var in ("low", "human"):
        demos, dt, arm, pad = qt.figure8_demonstrations(3, 5.0, n_loops=1, variability=var,
                                                        random_state=0)
        for q in demos:
            assert np.all(arm.within_limits(q))
            assert np.abs(pad.to_pad(arm.forward_kinematics(q)[0])[1]).max() < 1e-4
        al = dtw_align(demos[0], demos)
        spread[var] = np.mean([np.mean((al[i] - al[0]) ** 2) for i in (1, 2)])
    assert spread["human"] > 10 * spread["low"]
    with pytest.raises(ValueError, match="variability"):
        qt.figure8_demonstrations(1, 5.0, variability="sloppy")


def test_distance_from_data_by_brute_force():
    rng = np.random.default_rng(6)
    X = rng.normal(size=(40, 3))
    path = rng.normal(size=(15, 3))
    path[12:] = np.nan
    d = qt.distance_from_data(path, X)
    for i in range(12):
        assert d[i] == pytest.approx(min(np.linalg.norm(path[i] - x) for x in X), rel=1e-9)
    assert np.all(np.isnan(d[12:]))


def test_arm_reach_is_the_urdf_chain_plus_the_pen():
    from lfdtext.robot import iiwa
    # joint 2 at z = 0.36 m and link 7 at z = 1.261 m in the URDF, then the pen
    assert qt.arm_reach(iiwa()) == pytest.approx(1.261 - 0.36 + 0.12, abs=1e-9)
    assert qt.arm_reach(iiwa(pen_length=0.2)) == pytest.approx(1.261 - 0.36 + 0.2, abs=1e-9)


#: The tiny scale of the tests: two sizes one-shot, one multi-shot, two validation seeds.
TINY = {"Q": [2, 3], "Q_multi": [3], "n_seeds": 2, "n_seeds_multi": 3, "n_validation": 2,
        "n_sweep": 2, "noise": 0.01}


@pytest.fixture(scope="module")
def tiny():
    """The experiment at a tiny scale (one model size, two seeds), run once."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(qt.SETTINGS, "default", TINY)
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            data = qt.compute("default")
    return data


def test_tiny_hold_start_baseline_by_hand(tiny):
    for (name, setting), r in tiny.evals.items():
        assert r.ref is r.task.test
        # start noise U(0, a) added to the first test point
        assert np.all(r.starts >= r.ref[0]) and np.all(r.starts <= r.ref[0] + 0.01)
        by_hand = np.mean((r.starts[:, None, :] - r.ref[None, :, :]) ** 2)
        assert r.hold == pytest.approx(by_hand, rel=1e-12), (name, setting)
        unit = (r.starts - r.ref[0]) / 0.01
        sweep = [np.mean(((r.ref[0] + a * unit[:2])[:, None, :] - r.ref[None]) ** 2)
                 for a in qt.NOISE_SWEEP]                   # the n_sweep = 2 seeds swept
        np.testing.assert_allclose(r.hold_sweep, sweep, rtol=1e-9)
        assert r.hold_sweep[0] == pytest.approx(np.mean((r.ref[0] - r.ref) ** 2), rel=1e-12)


def test_tiny_q_is_chosen_on_the_validation_seeds_only(tiny, monkeypatch):
    monkeypatch.setitem(qt.SETTINGS, "default", TINY)
    for (name, setting), r in tiny.evals.items():
        assert r.Q == ((2, 3) if setting == "one-shot" else (3,))
        for kind in qt.KINDS:
            v = r.validation_mse[kind]
            assert v.shape == (len(r.Q), 2)
            assert r.best[kind] == qt.choose_q(v, r.Q)      # the rule, on validation runs
    # the validation runs: their own seeds and start draws, none shared with the reported runs
    val = qt.validation_grid("default")
    assert {p["repeat"] for p in val} == {qt.VALIDATION_SEED0, qt.VALIDATION_SEED0 + 1}
    best = {k: r.best for k, r in tiny.evals.items()}
    reported = qt.grid("default", best)
    assert {p["repeat"] for p in reported} <= {0, 1, 2}
    assert not {tuple(p["unit"]) for p in val} & {tuple(p["unit"]) for p in reported}
    for p in reported:      # each reported point runs the kinds that chose its Q
        assert p["kinds"] == [k for k in qt.KINDS if best[(p["name"], p["setting"])][k] == p["Q"]]


def test_tiny_scores_are_the_scores_of_the_stored_paths(tiny):
    for r in tiny.evals.values():
        for kind in qt.KINDS:
            assert r.sweep[kind].shape == (len(qt.NOISE_SWEEP), 2)          # n_sweep seeds
            np.testing.assert_array_equal(r.sweep[kind][qt.NOISE_SWEEP.index(0.01)],
                                          r.mse[kind][:2])       # a = 0.01: the run itself
            for seed in range(r.mse[kind].size):
                path = r.paths[(kind, seed)]
                if r.diverged[kind][seed]:
                    assert r.mse[kind][seed] == np.inf
                    continue
                assert r.mse_time[kind][seed] == pytest.approx(np.mean((path - r.ref) ** 2), rel=1e-12)
                assert r.mse[kind][seed] == pytest.approx(qt._mse_aligned(path, r.ref), rel=1e-12)
        # velocities: forward differences of the training demonstrations
        v = np.diff(r.train[0], axis=0) / r.task.dt
        np.testing.assert_allclose(r.V[:len(v)], v, rtol=1e-12)


def test_tiny_tables_print_the_computed_numbers(tiny, tmp_path):
    t = qt.tables(tiny)
    assert set(t) == {"table2", "guards", "published", "paired", "table4", "table3",
                      "table3_published", "per_q", "noise"}
    t2 = t["table2"]
    keys = list(tiny.evals)
    assert [k[0] for k in keys] == ["figure8", "figure8", "letter", "letter", "figure8-human"]
    rows = iter(t2.rows)
    for key, r in tiny.evals.items():
        for kind in (*qt.KINDS, "LGP"):
            row = next(rows)
            assert (row[0], row[1], row[2]) == (*key, kind)
            if kind == "LGP":   # a diverged LGP reproduction is a dash, never an infinite cell
                assert row[4] == (r.lgpr if np.isfinite(r.lgpr) else None)
                continue
            m = r.mse[kind]
            finite = m[np.isfinite(m)]
            assert row[3] == r.best[kind]
            if finite.size:
                assert row[4] == pytest.approx(np.mean(finite), rel=1e-12)
            else:
                assert row[4] is None
            assert row[5] is None and row[6] is None      # fewer than 10 runs: no interval
    g = t["guards"]
    for row in g.rows:
        r = tiny.evals[(row[0], row[1])]
        m = r.mse[row[2]]
        median = np.median(m)
        assert row[3] == (median if np.isfinite(median) else None)
        assert row[4] == int(np.sum(~np.isfinite(m))) and row[6] == r.hold
    pub = t["published"]
    assert pub.column("published")[:3] == [3.7e-4, 2.4e-4, 6.9e-5]     # Table II, cited
    shown = pub.to_markdown()
    assert "| 0.00037 |" in shown and "$6.9 \\times 10^{-5}$" in shown
    for table in t.values():        # numbers only, at most seven columns, every one shows
        cells = [v for row in table.rows for v in row]
        assert not any(isinstance(v, float) and not np.isfinite(v) for v in cells)
        assert len(table.columns) <= 7 and table.name.startswith("tbl-qgmr_experiments-")
        texts = {v for v in cells if isinstance(v, str)}      # names only, no formatted numbers
        assert texts <= {"figure8", "figure8-human", "letter", "one-shot", "multi-shot",
                         "LGP", "LGPR", *qt.KINDS}, texts
        table.to_markdown()
    for row, r in zip(t["table4"].rows, tiny.evals.values()):
        p = qt.student_t_pvalue(r.mse["GMR"], r.mse["QGMR"])
        assert row[2] == (p if np.isfinite(p) else None)
    pq = t["per_q"]
    for row in pq.rows:
        r = tiny.evals[(row[0], row[1])]
        m = r.validation_mse[row[3]][r.Q.index(row[2])]
        assert row[5] == int(np.sum(~np.isfinite(m)))
    # the CSV keeps every digit: read back, the numbers are the table's
    import csv
    t2.to_csv(tmp_path / "table2.csv")
    with open(tmp_path / "table2.csv", newline="", encoding="utf-8") as fh:
        back = list(csv.reader(fh))
    assert back[0] == t2.columns
    for got, row in zip(back[1:], t2.rows):
        assert got[4] == ("" if row[4] is None else repr(row[4]))
    assert set(tiny.phi) == set(tiny.evals)
    for v in tiny.phi.values():
        assert np.all(v.gap[np.isfinite(v.gap)] >= 0)
        assert all(np.all((0 <= tv) & (tv <= 1 + 1e-12)) for tv in v.tv.values())


def test_paired_table_against_scipy():
    """The QGMR - GMR column over 12 constructed runs, against scipy's paired t interval."""
    from types import SimpleNamespace

    rng = np.random.default_rng(2)
    a, b = rng.uniform(1, 2, 12), rng.uniform(1, 2, 12)
    a[3] = np.inf                                           # dropped: 11 runs finite for both
    r = SimpleNamespace(mse={"QGMR": a, "GMR": b})
    row = qt._paired_table({("x", "one-shot"): r}).rows[0]
    d = (a - b)[np.isfinite(a)]
    half = stats.t.ppf(0.975, d.size - 1) * stats.sem(d)
    assert row[2] == pytest.approx(d.mean(), rel=1e-12)
    assert (row[3], row[4]) == (pytest.approx(d.mean() - half), pytest.approx(d.mean() + half))
    assert row[5] == int(np.sum(d < 0)) and row[6] == 11
    a[:2] = np.inf                                          # 9 runs: no interval
    assert qt._paired_table({("x", "one-shot"): r}).rows[0][2:] == [None] * 4 + [9]


def test_tiny_seeds_per_setting_and_the_lgp_row(tiny):
    for (name, setting), r in tiny.evals.items():
        assert r.mse["GMR"].shape == (2 if setting == "one-shot" else 3,)
        path = r.paths[("LGPR", 0)]
        expected = np.inf if np.isnan(path).any() else qt._mse_aligned(path, r.ref)
        assert r.lgpr == expected
        assert r.lgpr_model.get_params()["w_gen"] == qt.LGPR_PARAMS["w_gen"]
        # the LGP reproduction starts at the seed-0 start and steps by its own predictions
        np.testing.assert_array_equal(path[0], r.starts[0])
        v = r.lgpr_model.predict(path[:1])[0]
        np.testing.assert_allclose(path[1], path[0] + r.task.dt * v, rtol=1e-12)


def test_tiny_table3_by_hand(tiny):
    from lfdtext.align import dtw_align
    t3 = qt.tables(tiny)["table3"]
    assert [(row[0], row[1], row[2]) for row in t3.rows] == [
        (*key, kind) for key in qt.FIGURE8_KEYS for kind in ("GMR", "QGMR")]
    for row in t3.rows:
        r = tiny.evals[(row[0], row[1])]
        m = r.mse[row[2]]
        order = np.argsort(np.where(np.isfinite(m), m, np.inf))
        seed = int(order[len(m) // 2])
        assert row[3] == (m[seed] if np.isfinite(m[seed]) else None)   # a dash if diverged
        path = r.paths[(row[2], seed)]
        if np.isfinite(path).all():
            ref_tip = r.task.fk(r.ref)
            tip = dtw_align(ref_tip, [r.task.fk(path)])[0]
            ee = np.mean(np.sum((100 * (tip - ref_tip)) ** 2, axis=1))
            assert row[4] == pytest.approx(ee, rel=1e-9)
            assert row[5] == pytest.approx(np.sqrt(ee / m[seed]), rel=1e-9)
            assert row[6] == pytest.approx(100 * np.sqrt(ee) / tiny.reach_cm, rel=1e-9)
    # the published columns from the paper's Table III: lever arm sqrt(0.0206 / 3.5e-4) cm
    tp = qt.tables(tiny)["table3_published"]
    lever = tp.column("lever")
    assert lever[0] == pytest.approx(np.sqrt(0.0206 / 3.5e-4))
    assert lever[3] == pytest.approx(np.sqrt(0.0571 / 0.0035))
    shown = tp.to_markdown()
    assert "| 7.7 |" in shown and "| 4 |" in shown
    assert tp.column("reach")[0] == pytest.approx(100 * np.sqrt(0.0206) / 21.87)


# ------------------------------------------------------------------ the sweep runner
class _MeanVelocity:
    """A quick deterministic stand-in for the LGP baseline: the mean training velocity."""

    def __init__(self, **params):
        self.params = params

    def fit(self, X, V):
        self.mean_ = V.mean(axis=0)
        return self

    def predict(self, X):
        return np.repeat(self.mean_[None], len(X), axis=0)


def _grid_tables(**kw):
    data = qt.compute("default", **kw)
    return {k: (t.columns, t.rows) for k, t in qt.tables(data).items()}


def test_grid_gives_the_same_tables_on_one_and_two_workers_and_when_resumed(monkeypatch,
                                                                            tmp_path):
    """A reduced grid through lfdtext.sweep.run_grid: one worker, two joblib workers, and a
    run interrupted after three pieces then resumed from its session files, all alike."""
    monkeypatch.setitem(qt.SETTINGS, "default", {"Q": [2], "Q_multi": [2], "n_seeds": 1,
                                                  "n_seeds_multi": 1, "n_validation": 1,
                                                  "n_sweep": 1, "noise": 0.01})
    monkeypatch.setattr(qt, "LGPR", _MeanVelocity)   # the LGP baseline runs outside the grid
    one = _grid_tables()
    assert repr(_grid_tables(n_jobs=2)) == repr(one)
    real, calls = qt.session, []

    def interrupted(params, seed):
        if len(calls) == 3:
            raise RuntimeError("interrupted")
        calls.append(params)
        return real(params, seed)

    monkeypatch.setattr(qt, "session", interrupted)     # where compute looks it up
    with pytest.raises(RuntimeError, match="interrupted"):
        qt.compute("default", cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*/*.npz"))) == 3
    monkeypatch.setattr(qt, "session", lambda p, s: calls.append(p) or real(p, s))
    resumed = _grid_tables(cache_dir=tmp_path)
    best = {key: {k: 2 for k in qt.KINDS} for key in qt._scale_tasks("default")}
    n = len(qt.validation_grid("default")) + len(qt.grid("default", best))
    assert len(calls) == n and len(list(tmp_path.glob("*/*.npz"))) == n   # only the rest ran
    assert repr(resumed) == repr(one)
