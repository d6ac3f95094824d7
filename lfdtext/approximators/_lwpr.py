"""Locally weighted projection regression (LWPR), after Vijayakumar, D'Souza & Schaal (2005).

Each receptive field ``k`` has a centre ``c_k``, a distance metric
``D_k = M_k^T M_k`` (``M_k`` upper triangular) and the Gaussian weight
``w_k(x) = exp(-1/2 (x - c_k)^T D_k (x - c_k))``. Inside a field the output
is regressed by incremental partial least squares on the inputs centred at
the field's weighted mean. For one training sample ``(x, y)``:

1. every field with ``w_k > 0.001`` updates its forgetting-weighted means,
   its PLS projections (directions ``u_r``, input loadings ``p_r``,
   regression coefficients ``beta_r``, [2]_, Table 3), its cross-validation
   error statistics, and its distance metric by one gradient step on the
   penalised leave-one-out cost
   ``J = 1/W sum_i w_i ||y_i - yhat_{i,-i}||^2 + gamma/n sum_ij D_ij^2``
   (the incremental gradient of [2]_, Table 4, with its step-size safety:
   a step larger than a tenth of the largest entry of ``M`` halves the
   learning rate instead);
2. a field adds a PLS projection when the last one reduced the
   cross-validation error by the factor ``add_threshold``;
3. if no field is activated by more than ``w_gen`` a new field is centred
   at ``x`` with the metric ``init_D`` (or, if the closest field is
   trustworthy and activated by more than ``w_gen / 10``, a copy of its
   metric); if two fields are both activated by more than ``w_prune``, the
   wider one (smaller trace of ``D``) is removed.

The forgetting factor of each projection starts at ``init_lambda`` and
moves towards ``final_lambda`` at the rate ``tau_lambda``. Meta learning of
the learning rates (an option of the reference library) is not implemented.

In the unified view of [1]_ (Table 1), the PLS model of a field is a line in
``x``: its slope is ``sum_r beta_r t_r`` with ``s_r = t_r^T (x - xbar_k)`` the
projections, and its offset is its value at the centre ``c_k``. A field
that is not yet trustworthy (seen no more than ``2 d`` weighted samples) is
left out of the prediction, as in LWPR; in the view its prior is 0 (every
other field has prior 1; while no field is trustworthy yet, all have prior 1). Unlike the reference library, the prediction
blends all trustworthy fields (no activation cut-off at 0.001), so the
model is defined everywhere.

References
----------
.. [1] Munzer, T., Stulp, F. and Sigaud, O. (2014). Non-linear regression
   algorithms for motor skill acquisition: a comparison. *JFPDA*.
.. [2] Vijayakumar, S., D'Souza, A. and Schaal, S. (2005). Incremental
   online learning in high dimensions. *Neural Computation* 17(12),
   2602-2634.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lfdtext.approximators._base import MixtureOfLinearModels
from lfdtext.base import check_n_features
from lfdtext.validation import check_array, check_float, check_int, check_random_state

__all__ = ["LWPR"]

# Field statistics, all with a leading axis over fields; "R" is the
# projection axis (at most d_in projections).
_STATE = ("c", "M", "D", "alpha", "mean_x", "beta0", "n_reg", "U", "P", "beta", "SXY",
          "SSs2", "SSY", "SSX", "sum_w", "lam", "n_data", "sum_ecv2", "sum_e2", "H", "r",
          "trust")
_INIT_S2 = 1e-10


def _widths(D: np.ndarray) -> np.ndarray:
    """Lower Cholesky factors of the receptive fields' covariances ``D_k^{-1}``.

    Raises
    ------
    ValueError
        If a learnt distance metric is no longer finite and positive definite:
        its gradient steps scale with the squared prediction errors, so targets
        far from order one make them diverge.
    """
    try:
        if np.all(np.isfinite(D)):
            widths = np.linalg.cholesky(np.linalg.inv(D))
            if np.all(np.isfinite(widths)):
                return widths
    except np.linalg.LinAlgError:
        pass
    raise ValueError("y: the distance metrics learnt by LWPR diverged (they are no longer "
                     "finite and positive definite); its gradient steps scale with the squared "
                     "errors, so rescale y to values of order one")


class LWPR(MixtureOfLinearModels):
    """Locally weighted projection regression ([2]_; one output).

    Parameters
    ----------
    w_gen : float, default 0.1
        A new receptive field is created when no field's activation exceeds
        ``w_gen`` (in (0, 1)).
    init_D : float, array_like of shape (d_in,) or (d_in, d_in), default 25.0
        Distance metric of new fields (a scalar means ``init_D * I``; must
        be symmetric positive definite). The paper's ``init_d``.
    init_alpha : float, default 50.0
        Initial learning rate of the distance-metric gradient descent (> 0).
    penalty : float, default 1e-6
        Weight ``gamma >= 0`` of the term ``gamma / d * sum_ij D_ij^2`` of each
        receptive field's cost, which keeps the distance metric ``D`` from
        growing without bound (fields shrinking onto single points). This is
        a penalty on the metric, not a ridge penalty on regression weights
        (the ``regularization`` of :class:`RBFN`, :class:`LWR`,
        :class:`IRFRLS` and :class:`lfdtext.dmp.DMP`), hence its own name.
    w_prune : float, default 1.0
        Two fields both activated above ``w_prune`` (in (0, 1]) cause the
        wider one to be removed; 1 disables pruning.
    diag_only : bool, default True
        Adapt only the diagonal of ``M`` (axis-aligned fields).
    update_D : bool, default True
        Adapt the distance metrics at all.
    init_lambda : float, default 0.999
        Initial forgetting factor, in (0, 1].
    final_lambda : float, default 0.99999
        Forgetting factor approached as training goes on, in (0, 1].
    tau_lambda : float, default 0.9999
        Rate of the schedule from ``init_lambda`` to ``final_lambda``, in (0, 1].
    add_threshold : float, default 0.5
        A projection is added when the last one leaves less than this
        fraction of the previous cross-validation error.
    n_iter : int, default 20
        Passes over the training data in :meth:`fit`.
    shuffle : bool, default True
        Visit the samples of each pass of :meth:`fit` in a random order.
    random_state : None, int or numpy.random.Generator
        For the shuffling.

    Attributes
    ----------
    centers_, widths_, offsets_, slopes_, priors_
        The unified view ([1]_, Table 1); ``widths_`` are the lower Cholesky
        factors of ``D_k^{-1}``, ``priors_`` 1 for trustworthy fields, else 0.
    distance_metrics_ : ndarray of shape (E, d_in, d_in)
        The ``D_k``.
    n_projections_ : ndarray of shape (E,)
        PLS projections per field.
    n_samples_seen_ : int
        Training updates so far.

    Notes
    -----
    Implements Eq. (14) and Sec. 3.2.2 of Munzer, Stulp & Sigaud (2014); book: chapter
    :doc:`One family of function approximators </notebooks/approximators>`, eq.
    :math:numref:`eq-fa-lwpr`.

    References
    ----------
    .. [1] Munzer, T., Stulp, F. and Sigaud, O. (2014). Non-linear regression
       algorithms for motor skill acquisition: a comparison. *JFPDA*.
    .. [2] Vijayakumar, S., D'Souza, A. and Schaal, S. (2005). Incremental
       online learning in high dimensions. *Neural Computation* 17(12),
       2602-2634.
    """

    _blocks = ("offsets", "slopes", "positions", "shapes")
    _state_attributes = ("state_",)

    @property
    def _full_shapes(self) -> bool:  # the whole factor is adapted unless diag_only
        return not self.diag_only

    def __init__(self, w_gen: float = 0.1, *, init_D: ArrayLike = 25.0, init_alpha: float = 50.0,
                 penalty: float = 1e-6, w_prune: float = 1.0, diag_only: bool = True,
                 update_D: bool = True, init_lambda: float = 0.999,
                 final_lambda: float = 0.99999, tau_lambda: float = 0.9999,
                 add_threshold: float = 0.5, n_iter: int = 20, shuffle: bool = True,
                 random_state: int | np.random.Generator | None = None) -> None:
        self.w_gen = w_gen
        self.init_D = init_D
        self.init_alpha = init_alpha
        self.penalty = penalty
        self.w_prune = w_prune
        self.diag_only = diag_only
        self.update_D = update_D
        self.init_lambda = init_lambda
        self.final_lambda = final_lambda
        self.tau_lambda = tau_lambda
        self.add_threshold = add_threshold
        self.n_iter = n_iter
        self.shuffle = shuffle
        self.random_state = random_state

    # ------------------------------------------------------------ settings
    def _settings(self, d: int) -> dict[str, Any]:
        s: dict[str, Any] = {}
        s["w_gen"] = check_float(self.w_gen, "w_gen", minimum=0.0, strict_minimum=True,
                                 maximum=1.0)
        s["init_alpha"] = check_float(self.init_alpha, "init_alpha", minimum=0.0,
                                      strict_minimum=True)
        s["penalty"] = check_float(self.penalty, "penalty", minimum=0.0)
        s["w_prune"] = check_float(self.w_prune, "w_prune", minimum=0.0, strict_minimum=True,
                                   maximum=1.0)
        for name in ("init_lambda", "final_lambda", "tau_lambda"):
            s[name] = check_float(getattr(self, name), name, minimum=0.0, strict_minimum=True,
                                  maximum=1.0)
        s["add_threshold"] = check_float(self.add_threshold, "add_threshold", minimum=0.0,
                                         strict_minimum=True)
        for name in ("diag_only", "update_D", "shuffle"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise TypeError(f"{name} must be a bool, got {getattr(self, name)!r}")
        s["update_D"], s["diag_only"] = bool(self.update_D), bool(self.diag_only)
        s["n_iter"] = check_int(self.n_iter, "n_iter", minimum=1)
        D0 = check_array(self.init_D, "init_D", ndim=(0, 1, 2), min_rows=0)
        if D0.ndim == 0:
            D0 = float(D0) * np.eye(d)
        elif D0.ndim == 1:
            if D0.shape != (d,):
                raise ValueError(f"init_D must have {d} entries, got shape {D0.shape}")
            D0 = np.diag(D0)
        elif D0.shape != (d, d):
            raise ValueError(f"init_D must be ({d}, {d}), got shape {D0.shape}")
        if not np.allclose(D0, D0.T):
            raise ValueError("init_D must be symmetric")
        if self.diag_only and np.any(D0 != np.diag(np.diag(D0))):
            raise ValueError("init_D must be diagonal when diag_only=True")
        try:
            L = np.linalg.cholesky(D0)
        except np.linalg.LinAlgError:
            raise ValueError("init_D must be positive definite") from None
        s["init_D"] = D0
        s["init_M"] = L.T.copy()                          # upper: D = M^T M
        # the entries of M adapted: the diagonal, or the upper triangle
        s["adapted"] = (np.eye(d, dtype=bool) if s["diag_only"]
                        else np.triu(np.ones((d, d), dtype=bool)))
        return s

    # ------------------------------------------------------------ state
    def _empty_state(self, d: int) -> dict[str, np.ndarray]:
        R = d
        z = {"c": (0, d), "M": (0, d, d), "D": (0, d, d), "alpha": (0, d, d), "mean_x": (0, d),
             "beta0": (0,), "U": (0, R, d), "P": (0, R, d), "beta": (0, R), "SXY": (0, R, d),
             "SSs2": (0, R), "SSY": (0, R), "SSX": (0, R, d), "sum_w": (0, R), "lam": (0, R),
             "n_data": (0, R), "sum_ecv2": (0, R), "sum_e2": (0,), "H": (0, R), "r": (0, R)}
        st = {k: np.zeros(v) for k, v in z.items()}
        st["n_reg"] = np.zeros(0, dtype=np.intp)
        st["trust"] = np.zeros(0, dtype=bool)
        return st

    def _add_field(self, st: dict[str, np.ndarray], s: dict[str, Any], x: np.ndarray,
                   y: float, template: int | None) -> None:
        d = x.size
        R = d
        new: dict[str, np.ndarray] = {}
        if template is None:
            n_reg = 2 if d > 1 else 1
            new["D"], new["M"] = s["init_D"], s["init_M"]
            new["alpha"] = np.triu(np.full((d, d), s["init_alpha"]))
            new["beta0"] = np.array(y)
        else:
            n_reg = int(st["n_reg"][template])
            for k in ("D", "M", "alpha", "beta0"):
                new[k] = st[k][template]
        eye = np.eye(R, d)
        act = np.arange(R) < n_reg
        new.update(c=x, mean_x=np.zeros(d), n_reg=np.array(n_reg),
                   U=eye * act[:, None], P=eye * act[:, None], beta=np.zeros(R),
                   SXY=np.zeros((R, d)), SSs2=np.where(act, _INIT_S2, 0.0), SSY=np.zeros(R),
                   SSX=np.zeros((R, d)), sum_w=np.where(act, 1e-10, 0.0),
                   lam=np.where(act, s["init_lambda"], 0.0), n_data=np.where(act, 1e-10, 0.0),
                   sum_ecv2=np.zeros(R), sum_e2=np.array(0.0), H=np.zeros(R), r=np.zeros(R),
                   trust=np.array(False))
        for k in _STATE:
            st[k] = np.concatenate([st[k], np.asarray(new[k], dtype=st[k].dtype)[None]])

    @staticmethod
    def _project(z: np.ndarray, U: np.ndarray, P: np.ndarray, act: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """PLS projections ``s`` (K, R) of ``z`` (K, d) and the residual inputs (K, R, d).

        Past the last active projection of every field the projections are 0
        and the residual stays as it is, so the loop stops there.
        """
        K, R, d = U.shape
        s = np.zeros((K, R))
        xres = np.empty((K, R, d))
        zr = z.copy()
        n_act = int(act.any(axis=0).sum())                      # act is j < n_reg per field
        for j in range(n_act):
            xres[:, j] = zr
            s[:, j] = np.einsum("kd,kd->k", U[:, j], zr) * act[:, j]
            zr = zr - P[:, j] * s[:, j, None]
        xres[:, n_act:] = zr[:, None]
        return s, xres

    def _update_one(self, st: dict[str, np.ndarray], s: dict[str, Any], x: np.ndarray,
                    y: float) -> None:
        K = st["c"].shape[0]
        if K:
            dxall = x[None] - st["c"]
            q = None
            if s["diagonal_D"]:   # the off-diagonal terms are exact zeros: the same sum
                q = np.einsum("ki,ki,ki->k", dxall, np.diagonal(st["D"], axis1=1, axis2=2),
                              dxall)
            if q is None or not np.all(np.isfinite(q)):
                q = np.einsum("ki,kij,kj->k", dxall, st["D"], dxall)
            wall = np.exp(-0.5 * q)
        else:
            wall = np.zeros(0)
        idx = np.flatnonzero(wall > 0.001)
        if idx.size:
            self._update_fields(st, s, x, y, idx, wall[idx])
        # add or prune
        order = np.argsort(-wall)
        w_max = wall[order[0]] if K else 0.0
        if w_max <= s["w_gen"]:
            tmpl = None
            if K and w_max > 0.1 * s["w_gen"] and st["trust"][order[0]]:
                tmpl = int(order[0])
            self._add_field(st, s, x, y, tmpl)
        elif K > 1 and wall[order[1]] > s["w_prune"]:
            a, b = int(order[0]), int(order[1])
            tr = np.trace(st["D"], axis1=1, axis2=2)
            gone = a if tr[a] < tr[b] else b
            for k in _STATE:
                st[k] = np.delete(st[k], gone, axis=0)

    def _update_fields(self, st: dict[str, np.ndarray], s: dict[str, Any], x: np.ndarray,
                       y: float, idx: np.ndarray, w: np.ndarray) -> None:
        sel: np.ndarray | slice = idx
        if idx[-1] - idx[0] + 1 == idx.size:   # consecutive fields: views, written in place
            sel = slice(int(idx[0]), int(idx[-1]) + 1)
        f = {k: st[k][sel] for k in _STATE}
        K, d = f["c"].shape
        R = d
        n_reg = f["n_reg"]
        act = np.arange(R)[None] < n_reg[:, None]                     # (K, R)
        last = n_reg - 1
        rows = np.arange(K)
        lam = f["lam"]

        # -- weighted means
        swl = f["sum_w"][:, 0] * lam[:, 0]
        inv = 1.0 / (swl + w)
        f["mean_x"] = (swl[:, None] * f["mean_x"] + w[:, None] * x) * inv[:, None]
        f["beta0"] = (swl * f["beta0"] + w * y) * inv
        z = x[None] - f["mean_x"]
        ymz = y - f["beta0"]

        # -- PLS regression (projections with the current directions)
        sp, xres = self._project(z, f["U"], f["P"], act)
        yres = np.cumsum(f["beta"] * sp, axis=1)
        f["sum_w"] = np.where(act, f["sum_w"] * lam + w[:, None], f["sum_w"])
        e_cv = ymz[:, None] - yres                                    # (K, R)
        ytar = np.concatenate([ymz[:, None], e_cv[:, :-1]], axis=1)
        lam_slow = 0.9 + 0.1 * lam
        SXY = f["SXY"] * lam_slow[:, :, None] + (w[:, None] * ytar)[:, :, None] * xres
        f["SXY"] = np.where(act[:, :, None], SXY, f["SXY"])
        norm = np.linalg.norm(f["SXY"], axis=2)
        ok = act & (norm**2 > 1e-24)
        f["U"] = np.where(ok[:, :, None], f["SXY"] / np.where(norm > 0, norm, 1.0)[:, :, None],
                          f["U"])
        wsp = w[:, None] * sp
        f["SSs2"] = np.where(act, lam * f["SSs2"] + sp * wsp, f["SSs2"])
        f["SSY"] = np.where(act, lam * f["SSY"] + ytar * wsp, f["SSY"])
        f["SSX"] = np.where(act[:, :, None], lam[:, :, None] * f["SSX"]
                            + wsp[:, :, None] * xres, f["SSX"])
        safe = np.where(act, f["SSs2"], 1.0)
        f["beta"] = np.where(act, f["SSY"] / safe, 0.0)
        f["P"] = np.where(act[:, :, None], f["SSX"] / safe[:, :, None], f["P"])
        sn, _ = self._project(z, f["U"], f["P"], act)                 # with the new directions
        use_last = f["n_data"][rows, last] > 2.0 * d
        contrib = f["beta"] * sn * act
        ypred = contrib.sum(axis=1) - np.where(use_last, 0.0, contrib[rows, last])
        prev = np.maximum(last - 1, 0)
        e_cv_R = np.where(use_last, e_cv[rows, last],
                          np.where(last > 0, e_cv[rows, prev], ymz))
        e = ymz - ypred
        stats = f["n_data"][:, 0] * (1.0 - lam[:, 0]) > 0.1
        f["sum_e2"] = np.where(stats, f["sum_e2"] * lam[rows, last] + w * e * e, f["sum_e2"])
        f["sum_ecv2"] = np.where(stats[:, None] & act,
                                 f["sum_ecv2"] * lam + w[:, None] * e_cv**2, f["sum_ecv2"])
        f["trust"] = f["trust"] | (f["n_data"][:, 0] > 2.0 * d)

        # -- distance metric: one gradient step on the penalised leave-one-out cost
        if s["update_D"]:
            self._update_metric(f, s, x, w, sn, e_cv_R, e, act, last, rows, d)

        # -- add a projection where the last one still lowers the leave-one-out error
        if R > 1:
            act = self._add_projections(f, s, rows, last, prev, d)

        # -- counts and forgetting schedule
        f["n_data"] = np.where(act, f["n_data"] * f["lam"] + 1.0, f["n_data"])
        f["lam"] = np.where(act, s["tau_lambda"] * f["lam"]
                            + s["final_lambda"] * (1.0 - s["tau_lambda"]), f["lam"])
        for name in _STATE:
            st[name][sel] = f[name]

    @staticmethod
    def _add_projections(f: dict[str, np.ndarray], s: dict[str, Any], rows: np.ndarray,
                         last: np.ndarray, prev: np.ndarray, d: int) -> np.ndarray:
        """Give a field one more PLS direction where its last one helped enough.

        A field with fewer than ``d`` directions gets one when the
        leave-one-out error of its last direction is below ``add_threshold``
        times that of the one before, once the last has seen nearly all of
        the field's data. Returns the new active mask ``(K, R)``.
        """
        n_reg, lam = f["n_reg"], f["lam"]
        can = n_reg < d
        mse_n = f["sum_ecv2"][rows, last] / np.maximum(f["sum_w"][rows, last], 1e-300) + 1e-10
        mse_p = (f["sum_ecv2"][rows, prev] / np.maximum(f["sum_w"][rows, prev], 1e-300)
                 + 1e-10)
        add = (can & (last > 0) & (mse_n < s["add_threshold"] * mse_p)
               & (f["n_data"][rows, last] > 0.99 * f["n_data"][:, 0])
               & (f["n_data"][rows, last] * (1.0 - lam[rows, last]) > 0.5))
        for k in np.flatnonzero(add):
            j = n_reg[k]
            f["SSs2"][k, j] = _INIT_S2
            f["U"][k, j] = np.eye(d)[j]
            f["P"][k, j] = np.eye(d)[j]
            f["sum_w"][k, j] = 1e-10
            f["lam"][k, j] = s["init_lambda"]
            f["n_data"][k, j] = 0.0
            f["n_reg"][k] = j + 1
        return np.arange(f["SSs2"].shape[1])[None] < f["n_reg"][:, None]

    @staticmethod
    def _update_metric(f: dict[str, np.ndarray], s: dict[str, Any], x: np.ndarray,
                       w: np.ndarray, sn: np.ndarray, e_cv: np.ndarray, e: np.ndarray,
                       act: np.ndarray, last: np.ndarray, rows: np.ndarray, d: int) -> None:
        lam = f["lam"]
        deriv = act & (f["n_data"] * (1.0 - lam[:, :1]) > 0.1)          # (K, R)
        go = deriv[:, 0]
        if not np.any(go):
            return
        SS = np.where(deriv, f["SSs2"], 1.0)
        h = w * np.sum(np.where(deriv, sn**2 / SS, 0.0), axis=1)
        W = f["sum_w"][:, 0]
        use_last = f["n_data"][rows, last] > 2.0 * d
        E = np.where(last == 0, f["sum_ecv2"][:, 0],
                     np.where(use_last, f["sum_ecv2"][rows, last],
                              f["sum_ecv2"][rows, np.maximum(last - 1, 0)]))
        trans = np.minimum((f["sum_e2"] / (E + 1e-10)) ** 4, 1.0)
        Ps = np.where(deriv, sn / SS, 0.0)
        dJ1dw = (-E / W + e_cv**2
                 - np.sum(2.0 * Ps * e[:, None] * f["H"] + 2.0 * Ps**2 * f["r"], axis=1)) / W
        dx = x[None] - f["c"]
        M, D = f["M"], f["D"]
        pen = s["penalty"] / d
        dwdq = -0.5 * w
        Mdx = np.einsum("kij,kj->ki", M, dx)
        upper = s["adapted"]
        s_diag = s["diag_only"]
        dwdM = 2.0 * dwdq[:, None, None] * Mdx[:, :, None] * dx[:, None, :]
        dJ2dM = 4.0 * pen * (M @ D)
        dJdM = (w / W)[:, None, None] * dJ2dM + dwdM * dJ1dw[:, None, None]
        dJdM = np.where(upper, dJdM, 0.0)
        maxM = np.max(np.abs(np.where(upper, M, 0.0)), axis=(1, 2))
        delta = f["alpha"] * trans[:, None, None] * dJdM
        too_big = (delta > 0.1 * maxM[:, None, None]) & upper & go[:, None, None]
        step = upper & go[:, None, None] & ~too_big
        f["alpha"] = np.where(too_big, 0.5 * f["alpha"], f["alpha"])
        f["M"] = np.where(step, M - delta, M)
        if s_diag:
            diag = np.diagonal(f["M"], axis1=1, axis2=2)
            f["D"] = np.where(go[:, None, None], np.einsum("ki,ij->kij", diag**2, np.eye(d)), D)
        else:
            f["D"] = np.where(go[:, None, None], np.swapaxes(f["M"], 1, 2) @ f["M"], D)
        upd = deriv & go[:, None]
        f["H"] = np.where(upd, lam * f["H"] + (w / (1.0 - h))[:, None] * sn * e_cv[:, None]
                          * trans[:, None], f["H"])
        f["r"] = np.where(upd, lam * f["r"] + (w**2 * e_cv**2 / (1.0 - h))[:, None] * sn**2
                          * trans[:, None], f["r"])

    # ------------------------------------------------------------ view
    def _export(self, st: dict[str, np.ndarray], n_features: int, output_1d: bool) -> None:
        K, d = st["c"].shape
        R = d
        act = np.arange(R)[None] < st["n_reg"][:, None]
        # slope: s = T z with T built by the projection recursion on the identity
        T = np.zeros((K, R, d))
        Z = np.broadcast_to(np.eye(d), (K, d, d)).copy()            # rows: residual maps
        for j in range(R):
            T[:, j] = np.einsum("ki,kij->kj", st["U"][:, j], Z) * act[:, j, None]
            Z = Z - st["P"][:, j, :, None] * T[:, j, None, :]
        use_last = st["n_data"][np.arange(K), st["n_reg"] - 1] > 2.0 * d
        keep = act.copy()
        keep[np.arange(K), st["n_reg"] - 1] &= use_last
        slope = np.einsum("kr,krd->kd", st["beta"] * keep, T)          # (K, d)
        offset = st["beta0"] + np.einsum("kd,kd->k", slope, st["c"] - st["mean_x"])
        widths = _widths(st["D"])
        if self.diag_only:
            widths = widths * np.eye(d)
        self.distance_metrics_ = st["D"].copy()
        self.n_projections_ = st["n_reg"].copy()
        self._set_representation(offsets=offset[:, None], slopes=slope[:, None, :],
                                 positions=st["c"].copy(), shapes=widths,
                                 priors=(st["trust"] if st["trust"].any()
                                         else np.ones(K, dtype=bool)).astype(float),
                                 n_features=n_features,
                                 n_outputs=1, output_1d=output_1d)

    # ------------------------------------------------------------ fitting
    def _check_target(self, ya: np.ndarray) -> None:
        if ya.shape[1] != 1:
            raise ValueError(f"y must have one output column (fit one LWPR per output, as "
                             f"LWPR does internally), got {ya.shape[1]}")

    def fit(self, X: Any, y: Any) -> "LWPR":
        """Learn from scratch with ``n_iter`` passes over the data.

        Parameters
        ----------
        X : array_like of shape (N, d_in) or (N,)
        y : array_like of shape (N,) or (N, 1)

        Returns
        -------
        self
        """
        Xa, ya, out1d = self._check_training_data(X, y, self)
        self._check_target(ya)
        d = Xa.shape[1]
        s = self._settings(d)
        rng = check_random_state(self.random_state)
        st = self._empty_state(d)
        s["diagonal_D"] = s["diag_only"]
        for _ in range(s["n_iter"]):
            order = rng.permutation(len(Xa)) if self.shuffle else np.arange(len(Xa))
            for i in order:
                self._update_one(st, s, Xa[i], float(ya[i, 0]))
        self.state_ = st
        self.n_samples_seen_ = s["n_iter"] * len(Xa)
        self._export(st, d, out1d)
        return self

    def partial_fit(self, X: Any, y: Any) -> "LWPR":
        """One pass over ``X`` in the given order, continuing from the current fields.

        Raises
        ------
        ValueError
            If the input dimension differs from earlier calls or the
            model's parameters were replaced by :meth:`with_parameter_vector`.
        """
        Xa, ya, out1d = self._check_training_data(X, y, self)
        self._check_target(ya)
        d = Xa.shape[1]
        if hasattr(self, "n_basis_"):
            if not hasattr(self, "state_"):
                raise ValueError("this LWPR has no learning state (its parameters were set by "
                                 "with_parameter_vector); call fit")
            check_n_features(self, Xa)
            st = self.state_
            seen = self.n_samples_seen_
        else:
            st, seen = self._empty_state(d), 0
        s = self._settings(d)
        # diag_only keeps diagonal metrics diagonal (new fields and updates alike)
        s["diagonal_D"] = s["diag_only"] and bool(np.all(
            st["D"] == np.einsum("ki,ij->kij", np.diagonal(st["D"], axis1=1, axis2=2),
                                 np.eye(d))))
        for i in range(len(Xa)):
            self._update_one(st, s, Xa[i], float(ya[i, 0]))
        self.state_ = st
        self.n_samples_seen_ = seen + len(Xa)
        self._export(st, d, out1d)
        return self

    def _extra_arrays(self) -> dict[str, np.ndarray]:
        if not hasattr(self, "state_"):
            return {}
        out = {k: np.asarray(v, dtype=float) for k, v in self.state_.items()}
        out["n_samples_seen"] = np.array(self.n_samples_seen_)
        return out

    def _load_extra(self, arrays: dict[str, np.ndarray]) -> None:
        if not arrays:
            return
        missing = [k for k in _STATE if k not in arrays]
        if missing:
            raise ValueError(f"learning state incomplete (missing {missing})")
        st = {k: arrays[k].astype(float) for k in _STATE}
        st["n_reg"] = arrays["n_reg"].astype(np.intp)
        st["trust"] = arrays["trust"].astype(bool)
        if st["c"].shape[0] != self.n_basis_:
            raise ValueError("the learning state does not match the saved fields")
        self.state_ = st
        self.n_samples_seen_ = int(arrays["n_samples_seen"])
