"""Frames of reference for task-parameterised models: checks and local views.

A frame is an invertible matrix ``A`` and an origin ``b``; a point ``x`` seen
from it is ``A^{-1}(x - b)`` (Eq. (1) of :mod:`lfdtext.tpgmm`). This module
validates the frames given with demonstrations or for reproduction and
computes the local views by solving linear systems (never inverting ``A``).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from lfdtext.validation import check_array, check_int, check_magnitude

__all__ = ["local_views", "time_frames"]

_COND_LIMIT = 1.0 / (1e3 * np.finfo(np.float64).eps)   # condition number beyond which A is singular


def _check_demos(X: Any) -> list[np.ndarray]:
    """Demonstrations as a list of fresh (T_m, D) float arrays."""
    if isinstance(X, (list, tuple)):
        if len(X) == 0:
            raise ValueError("X must hold at least one demonstration, got an empty list")
        demos = [check_array(x, f"X[{m}]", ndim=2) for m, x in enumerate(X)]
    else:
        arr = check_array(X, "X", ndim=(2, 3), allow_nonfinite=True)
        if arr.ndim != 3:
            raise ValueError(
                f"X must be 3-D (M demonstrations, T steps, D dimensions) or a list of "
                f"(T_m, D) arrays, got shape {arr.shape}"
            )
        demos = [check_array(x, f"X[{m}]", ndim=2) for m, x in enumerate(arr)]
    d = demos[0].shape[1]
    if d == 0:
        raise ValueError("X must have at least one dimension per point")
    for m, x in enumerate(demos):
        if x.shape[1] != d:
            raise ValueError(
                f"X: every demonstration needs {d} dimension(s) (as X[0]); X[{m}] has {x.shape[1]}"
            )
    return demos


def _check_frames(A: Any, b: Any, lengths: list[int], d: int
                  ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Frames of every demonstration as per-step arrays (T_m, P, D, D) and (T_m, P, D).

    ``A`` and ``b`` may be arrays over all demonstrations, ``(M, P, D, D)`` /
    ``(M, P, D)`` (fixed frames) or ``(M, T, P, D, D)`` / ``(M, T, P, D)``
    (time-varying frames), or lists of per-demonstration arrays of the
    shapes without the leading ``M``.
    """
    m = len(lengths)
    seqA = list(A) if isinstance(A, (list, tuple)) else None
    seqb = list(b) if isinstance(b, (list, tuple)) else None
    if seqA is None:
        arr = check_array(A, "A", ndim=(4, 5))
        seqA = list(arr)
    if seqb is None:
        arr = check_array(b, "b", ndim=(3, 4))
        seqb = list(arr)
    if len(seqA) != m or len(seqb) != m:
        raise ValueError(
            f"A and b need one entry per demonstration ({m}), got {len(seqA)} and {len(seqb)}"
        )
    As, bs = [], []
    n_frames = None
    for j, (Aj, bj, t) in enumerate(zip(seqA, seqb, lengths)):
        Aj = check_array(Aj, f"A[{j}]", ndim=(3, 4), min_rows=0)
        bj = check_array(bj, f"b[{j}]", ndim=(2, 3), min_rows=0)
        if Aj.ndim - bj.ndim != 1:
            raise ValueError(
                f"A[{j}] of shape {Aj.shape} and b[{j}] of shape {bj.shape} do not match: "
                "A needs one more axis than b (the frames' matrices)"
            )
        A_given = Aj
        if Aj.ndim == 3:      # fixed frames
            Aj = np.broadcast_to(Aj, (t,) + Aj.shape)
            bj = np.broadcast_to(bj, (t,) + bj.shape)
        elif Aj.shape[0] != t or bj.shape[0] != t:
            raise ValueError(
                f"time-varying frames of demonstration {j} need {t} steps (as X[{j}]), "
                f"got A[{j}] with {Aj.shape[0]} and b[{j}] with {bj.shape[0]}"
            )
        p = Aj.shape[1]
        if p == 0:
            raise ValueError("A must hold at least one frame (P >= 1), got P = 0")
        if n_frames is None:
            n_frames = p
        if p != n_frames or bj.shape[1] != p:
            raise ValueError(
                f"every demonstration needs the same number of frames: demonstration 0 has "
                f"{n_frames}, demonstration {j} has {p} in A and {bj.shape[1]} in b"
            )
        if Aj.shape[2:] != (d, d) or bj.shape[2:] != (d,):
            raise ValueError(
                f"frames of demonstration {j} must have A of shape (..., {p}, {d}, {d}) and b "
                f"of shape (..., {p}, {d}) for the D = {d} columns of X, got {Aj.shape} and "
                f"{bj.shape}"
            )
        _check_invertible(A_given, f"A[{j}]")    # before broadcasting fixed frames
        As.append(Aj)
        bs.append(bj)
    return As, bs


def _check_invertible(A: np.ndarray, name: str) -> None:
    """Raise ValueError if some matrix of the stack ``A`` (..., D, D) is (nearly) singular."""
    flat = A.reshape(-1, A.shape[-2], A.shape[-1])
    s = np.linalg.svd(flat, compute_uv=False)
    bad = s[:, -1] <= s[:, 0] / _COND_LIMIT
    if np.any(bad):
        raise ValueError(
            f"{name} must hold invertible frame matrices; one has singular values "
            f"{s[np.flatnonzero(bad)[0]].tolist()}"
        )


def local_views(X: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Local views ``z_p = A_p^{-1}(x - b_p)`` of points in every frame, Eq. (1).

    Parameters
    ----------
    X : ndarray of shape (N, D)
    A : ndarray of shape (N, P, D, D) or (P, D, D)
    b : ndarray of shape (N, P, D) or (P, D)

    Returns
    -------
    ndarray of shape (P, N, D)
        Solved with :func:`numpy.linalg.solve` (no explicit inverse).
    """
    diff = X[:, None, :] - b
    z = np.linalg.solve(A, diff[..., None])[..., 0]
    return np.ascontiguousarray(np.swapaxes(z, 0, 1))


def _check_query_frames(A: Any, b: Any, n_frames: int, d: int, n_rows: int | None = None
                        ) -> tuple[np.ndarray, np.ndarray, bool]:
    """New frames for reproduction: fixed ``(P, D, D)``/``(P, D)`` or one per row
    ``(N, P, D, D)``/``(N, P, D)``. Returns the arrays and whether they vary."""
    A = check_array(A, "A", ndim=(3, 4), min_rows=0)
    b = check_array(b, "b", ndim=(2, 3), min_rows=0)
    # A Sigma A^T must stay finite, and an origin beyond 1e150 leaves no digits
    # for the spread of the components (their means coincide in float64)
    check_magnitude(A, "A", 1e100)
    check_magnitude(b, "b", hint=" (express the frames relative to a nearer origin)")
    varying = A.ndim == 4
    if b.ndim != A.ndim - 1:
        raise ValueError(f"A of shape {A.shape} and b of shape {b.shape} do not match")
    shape_A = A.shape[1:] if varying else A.shape
    shape_b = b.shape[1:] if varying else b.shape
    if shape_A != (n_frames, d, d) or shape_b != (n_frames, d):
        raise ValueError(
            f"A and b must describe the model's {n_frames} frame(s) in D = {d}: expected "
            f"A (..., {n_frames}, {d}, {d}) and b (..., {n_frames}, {d}), got {A.shape} and "
            f"{b.shape}"
        )
    if varying:
        if A.shape[0] != b.shape[0] or (n_rows is not None and A.shape[0] != n_rows):
            raise ValueError(
                f"time-varying frames need one A and b per query row ({n_rows}), got "
                f"{A.shape[0]} and {b.shape[0]}"
            )
    _check_invertible(A, "A")
    smallest = float(np.abs(A).max(axis=(-2, -1), initial=0.0).min(initial=np.inf))
    if smallest < 1e-100:
        raise ValueError(f"A holds a frame matrix whose entries are at most {smallest:.3g} in "
                         "magnitude: its projected covariances A Sigma A^T underflow float64 "
                         "(the limit is 1e-100); rescale A")
    return A, b, varying


def _prepare(X: Any, A: Any, b: Any) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Checked data: stacked points (N, D), their local views (P, N, D), demo lengths."""
    demos = _check_demos(X)
    lengths = [x.shape[0] for x in demos]
    d = demos[0].shape[1]
    As, bs = _check_frames(A, b, lengths, d)
    Xs = np.concatenate(demos, axis=0)
    b_all = np.concatenate(bs, axis=0)
    check_magnitude(Xs, "X")
    check_magnitude(b_all, "b", hint=" (move the origin of the data closer to the frames)")
    with np.errstate(over="ignore", invalid="ignore"):
        Z = local_views(Xs, np.concatenate(As, axis=0), b_all)
    if not np.all(np.isfinite(Z)):
        raise ValueError("the local views A^-1 (X - b) overflow float64: A holds matrices "
                         "too close to zero for the scale of X and b; rescale X or the frames")
    check_magnitude(Z, "the local views A^-1 (X - b)",
                    remedy="rescale the frame matrices A (they are too close to zero for this "
                    "scale of X and b), or X and b")
    return Xs, Z, lengths


def time_frames(A: Any, b: Any, n_in: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Frames that leave the first ``n_in`` dimensions (e.g. time) unchanged.

    Returns ``blockdiag(I_{n_in}, A)`` and ``(0, b)``, the frames of a
    time-driven model whose data are ``[t, x]``: the frame moves and turns
    the spatial part only.

    Parameters
    ----------
    A : array_like of shape (..., D_s, D_s)
    b : array_like of shape (..., D_s)
    n_in : int, default 1

    Returns
    -------
    A_full : ndarray of shape (..., n_in + D_s, n_in + D_s)
    b_full : ndarray of shape (..., n_in + D_s)
    """
    A = check_array(A, "A", ndim=tuple(range(2, 7)))
    b = check_array(b, "b", ndim=tuple(range(1, 6)))
    n_in = check_int(n_in, "n_in", minimum=0)
    ds = A.shape[-1]
    if A.shape[-2] != ds or b.shape[-1] != ds or A.shape[:-2] != b.shape[:-1]:
        raise ValueError(f"A must be (..., D, D) and b (..., D) with the same leading axes, "
                         f"got {A.shape} and {b.shape}")
    Af = np.zeros(A.shape[:-2] + (n_in + ds, n_in + ds))
    Af[..., np.arange(n_in), np.arange(n_in)] = 1.0
    Af[..., n_in:, n_in:] = A
    bf = np.concatenate([np.zeros(b.shape[:-1] + (n_in,)), b], axis=-1)
    return Af, bf
