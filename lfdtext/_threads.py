"""One BLAS thread for the stretches of work made of many small factorisations.

A hyperparameter search evaluates the marginal likelihood one or two hundred
times, each evaluation a handful of BLAS and LAPACK calls on matrices of a
few hundred rows (a Gram matrix product, a Cholesky factorisation, an
inverse, a product for the gradient). numpy and scipy each load their own
OpenBLAS, each with a pool of worker threads (one per core by default), and
the evaluation alternates between the two. A threaded call returns only
when every worker of its pool has run its share, so on a machine with as
many cores as workers each call waits for its workers to be scheduled,
while the other library's workers may still be spinning after their own
call. Measured on a two-core machine shared with other work, for the SE-ARD
objective at n = 300 (SARCOS, 21 inputs): one evaluation took 18-23 ms with
both libraries on one thread, 34-270 ms with one of them threaded and
350-620 ms with both threaded.

:func:`single_blas_thread` limits every loaded BLAS library to one thread
for the duration of a ``with`` block and then restores the setting found on
entry; :func:`with_single_blas_thread` does the same around a function (the
estimators' ``fit``). It is meant to be entered once per fit, not once per
objective call (entering costs a few microseconds). Blocks may nest and may
be entered from several Python threads at once: the limit of a process-wide
pool is set by the first block to enter and restored by the last to leave,
so the caller's own setting is what remains afterwards. The limit is
process-wide: BLAS calls made by other Python threads while a block is open
run on one thread too.
"""
from __future__ import annotations

import functools
import threading
from contextlib import contextmanager
from typing import Any, Callable, Iterator, TypeVar

from threadpoolctl import ThreadpoolController

__all__ = ["blas_library_paths", "blas_thread_count", "single_blas_thread", "with_single_blas_thread"]

_F = TypeVar("_F", bound=Callable[..., Any])

_lock = threading.Lock()
_shared_depth = 0
_shared_saved: list[tuple[Any, int]] = []
_local = threading.local()
_pools: tuple[list[Any], list[Any]] | None = None


def _blas_pools() -> tuple[list[Any], list[Any]]:
    """The loaded BLAS libraries, split into process-wide and per-thread pools.

    An OpenBLAS built on pthreads has one pool for the whole process; one
    built on OpenMP takes its thread count from the calling thread. Finding
    the libraries walks the loaded shared objects (milliseconds), so it is
    done once: by the time a model is fitted numpy's and scipy's BLAS are
    both loaded, and a library loaded later is not one this package calls.
    """
    global _pools
    if _pools is None:
        controllers = ThreadpoolController().select(user_api="blas").lib_controllers
        per_thread = [c for c in controllers if getattr(c, "threading_layer", None) == "openmp"]
        _pools = ([c for c in controllers if c not in per_thread], per_thread)
    return _pools


def _set_threads(controller: Any, n_threads: int) -> None:
    # threadpoolctl >= 3.8 lets only one Python thread at a time change a
    # process-wide OpenBLAS pool and ignores the others; the counting below
    # already decides which block sets and which restores, and the last
    # block to leave may run in another thread than the first, so call the
    # library directly where threadpoolctl offers it.
    getattr(controller, "_real_set_num_threads", controller.set_num_threads)(n_threads)


def _limit(pools: list[Any]) -> list[tuple[Any, int]]:
    saved = [(c, c.get_num_threads()) for c in pools]
    for c, n in saved:
        if n is not None and n != 1:
            _set_threads(c, 1)
    return saved


def _restore(saved: list[tuple[Any, int]]) -> None:
    for c, n in saved:
        if n is not None and n != 1:
            _set_threads(c, n)


def blas_library_paths() -> list[str]:
    """File paths of the loaded BLAS libraries, in the order threadpoolctl found them."""
    shared, per_thread = _blas_pools()
    return [c.filepath for c in shared + per_thread]


def blas_thread_count() -> int:
    """The largest thread count any loaded BLAS library is set to use now (at least 1).

    Called before a :func:`single_blas_thread` block, it tells how many cores
    the caller lets BLAS use, so that independent single-threaded pieces of
    work can be spread over as many Python threads (inside a block it is 1).
    """
    shared, per_thread = _blas_pools()
    counts = [c.get_num_threads() for c in shared + per_thread]
    return max([n for n in counts if n] or [1])


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the enclosed block with every BLAS library limited to one thread.

    The thread counts in effect on entry to the outermost block are
    restored when it exits (also on an exception).
    """
    global _shared_depth, _shared_saved
    shared, per_thread = _blas_pools()
    with _lock:
        if _shared_depth == 0:
            _shared_saved = _limit(shared)
        _shared_depth += 1
    depth = getattr(_local, "depth", 0)
    if depth == 0:
        _local.saved = _limit(per_thread)
    _local.depth = depth + 1
    try:
        yield
    finally:
        _local.depth -= 1
        if _local.depth == 0:
            _restore(_local.saved)
        with _lock:
            _shared_depth -= 1
            if _shared_depth == 0:
                _restore(_shared_saved)
                _shared_saved = []


def with_single_blas_thread(method: _F) -> _F:
    """Decorate a function so that its whole call runs under :func:`single_blas_thread`."""

    @functools.wraps(method)
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        with single_blas_thread():
            return method(*args, **kwargs)

    return wrapped  # type: ignore[return-value]
