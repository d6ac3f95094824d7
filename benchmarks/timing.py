"""Wall-clock timing helpers shared by the benchmarks in this folder."""
from __future__ import annotations

import time
from typing import Callable

import numpy as np


def best_of(fn: Callable[[], object], repeat: int = 3) -> float:
    """Best wall time of ``repeat`` calls of ``fn`` (seconds)."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def best_of_pair(fn_a: Callable[[], object], fn_b: Callable[[], object],
                 repeat: int) -> tuple[float, float]:
    """Best wall times of two functions, timed alternately (so that noise on a
    shared machine affects both alike)."""
    best_a = best_b = np.inf
    for _ in range(repeat):
        best_a = min(best_a, best_of(fn_a, 1))
        best_b = min(best_b, best_of(fn_b, 1))
    return best_a, best_b


def median_pair(fn_a: Callable[[], object], fn_b: Callable[[], object], calls: int,
                ratio: int = 1) -> tuple[float, float]:
    """Median time per call of ``fn_a`` (``ratio`` calls per round) and ``fn_b``
    (one call per round), interleaved over ``calls`` rounds."""
    ta = np.empty(calls * ratio)
    tb = np.empty(calls)
    for j in range(calls):
        for r in range(ratio):
            t0 = time.perf_counter()
            fn_a()
            ta[j * ratio + r] = time.perf_counter() - t0
        t0 = time.perf_counter()
        fn_b()
        tb[j] = time.perf_counter() - t0
    return float(np.median(ta)), float(np.median(tb))


def print_results(results: dict[str, float]) -> None:
    """Print a benchmark's named results, one aligned line each."""
    width = max(len(k) for k in results)
    for key, value in results.items():
        print(f"{key:{width}s} {value:12.3f}")
