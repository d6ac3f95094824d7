"""One learning session of the paper's grid: imitation, then PIᴮᴮ on the via-point task.

A session is a pure function of its settings and a seed, so that
:func:`lfdtext.sweep.run_grid` can run the grid on any number of workers with
identical results.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from lfdtext import approximators
from lfdtext.pibb import PIBB
from lfdtext.viapoint.task import _LINEAR_BLOCKS, ViapointTask

__all__ = ["make_approximator", "pibb_session"]


def make_approximator(name: str, settings: dict[str, Any], seed: int | None = None
                      ) -> approximators.MixtureOfLinearModels | approximators.PerOutput:
    """The forcing-term approximator of one grid point, by the paper's name.

    Parameters
    ----------
    name : {"LWR", "RBFN", "LWPR", "GMR", "IRFRLS"}
    settings : dict
        Constructor settings of that approximator (e.g. ``{"n_basis": 5}``).
    seed : int, optional
        Seeds approximators that draw (iRFRLS's frequencies).

    Returns
    -------
    estimator
        A model of :mod:`lfdtext.approximators`. LWPR learns one output, so
        for the two dimensions of the task it is wrapped in
        :class:`lfdtext.approximators.PerOutput` (one LWPR per dimension, as
        the paper and its reference code use one approximator per DMP
        dimension).
    """
    classes = {"LWR": approximators.LWR, "RBFN": approximators.RBFN,
               "LWPR": approximators.LWPR, "GMR": approximators.GMRApproximator,
               "IRFRLS": approximators.IRFRLS}
    if name not in classes:
        raise ValueError(f"approximator must be one of {sorted(classes)}, got {name!r}")
    model = classes[name](**settings)
    if seed is not None and "random_state" in model.get_params():
        model.set_params(random_state=int(seed))
    if name == "LWPR":
        return approximators.PerOutput(model)
    return model


def pibb_session(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """Imitation then PIᴮᴮ optimisation on the via-point task: one grid point of [1]_, Table 2.

    Parameters
    ----------
    params : dict
        ``approximator`` (``"LWR"``, ``"RBFN"``, ``"LWPR"``, ``"GMR"``,
        ``"IRFRLS"``), ``fa`` (dict of its settings, e.g. ``{"n_basis": 5}``),
        ``selector`` (blocks joined by ``"+"``, e.g. ``"offsets+slopes"``),
        ``sigma0`` (initial covariance ``Sigma^init = sigma0 * I``),
        ``n_updates``; optional ``n_samples`` (15), ``eliteness`` (10),
        ``covar_update`` (``"pibb"``: eq 24 filtered, as :class:`~lfdtext.pibb.PIBB`'s
        default), ``decay``, ``learning_rate`` (PIBB's default 0.1 when absent),
        ``convention`` (``"per-step"``). Other keys (``"repeat"``) only tell sessions apart.
    seed : int
        Seeds the approximator (where it draws) and the search.

    With a linear selector (offsets and/or slopes) the rollouts go through
    the precomputed affine map of the trajectory (:meth:`ViapointTask.affine_rollout`),
    otherwise through the approximator's ``predict_batch``.

    Returns
    -------
    dict
        ``initial_cost`` (the imitation), ``final_cost`` (the final mean) and
        ``curve`` (the cost of the mean before each update and after the last).

    References
    ----------
    .. [1] T. Munzer, F. Stulp and O. Sigaud, "Non-linear regression
       algorithms for motor skill acquisition: a comparison".
    """
    task = ViapointTask(params.get("convention", "per-step"))
    fa_settings = dict(params.get("fa", {}))
    model = make_approximator(params["approximator"], fa_settings, seed)
    x, F = task.forcing_targets()
    model.fit(x, F)
    selector = tuple(params["selector"].split("+"))
    theta0 = model.parameter_vector(selector)

    def forcing(thetas: np.ndarray) -> np.ndarray:
        return model.predict_batch(task.phase, thetas, selector)

    if set(selector) <= _LINEAR_BLOCKS:
        # offsets and slopes enter the forcing term linearly: precompute the affine rollout
        lin = task.approximator_rollout(model, selector)

        def cost(thetas: np.ndarray) -> np.ndarray:
            return task.cost(*lin(thetas))
    else:
        def cost(thetas: np.ndarray) -> np.ndarray:
            return task.cost(*task.rollout_forcing(forcing(thetas)))

    search = PIBB(n_samples=params.get("n_samples", 15), eliteness=params.get("eliteness", 10.0),
                  covar_update=params.get("covar_update", "pibb"), decay=params.get("decay"),
                  learning_rate=params.get("learning_rate"),
                  random_state=np.random.default_rng([int(seed), 1]))
    hist = search.optimize(cost, theta0, float(params["sigma0"]), int(params["n_updates"]))
    return {"initial_cost": float(hist.mean_costs[0]), "final_cost": hist.final_cost,
            "curve": hist.mean_costs}
