"""PI^BB (lfdtext.pibb) against hand-written eqs 20-24 and on quadratics with known optima."""
from __future__ import annotations

import math

import numpy as np
import pytest

from lfdtext.pibb import PIBB, PIBBHistory, cost_to_weights


def quadratic(optimum):
    optimum = np.asarray(optimum, dtype=float)

    def cost(thetas):
        return np.sum((thetas - optimum) ** 2, axis=1)
    return cost


# ------------------------------------------------------------------ eq 22
def test_cost_to_weights_by_hand():
    w = cost_to_weights([2.0, 0.0, 1.0], eliteness=10)
    raw = [math.exp(-10.0), 1.0, math.exp(-5.0)]
    np.testing.assert_allclose(w, np.array(raw) / sum(raw), rtol=1e-14)
    np.testing.assert_allclose(cost_to_weights([3.0, 3.0, 3.0, 3.0]), 0.25)
    # the map is invariant to shifting and scaling the costs
    np.testing.assert_allclose(cost_to_weights([7.0, 5.0, 6.0], 10), cost_to_weights([4, 0, 2], 10),
                               rtol=1e-14)
    W = cost_to_weights([[2.0, 0.0, 1.0], [1.0, 1.0, 1.0]], 10)
    np.testing.assert_allclose(W[0], w)
    np.testing.assert_allclose(W[1], 1 / 3)
    # a smaller eliteness spreads the weight
    assert cost_to_weights([0.0, 1.0], 1)[1] > cost_to_weights([0.0, 1.0], 10)[1]


@pytest.mark.parametrize("kwargs, match", [
    ({"costs": [], "eliteness": 10}, "costs"),
    ({"costs": [1.0, np.nan], "eliteness": 10}, "costs"),
    ({"costs": [1.0, 2.0], "eliteness": 0.0}, "eliteness"),
])
def test_cost_to_weights_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cost_to_weights(**kwargs)


# ------------------------------------------------------------------ eqs 20, 23, 24
def _update_by_hand(samples, costs, old_mean, h):
    """Eqs 22-24 with plain loops."""
    K = len(costs)
    lo, hi = min(costs), max(costs)
    P = [math.exp(-h * (c - lo) / (hi - lo)) for c in costs]
    s = sum(P)
    P = [p / s for p in P]
    mean = sum(P[k] * samples[k] for k in range(K))
    cov = sum(P[k] * np.outer(samples[k] - old_mean, samples[k] - old_mean) for k in range(K))
    return mean, cov


@pytest.mark.parametrize("h", [10.0, 3.0])
def test_update_matches_equations_23_24_with_old_mean(h):
    hist = PIBB(n_samples=7, eliteness=h, covar_update="printed", random_state=3).optimize(
        quadratic([1.0, -2.0, 0.5]), np.zeros(3), np.diag([1.0, 0.5, 2.0]), n_updates=4)
    for u in range(4):
        mean, cov = _update_by_hand(hist.samples[u], list(hist.costs[u]), hist.means[u], h)
        np.testing.assert_allclose(hist.means[u + 1], mean, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(hist.covariances[u + 1], cov, rtol=1e-10, atol=1e-14)
        # the costs recorded are the costs of the samples and of the means
        np.testing.assert_allclose(hist.costs[u], quadratic([1.0, -2.0, 0.5])(hist.samples[u]))
    np.testing.assert_allclose(hist.mean_costs, quadratic([1.0, -2.0, 0.5])(hist.means))
    # centred on the old mean, not the new one: the two differ here
    E_new = hist.samples[0] - hist.means[1]
    cov_new_mean = (E_new * hist.weights[0][:, None]).T @ E_new
    assert not np.allclose(hist.covariances[1], cov_new_mean)


def test_learning_rate_filters_equation_24():
    lr = 0.2
    hist = PIBB(n_samples=7, learning_rate=lr, random_state=5).optimize(
        quadratic([1.0, -2.0, 0.5]), np.zeros(3), np.diag([1.0, 0.5, 2.0]), n_updates=4)
    for u in range(4):
        mean, cov = _update_by_hand(hist.samples[u], list(hist.costs[u]), hist.means[u], 10.0)
        np.testing.assert_allclose(hist.means[u + 1], mean, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(hist.covariances[u + 1],
                                   (1 - lr) * hist.covariances[u] + lr * cov,
                                   rtol=1e-10, atol=1e-14)
    # lr = 1 is eq 24 as printed, bit for bit
    a = PIBB(learning_rate=1.0, random_state=2).optimize(quadratic([1.0, 2.0]), np.zeros(2), 1.0, 5)
    b = PIBB(covar_update="printed", random_state=2).optimize(
        quadratic([1.0, 2.0]), np.zeros(2), 1.0, 5)
    np.testing.assert_array_equal(a.covariances, b.covariances)
    # the default is the filtered update with lr = 0.1
    c = PIBB(random_state=2).optimize(quadratic([1.0, 2.0]), np.zeros(2), 1.0, 5)
    d = PIBB(learning_rate=0.1, random_state=2).optimize(quadratic([1.0, 2.0]), np.zeros(2), 1.0, 5)
    np.testing.assert_array_equal(c.covariances, d.covariances)


def test_default_update_converges_where_eq_24_as_printed_stalls():
    """On an 8-D quadratic (optimum 0.75 in every coordinate, start cost 4.5)
    the default reaches the known optimum (cost 0); eq 24 as printed stalls."""
    opt = np.full(8, 0.75)
    final = {"default": [], "printed": []}
    for seed in range(10):
        final["default"].append(PIBB(random_state=seed).optimize(
            quadratic(opt), np.zeros(8), 1.0, n_updates=200).final_cost)
        final["printed"].append(PIBB(covar_update="printed", random_state=seed).optimize(
            quadratic(opt), np.zeros(8), 1.0, n_updates=200).final_cost)
    assert max(final["default"]) < 1e-2                  # every seed within 0.1 of the optimum
    assert np.median(final["printed"]) > 0.1


def test_samples_follow_the_search_distribution():
    mean = np.array([1.0, -1.0])
    S = np.array([[2.0, 0.6], [0.6, 0.5]])
    hist = PIBB(n_samples=40000, random_state=0).optimize(
        quadratic([0.0, 0.0]), mean, S, n_updates=1)
    X = hist.samples[0]
    # sample mean within 5 standard errors, covariance within a few per cent
    se = np.sqrt(np.diag(S) / len(X))
    assert np.all(np.abs(X.mean(0) - mean) < 5 * se)
    np.testing.assert_allclose(np.cov(X.T), S, rtol=0.05, atol=0.02)


def test_singular_covariance_samples_stay_in_its_span():
    # eq 24 with K < P gives a covariance of rank <= K; sampling must still work
    hist = PIBB(n_samples=3, covar_update="printed", random_state=1).optimize(quadratic(np.ones(6)), np.zeros(6), 1.0, 3)
    assert np.linalg.matrix_rank(hist.covariances[1], tol=1e-10) <= 3
    C, m = hist.covariances[1], hist.means[1]
    lam, V = np.linalg.eigh(C)
    null = V[:, lam < 1e-10 * lam.max()]
    assert null.shape[1] >= 3
    # (a Cholesky factor of a numerically singular matrix is exact to ~sqrt(eps))
    np.testing.assert_allclose((hist.samples[1] - m) @ null, 0.0, atol=1e-6 * np.sqrt(lam.max()))


# ------------------------------------------------------------------ behaviour
def test_decay_converges_on_a_quadratic_with_known_optimum():
    opt = np.array([0.3, -0.7, 1.2, 0.1, -0.4])
    for seed in range(3):
        hist = PIBB(covar_update="decay", decay=0.9, random_state=seed).optimize(
            quadratic(opt), np.zeros(5), 1.0, n_updates=120)
        assert hist.final_cost < 1e-6
        np.testing.assert_allclose(hist.means[-1], opt, atol=1e-3)


def test_equation_24_as_written_collapses_the_exploration():
    """The finding: eq 24 shrinks the exploration geometrically and the search stalls."""
    opt = np.ones(10)
    for seed in range(5):
        pibb = PIBB(covar_update="printed", random_state=seed).optimize(
            quadratic(opt), np.zeros(10), 1.0, n_updates=100)
        decay = PIBB(covar_update="decay", decay=0.9, random_state=seed).optimize(
            quadratic(opt), np.zeros(10), 1.0, n_updates=100)
        assert pibb.exploration[-1] < 1e-4 * pibb.exploration[0]       # collapsed
        assert pibb.final_cost > 1.0                                    # far from the optimum (0)
        assert abs(pibb.mean_costs[-1] - pibb.mean_costs[60]) < 1e-3   # and stuck there
        assert decay.final_cost < 1e-2


def test_fixed_keeps_the_covariance():
    hist = PIBB(covar_update="fixed", random_state=0).optimize(
        quadratic([1.0, 1.0]), np.zeros(2), 0.25, 5)
    np.testing.assert_array_equal(hist.covariances, np.broadcast_to(0.25 * np.eye(2), (6, 2, 2)))


def test_decay_multiplies_the_covariance_by_decay_squared():
    hist = PIBB(covar_update="decay", decay=0.8, random_state=0).optimize(
        quadratic([1.0, 1.0]), np.zeros(2), 2.0, 4)
    for u in range(5):
        np.testing.assert_allclose(hist.covariances[u], 2.0 * 0.64**u * np.eye(2), rtol=1e-13)
    assert PIBB(covar_update="decay")._check_params() == 0.9   # documented default


# ------------------------------------------------------------------ every setting matters
def _run(**kw):
    kw.setdefault("random_state", 0)
    return PIBB(**kw).optimize(quadratic([1.0, 2.0, 3.0]), np.zeros(3), 1.0, 6)


@pytest.mark.parametrize("a, b", [
    ({"n_samples": 15}, {"n_samples": 10}),
    ({"eliteness": 10.0}, {"eliteness": 3.0}),
    ({"covar_update": "pibb"}, {"covar_update": "fixed"}),
    ({"covar_update": "pibb"}, {"covar_update": "printed"}),
    ({"covar_update": "pibb"}, {"covar_update": "decay"}),
    ({"covar_update": "fixed"}, {"covar_update": "decay"}),
    ({"covar_update": "decay", "decay": 0.9}, {"covar_update": "decay", "decay": 0.5}),
    ({"covar_update": "pibb"}, {"covar_update": "pibb", "learning_rate": 0.3}),
    ({"random_state": 0}, {"random_state": 1}),
])
def test_every_setting_changes_the_result(a, b):
    assert not np.allclose(_run(**a).means[-1], _run(**b).means[-1])


def test_seeding_contract():
    np.testing.assert_array_equal(_run(random_state=4).samples, _run(random_state=4).samples)
    opt = PIBB(random_state=np.random.default_rng(0))
    h1 = opt.optimize(quadratic([1.0]), np.zeros(1), 1.0, 2)
    h2 = opt.optimize(quadratic([1.0]), np.zeros(1), 1.0, 2)
    assert not np.array_equal(h1.samples, h2.samples)   # a Generator is consumed


def test_history_and_fitted_attributes():
    opt = PIBB(n_samples=5, random_state=0)
    hist = opt.optimize(quadratic([1.0, 1.0]), [0.0, 0.0], [1.0, 2.0], 3)
    assert isinstance(hist, PIBBHistory) and hist is opt.history_
    assert hist.means.shape == (4, 2) and hist.covariances.shape == (4, 2, 2)
    assert hist.samples.shape == (3, 5, 2) and hist.costs.shape == (3, 5)
    assert hist.weights.shape == (3, 5) and hist.mean_costs.shape == (4,)
    np.testing.assert_allclose(hist.weights.sum(1), 1.0)
    np.testing.assert_allclose(hist.covariances[0], np.diag([1.0, 2.0]))
    np.testing.assert_array_equal(opt.mean_, hist.means[-1])
    assert hist.n_updates == 3 and hist.final_cost == hist.mean_costs[-1]
    assert opt.get_params() == {"n_samples": 5, "eliteness": 10.0, "covar_update": "pibb",
                                "decay": None, "learning_rate": None, "random_state": 0}


def test_inputs_are_not_modified():
    theta0 = np.array([0.5, -0.5])
    S = np.array([[1.0, 0.2], [0.2, 1.0]])
    t_copy, S_copy = theta0.copy(), S.copy()
    PIBB(random_state=0).optimize(quadratic([1.0, 1.0]), theta0, S, 3)
    np.testing.assert_array_equal(theta0, t_copy)
    np.testing.assert_array_equal(S, S_copy)


@pytest.mark.parametrize("kw, match", [
    ({"covar_update": "cma"}, "covar_update"),
    ({"covar_update": "pibb", "decay": 0.9}, "decay is only used"),
    ({"covar_update": "fixed", "decay": 0.9}, "decay is only used"),
    ({"covar_update": "decay", "decay": 1.5}, "decay"),
    ({"covar_update": "decay", "decay": 0.0}, "decay"),
    ({"covar_update": "decay", "learning_rate": 0.5}, "learning_rate is only used"),
    ({"covar_update": "fixed", "learning_rate": 0.5}, "learning_rate is only used"),
    ({"covar_update": "printed", "learning_rate": 0.5}, "learning_rate is only used"),
    ({"covar_update": "printed", "decay": 0.9}, "decay is only used"),
    ({"covar_update": "pibb", "learning_rate": 0.0}, "learning_rate"),
    ({"covar_update": "pibb", "learning_rate": 1.5}, "learning_rate"),
    ({"n_samples": 1}, "n_samples"),
    ({"n_samples": 10**12}, "n_samples must be <= 1000000"),
    ({"eliteness": 0.0}, "eliteness"),
    ({"eliteness": -1.0}, "eliteness"),
])
def test_invalid_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        PIBB(**kw).optimize(quadratic([1.0]), np.zeros(1), 1.0, 1)


@pytest.mark.parametrize("args, exc, match", [
    ((quadratic([1.0, 1.0]), np.zeros((2, 1)), 1.0, 1), ValueError, "theta0"),
    ((quadratic([1.0, 1.0]), [0.0, np.nan], 1.0, 1), ValueError, "theta0"),
    ((quadratic([1.0, 1.0]), np.zeros(2), -1.0, 1), ValueError, "sigma0"),
    ((quadratic([1.0, 1.0]), np.zeros(2), [1.0, 1.0, 1.0], 1), ValueError, "sigma0"),
    ((quadratic([1.0, 1.0]), np.zeros(2), [1.0, 0.0], 1), ValueError, "sigma0"),
    ((quadratic([1.0, 1.0]), np.zeros(2), np.eye(3), 1), ValueError, "sigma0"),
    ((quadratic([1.0, 1.0]), np.zeros(2), [[1.0, 0.5], [0.0, 1.0]], 1), ValueError, "symmetric"),
    ((quadratic([1.0, 1.0]), np.zeros(2), [[1.0, 2.0], [2.0, 1.0]], 1), ValueError, "definite"),
    ((quadratic([1.0, 1.0]), np.zeros(2), 1.0, 0), ValueError, "n_updates"),
    ((quadratic([1.0, 1.0]), np.zeros(200_000), 1.0, 3), ValueError, "MAX_HISTORY_VALUES"),
    ((lambda th: np.zeros(len(th) + 1), np.zeros(2), 1.0, 1), ValueError, "one value per row"),
    ((lambda th: np.full(len(th), np.nan), np.zeros(2), 1.0, 1), ValueError, "NaN"),
    (("cost", np.zeros(2), 1.0, 1), TypeError, "callable"),
])
def test_invalid_arguments(args, exc, match):
    with pytest.raises(exc, match=match):
        PIBB(random_state=0).optimize(*args)


# ------------------------------------------------------------------ runs side by side
@pytest.mark.parametrize("settings", [dict(covar_update="pibb", learning_rate=0.2),
                                      dict(covar_update="printed"),
                                      dict(covar_update="decay", decay=0.95),
                                      dict(covar_update="fixed")])
def test_lockstep_runs_are_the_runs_of_optimize(settings):
    from lfdtext.pibb import optimize_lockstep

    cost = quadratic([0.75, -0.5, 0.25])
    theta0 = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [-1.0, 0.5, 0.0]])
    sigma0s = [1.0, 0.3, [0.2, 0.5, 1.0]]
    calls = []

    def batch(thetas):                        # (R, n, P) -> (R, n): every run in one call
        calls.append(thetas.shape)
        return cost(thetas.reshape(-1, 3)).reshape(thetas.shape[:2])

    searches = [PIBB(random_state=s, **settings) for s in (4, 5, 6)]
    hists = optimize_lockstep(searches, batch, theta0, 1.0, 40, sigma0s=sigma0s)
    assert calls[:2] == [(3, 16, 3), (3, 16, 3)] and calls[-1] == (3, 1, 3) and len(calls) == 41
    for r, (h, s0) in enumerate(zip(hists, sigma0s)):
        alone = PIBB(random_state=4 + r, **settings).optimize(cost, theta0[r], s0, 40)
        for name in PIBBHistory._NAMES:
            np.testing.assert_allclose(getattr(h, name), getattr(alone, name), rtol=1e-9,
                                       atol=1e-14)
        assert searches[r].history_ is h
        np.testing.assert_allclose(searches[r].mean_, alone.means[-1], rtol=1e-9)


def test_lockstep_refuses_what_it_cannot_run():
    from lfdtext.pibb import optimize_lockstep

    def batch(thetas):
        return np.sum(thetas**2, axis=-1)

    with pytest.raises(TypeError, match="searches"):
        optimize_lockstep([], batch, [0.0], 1.0, 2)
    with pytest.raises(TypeError, match="cost"):
        optimize_lockstep([PIBB()], "cost", [0.0], 1.0, 2)
    with pytest.raises(ValueError, match="same settings"):
        optimize_lockstep([PIBB(eliteness=5.0), PIBB()], batch, [0.0], 1.0, 2)
    with pytest.raises(ValueError, match="theta0"):
        optimize_lockstep([PIBB(), PIBB()], batch, np.zeros((3, 1)), 1.0, 2)
    with pytest.raises(ValueError, match="sigma0s"):
        optimize_lockstep([PIBB(), PIBB()], batch, [0.0], 1.0, 2, sigma0s=[1.0])
    with pytest.raises(ValueError, match="shape"):
        optimize_lockstep([PIBB()], lambda th: np.zeros(3), [0.0], 1.0, 2)
    with pytest.raises(ValueError, match="NaN"):
        optimize_lockstep([PIBB(), PIBB()], lambda th: np.full(th.shape[:2], np.nan), [0.0],
                          1.0, 2)
