"""The one-BLAS-thread limit around the GP fits: set once per fit, restored afterwards.

The thread counts are read with ``threadpoolctl.threadpool_info`` (which asks
each loaded BLAS library itself), independently of the controller that
:mod:`lfdtext._threads` keeps.
"""
from __future__ import annotations

import sys

import threading

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import lfdtext.gp.gpr as gpr_module
from lfdtext import GPR, MultiTaskGP
from lfdtext import _threads
from lfdtext._threads import single_blas_thread, with_single_blas_thread


def blas_threads() -> dict[str, int]:
    """Thread count of every loaded BLAS library, by file."""
    return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


@pytest.fixture
def two_threads():
    """Run the test with every BLAS library set to two threads, as a user might have it."""
    if not blas_threads():
        pytest.skip("no BLAS library is loaded")
    with threadpool_limits(limits=2, user_api="blas"):
        if set(blas_threads().values()) != {2}:
            pytest.skip("the BLAS libraries here cannot run two threads")
        yield


def data(n=40, p=3, m=2, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, p))
    Y = np.column_stack([np.sin(X @ rng.normal(size=p)) for _ in range(m)])
    return X, Y + 0.05 * rng.normal(size=Y.shape)


@pytest.mark.parametrize("make", [lambda: GPR(n_init=2, random_state=0),
                                  lambda: MultiTaskGP(n_init=2, random_state=0)],
                         ids=["GPR", "MultiTaskGP"])
def test_fit_leaves_the_users_thread_setting_unchanged(two_threads, make):
    before = blas_threads()
    assert set(before.values()) == {2}
    make().fit(*data())
    assert blas_threads() == before


def test_fit_restores_the_setting_when_it_raises(two_threads):
    before = blas_threads()
    with pytest.raises(ValueError, match="y"):
        GPR().fit(np.zeros((5, 2)), np.zeros(4))
    assert blas_threads() == before


@pytest.mark.parametrize("cls, objective", [
    (GPR, "gpr_neg_log_marginal_likelihood"),
    (MultiTaskGP, "multitask_neg_log_marginal_likelihood"),
])
def test_the_objective_runs_on_one_thread(two_threads, monkeypatch, cls, objective):
    seen = []
    module = sys.modules[cls.__module__]      # where the estimator looks its objective up
    original = getattr(module, objective)

    def recording(theta, *args):
        seen.append(set(blas_threads().values()))
        return original(theta, *args)

    monkeypatch.setattr(module, objective, recording)
    cls(n_init=2, random_state=0).fit(*data())
    assert len(seen) > 5
    assert all(s == {1} for s in seen)
    assert set(blas_threads().values()) == {2}


def test_the_limit_is_entered_once_per_fit_not_per_objective_call(two_threads, monkeypatch):
    n_libraries = len(blas_threads())
    changes = []
    original = _threads._set_threads
    monkeypatch.setattr(_threads, "_set_threads",
                        lambda c, n: changes.append(n) or original(c, n))
    evaluations = []
    objective = gpr_module.gpr_neg_log_marginal_likelihood
    monkeypatch.setattr(gpr_module, "gpr_neg_log_marginal_likelihood",
                        lambda theta, *a: evaluations.append(1) or objective(theta, *a))
    X, Y = data(m=3)
    GPR(n_init=3, random_state=0).fit(X, Y)  # 3 outputs x 3 starts
    assert len(evaluations) > 9
    # one change to 1 thread per library on entry, one back to 2 on exit
    assert changes == [1] * n_libraries + [2] * n_libraries


def test_a_user_setting_of_one_thread_is_left_alone(monkeypatch):
    changes = []
    monkeypatch.setattr(_threads, "_set_threads", lambda c, n: changes.append(n))
    with threadpool_limits(limits=1, user_api="blas"):
        GPR(n_init=1, random_state=0).fit(*data())
        assert set(blas_threads().values()) <= {1}
    assert changes == []


def test_nested_blocks_keep_the_limit_until_the_outermost_exits(two_threads):
    with single_blas_thread():
        with single_blas_thread():
            assert set(blas_threads().values()) == {1}
        assert set(blas_threads().values()) == {1}
    assert set(blas_threads().values()) == {2}


def test_overlapping_blocks_in_two_threads_restore_the_users_setting(two_threads):
    # A enters, B enters, A leaves, B leaves: a limiter that restored what it
    # found on entry would let B put back A's limit of one thread.
    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
    inside_after_a_left = []

    def first():
        with single_blas_thread():
            a_in.set()
            b_in.wait(5)
        a_out.set()

    def second():
        a_in.wait(5)
        with single_blas_thread():
            b_in.set()
            a_out.wait(5)
            inside_after_a_left.append(set(blas_threads().values()))

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert inside_after_a_left == [{1}]
    assert set(blas_threads().values()) == {2}


def test_the_decorator_keeps_name_docstring_and_result(two_threads):
    def f(x, *, y=1):
        """Doc."""
        return x + y, set(blas_threads().values())

    g = with_single_blas_thread(f)
    assert g.__name__ == "f" and g.__doc__ == "Doc." and g.__wrapped__ is f
    assert g(1, y=2) == (3, {1})
    assert set(blas_threads().values()) == {2}


def test_fit_under_the_limit_gives_the_unlimited_result():
    # the limit changes only the speed: the undecorated fit, run with the
    # user's threads, learns the same hyperparameters
    X, Y = data()
    limited = GPR(n_init=1, random_state=0).fit(X, Y)
    free = GPR(n_init=1, random_state=0)
    type(free).fit.__wrapped__(free, X, Y)
    np.testing.assert_allclose(limited.length_scale_, free.length_scale_, rtol=1e-6)
    np.testing.assert_allclose(limited.predict(X), free.predict(X), rtol=1e-6, atol=1e-9)
