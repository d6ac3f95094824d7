"""One family of function approximators (the "One family of function approximators" chapter).

Munzer, Stulp & Sigaud (Sec. 3 and Table 1) write five regression methods as
one representation, a feature-weighted mixture of linear models
(:class:`lfdtext.approximators.MixtureOfLinearModels`). This module fits each
of them to the forcing term of the via-point demonstration
(:meth:`lfdtext.viapoint.ViapointTask.forcing_targets`) and measures

* the Table-1 structure of every fitted model (its activation, whether its
  local models have slopes, which parameter blocks a policy search may
  select), read from ``model_parameters()`` and ``selectable``, and how far
  the model's predictions move when its activation or its lines are written
  as the paper's Table 1 prints them (:func:`table1_gaps`);
* the fit error (root mean square over the demonstration's samples) against
  the number of basis functions, per approximator, and, for the two
  approximators that draw (GMR's EM start, iRFRLS's random features), over
  ten seeds per size (:class:`SeedStudy`);
* the length of the parameter vector per selector, which is what the PIᴮᴮ
  chapter optimises.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._figures import closed, pyplot
from lfdtext.experiments._stats import Interval, mean_interval
from lfdtext.viapoint import ViapointTask, make_approximator

__all__ = [
    "NAMES",
    "TABLE1",
    "Settings",
    "SETTINGS",
    "make_model",
    "Structure",
    "structure",
    "table1_gaps",
    "Table1Row",
    "ErrorRow",
    "SeedStudy",
    "ApproximatorsData",
    "compute",
    "tables",
    "figures",
    "run",
    "plot_fits",
]

#: The approximators of the chapter, in the order of the paper's Table 1.
NAMES = ("LWR", "LWPR", "GMR", "RBFN", "IRFRLS")

#: The paper's Table 1 as printed (Munzer, Stulp & Sigaud 2014, Table 1):
#: activation (``"normalized gaussian"``: :math:`g_d(x) / \sum_k g_k(x)`
#: with :math:`g_d` an unweighted Gaussian; ``"gaussian"``: :math:`g_d(x)`;
#: ``"cosine"``: :math:`\cos(\omega^\top x + \phi)`) and local model
#: (``"line"``: :math:`A_d x + b_d`; ``"constant"``: :math:`b_d`).
TABLE1: dict[str, tuple[str, str]] = {
    "LWR": ("normalized gaussian", "line"), "LWPR": ("normalized gaussian", "line"),
    "GMR": ("normalized gaussian", "line"), "RBFN": ("gaussian", "constant"),
    "IRFRLS": ("cosine", "constant")}


@dataclass(frozen=True)
class Settings:
    """Experiment settings of one scale.

    ``sizes`` are the numbers of basis functions of the error table (LWPR
    chooses its own number: ``lwpr_init_D`` is swept instead); ``figure`` the
    size of each model in the figures; ``seeds`` the seeds of the seed study,
    run for iRFRLS at every size of ``sizes`` and for GMR at ``gmr_seed_sizes``.
    ``lwpr_w_gen`` and ``irfrls_gamma`` are fixed, not tuned here.
    """

    sizes: tuple[int, ...]
    lwpr_init_D: tuple[float, ...]
    lwpr_w_gen: float = 0.2
    irfrls_gamma: float = 5.0
    figure: int = 7
    figure_irfrls: int = 20
    figure_init_D: float = 200.0
    seed: int = 0
    seeds: tuple[int, ...] = tuple(range(10))
    gmr_seed_sizes: tuple[int, ...] = (10, 15)


#: Experiment settings per scale.
SETTINGS: dict[str, Settings] = {
    "default": Settings(sizes=(3, 5, 7, 10, 15), lwpr_init_D=(25.0, 200.0, 1000.0)),
    "full": Settings(sizes=(1, 2, 3, 5, 7, 10, 13, 15, 20, 23),
                     lwpr_init_D=(25.0, 200.0, 500.0, 1000.0, 1200.0),
                     seeds=tuple(range(20)), gmr_seed_sizes=(5, 7, 10, 15, 20)),
}

#: The selectors of the parameter-vector table.
_SELECTORS = ("offsets", "offsets+slopes", "positions+shapes",
              "offsets+slopes+positions+shapes", "offsets+slopes+positions+shapes+priors")


def make_model(name: str, size: float, cfg: Settings, seed: int | None = None) -> Any:
    """An unfitted approximator ``name`` of size ``size`` (for LWPR, ``size`` is ``init_D``).

    Built by :func:`lfdtext.viapoint.make_approximator`, which wraps LWPR (one
    output) in :class:`lfdtext.approximators.PerOutput` (one copy per DMP
    dimension). ``seed`` (default ``cfg.seed``) seeds GMR's EM start and
    iRFRLS's random features.
    """
    settings: dict[str, Callable[[], dict[str, Any]]] = {
        "LWR": lambda: {"n_basis": int(size)},
        "RBFN": lambda: {"n_basis": int(size)},
        "IRFRLS": lambda: {"n_features": int(size), "gamma": cfg.irfrls_gamma},
        "GMR": lambda: {"n_components": int(size), "max_iter": 300},
        "LWPR": lambda: {"w_gen": cfg.lwpr_w_gen, "init_D": float(size)},
    }
    if name not in settings:
        raise ValueError(f"name must be one of {NAMES}, got {name!r}")
    return make_approximator(name, settings[name](), cfg.seed if seed is None else seed)


def _views(model: Any) -> list[dict[str, Any]]:
    """``model_parameters()`` of a model, one per copy of a :class:`PerOutput`."""
    mp = model.model_parameters()
    return mp if isinstance(mp, list) else [mp]


@dataclass(frozen=True)
class Structure:
    """The Table-1 entries of a fitted model, read from its own parameters.

    ``activation``: ``"normalized gaussian"``, ``"gaussian"`` or ``"cosine"``
    (from ``model_parameters()["basis"]``); ``local_model``: ``"line"`` if the
    model has a slopes block, else ``"constant"``; ``blocks``: its selectable
    parameter blocks; ``slopes_zero``: whether every fitted slope is exactly
    0; ``n_basis``: E (of the first output's copy for LWPR).
    """

    activation: str
    local_model: str
    blocks: tuple[str, ...]
    slopes_zero: bool
    n_basis: int


def structure(model: Any) -> Structure:
    """The :class:`Structure` of a fitted model."""
    view = _views(model)[0]
    blocks = tuple(model.selectable)
    return Structure(activation=view["basis"].replace("_", " "),
                     local_model="line" if "slopes" in blocks else "constant",
                     blocks=blocks, slopes_zero=bool(np.all(view["slopes"] == 0.0)),
                     n_basis=int(view["offsets"].shape[0]))


def _mixture(view: dict[str, Any], x: np.ndarray, weighted: bool, centred: bool) -> np.ndarray:
    """Dense evaluation of one model's mixture of local models at the inputs ``x`` (N,).

    ``weighted``: Gaussian activations carry the prior and the normaliser
    :math:`\\pi_e \\mathcal N(x; c_e, \\sigma_e^2)` (GMR's); else plain
    :math:`g_e(x)`. ``centred``: lines :math:`b_e + A_e (x - c_e)`; else
    :math:`A_e x + b_e` with the same stored ``b_e``, ``A_e``.
    """
    b, A = view["offsets"], view["slopes"][:, :, 0]                    # (E, o), (E, o)
    if view["basis"] == "cosine":
        return np.cos(x[:, None] * view["frequencies"][:, 0] + view["phases"]) @ b
    c, s = view["centers"][:, 0], np.abs(view["widths"][:, 0, 0])
    g = np.exp(-0.5 * ((x[:, None] - c) / s) ** 2)                     # (N, E)
    if weighted:
        g = view["priors"] * g / (s * np.sqrt(2 * np.pi))
    if view["basis"] == "normalized_gaussian":
        g = g / g.sum(axis=1, keepdims=True)
    u = x[:, None] - c if centred else np.broadcast_to(x[:, None], g.shape)
    return g @ b + np.einsum("ne,eo->no", g * u, A)


def table1_gaps(model: Any, x: np.ndarray) -> tuple[float, float]:
    """How far a fitted model's predictions move when written as Table 1 prints it.

    The activations and local models compared are those of Eqs.
    :math:numref:`eq-fa-lwr-activation` to :math:numref:`eq-fa-irfrls` of the chapter.

    Returns
    -------
    activation_gap : float
        Max over the inputs ``x`` (N,) and outputs of the absolute difference
        between the prediction and the same local models under Table 1's
        activation (for Gaussians: unweighted
        :math:`g_e` without prior or normaliser).
    line_gap : float
        Max absolute difference between the prediction and the same
        activations with the lines written :math:`A_e x + b_e` with the
        model's stored :math:`b_e` (0 for
        constant local models). The lines are the same family; Table 1's
        offset is :math:`b_e - A_e c_e`.
    """
    pred = np.asarray(model.predict(x[:, None]), float).reshape(x.size, -1)
    weighted = "priors" in model.selectable          # GMR's pi_e N(x; c_e, s_e^2)
    own = np.hstack([_mixture(v, x, weighted, True) for v in _views(model)])
    if not np.allclose(own, pred, rtol=1e-9, atol=1e-9 * np.ptp(pred)):
        raise ValueError("model: its predictions are not the mixture its parameters describe")
    act = np.hstack([_mixture(v, x, False, True) for v in _views(model)])
    line = np.hstack([_mixture(v, x, weighted, False) for v in _views(model)])
    return float(np.abs(act - pred).max()), float(np.abs(line - pred).max())


@dataclass(frozen=True)
class Table1Row:
    """One row of the Table-1 twin: the model's :class:`Structure`, Table 1's
    entries and the gaps of :func:`table1_gaps`."""

    approximator: str
    structure: Structure
    table1_activation: str
    table1_local_model: str
    activation_gap: float
    line_gap: float

    @property
    def activation_as_printed(self) -> bool:
        """The model's activation is Table 1's (gap at rounding level)."""
        return self.activation_gap < 1e-9


@dataclass(frozen=True)
class ErrorRow:
    """Fit error of one (approximator, size): ``size`` is E, or init_D for LWPR;
    ``n_basis`` E per output (of the first output for LWPR)."""

    approximator: str
    size: float
    n_basis: int
    rmse: float


@dataclass(frozen=True)
class SeedStudy:
    """Fit errors of one (approximator, E) over seeds, beside a deterministic reference.

    ``rmse[i]`` is the error with ``seeds[i]``; ``reference`` names the
    approximator it is compared with at the same E (deterministic: one value,
    ``reference_rmse``).
    """

    approximator: str
    size: int
    seeds: tuple[int, ...]
    rmse: np.ndarray
    reference: str
    reference_rmse: float

    @property
    def interval(self) -> Interval:
        """Mean RMSE over the seeds with its 95 % interval."""
        return mean_interval(self.rmse)

    @property
    def n_better(self) -> int:
        """Seeds on which the approximator fits better than the reference."""
        return int(np.sum(self.rmse < self.reference_rmse))


@dataclass(frozen=True)
class ApproximatorsData:
    """What :func:`compute` returns.

    Attributes
    ----------
    settings : Settings
        ``SETTINGS[scale]``.
    phase, targets : ndarray of shape (n,), (n, 2)
        The forcing term's regression data from the via-point demonstration.
    models : dict of str to model
        Each approximator fitted at the figure's size.
    table1 : tuple of Table1Row
        One per model of ``models``.
    errors : tuple of ErrorRow
        One per (approximator, size), seed ``settings.seed``.
    seed_studies : tuple of SeedStudy
        GMR against LWR at ``settings.gmr_seed_sizes``, iRFRLS against RBFN
        at ``settings.sizes``.
    n_parameters : dict of str to dict of str to int or None
        Length of the parameter vector per selector (``None`` when the model
        has no such block), for the models of ``models``.
    """

    settings: Settings
    phase: np.ndarray
    targets: np.ndarray
    models: dict[str, Any]
    table1: tuple[Table1Row, ...]
    errors: tuple[ErrorRow, ...]
    seed_studies: tuple[SeedStudy, ...]
    n_parameters: dict[str, dict[str, int | None]]

    @property
    def structure(self) -> dict[str, Structure]:
        """:class:`Structure` of each model, by name."""
        return {r.approximator: r.structure for r in self.table1}

    def rmse(self, approximator: str) -> dict[float, float]:
        """Fit error by size of one approximator (seed ``settings.seed``)."""
        return {r.size: r.rmse for r in self.errors if r.approximator == approximator}

    def seed_study(self, approximator: str, size: int) -> SeedStudy:
        """The :class:`SeedStudy` of one approximator and size."""
        for s in self.seed_studies:
            if s.approximator == approximator and s.size == size:
                return s
        raise KeyError(f"no seed study of {approximator} at E = {size}")


def _rmse(model: Any, x: np.ndarray, F: np.ndarray) -> float:
    return float(np.sqrt(np.mean((model.predict(x) - F) ** 2)))


class _Fits:
    """Fitted models by (approximator, size, seed), each fitted once."""

    def __init__(self, cfg: Settings, x: np.ndarray, F: np.ndarray) -> None:
        self.cfg, self.x, self.F = cfg, x, F
        self.models: dict[tuple[str, float, int], Any] = {}

    def get(self, name: str, size: float, seed: int | None = None) -> Any:
        key = (name, float(size), self.cfg.seed if seed is None else int(seed))
        if key not in self.models:
            self.models[key] = make_model(name, size, self.cfg, seed=key[2]).fit(self.x, self.F)
        return self.models[key]

    def rmse(self, name: str, size: float, seed: int | None = None) -> float:
        return _rmse(self.get(name, size, seed), self.x, self.F)


def _error_rows(fits: _Fits, progress: bool) -> tuple[ErrorRow, ...]:
    cfg = fits.cfg
    sizes: dict[str, tuple[float, ...]] = {n: tuple(cfg.sizes) for n in NAMES}
    sizes["LWPR"] = tuple(cfg.lwpr_init_D)
    rows = []
    for name in NAMES:
        for size in sizes[name]:
            m = fits.get(name, size)
            rows.append(ErrorRow(name, size, structure(m).n_basis, fits.rmse(name, size)))
            if progress:
                print(f"{name} {size:g}: rmse {rows[-1].rmse:.3g}")
    return tuple(rows)


def _seed_studies(fits: _Fits, progress: bool) -> tuple[SeedStudy, ...]:
    cfg = fits.cfg
    pairs = [("GMR", E, "LWR") for E in cfg.gmr_seed_sizes]
    pairs += [("IRFRLS", E, "RBFN") for E in cfg.sizes]
    out = []
    for name, E, ref in pairs:
        rmse = np.array([fits.rmse(name, E, s) for s in cfg.seeds])
        ref_rmse = fits.rmse(ref, E)
        out.append(SeedStudy(name, int(E), tuple(cfg.seeds), rmse, ref, ref_rmse))
        if progress:
            print(f"{name} E={E} over {len(cfg.seeds)} seeds: {out[-1].interval:.3g}")
    return tuple(out)


def compute(scale: str = "default", progress: bool = False) -> ApproximatorsData:
    """The fits behind the chapter's tables and figures (see :class:`ApproximatorsData`)."""
    cfg = SETTINGS[check_scale(scale)]
    x, F = ViapointTask().forcing_targets()
    fits = _Fits(cfg, x, F)
    models: dict[str, Any] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # EM convergence notes of the larger GMRs
        errors = _error_rows(fits, progress)
        studies = _seed_studies(fits, progress)
        for name in NAMES:
            size = {"IRFRLS": cfg.figure_irfrls, "LWPR": cfg.figure_init_D}.get(
                name, cfg.figure)
            models[name] = fits.get(name, size)
    table1 = []
    n_parameters: dict[str, dict[str, int | None]] = {}
    for name, m in models.items():
        table1.append(Table1Row(name, structure(m), *TABLE1[name], *table1_gaps(m, x)))
        row: dict[str, int | None] = {}
        for sel in _SELECTORS:
            blocks = sel.split("+")
            row[sel] = (m.parameter_vector_size(blocks) if set(blocks) <= set(m.selectable)
                        else None)
        n_parameters[name] = row
    return ApproximatorsData(settings=cfg, phase=x, targets=F, models=models,
                             table1=tuple(table1), errors=errors, seed_studies=studies,
                             n_parameters=n_parameters)


def tables(data: ApproximatorsData) -> dict[str, Table]:
    """``table1`` (the structure of each model beside Table 1), ``errors``,
    ``seeds`` (the seed studies) and ``parameters``."""
    t1_rows: list[Sequence[Any]] = [
        [r.approximator, r.structure.activation,
         "$b_e + A_e (x - c_e)$" if r.structure.local_model == "line" else "$b_e$",
         r.activation_gap, r.line_gap] for r in data.table1]
    t1 = Table(["approximator", "activation", "local model", "activation_gap", "line_gap"],
               t1_rows,
               caption="Table 1 twin: the representation of each fitted model, and how "
                       "far its predictions move (largest change over the samples) under "
                       "Table 1's activation or with its lines written $A_e x + b_e$; "
                       "changes below $10^{-12}$ are rounding",
               labels={"activation_gap": "change, Table 1's $a_e$",
                       "line_gap": "change, lines $A_e x + b_e$"},
               name="tbl-fa-table1")
    rows: list[Sequence[Any]] = [
        [r.approximator, f"init_D={r.size:g}" if r.approximator == "LWPR" else int(r.size),
         r.n_basis, r.rmse] for r in data.errors]
    errs = Table(["approximator", "setting", "E (per output)", "RMSE"], rows,
                 caption="Fit error of the via-point forcing term against the number of "
                         f"bases (seed {data.settings.seed})", name="tbl-fa-errors",
                 max_rows=30)
    srows: list[Sequence[Any]] = [
        [s.approximator, s.size, s.interval.mean, s.interval.low, s.interval.high,
         s.reference_rmse, s.n_better] for s in data.seed_studies]
    seeds = Table(["approximator", "E", "mean RMSE", "95 % low", "95 % high",
                   "reference RMSE", "seeds better"], srows,
                  caption=f"Fit error over {len(data.settings.seeds)} seeds (GMR's EM "
                          "start, iRFRLS's random features) beside the deterministic "
                          "reference at the same E (GMR: LWR; iRFRLS: RBFN)",
                  name="tbl-fa-seeds")
    prow: list[Sequence[Any]] = [[n, *d.values()] for n, d in data.n_parameters.items()]
    params = Table(["approximator", *_SELECTORS], prow,
                   caption="Length of the parameter vector per selector (a dash: the "
                           "model has no such block)", name="tbl-fa-parameters",
                   labels=dict(zip(_SELECTORS, ("offsets", "offsets + slopes",
                                                "positions + shapes", "all but priors",
                                                "all five"))))
    return {"table1": t1, "errors": errs, "seeds": seeds, "parameters": params}


def _activations(view: dict[str, Any], name: str, xs: np.ndarray) -> np.ndarray:
    if view["basis"] == "cosine":
        return np.cos(xs[:, None] * view["frequencies"][:, 0] + view["phases"])
    return _mixture(dict(view, offsets=np.eye(view["offsets"].shape[0]),
                         slopes=np.zeros(view["slopes"].shape[:1] * 2 + (1,))),
                    xs, name == "GMR", True)


def plot_fits(data: ApproximatorsData, names: tuple[str, ...] = NAMES, dim: int = 0) -> Any:
    """One column per approximator of ``names``: data, fit and local models (top),
    activations (bottom); 2.45 in per column."""
    plt = pyplot()
    x, F = data.phase, data.targets
    xs = np.linspace(x.min(), x.max(), 400)
    fig, axes = plt.subplots(2, len(names), figsize=(2.45 * len(names), 4.6), sharex=True,
                             squeeze=False, gridspec_kw=dict(height_ratios=(2, 1)))
    pad = 0.3 * np.ptp(F[:, dim])
    for j, name in enumerate(names):
        model = data.models[name]
        ax, bx = axes[0, j], axes[1, j]
        ax.plot(x, F[:, dim], "k.", ms=4, label="targets")
        ax.plot(xs, model.predict(xs[:, None])[:, dim], "C3", lw=2, label="fit")
        views = _views(model)
        view, k = (views[dim], 0) if len(views) > 1 else (views[0], dim)
        if view["basis"] != "cosine":
            c, s = view["centers"][:, 0], np.abs(view["widths"][:, 0, 0])
            for e in range(c.size):
                seg = np.linspace(c[e] - 1.5 * s[e], c[e] + 1.5 * s[e], 2)
                ax.plot(seg, view["offsets"][e, k] + view["slopes"][e, k, 0] * (seg - c[e]),
                        color="C0", lw=4, alpha=0.35, zorder=1,
                        label="local models" if e == 0 else None)
        bx.plot(xs, _activations(view, name, xs), lw=1)
        ax.set_title("iRFRLS" if name == "IRFRLS" else name, fontsize=10)
        bx.set_xlabel("phase $x$", fontsize=9)
        ax.set_ylim(F[:, dim].min() - pad, F[:, dim].max() + pad)
        for a in (ax, bx):
            a.tick_params(labelsize=9)
    axes[0, 0].set_ylabel(f"forcing term, dim. {dim + 1}", fontsize=9)
    axes[1, 0].set_ylabel("activation $a_e$", fontsize=9)
    axes[0, 0].legend(fontsize=9, loc="lower right")
    fig.tight_layout()
    return fig


def figures(data: ApproximatorsData) -> dict[str, Any]:
    """``fits_lines`` (LWR, LWPR, GMR) and ``fits_constants`` (RBFN, iRFRLS): :func:`plot_fits`."""
    return closed({"fits_lines": plot_fits(data, ("LWR", "LWPR", "GMR")),
                   "fits_constants": plot_fits(data, ("RBFN", "IRFRLS"))})


@register("approximators", "One family of function approximators: Table 1 twin, fit errors")
def run(scale: str = "default", progress: bool = False) -> Result:
    """Run the chapter's experiment.

    Parameters
    ----------
    scale : {"default", "full"}
        ``"default"``: five sizes per approximator and 10 seeds for the seed
        studies (a few seconds); ``"full"``: ten sizes and 20 seeds.
    progress : bool, default False

    Returns
    -------
    Result
        Tables ``table1``, ``errors``, ``seeds`` and ``parameters``; figures
        ``fits_lines`` and ``fits_constants``; ``data`` is the
        :class:`ApproximatorsData` of :func:`compute`.
    """
    data = compute(scale, progress)
    return Result(tables=tables(data), figures=figures(data), data=data)
