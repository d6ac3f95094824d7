"""Re-measure dmpbbo's medians on its own 2-D via-point demo (``REFERENCE_MEDIANS``).

The PI^BB chapter compares lfdtext's PI^BB with the reference implementation
dmpbbo (F. Stulp, https://github.com/stulp/dmpbbo) on dmpbbo's demo
``demos/python/bbo_of_dmps/demo_bbo_of_dmps.py`` in two dimensions: an RBFN
forcing term of 10 bases per dimension (intersection height 0.9), weights
from zero, ``covar_init = 1000 I``, eliteness 10, PI-BB weighting, 10 samples
per update, 40 updates, the demo's ``TaskViapoint`` and ``TaskSolverDmp``
(dt 0.01, integrated for 1.5 tau). The demo's own updater is ``"cma"``; this
script runs the two it also offers: ``UpdaterCovarDecay`` with factor 0.9
("decay") and ``UpdaterMean`` ("fixed" exploration).

It replays the loop of ``dmpbbo.bbo_of_dmps.run_optimization_task`` without
its bookkeeping (which writes files) and records the cost of the mean
evaluated at the start of each update, as that loop does: the last one is
evaluated after 39 updates. Seed ``s`` seeds numpy's global generator, which
``DistributionGaussian.generate_samples`` draws from. It prints the median
over 10 seeds of that last cost for both updaters.

dmpbbo is not a dependency of lfdtext and not on PyPI in a form this script
relies on: pass the folder of a checkout. Measured on commit
``5f90d3c5d0a666c2294b0d71e41e8799f06416c5`` (13 January 2024); pandas and
jsonpickle, which dmpbbo imports only to save and load sessions, are replaced
by empty stand-ins when they are not installed.

Usage: ``python benchmarks/reference/dmpbbo_viapoint.py PATH_TO_DMPBBO [N_SEEDS]``
"""
from __future__ import annotations

import sys
import types
from pathlib import Path

import numpy as np


def _stand_ins() -> None:
    """Empty pandas / jsonpickle modules if absent (dmpbbo uses them to save files only)."""
    for name in ("pandas", "jsonpickle"):
        try:
            __import__(name)
        except ImportError:
            mod = types.ModuleType(name)
            mod.DataFrame = type("DataFrame", (), {})     # isinstance checks only
            sys.modules[name] = mod


def demo_costs(root: Path, updater_name: str, n_seeds: int = 10) -> np.ndarray:
    """The cost of the mean at each of the 40 evaluations, per seed: shape (n_seeds, 40)."""
    _stand_ins()
    sys.path[:0] = [str(root), str(root / "demos" / "python" / "bbo_of_dmps")]
    from dmpbbo.bbo.DistributionGaussian import DistributionGaussian
    from dmpbbo.bbo.updaters import UpdaterCovarDecay, UpdaterMean
    from dmpbbo.bbo_of_dmps.TaskSolverDmp import TaskSolverDmp
    from dmpbbo.dmps.Dmp import Dmp
    from dmpbbo.dmps.Trajectory import Trajectory
    from dmpbbo.functionapproximators.FunctionApproximatorRBFN import (
        FunctionApproximatorRBFN)
    from TaskViapoint import TaskViapoint

    tau, dt = 0.5, 0.005
    ts = np.linspace(0.0, tau, int(tau / dt) + 1)
    traj = Trajectory.from_min_jerk(ts, np.linspace(1.8, 2.0, 2), np.linspace(4.0, 3.0, 2))
    out = np.empty((n_seeds, 40))
    for seed in range(n_seeds):
        dmp = Dmp.from_traj(traj, [FunctionApproximatorRBFN(10, 0.9) for _ in range(2)])
        dmp.set_selected_param_names("weights")
        task = TaskViapoint(3 * np.ones(2), viapoint_time=None, viapoint_radius=0.1,
                            goal=dmp.y_attr, goal_time=1.1 * dmp.tau, viapoint_weight=1.0,
                            acceleration_weight=0.00005, goal_weight=0.0)
        solver = TaskSolverDmp(dmp, 0.01, 1.5)
        n = dmp.get_param_vector_size()
        distribution = DistributionGaussian(np.zeros(n), 1000.0 * np.eye(n))
        if updater_name == "decay":
            updater = UpdaterCovarDecay(eliteness=10, weighting_method="PI-BB",
                                        covar_decay_factor=0.9)
        else:
            updater = UpdaterMean(eliteness=10, weighting_method="PI-BB")
        np.random.seed(seed)
        for u in range(40):
            mean = distribution.mean
            out[seed, u] = task.evaluate_rollout(solver.perform_rollout(mean), mean)[0]
            samples = distribution.generate_samples(10)
            costs = [task.evaluate_rollout(solver.perform_rollout(s), s) for s in samples]
            distribution, _ = updater.update_distribution(distribution, samples, costs)
    return out


def main(argv: list[str]) -> int:
    if len(argv) not in (1, 2) or not Path(argv[0], "dmpbbo").is_dir():
        print("usage: dmpbbo_viapoint.py PATH_TO_DMPBBO_CHECKOUT [N_SEEDS]", file=sys.stderr)
        return 2
    n_seeds = int(argv[1]) if len(argv) == 2 else 10
    for name in ("decay", "fixed"):
        costs = demo_costs(Path(argv[0]), name, n_seeds)
        print(f"{name}: median over {n_seeds} seeds of the cost of the mean after 39 "
              f"updates = {np.median(costs[:, -1]):.4f} "
              f"(seeds: {', '.join(f'{c:.4g}' for c in costs[:, -1])})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
