"""Tests of lfdtext.approximators against independent oracles (closed forms, scikit-learn)."""
import numpy as np
import pytest

from lfdtext import GMR
from lfdtext.approximators import (IRFRLS, LWPR, LWR, RBFN, SELECTORS, GMRApproximator,
                                   normalize_selector)
from lfdtext.base import NotFittedError
from scipy.linalg import lstsq as scipy_lstsq

RNG = np.random.default_rng(0)
X1 = np.linspace(0.0, 1.0, 120)
Y1 = np.sin(2 * np.pi * X1) + 0.3 * X1
X2 = RNG.uniform(-1.0, 1.0, (250, 2))
Y2 = np.c_[X2[:, 0] * X2[:, 1], np.sin(2 * X2[:, 0]) + X2[:, 1] ** 2]


def _models():
    return [LWR(6), LWR([3, 4], regularization=0.1), RBFN(8), RBFN([3, 3]),
            IRFRLS(25, gamma=3.0, random_state=1), GMRApproximator(4, random_state=0),
            LWPR(w_gen=0.2, init_D=30.0, n_iter=3, random_state=0)]


def _data(model):
    n_basis = getattr(model, "n_basis", 1)
    two_d = isinstance(n_basis, list)
    if isinstance(model, LWPR):
        return X1, Y1
    return (X2, Y2) if two_d or isinstance(model, GMRApproximator) else (X1, Y1)


# ---------------------------------------------------------------- oracles
def _gauss(X, C, sig):
    return np.exp(-0.5 * np.sum(((X[:, None, :] - C[None]) / sig[None]) ** 2, axis=-1))


@pytest.mark.parametrize("reg", [0.0, 0.05])
@pytest.mark.parametrize("two_d", [False, True])
def test_lwr_is_weighted_least_squares_per_basis(reg, two_d):
    X, Y = (X2, Y2) if two_d else (X1[:, None], Y1[:, None])
    model = LWR([3, 4] if two_d else 7, regularization=reg).fit(X, Y)
    sig = np.diagonal(model.widths_, axis1=1, axis2=2)
    G = _gauss(X, model.centers_, sig)
    d = X.shape[1]
    for e in range(model.n_basis_):
        Z = np.hstack([np.ones((len(X), 1)), X - model.centers_[e]])
        sw = np.sqrt(G[:, e])[:, None]
        # ridge on the slopes only: extra rows sqrt(reg) * [0, I]
        A = np.vstack([sw * Z, np.sqrt(reg) * np.hstack([np.zeros((d, 1)), np.eye(d)])])
        B = np.vstack([sw * Y, np.zeros((d, Y.shape[1]))])
        coef = np.linalg.lstsq(A, B, rcond=None)[0]
        np.testing.assert_allclose(model.offsets_[e], coef[0], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(model.slopes_[e], coef[1:].T, rtol=1e-7, atol=1e-9)
    # prediction: normalised blend of the lines (Eq. 14)
    H = G / G.sum(axis=1, keepdims=True)
    lines = model.offsets_[None] + np.einsum("eod,ned->neo", model.slopes_,
                                             X[:, None, :] - model.centers_[None])
    np.testing.assert_allclose(model.predict(X), np.einsum("ne,neo->no", H, lines), atol=1e-12)


def test_lwr_singular_local_problems_get_the_minimum_norm_fit():
    # 50 narrow bases over 10 samples: most have no sample (or one) under them
    X, Y = X1[:10, None], Y1[:10, None]
    model = LWR(50, intersection=0.01).fit(X, Y)
    sig = np.diagonal(model.widths_, axis1=1, axis2=2)
    G = _gauss(X, model.centers_, sig)
    for e in range(model.n_basis_):
        Z = np.hstack([np.ones((len(X), 1)), X - model.centers_[e]])
        sw = np.sqrt(G[:, e])[:, None]
        # minimum-norm least squares, singular values below 1e-5 of the largest
        # dropped (eigenvalues of Z^T W Z below 1e-10 of the largest)
        coef = scipy_lstsq(sw * Z, sw * Y, cond=1e-5)[0]
        np.testing.assert_allclose(model.offsets_[e], coef[0], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(model.slopes_[e], coef[1:].T, rtol=1e-6, atol=1e-9)
    assert np.all(np.isfinite(model.predict(np.linspace(-1.0, 2.0, 50))))
    # the bases over the data still reproduce it
    np.testing.assert_allclose(model.predict(X), Y, atol=0.05)


@pytest.mark.parametrize("d", [1, 2, 3, 4, 5, 6, 7, 10, 14])
def test_auto_n_basis_keeps_the_grid_within_budget(d):
    rng = np.random.default_rng(d)
    X = rng.uniform(-1.0, 1.0, (40, d))
    model = RBFN().fit(X, X.sum(axis=1))
    per_dim = {1: 10, 2: 10, 3: 10, 4: 5, 5: 4, 6: 3}.get(d, 2)
    assert model.n_basis_ == per_dim ** d
    assert model.n_basis_ <= 1024 or per_dim == 2
    with pytest.raises(ValueError, match="n_basis"):
        RBFN().fit(rng.uniform(size=(40, 15)), np.zeros(40))   # 2**15 > 20000


def test_lwr_grid_and_intersection():
    model = LWR(5, intersection=0.3).fit(X1, Y1)
    np.testing.assert_allclose(model.centers_[:, 0], np.linspace(0, 1, 5))
    s = model.widths_[:, 0, 0]
    # neighbours cross at the requested height
    np.testing.assert_allclose(np.exp(-0.5 * (0.125 / s) ** 2), 0.3)


def test_rbfn_is_ridge_on_its_features():
    Ridge = pytest.importorskip("sklearn.linear_model").Ridge
    # the last case has fewer samples (20) than basis functions (36): the N x N route
    for X, Y, nb in ((X1, Y1, 9), (X2, Y2, [4, 3]), (X2[:20], Y2[:20], [6, 6])):
        model = RBFN(nb, regularization=0.3).fit(X, Y)
        Xa = X.reshape(len(X), -1)
        G = _gauss(Xa, model.centers_, np.diagonal(model.widths_, axis1=1, axis2=2))
        ref = Ridge(alpha=0.3, fit_intercept=False, solver="cholesky").fit(G, Y)
        np.testing.assert_allclose(model.offsets_.reshape(-1, np.shape(Y.reshape(len(Y), -1))[1]),
                                   ref.coef_.reshape(-1, G.shape[1]).T, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(model.predict(X), ref.predict(G), atol=1e-9)


def _rff_ridge(model, X, Y, lam):
    Phi = np.cos(X.reshape(len(X), -1) @ model.frequencies_.T + model.phases_)
    w = np.linalg.solve(lam * np.eye(Phi.shape[1]) + Phi.T @ Phi, Phi.T @ Y.reshape(len(Y), -1))
    return Phi, w


def test_irfrls_batch_equals_ridge_and_incremental_equals_batch():
    lam = 0.05
    batch = IRFRLS(30, gamma=4.0, regularization=lam, random_state=3).fit(X1, Y1)
    Phi, w = _rff_ridge(batch, X1, Y1, lam)
    np.testing.assert_allclose(batch.offsets_, w, rtol=1e-8, atol=1e-8)
    inc = IRFRLS(30, gamma=4.0, regularization=lam, random_state=3)
    for i in range(len(X1)):                      # one sample at a time
        inc.partial_fit(X1[i:i + 1], Y1[i:i + 1])
    np.testing.assert_allclose(inc.offsets_, w, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(inc.predict(X1), Phi @ w[:, 0], atol=1e-8)
    assert inc.n_samples_seen_ == len(X1)
    # blocks of uneven size, 2-D inputs and outputs
    inc2 = IRFRLS(40, gamma=1.0, regularization=lam, random_state=4)
    for part in np.array_split(np.arange(len(X2)), 7):
        inc2.partial_fit(X2[part], Y2[part])
    _, w2 = _rff_ridge(inc2, X2, Y2, lam)
    np.testing.assert_allclose(inc2.offsets_, w2, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(inc2.cholesky_.T @ inc2.cholesky_,
                               lam * np.eye(40) + (c := np.cos(X2 @ inc2.frequencies_.T
                                                               + inc2.phases_)).T @ c, atol=1e-9)


def test_irfrls_feature_distribution():
    m = IRFRLS(1000, gamma=2.5, random_state=0).fit(RNG.normal(size=(5, 8)), Y1[:5])
    assert abs(np.mean(m.frequencies_ ** 2) - 5.0) < 0.3     # N(0, 2 gamma): 8000 draws
    assert abs(np.mean(m.frequencies_)) < 0.1
    assert m.phases_.min() >= 0 and m.phases_.max() <= 2 * np.pi
    assert abs(m.phases_.mean() - np.pi) < 0.15


def test_gmr_view_matches_lfdtext_gmr():
    for X, Y in ((X1, Y1), (X2, Y2)):
        model = GMRApproximator(4, random_state=0, max_iter=300).fit(X, Y)
        ref = GMR(4, random_state=0, max_iter=300).fit(X, Y)
        np.testing.assert_allclose(model.predict(X), ref.predict(X), atol=1e-10)
        gmm = ref.gmm_
        d = X.reshape(len(X), -1).shape[1]
        np.testing.assert_allclose(model.centers_, gmm.means_[:, :d])
        np.testing.assert_allclose(model.offsets_, gmm.means_[:, d:])
        np.testing.assert_allclose(model.priors_, gmm.weights_)
        W = model.widths_
        np.testing.assert_allclose(W @ np.swapaxes(W, 1, 2), gmm.covariances_[:, :d, :d],
                                   atol=1e-12)
        # slopes Sigma_yx Sigma_x^-1 (not Sigma_y^-1 as the paper's Eq. 19 prints)
        A = np.stack([np.linalg.solve(C[:d, :d], C[:d, d:]).T for C in gmm.covariances_])
        np.testing.assert_allclose(model.slopes_, A, atol=1e-10)


# ---------------------------------------------------------------- Table-1 view and vectors
@pytest.mark.parametrize("model", _models(), ids=lambda m: repr(m))
def test_vector_round_trip_and_batch(model):
    X, Y = _data(model)
    model.fit(X, Y)
    P0 = model.predict(X)
    sel = model.selectable
    theta = model.parameter_vector(sel)
    assert theta.shape == (model.parameter_vector_size(sel),)
    np.testing.assert_allclose(model.with_parameter_vector(theta, sel).predict(X), P0,
                               atol=1e-12)
    rng = np.random.default_rng(5)
    thetas = theta + 0.05 * rng.normal(size=(4, theta.size))
    batch = model.predict_batch(X, thetas, sel)
    loop = np.stack([model.with_parameter_vector(t, sel).predict(X) for t in thetas])
    np.testing.assert_allclose(batch, loop.reshape(batch.shape), atol=1e-12)
    assert not np.allclose(batch[0], P0.reshape(batch[0].shape))
    np.testing.assert_allclose(model.predict(X), P0)          # self untouched
    for block in sel:                                         # each block alone
        t = model.parameter_vector(block)
        new = model.with_parameter_vector(t + 0.1, block)
        assert not np.allclose(new.predict(X), P0), block
        np.testing.assert_allclose(new.parameter_vector(block), t + 0.1)
        ts = t + 0.05 * rng.normal(size=(3, t.size))          # shared activations path
        loop = np.stack([model.with_parameter_vector(v, block).predict(X) for v in ts])
        np.testing.assert_allclose(model.predict_batch(X, ts, block),
                                   loop.reshape(3, len(X), -1), atol=1e-12)


def test_vector_layout_is_fixed_and_documented():
    model = LWR(3).fit(X1, Y1)
    v = model.parameter_vector(["shapes", "offsets"])        # order given does not matter
    np.testing.assert_allclose(v, np.concatenate([model.offsets_.ravel(),
                                                  model.widths_[:, 0, 0]]))
    np.testing.assert_allclose(model.parameter_vector(["widths", "offsets"]), v)
    np.testing.assert_allclose(model.parameter_vector("centers"), model.centers_.ravel())
    assert normalize_selector(["priors", "centers", "slopes"]) == ("slopes", "positions", "priors")
    assert SELECTORS == ("offsets", "slopes", "positions", "shapes", "priors")
    g = GMRApproximator(3, random_state=0).fit(X2, Y2)
    i, j = np.tril_indices(2)
    np.testing.assert_allclose(g.parameter_vector("shapes"), g.widths_[:, i, j].ravel())


def test_offsets_are_values_at_the_centres():
    model = LWR(4).fit(X1, Y1)
    lifted = model.with_parameter_vector(model.parameter_vector("centers") + 0.05, "centers")
    # moving a centre carries its line along: the line's value at the new centre is the offset
    mp, lp = model.model_parameters(), lifted.model_parameters()
    np.testing.assert_allclose(lp["offsets"], mp["offsets"])
    np.testing.assert_allclose(lp["centers"], mp["centers"] + 0.05)
    assert mp["basis"] == "normalized_gaussian"
    assert RBFN(3).fit(X1, Y1).model_parameters()["basis"] == "gaussian"
    assert set(IRFRLS(3, random_state=0).fit(X1, Y1).model_parameters()) >= {"phases",
                                                                                "frequencies"}


def test_widths_and_priors_are_sign_invariant():
    g = GMRApproximator(3, random_state=0).fit(X1, Y1)
    for block in ("shapes", "priors"):
        t = g.parameter_vector(block)
        np.testing.assert_allclose(g.with_parameter_vector(-t, block).predict(X1), g.predict(X1),
                                   atol=1e-12)


# ---------------------------------------------------------------- settings change results
@pytest.mark.parametrize("cls, name, a, b", [
    (LWR, "n_basis", 4, 7), (LWR, "intersection", 0.3, 0.8), (LWR, "regularization", 0.0, 1.0),
    (RBFN, "n_basis", 4, 7), (RBFN, "intersection", 0.3, 0.8),
    (RBFN, "regularization", 1e-6, 1.0),
    (IRFRLS, "n_features", 10, 20), (IRFRLS, "gamma", 1.0, 10.0),
    (IRFRLS, "regularization", 0.01, 1.0), (IRFRLS, "random_state", 0, 1),
    (GMRApproximator, "n_components", 2, 5), (GMRApproximator, "random_state", 0, 1),
    (GMRApproximator, "reg_covar", 1e-6, 1e-2), (GMRApproximator, "max_iter", 1, 100),
    (GMRApproximator, "n_init", 1, 4), (GMRApproximator, "tol", 1e-1, 1e-8),
    (GMRApproximator, "init", "kmeans++", "random"),
])
def test_every_setting_changes_the_result(cls, name, a, b):
    kw = {"random_state": 0} if "random_state" in cls().get_params() and name != "random_state" else {}
    X, Y = X1, Y1
    if cls is GMRApproximator:     # a harder problem, where EM's settings matter
        X, Y = X2, Y2[:, 1] + 0.1 * np.random.default_rng(1).normal(size=len(X2))
        kw.update({"n_components": 8, "max_iter": 30})
    pa = cls(**{**kw, name: a}).fit(X, Y).predict(X)
    pb = cls(**{**kw, name: b}).fit(X, Y).predict(X)
    assert not np.allclose(pa, pb)


# ---------------------------------------------------------------- errors
@pytest.mark.parametrize("model", _models()[:6], ids=lambda m: repr(m))
def test_selector_errors(model):
    X, Y = _data(model)
    model.fit(X, Y)
    with pytest.raises(ValueError, match="unknown parameter block 'bogus'"):
        model.parameter_vector(["offsets", "bogus"])
    with pytest.raises(ValueError, match="at least one"):
        model.parameter_vector([])
    with pytest.raises(ValueError, match="twice"):
        model.parameter_vector(["centers", "positions"])
    with pytest.raises(TypeError, match="selector"):
        model.parameter_vector(3)
    with pytest.raises(ValueError, match=r"theta must have \d+ entries"):
        model.with_parameter_vector(np.zeros(1000), "offsets")
    with pytest.raises(ValueError, match="NaN"):
        model.predict_batch(X, np.full((2, model.parameter_vector_size("offsets")), np.nan), "offsets")


@pytest.mark.parametrize("model, block", [(LWR(3), "priors"), (RBFN(3), "slopes"),
                                          (RBFN(3), "priors"),
                                          (IRFRLS(3, random_state=0), "slopes")])
def test_blocks_a_model_does_not_have_are_rejected(model, block):
    model.fit(X1, Y1)
    with pytest.raises(ValueError, match=f"no '{block}' block"):
        model.parameter_vector(block)


@pytest.mark.parametrize("make, match", [
    (lambda: LWR(0), "n_basis"), (lambda: LWR(3.5), "n_basis"), (lambda: LWR([2, 2]), "entries"),
    (lambda: LWR(3, intersection=1.0), "intersection"),
    (lambda: LWR(3, regularization=-1), "regularization"),
    (lambda: RBFN(3, intersection=0.0), "intersection"),
    (lambda: IRFRLS(0), "n_features"), (lambda: IRFRLS(3, gamma=0), "gamma"),
    (lambda: IRFRLS(3, regularization=0.0), "regularization"),
    (lambda: GMRApproximator(0), "n_components"),
])
def test_bad_settings(make, match):
    with pytest.raises((ValueError, TypeError), match=match):
        make().fit(X1, Y1)


def test_bad_inputs():
    with pytest.raises(ValueError, match="NaN"):
        LWR(3).fit(np.r_[X1[:-1], np.nan], Y1)
    with pytest.raises(ValueError, match="row counts"):
        RBFN(3).fit(X1, Y1[:-1])
    with pytest.raises(ValueError, match="constant"):
        LWR(3).fit(np.ones(10), np.arange(10.0))
    with pytest.raises(ValueError, match="y is None"):
        LWR(3).fit(X1, None)
    with pytest.raises(NotFittedError):
        LWR(3).predict(X1)
    model = LWR(3).fit(X2, Y2)
    with pytest.raises(ValueError, match="features"):
        model.predict(X2[:, :1])
    inc = IRFRLS(5, random_state=0).fit(X1, Y1)
    with pytest.raises(ValueError, match="features"):
        inc.partial_fit(X2, Y2[:, 0])
    with pytest.raises(ValueError, match="recursive state"):
        inc.with_parameter_vector(inc.parameter_vector("offsets"), "offsets").partial_fit(X1, Y1)


def test_inputs_not_modified_and_shapes():
    X, Y = X2.copy(), Y2.copy()
    model = LWR([3, 3]).fit(X, Y)
    np.testing.assert_array_equal(X, X2)
    np.testing.assert_array_equal(Y, Y2)
    assert model.predict(X).shape == (len(X), 2)
    m1 = LWR(3).fit(X1, Y1)
    assert m1.predict(X1).shape == (len(X1),)
    assert m1.predict_batch(X1, np.zeros((2, 3)), "offsets").shape == (2, len(X1), 1)
    assert m1.predict_batch(X1, np.zeros(3), "offsets").shape == (len(X1), 1)


# ---------------------------------------------------------------- persistence
@pytest.mark.parametrize("model", _models(), ids=lambda m: repr(m))
def test_save_load_round_trip(model, tmp_path):
    X, Y = _data(model)
    model.fit(X, Y)
    path = tmp_path / "m.npz"
    model.save(path)
    back = type(model).load(path)
    np.testing.assert_allclose(back.predict(X), model.predict(X), atol=1e-14)
    assert back.get_params() == model.get_params()
    with pytest.raises(ValueError, match="holds a"):
        (LWR if not isinstance(model, LWR) else RBFN).load(path)


def test_loaded_irfrls_continues_incrementally(tmp_path):
    a = IRFRLS(15, gamma=3.0, random_state=2).fit(X1[:60], Y1[:60])
    a.save(tmp_path / "a.npz")
    b = IRFRLS.load(tmp_path / "a.npz").partial_fit(X1[60:], Y1[60:])
    full = IRFRLS(15, gamma=3.0, random_state=2).fit(X1, Y1)
    np.testing.assert_allclose(b.offsets_, full.offsets_, rtol=1e-8, atol=1e-8)


def test_sklearn_tooling():
    sk = pytest.importorskip("sklearn.base")
    model = LWR(8, regularization=1e-3)
    clone = sk.clone(model)
    assert clone.get_params() == model.get_params()
    assert model.fit(X1, Y1).score(X1, Y1) > 0.99


def test_per_output_is_one_model_per_column():
    from lfdtext.approximators import PerOutput

    for base in (LWR(5), LWPR(w_gen=0.2, init_D=200.0, n_iter=3, random_state=0)):
        X, Y = X1, np.c_[Y1, np.cos(3 * X1)]
        both = PerOutput(base).fit(X, Y)
        cols = [type(base)(**base.get_params()).fit(X, Y[:, k]) for k in range(2)]
        np.testing.assert_allclose(both.predict(X), np.c_[cols[0].predict(X), cols[1].predict(X)])
        sel = ("offsets", "slopes")
        th = both.parameter_vector(sel)
        np.testing.assert_allclose(th, np.r_[cols[0].parameter_vector(sel),
                                             cols[1].parameter_vector(sel)])
        ths = th + 0.1 * np.random.default_rng(0).normal(size=(4, th.size))
        loop = np.stack([both.with_parameter_vector(t, sel).predict(X) for t in ths])
        np.testing.assert_allclose(both.predict_batch(X, ths, sel), loop, atol=1e-12)
        assert both.parameter_vector_size(sel) == th.size
        with pytest.raises(ValueError, match="entries per vector"):
            both.predict_batch(X, ths[:, 1:], sel)
    with pytest.raises(TypeError, match="estimator must be"):
        PerOutput("LWR").fit(X1, Y1)
