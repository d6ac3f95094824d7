"""Pieces shared by the Gaussian-process estimators: stable Cholesky, nMSE, the optimiser.
"""
from __future__ import annotations

import ctypes
import functools
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Iterable

import numpy as np
from scipy.linalg import cholesky, cython_blas, cython_lapack, lapack, solve_triangular

from lfdtext.base import check_has_features, check_target_given
from lfdtext.validation import check_array, check_consistent_rows, check_float, check_magnitude

__all__ = ["CholeskyError", "jittered_cholesky", "nmse"]


_PENALTY = 1e25  # objective value returned where a factorisation fails


class CholeskyError(np.linalg.LinAlgError, ValueError):
    """A covariance matrix could not be factorised, even with added jitter."""


def jittered_cholesky(A: np.ndarray, name: str = "covariance", *,
                      initial_jitter: float = 1e-10,
                      max_jitter: float = 1e-4) -> tuple[np.ndarray, float]:
    """Lower Cholesky factor of ``A``, adding diagonal jitter if needed.

    The jitter starts at ``initial_jitter * mean(diag(A))`` and grows tenfold
    until the factorisation succeeds or ``max_jitter * mean(diag(A))`` is
    exceeded.

    Parameters
    ----------
    A : ndarray of shape (n, n)
        Symmetric matrix, meant to be positive definite.
    name : str
        Used in the error message.
    initial_jitter, max_jitter : float
        Relative jitter range.

    Returns
    -------
    L : ndarray of shape (n, n)
        Lower-triangular, ``L L^T = A + jitter I``.
    jitter : float
        The absolute jitter that was added (0 if none).

    Raises
    ------
    CholeskyError
        If ``A`` holds non-finite values or stays indefinite with the largest
        jitter.
    """
    if not np.all(np.isfinite(A)):
        raise CholeskyError(f"{name} contains NaN or infinity; cannot factorise it")
    scale = float(np.mean(np.diag(A)))
    if not scale > 0.0:
        raise CholeskyError(f"{name} has a non-positive mean diagonal ({scale:.3g})")
    try:
        return cholesky(A, lower=True, check_finite=False), 0.0
    except np.linalg.LinAlgError:
        pass
    jitter = initial_jitter * scale
    eye = np.eye(A.shape[0])
    while jitter <= max_jitter * scale * (1 + 1e-12):
        try:
            return cholesky(A + jitter * eye, lower=True, check_finite=False), jitter
        except np.linalg.LinAlgError:
            jitter *= 10.0
    raise CholeskyError(
        f"{name} ({A.shape[0]}x{A.shape[0]}) is not positive definite, even with "
        f"{max_jitter:g} x mean(diag) = {max_jitter * scale:.3g} added to the diagonal; "
        "look for duplicated inputs with a tiny noise variance or extreme hyperparameters"
    )


def nmse(y_true: Any, y_pred: Any) -> np.ndarray | float:
    """Normalised mean squared error: MSE divided by the variance of the target.

    Parameters
    ----------
    y_true, y_pred : array_like of shape (n,) or (n, m)

    Returns
    -------
    float or ndarray of shape (m,)
        One value per output column (a float for 1-D input). 0 is perfect,
        1 is what predicting the target's mean achieves.
    """
    yt = check_array(y_true, "y_true", ndim=(1, 2), min_rows=2)
    yp = check_array(y_pred, "y_pred", ndim=(1, 2))
    if yt.shape != yp.shape:
        raise ValueError(f"y_true and y_pred must have the same shape, got {yt.shape} and {yp.shape}")
    var = yt.var(axis=0)
    if np.any(var == 0.0):
        raise ValueError("y_true has a constant column; its nMSE is undefined")
    out = np.mean((yt - yp) ** 2, axis=0) / var
    return float(out) if yt.ndim == 1 else out


# --------------------------------------------------------------------------
# LAPACK / BLAS calls that release the GIL, for independent blocks in threads
# --------------------------------------------------------------------------
_capsule_name = ctypes.PYFUNCTYPE(ctypes.c_char_p, ctypes.py_object)(
    ("PyCapsule_GetName", ctypes.pythonapi))
_capsule_pointer = ctypes.PYFUNCTYPE(ctypes.c_void_p, ctypes.py_object, ctypes.c_char_p)(
    ("PyCapsule_GetPointer", ctypes.pythonapi))


@functools.cache
def _routine(module_name: str, name: str) -> Callable[..., None]:
    """A Fortran routine of scipy's BLAS or LAPACK as a ctypes function.

    scipy publishes the addresses of the routines it links against in the
    capsules of ``scipy.linalg.cython_blas`` and ``cython_lapack``; a ctypes
    function made from such an address releases the GIL while it runs
    (scipy's own ``dpotrf`` wrapper holds it), so that several Python threads
    can factor independent matrices at the same time. Every argument is
    passed by address, as Fortran expects.
    """
    module = {"cython_blas": cython_blas, "cython_lapack": cython_lapack}[module_name]
    capsule = module.__pyx_capi__[name]
    return ctypes.CFUNCTYPE(None)(_capsule_pointer(capsule, _capsule_name(capsule)))


def _int(value: int) -> Any:
    return ctypes.byref(ctypes.c_int(value))


def _fortran_matrix(a: np.ndarray, name: str) -> tuple[int, int, int]:
    """Rows, columns and leading dimension of a Fortran-ordered float64 (view) ``a``."""
    if a.dtype != np.float64 or a.ndim not in (1, 2) or a.strides[0] != 8 \
            or (a.ndim == 2 and a.strides[1] % 8) or not a.flags.writeable:
        raise ValueError(f"{name} must be a writeable float64 array with unit row stride")
    rows = a.shape[0]
    cols = a.shape[1] if a.ndim == 2 else 1
    ld = a.strides[1] // 8 if a.ndim == 2 and cols > 1 else max(rows, 1)
    if ld < max(rows, 1):
        raise ValueError(f"{name} must have columns at least {rows} entries apart in memory")
    return rows, cols, ld


def _potrf(a: np.ndarray) -> int:
    """Lower Cholesky factor of ``a`` in place (LAPACK ``dpotrf``), GIL released.

    ``a`` is a Fortran-ordered view, e.g. the transpose of a C-ordered
    symmetric matrix; only its lower triangle is read and overwritten, by
    ``L`` with ``a = L L^T``. Returns LAPACK's ``info`` (0 on success).
    """
    n, _, lda = _fortran_matrix(a, "a")
    info = ctypes.c_int(0)
    _routine("cython_lapack", "dpotrf")(b"L", _int(n), ctypes.c_void_p(a.ctypes.data),
                                        _int(lda), ctypes.byref(info))
    return info.value


def _cho_solve_vector(a: np.ndarray, x: np.ndarray) -> None:
    """``x <- (L L^T)^{-1} x`` in place for one vector, from the factor made by :func:`_potrf`.

    Two BLAS ``dtrsv`` passes, GIL released: for a single right-hand side
    they were measured three times faster than LAPACK's ``dpotrs`` (which
    goes through the matrix-matrix solve) on OpenBLAS, n = 500 and 2000.
    """
    n, _, lda = _fortran_matrix(a, "a")
    rows, _, _ = _fortran_matrix(x, "x")
    if x.ndim != 1 or rows != n:
        raise ValueError(f"x must be a vector of {n} entries, got shape {x.shape}")
    trsv = _routine("cython_blas", "dtrsv")
    for trans in (b"N", b"T"):
        trsv(b"L", trans, b"N", _int(n), ctypes.c_void_p(a.ctypes.data), _int(lda),
             ctypes.c_void_p(x.ctypes.data), _int(1))


def _half_solve(a: np.ndarray, b: np.ndarray) -> None:
    """``b <- L^{-1} b`` in place from the factor made by :func:`_potrf` (BLAS ``dtrsm``), GIL released.

    The squared norm of a column of the result is ``b^T (L L^T)^{-1} b``
    for the original column.
    """
    n, _, lda = _fortran_matrix(a, "a")
    rows, k, ldb = _fortran_matrix(b, "b")
    if rows != n:
        raise ValueError(f"b must have {n} rows, got {rows}")
    one = ctypes.c_double(1.0)
    _routine("cython_blas", "dtrsm")(b"L", b"L", b"N", b"N", _int(n), _int(k), ctypes.byref(one),
                                     ctypes.c_void_p(a.ctypes.data), _int(lda),
                                     ctypes.c_void_p(b.ctypes.data), _int(ldb))


def _map_blocks(work: Callable[[int], Any], blocks: Iterable[int], n_workers: int) -> list:
    """``[work(i) for i in blocks]``, spread over ``n_workers`` Python threads.

    Meant for independent blocks whose work releases the GIL (the routines
    above, large numpy operations) under one BLAS thread; the results come
    back in the order of ``blocks`` whatever the number of workers.
    """
    blocks = list(blocks)
    if n_workers <= 1 or len(blocks) <= 1:
        return [work(i) for i in blocks]
    with ThreadPoolExecutor(max_workers=min(n_workers, len(blocks))) as pool:
        return list(pool.map(work, blocks))


# --------------------------------------------------------------------------
# single-task GP
# --------------------------------------------------------------------------
def _cho_inverse(L: np.ndarray) -> np.ndarray:
    """``(L L^T)^{-1}`` from a lower Cholesky factor ``L`` (LAPACK potri).

    ``L`` must hold zeros above its diagonal, as :func:`jittered_cholesky`
    returns it: potri overwrites the lower triangle with the inverse and
    leaves the upper one as it was, so the full inverse is that triangle plus
    its transpose, with the diagonal counted once (one pass over the matrix).
    """
    inv, info = lapack.dpotri(L, lower=1)
    if info != 0:
        raise CholeskyError(f"potri failed with info={info}")
    full = inv + inv.T
    full.flat[:: full.shape[0] + 1] *= 0.5
    return full


def _cho_solve(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    z = solve_triangular(L, b, lower=True, check_finite=False)
    return solve_triangular(L, z, lower=True, trans="T", check_finite=False)


def _safe(objective: Callable[..., tuple[float, np.ndarray]]
          ) -> Callable[..., tuple[float, np.ndarray]]:
    """Wrap an objective so a failed factorisation gives a large value, not a crash."""

    def f(theta: np.ndarray, *args: Any) -> tuple[float, np.ndarray]:
        try:
            value, grad = objective(theta, *args)
        except np.linalg.LinAlgError:
            return _PENALTY, np.zeros_like(theta)
        if not np.isfinite(value) or not np.all(np.isfinite(grad)):
            return _PENALTY, np.zeros_like(theta)
        return value, grad

    return f


def _check_bounds(value: Any, name: str) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a pair (low, high)") from None
    lo = check_float(lo, f"{name}[0]", minimum=0.0, strict_minimum=True)
    hi = check_float(hi, f"{name}[1]", minimum=0.0, strict_minimum=True)
    if lo >= hi:
        raise ValueError(f"{name} must satisfy low < high, got {value}")
    return lo, hi


def _positive_vector(value: Any, name: str, size: int) -> np.ndarray:
    arr = check_array(value, name, ndim=(0, 1), min_rows=0)
    if arr.ndim == 1 and arr.shape[0] not in (1, size):
        raise ValueError(f"{name} must be a scalar or have {size} entries, got {arr.shape[0]}")
    arr = np.broadcast_to(arr.reshape(-1) if arr.ndim else arr, (size,)).copy()
    if np.any(arr <= 0):
        raise ValueError(f"{name} must be positive")
    return arr


def _initial_length_scale(value: Any, p: int) -> np.ndarray:
    if value is None:
        return np.full(p, np.sqrt(p))
    return _positive_vector(value, "length_scale", p)


def _check_training_data(X: Any, y: Any, estimator: Any, name: str = "y",
                         ndim: int | tuple[int, ...] = (1, 2)) -> tuple[np.ndarray, np.ndarray]:
    """Check the inputs ``X`` (n, p) and the targets (named ``name``) passed to ``fit``."""
    X = check_array(X, "X", ndim=2, min_rows=2)
    check_has_features(X)
    check_target_given(y, name, estimator)
    y = check_array(y, name, ndim=ndim, min_rows=2)
    check_consistent_rows(**{"X": X, name: y})
    check_magnitude(X, "X")
    if getattr(estimator, "normalize", True) is False:
        # raw targets enter y^T C^-1 y and its gradient (C^-1 y)(C^-1 y)^T with
        # C down to the smallest noise variance: 1e100 keeps both finite
        check_magnitude(y, name, 1e100, hint=" or use normalize=True")
    check_magnitude(y, name)
    return X, y


class _Standardiser:
    """Column means and standard deviations (ddof 0; zero spread -> 1)."""

    def __init__(self, A: np.ndarray, active: bool) -> None:
        if active:
            self.mean = A.mean(axis=0)
            std = A.std(axis=0)
            self.std = np.where(std > 0, std, 1.0)
        else:
            self.mean = np.zeros(A.shape[1])
            self.std = np.ones(A.shape[1])

    def __call__(self, A: np.ndarray) -> np.ndarray:
        return (A - self.mean) / self.std


def _restart_starts(theta0: np.ndarray, lo: np.ndarray, hi: np.ndarray, n_init: int,
                    rng: np.random.Generator) -> list[np.ndarray]:
    """``n_init`` starts: ``theta0`` and ``n_init - 1`` drawn uniformly inside the bounds.

    ``theta`` holds log-hyperparameters, so a uniform draw in ``[lo, hi]`` is
    log-uniform in the hyperparameters (as scikit-learn's
    ``GaussianProcessRegressor`` draws its restarts). Coordinates without
    finite bounds (e.g. the entries of a Cholesky factor) keep ``theta0``.

    Why the bounds and not a perturbation of ``theta0``: on the data of
    scikit-learn's ``test_random_starts`` (25 points, 2 inputs, ``n_init=5``,
    seeds 0-9, scikit-learn's kernel bounds and initial values) the best log
    marginal likelihood was, as mean (std) over the seeds: -39.78 (2.77;
    the best optimum -34.32 found in 1 of 10 seeds) with ``theta0 + N(0, 1)``
    starts, -35.95 (3.07; 5 of 10, and -34.73 in 2 more) with this draw, and
    scikit-learn's -36.65 (3.56; 7 of 10). ``tests/test_gp.py`` checks the
    comparison with scikit-learn.
    """
    finite = np.isfinite(lo) & np.isfinite(hi)
    starts = [theta0]
    for _ in range(n_init - 1):
        t = theta0.copy()
        t[finite] = rng.uniform(lo[finite], hi[finite])
        starts.append(t)
    return starts


def _minimise(objective: Callable[..., tuple[float, np.ndarray]], starts: list[np.ndarray],
              bounds: list[tuple[float, float]], max_iter: int, args: tuple
              ) -> tuple[np.ndarray, float]:
    from scipy.optimize import minimize   # at first fit: it costs a fifth of a second to import

    f = _safe(objective)
    best_x, best_f = None, np.inf
    for x0 in starts:
        res = minimize(f, x0, args=args, jac=True, method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": max_iter})
        if res.fun < best_f:
            best_x, best_f = res.x, float(res.fun)
    if best_x is None or best_f >= _PENALTY:
        raise CholeskyError(
            "the marginal likelihood could not be evaluated at any starting point; "
            "the covariance matrix was never positive definite"
        )
    return best_x, best_f
