"""The chapter :doc:`Task-parameterised Gaussian mixtures </notebooks/tpgmm>`: two-frame
reaching in the plane with TP-GMR, DS-GMR, GMR and a DMP (experiment 3a).

Every demonstration goes from a *start frame* to a *target frame*, each a
pose (position and heading) in a workspace of about 2 x 2 units. The ideal
movement for frames ``(p_0, a_0)`` and ``(p_1, a_1)`` is the cubic Hermite
curve that leaves ``p_0`` along the start frame's heading and arrives at
``p_1`` along the target frame's heading, with tangents of fixed length
(:func:`ideal_reach`); a demonstration adds a smooth deviation that vanishes
at both ends and a little white noise (:func:`reaching_demos`). The data sets
are the book's own, of the kind of the classic two-frame tutorial set (4
demonstrations; 200 steps at ``"full"``, 80 in the default build).

Protocol, as in the tutorial's reference code: train on 3 demonstrations,
reproduce the 4th for its own frames, RMSE to that demonstration
(``sqrt(mean_t ||x_hat(t) - x(t)||^2)``), all four held out in turn. Besides
that, models trained on all four demonstrations reproduce movements for new
frame poses drawn *inside* the demonstrated range and *outside* it (larger
displacements and turns), measured against the ideal movement; and models
trained on larger sets of the same kind show how the errors fall with the
number of demonstrations. Every reading is made over ``n_sets`` independent
data sets (:class:`Settings`). Methods:

``TP-GMR (product, GMR)`` and ``TP-GMR (GMR per frame, product)``
    :class:`lfdtext.tpgmm.TPGMR` on ``[t, x, y]`` with time-driven frames, in
    its two orders (the second is the tutorial's TP-GMR); both read the same
    fitted :class:`lfdtext.tpgmm.TPGMM`;
``DS-GMR``
    TP-GMR (in the order chosen on validation data sets, :func:`choose_order`)
    of the virtual attractor (:func:`lfdtext.dsgmr.virtual_attractor`,
    ``k_P = 100``, ``k_V = 2 sqrt(k_P)``) and the spring-damper following it
    from the new start (:func:`lfdtext.dsgmr.simulate`);
``LQR (minimal intervention)``
    the point mass tracking the TP-GMR path (same order) with a
    finite-horizon LQR whose tracking cost is weighed by the predicted
    precision (:func:`lfdtext.dsgmr.lqr_track`), the counterpart of the
    tutorial's TP-MPC;
``GMR (world)``
    time-driven :class:`lfdtext.gmr.GMR` in world coordinates (ignores frames);
``DMP``
    :class:`lfdtext.dmp.DMP` on the training demonstrations, rolled out from the
    new start to the new target (goal shifting).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from lfdtext.dmp import DMP
from lfdtext.dsgmr import lqr_track, simulate, virtual_attractor
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._figures import closed, pyplot
from lfdtext.gmr import GMR
from lfdtext.planar import hermite_path, rotation_2d
from lfdtext.tpgmm import TPGMM, TPGMR, local_views, time_frames
from lfdtext.validation import check_int

__all__ = ["Settings", "SETTINGS", "ReachingSet", "ideal_reach", "sample_frames",
           "reaching_demos", "reproduce", "fit_orders", "max_step", "choose_order",
           "OrderChoice", "OrderExample", "Reproductions", "ClusteringRow", "cluster_labels",
           "ReachingData", "order_example_index", "plot_local_views", "plot_orders",
           "plot_relevance", "plot_reaching", "compute", "tables", "figures", "run"]


@dataclass(frozen=True)
class Settings:
    """Experiment settings of one scale.

    ``n_sets`` data sets (seeds ``0 .. n_sets - 1``) are reported, each of
    ``N_DEMOS`` demonstrations of ``n_steps`` steps, with ``n_new`` new
    poses inside and outside the range per data set (and as many for the
    sweep over the number of demonstrations); the K sweep runs the first
    ``k_sweep_folds`` held-out folds of every data set. The order of TP-GMR
    under the controllers is chosen on the data sets ``validation_sets``,
    which are not reported; the clustering comparison runs on
    ``cluster_sets``.
    """

    n_sets: int
    n_new: int
    n_steps: int
    k_values: tuple[int, ...]
    n_demos_values: tuple[int, ...]
    k_sweep_folds: int
    k: int = 3
    max_iter: int = 300
    validation_sets: tuple[int, ...] = tuple(range(100, 110))
    cluster_sets: tuple[int, ...] = tuple(range(10))
    cluster_steps: int = 200


#: Experiment settings per scale. The default build uses demonstrations of 80
#: steps (the tutorial's set has 200, as ``"full"``), 8 new poses per data set
#: and clustering on 50-step demonstrations, so that 10 data sets fit in the
#: build's time: :func:`run` takes 11.7 s of CPU at these settings against 8.6 s
#: for the former default of one data set (200 steps, 20 poses), measured one
#: after the other on the same machine.
SETTINGS: dict[str, Settings] = {
    "default": Settings(n_sets=10, n_new=8, n_steps=80, k_values=(2, 3, 6),
                        n_demos_values=(4, 16), k_sweep_folds=1, cluster_steps=50),
    "full": Settings(n_sets=20, n_new=100, n_steps=200, k_values=(2, 3, 4, 5, 6, 8, 10),
                     n_demos_values=(4, 8, 16, 32), k_sweep_folds=4),
}

N_DEMOS, N_STEPS, DURATION = 4, 200, 1.0
TANGENT = 1.5            # length of the Hermite tangents (workspace units per unit time)
DEVIATION, NOISE = 0.04, 0.003
K_P = 100.0
K_V = 2.0 * np.sqrt(K_P)
CONTROL_COST = 1e-4
METHODS = ("TP-GMR (product, GMR)", "TP-GMR (GMR per frame, product)", "DS-GMR",
           "LQR (minimal intervention)", "GMR (world)", "DMP")
TP_METHODS = METHODS[:2]
#: The two orders of :class:`lfdtext.tpgmm.TPGMR`, by the name of their method.
ORDERS = {TP_METHODS[0]: "product-then-gmr", TP_METHODS[1]: "gmr-then-product"}
#: Methods of the sweep over the number of demonstrations.
DEMOS_SWEEP_METHODS = (TP_METHODS[1], "GMR (world)")


@dataclass(frozen=True)
class ReachingSet:
    """Demonstrations and their frames.

    Attributes
    ----------
    t : ndarray of shape (T,)
    X : ndarray of shape (M, T, 2)
        Positions.
    poses : ndarray of shape (M, 2, 3)
        ``(x, y, heading)`` of the start frame and the target frame.
    ideal : ndarray of shape (M, T, 2)
        The ideal movement for each demonstration's frames.
    """

    t: np.ndarray
    X: np.ndarray
    poses: np.ndarray
    ideal: np.ndarray

    def frames(self) -> tuple[np.ndarray, np.ndarray]:
        """Time-driven frames ``blockdiag(1, R)``, ``(0, p)``: (M, 2, 3, 3), (M, 2, 3)."""
        return pose_frames(self.poses)

    def data(self) -> np.ndarray:
        """``[t, x, y]`` per demonstration, (M, T, 3)."""
        return np.concatenate([np.broadcast_to(self.t[None, :, None], self.X.shape[:2] + (1,)),
                               self.X], axis=2)


def pose_frames(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frames of poses ``(..., P, 3)`` as time-driven ``(A, b)`` (:func:`time_frames`)."""
    poses = np.asarray(poses, dtype=np.float64)
    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    return time_frames(R, poses[..., :2])


def ideal_reach(pose0: np.ndarray, pose1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cubic Hermite curve from ``pose0`` to ``pose1`` along their headings; (T, 2)."""
    return hermite_path(pose0, pose1, (t - t[0]) / (t[-1] - t[0]), TANGENT)


def sample_frames(n: int, rng: np.random.Generator, where: str = "inside") -> np.ndarray:
    """Start and target poses, (n, 2, 3).

    ``"inside"``: start in ``[-1, -0.6] x [-0.5, 0.5]``, target in
    ``[0.6, 1] x [-0.5, 0.5]``, headings within +-45 degrees of the x axis
    (start) and of the y axis (target). ``"outside"``: the targets 0.5 to 1
    unit farther away, and both headings turned by a further 30 to 60 degrees.
    """
    if where not in ("inside", "outside"):
        raise ValueError(f"where must be 'inside' or 'outside', got {where!r}")
    p0 = np.column_stack([rng.uniform(-1.0, -0.6, n), rng.uniform(-0.5, 0.5, n)])
    p1 = np.column_stack([rng.uniform(0.6, 1.0, n), rng.uniform(-0.5, 0.5, n)])
    a0 = rng.uniform(-np.pi / 4, np.pi / 4, n)
    a1 = np.pi / 2 + rng.uniform(-np.pi / 4, np.pi / 4, n)
    if where == "outside":
        sign = rng.choice([-1.0, 1.0], size=(n, 2))
        p1 = p1 + np.column_stack([rng.uniform(0.5, 1.0, n), sign[:, 0] * rng.uniform(0, 0.5, n)])
        a0 = a0 + sign[:, 0] * rng.uniform(np.pi / 6, np.pi / 3, n)
        a1 = a1 + sign[:, 1] * rng.uniform(np.pi / 6, np.pi / 3, n)
    return np.stack([np.column_stack([p0, a0]), np.column_stack([p1, a1])], axis=1)


def reaching_demos(n_demos: int = N_DEMOS, n_steps: int = N_STEPS, seed: int = 0
                   ) -> ReachingSet:
    """Synthetic demonstrations, each seen from its two frames as in Eq.
    :math:numref:`eq-tp-local`: the ideal movement plus a smooth deviation
    (three sine modes vanishing at both ends, amplitude ``DEVIATION``) and
    white noise of standard deviation ``NOISE``."""
    n_demos = check_int(n_demos, "n_demos", minimum=1)
    n_steps = check_int(n_steps, "n_steps", minimum=3)
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, DURATION, n_steps)
    poses = sample_frames(n_demos, rng)
    ideal = np.stack([ideal_reach(p[0], p[1], t) for p in poses])
    modes = np.sin(np.pi * np.outer(t / DURATION, [1, 2, 3]))          # (T, 3)
    coef = rng.normal(scale=DEVIATION / 2, size=(n_demos, 3, 2))
    X = ideal + np.einsum("tj,mjd->mtd", modes, coef) + rng.normal(scale=NOISE, size=ideal.shape)
    return ReachingSet(t, X, poses, ideal)


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=-1))))


def max_step(paths: np.ndarray) -> np.ndarray:
    """Largest distance between consecutive points of each path (..., T, 2) -> (...)."""
    return np.linalg.norm(np.diff(paths, axis=-2), axis=-1).max(axis=-1)




def _tpgmr(data: np.ndarray, A: np.ndarray, b: np.ndarray, k: int, order: str, seed: int,
           max_iter: int) -> TPGMR:
    return TPGMR(n_components=k, in_dims=[0], order=order, max_iter=max_iter,
                 random_state=seed).fit(data, A, b)


def fit_orders(train: ReachingSet, k: int, seed: int = 0, max_iter: int = 300
               ) -> dict[str, TPGMR]:
    """The two TP-GMR orders on one fitted TPGMM: {order: model}.

    EM does not depend on the order, so the model is fitted once (GMR in
    every frame, then product) and the product-first regressor reads the
    same :class:`~lfdtext.tpgmm.TPGMM` (:meth:`~lfdtext.tpgmm.TPGMR.from_tpgmm`).
    """
    A, b = train.frames()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)     # EM convergence at max_iter
        per_frame = _tpgmr(train.data(), A, b, k, "gmr-then-product", seed, max_iter)
    first = TPGMR.from_tpgmm(per_frame.tpgmm_, [0], order="product-then-gmr")
    return {"product-then-gmr": first, "gmr-then-product": per_frame}


def _controllers(train: ReachingSet, models: dict[str, TPGMR], poses: np.ndarray,
                 k: int, seed: int, order: str, max_iter: int,
                 methods: tuple[str, ...]) -> dict[str, np.ndarray]:
    """DS-GMR and the LQR tracker on the TP-GMR of ``order``, for new poses (n, 2, 3)."""
    t = train.t
    dt = t[1] - t[0]
    A, b = train.frames()
    nA, nb = pose_frames(poses)
    out: dict[str, np.ndarray] = {}
    if "DS-GMR" in methods:
        Y = np.stack([virtual_attractor(x, dt, K_P, K_V) for x in train.X])
        att = np.concatenate([train.data()[..., :1], Y], axis=2)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            model = _tpgmr(att, A, b, k, order, seed, max_iter)
        eye = np.eye(2)
        out["DS-GMR"] = np.stack([
            simulate(model.predict(t, a, c), K_P * eye, K_V * eye, dt, x0=pose[0, :2])[0]
            for a, c, pose in zip(nA, nb, poses)])
    if "LQR (minimal intervention)" in methods:
        runs = []
        for a, c, pose in zip(nA, nb, poses):
            mu, cov = models[order].predict(t, a, c, return_cov=True)
            runs.append(lqr_track(mu, cov, dt, CONTROL_COST, x0=pose[0, :2])[0])
        out["LQR (minimal intervention)"] = np.stack(runs)
    return out


def reproduce(train: ReachingSet, poses: np.ndarray, k: int, seed: int = 0,
              methods: tuple[str, ...] = METHODS, order: str = "gmr-then-product",
              max_iter: int = 300) -> dict[str, np.ndarray]:
    """Fit every method of ``methods`` on ``train`` and reproduce for new poses (n, 2, 3).

    ``order`` is the TP-GMR order under DS-GMR and the LQR tracker. Returns
    ``{method: (n, T, 2)}``.
    """
    t = train.t
    dt = t[1] - t[0]
    nA, nb = pose_frames(poses)
    models = fit_orders(train, k, seed, max_iter)
    out: dict[str, np.ndarray] = {}
    for name, o in ORDERS.items():
        if name in methods:
            out[name] = np.stack([models[o].predict(t, a, c) for a, c in zip(nA, nb)])
    out.update(_controllers(train, models, poses, k, seed, order, max_iter, methods))
    if "GMR (world)" in methods:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            g = GMR(k, init="kmeans++", max_iter=max_iter, random_state=seed).fit(
                np.tile(t, len(train.X)), train.X.reshape(-1, 2))
        out["GMR (world)"] = np.broadcast_to(g.predict(t[:, None]),
                                             (len(poses), t.size, 2)).copy()
    if "DMP" in methods:
        dmp = DMP(n_basis=20, scaling="similarity").fit(t, train.X)
        out["DMP"] = np.stack([dmp.rollout(start=pose[0, :2], goal=pose[1, :2], dt=dt)[1][: t.size]
                               for pose in poses])
    return {m: out[m] for m in METHODS if m in out}


def _to_ideal(rep: np.ndarray, ideal: np.ndarray) -> np.ndarray:
    """RMSE of each reproduction (n, T, 2) to its ideal movement: (n,)."""
    return np.sqrt(np.mean(np.sum((rep - ideal) ** 2, axis=-1), axis=1))


def _new_poses(seed: int, n: int, where: str, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    poses = sample_frames(n, np.random.default_rng(seed), where)
    return poses, np.stack([ideal_reach(p[0], p[1], t) for p in poses])


@dataclass(frozen=True)
class OrderChoice:
    """The TP-GMR order under the controllers, chosen on data sets the book does not report.

    ``rmse[name]`` (n_validation,): per validation data set, the median RMSE
    to the ideal movement over its new poses inside the range, of the TP-GMR
    method ``name``; ``chosen`` is the order (:data:`ORDERS`) of the lower
    mean.
    """

    sets: tuple[int, ...]
    rmse: dict[str, np.ndarray]
    chosen: str


def choose_order(cfg: Settings) -> OrderChoice:
    """Choose the controllers' TP-GMR order on ``cfg.validation_sets``."""
    rmse: dict[str, list[float]] = {m: [] for m in TP_METHODS}
    for s in cfg.validation_sets:
        data = reaching_demos(n_steps=cfg.n_steps, seed=s)
        poses, ideal = _new_poses(1000 + s, cfg.n_new, "inside", data.t)
        rep = reproduce(data, poses, cfg.k, seed=s, methods=TP_METHODS,
                        max_iter=cfg.max_iter)
        for m in TP_METHODS:
            rmse[m].append(float(np.median(_to_ideal(rep[m], ideal))))
    arr = {m: np.array(v) for m, v in rmse.items()}
    best = min(TP_METHODS, key=lambda m: float(arr[m].mean()))
    return OrderChoice(tuple(cfg.validation_sets), arr, ORDERS[best])


@dataclass(frozen=True)
class ClusteringRow:
    """Normalised mutual information of hard labels (K = 3) with the phase (a third of
    the movement) and with the demonstration, for a stacked Gaussian and the product form."""

    data_set: int
    stacked_phase: float
    stacked_demo: float
    product_phase: float
    product_demo: float


def cluster_labels(data: ReachingSet, data_set: int = 0, k: int = 3, seed: int = 0
                   ) -> ClusteringRow:
    """Both models from the same k-means++ start, their labels against phase and demonstration.

    The TP-GMM is fitted by EM on the likelihood of Eq. :math:numref:`eq-tp-likelihood`.

    The stacked model is a :class:`lfdtext.GMM` on ``[t, z_start, z_target]``
    (time once); the product form a :class:`lfdtext.tpgmm.TPGMM`. NMI by
    scikit-learn's ``normalized_mutual_info_score``.
    """
    from sklearn.metrics import normalized_mutual_info_score as nmi

    from lfdtext.mixture import GMM

    A, b = data.frames()
    D = data.data()
    Z = np.concatenate([local_views(x, a, c) for x, a, c in zip(D, A, b)], axis=1)
    stacked = np.column_stack([Z[0], Z[1][:, 1:]])
    n_d, n_t = D.shape[:2]
    demo_id = np.repeat(np.arange(n_d), n_t)
    phase = np.tile((np.arange(n_t) * 3) // n_t, n_d)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        lab_s = GMM(k, max_iter=300, random_state=seed).fit(stacked).predict(stacked)
        tp = TPGMM(k, init="kmeans++", max_iter=300, random_state=seed).fit(D, A, b)
    lab_p = tp.predict_proba(D, A, b).argmax(1)
    return ClusteringRow(data_set, float(nmi(phase, lab_s)), float(nmi(demo_id, lab_s)),
                         float(nmi(phase, lab_p)), float(nmi(demo_id, lab_p)))


@dataclass(frozen=True)
class Reproductions:
    """Some new poses (n, 2, 3), their ideal movements (n, T, 2) and each method's
    reproductions ``rep[method]`` (n, T, 2)."""

    poses: np.ndarray
    ideal: np.ndarray
    rep: dict[str, np.ndarray]


@dataclass(frozen=True)
class OrderExample:
    """Where the two orders differ, for the first data set's new poses inside the range.

    ``frames_time`` (n, P, K, 2): each frame's view of every component's time
    marginal in the world (mean, standard deviation); ``product_time``
    (n, K, 2): the same for the product of the frames' Gaussians;
    ``weights`` (K,); ``rep`` the two TP-GMR reproductions (n, T, 2).
    """

    poses: np.ndarray
    frames_time: np.ndarray
    product_time: np.ndarray
    weights: np.ndarray
    rep: dict[str, np.ndarray]
    ideal: np.ndarray


@dataclass(frozen=True)
class ReachingData:
    """The experiment's numbers (``n_sets`` reported data sets, see :class:`Settings`).

    Attributes
    ----------
    settings : Settings
    held_out, held_out_ideal : dict of str to ndarray of shape (n_sets, 4)
        RMSE of the reproduction of the held-out demonstration (train on 3)
        to that demonstration and to the ideal movement of its frames, per
        method, data set and fold.
    new_inside, new_outside, step_inside : dict of str to ndarray of shape (n_sets, n_new)
        RMSE to the ideal movement for new poses (trained on all 4), and the
        largest step between consecutive points of the reproductions inside
        the range (a jump between components shows there).
    k_sweep : dict of int to ndarray of shape (n_sets, k_sweep_folds, 2)
        Held-out RMSE for each K, of the two TP-GMR orders.
    demos_sweep : dict of int to dict of str to ndarray of shape (n_sets, n_new)
        RMSE to the ideal movement for new poses inside the range when
        trained on that many demonstrations, for :data:`DEMOS_SWEEP_METHODS`.
    relevance : ndarray of shape (T, P)
        Frame relevance along the movement for the first new pose inside the
        range (first data set).
    orders : OrderExample
    example : ReachingSet
        The first data set.
    inside, outside : Reproductions
        Three new poses of the first data set, with every method's reproductions.
    order_choice : OrderChoice
    clustering : tuple of ClusteringRow
    """

    settings: Settings
    held_out: dict[str, np.ndarray]
    held_out_ideal: dict[str, np.ndarray]
    new_inside: dict[str, np.ndarray]
    new_outside: dict[str, np.ndarray]
    step_inside: dict[str, np.ndarray]
    k_sweep: dict[int, np.ndarray]
    demos_sweep: dict[int, dict[str, np.ndarray]]
    relevance: np.ndarray
    orders: OrderExample
    example: ReachingSet
    inside: Reproductions
    outside: Reproductions
    order_choice: OrderChoice
    clustering: tuple[ClusteringRow, ...]

    @property
    def k(self) -> int:
        """Number of components of the main comparison."""
        return self.settings.k

    def per_set(self, setting: str, method: str) -> np.ndarray:
        """One value per data set (n_sets,): ``"held_out"`` (mean over the folds),
        ``"inside"``, ``"outside"`` (median RMSE over the new poses) or ``"step"``
        (median largest step inside)."""
        source: dict[str, tuple[dict[str, np.ndarray], Callable[..., Any]]] = {
            "held_out": (self.held_out, np.mean), "inside": (self.new_inside, np.median),
                  "outside": (self.new_outside, np.median),
                  "step": (self.step_inside, np.median)}
        if setting not in source:
            raise ValueError(f"setting must be one of {sorted(source)}, got {setting!r}")
        values, reduce = source[setting]
        return np.asarray(reduce(values[method], axis=1), dtype=float)


def _subset(data: ReachingSet, idx: Sequence[int]) -> ReachingSet:
    return ReachingSet(data.t, data.X[idx], data.poses[idx], data.ideal[idx])


def _held_out(store: dict[str, Any], s: int, data: ReachingSet, cfg: Settings,
              order: str) -> None:
    """Train on 3, reproduce the 4th, every fold; the K sweep on the first folds."""
    for j in range(N_DEMOS):
        train = _subset(data, [i for i in range(N_DEMOS) if i != j])
        pose = data.poses[j:j + 1]
        rep = reproduce(train, pose, cfg.k, seed=s, order=order, max_iter=cfg.max_iter)
        for m in METHODS:
            store["held_out"][m][s, j] = _rmse(rep[m][0], data.X[j])
            store["held_out_ideal"][m][s, j] = _rmse(rep[m][0], data.ideal[j])
        if j >= cfg.k_sweep_folds:
            continue
        for kk in cfg.k_values:
            r = rep if kk == cfg.k else reproduce(train, pose, kk, seed=s, methods=TP_METHODS,
                                                  max_iter=cfg.max_iter)
            store["k_sweep"][kk][s, j] = [_rmse(r[m][0], data.X[j]) for m in TP_METHODS]


def _new_pose_sets(store: dict[str, Any], s: int, data: ReachingSet, cfg: Settings,
                   order: str) -> None:
    """New poses inside and outside the range (trained on all 4), and the demos sweep."""
    for where in ("inside", "outside"):
        poses, ideal = _new_poses(1000 + s + (500 if where == "outside" else 0), cfg.n_new,
                                  where, data.t)
        rep = reproduce(data, poses, cfg.k, seed=s, order=order, max_iter=cfg.max_iter)
        for m in METHODS:
            store[f"new_{where}"][m][s] = _to_ideal(rep[m], ideal)
            if where == "inside":
                store["step_inside"][m][s] = max_step(rep[m])
        if s == 0:
            store[where] = Reproductions(poses[:3], ideal[:3], {m: rep[m][:3] for m in METHODS})
            if where == "inside":
                store["orders"], store["relevance"] = _order_example(data, poses, cfg, rep,
                                                                     ideal)
    poses, ideal = _new_poses(2000 + s, cfg.n_new, "inside", data.t)
    for n_demos in cfg.n_demos_values:
        train = reaching_demos(n_demos=n_demos, n_steps=cfg.n_steps, seed=5000 + s)
        rep = reproduce(train, poses, cfg.k, seed=s, methods=DEMOS_SWEEP_METHODS,
                        max_iter=cfg.max_iter)
        for m in DEMOS_SWEEP_METHODS:
            store["demos_sweep"][n_demos][m][s] = _to_ideal(rep[m], ideal)


def _empty_store(cfg: Settings) -> dict[str, Any]:
    def arrays(n: int) -> dict[str, np.ndarray]:
        return {m: np.empty((cfg.n_sets, n)) for m in METHODS}

    return dict(held_out=arrays(N_DEMOS), held_out_ideal=arrays(N_DEMOS),
                new_inside=arrays(cfg.n_new), new_outside=arrays(cfg.n_new),
                step_inside=arrays(cfg.n_new),
                k_sweep={kk: np.empty((cfg.n_sets, cfg.k_sweep_folds, len(TP_METHODS)))
                         for kk in cfg.k_values},
                demos_sweep={n: {m: np.empty((cfg.n_sets, cfg.n_new))
                                 for m in DEMOS_SWEEP_METHODS} for n in cfg.n_demos_values})


def compute(scale: str = "default", progress: bool = False) -> ReachingData:
    """Run the protocol at ``scale`` (see :class:`Settings`)."""
    cfg = SETTINGS[check_scale(scale)]
    choice = choose_order(cfg)
    store = _empty_store(cfg)
    sets: Any = range(cfg.n_sets)
    if progress:
        from tqdm import tqdm
        sets = tqdm(sets, desc="reaching data sets")
    for s in sets:
        data = reaching_demos(n_steps=cfg.n_steps, seed=s)
        if s == 0:
            store["example"] = data
        _held_out(store, s, data, cfg, choice.chosen)
        _new_pose_sets(store, s, data, cfg, choice.chosen)
    clustering = tuple(cluster_labels(reaching_demos(n_steps=cfg.cluster_steps, seed=s), s,
                                      cfg.k)
                       for s in cfg.cluster_sets)
    return ReachingData(settings=cfg, order_choice=choice, clustering=clustering, **store)


def _order_example(data: ReachingSet, poses: np.ndarray, cfg: Settings,
                   rep: dict[str, np.ndarray], ideal: np.ndarray
                   ) -> tuple[OrderExample, np.ndarray]:
    """Components of both orders for new poses, and the frame relevance (first pose)."""
    models = fit_orders(data, cfg.k, max_iter=cfg.max_iter)
    nA, nb = pose_frames(poses)
    frames_t, product_t = [], []
    tp = models["product-then-gmr"].tpgmm_
    for a, c in zip(nA, nb):
        g = tp.product_gaussians(a, c)
        product_t.append(np.stack([g.mean[:, 0], np.sqrt(g.cov[:, 0, 0])], axis=1))
        fg = tp.frame_gaussians(a, c)
        frames_t.append(np.stack([[f.mean[:, 0], np.sqrt(f.cov[:, 0, 0])] for f in fg]))
    example = OrderExample(poses=poses, frames_time=np.stack(frames_t).transpose(0, 1, 3, 2),
                           product_time=np.stack(product_t), weights=tp.weights_.copy(),
                           rep={m: rep[m] for m in TP_METHODS}, ideal=ideal)
    relevance = models["gmr-then-product"].frame_relevance(data.t, nA[0], nb[0])
    return example, relevance


def tables(data: ReachingData) -> dict[str, Table]:
    """Held-out RMSE, new-pose errors, the K sweep, the demonstration-count sweep (means
    over the data sets of the per-data-set values of :meth:`ReachingData.per_set`) and
    the clustering comparison (one row per data set)."""
    n = data.settings.n_sets
    rows: list[Sequence[Any]] = [
        [m, *(float(data.per_set(w, m).mean()) for w in ("held_out", "inside", "outside"))]
        for m in METHODS]
    main = Table(["method", "held_out", "inside", "outside"], rows,
                 caption=f"Two-frame reaching, K = {data.k}, mean over {n} data sets: "
                         "held out (train on 3 demonstrations, RMSE to the 4th, mean over "
                         "the folds) and new poses inside and outside the range (median "
                         "RMSE to the ideal movement over the poses)",
                 labels={"held_out": "held out", "inside": "new poses inside",
                         "outside": "new poses outside"},
                 name="tbl-tpgmm-reaching")
    sweep_rows: list[Sequence[Any]] = [[kk, *(float(x) for x in v.mean(axis=(0, 1)))]
                                       for kk, v in data.k_sweep.items()]
    sweep = Table(["K", *TP_METHODS], sweep_rows,
                  caption=f"Held-out RMSE against the number of components (mean over {n} "
                          f"data sets, {data.settings.k_sweep_folds} fold(s) each)",
                  labels={TP_METHODS[0]: "product, then GMR",
                          TP_METHODS[1]: "GMR per frame, then product"},
                  name="tbl-tpgmm-k-sweep")
    demo_rows: list[Sequence[Any]] = [
        [nd, *(float(np.median(v[m], axis=1).mean()) for m in DEMOS_SWEEP_METHODS)]
        for nd, v in data.demos_sweep.items()]
    demos = Table(["demonstrations", *DEMOS_SWEEP_METHODS], demo_rows,
                  caption="RMSE to the ideal movement for new poses inside the range against "
                          f"the number of training demonstrations (K = {data.k}; median over "
                          f"the poses, mean over {n} data sets)",
                  labels={TP_METHODS[1]: "TP-GMR (GMR per frame)"},
                  name="tbl-tpgmm-demos-sweep")
    clustering = Table(
        ["data set", "stacked_phase", "stacked_demo", "product_phase", "product_demo"],
        [[r.data_set, r.stacked_phase, r.stacked_demo, r.product_phase, r.product_demo]
         for r in data.clustering],
        caption="Normalised mutual information of the hard labels (K = 3) with the phase "
                "and with the demonstration, for a GMM on the stacked views and for the "
                "product form (TP-GMM), both from the same k-means++ start",
        labels={"stacked_phase": "stacked: phase", "stacked_demo": "stacked: demonstration",
                "product_phase": "product: phase", "product_demo": "product: demonstration"},
        name="tbl-tpgmm-clustering")
    return {"reaching": main, "reaching_k_sweep": sweep, "reaching_demos_sweep": demos,
            "clustering": clustering}


_COLORS = dict(zip(METHODS, ("tab:green", "tab:olive", "tab:purple", "tab:cyan",
                             "tab:orange", "tab:brown")))


def _arrow(ax: Any, pose: np.ndarray, color: str, length: float = 0.25) -> None:
    d = length * rotation_2d(pose[2])[:, 0]
    ax.arrow(pose[0], pose[1], d[0], d[1], color=color, width=0.01)


def _font(axes: Any, size: float = 9) -> None:
    for ax in np.ravel(axes):
        ax.tick_params(labelsize=size)
        ax.title.set_fontsize(size + 1)
        ax.xaxis.label.set_fontsize(size)
        ax.yaxis.label.set_fontsize(size)


def plot_reaching(data: ReachingData) -> Any:
    """Reproductions for three new poses inside (left) and outside (right) the range."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(7.4, 4.2))
    shown = ("TP-GMR (product, GMR)", "TP-GMR (GMR per frame, product)", "DS-GMR",
             "GMR (world)", "DMP")
    for ax, ex, where in zip(axes, (data.inside, data.outside), ("inside", "outside")):
        for i in range(len(ex.poses)):
            ax.plot(ex.ideal[i, :, 0], ex.ideal[i, :, 1], "k--", lw=1.5,
                    label="ideal" if i == 0 else None)
            for m in shown:
                ax.plot(ex.rep[m][i, :, 0], ex.rep[m][i, :, 1], color=_COLORS[m], lw=1,
                        label=m if i == 0 else None)
        ax.set_title(f"new poses {where} the range")
        ax.set_aspect("equal")
        ax.set(xlabel="x", ylabel="y")
    _font(axes)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.18, 1, 1))
    return fig


def figures(data: ReachingData) -> dict[str, Any]:
    """Local views, the two orders, frame relevance and reproductions for new poses."""
    return closed({"local_views": plot_local_views(data), "orders": plot_orders(data),
                   "relevance": plot_relevance(data), "reaching": plot_reaching(data)})


def plot_local_views(data: ReachingData) -> Any:
    """The demonstrations in the world and as seen from each of the two frames."""
    plt = pyplot()
    demo = data.example
    A, b = demo.frames()
    fig, axes = plt.subplots(1, 3, figsize=(7.4, 2.9))
    for x, pose in zip(demo.X, demo.poses):
        axes[0].plot(x[:, 0], x[:, 1], lw=1)
        _arrow(axes[0], pose[0], "tab:blue")
        _arrow(axes[0], pose[1], "tab:red")
    axes[0].set_title("world")
    for m, xi in enumerate(demo.data()):
        z = local_views(xi, A[m], b[m])                     # (P, T, 3)
        for p, ax in enumerate(axes[1:]):
            ax.plot(z[p, :, 1], z[p, :, 2], lw=1)
    for p, (ax, name) in enumerate(zip(axes[1:], ("start", "target"))):
        ax.plot(0, 0, "o", color=("tab:blue", "tab:red")[p])
        ax.arrow(0, 0, 0.25, 0, color=("tab:blue", "tab:red")[p], width=0.01)
        ax.set_title(f"{name} frame")
    for ax in axes:
        ax.set_aspect("equal")
    _font(axes)
    fig.tight_layout()
    return fig


def order_example_index(data: ReachingData) -> int:
    """The new pose (first data set, inside the range) where the product-first order jumps most."""
    return int(np.argmax(data.step_inside[TP_METHODS[0]][0]))


def plot_orders(data: ReachingData) -> Any:
    """Where the two TP-GMR orders differ: paths, positions over time and the
    components' time marginals (frames' and product's) for one new pose."""
    plt = pyplot()
    i = order_example_index(data)
    o = data.orders
    t = data.example.t
    fig, axes = plt.subplots(1, 3, figsize=(7.4, 3.3))
    labels = {TP_METHODS[0]: "product first", TP_METHODS[1]: "GMR per frame"}
    axes[0].plot(o.ideal[i, :, 0], o.ideal[i, :, 1], "k--", label="ideal")
    for m in TP_METHODS:
        axes[0].plot(o.rep[m][i, :, 0], o.rep[m][i, :, 1], color=_COLORS[m], label=labels[m])
        axes[1].plot(t, o.rep[m][i, :, 0], color=_COLORS[m])
        axes[1].plot(t, o.rep[m][i, :, 1], color=_COLORS[m], ls=":")
    _arrow(axes[0], o.poses[i, 0], "tab:blue")
    _arrow(axes[0], o.poses[i, 1], "tab:red")
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].set(title="paths", xlabel="x", ylabel="y")
    axes[1].set(xlabel="t", title="x(t) solid, y(t) dotted")
    grid = np.linspace(-0.3, 1.5, 400)
    for j in range(o.product_time.shape[1]):
        mu_f, sd_f = o.frames_time[i, 0, j]
        mu_p, sd_p = o.product_time[i, j]
        axes[2].plot(grid, np.exp(-0.5 * ((grid - mu_f) / sd_f) ** 2), color=f"C{j}", ls="--")
        axes[2].plot(grid, np.exp(-0.5 * ((grid - mu_p) / sd_p) ** 2), color=f"C{j}")
    axes[2].axvspan(t[0], t[-1], color="0.9", zorder=0)
    axes[2].set(xlabel="t", title="components over t")
    _font(axes)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=3, fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def plot_relevance(data: ReachingData) -> Any:
    """Each frame's share of the precision along the movement."""
    plt = pyplot()
    t = data.example.t
    fig, ax = plt.subplots(figsize=(6.0, 2.8))
    ax.stackplot(t, data.relevance.T, colors=("tab:blue", "tab:red"), alpha=0.7,
                 labels=("start frame", "target frame"))
    ax.set(xlabel="t", ylabel="share of the precision", ylim=(0, 1), xlim=(t[0], t[-1]))
    ax.legend(loc="center right", fontsize=9)
    _font(ax)
    fig.tight_layout()
    return fig


@register("tpgmm", "Task-parameterised GMM: two-frame reaching with TP-GMR, DS-GMR, GMR and DMP")
def run(scale: str = "default", progress: bool = False) -> Result:
    """Compute, tabulate and plot the reaching experiment."""
    data = compute(scale, progress)
    return Result(tables=tables(data), figures=figures(data), data=data)
