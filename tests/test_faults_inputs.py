"""Bad inputs given to every public estimator: a clear error or a finite result.

Each case feeds one malformed array (NaN, infinity, wrong number of axes,
wrong number of columns, no rows, strings, Python objects, complex numbers,
values scaled by 1e-200, values of 1e154 or 1e300) to one argument of ``fit``
or of the prediction method, and classifies what comes back:

``correct``
    a result whose every number is finite;
``clear``
    a :class:`ValueError` or :class:`TypeError` whose message names the
    argument that was given;
``silent``
    a result holding NaN or infinity (a silent wrong answer);
``unclear``
    any other exception, or a ValueError/TypeError that does not name the
    argument.

Only the first two pass. Far-away inputs also have oracles: the limit of the
responsibilities is the component of smallest Mahalanobis distance (a dense
formula on the rescaled problem, checked against :mod:`scipy.stats`
densities at a moderate distance), and the predictions of GMR and LWR follow
that component's local line.

``summary()`` counts the outcomes of all cases, for progress reports.
"""
from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import pytest

from lfdtext import DMP, GMM, GMR, GPR, PIBB, QGMM, QGMR, TPGMM, TPGMR, MultiTaskGP
from lfdtext.approximators import IRFRLS, LWPR, LWR, RBFN, GMRApproximator
from lfdtext.gp import LGPR
from lfdtext.tpgmm import time_frames

# ---------------------------------------------------------------- canonical data
N = 30
T_GRID = np.linspace(0.0, 1.0, N)
X1 = T_GRID[:, None]
Y1 = np.column_stack([np.sin(2 * np.pi * T_GRID), np.cos(2 * np.pi * T_GRID)])
XY = np.column_stack([X1, Y1])


def _tp_data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    X, A, b = [], [], []
    for _ in range(3):
        a = rng.uniform(-1.0, 1.0)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        p = rng.normal(size=2)
        y = Y1 @ R.T + p + 0.01 * rng.normal(size=(N, 2))
        X.append(np.column_stack([T_GRID, y]))
        Af, bf = time_frames(R[None], p[None])
        A.append(Af)
        b.append(bf)
    return np.array(X), np.array(A), np.array(b)


TP_X, TP_A, TP_B = _tp_data()


@dataclass(frozen=True)
class Spec:
    """How to fit one estimator and query it, and the names of the arguments."""

    make: Callable[[], Any]
    fit_args: dict          # argument name -> canonical value, in call order
    fit: Callable[..., Any]
    query_args: dict        # the same for the prediction method
    predict: Callable[..., Any]


def _reg(make, X=X1, Y=Y1, yname="y"):
    return Spec(make, {"X": X, yname: Y}, lambda e, X, Y: e.fit(X, Y),
                {"X": X}, lambda e, X: e.predict(X))


def _quadratic_cost(thetas):
    return np.sum((np.asarray(thetas) - 1.0) ** 2, axis=1)


SPECS: dict[str, Spec] = {
    "GMM": Spec(lambda: GMM(3, random_state=0), {"X": XY}, lambda e, X: e.fit(X),
                {"X": XY}, lambda e, X: e.predict_proba(X)),
    "QGMM": Spec(lambda: QGMM(3, random_state=0), {"X": XY}, lambda e, X: e.fit(X),
                 {"X": XY}, lambda e, X: e.predict_proba(X)),
    "GMR": _reg(lambda: GMR(3, random_state=0), yname="Y"),
    "QGMR": _reg(lambda: QGMR(3, random_state=0), yname="Y"),
    "GPR": _reg(lambda: GPR(), Y=Y1[:, 0]),
    "MultiTaskGP": _reg(lambda: MultiTaskGP(random_state=0), yname="Y"),
    "MultiTaskGP-raw": _reg(lambda: MultiTaskGP(normalize=False, random_state=0), yname="Y"),
    "LGPR": _reg(lambda: LGPR(random_state=0, max_iter=20)),
    "RBFN": _reg(lambda: RBFN(5)),
    "LWR": _reg(lambda: LWR(5)),
    "LWPR": _reg(lambda: LWPR(), Y=Y1[:, 0]),
    "IRFRLS": _reg(lambda: IRFRLS(random_state=0)),
    "GMRApproximator": _reg(lambda: GMRApproximator(3, random_state=0)),
    "TPGMM": Spec(lambda: TPGMM(2, random_state=0), {"X": TP_X, "A": TP_A, "b": TP_B},
                  lambda e, X, A, b: e.fit(X, A, b),
                  {"X": TP_X[:1], "A": TP_A[:1], "b": TP_B[:1]},
                  lambda e, X, A, b: e.predict_proba(X, A, b)),
    "TPGMR": Spec(lambda: TPGMR(2, in_dims=[0], random_state=0), {"X": TP_X, "A": TP_A, "b": TP_B},
                  lambda e, X, A, b: e.fit(X, A, b),
                  {"x_in": X1, "A": TP_A[0], "b": TP_B[0]},
                  lambda e, x, A, b: e.predict(x, A, b, return_cov=True)),
    "DMP": Spec(lambda: DMP(10), {"t": T_GRID, "Y": Y1}, lambda e, t, Y: e.fit(t, Y),
                {"start": Y1[0], "goal": Y1[-1]},
                lambda e, s, g: e.rollout(start=s, goal=g)),
    "PIBB": Spec(lambda: PIBB(8, random_state=0), {"theta0": np.zeros(3), "sigma0": 0.1},
                 lambda e, th, s: e.optimize(_quadratic_cost, th, s, 3),
                 {"cost": _quadratic_cost},
                 lambda e, cost: e.optimize(cost, np.zeros(3), 0.1, 3)),
}


# ---------------------------------------------------------------- the bad inputs
def _bad(kind: str, good: Any) -> Any:
    """``good`` spoiled in the way ``kind`` names."""
    a = np.array(good, dtype=float, copy=True)
    if kind == "nan":
        a.reshape(-1)[0] = np.nan
        return a
    if kind == "inf":
        a.reshape(-1)[-1] = np.inf
        return a
    if kind == "ndim":
        return a[..., None, None] if a.ndim else np.zeros((2, 2, 2, 2, 2, 2))
    if kind == "columns":
        return np.concatenate([a, a[..., :1]], axis=-1) if a.ndim else np.ones(2)
    if kind == "empty":
        return a[:0] if a.ndim else np.empty(0)
    if kind == "strings":
        return a.astype(str)
    if kind == "objects":
        o = np.empty(a.shape, dtype=object) if a.ndim else np.empty(1, dtype=object)
        o.reshape(-1)[:] = [{"x": 1}] * o.size
        return o
    if kind == "complex":
        return a + 1j
    if kind == "tiny":
        return a * 1e-200
    if kind == "huge154":
        return a + 1e154
    if kind == "huge300":
        return a * 1e300 + np.sign(a) * 1e300
    raise AssertionError(kind)


KINDS = ("nan", "inf", "ndim", "columns", "empty", "strings", "objects", "complex",
         "tiny", "huge154", "huge300")


def _bad_cost(kind: str) -> Callable:
    """A PI^BB cost function that returns values spoiled as ``kind`` says."""
    def cost(thetas):
        c = _quadratic_cost(thetas)
        if kind == "tiny":
            return c * 1e-200
        if kind in ("huge154", "huge300"):   # finite, and of both signs
            scale = 1e154 if kind == "huge154" else 1e308
            return np.where(np.arange(c.size) % 2 == 0, scale, -scale) * (0.5 + 0.5 * c / (1 + c))
        if kind == "columns":
            return np.column_stack([c, c])
        return _bad(kind, c)
    return cost


def _all_finite(out: Any) -> bool:
    if hasattr(out, "mean_costs"):   # PI^BB's history
        out = (out.means, out.covariances, out.mean_costs)
    if isinstance(out, (tuple, list)):
        return all(_all_finite(o) for o in out)
    if hasattr(out, "get_params"):   # a fitted estimator: nothing numeric to check here
        return True
    arr = np.asarray(out)
    return arr.dtype.kind not in "fc" or bool(np.all(np.isfinite(arr)))


def _classify(call: Callable[[], Any], name: str) -> tuple[str, str]:
    """Run ``call`` and say how it ended: correct, clear, silent or unclear."""
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            out = call()
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        named = re.search(rf"(?<![A-Za-z0-9_]){re.escape(name)}(?![A-Za-z0-9_])", msg)
        return ("clear" if named else "unclear"), f"{type(exc).__name__}: {msg}"
    except Exception as exc:   # noqa: BLE001 - an unrelated type is what we count
        return "unclear", f"{type(exc).__name__}: {exc}"
    return ("correct" if _all_finite(out) else "silent"), "returned"


_FITTED: dict[str, Any] = {}


def _fitted(name: str) -> Any:
    if name not in _FITTED:
        spec = SPECS[name]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _FITTED[name] = spec.fit(spec.make(), *spec.fit_args.values())
    return _FITTED[name]


def run_case(name: str, stage: str, kind: str) -> tuple[str, str]:
    """One case: ``stage`` is ``fit:<argument>`` or ``predict:<argument>``."""
    spec = SPECS[name]
    step, arg = stage.split(":", 1)
    if step == "predict":
        model = _fitted(name) if name != "PIBB" else spec.make()
        args = dict(spec.query_args)
        args[arg] = _bad_cost(kind) if arg == "cost" else _bad(kind, args[arg])
        return _classify(lambda: spec.predict(model, *args.values()), arg)
    args = dict(spec.fit_args)
    args[arg] = _bad(kind, args[arg])

    def call():
        est = spec.fit(spec.make(), *args.values())
        if kind.startswith("huge") and name != "PIBB":
            # a model fitted on huge values must also predict at its own inputs
            query = dict(spec.query_args)
            if "X" in query and "X" in args and query["X"].shape == args["X"].shape:
                query["X"] = args["X"]
            return est, spec.predict(est, *query.values())
        return est
    return _classify(call, arg)


CASES = [(name, stage, kind)
         for name, spec in SPECS.items()
         for stage in [f"fit:{a}" for a in spec.fit_args] + [f"predict:{a}" for a in
                                                               spec.query_args]
         for kind in KINDS
         if not (stage.startswith("fit") and kind == "columns")]


#: Cases known to fail, each with its reason (none at present).
KNOWN: dict[tuple[str, str, str], str] = {}


@pytest.mark.parametrize("name,stage,kind", [
    pytest.param(*c, marks=pytest.mark.xfail(reason=KNOWN[c], strict=True)) if c in KNOWN
    else c for c in CASES])
def test_bad_input_gives_clear_error_or_finite_result(name, stage, kind):
    outcome, detail = run_case(name, stage, kind)
    assert outcome in ("correct", "clear"), f"{name} {stage} {kind}: {outcome}: {detail}"


def summary() -> dict[str, int]:
    """Counts of the outcomes over all cases (used to report progress)."""
    counts = {"cases": 0, "correct": 0, "clear": 0, "silent": 0, "unclear": 0}
    for case in CASES:
        counts["cases"] += 1
        counts[run_case(*case)[0]] += 1
    return counts


# ---------------------------------------------------------------- the reported cases
def _raises_naming(call, *words):
    with pytest.raises((ValueError, TypeError)) as info, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        call()
    for w in words:
        assert w in str(info.value), str(info.value)
    return str(info.value)


def test_tiny_frames_name_the_frames():
    msg = _raises_naming(lambda: TPGMM(2, random_state=0).fit(TP_X, TP_A * 1e-200, TP_B),
                         "A^-1 (X - b)", "frame matrices A")
    assert "cov must be finite" not in msg


def test_raw_targets_of_1e150_name_y_and_normalize():
    _raises_naming(lambda: MultiTaskGP(normalize=False).fit(X1, Y1 * 1e150),
                   "Y is too large", "normalize=True")
    _raises_naming(lambda: GPR(normalize=False).fit(X1, Y1[:, 0] * 1e150), "y is too large")


def test_lwpr_targets_of_1e150_name_y():
    _raises_naming(lambda: LWPR(random_state=0).fit(X1, Y1[:, 0] * 1e150), "y:", "rescale y")
    _raises_naming(lambda: LWPR().fit(X1, Y1[:, 0] * 1e151), "y is too large")


def test_attractor_path_refuses_frames_for_a_gmr():
    from lfdtext.dsgmr import attractor_path
    gmr = _fitted("GMR")
    _raises_naming(lambda: attractor_path(gmr, T_GRID, TP_A[0], TP_B[0]), "A and b", "GMR")
    _raises_naming(lambda: attractor_path(_fitted("TPGMR"), T_GRID), "A and b")


def test_pibb_weights_of_costs_near_the_float_limit():
    """Costs of +-1e308 (whose span overflows) weigh as the same costs scaled down."""
    from lfdtext.pibb import cost_to_weights
    J = np.array([1e308, -1e308, 0.5e308, -0.25e308, 1.7e308])
    Js = J / 1e308
    oracle = np.exp(-10.0 * (Js - Js.min()) / (Js.max() - Js.min()))
    np.testing.assert_allclose(cost_to_weights(J), oracle / oracle.sum(), rtol=1e-12)


# ---------------------------------------------------------------- far points: the limits
def _dense_nearest(means, covs, x):
    """Index of the component of smallest ``(x - mu)^T Sigma^-1 (x - mu)``, on
    ``x`` divided by its largest entry (the order is the same)."""
    s = np.abs(x).max()
    d = [(x / s - m / s) @ np.linalg.solve(c, x / s - m / s) for m, c in zip(means, covs)]
    return int(np.argmin(d))


@pytest.mark.parametrize("scale", [1e154, 1e200, 1e300])
def test_far_points_go_to_the_nearest_component(scale):
    gmm = _fitted("GMM")
    rng = np.random.default_rng(1)
    U = rng.normal(size=(20, 3))
    X = U * scale
    P = gmm.predict_proba(X)
    want = [_dense_nearest(gmm.means_, gmm.covariances_, x) for x in X]
    np.testing.assert_array_equal(P, np.eye(3)[want])
    np.testing.assert_array_equal(gmm.predict(X), want)
    # the same limit is reached by scipy's densities at a moderate distance
    from scipy.stats import multivariate_normal
    lp = np.stack([multivariate_normal(m, c).logpdf(U * 1e4) for m, c in
                   zip(gmm.means_, gmm.covariances_)], axis=1) + np.log(gmm.weights_)
    np.testing.assert_array_equal(np.argmax(lp, axis=1), want)


def test_far_inputs_of_gmr_follow_the_nearest_local_model():
    gmr = _fitted("GMR")
    gmm = gmr.gmm_
    x = np.array([[3e154], [-2e200]])
    mean, cov = gmr.predict(x, return_cov=True)
    for n, xn in enumerate(x):
        k = _dense_nearest(gmm.means_[:, :1], gmm.covariances_[:, :1, :1], xn)
        S = gmm.covariances_[k]
        slope = S[1:, :1] / S[0, 0]
        want = gmm.means_[k, 1:] + slope[:, 0] * (xn[0] - gmm.means_[k, 0])
        np.testing.assert_allclose(mean[n], want, rtol=1e-12)
        np.testing.assert_allclose(cov[n], S[1:, 1:] - slope @ S[:1, 1:], rtol=1e-9,
                                   atol=1e-12)


@pytest.mark.parametrize("name", ["LWR", "LWPR", "GMRApproximator", "LGPR"])
def test_far_inputs_of_local_models_are_finite(name):
    model = _fitted(name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = model.predict(np.array([[1e154], [-1e200]]))
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize("name", ["GMR", "QGMR"])
def test_one_point_path_agrees_far_from_the_data(name):
    model = _fitted(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for x in (1e154, -1e200):
            mean, cov = model.predict_one(np.array([x]), return_cov=True)
            batch_mean, batch_cov = model.predict(np.array([[x]]), return_cov=True)
            np.testing.assert_allclose(mean, batch_mean[0], rtol=1e-12)
            np.testing.assert_allclose(cov, batch_cov[0], rtol=1e-9, atol=1e-15)
        _raises_naming(lambda: model.predict_one(np.array([1e308])), "x: values up to 1e+308")


def test_quantum_responsibilities_of_far_points_tend_to_the_nearest_component():
    q = _fitted("QGMM")
    X = np.random.default_rng(2).normal(size=(10, 3)) * 1e200
    want = [_dense_nearest(q.means_, q.covariances_, x) for x in X]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        np.testing.assert_allclose(q.predict_proba(X), np.eye(3)[want], atol=1e-12)
        assert np.all(q.score_samples(X) == -np.inf)


def test_far_inputs_of_lwr_follow_the_line_of_the_nearest_basis():
    model = _fitted("LWR")
    c = model.centers_[:, 0]
    w = np.diagonal(model.widths_, axis1=1, axis2=2)[:, 0]
    for x in (1e154, -1e200):
        e = int(np.argmin(((x / 2**700 - c / 2**700) / w) ** 2))   # scaled: same order
        want = model.offsets_[e] + model.slopes_[e][:, 0] * (x - c[e])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            np.testing.assert_allclose(model.predict(np.array([[x]]))[0], want, rtol=1e-12)
