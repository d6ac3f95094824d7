"""Multi-task GP regression, the intrinsic coregionalisation model (:class:`MultiTaskGP`).
"""
from __future__ import annotations

import os
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import cholesky, eigh

from lfdtext._threads import blas_thread_count, single_blas_thread
from lfdtext.base import (BaseEstimator, RegressorMixin, SaveLoadMixin, check_is_fitted,
                          check_n_features)
from lfdtext.gaussian import LOG_2PI as _LOG_2PI
from lfdtext.kernels import se_ard, se_ard_log_length_scale_grad
from lfdtext.validation import check_array, check_int, check_random_state
from lfdtext.gp._band import apply_q, band_cholesky, band_reduction_available, band_solve, reduce_to_band
from lfdtext.gp._state import multitask_from_state, multitask_state
from lfdtext.gp._common import (
    _check_bounds,
    _check_training_data,
    _cho_solve_vector,
    _half_solve,
    _initial_length_scale,
    _map_blocks,
    _minimise,
    _restart_starts,
    _potrf,
    _positive_vector,
    _Standardiser,
)

__all__ = ["multitask_neg_log_marginal_likelihood", "MultiTaskGP"]

# --------------------------------------------------------------------------
# multi-task GP (intrinsic coregionalisation model)
# --------------------------------------------------------------------------
def _unpack_multitask(theta: np.ndarray, p: int, m: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ls = np.exp(theta[:p])
    n_tri = m * (m + 1) // 2
    Lf = np.zeros((m, m))
    rows, cols = np.tril_indices(m)
    Lf[rows, cols] = theta[p:p + n_tri]
    d = np.arange(m)
    Lf[d, d] = np.exp(Lf[d, d])
    noise = np.exp(theta[p + n_tri:])
    return ls, Lf, noise


def _pack_multitask(ls: np.ndarray, Lf: np.ndarray, noise: np.ndarray) -> np.ndarray:
    m = Lf.shape[0]
    L = Lf.copy()
    d = np.arange(m)
    L[d, d] = np.log(L[d, d])
    return np.concatenate([np.log(ls), L[np.tril_indices(m)], np.log(noise)])


def _kron_factors(Kx: np.ndarray, Kf: np.ndarray, noise: np.ndarray, *,
                  overwrite_kx: bool = False
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eigen-factors of ``C = Kf (x) Kx + diag(noise) (x) I``.

    Returns ``lx, Ux, lf, P, S`` with ``C^{-1} = (P (x) Ux) diag(1/S) (P (x) Ux)^T``,
    ``P = D^{-1/2} U_f`` and ``S[i, k] = lx[i] lf[k] + 1``. The ``n x n``
    eigendecomposition of ``Kx`` is the dominant cost; it uses LAPACK's
    divide-and-conquer driver (``syevd``), the fastest one for a full set of
    eigenvectors, and may destroy ``Kx`` when ``overwrite_kx``.
    """
    lx, Ux = eigh(Kx, driver="evd", overwrite_a=overwrite_kx, check_finite=False)
    np.maximum(lx, 0.0, out=lx)
    lf, P = _task_rotation(Kf, noise)
    S = np.outer(lx, lf) + 1.0
    return lx, Ux, lf, P, S


def _task_rotation(Kf: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``lf, P``: the eigenvalues of the whitened ``D^{-1/2} K^f D^{-1/2} = U_f diag(lf) U_f^T``
    (clipped at 0) and ``P = D^{-1/2} U_f``, an ``m x m`` problem (eq. eq-mt-eig)."""
    s = 1.0 / np.sqrt(noise)
    lf, Uf = np.linalg.eigh(s[:, None] * Kf * s[None, :])
    np.maximum(lf, 0.0, out=lf)
    return lf, s[:, None] * Uf


def _rotated_cholesky(Kx: np.ndarray, Kf: np.ndarray, noise: np.ndarray,
                      Y: np.ndarray | None = None, *, n_workers: int = 1
                      ) -> tuple[Any, ...]:
    """Cholesky factors of ``C = Kf (x) Kx + diag(noise) (x) I`` in the rotated task basis.

    With ``P = D^{-1/2} U_f`` from the eigendecomposition
    ``D^{-1/2} Kf D^{-1/2} = U_f diag(lf) U_f^T`` (an ``m x m`` problem),
    ``C^{-1} = (P (x) I) blockdiag((lf_i Kx + I)^{-1}) (P (x) I)^T``, so
    conditioning takes ``m`` Cholesky factorisations of ``n x n`` matrices
    (``m n^3 / 3`` flops) instead of one of the ``nm x nm`` matrix
    (``(nm)^3 / 3``) or an eigendecomposition of ``Kx`` (several ``n^3``
    flops, part of them memory-bound).

    Each block is formed, factored in place and (with ``Y``) solved against
    its column of ``Y P`` in one go, so that it is still in cache for the
    solve. Every block runs on one BLAS thread, and the ``m`` independent
    blocks are spread over ``n_workers`` Python threads: LAPACK is called
    through :func:`~lfdtext.gp._common._potrf`, which releases the GIL. On
    the two-core machine this was measured on, a threaded factorisation of
    each block was 3 to 6 times slower than a single-threaded one whenever
    other work shared the cores (n = 1000 and 2000); blocks side by side on
    single-threaded BLAS share the cores without that loss. Each block's
    arithmetic is the same whatever ``n_workers``, so the results are
    identical bit for bit.

    Returns ``lf, P, F`` with ``F`` of shape ``(m, n, n)``: ``F[i].T`` is a
    Fortran-ordered array whose lower triangle is the Cholesky factor
    ``L_i`` of ``lf_i Kx + I`` (its other triangle is not meaningful). With
    ``Y`` of shape ``(n, m)``, also ``beta`` with columns
    ``(lf_i Kx + I)^{-1} (Y P)_i`` and ``logdet = sum_i log det(lf_i Kx + I)``.
    """
    n, m = Kx.shape[0], Kf.shape[0]
    lf, P = _task_rotation(Kf, noise)
    F = np.empty((m, n, n))
    # Fortran order: column i of Y P is contiguous and is solved in place
    beta = None if Y is None else np.asfortranarray(Y @ P)

    def block(i: int) -> float:
        Fi = F[i]
        np.multiply(Kx, lf[i], out=Fi)
        diagonal = Fi.reshape(-1)[::n + 1]
        diagonal += 1.0
        # Fi is symmetric, so its transpose (a Fortran-ordered view) is the
        # same matrix; LAPACK factors it in place, without a copy
        if _potrf(Fi.T) != 0:
            # only by round-off: lf_i >= 0 and Kx is positive semi-definite
            raise np.linalg.LinAlgError("lf_i Kx + I is not positive definite")
        if beta is None:
            return 0.0
        _cho_solve_vector(Fi.T, beta[:, i])
        return 2.0 * float(np.sum(np.log(diagonal)))

    with single_blas_thread():
        logdets = _map_blocks(block, range(m), n_workers)
    if Y is None:
        return lf, P, F
    logdet = 0.0
    for value in logdets:  # in block order, whatever the number of workers
        logdet += value
    return lf, P, F, beta, logdet


def _band_factors(Kx: np.ndarray, Kf: np.ndarray, noise: np.ndarray, Y: np.ndarray, *,
                  kd: int, n_workers: int = 1, overwrite_kx: bool = False
                  ) -> tuple[np.ndarray, np.ndarray, tuple[Any, Any, Any], np.ndarray, float]:
    """Factors of ``C = Kf (x) Kx + diag(noise) (x) I`` from one band reduction of ``Kx``.

    In the rotated task basis of :func:`_rotated_cholesky` the blocks are
    ``lf_i Kx + I``. With ``Kx = Q B Q^T``, ``B`` of half-bandwidth ``kd``
    and ``Q`` orthogonal (:func:`~lfdtext.gp._band.reduce_to_band`,
    ``4/3 n^3`` flops in level-3 BLAS), every block is
    ``Q (lf_i B + I) Q^T``: one reduction serves all ``m`` blocks, and each
    block costs a banded Cholesky factorisation (``n kd^2`` flops) instead
    of a dense one (``n^3 / 3``). At ``m = 4`` tasks that is as many flops
    as the ``m`` dense factorisations, and fewer from ``m = 5`` on; unlike
    the eigendecomposition of ``Kx`` the reduction runs at the rate of
    matrix products. Measured on one thread (n = 300 to 1000, mean and mean
    + std for 200 test points), this route was as fast as the dense
    factorisations or faster from four tasks on, and slower with three.
    Book: chapter :doc:`Multi-task GP regression for inverse dynamics </notebooks/multitask_gp>`,
    eq. :math:numref:`eq-mt-band`.

    Returns ``lf, P, (A, tau, factors), beta, logdet``: ``A`` and ``tau``
    hold ``Q`` (``A`` is ``Kx`` itself when ``overwrite_kx``),
    ``factors[i].T`` is the banded Cholesky factor of ``lf_i B + I`` in
    LAPACK's lower band storage, ``beta`` has columns
    ``(lf_i Kx + I)^{-1} (Y P)_i`` and ``logdet`` is
    ``sum_i log det(lf_i Kx + I)``. The reduction runs on one BLAS thread,
    the ``m`` small banded blocks side by side on ``n_workers`` Python
    threads; the results are the same bits whatever ``n_workers``.
    """
    n, m = Kx.shape[0], Kf.shape[0]
    lf, P = _task_rotation(Kf, noise)
    A = Kx if overwrite_kx else Kx.copy()
    with single_blas_thread():
        band, tau = reduce_to_band(A, kd)
        beta = np.asfortranarray(Y @ P)
        apply_q(A, tau, beta, transpose=True)
    factors = np.empty((m, n, kd + 1))

    def block(i: int) -> float:
        Fi = factors[i].T  # (kd + 1, n), Fortran-ordered
        np.multiply(band, lf[i], out=Fi)
        Fi[0] += 1.0
        if band_cholesky(Fi) != 0:
            # only by round-off: lf_i >= 0 and B is positive semi-definite
            raise np.linalg.LinAlgError("lf_i Kx + I is not positive definite")
        band_solve(Fi, beta[:, i])
        return 2.0 * float(np.sum(np.log(Fi[0])))

    with single_blas_thread():
        logdets = _map_blocks(block, range(m), n_workers)
        apply_q(A, tau, beta, transpose=False)
    logdet = 0.0
    for value in logdets:  # in block order, whatever the number of workers
        logdet += value
    return lf, P, (A, tau, factors), beta, logdet


def _n_workers(flops: float = np.inf) -> int:
    """Python threads for the blocks: as many as the caller lets BLAS use, at most the cores.

    One thread for work of fewer than ``_MIN_THREADED_FLOPS`` flops, where
    starting the threads would cost more than they save.
    """
    if flops < _MIN_THREADED_FLOPS:
        return 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(blas_thread_count(), cores or 1))


_MIN_THREADED_FLOPS = 1e7  # about half a millisecond of work; a thread starts in about 0.1 ms


# Conditioning uses the eigendecomposition of K^x instead of the m Cholesky
# factorisations from this many tasks on. One-thread measurements
# (OpenBLAS, n = 500 to 2000): the eigendecomposition (syevd) took as long as
# 8 to 12 of the n x n factorisations, so for the posterior mean the
# factorisations are faster up to about ten tasks; with the posterior
# variances too, whose eigen route costs one product K_* U_x (2 n^2 n*
# flops) against m triangular solves (m n^2 n*), the two routes broke even
# at m = 5 to 9 for n* = 200. With several threads the factorisations are
# shared among them and the eigendecomposition is not, which would move the
# break-even point up; the choice depends on m alone all the same, so that
# the predictions are the same bits whatever the thread setting.
_EIGEN_ROUTE_MIN_TASKS = 10

# Conditioning reduces K^x to a band (see _band_factors) from this many tasks
# on, when K^x has at least _BAND_ROUTE_MIN_ROWS rows and the loaded LAPACK
# provides the reduction; it then replaces both routes above.
_BAND_ROUTE_MIN_TASKS = 4
_BAND_ROUTE_MIN_ROWS = 256


def _band_width(n: int) -> int:
    """Half-bandwidth of the reduction for ``n`` rows.

    A wider band makes the reduction's matrix products larger and the ``m``
    banded factorisations and solves dearer (``n kd^2`` and ``n kd`` per
    right-hand side). One-thread measurements (OpenBLAS, m = 7): 32 was
    among the fastest widths at n = 500 and 1000, 48 at n = 2000, where
    32 made the reduction 20 % slower.
    """
    return 32 if n < 1500 else 48

# Right-hand sides of the variances' banded solves are cut into pieces of
# this many test points, the same pieces whatever the number of threads.
_TEST_PIECE = 128


def _conditioning_route(n: int, m: int) -> str:
    """``"band"``, ``"eigen"`` or ``"cholesky"``: how ``fit`` conditions on ``n`` rows of ``m`` tasks.

    It depends on the sizes alone, never on the thread setting, so that
    the predictions are the same bits however many threads BLAS may use.
    """
    if m >= _BAND_ROUTE_MIN_TASKS and n >= _BAND_ROUTE_MIN_ROWS and band_reduction_available():
        return "band"
    return "eigen" if m >= _EIGEN_ROUTE_MIN_TASKS else "cholesky"


def multitask_neg_log_marginal_likelihood(theta: np.ndarray, X: np.ndarray,
                                          Y: np.ndarray) -> tuple[float, np.ndarray]:
    """Negative log marginal likelihood of the ICM multi-task GP and its gradient.

    Parameters
    ----------
    theta : ndarray of shape (p + m(m+1)/2 + m,)
        ``[log l (p), tril(L) (row-major, log on the diagonal), log sigma_k^2 (m)]``
        with ``K^f = L L^T`` and unit signal variance of the input kernel.
    X : ndarray of shape (n, p)
    Y : ndarray of shape (n, m)

    Returns
    -------
    value : float
    grad : ndarray, same shape as ``theta``

    Notes
    -----
    The marginal likelihood of the covariance ``C`` of Eq. (15) of Yeung &
    Zhang (2009); book: chapter
    :doc:`Multi-task GP regression for inverse dynamics </notebooks/multitask_gp>`, eqs.
    :math:numref:`eq-mt-eig` and :math:numref:`eq-mt-solve` for the value and
    eq. :math:numref:`eq-mt-grad-kf` for the gradient.
    """
    n, p = X.shape
    m = Y.shape[1]
    ls, Lf, noise = _unpack_multitask(theta, p, m)
    Kx = se_ard(X, X, ls)
    Kf = Lf @ Lf.T
    lx, Ux, lf, P, S = _kron_factors(Kx, Kf, noise)
    invS = 1.0 / S
    alpha = Ux @ (((Ux.T @ Y) @ P) * invS) @ P.T  # C^{-1} vec(Y), as (n, m)
    value = 0.5 * float(np.sum(Y * alpha)) + 0.5 * (n * float(np.sum(np.log(noise)))
                                                     + float(np.sum(np.log(S)))) \
        + 0.5 * n * m * _LOG_2PI
    grad = np.empty_like(theta)
    # input kernel: W_x = alpha K^f alpha^T - U_x diag(u) U_x^T
    u = invS @ lf
    Wx = (alpha @ Kf) @ alpha.T
    Wx -= (Ux * u) @ Ux.T
    grad[:p] = -0.5 * se_ard_log_length_scale_grad(X, Kx * Wx, ls)
    # task covariance: d/dK^f = (P diag(w) P^T - alpha^T K^x alpha) / 2, then chain to L
    w = lx @ invS
    G = alpha.T @ (Kx @ alpha)
    Gf = 0.5 * ((P * w) @ P.T - G)
    dL = 2.0 * Gf @ Lf
    d = np.arange(m)
    dL[d, d] *= Lf[d, d]
    n_tri = m * (m + 1) // 2
    grad[p:p + n_tri] = dL[np.tril_indices(m)]
    # noise: diag of C^{-1} summed per task minus ||alpha_k||^2
    v = (P * P) @ invS.sum(axis=0)
    grad[p + n_tri:] = 0.5 * noise * (v - np.sum(alpha * alpha, axis=0))
    return value, grad


class MultiTaskGP(SaveLoadMixin, RegressorMixin, BaseEstimator):
    """Multi-task GP regression (intrinsic coregionalisation model, eqs. 12-15).

    Parameters
    ----------
    length_scale : float or array_like of shape (p,), optional
        Initial (or fixed) length scales of the shared input kernel ``k^x``
        (unit signal variance; the scale lives in ``K^f``). By default
        ``sqrt(p)``.
    task_covariance : array_like of shape (m, m), optional
        Initial (or fixed) task covariance ``K^f``. By default
        ``(1 - noise) R + 1e-3 I`` with ``R`` the correlation matrix of the
        (standardised) targets.
    noise_variance : float or array_like of shape (m,), default 0.1
        Initial (or fixed) noise variance of each task.
    optimize : bool, default True
        Learn all hyperparameters by maximising the log marginal likelihood.
    n_init : int, default 2
        Optimiser runs (at least 1): the first from the initial
        hyperparameters, each further one from length scales and noises drawn
        log-uniformly inside their bounds (the task covariance starts from its
        initial value); the best run is kept.
    max_iter : int, default 300
    normalize : bool, default True
        Standardise inputs and outputs column-wise.
    length_scale_bounds : pair of float, default (1e-2, 1e3)
        Box constraint of every length scale for the optimiser.
    noise_variance_bounds : pair of float, default (1e-6, 10.0)
        Box constraint of every task's noise variance.
    random_state : None, int or numpy.random.Generator
        Seeds the starts after the first.

    Attributes
    ----------
    length_scale_ : ndarray of shape (p,)
    task_covariance_ : ndarray of shape (m, m)
        ``K^f`` (for the standardised targets when ``normalize``).
    task_cholesky_ : ndarray of shape (m, m)
    noise_variance_ : ndarray of shape (m,)
    log_marginal_likelihood_ : float
    n_features_in_, n_tasks_ : int

    Notes
    -----
    Implements Eqs. (12)-(15) of Yeung & Zhang (2009), who review Bonilla et
    al. (2008); book: chapter
    :doc:`Multi-task GP regression for inverse dynamics </notebooks/multitask_gp>`, eqs.
    :math:numref:`eq-mt-icm` to :math:numref:`eq-mt-predict`, computed by way of
    eqs. :math:numref:`eq-mt-eig` and :math:numref:`eq-mt-solve`.
    """

    # for scikit-learn's tooling: Y must be 2-D, one column per task
    _tag_overrides = {"target_tags.multi_output": True, "target_tags.single_output": False}

    def __init__(self, length_scale: ArrayLike | None = None, *,
                 task_covariance: ArrayLike | None = None,
                 noise_variance: ArrayLike = 0.1, optimize: bool = True, n_init: int = 2,
                 max_iter: int = 300, normalize: bool = True,
                 length_scale_bounds: tuple[float, float] = (1e-2, 1e3),
                 noise_variance_bounds: tuple[float, float] = (1e-6, 10.0),
                 random_state: int | np.random.Generator | None = None) -> None:
        self.length_scale = length_scale
        self.task_covariance = task_covariance
        self.noise_variance = noise_variance
        self.optimize = optimize
        self.n_init = n_init
        self.max_iter = max_iter
        self.normalize = normalize
        self.length_scale_bounds = length_scale_bounds
        self.noise_variance_bounds = noise_variance_bounds
        self.random_state = random_state

    def fit(self, X: Any, Y: Any) -> "MultiTaskGP":
        """Learn the hyperparameters (if ``optimize``) and condition on the data.

        Parameters
        ----------
        X : array_like of shape (n, p)
        Y : array_like of shape (n, m)
            Every task observed at every input.

        Returns
        -------
        self

        Notes
        -----
        Maximises the marginal likelihood of Eqs. (12)-(14) of Yeung & Zhang
        (2009); book: chapter
        :doc:`Multi-task GP regression for inverse dynamics </notebooks/multitask_gp>`, eqs.
        :math:numref:`eq-mt-eig` and :math:numref:`eq-mt-solve` (the eigen-factors and
        the solve ``A``), with the gradient of eq. :math:numref:`eq-mt-grad-kf`. The
        hyperparameter search runs numpy's and scipy's BLAS on one thread and
        restores the caller's thread setting afterwards (the gradient needs
        the eigendecomposition of ``K^x``). Conditioning on the data at the
        final hyperparameters uses the rotated task basis of eq. :math:numref:`eq-mt-eig`,
        in which ``C`` is block-diagonal with blocks ``lf_i K^x + I``. From
        four tasks on (and 256 rows), one orthogonal reduction of ``K^x`` to
        a band matrix serves all the blocks, eq. :math:numref:`eq-mt-band`: ``4/3 n^3``
        flops in level-3 BLAS, then ``m`` banded Cholesky factorisations.
        With fewer tasks, the ``m`` blocks get dense Cholesky factorisations
        (``m n^3 / 3`` flops); where the loaded LAPACK lacks the band
        reduction, the eigendecomposition of ``K^x`` replaces them from ten
        tasks on. The route depends on ``n`` and ``m`` alone. The reduction
        runs on one BLAS thread; independent blocks run side by side on as
        many Python threads as the caller lets BLAS use (the LAPACK calls
        release the GIL), so the results do not depend on the number of
        threads. The caller's thread setting is restored afterwards.
        """
        X, Y = _check_training_data(X, Y, self, name="Y", ndim=2)
        n, p = X.shape
        m = Y.shape[1]
        ls0 = _initial_length_scale(self.length_scale, p)
        noise0 = _positive_vector(self.noise_variance, "noise_variance", m)
        n_init = check_int(self.n_init, "n_init", minimum=1)
        max_iter = check_int(self.max_iter, "max_iter", minimum=1)
        if not isinstance(self.optimize, bool):
            raise TypeError("optimize must be a bool")
        if not isinstance(self.normalize, bool):
            raise TypeError("normalize must be a bool")
        lsb = _check_bounds(self.length_scale_bounds, "length_scale_bounds")
        snb = _check_bounds(self.noise_variance_bounds, "noise_variance_bounds")
        rng = check_random_state(self.random_state)

        self._x_scale = _Standardiser(X, self.normalize)
        self._y_scale = _Standardiser(Y, self.normalize)
        Xs = self._x_scale(X)
        Ys = self._y_scale(Y)
        Lf0 = self._initial_task_cholesky(Ys, noise0)
        theta0 = _pack_multitask(ls0, Lf0, noise0)

        theta = (self._optimise(theta0, Xs, Ys, lsb, snb, n_init, max_iter, rng)
                 if self.optimize else theta0)
        ls, Lf, noise = _unpack_multitask(theta, p, m)
        Kf = Lf @ Lf.T
        route, factors, P, logdet = self._condition(Xs, Ys, ls, Kf, noise)
        self._route = route
        self._factors: tuple[Any, ...] | np.ndarray = factors
        self._A2 = (P.T @ Kf) ** 2
        self._X = Xs
        self.n_features_in_ = p
        self.n_tasks_ = m
        self.length_scale_ = ls
        self.task_cholesky_ = Lf
        self.task_covariance_ = Kf
        self.noise_variance_ = noise
        self.log_marginal_likelihood_ = -(
            0.5 * float(np.sum(Ys * self._alpha))
            + 0.5 * (n * float(np.sum(np.log(noise))) + logdet)
            + 0.5 * n * m * _LOG_2PI)
        return self

    def _initial_task_cholesky(self, Ys: np.ndarray, noise0: np.ndarray) -> np.ndarray:
        """Cholesky factor of the starting ``K^f``: given, or the targets' correlation."""
        m = Ys.shape[1]
        if self.task_covariance is None:
            R = np.atleast_2d(np.corrcoef(Ys, rowvar=False)) if m > 1 else np.ones((1, 1))
            R = np.nan_to_num(R, nan=0.0)
            np.fill_diagonal(R, 1.0)
            Kf0 = (1.0 - min(float(noise0.mean()), 0.9)) * R + 1e-3 * np.eye(m)
        else:
            Kf0 = check_array(self.task_covariance, "task_covariance", ndim=2, n_columns=m)
            if Kf0.shape != (m, m):
                raise ValueError(f"task_covariance must have shape ({m}, {m}), got {Kf0.shape}")
            if not np.allclose(Kf0, Kf0.T):
                raise ValueError("task_covariance must be symmetric")
        try:
            return cholesky(Kf0, lower=True)
        except np.linalg.LinAlgError:
            raise ValueError("task_covariance must be positive definite") from None

    def _optimise(self, theta0: np.ndarray, Xs: np.ndarray, Ys: np.ndarray,
                  lsb: tuple[float, float], snb: tuple[float, float], n_init: int,
                  max_iter: int, rng: np.random.Generator) -> np.ndarray:
        """The hyperparameters of the best of ``n_init`` L-BFGS-B runs, eqs. (12)-(14)."""
        p, m = Xs.shape[1], Ys.shape[1]
        n_tri = m * (m + 1) // 2
        bounds = ([tuple(np.log(lsb))] * p + [(None, None)] * n_tri
                  + [tuple(np.log(snb))] * m)
        lo = np.array([-np.inf if b[0] is None else b[0] for b in bounds])
        hi = np.array([np.inf if b[1] is None else b[1] for b in bounds])
        theta0 = np.clip(theta0, lo, hi)
        # length scales and noises drawn log-uniformly in their bounds; the
        # Cholesky factor of K^f (unbounded) starts from its initial value
        starts = _restart_starts(theta0, lo, hi, n_init, rng)
        with single_blas_thread():  # many small factorisations: one thread is faster
            theta, _ = _minimise(multitask_neg_log_marginal_likelihood, starts, bounds,
                                 max_iter, (Xs, Ys))
        return theta

    def _condition(self, Xs: np.ndarray, Ys: np.ndarray, ls: np.ndarray, Kf: np.ndarray,
                   noise: np.ndarray) -> tuple[str, Any, np.ndarray, float]:
        """Factor ``C`` at the final hyperparameters and set ``self._alpha = C^-1 y``.

        Returns the route, its factors (what :meth:`predict` needs), the
        task rotation ``P`` and ``log |C|`` less the noise part. From four
        tasks on, one band reduction of ``K^x`` serves all ``m`` blocks of the
        rotated task basis (:func:`_band_factors`); with fewer tasks, ``m``
        Cholesky factorisations of the blocks (:func:`_rotated_cholesky`);
        without the band reduction, the eigendecomposition of eq-mt-eig from
        ten tasks on (see :func:`_conditioning_route`).
        """
        n, m = Xs.shape[0], Ys.shape[1]
        route = _conditioning_route(n, m)
        factors: tuple[Any, ...] | np.ndarray   # what predict needs of the route's factors
        with single_blas_thread():
            Kx = se_ard(Xs, Xs, ls)
            if route == "band":
                kd = _band_width(n)
                lf, P, factors, beta, logdet = _band_factors(
                    Kx, Kf, noise, Ys, kd=kd, overwrite_kx=True,
                    n_workers=_n_workers(m * n * kd ** 2))
                self._alpha = beta @ P.T
            elif route == "eigen":
                lx, Ux, lf, P, S = _kron_factors(Kx, Kf, noise, overwrite_kx=True)
                inv_S = 1.0 / S
                self._alpha = Ux @ (((Ux.T @ Ys) @ P) * inv_S) @ P.T
                logdet = float(np.sum(np.log(S)))
                factors = (Ux, inv_S)
            else:
                lf, P, factors, beta, logdet = _rotated_cholesky(
                    Kx, Kf, noise, Ys, n_workers=_n_workers(m * n ** 3 / 3))
                self._alpha = beta @ P.T
            del Kx
        return route, factors, P, float(logdet)

    @property
    def task_correlation_(self) -> np.ndarray:
        """``K^f`` scaled to unit diagonal: how strongly the tasks are related."""
        check_is_fitted(self, "task_covariance_")
        d = np.sqrt(np.diag(self.task_covariance_))
        return self.task_covariance_ / np.outer(d, d)

    @overload
    def predict(self, X: Any, return_std: Literal[False] = ...) -> np.ndarray: ...
    @overload
    def predict(self, X: Any, return_std: Literal[True]
                ) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def predict(self, X: Any, return_std: bool = ...
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def predict(self, X: Any, return_std: bool = False
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Posterior mean (and std) of every task's latent function, eq. (15).

        Parameters
        ----------
        X : array_like of shape (n*, p)
        return_std : bool, default False

        Returns
        -------
        mean : ndarray of shape (n*, m)
        std : ndarray of shape (n*, m), if ``return_std``

        Notes
        -----
        Implements Eq. (15) of Yeung & Zhang (2009); book: chapter
        :doc:`Multi-task GP regression for inverse dynamics </notebooks/multitask_gp>`, eq.
        :math:numref:`eq-mt-predict`,
        as the last formula of eq. :math:numref:`eq-mt-solve`.
        """
        check_is_fitted(self, "task_covariance_")
        X = check_array(X, "X", ndim=2)
        check_n_features(self, X)
        with single_blas_thread():  # small products: numpy's pool stays idle
            Ks = se_ard(self._x_scale(X), self._X, self.length_scale_)
            mean = (Ks @ self._alpha) @ self.task_covariance_
            mean = mean * self._y_scale.std + self._y_scale.mean
        if not return_std:
            return mean
        m, (n_test, n) = self.n_tasks_, Ks.shape
        if self._route == "eigen":
            # quad[:, k] = sum_i (P^T K^f)_{ik}^2 k_*^T U_x diag(1 / S[:, i]) U_x^T k_*
            Ux, inv_S = self._factors
            with single_blas_thread():
                V = Ks @ Ux
                quad = ((V * V) @ inv_S) @ self._A2
        elif self._route == "band":
            # quad[:, k] = sum_i (P^T K^f)_{ik}^2 ||L_i^{-1} Q^T k_*||^2: Q^T applied
            # once to all test points (2 n^2 n* flops), then m banded solves
            # (2 n kd n* each); both in fixed pieces of test points, one BLAS
            # thread each, side by side on as many Python threads as the
            # caller lets BLAS use
            A, tau, factors = self._factors
            edges: list[int] | np.ndarray = list(range(0, n_test, _TEST_PIECE)) + [n_test]
            n_pieces = len(edges) - 1
            n_workers = _n_workers(2.0 * n * n * n_test)
            V = np.empty((n, n_test), order="F")
            V[:] = Ks.T
            Q = np.empty((m, n_test))

            def rotate(j: int) -> None:
                apply_q(A, tau, V[:, edges[j]:edges[j + 1]], transpose=True)

            def solve(piece: int) -> None:
                i, j = divmod(piece, n_pieces)
                W = np.array(V[:, edges[j]:edges[j + 1]], order="F")
                band_solve(factors[i].T, W, half=True)
                Q[i, edges[j]:edges[j + 1]] = np.einsum("ij,ij->j", W, W)

            with single_blas_thread():
                _map_blocks(rotate, range(n_pieces), n_workers)
                _map_blocks(solve, range(m * n_pieces), n_workers)
                quad = Q.T @ self._A2
        else:
            # quad[:, k] = sum_i (P^T K^f)_{ik}^2 ||L_i^{-1} k_*||^2: m triangular
            # solves (level-3 BLAS), one BLAS thread each, side by side on as
            # many Python threads as the caller lets BLAS use; when the m solves
            # do not share out evenly, each is cut into as many pieces of test
            # points as there are workers
            F = self._factors
            n_workers = _n_workers(m * n * n * n_test)
            n_pieces = 1 if m % n_workers == 0 else min(n_workers, n_test)
            edges = np.linspace(0, n_test, n_pieces + 1).astype(int)
            Q = np.empty((m, n_test))

            def block(piece: int) -> None:
                i, j = divmod(piece, n_pieces)
                V = np.array(Ks[edges[j]:edges[j + 1]].T, order="F")  # (n, points)
                _half_solve(F[i].T, V)
                Q[i, edges[j]:edges[j + 1]] = np.einsum("ij,ij->j", V, V)

            with single_blas_thread():
                _map_blocks(block, range(m * n_pieces), n_workers)
                quad = Q.T @ self._A2
        var = np.maximum(np.diag(self.task_covariance_)[None, :] - quad, 0.0)
        return mean, np.sqrt(var) * self._y_scale.std

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "task_covariance_"

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        return multitask_state(self)

    @classmethod
    def _from_state(cls, state: Any) -> "MultiTaskGP":
        """Rebuild from saved arrays (checks: :mod:`lfdtext.gp._state`)."""
        return multitask_from_state(cls, state)
