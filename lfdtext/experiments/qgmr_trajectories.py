"""QGMR against GMR and local GPs on trajectory reproduction (twin of Sec. V of
Chatzis et al., 2012).

The paper's NAO recordings are not public. Their twins here:

``figure8``
    a KUKA iiwa drawing lazy figure-8s on the book's writing pad, in joint
    space through inverse kinematics, with human-like variability between
    demonstrations (size, slow timing changes, small tremor);
``letter``
    the real 2-D handwriting of the letter G (pen positions).

Protocol, as in the paper: predictor = positions, response = velocities;
one-shot = one demonstration (three consecutive figure-8s at 10 Hz),
multi-shot = four demonstrations (at 20 Hz for the figure-8), three for
training and one for testing, aligned by DTW and low-pass filtered;
reproduction = Euler integration of the predicted velocity from the first
point plus uniform noise; error = MSE over the whole trajectory; ``n_seeds``
common random initialisations per model size ``Q``; Student t-tests at the
best ``Q``. Beside every MSE: the trivial baseline of holding the start
point, the median, the number of diverged reproductions and a check for
degenerate (collapsed) fits.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from scipy import stats
from scipy.cluster.vq import kmeans2
from tqdm import tqdm

from lfdtext.align import dtw_align, lowpass
from lfdtext.datasets import LETTERS2D_DT, load_letters2d
from lfdtext.experiments import Result, Table, register
from lfdtext.gmr import GMR
from lfdtext.gp import GPR
from lfdtext.quantum import QGMR, responsibilities
from lfdtext.validation import check_random_state

__all__ = ["run", "figure8_demonstrations", "letter_demonstrations", "rollout",
           "SETTINGS", "PUBLISHED_MSE", "PUBLISHED_P", "PUBLISHED_EE"]

GAMMA = 2.0
NOISE_SWEEP = (0.0, 0.005, 0.01, 0.05, 0.2)   # amplitudes a of the start noise U(0, a), rad (or pad units)
SETTINGS = {
    "default": {"Q": [10, 20], "Q_multi": [10, 20], "n_seeds": 4, "noise": 0.01},
    "full": {"Q": [2, 4, 6, 8, 10, 12, 14, 16, 18, 20], "Q_multi": [4, 8, 12, 16, 20],
             "n_seeds": 20, "noise": 0.01},
}
# Table II of the paper, lazy figure 8 row: mean MSE (std) of the best Q, rad^2.
PUBLISHED_MSE = {
    "one-shot": {"GMR": (3.7e-4, 6.1e-5), "LGPR": (2.4e-4, None), "QGMR": (6.9e-5, 3.4e-5)},
    "multi-shot": {"GMR": (0.0064, 9.8e-4), "LGPR": (0.005985, None), "QGMR": (0.0036, 1.3e-4)},
}
PUBLISHED_P = {"one-shot": 1.9e-53, "multi-shot": 1.8e-42}          # Table IV
PUBLISHED_EE = {"one-shot": {"GMR": (3.5e-4, 0.0206), "QGMR": (6e-5, 0.0032)},   # Table III
                "multi-shot": {"GMR": (0.0059, 0.2925), "QGMR": (0.0035, 0.0571)}}


# ---------------------------------------------------------------- data
def _smooth_noise(rng: np.random.Generator, n: int, scale: float, width: int) -> np.ndarray:
    z = rng.normal(size=n + 4 * width)
    kernel = np.exp(-0.5 * (np.arange(-2 * width, 2 * width + 1) / width) ** 2)
    z = np.convolve(z, kernel / np.sqrt(np.sum(kernel ** 2)), mode="same")[2 * width: 2 * width + n]
    return scale * z


def figure8_demonstrations(n_demos: int, rate_hz: float, *, n_loops: int = 3,
                           seconds_per_loop: float = 8.0, random_state: Any = 0
                           ) -> tuple[list[np.ndarray], float, Any, Any]:
    """Joint-space demonstrations of lazy figure-8s drawn by the iiwa.

    Each demonstration varies in size (+-5 %), in timing (a slow, smooth
    change of drawing speed) and has a small tremor (0.5 mm); the pen path
    on the pad is turned into joint angles by inverse kinematics.

    Returns
    -------
    demos : list of ndarray (T_i, 7)
        Joint angles (rad).
    dt : float
        Sampling period (s).
    arm, pad
        The robot model and writing pad used (for forward kinematics).
    """
    from lfdtext.robot import default_pad, iiwa, inverse_kinematics

    rng = check_random_state(random_state)
    arm, pad = iiwa(), default_pad()
    dt = 1.0 / rate_hz
    demos = []
    q_prev = None
    for _ in range(n_demos):
        duration = n_loops * seconds_per_loop * rng.uniform(0.92, 1.08)
        n = int(round(duration / dt)) + 1
        tau = np.linspace(0.0, 1.0, n)
        warp = tau + 0.03 * np.sin(2 * np.pi * tau * rng.uniform(0.7, 1.3) + rng.uniform(0, 2 * np.pi))
        warp = (warp - warp[0]) / (warp[-1] - warp[0])
        s = 2 * np.pi * n_loops * warp
        width, height = 0.2 * rng.uniform(0.95, 1.05), 0.1 * rng.uniform(0.95, 1.05)
        uv = np.column_stack([0.5 * width * np.sin(s), 0.5 * height * np.sin(2 * s)])
        uv += np.column_stack([_smooth_noise(rng, n, 5e-4, 3), _smooth_noise(rng, n, 5e-4, 3)])
        q = inverse_kinematics(arm, pad.to_world(uv), q0=q_prev, axes=pad.pen_axis)
        q_prev = q[0]
        demos.append(q)
    return demos, dt, arm, pad


def letter_demonstrations(n_demos: int, letter: str = "G") -> tuple[list[np.ndarray], float]:
    """The first ``n_demos`` real demonstrations of a letter (pen positions)."""
    demos = load_letters2d(letter)
    return [d.copy() for d in demos[:n_demos]], LETTERS2D_DT


def _velocities(q: np.ndarray, dt: float) -> np.ndarray:
    """Forward-difference velocities, so that Euler steps replay the data."""
    v = np.empty_like(q)
    v[:-1] = (q[1:] - q[:-1]) / dt
    v[-1] = v[-2]
    return v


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


class LGPR:
    """Local GP regression baseline: k-means clusters of the inputs, one GP per
    cluster, predictions blended by Gaussian weights of the distance to the
    cluster centres (after Nguyen-Tuong et al., 2008)."""

    def __init__(self, n_clusters: int, random_state: int = 0) -> None:
        self.n_clusters = n_clusters
        self.random_state = random_state

    def fit(self, X: np.ndarray, Y: np.ndarray) -> "LGPR":
        rng = np.random.default_rng(self.random_state)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            centres, labels = kmeans2(X, self.n_clusters, minit="++", rng=rng)
            # Hyperparameters learned once, on a subsample, then shared by the local GPs.
            sub = rng.choice(len(X), size=min(len(X), 120), replace=False)
            hyper = GPR(n_restarts=0, max_iter=40, random_state=0).fit(X[sub], Y[sub])
        ls = np.median(np.atleast_2d(hyper.length_scale_), axis=0)
        sv = float(np.mean(hyper.signal_variance_))
        nv = float(np.mean(hyper.noise_variance_))
        self.centres_, self.models_, self.widths_ = [], [], []
        for c in range(self.n_clusters):
            idx = labels == c
            if idx.sum() < 5:
                continue
            gp = GPR(length_scale=ls, signal_variance=sv, noise_variance=nv,
                     optimize=False).fit(X[idx], Y[idx])
            self.models_.append(gp)
            self.centres_.append(centres[c])
            self.widths_.append(max(float(np.mean(np.sum((X[idx] - centres[c]) ** 2, axis=1))), 1e-12))
        self.centres_ = np.array(self.centres_)
        self.widths_ = np.array(self.widths_)
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        d2 = ((X[:, None, :] - self.centres_[None]) ** 2).sum(axis=2) / self.widths_
        w = np.exp(-0.5 * (d2 - d2.min(axis=1, keepdims=True)))
        w /= w.sum(axis=1, keepdims=True)
        preds = np.stack([m.predict(X) for m in self.models_], axis=1)   # (N, M, D)
        return np.einsum("nm,nmd->nd", w, preds)


def _collapsed(model: GMR, X: np.ndarray, V: np.ndarray) -> bool:
    """Degenerate fit: component means (nearly) on one point, or predicted
    velocities along the data far smaller than the data's."""
    mu = model.gmm_.means_[:, model.in_idx_]
    spread = float(np.mean(np.std(mu, axis=0) / np.maximum(np.std(X, axis=0), 1e-12)))
    speed = np.median(np.linalg.norm(model.predict(X), axis=1)) / np.median(np.linalg.norm(V, axis=1))
    return bool(spread < 0.05 or speed < 0.2)


@dataclass
class _Task:
    name: str
    setting: str
    train: list
    test: np.ndarray
    dt: float
    fk: Callable[[np.ndarray], np.ndarray] | None
    full: Callable[[np.ndarray], np.ndarray] | None = None   # model state -> 7 joint angles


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


def _tasks(scale: str) -> list[_Task]:
    out = []
    demos, dt, arm, pad = figure8_demonstrations(1, 10.0, random_state=1)
    demos, full, fk = _active_joints(demos, arm)
    out.append(_Task("figure8", "one-shot", [demos[0]], demos[0], dt, fk, full))
    demos, dt, arm, pad = figure8_demonstrations(4, 20.0, seconds_per_loop=MULTI_SECONDS_PER_LOOP,
                                                 random_state=2)
    demos, full, fk = _active_joints(demos, arm)
    train, test = _multi_shot(demos, dt, 2.0)
    out.append(_Task("figure8", "multi-shot", train, test, dt, fk, full))
    letters, dtl = letter_demonstrations(4)
    out.append(_Task("letter", "one-shot", [letters[0]], letters[0], dtl, None))
    train, test = _multi_shot(letters, dtl, 5.0)
    out.append(_Task("letter", "multi-shot", train, test, dtl, None))
    return out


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


def _evaluate(task: _Task, Q_list: list[int], n_seeds: int, noise: float, rng: np.random.Generator,
              progress: bool) -> dict[str, Any]:
    X = np.vstack(task.train)
    V = np.vstack([_velocities(q, task.dt) for q in task.train])
    ref = task.test
    n_steps = ref.shape[0]
    span = np.maximum(X.max(axis=0) - X.min(axis=0), 10.0 * max(NOISE_SWEEP))
    low, high = X.min(axis=0) - span, X.max(axis=0) + span   # leaving this box = diverged
    unit = rng.uniform(0.0, 1.0, size=(n_seeds, ref.shape[1]))
    starts = ref[0] + noise * unit
    sweep = {a: ref[0] + a * unit for a in NOISE_SWEEP}
    hold = float(np.mean([_mse(np.repeat(s[None], n_steps, 0), ref) for s in starts]))
    hold_sweep = [float(np.mean([_mse(np.repeat(s[None], n_steps, 0), ref) for s in sweep[a]]))
                  for a in NOISE_SWEEP]
    res: dict[str, Any] = {"Q": list(Q_list), "hold": hold, "mse": {}, "mse_time": {}, "diverged": {},
                           "collapsed": {}, "paths": {}, "models": {}, "sweep": {}}
    kinds = ("GMR", "QGMR", "QGMR-w")
    for kind in kinds:
        res["mse"][kind] = np.full((len(Q_list), n_seeds), np.nan)
        res["mse_time"][kind] = np.full((len(Q_list), n_seeds), np.nan)
        res["diverged"][kind] = np.zeros((len(Q_list), n_seeds), bool)
        res["collapsed"][kind] = np.zeros((len(Q_list), n_seeds), bool)
        res["sweep"][kind] = np.full((len(NOISE_SWEEP), len(Q_list), n_seeds), np.nan)
    res["monotone"] = np.zeros((len(Q_list), n_seeds), bool)
    bar = tqdm(total=len(Q_list) * n_seeds, disable=not progress,
               desc=f"{task.name} {task.setting}")
    for qi, Q in enumerate(Q_list):
        for seed in range(n_seeds):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gmr = GMR(Q, random_state=seed, max_iter=200).fit(X, V)
                qgmr = QGMR(Q, gamma=GAMMA, random_state=seed, max_iter=200).fit(X, V)
            qgmr_w = QGMR.from_gmm(gmr.gmm_, gmr.in_idx_, gmr.out_idx_, gamma=GAMMA)
            res["monotone"][qi, seed] = qgmr.gmm_.monotone_
            for kind, model in zip(kinds, (gmr, qgmr, qgmr_w)):
                path, div = rollout(model.predict_one, starts[seed], n_steps, task.dt, low, high)
                res["diverged"][kind][qi, seed] = div
                res["mse"][kind][qi, seed] = np.inf if div else _mse_aligned(path, ref)
                res["mse_time"][kind][qi, seed] = np.inf if div else _mse(path, ref)
                res["collapsed"][kind][qi, seed] = _collapsed(model, X, V)
                res["paths"][(kind, Q, seed)] = path
                for ai, a in enumerate(NOISE_SWEEP):
                    p_a, div_a = rollout(model.predict_one, sweep[a][seed], n_steps, task.dt, low, high)
                    res["sweep"][kind][ai, qi, seed] = np.inf if div_a else _mse_aligned(p_a, ref)
                if seed == 0:
                    res["models"][(kind, Q)] = model
            bar.update()
    bar.close()
    # LGPR: one fit per cluster number (deterministic k-means seed), as a single number.
    lgpr_mse = []
    for M in sorted({max(2, Q_list[len(Q_list) // 2] // 2)}):
        lg = LGPR(M).fit(X, V)
        path, div = rollout(lambda q: lg.predict(q[None])[0], starts[0], n_steps, task.dt, low, high)
        lgpr_mse.append(np.inf if div else _mse_aligned(path, ref))
        res["paths"][("LGPR", M, 0)] = path
    res["lgpr"] = float(np.min(lgpr_mse))
    res["X"], res["V"], res["ref"], res["starts"], res["train"] = X, V, ref, starts, task.train
    res["hold_sweep"] = hold_sweep
    return res


def _stats(m: np.ndarray) -> tuple[float, float, float, int]:
    finite = m[np.isfinite(m)]
    mean = float(finite.mean()) if finite.size else float("inf")
    sd = float(finite.std(ddof=1)) if finite.size > 1 else 0.0
    return mean, sd, float(np.median(m)), int(np.sum(~np.isfinite(m)))


def _best_q(r: dict[str, Any], kind: str) -> int:
    """Index of the best model size: fewest diverged runs first, then lowest mean MSE
    (so that a size where most runs diverged cannot win on its few survivors)."""
    keys = [(_stats(r["mse"][kind][i])[3], _stats(r["mse"][kind][i])[0], i) for i in range(len(r["Q"]))]
    return min(keys)[2]


def _phi_departure(model: GMR, X: np.ndarray, gammas=(0.5, 1.0, 2.0, 4.0)) -> dict[str, Any]:
    """How far the quantum weights depart from the classical posterior at the data."""
    log_h = model._log_h(X)
    srt = np.sort(log_h, axis=1)
    gap = srt[:, -1] - srt[:, -2] if log_h.shape[1] > 1 else np.full(len(X), np.inf)
    classical = np.exp(log_h)
    tv = {g: 0.5 * np.abs(responsibilities(log_h, g) - classical).sum(axis=1) for g in gammas}
    return {"gap": gap, "tv": tv}


@register("qgmr-experiments", "QGMR vs GMR vs LGPR: one-/multi-shot reproduction of iiwa figure-8s and letters")
def run(scale: str = "default", progress: bool = False) -> Result:
    """Run the twins of Tables II-IV and Figs. 4-7 of Chatzis et al. (2012)."""
    cfg = SETTINGS[scale]
    rng = np.random.default_rng(0)
    result = Result()
    evals = {}
    for task in _tasks(scale):
        Q_list = cfg["Q"] if task.setting == "one-shot" else cfg["Q_multi"]
        r = _evaluate(task, Q_list, cfg["n_seeds"], cfg["noise"], rng, progress)
        r["task"] = task
        evals[(task.name, task.setting)] = r

    # Table II twin (best mean MSE) with the guards.
    rows = []
    for (name, setting), r in evals.items():
        row = [name, setting, f"{r['hold']:.3g}"]
        for kind in ("GMR", "QGMR", "QGMR-w"):
            qi = _best_q(r, kind)
            mean, sd, med, ndiv = _stats(r["mse"][kind][qi])
            ncol = int(r["collapsed"][kind][qi].sum())
            row += [f"{mean:.3g} (±{sd:.2g}) Q={r['Q'][qi]}", f"{med:.3g}", f"{ndiv}/{ncol}"]
        row.append(f"{r['lgpr']:.3g}")
        if name == "figure8":
            pub = PUBLISHED_MSE[setting]
            row.append(f"{pub['GMR'][0]:.2g} / {pub['LGPR'][0]:.3g} / {pub['QGMR'][0]:.2g}")
        else:
            row.append("—")
        rows.append(row)
    result.tables["table2"] = Table(
        ["task", "setting", "hold start (baseline)", "GMR mean (sd)", "GMR median", "GMR div/collapsed",
         "QGMR mean (sd)", "QGMR median", "QGMR div/collapsed",
         "QGMR-w mean (sd)", "QGMR-w median", "QGMR-w div/collapsed", "LGPR",
         "published GMR / LGPR / QGMR (NAO L8)"], rows,
        caption="Twin of Table II: reproduction MSE after DTW alignment at each model's best Q "
                "(fewest diverged runs, then lowest mean); diverged runs are excluded from mean/sd "
                "and counted as infinite in the median; QGMR = trained by (24)-(27) with gamma=2; "
                "QGMR-w = EM-trained GMM with quantum weights (33)")

    # Per-Q detail table.
    rows = []
    for (name, setting), r in evals.items():
        for qi, Q in enumerate(r["Q"]):
            row = [name, setting, Q]
            for kind in ("GMR", "QGMR", "QGMR-w"):
                mean, sd, med, ndiv = _stats(r["mse"][kind][qi])
                row += [f"{mean:.3g}", f"{med:.3g}", ndiv, int(r["collapsed"][kind][qi].sum())]
            row.append(f"{int(r['monotone'][qi].sum())}/{r['monotone'].shape[1]}")
            rows.append(row)
    result.tables["per_q"] = Table(
        ["task", "setting", "Q", "GMR mean", "GMR median", "GMR diverged", "GMR collapsed",
         "QGMR mean", "QGMR median", "QGMR diverged", "QGMR collapsed",
         "QGMR-w mean", "QGMR-w median", "QGMR-w diverged", "QGMR-w collapsed",
         "QGMM training monotone in (23)"], rows,
        caption="MSE per model size Q (mean over non-diverged seeds); last column: QGMM fits "
                "whose approximate log-likelihood (23) never decreased during training")

    # Table IV twin: Student t-tests at the Q where QGMR is best.
    rows = []
    for (name, setting), r in evals.items():
        qi = _best_q(r, "QGMR")
        a, b, c = r["mse"]["GMR"][qi], r["mse"]["QGMR"][qi], r["mse"]["QGMR-w"][qi]
        ok = np.isfinite(a) & np.isfinite(b)
        ok_w = np.isfinite(a) & np.isfinite(c)
        p = float(stats.ttest_ind(a[ok], b[ok]).pvalue) if ok.sum() > 2 else float("nan")
        pw = float(stats.ttest_ind(a[ok_w], c[ok_w]).pvalue) if ok_w.sum() > 2 else float("nan")
        ncol = int(r["collapsed"]["QGMR"][qi].sum())
        better = "QGMR" if np.median(b) < np.median(a) else "GMR"
        if better == "QGMR" and ncol:
            better += f" (but {ncol} collapsed fit(s))"
        pub = f"{PUBLISHED_P[setting]:.1e}" if name == "figure8" else "—"
        rows.append([name, setting, r["Q"][qi], f"{p:.2g}", better, f"{pw:.2g}", pub])
    result.tables["table4"] = Table(
        ["task", "setting", "Q", "p (GMR vs QGMR)", "lower median", "p (GMR vs QGMR-w)",
         "published p (NAO L8)"], rows,
        caption="Twin of Table IV: two-sample Student t-test on the per-seed MSEs (finite runs)")

    # Table III twin: joint and end-effector error of the median-MSE seed.
    rows = []
    for setting in ("one-shot", "multi-shot"):
        r = evals[("figure8", setting)]
        fk = r["task"].fk
        ee_ref = fk(r["ref"])
        row = [setting]
        for kind in ("GMR", "QGMR"):
            qi = _best_q(r, kind)
            m = r["mse"][kind][qi]
            seed = int(np.argsort(np.where(np.isfinite(m), m, np.inf))[len(m) // 2])
            path = r["paths"][(kind, r["Q"][qi], seed)]
            if np.all(np.isfinite(path)):
                # aligned with the demonstration's pen path by DTW, as in the paper
                ee = dtw_align(ee_ref, [fk(path)])[0]
                ee_err = float(np.mean(np.sum((100.0 * (ee - ee_ref)) ** 2, axis=1)))
            else:
                ee_err = float("inf")
            row += [f"{m[seed]:.3g}", f"{ee_err:.3g}"]
        pub = PUBLISHED_EE[setting]
        row += [f"{pub['GMR'][0]:.2g} / {pub['QGMR'][0]:.2g}", f"{pub['GMR'][1]:.3g} / {pub['QGMR'][1]:.3g}"]
        rows.append(row)
    result.tables["table3"] = Table(
        ["setting", "GMR joint MSE (rad²)", "GMR end-effector MSE (cm²)", "QGMR joint MSE (rad²)",
         "QGMR end-effector MSE (cm²)", "published joint GMR / QGMR", "published end-effector GMR / QGMR (cm)"],
        rows, caption="Twin of Table III (figure-8, median seed at each model's best Q)")

    rows = []
    for (name, setting), r in evals.items():
        best = {kind: _best_q(r, kind) for kind in ("GMR", "QGMR", "QGMR-w")}
        for ai, a in enumerate(NOISE_SWEEP):
            row = [name, setting, a, f"{r['hold_sweep'][ai]:.3g}"]
            for kind in ("GMR", "QGMR", "QGMR-w"):
                m = r["sweep"][kind][ai, best[kind]]
                row.append(f"{np.median(m):.3g} ({int(np.sum(~np.isfinite(m)))})")
            rows.append(row)
    result.tables["noise"] = Table(
        ["task", "setting", "start noise a", "hold start", "GMR median (diverged)",
         "QGMR median (diverged)", "QGMR-w median (diverged)"], rows,
        caption="Reproduction MSE (DTW-aligned, median over seeds; diverged runs counted as "
                "infinite) against the amplitude a of the start noise U(0, a), each model at "
                "its best Q of the Table II twin")

    result.data["evals"] = evals
    result.data["phi"] = {k: _phi_departure(r["models"][("GMR", r["Q"][_best_q(r, "GMR")])], r["X"])
                          for k, r in evals.items()}
    result.data["settings"] = cfg
    return result
