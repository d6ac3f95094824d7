"""The estimator contract shared by every model (after scikit-learn's).

Parameters are set in ``__init__`` only and stored unchanged under their own
names; ``fit`` returns ``self``; fitted attributes end in an underscore.

The estimators work with scikit-learn's tooling (``clone``,
``cross_val_score``, ``GridSearchCV``, ``Pipeline``, ``check_estimator``)
without depending on it: :meth:`BaseEstimator.__sklearn_tags__` imports
scikit-learn only when that tooling asks for the tags, so ``import lfdtext``
never imports it. A model declares what it is with a mixin
(:class:`RegressorMixin`, :class:`DensityMixin`) and what it accepts with the
class attribute ``_tag_overrides``.
"""
from __future__ import annotations

import inspect
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lfdtext.persistence import SavedState, describe_path, load_model, load_path, save_model
from lfdtext.validation import check_array, check_consistent_rows

__all__ = [
    "BaseEstimator",
    "DensityMixin",
    "NotFittedError",
    "RegressorMixin",
    "SaveLoadMixin",
    "check_has_features",
    "check_is_fitted",
    "check_n_features",
    "check_target_given",
    "r2_score",
]


class NotFittedError(RuntimeError, ValueError, AttributeError):
    """Raised when a method needs a fitted model and ``fit`` has not been called.

    It is also a :class:`ValueError` and an :class:`AttributeError`, as
    scikit-learn's exception of the same name is, so that its tooling
    recognises an unfitted model.
    """


class BaseEstimator:
    """Provides ``get_params``, ``set_params``, a readable ``repr`` and the
    scikit-learn tags.

    Subclasses describe themselves to scikit-learn with two class
    attributes: ``_estimator_type`` (``None``, ``"regressor"`` or
    ``"DensityEstimator"``; set by the mixins) and ``_tag_overrides``, a dict
    from dotted tag names to values, e.g. ``{"target_tags.multi_output": True}``
    for a regressor that also takes a 2-D target. Overrides of the classes along the
    method resolution order are merged, the most derived class winning.
    """

    _estimator_type: str | None = None
    _tag_overrides: dict[str, Any] = {}

    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [
            p.name
            for p in sig.parameters.values()
            if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
        ]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Parameters of this estimator, as passed to ``__init__``."""
        return {name: getattr(self, name) for name in self._param_names()}

    def _params_for(self, target: type[BaseEstimator]) -> dict[str, Any]:
        """The parameters of this estimator that the constructor of ``target`` also takes.

        For an estimator that builds another one with the same settings (a
        GMR its GMM, a TP-GMR its TP-GMM) and has parameters of its own.
        """
        accepted = set(target._param_names())
        return {k: v for k, v in self.get_params().items() if k in accepted}

    def set_params(self, **params: Any) -> "BaseEstimator":
        """Set parameters by name (as ``__init__`` would); returns ``self``."""
        valid = set(self._param_names())
        for key, value in params.items():
            if key not in valid:
                raise ValueError(
                    f"{key!r} is not a parameter of {type(self).__name__}; "
                    f"valid parameters: {sorted(valid)}"
                )
            setattr(self, key, value)
        return self

    def __repr__(self) -> str:
        defaults = {
            p.name: p.default
            for p in inspect.signature(type(self).__init__).parameters.values()
        }
        shown = []
        for name, value in self.get_params().items():
            default = defaults.get(name, inspect.Parameter.empty)
            try:
                same = value is default or bool(value == default)
            except Exception:  # arrays and other objects without a plain ==
                same = False
            if not same:
                shown.append(f"{name}={value!r}")
        return f"{type(self).__name__}({', '.join(shown)})"


    def __sklearn_tags__(self) -> Any:
        """The tags scikit-learn's tooling reads (``sklearn.utils.Tags``).

        Built on demand from ``_estimator_type`` and ``_tag_overrides``;
        requires scikit-learn (>= 1.6) only when called.
        """
        # Deliberately lazy: scikit-learn is an optional dependency, needed
        # only by the tooling that calls this method.
        from sklearn.utils import InputTags, RegressorTags, Tags, TargetTags

        kind = self._estimator_type
        tags = Tags(
            estimator_type=kind,
            target_tags=TargetTags(required=kind == "regressor"),
            regressor_tags=RegressorTags() if kind == "regressor" else None,
            input_tags=InputTags(),
        )
        overrides: dict[str, Any] = {}
        for klass in reversed(type(self).__mro__):
            overrides.update(vars(klass).get("_tag_overrides", {}))
        for dotted, value in overrides.items():
            *groups, name = dotted.split(".")
            target = tags
            for group in groups:
                target = getattr(target, group)
            if not hasattr(target, name):
                raise AttributeError(f"{type(self).__name__}._tag_overrides names "
                                     f"an unknown tag {dotted!r}")
            setattr(target, name, value)
        return tags


#: Exceptions a model's ``_from_state`` may meet on damaged arrays; :meth:`SaveLoadMixin.load`
#: turns each into the one ValueError naming the file.
_DAMAGE = (ValueError, TypeError, KeyError, IndexError, ArithmeticError, np.linalg.LinAlgError)


class SaveLoadMixin:
    """``save`` and ``load`` for an estimator, as a plain ``.npz`` (see :mod:`lfdtext.persistence`).

    A model declares its state with two methods:

    ``_state(self) -> (arrays, params)``
        the fitted arrays (a dict of numeric ndarrays) and JSON parameters
        (a dict, usually :func:`~lfdtext.persistence.json_safe_params` of
        ``get_params()`` plus what the arrays' shapes imply);
    ``_from_state(cls, state) -> model`` (classmethod)
        the model rebuilt from a :class:`~lfdtext.persistence.SavedState`,
        taking every array through its checks (finite, shapes consistent with
        each other and with the parameters, weights non-negative summing to 1,
        widths positive, covariances symmetric positive definite) and raising
        ValueError on the first problem.

    ``save`` writes the file atomically; ``load`` checks the header, the kind
    (``_file_kind``, default the class name), every array, and that the file
    holds no array the model did not take. Every problem is one ValueError
    ``"path: '<file>': <problem>"``.
    """

    #: fitted attribute whose presence ``save`` requires
    _fitted_attribute: str = ""

    @classmethod
    def _file_kind(cls) -> str:
        return cls.__name__

    def _state(self, *args: Any, **options: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        raise NotImplementedError(f"{type(self).__name__} does not declare its saved state")

    @classmethod
    def _from_state(cls, state: SavedState) -> Any:
        raise NotImplementedError(f"{cls.__name__} does not declare how to rebuild itself")

    def save(self, path: str | os.PathLike, *args: Any, **options: Any) -> Path:
        """Write the fitted model to ``path`` (``.npz`` appended if missing), atomically.

        The file is written to a temporary file in the same folder, fsynced
        and renamed over ``path``, so an existing model is replaced only by a
        complete one. An open binary file (e.g. ``io.BytesIO``) is written
        directly. The model itself is not changed. ``options`` are passed to
        ``_state`` (e.g. a stroke library's ``metadata``).

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        NotFittedError
            If the model is not fitted.
        ValueError
            If ``path`` is a folder or its folder does not exist.
        """
        if self._fitted_attribute:
            check_is_fitted(self, self._fitted_attribute)
        arrays, params = self._state(*args, **options)
        return save_model(path, self._file_kind(), arrays, params)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Any:
        """Read a model written by :meth:`save` (``path`` as given to ``save``).

        Raises
        ------
        ValueError
            ``"path: '<file>': <problem>"``: the file is missing, a folder,
            truncated or damaged, declares arrays larger than the limits of
            :mod:`lfdtext.persistence`, is not an lfdtext model or holds
            another kind, has missing or unexpected arrays, arrays that ``fit``
            could not have produced (NaN, huge values, negative or
            unnormalised weights, non-positive widths, covariances that are not
            symmetric positive definite, inconsistent shapes), or parameters
            that disagree with the arrays.
        """
        arrays, params = load_model(path, cls._file_kind())
        where = f"path: {describe_path(load_path(path))!r}"
        try:
            state = SavedState(arrays, params)
            model = cls._from_state(state)
            state.finish()
        except _DAMAGE as exc:
            text = str(exc) if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}"
            raise ValueError(f"{where}: {text}") from None
        return model


def r2_score(y_true: Any, y_pred: Any) -> float:
    """Coefficient of determination, averaged uniformly over output columns.

    ``R^2 = 1 - sum (y - y_hat)^2 / sum (y - mean(y))^2`` per column; a
    constant column scores 1 if it is predicted exactly and 0 otherwise (the
    convention of scikit-learn's ``r2_score``).

    Parameters
    ----------
    y_true : array_like of shape (N,) or (N, D)
    y_pred : array_like of the same number of values

    Returns
    -------
    float
    """
    Y = check_array(y_true, "y_true", ndim=(1, 2))
    Y = Y.reshape(Y.shape[0], -1)
    P = check_array(y_pred, "y_pred", ndim=(1, 2))
    if P.size != Y.size:
        raise ValueError(f"y_pred must have as many values as y_true ({Y.shape}), "
                         f"got shape {P.shape}")
    P = P.reshape(Y.shape)
    resid = np.sum((Y - P) ** 2, axis=0)
    total = np.sum((Y - Y.mean(axis=0)) ** 2, axis=0)
    r2 = np.where(total > 0.0, 1.0 - resid / np.where(total > 0.0, total, 1.0),
                  np.where(resid == 0.0, 1.0, 0.0))
    return float(np.mean(r2))


class RegressorMixin:
    """Marks a regressor; provides ``score`` as :func:`r2_score` of ``predict``.

    Put it before :class:`BaseEstimator` in the bases.
    """

    _estimator_type: str | None = "regressor"

    if TYPE_CHECKING:
        def predict(self, X: Any) -> Any: ...

    def score(self, X: Any, y: Any) -> float:
        """Coefficient of determination ``R^2`` of :meth:`predict` on ``(X, y)``.

        Averaged uniformly over output columns (see :func:`r2_score`).

        Parameters
        ----------
        X : array_like of shape (N, D_in)
        y : array_like of shape (N,) or (N, D_out)

        Returns
        -------
        float
        """
        yt = check_array(y, "y", ndim=(1, 2))
        pred = np.asarray(self.predict(X))
        check_consistent_rows(X=pred, y=yt)
        return r2_score(yt, pred)


class DensityMixin:
    """Marks a density estimator (``score`` is a mean log-likelihood).

    Put it before :class:`BaseEstimator` in the bases.
    """

    _estimator_type: str | None = "DensityEstimator"


def check_is_fitted(estimator: Any, attribute: str) -> None:
    """Raise :class:`NotFittedError` unless ``estimator`` has ``attribute``."""
    if not hasattr(estimator, attribute):
        raise NotFittedError(
            f"this {type(estimator).__name__} is not fitted yet; call fit (or from_parameters) first"
        )


def check_n_features(estimator: Any, X: np.ndarray, name: str = "X") -> None:
    """Raise ValueError unless the 2-D ``X`` has ``estimator.n_features_in_`` columns.

    The message states both counts in the words scikit-learn's tooling
    looks for.
    """
    expected = estimator.n_features_in_
    if X.shape[1] != expected:
        raise ValueError(
            f"{name} has {X.shape[1]} features, but {type(estimator).__name__} is expecting "
            f"{expected} features as input ({name} must have {expected} column(s), "
            f"got shape {X.shape})"
        )


def check_has_features(X: np.ndarray, name: str = "X") -> None:
    """Raise ValueError if the 2-D ``X`` has no column."""
    if X.shape[1] == 0:
        raise ValueError(f"{name} must have at least one column: 0 feature(s) "
                         f"(shape={X.shape}) while a minimum of 1 is required.")


def check_target_given(y: Any, name: str, estimator: Any) -> None:
    """Raise ValueError if a supervised ``fit`` received no target (``y is None``)."""
    if y is None:
        raise ValueError(
            f"{name} is None: {type(estimator).__name__} requires y to be passed, "
            "but the target y is None"
        )
