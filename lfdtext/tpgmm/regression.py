"""Task-parameterised Gaussian mixture regression (TP-GMR) in two orders.

GMR on the world-frame product GMM (Eq. (3) of :mod:`lfdtext.tpgmm`), or GMR
in every frame followed by the product of the per-frame predictions; and each
frame's share of the product's precision (:meth:`TPGMR.frame_relevance`).
Book: chapter :doc:`Task-parameterised Gaussian mixtures </notebooks/tpgmm>`, Eqs.
:math:numref:`eq-tp-world`,
:math:numref:`eq-tp-gmr-product` and :math:numref:`eq-tp-relevance`.
"""
from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any, Literal, overload

import numpy as np

from lfdtext.base import BaseEstimator, SaveLoadMixin, check_is_fitted
from lfdtext.gaussian import Gaussian, product
from lfdtext.gmr import GMR
from lfdtext.persistence import SavedState, json_safe_params
from lfdtext.tpgmm.frames import _check_demos, _check_query_frames
from lfdtext.tpgmm.mixture import TPGMM, _logsumexp
from lfdtext.validation import check_array, check_indices

__all__ = ["TPGMR"]

_ORDERS = ("product-then-gmr", "gmr-then-product")


class TPGMR(SaveLoadMixin, BaseEstimator):
    """Task-parameterised Gaussian mixture regression.

    A :class:`TPGMM` on the joint data; for new frames, the outputs are
    predicted from the inputs ``in_dims`` in one of two orders:

    ``"product-then-gmr"`` (default)
        the product GMM (3) in the world frame, then GMR on it
        (:meth:`lfdtext.gmr.GMR.from_gmm`; Calinon, 2016);
    ``"gmr-then-product"``
        GMR in every frame on the local view of the input, each frame's
        prediction ``N(m_p, S_p)`` mapped to the world, then their product.
        This needs frames that do not mix inputs and outputs (``A`` block
        diagonal over ``in_dims`` and the rest), as time-driven frames
        ``blockdiag(1, R)`` (:func:`time_frames`) are.

    The two agree when every frame's GMR is one Gaussian; they differ where
    components overlap, because a product of mixtures is not the mixture of
    products.

    Parameters
    ----------
    n_components : int, default 3
        Number of components of the :class:`TPGMM` (the measurement that
        chose the default is there).
    in_dims : sequence of int, default (0,)
        Input dimensions of the data; the others, in increasing order, are
        the outputs. By default the first column, time, as in every
        TP-GMR model of the book.
    order : {"product-then-gmr", "gmr-then-product"}, default "product-then-gmr"
    n_init : int, default 1
        EM runs from different initialisations (at least 1); the best is
        kept. Passed to :class:`TPGMM`.
    max_iter : int, default 100
        Maximum EM iterations per run. Passed to :class:`TPGMM`.
    tol : float, default 1e-6
        Convergence threshold on the mean log-likelihood per sample. Passed
        to :class:`TPGMM`.
    reg_covar : float, default 1e-6
        Added to the diagonal of every covariance. Passed to :class:`TPGMM`.
    init : {"time", "kmeans++", "kmeans"}, default "time"
        First responsibilities (equal time bins by default; the measurement that
        chose them is in :class:`TPGMM`). Passed to :class:`TPGMM`.
    random_state : None, int or numpy.random.Generator
        Seed of the initialisation. Passed to :class:`TPGMM`.
    cov_type : {"exact", "phi2"}, default "exact"
        Passed to :class:`lfdtext.gmr.GMR`.

    Attributes
    ----------
    tpgmm_ : TPGMM
    in_dims_, out_dims_ : ndarray of int
    frame_gmrs_ : list of GMR
        One regressor per frame, in that frame's local coordinates.
    n_features_in_, n_outputs_ : int

    Notes
    -----
    In a time-driven model the product-then-GMR order also multiplies the
    frames' Gaussians along time: where the frames disagree about the
    position of a phase, the product's time marginal moves and narrows, and
    with few demonstrations and few components the reproduction can jump
    between components (the reaching experiment of
    ``lfdtext.experiments.tpgmm`` shows it). GMR in every frame
    first conditions on the same time in every frame and avoids this.

    References
    ----------
    Calinon, S. (2016). A tutorial on task-parameterized movement learning
    and retrieval. *Intelligent Service Robotics* 9(1), 1-29.

    Book: chapter :doc:`Task-parameterised Gaussian mixtures </notebooks/tpgmm>`, Eqs.
    :math:numref:`eq-tp-world`
    (product, then GMR), :math:numref:`eq-tp-gmr-product` (GMR in every frame, then
    product) and :math:numref:`eq-tp-relevance` (:meth:`frame_relevance`).
    """

    def __init__(self, n_components: int = 3, *, in_dims: Sequence[int] = (0,),
                 order: str = "product-then-gmr",
                 n_init: int = 1, max_iter: int = 100, tol: float = 1e-6,
                 reg_covar: float = 1e-6, init: str = "time",
                 random_state: int | np.random.Generator | None = None,
                 cov_type: str = "exact") -> None:
        self.n_components = n_components
        self.in_dims = in_dims
        self.order = order
        self.n_init = n_init
        self.max_iter = max_iter
        self.tol = tol
        self.reg_covar = reg_covar
        self.init = init
        self.random_state = random_state
        self.cov_type = cov_type

    def _check_order(self) -> str:
        if not isinstance(self.order, str) or self.order not in _ORDERS:
            raise ValueError(f"order must be one of {list(_ORDERS)}, got {self.order!r}")
        return self.order

    def fit(self, X: Any, A: Any, b: Any) -> "TPGMR":
        """Fit the joint :class:`TPGMM` (see :meth:`TPGMM.fit` for the shapes)."""
        self._check_order()
        if self.cov_type not in ("exact", "phi2"):
            raise ValueError(f"cov_type must be 'exact' or 'phi2', got {self.cov_type!r}")
        d = _check_demos(X)[0].shape[1]
        i = check_indices(self.in_dims, "in_dims", d)
        if i.size == d:
            raise ValueError("in_dims must leave at least one output dimension")
        model = TPGMM(**self._params_for(TPGMM)).fit(X, A, b)
        self._setup(model, i)
        return self

    @classmethod
    def from_tpgmm(cls, model: TPGMM, in_dims: Any, *, order: str = "product-then-gmr",
                   cov_type: str = "exact") -> "TPGMR":
        """A regressor from an existing (fitted or hand-built) :class:`TPGMM`.

        Parameters
        ----------
        model : TPGMM
            Fitted, or made by :meth:`TPGMM.from_parameters`; it is copied, so
            changing it afterwards does not change the regressor.
        in_dims : sequence of int
            Input dimensions; the others are the outputs.
        order, cov_type
            As for the constructor.

        Returns
        -------
        TPGMR
        """
        if not isinstance(model, TPGMM):
            raise TypeError(f"model must be a TPGMM, got {type(model).__name__}")
        check_is_fitted(model, "weights_")
        i = check_indices(in_dims, "in_dims", model.n_features_in_)
        if i.size == model.n_features_in_:
            raise ValueError("in_dims must leave at least one output dimension")
        params = dict(model.get_params())
        reg = cls(in_dims=i.tolist(), order=order, cov_type=cov_type, **params)
        reg._check_order()
        if cov_type not in ("exact", "phi2"):
            raise ValueError(f"cov_type must be 'exact' or 'phi2', got {cov_type!r}")
        reg._setup(copy.deepcopy(model), i)
        return reg

    def _setup(self, model: TPGMM, in_dims: np.ndarray) -> None:
        d = model.n_features_in_
        self.tpgmm_ = model
        self.in_dims_ = np.asarray(in_dims, dtype=np.intp)
        self.out_dims_ = np.setdiff1d(np.arange(d), self.in_dims_)
        self.n_features_in_ = int(self.in_dims_.size)
        self.n_outputs_ = int(self.out_dims_.size)
        self.frame_gmrs_ = [GMR.from_gmm(model.frame_gmm(p), self.in_dims_, self.out_dims_,
                                         cov_type=self.cov_type)
                            for p in range(model.n_frames_)]

    # ------------------------------------------------------------ inputs
    def _check_inputs(self, x_in: Any, A: Any, b: Any
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        check_is_fitted(self, "tpgmm_")
        x = check_array(x_in, "x_in", ndim=(1, 2))
        if x.ndim == 1:
            if self.n_features_in_ != 1:
                raise ValueError(f"x_in must be 2-D with {self.n_features_in_} columns")
            x = x[:, None]
        if x.shape[1] != self.n_features_in_:
            raise ValueError(f"x_in must have {self.n_features_in_} column(s), got shape {x.shape}")
        A, b, varying = _check_query_frames(A, b, self.tpgmm_.n_frames_,
                                            self.tpgmm_.n_features_in_, x.shape[0])
        return x, A, b, varying

    def _blocks(self, A: np.ndarray, b: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Input and output blocks of block-diagonal frames (for gmr-then-product)."""
        i, o = self.in_dims_, self.out_dims_
        A_io, A_oi = A[..., i[:, None], o], A[..., o[:, None], i]
        scale = max(float(np.abs(A).max()), np.finfo(float).tiny)
        if max(np.abs(A_io).max(), np.abs(A_oi).max()) > 1e-12 * scale:
            raise ValueError("order='gmr-then-product' (and frame_relevance) need frames that "
                             "do not mix inputs and outputs: A must be block diagonal over "
                             "in_dims and the outputs (e.g. time_frames(R, p))")
        return A[..., i[:, None], i], b[..., i], A[..., o[:, None], o], b[..., o]

    def _frame_predictions(self, x: np.ndarray, A: np.ndarray, b: np.ndarray,
                           varying: bool) -> list[Gaussian]:
        """Each frame's GMR prediction mapped to the world; P Gaussians with batch (N,)."""
        A_ii, b_i, A_oo, b_o = self._blocks(A, b)
        out = []
        for p, gmr in enumerate(self.frame_gmrs_):
            if varying:
                u = np.linalg.solve(A_ii[:, p], (x - b_i[:, p])[..., None])[..., 0]
                Ao, bo = A_oo[:, p], b_o[:, p]
            else:
                u = np.linalg.solve(A_ii[p], (x - b_i[p]).T).T
                Ao, bo = A_oo[p], b_o[p]
            m, S = gmr.predict(u, return_cov=True)
            out.append(Gaussian(m, S).transform(Ao, bo))
        return out

    # ------------------------------------------------------------ prediction
    def gmr(self, A: Any, b: Any) -> GMR:
        """The world-frame regressor for fixed new frames (P, D, D), (P, D):
        :meth:`lfdtext.gmr.GMR.from_gmm` on :meth:`TPGMM.to_gmm`."""
        check_is_fitted(self, "tpgmm_")
        return GMR.from_gmm(self.tpgmm_.to_gmm(A, b), self.in_dims_, self.out_dims_,
                            cov_type=self.cov_type)

    @overload
    def predict(self, x_in: Any, A: Any, b: Any, return_cov: Literal[False] = ...
                ) -> np.ndarray: ...
    @overload
    def predict(self, x_in: Any, A: Any, b: Any, return_cov: Literal[True]
                ) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def predict(self, x_in: Any, A: Any, b: Any, return_cov: bool = ...
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def predict(self, x_in: Any, A: Any, b: Any, return_cov: bool = False
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Outputs for inputs ``x_in`` under new frames.

        Parameters
        ----------
        x_in : array_like of shape (N, D_in), or (N,) when ``D_in == 1``
        A : array_like of shape (P, D, D), or (N, P, D, D) (one set of frames per row)
        b : array_like of shape (P, D), or (N, P, D)
        return_cov : bool, default False

        Returns
        -------
        mean : ndarray of shape (N, D_out)
        cov : ndarray of shape (N, D_out, D_out), only with ``return_cov``
        """
        x, A, b, varying = self._check_inputs(x_in, A, b)
        if self._check_order() == "gmr-then-product":
            g = product(*self._frame_predictions(x, A, b, varying))
            return (g.mean.copy(), g.cov.copy()) if return_cov else g.mean.copy()
        if not varying:
            return self.gmr(A, b).predict(x, return_cov=return_cov)
        return self._predict_varying(x, A, b, return_cov)

    def _predict_varying(self, x: np.ndarray, A: np.ndarray, b: np.ndarray, return_cov: bool
                         ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Product-then-GMR with one set of frames per row (batch (N, K))."""
        g = product(*self.tpgmm_._frame_gaussians(A, b, True))        # batch (N, K)
        gi = g.marginal(self.in_dims_)
        L = gi.chol
        diff = x[:, None, :] - gi.mean
        z = np.linalg.solve(L, diff[..., None])[..., 0]
        log_h = (np.log(self.tpgmm_.weights_) - 0.5 * np.einsum("nkd,nkd->nk", z, z)
                 - np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(axis=-1))
        h = np.exp(log_h - _logsumexp(log_h, axis=1)[:, None])
        c = g.condition(self.in_dims_, x[:, None, :])
        mean = np.einsum("nk,nko->no", h, c.mean)
        if not return_cov:
            return mean
        if self.cov_type == "exact":
            dm = c.mean - mean[:, None, :]
            cov = np.einsum("nk,nkop->nop", h, c.cov) + np.einsum("nk,nko,nkp->nop", h, dm, dm)
        else:
            cov = np.einsum("nk,nkop->nop", h * h, c.cov)
        return mean, 0.5 * (cov + np.swapaxes(cov, 1, 2))

    def frame_relevance(self, x_in: Any, A: Any, b: Any) -> np.ndarray:
        """Which frames matter: each frame's share of the precision, per input row.

        With ``Lambda_p(x) = S_p(x)^{-1}`` the world-frame precision of frame
        ``p``'s own GMR prediction (the factors of the gmr-then-product
        order), the share is

        .. math::

            r_p(x) = \\frac{\\operatorname{tr}\\Lambda_p(x)}
                          {\\sum_q \\operatorname{tr}\\Lambda_q(x)},

        the part of the product's precision ``sum_p Lambda_p`` (its trace)
        that frame ``p`` contributes. Rows sum to one; a frame in which the
        demonstrations agree (small ``S_p``) gets a large share. The trace
        is taken in world coordinates, so the shares of the frames are in
        the same units. Needs frames that do not mix inputs and outputs (as
        ``order="gmr-then-product"`` does), whatever the model's ``order``.

        Parameters
        ----------
        x_in, A, b
            As for :meth:`predict`.

        Returns
        -------
        ndarray of shape (N, P)

        Notes
        -----
        Book: chapter :doc:`Task-parameterised Gaussian mixtures </notebooks/tpgmm>`, Eq.
        :math:numref:`eq-tp-relevance`.
        """
        x, A, b, varying = self._check_inputs(x_in, A, b)
        tr = np.stack([np.trace(g.precision, axis1=-2, axis2=-1)
                       for g in self._frame_predictions(x, A, b, varying)], axis=1)
        return tr / tr.sum(axis=1, keepdims=True)

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "tpgmm_"
    #: names of the arrays of :meth:`_state`
    _STATE_NAMES = tuple("tpgmm_" + name for name in TPGMM._STATE_NAMES) + ("in_dims",)

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The fitted model as arrays (named :attr:`_STATE_NAMES`) and JSON parameters."""
        check_is_fitted(self, "tpgmm_")
        arrays = {"tpgmm_" + k: v for k, v in self.tpgmm_._state_arrays().items()}
        arrays["in_dims"] = self.in_dims_
        params = self.get_params()
        params["in_dims"] = self.in_dims_.tolist()
        return arrays, {"estimator": json_safe_params(params),
                        "tpgmm": json_safe_params(self.tpgmm_.get_params())}

    @classmethod
    def _from_state(cls, state: SavedState) -> "TPGMR":
        """The model written by :meth:`_state`: a valid TP-GMM (see
        :meth:`TPGMM._from_state`) and input columns that are distinct
        columns leaving at least one output, as the header's ``in_dims`` says."""
        params = state.params
        if not all(isinstance(params.get(key), dict) for key in ("estimator", "tpgmm")):
            raise ValueError("the parameter header lacks the 'estimator' and 'tpgmm' objects")
        tp = TPGMM._from_state(state.sub("tpgmm_", params["tpgmm"]))
        in_dims, d = state.raw("in_dims"), tp.n_features_in_
        if in_dims.ndim != 1 or in_dims.dtype.kind not in "iu" or not 0 < in_dims.size < d \
                or len(set(in_dims.tolist())) != in_dims.size \
                or not np.all((in_dims >= 0) & (in_dims < d)):
            raise ValueError(f"{state.prefix}in_dims must be fewer than {d} distinct columns in "
                             f"0..{d - 1}, got {in_dims.tolist()}")
        model = state.build(cls, params["estimator"])
        state.sub("", params["estimator"]).agrees("in_dims", in_dims.tolist(),
                                                  f"the saved in_dims {in_dims.tolist()}")
        model._setup(tp, in_dims)
        return model
