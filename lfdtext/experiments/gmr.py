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
from dataclasses import dataclass
from typing import Any, Sequence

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
    "plot_band_plane",
    "plot_covariance_forms",
    "Band",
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
        n_seeds=1,          # EM seeds per (K, fold)
        n_seeds_one_shot=10,  # EM seeds per K for one-shot learning
        n_folds=10,         # held-out demonstrations: the last n_folds, one at a time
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


@dataclass(frozen=True)
class Band:
    """One fit at ``k_band`` components with one demonstration held out.

    Attributes
    ----------
    held : int
        Index of the held-out demonstration.
    k : int
    exact, phi2 : (ndarray, ndarray)
        Predictive mean (200, 2) and covariance (200, 2, 2) in each form.
    responsibilities : ndarray of shape (200, k)
    model : GMR
        The fitted model (exact covariance).
    """

    held: int
    k: int
    exact: tuple[np.ndarray, np.ndarray]
    phi2: tuple[np.ndarray, np.ndarray]
    responsibilities: np.ndarray
    model: GMR


@dataclass(frozen=True)
class GMRData:
    """What :func:`compute` returns; the per-letter fields are dicts keyed by letter.

    Attributes
    ----------
    scale : str
    k_values : ndarray of int
        The numbers of components tried.
    chi2_q : float
        The 95.45 % quantile of chi-squared with 2 degrees of freedom.
    k_band : int
        The K of the band and covariance figures.
    one_shot_demo : int
        Index of the demonstration one-shot learning is trained on.
    held : dict of str to tuple of int
        The held-out demonstrations (one fold each).
    demos : dict of str to ndarray (n_demos, 200, 2)
    multi_rmse : dict of str to ndarray (n_K, n_folds, n_seeds)
        Held-out RMSE of multi-demonstration GMR.
    baseline_start, baseline_mean : dict of str to ndarray (n_folds,)
        Held-out RMSE of holding the mean start point / of the mean
        demonstration, per fold.
    one_shot_self, one_shot_others : dict of str to ndarray (n_K, n_seeds_one_shot)
        One-shot GMR's RMSE to its demonstration / mean RMSE to the others.
    one_shot_baseline_start : dict of str to float
        RMSE of holding the one-shot demonstration's start point.
    band : dict of str to Band
        The last fold's fit at ``k_band`` components.
    coverage, mean_std : dict of str to dict of str to ndarray (n_folds,)
        Per covariance form (``exact``, ``phi2``) and fold: the held-out
        2-sigma coverage and the mean predictive standard deviation.
    """

    scale: str
    k_values: np.ndarray
    chi2_q: float
    k_band: int
    one_shot_demo: int
    held: dict[str, tuple[int, ...]]
    demos: dict[str, np.ndarray]
    multi_rmse: dict[str, np.ndarray]
    baseline_start: dict[str, np.ndarray]
    baseline_mean: dict[str, np.ndarray]
    one_shot_self: dict[str, np.ndarray]
    one_shot_others: dict[str, np.ndarray]
    one_shot_baseline_start: dict[str, float]
    band: dict[str, Band]
    coverage: dict[str, dict[str, np.ndarray]]
    mean_std: dict[str, dict[str, np.ndarray]]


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
        held = _held_out(cfg, _letter(letter).shape[0])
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


def _mean(model: GMR, t: np.ndarray) -> np.ndarray:
    """The predictive mean of ``model`` at the times ``t`` (N, 1)."""
    return np.asarray(model.predict(t))


def session(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """One fit of :func:`grid` (its seeds are in ``params``; ``seed`` is not used).

    Returns, by ``part``: ``"multi"``: ``rmse`` on the held-out demonstration;
    ``"one"``: ``rmse_self`` and ``rmse_others`` (mean over the other
    demonstrations); ``"band"``: per covariance form ``f`` in ``exact``,
    ``phi2`` the predictive ``mean_f`` and ``cov_f`` at the 200 time steps,
    ``coverage_f`` and ``std_f``, and the fit's ``responsibilities`` and
    ``model`` (its file as bytes, :mod:`lfdtext.experiments._sessions`).
    """
    demos = _letter(params["letter"])
    n_steps = demos.shape[1]
    t_all = np.arange(n_steps)[:, None] * LETTERS2D_DT
    part, k, s = params["part"], int(params["k"]), int(params["random_state"])
    if part == "multi":
        h = params["held"]
        g = fit_time_gmr(np.delete(demos, h, axis=0), k, stride=params["stride"], random_state=s)
        return {"rmse": trajectory_rmse(_mean(g, t_all), demos[h])}
    if part == "one":
        one = demos[params["demo"]]
        others = np.delete(demos, params["demo"], axis=0)
        pred = _mean(fit_time_gmr(one[None], k, random_state=s), t_all)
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


def _multi(demos: np.ndarray, held: list[int], ks: np.ndarray, n_seeds: int, letter: str,
           part: dict[tuple[Any, ...], dict[str, Any]]
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Held-out RMSE (n_K, n_folds, n_seeds) and both baselines (n_folds,) of one letter."""
    n_steps = demos.shape[1]
    rmse = np.empty((len(ks), len(held), n_seeds))
    b_start, b_mean = np.empty(len(held)), np.empty(len(held))
    for f, h in enumerate(held):
        train = np.delete(demos, h, axis=0)
        b_start[f] = trajectory_rmse(np.repeat(train[:, :1].mean(0), n_steps, 0), demos[h])
        b_mean[f] = trajectory_rmse(train.mean(0), demos[h])
        for i, k in enumerate(ks):
            for s in range(n_seeds):
                rmse[i, f, s] = part[("multi", letter, h, int(k), s)]["rmse"]
    return rmse, b_start, b_mean


def _one_shot(ks: np.ndarray, n_seeds: int, letter: str,
              part: dict[tuple[Any, ...], dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """One-shot RMSE to its demonstration and to the others, (n_K, n_seeds) each."""
    self_err = np.empty((len(ks), n_seeds))
    other_err = np.empty_like(self_err)
    for i, k in enumerate(ks):
        for s in range(n_seeds):
            r = part[("one", letter, None, int(k), s)]
            self_err[i, s], other_err[i, s] = r["rmse_self"], r["rmse_others"]
    return self_err, other_err


def compute(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
            dask_address: str | None = None, cache_dir: Any = None) -> GMRData:
    """The fits and errors behind the chapter's tables and figures (see :class:`GMRData`).

    Every fit is a session of :func:`lfdtext.sweep.run_grid` (:func:`grid`,
    :func:`session`); ``n_jobs``, ``dask_address`` and ``cache_dir`` are its
    arguments. The results are the same for any number of workers.
    """
    cfg = SETTINGS[check_scale(scale)]
    ks = np.asarray(cfg["k_values"])
    rows = run_grid(session, grid(scale), n_jobs=n_jobs, dask_address=dask_address,
                    cache_dir=cache_dir, progress=progress, desc="gmr")
    part = {(r["part"], r["letter"], r.get("held"), r["k"], r["random_state"]): r for r in rows}
    kb, one_demo = int(cfg["k_band"]), int(cfg["one_shot_demo"])
    out: dict[str, dict[str, Any]] = {name: {} for name in (
        "held", "demos", "multi_rmse", "baseline_start", "baseline_mean", "one_shot_self",
        "one_shot_others", "one_shot_baseline_start", "band", "coverage", "mean_std")}
    for letter in cfg["letters"]:
        demos = _letter(letter)
        held = _held_out(cfg, demos.shape[0])
        out["held"][letter], out["demos"][letter] = tuple(held), demos
        (out["multi_rmse"][letter], out["baseline_start"][letter],
         out["baseline_mean"][letter]) = _multi(demos, held, ks, cfg["n_seeds"], letter, part)
        out["one_shot_self"][letter], out["one_shot_others"][letter] = _one_shot(
            ks, cfg["n_seeds_one_shot"], letter, part)
        one = demos[one_demo]
        out["one_shot_baseline_start"][letter] = trajectory_rmse(
            np.repeat(one[:1], demos.shape[1], 0), one)
        # --- predictive covariance: exact vs phi^2 form, held-out coverage
        bands = [part[("band", letter, h, kb, 0)] for h in held]
        last = bands[-1]
        out["band"][letter] = Band(
            held=held[-1], k=kb,
            exact=(np.asarray(last["mean_exact"]), np.asarray(last["cov_exact"])),
            phi2=(np.asarray(last["mean_phi2"]), np.asarray(last["cov_phi2"])),
            responsibilities=np.asarray(last["responsibilities"]),
            model=model_from_bytes(GMR, last["model"]))
        for key in ("coverage", "std"):
            out["coverage" if key == "coverage" else "mean_std"][letter] = {
                name: np.array([b[f"{key}_{name}"] for b in bands], dtype=float)
                for name in ("exact", "phi2")}
    return GMRData(scale=scale, k_values=ks, chi2_q=float(chi2.ppf(0.9545, df=2)), k_band=kb,
                   one_shot_demo=one_demo, **out)


def tables(data: GMRData) -> dict[str, Table]:
    """Tables ``multi``, ``one_shot``, ``baselines`` and ``covariance``."""
    ks, kb = data.k_values, data.k_band
    multi_rows: list[Sequence[Any]] = []
    one_rows: list[Sequence[Any]] = []
    base_rows: list[Sequence[Any]] = []
    cov_rows: list[Sequence[Any]] = []
    for letter, rmse in data.multi_rmse.items():
        for i, k in enumerate(ks):
            r = rmse[i].ravel()
            multi_rows.append([letter, int(k), float(r.mean()), float(r.std()), float(r.min())])
        self_err, other_err = data.one_shot_self[letter], data.one_shot_others[letter]
        for i, k in enumerate(ks):
            one_rows.append([letter, int(k), float(self_err[i].mean()), float(self_err[i].std()),
                             float(other_err[i].mean())])
        best = int(np.argmin(rmse.mean(axis=(1, 2))))
        base_rows.append([letter, data.demos[letter].shape[0],
                          float(data.baseline_start[letter].mean()),
                          float(data.baseline_mean[letter].mean()), int(ks[best]),
                          float(rmse[best].mean()), data.one_shot_baseline_start[letter]])
        for name in ("exact", "phi2"):
            cov_rows.append([letter, name, kb, float(data.mean_std[letter][name].mean()),
                             float(data.coverage[letter][name].mean())])
    folds = f"{len(next(iter(data.held.values())))} held-out demonstrations"
    return {
        "multi": Table(["letter", "K", "mean RMSE", "std", "best"], multi_rows,
                       name="tbl-gmr-multi",
                       caption=f"Multi-demonstration GMR: RMSE against the held-out "
                               f"demonstration (mean, standard deviation and best over "
                               f"{folds} and the EM seeds)."),
        "one_shot": Table(["letter", "K", "RMSE to its demo", "std", "RMSE to the others"],
                          one_rows, name="tbl-gmr-one-shot",
                          caption="One-shot GMR (one demonstration): reproduction error "
                                  "(mean and standard deviation over the EM seeds) and mean "
                                  "distance to the other demonstrations."),
        "baselines": Table(
            ["letter", "demos", "start point held", "mean of demos", "best K", "GMR at best K",
             "one-shot start point held"],
            base_rows, name="tbl-gmr-baselines",
            caption=f"Held-out RMSE of the baselines and of GMR at its best K (means over "
                    f"{folds})."),
        "covariance": Table(
            ["letter", "cov_type", "K", "mean predictive std", "held-out 2-sigma coverage"],
            cov_rows, name="tbl-gmr-covariance",
            labels={"cov_type": "covariance", "held-out 2-sigma coverage":
                    "held-out 2σ coverage"},
            caption=f"Predictive covariance, exact (law of total covariance) and "
                    f"φ²-weighted: mean standard deviation and the share of held-out points "
                    f"inside their 2σ ellipse (nominally 0.95), means over {folds}."),
    }


def _letter(letter: str) -> np.ndarray:
    """The demonstrations of one letter, (n_demos, 200, 2)."""
    demos = load_letters2d(letter)
    if not isinstance(demos, np.ndarray):
        raise ValueError(f"letter must name one letter, got {letter!r}")
    return demos


def figures(data: GMRData) -> dict[str, Any]:
    """Figures ``rmse``, ``bands``, ``band_plane`` and ``covariance`` (closed: kept for
    saving, not shown), each at most three panels wide (7.5 in)."""
    figs = {
        "rmse": plot_rmse_vs_k(data),
        "bands": plot_bands(data),
        "band_plane": plot_band_plane(data),
        "covariance": plot_covariance_forms(data),
    }
    return closed(figs)


# --- plotting ----------------------------------------------------------------
_LEGEND = 9                                 # pt: the smallest text of the book's figures


def plot_rmse_vs_k(data: GMRData) -> Any:
    """Held-out RMSE (mean and std over folds and seeds) and one-shot RMSE against K."""
    plt = _plt()
    d = data
    ks = d.k_values
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.6), constrained_layout=True)
    for j, letter in enumerate(d.multi_rmse):
        c = f"C{j}"
        r = d.multi_rmse[letter].reshape(len(ks), -1)
        axes[0].errorbar(ks, r.mean(1), r.std(1), color=c, marker="o", ms=4, capsize=3,
                         label=f"{letter}: GMR")
        axes[0].axhline(d.baseline_mean[letter].mean(), color=c, ls="--", lw=1,
                        label=f"{letter}: mean of demos")
        s = d.one_shot_self[letter]
        o = d.one_shot_others[letter]
        axes[1].errorbar(ks, s.mean(1), s.std(1), color=c, marker="o", ms=4, capsize=3,
                         label=f"{letter}: to its demo")
        axes[1].plot(ks, o.mean(1), color=c, ls=":", marker="s", ms=3,
                     label=f"{letter}: to the others")
    axes[0].set(xlabel="K", ylabel="RMSE", title="held-out demonstration")
    axes[1].set(xlabel="K", ylabel="RMSE", title="one-shot", yscale="log")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=_LEGEND)
    return fig


def plot_bands(data: GMRData, letter: str | None = None) -> Any:
    """GMR mean and 2-sigma band (exact covariance) of x(t) and y(t)."""
    plt = _plt()
    letter = letter or list(data.band)[0]
    band = data.band[letter]
    demos = data.demos[letter]
    mu, cov = band.exact
    t = np.arange(demos.shape[1]) * LETTERS2D_DT
    train = np.delete(demos, band.held, axis=0)
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.2), constrained_layout=True)
    for j, name in enumerate(("x", "y")):
        ax = axes[j]
        for demo in train:
            ax.plot(t, demo[:, j], color="0.65", lw=0.7)
        ax.plot(t, demos[band.held, :, j], "k--", lw=1.2, label="held-out demo")
        sd = np.sqrt(cov[:, j, j])
        ax.fill_between(t, mu[:, j] - 2 * sd, mu[:, j] + 2 * sd, color="C0", alpha=0.3,
                        label="±2σ")
        ax.plot(t, mu[:, j], color="C0", lw=2, label="GMR mean")
        ax.set(xlabel="t [s]", ylabel=name, title=f"{name}(t)")
    axes[0].legend(fontsize=_LEGEND)
    return fig


def plot_band_plane(data: GMRData, letter: str | None = None) -> Any:
    """GMR mean and 2-sigma ellipses (exact covariance) in the plane of the letter."""
    plt = _plt()
    letter = letter or list(data.band)[0]
    band = data.band[letter]
    demos = data.demos[letter]
    mu, cov = band.exact
    train = np.delete(demos, band.held, axis=0)
    fig, ax = plt.subplots(figsize=(4.0, 3.6), constrained_layout=True)
    for demo in train:
        ax.plot(demo[:, 0], demo[:, 1], color="0.65", lw=0.7)
    ax.plot(demos[band.held, :, 0], demos[band.held, :, 1], "k--", lw=1.2)
    step = max(1, demos.shape[1] // 25)
    plot_gaussian_ellipses(ax, mu[::step], cov[::step], color="C0", alpha=0.2)
    ax.plot(mu[:, 0], mu[:, 1], color="C0", lw=2)
    ax.set_aspect("equal")
    ax.set(xlabel="x", ylabel="y", title=f"letter {letter}, K = {band.k}")
    return fig


def plot_covariance_forms(data: GMRData, letter: str | None = None) -> Any:
    """Exact vs phi^2 predictive standard deviation along time, with the responsibilities."""
    plt = _plt()
    letter = letter or list(data.band)[0]
    band = data.band[letter]
    t = np.arange(data.demos[letter].shape[1]) * LETTERS2D_DT
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 4.6), sharex=True, constrained_layout=True,
                             gridspec_kw={"height_ratios": [2, 1]})
    for name, ls, cov in (("exact", "-", band.exact[1]), ("φ²", "--", band.phi2[1])):
        for j, coord in enumerate(("x", "y")):
            axes[0].plot(t, np.sqrt(cov[:, j, j]), ls=ls, color=f"C{j}",
                         label=f"$\\sigma_{coord}$ ({name})")
    axes[0].set(ylabel="predictive std")
    axes[0].legend(fontsize=_LEGEND, ncol=2)
    axes[0].grid(alpha=0.3)
    axes[1].stackplot(t, band.responsibilities.T, alpha=0.8)
    axes[1].set(xlabel="t [s]", ylabel="$h_k(t)$", ylim=(0, 1))
    return fig
