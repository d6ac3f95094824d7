"""QGMR against GMR and local GPs on trajectory reproduction (twin of Sec. V of
Chatzis et al., 2012).

The paper's NAO recordings are not public. Their twins here:

``figure8``
    a KUKA iiwa drawing lazy figure-8s on the book's writing pad, in joint
    space through inverse kinematics, with a little variability between
    demonstrations (size, slow timing changes, small tremor);
``figure8-human``
    the multi-shot figure-8s again, varied between demonstrations as much
    as human repeats are (size, placement, slant and timing);
``letter``
    the real 2-D handwriting of the letter G (pen positions).

Protocol, as in the paper: predictor = positions, response = velocities;
one-shot = one demonstration (three consecutive figure-8s at 10 Hz),
multi-shot = four demonstrations (at 20 Hz for the figure-8), three for
training and one for testing, aligned by DTW and low-pass filtered;
reproduction = Euler integration of the predicted velocity from the first
point plus uniform noise; error = MSE over the whole trajectory after DTW
alignment with the test demonstration (the paper's protocol for multi-shot;
for one-shot a choice of this book); ``n_seeds`` (one-shot) and
``n_seeds_multi`` (multi-shot) common random initialisations per model size
``Q``; Student t-tests at the best ``Q``. Beside every MSE: the trivial baseline of holding the start
point, the median, the number of diverged reproductions and a check for
degenerate (collapsed) fits.
"""
from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from scipy import stats

from lfdtext.align import dtw_align, lowpass
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._qgmr_demonstrations import (VARIABILITY, _velocities,
                                                      figure8_demonstrations,
                                                      letter_demonstrations)
from lfdtext.experiments._sessions import model_bytes, model_from_bytes
from lfdtext.gmr import GMR
from lfdtext.gp import LGPR
from lfdtext.quantum import QGMR, responsibilities
from lfdtext.robot import iiwa
from lfdtext.sweep import run_grid

__all__ = ["run", "compute", "tables", "grid", "session", "QGMRExperimentsData", "Task",
           "TaskEvaluation", "WeightDeparture", "figure8_demonstrations", "letter_demonstrations", "rollout",
           "hold_start_mse", "is_collapsed", "mse_stats", "best_q", "student_t_pvalue",
           "distance_from_data", "arm_reach", "median_seed", "end_effector_error",
           "FIGURE8_KEYS", "SETTINGS", "PUBLISHED_MSE", "PUBLISHED_TABLE2", "PUBLISHED_P",
           "PUBLISHED_EE", "KINDS", "VARIABILITY", "NAO_REACH_CM", "LGPR_PARAMS"]

GAMMA = 2.0
NOISE_SWEEP = (0.0, 0.005, 0.01, 0.05, 0.2)   # amplitudes a of the start noise U(0, a), rad (or pad units)
# n_seeds: initialisations per Q one-shot (the paper: 20); n_seeds_multi: multi-shot (the paper: 100)
SETTINGS = {
    "default": {"Q": [10, 20], "Q_multi": [10, 20], "n_seeds": 4, "n_seeds_multi": 4, "noise": 0.01},
    "full": {"Q": [2, 4, 6, 8, 10, 12, 14, 16, 18, 20], "Q_multi": [4, 8, 12, 16, 20],
             "n_seeds": 20, "n_seeds_multi": 100, "noise": 0.01},
}
#: The local GP baseline's settings (the defaults of :class:`lfdtext.gp.LGPR`, fixed beforehand).
LGPR_PARAMS = {"w_gen": 0.5, "n_nearest": 4, "random_state": 0}
#: Shoulder-to-hand length of the NAO arm (m): upper arm 105 mm, lower arm 55.95 mm and hand
#: offset 57.75 mm in the NAO H25 documentation, in cm.
NAO_REACH_CM = 21.87
# Table II of the paper, lazy figure 8 row: mean MSE (std) of the best Q, rad^2.
PUBLISHED_MSE = {
    "one-shot": {"GMR": (3.7e-4, 6.1e-5), "LGPR": (2.4e-4, None), "QGMR": (6.9e-5, 3.4e-5)},
    "multi-shot": {"GMR": (0.0064, 9.8e-4), "LGPR": (0.005985, None), "QGMR": (0.0036, 1.3e-4)},
}
#: Table II of the paper, all three tasks: best mean MSE of GMR and QGMR.
PUBLISHED_TABLE2 = {
    ("Blocking", "one-shot"): (3.8e-4, 1.1e-5), ("Ph. education", "one-shot"): (0.0017, 9.5e-5),
    ("Lazy figure 8", "one-shot"): (3.7e-4, 6.9e-5), ("Blocking", "multi-shot"): (0.0215, 0.0205),
    ("Ph. education", "multi-shot"): (0.0927, 0.0075), ("Lazy figure 8", "multi-shot"): (0.0064, 0.0036),
}
PUBLISHED_P = {"one-shot": 1.9e-53, "multi-shot": 1.8e-42}          # Table IV
PUBLISHED_EE = {"one-shot": {"GMR": (3.5e-4, 0.0206), "QGMR": (6e-5, 0.0032)},   # Table III
                "multi-shot": {"GMR": (0.0059, 0.2925), "QGMR": (0.0035, 0.0571)}}


# ---------------------------------------------------------------- reproduction
def rollout(predict_one: Callable[[np.ndarray], np.ndarray], q0: np.ndarray, n_steps: int,
            dt: float, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, bool]:
    """Euler integration ``q <- q + dt f(q)``; stops when ``q`` leaves ``[low, high]``.

    Returns the (n_steps, D) path (NaN after a divergence) and whether it diverged.
    """
    path = np.full((n_steps, q0.size), np.nan)
    q = q0.astype(float).copy()
    for i in range(n_steps):
        path[i] = q
        v = predict_one(q)
        q = q + dt * v
        if not (np.all(np.isfinite(q)) and np.all(q >= low) and np.all(q <= high)):
            return path, True
    return path, False


def is_collapsed(model: GMR, X: np.ndarray, V: np.ndarray) -> bool:
    """Degenerate fit: component means (nearly) on one point, or predicted
    velocities along the data far smaller than the data's.

    The spread of the component means over the inputs, per coordinate and
    relative to the data's, averaged over coordinates, below 0.05; or the
    median predicted speed at the data below 0.2 times the median speed ``|V|``.
    """
    mu = model.gmm_.means_[:, model.in_idx_]
    spread = float(np.mean(np.std(mu, axis=0) / np.maximum(np.std(X, axis=0), 1e-12)))
    speed = np.median(np.linalg.norm(model.predict(X), axis=1)) / np.median(np.linalg.norm(V, axis=1))
    return bool(spread < 0.05 or speed < 0.2)


@dataclass
class Task:
    """One reproduction task: training demonstrations and the test one.

    Attributes
    ----------
    name : str
        ``"figure8"``, ``"figure8-human"`` (multi-shot, human-like variability) or ``"letter"``.
    setting : str
        ``"one-shot"`` or ``"multi-shot"``.
    train : list of ndarray (T_i, D)
    test : ndarray (T, D)
    dt : float
        Sampling period (s).
    fk : callable or None
        Model state -> pen positions (figure-8 only).
    full : callable or None
        Model state -> the 7 joint angles (figure-8 only).
    """

    name: str
    setting: str
    train: list
    test: np.ndarray
    dt: float
    fk: Callable[[np.ndarray], np.ndarray] | None
    full: Callable[[np.ndarray], np.ndarray] | None = None


@dataclass
class TaskEvaluation:
    """Every number of one task: arrays indexed ``[Q index, seed]`` per model kind.

    Attributes
    ----------
    task : Task
    Q : list of int
        The model sizes tried.
    hold : float
        MSE of holding the (noisy) start point, mean over seeds (the baseline).
    hold_sweep : list of float
        The same for each start-noise amplitude of :data:`NOISE_SWEEP`.
    mse, mse_time : dict of str to ndarray (n_Q, n_seeds)
        Reproduction MSE after DTW alignment / sample by sample, per kind of
        :data:`KINDS` (``inf`` for a diverged run).
    diverged, collapsed : dict of str to bool ndarray (n_Q, n_seeds)
    sweep : dict of str to ndarray (len(NOISE_SWEEP), n_Q, n_seeds)
        DTW-aligned MSE against the start-noise amplitude.
    monotone : bool ndarray (n_Q, n_seeds)
        QGMM training never decreased its approximate log-likelihood (23).
    paths : dict of (kind, Q, seed) to ndarray (T, D)
        The reproductions (NaN after a divergence); LGPR's under ``("LGPR", 0, 0)``.
    models : dict of (kind, Q) to model
        The seed-0 models.
    lgpr : float
        The LGPR baseline's DTW-aligned MSE (one fit, from the seed-0 start).
    lgpr_model : LGPR
        That fit (:data:`LGPR_PARAMS`).
    X, V : ndarray
        Training positions and velocities.
    ref : ndarray (T, D)
        The test demonstration.
    starts : ndarray (n_seeds, D)
        The noisy start points.
    train : list of ndarray
    """

    task: Task
    Q: list
    hold: float
    hold_sweep: list
    mse: dict
    mse_time: dict
    diverged: dict
    collapsed: dict
    sweep: dict
    monotone: np.ndarray
    paths: dict
    models: dict
    lgpr: float
    lgpr_model: Any
    X: np.ndarray
    V: np.ndarray
    ref: np.ndarray
    starts: np.ndarray
    train: list


@dataclass
class WeightDeparture:
    """How far the quantum weights depart from the classical posterior at the data.

    Attributes
    ----------
    gap : ndarray (N,)
        Log-posterior gap between the best and the second-best component (nats).
    tv : dict of float to ndarray (N,)
        Total-variation distance to the classical posterior, per coupling gamma.
    """

    gap: np.ndarray
    tv: dict


@dataclass
class QGMRExperimentsData:
    """What :func:`compute` returns.

    Attributes
    ----------
    settings : dict
        ``SETTINGS[scale]``.
    evals : dict of (task name, setting) to TaskEvaluation
    phi : dict of (task name, setting) to WeightDeparture
        At the best-Q GMR of each task.
    reach_cm : float
        The iiwa's reach (:func:`arm_reach`), in cm.
    """

    settings: dict
    evals: dict
    phi: dict
    reach_cm: float


#: The model kinds compared: GMR, QGMR trained by (24)-(27), GMR's GMM with quantum weights (33).
KINDS = ("GMR", "QGMR", "QGMR-w")


def _active_joints(demos: list[np.ndarray], arm: Any) -> tuple[list[np.ndarray], Callable, Callable]:
    """Drop joints that never move (the pen's roll about its own axis).

    A joint with exactly zero variance carries no information, and start noise
    put on it could never be corrected by any velocity field (its demonstrated
    velocity is zero everywhere). Returns the reduced demonstrations, the map
    back to full configurations and forward kinematics of reduced states.
    """
    allq = np.vstack(demos)
    active = np.ptp(allq, axis=0) > 1e-9
    fixed = allq[0].copy()

    def full(Q: np.ndarray) -> np.ndarray:
        Q = np.atleast_2d(Q)
        out = np.repeat(fixed[None], Q.shape[0], axis=0)
        out[:, active] = Q
        return out

    def fk(Q: np.ndarray) -> np.ndarray:
        return arm.forward_kinematics(full(Q))[0]

    return [d[:, active] for d in demos], full, fk


def _multi_shot(demos: list[np.ndarray], dt: float, cutoff_hz: float) -> tuple[list, np.ndarray]:
    """DTW-align all demonstrations onto the first, low-pass filter them."""
    aligned = dtw_align(demos[0], demos)
    smooth = [lowpass(a, cutoff_hz, dt) for a in aligned]
    return smooth[:3], smooth[3]


# Multi-shot figure-8 demonstrations: three loops at 20 Hz drawn twice as fast
# as the one-shot one, so that the three training demonstrations hold about the
# 717 points of the paper's Table I (the paper gives counts, not durations).
MULTI_SECONDS_PER_LOOP = 4.0


def _tasks(scale: str) -> list[Task]:
    out = []
    demos, dt, arm, pad = figure8_demonstrations(1, 10.0, random_state=1)
    demos, full, fk = _active_joints(demos, arm)
    out.append(Task("figure8", "one-shot", [demos[0]], demos[0], dt, fk, full))
    for name, variability in (("figure8", "low"), ("figure8-human", "human")):
        demos, dt, arm, pad = figure8_demonstrations(4, 20.0, seconds_per_loop=MULTI_SECONDS_PER_LOOP,
                                                     variability=variability, random_state=2)
        demos, full, fk = _active_joints(demos, arm)
        train, test = _multi_shot(demos, dt, 2.0)
        out.append(Task(name, "multi-shot", train, test, dt, fk, full))
    letters, dtl = letter_demonstrations(4)
    out.append(Task("letter", "one-shot", [letters[0]], letters[0], dtl, None))
    train, test = _multi_shot(letters, dtl, 5.0)
    out.append(Task("letter", "multi-shot", train, test, dtl, None))
    # the human-like set last, so that the start noise of the others does not depend on it
    return out[:2] + out[3:] + out[2:3]


def _mse(path: np.ndarray, ref: np.ndarray) -> float:
    """MSE sample by sample on the common time base (penalises timing drift)."""
    return float(np.mean((path - ref) ** 2))


def _mse_aligned(path: np.ndarray, ref: np.ndarray) -> float:
    """MSE after warping the reproduction onto the reference's time axis by DTW.

    The paper compares reproductions with demonstrations "time-aligned" by DTW,
    so that a reproduction that follows the path slightly faster or slower is
    not charged for the delay. A path that stays put (the hold-start baseline)
    gets exactly its time-indexed MSE; a path that diverged gets ``inf``.
    """
    if not np.all(np.isfinite(path)):
        return float("inf")
    warped = dtw_align(ref, [path])[0]
    return float(np.mean((warped - ref) ** 2))


def hold_start_mse(ref: np.ndarray, starts: np.ndarray) -> float:
    """Mean over ``starts`` of the MSE of holding that start point for the whole of ``ref``."""
    n_steps = ref.shape[0]
    return float(np.mean([_mse(np.repeat(s[None], n_steps, 0), ref) for s in starts]))


@functools.lru_cache(maxsize=2)
def _scale_tasks(scale: str) -> dict[tuple[str, str], Task]:
    """The tasks of :func:`_tasks`, built once per process and scale."""
    return {(t.name, t.setting): t for t in _tasks(scale)}


def _box(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box outside which a reproduction counts as diverged."""
    span = np.maximum(X.max(axis=0) - X.min(axis=0), 10.0 * max(NOISE_SWEEP))
    return X.min(axis=0) - span, X.max(axis=0) + span


def _training_data(task: Task) -> tuple[np.ndarray, np.ndarray]:
    X = np.vstack(task.train)
    V = np.vstack([_velocities(q, task.dt) for q in task.train])
    return X, V


def grid(scale: str = "default") -> list[dict[str, Any]]:
    """The independent runs of a scale, one dict per :func:`session`: (task, Q, seed).

    A point holds the task's ``name`` and ``setting``, the model size ``Q``,
    the seed ``repeat`` (the models' ``random_state``) and ``unit``, the
    seed's draw of ``U(0, 1)`` per dimension that scales to its start noise.
    The draws are made here, task after task from one Generator seeded 0, so
    that every run's start is fixed before any run starts.
    """
    cfg = SETTINGS[check_scale(scale)]
    rng = np.random.default_rng(0)
    points = []
    for (name, setting), task in _scale_tasks(scale).items():
        one = setting == "one-shot"
        Q_list = cfg["Q"] if one else cfg["Q_multi"]
        n_seeds = cfg["n_seeds"] if one else cfg["n_seeds_multi"]
        unit = rng.uniform(0.0, 1.0, size=(n_seeds, task.test.shape[1]))
        for Q in Q_list:
            for seed in range(n_seeds):
                points.append(dict(scale=scale, name=name, setting=setting, Q=int(Q), repeat=seed,
                                   unit=[float(u) for u in unit[seed]], noise=float(cfg["noise"])))
    return points


def session(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """GMR, QGMR and QGMR-w at one (task, Q, seed) of :func:`grid`, reproduced from its start.

    ``seed`` is not used: the models' seed is ``params["repeat"]``. Returns, per
    kind ``k`` of :data:`KINDS`: ``k_mse`` (DTW-aligned), ``k_mse_time``,
    ``k_diverged``, ``k_collapsed``, ``k_sweep`` (the MSE per amplitude of
    :data:`NOISE_SWEEP`), ``k_path``, and for seed 0 ``k_model`` (the model's
    file as bytes, :mod:`lfdtext.experiments._sessions`); and ``monotone``
    (QGMM training never decreased (23)).
    """
    task = _scale_tasks(params["scale"])[(params["name"], params["setting"])]
    X, V = _training_data(task)
    ref = task.test
    n_steps = ref.shape[0]
    low, high = _box(X)
    unit, noise = np.asarray(params["unit"], dtype=float), float(params["noise"])
    Q, s = int(params["Q"]), int(params["repeat"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gmr = GMR(Q, random_state=s, max_iter=200).fit(X, V)
        qgmr = QGMR(Q, gamma=GAMMA, random_state=s, max_iter=200).fit(X, V)
    qgmr_w = QGMR.from_gmm(gmr.gmm_, gmr.in_idx_, gmr.out_idx_, gamma=GAMMA)
    out: dict[str, Any] = {"monotone": bool(qgmr.gmm_.monotone_)}
    for kind, model in zip(KINDS, (gmr, qgmr, qgmr_w)):
        path, div = rollout(model.predict_one, ref[0] + noise * unit, n_steps, task.dt, low, high)
        mse = np.inf if div else _mse_aligned(path, ref)
        sweep = np.empty(len(NOISE_SWEEP))
        for ai, a in enumerate(NOISE_SWEEP):
            if a == noise:                  # the run above
                sweep[ai] = mse
                continue
            p_a, div_a = rollout(model.predict_one, ref[0] + a * unit, n_steps, task.dt, low, high)
            sweep[ai] = np.inf if div_a else _mse_aligned(p_a, ref)
        out[f"{kind}_mse"] = mse
        out[f"{kind}_mse_time"] = np.inf if div else _mse(path, ref)
        out[f"{kind}_diverged"] = bool(div)
        out[f"{kind}_collapsed"] = is_collapsed(model, X, V)
        out[f"{kind}_sweep"] = sweep
        out[f"{kind}_path"] = path
        if s == 0:
            out[f"{kind}_model"] = model_bytes(model)
    return out


_MODEL_CLASS = {"GMR": GMR, "QGMR": QGMR, "QGMR-w": QGMR}


def _evaluate(task: Task, Q_list: list[int], n_seeds: int, noise: float, unit: np.ndarray,
              rows: dict[tuple[int, int], dict[str, Any]]) -> TaskEvaluation:
    """Gather one task's runs (``rows[(Q, seed)]``, from :func:`session`) and fit its LGPR."""
    X, V = _training_data(task)
    ref = task.test
    n_steps = ref.shape[0]
    low, high = _box(X)
    starts = ref[0] + noise * unit
    hold = hold_start_mse(ref, starts)
    hold_sweep = [hold_start_mse(ref, ref[0] + a * unit) for a in NOISE_SWEEP]
    res: dict[str, Any] = {"Q": list(Q_list), "hold": hold, "mse": {}, "mse_time": {}, "diverged": {},
                           "collapsed": {}, "paths": {}, "models": {}, "sweep": {}}
    shape = (len(Q_list), n_seeds)
    for kind in KINDS:
        for field, dtype in (("mse", float), ("mse_time", float), ("diverged", bool),
                             ("collapsed", bool)):
            res[field][kind] = np.array([[rows[(Q, s)][f"{kind}_{field}"] for s in range(n_seeds)]
                                         for Q in Q_list], dtype=dtype).reshape(shape)
        res["sweep"][kind] = np.array([[rows[(Q, s)][f"{kind}_sweep"] for s in range(n_seeds)]
                                       for Q in Q_list], dtype=float).transpose(2, 0, 1)
        for Q in Q_list:
            for s in range(n_seeds):
                res["paths"][(kind, Q, s)] = np.asarray(rows[(Q, s)][f"{kind}_path"])
            res["models"][(kind, Q)] = model_from_bytes(_MODEL_CLASS[kind],
                                                        rows[(Q, 0)][f"{kind}_model"])
    res["monotone"] = np.array([[rows[(Q, s)]["monotone"] for s in range(n_seeds)]
                                for Q in Q_list], dtype=bool).reshape(shape)
    # LGPR: one deterministic fit (its settings fixed beforehand), reproduced from the seed-0 start.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lg = LGPR(**LGPR_PARAMS).fit(X, V)
    path, div = rollout(lambda q: lg.predict(q[None])[0], starts[0], n_steps, task.dt, low, high)
    res["lgpr"] = float("inf") if div else _mse_aligned(path, ref)
    res["lgpr_model"] = lg
    res["paths"][("LGPR", 0, 0)] = path
    res["X"], res["V"], res["ref"], res["starts"], res["train"] = X, V, ref, starts, task.train
    res["hold_sweep"] = hold_sweep
    return TaskEvaluation(task=task, **res)


def distance_from_data(path: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Euclidean distance from each point of ``path`` to its nearest row of ``X``
    (NaN where the path is NaN, after a divergence)."""
    out = np.full(path.shape[0], np.nan)
    ok = np.all(np.isfinite(path), axis=1)
    if ok.any():
        P = path[ok]
        d2 = np.sum(P ** 2, axis=1)[:, None] - 2.0 * P @ X.T + np.sum(X ** 2, axis=1)[None]
        out[ok] = np.sqrt(np.maximum(d2.min(axis=1), 0.0))
    return out


def arm_reach(arm: Any) -> float:
    """Shoulder-to-pen-tip distance of the straight arm (m): the pen tip's distance
    from the second joint's frame at the zero configuration."""
    q = np.zeros(arm.nq)
    shoulder = arm.forward_kinematics(q, frame="lbr_iiwa_link_2")[0]
    tip = arm.forward_kinematics(q)[0]
    return float(np.linalg.norm(np.ravel(tip) - np.ravel(shoulder)))


#: The figure-8 tasks of the Table III twin.
FIGURE8_KEYS = (("figure8", "one-shot"), ("figure8", "multi-shot"), ("figure8-human", "multi-shot"))


def median_seed(r: TaskEvaluation, kind: str) -> tuple[int, int]:
    """(best-Q index, seed) of the run with the median MSE at ``kind``'s best Q
    (the upper median for an even number of seeds; diverged runs count as infinite)."""
    qi = best_q(r, kind)
    m = r.mse[kind][qi]
    return qi, int(np.argsort(np.where(np.isfinite(m), m, np.inf), kind="stable")[len(m) // 2])


def end_effector_error(r: TaskEvaluation, kind: str) -> tuple[int, float, float]:
    """Seed, joint MSE (rad^2) and pen-tip MSE (cm^2) of the median run at the best Q.

    The reproduced joint path is mapped to the pen tip by forward kinematics
    and aligned with the demonstration's pen path by DTW before the MSE of
    the 3-D position is taken, as the paper aligns its recorded end-effector
    paths; ``inf`` for a diverged run.
    """
    qi, seed = median_seed(r, kind)
    path = r.paths[(kind, r.Q[qi], seed)]
    joint = float(r.mse[kind][qi, seed])
    if not np.all(np.isfinite(path)):
        return seed, joint, float("inf")
    ee_ref = r.task.fk(r.ref)
    ee = dtw_align(ee_ref, [r.task.fk(path)])[0]
    return seed, joint, float(np.mean(np.sum((100.0 * (ee - ee_ref)) ** 2, axis=1)))


def mse_stats(m: np.ndarray) -> tuple[float, float, float, int]:
    """Mean and sample sd of the finite MSEs, median of all (``inf`` counted), number not finite."""
    finite = m[np.isfinite(m)]
    mean = float(finite.mean()) if finite.size else float("inf")
    sd = float(finite.std(ddof=1)) if finite.size > 1 else 0.0
    return mean, sd, float(np.median(m)), int(np.sum(~np.isfinite(m)))


def best_q(r: TaskEvaluation, kind: str) -> int:
    """Index of the best model size: fewest diverged runs first, then lowest mean MSE
    (so that a size where most runs diverged cannot win on its few survivors)."""
    keys = [(mse_stats(r.mse[kind][i])[3], mse_stats(r.mse[kind][i])[0], i) for i in range(len(r.Q))]
    return min(keys)[2]


def student_t_pvalue(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sample Student t-test (equal variances) on the runs finite in both; NaN if <= 2 such runs."""
    ok = np.isfinite(a) & np.isfinite(b)
    return float(stats.ttest_ind(a[ok], b[ok]).pvalue) if ok.sum() > 2 else float("nan")


def _phi_departure(model: GMR, X: np.ndarray, gammas=(0.5, 1.0, 2.0, 4.0)) -> WeightDeparture:
    """How far the quantum weights depart from the classical posterior at the data."""
    log_h = model._log_h(X)
    srt = np.sort(log_h, axis=1)
    gap = srt[:, -1] - srt[:, -2] if log_h.shape[1] > 1 else np.full(len(X), np.inf)
    classical = np.exp(log_h)
    tv = {g: 0.5 * np.abs(responsibilities(log_h, g) - classical).sum(axis=1) for g in gammas}
    return WeightDeparture(gap=gap, tv=tv)


@register("qgmr_experiments", "QGMR vs GMR vs LGPR: one-/multi-shot reproduction of iiwa figure-8s and letters")
def run(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
        dask_address: str | None = None, cache_dir: Any = None) -> Result:
    """Run the twins of Tables II-IV and Figs. 4-7 of Chatzis et al. (2012).

    ``n_jobs``, ``dask_address`` and ``cache_dir`` are passed to
    :func:`lfdtext.sweep.run_grid` (joblib workers, a Dask scheduler's
    address, the folder of finished runs): see :func:`compute`.
    """
    data = compute(scale, progress, n_jobs=n_jobs, dask_address=dask_address,
                   cache_dir=cache_dir)
    return Result(tables=tables(data), data=data)


def compute(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
            dask_address: str | None = None, cache_dir: Any = None) -> QGMRExperimentsData:
    """Every reproduction of the four tasks at ``scale`` (the numbers behind :func:`tables`).

    Each (task, Q, seed) is a session of :func:`lfdtext.sweep.run_grid`
    (:func:`grid`, :func:`session`); the LGPR baseline (one fit per task)
    runs here. The results are the same for any number of workers.
    """
    cfg = SETTINGS[check_scale(scale)]
    points = grid(scale)
    rows = run_grid(session, points, n_jobs=n_jobs, dask_address=dask_address,
                    cache_dir=cache_dir, progress=progress, desc="qgmr runs")
    by_task: dict[tuple[str, str], dict[tuple[int, int], dict[str, Any]]] = {}
    units: dict[tuple[str, str], dict[int, list]] = {}
    for r in rows:
        key = (r["name"], r["setting"])
        by_task.setdefault(key, {})[(r["Q"], r["repeat"])] = r
        units.setdefault(key, {})[r["repeat"]] = r["unit"]
    evals = {}
    for key, task in _scale_tasks(scale).items():
        one = task.setting == "one-shot"
        Q_list = cfg["Q"] if one else cfg["Q_multi"]
        n_seeds = cfg["n_seeds"] if one else cfg["n_seeds_multi"]
        unit = np.array([units[key][s] for s in range(n_seeds)], dtype=float)
        evals[key] = _evaluate(task, Q_list, n_seeds, cfg["noise"], unit, by_task[key])
    phi = {k: _phi_departure(r.models[("GMR", r.Q[best_q(r, "GMR")])], r.X) for k, r in evals.items()}
    return QGMRExperimentsData(settings=cfg, evals=evals, phi=phi, reach_cm=100.0 * arm_reach(iiwa()))


def tables(data: QGMRExperimentsData) -> dict[str, Table]:
    """The twins of Tables II, III and IV, the per-Q detail and the start-noise sweep.

    Cells hold numbers (means, standard deviations, model sizes and counts in
    columns of their own); each table's ``formats`` say how they are shown.
    """
    evals = data.evals
    return {"table2": _table2(evals), "per_q": _per_q_table(evals), "table4": _table4(evals),
            "table3": _table3(evals, data.reach_cm), "noise": _noise_table(evals)}


def _table2(evals: dict) -> Table:
    """Table II twin (best mean MSE) with the guards."""
    columns = ["task", "setting", "hold start (baseline)"]
    formats = {"hold start (baseline)": ".3g", "LGP": ".3g", "published GMR (NAO L8)": ".2g",
               "published LGPR (NAO L8)": ".3g", "published QGMR (NAO L8)": ".2g"}
    for kind in KINDS:
        columns += [f"{kind} mean", f"{kind} sd", f"{kind} best Q", f"{kind} median",
                    f"{kind} diverged", f"{kind} collapsed"]
        formats.update({f"{kind} mean": ".3g", f"{kind} sd": ".2g", f"{kind} median": ".3g"})
    columns += ["LGP", "published GMR (NAO L8)", "published LGPR (NAO L8)",
                "published QGMR (NAO L8)"]
    rows = []
    for (name, setting), r in evals.items():
        row = [name, setting, float(r.hold)]
        for kind in KINDS:
            qi = best_q(r, kind)
            mean, sd, med, ndiv = mse_stats(r.mse[kind][qi])
            row += [float(mean), float(sd), int(r.Q[qi]), float(med), int(ndiv),
                    int(r.collapsed[kind][qi].sum())]
        row.append(float(r.lgpr))
        if name.startswith("figure8"):
            pub = PUBLISHED_MSE[setting]
            row += [pub["GMR"][0], pub["LGPR"][0], pub["QGMR"][0]]
        else:
            row += [None, None, None]
        rows.append(row)
    return Table(
        columns, rows, formats=formats,
        caption="Twin of Table II: reproduction MSE after DTW alignment at each model's best Q "
                "(fewest diverged runs, then lowest mean); diverged runs are excluded from mean/sd "
                "and counted as infinite in the median; QGMR = trained by (24)-(27) with gamma=2; "
                "QGMR-w = EM-trained GMM with quantum weights (33); LGP = local GP regression "
                "(lfdtext.gp.LGPR, one fit, seed-0 start)")


def _per_q_table(evals: dict) -> Table:
    """MSE and the guards per model size Q."""
    columns = ["task", "setting", "Q"]
    formats = {}
    for kind in KINDS:
        columns += [f"{kind} mean", f"{kind} median", f"{kind} diverged", f"{kind} collapsed"]
        formats.update({f"{kind} mean": ".3g", f"{kind} median": ".3g"})
    columns += ["QGMM fits", "QGMM training monotone in (23)"]
    rows = []
    for (name, setting), r in evals.items():
        for qi, Q in enumerate(r.Q):
            row = [name, setting, int(Q)]
            for kind in KINDS:
                mean, sd, med, ndiv = mse_stats(r.mse[kind][qi])
                row += [float(mean), float(med), int(ndiv), int(r.collapsed[kind][qi].sum())]
            row += [int(r.monotone.shape[1]), int(r.monotone[qi].sum())]
            rows.append(row)
    return Table(
        columns, rows, formats=formats,
        caption="MSE per model size Q (mean over non-diverged seeds); last column: QGMM fits "
                "whose approximate log-likelihood (23) never decreased during training")


def _table4(evals: dict) -> Table:
    """Table IV twin: Student t-tests at the Q where QGMR is best."""
    rows = []
    for (name, setting), r in evals.items():
        qi = best_q(r, "QGMR")
        a, b, c = r.mse["GMR"][qi], r.mse["QGMR"][qi], r.mse["QGMR-w"][qi]
        ncol = int(r.collapsed["QGMR"][qi].sum())
        better = "QGMR" if np.median(b) < np.median(a) else "GMR"
        if better == "QGMR" and ncol:
            better += f" (but {ncol} collapsed fit(s))"
        pub = PUBLISHED_P[setting] if name.startswith("figure8") else None
        rows.append([name, setting, int(r.Q[qi]), student_t_pvalue(a, b), better,
                     student_t_pvalue(a, c), pub])
    return Table(
        ["task", "setting", "Q", "p (GMR vs QGMR)", "lower median", "p (GMR vs QGMR-w)",
         "published p (NAO L8)"], rows,
        formats={"p (GMR vs QGMR)": ".2g", "p (GMR vs QGMR-w)": ".2g",
                 "published p (NAO L8)": ".1e"},
        caption="Twin of Table IV: two-sample Student t-test on the per-seed MSEs (finite runs)")


def _table3(evals: dict, reach_cm: float) -> Table:
    """Table III twin: joint and end-effector error of the median-MSE seed."""
    columns = ["task", "setting"]
    for kind in ("GMR", "QGMR"):
        columns += [f"{kind} joint MSE (rad²)", f"{kind} end-effector MSE (cm²)"]
    measured = ("lever arm {} (cm)", "RMS end-effector error {} (% of reach)")
    published = ("published joint MSE {} (printed unit 'rad')",
                 "published end-effector MSE {} (printed unit 'cm', read as cm²)",
                 "published lever arm {} (cm)",
                 "published RMS end-effector error {} (% of NAO reach)")
    for name in measured + published:
        columns += [name.format("GMR"), name.format("QGMR")]
    specs = dict(zip(measured + published, (".3g", ".2g", ".2g", ".3g", ".2g", ".2g")))
    formats = {c: ".3g" for c in columns[2:6]}
    formats.update({name.format(k): spec for name, spec in specs.items() for k in ("GMR", "QGMR")})
    rows = []
    for key in FIGURE8_KEYS:
        r, pub = evals[key], PUBLISHED_EE[key[1]]
        row = [key[0], key[1]]
        err = {kind: end_effector_error(r, kind)[1:] for kind in ("GMR", "QGMR")}
        for kind in ("GMR", "QGMR"):
            row += [float(err[kind][0]), float(err[kind][1])]
        row += [float(np.sqrt(ee / joint)) for joint, ee in err.values()]
        row += [float(100.0 * np.sqrt(ee) / reach_cm) for _, ee in err.values()]
        row += [pub["GMR"][0], pub["QGMR"][0], pub["GMR"][1], pub["QGMR"][1]]
        row += [float(np.sqrt(pub[k][1] / pub[k][0])) for k in ("GMR", "QGMR")]
        row += [float(100.0 * np.sqrt(pub[k][1]) / NAO_REACH_CM) for k in ("GMR", "QGMR")]
        rows.append(row)
    return Table(
        columns, rows, formats=formats,
        caption="Twin of Table III (figure-8, median seed at each model's best Q). Lever arm: "
                "sqrt(end-effector MSE / joint MSE), the pen-tip displacement per radian of "
                f"joint error; reach: shoulder to pen tip, {reach_cm:.0f} cm for the iiwa, "
                f"{NAO_REACH_CM:.1f} cm shoulder to hand for the NAO")


def _noise_table(evals: dict) -> Table:
    """Median MSE against the amplitude of the start noise, each model at its best Q."""
    columns = ["task", "setting", "start noise a", "hold start"]
    formats = {"hold start": ".3g"}
    for kind in KINDS:
        columns += [f"{kind} median", f"{kind} diverged"]
        formats[f"{kind} median"] = ".3g"
    rows = []
    for (name, setting), r in evals.items():
        best = {kind: best_q(r, kind) for kind in KINDS}
        for ai, a in enumerate(NOISE_SWEEP):
            row = [name, setting, a, float(r.hold_sweep[ai])]
            for kind in KINDS:
                m = r.sweep[kind][ai, best[kind]]
                row += [float(np.median(m)), int(np.sum(~np.isfinite(m)))]
            rows.append(row)
    return Table(
        columns, rows, formats=formats,
        caption="Reproduction MSE (DTW-aligned, median over seeds; diverged runs counted as "
                "infinite) against the amplitude a of the start noise U(0, a), each model at "
                "its best Q of the Table II twin")
