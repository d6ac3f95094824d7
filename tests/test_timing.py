"""Joint limits of the iiwa and the time-scaling of joint paths (lfdtext.robot.timing)."""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from lfdtext.datasets import iiwa_model_dir, iiwa_urdf_path
from lfdtext.robot import Arm, iiwa
from lfdtext.robot.timing import (JointLimits, identify_variant, iiwa_limits, plot_joint_speeds,
                                  save_trajectory, time_digits, time_scale)

#: Speed with rated payload (deg/s), LBR iiwa 14 R820 data sheet, axes A1..A7.
SHEET_SPEED_DEG = [85, 85, 100, 75, 130, 135, 135]


@pytest.fixture(scope="module")
def arm():
    return iiwa()


@pytest.fixture(scope="module")
def limits(arm):
    return iiwa_limits(arm)


def _min_jerk(x):
    return x**3 * (10 - 15 * x + 6 * x**2)


def _rest_move_rest(D, T, dt, rest=0.2):
    """Rest, one minimum-jerk move of every joint by D (rad) in T s, rest; sampled every dt."""
    n_rest = int(round(rest / dt))
    x = np.linspace(0.0, 1.0, int(round(T / dt)) + 1)
    s = np.r_[np.zeros(n_rest), _min_jerk(x), np.ones(n_rest)]
    return np.outer(s, D)


# ------------------------------------------------------------------ the arm and its limits
def test_the_urdf_is_an_iiwa_14_r820(arm):
    # oracle: the joint offsets read straight from the URDF's XML
    joints = {j.get("name"): np.array(j.find("origin").get("xyz").split(), float)
              for j in ET.parse(iiwa_urdf_path()).getroot().iter("joint")}
    off = [np.linalg.norm(joints[f"lbr_iiwa_joint_{k}"]) for k in range(1, 8)]
    lengths = [off[0] + off[1], off[2] + off[3], off[4] + off[5]]
    np.testing.assert_allclose(lengths, [0.36, 0.42, 0.40], atol=1e-9)   # 14 R820, not 7 R800 (0.34, 0.40)
    assert identify_variant(arm) == "LBR iiwa 14 R820"


def test_an_arm_of_other_lengths_is_no_known_variant(tmp_path):
    text = iiwa_urdf_path().read_text()
    changed = text.replace('xyz="0 0 0.2155"', 'xyz="0 0 0.3155"', 1)
    assert changed != text
    path = tmp_path / "long.urdf"
    path.write_text(changed)
    with pytest.raises(ValueError, match="match no LBR iiwa"):
        identify_variant(Arm(path, iiwa_model_dir()))


def test_limits_are_the_data_sheet_not_the_urdf_placeholders(arm, limits):
    assert np.all(arm.velocity_limit == 10.0)   # the URDF's 573 deg/s
    np.testing.assert_allclose(limits.velocity, [math.radians(v) for v in SHEET_SPEED_DEG])
    np.testing.assert_allclose(np.rad2deg(limits.upper), [170, 120, 170, 120, 170, 120, 175],
                               atol=1e-6)
    np.testing.assert_allclose(limits.lower, -limits.upper)
    np.testing.assert_allclose(limits.acceleration, limits.velocity / 0.5)
    assert "data sheet" in limits.sources["velocity"] and "stated" in limits.sources["acceleration"]
    given = iiwa_limits(arm, acceleration=5.0)
    np.testing.assert_allclose(given.acceleration, 5.0)
    with pytest.raises(ValueError, match="ramp_time"):
        iiwa_limits(arm, ramp_time=0.0)
    with pytest.raises(ValueError, match="acceleration"):
        iiwa_limits(arm, acceleration=[1, 1, 1, 1, 1, 1, -1])


# ------------------------------------------------------------------ time-scaling
def test_a_fast_move_is_stretched_to_the_closed_form_duration(limits):
    """One minimum-jerk move: peak speed 1.875 D/T, peak acceleration (10/sqrt 3) D/T^2."""
    dt, margin = 0.005, 0.8
    D = np.array([0.6, -0.4, 0.3, 0.5, -0.2, 0.1, 0.0])
    T = 0.3
    q = _rest_move_rest(D, T, dt)
    traj = time_scale(q, dt, limits, margin=margin, rate=200.0, method="uniform")
    vm, am = margin * limits.velocity, margin * limits.acceleration
    T_new = max(T, np.max(1.875 * np.abs(D) / vm), np.sqrt(np.max(10 / np.sqrt(3) * np.abs(D) / am)))
    assert T_new > 2 * T   # the limits bind
    assert traj.duration == pytest.approx(0.4 + T_new, rel=0.01)
    assert traj.duration_before == pytest.approx(0.4 + T, abs=1e-9)
    joint, kind = traj.binding()
    ratio_v = 1.875 * np.abs(D) / vm
    ratio_a = np.sqrt(10 / np.sqrt(3) * np.abs(D) / am)
    assert (joint, kind) == ((int(np.argmax(ratio_v)), "velocity") if ratio_v.max() > ratio_a.max()
                             else (int(np.argmax(ratio_a)), "acceleration"))


def test_the_speed_profile_is_between_bang_bang_and_uniform_scaling(limits):
    """No rest-to-rest move beats bang-bang: T >= max(D / v, 2 sqrt(D / a)) for every joint."""
    dt, margin = 0.005, 0.8
    D = np.array([0.6, -0.4, 0.3, 0.5, -0.2, 0.1, 0.0])
    q = _rest_move_rest(D, 0.3, dt)
    vm, am = margin * limits.velocity, margin * limits.acceleration
    fastest = np.max(np.maximum(np.abs(D) / vm, 2 * np.sqrt(np.abs(D) / am)))
    profile = time_scale(q, dt, limits, margin=margin, rate=200.0)
    uniform = time_scale(q, dt, limits, margin=margin, rate=200.0, method="uniform")
    assert 0.4 + fastest - 0.01 <= profile.duration < uniform.duration
    h = 1 / 200.0
    assert np.all(np.abs(np.diff(profile.q, axis=0)) / h <= vm * 1.001)
    assert np.all(np.abs(np.diff(profile.q, 2, axis=0)) / h**2 <= am * 1.01)
    rv, ra = profile.peak_ratios()
    assert max(rv.max(), ra.max()) <= margin * (1 + 1e-6)
    with pytest.raises(ValueError, match="method"):
        time_scale(q, dt, limits, method="topp")


def test_a_slow_path_keeps_its_timing(limits):
    dt = 0.01
    q = _rest_move_rest(np.full(7, 0.05), 2.0, dt)
    traj = time_scale(q, dt, limits, rate=1 / dt)
    assert traj.slowdown == pytest.approx(1.0)
    np.testing.assert_allclose(traj.q, q, atol=1e-12)   # same samples at the same times


def _distance_to_polyline(points, poly):
    """Distance of each point to the polyline ``poly`` (brute force over its segments)."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    L2 = np.maximum((ab**2).sum(axis=1), 1e-300)
    out = np.empty(len(points))
    for i, p in enumerate(points):
        s = np.clip(((p - a) * ab).sum(axis=1) / L2, 0.0, 1.0)
        out[i] = np.sqrt((((a + s[:, None] * ab) - p) ** 2).sum(axis=1)).min()
    return out


def test_the_scaled_path_visits_the_same_configurations_and_the_csv_keeps_the_limits(
        limits, tmp_path):
    rng = np.random.default_rng(3)
    dt = 0.02
    # three moves of random size and speed, with rests between them
    D = [rng.uniform(-0.8, 0.8, 7) for _ in range(3)]
    parts, q_end = [], np.zeros(7)
    for d, T in zip(D, (0.2, 1.5, 0.4)):
        seg = q_end + _rest_move_rest(d, T, dt)
        parts.append(seg)
        q_end = seg[-1]
    q = np.vstack(parts)
    traj = time_scale(q, dt, limits, margin=0.9, rate=100.0)
    assert traj.slowdown > 1.5
    # every output sample lies on the original joint polyline, every original sample is visited
    assert _distance_to_polyline(traj.q, q).max() < 2e-3
    gaps = np.sqrt(((q[:, None, :] - traj.q[None, :, :]) ** 2).sum(-1)).min(axis=1)
    assert gaps.max() < np.abs(np.diff(traj.q, axis=0)).max() * np.sqrt(7)
    assert np.all(np.diff(traj.source_time) >= 0)
    # the CSV, read back with the csv module, differentiated by finite differences
    path, side = save_trajectory(tmp_path / "traj.csv", traj,
                                 columns={"flag": np.arange(len(traj.t)) % 2})
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header == (["t"] + [f"q{j}" for j in range(1, 8)] + [f"qd{j}" for j in range(1, 8)]
                      + [f"qdd{j}" for j in range(1, 8)] + ["flag"])
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(np.diff(data[:, 0]), 0.01, atol=1e-9)
    Q = data[:, 1:8]
    h = 0.01
    v_fd = np.abs(np.diff(Q, axis=0)) / h
    a_fd = np.abs(np.diff(Q, 2, axis=0)) / h**2
    vel = np.radians(SHEET_SPEED_DEG)
    assert np.all(v_fd <= 0.9 * vel * 1.001)
    assert np.all(a_fd <= 0.9 * 2 * vel * 1.01)
    assert np.all(Q >= limits.lower) and np.all(Q <= limits.upper)
    # the saved velocities are the derivative of the saved positions: a central difference
    # is off by at most h max|qdd| / 2 where the acceleration jumps
    np.testing.assert_allclose(data[1:-1, 8:15], (Q[2:] - Q[:-2]) / (2 * h),
                               atol=h * np.abs(data[:, 15:22]).max() / 2)
    meta = json.loads(open(side).read())
    assert meta["units"]["qdd"] == "rad/s^2" and meta["margin"] == 0.9
    assert meta["limits"]["variant"] == "LBR iiwa 14 R820" and "version" in meta
    np.testing.assert_allclose(meta["limits"]["velocity_rad_s"], vel)


def test_bad_inputs_name_the_argument(limits):
    q = _rest_move_rest(np.full(7, 0.1), 0.5, 0.01)
    with pytest.raises(ValueError, match="rate"):
        time_scale(q, 0.01, limits, rate=-5.0)
    for m in (0.0, 1.5, -0.1):
        with pytest.raises(ValueError, match="margin"):
            time_scale(q, 0.01, limits, margin=m)
    with pytest.raises(ValueError, match="dt"):
        time_scale(q, 0.0, limits)
    with pytest.raises(ValueError, match="q"):
        time_scale(q[:, :6], 0.01, limits)
    far = q.copy()
    far[5, 1] = 2.5   # beyond joint 2's 120 degrees
    with pytest.raises(ValueError, match="joint 2"):
        time_scale(far, 0.01, limits)
    with pytest.raises(TypeError, match="limits"):
        time_scale(q, 0.01, {"velocity": 1})
    traj = time_scale(q, 0.01, limits)
    with pytest.raises(ValueError, match="columns"):
        save_trajectory("unused.csv", traj, columns={"page": [0, 1]})


def test_speed_figure(limits):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    q = _rest_move_rest(np.full(7, 0.5), 0.3, 0.01)
    traj = time_scale(q, 0.01, limits)
    free = JointLimits(limits.lower, limits.upper, np.full(7, np.inf), np.full(7, np.inf))
    fig = plot_joint_speeds(traj, planned=time_scale(q, 0.01, free))
    assert len(fig.axes) == 2 and len(fig.axes[0].lines) == 1 + 7 + 2
    plt.close(fig)
    with pytest.raises(TypeError, match="traj"):
        plot_joint_speeds(q)


def test_timing_loads_no_matplotlib():
    code = ("import sys, lfdtext.robot.timing; "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ------------------------------------------------------------------ long paths
def _moves(rng, n, dt, T=(0.15, 0.6)):
    """``n`` rest-to-rest moves to random poses within 0.5 rad of zero, one after the other."""
    parts, q_end = [], np.zeros(7)
    for _ in range(n):
        target = rng.uniform(-0.5, 0.5, 7)
        seg = q_end + _rest_move_rest(target - q_end, rng.uniform(*T), dt, rest=0.1)
        parts.append(seg)
        q_end = seg[-1]
    return np.vstack(parts)


def _within(traj, limits, margin):
    """Finite differences of the sampled positions within the margin of the limits."""
    h = 1.0 / traj.rate
    vm, am = margin * limits.velocity, margin * limits.acceleration
    assert np.all(np.abs(np.diff(traj.q, axis=0)) / h <= vm * 1.001)
    assert np.all(np.abs(np.diff(traj.q, 2, axis=0)) / h**2 <= am * 1.01)
    rv, ra = traj.peak_ratios()
    assert max(rv.max(), ra.max()) <= margin * (1 + 1e-6)


def test_a_piece_is_sampled_alike_whatever_comes_before_it(limits):
    """Slowing one move moves no sample of the next: its samples match those of it timed alone."""
    dt, rate = 0.01, 100.0
    rng = np.random.default_rng(7)
    first, second = _moves(rng, 1, dt), _moves(rng, 1, dt)
    alone = time_scale(second, dt, limits, rate=rate)
    both = time_scale(np.vstack([first, first[-1] + second]), dt, limits, rate=rate)
    moving_alone = np.flatnonzero(np.any(alone.qd != 0, axis=1))
    moving_both = np.flatnonzero(np.any(both.qd != 0, axis=1))
    tail = moving_both[-len(moving_alone):]
    assert np.all(np.diff(tail) == 1)
    np.testing.assert_allclose(both.q[tail], first[-1] + alone.q[moving_alone], atol=1e-12)
    np.testing.assert_allclose(both.qdd[tail], alone.qdd[moving_alone], atol=1e-9)


def test_many_pieces_settle_with_a_cost_linear_in_their_number(limits, monkeypatch):
    """Two hundred fast moves: every sample keeps the limits, each piece checked a few times."""
    import lfdtext.robot.timing as timing
    dt = 0.01
    q = _moves(np.random.default_rng(0), 200, dt)
    checks = []
    real = timing._piece_ratio
    monkeypatch.setattr(timing, "_piece_ratio", lambda *a: checks.append(1) or real(*a))
    traj = time_scale(q, dt, limits, margin=0.9, rate=100.0)
    assert traj.slowdown > 1.2
    _within(traj, limits, 0.9)
    assert np.all(np.diff(traj.t) > 0) and np.all(np.diff(traj.source_time) >= 0)
    assert 0 < len(checks) <= 200 * timing._SETTLE_TRIES   # a few checks a piece, never a round


def test_a_profile_that_does_not_settle_falls_back_to_the_uniform_timing(limits, monkeypatch):
    import lfdtext.robot.timing as timing
    dt = 0.01
    q = _moves(np.random.default_rng(1), 5, dt)
    monkeypatch.setattr(timing, "_SETTLE_TRIES", 0)   # no profile is ever accepted
    fallback = time_scale(q, dt, limits, rate=100.0)
    monkeypatch.undo()
    uniform = time_scale(q, dt, limits, rate=100.0, method="uniform")
    profile = time_scale(q, dt, limits, rate=100.0)
    _within(fallback, limits, 0.9)
    assert fallback.duration == pytest.approx(uniform.duration)
    assert profile.duration <= uniform.duration   # the profile is kept only where it is faster
    np.testing.assert_allclose(fallback.q, uniform.q)


def test_the_sample_count_is_checked_before_anything_is_allocated(limits):
    q = _rest_move_rest(np.full(7, 0.1), 1.0, 0.01)
    with pytest.raises(ValueError, match="rate: 1e.09 Hz"):
        time_scale(q, 0.01, limits, rate=1e9)   # 1.4e9 samples, 11 GB for the time alone
    with pytest.raises(ValueError, match="max_samples"):
        time_scale(q, 0.01, limits, rate=100.0, max_samples=10)


@pytest.mark.parametrize("rate", [3.0, 100.0, 1000.0, 20000.0])
def test_the_time_column_never_prints_two_samples_alike(limits, tmp_path, rate):
    q = _rest_move_rest(np.full(7, 0.02), 0.05, 0.01, rest=0.02)
    path, _ = save_trajectory(tmp_path / "t.csv", time_scale(q, 0.01, limits, rate=rate))
    with open(path, newline="") as fh:
        times = [row[0] for row in list(csv.reader(fh))[1:]]
    t = np.array(times, dtype=float)
    assert len(set(times)) == len(times) and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(t, np.arange(len(t)) / rate, atol=0.51 * 10.0 ** -time_digits(rate))
    assert [f.name for f in tmp_path.iterdir() if f.name.startswith(".")] == []
