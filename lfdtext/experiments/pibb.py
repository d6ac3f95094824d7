"""Policy improvement with PIᴮᴮ on the via-point task (the "Policy improvement with PIᴮᴮ" chapter).

The experiment of Munzer, Stulp & Sigaud (Sec. 5): a DMP's forcing term is
learned from a cubic demonstration by a function approximator of
:mod:`lfdtext.approximators` (imitation), then a chosen subset of the
approximator's parameters is optimised by PIᴮᴮ (:class:`lfdtext.pibb.PIBB`)
on the via-point cost (:class:`lfdtext.viapoint.ViapointTask`). This module
measures

* one PIᴮᴮ update on ``J(theta) = ||theta||`` in two dimensions (the paper's
  Fig. 3) and the iterations that follow;
* the demonstration against the exact optimum of the cost (Fig. 4), under
  both conventions of the acceleration term;
* the exploration collapse of the covariance update (24) as printed, against
  an exploration decay and against eq 24 low-pass filtered by a learning rate
  (the reference implementation's covariance adaptation), from the paper's
  initial explorations and a larger one, over 10 seeds each, and why the
  decay stalls on the via-point ridge (:func:`via_share`);
* lfdtext's PIᴮᴮ on the reference implementation's own 2-D demo, beside the
  reference's costs (:data:`REFERENCE_COSTS`, measured by
  ``benchmarks/reference/dmpbbo_viapoint.py``);
* a grid of learning sessions (approximator x its meta-parameters x parameter
  subset x initial exploration x repeats; the paper's Table 2) through
  :func:`lfdtext.sweep.run_grid`, reduced at the default scale and the paper's
  full grid at ``"full"``, with the best setting per approximator and the paper's own
  best settings (:data:`lfdtext.viapoint.grid.TABLE3`, run on the fresh seeds) beside the
  paper's Table 3 and the exact optimum of each session's parameterisation,
  the learning curves of the best 10 % of the sessions (Fig. 5), the
  sensitivity to the meta-parameters (Fig. 7) and decision trees over the
  meta-parameters (Fig. 6; scikit-learn's entropy tree standing in for C4.5);
* the settings selected on the grid (the best of each approximator, and of
  each size and covariance update) re-run on fresh seeds, common to all of
  them (:func:`held_out`): the numbers the chapter compares.

The grid (layout and the session with its exact optimum) lives in
:mod:`lfdtext.viapoint.grid`, shared with ``benchmarks/bench_pibb.py``.

Every session also reports the exact optimum of its own parameterisation
when the selected blocks enter the forcing term linearly (offsets, slopes):
no mean cost along a learning curve may lie below it.
"""
from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from lfdtext.approximators import LWR, RBFN
from lfdtext.experiments import Result, Table, check_scale, mean_interval, register
from lfdtext.experiments._figures import closed, pyplot
from lfdtext.experiments._stats import Interval
from lfdtext.pibb import PIBB, PIBBHistory, optimize_lockstep
from lfdtext.sweep import run_grid, session_seed
from lfdtext.viapoint import (ViapointTask, check_not_below_optimum, make_approximator,
                              reference_demo_costs)
from lfdtext.viapoint.grid import (PAPER_SIGMA0, TABLE2, TABLE3, layout_grid,
                                   session_with_optimum, sessions_with_optimum)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from lfdtext.viapoint.task import AffineRollout

__all__ = [
    "SETTINGS",
    "PUBLISHED_BEST",
    "REFERENCE_MEDIANS",
    "REFERENCE_COSTS",
    "Session",
    "Setting",
    "SizeBest",
    "HeldOut",
    "PaperBest",
    "CollapseRun",
    "Optimum",
    "TreeSplit",
    "Tree",
    "held_out",
    "grid",
    "session",
    "summary",
    "best_settings",
    "best_by_size",
    "top_sessions",
    "PIBBData",
    "compute",
    "tables",
    "figures",
    "run",
    "plot_pibb_2d",
    "plot_viapoint",
    "plot_collapse",
    "plot_learning_curves",
    "sensitivity",
    "plot_sensitivity",
    "FULL_GRID_THROUGHPUT",
    "full_grid_hours",
    "via_share",
    "PAPER_TREE_READINGS",
    "tree_features",
    "decision_trees",
    "tree_splits",
    "plot_decision_trees",
]

#: Table 3 of the paper (Munzer, Stulp & Sigaud): best final cost per approximator (RBFN has
#: no row), of the settings in :data:`lfdtext.viapoint.grid.TABLE3`; the paper's own runs,
#: not re-measurable offline.
PUBLISHED_BEST = {name: row[3] for name, row in TABLE3.items()}

#: Costs of the reference implementation dmpbbo on its own 2-D via-point demo, one per seed
#: (numpy's global generator seeded 0-9): the cost of the mean at its last evaluation, which
#: comes after 39 updates (dmpbbo evaluates the mean before each of its 40 updates). Source:
#: https://github.com/stulp/dmpbbo at commit 5f90d3c5d0a666c2294b0d71e41e8799f06416c5,
#: ``demos/python/bbo_of_dmps/demo_bbo_of_dmps.py`` in two dimensions with
#: ``UpdaterCovarDecay(covar_decay_factor=0.9)`` ("decay") and ``UpdaterMean`` ("fixed");
#: measured by ``python benchmarks/reference/dmpbbo_viapoint.py PATH_TO_DMPBBO``, which needs
#: a checkout of dmpbbo (not a dependency, so the book does not re-run it).
REFERENCE_COSTS: dict[str, tuple[float, ...]] = {
    "decay": (0.05289, 0.07167, 0.04608, 0.09529, 0.06667, 0.0509, 0.06589, 0.05721,
              0.07961, 0.06791),
    "fixed": (0.1197, 0.1146, 0.1287, 0.1919, 0.2615, 0.1409, 0.225, 0.09472, 0.1818,
              0.1581),
}

#: Medians of :data:`REFERENCE_COSTS` (after 39 updates).
REFERENCE_MEDIANS: dict[str, float] = {c: float(np.median(v))
                                       for c, v in REFERENCE_COSTS.items()}

#: What Sec. 5.1.2 of the paper says of its C4.5 trees (Fig. 6; the figure itself is not in
#: the text): the readings the book compares its own trees with.
PAPER_TREE_READINGS = (
    "trees grown with C4.5 on the experiment parameters of Table 2, truncated at four levels",
    "the positive class: the settings of the best 10 % of the learning sessions",
    "LWR does best when both the offsets and the slopes are optimised",
    "LWPR does best when the slopes are not optimised",
    "the number of bases D appears in every tree that has it (all but LWPR's)",
    "every split on D is an upper bound (e.g. D <= 10, D <= 12): fewer bases are better",
)

#: Measured throughput of the full grid on one worker (one core of a shared 2-core machine,
#: niced): a stratified sample, every 160th point of ``grid("full")`` (all five
#: approximators), run through :func:`lfdtext.sweep.run_grid` with ``n_jobs=1`` and a
#: session cache (``python benchmarks/bench_pibb.py --full-sample 160``).
FULL_GRID_THROUGHPUT = {"sessions": 201, "seconds": 363.0, "step": 160}



#: Experiment settings per scale. ``approximators`` maps a name to (settings axes, selectors).
SETTINGS: dict[str, dict[str, Any]] = {
    "default": dict(
        approximators={
            "LWR": ({"n_basis": (3, 5, 7, 10, 13)}, ("offsets", "offsets+slopes")),
            "RBFN": ({"n_basis": (3, 5, 7, 10, 13)}, ("offsets",)),
        },
        sigma0=PAPER_SIGMA0 + (1.0,),
        repeats=2,
        n_updates=500,
        covariance=("decay", "pibb"),
        decay=0.99,
        learning_rate=0.05,
        collapse=dict(n_basis=5, selector="offsets", sigma0=(1e-4, 1e-3, 1e-2, 1.0),
                      n_seeds=10, n_updates=500),
        held_out=dict(first_seed=10_000, repeats=10, by_size=("LWR",)),
        paper_best=dict(approximators=tuple(TABLE3), n_updates=500),
        reference_seeds=10,
        pibb_2d=dict(theta0=(4.0, 3.0), sigma0=1.0, n_updates=30),
        top_fraction=0.10,
    ),
    "full": dict(
        approximators=TABLE2,
        sigma0=PAPER_SIGMA0 + (0.1, 0.3, 1.0),
        repeats=4,
        n_updates=1000,
        covariance=("pibb",),
        decay=0.99,
        learning_rate=0.05,
        collapse=dict(n_basis=5, selector="offsets", sigma0=(1e-4, 1e-3, 1e-2, 1.0),
                      n_seeds=10, n_updates=1000),
        held_out=dict(first_seed=10_000, repeats=10, by_size=tuple(TABLE2)),
        paper_best=dict(approximators=tuple(TABLE3), n_updates=1000),
        reference_seeds=10,
        pibb_2d=dict(theta0=(4.0, 3.0), sigma0=1.0, n_updates=30),
        top_fraction=0.10,
    ),
}


def grid(scale: str = "default") -> list[dict[str, Any]]:
    """The grid points of a scale (the paper's Table 2 at ``"full"``), one dict per session.

    Each point holds ``approximator``, ``fa`` (its settings), ``selector``,
    ``sigma0``, ``n_updates``, ``covar_update`` (one of the scale's
    ``covariance``: ``"decay"`` with ``decay``, or ``"pibb"``, eq 24 filtered
    with ``learning_rate``; the other key is None) and ``repeat``: the
    arguments of :func:`lfdtext.viapoint.pibb_session`.
    """
    cfg = SETTINGS[check_scale(scale)]
    return layout_grid(cfg["approximators"], cfg["sigma0"], cfg["repeats"], cfg["n_updates"],
                       cfg["covariance"], cfg["decay"], cfg["learning_rate"])


def _model(name: str, fa: dict[str, Any], seed: int) -> Any:
    return make_approximator(name, fa, seed)


def session(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """One learning session and its exact optimum (:func:`lfdtext.viapoint.grid.session_with_optimum`).

    Returns the session's ``initial_cost``, ``final_cost`` and ``curve``,
    plus ``optimum``: the exact minimum of the cost over the session's own
    parameterisation when the selected blocks are linear (offsets, slopes) and
    the cost's quadratic part is definite in them, else NaN.
    """
    return session_with_optimum(params, seed)


@dataclass(frozen=True)
class Session:
    """One learning session of the grid (a row of :func:`lfdtext.sweep.run_grid`).

    ``fa`` holds the approximator's meta-parameters (e.g. ``{"n_basis": 5}``);
    ``covar_update`` is ``"decay"`` (with ``decay``) or ``"pibb"`` (eq 24
    filtered with ``learning_rate``); ``curve`` the cost of the mean before
    each update and after the last; ``optimum`` the exact optimum of the
    session's parameterisation (NaN where the selected blocks are not linear).
    """

    approximator: str
    fa: dict[str, float]
    selector: str
    sigma0: float
    n_updates: int
    covar_update: str
    decay: float | None
    learning_rate: float | None
    repeat: int
    seed: int
    initial_cost: float
    final_cost: float
    curve: np.ndarray
    optimum: float

    @classmethod
    def from_row(cls, row: Mapping[str, Any]) -> "Session":
        """A session from a row of :func:`lfdtext.sweep.run_grid` (its point, seed and result)."""
        opt = row.get("decay"), row.get("learning_rate")
        fa = {str(k): v if isinstance(v, int) else float(v) for k, v in row["fa"].items()}
        return cls(str(row["approximator"]), fa,
                   str(row["selector"]), float(row["sigma0"]), int(row["n_updates"]),
                   str(row["covar_update"]), None if opt[0] is None else float(opt[0]),
                   None if opt[1] is None else float(opt[1]), int(row["repeat"]),
                   int(row["seed"]), float(row["initial_cost"]), float(row["final_cost"]),
                   np.asarray(row["curve"], dtype=float), float(row["optimum"]))

    def point(self) -> dict[str, Any]:
        """The grid point of the session (the arguments of :func:`session`)."""
        return dict(approximator=self.approximator, fa=dict(self.fa), selector=self.selector,
                    sigma0=self.sigma0, n_updates=self.n_updates,
                    covar_update=self.covar_update, decay=self.decay,
                    learning_rate=self.learning_rate, repeat=self.repeat)


@dataclass(frozen=True)
class Setting:
    """A grid setting: its sessions (the repeats) and their averages (:func:`summary`)."""

    approximator: str
    fa: str
    selector: str
    covar: str
    sigma0: float
    initial: float
    mean: float
    std: float
    best: float
    optimum: float
    sessions: tuple[Session, ...]

    @property
    def n(self) -> int:
        return len(self.sessions)


@dataclass(frozen=True)
class SizeBest:
    """Per approximator and size ``D``: the best setting of each covariance update."""

    approximator: str
    D: int
    best: dict[str, Setting]
    optimum: float


class _FreshSeeds:
    """The final costs of sessions on the fresh seeds, and their interval."""

    sessions: tuple[Session, ...]

    @property
    def final_costs(self) -> np.ndarray:
        """Final cost of each fresh-seed session, shape (repeats,)."""
        return np.array([s.final_cost for s in self.sessions])

    @property
    def interval(self) -> Interval:
        """Mean final cost with its 95 % interval over the fresh seeds."""
        return mean_interval(self.final_costs)


@dataclass(frozen=True)
class HeldOut(_FreshSeeds):
    """A selected setting re-run on fresh seeds (:func:`held_out`)."""

    setting: Setting
    sessions: tuple[Session, ...]


@dataclass(frozen=True)
class PaperBest(_FreshSeeds):
    """The paper's best setting of one approximator (its Table 3) run on the fresh seeds.

    ``published`` is the paper's final cost for it (:data:`PUBLISHED_BEST`);
    ``sessions`` one per fresh seed, all of the same setting.
    """

    approximator: str
    published: float
    sessions: tuple[Session, ...]

    @property
    def setting(self) -> str:
        """The setting in words, e.g. "D=22, offsets+positions, Σ0 = 0.01"."""
        s = self.sessions[0]
        return f"{_fa_text(s.fa)}, {s.selector}, Σ0 = {s.sigma0:g}"


@dataclass(frozen=True)
class CollapseRun:
    """Seeds of one arm of the collapse experiment (LWR, five bases, offsets).

    ``exploration`` and ``costs`` of shape (n_seeds, U + 1), the final
    ``final_mean`` (n_seeds, P) and ``final_covariance`` (n_seeds, P, P).
    """

    exploration: np.ndarray
    costs: np.ndarray
    final_mean: np.ndarray
    final_covariance: np.ndarray


@dataclass(frozen=True)
class Optimum:
    """Exact optimum of the via-point cost over one parameterisation, both conventions."""

    approximator: str
    n_basis: int
    selector: str
    per_step: float
    literal: float


@dataclass(frozen=True)
class TreeSplit:
    """A decision node (test ``feature <= threshold``, true to the left) of a tree.

    ``path`` leads to it from the root, one letter per level: ``""`` the
    root, ``"R"`` its right child (test false), ``"RL"`` that one's left child.
    """

    depth: int
    feature: str
    threshold: float
    n: int
    good_left: float
    good_right: float
    path: str = ""


@dataclass(frozen=True)
class Tree:
    """An entropy decision tree of one approximator's sessions (:func:`decision_trees`)."""

    tree: Any        # a fitted sklearn.tree.DecisionTreeClassifier (an optional dependency)
    features: tuple[str, ...]
    X: np.ndarray
    y: np.ndarray
    text: str


@dataclass(frozen=True)
class PIBBData:
    """What :func:`compute` returns.

    Attributes
    ----------
    settings : dict of str
        ``SETTINGS[scale]``.
    pibb_2d : PIBBHistory or None
        PIᴮᴮ (eq 24 as printed) on ``||theta||`` in two dimensions.
    t, demo, optimal : ndarray of shape (T,), (T, 2), (T, 2)
        The demonstration's DMP rollout and the exact optimum's (LWR, 10 bases,
        offsets and slopes, per-step convention).
    demo_cost, optimal_cost : dict of str to float
        Their costs under ``"per-step"`` and ``"literal"``.
    optima : tuple of Optimum
        Exact optimum per (approximator, D, selector) of the default grid's
        deterministic approximators.
    collapse : dict of (str, float) to CollapseRun
        ``(arm, sigma0)``, ``arm`` one of ``"pibb"`` (eq 24 as printed),
        ``"decay"`` and ``"pibb-filtered"`` (eq 24 with the scale's ``learning_rate``).
    reference : dict of str to ndarray (n_seeds, 2)
        :func:`lfdtext.viapoint.reference_demo_costs` for "decay" and "fixed".
    rows : tuple of Session
        The grid's sessions (grid seed 0), on which the settings are selected.
    held_out : tuple of HeldOut
        The selected settings re-run on fresh seeds (:func:`held_out`).
    paper_best : tuple of PaperBest
        The paper's best setting of each approximator (its Table 3,
        :data:`lfdtext.viapoint.grid.TABLE3`) run on the same fresh seeds.
    grid_seconds : float
        Wall time of the grid.
    """

    settings: dict[str, Any]
    pibb_2d: PIBBHistory | None = None
    t: np.ndarray = field(default_factory=lambda: np.empty(0))
    demo: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    optimal: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    demo_cost: dict[str, float] = field(default_factory=dict)
    optimal_cost: dict[str, float] = field(default_factory=dict)
    optima: tuple[Optimum, ...] = ()
    collapse: dict[tuple[str, float], CollapseRun] = field(default_factory=dict)
    reference: dict[str, np.ndarray] = field(default_factory=dict)
    rows: tuple[Session, ...] = ()
    held_out: tuple[HeldOut, ...] = ()
    paper_best: tuple[PaperBest, ...] = ()
    grid_seconds: float = 0.0


@register("pibb", "PIᴮᴮ on the via-point task: Table 2 grid, Table 3 twin, learning curves")
def run(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
        dask_address: str | None = None, cache_dir: Any = None) -> Result:
    """Run the chapter's experiment.

    Parameters
    ----------
    scale : {"default", "full"}
        ``"default"``: a reduced grid (LWR and RBFN, a few sizes, both
        covariance updates, the paper's three initial explorations and a
        larger one, 2 repeats), the re-runs of its selected settings and the
        paper's Table 3 settings on 10 fresh seeds (about 30 s of one core). ``"full"``: the
        paper's grid of Table 2 for all five approximators, with three larger
        initial explorations added and the filtered eq 24 (32,160 sessions of
        1000 updates, about 1.8 s each on one core: see
        :data:`FULL_GRID_THROUGHPUT` and :func:`full_grid_hours`); run it with
        ``n_jobs`` or ``dask_address`` and a ``cache_dir``.
    progress : bool, default False
    n_jobs, dask_address, cache_dir
        Passed to :func:`lfdtext.sweep.run_grid`: joblib workers, a Dask
        scheduler's address, and the folder of finished sessions (resumable).

    Returns
    -------
    Result
        Tables ``reference``, ``optima``, ``collapse``, ``grid``, ``best``,
        ``by_size`` and (with scikit-learn) ``trees``; figures ``pibb_2d``,
        ``viapoint``, ``collapse``, ``learning_curves``, ``sensitivity`` and
        (with scikit-learn) ``trees``; ``data`` is the :class:`PIBBData` of
        :func:`compute`.
    """
    data = compute(scale, progress, n_jobs=n_jobs, dask_address=dask_address,
                   cache_dir=cache_dir)
    return Result(tables=tables(data), figures=figures(data), data=data)


def full_grid_hours(n_workers: int = 1) -> float:
    """Projected wall time (hours) of ``grid("full")`` on ``n_workers`` from :data:`FULL_GRID_THROUGHPUT`.

    The sessions are independent, so the projection divides the measured
    single-worker time by ``n_workers`` (ideal scaling; a worker per core).
    """
    m = FULL_GRID_THROUGHPUT
    if not m["sessions"]:
        raise ValueError("FULL_GRID_THROUGHPUT holds no measurement")
    n_workers = int(n_workers)
    if n_workers < 1:
        raise ValueError(f"n_workers must be >= 1, got {n_workers}")
    return len(grid("full")) * m["seconds"] / m["sessions"] / n_workers / 3600.0


def via_share(data: "PIBBData", arm: str, sigma0: float = 1.0, n_samples: int = 2000,
              seed: int = 0) -> np.ndarray:
    """How much of the cost differences between samples the via-point term makes, per seed.

    At the final mean and covariance of each seed of ``data.collapse[(arm,
    sigma0)]`` (LWR, five bases, offsets), draws ``n_samples`` samples and
    splits each sample's change of cost into the via-point term's and the
    rest's (accelerations and goal); returns, per seed, the median over the
    samples of ``|d via| / (|d via| + |d rest|)``. Near 1 the weights of the
    update rank the samples by their distance to the via point alone.
    """
    cc = data.settings["collapse"]
    task = ViapointTask()
    _, lin = _lwr_rollout(task, cc["n_basis"], (cc["selector"],))
    d = data.collapse[(arm, float(sigma0))]
    rng = np.random.default_rng(seed)
    out = []
    for mean, cov in zip(d.final_mean, d.final_covariance):
        lam, V = np.linalg.eigh(cov)
        L = V * np.sqrt(np.clip(lam, 0.0, None))
        thetas = np.vstack([mean[None], mean + rng.standard_normal((n_samples, mean.size)) @ L.T])
        terms = task.cost_terms(*lin(thetas))
        dvia = np.abs(terms["via"][1:] - terms["via"][0])
        rest = terms["total"] - terms["via"]
        drest = np.abs(rest[1:] - rest[0])
        out.append(float(np.median(dvia / np.maximum(dvia + drest, 1e-300))))
    return np.array(out)


def _lwr_rollout(task: ViapointTask, n_basis: int, selector: tuple[str, ...]
                 ) -> tuple[LWR, AffineRollout]:
    model = LWR(n_basis=n_basis).fit(*task.forcing_targets())
    return model, task.approximator_rollout(model, selector)


def _demo_and_optimum(task: ViapointTask, tasks: dict[str, ViapointTask]
                      ) -> tuple[np.ndarray, np.ndarray, dict[str, float], dict[str, float]]:
    """Fig. 4: the demonstration's rollout and the exact optimum's, and their costs."""
    model, lin = _lwr_rollout(task, 10, ("offsets", "slopes"))
    opt = task.exact_optimum(lin)
    theta_demo = model.parameter_vector(("offsets", "slopes"))
    Yd, Ad = lin(theta_demo[None])
    Yo, _ = lin(opt.theta[None])
    demo_cost = {c: float(tk.cost(Yd, Ad)[0]) for c, tk in tasks.items()}
    optimal_cost = {c: float(tk.exact_optimum(lin).cost) for c, tk in tasks.items()}
    return Yd[0], Yo[0], demo_cost, optimal_cost


def _optima(tasks: dict[str, ViapointTask]) -> tuple[Optimum, ...]:
    """The exact optima of the deterministic approximators of the default grid."""
    x, F = tasks["per-step"].forcing_targets()
    out = []
    for D in SETTINGS["default"]["approximators"]["LWR"][0]["n_basis"]:
        for name, sel in (("LWR", ("offsets",)), ("LWR", ("offsets", "slopes")),
                          ("RBFN", ("offsets",))):
            m = (LWR if name == "LWR" else RBFN)(n_basis=D).fit(x, F)
            cost = {c: float(tk.exact_optimum(tk.approximator_rollout(m, sel)).cost)
                    for c, tk in tasks.items()}
            out.append(Optimum(name, int(D), "+".join(sel), cost["per-step"], cost["literal"]))
    return tuple(out)


def _collapse(cfg: Mapping[str, Any], task: ViapointTask
              ) -> dict[tuple[str, float], CollapseRun]:
    """The exploration collapse of eq 24 against a decay and the filtered eq 24."""
    cc = cfg["collapse"]
    m5, lin5 = _lwr_rollout(task, cc["n_basis"], (cc["selector"],))
    theta0 = m5.parameter_vector((cc["selector"],))

    def cost5(th: np.ndarray) -> np.ndarray:
        return task.cost(*lin5(th))

    def costs5(th: np.ndarray) -> np.ndarray:       # (seeds, n, P): all seeds at once
        return cost5(th.reshape(-1, th.shape[-1])).reshape(th.shape[:2])

    out = {}
    for arm in ("pibb", "decay", "pibb-filtered"):
        covar = {"pibb": "printed", "pibb-filtered": "pibb"}.get(arm, arm)
        for s0 in cc["sigma0"]:
            hs = optimize_lockstep(
                [PIBB(covar_update=covar, decay=cfg["decay"] if covar == "decay" else None,
                      learning_rate=cfg["learning_rate"] if arm == "pibb-filtered" else None,
                      random_state=seed) for seed in range(cc["n_seeds"])],
                costs5, theta0, float(s0), cc["n_updates"])
            out[(arm, float(s0))] = CollapseRun(
                np.array([h.exploration for h in hs]), np.array([h.mean_costs for h in hs]),
                np.array([h.means[-1] for h in hs]), np.array([h.covariances[-1] for h in hs]))
    return out


def _selected(rows: Sequence[Session], by_size: Sequence[str] = ("LWR",)) -> list[Setting]:
    """The settings :func:`held_out` re-runs, selected on the grid's sessions: the best of
    each approximator and, for the approximators ``by_size``, of each size and update."""
    chosen: dict[tuple[str, str, str, str, float], Setting] = {}
    picks = [st for e in best_by_size(rows) if e.approximator in by_size
             for st in e.best.values()]
    for st in [*picks, *best_settings(rows).values()]:
        chosen.setdefault(_setting_key(st), st)
    return list(chosen.values())


def _setting_key(st: Setting) -> tuple[str, str, str, str, float]:
    return (st.approximator, st.fa, st.selector, st.covar, st.sigma0)


_GROUPED = ("sigma0", "repeat")


def _member_sessions(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """The grid points of one group (:func:`_grid_sessions`) side by side; ``seed``, the
    group's, is not used: each member has its own (``params["members"]``)."""
    point = {k: v for k, v in params.items() if k != "members"}
    s0, _, seeds = zip(*params["members"])
    rows = sessions_with_optimum({**point, "sigma0": s0[0]}, [int(s) for s in seeds],
                                 [float(v) for v in s0])
    return {key: np.array([r[key] for r in rows])
            for key in ("initial_cost", "final_cost", "curve", "optimum")}


def _grid_sessions(points: Sequence[dict[str, Any]], **grid_kw: Any) -> tuple[Session, ...]:
    """The sessions of the grid's ``points``, in their order, each with its own seed
    (:func:`lfdtext.sweep.session_seed` of the point, as ``run_grid(session, points)``
    gives it).

    The points that differ only in ``sigma0`` and ``repeat`` run side by side
    (:func:`lfdtext.viapoint.grid.sessions_with_optimum`), as one task of
    :func:`lfdtext.sweep.run_grid`: a session is that of :func:`session` up to
    the rounding of the batched products.
    """
    groups: dict[str, list[dict[str, Any]]] = {}
    for p in points:
        key = json.dumps({k: v for k, v in p.items() if k not in _GROUPED}, sort_keys=True)
        groups.setdefault(key, []).append(p)
    tasks = [{**{k: v for k, v in g[0].items() if k not in _GROUPED},
              "members": [[float(p["sigma0"]), int(p["repeat"]), session_seed(p)] for p in g]}
             for g in groups.values()]
    found: dict[tuple[str, float, int], Session] = {}
    for key, row in zip(groups, run_grid(_member_sessions, tasks, desc="pibb sessions",
                                         **grid_kw)):
        base = {k: v for k, v in row.items() if k not in (
            "members", "seed", "initial_cost", "final_cost", "curve", "optimum")}
        for i, (s0, rep, sd) in enumerate(row["members"]):
            found[(key, float(s0), int(rep))] = Session.from_row({
                **base, "sigma0": s0, "repeat": rep, "seed": sd,
                "initial_cost": row["initial_cost"][i], "final_cost": row["final_cost"][i],
                "curve": row["curve"][i], "optimum": row["optimum"][i]})
    return tuple(found[(json.dumps({k: v for k, v in p.items() if k not in _GROUPED},
                                   sort_keys=True), float(p["sigma0"]), int(p["repeat"]))]
                 for p in points)


def _fixed_seeds_sessions(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """The sessions of one setting on the seeds ``params["fixed_seeds"]`` (common to every
    setting), side by side (:func:`lfdtext.viapoint.grid.sessions_with_optimum`); ``seed``,
    the grid's, is not used."""
    point = {k: v for k, v in params.items() if k != "fixed_seeds"}
    rows = sessions_with_optimum(point, [int(s) for s in params["fixed_seeds"]])
    return {"initial_costs": np.array([r["initial_cost"] for r in rows]),
            "final_costs": np.array([r["final_cost"] for r in rows]),
            "curves": np.array([r["curve"] for r in rows]),
            "optima": np.array([r["optimum"] for r in rows])}


def _fresh_seed_sessions(points: Sequence[dict[str, Any]], seeds: Sequence[int], desc: str,
                         **grid_kw: Any) -> list[tuple[Session, ...]]:
    """Each point run on every one of ``seeds`` (through :func:`lfdtext.sweep.run_grid`,
    one task per point), as its sessions, one per seed with ``repeat`` its index."""
    tasks = [{**p, "repeat": 0, "fixed_seeds": [int(s) for s in seeds]} for p in points]
    out = []
    for row in run_grid(_fixed_seeds_sessions, tasks, desc=desc, **grid_kw):
        base = {k: v for k, v in row.items() if k not in (
            "fixed_seeds", "initial_costs", "final_costs", "curves", "optima")}
        out.append(tuple(Session.from_row({
            **base, "repeat": r, "seed": sd, "initial_cost": row["initial_costs"][r],
            "final_cost": row["final_costs"][r], "curve": row["curves"][r],
            "optimum": row["optima"][r]}) for r, sd in enumerate(row["fixed_seeds"])))
    return out


def _fresh_seeds(cfg: Mapping[str, Any], rows: Sequence[Session]) -> list[int]:
    """The held-out seeds ``held_out["first_seed"] + r``, ``r < held_out["repeats"]``."""
    ho = cfg["held_out"]
    seeds = [ho["first_seed"] + r for r in range(ho["repeats"])]
    if {r.seed for r in rows} & set(seeds):
        raise ValueError("held_out: a fresh seed is also a seed of the grid's sessions")
    return seeds


def _held_out(cfg: Mapping[str, Any], rows: Sequence[Session], **grid_kw: Any
              ) -> tuple[HeldOut, ...]:
    """Re-run each selected setting on the fresh seeds ``held_out["first_seed"] + r``,
    ``r < held_out["repeats"]``: the same seeds for every setting (paired draws), none of
    them a seed of the grid's sessions (which :func:`lfdtext.sweep.session_seed` derives)."""
    chosen = _selected(rows, cfg["held_out"].get("by_size", ()))
    seeds = _fresh_seeds(cfg, rows)
    points = [st.sessions[0].point() for st in chosen]
    runs = _fresh_seed_sessions(points, seeds, "pibb held-out re-runs", **grid_kw)
    return tuple(HeldOut(st, ss) for st, ss in zip(chosen, runs))


def _paper_best(cfg: Mapping[str, Any], rows: Sequence[Session], **grid_kw: Any
                ) -> tuple[PaperBest, ...]:
    """The paper's best setting of each approximator (:data:`TABLE3`) on the fresh seeds."""
    pb = cfg["paper_best"]
    names = [n for n in TABLE3 if n in pb["approximators"]]
    points = [dict(approximator=n, fa=dict(TABLE3[n][0]), selector=TABLE3[n][1],
                   sigma0=float(TABLE3[n][2]), n_updates=int(pb["n_updates"]),
                   covar_update="pibb", decay=None, learning_rate=float(cfg["learning_rate"]))
              for n in names]
    runs = _fresh_seed_sessions(points, _fresh_seeds(cfg, rows), "pibb Table 3 settings",
                                **grid_kw)
    return tuple(PaperBest(n, TABLE3[n][3], ss) for n, ss in zip(names, runs))


def held_out(data: PIBBData, setting: Setting) -> HeldOut:
    """The fresh-seed re-run of a selected ``setting`` (one of ``data.held_out``)."""
    key = _setting_key(setting)
    for h in data.held_out:
        if _setting_key(h.setting) == key:
            return h
    raise ValueError(f"setting: {key} was not selected, so it has no held-out re-run")


def compute(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
            dask_address: str | None = None, cache_dir: Any = None) -> PIBBData:
    """The runs behind the chapter's tables and figures (see :class:`PIBBData`)."""
    cfg = SETTINGS[check_scale(scale)]
    # Fig. 3: PIᴮᴮ on ||theta|| in 2-D, eq 24 as printed
    c2 = cfg["pibb_2d"]
    pibb_2d = PIBB(covar_update="printed", random_state=0).optimize(
        lambda th: np.linalg.norm(th, axis=1), np.asarray(c2["theta0"]), c2["sigma0"],
        c2["n_updates"])
    tasks = {c: ViapointTask(c) for c in ("per-step", "literal")}
    task = tasks["per-step"]
    demo, optimal, demo_cost, optimal_cost = _demo_and_optimum(task, tasks)
    collapse = _collapse(cfg, task)
    n_ref = cfg["reference_seeds"]
    reference = {c: reference_demo_costs(c, n_ref) for c in ("decay", "fixed")}
    grid_kw = dict(n_jobs=n_jobs, dask_address=dask_address, cache_dir=cache_dir,
                   progress=progress)
    t0 = time.perf_counter()
    rows = _grid_sessions(grid(scale), **grid_kw)
    grid_seconds = time.perf_counter() - t0
    held = _held_out(cfg, rows, **grid_kw)
    paper = _paper_best(cfg, rows, **grid_kw)
    for r in [*rows, *(s for h in held for s in h.sessions)]:
        if np.isfinite(r.optimum):
            check_not_below_optimum(r.curve, r.optimum)
    return PIBBData(settings=dict(cfg), pibb_2d=pibb_2d, t=task.t, demo=demo,
                    optimal=optimal, demo_cost=demo_cost, optimal_cost=optimal_cost,
                    optima=_optima(tasks), collapse=collapse, reference=reference,
                    rows=rows, held_out=held, paper_best=paper,
                    grid_seconds=grid_seconds)


# ----------------------------------------------------------------- tables
def _fa_text(fa: Mapping[str, float]) -> str:
    short = {"n_basis": "D", "n_components": "D", "n_features": "D", "w_gen": "w_gen",
             "init_D": "init_D", "gamma": "gamma", "regularization": "lambda"}
    return ", ".join(f"{short.get(k, k)}={v:g}" for k, v in fa.items())


def _covar_text(r: Session) -> str:
    """The covariance update of a session, e.g. "decay 0.99" or "eq 24, lr 0.05"."""
    if r.covar_update == "decay":
        return f"decay {r.decay:g}"
    if r.covar_update == "printed":
        return "eq 24"
    if r.covar_update == "pibb":
        return "eq 24, lr 0.1" if r.learning_rate is None else f"eq 24, lr {r.learning_rate:g}"
    return r.covar_update


def _sessions(data: PIBBData | Sequence[Session]) -> Sequence[Session]:
    return data.rows if isinstance(data, PIBBData) else data


def summary(data: PIBBData | Sequence[Session]) -> tuple[Setting, ...]:
    """The sessions averaged over repeats: one :class:`Setting` per grid setting, in grid order."""
    groups: dict[tuple[str, str, str, str, float], list[Session]] = {}
    for r in _sessions(data):
        key = (r.approximator, _fa_text(r.fa), r.selector, _covar_text(r), r.sigma0)
        groups.setdefault(key, []).append(r)
    out = []
    for (name, fa, sel, covar, s0), rs in groups.items():
        final = np.array([r.final_cost for r in rs])
        opt = np.array([r.optimum for r in rs])
        out.append(Setting(name, fa, sel, covar, s0,
                           initial=float(np.mean([r.initial_cost for r in rs])),
                           mean=float(final.mean()), std=float(final.std()),
                           best=float(final.min()),
                           optimum=float(opt.mean()) if np.all(np.isfinite(opt))
                           else float("nan"), sessions=tuple(rs)))
    return tuple(out)


def best_settings(data: PIBBData | Sequence[Session]) -> dict[str, Setting]:
    """Per approximator, the grid setting of lowest mean final cost over its repeats."""
    best: dict[str, Setting] = {}
    for s in summary(data):
        if s.approximator not in best or s.mean < best[s.approximator].mean:
            best[s.approximator] = s
    return best


def best_by_size(data: PIBBData | Sequence[Session]) -> tuple[SizeBest, ...]:
    """Per approximator and size ``D``: the best setting of each covariance update.

    One :class:`SizeBest` per (approximator, ``D``): ``best`` maps the
    covariance-update text to the setting of lowest mean final cost over the
    selectors and ``Sigma0`` of that size, ``optimum`` is the lowest exact
    optimum over the selectors of that size (NaN if none is linear).
    """
    best: dict[tuple[str, int], dict[str, Setting]] = {}
    optimum: dict[tuple[str, int], float] = {}
    for s in summary(data):
        if not s.fa.startswith("D=") or "," in s.fa:
            continue
        key = (s.approximator, int(float(s.fa[2:])))
        e = best.setdefault(key, {})
        if s.covar not in e or s.mean < e[s.covar].mean:
            e[s.covar] = s
        optimum[key] = float(np.fmin(optimum.get(key, np.nan), s.optimum))
    return tuple(SizeBest(k[0], k[1], e, optimum[k]) for k, e in best.items())


def top_sessions(data: PIBBData, fraction: float | None = None) -> dict[str, list[Session]]:
    """Per approximator, the best ``top_fraction`` of its sessions by final cost (at least one)."""
    frac = data.settings["top_fraction"] if fraction is None else fraction
    by: dict[str, list[Session]] = {}
    for r in data.rows:
        by.setdefault(r.approximator, []).append(r)
    return {k: sorted(v, key=lambda r: r.final_cost)[:max(1, int(round(frac * len(v))))]
            for k, v in by.items()}


def sensitivity(data: PIBBData | Sequence[Session]) -> dict[str, np.ndarray]:
    """Per approximator, the average mean final cost of its ``N`` best settings, ``N = 1 ...``.

    The paper's Fig. 7: the faster it grows, the more the result depends on
    choosing the meta-parameters well.
    """
    by: dict[str, list[float]] = {}
    for s in summary(data):
        by.setdefault(s.approximator, []).append(s.mean)
    out = {}
    for name, means in by.items():
        m = np.sort(np.asarray(means))
        out[name] = np.cumsum(m) / np.arange(1, m.size + 1)
    return out


# ----------------------------------------------------------------- decision trees (Fig. 6)
_BLOCKS = ("offsets", "slopes", "positions", "shapes", "priors")


def tree_features(rows: Sequence[Session]) -> tuple[tuple[str, ...], np.ndarray]:
    """The experiment parameters of sessions as a feature matrix (the paper's Table 2).

    Columns, kept only where they vary among ``rows``: the approximator's
    meta-parameters (``D`` for the number of bases, ``w_gen``, ``init_D``,
    ``gamma``, ``lambda``), one 0/1 column per parameter block (the boolean
    selectors), ``log10 Sigma0`` and, if the rows mix them, ``eq 24
    (filtered)``: 1 for the filtered eq 24, 0 for the decay.

    Returns
    -------
    names : tuple of str
    X : ndarray of shape (len(rows), len(names))
    """
    short = {"n_basis": "D", "n_components": "D", "n_features": "D", "regularization": "lambda"}
    cols: dict[str, list[float]] = {}
    fa_keys = sorted({k for r in rows for k in r.fa})
    for k in fa_keys:
        cols[short.get(k, k)] = [float(r.fa.get(k, np.nan)) for r in rows]
    for b in _BLOCKS:
        cols[b] = [float(b in r.selector.split("+")) for r in rows]
    cols["log10 Sigma0"] = [float(np.log10(r.sigma0)) for r in rows]
    cols["eq 24 (filtered)"] = [float(r.covar_update == "pibb") for r in rows]
    names = tuple(k for k, v in cols.items() if len(set(v)) > 1)
    X = np.array([cols[k] for k in names], dtype=float).T.reshape(len(rows), len(names))
    return names, X


def decision_trees(data: PIBBData, max_depth: int = 4) -> dict[str, Tree]:
    """Per approximator, an entropy decision tree from the meta-parameters to "best 10 %" (Fig. 6).

    The paper grows C4.5 trees (gain ratio, pruned, truncated at four levels)
    on the experiment parameters of its sessions, labelled by whether a
    session is among the best 10 % of its approximator's sessions (by final
    cost). C4.5 has no maintained Python implementation; scikit-learn's
    CART tree with the entropy criterion (information gain, binary splits)
    stands in for it, at the same depth. scikit-learn is needed for this
    function only (an optional dependency: ``pip install lfdtext[book]``).

    Parameters
    ----------
    data : PIBBData
    max_depth : int, default 4
        Levels of decision nodes, as the paper's truncation.

    Returns
    -------
    dict of str to Tree
        Per approximator with at least one session in each class.
    """
    from sklearn.tree import DecisionTreeClassifier, export_text   # optional: C4.5 stand-in

    top = {k: {id(r) for r in v} for k, v in top_sessions(data).items()}
    by: dict[str, list[Session]] = {}
    for r in data.rows:
        by.setdefault(r.approximator, []).append(r)
    out = {}
    for name, rows in by.items():
        y = np.array([id(r) in top[name] for r in rows], dtype=int)
        if y.min() == y.max():
            continue
        names, X = tree_features(rows)
        tree = DecisionTreeClassifier(criterion="entropy", max_depth=max_depth,
                                      random_state=0).fit(X, y)
        out[name] = Tree(tree, names, X, y,
                         export_text(tree, feature_names=list(names), decimals=3))
    return out


def tree_splits(entry: Tree) -> tuple[TreeSplit, ...]:
    """The decision nodes of a tree of :func:`decision_trees`, in preorder.

    Each node: ``depth``, ``feature``, ``threshold`` (the test is
    ``feature <= threshold``, true to the left), ``n`` (sessions reaching
    it), ``good_left`` / ``good_right``: the fraction of best-10 %
    sessions on either side, and ``path`` from the root ("L"/"R" per level).
    """
    t = entry.tree.tree_
    names = entry.features

    def good(node: int) -> float:
        v = t.value[node][0]
        return float(v[1] / v.sum())

    out: list[TreeSplit] = []

    def walk(node: int, path: str) -> None:
        left, right = t.children_left[node], t.children_right[node]
        if left == right:
            return
        out.append(TreeSplit(len(path), names[t.feature[node]], float(t.threshold[node]),
                             int(t.n_node_samples[node]), good(left), good(right), path))
        walk(left, path + "L")
        walk(right, path + "R")

    walk(0, "")
    return tuple(out)


def _trees_or_none(data: PIBBData) -> dict[str, Tree] | None:
    try:
        return decision_trees(data)
    except ImportError:
        warnings.warn("the decision trees (Fig. 6) need scikit-learn: pip install lfdtext[book]",
                      RuntimeWarning, stacklevel=3)
        return None


_TREE_LABELS = {"log10 Sigma0": r"$\log_{10}\Sigma_0$", "eq 24 (filtered)": "filtered eq. 24"}


def _tree_test(sp: TreeSplit) -> str:
    """A decision node's test in words, e.g. "D <= 6.5" or "filtered eq. 24: no"."""
    if sp.feature in _BLOCKS or sp.feature == "eq 24 (filtered)":
        return f"{_TREE_LABELS.get(sp.feature, sp.feature)}: no"
    return f"{_TREE_LABELS.get(sp.feature, sp.feature)} <= {sp.threshold:.3g}"


def _tree_table(trees: dict[str, Tree]) -> Table:
    rows: list[Sequence[Any]] = []
    for name, entry in trees.items():
        for sp in tree_splits(entry):
            rows.append([name, sp.depth, _tree_test(sp), sp.n, sp.good_left, sp.good_right])
    return Table(["approximator", "depth", "test (true: left)", "sessions",
                  "best 10 % if true", "best 10 % if false"], rows, name="tbl-pibb-trees",
                 labels={"test (true: left)": "test (true: left branch)"},
                 caption="The decision nodes of the entropy trees (scikit-learn's CART standing "
                         "in for C4.5, at most four levels), in preorder: the share of the "
                         "best 10 % of the sessions on either side of each test")


_SIGMA = {"sigma0": "$\\Sigma_0$"}


def _reference_table(data: PIBBData) -> Table:
    rows: list[Sequence[Any]] = []
    for c in ("decay", "fixed"):
        for impl, costs in (("lfdtext", data.reference[c][:, 0]),
                            ("dmpbbo", np.array(REFERENCE_COSTS[c]))):
            iv = mean_interval(costs)
            rows.append([c, impl, float(np.median(costs)), iv.mean, iv.low, iv.high])
    return Table(["exploration", "implementation", "median", "mean", "95 % low", "95 % high"],
                 rows, name="tbl-pibb-reference",
                 caption=f"The reference implementation's 2-D via-point demo: cost of the mean "
                         f"after 39 updates over {data.settings['reference_seeds']} seeds of "
                         f"each implementation (dmpbbo at commit 5f90d3c, measured by "
                         f"benchmarks/reference/dmpbbo_viapoint.py; the seeds differ)")


def _collapse_table(data: PIBBData) -> Table:
    cfg, cc = data.settings, data.settings["collapse"]
    rows: list[Sequence[Any]] = []
    names = {"pibb": "eq 24 as printed", "decay": f"decay {cfg['decay']:g}",
             "pibb-filtered": f"eq 24, lr {cfg['learning_rate']:g}"}
    for (arm, s0), d in data.collapse.items():
        iv = mean_interval(d.costs[:, -1])
        rows.append([names[arm], s0, float(np.median(d.exploration[:, -1] / d.exploration[:, 0])),
                     float(np.median(d.costs[:, -1])), iv.mean, iv.low, iv.high])
    return Table(["covariance update", "sigma0", "exploration at end / start",
                  "final cost (median)", "final cost (mean)", "95 % low", "95 % high"], rows,
                 labels=_SIGMA, name="tbl-pibb-collapse",
                 caption=f"Eq. 24 as printed, a decay of {cfg['decay']} per update and eq. 24 "
                         f"filtered with a learning rate of {cfg['learning_rate']}: LWR, "
                         f"D = {cc['n_basis']}, {cc['selector']}, {cc['n_updates']} updates, "
                         f"{cc['n_seeds']} seeds (exploration: median ratio; cost: of the mean)")


def _best_table(data: PIBBData) -> Table:
    """The twin of the paper's Table 3: its best settings, then the grid's best, on fresh seeds."""
    cfg = data.settings
    rows: list[Sequence[Any]] = []
    for pb in data.paper_best:
        iv = pb.interval
        rows.append([f"{pb.approximator} (paper's setting)", pb.setting, iv.mean, iv.low,
                     iv.high, None, pb.published])
    for name, b in best_settings(data).items():
        iv = held_out(data, b).interval
        rows.append([f"{name} (grid's best)", f"{b.fa}, {b.selector}, {b.covar}, "
                     f"Σ0 = {b.sigma0:g}", iv.mean, iv.low, iv.high,
                     None if not np.isfinite(b.optimum) else b.optimum, None])
    n = cfg["held_out"]["repeats"]
    u = cfg["paper_best"]["n_updates"]
    return Table(["approximator", "setting", "held-out mean", "95 % low", "95 % high",
                  "exact optimum", "paper (Table 3)"], rows, name="tbl-pibb-best",
                 caption=f"Mean final cost on {n} fresh seeds: first the paper's best setting "
                         f"of each approximator (its Table 3), run here with the filtered "
                         f"eq. 24 (learning rate {cfg['learning_rate']:g}) for {u} updates, "
                         f"beside the paper's value; then the best setting of our grid per "
                         f"approximator (RBFN has no row in the paper's Table 3). A dash: no "
                         f"exact optimum for a non-linear selector, or no paper value")


def _by_size_table(data: PIBBData) -> Table:
    rows: list[Sequence[Any]] = []
    for e in best_by_size(data):
        if e.approximator not in data.settings["held_out"]["by_size"]:
            continue
        for covar, st in e.best.items():
            iv = held_out(data, st).interval
            rows.append([e.approximator, e.D, covar, iv.mean, iv.low, iv.high,
                         None if not np.isfinite(e.optimum) else e.optimum])
    n = data.settings["held_out"]["repeats"]
    return Table(["approximator", "D", "covariance update", "held-out mean", "95 % low",
                  "95 % high", "exact optimum"], rows, name="tbl-pibb-by-size",
                 caption=f"Per number of bases and covariance update, the best setting (over "
                         f"the selectors and Σ0, selected on the grid's sessions) re-run on "
                         f"{n} fresh seeds: mean final cost, beside the lowest exact optimum "
                         f"of that size")


def tables(data: PIBBData) -> dict[str, Table]:
    """Tables ``reference``, ``optima``, ``collapse``, ``grid``, ``best``, ``by_size`` and ``trees``.

    ``trees`` (the decision nodes of :func:`decision_trees`) only with
    scikit-learn installed. Every cell is a number, a name or None.
    """
    cfg = data.settings
    grid_rows: list[Sequence[Any]] = [
        [s.approximator, s.fa, s.selector, s.covar, s.sigma0, s.mean,
         s.optimum if np.isfinite(s.optimum) else None] for s in summary(data)]
    out = {
        "reference": _reference_table(data),
        "optima": Table(
            ["approximator", "D", "selector", "per-step", "literal"],
            [[o.approximator, o.n_basis, o.selector, o.per_step, o.literal]
             for o in data.optima], name="tbl-pibb-optima",
            labels={"per-step": "optimum (per-step)", "literal": "optimum (literal)"},
            caption="Exact optimum of the via-point cost over each parameterisation, under "
                    "both conventions of the acceleration term"),
        "collapse": _collapse_table(data),
        "grid": Table(
            ["approximator", "meta-parameters", "selector", "covariance update", "sigma0",
             "mean final cost", "exact optimum"], grid_rows, labels=_SIGMA,
            name="tbl-pibb-grid",
            caption=f"The grid: final cost of the mean after {cfg['n_updates']} updates, "
                    f"averaged over the {cfg['repeats']} sessions of each setting (a dash: no "
                    f"exact optimum for a non-linear selector)"),
        "best": _best_table(data),
        "by_size": _by_size_table(data),
    }
    trees = _trees_or_none(data)
    if trees:
        out["trees"] = _tree_table(trees)
    return out


# ----------------------------------------------------------------- figures
def figures(data: PIBBData) -> dict[str, Any]:
    """Figures ``pibb_2d``, ``viapoint``, ``collapse``, ``learning_curves``, ``sensitivity``, ``trees``.

    All closed; ``trees`` (:func:`plot_decision_trees`) only with scikit-learn.
    """
    figs = {"pibb_2d": plot_pibb_2d(data), "viapoint": plot_viapoint(data),
            "collapse": plot_collapse(data), "learning_curves": plot_learning_curves(data),
            "sensitivity": plot_sensitivity(data)}
    trees = _trees_or_none(data)
    if trees:
        figs["trees"] = plot_decision_trees(data, trees)
    return closed(figs)


def _ellipse(ax: Axes, mean: np.ndarray, cov: np.ndarray, **kw: Any) -> None:
    a = np.linspace(0, 2 * np.pi, 80)
    lam, V = np.linalg.eigh(cov)
    pts = mean[:, None] + 2.0 * (V * np.sqrt(np.clip(lam, 0, None))) @ np.stack(
        [np.cos(a), np.sin(a)])
    ax.plot(pts[0], pts[1], **kw)


def plot_pibb_2d(data: PIBBData) -> Figure:
    """One update (samples, weights, distribution before and after) and the iterations."""
    plt = pyplot()

    h = data.pibb_2d
    if h is None:
        raise ValueError("data: no pibb_2d history to plot")
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.7), constrained_layout=True)
    ax = axes[0]
    g = np.linspace(-2, 7, 200)
    GX, GY = np.meshgrid(g, g)
    ax.contourf(GX, GY, np.hypot(GX, GY), levels=20, cmap="Greys", alpha=0.5)
    S, w = h.samples[0], h.weights[0]
    sc = ax.scatter(S[:, 0], S[:, 1], c=w, s=20 + 400 * w, cmap="viridis", edgecolor="k",
                    zorder=3)
    fig.colorbar(sc, ax=ax, label="weight $P_k$")
    _ellipse(ax, h.means[0], h.covariances[0], color="C0", lw=2, label="before")
    _ellipse(ax, h.means[1], h.covariances[1], color="C3", lw=2, label="after")
    ax.plot(*h.means[0], "o", color="C0")
    ax.plot(*h.means[1], "o", color="C3")
    ax.plot(0, 0, "k*", ms=12)
    ax.set(aspect="equal", xlim=(-2, 7), ylim=(-2, 7), title="one update (2σ ellipses)",
           xlabel=r"$\theta_1$", ylabel=r"$\theta_2$")
    ax.legend(loc="upper left", fontsize=9)
    ax = axes[1]
    for u in range(0, h.n_updates + 1, 3):
        _ellipse(ax, h.means[u], h.covariances[u], color=plt.cm.plasma(u / h.n_updates), lw=1)
    ax.plot(h.means[:, 0], h.means[:, 1], "k.-", lw=0.8, ms=3)
    ax.plot(0, 0, "k*", ms=12)
    ax.set(aspect="equal", xlim=(-2, 7), ylim=(-2, 7), xlabel=r"$\theta_1$",
           title=f"{h.n_updates} updates (every third)")
    return fig


def plot_viapoint(data: PIBBData) -> Figure:
    """The demonstration's rollout and the optimal trajectory, with the via point."""
    plt = pyplot()

    task = ViapointTask()
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.4), constrained_layout=True)
    ax = axes[0]
    ax.plot(*data.demo.T, "C0-", label="demonstration")
    ax.plot(*data.optimal.T, "C3-", label="optimal (exact)")
    ax.plot(*task.viapoint, "kx", ms=10, mew=2, label="via point")
    ax.plot(*task.start, "ko", mfc="none")
    ax.plot(*task.goal, "ko")
    ax.set(aspect="equal", xlabel="$x_1$", ylabel="$x_2$", title="the via-point task")
    ax.legend(fontsize=9)
    ax = axes[1]
    for d in range(2):
        ax.plot(data.t, data.demo[:, d], f"C{d}--", label=f"$x_{d + 1}$ demo")
        ax.plot(data.t, data.optimal[:, d], f"C{d}-", label=f"$x_{d + 1}$ optimal")
    ax.axvline(task.tau, color="0.5", lw=0.8)
    ax.set(xlabel="t (s)", title="against time")
    ax.legend(fontsize=9)
    return fig


def plot_collapse(data: PIBBData) -> Figure:
    """Exploration and cost of the mean per update, eq 24 against a decay."""
    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.4), constrained_layout=True)
    names = {"pibb": "eq. 24", "decay": "decay", "pibb-filtered": "filtered"}
    shown = sorted({s0 for _, s0 in data.collapse})[-2:]       # the two largest Sigma0
    for (arm, s0), d in data.collapse.items():
        if s0 not in shown:
            continue
        kw = dict(color=f"C{list(names).index(arm)}", ls="-" if s0 == shown[-1] else "--",
                  label=f"{names[arm]}, $\\Sigma_0$ = {s0:g}")
        axes[0].semilogy(np.median(d.exploration, axis=0), **kw)
        axes[1].semilogy(np.median(d.costs, axis=0), **kw)
    axes[0].set(xlabel="update", ylabel=r"exploration $\sqrt{\mathrm{tr}\,\Sigma / P}$")
    axes[1].set(xlabel="update", ylabel="cost of the mean")
    axes[1].legend(fontsize=9)
    return fig


def plot_learning_curves(data: PIBBData) -> Figure:
    """Mean and standard deviation of the best sessions' learning curves (log scale)."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for i, (name, rs) in enumerate(top_sessions(data).items()):
        C = np.array([r.curve for r in rs])
        m, s = C.mean(0), C.std(0)
        u = np.arange(C.shape[1])
        ax.plot(u, m, color=f"C{i}", label=f"{name} ({len(rs)} sessions)")
        ax.fill_between(u, np.clip(m - s, 1e-3, None), m + s, color=f"C{i}", alpha=0.2)
    ax.set(yscale="log", xlabel="update", ylabel="cost of the mean",
           title=f"best {100 * data.settings['top_fraction']:.0f} % of the sessions")
    ax.legend()
    return fig


def plot_sensitivity(data: PIBBData) -> Figure:
    """Average cost of the N best settings against the fraction N / (number of settings)."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for i, (name, c) in enumerate(sensitivity(data).items()):
        ax.plot(np.arange(1, c.size + 1) / c.size, c, "o-", ms=3, color=f"C{i}",
                label=f"{name} ({c.size} settings)")
    ax.set(yscale="log", xlabel="fraction N / settings of the N best settings",
           ylabel="average final cost of the N best", title="sensitivity to the meta-parameters")
    ax.legend()
    return fig


def plot_decision_trees(data: PIBBData, trees: dict[str, Tree] | None = None) -> Figure:
    """The entropy trees of :func:`decision_trees`, one panel per approximator (Fig. 6's twin)."""
    from sklearn.tree import plot_tree   # optional: C4.5 stand-in

    plt = pyplot()
    trees = decision_trees(data) if trees is None else trees
    n = max(1, len(trees))
    fig, axes = plt.subplots(n, 1, figsize=(16, 7 * n), constrained_layout=True, squeeze=False)
    for ax, (name, entry) in zip(axes[:, 0], trees.items()):
        plot_tree(entry.tree, feature_names=list(entry.features),
                  class_names=["rest", "best 10 %"], filled=True, impurity=False,
                  proportion=False, rounded=True, fontsize=10, max_depth=3, ax=ax)
        ax.set_title(f"{name}: {len(entry.y)} sessions, {int(entry.y.sum())} in the best 10 %")
    return fig
