"""A symmetric matrix reduced to a band by an orthogonal similarity, and banded Cholesky solves.

LAPACK's ``dsytrd_sy2sb`` (the band-reduction stage [1]_ of its two-stage
tridiagonalisation) writes a symmetric ``A`` as ``A = Q B Q^T`` with ``B``
symmetric of half-bandwidth ``kd`` and ``Q`` a product of ``n - kd``
Householder reflectors, in ``4/3 n^3`` flops that run almost entirely in
level-3 BLAS (``dsyr2k``, ``dsymm``, ``dgemm``). Every matrix
``a A + I`` then shares the factor ``Q``: ``a A + I = Q (a B + I) Q^T``,
and ``a B + I`` is banded, so its Cholesky factor costs ``n kd^2`` flops
and a solve with it ``4 n kd``. This is what the multi-task GP needs to
condition on the data at ``m`` scales ``a = lf_i`` of one input kernel
matrix: one reduction instead of ``m`` Cholesky factorisations of
``n x n`` matrices.

scipy does not wrap ``dsytrd_sy2sb``; it is looked up by name in the BLAS
libraries that numpy and scipy have loaded
(``lfdtext._threads.blas_library_paths``), and
:func:`band_reduction_available` says whether it was found. The other
routines are the ones scipy publishes in ``scipy.linalg.cython_lapack``,
called through :func:`~lfdtext.gp._common._routine` so that they release
the GIL.

References
----------
.. [1] Bischof, C. H., Lang, B. and Sun, X. (2000). A framework for
   symmetric band reduction. *ACM Transactions on Mathematical Software*
   26(4), 581-601.
"""
from __future__ import annotations

import ctypes
import functools
from typing import Any

import numpy as np

from lfdtext._threads import blas_library_paths
from lfdtext.gp._common import _fortran_matrix, _int, _routine

__all__: list[str] = []


def _int64(value: int) -> Any:
    # an 8-byte integer serves a library built with 4-byte integers as well
    # (little-endian: the low four bytes come first) as one built with 8-byte
    # ones, so the routine found by name can be called without knowing which
    return ctypes.byref(ctypes.c_int64(value))


@functools.cache
def _sy2sb() -> Any:
    """``dsytrd_sy2sb`` from a loaded BLAS library, or ``None`` if none exports it."""
    for path in blas_library_paths():
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        # scipy's own OpenBLAS prefixes its symbols with "scipy_" (the build
        # that numpy ships adds a "64_" suffix as well and is not needed)
        for name in ("scipy_dsytrd_sy2sb_", "dsytrd_sy2sb_"):
            routine = getattr(library, name, None)
            if routine is not None:
                routine.restype = None
                return routine
    return None


def band_reduction_available() -> bool:
    """Whether a BLAS library in this process provides LAPACK's ``dsytrd_sy2sb``."""
    return _sy2sb() is not None


def reduce_to_band(A: np.ndarray, kd: int) -> tuple[np.ndarray, np.ndarray]:
    """``A = Q B Q^T`` with ``B`` of half-bandwidth ``kd``, computed in place in ``A``.

    Parameters
    ----------
    A : ndarray of shape (n, n)
        Symmetric, C-ordered, float64 and writeable; overwritten by the
        Householder vectors of ``Q`` (read them with :func:`apply_q`).
    kd : int
        Half-bandwidth, ``1 <= kd < n``.

    Returns
    -------
    band : ndarray of shape (kd + 1, n), Fortran-ordered
        ``B`` in LAPACK's lower band storage: ``band[d, j] = B[j + d, j]``.
    tau : ndarray of shape (n - kd,)
        The scalar factors of the reflectors.
    """
    routine = _sy2sb()
    if routine is None:
        raise RuntimeError("no loaded LAPACK provides dsytrd_sy2sb")
    n = A.shape[0]
    if A.shape != (n, n) or not A.flags.c_contiguous:
        raise ValueError(f"A must be a C-ordered square array, got shape {A.shape}")
    if not 1 <= kd < n:
        raise ValueError(f"kd must satisfy 1 <= kd < n = {n}, got {kd}")
    F = A.T  # the same symmetric matrix, Fortran-ordered: factored without a copy
    _fortran_matrix(F, "A")
    band = np.zeros((kd + 1, n), order="F")
    tau = np.zeros(n - kd)
    info = ctypes.c_int64(0)
    query = np.zeros(1)

    def call(work: np.ndarray, lwork: int) -> None:
        routine(b"L", _int64(n), _int64(kd), ctypes.c_void_p(F.ctypes.data), _int64(n),
                ctypes.c_void_p(band.ctypes.data), _int64(kd + 1),
                ctypes.c_void_p(tau.ctypes.data), ctypes.c_void_p(work.ctypes.data),
                _int64(lwork), ctypes.byref(info))

    call(query, -1)
    call(np.empty(max(int(query[0]), 1)), max(int(query[0]), 1))
    if info.value != 0:
        raise np.linalg.LinAlgError(f"dsytrd_sy2sb failed with info = {info.value}")
    return band, tau


def apply_q(A: np.ndarray, tau: np.ndarray, Z: np.ndarray, *, transpose: bool) -> None:
    """``Z <- Q^T Z`` (``transpose``) or ``Z <- Q Z`` in place, ``Q`` from :func:`reduce_to_band`.

    ``Z`` is a Fortran-ordered float64 array of shape (n,) or (n, k). ``Q``
    acts on rows ``kd`` to ``n - 1`` only, as a product of ``n - kd``
    reflectors stored like a QR factorisation's below the ``kd``-th
    subdiagonal, so it is applied by LAPACK's ``dormqr`` to that part of
    ``Z`` (``4 (n - kd)^2 k`` flops).
    """
    n = A.shape[0]
    kd = n - tau.shape[0]
    F = A.T
    rows, k, ldz = _fortran_matrix(Z, "Z")
    if rows != n:
        raise ValueError(f"Z must have {n} rows, got {rows}")
    m = n - kd
    a = ctypes.c_void_p(F.ctypes.data + 8 * kd)  # F[kd:, :n - kd], leading dimension n
    c = ctypes.c_void_p(Z.ctypes.data + 8 * kd)  # Z[kd:]
    trans = b"T" if transpose else b"N"
    info = ctypes.c_int(0)
    query = np.zeros(1)
    dormqr = _routine("cython_lapack", "dormqr")

    def call(work: np.ndarray, lwork: int) -> None:
        dormqr(b"L", trans, _int(m), _int(k), _int(m), a, _int(n),
               ctypes.c_void_p(tau.ctypes.data), c, _int(ldz),
               ctypes.c_void_p(work.ctypes.data), _int(lwork), ctypes.byref(info))

    call(query, -1)
    call(np.empty(max(int(query[0]), 1)), max(int(query[0]), 1))
    if info.value != 0:
        raise np.linalg.LinAlgError(f"dormqr failed with info = {info.value}")


def band_cholesky(band: np.ndarray) -> int:
    """Lower Cholesky factor of a banded matrix in place (LAPACK ``dpbtrf``), GIL released.

    ``band`` is Fortran-ordered, of shape (kd + 1, n), in lower band
    storage. Returns LAPACK's ``info`` (0 on success).
    """
    kd1, n, ld = _fortran_matrix(band, "band")
    info = ctypes.c_int(0)
    _routine("cython_lapack", "dpbtrf")(b"L", _int(n), _int(kd1 - 1),
                                        ctypes.c_void_p(band.ctypes.data), _int(ld),
                                        ctypes.byref(info))
    return info.value


def band_solve(factor: np.ndarray, B: np.ndarray, *, half: bool = False) -> None:
    """``B <- (L L^T)^{-1} B``, or ``B <- L^{-1} B`` with ``half``, in place, GIL released.

    ``factor`` holds ``L`` as :func:`band_cholesky` leaves it; ``B`` is a
    Fortran-ordered float64 array of shape (n,) or (n, k). LAPACK's
    ``dpbtrs`` and ``dtbtrs``, ``4 n kd k`` or ``2 n kd k`` flops.
    """
    kd1, n, ld = _fortran_matrix(factor, "factor")
    rows, k, ldb = _fortran_matrix(B, "B")
    if rows != n:
        raise ValueError(f"B must have {n} rows, got {rows}")
    info = ctypes.c_int(0)
    a, b = ctypes.c_void_p(factor.ctypes.data), ctypes.c_void_p(B.ctypes.data)
    if half:
        _routine("cython_lapack", "dtbtrs")(b"L", b"N", b"N", _int(n), _int(kd1 - 1), _int(k),
                                            a, _int(ld), b, _int(ldb), ctypes.byref(info))
    else:
        _routine("cython_lapack", "dpbtrs")(b"L", _int(n), _int(kd1 - 1), _int(k),
                                            a, _int(ld), b, _int(ldb), ctypes.byref(info))
    if info.value != 0:
        raise np.linalg.LinAlgError(f"banded solve failed with info = {info.value}")
