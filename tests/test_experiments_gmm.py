"""The GMM chapter's experiment (lfdtext.experiments.gmm) at default scale.

The experiment runs once per module; the tests check closed-form relations
between its numbers and sanity bounds that a model that learnt nothing would fail.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from lfdtext.experiments import registry
from lfdtext.experiments import gmm as gmm_chapter


ex = gmm_chapter   # the experiment that conftest's ``result`` fixture runs once per module


def test_registered():
    assert registry()["gmm"][1] is gmm_chapter.run


def test_bad_scale():
    with pytest.raises(ValueError, match="scale"):
        gmm_chapter.run("huge")


# ------------------------------------------------------------------ GMM
def test_letter_points_layout():
    X, demos = gmm_chapter.letter_points("G", stride=4)
    n_demos = demos.shape[0]
    assert X.shape == (n_demos * 50, 3)
    np.testing.assert_allclose(X[:50, 0], np.arange(0, 200, 4) * 0.01)
    np.testing.assert_array_equal(X[50:100, 1:], demos[1, ::4])
    with pytest.raises(ValueError, match="stride"):
        gmm_chapter.letter_points("G", stride=0)
    with pytest.raises(ValueError, match="letter"):
        gmm_chapter.letter_points("7")


def test_em_curve_never_decreases(result):
    for letter, curve in result.data.em_curves.items():
        assert curve.size == gmm_chapter.SETTINGS["default"]["em_iters"]
        assert np.all(np.diff(curve) >= -1e-10), letter
        assert curve[-1] > curve[0], letter


def test_em_trace_matches_a_hand_written_em_loop():
    """em_trace against plain EM (scipy densities, explicit M-step) continued
    from the parameters after the first iteration."""
    import warnings

    from scipy.stats import multivariate_normal

    from lfdtext import GMM

    X, _ = gmm_chapter.letter_points("S", stride=8)
    n_iter, reg = 12, 1e-6
    trace = gmm_chapter.em_trace(X, 4, n_iter, random_state=3, reg_covar=reg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        g = GMM(4, max_iter=1, tol=0.0, random_state=3, reg_covar=reg).fit(X)
    w, mu, cov = g.weights_, g.means_, g.covariances_

    def densities(w, mu, cov):
        return np.column_stack([w[k] * multivariate_normal(mu[k], cov[k]).pdf(X)
                                for k in range(len(w))])

    expected = [np.log(densities(w, mu, cov).sum(axis=1)).mean()]
    for _ in range(n_iter - 1):
        dens = densities(w, mu, cov)
        gamma = dens / dens.sum(axis=1, keepdims=True)
        nk = gamma.sum(axis=0)
        w = nk / len(X)
        mu = (gamma.T @ X) / nk[:, None]
        cov = np.array([(gamma[:, k, None] * (X - mu[k])).T @ (X - mu[k]) / nk[k]
                        + reg * np.eye(3) for k in range(len(w))])
        expected.append(np.log(densities(w, mu, cov).sum(axis=1)).mean())
    np.testing.assert_allclose(trace, expected, rtol=0, atol=1e-9)
    assert trace[-1] > trace[0]


def test_bic_aic_closed_form(result):
    d = result.data
    k = d.k_range
    for letter in d.bic:
        n = d.points[letter].shape[0]
        dim = 3
        n_par = (k - 1) + k * dim + k * dim * (dim + 1) // 2
        np.testing.assert_allclose(d.bic[letter], -2 * d.loglik[letter] + n_par * np.log(n),
                                   rtol=1e-10)
        np.testing.assert_allclose(d.aic[letter], -2 * d.loglik[letter] + 2 * n_par,
                                   rtol=1e-10)


def test_bic_choice_plausible_and_below_aic(result):
    d = result.data
    for letter in d.bic:
        # a letter needs several Gaussians along its stroke, far fewer than 15
        assert 4 <= d.k_bic[letter] <= 14, letter
        # log N > 2, so AIC penalises parameters less and cannot pick a smaller K
        assert d.k_aic[letter] >= d.k_bic[letter], letter
        # the elbow diagnostic can only lie at or below the minimum
        assert 1 <= d.k_elbow[letter] <= d.k_bic[letter], letter
        # the minimum is a real minimum of the stored curve
        assert d.bic[letter].min() == d.bic[letter][list(d.k_range).index(d.k_bic[letter])]


def test_bic_elbow_closed_form():
    bic = np.array([100.0, 40.0, 12.0, 4.0, 0.0, 2.0])
    # total drop 100; within 5 of the minimum first at K = 4 (value 4)
    assert gmm_chapter.bic_elbow(bic, np.arange(1, 7)) == 4
    assert gmm_chapter.bic_elbow(bic, np.arange(1, 7), fraction=0.0) == 5
    with pytest.raises(ValueError, match="k_range"):
        gmm_chapter.bic_elbow(bic, np.arange(1, 5))


def test_one_gaussian_is_much_worse_than_the_chosen_model(result):
    d = result.data
    for letter in d.bic:
        assert d.bic[letter][0] - d.bic[letter].min() > 1000, letter


def test_initialisation_table(result):
    d = result.data
    n_inits = len(gmm_chapter.SETTINGS["default"]["inits"])
    for letter, ll in d.init_loglik.items():
        assert ll.shape == (n_inits, gmm_chapter.SETTINGS["default"]["n_seeds"])
        assert np.all(np.isfinite(ll))
    t = result.tables["init"]
    assert len(t.rows) == n_inits * len(d.init_loglik)
    for row in t.rows:
        assert row[2] <= row[4]                    # mean <= best
        assert 0.0 <= row[6] <= 1.0
        assert len(row) <= 7                       # fits the text column
    cap = gmm_chapter.SETTINGS["default"]["init_max_iter"]
    for letter, conv in d.init_converged.items():
        its = d.init_iters[letter]
        # a run that did not converge used up every iteration; one that did stopped by then
        assert np.all(its[~conv] == cap) and np.all(its[conv] <= cap), letter


def test_gaussian_ellipse_radius():
    import matplotlib.pyplot as plt

    from lfdtext.experiments._figures import plot_gaussian_ellipses

    fig, ax = plt.subplots()
    mean = np.array([[0.3, -0.1]])
    cov = np.array([[[0.04, 0.015], [0.015, 0.02]]])
    (patch,) = plot_gaussian_ellipses(ax, mean, cov, n_std=2.0)
    pts = patch.get_xy() - mean[0]
    maha = np.einsum("ni,ij,nj->n", pts, np.linalg.inv(cov[0]), pts)
    np.testing.assert_allclose(np.sqrt(maha), 2.0, rtol=1e-10)
    with pytest.raises(ValueError, match="covariances"):
        plot_gaussian_ellipses(ax, mean, cov[:, :1, :1])
    plt.close(fig)


def test_gmm_figures(result):
    import dataclasses

    from lfdtext.experiments import book_figure
    assert set(result.figures) == {"em", "init", "selection", "models"}
    for name, fig in result.figures.items():
        shown = book_figure(fig)                  # raises if its text is too small
        assert shown.width_px <= 784 and shown.shown_text_px >= 9, name
    d = result.data
    for obj in (d, d.sampling[0]):
        with pytest.raises(dataclasses.FrozenInstanceError):
            obj.__setattr__(dataclasses.fields(obj)[0].name, None)
    assert [r.stride for r in d.sampling] == list(gmm_chapter.SETTINGS["default"]["strides"])


# ------------------------------------------------------------------ the sweep runner
def _grid_tables(**kw):
    data = gmm_chapter.compute("default", **kw)
    return {k: (t.columns, t.rows) for k, t in gmm_chapter.tables(data).items()}


def test_grid_gives_the_same_tables_on_one_and_two_workers_and_when_resumed(monkeypatch,
                                                                            tmp_path):
    """A reduced grid through lfdtext.sweep.run_grid: one worker, two joblib workers, and a
    run interrupted after three pieces then resumed from its session files, all alike."""
    monkeypatch.setitem(gmm_chapter.SETTINGS, "default", dict(
        letters=("G",), stride=8, k_range=(1, 2, 3), n_init=1, k_em=2, em_iters=3, n_seeds=2,
        inits=("kmeans++", "random"), init_max_iter=20, stride_letter="G", strides=(8,)))
    one = _grid_tables()
    assert repr(_grid_tables(n_jobs=2)) == repr(one)
    real, calls = gmm_chapter.session, []

    def interrupted(params, seed):
        if len(calls) == 3:
            raise RuntimeError("interrupted")
        calls.append(params)
        return real(params, seed)

    monkeypatch.setattr(gmm_chapter, "session", interrupted)     # where compute looks it up
    with pytest.raises(RuntimeError, match="interrupted"):
        gmm_chapter.compute("default", cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*/*.npz"))) == 3
    monkeypatch.setattr(gmm_chapter, "session", lambda p, s: calls.append(p) or real(p, s))
    resumed = _grid_tables(cache_dir=tmp_path)
    n = len(gmm_chapter.grid("default"))
    assert len(calls) == n and len(list(tmp_path.glob("*/*.npz"))) == n   # only the rest ran
    assert repr(resumed) == repr(one)
