"""The interval every comparative reading of the book rests on.

A reading that compares methods is made over independent draws (seeds, data
sets, splits): :func:`mean_interval` gives the mean with its Student-t
confidence interval, and :func:`paired_difference` the mean difference of
two methods measured on the same draws, with how often the first wins.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfdtext.validation import check_array

__all__ = ["Interval", "PairedDifference", "mean_interval", "paired_difference",
           "MIN_DRAWS"]

#: Fewest independent draws a comparative reading of the book rests on.
MIN_DRAWS = 10


@dataclass(frozen=True)
class Interval:
    """A mean and its two-sided confidence interval over ``n`` draws."""

    mean: float
    low: float
    high: float
    n: int
    level: float

    def __format__(self, spec: str) -> str:
        spec = spec or ".3g"
        return (f"{format(self.mean, spec)} "
                f"[{format(self.low, spec)}, {format(self.high, spec)}]")

    def excludes(self, value: float) -> bool:
        """Whether ``value`` lies outside the interval."""
        return bool(value < self.low or value > self.high)


@dataclass(frozen=True)
class PairedDifference:
    """``a - b`` over paired draws: its interval and the number of draws ``a < b``."""

    difference: Interval
    a_lower: int
    n: int


def mean_interval(values: object, *, level: float = 0.95,
                  min_draws: int = MIN_DRAWS) -> Interval:
    """Mean of ``values`` with its Student-t interval at ``level``.

    Parameters
    ----------
    values : array_like of shape (n,)
        One value per independent draw; ``n >= min_draws``.
    level : float, default 0.95
    min_draws : int, default :data:`MIN_DRAWS`

    Examples
    --------
    >>> iv = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0])
    >>> f"{iv:.3g}"
    '5.5 [3.33, 7.67]'
    """
    from scipy import stats

    x = check_array(values, "values", ndim=1)
    if x.size < min_draws:
        raise ValueError(f"values: a reading needs at least {min_draws} draws, "
                         f"got {x.size}")
    if not 0 < level < 1:
        raise ValueError(f"level must lie in (0, 1), got {level!r}")
    m = float(x.mean())
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1)
                 / np.sqrt(x.size))
    return Interval(m, m - half, m + half, int(x.size), float(level))


def paired_difference(a: object, b: object, *, level: float = 0.95,
                      min_draws: int = MIN_DRAWS) -> PairedDifference:
    """``a - b`` draw by draw: the interval of its mean and how often ``a < b``.

    Examples
    --------
    >>> d = paired_difference(np.arange(10.0), np.arange(10.0) + 1)
    >>> d.a_lower, f"{d.difference:.2g}"
    (10, '-1 [-1, -1]')
    """
    x = check_array(a, "a", ndim=1)
    y = check_array(b, "b", ndim=1)
    if x.shape != y.shape:
        raise ValueError(f"a and b must hold the same draws, got {x.size} and {y.size}")
    iv = mean_interval(x - y, level=level, min_draws=min_draws)
    return PairedDifference(iv, int(np.sum(x < y)), int(x.size))
