"""The 2-D via-point demo of the reference implementation dmpbbo, for a cross-check of PIᴮᴮ."""
from __future__ import annotations

from typing import Any

import numpy as np

from lfdtext.pibb import PIBB

__all__ = ["ReferenceDemoTask", "reference_demo_costs"]


class ReferenceDemoTask:
    """The 2-D via-point demo of the reference implementation dmpbbo [2]_, re-implemented.

    This is a different task from [1]_'s, used to compare lfdtext's PIᴮᴮ
    with the reference's on the reference's own problem: a DMP with a delayed
    goal (``g_d' = 15 (g - g_d) / tau``), sigmoid gating that falls to 0.1 at
    ``tau``, linear phase, spring-damper gains ``d = 20``, ``k = d^2 / 4``,
    integrated by explicit Euler steps for ``1.5 tau`` at ``dt = 0.01``; the
    forcing term of each dimension is a radial-basis network of ``n_basis``
    un-normalised Gaussians on the phase (centres evenly spread over
    [0, 1], neighbours crossing at height 0.9) whose weights are the
    parameters (dimension-major). Start ``(1.8, 2.0)``, goal ``(4.0, 3.0)``,
    ``tau = 0.5`` s. Cost: ``max(0, min_i ||y_i - v|| - 0.1)`` with
    ``v = (3, 3)``, plus ``5e-5 * sum ||y''||^2 / (T D)``.

    References
    ----------
    .. [1] T. Munzer, F. Stulp and O. Sigaud, "Non-linear regression
       algorithms for motor skill acquisition: a comparison".
    .. [2] F. Stulp, "DmpBbo", Journal of Open Source Software 4(37), 2019.
    """

    def __init__(self, n_basis: int = 10) -> None:
        self.n_basis = int(n_basis)
        self.tau = 0.5
        self.start = np.array([1.8, 2.0])
        self.goal = np.array([4.0, 3.0])
        self.viapoint = np.array([3.0, 3.0])
        self.radius = 0.1
        self.acceleration_weight = 5e-5
        duration = 1.5 * self.tau
        n = int(np.floor(duration / 0.01 + 1e-9)) + 1
        self.t = np.linspace(0.0, duration, n)
        tau = self.tau
        phase = np.minimum(self.t / tau, 1.0)
        # logistic gate h = K / (1 + (K - 1) exp(-r t)), h(0) = 1, about 0.1 at tau
        eps = 1e-6
        r = -np.log(((1.0 + eps) / 0.1 - 1.0) / eps) / tau
        t_infl = -np.log(1.0 / eps) / r
        K = 1.0 + np.exp(r * t_infl)
        self.gate = K / (1.0 + (K - 1.0) * np.exp(-r * self.t))
        c = np.linspace(0.0, 1.0, self.n_basis)
        width = (c[1] - c[0]) / np.sqrt(-8.0 * np.log(0.9))
        self.features = np.exp(-0.5 * ((phase[:, None] - c[None, :]) / width) ** 2)   # (T, n)
        self.delayed_goal = self.goal + (self.start - self.goal) * np.exp(
            -15.0 * self.t[:, None] / tau)

    @property
    def n_parameters(self) -> int:
        return 2 * self.n_basis

    def rollout(self, thetas: Any) -> tuple[np.ndarray, np.ndarray]:
        """Positions and accelerations (S, T, 2) of parameter vectors (S, 2 n_basis)."""
        th = np.atleast_2d(np.asarray(thetas, dtype=float))
        S = th.shape[0]
        W = th.reshape(S, 2, self.n_basis)
        force = self.gate[None, :, None] * np.einsum("tn,sdn->std", self.features, W)
        d, k, tau = 20.0, 100.0, self.tau
        y = np.broadcast_to(self.start, (S, 2)).copy()
        z = np.zeros((S, 2))
        T = self.t.size
        Y = np.empty((S, T, 2))
        A = np.empty((S, T, 2))
        yd: np.ndarray   # the rates, set at every step before the next one uses them
        zd: np.ndarray
        for i in range(T):
            if i > 0:                      # Euler step with the rates of the previous sample
                dt = self.t[i] - self.t[i - 1]
                y, z = y + dt * yd, z + dt * zd
            yd = z / tau
            zd = (-k * (y - self.delayed_goal[i]) - d * z) / tau + force[:, i] / tau
            Y[:, i], A[:, i] = y, zd / tau
        return Y, A

    def cost(self, thetas: Any) -> np.ndarray:
        """The demo's cost of parameter vectors (S, 2 n_basis); shape (S,)."""
        Y, A = self.rollout(thetas)
        dist = np.sqrt(((Y - self.viapoint) ** 2).sum(-1)).min(-1)
        via = np.maximum(dist - self.radius, 0.0)
        acc = self.acceleration_weight * (A**2).sum(axis=(1, 2)) / (2 * self.t.size)
        return via + acc


def reference_demo_costs(covar_update: str = "decay", n_seeds: int = 10, *, decay: float = 0.9,
                         n_updates: int = 40, n_samples: int = 10,
                         sigma0: float = 1000.0) -> np.ndarray:
    """Final costs of the mean of lfdtext's PIᴮᴮ on :class:`ReferenceDemoTask`, one per seed.

    The reference's setting: zero initial weights, ``Sigma^init = 1000 I``,
    10 samples per update, eliteness 10, 40 updates, exploration decay 0.9
    (``covar_update="decay"``) or none (``"fixed"``). Returns an array of
    shape (n_seeds, 2): the cost of the mean after ``n_updates - 1`` updates
    (the reference's last evaluation) and after ``n_updates``.
    """
    task = ReferenceDemoTask()
    out = np.empty((int(n_seeds), 2))
    for s in range(int(n_seeds)):
        search = PIBB(n_samples=n_samples, eliteness=10.0, covar_update=covar_update,
                      decay=decay if covar_update == "decay" else None, random_state=s)
        hist = search.optimize(task.cost, np.zeros(task.n_parameters), sigma0, n_updates)
        out[s] = hist.mean_costs[-2], hist.mean_costs[-1]
    return out
