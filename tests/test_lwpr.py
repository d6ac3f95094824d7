"""Tests of lfdtext.approximators.LWPR on the cases of Vijayakumar, D'Souza & Schaal (2005)."""
import numpy as np
import pytest

from lfdtext.approximators import LWPR

RNG = np.random.default_rng(0)


def cross(X):
    """The 2-D 'cross' function of Vijayakumar et al. (2005), Sec. 4."""
    return np.maximum.reduce([np.exp(-10 * X[:, 0] ** 2), np.exp(-50 * X[:, 1] ** 2),
                              1.25 * np.exp(-5 * (X[:, 0] ** 2 + X[:, 1] ** 2))])


X_CROSS = RNG.uniform(-1.0, 1.0, (500, 2))
Y_CROSS = cross(X_CROSS) + RNG.normal(0.0, 0.1, 500)   # noise variance 0.01
_G = np.linspace(-1.0, 1.0, 41)
X_GRID = np.stack(np.meshgrid(_G, _G), -1).reshape(-1, 2)
Y_GRID = cross(X_GRID)


def nmse(pred, y):
    return float(np.mean((pred - y) ** 2) / np.var(y))


@pytest.fixture(scope="module")
def cross_model():
    return LWPR(w_gen=0.2, init_D=50.0, init_alpha=250.0, diag_only=False, n_iter=20,
                random_state=0).fit(X_CROSS, Y_CROSS)


def test_cross_2d_reaches_the_published_order_of_magnitude(cross_model):
    # Vijayakumar et al. report a test nMSE of a few 1e-2 on the noiseless
    # 41 x 41 grid after learning from 500 noisy samples.
    err = nmse(cross_model.predict(X_GRID), Y_GRID)
    assert err < 0.08
    assert 20 <= cross_model.n_basis_ <= 120
    assert np.all(cross_model.n_projections_ == 2)


def test_distance_metric_adaptation_helps(cross_model):
    fixed = LWPR(w_gen=0.2, init_D=50.0, init_alpha=250.0, diag_only=False, n_iter=20,
                 update_D=False, random_state=0).fit(X_CROSS, Y_CROSS)
    assert np.allclose(fixed.distance_metrics_, 50.0 * np.eye(2))
    assert not np.allclose(cross_model.distance_metrics_, 50.0 * np.eye(2))
    assert nmse(cross_model.predict(X_GRID), Y_GRID) < nmse(fixed.predict(X_GRID), Y_GRID)


def test_cross_1d():
    x = RNG.uniform(-1.0, 1.0, 300)
    f = lambda x: np.maximum(np.exp(-10 * x**2), 1.25 * np.exp(-5 * x**2) * (x > 0.3))
    y = f(x) + RNG.normal(0.0, 0.05, x.size)
    model = LWPR(w_gen=0.2, init_D=50.0, n_iter=20, random_state=0).fit(x, y)
    xt = np.linspace(-1, 1, 201)
    assert nmse(model.predict(xt), f(xt)) < 0.05


def test_one_field_recovers_a_plane():
    # one very wide field with all projections: PLS spans the input space, so
    # the field's line is the plane itself
    X = RNG.uniform(-1.0, 1.0, (400, 3))
    y = X @ np.array([2.0, -3.0, 0.5]) + 0.7
    model = LWPR(w_gen=1e-6, init_D=1e-4, update_D=False, diag_only=True, n_iter=10,
                 add_threshold=0.99, random_state=0).fit(X, y)
    assert model.n_basis_ == 1
    assert model.n_projections_[0] == 3                # the third projection was added
    p = model.model_parameters()
    np.testing.assert_allclose(p["slopes"][0, 0], [2.0, -3.0, 0.5], atol=1e-2)
    np.testing.assert_allclose(model.predict(X), y, atol=3e-2)
    two = LWPR(w_gen=1e-6, init_D=1e-4, update_D=False, diag_only=True, n_iter=10,
               add_threshold=1e-3, random_state=0).fit(X, y)
    assert two.n_projections_[0] == 2                  # add_threshold: no third projection
    assert not np.allclose(two.predict(X), model.predict(X))


def test_fields_are_added_where_no_field_is_active():
    x = np.linspace(0, 1, 200)
    y = np.sin(2 * np.pi * x)
    a = LWPR(w_gen=0.1, init_D=400.0, update_D=False, n_iter=1, shuffle=False).fit(x, y)
    # with fixed D, consecutive centres are where the previous activation fell to w_gen
    c = np.sort(a.centers_[:, 0])
    gap = np.sqrt(-2 * np.log(0.1) / 400.0)
    dx = x[1] - x[0]
    assert np.all(np.diff(c) >= gap) and np.all(np.diff(c) < gap + dx)
    np.testing.assert_allclose(a.widths_[:, 0, 0], 1 / np.sqrt(400.0))
    b = LWPR(w_gen=0.5, init_D=400.0, update_D=False, n_iter=1, shuffle=False).fit(x, y)
    assert b.n_basis_ > a.n_basis_


_GRID_PREDICTIONS: dict = {}


def _grid_prediction(**params):
    """``LWPR(**params)`` fitted on the first 200 cross samples, predicted on the grid;
    fitted once per distinct set of parameters (most settings' first value is the
    default, so most of the first models below are one and the same)."""
    model = LWPR(**params)
    key = tuple(sorted(model.get_params().items()))
    if key not in _GRID_PREDICTIONS:
        _GRID_PREDICTIONS[key] = model.fit(X_CROSS[:200], Y_CROSS[:200]).predict(X_GRID)
    return _GRID_PREDICTIONS[key]


@pytest.mark.parametrize("name, a, b", [
    ("w_gen", 0.1, 0.5), ("init_D", 50.0, 400.0), ("init_alpha", 10.0, 500.0),
    ("penalty", 1e-6, 1e-1), ("w_prune", 1.0, 0.3), ("diag_only", True, False),
    ("update_D", True, False), ("init_lambda", 0.999, 0.9), ("final_lambda", 0.99999, 0.9),
    ("tau_lambda", 0.9999, 0.5), ("n_iter", 2, 6),
    ("shuffle", True, False), ("random_state", 0, 1),
])
def test_every_setting_changes_the_result(name, a, b):
    kw = dict(w_gen=0.2, init_D=50.0, init_alpha=250.0, n_iter=3, random_state=0)
    pa = _grid_prediction(**{**kw, name: a})
    pb = _grid_prediction(**{**kw, name: b})
    assert not np.allclose(pa, pb)


def test_partial_fit_continues_fit():
    x = np.linspace(0, 1, 100)
    y = np.sin(2 * np.pi * x)
    once = LWPR(w_gen=0.2, init_D=200.0, n_iter=2, shuffle=False).fit(x, y)
    inc = LWPR(w_gen=0.2, init_D=200.0).partial_fit(x, y).partial_fit(x, y)
    np.testing.assert_allclose(inc.predict(x), once.predict(x), atol=1e-12)
    assert inc.n_samples_seen_ == 200


def test_save_load_keeps_learning_state(tmp_path):
    x = np.linspace(0, 1, 100)
    y = np.sin(2 * np.pi * x)
    m = LWPR(w_gen=0.2, init_D=200.0).partial_fit(x, y)
    m.save(tmp_path / "m.npz")
    back = LWPR.load(tmp_path / "m.npz")
    np.testing.assert_allclose(back.partial_fit(x, y).predict(x),
                               m.partial_fit(x, y).predict(x), atol=1e-12)


@pytest.mark.parametrize("kw, match", [
    ({"w_gen": 0.0}, "w_gen"), ({"w_gen": 1.5}, "w_gen"), ({"init_D": -1.0}, "positive"),
    ({"init_D": [1.0, 2.0, 3.0]}, "entries"), ({"init_D": [[1.0, 0.5], [0.5, 1.0]]}, "diagonal"),
    ({"init_D": [[1.0, 0.5], [0.0, 1.0]], "diag_only": False}, "symmetric"),
    ({"init_alpha": 0.0}, "init_alpha"), ({"penalty": -1.0}, "penalty"),
    ({"w_prune": 0.0}, "w_prune"), ({"init_lambda": 1.5}, "init_lambda"),
    ({"n_iter": 0}, "n_iter"), ({"diag_only": 1}, "diag_only"),
    ({"add_threshold": 0.0}, "add_threshold"),
])
def test_bad_settings(kw, match):
    with pytest.raises((ValueError, TypeError), match=match):
        LWPR(**kw).fit(X_CROSS[:20], Y_CROSS[:20])


def test_bad_inputs():
    with pytest.raises(ValueError, match="one output column"):
        LWPR().fit(X_CROSS[:20], np.c_[Y_CROSS[:20], Y_CROSS[:20]])
    m = LWPR(n_iter=1).fit(X_CROSS[:20], Y_CROSS[:20])
    with pytest.raises(ValueError, match="features"):
        m.partial_fit(X_CROSS[:5, :1], Y_CROSS[:5])
    new = m.with_parameter_vector(m.parameter_vector("offsets"), "offsets")
    with pytest.raises(ValueError, match="learning state"):
        new.partial_fit(X_CROSS[:5], Y_CROSS[:5])
