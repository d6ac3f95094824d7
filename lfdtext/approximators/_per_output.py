"""One approximator per output column, behind the parameter-vector interface."""
from __future__ import annotations

import copy
from typing import Any

import numpy as np

from lfdtext.approximators._base import MixtureOfLinearModels, split_parameter_vectors
from lfdtext.base import BaseEstimator, RegressorMixin, SaveLoadMixin, check_is_fitted
from lfdtext.persistence import SavedState, json_safe_params

__all__ = ["PerOutput"]


class PerOutput(SaveLoadMixin, RegressorMixin, BaseEstimator):
    """Fits a separate copy of ``estimator`` to each output column.

    This is how a DMP learns its forcing terms (one function approximator
    per dimension, as in Munzer, Stulp & Sigaud's experiments) and the only
    way to use :class:`LWPR` (one output) on several outputs. The parameter
    vector of the whole is the concatenation, output by output, of the
    copies' vectors for the same selector.

    Parameters
    ----------
    estimator : model of :mod:`lfdtext.approximators`, optional
        Unfitted template; it is not changed. ``None`` (default) stands for
        ``LWR()``: on the canonical case, time to position on the letters2d
        demonstrations of G, S and C (every 4th step, each demonstration
        held out in turn), one default model per coordinate gave held-out RMS
        errors of 0.0668, 0.0506 and 0.0598 with :class:`LWR`, against 0.0705,
        0.0538 and 0.0619 with :class:`RBFN`, 0.0670, 0.0521 and 0.0601 with
        :class:`IRFRLS` (unseeded; another run gave 0.0682 on G) and 0.0701,
        0.0534 and 0.0610 with
        :class:`GMRApproximator` (:class:`LWPR`, on the first 3 of G's 13
        folds only: 0.0837 against LWR's 0.0745, in 39 s against under 0.1 s),
        and LWR's fit is the fastest of them.

    Attributes
    ----------
    estimators_ : list
        One fitted copy per output column.
    n_features_in_, n_outputs_, output_1d_
    """

    _tag_overrides = {"target_tags.multi_output": True}

    def __init__(self, estimator: MixtureOfLinearModels | None = None) -> None:
        self.estimator = estimator

    def _template(self) -> MixtureOfLinearModels:
        """``estimator``, or ``LWR()`` for ``None``, checked."""
        if self.estimator is None:
            from lfdtext.approximators._lwr import LWR
            return LWR()
        if not isinstance(self.estimator, MixtureOfLinearModels):
            raise TypeError("estimator must be a model of lfdtext.approximators, got "
                            f"{type(self.estimator).__name__}")
        return self.estimator

    def fit(self, X: Any, y: Any) -> "PerOutput":
        """Fit one copy of ``estimator`` per column of ``y``; returns ``self``."""
        base = self._template()
        Xa, ya, out1d = MixtureOfLinearModels._check_training_data(X, y, self)
        self.estimators_ = [type(base)(**base.get_params()).fit(Xa, ya[:, k])
                            for k in range(ya.shape[1])]
        self.n_features_in_ = Xa.shape[1]
        self.n_outputs_ = ya.shape[1]
        self.output_1d_ = out1d
        return self

    def predict(self, X: Any) -> np.ndarray:
        """Predictions, shape (N, n_outputs) (or (N,) if ``y`` was 1-D)."""
        check_is_fitted(self, "estimators_")
        out = np.column_stack([m.predict(X) for m in self.estimators_])
        return out[:, 0] if self.output_1d_ else out

    @property
    def selectable(self) -> tuple[str, ...]:
        """The blocks a selector may name (those of ``estimator``)."""
        return tuple(self._template()._blocks)

    def parameter_vector_size(self, selector: Any) -> int:
        """Length of :meth:`parameter_vector` for ``selector``."""
        check_is_fitted(self, "estimators_")
        return int(sum(m.parameter_vector_size(selector) for m in self.estimators_))

    def parameter_vector(self, selector: Any) -> np.ndarray:
        """The copies' vectors for ``selector``, output by output, as one vector."""
        check_is_fitted(self, "estimators_")
        return np.concatenate([m.parameter_vector(selector) for m in self.estimators_])

    def model_parameters(self) -> list[dict[str, Any]]:
        """The Table-1 view of each copy, output by output."""
        check_is_fitted(self, "estimators_")
        return [m.model_parameters() for m in self.estimators_]

    def _split(self, thetas: Any, selector: Any, name: str) -> tuple[list[np.ndarray], bool]:
        check_is_fitted(self, "estimators_")
        return split_parameter_vectors(self.estimators_, thetas, selector, name, "output")

    def with_parameter_vector(self, theta: Any, selector: Any) -> "PerOutput":
        """A new model with the selected blocks from ``theta``; ``self`` is unchanged."""
        if np.ndim(theta) != 1:
            raise ValueError(f"theta must be 1-D, got shape {np.shape(theta)}")
        parts, _ = self._split(theta, selector, "theta")
        new = copy.copy(self)
        new.estimators_ = [m.with_parameter_vector(p[0], selector)
                           for m, p in zip(self.estimators_, parts)]
        return new

    def predict_batch(self, X: Any, thetas: Any, selector: Any) -> np.ndarray:
        """Predictions for many parameter vectors: (S, N, n_outputs), or (N, n_outputs)."""
        parts, single = self._split(thetas, selector, "thetas")
        out = np.concatenate([m.predict_batch(X, p, selector)
                              for m, p in zip(self.estimators_, parts)], axis=2)
        return out[0] if single else out

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "estimators_"

    @staticmethod
    def _kinds() -> dict[str, type[MixtureOfLinearModels]]:
        """The approximator classes a saved PerOutput may hold, by name."""
        from lfdtext.approximators._gmr import GMRApproximator
        from lfdtext.approximators._lwpr import LWPR
        from lfdtext.approximators._lwr import LWR
        from lfdtext.approximators._rbfn import RBFN
        from lfdtext.approximators._rff import IRFRLS
        return {c.__name__: c for c in (GMRApproximator, IRFRLS, LWPR, LWR, RBFN)}

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays: dict[str, np.ndarray] = {}
        metas = []
        for k, m in enumerate(self.estimators_):
            a, meta = m._state()
            arrays.update({f"out{k}.{name}": v for name, v in a.items()})
            metas.append(meta)
        template = self._template()
        params = {"estimator_kind": type(template).__name__,
                  "estimator": json_safe_params(template.get_params()),
                  "n_features": self.n_features_in_, "n_outputs": self.n_outputs_,
                  "output_1d": self.output_1d_, "outputs": metas}
        return arrays, params

    @classmethod
    def _from_state(cls, state: SavedState) -> "PerOutput":
        """One saved approximator per output (each checked by its own
        ``_from_state``), of the template's kind, one input and output count."""
        p = state.params
        kinds = cls._kinds()
        kind = p.get("estimator_kind")
        if kind not in kinds:
            raise ValueError(f"estimator_kind must be one of {sorted(kinds)}, got {kind!r}")
        template = state.build(kinds[kind], p.get("estimator"))
        metas, n_f, n_o = p.get("outputs"), p.get("n_features"), p.get("n_outputs")
        if not isinstance(metas, list) or not metas or n_o != len(metas):
            raise ValueError(f"n_outputs={n_o!r} must be the number of saved outputs")
        out1 = p.get("output_1d")
        if not isinstance(out1, bool) or (out1 and n_o != 1):
            raise ValueError(f"output_1d must be a boolean, true only for one output, got {out1!r}")
        models = [kinds[kind]._from_state(state.sub(f"out{k}.", meta))
                  for k, meta in enumerate(metas)]
        if any(m.n_features_in_ != n_f or m.n_outputs_ != 1 for m in models):
            raise ValueError(f"every saved output must take n_features={n_f!r} inputs and give "
                             "one output")
        model = cls(template)
        model.estimators_, model.n_features_in_ = models, n_f
        model.n_outputs_, model.output_1d_ = n_o, out1
        return model
