"""Gaussian mixture regression: a GMM on ``[x, y]`` turned into a regressor.

Split every component of a joint GMM into an input block ``i`` and an output
block ``o``. Conditioning component ``k`` on ``x`` gives a Gaussian over ``y``
whose mean is an affine function of ``x``,

.. math::

    m_k(x) = A_k x + b_k, \\qquad A_k = \\Sigma_{oi,k}\\Sigma_{ii,k}^{-1}, \\qquad
    b_k = \\mu_{o,k} - A_k \\mu_{i,k},

with the fixed covariance ``S_k = Sigma_oo,k - A_k Sigma_io,k``. The
conditional density of ``y`` is the mixture ``sum_k h_k(x) N(y | m_k(x), S_k)``
with input-space responsibilities

.. math::

    h_k(x) = \\frac{\\pi_k \\mathcal N(x\\mid\\mu_{i,k},\\Sigma_{ii,k})}
                  {\\sum_j \\pi_j \\mathcal N(x\\mid\\mu_{i,j},\\Sigma_{ii,j})},

so GMR predicts with a soft switch between local linear models
(Ghahramani & Jordan, 1994; Calinon, 2016; Munzer et al., 2014, eq. 19):
``E[y | x] = sum_k h_k(x) m_k(x)``.

Two covariance summaries are offered by :meth:`GMR.predict` with
``return_cov=True`` (chosen by the ``cov_type`` parameter):

``"exact"``
    the covariance of the conditional mixture (law of total covariance),
    ``sum_k h_k (S_k + (m_k - m)(m_k - m)^T)`` with ``m = sum_k h_k m_k``;
``"phi2"``
    ``sum_k h_k^2 S_k``, the form of eq. (6) in Chatzis et al. (2012), which
    treats the prediction as the linear combination ``sum_k h_k y_k`` of
    independent per-component predictions. It ignores the spread of the
    local means and is never larger than ``sum_k h_k S_k``.

All arrays that do not depend on the query (``A_k``, ``b_k``, ``S_k``, the
Cholesky factors of ``Sigma_ii,k`` and the log normalisers) are computed once,
when the model is fitted or built, so :meth:`GMR.predict_one` costs a handful
of small numpy operations.

References
----------
Chatzis, S. P., Korkinof, D. and Demiris, Y. (2012). A quantum-statistical
approach toward robot learning by demonstration. *IEEE Transactions on
Robotics* 28(6), 1371-1381 (GMR: Eqs. (4)-(8)).

Ghahramani, Z. and Jordan, M. I. (1994). Supervised learning from incomplete
data via an EM approach. *Advances in Neural Information Processing Systems* 6.
"""
from __future__ import annotations

import copy
import math
from typing import Any, Literal, Self, overload

import numpy as np

from lfdtext.base import (BaseEstimator, RegressorMixin, SaveLoadMixin, check_has_features,
                          check_is_fitted, check_n_features, check_target_given, r2_score)
from lfdtext._em import BaseMixture
from lfdtext.gaussian import (_condition_terms, _log_normalisers, _mahalanobis_prec,
                              normalise_log_rows)
from lfdtext.mixture import GMM
from lfdtext.persistence import SavedState, json_safe_params
from lfdtext.validation import (check_array, check_consistent_rows, check_finite_result,
                                check_indices, check_magnitude)

__all__ = ["GMR"]

_COV_TYPES = ("exact", "phi2")


class GMR(SaveLoadMixin, RegressorMixin, BaseEstimator):
    """Gaussian mixture regression (GMM on the joint data, then conditioning).

    Parameters
    ----------
    n_components : int, default 8
        Number of Gaussian components of the joint GMM. The default is the
        canonical case's choice: GMR from time to position on the letters2d
        demonstrations of G, S and C (every 4th step), each demonstration
        held out in turn and predicted from the others, 3 seeds. The
        held-out RMS error levels off at K = 8 (G: 0.0809 at K = 3, 0.0677
        at 6, 0.0667 at 8, 0.0665 at 12; S: 0.0516, 0.0504, 0.0501 at 6, 8,
        12; C: 0.0603, 0.0600, 0.0600), where the joint GMM's BIC is lowest
        for all three letters.
    n_init : int, default 1
        EM runs from different initialisations (at least 1); the best is
        kept. Passed to :class:`lfdtext.mixture.GMM` when fitting the joint model.
    max_iter : int, default 100
        Maximum EM iterations per run. Passed to :class:`lfdtext.mixture.GMM` when
        fitting the joint model.
    tol : float, default 1e-6
        Convergence threshold on the mean log-likelihood per sample. Passed
        to :class:`lfdtext.mixture.GMM` when fitting the joint model.
    reg_covar : float, default 1e-6
        Added to the diagonal of every covariance. Passed to
        :class:`lfdtext.mixture.GMM` when fitting the joint model.
    init : {"kmeans++", "kmeans", "random"}, default "kmeans++"
        First responsibilities. Passed to :class:`lfdtext.mixture.GMM` when fitting
        the joint model.
    random_state : None, int or numpy.random.Generator
        Seed of the initialisation. Passed to :class:`lfdtext.mixture.GMM` when
        fitting the joint model.
    cov_type : {"exact", "phi2"}, default "exact"
        Which covariance :meth:`predict` returns with ``return_cov=True``:
        the exact covariance of the conditional mixture, or the
        ``sum_k h_k^2 S_k`` form of Chatzis et al. (2012), eq. (6).

    Attributes
    ----------
    gmm_ : GMM
        The joint mixture.
    in_dims_, out_dims_ : ndarray of int
        Dimensions of ``gmm_`` used as inputs and outputs.
    n_features_in_ : int
        Input dimension ``D_in``.
    n_outputs_ : int
        Output dimension ``D_out``.
    local_models_ : tuple of ndarray
        ``(A, b)`` with ``A`` of shape (K, D_out, D_in) and ``b`` of shape
        (K, D_out): component ``k`` predicts ``A[k] @ x + b[k]``.
    conditional_covariances_ : ndarray of shape (K, D_out, D_out)
        ``S_k``, the covariance of ``y`` given ``x`` within component ``k``.
    output_1d_ : bool
        True when ``Y`` was 1-D at fit time; :meth:`predict` then returns
        1-D means.
    n_iter_ : int
        EM iterations of the joint GMM's kept run (set by :meth:`fit` only).

    Notes
    -----
    :meth:`predict_one` is the lean path for control loops (a few
    microseconds); :meth:`predict` is vectorised over points (a loop runs
    over components only). Subclasses that only change the prediction
    weights (as :class:`lfdtext.quantum.QGMR` does) reuse the precomputed
    arrays set by ``_setup`` through the hooks ``_log_densities`` (shifted
    log-weighted input densities, (N, K)), ``_predict_from_weights`` (the
    mixture moments for given weights), ``_one_point_parts`` and
    ``_one_point_moments`` (the same for :meth:`predict_one`), and override
    ``_log_h`` (normalised log weights, (N, K)); ``_fit_kind`` names the joint
    mixture :meth:`fit` trains and ``_mixture_kinds`` the mixtures a saved
    file may hold.

    Examples
    --------
    >>> import numpy as np
    >>> from lfdtext import GMR
    >>> rng = np.random.default_rng(0)
    >>> x = rng.uniform(0, 1, 300)
    >>> y = np.sin(2 * np.pi * x) + 0.05 * rng.normal(size=300)
    >>> model = GMR(6, n_init=2, max_iter=500, random_state=0).fit(x, y)
    >>> model.predict([0.25, 0.75]).round(1)
    array([ 1., -1.])
    """

    _tag_overrides = {"target_tags.multi_output": True}  # for scikit-learn's tooling

    def __init__(self, n_components: int = 8, *, n_init: int = 1, max_iter: int = 100,
                 tol: float = 1e-6, reg_covar: float = 1e-6, init: str = "kmeans++",
                 random_state: int | np.random.Generator | None = None,
                 cov_type: str = "exact") -> None:
        self.n_components = n_components
        self.n_init = n_init
        self.max_iter = max_iter
        self.tol = tol
        self.reg_covar = reg_covar
        self.init = init
        self.random_state = random_state
        self.cov_type = cov_type

    # ------------------------------------------------------------ building
    def _check_cov_type(self) -> str:
        if not isinstance(self.cov_type, str) or self.cov_type not in _COV_TYPES:
            raise ValueError(f"cov_type must be one of {list(_COV_TYPES)}, got {self.cov_type!r}")
        return self.cov_type

    def fit(self, X: Any, Y: Any) -> Self:
        """Fit the joint GMM on ``[X, Y]`` and precompute the local models.

        Parameters
        ----------
        X : array_like of shape (N, D_in) or (N,)
            Inputs; a 1-D array is one input column.
        Y : array_like of shape (N, D_out) or (N,)
            Outputs; a 1-D array is one output column, and then
            :meth:`predict` returns 1-D means.

        Returns
        -------
        GMR
            ``self``, fitted.
        """
        self._check_cov_type()
        check_target_given(Y, "Y", self)
        Xa, Ya, output_1d = self._check_training_data(X, Y)
        self._fit_joint(self._mixture_kinds()[self._fit_kind], Xa, Ya, output_1d)
        return self

    @staticmethod
    def _check_training_data(X: Any, Y: Any) -> tuple[np.ndarray, np.ndarray, bool]:
        """Validated 2-D copies of ``X`` and ``Y`` and whether ``Y`` was 1-D."""
        Xa = check_array(X, "X", ndim=(1, 2))
        Ya = check_array(Y, "Y", ndim=(1, 2))
        output_1d = Ya.ndim == 1
        if Xa.ndim == 1:
            Xa = Xa[:, None]
        if Ya.ndim == 1:
            Ya = Ya[:, None]
        check_has_features(Xa, "X")
        check_has_features(Ya, "Y")
        check_consistent_rows(X=Xa, Y=Ya)
        check_magnitude(Xa, "X")
        check_magnitude(Ya, "Y")
        return Xa, Ya, bool(output_1d)

    def _fit_joint(self, mixture: type[BaseMixture], Xa: np.ndarray, Ya: np.ndarray,
                   output_1d: bool) -> None:
        """Fit a ``mixture`` (GMM or a subclass) on ``[Xa, Ya]`` and set up from it."""
        gmm = mixture(**self._params_for(mixture)).fit(np.hstack([Xa, Ya]))
        d_in, d_out = Xa.shape[1], Ya.shape[1]
        self._setup(gmm, np.arange(d_in), np.arange(d_in, d_in + d_out))
        self.output_1d_ = bool(output_1d)
        self.n_iter_ = int(gmm.n_iter_)

    @classmethod
    def from_gmm(cls, gmm: BaseMixture, in_dims: Any, out_dims: Any, *,
                 cov_type: str = "exact") -> Self:
        """A regressor from an existing (fitted or hand-built) GMM.

        Parameters
        ----------
        gmm : GMM
            A fitted GMM (or one made by :meth:`GMM.from_parameters`); it is
            copied.
        in_dims : sequence of int
            Dimensions of ``gmm`` to condition on (the inputs, in this order).
        out_dims : sequence of int
            Dimensions to predict (in this order); must not overlap
            ``in_dims``. Dimensions in neither are marginalised out.
        cov_type : {"exact", "phi2"}, default "exact"

        Returns
        -------
        GMR
        """
        if not isinstance(gmm, BaseMixture):
            raise TypeError(f"gmm must be a lfdtext.GMM (or QGMM), got {type(gmm).__name__}")
        check_is_fitted(gmm, "weights_")
        d = gmm.n_features_in_
        i = check_indices(in_dims, "in_dims", d)
        o = check_indices(out_dims, "out_dims", d)
        if np.intersect1d(i, o).size:
            raise ValueError(
                f"in_dims and out_dims must not share dimensions, both hold "
                f"{np.intersect1d(i, o).tolist()}"
            )
        # Keep the mixture's settings that this class accepts (a QGMM also has
        # ``gamma``, which a plain GMR does not take).
        accepted = set(cls._param_names()) - {"cov_type"}
        params = {k: v for k, v in gmm.get_params().items() if k in accepted}
        params["n_components"] = int(gmm.weights_.shape[0])
        model = cls(**params, cov_type=cov_type)
        model._check_cov_type()
        model._setup(copy.deepcopy(gmm), i, o)
        model.output_1d_ = False
        return model

    def _setup(self, gmm: BaseMixture, in_dims: np.ndarray, out_dims: np.ndarray) -> None:
        """Precompute everything that does not depend on the query point."""
        i, o = np.asarray(in_dims, dtype=np.intp), np.asarray(out_dims, dtype=np.intp)
        mu_i = gmm.means_[:, i].copy()
        mu_o = gmm.means_[:, o].copy()
        k, d_in, d_out = mu_i.shape[0], i.size, o.size

        # Conditioning written once in lfdtext.gaussian: L L^T = S_ii,
        # W = L^-1 S_io, cond = S_oo - S_oi S_ii^-1 S_io.
        L, Linv, W, cond = _condition_terms(gmm.covariances_, i, o)
        P = np.ascontiguousarray(np.swapaxes(Linv, 1, 2))  # S_ii^{-1} = P P^T
        A = np.swapaxes(P @ W, 1, 2)                        # (L^-T L^-1 S_io)^T = S_oi S_ii^-1
        b = mu_o - np.einsum("koi,ki->ko", A, mu_i)
        log_norm = np.log(gmm.weights_) + _log_normalisers(L)

        self.gmm_ = gmm
        self.in_dims_ = i
        self.out_dims_ = o
        self.n_features_in_ = int(d_in)
        self.n_outputs_ = int(d_out)
        self.local_models_ = (A, b)
        self.conditional_covariances_ = cond
        self.input_cholesky_ = L
        self.log_normalisers_ = log_norm

        # Arrays of the batch path.
        self._P = P
        self._Pmu = np.einsum("kd,kde->ke", mu_i, P)          # (K, D_in)
        self._At = np.ascontiguousarray(np.swapaxes(A, 1, 2))  # (K, D_in, D_out)
        self._S_flat = cond.reshape(k, d_out * d_out)
        # Arrays of the one-point path: one matrix-vector product gives both
        # the whitened inputs z_k = P_k^T (x - mu_k) and the local means.
        Pt = np.swapaxes(P, 1, 2).reshape(k * d_in, d_in)
        self._W1 = np.ascontiguousarray(np.vstack([Pt, A.reshape(k * d_out, d_in)]))
        self._c1 = np.concatenate([-self._Pmu.reshape(-1), b.reshape(-1)])
        self._G1 = np.kron(np.eye(k), np.full((1, d_in), -0.5))  # (K, K*D_in) block sums
        self._nz = k * d_in
        self._k = k

    # ------------------------------------------------------------ prediction
    def _check_X(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "gmm_")
        Xa = check_array(X, "X", ndim=(1, 2))
        if Xa.ndim == 1:
            if self.n_features_in_ != 1:
                raise ValueError(
                    f"X must be 2-D with {self.n_features_in_} columns (a 1-D X is only "
                    "accepted for one input dimension). Reshape your data: "
                    "X.reshape(1, -1) for a single point, or use predict_one"
                )
            Xa = Xa[:, None]
        check_n_features(self, Xa)
        return Xa

    def _log_densities(self, X: np.ndarray) -> np.ndarray:
        """Log-weighted input densities ``log pi_k + log N(x_n | mu_i,k, Sigma_ii,k)``,
        shifted so that every row's maximum is 0; shape (N, K).

        Rows whose densities all underflow (inputs astronomically far from
        the data) take their limit: 0 for the component nearest in
        Mahalanobis distance, ``-inf`` for the others.
        """
        # the log-density of lfdtext.gaussian, with its query-free parts precomputed
        lp = self.log_normalisers_ - 0.5 * _mahalanobis_prec(X, self._P, self._Pmu)
        top = lp.max(axis=1, keepdims=True)
        lost = ~np.isfinite(top[:, 0])
        if np.any(lost):
            lp[lost] = normalise_log_rows(lp[lost], X[lost], self._P, self._Pmu,
                                          self.log_normalisers_)
            top[lost] = 0.0
        lp -= top
        return lp

    def _log_h(self, X: np.ndarray) -> np.ndarray:
        """Normalised log responsibilities ``log h_k(x_n)``; shape (N, K)."""
        lp = self._log_densities(X)
        return lp - np.log(np.exp(lp).sum(axis=1, keepdims=True))

    def responsibilities(self, X: Any) -> np.ndarray:
        """Input-space responsibilities ``h_k(x_n)``; shape (N, K), rows sum to one.

        Implements Eq. (7) of Chatzis et al. (2012); book: chapter
        :doc:`Gaussian mixture regression </notebooks/gmr>`,
        the gates ``h_k`` of eq. :math:numref:`eq-gmr-density`.
        """
        return np.exp(self._log_h(self._check_X(X)))

    def log_responsibilities(self, X: Any) -> np.ndarray:
        """``log h_k(x_n)``, computed in the log domain; shape (N, K)."""
        return self._log_h(self._check_X(X))

    def _local_means(self, X: np.ndarray) -> np.ndarray:
        """``A_k x_n + b_k`` for all components; shape (K, N, D_out)."""
        M = np.matmul(X, self._At)
        M += self.local_models_[1][:, None, :]
        return M

    @overload
    def predict(self, X: Any, return_cov: Literal[False] = ...) -> np.ndarray: ...
    @overload
    def predict(self, X: Any, return_cov: Literal[True]
                ) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def predict(self, X: Any, return_cov: bool = ...
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def predict(self, X: Any, return_cov: bool = False
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Conditional mean ``E[y | x]`` (and covariance) for every row of ``X``.

        Implements Eqs. (5), (7) and (8) of Chatzis et al. (2012) (the mean),
        and their Eq. (6) for ``cov_type="phi2"``; each component's local
        model is the conditioning of :meth:`lfdtext.gaussian.Gaussian.condition`.
        Book: chapter :doc:`Gaussian mixture regression </notebooks/gmr>`, eqs.
        :math:numref:`eq-gmr-mean`, :math:numref:`eq-cov-exact`
        (``cov_type="exact"``) and :math:numref:`eq-cov-phi2` (``cov_type="phi2"``);
        chapter :doc:`From GMR to QGMR </notebooks/qgmr>`, eq. :math:numref:`eq-q-gmr-mean`.

        Parameters
        ----------
        X : array_like of shape (N, D_in), or (N,) when ``D_in == 1``
        return_cov : bool, default False
            Also return covariances of shape (N, D_out, D_out), of the kind
            chosen by ``cov_type`` (see the module docstring).

        Returns
        -------
        mean : ndarray of shape (N, D_out), or (N,) if ``Y`` was 1-D at fit
        cov : ndarray of shape (N, D_out, D_out), only with ``return_cov``
        """
        Xa = self._check_X(X)
        out = self._predict_from_weights(Xa, np.exp(self._log_h(Xa)), return_cov)
        check_finite_result(out, "X", Xa)
        return out

    def _predict_from_weights(self, Xa: np.ndarray, H: np.ndarray, return_cov: bool
                              ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Mixture mean (and covariance) of the rows of a checked ``Xa`` for
        given weights ``H`` of shape (N, K) (rows summing to one)."""
        M = self._local_means(Xa)                       # (K, N, D_out)
        unused = H.T == 0.0                             # (K, N): no weight at all
        if np.any(unused):   # far inputs: unweighted local means may overflow
            M[unused] = 0.0
        mean = np.einsum("nk,kno->no", H, M)
        out_mean = mean[:, 0] if self.output_1d_ else mean
        if not return_cov:
            return out_mean
        n, d = Xa.shape[0], self.n_outputs_
        if self._check_cov_type() == "exact":
            # spread of the local means about the mixture mean, formed from the
            # centred means (E[m m^T] - mean mean^T would cancel catastrophically
            # when the outputs sit far from the origin)
            M -= mean[None, :, :]
            M[unused] = 0.0
            cov = (H @ self._S_flat).reshape(n, d, d)
            cov += np.einsum("nk,kno,knp->nop", H, M, M)
        else:
            cov = ((H * H) @ self._S_flat).reshape(n, d, d)
        cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
        return out_mean, cov

    def score(self, X: Any, y: Any) -> float:
        """Coefficient of determination ``R^2`` of :meth:`predict` on ``(X, y)``.

        ``R^2 = 1 - sum (y - y_hat)^2 / sum (y - mean(y))^2`` per output
        column, averaged uniformly over the outputs (the default score of
        scikit-learn regressors; ``lfdtext.base.r2_score``). A constant
        output column scores 1 if it is predicted exactly and 0 otherwise.

        Parameters
        ----------
        X : array_like of shape (N, D_in), or (N,) when ``D_in == 1``
        y : array_like of shape (N, D_out), or (N,) when ``D_out == 1``
            The true outputs (named ``y``, as scikit-learn's tooling passes it).

        Returns
        -------
        float
        """
        Xa = self._check_X(X)
        Ya = check_array(y, "y", ndim=(1, 2))
        if Ya.ndim == 1:
            Ya = Ya[:, None]
        if Ya.shape[1] != self.n_outputs_:
            raise ValueError(
                f"y must have {self.n_outputs_} column(s) like the Y given to fit, "
                f"got {Ya.shape[1]} (shape {Ya.shape})"
            )
        check_consistent_rows(X=Xa, y=Ya)
        return r2_score(Ya, self.predict(Xa))

    @overload
    def predict_one(self, x: Any, return_cov: Literal[False] = ...) -> np.ndarray: ...
    @overload
    def predict_one(self, x: Any, return_cov: Literal[True]
                    ) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def predict_one(self, x: Any, return_cov: bool = ...
                    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def predict_one(self, x: Any, return_cov: bool = False
                    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Fast prediction for a single input point.

        Skips most input checking (only the length of ``x`` and, on failure,
        its finiteness are checked) and uses precomputed stacked matrices: one
        matrix-vector product yields all whitened inputs and local means.

        Parameters
        ----------
        x : array_like of shape (D_in,)
        return_cov : bool, default False

        Returns
        -------
        mean : ndarray of shape (D_out,)
            Always 1-D, also when ``Y`` was 1-D at fit time.
        cov : ndarray of shape (D_out, D_out), only with ``return_cov``
        """
        lp, M = self._one_point_parts(x)
        h = np.exp(lp)
        h /= h.sum()
        return self._one_point_moments(h, M, return_cov)

    def _one_point_parts(self, x: Any) -> tuple[np.ndarray, np.ndarray]:
        """Log-weighted input densities of one point, shifted to maximum 0
        (all zeros if they underflow), shape (K,), and the local means, (K, D_out)."""
        try:
            W1 = self._W1
        except AttributeError:
            check_is_fitted(self, "gmm_")
            raise
        probe = x if isinstance(x, np.ndarray) else np.asarray(x)
        if probe.dtype.kind not in "biuf":   # strings, None, objects: say which argument
            raise TypeError(f"x must be {self.n_features_in_} real number(s), got "
                            f"{type(x).__name__} {x!r:.60}")
        xv = np.asarray(probe, dtype=np.float64)
        if xv.shape != (self.n_features_in_,):
            if xv.size != self.n_features_in_:
                raise ValueError(
                    f"x must hold {self.n_features_in_} value(s), got shape {xv.shape}"
                )
            xv = xv.reshape(-1)
        v = W1 @ xv
        v += self._c1
        z = v[: self._nz]
        lp = self._G1 @ (z * z)
        lp += self.log_normalisers_
        top = lp.max()
        if not math.isfinite(top):
            if not np.all(np.isfinite(xv)):
                raise ValueError("x contains NaN or infinity")
            lp[:] = normalise_log_rows(lp[None], xv[None], self._P, self._Pmu,
                                       self.log_normalisers_)[0]
            M = v[self._nz:].reshape(self._k, self.n_outputs_)
            M[np.isneginf(lp)] = 0.0          # no weight: may have overflowed
            check_finite_result(M, "x", xv)
            return lp, M
        lp -= top
        return lp, v[self._nz:].reshape(self._k, self.n_outputs_)

    def _one_point_moments(self, h: np.ndarray, M: np.ndarray, return_cov: bool
                           ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Mixture mean (and covariance) of one point from its weights ``h`` (K,)
        and local means ``M`` (K, D_out)."""
        mean = h @ M
        if not return_cov:
            return mean
        d = self.n_outputs_
        if self._check_cov_type() == "exact":
            C = M - mean                                 # centred local means
            C[h == 0.0] = 0.0
            cov = (h @ self._S_flat).reshape(d, d) + (C.T * h) @ C
        else:
            cov = ((h * h) @ self._S_flat).reshape(d, d)
        return mean, 0.5 * (cov + cov.T)

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "gmm_"

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {"gmm_" + k: v for k, v in self.gmm_._state_arrays().items()}
        arrays["in_dims"] = self.in_dims_
        arrays["out_dims"] = self.out_dims_
        arrays["output_1d"] = np.array(self.output_1d_)
        params = {
            "estimator": json_safe_params(self.get_params()),
            "gmm": json_safe_params(self.gmm_.get_params()),
            "gmm_kind": type(self.gmm_).__name__,
        }
        return arrays, params

    #: Name (in :meth:`_mixture_kinds`) of the joint mixture that :meth:`fit` trains.
    _fit_kind = "GMM"

    @classmethod
    def _mixture_kinds(cls) -> dict[str, type[BaseMixture]]:
        """The joint-mixture classes a model of this kind may hold, by name."""
        return {"GMM": GMM}

    @classmethod
    def _from_state(cls, state: SavedState) -> Self:
        params = state.params
        if not all(isinstance(params.get(key), dict) for key in ("estimator", "gmm")):
            raise ValueError("the parameter header lacks the 'estimator' and 'gmm' objects")
        kinds = cls._mixture_kinds()
        kind = params.get("gmm_kind", "GMM")
        if kind not in kinds:
            raise ValueError(f"the joint mixture kind {kind!r} is not one of {sorted(kinds)}")
        gmm = kinds[kind]._from_state(state.sub("gmm_", params["gmm"]))
        model = state.build(cls, params["estimator"])
        model._check_cov_type()
        if model.n_components != gmm.n_components_:
            raise ValueError(f"the header's n_components={model.n_components!r} disagrees with "
                             f"the {gmm.n_components_} components of the saved mixture")
        d = gmm.n_features_in_
        idx = []
        for name in ("in_dims", "out_dims"):
            a = state.raw(name)
            if a.ndim != 1 or a.size == 0 or a.dtype.kind not in "iu":
                raise ValueError(f"{name} must be a non-empty 1-D integer array, got shape "
                                 f"{a.shape}, dtype {a.dtype}")
            if np.any(a < 0) or np.any(a >= d) or np.unique(a).size != a.size:
                raise ValueError(f"{name} must hold distinct dimensions in [0, {d}), "
                                 f"got {a.tolist()}")
            idx.append(a.astype(np.intp))
        if np.intersect1d(idx[0], idx[1]).size:
            raise ValueError("in_dims and out_dims share dimensions")
        out1 = state.scalar("output_1d", bool)
        if out1 and idx[1].size != 1:
            raise ValueError("output_1d is set but there is more than one output")
        model._setup(gmm, idx[0], idx[1])
        model.output_1d_ = out1
        return model
