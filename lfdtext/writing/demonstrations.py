"""Synthetic teaching sessions: a person guiding the iiwa's pen over a pad.

The paper's data are the pen tip's pose ``(X, Y, Z, A, B, C)`` recorded at a
fixed rate while the demonstrator writes the first half of the poem, lifting
the pen after each stroke. :func:`synthesize_session` rebuilds such a record
from the real stroke medians of Make Me a Hanzi: each stroke is smoothed
(a hand rounds corners), timed with a minimum-jerk speed profile along its
length, perturbed a little differently at every repeat (size, slant,
position, a slow wobble of the path, speed, lift height), joined to the next
stroke by a pen lift through the air, and finally passed through the robot:
inverse kinematics of the pen-tip path, joint-encoder noise, forward
kinematics. The record is then what the robot would report.

:func:`pen_path` (strokes in, timed pen-tip path with lifts out) is shared
with the playback of generated characters.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from scipy.ndimage import gaussian_filter1d

from lfdtext.align import arclength, resample_arclength
from lfdtext.datasets import POEM_TAUGHT, load_hanzi_medians
from lfdtext.planar import min_jerk as planar_min_jerk
from lfdtext.planar import rotation_2d
from lfdtext.robot import default_pad, glyph_to_pad
from lfdtext.robot.workspace import pad_to_glyph
from lfdtext.validation import check_array, check_float, check_int, check_random_state

__all__ = [
    "PenPath",
    "TeachingSession",
    "min_jerk",
    "pen_path",
    "poem_layout",
    "euler_zyx",
    "synthesize_session",
]

def min_jerk(n: int) -> np.ndarray:
    """Minimum-jerk progress (:func:`lfdtext.planar.min_jerk`) at ``n`` evenly spaced times in [0, 1]."""
    return planar_min_jerk(np.linspace(0.0, 1.0, check_int(n, "n", minimum=1)))


def poem_layout(n_chars: int, char_size: float = 0.045, per_row: int = 5,
                pitch: float = 1.15) -> np.ndarray:
    """Pad-coordinate centres of ``n_chars`` character boxes, left to right, rows top down."""
    n_chars = check_int(n_chars, "n_chars", minimum=1)
    per_row = check_int(per_row, "per_row", minimum=1)
    rows = int(np.ceil(n_chars / per_row))
    cols = min(per_row, n_chars)
    i = np.arange(n_chars)
    step = pitch * char_size
    u = (i % per_row - (cols - 1) / 2.0) * step
    v = ((rows - 1) / 2.0 - i // per_row) * step
    return np.column_stack([u, v])


def euler_zyx(R: np.ndarray) -> np.ndarray:
    """KUKA-style Euler angles ``(A, B, C)`` with ``R = Rz(A) Ry(B) Rx(C)``; (N, 3) for (N, 3, 3)."""
    R = np.asarray(R, float)
    A = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    B = np.arctan2(-R[..., 2, 0], np.hypot(R[..., 0, 0], R[..., 1, 0]))
    C = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    return np.stack([A, B, C], axis=-1)


@dataclass
class PenPath:
    """A timed pen-tip path on a pad.

    Attributes
    ----------
    t : ndarray of shape (N,)
    uv : ndarray of shape (N, 2)
        Pad coordinates (m).
    height : ndarray of shape (N,)
        Height above the pad (m); 0 while writing.
    label : ndarray of int, shape (N,)
        Index of the stroke being written, -1 while the pen is in the air.
    """

    t: np.ndarray
    uv: np.ndarray
    height: np.ndarray
    label: np.ndarray

    @property
    def strokes(self) -> list[tuple[int, int]]:
        """Ground-truth pen-down intervals ``(start, stop)`` in stroke order."""
        out = []
        for k in range(int(self.label.max()) + 1):
            idx = np.flatnonzero(self.label == k)
            out.append((int(idx[0]), int(idx[-1]) + 1))
        return out


def _densify(P: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline at points about ``spacing`` apart along its length (its first point if it has none)."""
    length = arclength(P)[-1]
    if length <= 0:
        return P[:1].copy()
    return resample_arclength(P, max(int(np.ceil(length / spacing)) + 1, 2))


def pen_path(
    strokes_uv: Sequence[np.ndarray],
    *,
    rate: float = 100.0,
    speed: float | Sequence[float] = 0.06,
    lift: float | Sequence[float] = 0.012,
    lift_time: float = 0.15,
    touchdown_time: float = 0.3,
    travel_speed: float = 0.15,
    pause: float = 0.05,
    rounding: float = 0.0,
    timed: bool = False,
) -> PenPath:
    """Join strokes into one timed pen path with a lift between consecutive strokes.

    Parameters
    ----------
    strokes_uv : sequence of array_like, each (n_k, 2)
        Stroke centre lines in pad coordinates (m), in writing order.
    rate : float, default 100
        Sampling rate (Hz).
    speed : float or sequence of float, default 0.06
        Mean writing speed (m/s), per stroke if a sequence.
    lift : float or sequence of float, default 0.012
        Height (m) of the pen lift after each stroke (per lift if a sequence).
    lift_time, touchdown_time : float
        Durations (s) of raising the pen and of lowering it onto the pad; a
        long ``touchdown_time`` is a gentle touch-down.
    travel_speed : float, default 0.15
        Speed (m/s) of the move through the air.
    pause : float, default 0.05
        Rest (s) on the pad before and after each stroke.
    rounding : float, default 0
        Standard deviation (m) of a Gaussian smoothing along the stroke (a
        hand rounds the medians' corners); 0 keeps the path.
    timed : bool, default False
        If True the strokes are already sampled at ``rate`` (e.g. DMP
        rollouts) and are used as they are; otherwise they are re-timed with
        a minimum-jerk profile along their length.

    Returns
    -------
    PenPath
    """
    rate = check_float(rate, "rate", minimum=0.0, strict_minimum=True)
    n_strokes = len(strokes_uv)
    if n_strokes == 0:
        raise ValueError("strokes_uv must hold at least one stroke")
    S = [check_array(s, f"strokes_uv[{i}]", ndim=2, n_columns=2) for i, s in enumerate(strokes_uv)]
    speeds, lifts = _speeds_and_lifts(speed, lift, n_strokes)
    air = _AirMove(
        rate=rate,
        lift_time=check_float(lift_time, "lift_time", minimum=0.0, strict_minimum=True),
        touchdown_time=check_float(touchdown_time, "touchdown_time", minimum=0.0,
                                   strict_minimum=True),
        travel_speed=check_float(travel_speed, "travel_speed", minimum=0.0,
                                 strict_minimum=True))
    pause = check_float(pause, "pause", minimum=0.0)
    rounding = check_float(rounding, "rounding", minimum=0.0)

    pieces_uv: list[np.ndarray] = []
    pieces_h: list[np.ndarray] = []
    pieces_l: list[np.ndarray] = []

    def add(uv: np.ndarray, h: np.ndarray, label: int) -> None:
        pieces_uv.append(uv)
        pieces_h.append(h)
        pieces_l.append(np.full(len(h), label, dtype=int))

    # approach from above the first stroke's start
    uv, h = air(S[0][0], S[0][0], lifts[0], up=False, down=True)
    add(uv, h, -1)
    n_pause = max(int(round(pause * rate)), 0)
    for k, P in enumerate(S):
        stroke = P if timed else _retimed_stroke(P, speeds[k], rate, rounding)
        if n_pause:
            stroke = np.vstack([np.repeat(stroke[:1], n_pause, 0), stroke,
                                np.repeat(stroke[-1:], n_pause, 0)])
        add(stroke[1:] if pieces_uv else stroke, np.zeros(len(stroke) - (1 if pieces_uv else 0)), k)
        nxt = S[k + 1][0] if k + 1 < n_strokes else stroke[-1]
        uv, h = air(stroke[-1], nxt, lifts[k + 1], up=True, down=k + 1 < n_strokes)
        add(uv[1:], h[1:], -1)
    uv = np.vstack(pieces_uv)
    h = np.concatenate(pieces_h)
    label = np.concatenate(pieces_l)
    return PenPath(np.arange(len(h)) * (1.0 / rate), uv, h, label)


def _speeds_and_lifts(speed: Any, lift: Any, n_strokes: int) -> tuple[np.ndarray, np.ndarray]:
    """The checked writing speed of each stroke and lift height before each
    stroke and after the last, for :func:`pen_path`."""
    speeds = check_array(speed, "speed", ndim=(0, 1), min_rows=0)
    lifts = check_array(lift, "lift", ndim=(0, 1), min_rows=0)
    if speeds.ndim == 1 and speeds.shape[0] != n_strokes:
        raise ValueError(f"speed must be a number or have {n_strokes} entries, got {speeds.shape[0]}")
    if lifts.ndim == 1 and lifts.shape[0] != n_strokes + 1:
        raise ValueError(f"lift must be a number or have {n_strokes + 1} entries "
                         f"(one before each stroke and one after the last), got {lifts.shape[0]}")
    if np.any(speeds <= 0):
        raise ValueError("speed must be > 0")
    if np.any(lifts < 0):
        raise ValueError("lift must be >= 0")
    return np.broadcast_to(speeds, (n_strokes,)), np.broadcast_to(lifts, (n_strokes + 1,))


def _samples(duration: float, rate: float) -> int:
    """Samples of a piece lasting ``duration`` seconds at ``rate`` (at least 2)."""
    return max(int(round(duration * rate)), 2)


def _retimed_stroke(P: np.ndarray, speed: float, rate: float, rounding: float) -> np.ndarray:
    """A stroke resampled at ``rate`` with a minimum-jerk profile along its
    length at mean ``speed`` (plus a quarter second), after an optional
    Gaussian rounding of its corners that keeps its ends in place."""
    dense = _densify(P, 2e-4)
    if rounding > 0 and len(dense) > 3:
        sig = rounding / 2e-4
        sm = gaussian_filter1d(dense, sig, axis=0, mode="nearest")
        # keep the ends where they are: blend the smoothing in
        w = np.minimum(1.0, np.minimum(np.arange(len(dense)), np.arange(len(dense))[::-1]) / (2 * sig))
        dense = dense + w[:, None] * (sm - dense)
    length = float(np.linalg.norm(np.diff(dense, axis=0), axis=1).sum())
    n = _samples(0.25 + length / speed, rate)
    return resample_arclength(dense, progress=min_jerk(n))


@dataclass(frozen=True)
class _AirMove:
    """The pen's moves through the air of :func:`pen_path`: raised over
    ``lift_time``, carried at ``travel_speed`` and lowered over
    ``touchdown_time``, each with a minimum-jerk profile."""

    rate: float
    lift_time: float
    touchdown_time: float
    travel_speed: float

    def __call__(self, a: np.ndarray, b: np.ndarray, h_up: float, up: bool, down: bool
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Pad coordinates and heights of the move from ``a`` to ``b`` at
        height ``h_up``, rising first if ``up`` and landing if ``down``."""
        dt = 1.0 / self.rate
        dist = float(np.linalg.norm(b - a))
        t_up = self.lift_time if up else 0.0
        t_dn = self.touchdown_time if down else 0.0
        t_mv = max(dist / self.travel_speed, 0.1)
        n = _samples(t_up + t_mv + t_dn, self.rate)
        tt = np.arange(n) * dt
        T = (n - 1) * dt
        h = np.full(n, h_up)
        if up:
            k = tt < t_up
            x = tt[k] / t_up
            h[k] = h_up * planar_min_jerk(x)
        if down:
            k = tt > T - t_dn
            x = (T - tt[k]) / t_dn
            h[k] = h_up * planar_min_jerk(x)
        t0, t1 = 0.6 * t_up, T - 0.6 * t_dn
        x = np.clip((tt - t0) / max(t1 - t0, dt), 0.0, 1.0)
        prog = planar_min_jerk(x)
        uv = a + prog[:, None] * (b - a)
        return uv, h


@dataclass
class TeachingSession:
    """A recorded (synthetic) teaching session.

    Attributes
    ----------
    text : str
        The characters written, in order (each ``repeats`` times).
    repeats : int
    rate : float
        Sampling rate (Hz).
    t : ndarray of shape (N,)
    pose : ndarray of shape (N, 6)
        Pen-tip ``X, Y, Z`` (m, world) and Euler angles ``A, B, C`` (rad, ZYX).
    q : ndarray of shape (N, 7) or None
        Joint angles (with encoder noise) if the robot was used.
    pad : WritingPad
    char_size : float
        Side of a character box on the pad (m).
    centres : ndarray of shape (len(text), 2)
        Pad coordinates of the character boxes.
    true_strokes : list of (int, int)
        Ground-truth pen-down intervals.
    stroke_char, stroke_number, stroke_repeat : ndarray of int
        For each true stroke: index of its character in ``text``, its index
        within the character and the repeat it belongs to.
    truth : PenPath
        The designed path before the robot and the noise.
    """

    text: str
    repeats: int
    rate: float
    t: np.ndarray
    pose: np.ndarray
    q: np.ndarray | None
    pad: Any
    char_size: float
    centres: np.ndarray
    true_strokes: list
    stroke_char: np.ndarray
    stroke_number: np.ndarray
    stroke_repeat: np.ndarray
    truth: PenPath = field(repr=False)

    @property
    def positions(self) -> np.ndarray:
        """Pen-tip positions (N, 3) in the world (m)."""
        return self.pose[:, :3]

    @property
    def height(self) -> np.ndarray:
        """Height of the pen tip above the pad (N,), in m (the paper's Z over a level pad)."""
        return self.pad.to_pad(self.positions)[1]

    @property
    def uv(self) -> np.ndarray:
        """Pen tip in pad coordinates (N, 2), in m."""
        return self.pad.to_pad(self.positions)[0]

    def glyph_stroke(self, start: int, stop: int, char_index: int) -> np.ndarray:
        """Samples ``start:stop`` of the record in the glyph frame of character ``char_index``."""
        return pad_to_glyph(self.uv[start:stop], self.char_size, self.centres[char_index])


def _tilted(base: np.ndarray, wob: np.ndarray) -> np.ndarray:
    """Pen orientations (n, 3, 3): ``base`` turned by the angles ``wob`` (n, 2) about its x, then y axis."""
    n = len(wob)
    ca, sa = np.cos(wob[:, 0]), np.sin(wob[:, 0])
    cb, sb = np.cos(wob[:, 1]), np.sin(wob[:, 1])
    Rx = np.zeros((n, 3, 3))
    Rx[:, 0, 0] = 1
    Rx[:, 1, 1], Rx[:, 1, 2], Rx[:, 2, 1], Rx[:, 2, 2] = ca, -sa, sa, ca
    Ry = np.zeros((n, 3, 3))
    Ry[:, 1, 1] = 1
    Ry[:, 0, 0], Ry[:, 0, 2], Ry[:, 2, 0], Ry[:, 2, 2] = cb, sb, -sb, cb
    return base[None] @ Rx @ Ry


def synthesize_session(
    text: str = POEM_TAUGHT,
    *,
    repeats: int = 1,
    rate: float = 100.0,
    char_size: float = 0.045,
    per_row: int = 5,
    pad: Any = None,
    robot: bool = True,
    arm: Any = None,
    touchdown_time: float = 0.3,
    variability: float = 1.0,
    encoder_noise: float = 2e-5,
    position_noise: float = 5e-5,
    random_state: Any = None,
) -> TeachingSession:
    """Synthesise the teaching session of ``text`` (the poem's first half by default).

    Parameters
    ----------
    text : str
        Characters to teach (each must have data in ``data/hanzi``).
    repeats : int, default 1
        How often the whole text is written (each repeat varies naturally).
    rate : float, default 100
        Recording rate (Hz).
    char_size : float, default 0.045
        Side of a character box on the pad (m).
    per_row : int, default 5
        Characters per line on the pad.
    pad : WritingPad, optional
        Default :func:`lfdtext.robot.default_pad`.
    robot : bool, default True
        Pass the path through the iiwa (IK, encoder noise, FK). If False the
        designed pose plus Cartesian noise is returned (faster; no ``q``).
    arm : Arm, optional
        The robot (default :func:`lfdtext.robot.iiwa`).
    touchdown_time : float, default 0.3
        Duration (s) of lowering the pen onto the pad.
    variability : float, default 1
        Scale of the repeat-to-repeat variations (0: every repeat identical).
    encoder_noise : float, default 2e-5
        Joint-angle noise (rad, standard deviation) when ``robot``.
    position_noise : float, default 5e-5
        Pen-tip position noise (m) when not ``robot``.
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    TeachingSession
    """
    if not isinstance(text, str) or len(text) == 0:
        raise ValueError(f"text must be a non-empty string, got {text!r}")
    repeats = check_int(repeats, "repeats", minimum=1)
    variability = check_float(variability, "variability", minimum=0.0)
    char_size = check_float(char_size, "char_size", minimum=0.0, strict_minimum=True)
    rng = check_random_state(random_state)
    pad = default_pad() if pad is None else pad
    medians = {c: load_hanzi_medians(c) for c in dict.fromkeys(text)}
    centres = poem_layout(len(text), char_size, per_row)
    v = variability
    strokes, speeds, lifts = [], [], [rng.uniform(0.010, 0.016)]
    s_char, s_num, s_rep = [], [], []
    for r in range(repeats):
        for i, c in enumerate(text):
            ang = np.deg2rad(1.5) * v * rng.standard_normal()
            k = 1.0 + 0.03 * v * rng.standard_normal()
            Rm = k * rotation_2d(ang)
            shift = 8e-4 * v * rng.standard_normal(2)
            pace = np.exp(0.1 * v * rng.standard_normal())
            for j, m in enumerate(medians[c]):
                P = glyph_to_pad(m, char_size, centres[i])
                P = (P - centres[i]) @ Rm.T + centres[i] + shift
                # slow wobble of the path: two half-sines along the stroke
                s = np.linspace(0.0, 1.0, len(P))[:, None]
                amp = 0.012 * char_size * v * rng.standard_normal((2, 2))
                P = P + np.sin(np.pi * s) * amp[0] + np.sin(2 * np.pi * s) * amp[1]
                strokes.append(P)
                speeds.append(0.06 * pace * np.exp(0.08 * v * rng.standard_normal()))
                lifts.append(rng.uniform(0.010, 0.016))
                s_char.append(i)
                s_num.append(j)
                s_rep.append(r)
    path = pen_path(strokes, rate=rate, speed=speeds, lift=lifts,
                    touchdown_time=touchdown_time, rounding=0.004 * char_size / 0.045)
    n = len(path.t)
    # the hand tilts the pen a little, slowly
    wob = gaussian_filter1d(rng.standard_normal((n, 2)), sigma=rate * 0.5, axis=0)
    wob *= np.deg2rad(1.0) / max(float(np.std(wob)), 1e-12)
    base = pad.pen_orientation()
    world = pad.to_world(path.uv, path.height)
    if robot:
        from lfdtext.robot import iiwa, inverse_kinematics   # the extra "robot", at first use
        arm = iiwa() if arm is None else arm
        tilt_axes = base[:, 2][None, :] + wob[:, :1] * base[:, 0] + wob[:, 1:] * base[:, 1]
        q = inverse_kinematics(arm, world, axes=tilt_axes)
        q = q + encoder_noise * rng.standard_normal(q.shape)
        pos, rot = arm.forward_kinematics(q)
    else:
        q = None
        rot = _tilted(base, wob)
        pos = world + position_noise * rng.standard_normal(world.shape)
    pose = np.hstack([pos, np.unwrap(euler_zyx(rot), axis=0)])
    return TeachingSession(
        text=text, repeats=repeats, rate=float(rate), t=path.t, pose=pose, q=q, pad=pad,
        char_size=char_size, centres=centres, true_strokes=path.strokes,
        stroke_char=np.array(s_char), stroke_number=np.array(s_num),
        stroke_repeat=np.array(s_rep), truth=path)
