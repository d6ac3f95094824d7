"""Tests of lfdtext.dsgmr against closed-form spring-damper responses."""
from __future__ import annotations

import numpy as np
import pytest

from lfdtext import GMR
from lfdtext.dsgmr import (
    attractor_path,
    lqr_gains,
    lqr_track,
    simulate,
    stiffness_profile,
    virtual_attractor,
)


def critically_damped(x0, v0, omega, t):
    """x(t) of x'' = -omega^2 x - 2 omega x' (closed form)."""
    return (x0 + (v0 + omega * x0) * t) * np.exp(-omega * t)


def test_simulate_matches_closed_form_critically_damped():
    omega, dt, n = 7.0, 0.01, 150
    t = dt * np.arange(n)
    x0, v0 = np.array([1.0, -0.5]), np.array([0.3, 2.0])
    x, _ = simulate(np.zeros((n, 2)), omega**2 * np.eye(2), 2 * omega * np.eye(2), dt, x0, v0)
    ref = np.stack([critically_damped(x0[i], v0[i], omega, t) for i in range(2)], axis=1)
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-10)


def test_full_matrix_gains_decouple_along_eigenvectors():
    rng = np.random.default_rng(0)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    cov = Q @ np.diag([0.01, 0.1, 1.0]) @ Q.T
    K_P, K_V = stiffness_profile(cov[None], 10.0, 200.0)
    dt, n = 0.005, 200
    t = dt * np.arange(n)
    goal = np.array([0.2, -0.1, 0.4])
    x0, v0 = np.array([1.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
    x, _ = simulate(np.tile(goal, (n, 1)), K_P[0], K_V[0], dt, x0, v0)
    k, V = np.linalg.eigh(K_P[0])
    e0, ev = V.T @ (x0 - goal), V.T @ v0
    ref = goal + np.stack([critically_damped(e0[i], ev[i], np.sqrt(k[i]), t)
                           for i in range(3)], axis=1) @ V.T
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("scaling", ["linear", "log"])
def test_stiffness_profile_bounds_and_structure(scaling):
    rng = np.random.default_rng(1)
    B = rng.normal(size=(50, 2, 2))
    cov = B @ np.swapaxes(B, 1, 2) + 0.05 * np.eye(2)
    K_P, K_V = stiffness_profile(cov, 5.0, 300.0, scaling=scaling)
    k = np.linalg.eigvalsh(K_P)
    assert k.min() == pytest.approx(5.0) and k.max() == pytest.approx(300.0)
    assert np.all(k >= 5.0 - 1e-9) and np.all(k <= 300.0 + 1e-9)
    np.testing.assert_allclose(K_V @ K_V, 4 * K_P, rtol=1e-10, atol=1e-9)
    # stiff along the direction of least variance
    for j in range(50):
        s, V = np.linalg.eigh(cov[j])
        kk = V.T @ K_P[j] @ V
        assert abs(kk[0, 1]) < 1e-8 and kk[0, 0] >= kk[1, 1]
    # by hand for one matrix pair: the eigenvalue map of Eq. (3)
    lam = 1.0 / np.linalg.eigvalsh(cov)
    lo, hi = lam.min(), lam.max()
    j = 7
    expect = (5.0 + 295.0 * (lam[j] - lo) / (hi - lo) if scaling == "linear"
              else 5.0 * 60.0 ** (np.log(lam[j] / lo) / np.log(hi / lo)))
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(K_P[j])), np.sort(expect), rtol=1e-10)
    Kc, _ = stiffness_profile(np.tile(np.eye(2), (4, 1, 1)), 1.0, 50.0)
    np.testing.assert_allclose(Kc, 50.0 * np.eye(2)[None].repeat(4, 0))


def test_virtual_attractor_reproduces_the_demonstration():
    dt, n = 0.002, 500
    t = dt * np.arange(n)
    x = np.stack([np.sin(2 * t), t**2 - t], axis=1)
    k_p = 100.0
    k_v = 2 * np.sqrt(k_p)
    y = virtual_attractor(x, dt, k_p, k_v)
    v0 = np.gradient(x, dt, axis=0, edge_order=2)[0]
    xs, _ = simulate(y, k_p * np.eye(2), k_v * np.eye(2), dt, x[0], v0)
    assert np.abs(xs - x).max() < 5e-3
    # with the path itself as attractor the point lags far behind
    xl, _ = simulate(x, k_p * np.eye(2), k_v * np.eye(2), dt, x[0], v0)
    assert np.abs(xl - x).max() > 5 * np.abs(xs - x).max()


def test_virtual_attractor_with_time_varying_matrix_gains():
    """Per-step matrix gains: the attractor reproduces the path under those gains
    (oracle: the simulated spring-damper), and constant matrices k I give the scalar form."""
    dt, n = 0.002, 500
    t = dt * np.arange(n)
    x = np.stack([np.sin(2 * t), t**2 - t], axis=1)
    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.normal(size=(2, 2)))
    k = np.stack([np.linspace(50.0, 400.0, n), np.linspace(300.0, 80.0, n)], axis=1)
    K_P = np.einsum("ij,tj,kj->tik", Q, k, Q)
    K_V = np.einsum("ij,tj,kj->tik", Q, 2 * np.sqrt(k), Q)
    y = virtual_attractor(x, dt, K_P, K_V)
    v0 = np.gradient(x, dt, axis=0, edge_order=2)[0]
    xs, _ = simulate(y, K_P, K_V, dt, x[0], v0)
    assert np.abs(xs - x).max() < 5e-3
    eye = np.broadcast_to(np.eye(2), (n, 2, 2))
    np.testing.assert_allclose(virtual_attractor(x, dt, 100.0 * eye, 20.0 * eye),
                               virtual_attractor(x, dt, 100.0, 20.0), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="k_p"):
        virtual_attractor(x, dt, K_P[:-1], K_V)
    with pytest.raises(ValueError, match="k_p"):
        virtual_attractor(x, dt, -K_P, K_V)


def test_push_is_recovered_stiff_faster_than_soft():
    dt, n = 0.01, 300
    target = np.zeros((n, 2))
    push = np.zeros((n, 2))
    push[100:105] = [50.0, 0.0]
    out = {}
    for k in (20.0, 200.0):
        x, _ = simulate(target, k * np.eye(2), 2 * np.sqrt(k) * np.eye(2), dt, force=push)
        assert np.abs(x[:100]).max() == 0.0          # no perturbation: stays on the path
        out[k] = x
    assert np.abs(out[200.0][100:]).max() < np.abs(out[20.0][100:]).max()
    assert np.abs(out[200.0][-1]).max() < 1e-6 and np.abs(out[20.0][-1]).max() < 1e-2


def test_attractor_path_from_gmr():
    rng = np.random.default_rng(2)
    t = np.tile(np.linspace(0, 1, 100), 4)
    y = np.stack([np.sin(3 * t), np.cos(3 * t)], 1) + 0.01 * rng.normal(size=(400, 2))
    model = GMR(5, random_state=0, max_iter=300).fit(t, y)
    mean, cov = attractor_path(model, np.linspace(0, 1, 20))
    m_ref, c_ref = model.predict(np.linspace(0, 1, 20)[:, None], return_cov=True)
    np.testing.assert_array_equal(mean, m_ref)
    np.testing.assert_array_equal(cov, c_ref)


def test_bad_inputs():
    with pytest.raises(ValueError, match="k_max"):
        stiffness_profile(np.eye(2)[None], 10.0, 1.0)
    with pytest.raises(ValueError, match="positive definite"):
        stiffness_profile(np.diag([1.0, -1.0])[None], 1.0, 10.0)
    with pytest.raises(ValueError, match="scaling"):
        stiffness_profile(np.eye(2)[None], 1.0, 10.0, scaling="exp")
    with pytest.raises(ValueError, match="K_P"):
        simulate(np.zeros((5, 2)), np.eye(3), np.eye(2), 0.1)
    with pytest.raises(ValueError, match="force"):
        simulate(np.zeros((5, 2)), np.eye(2), np.eye(2), 0.1, force=np.zeros((4, 2)))
    with pytest.raises(ValueError, match="dt"):
        virtual_attractor(np.zeros((5, 2)), 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        simulate(np.full((5, 2), np.nan), np.eye(2), np.eye(2), 0.1)


def test_point_mass_ds_gmr_stiff_where_demos_agree():
    """End to end on a 2-D point mass: demonstrations that agree in the first
    half and spread in the second; the learned stiffness is high first and
    low later, so a push early is undone faster than the same push late."""
    rng = np.random.default_rng(3)
    dt, n = 0.01, 200
    t = dt * np.arange(n)
    s = t / t[-1]
    demos = []
    for _ in range(8):
        spread = rng.normal(scale=0.3, size=2) * np.clip(2 * s - 1, 0, None)[:, None] ** 2
        demos.append(np.stack([s, np.sin(np.pi * s)], 1) + spread)
    Y = np.stack([virtual_attractor(x, dt, 100.0, 20.0) for x in demos])
    model = GMR(6, random_state=0, max_iter=500).fit(np.tile(t, 8), Y.reshape(-1, 2))
    mu, cov = attractor_path(model, t)
    K_P, K_V = stiffness_profile(cov, 10.0, 400.0, scaling="log")
    k_early = np.linalg.eigvalsh(K_P[40]).min()
    k_late = np.linalg.eigvalsh(K_P[180]).min()
    assert k_early > 5 * k_late
    free, _ = simulate(mu, K_P, K_V, dt)
    deviation = {}
    for start in (40, 150):
        push = np.zeros((n, 2))
        push[start:start + 3] = [0.0, 80.0]
        x, _ = simulate(mu, K_P, K_V, dt, force=push)
        deviation[start] = np.linalg.norm(x[start + 30] - free[start + 30])
    assert deviation[40] < 0.2 * deviation[150]


def test_lqr_gains_converge_to_the_discrete_riccati_solution():
    from scipy.linalg import solve_discrete_are

    from lfdtext.dsgmr import _double_integrator

    dt, n, r = 0.01, 2000, 1e-3
    cov = np.array([[0.02, 0.005], [0.005, 0.1]])
    K, k = lqr_gains(np.zeros((n, 2)), np.tile(cov, (n, 1, 1)), dt, r)
    A, B = _double_integrator(2, dt, 1.0)
    Q = np.zeros((4, 4))
    Q[:2, :2] = np.linalg.inv(cov)
    P = solve_discrete_are(A, B, Q, r * np.eye(2))
    K_ref = np.linalg.solve(r * np.eye(2) + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(K[0], K_ref, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(k[0], 0.0, atol=1e-12)


def test_lqr_minimal_intervention():
    """The same push is corrected along the precise direction and largely
    left alone along the direction in which the demonstrations vary."""
    dt, n = 0.01, 200
    cov = np.tile(np.diag([1e-4, 1.0]), (n, 1, 1))
    target = np.zeros((n, 2))
    x, _, _ = lqr_track(target, cov, dt, control_cost=1e-3)
    np.testing.assert_allclose(x, 0.0, atol=1e-12)         # on the path, nothing to do
    push = np.zeros((n, 2))
    push[50:53] = [30.0, 30.0]
    x, _, _ = lqr_track(target, cov, dt, control_cost=1e-3, force=push)
    assert abs(x[90, 0]) < 0.05 * abs(x[90, 1])
    with pytest.raises(ValueError, match="cov"):
        lqr_gains(target, cov[:, :1, :1], dt)


def test_attractor_path_from_tpgmr_for_new_frames():
    from lfdtext.tpgmm import TPGMR, time_frames

    rng = np.random.default_rng(4)
    t = np.linspace(0, 1, 50)
    X, A, b = [], [], []
    for _ in range(4):
        a, p = rng.uniform(-1, 1), rng.normal(size=2)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        X.append(np.column_stack([t, np.stack([t, t**2], 1) @ R.T + p]))
        Af, bf = time_frames(R[None], p[None])
        A.append(Af)
        b.append(bf)
    model = TPGMR(3, in_dims=[0], init="time", max_iter=300).fit(np.array(X), np.array(A), np.array(b))
    mean, cov = attractor_path(model, t, A[0], b[0])
    np.testing.assert_allclose(mean, X[0][:, 1:], atol=0.05)
    assert cov.shape == (50, 2, 2)
