"""The "One family of function approximators" experiment at a tiny scale, against closed forms."""
from __future__ import annotations

import dataclasses
import math

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from scipy import stats
from sklearn.linear_model import Ridge

from lfdtext.experiments import approximators as ex
from lfdtext.experiments import registry
from lfdtext.viapoint import ViapointTask

TINY = dataclasses.replace(ex.SETTINGS["default"], sizes=(3, 6), lwpr_init_D=(200.0,),
                           figure=4, figure_irfrls=6, gmr_seed_sizes=(4,))

#: The paper's Table 1: (activation, local model) per algorithm.
PAPER_TABLE1 = {"LWR": ("normalized gaussian", "line"), "LWPR": ("normalized gaussian", "line"),
                "GMR": ("normalized gaussian", "line"), "RBFN": ("gaussian", "constant"),
                "IRFRLS": ("cosine", "constant")}


@pytest.fixture(scope="module")
def result():
    mp = pytest.MonkeyPatch()
    mp.setitem(ex.SETTINGS, "default", TINY)
    try:
        yield ex.run("default")
    finally:
        mp.undo()


def _grid(x, E):
    c = np.linspace(x.min(), x.max(), E)
    s = (c[1] - c[0]) / (2.0 * math.sqrt(2.0 * math.log(2.0)))   # cross at height 1/2
    return c, s, np.exp(-0.5 * ((x[:, None] - c) / s) ** 2)


def _rmse(pred, F):
    return float(np.sqrt(np.mean((pred - F) ** 2)))


def _error(data, name, size):
    [r] = [r for r in data.errors if r.approximator == name and r.size == size]
    return r.rmse


def test_registered_under_the_chapter_name():
    assert registry()["approximators"][1] is ex.run


def test_lwr_error_is_the_closed_form_weighted_least_squares(result):
    x, F = ViapointTask().forcing_targets()
    for E in (3, 6):
        c, _, G = _grid(x, E)
        pred = np.zeros_like(F)
        for e in range(E):      # one weighted least-squares line per basis, by lstsq
            sw = np.sqrt(G[:, e])[:, None]
            design = np.stack([np.ones_like(x), x - c[e]], axis=1)
            coef = np.linalg.lstsq(sw * design, sw * F, rcond=None)[0]
            pred += (G[:, e] / G.sum(axis=1))[:, None] * (design @ coef)
        assert _error(result.data, "LWR", E) == pytest.approx(_rmse(pred, F), rel=1e-8)


def test_rbfn_error_is_ridge_regression_on_gaussian_features(result):
    x, F = ViapointTask().forcing_targets()
    for E in (3, 6):
        _, _, G = _grid(x, E)
        ridge = Ridge(alpha=1e-6, fit_intercept=False).fit(G, F)
        assert _error(result.data, "RBFN", E) == pytest.approx(_rmse(ridge.predict(G), F),
                                                               rel=1e-6)


def test_irfrls_error_is_batch_ridge_on_its_cosine_features(result):
    x, F = ViapointTask().forcing_targets()
    m = result.data.models["IRFRLS"]
    view = m.model_parameters()
    Phi = np.cos(x[:, None] * view["frequencies"][:, 0] + view["phases"])
    ridge = Ridge(alpha=m.regularization, fit_intercept=False).fit(Phi, F)
    np.testing.assert_allclose(view["offsets"], ridge.coef_.T, rtol=1e-6, atol=1e-8)


def test_table1_twin_matches_the_paper(result):
    s = result.data.structure
    assert {n: (v.activation, v.local_model) for n, v in s.items()} == PAPER_TABLE1
    assert {n: (r.table1_activation, r.table1_local_model) for r in result.data.table1
            for n in [r.approximator]} == PAPER_TABLE1
    assert s["RBFN"].slopes_zero and s["IRFRLS"].slopes_zero
    assert not s["LWR"].slopes_zero
    assert result.tables["table1"].column("approximator") == list(PAPER_TABLE1)
    # only GMR has priors; the constant models have no slopes block
    assert [n for n, v in s.items() if "priors" in v.blocks] == ["GMR"]
    assert {n for n, v in s.items() if "slopes" not in v.blocks} == {"RBFN", "IRFRLS"}


def test_table1_gaps_against_a_closed_form_lwr():
    x, F = ViapointTask().forcing_targets()
    E = 5
    c, _, G = _grid(x, E)
    own = np.zeros_like(F)
    origin = np.zeros_like(F)           # the same b, A read as Table 1's A x + b
    for e in range(E):
        sw = np.sqrt(G[:, e])[:, None]
        design = np.stack([np.ones_like(x), x - c[e]], axis=1)
        b, A = np.linalg.lstsq(sw * design, sw * F, rcond=None)[0]
        a = (G[:, e] / G.sum(axis=1))[:, None]
        own += a * (b + A * (x - c[e])[:, None])
        origin += a * (b + A * x[:, None])
    m = ex.make_model("LWR", E, TINY).fit(x, F)
    act_gap, line_gap = ex.table1_gaps(m, x)
    assert act_gap < 1e-9
    assert line_gap == pytest.approx(np.abs(origin - own).max(), rel=1e-6)
    rbfn = ex.make_model("RBFN", E, TINY).fit(x, F)
    assert ex.table1_gaps(rbfn, x) == (pytest.approx(0.0, abs=1e-9), pytest.approx(0.0, abs=1e-9))


def test_gmr_activation_differs_from_table1_by_its_weights(result):
    [row] = [r for r in result.data.table1 if r.approximator == "GMR"]
    assert not row.activation_as_printed and row.activation_gap > 0


def test_seed_studies(result):
    x, F = ViapointTask().forcing_targets()
    studies = result.data.seed_studies
    assert [(s.approximator, s.size) for s in studies] == [("GMR", 4), ("IRFRLS", 3),
                                                             ("IRFRLS", 6)]
    for s in studies:
        assert s.seeds == tuple(range(10)) and s.rmse.shape == (10,)
        assert s.n_better == int(np.sum(s.rmse < s.reference_rmse))
        half = stats.t.ppf(0.975, 9) * s.rmse.std(ddof=1) / math.sqrt(10)
        assert s.interval.low == pytest.approx(s.rmse.mean() - half, rel=1e-9)
    for E in (3, 6):            # the reference: ridge regression on the Gaussian grid
        _, _, G = _grid(x, E)
        ridge = Ridge(alpha=1e-6, fit_intercept=False).fit(G, F)
        assert result.data.seed_study("IRFRLS", E).reference_rmse == pytest.approx(
            _rmse(ridge.predict(G), F), rel=1e-6)
    # the seeds draw: iRFRLS's ten fits differ
    assert np.unique(result.data.seed_study("IRFRLS", 6).rmse).size == 10


def test_parameter_counts(result):
    d_out, E = 2, TINY.figure
    n = result.data.n_parameters
    assert n["LWR"]["offsets"] == E * d_out
    assert n["LWR"]["offsets+slopes"] == 2 * E * d_out          # one input: slope per output
    assert n["LWR"]["positions+shapes"] == 2 * E                 # shared by the outputs
    # offsets and slopes per output; positions, shapes and priors shared
    assert n["GMR"]["offsets+slopes+positions+shapes+priors"] == 2 * E * d_out + 3 * E
    assert n["RBFN"]["offsets+slopes"] is None
    assert n["IRFRLS"]["offsets"] == TINY.figure_irfrls * d_out
    E_lwpr = sum(m.n_basis_ for m in result.data.models["LWPR"].estimators_)
    assert n["LWPR"]["offsets"] == E_lwpr                        # one output per copy


def test_tables_and_figure(result):
    errs = result.tables["errors"]
    assert len(errs.rows) == 4 * 2 + 1
    assert all(v > 0 for v in errs.column("RMSE"))
    assert len(result.tables["seeds"].rows) == 3
    assert set(result.figures) == {"fits_lines", "fits_constants"}
    assert len(result.figures["fits_lines"].axes) == 2 * 3
    assert len(result.figures["fits_constants"].axes) == 2 * 2


def test_unknown_name_rejected():
    with pytest.raises(ValueError, match="name"):
        ex.make_model("SVR", 3, TINY)
