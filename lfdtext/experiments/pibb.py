"""Policy improvement with PI^BB on the via-point task (the "Policy improvement with PI^BB" chapter).

The experiment of Munzer, Stulp & Sigaud (Sec. 5): a DMP's forcing term is
learned from a cubic demonstration by a function approximator of
:mod:`lfdtext.approximators` (imitation), then a chosen subset of the
approximator's parameters is optimised by PI^BB (:class:`lfdtext.pibb.PIBB`)
on the via-point cost (:class:`lfdtext.viapoint.ViapointTask`). This module
measures

* one PI^BB update on ``J(theta) = ||theta||`` in two dimensions (the paper's
  Fig. 3) and the iterations that follow;
* the demonstration against the exact optimum of the cost (Fig. 4), under
  both conventions of the acceleration term;
* the exploration collapse of the covariance update (24) as printed, against
  an exploration decay and against eq 24 low-pass filtered by a learning rate
  (the reference implementation's covariance adaptation), and why the decay
  stalls on the via-point ridge (:func:`via_share`);
* lfdtext's PI^BB on the reference implementation's own 2-D demo, beside the
  reference's measured costs;
* a grid of learning sessions (approximator x its meta-parameters x parameter
  subset x initial exploration x repeats; the paper's Table 2) through
  :func:`lfdtext.sweep.run_grid`, reduced at the default scale and the paper's
  full grid at ``"full"``, with the best setting per approximator beside the
  paper's Table 3 and the exact optimum of each session's parameterisation,
  the learning curves of the best 10 % of the sessions (Fig. 5), the
  sensitivity to the meta-parameters (Fig. 7) and decision trees over the
  meta-parameters (Fig. 6; scikit-learn's entropy tree standing in for C4.5).

Every session also reports the exact optimum of its own parameterisation
when the selected blocks enter the forcing term linearly (offsets, slopes):
no mean cost along a learning curve may lie below it.
"""
from __future__ import annotations

import itertools
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfdtext.approximators import LWR, RBFN
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._figures import closed, pyplot
from lfdtext.pibb import PIBB
from lfdtext.sweep import run_grid
from lfdtext.viapoint import (ViapointTask, check_not_below_optimum, make_approximator,
                              pibb_session, reference_demo_costs)

__all__ = [
    "SETTINGS",
    "PUBLISHED_BEST",
    "REFERENCE_MEDIANS",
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

#: Table 3 of the paper: best final cost per approximator (RBFN has no row).
PUBLISHED_BEST = {"LWR": 0.0416, "LWPR": 0.0460, "GMR": 0.0413, "IRFRLS": 0.0448}

#: Medians of 10 seeds of the reference implementation dmpbbo on its 2-D via-point
#: demo (cost of the mean after the last update), measured by running it.
REFERENCE_MEDIANS = {"decay": 0.066, "fixed": 0.173}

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

_PAPER_SIGMA0 = (1e-2, 1e-3, 1e-4)
_LINEAR = {"offsets", "slopes"}


def _subsets(blocks: tuple[str, ...]) -> tuple[str, ...]:
    """Every non-empty subset of ``blocks``, joined by "+" (the paper's boolean selectors)."""
    return tuple("+".join(c) for r in range(1, len(blocks) + 1)
                 for c in itertools.combinations(blocks, r))


#: Experiment settings per scale. ``approximators`` maps a name to (settings axes, selectors).
SETTINGS: dict[str, dict[str, Any]] = {
    "default": dict(
        approximators={
            "LWR": ({"n_basis": (3, 5, 7, 10, 13)}, ("offsets", "offsets+slopes")),
            "RBFN": ({"n_basis": (3, 5, 7, 10, 13)}, ("offsets",)),
        },
        sigma0=(1e-2, 0.3, 1.0),
        repeats=3,
        n_updates=500,
        covariance=("decay", "pibb"),
        decay=0.99,
        learning_rate=0.05,
        collapse=dict(n_basis=5, selector="offsets", sigma0=(1e-2, 1.0), n_seeds=5,
                      n_updates=500),
        reference_seeds=10,
        pibb_2d=dict(theta0=(4.0, 3.0), sigma0=1.0, n_updates=30),
        top_fraction=0.10,
    ),
    "full": dict(
        approximators={
            "LWR": ({"n_basis": tuple(range(1, 24))},
                    _subsets(("offsets", "slopes", "positions", "shapes"))),
            "GMR": ({"n_components": tuple(range(1, 16))},
                    _subsets(("offsets", "slopes", "positions", "shapes", "priors"))),
            "IRFRLS": ({"n_features": (10, 15, 20), "gamma": (2.0, 5.0, 10.0),
                        "regularization": (0.01, 0.05, 0.10)},
                       _subsets(("offsets", "positions", "shapes"))),
            "RBFN": ({"n_basis": tuple(range(1, 24))},
                     _subsets(("offsets", "positions", "shapes"))),
            # last: its sessions need lfdtext.approximators.LWPR on two outputs
            "LWPR": ({"w_gen": (0.2, 0.5, 0.75), "init_D": (200.0, 500.0, 1000.0, 1200.0)},
                     _subsets(("offsets", "slopes", "positions", "shapes"))),
        },
        sigma0=_PAPER_SIGMA0 + (0.1, 0.3, 1.0),
        repeats=4,
        n_updates=1000,
        covariance=("pibb",),
        decay=0.99,
        learning_rate=0.05,
        collapse=dict(n_basis=5, selector="offsets", sigma0=(1e-2, 1.0), n_seeds=10,
                      n_updates=1000),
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
    points = []
    for name, (axes, selectors) in cfg["approximators"].items():
        keys = list(axes)
        for values in itertools.product(*(axes[k] for k in keys)):
            fa = dict(zip(keys, values))
            for selector in selectors:
                for covar in cfg["covariance"]:
                    for sigma0 in cfg["sigma0"]:
                        for r in range(cfg["repeats"]):
                            points.append(dict(
                                approximator=name, fa=fa, selector=selector,
                                sigma0=float(sigma0), n_updates=cfg["n_updates"],
                                covar_update=covar,
                                decay=cfg["decay"] if covar == "decay" else None,
                                learning_rate=cfg["learning_rate"] if covar == "pibb" else None,
                                repeat=r))
    return points


def _model(name: str, fa: dict[str, Any], seed: int):
    return make_approximator(name, fa, seed)


def session(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """One learning session (:func:`lfdtext.viapoint.pibb_session`) and its exact optimum.

    Returns the session's ``initial_cost``, ``final_cost`` and ``curve``,
    plus ``optimum``: the exact minimum of the cost over the session's own
    parameterisation (the approximator fitted as in the session) when the
    selected blocks are linear (offsets, slopes) and the cost's quadratic part
    is definite in them, else NaN.
    """
    out = dict(pibb_session(params, seed))
    blocks = set(params["selector"].split("+"))
    optimum = float("nan")
    if blocks <= _LINEAR:
        task = ViapointTask(params.get("convention", "per-step"))
        model = _model(params["approximator"], dict(params.get("fa", {})), seed)
        model.fit(*task.forcing_targets())
        rollout = task.approximator_rollout(model, tuple(params["selector"].split("+")))
        try:
            optimum = task.exact_optimum(rollout).cost
        except ValueError:
            # a parameter that moves neither the accelerations nor the final positions
            # (random features of iRFRLS can): the closed form needs a definite quadratic
            optimum = float("nan")
    out["optimum"] = optimum
    return out


@dataclass
class PIBBData:
    """What :func:`compute` returns.

    Attributes
    ----------
    settings : dict
        ``SETTINGS[scale]``.
    pibb_2d : PIBBHistory
        PI^BB (eq 24 as printed) on ``||theta||`` in two dimensions.
    demo, optimal : ndarray of shape (T, 2)
        The demonstration's DMP rollout and the exact optimum's (LWR, 10 bases,
        offsets and slopes, per-step convention).
    t : ndarray of shape (T,)
    demo_cost, optimal_cost : dict of str to float
        Their costs under ``"per-step"`` and ``"literal"``.
    optima : list of dict
        Exact optimum per (approximator, D, selector) of the default grid's
        deterministic approximators, under both conventions.
    collapse : dict
        ``(arm, sigma0) -> {"exploration": (n_seeds, U + 1),
        "costs": (n_seeds, U + 1), "final_mean": (n_seeds, P),
        "final_covariance": (n_seeds, P, P)}`` for LWR with 5 bases, offsets; ``arm`` is
        ``"pibb"`` (eq 24 as printed), ``"decay"`` or ``"pibb-filtered"``
        (eq 24 with the scale's ``learning_rate``).
    reference : dict of str to ndarray (n_seeds, 2)
        :func:`lfdtext.viapoint.reference_demo_costs` for "decay" and "fixed".
    rows : list of dict
        One row per session of the grid (:func:`lfdtext.sweep.run_grid`).
    grid_seconds : float
        Wall time of the grid.
    """

    settings: dict
    pibb_2d: Any = None
    t: np.ndarray | None = None
    demo: np.ndarray | None = None
    optimal: np.ndarray | None = None
    demo_cost: dict = field(default_factory=dict)
    optimal_cost: dict = field(default_factory=dict)
    optima: list = field(default_factory=list)
    collapse: dict = field(default_factory=dict)
    reference: dict = field(default_factory=dict)
    rows: list = field(default_factory=list)
    grid_seconds: float = 0.0


@register("pibb", "PI^BB on the via-point task: Table 2 grid, Table 3 twin, learning curves")
def run(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
        dask_address: str | None = None, cache_dir: Any = None) -> Result:
    """Run the chapter's experiment.

    Parameters
    ----------
    scale : {"default", "full"}
        ``"default"``: a reduced grid (LWR and RBFN, a few sizes, both
        covariance updates, 3 repeats; about half a minute). ``"full"``: the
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
        Tables ``reference``, ``optima``, ``collapse``, ``grid`` and ``best``;
        figures ``pibb_2d``, ``viapoint``, ``collapse``, ``learning_curves`` and
        ``sensitivity``;
        ``data`` is the :class:`PIBBData` of :func:`compute`.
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
    for mean, cov in zip(d["final_mean"], d["final_covariance"]):
        lam, V = np.linalg.eigh(cov)
        L = V * np.sqrt(np.clip(lam, 0.0, None))
        thetas = np.vstack([mean[None], mean + rng.standard_normal((n_samples, mean.size)) @ L.T])
        terms = task.cost_terms(*lin(thetas))
        dvia = np.abs(terms["via"][1:] - terms["via"][0])
        rest = terms["total"] - terms["via"]
        drest = np.abs(rest[1:] - rest[0])
        out.append(float(np.median(dvia / np.maximum(dvia + drest, 1e-300))))
    return np.array(out)


def _lwr_rollout(task: ViapointTask, n_basis: int, selector: tuple[str, ...]):
    model = LWR(n_basis=n_basis).fit(*task.forcing_targets())
    return model, task.approximator_rollout(model, selector)


def compute(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
            dask_address: str | None = None, cache_dir: Any = None) -> PIBBData:
    """The runs behind the chapter's tables and figures (see :class:`PIBBData`)."""
    cfg = SETTINGS[check_scale(scale)]
    data = PIBBData(settings=dict(cfg))

    # 1. Fig. 3: PI^BB on ||theta|| in 2-D, eq 24 as printed
    c2 = cfg["pibb_2d"]
    data.pibb_2d = PIBB(covar_update="printed", random_state=0).optimize(
        lambda th: np.linalg.norm(th, axis=1), np.asarray(c2["theta0"]), c2["sigma0"],
        c2["n_updates"])

    # 2. Fig. 4: the demonstration against the exact optimum, both conventions
    tasks = {c: ViapointTask(c) for c in ("per-step", "literal")}
    task = tasks["per-step"]
    model, lin = _lwr_rollout(task, 10, ("offsets", "slopes"))
    opt = task.exact_optimum(lin)
    theta_demo = model.parameter_vector(("offsets", "slopes"))
    Yd, Ad = lin(theta_demo[None])
    Yo, Ao = lin(opt.theta[None])
    data.t, data.demo, data.optimal = task.t, Yd[0], Yo[0]
    for c, tk in tasks.items():
        data.demo_cost[c] = float(tk.cost(Yd, Ad)[0])
        data.optimal_cost[c] = float(tk.exact_optimum(lin).cost)

    # the exact optima of the deterministic approximators of the default grid
    x, F = task.forcing_targets()
    for D in SETTINGS["default"]["approximators"]["LWR"][0]["n_basis"]:
        for name, sel in (("LWR", ("offsets",)), ("LWR", ("offsets", "slopes")),
                          ("RBFN", ("offsets",))):
            m = (LWR if name == "LWR" else RBFN)(n_basis=D).fit(x, F)
            row = {"approximator": name, "n_basis": D, "selector": "+".join(sel)}
            for c, tk in tasks.items():
                row[c] = float(tk.exact_optimum(tk.approximator_rollout(m, sel)).cost)
            data.optima.append(row)

    # 3. the exploration collapse of eq 24 against a decay
    cc = cfg["collapse"]
    m5, lin5 = _lwr_rollout(task, cc["n_basis"], (cc["selector"],))
    theta0 = m5.parameter_vector((cc["selector"],))

    def cost5(th: np.ndarray) -> np.ndarray:
        return task.cost(*lin5(th))

    for arm in ("pibb", "decay", "pibb-filtered"):
        covar = {"pibb": "printed", "pibb-filtered": "pibb"}.get(arm, arm)
        for s0 in cc["sigma0"]:
            expl, costs, means, covs = [], [], [], []
            for seed in range(cc["n_seeds"]):
                search = PIBB(covar_update=covar, decay=cfg["decay"] if covar == "decay" else None,
                              learning_rate=cfg["learning_rate"] if arm == "pibb-filtered"
                              else None, random_state=seed)
                h = search.optimize(cost5, theta0, float(s0), cc["n_updates"])
                expl.append(h.exploration)
                costs.append(h.mean_costs)
                means.append(h.means[-1])
                covs.append(h.covariances[-1])
            data.collapse[(arm, float(s0))] = {"exploration": np.array(expl),
                                               "costs": np.array(costs),
                                               "final_mean": np.array(means),
                                               "final_covariance": np.array(covs)}

    # 4. the reference implementation's own demo
    n_ref = cfg["reference_seeds"]
    data.reference = {c: reference_demo_costs(c, n_ref) for c in ("decay", "fixed")}

    # 5. the grid
    t0 = time.perf_counter()
    data.rows = run_grid(session, grid(scale), n_jobs=n_jobs, dask_address=dask_address,
                         cache_dir=cache_dir, progress=progress, desc="pibb sessions")
    data.grid_seconds = time.perf_counter() - t0
    for r in data.rows:
        if np.isfinite(r["optimum"]):
            check_not_below_optimum(r["curve"], r["optimum"])
    return data


# ----------------------------------------------------------------- tables
def _fa_text(fa: dict[str, Any]) -> str:
    short = {"n_basis": "D", "n_components": "D", "n_features": "D", "w_gen": "w_gen",
             "init_D": "init_D", "gamma": "gamma", "regularization": "lambda"}
    return ", ".join(f"{short.get(k, k)}={v:g}" for k, v in fa.items())


def _covar_text(r: dict[str, Any]) -> str:
    """The covariance update of a session row, e.g. "decay 0.99" or "eq 24, lr 0.05"."""
    c = r.get("covar_update", "pibb")
    if c == "decay":
        return f"decay {r.get('decay'):g}"
    if c == "printed":
        return "eq 24"
    if c == "pibb":
        lr = r.get("learning_rate")
        return "eq 24, lr 0.1" if lr is None else f"eq 24, lr {lr:g}"
    return str(c)


def summary(data: PIBBData) -> list[dict[str, Any]]:
    """The sessions averaged over repeats: one dict per grid setting, in grid order."""
    groups: dict[tuple, list[dict]] = {}
    for r in data.rows:
        key = (r["approximator"], _fa_text(r["fa"]), r["selector"], _covar_text(r), r["sigma0"])
        groups.setdefault(key, []).append(r)
    out = []
    for (name, fa, sel, covar, s0), rs in groups.items():
        final = np.array([r["final_cost"] for r in rs])
        opt = np.array([r["optimum"] for r in rs])
        out.append(dict(approximator=name, fa=fa, selector=sel, covar=covar, sigma0=s0,
                        initial=float(np.mean([r["initial_cost"] for r in rs])),
                        mean=float(final.mean()), std=float(final.std()),
                        best=float(final.min()),
                        optimum=float(opt.mean()) if np.all(np.isfinite(opt)) else float("nan"),
                        n=len(rs)))
    return out


def best_settings(data: PIBBData) -> dict[str, dict[str, Any]]:
    """Per approximator, the grid setting of lowest mean final cost over its repeats."""
    best: dict[str, dict[str, Any]] = {}
    for s in summary(data):
        if s["approximator"] not in best or s["mean"] < best[s["approximator"]]["mean"]:
            best[s["approximator"]] = s
    return best


def best_by_size(data: PIBBData) -> list[dict[str, Any]]:
    """Per approximator and size ``D``: the best mean final cost of each covariance update.

    One dict per (approximator, ``D``) with ``approximator``, ``D``,
    ``best`` (covariance-update text -> lowest mean final cost over the
    selectors and ``Sigma0`` of that size) and ``optimum`` (the lowest exact
    optimum over the selectors of that size; NaN if none is linear).
    """
    out: dict[tuple, dict[str, Any]] = {}
    for s in summary(data):
        fa = s["fa"]
        if not fa.startswith("D=") or "," in fa:
            continue
        key = (s["approximator"], int(float(fa[2:])))
        e = out.setdefault(key, {"approximator": key[0], "D": key[1], "best": {},
                                 "optimum": float("nan")})
        e["best"][s["covar"]] = min(e["best"].get(s["covar"], np.inf), s["mean"])
        if np.isfinite(s["optimum"]):
            e["optimum"] = float(np.fmin(e["optimum"], s["optimum"]))
    return list(out.values())


def top_sessions(data: PIBBData) -> dict[str, list[dict[str, Any]]]:
    """Per approximator, the best ``top_fraction`` of its sessions by final cost (at least one)."""
    frac = data.settings["top_fraction"]
    by: dict[str, list[dict]] = {}
    for r in data.rows:
        by.setdefault(r["approximator"], []).append(r)
    return {k: sorted(v, key=lambda r: r["final_cost"])[:max(1, int(round(frac * len(v))))]
            for k, v in by.items()}


def sensitivity(data: PIBBData) -> dict[str, np.ndarray]:
    """Per approximator, the average mean final cost of its ``N`` best settings, ``N = 1 ...``.

    The paper's Fig. 7: the faster it grows, the more the result depends on
    choosing the meta-parameters well.
    """
    by: dict[str, list[float]] = {}
    for s in summary(data):
        by.setdefault(s["approximator"], []).append(s["mean"])
    out = {}
    for name, means in by.items():
        m = np.sort(np.asarray(means))
        out[name] = np.cumsum(m) / np.arange(1, m.size + 1)
    return out


# ----------------------------------------------------------------- decision trees (Fig. 6)
_BLOCKS = ("offsets", "slopes", "positions", "shapes", "priors")


def tree_features(rows: list[dict[str, Any]]) -> tuple[list[str], np.ndarray]:
    """The experiment parameters of session rows as a feature matrix (the paper's Table 2).

    Columns, kept only where they vary among ``rows``: the approximator's
    meta-parameters (``D`` for the number of bases, ``w_gen``, ``init_D``,
    ``gamma``, ``lambda``), one 0/1 column per parameter block (the boolean
    selectors), ``log10 Sigma0`` and, if the rows mix them, ``eq 24
    (filtered)``: 1 for the filtered eq 24, 0 for the decay.

    Returns
    -------
    names : list of str
    X : ndarray of shape (len(rows), len(names))
    """
    short = {"n_basis": "D", "n_components": "D", "n_features": "D", "regularization": "lambda"}
    cols: dict[str, list[float]] = {}
    fa_keys = sorted({k for r in rows for k in r["fa"]})
    for k in fa_keys:
        cols[short.get(k, k)] = [float(r["fa"].get(k, np.nan)) for r in rows]
    for b in _BLOCKS:
        cols[b] = [float(b in r["selector"].split("+")) for r in rows]
    cols["log10 Sigma0"] = [float(np.log10(r["sigma0"])) for r in rows]
    cols["eq 24 (filtered)"] = [float(r.get("covar_update") == "pibb") for r in rows]
    names = [k for k, v in cols.items() if len(set(v)) > 1]
    X = np.array([cols[k] for k in names], dtype=float).T.reshape(len(rows), len(names))
    return names, X


def decision_trees(data: PIBBData, max_depth: int = 4) -> dict[str, dict[str, Any]]:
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
    dict of str to dict
        ``{"tree": DecisionTreeClassifier, "features": names, "X", "y", "text":
        the rules as text}`` per approximator with at least one session in
        each class.
    """
    from sklearn.tree import DecisionTreeClassifier, export_text   # optional: C4.5 stand-in

    top = {k: {id(r) for r in v} for k, v in top_sessions(data).items()}
    by: dict[str, list[dict]] = {}
    for r in data.rows:
        by.setdefault(r["approximator"], []).append(r)
    out = {}
    for name, rows in by.items():
        y = np.array([id(r) in top[name] for r in rows], dtype=int)
        if y.min() == y.max():
            continue
        names, X = tree_features(rows)
        tree = DecisionTreeClassifier(criterion="entropy", max_depth=max_depth,
                                      random_state=0).fit(X, y)
        out[name] = {"tree": tree, "features": names, "X": X, "y": y,
                     "text": export_text(tree, feature_names=names, decimals=3)}
    return out


def tree_splits(entry: dict[str, Any]) -> list[dict[str, Any]]:
    """The decision nodes of a tree of :func:`decision_trees`, in preorder.

    Each node: ``depth``, ``feature``, ``threshold`` (the test is
    ``feature <= threshold``, true to the left), ``n`` (sessions reaching
    it) and ``good_left`` / ``good_right``: the fraction of best-10 %
    sessions on either side.
    """
    t = entry["tree"].tree_
    names = entry["features"]

    def good(node: int) -> float:
        v = t.value[node][0]
        return float(v[1] / v.sum())

    out = []

    def walk(node: int, depth: int) -> None:
        left, right = t.children_left[node], t.children_right[node]
        if left == right:
            return
        out.append({"depth": depth, "feature": names[t.feature[node]],
                    "threshold": float(t.threshold[node]), "n": int(t.n_node_samples[node]),
                    "good_left": good(left), "good_right": good(right)})
        walk(left, depth + 1)
        walk(right, depth + 1)

    walk(0, 0)
    return out


def _trees_or_none(data: PIBBData) -> dict[str, dict[str, Any]] | None:
    try:
        return decision_trees(data)
    except ImportError:
        warnings.warn("the decision trees (Fig. 6) need scikit-learn: pip install lfdtext[book]",
                      RuntimeWarning, stacklevel=3)
        return None


def _tree_table(trees: dict[str, dict[str, Any]]) -> Table:
    rows = []
    for name, entry in trees.items():
        for sp in tree_splits(entry):
            rows.append([name, sp["depth"], f"{sp['feature']} <= {sp['threshold']:.3g}", sp["n"],
                         sp["good_left"], sp["good_right"]])
    return Table(["approximator", "depth", "test (true: left)", "sessions",
                  "best 10 % if true", "best 10 % if false"], rows,
                 caption="The decision nodes of the entropy trees (scikit-learn's CART standing "
                         "in for C4.5), depth at most 4: the share of best-10 % sessions on "
                         "either side of each test")


def tables(data: PIBBData) -> dict[str, Table]:
    """Tables ``reference``, ``optima``, ``collapse``, ``grid``, ``best``, ``by_size`` and ``trees``.

    ``trees`` (the decision nodes of :func:`decision_trees`) only with
    scikit-learn installed.
    """
    cfg = data.settings
    ref_rows = []
    for c in ("decay", "fixed"):
        med = np.median(data.reference[c], axis=0)
        ref_rows.append([c, float(med[0]), float(med[1]), REFERENCE_MEDIANS[c]])
    optima_rows = [[o["approximator"], o["n_basis"], o["selector"], o["per-step"], o["literal"]]
                   for o in data.optima]
    col_rows = []
    for (covar, s0), d in data.collapse.items():
        col_rows.append([covar, s0, float(np.median(d["exploration"][:, 0])),
                         float(np.median(d["exploration"][:, -1])),
                         float(np.median(d["costs"][:, 0])), float(np.median(d["costs"][:, -1]))])
    grid_rows = [[s["approximator"], s["fa"], s["selector"], s["covar"], s["sigma0"], s["initial"],
                  s["mean"], s["std"], s["optimum"]] for s in summary(data)]
    best = best_settings(data)
    best_rows = []
    for name in ("LWR", "LWPR", "GMR", "IRFRLS", "RBFN"):
        pub = PUBLISHED_BEST.get(name, "no row")
        if name in best:
            b = best[name]
            best_rows.append([name, b["fa"], b["selector"], b["covar"], b["sigma0"], b["mean"],
                              b["best"], b["optimum"], pub])
        else:
            best_rows.append([name, "not run", "", "", "", "", "", "", pub])
    cc = cfg["collapse"]
    size_rows = best_by_size(data)
    covars = list(dict.fromkeys(c for e in size_rows for c in e["best"]))
    extra = {"by_size": Table(
        ["approximator", "D", *covars, "exact optimum"],
        [[e["approximator"], e["D"], *(e["best"].get(c, float("nan")) for c in covars),
          e["optimum"]] for e in size_rows],
        caption="Best mean final cost per number of bases and covariance update (over the "
                "selectors and Sigma0), beside the lowest exact optimum of that size")}
    trees = _trees_or_none(data)
    if trees:
        extra["trees"] = _tree_table(trees)
    return {**extra,
        "reference": Table(
            ["exploration", "lfdtext after 39 updates", "lfdtext after 40 updates",
             "dmpbbo (measured)"], ref_rows,
            caption=f"The reference implementation's 2-D via-point demo: median cost of the "
                    f"mean over {cfg['reference_seeds']} seeds"),
        "optima": Table(
            ["approximator", "D", "selector", "optimum (per-step)", "optimum (literal)"],
            optima_rows,
            caption="Exact optimum of the via-point cost over each parameterisation"),
        "collapse": Table(
            ["covariance update", "Sigma0", "exploration at start", "exploration at end",
             "cost at start", "cost at end"], col_rows,
            caption=f"Eq 24 as printed, a decay of {cfg['decay']} per update and eq 24 filtered "
                    f"with a learning rate of {cfg['learning_rate']}: LWR, "
                    f"D = {cc['n_basis']}, {cc['selector']}, {cc['n_updates']} updates, "
                    f"medians of {cc['n_seeds']} seeds"),
        "grid": Table(
            ["approximator", "meta-parameters", "selector", "covariance update", "Sigma0",
             "initial cost", "mean final cost", "std", "exact optimum"], grid_rows,
            caption=f"Final cost of the mean after {cfg['n_updates']} updates, averaged over "
                    f"{cfg['repeats']} sessions"),
        "best": Table(
            ["approximator", "meta-parameters", "selector", "covariance update", "Sigma0",
             "mean final cost", "best session", "exact optimum", "paper (Table 3)"], best_rows,
            caption="Best setting per approximator beside the paper's Table 3"),
    }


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


def _ellipse(ax, mean, cov, **kw) -> None:
    a = np.linspace(0, 2 * np.pi, 80)
    lam, V = np.linalg.eigh(cov)
    pts = mean[:, None] + 2.0 * (V * np.sqrt(np.clip(lam, 0, None))) @ np.stack(
        [np.cos(a), np.sin(a)])
    ax.plot(pts[0], pts[1], **kw)


def plot_pibb_2d(data: PIBBData):
    """One update (samples, weights, distribution before and after) and the iterations."""
    plt = pyplot()

    h = data.pibb_2d
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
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
    ax.set(aspect="equal", xlim=(-2, 7), ylim=(-2, 7), title="one update (2-sigma ellipses)",
           xlabel=r"$\theta_1$", ylabel=r"$\theta_2$")
    ax.legend(loc="upper left")
    ax = axes[1]
    for u in range(0, h.n_updates + 1, 3):
        _ellipse(ax, h.means[u], h.covariances[u], color=plt.cm.plasma(u / h.n_updates), lw=1)
    ax.plot(h.means[:, 0], h.means[:, 1], "k.-", lw=0.8, ms=3)
    ax.plot(0, 0, "k*", ms=12)
    ax.set(aspect="equal", xlim=(-2, 7), ylim=(-2, 7), xlabel=r"$\theta_1$",
           title=f"{h.n_updates} updates (every third shown)")
    return fig


def plot_viapoint(data: PIBBData):
    """The demonstration's rollout and the optimal trajectory, with the via point."""
    plt = pyplot()

    task = ViapointTask()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    ax = axes[0]
    ax.plot(*data.demo.T, "C0-", label="demonstration (DMP rollout)")
    ax.plot(*data.optimal.T, "C3-", label="optimal (exact)")
    ax.plot(*task.viapoint, "kx", ms=10, mew=2, label="via point")
    ax.plot(*task.start, "ko", mfc="none")
    ax.plot(*task.goal, "ko")
    ax.set(aspect="equal", xlabel="$x_1$", ylabel="$x_2$", title="the via-point task")
    ax.legend(fontsize=8)
    ax = axes[1]
    for d in range(2):
        ax.plot(data.t, data.demo[:, d], f"C{d}--", label=f"$x_{d + 1}$ demonstration")
        ax.plot(data.t, data.optimal[:, d], f"C{d}-", label=f"$x_{d + 1}$ optimal")
    ax.axvline(task.tau, color="0.5", lw=0.8)
    ax.set(xlabel="t (s)", title="against time")
    ax.legend(fontsize=8)
    return fig


def plot_collapse(data: PIBBData):
    """Exploration and cost of the mean per update, eq 24 against a decay."""
    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
    for i, ((covar, s0), d) in enumerate(data.collapse.items()):
        kw = dict(color=f"C{i}", label=f"{covar}, $\\Sigma_0$ = {s0:g}")
        axes[0].semilogy(np.median(d["exploration"], axis=0), **kw)
        axes[1].semilogy(np.median(d["costs"], axis=0), **kw)
    axes[0].set(xlabel="update", ylabel=r"exploration $\sqrt{\mathrm{tr}\,\Sigma / P}$")
    axes[1].set(xlabel="update", ylabel="cost of the mean")
    axes[1].legend(fontsize=8)
    return fig


def plot_learning_curves(data: PIBBData):
    """Mean and standard deviation of the best sessions' learning curves (log scale)."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for i, (name, rs) in enumerate(top_sessions(data).items()):
        C = np.array([r["curve"] for r in rs])
        m, s = C.mean(0), C.std(0)
        u = np.arange(C.shape[1])
        ax.plot(u, m, color=f"C{i}", label=f"{name} ({len(rs)} sessions)")
        ax.fill_between(u, np.clip(m - s, 1e-3, None), m + s, color=f"C{i}", alpha=0.2)
    ax.set(yscale="log", xlabel="update", ylabel="cost of the mean",
           title=f"best {100 * data.settings['top_fraction']:.0f} % of the sessions")
    ax.legend()
    return fig


def plot_sensitivity(data: PIBBData):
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


def plot_decision_trees(data: PIBBData, trees: dict[str, dict[str, Any]] | None = None):
    """The entropy trees of :func:`decision_trees`, one panel per approximator (Fig. 6's twin)."""
    from sklearn.tree import plot_tree   # optional: C4.5 stand-in

    plt = pyplot()
    trees = decision_trees(data) if trees is None else trees
    n = max(1, len(trees))
    fig, axes = plt.subplots(n, 1, figsize=(13, 5.5 * n), constrained_layout=True, squeeze=False)
    for ax, (name, entry) in zip(axes[:, 0], trees.items()):
        plot_tree(entry["tree"], feature_names=entry["features"],
                  class_names=["rest", "best 10 %"], filled=True, impurity=False,
                  proportion=False, rounded=True, fontsize=7, ax=ax)
        ax.set_title(f"{name}: {len(entry['y'])} sessions, {int(entry['y'].sum())} in the best 10 %")
    return fig
