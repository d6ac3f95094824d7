"""The shared representation: a feature-weighted mixture of linear models.

Every approximator of this subpackage, once fitted, predicts with

.. math::

    \\hat y(x) = \\sum_{e=1}^{E} a_e(x)\\,\\bigl(b_e + A_e (x - c_e)\\bigr),

where the activations ``a_e`` are one of ([1]_, Table 1):

* normalised Gaussians ``a_e = p_e g_e(x) / sum_k p_k g_k(x)`` (LWR, LWPR,
  GMR), with ``g_e(x) = exp(-1/2 (x - c_e)^T Sigma_e^{-1} (x - c_e))``; for
  GMR the Gaussian's normaliser ``|2 pi Sigma_e|^{-1/2}`` is included so that
  ``a_e`` are the input responsibilities of [1]_, Eq. 18;
* plain Gaussians ``a_e = g_e(x)`` (RBFN, [1]_, Eq. 12);
* cosines ``a_e = cos(omega_e^T x + phi_e)`` (iRFRLS, [1]_, Eq. 13).

``b_e`` is the *offset*, the value of the local line at the centre of its
basis function (not at the origin, as [1]_, Sec. 5 specifies), ``A_e`` the
*slope*, ``c_e`` the *position* and ``Sigma_e = L_e L_e^T`` the *shape*,
stored as its lower Cholesky factor ``L_e`` (the *widths*; in one input
dimension, the standard deviation). ``p_e`` is the *prior* (GMR's mixture
weight, 1 elsewhere). For cosine features the position is the phase
``phi_e`` and the shape the frequency vector ``omega_e`` ([1]_, Sec. 5).

Widths and priors enter the prediction through ``L L^T`` and ``|p|``, so that
every real parameter vector is a valid model: a policy search can perturb
them freely.

References
----------
.. [1] Munzer, T., Stulp, F. and Sigaud, O. (2014). Non-linear regression
   algorithms for motor skill acquisition: a comparison. *JFPDA*.
"""
from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING, Any, Iterable, Self

import numpy as np

from lfdtext.base import (BaseEstimator, RegressorMixin, SaveLoadMixin, check_has_features,
                          check_is_fitted, check_n_features, check_target_given)
from lfdtext.persistence import SavedState, check_values, check_weights, json_safe_params
from lfdtext.validation import (check_array, check_consistent_rows, check_finite_result,
                                check_float, check_int, check_magnitude)

__all__ = ["SELECTORS", "MixtureOfLinearModels", "normalize_selector"]

#: The parameter blocks of the unified representation, in the order in which
#: they are concatenated into a parameter vector ([1]_, Table 2).
SELECTORS = ("offsets", "slopes", "positions", "shapes", "priors")
_ALIASES = {"centers": "positions", "centres": "positions", "phases": "positions",
            "widths": "shapes", "frequencies": "shapes"}
_LOG_2PI = math.log(2.0 * math.pi)
_MAX_GRID = 20000   # largest grid of fixed basis functions (LWR, RBFN)
_AUTO_PER_DIM = 10  # n_basis="auto": basis functions per input dimension ...
_AUTO_GRID = 1024   # ... while the grid stays within this many functions


def normalize_selector(selector: Any, allowed: Iterable[str] = SELECTORS) -> tuple[str, ...]:
    """Canonical tuple of block names for a selector, in the fixed order of :data:`SELECTORS`.

    Parameters
    ----------
    selector : str or iterable of str
        Any non-empty subset of ``{"offsets", "slopes", "positions",
        "shapes", "priors"}``; ``"centers"``/``"phases"`` are accepted for
        ``"positions"`` and ``"widths"``/``"frequencies"`` for ``"shapes"``.
        The order given does not matter: blocks are always concatenated in
        the order of :data:`SELECTORS`.
    allowed : iterable of str
        The canonical blocks the model has.

    Raises
    ------
    ValueError
        For an empty selector, an unknown or repeated name, or a block the
        model does not have.
    TypeError
        If ``selector`` is not a string or an iterable of strings.
    """
    names = [selector] if isinstance(selector, str) else selector
    try:
        names = list(names)
    except TypeError:
        raise TypeError("selector must be a string or an iterable of strings, got "
                        f"{type(selector).__name__}") from None
    if not names:
        raise ValueError("selector must name at least one parameter block")
    allowed = tuple(allowed)
    seen: list[str] = []
    for name in names:
        if not isinstance(name, str):
            raise TypeError(f"selector entries must be strings, got {type(name).__name__}")
        canon = _ALIASES.get(name, name)
        if canon not in SELECTORS:
            raise ValueError(f"selector: unknown parameter block {name!r}; known blocks: "
                             f"{list(SELECTORS) + sorted(_ALIASES)}")
        if canon in seen:
            raise ValueError(f"selector names the block {canon!r} twice ({names})")
        if canon not in allowed:
            raise ValueError(f"selector: this model has no {canon!r} block; it has {list(allowed)}")
        seen.append(canon)
    return tuple(s for s in SELECTORS if s in seen)


def _far_limit(logits: np.ndarray, lost: np.ndarray, X: np.ndarray,
               p: dict[str, np.ndarray]) -> np.ndarray:
    """Log-activations of the points whose activations all underflow, at their limit.

    Far outside the data the gaps between the quadratic forms
    ``||L_e^{-1}(x - c_e)||^2`` grow without bound, so the normalised
    activations tend to one-hot at the basis function of the smallest form
    (among those of nonzero prior). The forms are compared on the problem
    scaled by a power of two per point, which is exact and cannot overflow.

    Parameters
    ----------
    logits : ndarray of shape (S, E, N)
    lost : ndarray of bool, shape (S, 1, N)
        Where every log-activation of a point is ``-inf`` (or NaN).
    X, p : as for :func:`evaluate_mixture` (Gaussian bases).
    """
    cols = np.flatnonzero(np.any(lost, axis=(0, 1)))
    pos, L = p["positions"], p["shapes"]
    top = np.maximum(np.abs(X[cols]).max(axis=1), np.abs(pos).max(initial=1.0))
    e = np.where(top > 1.0, np.frexp(top)[1], 0)                        # (n,)
    diff = (np.ldexp(X[cols], -e[:, None])[None, None]
            - np.ldexp(pos[:, :, None, :], -e[None, None, :, None]))    # (S', E, n, d)
    z = np.linalg.solve(L[:, :, None], diff[..., None])[..., 0]
    q = np.sum(z * z, axis=-1)                                          # (S', E, n)
    q[~np.isfinite(q)] = np.inf
    q = np.where((p["priors"] == 0.0)[:, :, None], np.inf, q)
    hot = np.full(q.shape, -np.inf)
    idx = np.argmin(q, axis=1)                                           # (S', n)
    np.put_along_axis(hot, idx[:, None, :], 0.0, axis=1)
    out = np.array(logits, copy=True)
    out[:, :, cols] = np.where(lost[:, :, cols], hot, logits[:, :, cols])
    return out


def evaluate_mixture(X: np.ndarray, p: dict[str, np.ndarray], basis: str, normalized: bool,
                     density: bool, constant: bool = False) -> np.ndarray:
    """Predictions of S models at once.

    Parameters
    ----------
    X : ndarray of shape (N, d)
    p : dict of arrays with a leading batch axis S: ``offsets`` (S, E, o),
        ``slopes`` (S, E, o, d), ``positions`` (S, E, d) or (S, E) for cosines,
        ``shapes`` (S, E, d, d) lower factors or (S, E, d) frequencies,
        ``priors`` (S, E).
    constant : bool
        The local models are constants (no slopes), as for RBFN.

    Returns
    -------
    ndarray of shape (S, N, o)
    """
    # Blocks that are the same for every batch member (broadcast, stride 0)
    # are evaluated once: with only offsets and slopes batched, the
    # activations are shared by all S models.
    p = dict(p)
    for key in ("positions", "shapes", "priors"):
        a = p[key]
        if a.shape[0] > 1 and a.strides[0] == 0:
            p[key] = a[:1]
    if basis == "cosine":
        act = np.cos(np.matmul(p["shapes"], X.T) + p["positions"][:, :, None])
        return np.matmul(np.swapaxes(act, 1, 2), p["offsets"])
    d = X.shape[1]
    if d == 1:
        diff = X[None, None, :, 0] - p["positions"][:, :, 0, None]       # (S, E, N)
        L = p["shapes"][:, :, 0, 0]
        logits = diff * (1.0 / L)[:, :, None]
        with np.errstate(over="ignore"):   # far points: +inf, handled by _far_limit
            logits *= logits
        logdet = np.log(np.abs(L)) if density else None
    else:
        diff = X[None, None, :, :] - p["positions"][:, :, None, :]      # (S, E, N, d)
        Linv = np.linalg.inv(p["shapes"])
        z = np.einsum("seij,senj->seni", Linv, diff)
        with np.errstate(over="ignore"):   # far points: +inf, handled by _far_limit
            logits = np.sum(z * z, axis=-1)
        logdet = (np.sum(np.log(np.abs(np.diagonal(p["shapes"], axis1=2, axis2=3))), axis=-1)
                  if density else None)
    logits *= -0.5                                                          # (S, E, N)
    if density:
        logits = logits - (logdet + 0.5 * d * _LOG_2PI)[:, :, None]   # may grow to S
    priors = p["priors"]
    if not np.all(priors == 1.0):
        with np.errstate(divide="ignore"):                              # a zero prior: -inf
            logits = logits + np.log(np.abs(priors))[:, :, None]        # may grow to S
    if normalized:
        top = logits.max(axis=1, keepdims=True)                        # (S, 1, N)
        lost = ~np.isfinite(top)
        if np.any(lost):   # every activation underflows: points far outside the data
            logits = _far_limit(logits, lost, X, p)
            top = np.where(lost, 0.0, top)
        logits -= top
    act = np.exp(logits, out=logits)
    if normalized:
        act /= act.sum(axis=1, keepdims=True)
    out = np.matmul(np.swapaxes(act, 1, 2), p["offsets"])                  # (S, N, o)
    if constant:
        return out
    if d == 1:
        # sum_e a_en (x_n - c_e) A_e
        act = act * diff
        return out + np.matmul(np.swapaxes(act, 1, 2), p["slopes"][..., 0])
    S = out.shape[0]
    act = np.broadcast_to(act, (S,) + act.shape[1:])
    diff = np.broadcast_to(diff, (S,) + diff.shape[1:])
    return out + np.einsum("sen,seod,send->sno", act, p["slopes"], diff)


class MixtureOfLinearModels(SaveLoadMixin, RegressorMixin, BaseEstimator):
    """Base class of the approximators: the unified representation of [1]_, Table 1.

    Subclasses implement ``fit`` (setting the representation with
    :meth:`_set_representation`) and declare ``_basis`` (``"gaussian"`` or
    ``"cosine"``), ``_normalized``, ``_density`` (Gaussian normaliser in the
    activation, GMR), ``_full_shapes`` (whether the parameter vector holds
    the whole lower triangle of each width factor or only its diagonal) and
    ``_blocks`` (the selectable parameter blocks, [1]_, Table 2).

    Attributes
    ----------
    n_features_in_ : int
    n_outputs_ : int
    output_1d_ : bool
        ``y`` was 1-D at fit time; predictions are then 1-D.
    n_basis_ : int
        ``E``, the number of basis functions (local models).

    Notes
    -----
    Implements Eqs. (14) and (19) and Table 1 of Munzer, Stulp & Sigaud (2014); book:
    chapter :doc:`One family of function approximators </notebooks/approximators>`, eq.
    :math:numref:`eq-fa-unified`.

    References
    ----------
    .. [1] Munzer, T., Stulp, F. and Sigaud, O. (2014). Non-linear regression
       algorithms for motor skill acquisition: a comparison. *JFPDA*.
    """

    _basis = "gaussian"
    _normalized = True
    _density = False
    _blocks: tuple[str, ...] = ("offsets", "slopes", "positions", "shapes")
    _tag_overrides = {"target_tags.multi_output": True}

    @property
    def _full_shapes(self) -> bool:   # a subclass adapting whole shape factors says so
        return False

    if TYPE_CHECKING:   # every subclass defines it
        def fit(self, X: Any, y: Any) -> Self: ...

    # names of fitted attributes that describe an incremental learner's state
    # and stop matching once the parameters are replaced
    _state_attributes: tuple[str, ...] = ()

    # ------------------------------------------------------------ input checks
    @staticmethod
    def _check_training_data(X: Any, y: Any, estimator: Any) -> tuple[np.ndarray, np.ndarray, bool]:
        check_target_given(y, "y", estimator)
        Xa = check_array(X, "X", ndim=(1, 2))
        ya = check_array(y, "y", ndim=(1, 2))
        output_1d = ya.ndim == 1
        Xa = Xa[:, None] if Xa.ndim == 1 else Xa
        ya = ya[:, None] if ya.ndim == 1 else ya
        check_has_features(Xa, "X")
        check_has_features(ya, "y")
        check_consistent_rows(X=Xa, y=ya)
        check_magnitude(Xa, "X")
        check_magnitude(ya, "y")
        return Xa, ya, bool(output_1d)

    def _check_X(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "n_basis_")
        Xa = check_array(X, "X", ndim=(1, 2))
        if Xa.ndim == 1:
            if self.n_features_in_ != 1:
                raise ValueError(f"X must be 2-D with {self.n_features_in_} columns (a 1-D X is "
                                 "accepted for one input dimension only). Reshape your data "
                                 "with X.reshape(1, -1) for a single point")
            Xa = Xa[:, None]
        check_n_features(self, Xa)
        return Xa

    # ------------------------------------------------------------ representation
    def _set_representation(self, *, offsets: np.ndarray, slopes: np.ndarray | None = None,
                            positions: np.ndarray, shapes: np.ndarray,
                            priors: np.ndarray | None = None, n_features: int, n_outputs: int,
                            output_1d: bool) -> None:
        E = offsets.shape[0]
        self.offsets_ = np.ascontiguousarray(offsets, dtype=float).reshape(E, n_outputs)
        self.slopes_ = (np.zeros((E, n_outputs, n_features)) if slopes is None
                        else np.ascontiguousarray(slopes, dtype=float))
        if self._basis == "cosine":
            self.phases_ = np.ascontiguousarray(positions, dtype=float).reshape(E)
            self.frequencies_ = np.ascontiguousarray(shapes, dtype=float).reshape(E, n_features)
        else:
            self.centers_ = np.ascontiguousarray(positions, dtype=float).reshape(E, n_features)
            self.widths_ = np.ascontiguousarray(shapes, dtype=float).reshape(
                E, n_features, n_features)
        self.priors_ = np.ones(E) if priors is None else np.ascontiguousarray(priors, dtype=float)
        self.n_basis_ = int(E)
        self.n_features_in_ = int(n_features)
        self.n_outputs_ = int(n_outputs)
        self.output_1d_ = bool(output_1d)

    def _arrays(self) -> dict[str, np.ndarray]:
        """The five blocks in their natural shapes (no batch axis)."""
        pos: np.ndarray
        shp: np.ndarray
        if self._basis == "cosine":
            pos, shp = self.phases_, self.frequencies_
        else:
            pos, shp = self.centers_, self.widths_
        return {"offsets": self.offsets_, "slopes": self.slopes_, "positions": pos,
                "shapes": shp, "priors": self.priors_}

    def model_parameters(self) -> dict[str, Any]:
        """The Table-1 view of the fitted model (Munzer et al. 2014, Table 1), as copies.

        Returns
        -------
        dict
            ``basis`` (``"normalized_gaussian"``, ``"gaussian"`` or
            ``"cosine"``), ``offsets`` (E, d_out), ``slopes`` (E, d_out, d_in),
            ``priors`` (E,), and for Gaussian bases ``centers`` (E, d_in) and
            ``widths`` (E, d_in, d_in) (lower Cholesky factors of the basis
            covariances), for cosine features ``phases`` (E,) and
            ``frequencies`` (E, d_in).
        """
        check_is_fitted(self, "n_basis_")
        out: dict[str, Any] = {}
        if self._basis == "cosine":
            out["basis"] = "cosine"
            out["phases"] = self.phases_.copy()
            out["frequencies"] = self.frequencies_.copy()
        else:
            out["basis"] = "normalized_gaussian" if self._normalized else "gaussian"
            out["centers"] = self.centers_.copy()
            out["widths"] = self.widths_.copy()
        out["offsets"] = self.offsets_.copy()
        out["slopes"] = self.slopes_.copy()
        out["priors"] = self.priors_.copy()
        return out

    @property
    def selectable(self) -> tuple[str, ...]:
        """The parameter blocks a selector may name for this model (Munzer et al. 2014, Table 2)."""
        return tuple(self._blocks)

    def _block_to_flat(self, name: str, a: np.ndarray) -> np.ndarray:
        """Block ``name`` (possibly with leading batch axes) to its flat vector part."""
        E = self.n_basis_
        lead = a.shape[: a.ndim - self._arrays()[name].ndim]
        if name == "shapes" and self._basis == "gaussian":
            d = self.n_features_in_
            if self._full_shapes:
                i, j = np.tril_indices(d)
                a = a[..., i, j]
            else:
                a = np.diagonal(a, axis1=-2, axis2=-1)
            return a.reshape(*lead, E * a.shape[-1])
        return a.reshape(*lead, -1)

    def _block_size(self, name: str) -> int:
        if name == "shapes" and self._basis == "gaussian":
            d = self.n_features_in_
            return self.n_basis_ * (d * (d + 1) // 2 if self._full_shapes else d)
        return int(self._arrays()[name].size)

    def parameter_vector_size(self, selector: Any) -> int:
        """Length of the parameter vector for ``selector``."""
        check_is_fitted(self, "n_basis_")
        return int(sum(self._block_size(s) for s in normalize_selector(selector, self._blocks)))

    def parameter_vector(self, selector: Any) -> np.ndarray:
        """The selected blocks as one flat vector.

        Blocks are concatenated in the fixed order ``offsets, slopes,
        positions, shapes, priors``, each flattened in C order: offsets
        ``(E, d_out)``, slopes ``(E, d_out, d_in)``, positions ``(E, d_in)``
        (phases ``(E,)``), shapes as the diagonal of each width factor
        ``(E, d_in)`` or, for models with full shapes (GMR, LWPR with
        ``diag_only=False``), its lower triangle in ``numpy.tril_indices``
        order (frequencies ``(E, d_in)``), priors ``(E,)``.

        Parameters
        ----------
        selector : str or iterable of str
            See :func:`normalize_selector`.

        Returns
        -------
        ndarray of shape (P,)
        """
        check_is_fitted(self, "n_basis_")
        names = normalize_selector(selector, self._blocks)
        arrays = self._arrays()
        return np.concatenate([self._block_to_flat(n, arrays[n]) for n in names])

    def _unflatten(self, thetas: np.ndarray, names: tuple[str, ...]) -> dict[str, np.ndarray]:
        """Batched blocks (S, ...) for thetas of shape (S, P); others broadcast."""
        S = thetas.shape[0]
        E, d = self.n_basis_, self.n_features_in_
        base = self._arrays()
        out = {k: np.broadcast_to(v, (S,) + v.shape) for k, v in base.items()}
        pos = 0
        for name in names:
            size = self._block_size(name)
            chunk = thetas[:, pos:pos + size]
            pos += size
            if name == "shapes" and self._basis == "gaussian":
                full = np.zeros((S, E, d, d))
                if self._full_shapes:
                    i, j = np.tril_indices(d)
                    full[:, :, i, j] = chunk.reshape(S, E, -1)
                else:
                    k = np.arange(d)
                    full[:, :, k, k] = chunk.reshape(S, E, d)
                    # off-diagonal entries (none for diagonal models) stay as fitted
                out[name] = full
            else:
                out[name] = chunk.reshape((S,) + base[name].shape)
        return out

    def _check_thetas(self, thetas: Any, selector: Any, name: str
                      ) -> tuple[np.ndarray, tuple[str, ...], bool]:
        check_is_fitted(self, "n_basis_")
        names = normalize_selector(selector, self._blocks)
        P = int(sum(self._block_size(s) for s in names))
        th = check_array(thetas, name, ndim=(1, 2))
        single = th.ndim == 1
        th = th[None, :] if single else th
        if th.shape[1] != P:
            raise ValueError(f"{name} must have {P} entries per vector for selector "
                             f"{list(names)}, got shape {np.shape(thetas)}")
        return th, names, single

    def with_parameter_vector(self, theta: Any, selector: Any) -> "MixtureOfLinearModels":
        """A new model whose selected blocks are taken from ``theta``; ``self`` is unchanged.

        The new model predicts with the new parameters; the state of an
        incremental learner (``partial_fit``) no longer matches them and is
        dropped, so the copy can predict, be saved and give vectors, but must
        be refitted before ``partial_fit``.

        Parameters
        ----------
        theta : array_like of shape (P,)
            As returned by :meth:`parameter_vector` for the same selector.
        selector : str or iterable of str

        Returns
        -------
        MixtureOfLinearModels
        """
        th, names, _ = self._check_thetas(theta, selector, "theta")
        blocks = self._unflatten(th, names)
        new = copy.deepcopy(self)
        for attr in self._state_attributes:
            if hasattr(new, attr):
                delattr(new, attr)
        new._set_representation(
            offsets=blocks["offsets"][0].copy(), slopes=blocks["slopes"][0].copy(),
            positions=blocks["positions"][0].copy(), shapes=blocks["shapes"][0].copy(),
            priors=blocks["priors"][0].copy(), n_features=self.n_features_in_,
            n_outputs=self.n_outputs_, output_1d=self.output_1d_)
        return new

    # ------------------------------------------------------------ prediction
    def _evaluate(self, Xa: np.ndarray, blocks: dict[str, np.ndarray]) -> np.ndarray:
        return evaluate_mixture(Xa, blocks, self._basis, self._normalized, self._density,
                                constant="slopes" not in self._blocks)

    def predict(self, X: Any) -> np.ndarray:
        """Predictions of the mixture of linear models.

        Parameters
        ----------
        X : array_like of shape (N, d_in), or (N,) for one input dimension

        Returns
        -------
        ndarray of shape (N, d_out), or (N,) if ``y`` was 1-D at fit time
        """
        Xa = self._check_X(X)
        blocks = {k: v[None] for k, v in self._arrays().items()}
        out = self._evaluate(Xa, blocks)[0]
        check_finite_result(out, "X", Xa)
        return out[:, 0] if self.output_1d_ else out

    def predict_batch(self, X: Any, thetas: Any, selector: Any) -> np.ndarray:
        """Predictions for many parameter vectors at once (one vectorised evaluation).

        Equivalent to ``np.stack([self.with_parameter_vector(t, selector).predict(X)
        for t in thetas])`` but without copying the model.

        Parameters
        ----------
        X : array_like of shape (N, d_in), or (N,) for one input dimension
        thetas : array_like of shape (S, P), or (P,)
        selector : str or iterable of str

        Returns
        -------
        ndarray of shape (S, N, d_out) — always with the output axis, even if
        ``y`` was 1-D at fit time — or (N, d_out) for a single ``(P,)`` theta.
        """
        Xa = self._check_X(X)
        th, names, single = self._check_thetas(thetas, selector, "thetas")
        out = self._evaluate(Xa, self._unflatten(th, names))
        check_finite_result(out, "X (or thetas)", Xa)
        return out[0] if single else out

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "n_basis_"
    #: parameter that must equal the number of basis functions ``E`` of a saved
    #: model (``None``: ``n_basis`` per input column, if the class has it)
    _size_param: str | None = None

    def _extra_arrays(self) -> dict[str, np.ndarray]:
        """Arrays of a subclass's own state to save beside the representation."""
        return {}

    def _load_extra(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`_extra_arrays` saved (checked finite and bounded)."""

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {f"param_{k}": np.asarray(v) for k, v in self._arrays().items()}
        arrays.update({f"state_{k}": v for k, v in self._extra_arrays().items()})
        meta = {"params": json_safe_params(self.get_params()),
                "n_features": self.n_features_in_, "n_outputs": self.n_outputs_,
                "output_1d": self.output_1d_}
        return arrays, meta

    @classmethod
    def _expected_basis(cls, params: dict[str, Any], d: int) -> Any:
        """The number of basis functions the parameters imply (``None`` if free)."""
        if cls._size_param is not None:
            return params.get(cls._size_param)
        n = params.get("n_basis")
        if isinstance(n, int) and not isinstance(n, bool):
            return n ** d
        if isinstance(n, list) and len(n) == d and all(isinstance(v, int) for v in n):
            return int(np.prod(n))
        return None

    @classmethod
    def _from_state(cls, state: SavedState) -> "MixtureOfLinearModels":
        """Rebuild from the saved blocks, checked as ``fit`` makes them: finite,
        shapes (E, d_out), (E, d_out, d_in), ...; priors >= 0 (summing to 1 for
        GMR); Gaussian widths lower-triangular with a positive diagonal; E as
        the parameters imply."""
        meta = state.params
        model = state.build(cls, meta.get("params"))
        dims: list[Any] = [meta.get(k) for k in ("n_features", "n_outputs")]
        if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in dims):
            raise ValueError(f"n_features and n_outputs must be positive integers, got {dims}")
        n_f, n_o = dims
        out1 = meta.get("output_1d")
        if not isinstance(out1, bool) or (out1 and n_o != 1):
            raise ValueError(f"output_1d must be a boolean, true only for one output, got {out1!r}")
        off = state.array("param_offsets", (None, n_o))
        E = off.shape[0]
        expected = cls._expected_basis(meta["params"], n_f)
        if expected is not None and expected != E:
            raise ValueError(f"the parameters imply {expected} basis functions, but "
                             f"{E} are saved")
        cos = cls._basis == "cosine"
        blocks = {"offsets": off,
                  "slopes": state.array("param_slopes", (E, n_o, n_f)),
                  "positions": state.array("param_positions", (E,) if cos else (E, n_f)),
                  "shapes": state.array("param_shapes", (E, n_f) if cos else (E, n_f, n_f)),
                  "priors": state.array("param_priors", (E,))}
        _check_saved_blocks(blocks, cos, cls._density)
        model._set_representation(**blocks, n_features=n_f, n_outputs=n_o, output_1d=out1)
        extra = {n[6:]: state.raw(n) for n in state.names() if n.startswith("state_")}
        for name, a in extra.items():
            if a.dtype.kind == "f":
                check_values(a, "state_" + name)
        model._load_extra(extra)
        return model


def _check_saved_blocks(blocks: dict[str, np.ndarray], cosine: bool, density: bool) -> None:
    """Refuse saved priors and widths that no fit produces (see ``_from_state``)."""
    pri = blocks["priors"]
    if np.any(pri < 0.0) or not np.any(pri > 0.0):
        raise ValueError("param_priors must be non-negative and not all zero, got minimum "
                         f"{pri.min():g}")
    if density:
        check_weights(pri, "param_priors")
    if cosine:
        return
    W = blocks["shapes"]
    diag = np.diagonal(W, axis1=1, axis2=2)
    if np.any(diag <= 0.0):
        raise ValueError("param_shapes (widths) must have a positive diagonal, got minimum "
                         f"{diag.min():g}")
    if np.any(np.triu(W, 1) != 0.0):
        raise ValueError("param_shapes (widths) must be lower-triangular factors")


def grid_centers_widths(Xa: np.ndarray, n_basis: Any, intersection: float
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Centres on a regular grid over the range of ``Xa`` and their width factors.

    ``n_basis`` per input dimension (an int, or one int per column); the
    grid is their Cartesian product. Neighbouring Gaussians along a
    dimension cross at height ``intersection``: with spacing ``delta`` the
    standard deviation is ``delta / (2 sqrt(-2 ln intersection))``. One basis
    function along a dimension sits at the middle of the range and takes the
    whole range as its spacing.
    """
    d = Xa.shape[1]
    counts = np.broadcast_to(np.asarray(auto_n_basis(d) if _is_auto(n_basis) else n_basis), (d,))
    total = float(np.prod(counts.astype(float)))
    if total > _MAX_GRID:
        raise ValueError(f"n_basis={n_basis!r} over {d} input column(s) makes a grid of "
                         f"{total:.3g} basis functions (more than {_MAX_GRID}); give fewer "
                         "basis functions per column (or reduce the inputs: a grid grows "
                         "as n_basis ** n_features)")
    if Xa.shape[0] < 2:
        raise ValueError(f"X has n_samples = {Xa.shape[0]}: basis functions are spread over "
                         "the range of at least 2 samples")
    lo, hi = Xa.min(axis=0), Xa.max(axis=0)
    axes, sigmas = [], []
    for j in range(d):
        n = int(counts[j])
        span = hi[j] - lo[j]
        if span <= 0.0:
            raise ValueError(f"X: column {j} is constant ({lo[j]:g}); basis functions cannot "
                             "be spread over its range")
        if n == 1:
            axes.append(np.array([0.5 * (lo[j] + hi[j])]))
            delta = span
        else:
            axes.append(np.linspace(lo[j], hi[j], n))
            delta = span / (n - 1)
        sigmas.append(np.full(n, delta / (2.0 * math.sqrt(-2.0 * math.log(intersection)))))
    C = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    Sg = np.stack([g.ravel() for g in np.meshgrid(*sigmas, indexing="ij")], axis=1)
    E = C.shape[0]
    W = np.zeros((E, d, d))
    W[:, np.arange(d), np.arange(d)] = Sg
    return C, W


def _is_auto(value: Any) -> bool:
    return isinstance(value, str) and value == "auto"


def auto_n_basis(d: int) -> int:
    """Basis functions per input dimension for ``n_basis="auto"`` with ``d`` inputs.

    10 per dimension while the grid holds at most 1024 functions (``d <= 3``),
    then the largest count ``c >= 2`` with ``c**d <= 1024`` (5 for 4 inputs,
    4 for 5, 3 for 6, 2 for 7 to 10), and 2 beyond; a grid of more than
    20000 functions (``d >= 15``) is refused by :func:`grid_centers_widths`.
    """
    c = _AUTO_PER_DIM
    while c > 2 and c ** d > _AUTO_GRID:
        c -= 1
    return c


def check_n_basis(value: Any, name: str = "n_basis") -> Any:
    """``"auto"``, an int >= 1 or a sequence of them (one per input dimension)."""
    if _is_auto(value):
        return value
    if isinstance(value, (list, tuple, np.ndarray)):
        vals = list(np.asarray(value).ravel())
        if not vals:
            raise ValueError(f"{name} must not be empty")
        for v in vals:
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
                raise TypeError(f"{name} must hold integers, got {value!r}")
            check_int(int(v), name, minimum=1)
        return vals
    return check_int(value, name, minimum=1)


def check_grid_params(estimator: Any, d: int) -> tuple[float, float]:
    """Check ``n_basis``, ``intersection`` and ``regularization`` of a grid of bases.

    ``n_basis`` is checked by :func:`check_n_basis` and, given per column,
    must have one entry for each of the ``d`` input columns; ``intersection``
    must lie in (0, 1) and ``regularization`` be >= 0. Returns
    ``(intersection, regularization)`` as floats.
    """
    n = check_n_basis(estimator.n_basis)
    if isinstance(n, list) and len(n) != d:
        raise ValueError(f"n_basis has {len(n)} entries but X has {d} column(s)")
    h = check_float(estimator.intersection, "intersection", minimum=0.0, strict_minimum=True)
    if h >= 1.0:
        raise ValueError(f"intersection must be < 1, got {h}")
    lam = check_float(estimator.regularization, "regularization", minimum=0.0)
    return h, lam


def split_parameter_vectors(models: list, thetas: Any, selector: Any, name: str,
                            part: str) -> tuple[list[np.ndarray], bool]:
    """Split parameter vectors into the blocks of the ``models``, one after the other.

    ``thetas`` is one vector (P,) or a batch (S, P) with ``P`` the sum of
    ``m.parameter_vector_size(selector)`` over ``models`` (``part`` names what one
    model stands for in the error message, e.g. ``"output"``). Returns the
    (S, P_m) blocks and whether a single vector was given.
    """
    sizes = [m.parameter_vector_size(selector) for m in models]
    th = check_array(thetas, name, ndim=(1, 2))
    single = th.ndim == 1
    th = th[None] if single else th
    if th.shape[1] != sum(sizes):
        raise ValueError(f"{name} must have {sum(sizes)} entries per vector for selector "
                         f"{selector!r} ({sizes} per {part}), got shape {th.shape}")
    return np.split(th, np.cumsum(sizes)[:-1], axis=1), single
