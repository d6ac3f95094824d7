"""Elementary planar motion shared across the package.

:func:`min_jerk` is the minimum-jerk progress profile (at rest at both ends),
:func:`min_jerk_rate` its derivative, :func:`rotation_2d` the rotation matrix of
the plane and :func:`hermite_path` the cubic Hermite curve between two planar
poses. Each is written here once and used by the writing code, the
experiments and the benchmarks.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["min_jerk", "min_jerk_rate", "rotation_2d", "hermite_path"]


def min_jerk(s: ArrayLike) -> np.ndarray:
    """Minimum-jerk progress ``10 s^3 - 15 s^4 + 6 s^5`` at the phases ``s``.

    The timing law of the lazy figure-8 (Eq. :math:numref:`eq-robot-fig8` of the
    chapter :doc:`/notebooks/robot`) and of the synthesised strokes of Part IV.

    ``s`` runs from 0 (start) to 1 (end); the progress has zero velocity and
    acceleration at both ends. Values of ``s`` outside [0, 1] are not clipped.

    Examples
    --------
    >>> min_jerk([0.0, 0.5, 1.0]).tolist()
    [0.0, 0.5, 1.0]
    """
    s = np.asarray(s, dtype=float)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def min_jerk_rate(s: ArrayLike) -> np.ndarray:
    """Derivative of :func:`min_jerk` with respect to the phase: ``30 s^2 (1 - s)^2``."""
    s = np.asarray(s, dtype=float)
    return 30.0 * s**2 * (1.0 - s) ** 2


def rotation_2d(angle: ArrayLike) -> np.ndarray:
    """Rotation matrix of the plane by ``angle`` radians (counter-clockwise).

    Returns an array of shape ``angle.shape + (2, 2)``.

    Examples
    --------
    >>> np.round(rotation_2d(np.pi / 2) @ [1.0, 0.0], 12).tolist()
    [0.0, 1.0]
    """
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)


def hermite_path(pose0: ArrayLike, pose1: ArrayLike, s: ArrayLike, tangent: float) -> np.ndarray:
    """Cubic Hermite curve from ``pose0`` to ``pose1`` at phases ``s`` in [0, 1]; (T, 2).

    A pose is ``(x, y, heading)``; the curve leaves ``pose0`` and reaches
    ``pose1`` along their headings, with tangents of length ``tangent``.
    """
    p0, p1 = np.asarray(pose0, dtype=float), np.asarray(pose1, dtype=float)
    s = np.asarray(s, dtype=float)
    h00, h01 = 2 * s**3 - 3 * s**2 + 1, -2 * s**3 + 3 * s**2
    h10, h11 = s**3 - 2 * s**2 + s, s**3 - s**2
    d0 = tangent * rotation_2d(p0[2])[:, 0]
    d1 = tangent * rotation_2d(p1[2])[:, 0]
    return (np.outer(h00, p0[:2]) + np.outer(h01, p1[:2])
            + np.outer(h10, d0) + np.outer(h11, d1))
