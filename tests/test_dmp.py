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
    assert th.shape == (dmp.parameter_vector_size(sel),) == (2 * 6 * 3,)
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
    zero = dmp.with_parameter_vector(np.zeros(dmp.parameter_vector_size("offsets")), ["offsets"])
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


@pytest.mark.parametrize("n", [1, 2, 3, 40, 256, 257, 258, 300])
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


# ---------------------------------------------------------------- linear-cost rollouts
def _dense_oracle(alpha, beta, tau, dt, e0, f):
    """The exact discrete system unrolled densely, as the convolution it is: the step
    maps from the exponential of the augmented matrix, ``A^k`` by repeated
    products, and one product with the (n - 1, n - 1) lower-triangular Toeplitz
    matrix of the impulse response ``A^m b``. O(n^2): short horizons only."""
    from scipy.linalg import expm, toeplitz

    M = np.zeros((3, 3))
    M[0, 1], M[1, 0], M[1, 1], M[1, 2] = 1 / tau, -alpha * beta / tau, -alpha / tau, 1 / tau
    E = expm(M * dt)
    A, b = E[:2, :2], E[:2, 2]
    n = f.shape[-2] + 1
    powers = [np.eye(2)]
    for _ in range(n - 1):
        powers.append(A @ powers[-1])
    powers = np.array(powers)                               # (n, 2, 2)
    h = powers[:-1] @ b                                      # (n - 1, 2)
    out = []
    for s in (0, 1):
        x = powers[:, s, 0][:, None] * e0[..., None, :]
        x = np.broadcast_to(x, np.broadcast_shapes(x.shape, f.shape[:-2] + (n, f.shape[-1])))
        x = x.copy()
        x[..., 1:, :] += toeplitz(h[:, s], np.zeros(n - 1)) @ f
        out.append(x)
    return out


@pytest.mark.parametrize("n", [1, 2, 65, 257, 258, 322, 1000, 2001])
def test_integrate_states_equals_the_dense_convolution(n):
    """Every block length, across block boundaries, batched, slow and fast dynamics."""
    from lfdtext.dmp import _exact_step_maps, integrate_states

    rng = np.random.default_rng(n)
    for tau, dt in ((0.8, 0.01), (20.0, 1e-3)):
        Ad, Bd = _exact_step_maps(25.0, 6.25, tau, dt)
        e0 = rng.normal(size=(3, 2))
        f = 50.0 * rng.normal(size=(3, n - 1, 2))
        e_ref, z_ref = _dense_oracle(25.0, 6.25, tau, dt, e0, f)
        e, z = integrate_states(Ad, Bd, e0, f)
        scale = max(np.abs(e_ref).max(), 1.0)
        np.testing.assert_allclose(e, e_ref, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(z, z_ref, rtol=0, atol=1e-12 * max(np.abs(z_ref).max(), 1.0))
        e_only, none = integrate_states(Ad, Bd, e0, f, velocity=False)
        assert none is None
        np.testing.assert_allclose(e_only, e, rtol=0, atol=1e-14 * scale)
        # one start for a batch of forcings, one forcing for a batch of starts
        e1, _ = integrate_states(Ad, Bd, e0[0], f)
        np.testing.assert_allclose(e1, _dense_oracle(25.0, 6.25, tau, dt, e0[0], f)[0],
                                   rtol=0, atol=1e-12 * scale)
        e2, _ = integrate_states(Ad, Bd, e0, f[0])
        np.testing.assert_allclose(e2, _dense_oracle(25.0, 6.25, tau, dt, e0, f[0])[0],
                                   rtol=0, atol=1e-12 * scale)


def _basis_forcing(dmp, t_mid, tau):
    """The gated forcing term of a built-in (least-squares) DMP from its formulas."""
    if dmp.variant == "ijspeert":
        x = np.exp(-dmp.alpha_s * t_mid / tau)
        gate = x
    else:
        x = np.minimum(t_mid / tau, 1.0)
        gate = 1.0 / (1.0 + np.exp(dmp.alpha_h * (t_mid / tau - 1.0)))
    psi = np.exp(-dmp.widths_ * (x[:, None] - dmp.centers_) ** 2)
    return gate[:, None] * (psi / psi.sum(axis=1, keepdims=True)) @ dmp.weights_


@pytest.mark.parametrize("variant", ["ijspeert", "munzer"])
def test_rollout_at_1khz_equals_the_dense_route(variant):
    """A 1.5 s movement at 1 kHz (1501 samples, 24 blocks) against the dense formula."""
    dmp = DMP(30, variant=variant).fit(T, _curve())
    goals = np.array([[1.3, 0.2], [0.4, -0.8]])
    t, Y = dmp.rollout(goal=goals, duration=1.5, dt=1e-3)
    assert Y.shape == (2, 1501, 2) and Y.flags.c_contiguous
    tau, dt = 1.5, 1e-3
    f_ref = _basis_forcing(dmp, np.arange(1500) * dt + 0.5 * dt, tau)
    for b in range(2):
        d_ref, d_new = dmp.goal_ - dmp.start_, goals[b] - dmp.start_
        scale = np.where(np.abs(d_ref) < 1e-6 * dmp.amplitude_, 1.0, d_new / d_ref)
        e, _ = _dense_oracle(dmp.alpha, dmp.alpha / 4, tau, dt, dmp.start_ - goals[b],
                             f_ref * scale)
        np.testing.assert_allclose(Y[b], goals[b] + e, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t, np.arange(1501) * 1e-3, atol=1e-15)


def test_rollout_equals_an_ode_solver_with_the_forcing_held_over_each_step():
    """The discrete map is exact: integrate the ODE step by step with the held value."""
    from scipy.integrate import solve_ivp

    dmp = DMP(15, variant="munzer").fit(T, _curve())
    tau, dt = 1.2, 0.006
    t, Y = dmp.rollout(goal=[1.5, 0.5], duration=tau, dt=dt)
    g = np.array([1.5, 0.5])
    scale = np.where(np.abs(dmp.goal_ - dmp.start_) < 1e-9, 1.0,
                     (g - dmp.start_) / np.where(np.abs(dmp.goal_ - dmp.start_) < 1e-9, 1.0,
                                                 dmp.goal_ - dmp.start_))
    f = _basis_forcing(dmp, t[:-1] + 0.5 * dt, tau) * scale
    a, b = dmp.alpha, dmp.alpha / 4
    state = np.r_[dmp.start_, 0.0, 0.0]
    for k in range(0, len(t) - 1):
        def rhs(_, u, fk=f[k]):
            return np.r_[u[2:] / tau, (a * (b * (g - u[:2]) - u[2:]) + fk) / tau]
        state = solve_ivp(rhs, (0.0, dt), state, method="DOP853", rtol=1e-13,
                          atol=1e-14).y[:, -1]
        if k % 40 == 0 or k == len(t) - 2:
            np.testing.assert_allclose(Y[k + 1], state[:2], rtol=0, atol=1e-10)


def test_a_minute_at_1khz_in_linear_memory():
    """60 001 samples: the dense route needed 29 GB; this one stays within 10 MB."""
    import tracemalloc

    dmp = DMP(30).fit(T, _curve())
    tracemalloc.start()
    try:
        t, Y = dmp.rollout(duration=60.0, dt=1e-3)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert Y.shape == (60001, 2) and np.all(np.isfinite(Y))
    assert peak < 10e6, f"peak {peak / 1e6:.1f} MB"
    # the path does not depend on the speed: the 1 s rollout sampled at the same phases
    _, Y1 = dmp.rollout(duration=1.0, dt=1e-3 / 60)
    np.testing.assert_allclose(Y, Y1, atol=1e-9)


def test_rollout_size_budget_and_bad_steps():
    from lfdtext.dmp import MAX_STEPS, MAX_VALUES

    dmp = DMP(10).fit(T, _curve())
    with pytest.raises(ValueError, match=r"duration / dt.*MAX_STEPS = 1e\+08"):
        dmp.rollout(duration=1e9, dt=1e-3)
    with pytest.raises(ValueError, match="MAX_STEPS"):
        dmp.rollout(duration=1e300, dt=1e-300)
    with pytest.raises(ValueError, match="MAX_STEPS"):
        dmp.rollout(dt=1e-9)
    with pytest.raises(ValueError, match="MAX_VALUES"):       # 20 000 x 10^5 x 2 values
        dmp.rollout(goal=np.ones((20_000, 2)), duration=100.0, dt=1e-3)
    assert MAX_STEPS == 10**8 and MAX_VALUES == 10**9
    for bad in ("0.01", None, [0.01]):
        if bad is not None:
            with pytest.raises(TypeError, match="dt"):
                dmp.rollout(dt=bad)
        with pytest.raises(TypeError, match="duration"):
            dmp.rollout(duration=bad if bad is not None else "1")
    with pytest.raises(TypeError, match="duration"):
        dmp.rollout(duration=True)
    for bad in (0.0, -1e-3, np.nan, np.inf):
        with pytest.raises(ValueError, match="dt"):
            dmp.rollout(dt=bad)
        with pytest.raises(ValueError, match="duration"):
            dmp.rollout(duration=bad)
    with pytest.raises(ValueError, match="smaller than duration"):
        dmp.rollout(duration=1.0, dt=3.0)


def test_rollout_rejects_strings_as_scale():
    dmp = DMP(10, scaling="none").fit(T, _curve())
    for bad in ("2", ["a", "b"], [[1, 0], ["0", 1]], "abc"):
        with pytest.raises(TypeError, match="scale"):
            dmp.rollout(scale=bad)
    with pytest.raises(ValueError, match="scale"):
        dmp.rollout(scale=[1.0, np.nan])
    _, Y = dmp.rollout(scale=np.float32(2.0))
    np.testing.assert_allclose(Y, dmp.rollout(scale=[2.0, 2.0])[1], atol=1e-12)


def test_rollout_batch_at_1khz_equals_the_dense_route_and_is_budgeted():
    from lfdtext.approximators import LWR
    from lfdtext.dmp import MAX_VALUES

    t, Y = _viapoint_demo()
    dmp = DMP(variant="munzer", approximator=LWR(6)).fit(t, Y)
    sel = ("offsets", "slopes")
    th = dmp.parameter_vector(sel)
    thetas = th + 0.3 * np.random.default_rng(1).normal(size=(4, th.size))
    tb, Yb = dmp.rollout_batch(thetas, sel, duration=2.5, dt=1e-3)   # 2 chunks, 40 blocks
    assert Yb.shape == (4, 2501, 2)
    tm = tb[:-1] + 0.5e-3
    gate = 1.0 / (1.0 + np.exp(10.0 * (tm / 2.5 - 1.0)))      # Munzer's sigmoid, alpha_h = 10
    for s in range(4):
        one = dmp.with_parameter_vector(thetas[s], sel)
        f = gate[:, None] * np.column_stack([m.predict(np.minimum(tm / 2.5, 1.0))
                                             for m in one.approximators_])
        e, _ = _dense_oracle(25.0, 6.25, 2.5, 1e-3, dmp.start_ - dmp.goal_, f)
        np.testing.assert_allclose(Yb[s], dmp.goal_ + e, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="MAX_VALUES"):
        dmp.rollout_batch(np.tile(th, (10_000, 1)), sel, duration=100.0, dt=1e-3)
    with pytest.raises(ValueError, match="MAX_STEPS"):
        dmp.rollout_batch(th, sel, duration=1e9, dt=1e-3)
    assert 10_000 * 100_001 * 2 > MAX_VALUES
