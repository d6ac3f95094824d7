"""The paper's grid of learning sessions (its Table 2) and a session with its exact optimum.

:func:`layout_grid` crosses each approximator's meta-parameters with its
parameter selectors, the covariance updates, the initial explorations and
the repeats; :data:`TABLE2` holds the paper's axes (Munzer, Stulp & Sigaud,
Sec. 5, Table 2). :func:`session_with_optimum` runs one point
(:func:`lfdtext.viapoint.pibb_session`) and adds the exact optimum of its
parameterisation. Both are shared by the PIᴮᴮ chapter and its benchmark.
"""
from __future__ import annotations

import functools
import itertools
import json
from typing import Any, Mapping, Sequence

from lfdtext.viapoint.sessions import draws, make_approximator, pibb_sessions
from lfdtext.viapoint.task import ViapointTask

__all__ = ["subsets", "TABLE2", "PAPER_SIGMA0", "TABLE3", "layout_grid", "session_with_optimum",
           "sessions_with_optimum"]

_LINEAR = {"offsets", "slopes"}

#: The initial explorations of the paper's Table 2.
PAPER_SIGMA0 = (1e-2, 1e-3, 1e-4)


def subsets(blocks: tuple[str, ...]) -> tuple[str, ...]:
    """Every non-empty subset of ``blocks``, joined by "+" (the paper's boolean selectors)."""
    return tuple("+".join(c) for r in range(1, len(blocks) + 1)
                 for c in itertools.combinations(blocks, r))


#: The paper's Table 2: per approximator, (meta-parameter axes, parameter selectors); RBFN,
#: which the paper introduces but does not list, with its own blocks. LWPR last: its
#: sessions need two LWPR models, one per output.
TABLE2: dict[str, tuple[dict[str, tuple[float, ...]], tuple[str, ...]]] = {
    "LWR": ({"n_basis": tuple(range(1, 24))},
            subsets(("offsets", "slopes", "positions", "shapes"))),
    "GMR": ({"n_components": tuple(range(1, 16))},
            subsets(("offsets", "slopes", "positions", "shapes", "priors"))),
    "IRFRLS": ({"n_features": (10, 15, 20), "gamma": (2.0, 5.0, 10.0),
                "regularization": (0.01, 0.05, 0.10)},
               subsets(("offsets", "positions", "shapes"))),
    "RBFN": ({"n_basis": tuple(range(1, 24))}, subsets(("offsets", "positions", "shapes"))),
    "LWPR": ({"w_gen": (0.2, 0.5, 0.75), "init_D": (200.0, 500.0, 1000.0, 1200.0)},
             subsets(("offsets", "slopes", "positions", "shapes"))),
}


#: The paper's Table 3: per approximator, its single best setting of the grid (meta-parameters,
#: the blocks optimised, Sigma^init) and its final cost. Source: Munzer, Stulp & Sigaud,
#: Table 3 ("Values of experiment parameters with the best performance for each
#: algorithm"); the paper's own runs, not re-measurable offline (no code or data published
#: with it).
TABLE3: dict[str, tuple[dict[str, float], str, float, float]] = {
    "LWR": ({"n_basis": 22}, "offsets+positions", 1e-2, 0.0416),
    "LWPR": ({"w_gen": 0.2, "init_D": 1200.0}, "slopes+shapes", 1e-3, 0.0460),
    "GMR": ({"n_components": 13}, "offsets+slopes+priors", 1e-4, 0.0413),
    "IRFRLS": ({"n_features": 15, "gamma": 10.0, "regularization": 0.01}, "positions", 1e-3,
               0.0448),
}


def layout_grid(approximators: Mapping[str, tuple[Mapping[str, Sequence[float]],
                                                  Sequence[str]]],
                sigma0: Sequence[float], repeats: int, n_updates: int,
                covariance: Sequence[str], decay: float, learning_rate: float
                ) -> list[dict[str, Any]]:
    """The grid points, one dict per session (the arguments of :func:`session_with_optimum`).

    Each point holds ``approximator``, ``fa`` (its settings), ``selector``,
    ``sigma0``, ``n_updates``, ``covar_update`` (one of ``covariance``:
    ``"decay"`` with ``decay``, or ``"pibb"``, eq 24 filtered with
    ``learning_rate``; the other key is None) and ``repeat``.
    """
    points = []
    for name, (axes, selectors) in approximators.items():
        keys = list(axes)
        for values in itertools.product(*(axes[k] for k in keys)):
            fa = dict(zip(keys, values))
            for selector, covar, s0, r in itertools.product(selectors, covariance, sigma0,
                                                            range(repeats)):
                points.append(dict(
                    approximator=name, fa=fa, selector=selector, sigma0=float(s0),
                    n_updates=n_updates, covar_update=covar,
                    decay=decay if covar == "decay" else None,
                    learning_rate=learning_rate if covar == "pibb" else None, repeat=r))
    return points


def session_with_optimum(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """One learning session (:func:`lfdtext.viapoint.pibb_session`) and its exact optimum.

    Returns the session's ``initial_cost``, ``final_cost`` and ``curve``,
    plus ``optimum``: the exact minimum of the cost over the session's own
    parameterisation (the approximator fitted as in the session) when the
    selected blocks are linear (offsets, slopes) and the cost's quadratic part
    is definite in them, else NaN.
    """
    return sessions_with_optimum(params, (seed,))[0]


def sessions_with_optimum(params: dict[str, Any], seeds: Sequence[int],
                          sigma0s: Sequence[float] | None = None) -> list[dict[str, Any]]:
    """:func:`session_with_optimum` for several seeds, run side by side.

    The searches run in lock-step (:func:`lfdtext.viapoint.sessions.pibb_sessions`),
    one result per seed (``sigma0s``: one initial exploration per seed in
    place of ``params["sigma0"]``); with one seed, the numbers of
    :func:`session_with_optimum`.
    """
    out = [dict(r) for r in pibb_sessions(params, seeds, sigma0s)]
    linear = set(params["selector"].split("+")) <= _LINEAR
    for seed, r in zip(seeds, out):
        key = _optimum_key(params, int(seed))
        r["optimum"] = _exact_optimum(*key) if linear else float("nan")
    return out


def _optimum_key(params: Mapping[str, Any], seed: int) -> tuple[str, str, str, str, int]:
    """What the exact optimum of a session depends on (the seed only if the model draws)."""
    fa = json.dumps(dict(params.get("fa", {})), sort_keys=True)
    name = str(params["approximator"])
    return (name, fa, str(params["selector"]), str(params.get("convention", "per-step")),
            seed if draws(name) else 0)


@functools.lru_cache(maxsize=256)
def _exact_optimum(name: str, fa: str, selector: str, convention: str, seed: int) -> float:
    """The exact optimum of one linear parameterisation (memoised: sessions share it)."""
    task = ViapointTask(convention)
    model = make_approximator(name, json.loads(fa), seed)
    model.fit(*task.forcing_targets())
    rollout = task.approximator_rollout(model, tuple(selector.split("+")))
    try:
        return float(task.exact_optimum(rollout).cost)
    except ValueError:
        # a parameter that moves neither the accelerations nor the final positions
        # (random features of iRFRLS can): the closed form needs a definite quadratic
        return float("nan")
