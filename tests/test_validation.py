"""The input-checking helpers of lfdtext.validation."""
from __future__ import annotations

import numpy as np
import pytest

from lfdtext.validation import (
    check_array,
    check_consistent_rows,
    check_float,
    check_indices,
    check_int,
    check_random_state,
)


# ------------------------------------------------------------ check_array
def test_check_array_returns_float_copy():
    a = np.arange(6, dtype=np.int32).reshape(2, 3)
    out = check_array(a, "a")
    assert out.dtype == np.float64 and out.flags.c_contiguous
    out[0, 0] = 99.0
    assert a[0, 0] == 0
    f = np.asfortranarray(np.ones((3, 2)))
    out2 = check_array(f, "f")
    assert out2.flags.c_contiguous and not np.shares_memory(out2, f)
    np.testing.assert_array_equal(check_array([[1, 2]], "l"), [[1.0, 2.0]])


@pytest.mark.parametrize(
    "value, kwargs, exc, match",
    [
        (None, {}, TypeError, "arr"),
        ([["a", "b"]], {}, TypeError, "arr"),
        ([["1.5", "2"]], {}, TypeError, "arr must be an array of real numbers, got strings"),
        (np.array([[1 + 2j, 3.0]]), {}, TypeError, "got complex"),
        (np.array([1.0, "2"], dtype=object), {"ndim": 1}, TypeError, "got strings"),
        ([[1.0, 2.0], [3.0]], {}, TypeError, "arr"),
        (np.zeros(3), {}, ValueError, "arr must be 2-D"),
        (np.zeros((2, 2)), {"ndim": (1, 3)}, ValueError, "1-D or 3-D"),
        (np.zeros((0, 2)), {}, ValueError, "at least 1 row"),
        (np.zeros((2, 2)), {"min_rows": 3}, ValueError, "at least 3"),
        (np.zeros((2, 2)), {"n_columns": 3}, ValueError, "3 column"),
        (np.array([[np.nan]]), {}, ValueError, "NaN"),
        (np.array([[-np.inf]]), {}, ValueError, "NaN or infinity"),
    ],
)
def test_check_array_errors(value, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        check_array(value, "arr", **kwargs)


def test_check_array_allows_nonfinite_when_asked():
    out = check_array([[np.nan, np.inf]], "a", allow_nonfinite=True)
    assert np.isnan(out[0, 0]) and np.isinf(out[0, 1])


def test_check_array_ndim_tuple_and_scalar():
    assert check_array(3.0, "s", ndim=(0, 1), min_rows=0).shape == ()
    assert check_array([1.0, 2.0], "v", ndim=(1, 2)).shape == (2,)


# ------------------------------------------------------------ rows
def test_check_consistent_rows():
    check_consistent_rows(X=np.zeros((3, 2)), Y=np.zeros(3))
    with pytest.raises(ValueError, match="X has 3, Y has 4"):
        check_consistent_rows(X=np.zeros((3, 2)), Y=np.zeros(4))


# ------------------------------------------------------------ scalars
def test_check_int():
    assert check_int(np.int64(4), "n") == 4 and type(check_int(np.int64(4), "n")) is int
    assert check_int(3, "n", minimum=3, maximum=3) == 3
    with pytest.raises(TypeError, match="n must be an integer"):
        check_int(2.0, "n")
    with pytest.raises(TypeError, match="n"):
        check_int(True, "n")
    with pytest.raises(ValueError, match="n must be >= 1"):
        check_int(0, "n", minimum=1)
    with pytest.raises(ValueError, match="n must be <= 5"):
        check_int(6, "n", maximum=5)


def test_check_float():
    assert check_float(1, "t") == 1.0 and isinstance(check_float(1, "t"), float)
    assert check_float(0.0, "t", minimum=0.0) == 0.0
    with pytest.raises(ValueError, match="t must be > 0"):
        check_float(0.0, "t", minimum=0.0, strict_minimum=True)
    with pytest.raises(ValueError, match="t must be >= 0"):
        check_float(-1e-9, "t", minimum=0.0)
    with pytest.raises(ValueError, match="t must be <= 1"):
        check_float(2.0, "t", maximum=1.0)
    with pytest.raises(ValueError, match="finite"):
        check_float(float("nan"), "t")
    with pytest.raises(ValueError, match="finite"):
        check_float(float("inf"), "t")
    with pytest.raises(TypeError, match="t must be a real number"):
        check_float("1.0", "t")
    with pytest.raises(TypeError, match="t"):
        check_float(False, "t")


# ------------------------------------------------------------ random state
def test_check_random_state():
    g = np.random.default_rng(1)
    assert check_random_state(g) is g
    a = check_random_state(5).random(3)
    b = check_random_state(np.int64(5)).random(3)
    np.testing.assert_array_equal(a, b)
    assert isinstance(check_random_state(None), np.random.Generator)
    with pytest.raises(ValueError, match="random_state"):
        check_random_state(-1)
    with pytest.raises(TypeError, match="random_state"):
        check_random_state(1.5)
    with pytest.raises(TypeError, match="random_state"):
        check_random_state(True)


# ------------------------------------------------------------ indices
def test_check_indices():
    out = check_indices([2, 0], "idx", 3)
    np.testing.assert_array_equal(out, [2, 0])
    assert out.dtype == np.intp
    np.testing.assert_array_equal(check_indices(1, "idx", 3), [1])
    src = np.array([0, 1])
    out = check_indices(src, "idx", 2)
    out[0] = 1
    assert src[0] == 0


@pytest.mark.parametrize(
    "value, exc, match",
    [
        ([], ValueError, "at least one"),
        ([0.5], TypeError, "integers"),
        ([True, False], TypeError, "integers"),
        ([3], ValueError, r"\[0, 3\)"),
        ([-1], ValueError, r"\[0, 3\)"),
        ([1, 1], ValueError, "repeat"),
        (None, TypeError, "idx"),
    ],
)
def test_check_indices_errors(value, exc, match):
    with pytest.raises(exc, match=match):
        check_indices(value, "idx", 3)


def test_check_rows_single_and_batch():
    from lfdtext.validation import check_rows

    one = [1.0, 2.0, 3.0]
    rows, single = check_rows(one, "p", 3)
    assert single and rows.shape == (1, 3)
    rows, single = check_rows(np.ones((4, 3)), "p", 3)
    assert not single and rows.shape == (4, 3)
    with pytest.raises(ValueError, match="p must have 3 entries"):
        check_rows([1.0, 2.0], "p", 3)
    with pytest.raises(ValueError, match="p must have 3 column"):
        check_rows(np.ones((4, 2)), "p", 3)
    rows[0, 0] = 99.0
    assert one[0] == 1.0


def test_check_per_joint_scalar_or_one_per_joint():
    from lfdtext.validation import check_per_joint

    np.testing.assert_array_equal(check_per_joint(2.0, "kp", 3), [2.0, 2.0, 2.0])
    given = np.array([1.0, 2.0, 3.0])
    out = check_per_joint(given, "kp", 3)
    out[0] = 9.0
    assert given[0] == 1.0                                  # a copy, never a view
    with pytest.raises(ValueError, match="kp must be a scalar or have 3 entries"):
        check_per_joint([1.0, 2.0], "kp", 3)
    with pytest.raises(ValueError, match="kd must be >= 0"):
        check_per_joint(-1.0, "kd", 3)
    with pytest.raises(ValueError, match="s must be >= 0.5"):
        check_per_joint([1.0, 0.1], "s", 2, minimum=0.5)
    with pytest.raises(ValueError, match="kp"):
        check_per_joint(np.nan, "kp", 3)


def test_check_magnitude_names_the_argument_and_the_limit():
    from lfdtext.validation import MAX_MAGNITUDE, check_magnitude

    check_magnitude(np.full(3, MAX_MAGNITUDE), "X")             # the limit itself passes
    check_magnitude(np.empty((0, 2)), "X")
    with pytest.raises(ValueError, match=r"y is too large in magnitude: values up to 2e\+151 "
                                         r"exceed 1e\+150.*rescale y or use normalize=True"):
        check_magnitude(np.array([1.0, -2e151]), "y", hint=" or use normalize=True")
    with pytest.raises(ValueError, match="A is too large.*exceed 1e\\+100"):
        check_magnitude(np.array([[1e101]]), "A", 1e100)


def test_check_finite_result_refuses_nan_and_infinity():
    from lfdtext.validation import check_finite_result

    check_finite_result((np.ones(2), np.zeros((2, 2))), "X", np.ones(2))
    with pytest.raises(ValueError, match=r"X: values up to 3e\+200 make the prediction overflow"):
        check_finite_result(np.array([1.0, np.nan]), "X", np.array([1.0, -3e200]))
    with pytest.raises(ValueError, match="x_in: .*the covariance"):
        check_finite_result((np.ones(1), np.array([np.inf])), "x_in", np.ones(1),
                            what="the covariance")
