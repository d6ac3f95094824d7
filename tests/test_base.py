"""The estimator contract helpers."""
from __future__ import annotations

import pytest

from lfdtext.base import BaseEstimator, NotFittedError, check_is_fitted


class _Est(BaseEstimator):
    def __init__(self, a=1, *, b="x"):
        self.a = a
        self.b = b


def test_get_set_params_and_repr():
    e = _Est(a=3)
    assert e.get_params() == {"a": 3, "b": "x"}
    assert e.set_params(b="y") is e and e.b == "y"
    assert repr(e) == "_Est(a=3, b='y')"
    with pytest.raises(ValueError, match="'c' is not a parameter"):
        e.set_params(c=1)


def test_check_is_fitted():
    e = _Est()
    with pytest.raises(NotFittedError, match="not fitted"):
        check_is_fitted(e, "coef_")
    e.coef_ = 1
    check_is_fitted(e, "coef_")
