"""Fixtures shared by the test modules: the book's robot, its writing pad, random arm states,
and the default-scale run of a chapter's experiment."""
from __future__ import annotations

import numpy as np
import pytest

from lfdtext.robot import default_pad, iiwa


@pytest.fixture(autouse=True, scope="session")
def _private_cache_dir(tmp_path_factory):
    """Point the per-user cache (``lfdtext write``'s stroke library) at a temporary folder,
    so that the tests neither read nor write the user's own cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("xdg-cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def arm():
    """The book's iiwa (a fresh model per test module)."""
    return iiwa()


@pytest.fixture(scope="module")
def pad():
    """The book's writing pad in front of the iiwa."""
    return default_pad()


@pytest.fixture(scope="module")
def arm_states():
    """``make(arm, n, v_std, a_std, seed) -> (q, v, a)``: positions uniform within the
    joint limits, velocities and accelerations normal with the given standard deviations."""

    def make(arm, n: int, v_std: float, a_std: float, seed: int):
        rng = np.random.default_rng(seed)
        q = rng.uniform(arm.lower, arm.upper, (n, arm.nq))
        v = rng.normal(0.0, v_std, (n, arm.nq))
        a = rng.normal(0.0, a_std, (n, arm.nq))
        return q, v, a

    return make


@pytest.fixture(scope="module")
def result(request):
    """The default-scale :class:`~lfdtext.experiments.Result` of the test module's experiment
    (the module imports it as ``ex``); its figures are closed after the module's tests."""
    res = request.module.ex.run("default")
    yield res
    import matplotlib.pyplot as plt
    plt.close("all")


@pytest.fixture(scope="session")
def poem_library():
    """The stroke library of :func:`lfdtext.writing.default_library` (its default settings),
    learned once per session for the tests that compare another route to it (by name, or
    through the on-disk cache); the tests only read it."""
    import warnings

    from lfdtext.writing import default_library

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # EM convergence notes
        return default_library()[0]


@pytest.fixture(scope="session")
def dense_multitask():
    """``f(X, Y, Xt, ls, Kf, noise) -> (mean, std, lml, C)``: the multi-task GP by dense
    algebra, the ``nm x nm`` covariance ``C = K^f (x) K^x + D (x) I`` formed and factored
    (task-major vectors, as in the paper) -- the oracle for the Kronecker routes."""
    from scipy.linalg import cho_factor, cho_solve

    from lfdtext.kernels import se_ard

    def f(X, Y, Xt, ls, Kf, noise):
        n, m = Y.shape
        C = np.kron(Kf, se_ard(X, X, ls)) + np.kron(np.diag(noise), np.eye(n))
        c = cho_factor(C, lower=True)
        y = Y.T.reshape(-1)
        alpha = cho_solve(c, y)
        lml = -0.5 * y @ alpha - np.sum(np.log(np.diag(c[0]))) - 0.5 * n * m * np.log(2 * np.pi)
        Ks = se_ard(Xt, X, ls)
        mean = np.empty((len(Xt), m))
        var = np.empty((len(Xt), m))
        for k in range(m):
            Kk = np.kron(Kf[:, k][None, :], Ks)  # rows: (k_f,k (x) k_*)^T
            mean[:, k] = Kk @ alpha
            var[:, k] = Kf[k, k] - np.einsum("ij,ji->i", Kk, cho_solve(c, Kk.T))
        return mean, np.sqrt(var), lml, C

    return f


@pytest.fixture
def like_dense(dense_multitask):
    """``check(model, X, Y, Xt, ls, Kf, noise, atol=, lml_atol=)``: a fitted ``MultiTaskGP``'s
    mean, std and log marginal likelihood against the dense oracle ``dense_multitask``."""

    def check(model, X, Y, Xt, ls, Kf, noise, *, atol=1e-10, lml_atol=1e-9):
        mean, std = model.predict(Xt, return_std=True)
        m2, s2, lml, _ = dense_multitask(X, Y, Xt, ls, Kf, noise)
        np.testing.assert_allclose(mean, m2, atol=atol, rtol=0)
        np.testing.assert_allclose(std, s2, atol=atol, rtol=0)
        assert model.log_marginal_likelihood_ == pytest.approx(lml, abs=lml_atol)

    return check
