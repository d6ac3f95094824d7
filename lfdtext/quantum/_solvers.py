"""Solvers of the quantum responsibilities, behind one selector.

Private. For rows ``d`` of log-weighted component densities the quantum
responsibilities are the diagonal of ``exp(A) / tr exp(A)`` with
``A = diag(d - gamma) + gamma 1 1^T`` (eqs. (21), (27), (32) and (33) of
Chatzis et al. (2012)). Three ways to compute them:

* the batched dense eigen-decomposition (:func:`_eigh_responsibilities`),
  the reference, also used for ``gamma < 0``;
* the compiled row solver of ``lfdtext.quantum._kernel`` (secular roots, or
  a rational approximation of ``exp`` applied through the resolvent for
  rows with many eigenvalues that carry weight),
  used for any number of rows, one included, when numba is installed;
* without numba: the numpy secular-equation solvers of
  ``lfdtext.quantum._secular`` (``O(K m)`` per row; ``eigh`` for at most 8
  rows) and, for a single row, LAPACK's ``dsyevr`` asked for the eigenpairs
  that carry weight (:func:`_one_point_weights`).

:func:`solve` chooses among them for every caller (the public
:func:`lfdtext.quantum.responsibilities`, QGMM's E-step and score, QGMR's
batch weights); :func:`one_point_weights` is the single-row counterpart used
by :meth:`lfdtext.quantum.QGMR.predict_one`.

References
----------
Chatzis, S. P., Korkinof, D. and Demiris, Y. (2012). A quantum-statistical
approach toward robot learning by demonstration. *IEEE Transactions on
Robotics* 28(6), 1371-1381.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dsyevr as _dsyevr

from lfdtext.quantum import _kernel, _secular
from lfdtext.quantum._secular import _NEGLIGIBLE

__all__ = ["solve", "one_point_weights", "METHODS"]

# |gamma| below this changes no responsibility by a representable amount (poles
# are at least 2^-48 apart), so the classical posterior is returned.
_TINY_GAMMA = 1e-100
METHODS = ("auto", "secular", "eigh")
# Below this many rows the per-call overhead of the numpy secular path
# dominates (without the compiled kernel, which has no such overhead).
_SMALL_BATCH = 8
# The compiled row solver of ``_kernel`` is used when numba is installed;
# False selects the numpy paths (tests of the fallback).
_USE_KERNEL = True


# ---------------------------------------------------------------- eigh reference
def _eigh_parts(s: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues, eigenvectors of the shifted matrices and their exp-weights."""
    n, k = s.shape
    A = np.full((n, k, k), gamma)
    idx = np.arange(k)
    A[:, idx, idx] = s
    lam, V = np.linalg.eigh(A)
    top = lam[:, -1:]
    w = np.exp(lam - top)
    return lam, V, w


def _eigh_responsibilities(s: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    lam, V, w = _eigh_parts(s, gamma)
    tr = w.sum(axis=1)
    resp = np.einsum("nkj,nj->nk", V * V, w) / tr[:, None]
    return resp, lam[:, -1] + np.log(tr)


# ---------------------------------------------------------------- one point
def _one_point_weights(lp: np.ndarray, gamma: float) -> np.ndarray | None:
    """Quantum weights of one row from the eigenpairs that carry weight.

    For one point the array overheads of the secular path dominate; LAPACK's
    ``dsyevr`` computes only the eigenpairs of the row-shifted ``A`` above
    ``-38`` (the top eigenvalue is ``>= 0``, so all of weight ``> e^-37``),
    as accurately as the full ``eigh`` reference. Returns ``None`` (the caller
    then uses the ``eigh`` path) for ``gamma <= 0`` or if LAPACK reports a
    failure.
    """
    k = lp.shape[0]
    if not gamma > 0.0:
        return None
    A = np.full((k, k), gamma)
    A.flat[:: k + 1] = lp - lp.max()
    lam, V, m, _, info = _dsyevr(A, compute_v=1, range="V", vl=-_NEGLIGIBLE - 1.0,
                                 vu=gamma * k + 1.0, overwrite_a=1)
    if info != 0 or m < 1:
        return None
    w = np.exp(lam[:m] - lam[m - 1])
    V = V[:, :m]
    V *= V
    h = V @ w
    h /= w.sum()
    return h


def solve(d: np.ndarray, gamma: float, method: str = "auto", *,
          shifted: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Quantum responsibilities (N, K) and ``log tr exp(A)`` (N,) of the rows of ``d``.

    The one selector of the package: ``|gamma| < 1e-100`` gives the classical
    posterior (a softmax); ``method="eigh"`` or ``gamma < 0`` the dense
    eigen-decomposition; otherwise the compiled kernel when numba is
    installed, else ``eigh`` for ``"auto"`` with at most 8 rows (where the
    numpy path's call overhead dominates), weight one for one component and
    the batch numpy secular path. ``shifted=True`` promises that every row's
    maximum is already 0 (the shift is then skipped; the result is the same).
    """
    if shifted:
        top = np.zeros((d.shape[0], 1))
        s = d
    else:
        top = d.max(axis=1, keepdims=True)
        s = d - top
    if abs(gamma) < _TINY_GAMMA:  # coupling below any representable effect
        e = np.exp(s)
        tot = e.sum(axis=1)
        return e / tot[:, None], top[:, 0] + np.log(tot)
    compiled = _compiled(s, gamma) if method != "eigh" else None
    if compiled is not None:
        resp, lt = compiled
    else:
        if method == "auto":
            method = "eigh" if d.shape[0] <= _SMALL_BATCH else "secular"
        if method == "eigh" or gamma < 0.0:
            resp, lt = _eigh_responsibilities(s, gamma)
        elif d.shape[1] == 1:
            resp, lt = np.ones_like(s), np.zeros(d.shape[0])
        else:
            resp, lt = _secular._fast_secular_responsibilities(s, gamma)
    return resp, (lt if shifted else top[:, 0] + lt)


def _compiled(s: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The compiled secular solver on rows ``s`` with maximum 0 (``None`` if
    it does not apply: no numba, ``gamma <= 0``, or switched off). Rows it
    flags (a root that did not converge, or a result that is not finite) are
    recomputed by the safeguarded numpy solver."""
    if not (_USE_KERNEL and gamma > 0.0) or s.shape[0] == 0:
        return None
    out = _kernel.responsibilities(s, gamma)
    if out is None:
        return None
    resp, lt, bad = out          # the kernel also flags results that are not finite
    if bad.any():
        resp[bad], lt[bad] = _secular._secular_responsibilities(s[bad], gamma)
    return resp, lt


def one_point_weights(lp: np.ndarray, gamma: float) -> np.ndarray:
    """Quantum weights (K,) of one row ``lp`` with maximum 0: the compiled
    secular solver, else ``dsyevr`` for the eigenpairs that carry weight,
    else the ``eigh`` reference."""
    if _USE_KERNEL and gamma > 0.0 and lp.shape[0] > 1:
        fn = _kernel.kernel()
        if fn is not None:
            s = lp.reshape(1, -1)
            k = lp.shape[0]
            resp = np.empty((1, k))
            lt = np.empty(1)
            status = np.zeros(1, np.int8)
            fn(s, gamma, resp, lt, status)
            if status[0] == 0 and math.isfinite(lt[0]):
                return resp[0]
    h = _one_point_weights(lp, gamma)
    if h is None:
        h = solve(lp[None, :], gamma, "eigh")[0][0]
    return h
