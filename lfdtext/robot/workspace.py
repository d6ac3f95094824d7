"""Where the robot writes: a tilted writing pad in front of the arm, and paths on it.

Pad coordinates are metres: ``u`` to the right and ``v`` up the pad as seen by
a writer standing behind the robot (the robot faces the world ``+x`` axis), with
the origin at the pad's centre. A height ``lift`` above the pad moves along the
pad's normal.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfdtext.validation import check_array, check_float, check_int, check_rows

__all__ = ["WritingPad", "default_pad", "lazy_figure8", "glyph_to_pad", "pad_to_glyph", "GLYPH_CENTRE"]

#: Centre of the Make-Me-a-Hanzi glyph box (1024 units square, y up, top-left corner at (0, 900)).
GLYPH_CENTRE = np.array([512.0, 900.0 - 512.0])


def _tilted_frame(tilt: float) -> np.ndarray:
    """Columns (u, v, normal) of a pad facing the robot, far edge raised by ``tilt`` rad."""
    c, s = np.cos(tilt), np.sin(tilt)
    u = np.array([0.0, -1.0, 0.0])
    v = np.array([c, 0.0, s])
    n = np.cross(u, v)  # (-s, 0, c): up and towards the robot
    return np.column_stack([u, v, n])


@dataclass
class WritingPad:
    """A flat rectangular pad, placed in the world by a centre and a rotation.

    Parameters
    ----------
    centre : array_like of shape (3,), default (0.6, 0, 0.25)
        World position (m) of the pad's centre.
    tilt : float, default 25 degrees (in rad)
        Angle of the pad to the horizontal: its far edge (away from the
        robot) is raised, like a writing slope. Ignored if ``rotation`` is given.
    size : (float, float), default (0.297, 0.21)
        Width (along ``u``) and height (along ``v``) in m (A4, landscape).
    rotation : array_like of shape (3, 3), optional
        Columns are the world directions of ``u``, ``v`` and the pad normal;
        overrides ``tilt``.

    Attributes
    ----------
    rotation : ndarray of shape (3, 3)
        The pad's orientation (set from ``tilt`` when not given).

    The unit normal of the writing surface is the property :attr:`normal`.
    """

    centre: Any = field(default_factory=lambda: np.array([0.6, 0.0, 0.25]))
    tilt: float = float(np.deg2rad(25.0))
    size: tuple[float, float] = (0.297, 0.21)
    rotation: Any = None

    def __post_init__(self) -> None:
        self.centre = check_array(self.centre, "centre", ndim=1)
        if self.centre.shape != (3,):
            raise ValueError(f"centre must have 3 entries, got shape {self.centre.shape}")
        self.tilt = check_float(self.tilt, "tilt", minimum=-np.pi / 2, maximum=np.pi / 2)
        size = check_array(self.size, "size", ndim=1)
        if size.shape != (2,) or np.any(size <= 0):
            raise ValueError(f"size must be two positive lengths, got {self.size!r}")
        self.size = (float(size[0]), float(size[1]))
        if self.rotation is None:
            self.rotation = _tilted_frame(self.tilt)
        else:
            R = check_array(self.rotation, "rotation", ndim=2, n_columns=3)
            if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                    or np.linalg.det(R) < 0:
                raise ValueError("rotation must be a 3x3 rotation matrix")
            self.rotation = R

    @property
    def u_axis(self) -> np.ndarray:
        """World direction of the pad's ``u`` (rightward) axis."""
        return self.rotation[:, 0].copy()

    @property
    def v_axis(self) -> np.ndarray:
        """World direction of the pad's ``v`` (upward) axis."""
        return self.rotation[:, 1].copy()

    @property
    def normal(self) -> np.ndarray:
        """Unit normal of the writing surface, pointing towards the pen."""
        return self.rotation[:, 2].copy()

    @property
    def pen_axis(self) -> np.ndarray:
        """Direction of the pen (from flange to tip) when held perpendicular to the pad."""
        return -self.normal

    def pen_orientation(self) -> np.ndarray:
        """Tool-frame rotation for writing: z into the pad, x along ``u``.

        Returns
        -------
        ndarray of shape (3, 3)
            Columns ``(u, -v, -normal)``: a right-handed frame whose z axis
            (the pen) is perpendicular to the pad.
        """
        R = self.rotation
        return np.column_stack([R[:, 0], -R[:, 1], -R[:, 2]])

    def to_world(self, points_uv: Any, lift: Any = 0.0) -> np.ndarray:
        """Map pad coordinates (and heights above the pad) to world positions.

        Parameters
        ----------
        points_uv : array_like of shape (N, 2) or (2,)
            Pad coordinates in m, origin at the pad centre.
        lift : float or array_like of shape (N,), default 0.0
            Height above the surface along :attr:`normal` (m).

        Returns
        -------
        ndarray of shape (N, 3) or (3,)
        """
        P, single = check_rows(points_uv, "points_uv", 2)
        h = check_array(lift, "lift", ndim=(0, 1), min_rows=0)
        if h.ndim == 1 and h.shape[0] != P.shape[0]:
            raise ValueError(f"lift must be a scalar or have {P.shape[0]} entries, "
                             f"got shape {h.shape}")
        h = np.broadcast_to(h, (P.shape[0],))
        R = self.rotation
        out = self.centre + P[:, :1] * R[:, 0] + P[:, 1:2] * R[:, 1] + h[:, None] * R[:, 2]
        return out[0] if single else out

    def to_pad(self, positions: Any) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`to_world`: pad coordinates and heights of world points.

        Returns
        -------
        points_uv : ndarray of shape (N, 2)
        lift : ndarray of shape (N,)
        """
        X = check_array(positions, "positions", ndim=2, n_columns=3)
        local = (X - self.centre) @ self.rotation
        return local[:, :2], local[:, 2]

    def corners(self) -> np.ndarray:
        """World positions of the four corners, shape (4, 3), counter-clockwise in (u, v)."""
        w, h = self.size
        uv = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
        return self.to_world(uv)

    def contains(self, points_uv: Any) -> np.ndarray:
        """Whether pad coordinates lie on the pad, shape (N,)."""
        P = check_array(points_uv, "points_uv", ndim=2, n_columns=2)
        w, h = self.size
        return (np.abs(P[:, 0]) <= w / 2) & (np.abs(P[:, 1]) <= h / 2)


def default_pad() -> WritingPad:
    """The book's pad: A4 landscape, centred 0.6 m in front of the base, 0.25 m up, tilted 25°."""
    return WritingPad()


def lazy_figure8(n: int, width: float = 0.2, height: float = 0.1,
                 n_loops: int = 1) -> np.ndarray:
    """A lying figure-8 (lemniscate of Gerono) in pad coordinates.

    ``u = (width / 2) sin(s)``, ``v = (height / 2) sin(2 s)`` for ``s`` evenly
    spaced over ``[0, 2 pi n_loops]``: it starts and ends at the pad centre,
    crossing itself there, and its bounding box is ``width`` by ``height``.

    Parameters
    ----------
    n : int
        Number of points (>= 2); the last point repeats the first.
    width, height : float
        Extent in m.
    n_loops : int, default 1
        How many times the figure is traced.

    Returns
    -------
    ndarray of shape (n, 2)

    Notes
    -----
    Samples the curve of the book's equation :math:numref:`eq-robot-fig8`, chapter
    :doc:`The robot </notebooks/robot>`.
    """
    n = check_int(n, "n", minimum=2)
    width = check_float(width, "width", minimum=0.0, strict_minimum=True)
    height = check_float(height, "height", minimum=0.0, strict_minimum=True)
    n_loops = check_int(n_loops, "n_loops", minimum=1)
    s = np.linspace(0.0, 2 * np.pi * n_loops, n)
    return np.column_stack([0.5 * width * np.sin(s), 0.5 * height * np.sin(2 * s)])


def _check_glyph_map(points: Any, name: str, size: Any, origin: Any
                     ) -> tuple[np.ndarray, float, np.ndarray]:
    """Check the points (N, 2), box side and box centre of a glyph/pad map."""
    P = check_array(points, name, ndim=2, n_columns=2)
    size = check_float(size, "size", minimum=0.0, strict_minimum=True)
    o = check_array(origin, "origin", ndim=1)
    if o.shape != (2,):
        raise ValueError(f"origin must have 2 entries, got shape {o.shape}")
    return P, size, o


def glyph_to_pad(points: Any, size: float = 0.06, origin: Any = (0.0, 0.0)) -> np.ndarray:
    """Map Make-Me-a-Hanzi glyph coordinates to pad coordinates.

    The glyph box is 1024 units square with y up and its top-left corner at
    (0, 900); it is scaled to ``size`` m and centred on ``origin``.

    Parameters
    ----------
    points : array_like of shape (N, 2)
        A stroke median as returned by :func:`lfdtext.datasets.load_hanzi`.
    size : float, default 0.06
        Side of the character box on the pad (m).
    origin : array_like of shape (2,), default (0, 0)
        Pad coordinates of the box centre.

    Returns
    -------
    ndarray of shape (N, 2)
    """
    P, size, o = _check_glyph_map(points, "points", size, origin)
    return (P - GLYPH_CENTRE) * (size / 1024.0) + o


def pad_to_glyph(points_uv: Any, size: float = 0.06, origin: Any = (0.0, 0.0)) -> np.ndarray:
    """Inverse of :func:`glyph_to_pad`: pad coordinates back to glyph units.

    Parameters
    ----------
    points_uv : array_like of shape (N, 2)
    size : float, default 0.06
        Side of the character box on the pad (m).
    origin : array_like of shape (2,), default (0, 0)
        Pad coordinates of the box centre.

    Returns
    -------
    ndarray of shape (N, 2)
    """
    P, size, o = _check_glyph_map(points_uv, "points_uv", size, origin)
    return (P - o) * (1024.0 / size) + GLYPH_CENTRE
