"""The estimator contract, checked on every public estimator of lfdtext.

The estimators are found by walking the package's public modules for
subclasses of :class:`lfdtext.base.BaseEstimator`; a class found there without
a case in :data:`CASES` (or a reason in :data:`ABSTRACT`) fails
``test_every_public_estimator_has_a_case``, so a new estimator cannot be left
out. For each one:

* every constructor parameter has a default and a type annotation, the
  parameters after the first are keyword-only, and the class docstring's
  numpydoc ``Parameters`` section has one entry per parameter, under the
  same name, and no other;
* ``__init__`` stores the parameters and nothing else; ``get_params``,
  ``set_params`` and scikit-learn's ``clone`` round-trip them;
* the query method (``predict``, ``score_samples``, ``rollout``, ...) of an
  unfitted model raises :class:`lfdtext.base.NotFittedError` (a ValueError
  and AttributeError, as scikit-learn's is) saying it is not fitted;
* ``fit`` returns ``self`` and every public attribute it sets ends in ``_``;
* a NaN in the first argument of ``fit``, or an array with the wrong number
  of axes, raises ValueError naming that argument;
* a saved and reloaded model gives identical results (the fitted models and
  queries of ``tests/test_persistence_roundtrip.py``, which checks the
  damaged-file cases);
* scikit-learn's ``check_estimator`` runs on it in ``tests/test_sklearn_compat.py``,
  or :data:`NO_CHECK_ESTIMATOR` says why it does not apply.

The ``from_*`` constructors copy what they are given: changing the source
model afterwards leaves the built one unchanged.

The vocabulary these checks keep is tabled in ``book/api_vocabulary.md``.
"""
from __future__ import annotations

import copy
import importlib
import inspect
import io
import pkgutil
import re
import warnings
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import pytest

import lfdtext
from lfdtext.base import BaseEstimator, NotFittedError, SaveLoadMixin

import test_persistence_roundtrip as roundtrip


# ---------------------------------------------------------------- discovery
def _public_modules():
    names = ["lfdtext"] + [m.name for m in pkgutil.walk_packages(lfdtext.__path__, "lfdtext.")]
    for name in names:
        if any(part.startswith("_") for part in name.split(".")[1:]):
            continue
        yield importlib.import_module(name)


def public_estimators() -> dict[str, type]:
    """Every BaseEstimator subclass a public module defines or exports, by name."""
    found: dict[str, type] = {}
    for module in _public_modules():
        exported = getattr(module, "__all__", None)
        names = list(exported) if exported is not None else [
            k for k, v in vars(module).items() if getattr(v, "__module__", None) == module.__name__]
        for name in names:
            obj = getattr(module, name, None)
            if (inspect.isclass(obj) and issubclass(obj, BaseEstimator)
                    and obj is not BaseEstimator and not name.startswith("_")):
                assert found.get(obj.__name__, obj) is obj, f"two public classes named {name}"
                found[obj.__name__] = obj
    return found


#: Public base classes that are not estimators themselves, with the reason.
ABSTRACT = {
    "MixtureOfLinearModels": "the shared base of the approximators (exported for "
                             "isinstance checks and its documented parameter-vector API)",
}

#: Estimators scikit-learn's check_estimator cannot drive, with the reason.
NO_CHECK_ESTIMATOR = {
    "TPGMM": "fit(X, A, b) takes demonstrations and their frames, not (X, y)",
    "TPGMR": "fit(X, A, b) takes demonstrations and their frames, not (X, y)",
    "DMP": "fit(t, Y) takes times and a trajectory; rollout, not predict",
    "PIBB": "a black-box optimiser: optimize(cost, theta0, sigma0), no fit",
    "StrokeLibrary": "fit(strokes, kinds) takes lists of strokes of any length",
    "TPStrokeLibrary": "fit(strokes, kinds) takes lists of strokes of any length",
    "LetterLibrary": "fit(samples) takes ink samples",
}


# ---------------------------------------------------------------- the cases
_X, _Y = roundtrip._X, roundtrip._Y
_TP = roundtrip._TP
_T, _TRAJ = roundtrip._T, roundtrip._TRAJ
_AX, _AY = roundtrip._approx_data()


def _cost(thetas):
    return np.sum((np.asarray(thetas) - 0.5) ** 2, axis=-1)


@dataclass(frozen=True)
class Case:
    """A small fit and one query of an estimator.

    ``fit(model, first)`` fits ``model`` with ``first`` as the first
    argument of ``fit``, named ``first_name``, whose good value is ``good``
    (``None`` for an estimator without ``fit``); ``query(model)`` asks the
    model for a result, which needs it fitted (``None`` if nothing does).
    """

    make: Callable[[], Any]
    fit: Callable[[Any, Any], Any] | None
    first_name: str
    good: Any
    query: Callable[[Any], Any] | None
    #: name of the roundtrip case whose save/load this class's check reuses
    saved: str | None = None


def _xy(make, y=_Y):
    return Case(make, lambda m, X: m.fit(X, y), "X", _X, lambda m: m.predict(_X[:3]))


def _approx(make):
    return Case(make, lambda m, x: m.fit(x, _AY), "X", _AX, lambda m: m.predict(_AX[:3]))


def _import(path):
    module, name = path.rsplit(".", 1)
    return getattr(importlib.import_module(module), name)


def _strokes_case(make, query):
    strokes, kinds = roundtrip._strokes()
    return Case(make, lambda m, S: m.fit(S, kinds), "strokes", strokes, query)


CASES: dict[str, Case] = {
    "GMM": Case(lambda: _import("lfdtext.GMM")(3, random_state=0), lambda m, X: m.fit(X),
                "X", np.hstack([_X, _Y]), lambda m: m.score_samples(np.hstack([_X, _Y])[:3])),
    "QGMM": Case(lambda: _import("lfdtext.QGMM")(2, random_state=0, max_iter=30),
                 lambda m, X: m.fit(X), "X", np.hstack([_X, _Y]),
                 lambda m: m.score_samples(np.hstack([_X, _Y])[:3])),
    "GMR": _xy(lambda: _import("lfdtext.GMR")(3, random_state=0)),
    "QGMR": _xy(lambda: _import("lfdtext.QGMR")(3, random_state=0, max_iter=30)),
    "TPGMM": Case(lambda: _import("lfdtext.TPGMM")(3, random_state=0),
                  lambda m, X: m.fit(X, _TP[1], _TP[2]), "X", _TP[0],
                  lambda m: m.score_samples(_TP[0][:1], _TP[1][:1], _TP[2][:1])),
    "TPGMR": Case(lambda: _import("lfdtext.TPGMR")(3, random_state=0),
                  lambda m, X: m.fit(X, _TP[1], _TP[2]), "X", _TP[0],
                  lambda m: m.predict(_TP[0][0][:, :1], _TP[1][0], _TP[2][0])),
    "GPR": _xy(lambda: _import("lfdtext.GPR")(n_init=1, max_iter=20, random_state=0)),
    "MultiTaskGP": _xy(lambda: _import("lfdtext.MultiTaskGP")(n_init=1, max_iter=20,
                                                              random_state=0)),
    "LGPR": _xy(lambda: _import("lfdtext.gp.LGPR")(max_iter=20, random_state=0), y=_Y[:, 0]),
    "DMP": Case(lambda: _import("lfdtext.DMP")(10), lambda m, t: m.fit(t, _TRAJ), "t", _T,
                lambda m: m.rollout()),
    "RBFN": _approx(lambda: _import("lfdtext.approximators.RBFN")(8)),
    "LWR": _approx(lambda: _import("lfdtext.approximators.LWR")(6)),
    "LWPR": _approx(lambda: _import("lfdtext.approximators.LWPR")(n_iter=3, random_state=0)),
    "IRFRLS": _approx(lambda: _import("lfdtext.approximators.IRFRLS")(10, random_state=0)),
    "GMRApproximator": _approx(lambda: _import("lfdtext.approximators.GMRApproximator")(
        3, random_state=0)),
    "PerOutput": Case(lambda: _import("lfdtext.approximators.PerOutput")(
        _import("lfdtext.approximators.LWR")(5)), lambda m, X: m.fit(X, _Y), "X", _X,
        lambda m: m.predict(_X[:3])),
    "PIBB": Case(lambda: _import("lfdtext.PIBB")(random_state=0), None, "", None, None,
                 saved="PIBBHistory"),
    "StrokeLibrary": _strokes_case(lambda: _import(
        "lfdtext.writing.StrokeLibrary")(6, random_state=0),
        lambda m: m.primitive_for("vertical")),
    "TPStrokeLibrary": _strokes_case(lambda: _import(
        "lfdtext.writing.tp_strokes.TPStrokeLibrary")(3, n_points=60, random_state=0),
        lambda m: m.generate("horizontal", roundtrip._P0, roundtrip._P1)),
    "LetterLibrary": Case(lambda: _import("lfdtext.writing.hands.LetterLibrary")(random_state=0),
                          lambda m, s: m.fit(s), "samples",
                          _import("lfdtext.writing.hands.letters2d_samples")("C"),
                          lambda m: m.generate("C")),
}

ESTIMATORS = public_estimators()
NAMES = sorted(CASES)


def _quiet(f, *args):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return f(*args)


_FITTED: dict[str, Any] = {}


def fitted(name):
    """One fitted model per case (fitted once, never changed by the tests)."""
    if name not in _FITTED:
        case = CASES[name]
        _FITTED[name] = _quiet(case.fit, case.make(), case.good)
    return _FITTED[name]


# ---------------------------------------------------------------- coverage
def test_every_public_estimator_has_a_case():
    found = set(ESTIMATORS) - set(ABSTRACT)
    assert found - set(CASES) == set(), "public estimators without a contract case"
    assert set(CASES) - found == set(), "cases for classes that are no longer public estimators"
    for name in CASES:
        assert type(CASES[name].make()) is ESTIMATORS[name]


def test_check_estimator_covers_every_estimator_it_applies_to():
    import test_sklearn_compat as compat

    checked = set()
    for test in (compat.test_check_estimator,
                 compat.test_check_estimator_approximators_with_their_defaults):
        for mark in getattr(test, "pytestmark", []):
            if mark.name == "parametrize":
                checked |= {type(values[0]).__name__ for values in mark.args[1]}
    assert checked & set(NO_CHECK_ESTIMATOR) == set()
    assert set(CASES) - checked == set(NO_CHECK_ESTIMATOR), (
        "every estimator goes through check_estimator or says why it cannot")


# ---------------------------------------------------------------- the constructor
def _parameters(cls):
    return [p for p in inspect.signature(cls.__init__).parameters.values() if p.name != "self"]


def _documented_parameters(cls) -> list[str]:
    doc = inspect.cleandoc(cls.__doc__ or "")
    m = re.search(r"^Parameters\n-+\n(.*?)(?=^\S[^\n]*\n-{3,}\n|\Z)", doc, re.S | re.M)
    assert m, f"{cls.__name__} has no Parameters section"
    return [line.split(" : ")[0].strip() for line in m.group(1).splitlines()
            if line and not line[0].isspace()]


@pytest.mark.parametrize("name", NAMES)
def test_constructor_signature(name):
    cls = ESTIMATORS[name]
    params = _parameters(cls)
    assert params, f"{name} takes no parameters"
    for p in params:
        assert p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD), f"{name}(*{p.name})"
        assert p.default is not p.empty, f"{name}: parameter {p.name!r} has no default"
        assert p.annotation is not p.empty, f"{name}: parameter {p.name!r} has no annotation"
    assert params[0].kind is params[0].POSITIONAL_OR_KEYWORD
    late = [p.name for p in params[1:] if p.kind is not p.KEYWORD_ONLY]
    assert not late, f"{name}: parameters after the first must be keyword-only: {late}"
    documented = _documented_parameters(cls)
    assert documented == [p.name for p in params], (
        f"{name}: the Parameters section must hold one entry per constructor parameter, in order")


@pytest.mark.parametrize("name", NAMES)
def test_defaults_construct_and_init_stores_only_the_parameters(name):
    cls = ESTIMATORS[name]
    model = cls()
    params = {p.name: p.default for p in _parameters(cls)}
    public = {k for k in vars(model) if not k.startswith("_")}
    assert public == set(params)
    for key, default in params.items():
        assert getattr(model, key) is default


# ---------------------------------------------------------------- parameters
@pytest.mark.parametrize("name", NAMES)
def test_get_set_params_and_clone_round_trip(name):
    sklearn_base = pytest.importorskip("sklearn.base")
    model = CASES[name].make()
    params = model.get_params()
    assert list(params) == [p.name for p in _parameters(type(model))]
    other = type(model)()
    assert other.set_params(**params) is other
    assert other.get_params() == params or repr(other.get_params()) == repr(params)
    twin = sklearn_base.clone(model)
    assert type(twin) is type(model) and twin is not model
    assert repr(twin.get_params()) == repr(params)
    with pytest.raises(ValueError, match="not a parameter"):
        model.set_params(no_such_parameter=1)
    fitted_twin = sklearn_base.clone(fitted(name)) if CASES[name].fit else None
    if fitted_twin is not None:
        assert not [k for k in vars(fitted_twin) if k.endswith("_") and not k.startswith("_")]


# ---------------------------------------------------------------- fitting
@pytest.mark.parametrize("name", [n for n in NAMES if CASES[n].query])
def test_query_before_fit_raises_not_fitted(name):
    case = CASES[name]
    with pytest.raises(NotFittedError, match="not fitted"):
        case.query(case.make())
    assert issubclass(NotFittedError, ValueError) and issubclass(NotFittedError, AttributeError)


@pytest.mark.parametrize("name", [n for n in NAMES if CASES[n].fit])
def test_fit_returns_self_and_fitted_attributes_end_in_underscore(name):
    case = CASES[name]
    model = case.make()
    before = set(vars(model))
    assert _quiet(case.fit, model, case.good) is model
    added = {k for k in vars(model) if k not in before and not k.startswith("_")}
    assert added, f"{name}.fit set no public fitted attribute"
    assert not [k for k in added if not k.endswith("_")], "fitted attributes must end in _"
    assert model.get_params() == case.make().get_params() or repr(model.get_params()) == repr(
        case.make().get_params()), "fit must not change the parameters"
    _quiet(case.query, model)


def _spoiled(good, how):
    if isinstance(good, list):                       # strokes or ink samples: spoil the first
        first = good[0]
        if hasattr(first, "traces"):                 # an ink sample
            t = np.array(first.traces[0], dtype=float)
            if how == "nan":
                t[0, 0] = np.nan
            else:
                t = t[None]
            return [_InkTrace(first.label, t, first.channels)] + good[1:]
        a = np.array(first, dtype=float)
        if how == "nan":
            a.reshape(-1)[0] = np.nan
        else:
            a = a[None]
        return [a] + good[1:]
    a = np.array(good, dtype=float)
    if how == "nan":
        a.reshape(-1)[a.size // 2] = np.nan
        return a
    return a[None, None] if a.ndim < 3 else a[None]


@dataclass(frozen=True)
class _InkTrace:
    """What a bad ink sample would hold (InkSample itself refuses such traces)."""

    label: str
    trace: np.ndarray
    channels: tuple

    def build(self):
        from lfdtext.writing.ink import InkSample
        return InkSample(self.label, (self.trace,), self.channels)


@pytest.mark.parametrize("how", ["nan", "ndim"])
@pytest.mark.parametrize("name", [n for n in NAMES if CASES[n].fit])
def test_bad_input_raises_value_error_naming_the_argument(name, how):
    case = CASES[name]
    bad = _spoiled(case.good, how)
    if isinstance(bad[0], _InkTrace) if isinstance(bad, list) else False:
        # ink samples are checked when they are made, before any fit sees them
        with pytest.raises(ValueError, match="traces"):
            bad[0].build()
        with pytest.raises(ValueError, match="samples"):          # the bare array instead
            _quiet(case.fit, case.make(), [bad[0].trace] + bad[1:])
        return
    with pytest.raises(ValueError) as info:
        _quiet(case.fit, case.make(), bad)
    assert case.first_name in str(info.value), str(info.value)


def test_pibb_without_fit_checks_its_first_argument():
    pibb = CASES["PIBB"].make()
    with pytest.raises(ValueError, match="theta0"):
        pibb.optimize(_cost, np.array([0.0, np.nan]), 1.0, n_updates=2)
    with pytest.raises(ValueError, match="theta0"):
        pibb.optimize(_cost, np.zeros((2, 2, 2)), 1.0, n_updates=2)


# ---------------------------------------------------------------- persistence
@pytest.mark.parametrize("name", NAMES)
def test_save_and_load_give_identical_results(name):
    saved = CASES[name].saved or name
    cls = ESTIMATORS[name]
    if saved == name:
        assert issubclass(cls, SaveLoadMixin), f"{name} cannot be saved"
    assert saved in roundtrip.CASES, f"tests/test_persistence_roundtrip.py has no {saved} case"
    model = roundtrip.fitted(saved)
    buf = io.BytesIO()
    model.save(buf)
    buf.seek(0)
    back = type(model).load(buf)
    for a, b in zip(roundtrip.predictions(saved, model), roundtrip.predictions(saved, back)):
        np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------- from_* constructors
def _gmm_source():
    from lfdtext import GMM
    return GMM(3, random_state=0).fit(np.hstack([_X, _Y]))


def _tpgmm_source():
    from lfdtext import TPGMM
    return TPGMM(3, random_state=0).fit(*_TP)


def _mixture_parameters(cls_path):
    def build(src):
        return _import(cls_path).from_parameters(*src)

    def source():
        g = _gmm_source()
        return [g.weights_.copy(), g.means_.copy(), g.covariances_.copy()]
    return source, build


#: "Class.from_x" -> (source(), build(source) -> model, query(model))
FROM_CASES = {
    "GMR.from_gmm": (_gmm_source, lambda g: _import("lfdtext.GMR").from_gmm(g, [0, 1], [2, 3]),
                     lambda m: m.predict(_X[:5])),
    "QGMR.from_gmm": (_gmm_source, lambda g: _import("lfdtext.QGMR").from_gmm(g, [0, 1], [2, 3]),
                      lambda m: m.predict(_X[:5])),
    "TPGMR.from_tpgmm": (_tpgmm_source, lambda t: _import("lfdtext.TPGMR").from_tpgmm(t, [0]),
                         lambda m: m.predict(_TP[0][0][:, :1], _TP[1][0], _TP[2][0])),
    "GMM.from_parameters": (*_mixture_parameters("lfdtext.GMM"),
                            lambda m: m.score_samples(np.hstack([_X, _Y])[:5])),
    "QGMM.from_parameters": (*_mixture_parameters("lfdtext.QGMM"),
                             lambda m: m.score_samples(np.hstack([_X, _Y])[:5])),
    "TPGMM.from_parameters": (
        lambda: [a.copy() for a in (lambda t: (t.weights_, t.means_, t.covariances_))(
            _tpgmm_source())],
        lambda src: _import("lfdtext.TPGMM").from_parameters(*src),
        lambda m: m.score_samples(_TP[0][:1], _TP[1][:1], _TP[2][:1])),
}


def test_every_from_constructor_has_a_case():
    found = {f"{name}.{attr}" for name, cls in ESTIMATORS.items() for klass in cls.__mro__
             for attr in vars(klass) if attr.startswith("from_")}
    assert found == set(FROM_CASES)


def _scramble(source):
    """Change every array held by ``source`` (a model or a list of arrays) in place."""
    arrays = source if isinstance(source, list) else [
        v for v in vars(source).values() if isinstance(v, np.ndarray)]
    for a in arrays:
        if a.dtype.kind == "f" and a.flags.writeable:
            a *= 1.7
            a += 0.3
    if not isinstance(source, list):
        source.set_params(random_state=12345)


@pytest.mark.parametrize("name", sorted(FROM_CASES))
def test_from_constructors_copy_their_source(name):
    make_source, build, query = FROM_CASES[name]
    source = make_source()
    model = _quiet(build, source)
    before = [np.array(a, copy=True) for a in np.atleast_1d(_quiet(query, model))]
    twin = _quiet(build, copy.deepcopy(source))
    _scramble(source)
    after = np.atleast_1d(_quiet(query, model))
    for a, b in zip(before, after):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(before, np.atleast_1d(_quiet(query, twin))):
        np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------- one vocabulary
#: Names replaced by the one name of their meaning (book/api_vocabulary.md).
RETIRED = {"reg": "regularization", "n_restarts": "n_init", "in_idx": "in_dims",
           "out_idx": "out_dims"}

#: A value each shared parameter must refuse, naming the parameter.
OUT_OF_RANGE = {"n_init": 0, "reg_covar": -1.0, "regularization": -1.0}


def test_retired_names_are_gone():
    used = []
    for name, cls in ESTIMATORS.items():
        methods = [cls.__init__] + [getattr(cls, a) for a in dir(cls) if a.startswith("from_")]
        used += [f"{name}.{m.__name__}({p})" for m in methods
                 for p in inspect.signature(m).parameters if p in RETIRED]
        used += [f"{name}.{a}" for a in dir(cls) if a.rstrip("_") in RETIRED]
    assert not used, f"use {RETIRED} instead: {used}"


def test_n_parameters_is_the_free_parameter_count_of_a_mixture():
    from lfdtext._em import BaseMixture
    from lfdtext.tpgmm import TPGMM
    owners = sorted(n for n, cls in ESTIMATORS.items() if hasattr(cls, "n_parameters"))
    assert owners == sorted(n for n, cls in ESTIMATORS.items()
                            if issubclass(cls, (BaseMixture, TPGMM)) and n not in ("GMR", "QGMR"))
    vector = sorted(n for n, cls in ESTIMATORS.items() if hasattr(cls, "parameter_vector"))
    assert vector == sorted(n for n, cls in ESTIMATORS.items()
                            if hasattr(cls, "parameter_vector_size"))


@pytest.mark.parametrize("name, param", [(n, p) for n in NAMES if CASES[n].fit
                                          for p in OUT_OF_RANGE
                                          if p in ESTIMATORS[n]._param_names()])
def test_shared_parameters_refuse_out_of_range_values(name, param):
    case = CASES[name]
    model = case.make().set_params(**{param: OUT_OF_RANGE[param]})
    with pytest.raises(ValueError, match=param):
        _quiet(case.fit, model, case.good)
