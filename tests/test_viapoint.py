"""The via-point task (lfdtext.viapoint): costs by hand, the plant against lfdtext.DMP and an
ODE solver, and the exact optimum against scipy.optimize."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import LinearConstraint, minimize

from lfdtext.dmp import DMP
from lfdtext.viapoint import (AffineRollout, ReferenceDemoTask, ViapointOptimum, ViapointTask,
                              check_not_below_optimum, cubic_demonstration, pibb_session,
                              reference_demo_costs)


def normalised_gaussians(phase, n):
    c = np.linspace(0.0, 1.0, n)
    logits = -0.5 / (c[1] - c[0]) ** 2 * (phase[:, None] - c) ** 2
    psi = np.exp(logits)
    return psi / psi.sum(1, keepdims=True)


def weights_rollout(task, n):
    """Forcing = normalised Gaussians times weights (the offsets of LWR), per dimension."""
    Phi = normalised_gaussians(task.phase, n)
    return task.affine_rollout(
        lambda th: np.einsum("tn,sdn->std", Phi, th.reshape(len(th), task.n_dims, n)),
        task.n_dims * n)


# ------------------------------------------------------------------ demonstration
def test_cubic_demonstration():
    t, Y, Yd, Ydd = cubic_demonstration()
    assert t.size == 51 and np.isclose(t[-1], 0.5)
    np.testing.assert_allclose(Y[0], [0.0, 0.1])
    np.testing.assert_allclose(Y[-1], [1.0, 0.9])
    np.testing.assert_allclose(Yd[[0, -1]], 0.0, atol=1e-14)
    np.testing.assert_allclose(Y[25], [0.5, 0.5])              # halfway at half time
    np.testing.assert_allclose(np.gradient(Y, t, axis=0)[1:-1], Yd[1:-1], atol=2e-3)
    np.testing.assert_allclose(Ydd[0], 6 * np.array([1.0, 0.8]) / 0.25)
    with pytest.raises(ValueError, match="same length"):
        cubic_demonstration([0.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="dt"):
        cubic_demonstration(dt=1.0)


# ------------------------------------------------------------------ cost by hand
@pytest.mark.parametrize("convention, acc", [("literal", 1e-4 * 101 * 5), ("per-step", 1e-4 * 5)])
def test_cost_of_a_known_trajectory_by_hand(convention, acc):
    task = ViapointTask(convention)
    T = 101
    # at the goal from t = 0 on but for an offset of 0.1 in x after 0.5 s (51 samples),
    # and a constant acceleration (1, 2)
    Y = np.tile([1.0, 0.9], (T, 1))
    Y[50:, 0] += 0.1
    Ydd = np.tile([1.0, 2.0], (T, 1))
    terms = task.cost_terms(Y, Ydd)
    # nearest sample to the via point (0.3, 0.7): the goal itself, at distance sqrt(0.53)
    assert terms["via"] == pytest.approx(100 * np.sqrt(0.7**2 + 0.2**2), rel=1e-14)
    assert terms["acceleration"] == pytest.approx(acc, rel=1e-12)
    assert terms["goal"] == pytest.approx(51 * 0.01, rel=1e-12)
    assert terms["total"] == pytest.approx(100 * np.sqrt(0.53) + acc + 0.51, rel=1e-13)
    # a trajectory through the via point pays nothing there; batches give one cost each
    Y2 = Y.copy()
    Y2[10] = [0.3, 0.7]
    costs = task.cost(np.stack([Y, Y2]), np.stack([Ydd, 0 * Ydd]))
    np.testing.assert_allclose(costs, [100 * np.sqrt(0.53) + acc + 0.51, 0.51])


def test_cost_shape_errors():
    task = ViapointTask()
    with pytest.raises(ValueError, match="Y must have shape"):
        task.cost(np.zeros((100, 2)), np.zeros((100, 2)))
    with pytest.raises(ValueError, match="rollouts"):
        task.cost(np.zeros((2, 101, 2)), np.zeros((3, 101, 2)))
    with pytest.raises(ValueError, match="convention"):
        ViapointTask("mean")
    with pytest.raises(ValueError, match="viapoint"):
        ViapointTask(viapoint=[0.3, 0.7, 0.0])
    with pytest.raises(ValueError, match=r"duration / dt.*MAX_TASK_STEPS = 5000"):
        ViapointTask(dt=1e-5)                   # refused before the dense (T, T) responses
    with pytest.raises(ValueError, match="MAX_TASK_STEPS"):
        ViapointTask(duration=1e300, dt=0.01)


# ------------------------------------------------------------------ the plant
def test_plant_equals_lfdtext_dmp_rollout():
    task = ViapointTask()
    t, Y = task.demonstration()
    dmp = DMP(n_basis=15, variant="munzer", alpha=task.alpha, alpha_h=task.alpha_h).fit(t, Y)
    tt, Y_dmp = dmp.rollout()
    n = tt.size
    F = np.zeros((task.n_steps, 2))
    gated = dmp.basis(dmp.phase(task.t_hold[:n - 1])) @ dmp.weights_
    F[:n - 1] = gated
    Y_plant, _ = task.rollout_forcing(F)
    np.testing.assert_allclose(Y_plant[:n], Y_dmp, atol=1e-12)


def test_plant_positions_and_accelerations_against_an_ode_solver():
    task = ViapointTask()
    rng = np.random.default_rng(0)
    F = rng.normal(0.0, 20.0, (task.n_steps, 2))
    Y, A = task.rollout_forcing(F)
    a, b, tau, g = task.alpha, task.beta, task.tau, task.goal
    state = np.concatenate([task.start, np.zeros(2)])
    Y_ref, A_ref = [task.start], []
    for k in range(task.n_steps):
        f = task.gate[k] * F[k]

        def rhs(_t, s):
            y, z = s[:2], s[2:]
            return np.concatenate([z / tau, (a * (b * (g - y) - z) + f) / tau])
        A_ref.append((a * (b * (g - state[:2]) - state[2:]) + f) / tau**2)
        if k < task.n_steps - 1:
            state = solve_ivp(rhs, (0.0, task.dt), state, rtol=1e-12, atol=1e-14).y[:, -1]
            Y_ref.append(state[:2])
    np.testing.assert_allclose(Y, np.array(Y_ref), atol=1e-9)
    np.testing.assert_allclose(A, np.array(A_ref), rtol=1e-8, atol=1e-7)


def test_forcing_targets_reproduce_the_demonstration():
    task = ViapointTask()
    t, Y = task.demonstration()
    x, F = task.forcing_targets()
    np.testing.assert_allclose(x, t / 0.5)
    # forcing values at the hold points by interpolating the targets (second order)
    Fh = np.column_stack([np.interp(task.phase, x, F[:, d]) for d in range(2)])
    Y_roll, _ = task.rollout_forcing(Fh)
    assert np.abs(Y_roll[:t.size] - Y).max() < 2e-3
    np.testing.assert_allclose(Y_roll[-1], task.goal, atol=1e-3)


def test_demonstration_is_far_from_optimal():
    """The imitated trajectory misses the via point by about 0.28 (cost about 28)."""
    task = ViapointTask()
    lin = weights_rollout(task, 10)
    x, F = task.forcing_targets()
    W = np.linalg.lstsq(normalised_gaussians(x, 10), F, rcond=None)[0]
    Y, A = lin(W.T.ravel()[None])
    assert 27.0 < task.cost(Y, A)[0] < 29.5


# ------------------------------------------------------------------ the exact optimum
def _equality_qp_by_scipy(task, lin, i):
    """min of the acceleration and goal terms with the trajectory through v at sample i."""
    P = lin.n_parameters

    def quad(th):
        Y, A = lin(th[None])
        terms = task.cost_terms(Y[0], A[0])
        return terms["acceleration"] + terms["goal"]

    E = lin.By[:, i, :].T
    e = lin.y0[i] - task.viapoint
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        res = minimize(quad, np.zeros(P), method="trust-constr",
                       constraints=[LinearConstraint(E, -e, -e)],
                       options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 3000})
    return res.fun, np.linalg.norm(res.v[0])


@pytest.mark.parametrize("convention", ["per-step", "literal"])
def test_exact_optimum_against_scipy_constrained_qp(convention):
    task = ViapointTask(convention)
    lin = weights_rollout(task, 5)
    opt = task.exact_optimum(lin)
    assert isinstance(opt, ViapointOptimum)
    for i in (opt.index, opt.index + 10):
        value, multiplier = _equality_qp_by_scipy(task, lin, i)
        # the optimum goes through the via point: the constrained QP has the same value,
        # and its multiplier is inside the ball of radius 100 (the subgradient condition)
        assert opt.costs_per_index[i] == pytest.approx(value, rel=1e-8)
        assert multiplier <= task.via_weight
    Y, A = lin(opt.theta[None])
    assert task.cost(Y, A)[0] == pytest.approx(opt.cost, rel=1e-10)
    assert np.linalg.norm(Y[0, opt.index] - task.viapoint) < 1e-10


def test_exact_optimum_when_the_via_point_is_not_reached():
    """A weak via-point weight puts the dual on the boundary; compare with BFGS (smooth there)."""
    task = ViapointTask(via_weight=0.05)
    lin = weights_rollout(task, 5)
    opt = task.exact_optimum(lin)
    for i in (opt.index, opt.index + 10):
        E = lin.By[:, i, :].T
        e = lin.y0[i] - task.viapoint

        def f(th, E=E, e=e):
            Y, A = lin(th[None])
            terms = task.cost_terms(Y[0], A[0])
            return 0.05 * np.linalg.norm(E @ th + e) + terms["acceleration"] + terms["goal"]
        res = minimize(f, np.zeros(lin.n_parameters), method="BFGS", options={"gtol": 1e-12})
        assert opt.costs_per_index[i] == pytest.approx(res.fun, rel=1e-6)
        assert opt.costs_per_index[i] <= res.fun + 1e-12
    Y, _ = lin(opt.theta[None])
    assert np.linalg.norm(Y[0, opt.index] - task.viapoint) > 1e-3


def test_no_perturbation_beats_the_optimum():
    task = ViapointTask()
    lin = weights_rollout(task, 8)
    opt = task.exact_optimum(lin)
    rng = np.random.default_rng(1)
    for scale in (1e-3, 1e-1, 10.0):
        th = opt.theta + scale * rng.standard_normal((200, lin.n_parameters))
        Y, A = lin(th)
        check_not_below_optimum(task.cost(Y, A), opt)


def test_optima_of_the_two_conventions():
    """Literal eq 25 cannot go below 0.3; the per-step one lies below the paper's 0.041-0.046."""
    for n in (5, 13, 22):
        literal = ViapointTask("literal").exact_optimum(weights_rollout(ViapointTask("literal"), n))
        per_step = ViapointTask().exact_optimum(weights_rollout(ViapointTask(), n))
        assert literal.cost > 0.3
        assert 0.03 < per_step.cost < 0.0413


def test_check_not_below_optimum():
    check_not_below_optimum([0.5, 0.04], 0.04)
    check_not_below_optimum(0.04 * (1 - 1e-12), 0.04)             # round-off
    with pytest.raises(AssertionError, match="below the exact optimum"):
        check_not_below_optimum([0.5, 0.0399], 0.04)


def test_affine_rollout_rejects_non_affine_forcing_and_bad_shapes():
    task = ViapointTask()
    Phi = normalised_gaussians(task.phase, 4)
    with pytest.raises(ValueError, match="not affine"):
        task.affine_rollout(
            lambda th: np.einsum("tn,sdn->std", Phi, th.reshape(len(th), 2, 4) ** 2), 8)
    with pytest.raises(ValueError, match="forcing must return shape"):
        task.affine_rollout(lambda th: np.zeros((len(th), 100, 2)), 8)
    lin = weights_rollout(task, 4)
    assert isinstance(lin, AffineRollout) and lin.n_parameters == 8
    with pytest.raises(ValueError, match="thetas"):
        lin(np.zeros((2, 7)))
    with pytest.raises(ValueError, match="F must have shape"):
        task.rollout_forcing(np.zeros((3, 100, 2)))
    with pytest.raises(ValueError, match="singular"):
        # a parameter that changes nothing makes the quadratic part singular
        task.exact_optimum(AffineRollout(lin.y0, lin.a0, np.concatenate([lin.By, 0 * lin.By[:1]]),
                                         np.concatenate([lin.Ba, 0 * lin.Ba[:1]])))


# ------------------------------------------------------------------ one learning session
LWR5 = {"approximator": "LWR", "fa": {"n_basis": 5}, "selector": "offsets+slopes",
        "sigma0": 100.0, "n_updates": 15, "covar_update": "decay", "decay": 0.95}


def test_pibb_session_never_beats_the_exact_optimum():
    from lfdtext.approximators import LWR

    r = pibb_session(LWR5, 3)
    assert r["curve"].shape == (16,) and r["final_cost"] == r["curve"][-1]
    assert r["final_cost"] < r["initial_cost"]
    np.testing.assert_array_equal(pibb_session(LWR5, 3)["curve"], r["curve"])   # seeded
    assert not np.array_equal(pibb_session(LWR5, 4)["curve"], r["curve"])
    # the exact optimum of the same parameterisation bounds every cost the run saw
    task = ViapointTask()
    x, F = task.forcing_targets()
    model = LWR(5).fit(x, F)
    sel = ("offsets", "slopes")
    lin = task.approximator_rollout(model, sel)
    check_not_below_optimum(r["curve"], task.exact_optimum(lin))
    with pytest.raises(ValueError, match="not affine"):
        task.approximator_rollout(model, ("offsets", "positions"))
    # the session's affine shortcut gives the run of the general path (predict_batch)
    from lfdtext.pibb import PIBB

    def cost(th):
        return task.cost(*task.rollout_forcing(model.predict_batch(task.phase, th, sel)))
    hist = PIBB(covar_update="decay", decay=0.95, random_state=np.random.default_rng([3, 1])
                ).optimize(cost, model.parameter_vector(sel), 100.0, 15)
    np.testing.assert_allclose(hist.mean_costs, r["curve"], rtol=1e-7)
    with pytest.raises(ValueError, match="approximator"):
        pibb_session({**LWR5, "approximator": "SVR"}, 0)


# ------------------------------------------------------------------ the reference demo
def test_reference_demo_task():
    task = ReferenceDemoTask()
    assert task.t.size == 76 and task.n_parameters == 20
    assert task.gate[0] == pytest.approx(1.0) and task.gate[50] == pytest.approx(0.1, rel=1e-6)
    np.testing.assert_allclose(task.delayed_goal[0], task.start)
    # neighbours cross at 0.9 halfway, so at the first centre (t = 0) the second basis is 0.9^4
    np.testing.assert_allclose(task.features[0, :3], [1.0, 0.9**4, 0.9**16], rtol=1e-12)
    # zero weights: an Euler-integrated spring towards the delayed goal, at rest at t = 0
    Y, A = task.rollout(np.zeros((1, 20)))
    np.testing.assert_allclose(Y[0, :2], [task.start, task.start])
    dt, k, d, tau = 0.01, 100.0, 20.0, 0.5
    y, z = task.start.copy(), np.zeros(2)
    for i in range(1, 76):
        zd = (-k * (y - task.delayed_goal[i - 1]) - d * z) / tau
        y, z = y + dt * z / tau, z + dt * zd
    np.testing.assert_allclose(Y[0, -1], y, rtol=1e-12)
    # the trajectory is affine in the weights
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 30, (2, 20))
    Ya, _ = task.rollout(a[None])
    Yb, _ = task.rollout(b[None])
    Yab, _ = task.rollout((a + b)[None])
    np.testing.assert_allclose(Yab - Y, (Ya - Y) + (Yb - Y), atol=1e-10)
    assert np.all(task.cost(rng.normal(0, 30, (5, 20))) >= 0)


def test_reference_demo_cross_check():
    """lfdtext's PI^BB in the reference's setting lands near the reference's medians
    (0.066 with decay, 0.173 fixed), and decay beats fixed exploration."""
    decay = np.median(reference_demo_costs("decay", 10)[:, 1])
    fixed = np.median(reference_demo_costs("fixed", 10)[:, 1])
    assert decay < fixed
    assert 0.066 / 1.5 < decay < 0.066 * 1.5
    assert 0.173 / 1.5 < fixed < 0.173 * 1.5


@pytest.mark.parametrize("setting", [
    {"convention": "literal"}, {"start": [0.0, 0.2]}, {"goal": [1.0, 0.8]},
    {"viapoint": [0.4, 0.7]}, {"tau": 0.4}, {"duration": 1.2}, {"dt": 0.02}, {"alpha": 20.0},
    {"beta": 5.0}, {"alpha_h": 5.0}, {"via_weight": 50.0}, {"acceleration_weight": 1e-3},
    {"goal_weight": 2.0},
])
def test_every_task_setting_changes_the_cost(setting):
    def cost(task):
        x, F = task.forcing_targets()
        Fh = np.column_stack([np.interp(task.phase, x, F[:, d]) for d in range(2)])
        return task.cost(*task.rollout_forcing(Fh))
    assert cost(ViapointTask(**setting)) != pytest.approx(cost(ViapointTask()), rel=1e-6)
