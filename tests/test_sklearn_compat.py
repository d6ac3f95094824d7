"""scikit-learn interoperability: its estimator checks and tooling accept the models.

scikit-learn is optional for ``lfdtext`` (it is in the ``test`` extra); these
tests are skipped without it. The oracles are scikit-learn's own checks and
metrics, and plain loops over the folds written out here.
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

sklearn = pytest.importorskip("sklearn")

from sklearn.base import clone, is_regressor  # noqa: E402
from sklearn.metrics import r2_score as sk_r2_score  # noqa: E402
from sklearn.model_selection import (GridSearchCV, GroupKFold, KFold,  # noqa: E402
                                     cross_val_score)
from sklearn.pipeline import make_pipeline  # noqa: E402
from sklearn.preprocessing import StandardScaler  # noqa: E402
from sklearn.utils.estimator_checks import check_estimator  # noqa: E402

from lfdtext import GMM, GMR, GPR, QGMM, QGMR, MultiTaskGP  # noqa: E402
from lfdtext.base import NotFittedError, r2_score  # noqa: E402
from lfdtext.approximators import IRFRLS, LWPR, LWR, RBFN, GMRApproximator, PerOutput  # noqa: E402
from lfdtext.gp import LGPR  # noqa: E402

# Checks that fail on purpose, with the reason (shared by every estimator).
_NOT_FITTED = ("predict before fit raises lfdtext.base.NotFittedError, a ValueError and "
               "AttributeError like scikit-learn's, but not scikit-learn's own class: "
               "lfdtext does not import scikit-learn")
_COMPLEX = ("complex input raises TypeError naming the argument (the package's rule for "
            "a wrong element type); the check wants ValueError")
COMMON = {"check_estimators_unfitted": _NOT_FITTED, "check_complex_data": _COMPLEX}
GMR_SKIPS = {
    **COMMON,
    "check_fit1d": "a 1-D X is one input column (time, as the book's chapters use it), "
                   "not an error",
}
FA_SKIPS = {
    **COMMON,
    "check_fit1d": "a 1-D X is one input column (the phase of a DMP), not an error",
}
LWPR_SKIPS = {
    **FA_SKIPS,
    "check_regressor_multioutput":
        "LWPR learns one output, as the algorithm does (its projections are chosen for "
        "that output); several outputs go through lfdtext.approximators.PerOutput, one "
        "LWPR per column. Declaring it single-output instead makes scikit-learn expect "
        "its own DataConversionWarning for a column y, which lfdtext cannot raise "
        "without importing scikit-learn",
}
GP_SKIPS = {
    **COMMON,
    "check_non_transformer_estimators_n_iter":
        "max_iter bounds each L-BFGS-B run (one per restart and per output); there is "
        "no single iteration count to report as n_iter_",
}


def _run_checks(estimator, expected_failed):
    # GMM and QGMM are density estimators (like scikit-learn's GaussianMixture):
    # the general checks apply to them, the regressor checks to the others
    results = check_estimator(estimator, expected_failed_checks=expected_failed,
                              on_skip=None, on_fail=None)
    failed = {r["check_name"]: repr(r["exception"]) for r in results
              if r["status"] == "failed"}
    assert not failed, failed
    xfailed = {r["check_name"] for r in results if r["status"] == "xfail"}
    # every deliberate skip is still needed (none is stale)
    assert xfailed == set(expected_failed)
    assert sum(r["status"] == "passed" for r in results) >= 35


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("estimator, expected_failed", [
    (GMR(3, random_state=0), GMR_SKIPS),
    (QGMR(3, random_state=0), GMR_SKIPS),
    (GPR(n_init=1, random_state=0), GP_SKIPS),
    (MultiTaskGP(n_init=1, random_state=0), GP_SKIPS),
    (LGPR(random_state=0), GP_SKIPS),
    (GMM(2, random_state=0), COMMON),
    (QGMM(2, random_state=0), COMMON),
], ids=["GMR", "QGMR", "GPR", "MultiTaskGP", "LGPR", "GMM", "QGMM"])
def test_check_estimator(estimator, expected_failed):
    _run_checks(estimator, expected_failed)


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("estimator, expected_failed", [
    (LWR(), FA_SKIPS), (RBFN(), FA_SKIPS), (IRFRLS(random_state=0), FA_SKIPS),
    (GMRApproximator(random_state=0), FA_SKIPS), (LWPR(random_state=0), LWPR_SKIPS),
    (PerOutput(), FA_SKIPS),
], ids=["LWR", "RBFN", "IRFRLS", "GMRApproximator", "LWPR", "PerOutput"])
def test_check_estimator_approximators_with_their_defaults(estimator, expected_failed):
    # the defaults, not settings chosen for the checks: minimum-norm local fits
    # where a basis has too little data (LWR), a basis grid that stays small for
    # 10 inputs (LWR, RBFN), a kernel width scaled to the data (IRFRLS)
    _run_checks(estimator, expected_failed)


def test_import_does_not_import_sklearn():
    code = "import sys, lfdtext; print('sklearn' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"


def test_tags_and_kind():
    assert is_regressor(GMR(2)) and is_regressor(GPR()) and is_regressor(MultiTaskGP())
    assert is_regressor(QGMR(2)) and not is_regressor(GMM(2))
    assert GMM(2).__sklearn_tags__().estimator_type == "DensityEstimator"
    assert not GMM(2).__sklearn_tags__().target_tags.required
    tags = GMR(2).__sklearn_tags__()
    assert tags.target_tags.required and tags.target_tags.multi_output
    assert not MultiTaskGP().__sklearn_tags__().target_tags.single_output


def test_not_fitted_error_is_what_sklearn_tooling_expects():
    with pytest.raises(ValueError):
        GMR(2).predict(np.zeros((3, 1)))
    with pytest.raises(AttributeError):
        GPR().predict(np.zeros((3, 1)))
    assert issubclass(NotFittedError, RuntimeError)  # as before


def _sine(n=240, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, n)
    y = np.column_stack([np.sin(2 * np.pi * x), np.cos(2 * np.pi * x)])
    return x, y + 0.05 * rng.normal(size=y.shape)


def test_clone_gives_an_unfitted_equal_copy():
    x, y = _sine()
    model = GMR(4, n_init=2, random_state=0, cov_type="phi2").fit(x, y)
    copy = clone(model)
    assert copy.get_params() == model.get_params()
    assert not hasattr(copy, "gmm_")
    np.testing.assert_array_equal(copy.fit(x, y).predict(x), model.predict(x))


@pytest.mark.filterwarnings("ignore:EM did not converge")
def test_cross_val_score_equals_a_loop_over_the_folds():
    x, y = _sine()
    cv = KFold(4, shuffle=True, random_state=0)
    scores = cross_val_score(GMR(5, random_state=0), x, y, cv=cv)
    expected = []
    for train, test in cv.split(x):
        model = GMR(5, random_state=0).fit(x[train], y[train])
        expected.append(sk_r2_score(y[test], model.predict(x[test])))
    np.testing.assert_allclose(scores, expected, rtol=0, atol=1e-12)


@pytest.mark.filterwarnings("ignore:EM did not converge")
def test_grid_search_chooses_the_k_with_the_best_grouped_cv_score():
    x, y = _sine(300)
    groups = np.repeat(np.arange(6), 50)
    grid = [1, 2, 4, 8]
    search = GridSearchCV(GMR(1, random_state=0), {"n_components": grid},
                          cv=GroupKFold(3)).fit(x, y, groups=groups)
    mean_scores = []
    for k in grid:
        fold_scores = []
        for train, test in GroupKFold(3).split(x, y, groups):
            model = GMR(k, random_state=0).fit(x[train], y[train])
            fold_scores.append(sk_r2_score(y[test], model.predict(x[test])))
        mean_scores.append(np.mean(fold_scores))
    np.testing.assert_allclose(search.cv_results_["mean_test_score"], mean_scores, atol=1e-12)
    assert search.best_params_ == {"n_components": grid[int(np.argmax(mean_scores))]}
    assert search.best_params_["n_components"] > 1  # a sine needs more than one line
    assert search.best_estimator_.gmm_.n_components_ == search.best_params_["n_components"]


def test_pipeline_equals_scaling_by_hand():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(200, 2)) * [10.0, 0.1] + [5.0, -3.0]
    y = np.sin(X[:, 0] / 5.0) + X[:, 1]
    pipe = make_pipeline(StandardScaler(), GMR(3, random_state=0)).fit(X, y)
    scaler = StandardScaler().fit(X)
    by_hand = GMR(3, random_state=0).fit(scaler.transform(X), y)
    Xt = rng.normal(size=(20, 2)) * [10.0, 0.1] + [5.0, -3.0]
    np.testing.assert_allclose(pipe.predict(Xt), by_hand.predict(scaler.transform(Xt)),
                               rtol=0, atol=1e-12)
    grid = GridSearchCV(pipe, {"gmr__n_components": [1, 3]}, cv=3).fit(X, y)
    assert grid.best_params_["gmr__n_components"] in (1, 3)


def test_one_d_time_input_still_works_and_matches_a_column():
    x, y = _sine()
    a = GMR(4, random_state=0).fit(x, y)
    b = GMR(4, random_state=0).fit(x[:, None], y)
    np.testing.assert_array_equal(a.predict(x), b.predict(x[:, None]))
    scores = cross_val_score(GMR(4, random_state=0), x, y, cv=3)
    assert scores.shape == (3,) and np.all(scores > 0.9)


def test_gpr_score_is_sklearn_r2():
    rng = np.random.default_rng(2)
    X = rng.uniform(-2, 2, size=(60, 1))
    y = np.column_stack([np.sin(X[:, 0]), X[:, 0] ** 2])
    model = GPR(n_init=1, random_state=0).fit(X, y)
    assert model.score(X, y) == pytest.approx(sk_r2_score(y, model.predict(X)), abs=1e-12)


def test_r2_score_against_sklearn_including_a_constant_column():
    rng = np.random.default_rng(3)
    y = np.column_stack([rng.normal(size=30), np.full(30, 2.0)])
    for pred in (y + 0.1 * rng.normal(size=y.shape), np.column_stack([y[:, 0], y[:, 1]])):
        assert r2_score(y, pred) == pytest.approx(sk_r2_score(y, pred), abs=1e-12)
    assert r2_score(y[:, 0], y[:, 0] * 0.5) == pytest.approx(
        sk_r2_score(y[:, 0], y[:, 0] * 0.5), abs=1e-12)


@pytest.mark.filterwarnings("ignore:EM did not converge")
def test_gmm_in_cross_validation_scores_held_out_log_likelihood():
    rng = np.random.default_rng(4)
    X = np.vstack([rng.normal(size=(150, 2)), rng.normal(size=(150, 2)) * 0.5 + 4.0])
    cv = KFold(3, shuffle=True, random_state=0)
    search = GridSearchCV(GMM(1, random_state=0), {"n_components": [1, 2, 3]}, cv=cv).fit(X)
    for i, k in enumerate([1, 2, 3]):
        loop = [GMM(k, random_state=0).fit(X[tr]).score(X[te]) for tr, te in cv.split(X)]
        assert search.cv_results_["mean_test_score"][i] == pytest.approx(np.mean(loop), abs=1e-12)
    assert search.best_params_["n_components"] >= 2  # two clusters are not one Gaussian
    pipe = make_pipeline(StandardScaler(), GMM(2, random_state=0)).fit(X)
    by_hand = GMM(2, random_state=0).fit(StandardScaler().fit_transform(X))
    np.testing.assert_array_equal(pipe.predict(X), by_hand.predict(StandardScaler().fit_transform(X)))
