"""The PI^BB chapter's experiment (lfdtext.experiments.pibb) and its command-line options.

Oracles: the paper's own count of LWR sessions (4,140 = 23 x 15 x 3 x 4),
hand-computed averages of hand-made session rows, the exact optimum of each
session's parameterisation (a floor no learning curve may cross), the
reference implementation's measured medians, the identity of the grid's
rows on one and on two joblib workers, and, for the decision trees, the
information gain of every candidate root split computed by brute force.
"""
from __future__ import annotations

import dataclasses
import json

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from lfdtext import cli
from lfdtext.experiments import Result, Table, register, registry
from lfdtext.experiments import pibb as ex


def test_registered():
    assert registry()["pibb"][1] is ex.run


def test_bad_scale():
    with pytest.raises(ValueError, match="scale"):
        ex.compute("huge")
    with pytest.raises(ValueError, match="scale"):
        ex.grid("medium")


def test_full_grid_is_the_papers_table_2():
    points = ex.grid("full")
    paper = [p for p in points if p["sigma0"] in (1e-2, 1e-3, 1e-4)]
    # Sec. 5: "For LWR for instance, we ran 4140 = 23 x 15 x 3 x 4 learning sessions"
    assert sum(p["approximator"] == "LWR" for p in paper) == 4140
    # LWPR 3 x 4 settings, GMR 15 sizes with 31 subsets of 5 blocks, iRFRLS 27 settings x 7
    counts = {name: sum(p["approximator"] == name for p in paper)
              for name in ("LWPR", "GMR", "IRFRLS", "RBFN")}
    assert counts == {"LWPR": 12 * 15 * 3 * 4, "GMR": 15 * 31 * 3 * 4,
                      "IRFRLS": 27 * 7 * 3 * 4, "RBFN": 23 * 7 * 3 * 4}
    keys = {json.dumps(p, sort_keys=True) for p in points}
    assert len(keys) == len(points)                  # distinct points: run_grid accepts them
    for name, (axes, selectors) in ex.SETTINGS["full"]["approximators"].items():
        model = ex._model(name, {k: v[0] for k, v in axes.items()}, 0)
        assert len(selectors) == 2 ** len(model.selectable) - 1     # every non-empty subset
        for sel in selectors:
            assert set(sel.split("+")) <= set(model.selectable), (name, sel)


@pytest.mark.parametrize("name", [
    "LWR", "RBFN", "GMR", "IRFRLS", "LWPR",
])
def test_a_session_of_every_approximator_of_the_full_grid_runs(name):
    axes, selectors = ex.SETTINGS["full"]["approximators"][name]
    fa = {k: v[len(v) // 2] for k, v in axes.items()}
    model = ex._model(name, fa, 0)
    assert set(selectors[-1].split("+")) <= set(model.selectable)
    for selector in (selectors[0], selectors[-1]):
        params = dict(approximator=name, fa=fa, selector=selector, sigma0=0.3, n_updates=3,
                      covar_update="decay", decay=0.99, repeat=0)
        out = ex.session(params, 7)
        assert out["curve"].shape == (4,)
        assert np.isfinite(out["final_cost"])
        linear = set(selector.split("+")) <= {"offsets", "slopes"}
        if not linear:
            assert np.isnan(out["optimum"])
        elif name != "IRFRLS":        # random features may leave the quadratic part singular
            assert out["optimum"] <= out["curve"].min()


def test_the_grid_is_the_same_on_one_and_two_workers(tmp_path):
    from lfdtext.sweep import run_grid

    points = ex.grid("default")[:: 27][:4]
    points = [{**p, "n_updates": 5} for p in points]
    one = run_grid(ex.session, points, n_jobs=1, progress=False)
    two = run_grid(ex.session, points, n_jobs=2, progress=False, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*/*.npz"))) == len(points)
    for a, b in zip(one, two):
        assert a["seed"] == b["seed"]
        np.testing.assert_array_equal(a["curve"], b["curve"])
        assert a["optimum"] == b["optimum"]


def _row(name, D, sel, s0, final, optimum, repeat, n=4, covar="decay"):
    curve = np.linspace(10.0, final, n)
    return ex.Session(approximator=name, fa={"n_basis": D}, selector=sel, sigma0=s0,
                      n_updates=n - 1, covar_update=covar,
                      decay=0.99 if covar == "decay" else None,
                      learning_rate=0.05 if covar == "pibb" else None, repeat=repeat,
                      seed=repeat, initial_cost=10.0, final_cost=final, curve=curve,
                      optimum=optimum)


def test_summary_best_and_top_by_hand():
    rows = [_row("LWR", 5, "offsets", 0.3, f, 0.04, r) for r, f in enumerate((0.06, 0.08))]
    rows += [_row("LWR", 3, "offsets", 0.3, f, 0.05, r) for r, f in enumerate((0.05, 0.11))]
    rows += [_row("RBFN", 5, "offsets", 1.0, 0.2, 0.06, 0)]
    data = ex.PIBBData(settings={"top_fraction": 0.5}, rows=tuple(rows))
    s = ex.summary(data)
    assert [x.fa for x in s] == ["D=5", "D=3", "D=5"]
    assert s[0].mean == pytest.approx(0.07) and s[0].std == pytest.approx(0.01)
    assert s[1].mean == pytest.approx(0.08) and s[1].best == pytest.approx(0.05)
    assert s[0].n == 2 and s[2].n == 1
    best = ex.best_settings(data)
    assert best["LWR"].fa == "D=5"     # lowest mean, though D=3 has the lowest single session
    sens = ex.sensitivity(data)
    np.testing.assert_allclose(sens["LWR"], [0.07, (0.07 + 0.08) / 2])
    np.testing.assert_allclose(sens["RBFN"], [0.2])
    top = ex.top_sessions(data)
    assert [r.final_cost for r in top["LWR"]] == [0.05, 0.06]
    assert len(top["RBFN"]) == 1
    by_size = {(e.approximator, e.D): e for e in ex.best_by_size(data)}
    assert by_size[("LWR", 3)].best["decay 0.99"].mean == pytest.approx(0.08)
    assert by_size[("LWR", 5)].optimum == pytest.approx(0.04)


def test_the_held_out_rerun_selects_on_the_grid_and_uses_fresh_seeds():
    # two sizes, two covariance updates; the selection must pick the lowest mean per (D, update)
    rows = [_row("LWR", D, "offsets", s0, f + 0.001 * r, 0.03, r, covar=c)
            for D, s0, c, f in ((3, 0.3, "decay", 0.09), (3, 1.0, "decay", 0.07),
                                (3, 1.0, "pibb", 0.05), (5, 1.0, "pibb", 0.06))
            for r in range(2)]
    chosen = ex._selected(rows)
    keys = {(st.fa, st.covar, st.sigma0) for st in chosen}
    assert keys == {("D=3", "decay 0.99", 1.0), ("D=3", "eq 24, lr 0.05", 1.0),
                    ("D=5", "eq 24, lr 0.05", 1.0)}
    cfg = {"held_out": {"first_seed": 10_000, "repeats": 10, "by_size": ("LWR",)}}
    small = [dataclasses.replace(r, n_updates=3) for r in rows]
    held = ex._held_out(cfg, small, progress=False)
    assert len(held) == 3 and all(len(h.sessions) == 10 for h in held)
    for h in held:                # the same fresh seeds for every setting: paired draws
        assert [s.seed for s in h.sessions] == list(range(10_000, 10_010))
        again = ex.session(h.sessions[4].point(), 10_004)
        assert again["final_cost"] == h.sessions[4].final_cost      # run with that seed
        assert {s.repeat for s in h.sessions} == set(range(10))
        assert (h.setting.fa, h.setting.selector) == (f"D={h.sessions[0].fa['n_basis']:g}",
                                                     h.sessions[0].selector)
        iv = h.interval
        assert iv.n == 10 and iv.low <= h.final_costs.mean() <= iv.high
    data = ex.PIBBData(settings={}, rows=tuple(small), held_out=held)
    assert ex.held_out(data, held[0].setting) is held[0]
    with pytest.raises(ValueError, match="setting"):
        ex.held_out(data, ex.summary(small)[0])
    clash = [dataclasses.replace(small[0], seed=10_003), *small[1:]]
    with pytest.raises(ValueError, match="held_out"):
        ex._held_out(cfg, clash, progress=False)


def test_default_grid_crosses_both_covariance_updates():
    points = ex.grid("default")
    arms = {(p["covar_update"], p["decay"], p["learning_rate"]) for p in points}
    assert arms == {("decay", 0.99, None), ("pibb", None, 0.05)}
    assert sum(p["covar_update"] == "pibb" for p in points) * 2 == len(points)
    assert {p["covar_update"] for p in ex.grid("full")} == {"pibb"}


def test_the_learning_rate_reaches_the_session():
    base = dict(approximator="LWR", fa={"n_basis": 3}, selector="offsets", sigma0=1.0,
                n_updates=20, covar_update="pibb", decay=None, repeat=0)
    a = ex.session({**base, "learning_rate": None}, 3)
    b = ex.session({**base, "learning_rate": 0.05}, 3)
    assert not np.allclose(a["curve"], b["curve"])


def test_the_benchmark_times_the_chapters_full_grid_without_importing_it(monkeypatch):
    import importlib.util
    import sys
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "benchmarks"
    monkeypatch.syspath_prepend(str(bench))
    monkeypatch.delitem(sys.modules, "lfdtext.experiments.pibb", raising=False)
    spec = importlib.util.spec_from_file_location("_bench_pibb", bench / "bench_pibb.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert "lfdtext.experiments.pibb" not in sys.modules     # no chapter module imported
    assert mod.full_grid() == ex.grid("full")
    assert mod.session_with_optimum is ex.session.__globals__["session_with_optimum"]
    assert mod.REFERENCE == {c: round(v, 4) for c, v in ex.REFERENCE_MEDIANS.items()}


def test_full_grid_hours_by_hand():
    m = ex.FULL_GRID_THROUGHPUT
    assert m["sessions"] == len(ex.grid("full")[::m["step"]])      # the sample it names
    hours = len(ex.grid("full")) * m["seconds"] / m["sessions"] / 3600
    assert ex.full_grid_hours(1) == pytest.approx(hours)
    assert ex.full_grid_hours(2) == pytest.approx(hours / 2)
    with pytest.raises(ValueError, match="n_workers"):
        ex.full_grid_hours(0)


def _tree_rows():
    """Sessions whose class depends on D and Sigma0 only: good iff D <= 5 and Sigma0 = 1."""
    rows = []
    for D in (3, 5, 7, 10):
        for sel in ("offsets", "offsets+slopes"):
            for s0 in (0.01, 1.0):
                good = D <= 5 and s0 == 1.0
                for r in range(2):
                    final = 0.04 + 0.001 * r if good else 1.0 + D + r
                    rows.append(_row("LWR", D, sel, s0, final, 0.03, r))
    return rows


def _entropy(y):
    p = np.bincount(y, minlength=2) / len(y)
    p = p[p > 0]
    return float(-(p * np.log2(p)).sum())


def test_tree_features_by_hand():
    rows = _tree_rows()
    names, X = ex.tree_features(rows)
    assert names == ("D", "slopes", "log10 Sigma0")       # offsets never varies: dropped
    assert X.shape == (len(rows), 3)
    assert X[0].tolist() == [3.0, 0.0, -2.0]
    assert X[2].tolist() == [3.0, 0.0, 0.0] and X[4].tolist() == [3.0, 1.0, -2.0]


def test_decision_tree_root_is_the_best_information_gain_by_brute_force():
    pytest.importorskip("sklearn")
    rows = _tree_rows()
    data = ex.PIBBData(settings={"top_fraction": 0.25}, rows=tuple(rows))
    entry = ex.decision_trees(data)["LWR"]
    X, y = entry.X, entry.y
    assert y.sum() == 8 and y.tolist() == [int(r.final_cost < 0.5) for r in rows]
    gains = {}
    for j, name in enumerate(entry.features):
        vals = np.unique(X[:, j])
        for t in (vals[:-1] + vals[1:]) / 2:
            left = X[:, j] <= t
            h = (left.mean() * _entropy(y[left]) + (~left).mean() * _entropy(y[~left]))
            gains[(name, t)] = _entropy(y) - h
    (f_best, t_best), _ = max(gains.items(), key=lambda kv: kv[1])
    splits = ex.tree_splits(entry)
    assert (splits[0].feature, splits[0].threshold) == (f_best, pytest.approx(t_best))
    assert splits[0].depth == 0 and splits[0].n == len(rows)
    # the tree separates the classes with D and Sigma0 only, D as an upper bound
    assert {sp.feature for sp in splits} == {"D", "log10 Sigma0"}
    for sp in splits:
        if sp.feature == "D":
            assert sp.good_left >= sp.good_right
    assert entry.tree.score(X, y) == 1.0
    assert "log10 Sigma0" in entry.text


# ------------------------------------------------------------------- the run, made smaller
#: The default scale with a smaller grid (the sizes and selectors the bars below read, one
#: repeat) and the paper's Table 3 settings for 30 updates; the collapse experiment, the
#: reference demo and the held-out seeds are the default scale's.
_SMALL = {"approximators": {"LWR": ({"n_basis": (5, 10, 13)}, ("offsets", "offsets+slopes")),
                            "RBFN": ({"n_basis": (5,)}, ("offsets",))},
          "sigma0": (1e-2, 1.0), "repeats": 1,
          "paper_best": {"approximators": ("LWR", "LWPR", "GMR", "IRFRLS"), "n_updates": 30}}


@pytest.fixture(scope="module")
def result():
    """:func:`ex.run` at the default scale made smaller by :data:`_SMALL` (the patch holds
    for the tests that read the result)."""
    import warnings

    import matplotlib.pyplot as plt

    mp = pytest.MonkeyPatch()
    mp.setitem(ex.SETTINGS, "default", {**ex.SETTINGS["default"], **_SMALL})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # EM convergence notes of GMR
        res = ex.run("default")
    yield res
    mp.undo()
    plt.close("all")


def test_default_run(result):
    assert set(result.tables) == {"reference", "optima", "collapse", "grid", "best", "by_size",
                                  "trees"}
    assert set(result.figures) == {"pibb_2d", "viapoint", "collapse", "learning_curves",
                                   "sensitivity", "trees"}
    data = result.data
    assert len(data.rows) == len(ex.grid("default"))
    for r in [*data.rows, *(s for h in data.held_out for s in h.sessions)]:
        assert np.all(r.curve >= r.optimum * (1 - 1e-9))    # never below its exact optimum
        assert r.final_cost < r.initial_cost
    for h in data.held_out:               # fresh seeds: none of the grid's
        assert not {s.seed for s in h.sessions} & {r.seed for r in data.rows}
        assert h.setting.sessions[0] in data.rows      # selected among the grid's settings
    for table in result.tables.values():
        table.to_markdown(with_caption=True)      # no NaN cell, every row complete
        assert len(table.columns) <= 7


def test_results_against_the_reference_and_the_paper(result):
    data = result.data
    for c, published in ex.REFERENCE_MEDIANS.items():
        assert published == pytest.approx(np.median(ex.REFERENCE_COSTS[c]))
        ours = ex.mean_interval(data.reference[c][:, 0])
        theirs = ex.mean_interval(ex.REFERENCE_COSTS[c])
        assert ours.low < theirs.high and theirs.low < ours.high   # overlapping intervals
    best = ex.best_settings(data)
    assert best["LWR"].mean >= best["LWR"].optimum
    # the bars, under the reachable convention: LWR D = 5 mean final cost <= 0.05 and
    # D = 10-13 <= 0.10 (best setting of each D, averaged over its repeats)
    by_D = {}
    for s in ex.summary(data):
        if s.approximator == "LWR":
            D = int(s.fa.split("=")[1])
            by_D[D] = min(by_D.get(D, np.inf), s.mean)
            assert s.mean >= s.optimum
    assert by_D[5] <= 0.05
    assert by_D[10] <= 0.10 and by_D[13] <= 0.10
    # the literal convention makes Table 3's costs unreachable
    assert min(o.literal for o in data.optima) > 0.3
    assert min(o.per_step for o in data.optima) < ex.PUBLISHED_BEST["LWR"]
    table = result.tables["best"]
    assert table.column("paper (Table 3)")[:4] == [0.0416, 0.0460, 0.0413, 0.0448]


def test_the_papers_table_3_settings_run_on_the_fresh_seeds(result):
    data = result.data
    # Munzer, Stulp & Sigaud, Table 3: setting (meta-parameters, blocks, Sigma^init) and cost
    paper = {"LWR": ({"n_basis": 22}, {"offsets", "positions"}, 1e-2, 0.0416),
             "LWPR": ({"w_gen": 0.2, "init_D": 1200.0}, {"slopes", "shapes"}, 1e-3, 0.0460),
             "GMR": ({"n_components": 13}, {"slopes", "offsets", "priors"}, 1e-4, 0.0413),
             "IRFRLS": ({"n_features": 15, "gamma": 10.0, "regularization": 0.01},
                        {"positions"}, 1e-3, 0.0448)}
    assert [pb.approximator for pb in data.paper_best] == list(paper)
    fresh = [s.seed for s in data.held_out[0].sessions]
    for pb in data.paper_best:
        fa, blocks, s0, cost = paper[pb.approximator]
        assert pb.published == cost == ex.PUBLISHED_BEST[pb.approximator]
        assert [s.seed for s in pb.sessions] == fresh           # the same seeds for every row
        for s in pb.sessions:
            assert s.fa == fa and set(s.selector.split("+")) == blocks and s.sigma0 == s0
            assert (s.n_updates, s.covar_update, s.learning_rate) == (30, "pibb", 0.05)
            assert np.isnan(s.optimum) and s.curve.shape == (31,)
        iv = pb.interval
        assert iv.n == 10 and iv.mean == pytest.approx(pb.final_costs.mean())
    # each run is the session of that setting and seed, up to the rounding of the batch
    gmr = data.paper_best[2].sessions[3]
    again = ex.session(gmr.point(), gmr.seed)
    np.testing.assert_allclose(again["curve"], gmr.curve, rtol=1e-8)
    table = result.tables["best"]
    assert table.column("paper (Table 3)") == [0.0416, 0.0460, 0.0413, 0.0448, None, None]
    assert table.column("held-out mean")[:4] == [pb.interval.mean for pb in data.paper_best]
    assert table.column("approximator")[4:] == ["LWR (grid's best)", "RBFN (grid's best)"]


def test_the_grid_runs_its_points_side_by_side_as_run_grid_would_one_by_one():
    from lfdtext.sweep import run_grid

    from lfdtext.viapoint.grid import layout_grid

    points = layout_grid({"LWR": ({"n_basis": (3,)}, ("offsets",))}, (1e-4, 1e-2, 1.0), 2, 25,
                         ("pibb",), 0.99, 0.05)
    assert len({(p["sigma0"], p["repeat"]) for p in points}) == 6       # one group, six runs
    together = ex._grid_sessions(points, progress=False)
    alone = run_grid(ex.session, points, progress=False)
    for s, r in zip(together, alone):
        assert s.point() == {k: v for k, v in r.items() if k in s.point()}
        assert s.seed == r["seed"]
        np.testing.assert_allclose(s.curve, r["curve"], rtol=1e-9)
        assert s.optimum == pytest.approx(r["optimum"], rel=1e-12)


def test_sessions_of_models_of_different_sizes_run_in_groups():
    from lfdtext.viapoint.grid import sessions_with_optimum

    point = dict(approximator="LWPR", fa={"w_gen": 0.2, "init_D": 1200.0, "n_iter": 1},
                 selector="offsets", sigma0=1.0, n_updates=5, covar_update="pibb",
                 decay=None, learning_rate=0.05, repeat=0)
    seeds = [0, 1, 4]
    sizes = {ex._model("LWPR", point["fa"], s).fit(
        *ex.ViapointTask().forcing_targets()).parameter_vector_size("offsets") for s in seeds}
    assert len(sizes) > 1          # the seeds give models of different sizes: several groups
    rows = sessions_with_optimum(point, seeds, sigma0s=[1.0, 0.5, 0.25])
    for seed, s0, row in zip(seeds, (1.0, 0.5, 0.25), rows):
        alone = ex.session({**point, "sigma0": s0}, seed)
        np.testing.assert_allclose(row["curve"], alone["curve"], rtol=1e-9)
        assert row["optimum"] == pytest.approx(alone["optimum"], rel=1e-12, nan_ok=True)


def test_eq_24_collapses_and_the_decay_does_not(result):
    col = result.data.collapse
    pibb = col[("pibb", 1.0)]
    decay = col[("decay", 1.0)]
    assert np.median(pibb.exploration[:, -1]) < 1e-6
    # the decay is geometric: exploration 0.99**U of its start, exactly
    U = decay.exploration.shape[1] - 1
    np.testing.assert_allclose(decay.exploration[:, -1], 0.99 ** U, rtol=1e-9)
    assert np.median(decay.costs[:, -1]) < 0.1 * np.median(pibb.costs[:, -1])
    # eq 24 filtered by a learning rate neither collapses within the run nor stops early
    filt = col[("pibb-filtered", 1.0)]
    assert np.median(filt.exploration[:, -1]) > 1e3 * np.median(pibb.exploration[:, -1])
    assert np.median(filt.costs[:, -1]) < np.median(decay.costs[:, -1])
    # the paper's small Sigma0 are run too, each arm from the same 10 seeds
    assert {s0 for _, s0 in col} == {1e-4, 1e-3, 1e-2, 1.0}
    assert all(run.costs.shape[0] == 10 for run in col.values())


# ------------------------------------------------------------------- command line
_SEEN: dict = {}


@register("_test_grid_options", "an experiment with grid options, used by the tests")
def _grid_options(scale="default", progress=False, *, n_jobs=1, dask_address=None,
                  cache_dir=None):
    _SEEN.update(scale=scale, n_jobs=n_jobs, dask_address=dask_address, cache_dir=cache_dir)
    return Result(tables={"t": Table(["n_jobs"], [[n_jobs]])})


@register("_test_no_options", "an experiment without grid options, used by the tests")
def _no_options(scale="default", progress=False):
    return Result(tables={"t": Table(["scale"], [[scale]])})


def test_cli_parses_the_grid_options():
    args = cli.build_parser().parse_args(
        ["reproduce", "pibb", "--full", "--jobs", "3", "--dask", "tcp://host:8786",
         "--out", "somewhere"])
    assert (args.chapter, args.full, args.jobs, args.dask, args.out) == (
        "pibb", True, 3, "tcp://host:8786", "somewhere")
    args = cli.build_parser().parse_args(["reproduce", "pibb"])
    assert args.jobs is None and args.dask is None
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["reproduce", "pibb", "--jobs", "many"])


def test_cli_passes_the_options_and_a_cache_under_out(tmp_path):
    _SEEN.clear()
    assert cli.main(["reproduce", "_test_grid_options", "--full", "--jobs", "2",
                     "--dask", "tcp://h:1", "--out", str(tmp_path)]) == 0
    assert _SEEN == {"scale": "full", "n_jobs": 2, "dask_address": "tcp://h:1",
                     "cache_dir": str(tmp_path / "sessions")}
    _SEEN.clear()
    assert cli.main(["reproduce", "_test_grid_options", "--out", str(tmp_path)]) == 0
    assert _SEEN["n_jobs"] == 1 and _SEEN["dask_address"] is None
    assert _SEEN["cache_dir"] == str(tmp_path / "sessions")


def test_cli_refuses_options_an_experiment_does_not_take(tmp_path, capsys):
    assert cli.main(["reproduce", "_test_no_options", "--jobs", "2", "--out",
                     str(tmp_path)]) == 2
    assert "--jobs" in capsys.readouterr().err
    assert cli.main(["reproduce", "_test_no_options", "--out", str(tmp_path)]) == 0
    assert cli.main(["reproduce", "_test_grid_options", "--jobs", "0", "--out",
                     str(tmp_path)]) == 2
    assert "--jobs" in capsys.readouterr().err


def test_run_passes_the_grid_options_to_run_grid(monkeypatch, tmp_path):
    seen = {}

    def fake(session, grid, **kw):
        seen.update(kw)
        raise RuntimeError("stop here")

    monkeypatch.setattr(ex, "run_grid", fake)      # where compute looks it up
    with pytest.raises(RuntimeError, match="stop here"):
        ex.compute("default", n_jobs=2, dask_address="tcp://h:1", cache_dir=tmp_path)
    assert (seen["n_jobs"], seen["dask_address"], seen["cache_dir"]) == (2, "tcp://h:1", tmp_path)
