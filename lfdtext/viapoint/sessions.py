"""One learning session of the paper's grid: imitation, then PIᴮᴮ on the via-point task.

A session is a pure function of its settings and a seed, so that
:func:`lfdtext.sweep.run_grid` can run the grid on any number of workers with
identical results.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from lfdtext import approximators
from lfdtext.pibb import PIBB, optimize_lockstep
from lfdtext.viapoint.task import _LINEAR_BLOCKS, ViapointTask

__all__ = ["make_approximator", "pibb_session", "pibb_sessions"]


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
    return pibb_sessions(params, (seed,))[0]


def draws(name: str) -> bool:
    """Whether the approximator ``name`` draws at fit time (its model depends on the seed)."""
    model = make_approximator(name, {})
    inner = getattr(model, "estimator", model)      # LWPR: one model per output
    return "random_state" in inner.get_params()


def pibb_sessions(params: dict[str, Any], seeds: Sequence[int],
                  sigma0s: Sequence[float] | None = None) -> list[dict[str, Any]]:
    """:func:`pibb_session` for several seeds at once, side by side.

    The searches run in lock-step (:func:`lfdtext.pibb.optimize_lockstep`):
    the rollouts of every seed's samples are computed in one batch per
    update. Each seed gives the session :func:`pibb_session` gives for it, up
    to the rounding of the batched matrix products (relative differences of
    order 1e-13 in the final costs); with one seed, the same numbers.

    Parameters
    ----------
    params : dict
        As for :func:`pibb_session`.
    seeds : sequence of int
        One session per seed, ``len(seeds) >= 1``.
    sigma0s : sequence of float, optional
        One initial exploration per seed, in place of ``params["sigma0"]``.

    Returns
    -------
    list of dict
        One result of :func:`pibb_session` per seed, in order.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must hold at least one seed")
    s0 = [float(params["sigma0"])] * len(seeds) if sigma0s is None else [float(v) for v in sigma0s]
    if len(s0) != len(seeds):
        raise ValueError(f"sigma0s must hold one value per seed ({len(seeds)}), got {len(s0)}")
    task = ViapointTask(params.get("convention", "per-step"))
    x, F = task.forcing_targets()
    fa_settings = dict(params.get("fa", {}))
    selector = tuple(params["selector"].split("+"))
    if not draws(params["approximator"]):       # one model for every seed
        model = make_approximator(params["approximator"], fa_settings).fit(x, F)
        return _lockstep(params, task, [model], selector, seeds, s0)
    models = [make_approximator(params["approximator"], fa_settings, seed).fit(x, F)
              for seed in seeds]
    # models of different sizes (LWPR's receptive fields) run in groups of one size
    sizes = [m.parameter_vector_size(selector) for m in models]
    out: dict[int, dict[str, Any]] = {}
    for P in dict.fromkeys(sizes):
        idx = [i for i, n in enumerate(sizes) if n == P]
        rows = _lockstep(params, task, [models[i] for i in idx], selector,
                         [seeds[i] for i in idx], [s0[i] for i in idx])
        out.update(zip(idx, rows))
    return [out[i] for i in range(len(seeds))]


def _lockstep(params: dict[str, Any], task: ViapointTask, models: list[Any],
              selector: tuple[str, ...], seeds: list[int], sigma0s: list[float]
              ) -> list[dict[str, Any]]:
    """The searches of ``seeds`` side by side: one model for all, or one per seed."""
    shared = len(models) == 1
    cost = _batch_cost(task, models, selector)
    searches = [PIBB(n_samples=params.get("n_samples", 15),
                     eliteness=params.get("eliteness", 10.0),
                     covar_update=params.get("covar_update", "pibb"), decay=params.get("decay"),
                     learning_rate=params.get("learning_rate"),
                     random_state=np.random.default_rng([seed, 1])) for seed in seeds]
    theta0 = np.array([m.parameter_vector(selector) for m in models])
    hists = optimize_lockstep(searches, cost, theta0[0] if shared else theta0,
                              sigma0s[0], int(params["n_updates"]), sigma0s=sigma0s)
    return [{"initial_cost": float(h.mean_costs[0]), "final_cost": h.final_cost,
             "curve": h.mean_costs} for h in hists]


def _batch_cost(task: ViapointTask, models: list[Any], selector: tuple[str, ...]
                ) -> Callable[[np.ndarray], np.ndarray]:
    """The cost of thetas (R, n, P): one model for every run, or one model per run.

    With a linear selector (offsets and/or slopes) the rollouts go through
    the precomputed affine map of the trajectory (:meth:`ViapointTask.affine_rollout`),
    otherwise through the approximator's ``predict_batch``.
    """
    if set(selector) <= _LINEAR_BLOCKS:
        # offsets and slopes enter the forcing term linearly: precompute the affine rollout
        lins = [task.approximator_rollout(m, selector) for m in models]

        def rollouts(thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            if len(lins) == 1:
                return lins[0](thetas.reshape(-1, thetas.shape[-1]))
            parts = [lin(th) for lin, th in zip(lins, thetas)]
            return (np.concatenate([p[0] for p in parts]),
                    np.concatenate([p[1] for p in parts]))
    else:
        def rollouts(thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            if len(models) == 1:
                Fs = models[0].predict_batch(task.phase, thetas.reshape(-1, thetas.shape[-1]),
                                             selector)
            else:
                Fs = np.concatenate([m.predict_batch(task.phase, th, selector)
                                     for m, th in zip(models, thetas)])
            return task.rollout_forcing(Fs)

    def cost(thetas: np.ndarray) -> np.ndarray:
        return task.cost(*rollouts(thetas)).reshape(thetas.shape[:2])

    return cost
