"""Learning inverse dynamics with GPR and multi-task GPR on the real SARCOS arm.

The twin of Yeung & Zhang's experiment (their Figs. 1-14): nMSE per joint
against the number of training examples, for independent GPs per joint
(:class:`~lfdtext.gp.GPR`) and for the multi-task GP
(:class:`~lfdtext.gp.MultiTaskGP`), averaged over several random training
sets per size.

Data. The paper trains on the first 10000 rows of the SARCOS *training* set
and tests on the whole official *test* set (4449 rows). Only the test set is
shipped with the book (:func:`lfdtext.datasets.load_sarcos`), so here its
rows are split once, by a fixed random permutation, into a training pool
(3449 rows) from which the training sets are drawn, and 1000 held-out test
rows (:func:`lfdtext.datasets.sarcos_split`). Because the rows are samples along continuous
trajectories, held-out rows have close neighbours in the pool: this is an
easier, interpolating setting than the paper's, so absolute nMSE values are
not comparable, only the trends. The paper's additional single run on all
10000 training rows cannot be repeated with 4449 rows in all: the ``full``
scale runs the paper's grid (n = 100 to 1100) on the 3449-row pool and no
10000-row run.

Beyond the paper, the learned models drive the feed-forward term of a
simulated iiwa (:func:`compute_iiwa`). Its training torques are MuJoCo's
own (:func:`simulated_torques`: ``mj_inverse`` on the simulated plant, with
dry friction, plus sensor noise), and the models are scored on whole
excitation trajectories that no training row comes from, on independent draws
(:func:`iiwa_draws`, :data:`IIWA_SEED0`) paired by draw (:func:`iiwa_comparison`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
from tqdm import tqdm

from lfdtext._threads import single_blas_thread
from lfdtext.datasets import sarcos_split
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._stats import (MIN_DRAWS, Interval, PairedDifference,
                                        mean_interval, paired_difference)
from lfdtext.experiments._figures import pyplot
from lfdtext.gp import GPR, MultiTaskGP, nmse
from lfdtext.robot import excitation_trajectory, iiwa
from lfdtext.sweep import run_grid
from lfdtext.validation import check_float, check_int, check_random_state, check_rows

if TYPE_CHECKING:
    from lfdtext.robot.model import Arm

__all__ = [
    "SETTINGS", "IIWA_SETTINGS", "NOMINAL_MASS_SCALE",
    "learning_curves", "sarcos_session", "SarcosCurves", "SizeComparison", "size_comparisons", "plot_learning_curves", "IIWA_DT", "simulated_torques",
    "iiwa_dataset",
    "iiwa_residual_models", "nominal_torques",
    "tracking_comparison", "plot_tracking", "SarcosData", "IiwaPlant", "iiwa_plant",
    "IIWA_SEED0", "iiwa_draws", "IiwaDraws", "iiwa_comparison", "IiwaComparison", "IiwaModels", "Tracking", "IiwaData", "MultitaskGPData",
    "compute_sarcos", "compute_iiwa", "run_sarcos", "run_iiwa", "compute", "tables", "figures", "run",
]

#: Experiment settings per scale. Every comparison rests on ``repeats`` = 10
#: independent training sets per size (the fewest a reading of the book rests
#: on). The default scale keeps the two sizes that afford it: one session (the
#: two models on one training set) took 0.9 s at n = 100, 1.4 s at n = 200 and
#: 11 s at n = 400 (one thread, shared machine), so 10 sets at 100 and 200 cost
#: about what 2 sets at 100, 200 and 400 did.
SETTINGS: dict[str, dict[str, Any]] = {
    "default": dict(sizes=(100, 200), repeats=10, n_init=1),
    "full": dict(sizes=tuple(range(100, 1200, 100)), repeats=10, n_init=2),
}


@dataclass(frozen=True)
class SarcosCurves:
    """Test nMSE per joint on every training set of :func:`learning_curves`.

    Attributes
    ----------
    sizes : ndarray of int, shape (S,)
        Training-set sizes.
    gpr, mtgp : ndarray of shape (S, repeats, 7)
        nMSE on the held-out rows of GPR (seven independent GPs) and of the
        multi-task GP.
    mtgp_diagonal : ndarray of shape (S, repeats, 7)
        The multi-task GP's hyperparameters with the off-diagonal entries of
        its task covariance removed (seven GPs sharing its length scales).
    task_correlation : ndarray of shape (S, repeats, 7, 7)
        The multi-task GP's learned task correlation.
    """

    sizes: np.ndarray
    gpr: np.ndarray
    mtgp: np.ndarray
    mtgp_diagonal: np.ndarray
    task_correlation: np.ndarray

    @property
    def repeats(self) -> int:
        """Training sets per size."""
        return int(self.gpr.shape[1])


@dataclass(frozen=True)
class SizeComparison:
    """The readings at one training-set size, over its training sets.

    ``gpr`` and ``mtgp`` are the mean nMSE over the joints (mean and 95 %
    interval over the training sets); ``difference`` is multi-task minus GPR,
    paired by training set (``a_lower``: sets where the multi-task GP is
    better); ``coupling`` is multi-task minus its diagonal-``K^f`` twin (what
    the task coupling adds) and ``lengths`` the twin minus GPR (what one shared
    set of length scales adds).
    """

    n: int
    gpr: Interval
    mtgp: Interval
    difference: PairedDifference
    coupling: PairedDifference
    lengths: PairedDifference


def size_comparisons(curves: SarcosCurves) -> tuple[SizeComparison, ...]:
    """:class:`SizeComparison` per size (needs at least 10 training sets per size)."""
    out = []
    for i, n in enumerate(curves.sizes):
        g, mt, diag = (a[i].mean(axis=1) for a in (curves.gpr, curves.mtgp,
                                                    curves.mtgp_diagonal))
        out.append(SizeComparison(n=int(n), gpr=mean_interval(g), mtgp=mean_interval(mt),
                                  difference=paired_difference(mt, g),
                                  coupling=paired_difference(mt, diag),
                                  lengths=paired_difference(diag, g)))
    return tuple(out)


def learning_curves(sizes: Sequence[int], repeats: int, *, n_init: int = 1,
                    random_state: Any = 0, progress: bool = False, n_jobs: int = 1,
                    dask_address: str | None = None, cache_dir: Any = None
                    ) -> SarcosCurves:
    """nMSE per joint of GPR and multi-task GPR against the training-set size.

    Every (size, repeat) pair is one session of :func:`lfdtext.sweep.run_grid`
    (:func:`sarcos_session`); its training rows and its models' seed are drawn
    here, in grid order, before any session runs, so the result is the same
    whatever the number of workers.

    Parameters
    ----------
    sizes : sequence of int
        Training-set sizes.
    repeats : int
        Random training sets per size (the same sets for both models).
    n_init : int, default 1
        Optimiser starts of each model (``n_init`` of :class:`GPR` and
        :class:`MultiTaskGP`).
    random_state : None, int or Generator
    progress : bool
        Show a progress bar.
    n_jobs, dask_address, cache_dir
        Passed to :func:`lfdtext.sweep.run_grid`: joblib workers, a Dask
        scheduler's address, and the folder of finished sessions (resumable).

    Returns
    -------
    SarcosCurves
    """
    sizes = [check_int(s, "sizes", minimum=2) for s in sizes]
    repeats = check_int(repeats, "repeats", minimum=1)
    n_init = check_int(n_init, "n_init", minimum=1)
    rng = check_random_state(random_state)
    _, _, pool, _ = sarcos_split()
    points = []
    for n in sizes:
        for r in range(repeats):
            idx = rng.choice(pool, n, replace=False)
            seed = int(rng.integers(2**31))
            points.append(dict(n=n, repeat=r, rows=[int(i) for i in idx], fit_seed=seed,
                               n_init=n_init))
    rows = run_grid(sarcos_session, points, n_jobs=n_jobs, dask_address=dask_address,
                    cache_dir=cache_dir, progress=progress, desc="SARCOS GP vs MTGP")
    shape = (len(sizes), repeats)

    def stack(key: str, *tail: int) -> np.ndarray:
        return np.array([r[key] for r in rows], dtype=float).reshape(*shape, *tail)

    return SarcosCurves(sizes=np.array(sizes), gpr=stack("gpr", 7), mtgp=stack("mtgp", 7),
                        mtgp_diagonal=stack("mtgp_diagonal", 7),
                        task_correlation=stack("task_correlation", 7, 7))


def sarcos_session(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """One training set of :func:`learning_curves`: GPR and multi-task GPR on its rows.

    ``params`` holds ``rows`` (indices into the SARCOS rows), ``fit_seed``
    (both models' ``random_state``) and ``n_init``; ``seed`` is not used.
    Runs with one BLAS thread (:func:`lfdtext._threads.single_blas_thread`). Returns the
    test nMSE per joint ``gpr`` and ``mtgp``, ``mtgp_diagonal`` (the multi-task
    hyperparameters with the task covariance made diagonal: seven GPs sharing
    its length scales) and the learned ``task_correlation``.
    """
    X, Y, _, test = sarcos_split()
    idx = np.asarray(params["rows"], dtype=np.intp)
    n_init, fit_seed = int(params["n_init"]), int(params["fit_seed"])
    with single_blas_thread():
        g = GPR(n_init=n_init, random_state=fit_seed).fit(X[idx], Y[idx])
        gpr = nmse(Y[test], g.predict(X[test]))
        mt = MultiTaskGP(n_init=n_init, random_state=fit_seed).fit(X[idx], Y[idx])
        mtgp = nmse(Y[test], mt.predict(X[test]))
        diagonal = np.column_stack([
            GPR(length_scale=mt.length_scale_, signal_variance=mt.task_covariance_[k, k],
                noise_variance=mt.noise_variance_[k], optimize=False)
            .fit(X[idx], Y[idx, k]).predict(X[test]) for k in range(Y.shape[1])])
    return {"gpr": gpr, "mtgp": mtgp, "mtgp_diagonal": nmse(Y[test], diagonal),
            "task_correlation": mt.task_correlation_}


def _mean_and_half_width(e: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Mean over the training sets (axis 1) and the half-width of its 95 % interval."""
    from scipy import stats

    mean = e.mean(axis=1)
    if e.shape[1] < 2:
        return mean, None
    t = stats.t.ppf(0.975, e.shape[1] - 1)
    return mean, t * e.std(axis=1, ddof=1) / np.sqrt(e.shape[1])


def plot_learning_curves(curves: SarcosCurves, joints: Sequence[int] = range(7)) -> Any:
    """One panel per joint, three to a row: mean test nMSE against n, with the
    95 % interval of the mean over the training sets."""
    plt = pyplot()

    joints = list(joints)
    ncol = min(3, len(joints))
    nrow = int(np.ceil((len(joints) + 1) / ncol))        # one panel more for the legend
    fig, axes = plt.subplots(nrow, ncol, figsize=(2.5 * ncol, 2.2 * nrow), squeeze=False)
    n = curves.sizes
    for ax, j in zip(axes.flat, joints):
        for e, label, style in ((curves.gpr, "GPR", "o-"),
                                (curves.mtgp, "multi-task GPR", "s--")):
            mean, half = _mean_and_half_width(e[:, :, j])
            ax.errorbar(n, mean, yerr=half, fmt=style, ms=4, capsize=2, label=label)
        ax.set_title(f"joint {j + 1}", fontsize=10)
        ax.set_yscale("log")
        ax.tick_params(labelsize=9, which="both")
        ax.grid(alpha=0.3, which="both")
    for k, ax in enumerate(axes.flat[:len(joints)]):
        if k + ncol >= len(joints):  # no panel below this one
            ax.set_xlabel("training examples n", fontsize=9)
    for ax in axes[:, 0]:
        ax.set_ylabel("test nMSE", fontsize=9)
    for ax in list(axes.flat)[len(joints):]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    axes.flat[len(joints)].legend(handles, labels, loc="center", fontsize=9, frameon=False)
    fig.tight_layout()
    return fig


def _table(curves: SarcosCurves) -> Table:
    """Mean test nMSE per joint and size (over the training sets), numbers only."""
    rows: list[Sequence[Any]] = []
    for i, n in enumerate(curves.sizes):
        g, mt = curves.gpr[i].mean(axis=0), curves.mtgp[i].mean(axis=0)
        for j in range(g.size):
            rows.append([int(n), j + 1, float(g[j]), float(mt[j]), float(mt[j] / g[j])])
    return Table(["n", "joint", "GPR", "multi-task GPR", "ratio"], rows,
                 labels={"ratio": "multi-task / GPR"},
                 caption=f"SARCOS: test nMSE per joint, mean over {curves.repeats} random "
                         "training sets per size",
                 name="tbl-multitask_gp-sarcos-joints")


def _comparison_table(comparisons: Sequence[SizeComparison]) -> Table:
    """The paired comparison per size: both means and the difference with its interval."""
    rows: list[Sequence[Any]] = [[c.n, c.gpr.mean, c.mtgp.mean, c.difference.difference.mean,
             c.difference.difference.low, c.difference.difference.high,
             c.difference.a_lower] for c in comparisons]
    n_sets = comparisons[0].difference.n if comparisons else 0
    return Table(["n", "GPR", "multi-task GPR", "difference", "low", "high", "mtgp_lower"],
                 rows, formats={"difference": ".2g", "low": ".2g", "high": ".2g"},
                 labels={"difference": "multi-task − GPR", "low": "95 % low",
                         "high": "95 % high", "mtgp_lower": "multi-task better"},
                 caption=f"SARCOS: mean test nMSE over the seven joints, mean over {n_sets} "
                         "training sets per size; the difference is paired by training set, "
                         "with its 95 % interval and the number of sets on which the "
                         "multi-task GP is better",
                 name="tbl-multitask_gp-sarcos")


def _parts_table(comparisons: Sequence[SizeComparison]) -> Table:
    """The two ties of the multi-task GP, each as a paired difference per size."""
    rows: list[Sequence[Any]] = []
    for c in comparisons:
        for part, d in (("task coupling through K^f", c.coupling),
                        ("one shared set of length scales", c.lengths)):
            iv = d.difference
            rows.append([c.n, part, iv.mean, iv.low, iv.high, d.a_lower])
    n_sets = comparisons[0].difference.n if comparisons else 0
    return Table(["n", "tie", "change", "low", "high", "lowers"], rows,
                 formats={"change": ".2g", "low": ".2g", "high": ".2g"},
                 labels={"change": "change of mean nMSE", "low": "95 % low",
                         "high": "95 % high", "lowers": "sets it lowers"},
                 caption=f"SARCOS: what each tie of the multi-task GP does to the mean test "
                         f"nMSE, over {n_sets} training sets per size. Task coupling: the "
                         "multi-task GP against the same hyperparameters with the "
                         "off-diagonal task covariances removed; shared length scales: "
                         "that diagonal twin against GPR's seven sets of length scales",
                 name="tbl-multitask_gp-parts")


@dataclass(frozen=True)
class SarcosData:
    """What :func:`compute_sarcos` returns.

    Attributes
    ----------
    settings : dict of str to object
        ``SETTINGS[scale]``.
    curves : SarcosCurves
        :func:`learning_curves`' result.
    comparisons : tuple of SizeComparison
        :func:`size_comparisons` of the curves (empty below 10 sets per size).
    """

    settings: dict[str, object]
    curves: SarcosCurves
    comparisons: tuple[SizeComparison, ...]


@dataclass(frozen=True)
class IiwaModels:
    """What :func:`iiwa_residual_models` returns.

    Attributes
    ----------
    arm, nominal : Arm
        The true arm and the nominal model (wrong masses, no friction).
    gpr, mtgp : GPR, MultiTaskGP
        The residual models.
    X_train, trajectory_train : ndarray
        The training rows and the trajectory each comes from.
    X_test, Y_test, trajectory_test : ndarray
        The held-out trajectories' rows, torques and trajectory indices.
    nmse : dict of str to ndarray (7,)
        Per-joint nMSE on the held-out trajectories of each feed-forward model.
    nmse_seen : dict of str to ndarray (7,)
        The same for the two learned models on the training trajectories' rows
        not used for training (10 ms neighbours of training rows).
    """

    arm: "Arm"
    nominal: "Arm"
    gpr: GPR
    mtgp: MultiTaskGP
    X_train: np.ndarray
    trajectory_train: np.ndarray
    X_test: np.ndarray
    Y_test: np.ndarray
    trajectory_test: np.ndarray
    nmse: dict[str, np.ndarray]
    nmse_seen: dict[str, np.ndarray]


@dataclass(frozen=True)
class Tracking:
    """What :func:`tracking_comparison` returns: the reference's times and,
    per controller, its :class:`~lfdtext.robot.simulation.TrackingResult`."""

    t: np.ndarray
    results: dict[str, Any]


@dataclass(frozen=True)
class IiwaData:
    """What :func:`compute_iiwa` returns.

    Attributes
    ----------
    settings : dict of str to object
        ``IIWA_SETTINGS[scale]``.
    models : IiwaModels
    tracking : Tracking
    """

    settings: dict[str, object]
    models: IiwaModels
    tracking: Tracking
    draws: IiwaDraws
    comparison: IiwaComparison | None


@dataclass(frozen=True)
class IiwaDraws:
    """What :func:`iiwa_draws` returns: the iiwa study on independent draws.

    Attributes
    ----------
    seeds : ndarray of int, shape (D,)
        The seed of each draw.
    nmse, nmse_seen : dict of str to ndarray (D, 7)
        :attr:`IiwaModels.nmse` and :attr:`IiwaModels.nmse_seen` of each draw.
    ee_rms : dict of str to ndarray (D,)
        Per controller of :func:`tracking_comparison`, the tool's RMS position
        error (m) on the draw's tracked trajectory.
    joint_rms : dict of str to ndarray (D, 7)
        The RMS joint errors (rad) of the same runs.
    own_velocity : ndarray of bool, shape (D, 3)
        For wrist joints 5-7: is the shortest of the joint's GPR length scales
        over the seven velocities that of its own velocity?
    """

    seeds: np.ndarray
    nmse: dict[str, np.ndarray]
    nmse_seen: dict[str, np.ndarray]
    ee_rms: dict[str, np.ndarray]
    joint_rms: dict[str, np.ndarray]
    own_velocity: np.ndarray


@dataclass(frozen=True)
class IiwaComparison:
    """The readings of :class:`IiwaDraws` over its draws (:func:`iiwa_comparison`).

    Attributes
    ----------
    nmse, nmse_seen : dict of str to Interval
        Mean over the joints of each torque model's nMSE on the held-out
        (``nmse``) and on the unused training-trajectory rows (``nmse_seen``).
    ratio : Interval
        Multi-task residual's mean nMSE over GPR's, per draw.
    ee_rms_mm : dict of str to Interval
        Tool RMS error (mm) per controller.
    differences : dict of str to PairedDifference
        Paired by draw: ``"nmse"`` multi-task minus GPR; ``"flattery"`` the
        multi-task GP's held-out minus seen nMSE minus GPR's; tool RMS errors
        ``"gpr-nominal"``, ``"mtgp-nominal"``, ``"gpr-mtgp"``,
        ``"nominal-exact"`` and ``"exact-pd"`` (first controller minus second).
    """

    nmse: dict[str, Interval]
    nmse_seen: dict[str, Interval]
    ratio: Interval
    ee_rms_mm: dict[str, Interval]
    differences: dict[str, PairedDifference]


@dataclass(frozen=True)
class MultitaskGPData:
    """What :func:`compute` returns: both parts of the chapter."""

    sarcos: SarcosData
    iiwa: IiwaData


def compute_sarcos(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
                   dask_address: str | None = None, cache_dir: Any = None) -> SarcosData:
    """Learning curves of GPR and multi-task GPR on SARCOS (Figs. 1-14 twin).

    ``n_jobs``, ``dask_address`` and ``cache_dir`` are passed to
    :func:`lfdtext.sweep.run_grid` (see :func:`learning_curves`).
    """
    s = SETTINGS[check_scale(scale)]
    curves = learning_curves(s["sizes"], s["repeats"], n_init=s["n_init"],
                             random_state=0, progress=progress, n_jobs=n_jobs,
                             dask_address=dask_address, cache_dir=cache_dir)
    comparisons = size_comparisons(curves) if curves.repeats >= MIN_DRAWS else ()
    return SarcosData(settings=dict(s), curves=curves, comparisons=comparisons)


def _sarcos_tables(data: SarcosData) -> dict[str, Table]:
    out = {"sarcos_nmse": _table(data.curves)}
    if data.comparisons:
        out["sarcos_comparison"] = _comparison_table(data.comparisons)
        out["sarcos_parts"] = _parts_table(data.comparisons)
    return out


def run_sarcos(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
               dask_address: str | None = None, cache_dir: Any = None) -> Result:
    """:func:`compute_sarcos` with its table and figure: the multi-task GP fitted with the
    task-covariance gradient of Eq. :math:numref:`eq-mt-grad-kf` against one GPR per joint."""
    data = compute_sarcos(scale, progress, n_jobs=n_jobs, dask_address=dask_address,
                          cache_dir=cache_dir)
    return Result(tables=_sarcos_tables(data),
                  figures={"sarcos_nmse": plot_learning_curves(data.curves)}, data=data)


# --------------------------------------------------------------------------
# beyond the paper: the learned model in the loop of a simulated iiwa
# --------------------------------------------------------------------------
#: Settings of the iiwa experiment per scale: ``n_draws`` independent draws, each
#: with its own excitation trajectories for training and for testing (each
#: ``trajectory_duration`` seconds at 100 Hz), its ``n_train`` training rows drawn from
#: the training trajectories, its own tracked trajectory (``duration`` seconds) and its
#: own optimiser starts (``n_init``). The default ``n_train`` = 100 was set by cost, not
#: by accuracy: on three trial draws (seeds 1000-1002, not reported) one draw's two fits
#: took 0.5-0.7 s at n = 100 and 3.0-4.1 s at n = 250 (one thread), and the multi-task
#: residual's held-out nMSE was 3.3, 3.4 and 5.2 times GPR's at n = 100 against 4.4,
#: 4.4 and 7.0 at n = 250.
IIWA_SETTINGS: dict[str, dict[str, Any]] = {
    "default": dict(n_draws=10, n_train_trajectories=3, n_test_trajectories=2,
                    trajectory_duration=10.0, n_train=100, duration=4.0, n_init=1),
    "full": dict(n_draws=10, n_train_trajectories=8, n_test_trajectories=4,
                 trajectory_duration=10.0, n_train=800, duration=10.0, n_init=2),
}

#: Seed of the first reported iiwa draw; draw ``k`` is seeded ``IIWA_SEED0 + k``. Seed
#: 0 (the draw the chapter's settings were first looked at) and the trial seeds
#: 1000-1002 of :data:`IIWA_SETTINGS` are not among the reported ones.
IIWA_SEED0 = 1

#: Link-mass errors of the nominal rigid-body model (scale on each link's mass and inertia).
NOMINAL_MASS_SCALE = np.array([1.3, 0.7, 1.3, 0.7, 1.3, 0.7, 1.3])

#: Sampling period (s) of the iiwa's excitation data and of the tracked reference.
IIWA_DT = 0.01


def simulated_torques(sim: Any, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The joint torques MuJoCo needs to realise accelerations ``a`` at states ``(q, v)``.

    ``mujoco.mj_inverse`` on the simulated plant with its constraints active:
    rigid-body dynamics, the URDF joint damping and MuJoCo's dry friction
    (``frictionloss``, a soft constraint) — the torques that, applied in the
    simulator, produce exactly ``a`` (MuJoCo's inverse and forward dynamics
    agree to rounding error).

    Parameters
    ----------
    sim : MujocoArm
        The simulated arm (its ``model`` and ``data`` are used).
    q, v, a : ndarray of shape (N, nq)

    Returns
    -------
    ndarray of shape (N, nq)
    """
    from lfdtext.robot.simulation import _mj_inverse_rows   # lazy: it loads MuJoCo

    nq = sim.nq
    Q, V, A = (check_rows(x, name, nq)[0] for x, name in ((q, "q"), (v, "v"), (a, "a")))
    if not Q.shape[0] == V.shape[0] == A.shape[0]:
        raise ValueError(f"q, v and a must have the same number of rows, got "
                         f"{Q.shape[0]}, {V.shape[0]} and {A.shape[0]}")
    return _mj_inverse_rows(sim.model, sim.data, Q, V, A)


def iiwa_dataset(sim: Any, n_trajectories: int, duration: float = 10.0, *,
                 noise_std: float = 0.2, random_state: Any = 0
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured inverse-dynamics rows of the simulated iiwa, trajectory by trajectory.

    Each trajectory is a new random excitation trajectory
    (:func:`lfdtext.robot.excitation_trajectory`, sampled every
    :data:`IIWA_DT`); its torques are :func:`simulated_torques` plus Gaussian
    sensor noise of standard deviation ``noise_std`` (N m).

    Returns
    -------
    X : ndarray of shape (n_trajectories * T, 21)
        Rows ``[q, v, a]``.
    Y : ndarray of shape (n_trajectories * T, 7)
        Measured torques.
    trajectory : ndarray of int, shape (n_trajectories * T,)
        Index of the trajectory each row belongs to.
    """
    n_trajectories = check_int(n_trajectories, "n_trajectories", minimum=1)
    noise_std = check_float(noise_std, "noise_std", minimum=0.0)
    rng = check_random_state(random_state)
    Xs, Ys, ids = [], [], []
    for k in range(n_trajectories):
        _, q, v, a = excitation_trajectory(sim.arm, duration, IIWA_DT, random_state=rng)
        tau = simulated_torques(sim, q, v, a)
        Xs.append(np.hstack([q, v, a]))
        Ys.append(tau + noise_std * rng.standard_normal(tau.shape))
        ids.append(np.full(q.shape[0], k))
    return np.vstack(Xs), np.vstack(Ys), np.concatenate(ids)


def iiwa_residual_models(n_train_trajectories: int = 3, n_test_trajectories: int = 2,
                         n_train: int = 250, *, trajectory_duration: float = 10.0,
                         n_init: int = 1, noise_std: float = 0.2,
                         random_state: Any = 0, plant: IiwaPlant | None = None
                         ) -> IiwaModels:
    """Learn the iiwa's torque residual over a nominal rigid-body model.

    The "true" arm is the MuJoCo plant (:class:`lfdtext.robot.MujocoArm` of
    :func:`lfdtext.robot.iiwa`: rigid body, joint damping, dry friction); its
    measured torques are :func:`iiwa_dataset`'s. The nominal model is the
    Pinocchio arm with wrong link masses (:data:`NOMINAL_MASS_SCALE`) and no
    friction. GPR and the multi-task GP learn ``tau_measured -
    tau_nominal(q, v, a)`` from ``n_train`` rows drawn at random from the
    training trajectories, and are scored on whole held-out trajectories.
    ``plant`` (:func:`iiwa_plant`) reuses arms and simulator built once for
    several draws; by default they are built here and the simulator closed.

    Returns
    -------
    IiwaModels
    """
    n_tr = check_int(n_train_trajectories, "n_train_trajectories", minimum=1)
    n_te = check_int(n_test_trajectories, "n_test_trajectories", minimum=1)
    rng = check_random_state(random_state)
    own = plant is None
    plant = iiwa_plant() if plant is None else plant
    arm, nominal = plant.arm, plant.nominal
    try:
        X, Y, traj = iiwa_dataset(plant.sim, n_tr + n_te, trajectory_duration,
                                  noise_std=noise_std, random_state=rng)
    finally:
        if own:
            plant.sim.close()
    pool = np.flatnonzero(traj < n_tr)
    te = np.flatnonzero(traj >= n_tr)
    n_train = check_int(n_train, "n_train", minimum=2, maximum=pool.size)
    tr = np.sort(rng.choice(pool, n_train, replace=False))
    seen = np.setdiff1d(pool, tr)
    R = Y - nominal_torques(nominal, X)
    seed = int(rng.integers(2**31))
    with single_blas_thread():
        gpr = GPR(n_init=n_init, random_state=seed).fit(X[tr], R[tr])
        mtgp = MultiTaskGP(n_init=n_init, random_state=seed).fit(X[tr], R[tr])
        base = nominal_torques(nominal, X[te])
        scores: dict[str, np.ndarray] = {
            "nominal rigid body": _joint_nmse(Y[te], base),
            "exact rigid body (no friction)": _joint_nmse(Y[te], nominal_torques(arm, X[te])),
            "nominal + GPR": _joint_nmse(Y[te], base + gpr.predict(X[te])),
            "nominal + multi-task GPR": _joint_nmse(Y[te], base + mtgp.predict(X[te])),
        }
        base_seen = nominal_torques(nominal, X[seen])
        seen_scores: dict[str, np.ndarray] = {
            "nominal + GPR": _joint_nmse(Y[seen], base_seen + gpr.predict(X[seen])),
            "nominal + multi-task GPR": _joint_nmse(Y[seen], base_seen + mtgp.predict(X[seen])),
        }
    return IiwaModels(arm=arm, nominal=nominal, gpr=gpr, mtgp=mtgp, X_train=X[tr],
                      trajectory_train=traj[tr], X_test=X[te], Y_test=Y[te],
                      trajectory_test=traj[te], nmse=scores, nmse_seen=seen_scores)


@dataclass(frozen=True)
class IiwaPlant:
    """The arms and the simulator of the iiwa study, built once for all draws:
    the true arm, the nominal model (:data:`NOMINAL_MASS_SCALE`) and the
    MuJoCo plant of the true arm (a :class:`~lfdtext.robot.simulation.MujocoArm`)."""

    arm: "Arm"
    nominal: "Arm"
    sim: Any


def iiwa_plant() -> IiwaPlant:
    """:class:`IiwaPlant` of :func:`lfdtext.robot.iiwa` (close its ``sim`` when done)."""
    # lazy: MuJoCo (with its GL set-up) is loaded only by the experiments that simulate
    from lfdtext.robot.simulation import MujocoArm   # lazy: it loads MuJoCo

    arm = iiwa()
    return IiwaPlant(arm=arm, nominal=arm.with_mass_scale(NOMINAL_MASS_SCALE),
                     sim=MujocoArm(arm))


def _joint_nmse(y_true: np.ndarray, y_pred: np.ndarray) -> np.ndarray:
    """:func:`lfdtext.gp.nmse` per joint, as an array."""
    return np.asarray(nmse(y_true, y_pred), dtype=float)


def nominal_torques(arm: Any, X: np.ndarray) -> np.ndarray:
    """Rigid-body inverse dynamics of ``arm`` for SARCOS-style rows ``[q, v, a]``."""
    nq = arm.nq
    return np.asarray(arm.inverse_dynamics(X[:, :nq], X[:, nq:2 * nq], X[:, 2 * nq:]))


def tracking_comparison(models: IiwaModels, duration: float = 4.0,
                        random_state: Any = 123, sim: Any = None) -> Tracking:
    """Track one unseen excitation trajectory in MuJoCo with five feed-forward terms.

    Controllers: PD alone; PD + exact rigid-body model (true masses, no
    friction), as a reference; PD + nominal rigid-body model (wrong masses);
    PD + nominal + GPR residual; PD + nominal + multi-task GPR residual. The
    feed-forward torque is computed on the reference trajectory. ``sim``: a
    :class:`~lfdtext.robot.simulation.MujocoArm` of ``models.arm`` to reuse
    (kept open); by default one is built here and closed.

    Returns
    -------
    Tracking
    """
    # lazy: MuJoCo (with its GL set-up) is loaded only by the experiments that simulate
    from lfdtext.robot.simulation import MujocoArm   # lazy: it loads MuJoCo

    arm, nominal = models.arm, models.nominal
    gpr, mtgp = models.gpr, models.mtgp
    t, q, v, a = excitation_trajectory(arm, duration, IIWA_DT, random_state=random_state)

    def with_residual(model: Any) -> Any:
        def ff(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
            X = np.hstack([q, v, a])
            return nominal_torques(nominal, X) + model.predict(X)
        return ff

    controllers = {
        "PD": None,
        "PD + exact rigid body": lambda q, v, a: arm.inverse_dynamics(q, v, a),
        "PD + nominal rigid body": lambda q, v, a: nominal.inverse_dynamics(q, v, a),
        "PD + nominal + GPR": with_residual(gpr),
        "PD + nominal + multi-task GPR": with_residual(mtgp),
    }
    own = sim is None
    sim = MujocoArm(arm) if sim is None else sim
    try:
        with single_blas_thread():
            results = {name: sim.track(t, q, v, a, feedforward=ff)
                       for name, ff in controllers.items()}
    finally:
        if own:
            sim.close()
    return Tracking(t=t, results=results)


def plot_tracking(tracking: Tracking) -> Any:
    """Tool-position error over time (top) and RMS joint error per joint (bottom),
    per controller."""
    plt = pyplot()

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.2, 6.4))
    res = tracking.results
    width = 0.8 / len(res)
    for i, (name, r) in enumerate(res.items()):
        ax1.semilogy(r.t, 1e3 * np.maximum(r.ee_error, 1e-6), lw=1.2, label=name)
        ax2.bar(np.arange(1, 8) + (i - (len(res) - 1) / 2) * width, 1e3 * r.joint_rms,
                width=width, label=name)
    ax1.set_xlabel("time (s)", fontsize=10)
    ax1.set_ylabel("tool position error (mm)", fontsize=10)
    ax1.set_ylim(bottom=0.1)
    ax1.grid(alpha=0.3, which="both")
    ax1.legend(fontsize=9, ncol=2, loc="upper center", bbox_to_anchor=(0.5, 1.32),
               frameon=False)
    ax2.set_yscale("log")
    ax2.set_xlabel("joint", fontsize=10)
    ax2.set_ylabel("RMS joint error (mrad)", fontsize=10)
    ax2.grid(alpha=0.3, axis="y", which="both")
    for ax in (ax1, ax2):
        ax.tick_params(labelsize=9, which="both")
    fig.tight_layout()
    return fig


def _nmse_table(scores: dict[str, np.ndarray], n_draws: int = 1) -> Table:
    """nMSE per joint and torque model (``scores``: one draw's, or a mean over
    ``n_draws`` draws)."""
    names = list(scores)
    rows: list[Sequence[Any]] = [[str(j + 1), *[float(scores[k][j]) for k in names]]
                                 for j in range(7)]
    rows.append(["mean", *[float(np.mean(scores[k])) for k in names]])
    over = "" if n_draws == 1 else f", mean over {n_draws} draws"
    return Table(["joint", *names], rows,
                 caption="iiwa: nMSE of the predicted joint torques on the held-out "
                         f"trajectories, per torque model{over}",
                 name="tbl-multitask_gp-iiwa-nmse")


def _iiwa_draw(plant: IiwaPlant, s: dict[str, Any], seed: int
               ) -> tuple[IiwaModels, Tracking]:
    """One draw of the iiwa study: its data, residual models and tracking run."""
    models = iiwa_residual_models(s["n_train_trajectories"], s["n_test_trajectories"],
                                  s["n_train"], trajectory_duration=s["trajectory_duration"],
                                  n_init=s["n_init"], plant=plant,
                                  random_state=np.random.default_rng([seed, 0]))
    tracking = tracking_comparison(models, duration=s["duration"], sim=plant.sim,
                                   random_state=np.random.default_rng([seed, 1]))
    return models, tracking


def iiwa_draws(seeds: Sequence[int], settings: dict[str, Any], *, progress: bool = False
               ) -> tuple[IiwaDraws, IiwaModels, Tracking]:
    """The iiwa study (:func:`iiwa_residual_models`, :func:`tracking_comparison`) on one
    independent draw per seed: its own data, training rows, optimiser starts and
    tracked trajectory. The arms and the simulator are built once (:func:`iiwa_plant`).

    Returns
    -------
    draws : IiwaDraws
    models, tracking
        The first draw's, for its figure.
    """
    seeds = [check_int(k, "seeds", minimum=0) for k in seeds]
    if not seeds:
        raise ValueError("seeds must hold at least one seed")
    plant = iiwa_plant()
    runs = []
    try:
        for seed in tqdm(seeds, disable=not progress, desc="iiwa draws"):
            runs.append(_iiwa_draw(plant, settings, seed))
    finally:
        plant.sim.close()
    mods, tracks = [r[0] for r in runs], [r[1] for r in runs]
    own = np.array([[int(np.argmin(m.gpr.length_scale_[j, 7:14])) == j for j in (4, 5, 6)]
                    for m in mods])
    draws = IiwaDraws(
        seeds=np.array(seeds), own_velocity=own,
        nmse={k: np.array([m.nmse[k] for m in mods]) for k in mods[0].nmse},
        nmse_seen={k: np.array([m.nmse_seen[k] for m in mods]) for k in mods[0].nmse_seen},
        ee_rms={k: np.array([float(t.results[k].ee_rms) for t in tracks])
                for k in tracks[0].results},
        joint_rms={k: np.array([t.results[k].joint_rms for t in tracks])
                   for k in tracks[0].results})
    return draws, mods[0], tracks[0]


_GPR, _MTGP = "nominal + GPR", "nominal + multi-task GPR"
_PAIRS = {"gpr-nominal": ("PD + nominal + GPR", "PD + nominal rigid body"),
          "mtgp-nominal": ("PD + nominal + multi-task GPR", "PD + nominal rigid body"),
          "gpr-mtgp": ("PD + nominal + GPR", "PD + nominal + multi-task GPR"),
          "nominal-exact": ("PD + nominal rigid body", "PD + exact rigid body"),
          "exact-pd": ("PD + exact rigid body", "PD")}


def iiwa_comparison(draws: IiwaDraws) -> IiwaComparison:
    """:class:`IiwaComparison` of the draws (at least 10)."""
    mean = {k: v.mean(axis=1) for k, v in draws.nmse.items()}
    seen = {k: v.mean(axis=1) for k, v in draws.nmse_seen.items()}
    ee = {k: 1e3 * v for k, v in draws.ee_rms.items()}
    diffs = {name: paired_difference(ee[a], ee[b]) for name, (a, b) in _PAIRS.items()}
    diffs["nmse"] = paired_difference(mean[_MTGP], mean[_GPR])
    diffs["flattery"] = paired_difference(mean[_MTGP] - seen[_MTGP], mean[_GPR] - seen[_GPR])
    return IiwaComparison(nmse={k: mean_interval(v) for k, v in mean.items()},
                          nmse_seen={k: mean_interval(v) for k, v in seen.items()},
                          ratio=mean_interval(mean[_MTGP] / mean[_GPR]),
                          ee_rms_mm={k: mean_interval(v) for k, v in ee.items()},
                          differences=diffs)


def _draws_tracking_table(c: IiwaComparison, n_draws: int) -> Table:
    """Tool RMS error per controller over the draws, with its 95 % interval."""
    rows: list[Sequence[Any]] = [[name, iv.mean, iv.low, iv.high]
                                 for name, iv in c.ee_rms_mm.items()]
    return Table(["controller", "tool RMS (mm)", "low", "high"], rows,
                 labels={"low": "95 % low", "high": "95 % high"},
                 caption=f"iiwa in MuJoCo: the tool's RMS tracking error of an unseen "
                         f"trajectory, mean over {n_draws} draws (each with its own data, "
                         "fits and tracked trajectory) with its 95 % interval",
                 name="tbl-multitask_gp-iiwa-tracking")


def _draws_nmse_table(c: IiwaComparison, n_draws: int) -> Table:
    """Mean torque nMSE per model over the draws, held-out and seen rows."""
    rows: list[Sequence[Any]] = []
    for name, iv in c.nmse.items():
        seen = c.nmse_seen.get(name)
        rows.append([name, iv.mean, iv.low, iv.high, None if seen is None else seen.mean])
    return Table(["model", "nMSE", "low", "high", "seen"], rows,
                 labels={"nMSE": "held-out nMSE", "low": "95 % low", "high": "95 % high",
                         "seen": "nMSE, unused training rows"},
                 caption=f"iiwa: torque nMSE (mean over the joints) on the held-out "
                         f"trajectories, mean over {n_draws} draws with its 95 % interval, "
                         "and on the training trajectories' unused rows (a dash: the "
                         "rigid-body models learn nothing, so it is not computed)",
                 name="tbl-multitask_gp-iiwa-models")


def compute_iiwa(scale: str = "default", progress: bool = False) -> IiwaData:
    """Residual GPR / multi-task GPR on the iiwa and their use in computed-torque tracking,
    on ``n_draws`` draws seeded from :data:`IIWA_SEED0`."""
    s = IIWA_SETTINGS[check_scale(scale)]
    seeds = range(IIWA_SEED0, IIWA_SEED0 + int(s["n_draws"]))
    draws, models, tracking = iiwa_draws(seeds, s, progress=progress)
    comparison = iiwa_comparison(draws) if len(draws.seeds) >= MIN_DRAWS else None
    return IiwaData(settings=dict(s), models=models, tracking=tracking, draws=draws,
                    comparison=comparison)


def _iiwa_tables(data: IiwaData) -> dict[str, Table]:
    n = len(data.draws.seeds)
    out = {"iiwa_nmse": _nmse_table({k: v.mean(axis=0) for k, v in data.draws.nmse.items()},
                                    n)}
    if data.comparison is not None:
        out["iiwa_models"] = _draws_nmse_table(data.comparison, n)
        out["iiwa_tracking"] = _draws_tracking_table(data.comparison, n)
    return out


def run_iiwa(scale: str = "default", progress: bool = False) -> Result:
    """:func:`compute_iiwa` with its tables and figure (the figure: the first draw)."""
    data = compute_iiwa(scale, progress)
    return Result(tables=_iiwa_tables(data),
                  figures={"iiwa_tracking": plot_tracking(data.tracking)}, data=data)


def compute(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
            dask_address: str | None = None, cache_dir: Any = None) -> MultitaskGPData:
    """Both parts of the chapter: :func:`compute_sarcos` and :func:`compute_iiwa`.

    The SARCOS grid runs through :func:`lfdtext.sweep.run_grid` with
    ``n_jobs``, ``dask_address`` and ``cache_dir``; the iiwa study runs here.
    """
    sarcos = compute_sarcos(scale, progress, n_jobs=n_jobs, dask_address=dask_address,
                            cache_dir=cache_dir)
    return MultitaskGPData(sarcos=sarcos, iiwa=compute_iiwa(scale, progress))


def tables(data: MultitaskGPData) -> dict[str, Table]:
    """Tables ``sarcos_nmse``, ``sarcos_comparison`` and ``sarcos_parts`` (with 10 or
    more training sets per size), ``iiwa_nmse``, and ``iiwa_models`` and
    ``iiwa_tracking`` (with 10 or more draws)."""
    return {**_sarcos_tables(data.sarcos), **_iiwa_tables(data.iiwa)}


def figures(data: MultitaskGPData) -> dict[str, Any]:
    """Figures ``sarcos_nmse`` and ``iiwa_tracking``."""
    return {"sarcos_nmse": plot_learning_curves(data.sarcos.curves),
            "iiwa_tracking": plot_tracking(data.iiwa.tracking)}


@register("multitask_gp", "GPR vs multi-task GPR on SARCOS; learned inverse dynamics in MuJoCo iiwa tracking")
def run(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
        dask_address: str | None = None, cache_dir: Any = None) -> Result:
    """The whole chapter: SARCOS learning curves and the iiwa tracking study.

    ``n_jobs``, ``dask_address`` and ``cache_dir`` are passed to
    :func:`lfdtext.sweep.run_grid` for the SARCOS grid (see :func:`learning_curves`).
    """
    data = compute(scale, progress, n_jobs=n_jobs, dask_address=dask_address,
                   cache_dir=cache_dir)
    return Result(tables=tables(data), figures=figures(data), data=data)
