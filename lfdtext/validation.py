"""Input checking shared by every estimator: clear errors, never silent NaNs.

Each function returns a *new* array (the caller's data are never modified in
place) and raises :class:`ValueError` or :class:`TypeError` naming the
offending argument.
"""
from __future__ import annotations

import numbers
from typing import Any

import numpy as np

__all__ = [
    "check_array",
    "check_rows",
    "check_per_joint",
    "check_consistent_rows",
    "check_int",
    "check_float",
    "check_random_state",
    "check_indices",
    "check_magnitude",
    "check_finite_result",
    "MAX_MAGNITUDE",
]

#: Largest magnitude accepted in data whose squares a model forms (distances,
#: covariances, kernels): ``1e150`` squared leaves eight decades of float64
#: (whose largest value is about ``1.8e308``) for sums over samples and
#: dimensions, whereas ``1e154`` squared already overflows.
MAX_MAGNITUDE = 1e150


def check_array(
    value: Any,
    name: str,
    *,
    ndim: int | tuple[int, ...] = 2,
    n_columns: int | None = None,
    min_rows: int = 1,
    allow_nonfinite: bool = False,
) -> np.ndarray:
    """Return ``value`` as a fresh C-contiguous float64 array, or raise.

    Parameters
    ----------
    value : array_like
        The user's input.
    name : str
        The argument's name, used in error messages.
    ndim : int or tuple of int, default 2
        Allowed numbers of dimensions.
    n_columns : int, optional
        Required size of the last axis (for 2-D arrays).
    min_rows : int, default 1
        Minimum size of the first axis.
    allow_nonfinite : bool, default False
        Whether NaN and infinity are accepted.

    Returns
    -------
    numpy.ndarray
        A copy of ``value`` as float64.
    """
    if value is None:
        raise TypeError(f"{name} must be an array of numbers, got None")
    if hasattr(value, "toarray") and hasattr(value, "nnz"):  # scipy.sparse matrix or array
        raise TypeError(f"{name} must be a dense array: sparse input is not supported "
                        "(convert it with .toarray())")
    try:
        probe = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers: {exc}") from None
    kind = probe.dtype.kind
    if kind == "O":   # mixed Python objects: look at what they are
        kinds = {np.asarray(v).dtype.kind for v in probe.ravel()}
        kind = "U" if kinds & {"U", "S"} else ("c" if "c" in kinds else kind)
    if kind in "USc":
        what = "complex numbers" if kind == "c" else "strings"
        raise TypeError(f"{name} must be an array of real numbers, got {what}")
    try:
        arr = np.array(probe, dtype=np.float64, copy=True, order="C")
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers: {exc}") from None
    allowed = (ndim,) if isinstance(ndim, int) else tuple(ndim)
    if arr.ndim not in allowed:
        expect = " or ".join(f"{d}-D" for d in allowed)
        hint = ""
        if arr.ndim == 1 and 2 in allowed:
            hint = (f". Reshape your data: {name}.reshape(-1, 1) for one feature, "
                    f"{name}.reshape(1, -1) for one sample")
        raise ValueError(f"{name} must be {expect}, got an array of shape {arr.shape}{hint}")
    if arr.ndim >= 1 and arr.shape[0] < min_rows:
        raise ValueError(
            f"{name} must have at least {min_rows} row(s), got {arr.shape[0]} sample(s) "
            f"(shape {arr.shape})"
        )
    if n_columns is not None and arr.ndim >= 2 and arr.shape[-1] != n_columns:
        raise ValueError(
            f"{name} must have {n_columns} column(s), got {arr.shape[-1]} (shape {arr.shape})"
        )
    if not allow_nonfinite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinity")
    return arr


def check_rows(value: Any, name: str, n_columns: int) -> tuple[np.ndarray, bool]:
    """Accept one row ``(n_columns,)`` or a batch ``(N, n_columns)``.

    Returns
    -------
    rows : numpy.ndarray of shape (N, n_columns)
        A fresh float64 copy (one row becomes a batch of one).
    single : bool
        Whether ``value`` was a single row, so that callers can return
        unbatched results.
    """
    arr = check_array(value, name, ndim=(1, 2), n_columns=n_columns)
    if arr.ndim == 1:
        if arr.shape[0] != n_columns:
            raise ValueError(f"{name} must have {n_columns} entries, got shape {arr.shape}")
        return arr[None, :], True
    return arr, False


def check_per_joint(value: Any, name: str, n: int, *, minimum: float = 0.0) -> np.ndarray:
    """A scalar or an ``(n,)`` array of finite values ``>= minimum``, as a new ``(n,)`` array.

    Used for per-joint settings (gains, friction, noise levels), which may be
    given once for all joints or joint by joint.

    Parameters
    ----------
    value : float or array_like of shape (n,)
    name : str
        The argument's name, for the error message.
    n : int
        The number of joints.
    minimum : float, default 0
        The smallest allowed value.
    """
    arr = check_array(value, name, ndim=(0, 1), min_rows=0)
    if arr.ndim == 1 and arr.shape[0] != n:
        raise ValueError(f"{name} must be a scalar or have {n} entries, got shape {arr.shape}")
    if np.any(arr < minimum):
        raise ValueError(f"{name} must be >= {minimum}, got {arr}")
    return np.broadcast_to(arr, (n,)).copy()


def check_consistent_rows(**arrays: np.ndarray) -> None:
    """Raise if the given arrays do not all have the same number of rows."""
    rows = {name: np.shape(a)[0] for name, a in arrays.items()}
    if len(set(rows.values())) > 1:
        detail = ", ".join(f"{n} has {r}" for n, r in rows.items())
        raise ValueError(f"row counts differ: {detail}")


def check_int(value: Any, name: str, *, minimum: int | None = None,
              maximum: int | None = None) -> int:
    """Return ``value`` as an int within ``[minimum, maximum]``, or raise."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {value}")
    return value


def check_float(value: Any, name: str, *, minimum: float | None = None,
                maximum: float | None = None, strict_minimum: bool = False) -> float:
    """Return ``value`` as a finite float within the bounds, or raise."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if minimum is not None:
        if strict_minimum and value <= minimum:
            raise ValueError(f"{name} must be > {minimum}, got {value}")
        if not strict_minimum and value < minimum:
            raise ValueError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {value}")
    return value


def check_random_state(random_state: Any) -> np.random.Generator:
    """Turn ``None``, an int or a Generator into a :class:`numpy.random.Generator`."""
    if isinstance(random_state, np.random.Generator):
        return random_state
    if random_state is None:
        return np.random.default_rng()
    if isinstance(random_state, numbers.Integral) and not isinstance(random_state, bool):
        if random_state < 0:
            raise ValueError(f"random_state must be >= 0, got {random_state}")
        return np.random.default_rng(int(random_state))
    raise TypeError(
        "random_state must be None, a non-negative int or a numpy.random.Generator, "
        f"got {type(random_state).__name__}"
    )


def check_indices(value: Any, name: str, n_dims: int) -> np.ndarray:
    """Return a 1-D array of distinct dimension indices in ``[0, n_dims)``."""
    try:
        idx = np.array(value, copy=True).reshape(-1)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a sequence of integer indices") from None
    if idx.size == 0:
        raise ValueError(f"{name} must name at least one dimension")
    if idx.dtype == bool or not np.issubdtype(idx.dtype, np.integer):
        raise TypeError(f"{name} must hold integers, got dtype {idx.dtype}")
    idx = idx.astype(np.intp)
    if np.any(idx < 0) or np.any(idx >= n_dims):
        raise ValueError(f"{name} must lie in [0, {n_dims}), got {idx.tolist()}")
    if np.unique(idx).size != idx.size:
        raise ValueError(f"{name} must not repeat a dimension, got {idx.tolist()}")
    return idx


def check_magnitude(arr: np.ndarray, name: str, limit: float = MAX_MAGNITUDE,
                    hint: str = "", remedy: str | None = None) -> None:
    """Raise if a finite array holds values whose squares would overflow.

    Parameters
    ----------
    arr : numpy.ndarray
        A checked (finite, float) array.
    name : str
        The argument's name, for the error message.
    limit : float, default :data:`MAX_MAGNITUDE`
        The largest magnitude accepted.
    hint : str, optional
        Appended to the message (e.g. another way out than rescaling).
    remedy : str, optional
        What to do, in place of the default ``"rescale <name>"``.
    """
    top = float(np.max(np.abs(arr), initial=0.0))
    if top > limit:
        raise ValueError(f"{name} is too large in magnitude: values up to {top:.3g} exceed "
                         f"{limit:.0e}, beyond which the squared distances and covariances of "
                         f"this model overflow float64; {remedy or 'rescale ' + name}{hint}")


def check_finite_result(result: Any, name: str, given: Any, what: str = "the prediction"
                        ) -> None:
    """Raise instead of returning a result that holds NaN or infinity.

    ``given`` is the (checked) argument the result was computed from; the
    message names it and the largest magnitude it holds, so a caller can
    tell an input far outside the data from a broken model.
    """
    parts = result if isinstance(result, tuple) else (result,)
    if all(np.all(np.isfinite(p)) for p in parts):
        return
    top = float(np.max(np.abs(np.asarray(given, dtype=float)), initial=0.0))
    raise ValueError(f"{name}: values up to {top:.3g} make {what} overflow float64 (it would "
                     f"hold NaN or infinity); rescale {name} or the training data")
