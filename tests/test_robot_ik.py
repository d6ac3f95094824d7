"""Inverse kinematics on the book's paths (a lazy figure-8 and poem strokes on the
tilted pad), checked by forward kinematics; the pad geometry and path helpers."""
from __future__ import annotations

import numpy as np
import pytest

from lfdtext.datasets import load_hanzi
from lfdtext.robot import (
    IKError,
    WritingPad,
    glyph_to_pad,
    inverse_kinematics,
    lazy_figure8,
)
from lfdtext.robot.ik import READY

TOL = 1e-4  # 0.1 mm


@pytest.fixture(scope="module")
def figure8(pad):
    return pad.to_world(lazy_figure8(300, width=0.2, height=0.1))


def _check_path(arm, q, targets, max_joint_step):
    assert q.shape == (len(targets), 7)
    assert np.all(arm.within_limits(q))
    p = arm.forward_kinematics(q)[0]
    err = np.linalg.norm(p - targets, axis=1)
    assert err.max() <= TOL
    assert np.abs(np.diff(q, axis=0)).max() <= max_joint_step
    return err


# -------------------------------------------------------------------- pad
def test_pad_geometry(pad):
    R = pad.rotation
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) > 0
    # tilted 25 degrees from the horizontal, facing up and towards the robot (at -x)
    assert np.isclose(np.degrees(np.arccos(pad.normal[2])), 25.0)
    assert pad.normal[0] < 0 and pad.normal[2] > 0
    P = pad.pen_orientation()
    np.testing.assert_allclose(P[:, 2], -pad.normal)
    np.testing.assert_allclose(P[:, 2], pad.pen_axis)
    assert np.isclose(np.linalg.det(P), 1.0)
    # corners: the pad's size, centred on its centre
    c = pad.corners()
    np.testing.assert_allclose(c.mean(axis=0), pad.centre, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(c[1] - c[0]), pad.size[0])
    np.testing.assert_allclose(np.linalg.norm(c[3] - c[0]), pad.size[1])


def test_pad_round_trip(pad):
    rng = np.random.default_rng(0)
    uv = rng.uniform(-0.1, 0.1, (50, 2))
    lift = rng.uniform(0, 0.02, 50)
    X = pad.to_world(uv, lift=lift)
    uv2, lift2 = pad.to_pad(X)
    np.testing.assert_allclose(uv2, uv, atol=1e-12)
    np.testing.assert_allclose(lift2, lift, atol=1e-12)
    # distances on the pad are distances in the world
    np.testing.assert_allclose(np.linalg.norm(X[1] - X[0]) ** 2,
                               np.sum((uv[1] - uv[0]) ** 2) + (lift[1] - lift[0]) ** 2)
    np.testing.assert_allclose(pad.to_world([0.0, 0.0]), pad.centre)


def test_custom_pad_rotation():
    pad = WritingPad(centre=[0.5, 0.1, 0.2], rotation=np.eye(3), size=(0.1, 0.1))
    np.testing.assert_allclose(pad.normal, [0, 0, 1])
    np.testing.assert_allclose(pad.to_world([0.01, 0.02], lift=0.03), [0.51, 0.12, 0.23])


@pytest.mark.parametrize("kwargs, name", [
    (dict(centre=[0, 0]), "centre"),
    (dict(size=(0.1, -0.1)), "size"),
    (dict(rotation=2 * np.eye(3)), "rotation"),
    (dict(tilt=2.0), "tilt"),
])
def test_pad_bad_inputs(kwargs, name):
    with pytest.raises(ValueError, match=name):
        WritingPad(**kwargs)


def test_lazy_figure8_shape():
    uv = lazy_figure8(401, width=0.2, height=0.1)
    assert uv.shape == (401, 2)
    np.testing.assert_allclose(uv.max(axis=0), [0.1, 0.05], atol=1e-4)
    np.testing.assert_allclose(uv.min(axis=0), [-0.1, -0.05], atol=1e-4)
    np.testing.assert_allclose(uv[0], uv[-1], atol=1e-15)
    np.testing.assert_allclose(uv[200], [0, 0], atol=1e-12)  # crosses itself at the centre
    # lemniscate of Gerono: v^2 = (h/w)^2 (4 u^2 / 1) (1 - (2u/w)^2) scaled
    u, v = uv[:, 0] / 0.1, uv[:, 1] / 0.05
    np.testing.assert_allclose(v ** 2, 4 * u ** 2 * (1 - u ** 2), atol=1e-12)
    assert lazy_figure8(100, n_loops=2).shape == (100, 2)
    with pytest.raises(ValueError, match="width"):
        lazy_figure8(10, width=0)
    with pytest.raises(ValueError, match="n"):
        lazy_figure8(1)


def test_glyph_to_pad():
    box = np.array([[0.0, 900.0], [1024.0, -124.0], [512.0, 388.0]])
    uv = glyph_to_pad(box, size=0.05, origin=(0.01, -0.02))
    np.testing.assert_allclose(uv, [[-0.015, 0.005], [0.035, -0.045], [0.01, -0.02]],
                               atol=1e-12)
    with pytest.raises(ValueError, match="size"):
        glyph_to_pad(box, size=0.0)


# --------------------------------------------------------------------- IK
def test_ik_figure8_position_only(arm, figure8):
    q = inverse_kinematics(arm, figure8)
    _check_path(arm, q, figure8, max_joint_step=0.05)


def test_ik_figure8_pen_perpendicular(arm, pad, figure8):
    q, err = inverse_kinematics(arm, figure8, axes=pad.pen_axis, return_errors=True)
    assert err.shape == (len(figure8),) and err.max() <= TOL
    _check_path(arm, q, figure8, max_joint_step=0.05)
    R = arm.forward_kinematics(q)[1]
    assert np.max(np.linalg.norm(R[:, :, 2] - pad.pen_axis, axis=1)) <= 1e-4


def test_ik_full_orientation_and_method(arm, pad, figure8):
    q = inverse_kinematics(arm, figure8[::3], orientations=pad.pen_orientation())
    _check_path(arm, q, figure8[::3], max_joint_step=0.1)
    R = arm.forward_kinematics(q)[1]
    assert np.max(np.abs(R - pad.pen_orientation())) <= 1e-4


def test_ik_poem_strokes_on_pad(arm, pad):
    """The strokes of the first two characters of the poem, written with the pen
    perpendicular to the pad, each stroke warm-started from the previous one."""
    strokes = load_hanzi("一去")
    q_prev = None
    n_points = 0
    for k, (char, medians) in enumerate(strokes.items()):
        for stroke in medians:
            # densify the median polyline to ~1 mm spacing on the pad
            uv = glyph_to_pad(stroke, size=0.08, origin=(-0.05 + 0.1 * k, 0.0))
            seg = np.linalg.norm(np.diff(uv, axis=0), axis=1)
            s = np.concatenate([[0], np.cumsum(seg)])
            si = np.linspace(0, s[-1], max(2, int(s[-1] / 1e-3)))
            uv = np.column_stack([np.interp(si, s, uv[:, 0]), np.interp(si, s, uv[:, 1])])
            X = pad.to_world(uv)
            q = inverse_kinematics(arm, X, q0=q_prev, axes=pad.pen_axis)
            _check_path(arm, q, X, max_joint_step=0.05)
            q_prev = q[-1]
            n_points += len(X)
    assert n_points > 100


def test_ik_single_point_and_lift(arm, pad):
    target = pad.to_world([0.02, 0.03], lift=0.05)
    q = inverse_kinematics(arm, target, axes=pad.pen_axis)
    assert q.shape == (7,)
    np.testing.assert_allclose(arm.forward_kinematics(q)[0], target, atol=TOL)


def test_ik_posture_term_pulls_towards_posture(arm, figure8):
    posture = np.array([0.4, 0.7, -0.5, -1.4, 0.2, 0.9, 0.0])
    free = inverse_kinematics(arm, figure8)
    held = inverse_kinematics(arm, figure8, posture=posture)
    _check_path(arm, held, figure8, max_joint_step=0.05)
    d_free = np.linalg.norm(free[-50:] - posture, axis=1).mean()
    d_held = np.linalg.norm(held[-50:] - posture, axis=1).mean()
    assert d_held < 0.8 * d_free


def test_ik_respects_limits_when_pushed(arm, pad):
    # a start pressed against joint 1's limit: solutions stay inside the margin
    q0 = READY.copy()
    q0[0] = arm.upper[0]
    X = pad.to_world(lazy_figure8(50, 0.1, 0.05))
    q = inverse_kinematics(arm, X, q0=q0, limit_margin=0.05)
    assert np.all(q <= arm.upper - 0.05 + 1e-12) and np.all(q >= arm.lower + 0.05 - 1e-12)
    np.testing.assert_allclose(arm.forward_kinematics(q)[0], X, atol=TOL)


def test_ik_unreachable_names_index(arm, figure8):
    path = figure8[:6].copy()
    path[3] = [2.0, 0.0, 0.5]  # 2 m away: out of reach
    with pytest.raises(ValueError, match=r"positions\[3\]") as info:
        inverse_kinematics(arm, path, max_iter=100)
    assert isinstance(info.value, IKError) and info.value.index == 3
    assert info.value.error > 0.5


@pytest.mark.parametrize("kwargs, name", [
    (dict(positions=np.zeros((3, 2))), "positions"),
    (dict(positions=[[np.nan, 0, 0]]), "positions"),
    (dict(q0=np.zeros(6)), "q0"),
    (dict(orientations=np.ones((3, 3))), "orientations"),
    (dict(axes=np.zeros(3)), "axes"),
    (dict(axes=np.ones((2, 3))), "axes"),
    (dict(posture=np.zeros(5)), "posture"),
    (dict(frame="nope"), "frame"),
    (dict(damping=-1.0), "damping"),
    (dict(max_iter=0), "max_iter"),
    (dict(orientations=np.eye(3), axes=[0, 0, 1]), "orientations"),
])
def test_ik_bad_inputs(arm, figure8, kwargs, name):
    kwargs = {"positions": figure8[:4], **kwargs}
    with pytest.raises(ValueError, match=name):
        inverse_kinematics(arm, **kwargs)


def test_ik_axis_flipped_start(arm):
    # at q = 0 the pen points straight up; ask for it straight down: the axis error
    # is an angle (pi), not the vanishing cross product, so the solver turns the pen
    target = np.array([0.5, 0.0, 0.4])
    q = inverse_kinematics(arm, target, q0=np.zeros(7), axes=[0.0, 0.0, -1.0], max_iter=500)
    p, R = arm.forward_kinematics(q)
    assert R[2, 2] < -1 + 1e-8
    np.testing.assert_allclose(p, target, atol=TOL)
