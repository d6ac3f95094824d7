"""Time-driven Gaussian mixture regression of handwritten letters (the "GMR" chapter).

A GMM is fitted to ``(t, x, y)`` points of one or several demonstrations of a
letter; conditioning it on time gives the pen position ``(x, y)`` at any ``t``
with a predictive covariance. The experiment measures

* **multi-demonstration learning**: train on all but one demonstration and
  compare the reproduction with the held-out one (several folds and seeds),
  against ``K``;
* **one-shot learning**: train on a single demonstration and compare the
  reproduction with that demonstration and with the others;
* the **predictive covariance** in its two forms (the exact law of total
  covariance and the ``sum_k h_k^2 S_k`` form of Chatzis et al., eq. (6)): its
  size and how often the held-out demonstration falls inside the 2-sigma
  ellipse.

The error of a reproduction ``(x_hat(t), y_hat(t))`` against a demonstration is
the root mean square Euclidean distance over the 200 time steps,
``RMSE = sqrt(mean_t ||p_hat(t) - p(t)||^2)``. Two baselines put the numbers in
context: the mean starting point of the training demonstrations held constant
(a model that has learnt nothing about the shape), and the point-by-point
average of the training demonstrations (which is what a time-driven model can
at best approach when the demonstrations are already aligned in time).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import chi2

from lfdtext.datasets import LETTERS2D_DT, load_letters2d
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._figures import closed, plot_gaussian_ellipses, pyplot as _plt
from lfdtext.experiments._sessions import model_bytes, model_from_bytes
from lfdtext.gmr import GMR
from lfdtext.sweep import run_grid
from lfdtext.validation import check_array, check_int

__all__ = [
    "SETTINGS",
    "demo_points",
    "trajectory_rmse",
    "fit_time_gmr",
    "coverage",
    "plot_rmse_vs_k",
    "plot_bands",
    "plot_covariance_forms",
    "plot_gaussian_ellipses",
    "GMRData",
    "grid",
    "session",
    "run",
    "compute",
    "tables",
    "figures",
]

#: Experiment settings per scale.
SETTINGS: dict[str, dict[str, Any]] = {
    "default": dict(
        letters=("G", "S"),
        k_values=(2, 4, 6, 8, 10, 12, 15),
        n_seeds=3,          # EM seeds per (K, fold)
        n_seeds_one_shot=3,  # EM seeds per K for one-shot learning
        n_folds=3,          # held-out demonstrations: the last n_folds, one at a time
        train_stride=4,     # fit on every 4th time step; predict at all 200
        k_band=10,          # K for the band and covariance figures
        one_shot_demo=0,    # index of the demonstration used for one-shot learning
    ),
    "full": dict(
        letters=("C", "G", "O", "S", "W", "Z"),
        k_values=(1, 2, 3, 4, 6, 8, 10, 12, 15, 20),
        n_seeds=5,          # with leave-one-out: 5 x n_demos fits per K and letter
        n_seeds_one_shot=20,  # as the 20 initialisations of Chatzis et al.'s one-shot runs
        n_folds=None,       # leave-one-out over every demonstration
        train_stride=1,
        k_band=10,
        one_shot_demo=0,
    ),
}


def demo_points(demos: np.ndarray, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Stack demonstrations into time inputs and position outputs.

    Parameters
    ----------
    demos : array_like of shape (n_demos, n_steps, 2)
    stride : int, default 1
        Keep every ``stride``-th time step.

    Returns
    -------
    t : ndarray of shape (n_demos * n_kept, 1)
        Time in seconds (step index times :data:`lfdtext.datasets.LETTERS2D_DT`).
    P : ndarray of shape (n_demos * n_kept, 2)
        Positions ``(x, y)``.
    """
    demos = check_array(demos, "demos", ndim=3)
    stride = check_int(stride, "stride", minimum=1)
    sub = demos[:, ::stride]
    t = np.arange(demos.shape[1])[::stride] * LETTERS2D_DT
    return np.tile(t, sub.shape[0])[:, None], sub.reshape(-1, demos.shape[2])


def trajectory_rmse(pred: np.ndarray, demo: np.ndarray) -> float:
    """Root mean square Euclidean distance between two trajectories of equal length."""
    pred = check_array(pred, "pred")
    demo = check_array(demo, "demo", n_columns=pred.shape[1])
    if pred.shape != demo.shape:
        raise ValueError(f"pred and demo must have the same shape, got {pred.shape} and {demo.shape}")
    return float(np.sqrt(np.mean(np.sum((pred - demo) ** 2, axis=1))))


def fit_time_gmr(demos: np.ndarray, n_components: int, *, stride: int = 1,
                 random_state: int = 0, **kwargs: Any) -> GMR:
    """Fit a time-driven GMR ``t -> (x, y)`` to one or more demonstrations.

    Parameters
    ----------
    demos : array_like of shape (n_demos, n_steps, 2)
    n_components : int
    stride : int, default 1
        Train on every ``stride``-th time step.
    random_state : int, default 0
    **kwargs
        Further :class:`~lfdtext.gmr.GMR` parameters (``n_init``, ``reg_covar``,
        ``cov_type`` ...).
    """
    t, P = demo_points(demos, stride)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return GMR(n_components, random_state=random_state, **kwargs).fit(t, P)


def coverage(mean: np.ndarray, cov: np.ndarray, points: np.ndarray, level: float = 0.9545) -> float:
    """Fraction of ``points`` inside the ``level`` ellipse of ``N(mean_n, cov_n)``.

    ``level=0.9545`` is the probability inside two standard deviations of a
    1-D Gaussian; for 2-D the ellipse is ``(p - m)^T C^{-1} (p - m) <= q`` with
    ``q`` the ``level`` quantile of the chi-square distribution with 2 degrees
    of freedom (about 6.18).
    """
    mean = check_array(mean, "mean")
    points = check_array(points, "points", n_columns=mean.shape[1])
    cov = check_array(cov, "cov", ndim=3)
    diff = points - mean
    maha = np.einsum("ni,ni->n", diff, np.linalg.solve(cov, diff[..., None])[..., 0])
    return float(np.mean(maha <= chi2.ppf(level, df=mean.shape[1])))


@dataclass
class GMRData:
    """What :func:`compute` returns; the per-letter fields are dicts keyed by letter.

    Attributes
    ----------
    settings : dict
        ``SETTINGS[scale]``.
    k_values : ndarray of int
        The numbers of components tried.
    demos : dict of str to ndarray (n_demos, 200, 2)
    multi_rmse : dict of str to ndarray (n_K, n_folds, n_seeds)
        Held-out RMSE of multi-demonstration GMR.
    baseline_start, baseline_mean : dict of str to float
        Held-out RMSE of holding the mean start point / of the mean demonstration.
    one_shot_self, one_shot_others : dict of str to ndarray (n_K, n_seeds_one_shot)
        One-shot GMR's RMSE to its demonstration / mean RMSE to the others.
    one_shot_baseline_start : dict of str to float
        RMSE of holding the one-shot demonstration's start point.
    band : dict of str to dict
        For the last held-out demonstration at ``k_band`` components: ``held``
        (its index), ``k``, ``exact`` and ``phi2`` (predictive mean and
        covariance), ``responsibilities`` and ``model``.
    coverage, mean_std : dict of str to dict of str to float
        Held-out 2-sigma coverage and mean predictive std per covariance form.
    chi2_q : float
        The 95.45 % quantile of chi-squared with 2 degrees of freedom.
    """

    settings: dict
    k_values: np.ndarray
    chi2_q: float
    demos: dict = field(default_factory=dict)
    multi_rmse: dict = field(default_factory=dict)
    baseline_start: dict = field(default_factory=dict)
    baseline_mean: dict = field(default_factory=dict)
    one_shot_self: dict = field(default_factory=dict)
    one_shot_others: dict = field(default_factory=dict)
    one_shot_baseline_start: dict = field(default_factory=dict)
    band: dict = field(default_factory=dict)
    coverage: dict = field(default_factory=dict)
    mean_std: dict = field(default_factory=dict)


@register("gmr", "time-driven GMR of handwritten letters: one-shot and multi-demo RMSE vs K")
def run(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
        dask_address: str | None = None, cache_dir: Any = None) -> Result:
    """Reproduce letters with time-driven GMR and measure the error against ``K``.

    Parameters
    ----------
    scale : {"default", "full"}
        ``"default"``: two letters, 3 held-out demonstrations, 3 seeds, 7 values
        of K (seconds). ``"full"``: six letters, leave-one-out over every
        demonstration with 5 seeds each, 20 seeds for one-shot learning, 10
        values of K from 1 to 20 (several minutes).
    progress : bool, default False
        Show a progress bar.
    n_jobs, dask_address, cache_dir
        Passed to :func:`lfdtext.sweep.run_grid`: joblib workers, a Dask
        scheduler's address, and the folder of finished fits (resumable).

    Returns
    -------
    Result
        Tables ``multi``, ``one_shot``, ``baselines`` and ``covariance``; figures
        ``rmse``, ``bands`` and ``covariance``; ``data`` is the :class:`GMRData`
        of :func:`compute`.
    """
    data = compute(scale, progress, n_jobs=n_jobs, dask_address=dask_address,
                   cache_dir=cache_dir)
    return Result(tables=tables(data), figures=figures(data), data=data)


def _held_out(cfg: dict[str, Any], n_demos: int) -> list[int]:
    n_folds = n_demos if cfg["n_folds"] is None else cfg["n_folds"]
    return list(range(n_demos - n_folds, n_demos))


def grid(scale: str = "default") -> list[dict[str, Any]]:
    """The independent fits of a scale, one dict per :func:`session`.

    ``part`` is ``"multi"`` (train on all demonstrations but ``held``, one K
    and EM seed), ``"one"`` (one-shot, one K and seed) or ``"band"`` (the
    exact and ``phi2`` predictive covariances at ``k_band`` with ``held``
    held out). Every seed is in the point itself.
    """
    cfg = SETTINGS[check_scale(scale)]
    points: list[dict[str, Any]] = []
    for letter in cfg["letters"]:
        held = _held_out(cfg, load_letters2d(letter).shape[0])
        for h in held:
            for k in cfg["k_values"]:
                for s in range(cfg["n_seeds"]):
                    points.append(dict(part="multi", letter=letter, held=h, k=int(k),
                                       random_state=s, stride=int(cfg["train_stride"])))
        for k in cfg["k_values"]:
            for s in range(cfg["n_seeds_one_shot"]):
                points.append(dict(part="one", letter=letter, demo=int(cfg["one_shot_demo"]),
                                   k=int(k), random_state=s))
        for h in held:
            points.append(dict(part="band", letter=letter, held=h, k=int(cfg["k_band"]),
                               random_state=0, stride=int(cfg["train_stride"])))
    return points


def session(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """One fit of :func:`grid` (its seeds are in ``params``; ``seed`` is not used).

    Returns, by ``part``: ``"multi"``: ``rmse`` on the held-out demonstration;
    ``"one"``: ``rmse_self`` and ``rmse_others`` (mean over the other
    demonstrations); ``"band"``: per covariance form ``f`` in ``exact``,
    ``phi2`` the predictive ``mean_f`` and ``cov_f`` at the 200 time steps,
    ``coverage_f`` and ``std_f``, and the fit's ``responsibilities`` and
    ``model`` (its file as bytes, :mod:`lfdtext.experiments._sessions`).
    """
    demos = load_letters2d(params["letter"])
    n_steps = demos.shape[1]
    t_all = np.arange(n_steps)[:, None] * LETTERS2D_DT
    part, k, s = params["part"], int(params["k"]), int(params["random_state"])
    if part == "multi":
        h = params["held"]
        g = fit_time_gmr(np.delete(demos, h, axis=0), k, stride=params["stride"], random_state=s)
        return {"rmse": trajectory_rmse(g.predict(t_all), demos[h])}
    if part == "one":
        one = demos[params["demo"]]
        others = np.delete(demos, params["demo"], axis=0)
        pred = fit_time_gmr(one[None], k, random_state=s).predict(t_all)
        return {"rmse_self": trajectory_rmse(pred, one),
                "rmse_others": float(np.mean([trajectory_rmse(pred, d) for d in others]))}
    if part == "band":
        h = params["held"]
        g = fit_time_gmr(np.delete(demos, h, axis=0), k, stride=params["stride"], random_state=s)
        g2 = GMR.from_gmm(g.gmm_, [0], [1, 2], cov_type="phi2")
        out: dict[str, Any] = {}
        for name, model in (("exact", g), ("phi2", g2)):
            mu, cov = model.predict(t_all, return_cov=True)
            out[f"mean_{name}"], out[f"cov_{name}"] = mu, cov
            out[f"coverage_{name}"] = coverage(mu, cov, demos[h])
            out[f"std_{name}"] = float(np.mean(np.sqrt(np.trace(cov, axis1=1, axis2=2) / 2)))
        out["responsibilities"] = g.responsibilities(t_all)
        out["model"] = model_bytes(g)
        return out
    raise ValueError(f"params['part'] must be one of 'multi', 'one', 'band', got {part!r}")


def compute(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
            dask_address: str | None = None, cache_dir: Any = None) -> GMRData:
    """The fits and errors behind the chapter's tables and figures (see :class:`GMRData`).

    Every fit is a session of :func:`lfdtext.sweep.run_grid` (:func:`grid`,
    :func:`session`); ``n_jobs``, ``dask_address`` and ``cache_dir`` are its
    arguments. The results are the same for any number of workers.
    """
    cfg = SETTINGS[check_scale(scale)]
    ks = np.asarray(cfg["k_values"])
    data = GMRData(settings=dict(cfg), k_values=ks, chi2_q=float(chi2.ppf(0.9545, df=2)))
    rows = run_grid(session, grid(scale), n_jobs=n_jobs, dask_address=dask_address,
                    cache_dir=cache_dir, progress=progress, desc="gmr")
    part = {(r["part"], r["letter"], r.get("held"), r["k"], r["random_state"]): r for r in rows}

    for letter in cfg["letters"]:
        demos = load_letters2d(letter)
        data.demos[letter] = demos
        n_demos, n_steps, _ = demos.shape
        held = _held_out(cfg, n_demos)

        # --- multi-demonstration: train on the others, test on the held-out one
        rmse = np.empty((len(ks), len(held), cfg["n_seeds"]))
        b_start, b_mean = [], []
        for f, h in enumerate(held):
            train = np.delete(demos, h, axis=0)
            b_start.append(trajectory_rmse(np.repeat(train[:, :1].mean(0), n_steps, 0), demos[h]))
            b_mean.append(trajectory_rmse(train.mean(0), demos[h]))
            for i, k in enumerate(ks):
                for s in range(cfg["n_seeds"]):
                    rmse[i, f, s] = part[("multi", letter, h, int(k), s)]["rmse"]
        data.multi_rmse[letter] = rmse
        data.baseline_start[letter] = float(np.mean(b_start))
        data.baseline_mean[letter] = float(np.mean(b_mean))

        # --- one-shot: a single demonstration
        one = demos[cfg["one_shot_demo"]]
        self_err = np.empty((len(ks), cfg["n_seeds_one_shot"]))
        other_err = np.empty_like(self_err)
        for i, k in enumerate(ks):
            for s in range(cfg["n_seeds_one_shot"]):
                r = part[("one", letter, None, int(k), s)]
                self_err[i, s], other_err[i, s] = r["rmse_self"], r["rmse_others"]
        data.one_shot_self[letter], data.one_shot_others[letter] = self_err, other_err
        data.one_shot_baseline_start[letter] = trajectory_rmse(np.repeat(one[:1], n_steps, 0), one)

        # --- predictive covariance: exact vs phi^2 form, held-out coverage
        kb = int(cfg["k_band"])
        bands = [part[("band", letter, h, kb, 0)] for h in held]
        last = bands[-1]
        band: dict[str, Any] = {"held": held[-1], "k": kb}
        for name in ("exact", "phi2"):
            band[name] = (np.asarray(last[f"mean_{name}"]), np.asarray(last[f"cov_{name}"]))
        band["responsibilities"] = np.asarray(last["responsibilities"])
        band["model"] = model_from_bytes(GMR, last["model"])
        data.band[letter] = band
        data.coverage[letter] = {name: float(np.mean([b[f"coverage_{name}"] for b in bands]))
                                 for name in ("exact", "phi2")}
        data.mean_std[letter] = {name: float(np.mean([b[f"std_{name}"] for b in bands]))
                                 for name in ("exact", "phi2")}
    return data


def tables(data: GMRData) -> dict[str, Table]:
    """Tables ``multi``, ``one_shot``, ``baselines`` and ``covariance``."""
    ks, kb = data.k_values, int(data.settings["k_band"])
    multi_rows, one_rows, base_rows, cov_rows = [], [], [], []
    for letter, rmse in data.multi_rmse.items():
        for i, k in enumerate(ks):
            r = rmse[i].ravel()
            multi_rows.append([letter, int(k), float(r.mean()), float(r.std()), float(r.min())])
        self_err, other_err = data.one_shot_self[letter], data.one_shot_others[letter]
        for i, k in enumerate(ks):
            one_rows.append([letter, int(k), float(self_err[i].mean()), float(self_err[i].std()),
                             float(other_err[i].mean())])
        best = int(np.argmin(rmse.mean(axis=(1, 2))))
        base_rows.append([letter, data.demos[letter].shape[0], data.baseline_start[letter],
                          data.baseline_mean[letter], int(ks[best]), float(rmse[best].mean()),
                          data.one_shot_baseline_start[letter]])
        for name in ("exact", "phi2"):
            cov_rows.append([letter, name, kb, data.mean_std[letter][name],
                             data.coverage[letter][name]])
    return {
        "multi": Table(["letter", "K", "mean RMSE", "std", "best"], multi_rows,
                       caption="Multi-demonstration GMR: RMSE against the held-out "
                               "demonstration (over folds and seeds)"),
        "one_shot": Table(["letter", "K", "RMSE to its demo", "std", "RMSE to the others"],
                          one_rows, caption="One-shot GMR (one demonstration): reproduction "
                                            "error, and distance to the other demonstrations"),
        "baselines": Table(
            ["letter", "demos", "start point held", "mean of demos", "best K", "GMR at best K",
             "one-shot start point held"],
            base_rows, caption="Held-out RMSE of the baselines and of GMR at its best K"),
        "covariance": Table(
            ["letter", "cov_type", "K", "mean predictive std", "held-out 2-sigma coverage"],
            cov_rows, caption="Predictive covariance: exact (law of total covariance) vs "
                              "phi^2-weighted form; coverage should be near 0.95"),
    }


def figures(data: GMRData) -> dict[str, Any]:
    """Figures ``rmse``, ``bands`` and ``covariance`` (closed: kept for saving, not shown)."""
    figs = {
        "rmse": plot_rmse_vs_k(data),
        "bands": plot_bands(data),
        "covariance": plot_covariance_forms(data),
    }
    return closed(figs)


# --- plotting ----------------------------------------------------------------

def plot_rmse_vs_k(data: GMRData):
    """Held-out RMSE (mean and std over folds and seeds) and one-shot RMSE against K."""
    plt = _plt()
    d = data
    ks = d.k_values
    letters = list(d.multi_rmse)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    for j, letter in enumerate(letters):
        c = f"C{j}"
        r = d.multi_rmse[letter].reshape(len(ks), -1)
        axes[0].errorbar(ks, r.mean(1), r.std(1), color=c, marker="o", ms=4, capsize=3,
                         label=f"{letter}: GMR")
        axes[0].axhline(d.baseline_mean[letter], color=c, ls="--", lw=1,
                        label=f"{letter}: mean of demos")
        s = d.one_shot_self[letter]
        o = d.one_shot_others[letter]
        axes[1].errorbar(ks, s.mean(1), s.std(1), color=c, marker="o", ms=4, capsize=3,
                         label=f"{letter}: to its demo")
        axes[1].plot(ks, o.mean(1), color=c, ls=":", marker="s", ms=3,
                     label=f"{letter}: to the other demos")
    axes[0].set(xlabel="K", ylabel="RMSE", title="multi-demonstration, held-out demo")
    axes[1].set(xlabel="K", ylabel="RMSE", title="one-shot (a single demonstration)",
                yscale="log")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def plot_bands(data: GMRData, letter: str | None = None):
    """GMR mean and 2-sigma band (exact covariance) over time and in the plane."""
    plt = _plt()
    d = data
    letter = letter or list(d.band)[0]
    band = d.band[letter]
    demos = d.demos[letter]
    mu, cov = band["exact"]
    t = np.arange(demos.shape[1]) * LETTERS2D_DT
    train = np.delete(demos, band["held"], axis=0)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    for j, name in enumerate(("x", "y")):
        ax = axes[j]
        for demo in train:
            ax.plot(t, demo[:, j], color="0.65", lw=0.7)
        ax.plot(t, demos[band["held"], :, j], "k--", lw=1.2, label="held-out demo")
        sd = np.sqrt(cov[:, j, j])
        ax.fill_between(t, mu[:, j] - 2 * sd, mu[:, j] + 2 * sd, color="C0", alpha=0.3,
                        label="±2σ")
        ax.plot(t, mu[:, j], color="C0", lw=2, label="GMR mean")
        ax.set(xlabel="t [s]", ylabel=name, title=f"{name}(t)")
    axes[0].legend(fontsize=8)
    ax = axes[2]
    for demo in train:
        ax.plot(demo[:, 0], demo[:, 1], color="0.65", lw=0.7)
    ax.plot(demos[band["held"], :, 0], demos[band["held"], :, 1], "k--", lw=1.2)
    step = max(1, demos.shape[1] // 25)
    plot_gaussian_ellipses(ax, mu[::step], cov[::step], color="C0", alpha=0.2)
    ax.plot(mu[:, 0], mu[:, 1], color="C0", lw=2)
    ax.set_aspect("equal")
    ax.set(xlabel="x", ylabel="y", title=f"letter {letter}, K = {band['k']}")
    return fig


def plot_covariance_forms(data: GMRData, letter: str | None = None):
    """Exact vs phi^2 predictive standard deviation along time, with the responsibilities."""
    plt = _plt()
    d = data
    letter = letter or list(d.band)[0]
    band = d.band[letter]
    t = np.arange(d.demos[letter].shape[1]) * LETTERS2D_DT
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True, constrained_layout=True,
                             gridspec_kw={"height_ratios": [2, 1]})
    for name, ls in (("exact", "-"), ("phi2", "--")):
        _, cov = band[name]
        for j, coord in enumerate(("x", "y")):
            axes[0].plot(t, np.sqrt(cov[:, j, j]), ls=ls, color=f"C{j}",
                         label=f"σ_{coord} ({name})")
    axes[0].set(ylabel="predictive std", title=f"letter {letter}, K = {band['k']}: "
                                                  "exact vs φ²-weighted covariance")
    axes[0].legend(fontsize=8, ncol=2)
    axes[0].grid(alpha=0.3)
    axes[1].stackplot(t, band["responsibilities"].T, alpha=0.8)
    axes[1].set(xlabel="t [s]", ylabel="h_k(t)", ylim=(0, 1))
    return fig
