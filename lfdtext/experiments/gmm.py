"""Gaussian mixture models of handwritten letters (the "Gaussian mixture models" chapter).

Each demonstration of a letter is a sequence of pen positions ``(x(t), y(t))``
sampled every 0.01 s. Stacking ``(t, x, y)`` over all demonstrations of a
letter gives a cloud of points in three dimensions whose density a GMM
describes. This module fits such GMMs and measures three things:

* the EM log-likelihood per iteration (it must never decrease);
* the final log-likelihood reached from different initialisations
  (k-means++ seeding with k-means, plain k-means, random) over many seeds;
* BIC and AIC against the number of components ``K`` and the ``K`` each picks,
  also as a function of how densely the demonstrations are sampled.

``run`` returns the tables, figures and raw arrays; the plotting helpers draw
the chapter's figures from a :class:`~lfdtext.experiments.Result`.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from lfdtext.datasets import LETTERS2D_DT, load_letters2d
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._figures import closed, plot_gaussian_ellipses, pyplot as _plt
from lfdtext.experiments._sessions import model_bytes, model_from_bytes
from lfdtext.mixture import GMM
from lfdtext.sweep import run_grid
from lfdtext.validation import check_array, check_int

__all__ = [
    "SETTINGS",
    "letter_points",
    "em_trace",
    "bic_elbow",
    "plot_em_curves",
    "plot_init_comparison",
    "plot_model_selection",
    "plot_letter_models",
    "SamplingRow",
    "GMMData",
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
        letters=("G", "S", "C"),
        stride=4,                      # keep every 4th time step (50 per demonstration)
        k_range=tuple(range(1, 16)),   # K for the BIC/AIC sweep
        n_init=1,                      # EM restarts per K in the sweep
        k_em=6,                        # K for the EM curve and the initialisation study
        em_iters=30,                   # iterations shown in the EM curve
        n_seeds=10,                    # seeds per initialisation method
        inits=("kmeans++", "kmeans", "random"),
        init_max_iter=100,             # EM iteration cap in the initialisation study
        stride_letter="G",             # letter for the sampling-density study
        strides=(8, 4, 2),
    ),
    "full": dict(
        letters=("C", "G", "O", "S", "W", "Z"),
        stride=1,
        k_range=tuple(range(1, 21)),
        n_init=3,
        k_em=6,
        em_iters=100,
        n_seeds=50,
        inits=("kmeans++", "kmeans", "random"),
        init_max_iter=100,
        stride_letter="G",
        strides=(8, 4, 2, 1),
    ),
}


def letter_points(letter: str, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """All demonstrations of a letter as ``(t, x, y)`` points.

    Parameters
    ----------
    letter : str
        ``"A"`` ... ``"Z"``.
    stride : int, default 1
        Keep every ``stride``-th time step of each demonstration.

    Returns
    -------
    X : ndarray of shape (n_demos * n_steps, 3)
        Columns ``t`` (seconds), ``x``, ``y``; demonstrations one after the other.
    demos : ndarray of shape (n_demos, 200, 2)
        The full-rate demonstrations, as loaded.
    """
    stride = check_int(stride, "stride", minimum=1, maximum=200)
    demos = load_letters2d(letter)
    if not isinstance(demos, np.ndarray):
        raise ValueError(f"letter must name one letter, got {letter!r}")
    sub = demos[:, ::stride]
    n_demos, n_steps, _ = sub.shape
    t = np.arange(0, demos.shape[1], stride) * LETTERS2D_DT
    X = np.column_stack([np.tile(t, n_demos), sub.reshape(-1, 2)])
    return X, demos


def em_trace(X: np.ndarray, n_components: int, n_iter: int, *,
             init: str = "kmeans++", random_state: int = 0,
             reg_covar: float = 1e-6) -> np.ndarray:
    """Mean log-likelihood per sample after each of the first ``n_iter`` EM iterations.

    A fit with a fixed seed is deterministic, so the first ``m`` iterations of
    a long run are exactly a run with ``max_iter=m``; the trace is read off
    ``lower_bound_`` of fits with ``max_iter = 1 ... n_iter`` (and ``tol=0`` so
    that none stops early).

    Returns
    -------
    ndarray of shape (n_iter,)
    """
    X = check_array(X, "X")
    n_iter = check_int(n_iter, "n_iter", minimum=1)
    out = np.empty(n_iter)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # "did not converge" is the point here
        for m in range(1, n_iter + 1):
            gmm = GMM(n_components, max_iter=m, tol=0.0, init=init,
                      reg_covar=reg_covar, random_state=random_state).fit(X)
            out[m - 1] = gmm.lower_bound_
    return out


def bic_elbow(bic: np.ndarray, k_range: Sequence[int] | np.ndarray,
              fraction: float = 0.05) -> int:
    """Smallest K whose BIC is within ``fraction`` of the total drop from the first K.

    With trajectory data the BIC curve is often nearly flat beyond its elbow, so
    that the exact minimum moves with the sampling rate and with local optima of
    EM. This diagnostic reports where the curve has made ``1 - fraction`` of its
    total improvement ``BIC(K_first) - min BIC``.
    """
    bic = check_array(bic, "bic", ndim=1)
    ks = np.asarray(k_range)
    if ks.shape != bic.shape:
        raise ValueError(f"k_range must have the shape of bic {bic.shape}, got {ks.shape}")
    drop = bic[0] - bic.min()
    return int(ks[np.argmax(bic - bic.min() <= fraction * drop)])


def _fit(X: np.ndarray, k: int, **kw: Any) -> GMM:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return GMM(k, **kw).fit(X)


@dataclass(frozen=True)
class SamplingRow:
    """BIC's choice for one sampling stride of the same demonstrations."""

    letter: str
    stride: int
    n_points: int
    k_bic: int
    k_elbow: int


@dataclass(frozen=True)
class GMMData:
    """What :func:`compute` returns; the per-letter fields are dicts keyed by letter.

    Attributes
    ----------
    scale : str
    stride : int
        Every ``stride``-th time step is fitted.
    k_em : int
        K of the EM curve and of the initialisation study.
    inits : tuple of str
        The initialisations compared.
    n_seeds : int
        Seeds per initialisation.
    init_max_iter : int
        EM iteration cap in the initialisation study.
    k_range : ndarray of int
        The numbers of components of the BIC/AIC sweep.
    points, demos : dict of str to ndarray
        The (t, x, y) points fitted and the demonstrations, shape (n_demos, T, 2).
    em_curves : dict of str to ndarray (em_iters,)
        Mean log-likelihood per EM iteration from k-means++ seeding.
    init_loglik, init_iters : dict of str to ndarray (n_inits, n_seeds)
        Final mean log-likelihood and iterations per initialisation and seed.
    init_converged : dict of str to bool ndarray (n_inits, n_seeds)
    bic, aic, loglik : dict of str to ndarray (len(k_range),)
        The criteria and the total log-likelihood against K.
    k_bic, k_aic, k_elbow : dict of str to int
        K at the BIC and AIC minima, and where 95 % of BIC's gain is reached.
    models : dict of str to dict of int to GMM
        The fitted model per letter and K.
    sampling : tuple of SamplingRow
        BIC's choice against the sampling density.
    """

    scale: str
    stride: int
    k_em: int
    inits: tuple[str, ...]
    n_seeds: int
    init_max_iter: int
    k_range: np.ndarray
    points: dict[str, np.ndarray]
    demos: dict[str, np.ndarray]
    em_curves: dict[str, np.ndarray]
    init_loglik: dict[str, np.ndarray]
    init_iters: dict[str, np.ndarray]
    init_converged: dict[str, np.ndarray]
    bic: dict[str, np.ndarray]
    aic: dict[str, np.ndarray]
    loglik: dict[str, np.ndarray]
    k_bic: dict[str, int]
    k_aic: dict[str, int]
    k_elbow: dict[str, int]
    models: dict[str, dict[int, GMM]]
    sampling: tuple[SamplingRow, ...]


@register("gmm", "GMMs of handwritten letters as (t, x, y): EM, initialisation, BIC/AIC")
def run(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
        dask_address: str | None = None, cache_dir: Any = None) -> Result:
    """Fit GMMs to the 2-D letters and measure EM, initialisation and model selection.

    Parameters
    ----------
    scale : {"default", "full"}
        ``"default"`` subsamples the demonstrations and uses a few letters and
        seeds (seconds); ``"full"`` uses every sample, more letters, seeds and
        restarts (minutes).
    progress : bool, default False
        Show progress bars.
    n_jobs, dask_address, cache_dir
        Passed to :func:`lfdtext.sweep.run_grid`: joblib workers, a Dask
        scheduler's address, and the folder of finished fits (resumable).

    Returns
    -------
    Result
        Tables ``selection``, ``init`` and ``sampling``; figures ``em``,
        ``init``, ``selection`` and ``models``; ``data`` is the :class:`GMMData`
        of :func:`compute`.
    """
    data = compute(scale, progress, n_jobs=n_jobs, dask_address=dask_address,
                   cache_dir=cache_dir)
    return Result(tables=tables(data), figures=figures(data), data=data)


def grid(scale: str = "default") -> list[dict[str, Any]]:
    """The independent fits of a scale, one dict per :func:`session`.

    Each point names its ``part`` (``"em"``: the EM curve of a letter;
    ``"init"``: one initialisation method and seed; ``"k"``: the fit of one
    K for BIC/AIC; ``"sampling"``: one K at one sampling stride) and the
    settings the fit needs. Every seed is in the point itself, so a fit's
    result does not depend on which worker runs it or when.
    """
    cfg = SETTINGS[check_scale(scale)]
    k_em, stride = int(cfg["k_em"]), int(cfg["stride"])
    points: list[dict[str, Any]] = []
    for letter in cfg["letters"]:
        points.append(dict(part="em", letter=letter, stride=stride, k=k_em,
                           n_iter=int(cfg["em_iters"])))
        for init in cfg["inits"]:
            for s in range(cfg["n_seeds"]):
                points.append(dict(part="init", letter=letter, stride=stride, k=k_em, init=init,
                                   random_state=s, max_iter=int(cfg["init_max_iter"])))
        for k in cfg["k_range"]:
            points.append(dict(part="k", letter=letter, stride=stride, k=int(k),
                               n_init=int(cfg["n_init"])))
    for st in cfg["strides"]:
        for k in cfg["k_range"]:
            points.append(dict(part="sampling", letter=cfg["stride_letter"], stride=int(st),
                               k=int(k), n_init=int(cfg["n_init"])))
    return points


def session(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """One fit of :func:`grid` (its seeds are in ``params``; ``seed`` is not used).

    Returns, by ``part``: ``"em"``: ``curve``; ``"init"``: ``loglik``,
    ``n_iter``, ``converged``; ``"k"``: ``bic``, ``aic``, ``loglik`` (total)
    and ``model`` (the GMM's file as bytes, :mod:`lfdtext.experiments._sessions`);
    ``"sampling"``: ``bic`` and ``n_points``.
    """
    X, _ = letter_points(params["letter"], params["stride"])
    part, k = params["part"], int(params["k"])
    if part == "em":
        return {"curve": em_trace(X, k, params["n_iter"], random_state=0)}
    if part == "init":
        g = _fit(X, k, init=params["init"], random_state=params["random_state"],
                 max_iter=params["max_iter"])
        return {"loglik": g.lower_bound_, "n_iter": g.n_iter_, "converged": g.converged_}
    g = _fit(X, k, n_init=params["n_init"], random_state=0)
    if part == "k":
        return {"bic": g.bic(X), "aic": g.aic(X), "loglik": g.score(X) * X.shape[0],
                "model": model_bytes(g)}
    if part == "sampling":
        return {"bic": g.bic(X), "n_points": X.shape[0]}
    raise ValueError(f"params['part'] must be one of 'em', 'init', 'k', 'sampling', got {part!r}")


def _init_study(cfg: dict[str, Any], letter: str, part: dict[tuple[Any, ...], dict[str, Any]]
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Final log-likelihood, iterations and convergence per initialisation and seed."""
    stride, k_em = cfg["stride"], cfg["k_em"]
    ll = np.empty((len(cfg["inits"]), cfg["n_seeds"]))
    its = np.empty_like(ll)
    conv = np.zeros(ll.shape, dtype=bool)
    for i, init in enumerate(cfg["inits"]):
        for s in range(cfg["n_seeds"]):
            r = part[("init", letter, stride, k_em, init, s)]
            ll[i, s], its[i, s], conv[i, s] = r["loglik"], r["n_iter"], r["converged"]
    return ll, its, conv


def compute(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
            dask_address: str | None = None, cache_dir: Any = None) -> GMMData:
    """The fits behind the chapter's tables and figures (see :class:`GMMData`).

    Every fit is a session of :func:`lfdtext.sweep.run_grid` (:func:`grid`,
    :func:`session`); ``n_jobs``, ``dask_address`` and ``cache_dir`` are its
    arguments. The results are the same for any number of workers.
    """
    cfg = SETTINGS[check_scale(scale)]
    k_range = np.asarray(cfg["k_range"])
    rows = run_grid(session, grid(scale), n_jobs=n_jobs, dask_address=dask_address,
                    cache_dir=cache_dir, progress=progress, desc="gmm")
    part: dict[tuple[Any, ...], dict[str, Any]] = {}
    for r in rows:
        key = (r["part"], r["letter"], r["stride"], r["k"], r.get("init"), r.get("random_state"))
        part[key] = r
    stride, k_em = cfg["stride"], cfg["k_em"]
    out: dict[str, dict[str, Any]] = {name: {} for name in (
        "points", "demos", "em_curves", "init_loglik", "init_iters", "init_converged", "bic",
        "aic", "loglik", "k_bic", "k_aic", "k_elbow", "models")}
    for letter in cfg["letters"]:
        out["points"][letter], out["demos"][letter] = letter_points(letter, stride)
        # 1. the EM curve from k-means++ seeding
        out["em_curves"][letter] = np.asarray(
            part[("em", letter, stride, k_em, None, None)]["curve"])
        # 2. initialisations over seeds
        (out["init_loglik"][letter], out["init_iters"][letter],
         out["init_converged"][letter]) = _init_study(cfg, letter, part)
        # 3. BIC / AIC against K
        fits = [part[("k", letter, stride, int(k), None, None)] for k in k_range]
        bic = np.array([f["bic"] for f in fits])
        aic = np.array([f["aic"] for f in fits])
        out["bic"][letter], out["aic"][letter] = bic, aic
        out["loglik"][letter] = np.array([f["loglik"] for f in fits])
        out["k_bic"][letter] = int(k_range[np.argmin(bic)])
        out["k_aic"][letter] = int(k_range[np.argmin(aic)])
        out["k_elbow"][letter] = bic_elbow(bic, k_range)
        out["models"][letter] = {int(k): model_from_bytes(GMM, f["model"])
                                 for k, f in zip(k_range, fits)}
    # 4. how the sampling density moves BIC's choice (the points are not independent)
    letter = cfg["stride_letter"]
    sampling = []
    for st in cfg["strides"]:
        fits = [part[("sampling", letter, st, int(k), None, None)] for k in k_range]
        bic = np.array([f["bic"] for f in fits])
        sampling.append(SamplingRow(letter, int(st), int(fits[0]["n_points"]),
                                    int(k_range[np.argmin(bic)]), bic_elbow(bic, k_range)))
    return GMMData(scale=scale, stride=int(stride), k_em=int(k_em), inits=tuple(cfg["inits"]),
                   n_seeds=int(cfg["n_seeds"]), init_max_iter=int(cfg["init_max_iter"]),
                   k_range=k_range, sampling=tuple(sampling), **out)


def tables(data: GMMData) -> dict[str, Table]:
    """Tables ``selection``, ``init`` and ``sampling``."""
    k_range = data.k_range
    sel_rows: list[Sequence[Any]] = [
        [letter, data.demos[letter].shape[0], data.points[letter].shape[0],
         data.k_bic[letter], data.k_elbow[letter], data.k_aic[letter]]
        for letter in data.points]
    init_rows: list[Sequence[Any]] = []
    for letter, ll in data.init_loglik.items():
        its, conv = data.init_iters[letter], data.init_converged[letter]
        for i, init in enumerate(data.inits):
            init_rows.append([letter, init, float(ll[i].mean()), float(ll[i].std()),
                              float(ll[i].max()), float(its[i].mean()),
                              float(conv[i].mean())])
    return {
        "selection": Table(
            ["letter", "demos", "points N", "K (BIC)", "K (95% of BIC gain)", "K (AIC)"],
            sel_rows, name="tbl-gmm-selection",
            labels={"K (95% of BIC gain)": "K (95 % of BIC gain)"},
            caption=f"Number of components chosen by BIC and AIC over K = "
                    f"{k_range[0]}..{k_range[-1]} (every {data.stride}th time step)."),
        "init": Table(
            ["letter", "init", "mean loglik", "std", "best", "mean iterations",
             "share converged"],
            init_rows, name="tbl-gmm-init",
            caption=f"Final mean log-likelihood per point over {data.n_seeds} seeds, per "
                    f"initialisation, K = {data.k_em} (EM stops when the mean "
                    f"log-likelihood changes by less than $10^{{-6}}$, or after "
                    f"{data.init_max_iter} iterations)."),
        "sampling": Table(
            ["letter", "stride", "points N", "K (BIC)", "K (95% of BIC gain)"],
            [[r.letter, r.stride, r.n_points, r.k_bic, r.k_elbow] for r in data.sampling],
            name="tbl-gmm-sampling", labels={"K (95% of BIC gain)": "K (95 % of BIC gain)"},
            caption="BIC's choice against the sampling density of the same demonstrations "
                    "(one EM seed per K)."),
    }


def figures(data: GMMData) -> dict[str, Any]:
    """Figures ``em``, ``init``, ``selection`` and ``models`` (closed: kept for saving, not
    shown), each at most three panels wide (7.5 in)."""
    figs = {
        "em": plot_em_curves(data),
        "init": plot_init_comparison(data),
        "selection": plot_model_selection(data),
        "models": plot_letter_models(data),
    }
    return closed(figs)


# --- plotting ----------------------------------------------------------------
_LEGEND = 9                                 # pt: the smallest text of the book's figures
_SHORT = {"kmeans++": "k-means++", "kmeans": "k-means", "random": "random"}


def plot_em_curves(data: GMMData) -> Any:
    """EM mean log-likelihood per iteration, one line per letter."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 3.2), constrained_layout=True)
    for letter, curve in data.em_curves.items():
        ax.plot(np.arange(1, curve.size + 1), curve, marker="o", ms=3, label=letter)
    ax.set(xlabel="EM iteration", ylabel="mean log-likelihood per point")
    ax.legend(title="letter", fontsize=_LEGEND, title_fontsize=_LEGEND)
    ax.grid(alpha=0.3)
    return fig


def _panels(n: int) -> tuple[Any, Any]:
    """A row of ``n`` panels (at most three) across the 7.5-in column."""
    if n > 3:
        raise ValueError(f"a book figure has at most 3 panels in a row, got {n} letters")
    return _plt().subplots(1, n, figsize=(7.5, 3.0), constrained_layout=True, squeeze=False)


def plot_init_comparison(data: GMMData) -> Any:
    """Final log-likelihood over seeds for each initialisation (strip plot)."""
    letters = list(data.init_loglik)[:3]
    fig, axes = _panels(len(letters))
    rng = np.random.default_rng(0)
    for ax, letter in zip(axes[0], letters):
        ll = data.init_loglik[letter]
        for i in range(len(data.inits)):
            jitter = rng.uniform(-0.12, 0.12, ll.shape[1])
            ax.plot(i + jitter, ll[i], "o", ms=4, alpha=0.7)
            ax.plot([i - 0.25, i + 0.25], [ll[i].mean()] * 2, "k-", lw=2)
        ax.set_xticks(range(len(data.inits)), [_SHORT.get(n, n) for n in data.inits],
                      rotation=20)
        ax.set_title(f"letter {letter}")
        ax.grid(alpha=0.3, axis="y")
    axes[0, 0].set_ylabel("final mean log-likelihood")
    return fig


def plot_model_selection(data: GMMData) -> Any:
    """BIC and AIC against K for each letter, with the minima marked."""
    letters = list(data.bic)[:3]
    k = data.k_range
    fig, axes = _panels(len(letters))
    for ax, letter in zip(axes[0], letters):
        for name, vals, kbest in (("BIC", data.bic[letter], data.k_bic[letter]),
                                  ("AIC", data.aic[letter], data.k_aic[letter])):
            (line,) = ax.plot(k, vals, marker=".", label=name)
            ax.plot(kbest, vals[list(k).index(kbest)], "o", ms=9, mfc="none",
                    mec=line.get_color(), mew=2)
        ax.axvline(data.k_elbow[letter], color="0.4", ls=":", lw=1.2, label="95 % of gain")
        ax.set(xlabel="K", title=f"letter {letter}")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=_LEGEND)
    axes[0, 0].set_ylabel("criterion (lower is better)")
    return fig


def plot_letter_models(data: GMMData, which: str = "bic") -> Any:
    """Each letter's demonstrations with the 2-sigma ellipses of its chosen GMM in (x, y)."""
    letters = list(data.models)[:3]
    fig, axes = _panels(len(letters))
    for ax, letter in zip(axes[0], letters):
        k = (data.k_bic if which == "bic" else data.k_aic)[letter]
        g = data.models[letter][k]
        for demo in data.demos[letter]:
            ax.plot(demo[:, 0], demo[:, 1], color="0.6", lw=0.7)
        plot_gaussian_ellipses(ax, g.means_[:, 1:], g.covariances_[:, 1:, 1:],
                               color="C0", alpha=0.35)
        ax.plot(g.means_[:, 1], g.means_[:, 2], "k.", ms=5)
        ax.set_aspect("equal")
        ax.set(title=f"{letter}: K = {k} ({which.upper()})", xlabel="x")
    axes[0, 0].set_ylabel("y")
    return fig
