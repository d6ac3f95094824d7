"""The demonstrations of the QGMR experiments: figure-8s drawn by the iiwa, and real letters.

Used by :mod:`lfdtext.experiments.qgmr_experiments` (which re-exports the
public names) and by the QGMR chapter.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from lfdtext.datasets import LETTERS2D_DT, load_letters2d
from lfdtext.planar import rotation_2d
from lfdtext.robot import default_pad, iiwa, inverse_kinematics
from lfdtext.validation import check_random_state

__all__ = ["VARIABILITY", "figure8_demonstrations", "letter_demonstrations"]


#: Variation between the figure-8 demonstrations. ``"low"``: width and height
#: +-5 % each, duration +-8 %, a timing warp of 3 %, 0.5 mm tremor, nothing else. ``"human"``:
#: size +-15 % and aspect +-8 %, placement on the pad N(0, 1.5 cm) per axis, slant +-6 degrees,
#: duration +-15 % and a timing warp of 10 % in two harmonics, 1 mm tremor. These amounts are a
#: choice, not a measurement (the paper gives none); they exceed the variation of the real
#: handwriting of the letter G in the 2-D letters data (size: coefficient of variation 3.8 %
#: against 8.7 % here; placement: 1.6 % of the letter's size against 6.7 % here), which the
#: QGMR experiments chapter measures beside them.
VARIABILITY: dict[str, dict[str, Any]] = {
    "low": {"size": 0.0, "aspect": 0.05, "offset": 0.0, "slant_deg": 0.0, "duration": 0.08,
            "warp": (0.03, 0.0), "tremor": 5e-4},
    "human": {"size": 0.15, "aspect": 0.08, "offset": 0.015, "slant_deg": 6.0, "duration": 0.15,
              "warp": (0.10, 0.04), "tremor": 1e-3},
}

def _smooth_noise(rng: np.random.Generator, n: int, scale: float, width: int) -> np.ndarray:
    z = rng.normal(size=n + 4 * width)
    kernel = np.exp(-0.5 * (np.arange(-2 * width, 2 * width + 1) / width) ** 2)
    z = np.convolve(z, kernel / np.sqrt(np.sum(kernel ** 2)), mode="same")[2 * width: 2 * width + n]
    return scale * z


def figure8_demonstrations(n_demos: int, rate_hz: float, *, n_loops: int = 3,
                           seconds_per_loop: float = 8.0, variability: str = "low",
                           random_state: Any = 0) -> tuple[list[np.ndarray], float, Any, Any]:
    """Joint-space demonstrations of lazy figure-8s drawn by the iiwa.

    Each demonstration varies in size, timing (a slow, smooth change of
    drawing speed) and has a small tremor, by the amounts of
    ``VARIABILITY[variability]``; ``"human"`` also moves, slants and
    stretches the figure. The pen path on the pad is turned into joint
    angles by inverse kinematics.

    Returns
    -------
    demos : list of ndarray (T_i, 7)
        Joint angles (rad).
    dt : float
        Sampling period (s).
    arm, pad
        The robot model and writing pad used (for forward kinematics).
    """
    if variability not in VARIABILITY:
        raise ValueError(f"variability must be one of {sorted(VARIABILITY)}, got {variability!r}")
    v = VARIABILITY[variability]
    rng = check_random_state(random_state)
    arm, pad = iiwa(), default_pad()
    dt = 1.0 / rate_hz
    demos = []
    q_prev = None
    for _ in range(n_demos):
        duration = n_loops * seconds_per_loop * rng.uniform(1 - v["duration"], 1 + v["duration"])
        n = int(round(duration / dt)) + 1
        tau = np.linspace(0.0, 1.0, n)
        warp = tau + v["warp"][0] * np.sin(2 * np.pi * tau * rng.uniform(0.7, 1.3) + rng.uniform(0, 2 * np.pi))
        if v["warp"][1]:
            warp += v["warp"][1] * np.sin(2 * np.pi * tau * rng.uniform(2.5, 3.5) + rng.uniform(0, 2 * np.pi))
        warp = (warp - warp[0]) / (warp[-1] - warp[0])
        s = 2 * np.pi * n_loops * warp
        size = rng.uniform(1 - v["size"], 1 + v["size"]) if v["size"] else 1.0
        width = 0.2 * size * rng.uniform(1 - v["aspect"], 1 + v["aspect"])
        height = 0.1 * size * rng.uniform(1 - v["aspect"], 1 + v["aspect"])
        uv = np.column_stack([0.5 * width * np.sin(s), 0.5 * height * np.sin(2 * s)])
        if v["slant_deg"]:
            a = np.deg2rad(rng.uniform(-v["slant_deg"], v["slant_deg"]))
            uv = uv @ rotation_2d(a).T
        if v["offset"]:
            uv += v["offset"] * rng.normal(size=2)
        uv += np.column_stack([_smooth_noise(rng, n, v["tremor"], 3), _smooth_noise(rng, n, v["tremor"], 3)])
        q = inverse_kinematics(arm, pad.to_world(uv), q0=q_prev, axes=pad.pen_axis)
        q_prev = q[0]
        demos.append(q)
    return demos, dt, arm, pad


def letter_demonstrations(n_demos: int, letter: str = "G") -> tuple[list[np.ndarray], float]:
    """The first ``n_demos`` real demonstrations of a letter (pen positions)."""
    demos = np.asarray(load_letters2d(letter), dtype=float)   # one letter: (n, T, 2)
    return [d.copy() for d in demos[:n_demos]], LETTERS2D_DT


def _velocities(q: np.ndarray, dt: float) -> np.ndarray:
    """Forward-difference velocities, so that Euler steps replay the data."""
    v = np.empty_like(q)
    v[:-1] = (q[1:] - q[:-1]) / dt
    v[-1] = v[-2]
    return v
