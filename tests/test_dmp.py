"""Tests of lfdtext.DMP: closed forms, invariances, the scaling pitfalls, bad inputs."""
import numpy as np
import pytest

from lfdtext.base import NotFittedError
from lfdtext.dmp import DMP, similarity_matrix

T = np.linspace(0.0, 1.0, 201)
S = 10 * T**3 - 15 * T**4 + 6 * T**5  # minimum-jerk time law


def _curve(start=(0.0, 0.0), goal=(1.0, 0.0)):
    """A smooth 2-D stroke from start to goal with a bulge."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    d = goal - start
    n = np.array([-d[1], d[0]])
    return start + np.outer(S, d) + np.outer(0.4 * np.sin(np.pi * S) + 0.1 * np.sin(3 * np.pi * S), n)


@pytest.mark.parametrize("variant", ["ijspeert", "munzer"])
def test_zero_forcing_is_the_critically_damped_spring(variant):
    dmp = DMP(10, variant=variant, alpha=20.0).fit(T, _curve())
    dmp.weights_ = np.zeros_like(dmp.weights_)
    y0, g = np.array([0.2, -1.0]), np.array([1.5, 0.5])
    t, Y = dmp.rollout(start=y0, goal=g, duration=2.0, dt=0.01)
    w = 20.0 / (2 * 2.0)  # alpha / (2 tau)
    closed = g + np.outer((1 + w * t) * np.exp(-w * t), y0 - g)
    np.testing.assert_allclose(Y, closed, atol=1e-10)


@pytest.mark.parametrize("variant", ["ijspeert", "munzer"])
def test_reproduces_a_demonstration(variant):
    P = _curve()
    dmp = DMP(40, variant=variant).fit(T, P)
    t, Y = dmp.rollout()
    np.testing.assert_allclose(t, T, atol=1e-12)
    amplitude = np.ptp(P, axis=0).max()
    assert np.sqrt(np.mean((Y - P) ** 2)) < 2e-3 * amplitude
    assert np.abs(Y[-1] - P[-1]).max() < 2e-3 * amplitude


def test_more_basis_functions_fit_better():
    P = _curve()
    err = [np.abs(DMP(n).fit(T, P).rollout()[1] - P).max() for n in (5, 15, 40)]
    assert err[0] > err[1] > err[2]


def test_duration_changes_speed_not_path():
    dmp = DMP(30).fit(T, _curve())
    _, Y1 = dmp.rollout()
    t2, Y2 = dmp.rollout(duration=3.0)
    assert t2[-1] == pytest.approx(3.0)
    np.testing.assert_allclose(Y2, Y1, atol=1e-12)


def test_converges_to_goal_after_the_movement():
    dmp = DMP(30).fit(T, _curve())
    t, Y = dmp.rollout(goal=[2.0, 1.0], duration=1.0, dt=0.005)
    assert np.abs(Y[-1] - [2.0, 1.0]).max() < 0.02


def test_translation_invariance():
    dmp = DMP(30, scaling="similarity").fit(T, _curve())
    c = np.array([3.0, -2.0])
    _, Y = dmp.rollout()
    _, Yc = dmp.rollout(start=dmp.start_ + c, goal=dmp.goal_ + c)
    np.testing.assert_allclose(Yc, Y + c, atol=1e-10)


def test_similarity_scaling_rotates_the_stroke():
    dmp = DMP(30, scaling="similarity").fit(T, _curve())
    ang, k = 2.0, 0.5
    R = k * np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    _, Y = dmp.rollout()
    _, Yr = dmp.rollout(start=dmp.start_ @ R.T, goal=dmp.goal_ @ R.T)
    np.testing.assert_allclose(Yr, Y @ R.T, atol=1e-10)


def test_diagonal_scaling_mirrors_but_similarity_turns():
    """Reversing the x displacement: the classic factor mirrors the bulge, a similarity rotates it."""
    P = _curve()  # bulge towards +y
    _, Yd = DMP(30, scaling="diagonal").fit(T, P).rollout(goal=[-1.0, 0.0])
    _, Ys = DMP(30, scaling="similarity").fit(T, P).rollout(goal=[-1.0, 0.0])
    assert Yd[len(T) // 2, 1] > 0.3  # mirrored in x: the bulge stays on +y
    assert Ys[len(T) // 2, 1] < -0.3  # half turn: the bulge moves to -y
    np.testing.assert_allclose(Yd[:, 0], -P[:, 0], atol=5e-3)
    np.testing.assert_allclose(Ys, -P, atol=5e-3)


def test_goal_equal_to_start_is_handled():
    """A closed loop (start == goal) must reproduce without dividing by zero."""
    loop = np.column_stack([np.sin(2 * np.pi * S), 1 - np.cos(2 * np.pi * S)])
    for scaling in ("diagonal", "similarity"):
        dmp = DMP(40, scaling=scaling).fit(T, loop)
        _, Y = dmp.rollout()
        assert np.all(np.isfinite(Y))
        assert np.abs(Y - loop).max() < 0.02
        _, Y2 = dmp.rollout(start=[1.0, 1.0], goal=[1.0, 1.0])
        np.testing.assert_allclose(Y2, Y + 1.0, atol=1e-9)
    # a vertical stroke: x does not move, so the x factor must fall back to 1
    vert = np.column_stack([0.05 * np.sin(np.pi * S), -S])
    _, Y = DMP(30).fit(T, vert).rollout(goal=[0.0, -2.0])
    assert np.all(np.isfinite(Y)) and abs(Y[-1, 1] + 2.0) < 1e-2


def test_batched_rollout_matches_single():
    dmp = DMP(20, scaling="similarity").fit(T, _curve())
    goals = np.array([[1.0, 0.0], [0.0, 1.0], [2.0, 2.0]])
    _, Yb = dmp.rollout(goal=goals)
    assert Yb.shape == (3, len(T), 2)
    for b in range(3):
        np.testing.assert_allclose(Yb[b], dmp.rollout(goal=goals[b])[1], atol=1e-12)


def test_explicit_scale():
    dmp = DMP(30, scaling="none").fit(T, _curve())
    _, Y = dmp.rollout()
    _, Y2 = dmp.rollout(start=[0.0, 0.0], goal=[2.0, 0.0], scale=[2.0, 2.0])
    np.testing.assert_allclose(Y2, 2 * Y, atol=1e-9)
    with pytest.raises(ValueError, match="scale"):
        dmp.rollout(scale=np.ones((3, 3)))


def test_several_demonstrations_pool_into_their_mean_shape():
    demos = np.stack([_curve(goal=(1.0, 0.0)) * k for k in (0.8, 1.0, 1.2)])
    dmp = DMP(30, scaling="similarity").fit(T, demos)
    np.testing.assert_allclose(dmp.goal_, [1.0, 0.0], atol=1e-12)
    _, Y = dmp.rollout()
    np.testing.assert_allclose(Y, _curve(), atol=5e-3)


def test_gmr_forcing_term():
    P = _curve()
    dmp = DMP(forcing="gmr", n_components=12, random_state=0).fit(T, np.stack([P, P * 1.05]))
    _, Y = dmp.rollout(start=P[0], goal=P[-1])
    assert np.abs(Y - P).max() < 0.05


def test_similarity_matrix_properties():
    rng = np.random.default_rng(0)
    for D in (2, 3, 5):
        a, b = rng.normal(size=D), rng.normal(size=D)
        M = similarity_matrix(a, b)
        np.testing.assert_allclose(M @ a, b, atol=1e-12)
        R = M / (np.linalg.norm(b) / np.linalg.norm(a))
        np.testing.assert_allclose(R.T @ R, np.eye(D), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        Mh = similarity_matrix(a, -a)
        np.testing.assert_allclose(Mh @ a, -a, atol=1e-12)
        assert np.linalg.det(Mh) == pytest.approx(1.0)
    np.testing.assert_array_equal(similarity_matrix(np.zeros(2), np.ones(2)), np.eye(2))


def test_estimator_contract_and_bad_inputs():
    dmp = DMP(12, variant="munzer")
    assert dmp.get_params()["n_basis"] == 12 and "munzer" in repr(dmp)
    with pytest.raises(NotFittedError):
        dmp.rollout()
    P = _curve()
    P0 = P.copy()
    assert dmp.fit(T, P) is dmp
    np.testing.assert_array_equal(P, P0)
    with pytest.raises(ValueError, match="increasing"):
        DMP().fit(T[::-1], P)
    with pytest.raises(ValueError, match="NaN"):
        DMP().fit(T, np.where(P > 0.5, np.nan, P))
    with pytest.raises(ValueError, match="samples"):
        DMP().fit(T[:-1], P)
    with pytest.raises(ValueError, match="n_basis"):
        DMP(1).fit(T, P)
    with pytest.raises(TypeError, match="n_basis"):
        DMP(2.5).fit(T, P)
    with pytest.raises(ValueError, match="variant"):
        DMP(variant="rhythmic").fit(T, P)
    with pytest.raises(ValueError, match="scaling"):
        DMP(scaling="mirror").fit(T, P)
    with pytest.raises(ValueError, match="start"):
        dmp.rollout(start=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="duration"):
        dmp.rollout(duration=-1.0)


@pytest.mark.parametrize("variant", ["ijspeert", "munzer"])
def test_phase_gating_and_basis_closed_forms(variant):
    dmp = DMP(8, variant=variant, alpha_s=3.0, alpha_h=6.0).fit(T, _curve())
    t = np.linspace(0.0, 2.0, 9)
    if variant == "ijspeert":
        np.testing.assert_allclose(dmp.phase(t, tau=2.0), np.exp(-3.0 * t / 2.0), rtol=1e-14)
        np.testing.assert_allclose(dmp.gating(t, tau=2.0), np.exp(-3.0 * t / 2.0), rtol=1e-14)
    else:
        np.testing.assert_allclose(dmp.phase(t, tau=1.5), np.minimum(t / 1.5, 1.0), rtol=1e-14)
        np.testing.assert_allclose(dmp.gating(t, tau=2.0),
                                   1.0 / (1.0 + np.exp(6.0 * (t / 2.0 - 1.0))), rtol=1e-14)
    x = np.linspace(0.0, 1.0, 5)
    psi = np.exp(-dmp.widths_ * (x[:, None] - dmp.centers_) ** 2)
    np.testing.assert_allclose(dmp.basis(x), psi / psi.sum(axis=1, keepdims=True), rtol=1e-12)


@pytest.mark.parametrize("bad_tau", [0.0, -1.0, np.nan, np.inf])
def test_phase_and_gating_reject_bad_tau(bad_tau):
    dmp = DMP(8).fit(T, _curve())
    for method in (dmp.phase, dmp.gating):
        with pytest.raises(ValueError, match="tau"):
            method([0.0, 0.5], tau=bad_tau)


def test_phase_gating_basis_reject_nan_and_bad_parameters():
    dmp = DMP(8).fit(T, _curve())
    for method in (dmp.phase, dmp.gating):
        with pytest.raises(ValueError, match="t contains NaN"):
            method([0.0, np.nan])
    with pytest.raises(ValueError, match="x contains NaN"):
        dmp.basis([0.5, np.nan])
    with pytest.raises(TypeError, match="tau"):
        dmp.phase([0.0], tau="long")
    with pytest.raises(NotFittedError):
        DMP(8).phase([0.0])              # no tau given and none learned
    assert DMP(8).phase([0.0, 1.0], tau=1.0).shape == (2,)   # an explicit tau needs no fit
    for name, value in (("alpha_s", 0.0), ("alpha_s", -1.0), ("alpha_h", np.nan)):
        model = DMP(8, variant="ijspeert" if name == "alpha_s" else "munzer", **{name: value})
        with pytest.raises(ValueError, match=name):
            model.phase([0.0], tau=1.0)
        with pytest.raises(ValueError, match=name):
            model.gating([0.0], tau=1.0)


def test_similarity_matrix_rejects_bad_inputs():
    with pytest.raises(ValueError, match="d_from contains NaN"):
        similarity_matrix([np.nan, 1.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="d_to contains NaN"):
        similarity_matrix([1.0, 0.0], [1.0, np.inf])
    with pytest.raises(ValueError, match="same length"):
        similarity_matrix([1.0, 0.0], [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="1-D"):
        similarity_matrix(np.eye(2), np.eye(2))
    for bad in (-1e-3, np.nan):
        with pytest.raises(ValueError, match="tol"):
            similarity_matrix([1.0, 0.0], [0.0, 1.0], tol=bad)


# ---------------------------------------------------------------- forcing terms from approximators
def _viapoint_demo():
    """Munzer et al.'s demonstration: a cubic from (0, 0.1) to (1, 0.9) in 0.5 s."""
    t = np.linspace(0.0, 0.5, 51)
    s = t / 0.5
    law = 3 * s**2 - 2 * s**3
    return t, np.c_[law, 0.1 + 0.8 * law]


def _approximators():
    from lfdtext.approximators import IRFRLS, LWPR, LWR, RBFN, GMRApproximator

    return [LWR(8), RBFN(10), IRFRLS(15, gamma=10.0, regularization=0.01, random_state=0),
            GMRApproximator(5, random_state=0, max_iter=300),
            LWPR(w_gen=0.2, init_D=1200.0, n_iter=5, random_state=0)]


def test_default_approximator_none_keeps_the_builtin_forcing():
    P = _curve()
    for kw in ({}, {"variant": "munzer"}, {"forcing": "gmr", "random_state": 0}):
        a = DMP(12, **kw).fit(T, P).rollout()[1]
        b = DMP(12, approximator=None, **kw).fit(T, P).rollout()[1]
        np.testing.assert_array_equal(a, b)


def test_approximator_targets_are_the_corrected_eq4():
    from lfdtext.approximators import LWR

    t, Y = _viapoint_demo()
    dmp = DMP(variant="munzer", alpha=20.0, approximator=LWR(7)).fit(t, Y)
    tau = t[-1]
    yd = np.gradient(Y, t, axis=0, edge_order=2)
    ydd = np.gradient(yd, t, axis=0, edge_order=2)
    g = Y[-1]
    # spring towards the goal: beta (g - y), not (y - g) as the paper's Eq. 1 prints
    target = (tau**2 * ydd - 20.0 * (5.0 * (g - Y) - tau * yd))
    h = 1.0 / (1.0 + np.exp(10.0 * (t / tau - 1.0)))
    x = t / tau
    for k in range(2):
        ref = LWR(7).fit(x, target[:, k] / h)
        np.testing.assert_allclose(dmp.approximators_[k].predict(x), ref.predict(x), atol=1e-10)
    assert not hasattr(dmp.approximator, "n_basis_")          # the model passed is not fitted


@pytest.mark.parametrize("k", range(5))
def test_approximator_dmp_reproduces_the_demonstration(k):
    appr = _approximators()[k]
    t, Y = _viapoint_demo()
    dmp = DMP(variant="munzer", approximator=appr).fit(t, Y)
    _, R = dmp.rollout()
    assert np.abs(R - Y).max() < 0.02


def test_rollout_batch_equals_a_loop_and_an_ode_solver():
    from scipy.integrate import solve_ivp

    from lfdtext.approximators import LWR

    t, Y = _viapoint_demo()
    dmp = DMP(variant="munzer", approximator=LWR(6)).fit(t, Y)
    sel = ("offsets", "slopes", "centers")
    th = dmp.parameter_vector(sel)
    assert th.shape == (dmp.n_parameters(sel),) == (2 * 6 * 3,)
    thetas = th + 0.2 * np.random.default_rng(0).normal(size=(15, th.size))
    tb, Yb = dmp.rollout_batch(thetas, sel, duration=1.0, dt=0.01)
    assert Yb.shape == (15, 101, 2)
    loop = np.stack([dmp.with_parameter_vector(v, sel).rollout(duration=1.0, dt=0.01)[1]
                     for v in thetas])
    np.testing.assert_allclose(Yb, loop, atol=1e-12)
    np.testing.assert_allclose(dmp.rollout_batch(th, sel)[1], dmp.rollout()[1], atol=1e-12)
    # an independent integrator of tau z' = alpha (beta (g - y) - z) + h f(x), tau y' = z
    one = dmp.with_parameter_vector(thetas[3], sel)
    tau, a, b, g = 1.0, 25.0, 25.0 / 4, dmp.goal_

    def rhs(s, u):
        y, z = u[:2], u[2:]
        f = np.array([m.predict([min(s / tau, 1.0)])[0] for m in one.approximators_])
        h = 1.0 / (1.0 + np.exp(10.0 * (s / tau - 1.0)))
        return np.r_[z / tau, (a * (b * (g - y) - z) + h * f) / tau]

    fine_t, fine = dmp.rollout_batch(thetas[3], sel, duration=1.0, dt=0.001)
    sol = solve_ivp(rhs, (0, 1.0), np.r_[dmp.start_, 0, 0], t_eval=fine_t[::50], rtol=1e-10,
                    atol=1e-12, max_step=1e-3)
    np.testing.assert_allclose(fine[::50], sol.y[:2].T, atol=2e-5)


def test_parameter_vector_round_trip_and_settings_matter():
    from lfdtext.approximators import LWR

    t, Y = _viapoint_demo()
    dmp = DMP(variant="munzer", approximator=LWR(5)).fit(t, Y)
    same = dmp.with_parameter_vector(dmp.parameter_vector("offsets"), "offsets")
    np.testing.assert_allclose(same.rollout()[1], dmp.rollout()[1], atol=1e-14)
    zero = dmp.with_parameter_vector(np.zeros(dmp.n_parameters("offsets")), ["offsets"])
    assert not np.allclose(zero.rollout()[1], dmp.rollout()[1])
    np.testing.assert_allclose(dmp.parameter_vector("offsets")[:5],
                               dmp.approximators_[0].offsets_[:, 0])
    other = DMP(variant="munzer", approximator=LWR(9)).fit(t, Y)
    assert not np.allclose(other.rollout()[1], dmp.rollout()[1])


def test_approximator_errors():
    from lfdtext.approximators import LWR, RBFN

    t, Y = _viapoint_demo()
    with pytest.raises(TypeError, match="approximator must be"):
        DMP(approximator="lwr").fit(t, Y)
    with pytest.raises(ValueError, match="exclude each other"):
        DMP(forcing="gmr", approximator=LWR(4)).fit(t, Y)
    plain = DMP(10).fit(t, Y)
    with pytest.raises(ValueError, match="approximator"):
        plain.parameter_vector("offsets")
    dmp = DMP(approximator=RBFN(4)).fit(t, Y)
    with pytest.raises(ValueError, match="no 'slopes' block"):
        dmp.parameter_vector("slopes")
    with pytest.raises(ValueError, match="8 entries"):
        dmp.rollout_batch(np.zeros((3, 7)), "offsets")
    with pytest.raises(ValueError, match="start must"):
        dmp.rollout_batch(np.zeros(8), "offsets", start=np.zeros((2, 2)))
    with pytest.raises(NotFittedError):
        DMP(approximator=LWR(3)).rollout_batch(np.zeros(6), "offsets")


@pytest.mark.parametrize("n", [1, 2, 3, 40])
def test_integrate_states_against_scipy_dlsim(n):
    """The filter form of the exact recurrence against scipy's discrete-time simulator."""
    from scipy.signal import dlsim

    from lfdtext.dmp import _exact_step_maps, integrate_states

    rng = np.random.default_rng(n)
    Ad, Bd = _exact_step_maps(25.0, 6.25, 0.8, 0.01)
    e0 = rng.normal(size=(3, 2))
    f = 50.0 * rng.normal(size=(3, n - 1, 2))
    f_in = f.copy()
    e, z = integrate_states(Ad, Bd, e0, f)
    assert e.shape == z.shape == (3, n, 2)
    np.testing.assert_array_equal(f, f_in)                    # inputs untouched
    for b in range(3):
        for d in range(2):
            u = np.append(f[b, :, d], 0.0)                   # dlsim's last input is unused
            _, _, x = dlsim((Ad, Bd[:, None], np.eye(2), np.zeros((2, 1)), 1.0), u[:, None],
                            x0=[e0[b, d], 0.0])
            np.testing.assert_allclose(e[b, :, d], x[:, 0], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(z[b, :, d], x[:, 1], rtol=1e-12, atol=1e-12)
