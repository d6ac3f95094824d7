"""Speed of PI^BB on the via-point task, the grid runner's throughput, and the cross-check
of lfdtext's PI^BB against the reference implementation's 2-D via-point demo.

* One PI^BB update = 15 rollouts of the 2-D via-point DMP (1 s at 0.01 s,
  LWR forcing term with ``D`` = 5, 13, 23 bases, offsets and slopes
  optimised) plus the cost and the update of the search distribution (and
  the rollout of the mean). Timed two ways: through the approximator's
  ``predict_batch`` (works for any selector) and through the precomputed
  affine map of the trajectory (linear selectors). Target <= 2 ms each.
* The exact optimum of the via-point cost over one parameterisation (info).
* The grid runner: LWR sessions (``D`` = 5, offsets, 40 updates) per second
  and per core at 1 and 2 joblib workers (info).
* The reference implementation dmpbbo reaches, on its 2-D via-point demo
  (RBFN, 10 bases per dimension, zero initial weights, ``Sigma^init = 1000 I``,
  10 samples per update, 40 updates), a median final cost of the mean of
  0.0663 with exploration decay 0.9 and 0.1495 with fixed exploration after
  39 updates (10 seeds, commit 5f90d3c, measured with the reference code by
  ``benchmarks/reference/dmpbbo_viapoint.py``). The same setting with lfdtext's
  PI^BB on a re-implementation of that demo's task gives the medians below
  (info; the seeds, hence the samples, differ).

* With ``--full-sample STEP``: the throughput of the full grid of the PI^BB
  chapter on one worker, measured on every ``STEP``-th point of the chapter's
  full grid (:func:`full_grid`, laid out by ``lfdtext.viapoint.grid`` as the
  chapter's ``grid("full")``, which a test checks; a stratified sample of all five
  approximators), and the projected wall time of the whole grid at 1 and 2
  workers (the numbers ``FULL_GRID_THROUGHPUT`` records).

Usage: ``python benchmarks/bench_pibb.py [--full-sample STEP]``.
"""
from __future__ import annotations

import sys
import tempfile
import time

import numpy as np
from timing import Figure, best_of, print_figures

from lfdtext.approximators import LWR
from lfdtext.pibb import PIBB
from lfdtext.sweep import expand_grid, run_grid
from lfdtext.viapoint import ViapointTask, pibb_session, reference_demo_costs
from lfdtext.viapoint.grid import PAPER_SIGMA0, TABLE2, layout_grid, session_with_optimum

#: dmpbbo's medians on its demo after 39 updates (commit 5f90d3c, 10 seeds), as measured by
#: ``benchmarks/reference/dmpbbo_viapoint.py`` (the chapter's ``REFERENCE_COSTS``).
REFERENCE = {"decay": 0.0663, "fixed": 0.1495}


def _update_times(task: ViapointTask, n_basis: int, selector=("offsets", "slopes")
                  ) -> tuple[float, float]:
    x, F = task.forcing_targets()
    model = LWR(n_basis).fit(x, F)
    theta0 = model.parameter_vector(selector)

    def cost_general(th):
        return task.cost(*task.rollout_forcing(model.predict_batch(task.phase, th, selector)))

    lin = task.approximator_rollout(model, selector)

    def cost_affine(th):
        return task.cost(*lin(th))

    n_updates = 20
    out = []
    for cost in (cost_general, cost_affine):
        search = PIBB(n_samples=15, covar_update="decay", random_state=0)
        t = best_of(lambda: search.optimize(cost, theta0, 10.0, n_updates), repeat=3)
        out.append(t / n_updates)
    return out[0], out[1]


def main() -> list[Figure]:
    figures: list[Figure] = []
    task = ViapointTask()
    for D in (5, 13, 23):
        general, affine = _update_times(task, D)
        figures.append(Figure(f"PI^BB update, 15 rollouts, LWR D={D} (predict_batch)",
                              general * 1e3, "<= 2", "ms"))
        figures.append(Figure(f"PI^BB update, 15 rollouts, LWR D={D} (affine map)",
                              affine * 1e3, "<= 2", "ms"))

    x, F = task.forcing_targets()
    model = LWR(13).fit(x, F)
    sel = ("offsets", "slopes")
    lin = task.approximator_rollout(model, sel)
    t_opt = best_of(lambda: task.exact_optimum(lin), repeat=3)
    opt = task.exact_optimum(lin)
    figures.append(Figure("exact optimum, LWR D=13 offsets+slopes (time)", t_opt * 1e3, None,
                          "ms"))
    figures.append(Figure("exact optimum, LWR D=13 offsets+slopes (cost)", opt.cost))

    grid = expand_grid({"approximator": ["LWR"], "fa": [{"n_basis": 5}],
                        "selector": ["offsets"], "sigma0": [100.0], "n_updates": [40],
                        "covar_update": ["decay"], "decay": [0.95]}, repeats=8)
    run_grid(pibb_session, grid[:2], n_jobs=2, progress=False)     # start the workers
    rows = {}
    for n_jobs in (1, 2):
        t0 = time.perf_counter()
        rows[n_jobs] = run_grid(pibb_session, grid, n_jobs=n_jobs, progress=False)
        rate = len(grid) / (time.perf_counter() - t0)
        figures.append(Figure(f"grid throughput, {n_jobs} worker(s), per core", rate / n_jobs,
                              None, "sessions/s"))
    assert all(a["final_cost"] == b["final_cost"] for a, b in zip(rows[1], rows[2]))

    for covar_update in ("decay", "fixed", "printed"):
        costs = reference_demo_costs(covar_update, 10)
        ref = REFERENCE.get(covar_update)
        note = f" (dmpbbo {ref})" if ref is not None else " (eq 24)"
        figures.append(Figure(f"reference demo, median of 10 seeds after 39 updates, "
                              f"{covar_update}{note}", float(np.median(costs[:, 0]))))
    print_figures(figures)
    return figures


def full_grid() -> list[dict]:
    """The full grid of the PI^BB chapter (``lfdtext.experiments.pibb.grid("full")``):
    the paper's Table 2 with three larger initial explorations and the filtered eq 24."""
    return layout_grid(TABLE2, PAPER_SIGMA0 + (0.1, 0.3, 1.0), repeats=4, n_updates=1000,
                       covariance=("pibb",), decay=0.99, learning_rate=0.05)


def full_sample(step: int) -> list[Figure]:
    """Sessions per second of every ``step``-th point of the full grid, on one worker."""
    full = full_grid()
    points = full[::step]
    with tempfile.TemporaryDirectory() as cache:
        t0 = time.perf_counter()
        run_grid(session_with_optimum, points, n_jobs=1, cache_dir=cache, progress=True,
                 desc="full-grid sample")
        seconds = time.perf_counter() - t0
    rate = len(points) / seconds
    figures = [Figure(f"full grid sample: {len(points)} sessions (every {step}th)", seconds,
                      None, "s"),
               Figure("full grid throughput, 1 worker", rate, None, "sessions/s")]
    for n in (1, 2):
        figures.append(Figure(f"full grid ({len(full)} sessions), projected on {n} worker(s)",
                              len(full) / rate / n / 3600, None, "h"))
    print_figures(figures)
    return figures


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--full-sample":
        full_sample(int(sys.argv[2]))
    else:
        main()
