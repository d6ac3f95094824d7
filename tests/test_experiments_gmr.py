"""The GMR chapter's experiment (lfdtext.experiments.gmr) at default scale.

The experiment runs once per module; the tests check closed-form relations
between its numbers and sanity bounds that a model that learnt nothing would fail.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from scipy.stats import chi2

from lfdtext.experiments import registry
from lfdtext.experiments import gmr as gmr_chapter


ex = gmr_chapter   # the experiment that conftest's ``result`` fixture runs once per module


def test_registered():
    assert registry()["gmr"][1] is gmr_chapter.run


def test_bad_scale():
    with pytest.raises(ValueError, match="scale"):
        gmr_chapter.run("huge")


# ------------------------------------------------------------------ GMR
def test_trajectory_rmse_closed_form():
    a = np.zeros((4, 2))
    b = np.array([[3.0, 4.0]] * 4)          # distance 5 at every step
    assert gmr_chapter.trajectory_rmse(a, b) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="shape"):
        gmr_chapter.trajectory_rmse(a, b[:3])


def test_demo_points_layout():
    demos = np.arange(2 * 6 * 2, dtype=float).reshape(2, 6, 2)
    t, P = gmr_chapter.demo_points(demos, stride=2)
    np.testing.assert_allclose(t[:, 0], np.tile([0.0, 0.02, 0.04], 2))
    np.testing.assert_array_equal(P, demos[:, ::2].reshape(-1, 2))
    with pytest.raises(ValueError, match="demos"):
        gmr_chapter.demo_points(demos[0])


def test_coverage_of_samples_from_the_gaussian():
    rng = np.random.default_rng(0)
    n = 20000
    cov = np.array([[0.5, 0.2], [0.2, 0.3]])
    mean = rng.normal(size=(n, 2))
    pts = mean + rng.multivariate_normal(np.zeros(2), cov, size=n)
    c = gmr_chapter.coverage(mean, np.broadcast_to(cov, (n, 2, 2)), pts)
    assert c == pytest.approx(0.9545, abs=0.006)
    assert chi2.ppf(0.9545, 2) == pytest.approx(6.18, abs=0.01)


def test_gmr_beats_the_trivial_baseline(result):
    d = result.data
    for letter, rmse in d.multi_rmse.items():
        best = rmse.mean(axis=(1, 2)).min()
        # holding the start point is far off; GMR must be well below it
        assert d.baseline_start[letter].mean() > 0.3, letter
        assert best < 0.4 * d.baseline_start[letter].mean(), letter
        assert best < 0.12, letter


def test_gmr_approaches_the_pointwise_mean(result):
    """With demonstrations aligned in time, E[p | t] is close to their average."""
    d = result.data
    for letter, rmse in d.multi_rmse.items():
        best = rmse.mean(axis=(1, 2)).min()
        assert best < 1.1 * d.baseline_mean[letter].mean(), letter


def test_one_shot_reproduction(result):
    d = result.data
    for letter, err in d.one_shot_self.items():
        mean_err = err.mean(axis=1)
        assert mean_err[-1] < 0.02, letter                 # K = 15 follows its demo closely
        assert mean_err[-1] < 0.2 * mean_err[0], letter     # and far better than K = 2
        # a single demonstration does not generalise to the others as well as it fits itself
        assert d.one_shot_others[letter][-1].mean() > 3 * mean_err[-1], letter
        assert d.one_shot_baseline_start[letter] > 10 * mean_err[-1], letter


def test_phi2_covariance_is_smaller_than_exact(result):
    d = result.data
    for letter, band in d.band.items():
        _, c_exact = band.exact
        _, c_phi2 = band.phi2
        # sum h^2 S <= sum h S <= sum h (S + m m^T) - mu mu^T  (Loewner order)
        gap = np.linalg.eigvalsh(c_exact - c_phi2)
        assert gap.min() > -1e-12, letter
        # per held-out demonstration: the smaller covariance covers no more points
        assert np.all(d.coverage[letter]["phi2"] <= d.coverage[letter]["exact"]), letter
        assert np.all(d.mean_std[letter]["phi2"] < d.mean_std[letter]["exact"]), letter
        assert 0.5 < d.coverage[letter]["exact"].mean() <= 1.0, letter


def test_gmr_tables_and_figures(result):
    assert set(result.tables) == {"multi", "one_shot", "baselines", "covariance"}
    assert set(result.figures) == {"rmse", "bands", "band_plane", "covariance"}
    n_k = len(gmr_chapter.SETTINGS["default"]["k_values"])
    assert len(result.tables["multi"].rows) == n_k * len(result.data.multi_rmse)


def test_baselines_by_hand(result):
    """The two baselines recomputed from the demonstrations with plain numpy."""
    d = result.data
    n_folds = gmr_chapter.SETTINGS["default"]["n_folds"]
    assert n_folds >= 10                     # the draws of the chapter's comparisons
    table = result.tables["baselines"]
    for row, (letter, demos) in zip(table.rows, d.demos.items()):
        start, mean = [], []
        for h in range(len(demos) - n_folds, len(demos)):
            others = np.delete(demos, h, axis=0)
            start.append(np.sqrt(np.mean(np.sum((demos[h] - others[:, 0].mean(0)) ** 2, axis=1))))
            mean.append(np.sqrt(np.mean(np.sum((demos[h] - others.mean(0)) ** 2, axis=1))))
        np.testing.assert_allclose(d.baseline_start[letter], start, rtol=1e-12)
        np.testing.assert_allclose(d.baseline_mean[letter], mean, rtol=1e-12)
        one = demos[d.one_shot_demo]
        held_start = np.sqrt(np.mean(np.sum((one - one[0]) ** 2, axis=1)))
        assert d.one_shot_baseline_start[letter] == pytest.approx(held_start, rel=1e-12)
        assert row[:2] == [letter, len(demos)]
        assert row[2:4] == pytest.approx([np.mean(start), np.mean(mean)], rel=1e-12)
        best = int(np.argmin(d.multi_rmse[letter].mean(axis=(1, 2))))
        assert row[4] == d.k_values[best]


# ------------------------------------------------------------------ the sweep runner
def _grid_tables(**kw):
    data = gmr_chapter.compute("default", **kw)
    return {k: (t.columns, t.rows) for k, t in gmr_chapter.tables(data).items()}


def test_grid_gives_the_same_tables_on_one_and_two_workers_and_when_resumed(monkeypatch,
                                                                            tmp_path):
    """A reduced grid through lfdtext.sweep.run_grid: one worker, two joblib workers, and a
    run interrupted after three pieces then resumed from its session files, all alike."""
    monkeypatch.setitem(gmr_chapter.SETTINGS, "default", dict(
        letters=("G",), k_values=(2, 3), n_seeds=2, n_seeds_one_shot=1, n_folds=1, train_stride=8,
        k_band=2, one_shot_demo=0))
    one = _grid_tables()
    assert repr(_grid_tables(n_jobs=2)) == repr(one)
    real, calls = gmr_chapter.session, []

    def interrupted(params, seed):
        if len(calls) == 3:
            raise RuntimeError("interrupted")
        calls.append(params)
        return real(params, seed)

    monkeypatch.setattr(gmr_chapter, "session", interrupted)     # where compute looks it up
    with pytest.raises(RuntimeError, match="interrupted"):
        gmr_chapter.compute("default", cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*/*.npz"))) == 3
    monkeypatch.setattr(gmr_chapter, "session", lambda p, s: calls.append(p) or real(p, s))
    resumed = _grid_tables(cache_dir=tmp_path)
    n = len(gmr_chapter.grid("default"))
    assert len(calls) == n and len(list(tmp_path.glob("*/*.npz"))) == n   # only the rest ran
    assert repr(resumed) == repr(one)


def test_results_are_frozen_and_figures_fit_the_column(result):
    import dataclasses

    from lfdtext.experiments import book_figure
    d = result.data
    for obj in (d, next(iter(d.band.values()))):
        with pytest.raises(dataclasses.FrozenInstanceError):
            obj.__setattr__(dataclasses.fields(obj)[0].name, None)
    for name, fig in result.figures.items():
        shown = book_figure(fig)                  # raises if its text is too small
        assert shown.width_px <= 784 and shown.shown_text_px >= 9, name
    for table in result.tables.values():
        assert len(table.columns) <= 7
