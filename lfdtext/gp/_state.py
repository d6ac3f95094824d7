"""What the Gaussian-process estimators save, and the checks their files pass on load.

Each fitted GP is saved with the arrays its predictions read (standardised
training inputs, the solved weights ``alpha``, the Cholesky or
eigen-factors of the training covariance, the hyperparameters, the
standardisation), so that a loaded model predicts bit for bit as the saved
one. On load the factors are checked against the kernel they claim to
factorise: a Cholesky factor must be lower-triangular with a positive
diagonal and ``L L^T`` must equal ``K + (sigma_n^2 + jitter) I`` to 1e-8 of
its size (checked on two random probe vectors, O(n^2)).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from lfdtext.gp._common import _Standardiser
from lfdtext.kernels import se_ard
from lfdtext.persistence import SavedState, check_spd, json_safe_params

#: Saved log-hyperparameters must satisfy ``|theta| <= MAX_LOG`` (``exp`` stays finite).
MAX_LOG = 700.0


def scale_arrays(prefix: str, scale: _Standardiser) -> dict[str, np.ndarray]:
    """The arrays of a standardiser, named ``prefix + "_mean"`` and ``"_std"``."""
    return {f"{prefix}_mean": scale.mean, f"{prefix}_std": scale.std}


def read_scale(state: SavedState, prefix: str, size: int) -> _Standardiser:
    """A standardiser from the saved ``prefix_mean`` (size,) and positive ``prefix_std``."""
    scale = _Standardiser.__new__(_Standardiser)
    scale.mean = state.array(f"{prefix}_mean", (size,))
    scale.std = state.positive(f"{prefix}_std", (size,))
    return scale


def read_thetas(state: SavedState, shape: tuple) -> np.ndarray:
    """Saved log-hyperparameters of ``shape``, each within ``MAX_LOG``."""
    th = state.array("thetas", shape)
    if th.size and np.max(np.abs(th)) > MAX_LOG:
        raise ValueError(f"{state.prefix}thetas must be log-hyperparameters within "
                         f"+-{MAX_LOG:g}, got {np.max(np.abs(th)):.3g}")
    return th


def check_factor(L: np.ndarray, C: np.ndarray, name: str) -> None:
    """Refuse ``L`` unless it is the lower Cholesky factor of ``C``.

    ``L L^T v`` must equal ``C v`` to 1e-8 of ``||C||_F ||v||`` for two fixed
    random probes ``v``: O(n^2), where forming ``L L^T`` would be O(n^3).
    """
    if np.any(np.triu(L, 1) != 0.0) or np.any(np.diagonal(L) <= 0.0):
        raise ValueError(f"{name} must be lower-triangular with a positive diagonal")
    V = np.random.default_rng(0).standard_normal((C.shape[0], 2))
    err = np.linalg.norm(L @ (L.T @ V) - C @ V, axis=0)
    if np.any(err > 1e-8 * np.linalg.norm(C) * np.linalg.norm(V, axis=0)):
        raise ValueError(f"{name} is not the Cholesky factor of the saved kernel and "
                         "hyperparameters")


def _single_flag(state: SavedState, m: int) -> bool:
    single = state.params.get("single")
    if not isinstance(single, bool) or (single and m != 1):
        raise ValueError(f"single must be a boolean, true only for one output, got {single!r}")
    return single


# ---------------------------------------------------------------- GPR
def gpr_state(model: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Arrays and parameters of a fitted :class:`~lfdtext.gp.GPR`."""
    arrays = {"X": model._X, "thetas": model._thetas, "chol": np.stack(model._chol),
              "alpha": np.stack(model._alpha),
              "log_marginal_likelihood": np.atleast_1d(model.log_marginal_likelihood_),
              "jitter": np.atleast_1d(model.jitter_)}
    arrays.update(scale_arrays("x", model._x_scale))
    arrays.update(scale_arrays("y", model._y_scale))
    return arrays, {"params": json_safe_params(model.get_params()), "single": model._single}


def gpr_from_state(cls: type, state: SavedState) -> Any:
    """A :class:`~lfdtext.gp.GPR` from its checked arrays (see the module docstring)."""
    model = state.build(cls, state.params.get("params"))
    X = state.array("X", ndim=2)
    n, p = X.shape
    th = read_thetas(state, (None, p + 2))
    m = th.shape[0]
    if m == 0 or n == 0:
        raise ValueError(f"the saved model has {n} training points and {m} outputs")
    single = _single_flag(state, m)
    chol = state.array("chol", (m, n, n))
    alpha = state.array("alpha", (m, n))
    lml = state.array("log_marginal_likelihood", (m,))
    jitter = state.array("jitter", (m,))
    if np.any(jitter < 0.0):
        raise ValueError("jitter must be >= 0")
    for j in range(m):
        C = se_ard(X, X, np.exp(th[j, :p]), float(np.exp(th[j, p])))
        C.flat[:: n + 1] += float(np.exp(th[j, p + 1])) + jitter[j]
        check_factor(chol[j], C, f"chol[{j}]")
    model._x_scale, model._y_scale = read_scale(state, "x", p), read_scale(state, "y", m)
    model._X = X
    model._chol, model._alpha = list(chol), list(alpha)
    return model._set_fitted(th, lml, jitter, single)


# ---------------------------------------------------------------- LGPR
def lgpr_state(model: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Arrays and parameters of a fitted :class:`~lfdtext.gp.LGPR`."""
    labels = model.labels_
    Xs = np.empty((labels.size, model.n_features_in_))
    m = model._thetas.shape[1]
    alpha = np.empty((m, labels.size))
    means = np.empty((model.n_local_models_, m))
    for k, (Xk, mean_k, alphas) in enumerate(model._local):
        Xs[labels == k] = Xk
        means[k] = mean_k
        for j in range(m):
            alpha[j, labels == k] = alphas[j]
    arrays = {"X": Xs, "labels": labels, "local_means": means, "alpha": alpha,
              "thetas": model._thetas, "centres": model._centres_s,
              "length_scale": model.length_scale_}
    arrays.update(scale_arrays("x", model._x_scale))
    arrays.update(scale_arrays("y", model._y_scale))
    return arrays, {"params": json_safe_params(model.get_params()), "single": model._single}


def lgpr_from_state(cls: type, state: SavedState) -> Any:
    """An :class:`~lfdtext.gp.LGPR` from its checked arrays: labels of every point naming
    each of the K local models, centres the means of their points."""
    model = state.build(cls, state.params.get("params"))
    X = state.array("X", ndim=2)
    n, p = X.shape
    labels = state.array("labels", (n,), kind="i")
    if n == 0 or labels.min() != 0 or np.unique(labels).size != labels.max() + 1:
        raise ValueError("labels must name the local models 0..K-1, each with a point")
    K = int(labels.max()) + 1
    th = read_thetas(state, (K, None, p + 2))
    m = th.shape[1]
    single = _single_flag(state, m)
    means = state.array("local_means", (K, m))
    alpha = state.array("alpha", (m, n))
    centres = state.array("centres", (K, p))
    ls = state.positive("length_scale", (p,))
    groups = [labels == k for k in range(K)]
    true_centres = np.array([X[g].mean(axis=0) for g in groups])
    if not np.allclose(centres, true_centres, rtol=1e-10, atol=1e-12):
        raise ValueError("centres are not the means of the saved points of each local model")
    model._x_scale, model._y_scale = read_scale(state, "x", p), read_scale(state, "y", m)
    model._local = [(X[g], means[k], [alpha[j, g] for j in range(m)])
                    for k, g in enumerate(groups)]
    model._thetas, model._centres_s = th, centres
    model.centres_ = centres * model._x_scale.std + model._x_scale.mean
    model.length_scale_, model.labels_ = ls, labels.astype(int)
    model.local_length_scale_ = np.exp(th[:, :, :p])
    model.local_signal_variance_ = np.exp(th[:, :, p])
    model.local_noise_variance_ = np.exp(th[:, :, p + 1])
    model.n_local_models_, model.n_features_in_ = K, p
    model.n_outputs_ = 1 if single else m
    model._single = single
    return model


# ---------------------------------------------------------------- MultiTaskGP
#: the arrays of ``_factors`` for each conditioning route of :class:`~lfdtext.gp.MultiTaskGP`
_ROUTE_FACTORS = {"eigen": ("Ux", "inv_S"), "band": ("A", "tau", "band"), "cholesky": ("F",)}


def multitask_state(model: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Arrays and parameters of a fitted :class:`~lfdtext.gp.MultiTaskGP`."""
    route = model._route
    factors = (model._factors,) if isinstance(model._factors, np.ndarray) else model._factors
    names = _ROUTE_FACTORS.get(route, _ROUTE_FACTORS["cholesky"])
    arrays = {f"factor_{name}": np.asarray(f) for name, f in zip(names, factors)}
    arrays.update({"X": model._X, "alpha": model._alpha, "A2": model._A2,
                   "length_scale": model.length_scale_, "task_cholesky": model.task_cholesky_,
                   "noise_variance": model.noise_variance_,
                   "log_marginal_likelihood": np.array(model.log_marginal_likelihood_)})
    arrays.update(scale_arrays("x", model._x_scale))
    arrays.update(scale_arrays("y", model._y_scale))
    return arrays, {"params": json_safe_params(model.get_params()), "route": route}


def multitask_from_state(cls: type, state: SavedState) -> Any:
    """A :class:`~lfdtext.gp.MultiTaskGP` from its checked arrays: positive length
    scales and noise, ``K^f = L_f L_f^T`` positive definite, ``A2`` and the
    route's factors of consistent shapes."""
    model = state.build(cls, state.params.get("params"))
    route = state.params.get("route")
    if route not in _ROUTE_FACTORS:
        raise ValueError(f"route must be one of {sorted(_ROUTE_FACTORS)}, got {route!r}")
    X = state.array("X", ndim=2)
    n, p = X.shape
    Lf = state.array("task_cholesky", ndim=2)
    m = Lf.shape[0]
    if n == 0 or Lf.shape != (m, m) or m == 0:
        raise ValueError(f"task_cholesky must be square, got {Lf.shape}; X has {n} rows")
    Kf = Lf @ Lf.T
    check_spd(Kf, "task_cholesky @ task_cholesky.T")
    model._alpha = state.array("alpha", (n, m))
    model._A2 = state.array("A2", (m, m))
    if np.any(model._A2 < 0.0):
        raise ValueError("A2 holds squares and must be >= 0")
    ls = state.positive("length_scale", (p,))
    noise = state.positive("noise_variance", (m,))
    names = _ROUTE_FACTORS.get(route, _ROUTE_FACTORS["cholesky"])
    factors = [state.array(f"factor_{name}") for name in names]
    _check_route_shapes(route, factors, n, m)
    model._route = route
    model._factors = factors[0] if len(factors) == 1 else tuple(factors)
    model._X = X
    model._x_scale, model._y_scale = read_scale(state, "x", p), read_scale(state, "y", m)
    model.n_features_in_, model.n_tasks_ = p, m
    model.length_scale_, model.task_cholesky_, model.task_covariance_ = ls, Lf, Kf
    model.noise_variance_ = noise
    model.log_marginal_likelihood_ = state.scalar("log_marginal_likelihood")
    return model


def _check_route_shapes(route: str, factors: list[np.ndarray], n: int, m: int) -> None:
    want: list[tuple[int, ...] | None]
    if route == "eigen":
        want = [(n, n), (n, m)]
    elif route == "band":
        want = [(n, n), None, None]
    else:
        want = [(m, n, n)]
    for f, shape, name in zip(factors, want, _ROUTE_FACTORS.get(route, ("F",))):
        if shape is not None and f.shape != shape:
            raise ValueError(f"factor_{name} must have shape {shape}, got {f.shape}")
    if route == "band" and (factors[2].ndim != 3 or factors[2].shape[:2] != (m, n)):
        raise ValueError(f"factor_band must have shape ({m}, {n}, kd + 1), got {factors[2].shape}")
