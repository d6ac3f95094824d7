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
excitation trajectories that no training row comes from.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from tqdm import tqdm

from lfdtext._threads import single_blas_thread
from lfdtext.datasets import sarcos_split
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._figures import pyplot
from lfdtext.gp import GPR, MultiTaskGP, nmse
from lfdtext.robot import excitation_trajectory, iiwa
from lfdtext.sweep import run_grid
from lfdtext.validation import check_float, check_int, check_random_state, check_rows

__all__ = [
    "SETTINGS", "IIWA_SETTINGS", "NOMINAL_MASS_SCALE",
    "learning_curves", "sarcos_session", "plot_learning_curves", "IIWA_DT", "simulated_torques",
    "iiwa_dataset",
    "iiwa_residual_models", "nominal_torques",
    "tracking_comparison", "plot_tracking", "SarcosData", "IiwaData", "MultitaskGPData",
    "compute_sarcos", "compute_iiwa", "run_sarcos", "run_iiwa", "compute", "tables", "figures", "run",
]

#: Experiment settings per scale.
SETTINGS: dict[str, dict[str, Any]] = {
    "default": dict(sizes=(100, 200, 400), repeats=2, n_restarts=0),
    "full": dict(sizes=tuple(range(100, 1200, 100)), repeats=5, n_restarts=1),
}


def learning_curves(sizes: Sequence[int], repeats: int, *, n_restarts: int = 0,
                    random_state: Any = 0, progress: bool = False, n_jobs: int = 1,
                    dask_address: str | None = None, cache_dir: Any = None
                    ) -> dict[str, np.ndarray]:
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
    n_restarts : int, default 0
        Optimiser restarts of each model.
    random_state : None, int or Generator
    progress : bool
        Show a progress bar.
    n_jobs, dask_address, cache_dir
        Passed to :func:`lfdtext.sweep.run_grid`: joblib workers, a Dask
        scheduler's address, and the folder of finished sessions (resumable).

    Returns
    -------
    dict
        ``sizes`` (S,), ``gpr`` and ``mtgp`` of shape (S, repeats, 7) with the
        nMSE on the held-out rows, ``task_correlation`` (S, repeats, 7, 7)
        learned by the multi-task GP.
    """
    sizes = [check_int(s, "sizes", minimum=2) for s in sizes]
    repeats = check_int(repeats, "repeats", minimum=1)
    n_restarts = check_int(n_restarts, "n_restarts", minimum=0)
    rng = check_random_state(random_state)
    _, _, pool, _ = sarcos_split()
    points = []
    for n in sizes:
        for r in range(repeats):
            idx = rng.choice(pool, n, replace=False)
            seed = int(rng.integers(2**31))
            points.append(dict(n=n, repeat=r, rows=[int(i) for i in idx], fit_seed=seed,
                               n_restarts=n_restarts))
    rows = run_grid(sarcos_session, points, n_jobs=n_jobs, dask_address=dask_address,
                    cache_dir=cache_dir, progress=progress, desc="SARCOS GP vs MTGP")
    shape = (len(sizes), repeats)
    return {
        "sizes": np.array(sizes),
        "gpr": np.array([r["gpr"] for r in rows]).reshape(*shape, 7),
        "mtgp": np.array([r["mtgp"] for r in rows]).reshape(*shape, 7),
        "task_correlation": np.array([r["task_correlation"] for r in rows]).reshape(*shape, 7, 7),
    }


def sarcos_session(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """One training set of :func:`learning_curves`: GPR and multi-task GPR on its rows.

    ``params`` holds ``rows`` (indices into the SARCOS rows), ``fit_seed``
    (both models' ``random_state``) and ``n_restarts``; ``seed`` is not used.
    Runs with one BLAS thread (:func:`lfdtext._threads.single_blas_thread`). Returns the
    test nMSE per joint ``gpr`` and ``mtgp`` and the learned ``task_correlation``.
    """
    X, Y, _, test = sarcos_split()
    idx = np.asarray(params["rows"], dtype=np.intp)
    n_restarts, fit_seed = int(params["n_restarts"]), int(params["fit_seed"])
    with single_blas_thread():
        g = GPR(n_restarts=n_restarts, random_state=fit_seed).fit(X[idx], Y[idx])
        gpr = nmse(Y[test], g.predict(X[test]))
        mt = MultiTaskGP(n_restarts=n_restarts, random_state=fit_seed).fit(X[idx], Y[idx])
        mtgp = nmse(Y[test], mt.predict(X[test]))
    return {"gpr": gpr, "mtgp": mtgp, "task_correlation": mt.task_correlation_}


def plot_learning_curves(curves: dict[str, np.ndarray], joints: Sequence[int] = range(7)):
    """One panel per joint: mean nMSE (+- one std over training sets) against n."""
    plt = pyplot()

    joints = list(joints)
    ncol = min(4, len(joints))
    nrow = int(np.ceil(len(joints) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.7 * nrow), squeeze=False)
    n = curves["sizes"]
    for ax, j in zip(axes.flat, joints):
        for key, label, style in (("gpr", "GPR", "o-"), ("mtgp", "multi-task GPR", "s--")):
            e = curves[key][:, :, j]
            ax.errorbar(n, e.mean(1), yerr=e.std(1) if e.shape[1] > 1 else None,
                        fmt=style, ms=4, capsize=2, label=label)
        ax.set_title(f"joint {j + 1}")
        ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both")
    for k, ax in enumerate(axes.flat[:len(joints)]):
        if k + ncol >= len(joints):  # no panel below this one
            ax.set_xlabel("training examples n")
    for ax in axes[:, 0]:
        ax.set_ylabel("nMSE (test)")
    for ax in list(axes.flat)[len(joints):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def _table(curves: dict[str, np.ndarray]) -> Table:
    rows = []
    for i, n in enumerate(curves["sizes"]):
        for key, label in (("gpr", "GPR"), ("mtgp", "multi-task GPR")):
            e = curves[key][i].mean(0)
            rows.append([int(n), label, *[float(v) for v in e], float(e.mean())])
    return Table(["n", "model", *[f"joint {j}" for j in range(1, 8)], "mean"], rows,
                 caption="SARCOS: test nMSE per joint (mean over random training sets)")


@dataclass
class SarcosData:
    """What :func:`compute_sarcos` returns.

    Attributes
    ----------
    settings : dict
        ``SETTINGS[scale]``.
    curves : dict
        :func:`learning_curves`' result: ``sizes``, ``gpr``, ``mtgp``, ``task_correlation``.
    """

    settings: dict
    curves: dict


@dataclass
class IiwaData:
    """What :func:`compute_iiwa` returns.

    Attributes
    ----------
    settings : dict
        ``IIWA_SETTINGS[scale]``.
    models : dict
        :func:`iiwa_residual_models`' result (arms, fitted models, held-out nMSE).
    tracking : dict
        :func:`tracking_comparison`' result: ``t`` and ``results`` (controller -> TrackingResult).
    """

    settings: dict
    models: dict
    tracking: dict


@dataclass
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
    curves = learning_curves(s["sizes"], s["repeats"], n_restarts=s["n_restarts"],
                             random_state=0, progress=progress, n_jobs=n_jobs,
                             dask_address=dask_address, cache_dir=cache_dir)
    return SarcosData(settings=dict(s), curves=curves)


def run_sarcos(scale: str = "default", progress: bool = False, *, n_jobs: int = 1,
               dask_address: str | None = None, cache_dir: Any = None) -> Result:
    """:func:`compute_sarcos` with its table and figure."""
    data = compute_sarcos(scale, progress, n_jobs=n_jobs, dask_address=dask_address,
                          cache_dir=cache_dir)
    return Result(tables={"sarcos_nmse": _table(data.curves)},
                  figures={"sarcos_nmse": plot_learning_curves(data.curves)}, data=data)


# --------------------------------------------------------------------------
# beyond the paper: the learned model in the loop of a simulated iiwa
# --------------------------------------------------------------------------
#: Settings of the iiwa experiment per scale: excitation trajectories for
#: training and for testing (each ``trajectory_duration`` seconds at 100 Hz),
#: training rows drawn from the training trajectories, the length of the
#: tracked trajectory (``duration``) and the optimiser restarts.
IIWA_SETTINGS: dict[str, dict[str, Any]] = {
    "default": dict(n_train_trajectories=3, n_test_trajectories=2, trajectory_duration=10.0,
                    n_train=250, duration=4.0, n_restarts=0),
    "full": dict(n_train_trajectories=8, n_test_trajectories=4, trajectory_duration=10.0,
                 n_train=800, duration=10.0, n_restarts=1),
}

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
                         n_restarts: int = 0, noise_std: float = 0.2,
                         random_state: Any = 0) -> dict[str, Any]:
    """Learn the iiwa's torque residual over a nominal rigid-body model.

    The "true" arm is the MuJoCo plant (:class:`lfdtext.robot.MujocoArm` of
    :func:`lfdtext.robot.iiwa`: rigid body, joint damping, dry friction); its
    measured torques are :func:`iiwa_dataset`'s. The nominal model is the
    Pinocchio arm with wrong link masses (:data:`NOMINAL_MASS_SCALE`) and no
    friction. GPR and the multi-task GP learn ``tau_measured -
    tau_nominal(q, v, a)`` from ``n_train`` rows drawn at random from the
    training trajectories, and are scored on whole held-out trajectories.

    Returns
    -------
    dict
        ``arm``, ``nominal`` (Arm objects), ``gpr``, ``mtgp`` (fitted models),
        ``X_train`` and ``trajectory_train`` (the training rows and the
        trajectory each comes from), ``X_test``, ``Y_test``,
        ``trajectory_test`` (the held-out trajectories' rows), ``nmse``
        (dict model -> per-joint nMSE on the held-out trajectories of the
        torque predicted by each feed-forward model) and ``nmse_seen``
        (the same for the two learned models on the training trajectories'
        rows not used for training: 10 ms neighbours of training rows).
    """
    # lazy: MuJoCo (with its GL set-up) is loaded only by the experiments that simulate
    from lfdtext.robot.simulation import MujocoArm   # lazy: it loads MuJoCo

    n_tr = check_int(n_train_trajectories, "n_train_trajectories", minimum=1)
    n_te = check_int(n_test_trajectories, "n_test_trajectories", minimum=1)
    rng = check_random_state(random_state)
    arm = iiwa()
    nominal = arm.with_mass_scale(NOMINAL_MASS_SCALE)
    sim = MujocoArm(arm)
    try:
        X, Y, traj = iiwa_dataset(sim, n_tr + n_te, trajectory_duration, noise_std=noise_std,
                                  random_state=rng)
    finally:
        sim.close()
    pool = np.flatnonzero(traj < n_tr)
    te = np.flatnonzero(traj >= n_tr)
    n_train = check_int(n_train, "n_train", minimum=2, maximum=pool.size)
    tr = np.sort(rng.choice(pool, n_train, replace=False))
    seen = np.setdiff1d(pool, tr)
    R = Y - nominal_torques(nominal, X)
    seed = int(rng.integers(2**31))
    with single_blas_thread():
        gpr = GPR(n_restarts=n_restarts, random_state=seed).fit(X[tr], R[tr])
        mtgp = MultiTaskGP(n_restarts=n_restarts, random_state=seed).fit(X[tr], R[tr])
        base = nominal_torques(nominal, X[te])
        scores = {
            "nominal rigid body": nmse(Y[te], base),
            "exact rigid body (no friction)": nmse(Y[te], nominal_torques(arm, X[te])),
            "nominal + GPR": nmse(Y[te], base + gpr.predict(X[te])),
            "nominal + multi-task GPR": nmse(Y[te], base + mtgp.predict(X[te])),
        }
        base_seen = nominal_torques(nominal, X[seen])
        seen_scores = {
            "nominal + GPR": nmse(Y[seen], base_seen + gpr.predict(X[seen])),
            "nominal + multi-task GPR": nmse(Y[seen], base_seen + mtgp.predict(X[seen])),
        }
    return dict(arm=arm, nominal=nominal, gpr=gpr, mtgp=mtgp, X_train=X[tr],
                trajectory_train=traj[tr], X_test=X[te], Y_test=Y[te], trajectory_test=traj[te],
                nmse=scores, nmse_seen=seen_scores)


def nominal_torques(arm: Any, X: np.ndarray) -> np.ndarray:
    """Rigid-body inverse dynamics of ``arm`` for SARCOS-style rows ``[q, v, a]``."""
    nq = arm.nq
    return np.asarray(arm.inverse_dynamics(X[:, :nq], X[:, nq:2 * nq], X[:, 2 * nq:]))


def tracking_comparison(models: dict[str, Any], duration: float = 4.0,
                        random_state: Any = 123) -> dict[str, Any]:
    """Track one unseen excitation trajectory in MuJoCo with five feed-forward terms.

    Controllers: PD alone; PD + exact rigid-body model (true masses, no
    friction), as a reference; PD + nominal rigid-body model (wrong masses);
    PD + nominal + GPR residual; PD + nominal + multi-task GPR residual. The
    feed-forward torque is computed on the reference trajectory.

    Returns
    -------
    dict
        ``t``, and ``results``: controller name -> :class:`TrackingResult`.
    """
    # lazy: MuJoCo (with its GL set-up) is loaded only by the experiments that simulate
    from lfdtext.robot.simulation import MujocoArm   # lazy: it loads MuJoCo

    arm, nominal = models["arm"], models["nominal"]
    gpr, mtgp = models["gpr"], models["mtgp"]
    t, q, v, a = excitation_trajectory(arm, duration, IIWA_DT, random_state=random_state)

    def with_residual(model):
        def ff(q, v, a):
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
    sim = MujocoArm(arm)
    try:
        with single_blas_thread():
            results = {name: sim.track(t, q, v, a, feedforward=ff)
                       for name, ff in controllers.items()}
    finally:
        sim.close()
    return {"t": t, "results": results}


def plot_tracking(tracking: dict[str, Any]):
    """Tool-position error over time and RMS joint error per joint, per controller."""
    plt = pyplot()

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.6), gridspec_kw={"width_ratios": [3, 2]})
    res = tracking["results"]
    width = 0.8 / len(res)
    for i, (name, r) in enumerate(res.items()):
        ax1.semilogy(r.t, 1e3 * np.maximum(r.ee_error, 1e-6), lw=1.2, label=name)
        ax2.bar(np.arange(1, 8) + (i - (len(res) - 1) / 2) * width, 1e3 * r.joint_rms,
                width=width, label=name)
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("tool position error (mm)")
    ax1.set_ylim(bottom=0.1)
    ax1.grid(alpha=0.3, which="both")
    ax1.legend(fontsize=7)
    ax2.set_yscale("log")
    ax2.set_xlabel("joint")
    ax2.set_ylabel("RMS joint error (mrad)")
    ax2.grid(alpha=0.3, axis="y", which="both")
    fig.tight_layout()
    return fig


def _tracking_table(tracking: dict[str, Any]) -> Table:
    rows = []
    for name, r in tracking["results"].items():
        rows.append([name, *[float(1e3 * e) for e in r.joint_rms], float(1e3 * r.ee_rms),
                     float(1e3 * r.ee_max)])
    return Table(["controller", *[f"joint {j} (mrad)" for j in range(1, 8)],
                  "tool RMS (mm)", "tool max (mm)"], rows,
                 caption="iiwa in MuJoCo: tracking error of an unseen trajectory")


def _nmse_table(scores: dict[str, np.ndarray]) -> Table:
    rows = [[name, *[float(v) for v in e], float(np.mean(e))] for name, e in scores.items()]
    return Table(["torque model", *[f"joint {j}" for j in range(1, 8)], "mean"], rows,
                 caption="iiwa: nMSE of the predicted joint torques on held-out trajectories")


def compute_iiwa(scale: str = "default", progress: bool = False) -> IiwaData:
    """Residual GPR / multi-task GPR on the iiwa and their use in computed-torque tracking."""
    s = IIWA_SETTINGS[check_scale(scale)]
    bar = tqdm(total=2, disable=not progress, desc="iiwa GP control")
    models = iiwa_residual_models(s["n_train_trajectories"], s["n_test_trajectories"],
                                  s["n_train"], trajectory_duration=s["trajectory_duration"],
                                  n_restarts=s["n_restarts"])
    bar.update()
    tracking = tracking_comparison(models, duration=s["duration"])
    bar.update()
    bar.close()
    return IiwaData(settings=dict(s), models=models, tracking=tracking)


def run_iiwa(scale: str = "default", progress: bool = False) -> Result:
    """:func:`compute_iiwa` with its tables and figure."""
    data = compute_iiwa(scale, progress)
    return Result(tables={"iiwa_nmse": _nmse_table(data.models["nmse"]),
                          "iiwa_tracking": _tracking_table(data.tracking)},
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
    """Tables ``sarcos_nmse``, ``iiwa_nmse`` and ``iiwa_tracking``."""
    return {"sarcos_nmse": _table(data.sarcos.curves),
            "iiwa_nmse": _nmse_table(data.iiwa.models["nmse"]),
            "iiwa_tracking": _tracking_table(data.iiwa.tracking)}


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
