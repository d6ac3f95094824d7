"""Tests of lfdtext.gp.LGPR (local GP regression of Nguyen-Tuong, Seeger and Peters).

Oracles: :class:`lfdtext.gp.GPR` on all the data (one local model), and the
allocation and the weighted prediction written out here by brute force
(plain loops, ``np.linalg.solve``).
"""
from __future__ import annotations

import numpy as np
import pytest

from lfdtext.gp import GPR, LGPR


def _data(n=120, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2.0, 2.0, size=(n, 2)) * [1.0, 3.0] + [0.5, -1.0]
    Y = np.column_stack([np.sin(2 * X[:, 0]), X[:, 0] * np.cos(X[:, 1] / 3)])
    return X, Y + 0.05 * rng.normal(size=Y.shape)


@pytest.mark.parametrize("optimize", [False, True])
def test_one_local_model_is_gpr_on_all_data(optimize):
    X, Y = _data()
    kw = dict(length_scale=[0.7, 1.3], signal_variance=0.8, noise_variance=0.05, max_iter=50)
    lg = LGPR(w_gen=0.0, optimize=optimize, **kw).fit(X, Y)
    gp = GPR(optimize=optimize, n_init=1, **kw).fit(X, Y)
    assert lg.n_local_models_ == 1 and np.all(lg.labels_ == 0)
    np.testing.assert_allclose(lg.centres_[0], X.mean(axis=0), rtol=1e-12)
    Xt = np.random.default_rng(9).uniform(-3, 3, size=(30, 2))
    np.testing.assert_allclose(lg.predict(Xt), gp.predict(Xt), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(lg.local_length_scale_[0], gp.length_scale_, rtol=1e-9)
    # a 1-D target gives 1-D predictions, the same as the first column's GP
    lg1 = LGPR(w_gen=0.0, optimize=optimize, **kw).fit(X, Y[:, 0])
    gp1 = GPR(optimize=optimize, n_init=1, **kw).fit(X, Y[:, 0])
    assert lg1.predict(Xt).shape == (30,)
    np.testing.assert_allclose(lg1.predict(Xt), gp1.predict(Xt), rtol=1e-7, atol=1e-9)


def _brute_allocation(Z, w_gen):
    """Algorithm 1 by hand: nearest centre by activation, new model below w_gen."""
    members = []
    labels = []
    for z in Z:
        best, best_w = None, -1.0
        for k, pts in enumerate(members):
            c = np.mean(pts, axis=0)
            w = np.exp(-0.5 * np.sum((z - c) ** 2))
            if w > best_w:
                best, best_w = k, w
        if best is None or best_w < w_gen:
            members.append([z])
            labels.append(len(members) - 1)
        else:
            members[best].append(z)
            labels.append(best)
    return np.array(labels)


def _se(A, B, ls, sf2):
    d2 = (((A[:, None, :] - B[None, :, :]) / ls) ** 2).sum(axis=2)
    return sf2 * np.exp(-0.5 * d2)


@pytest.mark.parametrize("w_gen, n_nearest", [(0.5, 3), (0.8, 1), (0.8, 50)])
def test_allocation_and_weighted_prediction_by_brute_force(w_gen, n_nearest):
    X, Y = _data(150, seed=1)
    ls = np.array([0.6, 0.9])
    lg = LGPR(w_gen=w_gen, n_nearest=n_nearest, length_scale=ls, max_iter=30).fit(X, Y)
    mx, sx = X.mean(axis=0), X.std(axis=0)
    my, sy = Y.mean(axis=0), Y.std(axis=0)
    Xs, Ys = (X - mx) / sx, (Y - my) / sy
    labels = _brute_allocation(Xs / ls, w_gen)
    np.testing.assert_array_equal(lg.labels_, labels)
    K = labels.max() + 1
    assert lg.n_local_models_ == K > 2
    centres = np.array([Xs[labels == k].mean(axis=0) for k in range(K)])
    np.testing.assert_allclose(lg.centres_, centres * sx + mx, rtol=1e-10, atol=1e-12)

    Xt = np.random.default_rng(2).uniform(-2.0, 2.0, size=(25, 2)) * [1.0, 3.0] + [0.5, -1.0]
    expected = np.zeros((len(Xt), 2))
    for i, x in enumerate((Xt - mx) / sx):
        w = np.exp(-0.5 * np.sum(((x - centres) / ls) ** 2, axis=1))
        near = np.argsort(-w, kind="stable")[:n_nearest]
        num = np.zeros(2)
        for k in near:
            Xk, Yk = Xs[labels == k], Ys[labels == k]
            for j in range(2):
                l_kj = lg.local_length_scale_[k, j]
                sf2 = lg.local_signal_variance_[k, j]
                sn2 = lg.local_noise_variance_[k, j]
                C = _se(Xk, Xk, l_kj, sf2) + sn2 * np.eye(len(Xk))
                r = Yk[:, j] - Yk[:, j].mean()
                mean = Yk[:, j].mean() + _se(x[None], Xk, l_kj, sf2)[0] @ np.linalg.solve(C, r)
                num[j] += w[k] * mean
        expected[i] = num / w[near].sum() * sy + my
    np.testing.assert_allclose(lg.predict(Xt), expected, rtol=1e-6, atol=1e-8)
    Zt = (Xt[:3] - mx) / sx
    by_hand = np.exp(-0.5 * (((Zt[:, None, :] - centres[None]) / ls) ** 2).sum(axis=2))
    np.testing.assert_allclose(lg.activations(Xt[:3]), by_hand, rtol=1e-12)


def test_local_hyperparameters_differ_between_regions():
    """Two regions with different smoothness: each local GP learns its own length scale."""
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(0, 1, 80), rng.uniform(9, 10, 80)])
    y = np.where(x < 5, np.sin(20 * x), 0.3 * x) + 0.01 * rng.normal(size=160)
    lg = LGPR(w_gen=0.1, length_scale=0.2, max_iter=100).fit(x[:, None], y)
    assert lg.n_local_models_ == 2
    wiggly, smooth = lg.local_length_scale_[lg.labels_[0], 0, 0], lg.local_length_scale_[lg.labels_[-1], 0, 0]
    assert smooth > 5 * wiggly
    err = np.mean((lg.predict(x[:, None]) - y) ** 2) / np.var(y)
    assert err < 0.01


def test_far_from_the_data_the_activation_weighted_local_means_remain():
    X, Y = _data(100, seed=4)
    ls = 0.5
    lg = LGPR(w_gen=0.6, n_nearest=3, length_scale=ls, optimize=False).fit(X, Y)
    mx, sx = X.mean(axis=0), X.std(axis=0)
    far = np.array([[40.0, 0.0]])                  # activations underflow: exp(-2000) == 0
    z = (far[0] - mx) / sx
    centres = (lg.centres_ - mx) / sx
    log_w = -0.5 * np.sum(((z - centres) / ls) ** 2, axis=1)
    assert np.all(np.exp(log_w) == 0.0)
    near = np.argsort(-log_w)[:3]
    w = np.exp(log_w[near] - log_w[near].max())
    means = np.array([Y[lg.labels_ == k].mean(axis=0) for k in near])
    np.testing.assert_allclose(lg.predict(far)[0], w @ means / w.sum(), rtol=1e-10)


def test_default_metric_is_learned_and_inputs_are_untouched():
    X, Y = _data(80, seed=5)
    X0, Y0 = X.copy(), Y.copy()
    lg = LGPR(random_state=0).fit(X, Y)
    np.testing.assert_array_equal(X, X0)
    np.testing.assert_array_equal(Y, Y0)
    gp = GPR(n_init=1, max_iter=100, random_state=0).fit(X, Y)
    np.testing.assert_allclose(lg.length_scale_, gp.length_scale_.min(axis=0), rtol=1e-6)
    assert np.mean((lg.predict(X) - Y) ** 2) / np.var(Y) < 0.1


@pytest.mark.parametrize("kwargs, match", [
    ({"w_gen": -0.1}, "w_gen"), ({"w_gen": 1.5}, "w_gen"), ({"w_gen": np.nan}, "w_gen"),
    ({"n_nearest": 0}, "n_nearest"), ({"max_iter": 0}, "max_iter"),
    ({"noise_variance": 0.0}, "noise_variance"), ({"length_scale": [1.0, -1.0]}, "length_scale"),
    ({"length_scale": [1.0, 1.0, 1.0]}, "length_scale"), ({"n_hyper_samples": 1}, "n_hyper_samples"),
])
def test_bad_parameters_are_named(kwargs, match):
    X, Y = _data(30)
    with pytest.raises((ValueError, TypeError), match=match):
        LGPR(**kwargs).fit(X, Y)


def test_bad_data_and_unfitted_use_are_named():
    X, Y = _data(30)
    with pytest.raises(ValueError, match="X"):
        LGPR().fit(X[:1], Y[:1])
    with pytest.raises(ValueError, match="y"):
        LGPR().fit(X, Y[:-1])
    bad = X.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="X"):
        LGPR().fit(bad, Y)
    with pytest.raises(ValueError, match="y"):
        LGPR().fit(X, None)
    with pytest.raises(ValueError, match="fit"):
        LGPR().predict(X)
    lg = LGPR(length_scale=1.0).fit(X, Y)
    with pytest.raises(ValueError, match="2 features"):
        lg.predict(X[:, :1])
    with pytest.raises(TypeError, match="optimize"):
        LGPR(optimize=1).fit(X, Y)
