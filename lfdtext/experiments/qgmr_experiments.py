"""QGMR against GMR and local GPs on trajectory reproduction (twin of Sec. V of
Chatzis et al., 2012).

The paper's NAO recordings are not public. Their twins here:

``figure8``
    a KUKA iiwa drawing lazy figure-8s on the book's writing pad, in joint
    space through inverse kinematics, with a little variability between
    demonstrations (size, slow timing changes, small tremor);
``figure8-human``
    the multi-shot figure-8s again, varied much more between demonstrations
    (size, placement, slant and timing; amounts chosen by the book, larger
    than those of the real handwritten letters, see :data:`VARIABILITY`);
``letter``
    the real 2-D handwriting of the letter G (pen positions).

Protocol, as in the paper: predictor = positions, response = velocities;
one-shot = one demonstration (three consecutive figure-8s at 10 Hz),
multi-shot = four demonstrations (at 20 Hz for the figure-8), three for
training and one for testing, aligned by DTW and low-pass filtered;
reproduction = Euler integration of the predicted velocity from the first
point plus uniform noise; error = MSE over the whole trajectory after DTW
alignment with the test demonstration (the paper's protocol for multi-shot;
for one-shot a choice of this book). Each model's size ``Q`` is chosen on
``n_validation`` validation seeds per size that are not reported
(:func:`validation_grid`, :func:`choose_q`); the reported numbers come from
``n_seeds`` (one-shot) and ``n_seeds_multi`` (multi-shot) other common random
initialisations at that size (:func:`grid`), with 95 % intervals and paired
differences over them; Student t-tests at the chosen ``Q``. Beside every MSE:
the trivial baseline of holding the start point, the median, the number of
diverged reproductions and a check for degenerate (collapsed) fits.
"""
from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
from scipy import stats

from lfdtext.align import dtw_align, lowpass
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._qgmr_demonstrations import (VARIABILITY, _velocities,
                                                      figure8_demonstrations,
                                                      letter_demonstrations)
from lfdtext.experiments._sessions import model_bytes, model_from_bytes
from lfdtext.experiments._stats import MIN_DRAWS, mean_interval, paired_difference
from lfdtext.gmr import GMR
from lfdtext.gp import LGPR
from lfdtext.quantum import QGMR, responsibilities
from lfdtext.robot import iiwa
from lfdtext.sweep import run_grid

__all__ = ["run", "compute", "tables", "grid", "validation_grid", "session", "choose_q",
           "VALIDATION_SEED0", "NOISE_SWEEP", "QGMRExperimentsData", "Task",
           "TaskEvaluation", "WeightDeparture", "figure8_demonstrations", "letter_demonstrations", "rollout",
           "hold_start_mse", "is_collapsed", "mse_stats", "best_q", "student_t_pvalue",
           "distance_from_data", "arm_reach", "median_seed", "end_effector_error",
           "FIGURE8_KEYS", "SETTINGS", "PUBLISHED_MSE", "PUBLISHED_TABLE2", "PUBLISHED_P",
           "PUBLISHED_EE", "KINDS", "VARIABILITY", "NAO_REACH_CM", "LGPR_PARAMS"]

GAMMA = 2.0
#: Amplitudes a of the start noise U(0, a), rad (or pad units), of the sweep of the noise table.
NOISE_SWEEP = (0.0, 0.01, 0.05, 0.2)
#: Model seeds of the validation runs, on which each model's size Q is chosen; the
#: reported runs use seeds 0, 1, ... and their own start-noise draws.
VALIDATION_SEED0 = 100
# n_seeds: reported initialisations one-shot (the paper: 20); n_seeds_multi: multi-shot (the
# paper: 100); n_validation: initialisations per Q on which Q is chosen (not reported; ten,
# the fewest a reading of the book rests on, at both scales);
# n_sweep: the first reported seeds repeated at every amplitude of NOISE_SWEEP (at the default
# scale five, which halves the sweep's cost: it was most of the reported runs' time).
# noise: the start-noise amplitude a (rad, or pad units for the letter), a round value fixed
# before any run and not tuned: 2 % to 4 % of the median range of one coordinate of the data
# (0.26-0.31 rad for the figure-8 sets, 0.50-0.54 for the letter). The paper's U(0, 1) cannot
# be meant in radians (the chapter shows why); NOISE_SWEEP shows how every result depends on a.
SETTINGS: dict[str, dict[str, Any]] = {
    "default": {"Q": [10, 20], "Q_multi": [10, 20], "n_seeds": 10, "n_seeds_multi": 10,
                "n_validation": 10, "n_sweep": 5, "noise": 0.01},
    "full": {"Q": [2, 4, 6, 8, 10, 12, 14, 16, 18, 20], "Q_multi": [4, 8, 12, 16, 20],
             "n_seeds": 20, "n_seeds_multi": 100, "n_validation": 10, "n_sweep": 20,
             "noise": 0.01},
}
#: The local GP baseline's settings (the defaults of :class:`lfdtext.gp.LGPR`, fixed beforehand).
LGPR_PARAMS: dict[str, Any] = {"w_gen": 0.5, "n_nearest": 4, "random_state": 0}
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
    # inside a finite box, the box test alone also stops a NaN or infinite state (any
    # comparison with NaN is false): one test per step instead of three
    finite_box = bool(np.all(np.isfinite(low)) and np.all(np.isfinite(high)))
    for i in range(n_steps):
        path[i] = q
        v = predict_one(q)
        q = q + dt * v
        if finite_box:
            if not ((q >= low) & (q <= high)).all():
                return path, True
        elif not (np.all(np.isfinite(q)) and np.all(q >= low) and np.all(q <= high)):
            return path, True
    return path, False


def is_collapsed(model: GMR, X: np.ndarray, V: np.ndarray) -> bool:
    """Degenerate fit: component means (nearly) on one point, or predicted
    velocities along the data far smaller than the data's.

    The spread of the component means over the inputs, per coordinate and
    relative to the data's, averaged over coordinates, below 0.05; or the
    median predicted speed at the data below 0.2 times the median speed ``|V|``.
    """
    mu = model.gmm_.means_[:, model.in_dims_]
    spread = float(np.mean(np.std(mu, axis=0) / np.maximum(np.std(X, axis=0), 1e-12)))
    speed = np.median(np.linalg.norm(model.predict(X), axis=1)) / np.median(np.linalg.norm(V, axis=1))
    return bool(spread < 0.05 or speed < 0.2)


@dataclass(frozen=True)
class Task:
    """One reproduction task: training demonstrations and the test one.

    Attributes
    ----------
    name : str
        ``"figure8"``, ``"figure8-human"`` (multi-shot, the more varied set) or ``"letter"``.
    setting : str
        ``"one-shot"`` or ``"multi-shot"``.
    train : tuple of ndarray (T_i, D)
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
    train: tuple[np.ndarray, ...]
    test: np.ndarray
    dt: float
    fk: Callable[[np.ndarray], np.ndarray] | None
    full: Callable[[np.ndarray], np.ndarray] | None = None


@dataclass(frozen=True)
class TaskEvaluation:
    """Every number of one task.

    Each model kind's size Q is chosen on the validation runs (seeds from
    :data:`VALIDATION_SEED0`, own start-noise draws), which are not reported;
    the reported runs (seeds 0, 1, ...) are made at that Q only.

    Attributes
    ----------
    task : Task
    Q : tuple of int
        The model sizes tried on the validation runs.
    best : dict of str to int
        The Q chosen per kind of :data:`KINDS`: fewest diverged validation
        runs, then lowest mean validation MSE.
    validation_mse, validation_diverged, validation_collapsed : dict of str to ndarray
        Per kind, shape (len(Q), n_validation): DTW-aligned MSE (``inf`` when
        diverged), divergence and collapse of the validation runs.
    validation_monotone : ndarray of bool (len(Q), n_validation)
        The validation QGMM fits whose score (23) never decreased.
    hold : float
        MSE of holding the (noisy) start point, mean over the reported seeds.
    hold_sweep : tuple of float
        The same for each start-noise amplitude of :data:`NOISE_SWEEP`, over the
        first ``n_sweep`` seeds (those of ``sweep``).
    mse, mse_time : dict of str to ndarray (n_seeds,)
        Reported runs at the chosen Q: MSE after DTW alignment / sample by
        sample (``inf`` for a diverged run).
    diverged, collapsed : dict of str to bool ndarray (n_seeds,)
    sweep : dict of str to ndarray (len(NOISE_SWEEP), n_sweep)
        DTW-aligned MSE against the start-noise amplitude, for the first
        ``n_sweep`` reported seeds.
    monotone : ndarray of bool (n_seeds,)
        The reported QGMM fits whose score (23) never decreased.
    paths : dict of (str, int) to ndarray (T, D)
        The reproductions by (kind, seed), NaN after a divergence; LGPR's under ``("LGPR", 0)``.
    models : dict of str to model
        The seed-0 model of each kind at its chosen Q.
    lgpr : float
        The LGPR baseline's DTW-aligned MSE (one fit, from the seed-0 start).
    lgpr_model : LGPR
        That fit (:data:`LGPR_PARAMS`).
    X, V : ndarray
        Training positions and velocities.
    ref : ndarray (T, D)
        The test demonstration.
    starts : ndarray (n_seeds, D)
        The noisy start points of the reported runs.
    train : tuple of ndarray
    """

    task: Task
    Q: tuple[int, ...]
    best: dict[str, int]
    validation_mse: dict[str, np.ndarray]
    validation_diverged: dict[str, np.ndarray]
    validation_collapsed: dict[str, np.ndarray]
    validation_monotone: np.ndarray
    hold: float
    hold_sweep: tuple[float, ...]
    mse: dict[str, np.ndarray]
    mse_time: dict[str, np.ndarray]
    diverged: dict[str, np.ndarray]
    collapsed: dict[str, np.ndarray]
    sweep: dict[str, np.ndarray]
    monotone: np.ndarray
    paths: dict[tuple[str, int], np.ndarray]
    models: dict[str, Any]
    lgpr: float
    lgpr_model: LGPR | None
    X: np.ndarray
    V: np.ndarray
    ref: np.ndarray
    starts: np.ndarray
    train: tuple[np.ndarray, ...]


@dataclass(frozen=True)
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
    tv: dict[float, np.ndarray]


@dataclass(frozen=True)
class QGMRExperimentsData:
    """What :func:`compute` returns.

    Attributes
    ----------
    settings : dict of str to object
        ``SETTINGS[scale]``.
    evals : dict of (task name, setting) to TaskEvaluation
    phi : dict of (task name, setting) to WeightDeparture
        At the seed-0 GMR of each task (its chosen Q).
    reach_cm : float
        The iiwa's reach (:func:`arm_reach`), in cm.
    """

    settings: dict[str, Any]
    evals: dict[tuple[str, str], TaskEvaluation]
    phi: dict[tuple[str, str], WeightDeparture]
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
    out.append(Task("figure8", "one-shot", (demos[0],), demos[0], dt, fk, full))
    for name, variability in (("figure8", "low"), ("figure8-human", "human")):
        demos, dt, arm, pad = figure8_demonstrations(4, 20.0, seconds_per_loop=MULTI_SECONDS_PER_LOOP,
                                                     variability=variability, random_state=2)
        demos, full, fk = _active_joints(demos, arm)
        train, test = _multi_shot(demos, dt, 2.0)
        out.append(Task(name, "multi-shot", tuple(train), test, dt, fk, full))
    letters, dtl = letter_demonstrations(4)
    out.append(Task("letter", "one-shot", (letters[0],), letters[0], dtl, None))
    train, test = _multi_shot(letters, dtl, 5.0)
    out.append(Task("letter", "multi-shot", tuple(train), test, dtl, None))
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


def _sizes_and_seeds(cfg: dict[str, Any], setting: str) -> tuple[list[int], int]:
    one = setting == "one-shot"
    return list(cfg["Q"] if one else cfg["Q_multi"]), int(cfg["n_seeds"] if one
                                                          else cfg["n_seeds_multi"])


def _point(scale: str, key: tuple[str, str], Q: int, seed: int, unit: np.ndarray,
           noise: float, kinds: Sequence[str], sweep: bool) -> dict[str, Any]:
    return dict(scale=scale, name=key[0], setting=key[1], Q=int(Q), repeat=int(seed),
                unit=[float(u) for u in unit], noise=float(noise), kinds=list(kinds),
                sweep=bool(sweep))


def validation_grid(scale: str = "default") -> list[dict[str, Any]]:
    """The validation runs of a scale (one dict per :func:`session`): every Q of the
    scale, ``n_validation`` seeds from :data:`VALIDATION_SEED0`, all kinds, no sweep.

    Their start-noise draws come from a Generator seeded 1, task after task, so
    that they share no draw with the reported runs (:func:`grid`).
    """
    cfg = SETTINGS[check_scale(scale)]
    rng = np.random.default_rng(1)
    points = []
    for key, task in _scale_tasks(scale).items():
        Q_list, _ = _sizes_and_seeds(cfg, key[1])
        unit = rng.uniform(0.0, 1.0, size=(int(cfg["n_validation"]), task.test.shape[1]))
        for Q in Q_list:
            for v in range(int(cfg["n_validation"])):
                points.append(_point(scale, key, Q, VALIDATION_SEED0 + v, unit[v],
                                     cfg["noise"], KINDS, False))
    return points


def grid(scale: str, best: dict[tuple[str, str], dict[str, int]]) -> list[dict[str, Any]]:
    """The reported runs of a scale, one dict per :func:`session`: (task, Q, seed).

    ``best`` holds each task's chosen Q per kind (from the validation runs);
    a point holds the task's ``name`` and ``setting``, ``Q``, the seed
    ``repeat`` (the models' ``random_state``), ``kinds`` (the kinds whose
    chosen size is ``Q``), ``sweep`` and ``unit``, the seed's draw of
    ``U(0, 1)`` per dimension that scales to its start noise. The draws are
    made here, task after task from one Generator seeded 0, so that every
    run's start is fixed before any run starts.
    """
    cfg = SETTINGS[check_scale(scale)]
    rng = np.random.default_rng(0)
    points = []
    for key, task in _scale_tasks(scale).items():
        _, n_seeds = _sizes_and_seeds(cfg, key[1])
        unit = rng.uniform(0.0, 1.0, size=(n_seeds, task.test.shape[1]))
        for Q in sorted(set(best[key].values())):
            kinds = [k for k in KINDS if best[key][k] == Q]
            for seed in range(n_seeds):
                points.append(_point(scale, key, Q, seed, unit[seed], cfg["noise"], kinds,
                                     seed < int(cfg["n_sweep"])))
    return points


def _fit_kinds(Q: int, seed: int, X: np.ndarray, V: np.ndarray,
               kinds: Sequence[str]) -> dict[str, Any]:
    """The models of ``kinds`` at size ``Q`` from one shared initialisation seed."""
    models: dict[str, Any] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if "GMR" in kinds or "QGMR-w" in kinds:
            gmr = GMR(Q, random_state=seed, max_iter=200).fit(X, V)
            models["GMR"] = gmr
            models["QGMR-w"] = QGMR.from_gmm(gmr.gmm_, gmr.in_dims_, gmr.out_dims_,
                                             gamma=GAMMA)
        if "QGMR" in kinds:
            models["QGMR"] = QGMR(Q, gamma=GAMMA, random_state=seed, max_iter=200).fit(X, V)
    return {k: models[k] for k in KINDS if k in kinds}


def _score(model: Any, task: Task, X: np.ndarray, V: np.ndarray, unit: np.ndarray,
           noise: float, sweep: bool) -> dict[str, Any]:
    """One model's reproduction from ``ref[0] + noise * unit`` (and the sweep's)."""
    ref = task.test
    low, high = _box(X)

    def reproduce(a: float) -> tuple[np.ndarray, bool, float]:
        path, div = rollout(model.predict_one, ref[0] + a * unit, ref.shape[0], task.dt,
                            low, high)
        return path, div, (np.inf if div else _mse_aligned(path, ref))

    path, div, mse = reproduce(noise)
    amplitudes = NOISE_SWEEP if sweep else ()
    swept = [mse if a == noise else reproduce(a)[2] for a in amplitudes]
    return {"mse": mse, "mse_time": np.inf if div else _mse(path, ref), "diverged": bool(div),
            "collapsed": is_collapsed(model, X, V), "sweep": np.array(swept, dtype=float),
            "path": path}


def session(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """The models of ``params["kinds"]`` at one (task, Q, seed), reproduced from its start.

    ``seed`` is not used: the models' seed is ``params["repeat"]``. Returns, per
    kind ``k`` of the point: ``k_mse`` (DTW-aligned), ``k_mse_time``,
    ``k_diverged``, ``k_collapsed``, ``k_sweep`` (the MSE per amplitude of
    :data:`NOISE_SWEEP` when ``params["sweep"]``, else empty), ``k_path``,
    and for seed 0 ``k_model`` (the model's file as bytes,
    :mod:`lfdtext.experiments._sessions`); and ``monotone`` (QGMM training
    never decreased (23); False when QGMR is not among the kinds).
    """
    task = _scale_tasks(params["scale"])[(params["name"], params["setting"])]
    X, V = _training_data(task)
    unit, noise = np.asarray(params["unit"], dtype=float), float(params["noise"])
    s = int(params["repeat"])
    models = _fit_kinds(int(params["Q"]), s, X, V, params["kinds"])
    out: dict[str, Any] = {"monotone": bool("QGMR" in models
                                            and models["QGMR"].gmm_.monotone_)}
    for kind, model in models.items():
        for field, value in _score(model, task, X, V, unit, noise,
                                   bool(params["sweep"])).items():
            out[f"{kind}_{field}"] = value
        if s == 0:
            out[f"{kind}_model"] = model_bytes(model)
    return out


_MODEL_CLASS = {"GMR": GMR, "QGMR": QGMR, "QGMR-w": QGMR}


def choose_q(mse: np.ndarray, Q: Sequence[int]) -> int:
    """The size of ``Q`` whose row of ``mse`` (len(Q), runs) has the fewest diverged
    (non-finite) runs, then the lowest mean of the finite ones (so that a size where
    most runs diverged cannot win on its few survivors)."""
    keys = [(mse_stats(mse[i])[3], mse_stats(mse[i])[0], i) for i in range(len(Q))]
    return int(Q[min(keys)[2]])


def _validation(Q_list: list[int], n_val: int, rows: dict[tuple[int, int], dict[str, Any]]
                ) -> dict[str, Any]:
    """The validation arrays of one task and the Q chosen per kind."""
    seeds = [VALIDATION_SEED0 + v for v in range(n_val)]
    out: dict[str, Any] = {"validation_mse": {}, "validation_diverged": {},
                           "validation_collapsed": {}}
    for kind in KINDS:
        for field, dtype in (("mse", float), ("diverged", bool), ("collapsed", bool)):
            out[f"validation_{field}"][kind] = np.array(
                [[rows[(Q, s)][f"{kind}_{field}"] for s in seeds] for Q in Q_list], dtype=dtype)
    out["validation_monotone"] = np.array([[rows[(Q, s)]["monotone"] for s in seeds]
                                           for Q in Q_list], dtype=bool)
    out["best"] = {k: choose_q(out["validation_mse"][k], Q_list) for k in KINDS}
    return out


def _reported(best: dict[str, int], n_seeds: int, n_sweep: int,
              rows: dict[tuple[int, int], dict[str, Any]]) -> dict[str, Any]:
    """The reported runs of one task at each kind's chosen Q."""
    out: dict[str, Any] = {"mse": {}, "mse_time": {}, "diverged": {}, "collapsed": {},
                           "sweep": {}, "paths": {}, "models": {}}
    for kind in KINDS:
        got = [rows[(best[kind], s)] for s in range(n_seeds)]
        for field, dtype in (("mse", float), ("mse_time", float), ("diverged", bool),
                             ("collapsed", bool)):
            out[field][kind] = np.array([g[f"{kind}_{field}"] for g in got], dtype=dtype)
        out["sweep"][kind] = np.array([g[f"{kind}_sweep"] for g in got[:n_sweep]],
                                      dtype=float).reshape(n_sweep, -1).T
        for s, g in enumerate(got):
            out["paths"][(kind, s)] = np.asarray(g[f"{kind}_path"])
        out["models"][kind] = model_from_bytes(_MODEL_CLASS[kind], got[0][f"{kind}_model"])
    out["monotone"] = np.array([rows[(best["QGMR"], s)]["monotone"] for s in range(n_seeds)],
                               dtype=bool)
    return out


def _evaluate(task: Task, Q_list: list[int], cfg: dict[str, Any], unit: np.ndarray,
              val_rows: dict[tuple[int, int], dict[str, Any]],
              rows: dict[tuple[int, int], dict[str, Any]]) -> TaskEvaluation:
    """Gather one task's validation and reported runs (from :func:`session`) and fit
    its LGPR."""
    X, V = _training_data(task)
    ref = task.test
    low, high = _box(X)
    noise = float(cfg["noise"])
    starts = ref[0] + noise * unit
    val = _validation(Q_list, int(cfg["n_validation"]), val_rows)
    n_sweep = min(int(cfg["n_sweep"]), unit.shape[0])
    res = _reported(val["best"], unit.shape[0], n_sweep, rows)
    # LGPR: one deterministic fit (its settings fixed beforehand), reproduced from the seed-0 start.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lg = LGPR(**LGPR_PARAMS).fit(X, V)
    path, div = rollout(lambda q: lg.predict(q[None])[0], starts[0], ref.shape[0], task.dt,
                        low, high)
    res["paths"][("LGPR", 0)] = path
    return TaskEvaluation(
        task=task, Q=tuple(int(q) for q in Q_list), **val, **res,
        hold=hold_start_mse(ref, starts),
        hold_sweep=tuple(hold_start_mse(ref, ref[0] + a * unit[:n_sweep]) for a in NOISE_SWEEP),
        lgpr=float("inf") if div else _mse_aligned(path, ref), lgpr_model=lg,
        X=X, V=V, ref=ref, starts=starts, train=task.train)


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


def median_seed(r: TaskEvaluation, kind: str) -> int:
    """The reported seed with the median MSE at ``kind``'s chosen Q (the upper median
    for an even number of seeds; diverged runs count as infinite)."""
    m = r.mse[kind]
    return int(np.argsort(np.where(np.isfinite(m), m, np.inf), kind="stable")[len(m) // 2])


def end_effector_error(r: TaskEvaluation, kind: str) -> tuple[int, float, float]:
    """Seed, joint MSE (rad^2) and pen-tip MSE (cm^2) of the median run at the chosen Q.

    The reproduced joint path is mapped to the pen tip by forward kinematics
    and aligned with the demonstration's pen path by DTW before the MSE of
    the 3-D position is taken, as the paper aligns its recorded end-effector
    paths; ``inf`` for a diverged run.
    """
    seed = median_seed(r, kind)
    path = r.paths[(kind, seed)]
    joint = float(r.mse[kind][seed])
    fk = r.task.fk
    if fk is None:
        raise ValueError(f"task {r.task.name!r} has no forward kinematics")
    if not np.all(np.isfinite(path)):
        return seed, joint, float("inf")
    ee_ref = fk(r.ref)
    ee = dtw_align(ee_ref, [fk(path)])[0]
    return seed, joint, float(np.mean(np.sum((100.0 * (ee - ee_ref)) ** 2, axis=1)))


def mse_stats(m: np.ndarray) -> tuple[float, float, float, int]:
    """Mean and sample sd of the finite MSEs, median of all (``inf`` counted), number not finite."""
    finite = m[np.isfinite(m)]
    mean = float(finite.mean()) if finite.size else float("inf")
    sd = float(finite.std(ddof=1)) if finite.size > 1 else 0.0
    return mean, sd, float(np.median(m)), int(np.sum(~np.isfinite(m)))


def best_q(r: TaskEvaluation, kind: str) -> int:
    """Index in ``r.Q`` of ``kind``'s size chosen on the validation runs."""
    return r.Q.index(r.best[kind])


def student_t_pvalue(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sample Student t-test (equal variances) on the runs finite in both; NaN if <= 2 such runs."""
    ok = np.isfinite(a) & np.isfinite(b)
    return float(stats.ttest_ind(a[ok], b[ok]).pvalue) if ok.sum() > 2 else float("nan")


def _phi_departure(model: GMR, X: np.ndarray,
                   gammas: Sequence[float] = (0.5, 1.0, 2.0, 4.0)) -> WeightDeparture:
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
    (:func:`session`): first the validation runs (:func:`validation_grid`),
    on which each kind's Q is chosen (:func:`choose_q`), then the reported
    runs at the chosen sizes (:func:`grid`); the LGPR baseline (one fit per
    task) runs here. The results are the same for any number of workers.
    """
    cfg = SETTINGS[check_scale(scale)]
    tasks = _scale_tasks(scale)
    val_rows = _by_task(run_grid(session, validation_grid(scale), n_jobs=n_jobs,
                                 dask_address=dask_address, cache_dir=cache_dir,
                                 progress=progress, desc="qgmr validation runs"))
    best = {key: _validation(_sizes_and_seeds(cfg, key[1])[0], int(cfg["n_validation"]),
                             val_rows[key])["best"] for key in tasks}
    points = grid(scale, best)
    run_rows = run_grid(session, points, n_jobs=n_jobs, dask_address=dask_address,
                        cache_dir=cache_dir, progress=progress, desc="qgmr runs")
    rows = _by_task(run_rows)
    units: dict[tuple[str, str], dict[int, list[float]]] = {}
    for pt in points:
        units.setdefault((pt["name"], pt["setting"]), {})[pt["repeat"]] = pt["unit"]
    evals = {}
    for key, task in tasks.items():
        Q_list, n_seeds = _sizes_and_seeds(cfg, key[1])
        unit = np.array([units[key][s] for s in range(n_seeds)], dtype=float)
        evals[key] = _evaluate(task, Q_list, cfg, unit, val_rows[key], rows[key])
    phi = {k: _phi_departure(r.models["GMR"], r.X) for k, r in evals.items()}
    return QGMRExperimentsData(settings=cfg, evals=evals, phi=phi,
                               reach_cm=100.0 * arm_reach(iiwa()))


def _by_task(rows: list[dict[str, Any]]
             ) -> dict[tuple[str, str], dict[tuple[int, int], dict[str, Any]]]:
    """Session results by task, then by (Q, seed)."""
    out: dict[tuple[str, str], dict[tuple[int, int], dict[str, Any]]] = {}
    for r in rows:
        out.setdefault((r["name"], r["setting"]), {})[(r["Q"], r["repeat"])] = r
    return out


def _finite(x: float) -> float | None:
    """``x`` as a table cell: ``None`` (shown as a dash) when it is not finite."""
    x = float(x)
    return x if np.isfinite(x) else None


def tables(data: QGMRExperimentsData) -> dict[str, Table]:
    """The twins of Tables II, III and IV, the validation runs per Q and the noise sweep.

    Cells hold numbers (formatted only when shown); no table has more than
    seven columns: ``table2`` (mean MSE with its interval), ``guards``
    (median, diverged and collapsed runs, hold start), ``published`` (the
    paper's Table II beside ours), ``paired`` (QGMR against GMR seed by
    seed), ``table4``, ``table3`` and ``table3_published``, ``per_q`` and
    ``noise``.
    """
    evals = data.evals
    return {"table2": _table2(evals), "guards": _guards_table(evals),
            "published": _published_table(evals), "paired": _paired_table(evals),
            "table4": _table4(evals), "table3": _table3(evals, data.reach_cm),
            "table3_published": _table3_published(), "per_q": _per_q_table(evals),
            "noise": _noise_table(evals)}


_Evals = dict[tuple[str, str], TaskEvaluation]
_MSE_FORMATS = {"mean": ".3g", "low": ".3g", "high": ".3g"}


def _interval(m: np.ndarray) -> tuple[float | None, float | None]:
    """95 % interval of the mean of ``m`` when at least 10 runs are finite, else dashes."""
    finite = m[np.isfinite(m)]
    if finite.size < MIN_DRAWS:
        return None, None
    iv = mean_interval(finite)
    return iv.low, iv.high


def _table2(evals: _Evals) -> Table:
    """Table II twin: mean MSE of each model at its chosen Q, with its interval."""
    rows: list[Sequence[Any]] = []
    for (name, setting), r in evals.items():
        for kind in KINDS:
            m = r.mse[kind]
            rows.append([name, setting, kind, r.best[kind], _finite(mse_stats(m)[0]),
                         *_interval(m)])
        rows.append([name, setting, "LGP", None, _finite(r.lgpr), None, None])
    return Table(
        ["task", "setting", "model", "Q", "mean", "low", "high"], rows, formats=_MSE_FORMATS,
        labels={"mean": "mean MSE", "low": "95 % low", "high": "95 % high"}, max_rows=20,
        name="tbl-qgmr_experiments-table2",
        caption="Twin of Table II: reproduction MSE after DTW alignment over the reported "
                "seeds, each model at the Q chosen on the validation seeds; mean over the "
                "runs that did not diverge, with its 95 % interval (a dash when fewer than "
                "10 runs are finite, or all diverged). QGMR: trained by the quantum "
                "estimators with gamma = 2; QGMR-w: the EM-trained GMM with quantum "
                "weights; LGP: local GP regression, one fit from the seed-0 start (a dash "
                "when it diverged).")


def _guards_table(evals: _Evals) -> Table:
    """Median, diverged and collapsed runs beside the hold-start baseline."""
    rows: list[Sequence[Any]] = []
    for (name, setting), r in evals.items():
        for kind in KINDS:
            m = r.mse[kind]
            rows.append([name, setting, kind, _finite(np.median(m)),
                         int(np.sum(~np.isfinite(m))), int(r.collapsed[kind].sum()),
                         float(r.hold)])
    return Table(
        ["task", "setting", "model", "median", "diverged", "collapsed", "hold"], rows,
        formats={"median": ".3g", "hold": ".3g"},
        labels={"median": "median MSE", "hold": "hold start"}, max_rows=15,
        name="tbl-qgmr_experiments-guards",
        caption="The guards of the Table II twin, over the reported seeds: median MSE "
                "(diverged runs counted as infinite; a dash when at least half diverged), "
                "diverged and collapsed runs, and the MSE of holding the start point.")


def _published_table(evals: _Evals) -> Table:
    """The paper's lazy figure-8 numbers of Table II beside our figure-8 means."""
    rows: list[Sequence[Any]] = []
    for key in FIGURE8_KEYS:
        r = evals[key]
        for kind, ours in (("GMR", mse_stats(r.mse["GMR"])[0]), ("LGPR", r.lgpr),
                           ("QGMR", mse_stats(r.mse["QGMR"])[0])):
            rows.append([key[0], key[1], kind, _finite(ours), PUBLISHED_MSE[key[1]][kind][0]])
    return Table(
        ["task", "setting", "model", "ours", "published"], rows,
        formats={"ours": ".3g", "published": ".3g"},
        labels={"ours": "our mean MSE", "published": "published (NAO L8)"},
        name="tbl-qgmr_experiments-published",
        caption="Our figure-8 mean MSEs (rad²) beside the lazy figure-8 row of the paper's "
                "Table II (NAO, rad²); our LGPR is one fit (a dash when it diverged).")


def _paired_table(evals: _Evals) -> Table:
    """QGMR minus GMR seed by seed (same initialisation and start), on the runs finite
    for both."""
    rows: list[Sequence[Any]] = []
    for (name, setting), r in evals.items():
        a, b = r.mse["QGMR"], r.mse["GMR"]
        ok = np.isfinite(a) & np.isfinite(b)
        if ok.sum() >= MIN_DRAWS:
            d = paired_difference(a[ok], b[ok])
            iv = d.difference
            rows.append([name, setting, iv.mean, iv.low, iv.high, d.a_lower, d.n])
        else:
            rows.append([name, setting, None, None, None, None, int(ok.sum())])
    return Table(
        ["task", "setting", "difference", "low", "high", "qgmr_lower", "runs"], rows,
        formats={"difference": ".2g", "low": ".2g", "high": ".2g"},
        labels={"difference": "QGMR − GMR", "low": "95 % low", "high": "95 % high",
                "qgmr_lower": "QGMR lower"},
        name="tbl-qgmr_experiments-paired",
        caption="QGMR against GMR seed by seed (each at its chosen Q, same initialisation "
                "seed and start): mean difference of the MSE with its 95 % interval, over "
                "the reported runs that neither model diverged on, and on how many of them "
                "QGMR is lower (dashes when fewer than 10 such runs).")


def _per_q_table(evals: _Evals) -> Table:
    """The validation runs per model size Q, on which Q is chosen."""
    rows: list[Sequence[Any]] = []
    for (name, setting), r in evals.items():
        for qi, Q in enumerate(r.Q):
            for kind in KINDS:
                m = r.validation_mse[kind][qi]
                rows.append([name, setting, int(Q), kind, _finite(mse_stats(m)[0]),
                             int(np.sum(~np.isfinite(m))),
                             int(r.validation_collapsed[kind][qi].sum())])
    return Table(
        ["task", "setting", "Q", "model", "mean", "diverged", "collapsed"], rows,
        formats={"mean": ".3g"}, labels={"mean": "validation mean MSE"},
        name="tbl-qgmr_experiments-per-q",
        caption="The validation seeds (not reported elsewhere): mean MSE over the runs that "
                "did not diverge (a dash when all did), diverged and collapsed runs per "
                "model size Q. Each model's Q is the one with the fewest diverged runs, "
                "then the lowest mean.")


def _table4(evals: _Evals) -> Table:
    """Table IV twin: Student t-tests at the chosen sizes."""
    rows: list[Sequence[Any]] = []
    for (name, setting), r in evals.items():
        a, b, c = r.mse["GMR"], r.mse["QGMR"], r.mse["QGMR-w"]
        pub = PUBLISHED_P[setting] if name.startswith("figure8") else None
        rows.append([name, setting, _finite(student_t_pvalue(a, b)),
                     _finite(student_t_pvalue(a, c)), pub])
    return Table(
        ["task", "setting", "p_qgmr", "p_qgmr_w", "published"], rows,
        formats={"p_qgmr": ".2g", "p_qgmr_w": ".2g", "published": ".2g"},
        labels={"p_qgmr": "p (GMR vs QGMR)", "p_qgmr_w": "p (GMR vs QGMR-w)",
                "published": "published p (NAO L8)"},
        name="tbl-qgmr_experiments-table4",
        caption="Twin of Table IV: two-sample Student t-test on the reported runs' MSEs "
                "(finite runs; a dash where fewer than three are finite for both models, "
                "and for the letters, which the paper does not have).")


def _table3(evals: _Evals, reach_cm: float) -> Table:
    """Table III twin: joint and end-effector error of the median-MSE seed."""
    rows: list[Sequence[Any]] = []
    for key in FIGURE8_KEYS:
        r = evals[key]
        for kind in ("GMR", "QGMR"):
            _, joint, ee = end_effector_error(r, kind)
            rows.append([key[0], key[1], kind, _finite(joint), _finite(ee),
                         _finite(np.sqrt(ee / joint)),
                         _finite(100.0 * np.sqrt(ee) / reach_cm)])
    return Table(
        ["task", "setting", "model", "joint", "end-effector", "lever", "reach"], rows,
        formats={"joint": ".3g", "end-effector": ".3g", "lever": ".2g", "reach": ".2g"},
        labels={"joint": "joint MSE (rad²)", "end-effector": "end-effector MSE (cm²)",
                "lever": "lever arm (cm)", "reach": "RMS error (% of reach)"},
        name="tbl-qgmr_experiments-table3",
        caption="Twin of Table III (figure-8, median reported seed at each model's chosen "
                "Q). Lever arm: the square root of end-effector MSE over joint MSE, the "
                "pen-tip displacement per radian of joint error; reach: shoulder to pen "
                f"tip, {reach_cm:.0f} cm for the iiwa. A dash where the median run "
                "diverged.")


def _table3_published() -> Table:
    """The paper's Table III with the same derived columns, for the NAO."""
    rows: list[Sequence[Any]] = []
    for setting, pub in PUBLISHED_EE.items():
        for kind in ("GMR", "QGMR"):
            joint, ee = pub[kind]
            rows.append([setting, kind, joint, ee, float(np.sqrt(ee / joint)),
                         float(100.0 * np.sqrt(ee) / NAO_REACH_CM)])
    return Table(
        ["setting", "model", "joint", "end-effector", "lever", "reach"], rows,
        formats={"joint": ".2g", "end-effector": ".2g", "lever": ".2g", "reach": ".2g"},
        labels={"joint": "joint MSE", "end-effector": "end-effector MSE",
                "lever": "lever arm (cm)", "reach": "RMS error (% of reach)"},
        name="tbl-qgmr_experiments-table3-published",
        caption="The paper's Table III (NAO, lazy figure 8): joint MSE printed in 'rad', "
                "end-effector MSE printed in 'cm' and read as cm², with the lever arm and "
                f"the error as a share of the NAO's {NAO_REACH_CM:.1f} cm shoulder-to-hand "
                "reach derived from them.")


def _noise_table(evals: _Evals) -> Table:
    """Median MSE against the amplitude of the start noise, each model at its chosen Q."""
    rows: list[Sequence[Any]] = []
    for (name, setting), r in evals.items():
        for ai, a in enumerate(NOISE_SWEEP):
            rows.append([name, setting, a, float(r.hold_sweep[ai]),
                         *[_finite(np.median(r.sweep[kind][ai])) for kind in KINDS]])
    return Table(
        ["task", "setting", "a", "hold", *KINDS], rows,
        formats={"hold": ".3g", **{k: ".3g" for k in KINDS}},
        labels={"a": "start noise a", "hold": "hold start"}, max_rows=20,
        name="tbl-qgmr_experiments-noise",
        caption="Reproduction MSE (DTW-aligned, median over the first reported seeds, "
                "those repeated at every a; diverged runs counted as infinite, a dash where "
                "at least half diverged) against the amplitude a of the start noise U(0, a), "
                "each model at its chosen Q; hold start over the same seeds.")
