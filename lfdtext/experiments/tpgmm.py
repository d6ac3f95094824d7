"""The chapter :doc:`Task-parameterised Gaussian mixtures </notebooks/tpgmm>`: two-frame
reaching in the
plane with TP-GMR, DS-GMR, GMR and a DMP (experiment 3a).

Every demonstration goes from a *start frame* to a *target frame*, each a
pose (position and heading) in a workspace of about 2 x 2 units. The ideal
movement for frames ``(p_0, a_0)`` and ``(p_1, a_1)`` is the cubic Hermite
curve that leaves ``p_0`` along the start frame's heading and arrives at
``p_1`` along the target frame's heading, with tangents of fixed length
(:func:`ideal_reach`); a demonstration adds a smooth deviation that vanishes
at both ends and a little white noise (:func:`reaching_demos`). The data set
is the book's own (same kind and size as the classic two-frame tutorial set:
4 demonstrations of 200 steps).

Protocol, as in the tutorial's reference code: train on 3 demonstrations,
reproduce the 4th for its own frames, RMSE to that demonstration
(``sqrt(mean_t ||x_hat(t) - x(t)||^2)``), all four held out in turn. Besides
that, models trained on all four demonstrations reproduce movements for new
frame poses drawn *inside* the demonstrated range and *outside* it (larger
displacements and turns), measured against the ideal movement; and models
trained on larger sets of the same kind show how the errors fall with the
number of demonstrations. Methods:

``TP-GMR (product, GMR)`` and ``TP-GMR (GMR per frame, product)``
    :class:`lfdtext.tpgmm.TPGMR` on ``[t, x, y]`` with time-driven frames, in
    its two orders (the second is the tutorial's TP-GMR);
``DS-GMR``
    TP-GMR (GMR in every frame, then product: the better order here) of the
    virtual attractor (:func:`lfdtext.dsgmr.virtual_attractor`,
    ``k_P = 100``, ``k_V = 2 sqrt(k_P)``) and the spring-damper following it
    from the new start (:func:`lfdtext.dsgmr.simulate`);
``LQR (minimal intervention)``
    the point mass tracking the TP-GMR path with a finite-horizon LQR whose
    tracking cost is weighed by the predicted precision
    (:func:`lfdtext.dsgmr.lqr_track`), the counterpart of the tutorial's
    TP-MPC;
``GMR (world)``
    time-driven :class:`lfdtext.gmr.GMR` in world coordinates (ignores frames);
``DMP``
    :class:`lfdtext.dmp.DMP` on the training demonstrations, rolled out from the
    new start to the new target (goal shifting).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfdtext.dmp import DMP
from lfdtext.dsgmr import lqr_track, simulate, virtual_attractor
from lfdtext.experiments import Result, Table, check_scale, register
from lfdtext.experiments._figures import pyplot
from lfdtext.gmr import GMR
from lfdtext.planar import hermite_path, rotation_2d
from lfdtext.tpgmm import TPGMR, local_views, time_frames
from lfdtext.validation import check_int

__all__ = ["SETTINGS", "ReachingSet", "ideal_reach", "sample_frames", "reaching_demos",
           "reproduce", "fit_orders", "max_step", "ReachingData", "order_example_index",
           "plot_local_views", "plot_orders", "plot_relevance", "compute", "tables",
           "figures", "run"]

#: Experiment settings per scale.
SETTINGS: dict[str, dict[str, Any]] = {
    "default": dict(n_sets=1, n_new=20, k_values=(2, 3, 4, 5, 6, 8), k=3,
                    n_demos_values=(4, 8, 16)),
    "full": dict(n_sets=10, n_new=100, k_values=(2, 3, 4, 5, 6, 8, 10), k=3,
                 n_demos_values=(4, 8, 16, 32)),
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
#: TP-GMR order used under DS-GMR and the LQR tracker (the tutorial's TP-GMR
#: route: GMR in every frame, then the product of the per-frame predictions).
CONTROLLER_ORDER = "gmr-then-product"


@dataclass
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
    """Synthetic demonstrations: the ideal movement plus a smooth deviation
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


def fit_orders(train: ReachingSet, k: int, seed: int = 0) -> dict[str, TPGMR]:
    """The two TP-GMR orders fitted as in :func:`reproduce`: {order: model}."""
    A, b = train.frames()
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        for order in ("product-then-gmr", "gmr-then-product"):
            out[order] = TPGMR(k, [0], order=order, max_iter=300,
                               random_state=seed).fit(train.data(), A, b)
    return out


def reproduce(train: ReachingSet, poses: np.ndarray, k: int, seed: int = 0,
              methods: tuple[str, ...] = METHODS) -> dict[str, np.ndarray]:
    """Fit every method on ``train`` and reproduce for new poses (n, 2, 3).

    Returns ``{method: (n, T, 2)}``.
    """
    t = train.t
    dt = t[1] - t[0]
    A, b = train.frames()
    nA, nb = pose_frames(poses)
    out: dict[str, np.ndarray] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)     # EM convergence at max_iter
        for order, name in (("product-then-gmr", "TP-GMR (product, GMR)"),
                            ("gmr-then-product", "TP-GMR (GMR per frame, product)")):
            if name in methods:
                model = TPGMR(k, [0], order=order, max_iter=300,
                              random_state=seed).fit(train.data(), A, b)
                out[name] = np.stack([model.predict(t, a, c) for a, c in zip(nA, nb)])
        if "DS-GMR" in methods:
            Y = np.stack([virtual_attractor(x, dt, K_P, K_V) for x in train.X])
            att = np.concatenate([train.data()[..., :1], Y], axis=2)
            model = TPGMR(k, [0], order=CONTROLLER_ORDER, max_iter=300,
                          random_state=seed).fit(att, A, b)
            eye = np.eye(2)
            runs = []
            for a, c, pose in zip(nA, nb, poses):
                mu = model.predict(t, a, c)
                runs.append(simulate(mu, K_P * eye, K_V * eye, dt, x0=pose[0, :2])[0])
            out["DS-GMR"] = np.stack(runs)
        if "LQR (minimal intervention)" in methods:
            model = TPGMR(k, [0], order=CONTROLLER_ORDER, max_iter=300,
                          random_state=seed).fit(train.data(), A, b)
            runs = []
            for a, c, pose in zip(nA, nb, poses):
                mu, cov = model.predict(t, a, c, return_cov=True)
                runs.append(lqr_track(mu, cov, dt, CONTROL_COST, x0=pose[0, :2])[0])
            out["LQR (minimal intervention)"] = np.stack(runs)
        if "GMR (world)" in methods:
            g = GMR(k, init="kmeans++", max_iter=300, random_state=seed).fit(
                np.tile(t, len(train.X)), train.X.reshape(-1, 2))
            out["GMR (world)"] = np.broadcast_to(g.predict(t[:, None]),
                                                 (len(poses), t.size, 2)).copy()
        if "DMP" in methods:
            dmp = DMP(n_basis=20, scaling="similarity").fit(t, train.X)
            runs = []
            for pose in poses:
                _, y = dmp.rollout(start=pose[0, :2], goal=pose[1, :2], dt=dt)
                runs.append(y[: t.size])
            out["DMP"] = np.stack(runs)
    return out


@dataclass
class ReachingData:
    """The experiment's numbers.

    Attributes
    ----------
    held_out : dict of str to ndarray of shape (n_sets, 4)
        RMSE to the held-out demonstration (train on 3), per method, data set, fold.
    held_out_ideal : dict of str to ndarray of shape (n_sets, 4)
        The same reproductions against the ideal movement of the held-out frames.
    new_inside, new_outside : dict of str to ndarray of shape (n_sets, n_new)
        RMSE to the ideal movement for new poses (trained on all 4).
    k_sweep : dict of int to ndarray of shape (n_sets, 4, 2)
        Held-out RMSE for each K, of the two TP-GMR orders.
    demos_sweep : dict of int to dict of str to ndarray of shape (n_sets, n_new)
        RMSE to the ideal movement for new poses inside the range, when
        trained on that many demonstrations (a larger set of the same kind).
    step_inside : dict of str to ndarray of shape (n_sets, n_new)
        Largest step between consecutive points of the reproductions for new
        poses inside the range (a jump between components shows here).
    relevance : ndarray of shape (T, P)
        Frame relevance (:meth:`lfdtext.tpgmm.TPGMR.frame_relevance`) along
        the movement for the first new pose inside the range (first data set).
    orders : dict
        For the first data set's new poses inside the range: the frames'
        and the product's components in the world (time means and standard
        deviations), for the figure of the two orders.
    example : dict
        One data set, new poses and reproductions for the figures.
    """

    scale: str
    k: int
    held_out: dict[str, np.ndarray] = field(default_factory=dict)
    held_out_ideal: dict[str, np.ndarray] = field(default_factory=dict)
    new_inside: dict[str, np.ndarray] = field(default_factory=dict)
    new_outside: dict[str, np.ndarray] = field(default_factory=dict)
    k_sweep: dict[int, np.ndarray] = field(default_factory=dict)
    demos_sweep: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)
    step_inside: dict[str, np.ndarray] = field(default_factory=dict)
    relevance: np.ndarray | None = None
    orders: dict[str, Any] = field(default_factory=dict)
    example: dict[str, Any] = field(default_factory=dict)


def _subset(data: ReachingSet, idx) -> ReachingSet:
    return ReachingSet(data.t, data.X[idx], data.poses[idx], data.ideal[idx])


def compute(scale: str = "default", progress: bool = False) -> ReachingData:
    """Run the protocol at ``scale`` (see :data:`SETTINGS`)."""
    cfg = SETTINGS[check_scale(scale)]
    k = cfg["k"]
    res = ReachingData(scale=scale, k=k)
    n_sets, n_new = cfg["n_sets"], cfg["n_new"]
    for m in METHODS:
        res.held_out[m] = np.empty((n_sets, N_DEMOS))
        res.held_out_ideal[m] = np.empty((n_sets, N_DEMOS))
        res.new_inside[m] = np.empty((n_sets, n_new))
        res.new_outside[m] = np.empty((n_sets, n_new))
        res.step_inside[m] = np.empty((n_sets, n_new))
    for kk in cfg["k_values"]:
        res.k_sweep[kk] = np.empty((n_sets, N_DEMOS, len(TP_METHODS)))
    sets = range(n_sets)
    if progress:
        from tqdm import tqdm
        sets = tqdm(sets, desc="reaching data sets")
    for s in sets:
        data = reaching_demos(seed=s)
        for j in range(N_DEMOS):
            train = _subset(data, [i for i in range(N_DEMOS) if i != j])
            pose = data.poses[j:j + 1]
            rep = reproduce(train, pose, k, seed=s)
            for m in METHODS:
                res.held_out[m][s, j] = _rmse(rep[m][0], data.X[j])
                res.held_out_ideal[m][s, j] = _rmse(rep[m][0], data.ideal[j])
            for kk in cfg["k_values"]:
                r = rep if kk == k else reproduce(train, pose, kk, seed=s, methods=TP_METHODS)
                res.k_sweep[kk][s, j] = [_rmse(r[m][0], data.X[j]) for m in TP_METHODS]
        rng = np.random.default_rng(1000 + s)
        for where, store in (("inside", res.new_inside), ("outside", res.new_outside)):
            poses = sample_frames(n_new, rng, where)
            ideal = np.stack([ideal_reach(p[0], p[1], data.t) for p in poses])
            rep = reproduce(data, poses, k, seed=s)
            for m in METHODS:
                store[m][s] = np.sqrt(np.mean(np.sum((rep[m] - ideal) ** 2, axis=-1), axis=1))
                if where == "inside":
                    res.step_inside[m][s] = max_step(rep[m])
            if s == 0:
                res.example[where] = dict(poses=poses[:3], ideal=ideal[:3],
                                          rep={m: rep[m][:3] for m in METHODS})
            if s == 0 and where == "inside":
                _order_example(res, data, poses, k, rep, ideal)
        if s == 0:
            res.example["data"] = data
        rng = np.random.default_rng(2000 + s)
        poses = sample_frames(n_new, rng, "inside")
        ideal = np.stack([ideal_reach(p[0], p[1], data.t) for p in poses])
        for n_demos in cfg["n_demos_values"]:
            rep = reproduce(reaching_demos(n_demos=n_demos, seed=5000 + s), poses, k, seed=s)
            store = res.demos_sweep.setdefault(n_demos, {m: np.empty((n_sets, n_new))
                                                         for m in METHODS})
            for m in METHODS:
                store[m][s] = np.sqrt(np.mean(np.sum((rep[m] - ideal) ** 2, axis=-1), axis=1))
    return res


def _order_example(res: ReachingData, data: ReachingSet, poses: np.ndarray, k: int,
                   rep: dict[str, np.ndarray], ideal: np.ndarray) -> None:
    """Components of both orders for new poses, and the frame relevance (first pose)."""
    models = fit_orders(data, k)
    nA, nb = pose_frames(poses)
    frames_t, product_t = [], []
    tp = models["product-then-gmr"].tpgmm_
    for a, c in zip(nA, nb):
        g = tp.product_gaussians(a, c)
        product_t.append(np.stack([g.mean[:, 0], np.sqrt(g.cov[:, 0, 0])], axis=1))
        fg = tp.frame_gaussians(a, c)
        frames_t.append(np.stack([[f.mean[:, 0], np.sqrt(f.cov[:, 0, 0])] for f in fg]))
    res.orders = dict(poses=poses, frames_time=np.stack(frames_t).transpose(0, 1, 3, 2),
                      product_time=np.stack(product_t), weights=tp.weights_.copy(),
                      rep={m: rep[m] for m in TP_METHODS}, ideal=ideal)
    res.relevance = models["gmr-then-product"].frame_relevance(data.t, nA[0], nb[0])


def tables(data: ReachingData) -> dict[str, Table]:
    """Held-out RMSE, new-pose errors, the K sweep and the demonstration-count sweep."""
    rows = []
    for m in METHODS:
        rows.append([m, float(data.held_out[m].mean()), float(data.held_out_ideal[m].mean()),
                     float(np.median(data.new_inside[m])), float(np.median(data.new_outside[m]))])
    main = Table(["method", "held-out RMSE (to demo)", "held-out RMSE (to ideal)",
                  "new poses inside: median RMSE", "new poses outside: median RMSE"], rows,
                 caption=f"Two-frame reaching, K = {data.k}: train on 3 demonstrations, "
                         "reproduce the 4th (mean over folds and data sets); new poses "
                         "against the ideal movement")
    sweep = Table(["K"] + [f"{m}: held-out RMSE" for m in TP_METHODS],
                  [[kk] + [float(x) for x in v.mean(axis=(0, 1))]
                   for kk, v in data.k_sweep.items()],
                  caption="Held-out RMSE (train on 3, reproduce the 4th) against the number "
                          "of components")
    demos = Table(["demonstrations"] + list(METHODS),
                  [[n] + [float(np.median(v[m])) for m in METHODS]
                   for n, v in data.demos_sweep.items()],
                  caption=f"Median RMSE to the ideal movement for new poses inside the range "
                          f"against the number of training demonstrations (K = {data.k})")
    return {"reaching": main, "reaching_k_sweep": sweep, "reaching_demos_sweep": demos}


def figures(data: ReachingData) -> dict[str, Any]:
    """Demonstrations with their frames, and reproductions for new poses."""
    plt = pyplot()

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    demo = data.example["data"]
    ax = axes[0]
    for x, pose in zip(demo.X, demo.poses):
        ax.plot(x[:, 0], x[:, 1], color="0.4", lw=1)
        for p, col in zip(pose, ("tab:blue", "tab:red")):
            d = 0.25 * rotation_2d(p[2])[:, 0]
            ax.arrow(p[0], p[1], d[0], d[1], color=col, width=0.01)
    ax.set_title("demonstrations (start frame blue, target red)")
    colors = dict(zip(METHODS, ("tab:green", "tab:olive", "tab:purple", "tab:cyan", "tab:orange",
                                "tab:brown")))
    for ax, where in zip(axes[1:], ("inside", "outside")):
        ex = data.example[where]
        for i in range(len(ex["poses"])):
            ax.plot(ex["ideal"][i, :, 0], ex["ideal"][i, :, 1], "k--", lw=1.5,
                    label="ideal" if i == 0 else None)
            for m in ("TP-GMR (product, GMR)", "TP-GMR (GMR per frame, product)", "DS-GMR",
                      "GMR (world)", "DMP"):
                ax.plot(ex["rep"][m][i, :, 0], ex["rep"][m][i, :, 1], color=colors[m], lw=1,
                        label=m if i == 0 else None)
        ax.set_title(f"new poses {where} the demonstrated range")
    axes[2].legend(fontsize=8)
    for ax in axes:
        ax.set_aspect("equal")
    fig.tight_layout()
    return {"reaching": fig, "orders": plot_orders(data), "relevance": plot_relevance(data),
            "local_views": plot_local_views(data)}


def _arrow(ax, pose, color, length=0.25):
    d = length * rotation_2d(pose[2])[:, 0]
    ax.arrow(pose[0], pose[1], d[0], d[1], color=color, width=0.01)


def plot_local_views(data: ReachingData):
    """The demonstrations in the world and as seen from each of the two frames."""
    plt = pyplot()

    demo = data.example["data"]
    A, b = demo.frames()
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for x, pose in zip(demo.X, demo.poses):
        axes[0].plot(x[:, 0], x[:, 1], lw=1)
        _arrow(axes[0], pose[0], "tab:blue")
        _arrow(axes[0], pose[1], "tab:red")
    axes[0].set_title("world: demonstrations and their frames")
    for m, xi in enumerate(demo.data()):
        z = local_views(xi, A[m], b[m])                     # (P, T, 3)
        for p, ax in enumerate(axes[1:]):
            ax.plot(z[p, :, 1], z[p, :, 2], lw=1)
    for p, (ax, name) in enumerate(zip(axes[1:], ("start", "target"))):
        ax.plot(0, 0, "o", color=("tab:blue", "tab:red")[p])
        ax.arrow(0, 0, 0.25, 0, color=("tab:blue", "tab:red")[p], width=0.01)
        ax.set_title(f"seen from the {name} frame")
    for ax in axes:
        ax.set_aspect("equal")
    fig.tight_layout()
    return fig


def order_example_index(data: ReachingData) -> int:
    """The new pose (first data set, inside the range) where the product-first order jumps most."""
    return int(np.argmax(data.step_inside[TP_METHODS[0]][0]))


def plot_orders(data: ReachingData):
    """Where the two TP-GMR orders differ: paths, positions over time and the
    components' time marginals (frames' and product's) for one new pose."""
    plt = pyplot()

    i = order_example_index(data)
    o = data.orders
    t = data.example["data"].t
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    cols = {TP_METHODS[0]: "tab:green", TP_METHODS[1]: "tab:olive"}
    axes[0].plot(o["ideal"][i, :, 0], o["ideal"][i, :, 1], "k--", label="ideal")
    for m in TP_METHODS:
        axes[0].plot(o["rep"][m][i, :, 0], o["rep"][m][i, :, 1], color=cols[m], label=m)
        axes[1].plot(t, o["rep"][m][i, :, 0], color=cols[m])
        axes[1].plot(t, o["rep"][m][i, :, 1], color=cols[m], ls=":")
    _arrow(axes[0], o["poses"][i, 0], "tab:blue")
    _arrow(axes[0], o["poses"][i, 1], "tab:red")
    axes[0].set(aspect="equal", title="reproductions for one new pose")
    axes[0].legend(fontsize=8)
    axes[1].set(xlabel="t", title="x(t) solid, y(t) dotted")
    grid = np.linspace(-0.3, 1.5, 400)
    for j in range(o["product_time"].shape[1]):
        mu_f, sd_f = o["frames_time"][i, 0, j]
        mu_p, sd_p = o["product_time"][i, j]
        col = f"C{j}"
        axes[2].plot(grid, np.exp(-0.5 * ((grid - mu_f) / sd_f) ** 2), color=col, ls="--")
        axes[2].plot(grid, np.exp(-0.5 * ((grid - mu_p) / sd_p) ** 2), color=col)
    axes[2].axvspan(t[0], t[-1], color="0.9", zorder=0)
    axes[2].set(xlabel="t", title="components over time: each frame (dashed)\n"
                                  "and their product (solid)")
    fig.tight_layout()
    return fig


def plot_relevance(data: ReachingData):
    """Each frame's share of the precision along the movement."""
    plt = pyplot()

    t = data.example["data"].t
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.stackplot(t, data.relevance.T, colors=("tab:blue", "tab:red"), alpha=0.7,
                 labels=("start frame", "target frame"))
    ax.set(xlabel="t", ylabel="share of the precision", ylim=(0, 1), xlim=(t[0], t[-1]))
    ax.legend(loc="center right")
    fig.tight_layout()
    return fig


@register("tpgmm", "Task-parameterised GMM: two-frame reaching with TP-GMR, DS-GMR, GMR and DMP")
def run(scale: str = "default", progress: bool = False) -> Result:
    """Compute, tabulate and plot the reaching experiment."""
    data = compute(scale, progress)
    return Result(tables=tables(data), figures=figures(data), data=data)
