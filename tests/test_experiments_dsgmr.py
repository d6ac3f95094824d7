"""The DS-GMR chapter's experiment (lfdtext.experiments.dsgmr) at default scale.

Oracles: the closed-form response of a critically damped spring to a
rectangular force pulse (the fixed-stiffness controller is linear and time
invariant, so its deviation under a push is exactly that response), an
exponential decay for the return time, and the geometry of the push.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from lfdtext.experiments import dsgmr as ex
from lfdtext.experiments import registry


def test_registered():
    assert registry()["dsgmr"][1] is ex.run


def test_bad_scale():
    with pytest.raises(ValueError, match="scale"):
        ex.compute("huge")


def test_return_time_of_an_exponential_decay():
    dt = 1e-3
    t = dt * np.arange(4000)
    t0, tau = 0.5, 0.2
    dev = np.where(t < t0, 0.0, np.exp(-(t - t0) / tau))
    assert ex.return_time(dev, t, t0, 0.1) == pytest.approx(tau * np.log(10.0), abs=2 * dt)
    assert ex.return_time(np.zeros_like(t), t, t0) == 0.0
    assert ex.return_time(np.linspace(0, 1, t.size), t, t0) == np.inf
    with pytest.raises(ValueError, match="deviation"):
        ex.return_time(dev[:-1], t, t0)
    with pytest.raises(ValueError, match="fraction"):
        ex.return_time(dev, t, t0, 0.0)


def test_push_force_is_a_normal_pulse():
    t = np.linspace(0, 2, 201)
    path = np.column_stack([t, t ** 2])
    f = ex.push_force(path, t, 1.0)
    on = np.flatnonzero(np.linalg.norm(f, axis=1) > 0)
    assert on.size == round(ex.PUSH_DURATION / (t[1] - t[0]))
    assert t[on[0]] == pytest.approx(1.0)
    np.testing.assert_allclose(np.linalg.norm(f[on], axis=1), ex.PUSH_FORCE)
    v = np.array([1.0, 2.0])                          # velocity of the path at t = 1
    assert abs(f[on[0]] @ v) < 1e-9 * ex.PUSH_FORCE
    assert v[0] * f[on[0], 1] - v[1] * f[on[0], 0] > 0   # to the left of the motion
    with pytest.raises(ValueError, match="t_push"):
        ex.push_force(path, t, 3.0)


def test_demonstrations_start_at_rest_and_reach_the_target():
    t, X = ex.push_demos(6, seed=1)
    assert X.shape == (6, ex.N_STEPS, 2) and t[-1] == pytest.approx(ex.DURATION)
    np.testing.assert_allclose(X[:, -1], np.broadcast_to(ex.TARGET[:2], (6, 2)), atol=0.01)
    # minimum-jerk timing: hardly any motion over the first and the last 5 steps
    assert np.linalg.norm(X[:, 5] - X[:, 0], axis=1).max() < 0.02
    assert np.linalg.norm(X[:, -1] - X[:, -6], axis=1).max() < 0.02
    spread = X.std(axis=0).sum(axis=1)
    assert spread[0] > 20 * spread[-1]                # vary at the start, agree at the end


def _pulse_response(t, omega, force, duration):
    """Critically damped unit mass, x'' + 2 w x' + w^2 x = f(t), f a pulse from t = 0."""
    def step(s):
        s = np.maximum(s, 0.0)
        return force / omega**2 * (1.0 - (1.0 + omega * s) * np.exp(-omega * s))
    return step(t) - step(t - duration)


def test_fixed_stiffness_push_matches_the_closed_form(result):
    data = result.data
    dt = ex.DURATION / (ex.N_STEPS - 1)
    t = dt * np.arange(ex.N_STEPS + round(ex.HOLD / dt))
    n_on = round(ex.PUSH_DURATION / dt)                    # the pulse covers whole steps
    c = "DS-GMR (fixed stiffness)"
    for j, tp in enumerate(data.push_times):
        start = t[np.searchsorted(t, tp - 1e-12)]
        x = np.abs(_pulse_response(t - start, np.sqrt(ex.K_FIXED), ex.PUSH_FORCE, n_on * dt))
        np.testing.assert_allclose(data.peak[c][:, j], x.max(), rtol=1e-8)
        expected = ex.return_time(x, t, tp + ex.PUSH_DURATION)
        np.testing.assert_allclose(data.returns[c][:, j], expected, atol=1e-9)


def test_stiffness_falls_where_the_demonstrations_vary(result):
    data = result.data
    assert np.all(data.variance_stiffness < -0.8) and data.variance_stiffness.mean() < -0.9
    K = data.example.fitted.K_P
    k = np.linalg.eigvalsh(K)
    assert k.min() >= ex.K_MIN - 1e-9 and k.max() <= ex.K_MAX + 1e-9


def test_early_push_goes_farther_and_returns_later(result):
    data = result.data
    e = int(np.flatnonzero(np.isclose(data.push_times, ex.EARLY))[0])
    l = int(np.flatnonzero(np.isclose(data.push_times, ex.LATE))[0])
    for c in ("DS-GMR (variable stiffness)", "LQR (minimal intervention)"):
        assert np.all(data.peak[c][:, e] > 1.5 * data.peak[c][:, l]), c
        ratio = data.returns[c][:, e] / data.returns[c][:, l]
        assert np.all(ratio > 1.5) and ratio.mean() > 2, c
    assert np.all(np.isfinite(np.concatenate([v.ravel() for v in data.returns.values()])))


def test_undisturbed_runs_follow_the_demonstrations(result):
    for c, r in result.data.nominal_rmse.items():
        assert np.all(r < 0.05), c
    assert set(result.tables) == {"push", "robot_push"} and len(result.tables["push"].rows) == 3
    assert len(result.tables["robot_push"].rows) == 2
    assert set(result.figures) == {"paths", "stiffness", "push_paths", "push_deviation",
                                   "return_times", "robot_path", "robot_push"}


# ------------------------------------------------------------------ the robot
def test_points_and_gains_on_the_pad(pad):
    rng = np.random.default_rng(3)
    x = rng.normal(size=(5, 2))
    origin = ex.pad_origin(x)
    np.testing.assert_allclose(origin, (x.min(0) + x.max(0)) / 2)
    w = ex.to_pad(x, origin, pad)
    uv, lift = pad.to_pad(w)
    np.testing.assert_allclose(uv, ex.ROBOT_SCALE * (x - origin), atol=1e-12)
    np.testing.assert_allclose(lift, 0.0, atol=1e-12)
    A = rng.normal(size=(4, 2, 2))
    K2 = A @ np.swapaxes(A, 1, 2) + np.eye(2)
    V2 = 2 * K2
    K, V = ex.robot_gains(K2, V2, pad)
    for i in range(4):                      # quadratic forms in pad coordinates
        d = rng.normal(size=2)
        dw = d[0] * pad.u_axis + d[1] * pad.v_axis
        assert dw @ K[i] @ dw == pytest.approx(ex.ROBOT_MASS * d @ K2[i] @ d)
        assert dw @ V[i] @ dw == pytest.approx(ex.ROBOT_MASS * d @ V2[i] @ d)
        assert pad.normal @ K[i] @ pad.normal == pytest.approx(ex.ROBOT_K_NORMAL)
        np.testing.assert_allclose(K[i] @ pad.normal, ex.ROBOT_K_NORMAL * pad.normal, atol=1e-9)
    with pytest.raises(ValueError, match="K2 and V2"):
        ex.robot_gains(K2, V2[:, :1], pad)


def test_robot_push_is_an_in_plane_pulse_normal_to_the_path(result, pad):
    rb = result.data.robot
    ex_ = rb.example
    free = ex_.free[ex.ROBOT_CONTROLLERS[0]]
    for tp in (ex.EARLY, ex.LATE):
        run = ex_.pushed[ex.ROBOT_CONTROLLERS[0]][tp]
        on = np.flatnonzero(np.any(run.force != 0, axis=1))
        dt = run.t[1] - run.t[0]
        assert on.size * dt == pytest.approx(ex.PUSH_DURATION, abs=1.5 * dt)
        assert run.t[on[0]] == pytest.approx(tp, abs=dt)
        np.testing.assert_allclose(np.linalg.norm(run.force[on], axis=1), ex.ROBOT_PUSH_FORCE)
        f = run.force[on[0]]
        assert abs(f @ pad.normal) < 1e-9                       # in the pad plane
        v = np.gradient(free.x, free.t, axis=0)[on[0]]
        assert abs(f @ v) < 1e-6 * ex.ROBOT_PUSH_FORCE * np.linalg.norm(v)   # normal to the path
        # before the push the pushed and the undisturbed runs are the same simulation
        np.testing.assert_array_equal(run.x[:on[0] + 1], free.x[:on[0] + 1])


def test_robot_follows_the_point_mass_and_answers_pushes_like_it(result):
    rb = result.data.robot
    assert rb.orientation_error.max() < np.radians(2)
    var, fix = ex.ROBOT_CONTROLLERS
    for c in (var, fix):
        assert np.all(rb.nominal_rmse[c] < 4e-3), c            # mm-level tracking on the pad
        assert np.all(rb.point_mass_rmse[c] < 3e-3), c
    e = int(np.flatnonzero(np.isclose(rb.push_times, ex.EARLY))[0])
    l = int(np.flatnonzero(np.isclose(rb.push_times, ex.LATE))[0])
    assert np.all(rb.peak[var][:, e] > 1.3 * rb.peak[var][:, l])
    assert np.all(rb.returns[var][:, e] > 2 * rb.returns[var][:, l])
    assert np.all(rb.returns[var][:, l] < rb.returns[fix][:, l])
    # the fixed spring on the arm: alike early and late, up to the arm's changing inertia
    np.testing.assert_allclose(rb.peak[fix][:, e], rb.peak[fix][:, l], rtol=0.1)
    np.testing.assert_allclose(rb.returns[fix][:, e], rb.returns[fix][:, l], rtol=0.1)


def test_full_scale_pushes_the_robot_more():
    full, default = ex.SETTINGS["full"], ex.SETTINGS["default"]
    assert full["robot_sets"] > default["robot_sets"] >= 1
    assert len(full["robot_push_times"]) > len(default["robot_push_times"])


def test_results_are_frozen_and_figures_fit_the_column(result):
    import dataclasses

    from lfdtext.experiments import book_figure
    data = result.data
    for obj in (data, data.example, data.example.fitted, data.robot, data.robot.example):
        with pytest.raises(dataclasses.FrozenInstanceError):
            obj.__setattr__(dataclasses.fields(obj)[0].name, None)
    assert data.n_sets == ex.SETTINGS["default"]["n_sets"] >= 10
    for name, fig in result.figures.items():
        shown = book_figure(fig)                  # raises if its text is too small
        assert shown.width_px <= 784 and shown.shown_text_px >= 9, name
    for table in result.tables.values():
        assert len(table.columns) <= 7
        assert all(isinstance(v, float) for row in table.rows for v in row[1:])
