"""The paper's grid of learning sessions (its Table 2) and a session with its exact optimum.

:func:`layout_grid` crosses each approximator's meta-parameters with its
parameter selectors, the covariance updates, the initial explorations and
the repeats; :data:`TABLE2` holds the paper's axes (Munzer, Stulp & Sigaud,
Sec. 5, Table 2). :func:`session_with_optimum` runs one point
(:func:`lfdtext.viapoint.pibb_session`) and adds the exact optimum of its
parameterisation. Both are shared by the PIᴮᴮ chapter and its benchmark.
"""
from __future__ import annotations

import itertools
from typing import Any, Mapping, Sequence

from lfdtext.viapoint.sessions import make_approximator, pibb_session
from lfdtext.viapoint.task import ViapointTask

__all__ = ["subsets", "TABLE2", "PAPER_SIGMA0", "layout_grid", "session_with_optimum"]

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
    out = dict(pibb_session(params, seed))
    optimum = float("nan")
    if set(params["selector"].split("+")) <= _LINEAR:
        task = ViapointTask(params.get("convention", "per-step"))
        model = make_approximator(params["approximator"], dict(params.get("fa", {})), seed)
        model.fit(*task.forcing_targets())
        rollout = task.approximator_rollout(model, tuple(params["selector"].split("+")))
        try:
            optimum = task.exact_optimum(rollout).cost
        except ValueError:
            # a parameter that moves neither the accelerations nor the final positions
            # (random features of iRFRLS can): the closed form needs a definite quadratic
            optimum = float("nan")
    out["optimum"] = float(optimum)
    return out
