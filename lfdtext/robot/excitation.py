"""Excitation trajectories and inverse-dynamics data sets for the arm.

Each joint follows a finite Fourier series (a sum of ``L`` harmonics of a base
frequency ``f``, as used for identification experiments on real arms)

    q_j(t) = c_j + sum_l [ a_jl / (w l) sin(w l t) - b_jl / (w l) cos(w l t) ],
    w = 2 pi f,

whose velocity and acceleration are analytic. Random coefficients are scaled
per joint so that positions stay inside the joint limits (with a margin) and
velocities below a limit; the offset ``c_j`` is then drawn where the whole
motion fits. Such a trajectory is periodic with period ``1 / f``, so data sets
longer than one period concatenate independently drawn trajectories.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from lfdtext.robot.model import Arm
from lfdtext.validation import check_float, check_int, check_per_joint, check_random_state


__all__ = ["excitation_trajectory", "inverse_dynamics_dataset", "DEFAULT_MAX_VELOCITY"]

#: Default joint speed limit (rad/s) for excitation, close to a real iiwa's slower axes
#: (the URDF's 10 rad/s is not realistic).
DEFAULT_MAX_VELOCITY = 1.5

_FINE = 256  # extra samples per period used to find the extremes of each series


def _mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Matrix product with a short inner dimension, without BLAS threads.

    The inner size is ``2 n_harmonics``; a threaded BLAS call gains nothing
    here and is very slow on a busy machine, so numpy's own loop is used.
    """
    return np.einsum("fl,lk->fk", a, b, optimize=False)


def _fourier_batch(arm: "Arm", t: np.ndarray, n_traj: int, n_harmonics: int,
                   base_frequency: float, margin: float, max_velocity: float,
                   amplitude: float, rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n_traj`` random excitation trajectories on the common time grid ``t``.

    Returns q, v, a of shape (n_traj * T, nq), trajectory after trajectory.
    """
    nq, L, T = arm.nq, n_harmonics, t.shape[0]
    w = 2 * np.pi * base_frequency
    wl = w * np.arange(1, L + 1)  # (L,)
    A = rng.standard_normal((L, n_traj, nq))
    B = rng.standard_normal((L, n_traj, nq))
    # unscaled series as matrix products [sin | cos] (F, 2L) @ coefficients (2L, n*nq);
    # extremes over t itself (so the returned samples obey the bounds exactly) and
    # over a grid spanning one period (so the motion between samples does too)
    tf = np.concatenate([t, np.linspace(0.0, 1.0 / base_frequency, _FINE, endpoint=False)])
    ph = np.outer(tf, wl)
    SC = np.hstack([np.sin(ph), np.cos(ph)])  # (F, 2L)
    Cq = np.concatenate([A / wl[:, None, None], -B / wl[:, None, None]]).reshape(2 * L, -1)
    Cv = np.concatenate([B, A]).reshape(2 * L, -1)
    pos = _mm(SC, Cq).reshape(-1, n_traj, nq)
    vel = _mm(SC, Cv).reshape(-1, n_traj, nq)
    p_min, p_max = pos.min(axis=0), pos.max(axis=0)  # (n, nq)
    v_peak = np.abs(vel).max(axis=0)
    room = (arm.upper - arm.lower) - 2 * margin  # (nq,)
    vmax = np.minimum(max_velocity, arm.velocity_limit)
    scale = np.minimum(amplitude * room / (p_max - p_min), vmax / v_peak)  # (n, nq)
    # offsets: anywhere the scaled motion stays inside [lower + margin, upper - margin]
    c_lo = arm.lower + margin - scale * p_min
    c_hi = arm.upper - margin - scale * p_max
    offset = c_lo + rng.uniform(size=c_lo.shape) * (c_hi - c_lo)
    scale = scale.reshape(-1)
    Ca = np.concatenate([-A * wl[:, None, None], B * wl[:, None, None]]).reshape(2 * L, -1)
    SCt = SC[:T]

    def series(C: np.ndarray) -> np.ndarray:
        # straight into trajectory-major (n_traj, T, nq) order, no transposed copy
        C = (C * scale).reshape(2 * L, n_traj, nq)
        return np.einsum("tl,lnq->ntq", SCt, C, optimize=False).reshape(n_traj * T, nq)

    q = series(Cq).reshape(n_traj, T, nq)
    q += offset[:, None, :]
    return q.reshape(n_traj * T, nq), series(Cv), series(Ca)


def _check_common(duration_or_none: Any, dt: Any, n_harmonics: Any, base_frequency: Any,
                  margin: Any, max_velocity: Any, amplitude: Any) -> tuple:
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    n_harmonics = check_int(n_harmonics, "n_harmonics", minimum=1)
    base_frequency = check_float(base_frequency, "base_frequency", minimum=0.0,
                                 strict_minimum=True)
    margin = check_float(margin, "margin", minimum=0.0)
    max_velocity = check_float(max_velocity, "max_velocity", minimum=0.0, strict_minimum=True)
    amplitude = check_float(amplitude, "amplitude", minimum=0.0, maximum=1.0,
                            strict_minimum=True)
    return dt, n_harmonics, base_frequency, margin, max_velocity, amplitude


def excitation_trajectory(
    arm: "Arm",
    duration: float,
    dt: float,
    n_harmonics: int = 5,
    base_frequency: float = 0.1,
    random_state: Any = None,
    *,
    margin: float = 0.1,
    max_velocity: float = DEFAULT_MAX_VELOCITY,
    amplitude: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One random sum-of-sinusoids trajectory inside the joint and velocity limits.

    Parameters
    ----------
    arm : Arm
    duration : float
        Length (s); samples are at ``t = 0, dt, 2 dt, ...`` below ``duration``.
    dt : float
        Sampling period (s).
    n_harmonics : int, default 5
        Harmonics per joint (frequencies ``f, 2f, ..., n_harmonics f``).
    base_frequency : float, default 0.1
        ``f`` in Hz (period ``1 / f``).
    random_state : None, int or numpy.random.Generator
    margin : float, default 0.1
        Distance (rad) kept from each position limit.
    max_velocity : float, default 1.5
        Speed limit (rad/s), capped by ``arm.velocity_limit``.
    amplitude : float in (0, 1], default 1.0
        Fraction of the usable range (limits minus margins) the motion spans
        at most (the velocity limit may shrink it further).

    Returns
    -------
    t : ndarray of shape (T,)
    q, v, a : ndarray of shape (T, nq)
        Positions, velocities (analytic derivative) and accelerations.

    Notes
    -----
    The finite Fourier series of the module docstring; book: chapter
    :doc:`Rigid-body dynamics of a 7-DOF arm </notebooks/rigid_body_dynamics>`, Eq.
    :math:numref:`eq-rbd-excitation`.
    """
    duration = check_float(duration, "duration", minimum=0.0, strict_minimum=True)
    dt, L, f, margin, vmax, amp = _check_common(None, dt, n_harmonics, base_frequency,
                                                margin, max_velocity, amplitude)
    if 2 * margin >= float(np.min(arm.upper - arm.lower)):
        raise ValueError("margin must be less than half of every joint range")
    rng = check_random_state(random_state)
    t = np.arange(int(np.ceil(duration / dt - 1e-9))) * dt
    q, v, a = _fourier_batch(arm, t, 1, L, f, margin, vmax, amp, rng)
    return t, q, v, a


def inverse_dynamics_dataset(
    arm: "Arm",
    n_samples: int,
    dt: float = 0.01,
    noise_std: float | np.ndarray = 0.2,
    friction: bool = True,
    random_state: Any = None,
    *,
    n_harmonics: int = 5,
    base_frequency: float = 0.1,
    margin: float = 0.1,
    max_velocity: float = DEFAULT_MAX_VELOCITY,
    amplitude: float = 1.0,
    return_time: bool = False,
) -> tuple[np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An inverse-dynamics data set laid out like SARCOS: inputs ``[q, v, a]``, torques.

    The states are samples every ``dt`` of excitation trajectories (one new
    random trajectory per period ``1 / base_frequency``); the torques are
    rigid-body RNEA plus (optionally) joint friction plus Gaussian sensor noise,
    as :meth:`Arm.measured_torques`.

    Parameters
    ----------
    arm : Arm
    n_samples : int
    dt : float, default 0.01
    noise_std : float or array of shape (nq,), default 0.2
        Sensor noise standard deviation (N m).
    friction : bool, default True
    random_state : None, int or numpy.random.Generator
    n_harmonics, base_frequency, margin, max_velocity, amplitude
        As in :func:`excitation_trajectory`.
    return_time : bool, default False
        Also return each sample's time within its trajectory.

    Returns
    -------
    X : ndarray of shape (n_samples, 3 nq)
        Columns ``0:nq`` positions, ``nq:2nq`` velocities, ``2nq:3nq`` accelerations.
    Y : ndarray of shape (n_samples, nq)
        Measured joint torques (N m).
    t : ndarray of shape (n_samples,), only if ``return_time``
    """
    n_samples = check_int(n_samples, "n_samples", minimum=1)
    dt, L, f, margin, vmax, amp = _check_common(None, dt, n_harmonics, base_frequency,
                                                margin, max_velocity, amplitude)
    if 2 * margin >= float(np.min(arm.upper - arm.lower)):
        raise ValueError("margin must be less than half of every joint range")
    std = check_per_joint(noise_std, "noise_std", arm.nq)
    rng = check_random_state(random_state)
    per = max(1, int(round(1.0 / (f * dt))))  # samples per period
    per = min(per, n_samples)
    n_traj = -(-n_samples // per)
    t = np.arange(per) * dt
    q, v, a = _fourier_batch(arm, t, n_traj, L, f, margin, vmax, amp, rng)
    q, v, a = q[:n_samples], v[:n_samples], a[:n_samples]
    Y = arm._rnea_batch(np.ascontiguousarray(q), np.ascontiguousarray(v),
                        np.ascontiguousarray(a))
    if friction:
        Y += arm.damping * v + arm.coulomb * np.tanh(v / arm.friction_eps)
    if np.any(std > 0):
        Y += std * rng.standard_normal(Y.shape)
    X = np.hstack([q, v, a])
    if return_time:
        return X, Y, np.tile(t, n_traj)[:n_samples]
    return X, Y
