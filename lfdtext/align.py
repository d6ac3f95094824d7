"""Time alignment of repeated demonstrations: dynamic time warping and smoothing.

Two demonstrations of the same movement rarely share their timing: one repeat
hesitates where another hurries. Before averaging them (or fitting a time-driven
GMR to them) they are brought onto a common time axis with dynamic time warping
(DTW, Sakoe & Chiba 1978): the monotone pairing of samples that minimises the
summed distance between paired samples,

.. math::

    D_{i,j} = \\lVert a_i - b_j \\rVert + \\min(D_{i-1,j-1},\\, D_{i-1,j},\\, D_{i,j-1}).

The cumulative cost ``D`` is filled one anti-diagonal at a time (all cells of an
anti-diagonal depend only on the two previous ones), so the work is vectorised
over each anti-diagonal.

Public functions
----------------
dtw_path
    Optimal warping path and its cost between two sequences.
dtw_align
    Warp several sequences onto the time axis of a reference.
lowpass
    Zero-phase Butterworth low-pass filter along the time axis.
resample
    Linear resampling of a sequence to a given number of samples.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from lfdtext.validation import check_array, check_float, check_int

__all__ = ["dtw_path", "dtw_align", "lowpass", "resample", "arclength", "resample_arclength"]


def _as_sequence(value: Any, name: str) -> np.ndarray:
    arr = check_array(value, name, ndim=(1, 2), min_rows=1)
    return arr[:, None] if arr.ndim == 1 else arr


def _cumulative_cost(cost: np.ndarray, window: int | None) -> np.ndarray:
    """Fill the DTW cumulative-cost matrix by anti-diagonals; inf outside the band."""
    n, m = cost.shape
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    if window is not None:
        i_idx = np.arange(n)[:, None]
        j_idx = np.arange(m)[None, :]
        # band around the straight line from (0, 0) to (n-1, m-1)
        centre = i_idx * (m - 1) / max(n - 1, 1)
        cost = np.where(np.abs(j_idx - centre) <= window, cost, np.inf)
    # An anti-diagonal of a C-ordered matrix is a strided slice of its flat view
    # (step: the row length minus one), so each diagonal is filled from three
    # shifted slices of D and one of the cost, without index arrays.
    flat, c = D.ravel(), np.ascontiguousarray(cost).ravel()
    w = m + 1                      # row length of D
    for k in range(2, n + m + 1):  # k = i + j in the 1-based padded matrix
        i0, i1 = max(1, k - m), min(n, k - 1)
        f0 = i0 * w + (k - i0)     # flat index of (i0, k - i0) in D
        f1 = i1 * w + (k - i1) + 1
        c0 = (i0 - 1) * m + (k - i0 - 1)
        best = np.minimum(np.minimum(flat[f0 - w - 1:f1 - w - 1:m], flat[f0 - w:f1 - w:m]),
                          flat[f0 - 1:f1 - 1:m])
        flat[f0:f1:m] = c[c0:c0 + (i1 - i0) * (m - 1) + 1:max(m - 1, 1)] + best
    return D


def dtw_path(
    a: np.ndarray,
    b: np.ndarray,
    *,
    window: int | None = None,
) -> tuple[np.ndarray, float]:
    """Dynamic-time-warping alignment of two sequences.

    Parameters
    ----------
    a : array_like of shape (n,) or (n, d)
        First sequence (rows are time steps).
    b : array_like of shape (m,) or (m, d)
        Second sequence, with the same number of columns as ``a``.
    window : int, optional
        Sakoe-Chiba band half-width in samples (around the diagonal from the
        first to the last pair). ``None`` allows any monotone path.

    Returns
    -------
    path : ndarray of int, shape (L, 2)
        Index pairs ``(i, j)``, from ``(0, 0)`` to ``(n-1, m-1)``, each step
        advancing ``i``, ``j`` or both by one.
    cost : float
        Sum of the Euclidean distances ``||a_i - b_j||`` along the path.

    Raises
    ------
    ValueError
        If the inputs are empty, non-finite, have different widths, or the
        band is too narrow to join the two ends.
    """
    A = _as_sequence(a, "a")
    B = _as_sequence(b, "b")
    if A.shape[1] != B.shape[1]:
        raise ValueError(f"a and b must have the same number of columns, got {A.shape[1]} and {B.shape[1]}")
    if window is not None:
        window = check_int(window, "window", minimum=0)
    diff = A[:, None, :] - B[None, :, :]
    cost = np.sqrt(np.einsum("ijd,ijd->ij", diff, diff))
    D = _cumulative_cost(cost, window)
    n, m = cost.shape
    if not np.isfinite(D[n, m]):
        raise ValueError(f"window={window} is too narrow to align sequences of lengths {n} and {m}")
    # backtrack from the end, preferring the diagonal on ties
    i, j = n, m
    path = [(n - 1, m - 1)]
    while (i, j) != (1, 1):
        options = (D[i - 1, j - 1], D[i - 1, j], D[i, j - 1])
        step = int(np.argmin(options))
        if step == 0:
            i, j = i - 1, j - 1
        elif step == 1:
            i -= 1
        else:
            j -= 1
        path.append((i - 1, j - 1))
    return np.array(path[::-1], dtype=np.intp), float(D[n, m])


def dtw_align(
    reference: np.ndarray,
    sequences: Sequence[np.ndarray],
    *,
    window: int | None = None,
    features: slice | Sequence[int] | None = None,
) -> np.ndarray:
    """Warp each sequence onto the time axis of ``reference``.

    Each sequence is paired with the reference by :func:`dtw_path`; every
    reference sample then receives the mean of the sequence samples paired
    with it.

    Parameters
    ----------
    reference : array_like of shape (n,) or (n, d)
        The sequence whose timing is kept.
    sequences : sequence of array_like, each (m_k,) or (m_k, d)
        Sequences to warp (lengths may differ).
    window : int, optional
        Sakoe-Chiba band half-width passed to :func:`dtw_path`.
    features : slice or sequence of int, optional
        Columns used to compute the alignment (default: all). All columns are
        warped.

    Returns
    -------
    ndarray of shape (n_sequences, n, d)
        The warped sequences (``d`` = 1 for 1-D inputs).
    """
    R = _as_sequence(reference, "reference")
    if isinstance(sequences, np.ndarray) and sequences.ndim == R.ndim:
        sequences = [sequences]  # a single (m, d) array
    if len(sequences) == 0:
        raise ValueError("sequences must hold at least one sequence")
    cols = slice(None) if features is None else features
    out = np.empty((len(sequences), R.shape[0], R.shape[1]))
    for k, seq in enumerate(sequences):
        S = _as_sequence(seq, f"sequences[{k}]")
        if S.shape[1] != R.shape[1]:
            raise ValueError(
                f"sequences[{k}] must have {R.shape[1]} column(s), got {S.shape[1]}")
        path, _ = dtw_path(R[:, cols], S[:, cols], window=window)
        sums = np.zeros_like(R)
        counts = np.zeros(R.shape[0])
        np.add.at(sums, path[:, 0], S[path[:, 1]])
        np.add.at(counts, path[:, 0], 1.0)
        out[k] = sums / counts[:, None]
    return out


def lowpass(
    Y: np.ndarray,
    cutoff: float,
    dt: float,
    *,
    order: int = 2,
) -> np.ndarray:
    """Zero-phase Butterworth low-pass filter along the first axis.

    Parameters
    ----------
    Y : array_like of shape (n,) or (n, d)
        Signal sampled every ``dt`` seconds.
    cutoff : float
        Cut-off frequency in Hz, below the Nyquist frequency ``0.5 / dt``.
    dt : float
        Sampling period in seconds.
    order : int, default 2
        Filter order (applied forwards and backwards, so the effective order
        doubles and there is no phase lag).

    Returns
    -------
    ndarray
        Filtered signal, same shape as ``Y``.
    """
    arr = check_array(Y, "Y", ndim=(1, 2), min_rows=1)
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    nyquist = 0.5 / dt
    cutoff = check_float(cutoff, "cutoff", minimum=0.0, strict_minimum=True)
    if cutoff >= nyquist:
        raise ValueError(f"cutoff must be below the Nyquist frequency {nyquist:g} Hz, got {cutoff:g}")
    order = check_int(order, "order", minimum=1, maximum=8)
    # lazy: scipy.signal takes ~0.4 s to import and only this filter needs it
    from scipy.signal import butter, sosfiltfilt

    sos = butter(order, cutoff / nyquist, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), arr.shape[0] - 1)
    if padlen < 1:
        return arr
    return sosfiltfilt(sos, arr, axis=0, padlen=padlen)


def arclength(points: np.ndarray) -> np.ndarray:
    """Cumulative length along a polyline: ``s[0] = 0``, ``s[i]`` the length up to point ``i``."""
    P = check_array(points, "points", ndim=2)
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def resample_arclength(points: np.ndarray, n: int = 100, *, progress: np.ndarray | None = None
                       ) -> np.ndarray:
    """Points along a polyline, evenly spaced in length or at given fractions of it.

    Parameters
    ----------
    points : array_like of shape (N, D)
        The polyline; repeated points are allowed.
    n : int, default 100
        Number of points, evenly spaced from start to end (ignored with ``progress``).
    progress : array_like of shape (M,), optional
        Fractions of the total length in [0, 1] at which to place the points
        (e.g. a minimum-jerk profile).

    Returns
    -------
    ndarray of shape (n, D) or (M, D)
        Linear interpolation of the polyline at those lengths; a polyline of
        zero length gives its first point repeated.
    """
    P = check_array(points, "points", ndim=2)
    if progress is None:
        n = check_int(n, "n", minimum=2)
    else:
        progress = check_array(progress, "progress", ndim=1)
        n = progress.shape[0]
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(P[:1], n, axis=0)
    keep = np.concatenate([[True], seg > 0])
    u = np.linspace(0.0, s[-1], n) if progress is None else progress * s[-1]
    return np.column_stack([np.interp(u, s[keep], P[keep, k]) for k in range(P.shape[1])])


def resample(Y: np.ndarray, n: int) -> np.ndarray:
    """Linearly resample a sequence (rows are samples) to ``n`` evenly spaced samples."""
    arr = _as_sequence(Y, "Y")
    n = check_int(n, "n", minimum=2)
    src = np.linspace(0.0, 1.0, arr.shape[0])
    dst = np.linspace(0.0, 1.0, n)
    if arr.shape[0] == 1:
        return np.repeat(arr, n, axis=0)
    out = np.column_stack([np.interp(dst, src, arr[:, k]) for k in range(arr.shape[1])])
    return out[:, 0] if np.ndim(Y) == 1 else out
