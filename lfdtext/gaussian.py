"""The Gaussian toolkit: densities, conditioning, change of frame, products.

Every model of the book (GMM, GMR, QGMM, QGMR, TP-GMM) is built from a few
operations on multivariate normal distributions ``N(mu, Sigma)``. Each of
them is written once, here, in the log domain and with Cholesky factors
``Sigma = L L^T``:

log-density
    .. math::

        \\log \\mathcal N(x\\mid\\mu,\\Sigma) = -\\tfrac12 \\lVert L^{-1}(x-\\mu)\\rVert^2
            - \\sum_i \\log L_{ii} - \\tfrac D2 \\log 2\\pi ,

    evaluated with the upper precision factors ``P = L^{-T}``
    (:func:`log_gaussian_densities`, :meth:`Gaussian.log_pdf`);
conditioning
    on the dimensions ``i`` (the rest ``o`` in increasing order),
    ``mu_o|i = mu_o + Sigma_oi Sigma_ii^{-1}(x - mu_i)`` and
    ``Sigma_o|i = Sigma_oo - Sigma_oi Sigma_ii^{-1} Sigma_io``, Eqs. (2.81)-(2.82) of Bishop (2006)
    (:meth:`Gaussian.condition`, and through it ``GMM.condition`` and ``GMR``);
change of frame
    ``x -> A x + b`` maps ``N(mu, Sigma)`` to ``N(A mu + b, A Sigma A^T)``
    (Calinon et al. (2012), panel "projection of a Gaussian in a new frame";
    :meth:`Gaussian.transform`);
product
    ``prod_p N(mu_p, Sigma_p)`` is proportional to ``N(mu, Sigma)`` with
    ``Sigma^{-1} = sum_p Sigma_p^{-1}`` and
    ``mu = Sigma sum_p Sigma_p^{-1} mu_p`` (Calinon et al. (2012), panel
    "reproduction through products of Gaussians"; :func:`product`, ``g1 * g2``).

The poster of Calinon et al. numbers no equations; its panels are cited by title.

References
----------
Bishop, C. M. (2006). *Pattern Recognition and Machine Learning*. Springer,
Sec. 2.3.

Calinon, S., Li, Z., Alizadeh, T., Tsagarakis, N. G. and Caldwell, D. G.
(2012). Statistical dynamical systems for skills acquisition in humanoids.
*IEEE-RAS International Conference on Humanoid Robots* (poster).
"""
from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "LOG_2PI",
    "Gaussian",
    "product",
    "cholesky_factors",
    "log_gaussian_density",
    "log_gaussian_densities",
    "normalise_log_rows",
]

#: ``log(2 pi)``, the constant of every Gaussian log-density in the package.
LOG_2PI = float(np.log(2.0 * np.pi))


# ---------------------------------------------------------------- factors
def cholesky_factors(covariances: np.ndarray, name: str = "covariances") -> np.ndarray:
    """Lower Cholesky factors of a stack of covariance matrices, shape (..., D, D).

    Raises
    ------
    ValueError
        If a matrix is not symmetric positive definite or not finite.

    Notes
    -----
    The factors ``L_k`` of the log-density, Eq. (2.43) of Bishop (2006) in
    Cholesky form; book: chapter :doc:`Gaussian mixture models </notebooks/gmm>`, eq.
    :math:numref:`eq-chol-logpdf`.
    """
    try:
        chol = np.linalg.cholesky(covariances)
    except np.linalg.LinAlgError:
        raise ValueError(
            f"{name} must be symmetric positive definite; increase reg_covar or check the data"
        ) from None
    if not np.all(np.isfinite(chol)):   # LAPACK passes NaN and infinity through silently
        raise ValueError(f"{name} must be finite (the matrices hold NaN or infinity)")
    return chol


def _triangular_inverse(chol: np.ndarray) -> np.ndarray:
    """Inverses of a stack of lower-triangular matrices, shape (..., D, D).

    One batched LAPACK call (``numpy.linalg.inv``) with the roundoff above
    the diagonal cleared; for the small matrices of mixture models this is
    far cheaper than one ``scipy.linalg.solve_triangular`` call per matrix,
    and a triangular factor is as well conditioned as the square root of its
    covariance.
    """
    return np.tril(np.linalg.inv(chol))


def _precision_cholesky(chol: np.ndarray) -> np.ndarray:
    """Upper factors ``P_k = L_k^{-T}`` so that ``Sigma_k^{-1} = P_k P_k^T``."""
    return np.ascontiguousarray(np.swapaxes(_triangular_inverse(chol), -1, -2))


def _cho_solve(chol: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``(L L^T)^{-1} B`` by two triangular solves, batched over leading axes."""
    return np.linalg.solve(np.swapaxes(chol, -1, -2), np.linalg.solve(chol, B))


# ---------------------------------------------------------------- log-density
def _log_gaussian_prec(X: np.ndarray, means: np.ndarray, prec_chol: np.ndarray) -> np.ndarray:
    """``log N(x_n | mu_k, Sigma_k)`` as an (N, K) array, from precision factors.

    With ``Sigma^{-1} = P P^T`` the Mahalanobis term is ``||(x - mu)^T P||^2``
    and ``-1/2 log|Sigma| = sum_i log P_ii``. The one log-density formula of
    the package (EM's E-step, :func:`log_gaussian_densities`,
    :meth:`Gaussian.log_pdf`).
    """
    d = X.shape[1]
    maha = _mahalanobis_prec(X, prec_chol, np.einsum("kd,kde->ke", means, prec_chol))
    half_log_det = np.log(np.diagonal(prec_chol, axis1=1, axis2=2)).sum(axis=1)
    return half_log_det - 0.5 * (maha + d * LOG_2PI)


def _mahalanobis_prec(X: np.ndarray, prec_chol: np.ndarray, prec_means: np.ndarray
                      ) -> np.ndarray:
    """Squared Mahalanobis distances ``||P_k^T x_n - P_k^T mu_k||^2``; shape (N, K).

    ``prec_means`` holds the precomputed ``mu_k^T P_k`` (K, D).
    """
    far = _far_rows(X)
    if np.any(far):
        return _mahalanobis_far(X, prec_chol, prec_means, far)
    # (K, N, D): one small matrix product per component, batched by numpy.
    y = np.matmul(X, prec_chol)
    y -= prec_means[:, None, :]
    return np.einsum("knd,knd->nk", y, y)


#: Rows with an entry beyond this magnitude (2**500, about 3e150) take the
#: scaled path of :func:`_mahalanobis_far`, whose squares cannot overflow.
_FAR = 2.0 ** 500


def _far_rows(X: np.ndarray) -> np.ndarray:
    """Rows of ``X`` whose squared entries could overflow float64; shape (N,)."""
    return np.abs(X).max(axis=1, initial=0.0) > _FAR


def _row_exponents(X: np.ndarray, floor: float = 1.0) -> np.ndarray:
    """Per-row powers of two ``e_n`` with ``max(|X[n]|, floor) / 2**e_n <= 1``
    (0 where that maximum is at most 1)."""
    top = np.maximum(np.abs(X).max(axis=1, initial=0.0), floor)
    return np.where(top > 1.0, np.frexp(top)[1], 0)


def _scaled_mahalanobis(X: np.ndarray, prec_chol: np.ndarray, prec_means: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """``||P_k^T x_n - P_k^T mu_k||^2 = 4**e_n m_nk`` as exponents ``e`` (N,) and
    scaled distances ``m`` (N, K).

    Dividing a row and the precomputed ``P^T mu`` by the power of two ``2**e_n``
    is exact, so ``m`` is the distance of the scaled problem, finite even
    where the distance itself exceeds float64. The components' order by
    ``m`` is their order by distance, which decides where a point far outside
    the data belongs.
    """
    e = _row_exponents(X, float(np.abs(prec_means).max(initial=1.0)))
    Xs = np.ldexp(X, -e[:, None])
    with np.errstate(under="ignore"):
        y = np.matmul(Xs, prec_chol) - np.ldexp(prec_means[:, None, :], -e[None, :, None])
    return e, np.einsum("knd,knd->nk", y, y)


def _mahalanobis_far(X: np.ndarray, prec_chol: np.ndarray, prec_means: np.ndarray,
                     far: np.ndarray) -> np.ndarray:
    """Distances of :func:`_mahalanobis_prec` with the rows ``far`` computed in
    scaled form: a distance beyond float64 becomes ``+inf``, never NaN."""
    out = np.empty((X.shape[0], prec_means.shape[0]))
    near = ~far
    if np.any(near):
        y = np.matmul(X[near], prec_chol) - prec_means[:, None, :]
        out[near] = np.einsum("knd,knd->nk", y, y)
    e, m = _scaled_mahalanobis(X[far], prec_chol, prec_means)
    with np.errstate(over="ignore"):
        out[far] = np.ldexp(m, 2 * e[:, None])
    return out


def normalise_log_rows(log_p: np.ndarray, X: np.ndarray, prec_chol: np.ndarray,
                       prec_means: np.ndarray, log_weights: np.ndarray | None = None
                       ) -> np.ndarray:
    """Log posterior ``log p_nk - log sum_j p_nj`` of weighted log-densities (N, K).

    A row whose every density underflows (a point so far from all
    components that ``log p`` is ``-inf`` for each) gets its limit: the
    whole weight on the component nearest in Mahalanobis distance (among
    those of nonzero weight), since the gaps between the distances then grow
    without bound. ``X``, ``prec_chol`` and ``prec_means`` are the arrays the
    log-densities came from; ``log_weights`` (K,) marks components of zero
    weight (``-inf``), which never take a point.
    """
    top = log_p.max(axis=1, keepdims=True)
    lost = ~np.isfinite(top[:, 0])
    top[lost] = 0.0
    with np.errstate(divide="ignore", invalid="ignore"):   # lost rows are replaced below
        out = log_p - (np.log(np.exp(log_p - top).sum(axis=1, keepdims=True)) + top)
    if np.any(lost):
        _, m = _scaled_mahalanobis(X[lost], prec_chol, prec_means)
        m[~np.isfinite(m)] = np.inf
        if log_weights is not None:
            m[:, ~np.isfinite(log_weights)] = np.inf
        hot = np.full(m.shape, -np.inf)
        hot[np.arange(m.shape[0]), np.argmin(m, axis=1)] = 0.0
        out[lost] = hot
    return out


def _log_normalisers(chol: np.ndarray) -> np.ndarray:
    """``-1/2 log|Sigma_k| - D/2 log 2 pi`` from lower factors (K, D, D); shape (K,)."""
    return (-np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
            - 0.5 * chol.shape[-1] * LOG_2PI)


def _check_finite(name: str, a: np.ndarray) -> None:
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (it holds NaN or infinity)")


def log_gaussian_density(X: np.ndarray, mean: np.ndarray, chol: np.ndarray) -> np.ndarray:
    """``log N(x_n | mean, L L^T)`` for the rows of ``X`` (N, D); returns (N,)."""
    return log_gaussian_densities(X, np.asarray(mean)[None], np.asarray(chol)[None])[:, 0]


def log_gaussian_densities(X: np.ndarray, means: np.ndarray, chols: np.ndarray) -> np.ndarray:
    """``log N(x_n | mu_k, L_k L_k^T)`` for all rows and components; returns (N, K).

    Parameters
    ----------
    X : array_like of shape (N, D)
    means : array_like of shape (K, D)
    chols : array_like of shape (K, D, D)
        Lower Cholesky factors (as from :func:`cholesky_factors`), positive
        diagonal.

    Raises
    ------
    ValueError
        For NaN or infinity in any argument, shapes that disagree, or a
        factor whose diagonal is not positive.

    Notes
    -----
    Implements Eq. (2.43) of Bishop (2006) in Cholesky form; book: chapter
    :doc:`Gaussian mixture models </notebooks/gmm>`, eq. :math:numref:`eq-chol-logpdf`.
    """
    X = np.asarray(X, dtype=np.float64)
    means = np.asarray(means, dtype=np.float64)
    chols = np.asarray(chols, dtype=np.float64)
    if X.ndim != 2 or means.ndim != 2 or chols.ndim != 3:
        raise ValueError(f"X, means and chols must be 2-D, 2-D and 3-D; got shapes "
                         f"{X.shape}, {means.shape}, {chols.shape}")
    k, d = means.shape
    if X.shape[1] != d or chols.shape != (k, d, d):
        raise ValueError(f"shapes disagree: X {X.shape}, means {means.shape}, chols "
                         f"{chols.shape} (expected (N, {d}), (K, {d}), ({k}, {d}, {d}))")
    for name, a in (("X", X), ("means", means), ("chols", chols)):
        _check_finite(name, a)
    if not np.all(np.diagonal(chols, axis1=1, axis2=2) > 0.0):
        raise ValueError("chols must be Cholesky factors with a positive diagonal")
    return _log_gaussian_prec(X, means, _precision_cholesky(np.tril(chols)))


# ---------------------------------------------------------------- conditioning
def _condition_terms(cov: np.ndarray, i: np.ndarray, o: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The pieces of Gaussian conditioning, batched over leading axes.

    Returns ``L`` (lower factor of ``Sigma_ii``), ``Linv = L^{-1}``,
    ``W = L^{-1} Sigma_io`` and the conditional covariance
    ``Sigma_oo - W^T W = Sigma_oo - Sigma_oi Sigma_ii^{-1} Sigma_io``
    (symmetrised): Eq. (2.82) of Bishop (2006).
    """
    S_ii = cov[..., i[:, None], i]
    S_oi = cov[..., o[:, None], i]
    S_oo = cov[..., o[:, None], o]
    L = cholesky_factors(S_ii, "covariances")
    Linv = _triangular_inverse(L)
    W = Linv @ np.swapaxes(S_oi, -1, -2)
    cond = S_oo - np.swapaxes(W, -1, -2) @ W
    cond = 0.5 * (cond + np.swapaxes(cond, -1, -2))
    return L, Linv, W, cond


# ---------------------------------------------------------------- value type
class Gaussian:
    """A batch of multivariate normal distributions ``N(mean, cov)``.

    Parameters
    ----------
    mean : array_like of shape (..., D)
    cov : array_like of shape (..., D, D)
        Symmetric positive definite. The leading (batch) axes of ``mean``
        and ``cov`` broadcast against each other.

    Attributes
    ----------
    mean : ndarray of shape batch_shape + (D,)
    cov : ndarray of shape batch_shape + (D, D)
    dim : int
    batch_shape : tuple of int
    chol : ndarray
        Lower Cholesky factors (computed on first use, then cached).
    precision : ndarray
        Inverse covariances, from the Cholesky factors (cached).

    Examples
    --------
    >>> import numpy as np
    >>> from lfdtext.gaussian import Gaussian
    >>> g = Gaussian(np.zeros(2), np.eye(2)) * Gaussian(np.ones(2), np.eye(2))
    >>> g.mean.round(12), g.cov.round(12)
    (array([0.5, 0.5]), array([[0.5, 0. ],
           [0. , 0.5]]))
    """

    __array_priority__ = 100  # ``ndarray * Gaussian`` is not elementwise

    def __init__(self, mean: Any, cov: Any) -> None:
        mu = np.array(mean, dtype=np.float64)
        S = np.array(cov, dtype=np.float64)
        if mu.ndim < 1:
            raise ValueError(f"mean must have at least one axis (..., D), got shape {mu.shape}")
        d = mu.shape[-1]
        if d < 1:
            raise ValueError("mean must have at least one dimension (D >= 1)")
        if S.ndim < 2 or S.shape[-2:] != (d, d):
            raise ValueError(f"cov must have shape (..., {d}, {d}) to match mean of shape "
                             f"{mu.shape}, got {S.shape}")
        try:
            batch = np.broadcast_shapes(mu.shape[:-1], S.shape[:-2])
        except ValueError:
            raise ValueError(f"the batch shapes of mean {mu.shape[:-1]} and cov {S.shape[:-2]} "
                             "do not broadcast") from None
        _check_finite("mean", mu)
        _check_finite("cov", S)
        asym = np.abs(S - np.swapaxes(S, -1, -2)).max()
        if asym > 1e-8 * max(float(np.abs(S).max()), np.finfo(float).tiny):
            raise ValueError("cov must be symmetric")
        S = 0.5 * (S + np.swapaxes(S, -1, -2))
        self._mean = np.broadcast_to(mu, batch + (d,))
        self._cov = np.broadcast_to(S, batch + (d, d))
        self._chol: np.ndarray | None = cholesky_factors(self._cov, "cov")   # raises if not SPD
        self._precision: np.ndarray | None = None

    @classmethod
    def _trusted(cls, mean: np.ndarray, cov: np.ndarray,
                 chol: np.ndarray | None = None) -> "Gaussian":
        """Internal constructor for arrays already checked (same batch shape)."""
        g = cls.__new__(cls)
        g._mean, g._cov, g._chol, g._precision = mean, cov, chol, None
        return g

    # ------------------------------------------------------------ properties
    @property
    def mean(self) -> np.ndarray:
        return self._mean

    @property
    def cov(self) -> np.ndarray:
        return self._cov

    @property
    def dim(self) -> int:
        return int(self._mean.shape[-1])

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self._mean.shape[:-1])

    @property
    def chol(self) -> np.ndarray:
        if self._chol is None:
            self._chol = cholesky_factors(self._cov, "cov")
        return self._chol

    @property
    def precision(self) -> np.ndarray:
        if self._precision is None:
            Linv = _triangular_inverse(self.chol)
            P = np.swapaxes(Linv, -1, -2) @ Linv
            self._precision = 0.5 * (P + np.swapaxes(P, -1, -2))
        return self._precision

    def __repr__(self) -> str:
        return f"Gaussian(dim={self.dim}, batch_shape={self.batch_shape})"

    # ------------------------------------------------------------ densities
    def log_pdf(self, X: Any) -> np.ndarray:
        """Log-densities of the rows of ``X`` (N, D) (or one point (D,)); shape batch + (N,)."""
        Xa = np.asarray(X, dtype=np.float64)
        if Xa.ndim == 1:
            Xa = Xa[None]
        if Xa.ndim != 2 or Xa.shape[1] != self.dim:
            raise ValueError(f"X must have shape (N, {self.dim}), got {np.shape(X)}")
        _check_finite("X", Xa)
        d = self.dim
        lp = _log_gaussian_prec(Xa, self._mean.reshape(-1, d),
                                _precision_cholesky(self.chol.reshape(-1, d, d)))
        return lp.T.reshape(self.batch_shape + (Xa.shape[0],))

    # ------------------------------------------------------------ structure
    def marginal(self, idx: Any) -> "Gaussian":
        """The distribution of the dimensions ``idx`` (in the given order)."""
        j = self._indices(idx, "idx")
        return Gaussian._trusted(self._mean[..., j], self._cov[..., j[:, None], j])

    def condition(self, in_dims: Any, x: Any) -> "Gaussian":
        """The distribution of the other dimensions given ``x[in_dims] = x``.

        Implements Eqs. (2.81)-(2.82) of Bishop (2006) (see the module docstring); the
        remaining dimensions keep their increasing order. Book: chapter
        :doc:`Gaussian mixture regression </notebooks/gmr>`, eq. :math:numref:`eq-cond-gauss`.

        Parameters
        ----------
        in_dims : sequence of int
            Conditioning dimensions; at least one dimension must remain.
        x : array_like of shape (..., len(in_dims))
            Conditioning values, broadcasting with the batch.
        """
        i = self._indices(in_dims, "in_dims")
        if np.unique(i).size != i.size:
            raise ValueError("in_dims must not repeat a dimension")
        if i.size == self.dim:
            raise ValueError("in_dims must leave at least one dimension to condition")
        o = np.setdiff1d(np.arange(self.dim), i)
        xv = np.asarray(x, dtype=np.float64)
        if xv.ndim == 0:
            xv = xv[None]
        if xv.shape[-1] != i.size:
            raise ValueError(f"x must have {i.size} value(s) on its last axis (one per "
                             f"in_dims), got shape {xv.shape}")
        _check_finite("x", xv)
        mean, cov, _, _ = self._condition(i, o, xv)
        return Gaussian._trusted(mean, cov)

    def _condition(self, i: np.ndarray, o: np.ndarray, xv: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Conditional means and covariances, the whitened inputs
        ``z = L^{-1}(x - mu_i)`` and ``L`` (the factor of ``Sigma_ii``), so that a
        caller can also weigh the conditioning point by ``N(x | mu_i, Sigma_ii)``."""
        L, Linv, W, cond = _condition_terms(self._cov, i, o)
        z = np.einsum("...ab,...b->...a", Linv, xv - self._mean[..., i])
        mean = self._mean[..., o] + np.einsum("...ba,...b->...a", W, z)
        batch = mean.shape[:-1]
        cond = np.broadcast_to(cond, batch + cond.shape[-2:])
        return mean, cond, z, L

    def transform(self, A: Any, b: Any) -> "Gaussian":
        """The distribution of ``A x + b``: ``N(A mu + b, A Sigma A^T)``.

        Implements the change of frame of Calinon et al. (2012) (panel
        "projection of a Gaussian in a new frame"); book: chapter
        :doc:`Task-parameterised Gaussian mixtures </notebooks/tpgmm>`, eq.
        :math:numref:`eq-tp-transform`.

        Parameters
        ----------
        A : array_like of shape (..., D', D)
        b : array_like of shape (..., D')
            Batch axes broadcast with the Gaussian's.
        """
        Am = np.asarray(A, dtype=np.float64)
        bv = np.asarray(b, dtype=np.float64)
        if Am.ndim < 2 or Am.shape[-1] != self.dim:
            raise ValueError(f"A must have shape (..., D', {self.dim}), got {Am.shape}")
        if bv.ndim < 1 or bv.shape[-1] != Am.shape[-2]:
            raise ValueError(f"b must have shape (..., {Am.shape[-2]}) to match A of shape "
                             f"{Am.shape}, got {bv.shape}")
        _check_finite("A", Am)
        _check_finite("b", bv)
        mean = np.einsum("...ij,...j->...i", Am, self._mean) + bv
        cov = Am @ self._cov @ np.swapaxes(Am, -1, -2)
        cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
        batch = np.broadcast_shapes(mean.shape[:-1], cov.shape[:-2])
        d = Am.shape[-2]
        return Gaussian._trusted(np.broadcast_to(mean, batch + (d,)),
                                 np.broadcast_to(cov, batch + (d, d)))

    def __mul__(self, other: Any) -> "Gaussian":
        if not isinstance(other, Gaussian):
            return NotImplemented
        return product(self, other)

    def _indices(self, idx: Any, name: str) -> np.ndarray:
        j = np.asarray(idx)
        if j.ndim == 0:
            j = j[None]
        if j.ndim != 1 or j.size == 0 or j.dtype.kind not in "iu":
            raise ValueError(f"{name} must be a non-empty sequence of integers, got {idx!r}")
        if np.any(j < 0) or np.any(j >= self.dim):
            raise ValueError(f"{name} must hold dimensions in [0, {self.dim}), got {j.tolist()}")
        return j.astype(np.intp)


def product(*gaussians: Gaussian) -> Gaussian:
    """The normalised product of Gaussians ``prod_p N(mu_p, Sigma_p)``.

    Implements the product of Calinon et al. (2012) (panel "reproduction
    through products of Gaussians"; book: chapter
    :doc:`Task-parameterised Gaussian mixtures </notebooks/tpgmm>`, eq.
    :math:numref:`eq-tp-product`) in precision form: ``Lambda = sum_p Sigma_p^{-1}``,
    ``eta = sum_p Sigma_p^{-1} mu_p``, ``mu = Lambda^{-1} eta``,
    ``Sigma = Lambda^{-1}``. Every inverse is applied through Cholesky
    factors (``Sigma_p^{-1} mu_p`` by two triangular solves, ``Lambda^{-1}``
    from the factor of ``Lambda``), never by inverting ``Sigma_p`` itself.
    Batched: the factors' batch shapes broadcast (e.g. one Gaussian per time
    step and frame).

    Parameters
    ----------
    *gaussians : Gaussian
        At least one, all of the same dimension.

    Returns
    -------
    Gaussian
    """
    if not gaussians:
        raise ValueError("product needs at least one Gaussian")
    for p, g in enumerate(gaussians):
        if not isinstance(g, Gaussian):
            raise TypeError(f"gaussians[{p}] must be a lfdtext.gaussian.Gaussian, "
                            f"got {type(g).__name__}")
    d = gaussians[0].dim
    if any(g.dim != d for g in gaussians):
        raise ValueError(f"all Gaussians must have the same dimension, got "
                         f"{[g.dim for g in gaussians]}")
    try:
        batch = np.broadcast_shapes(*(g.batch_shape for g in gaussians))
    except ValueError:
        raise ValueError(f"the batch shapes {[g.batch_shape for g in gaussians]} do not "
                         "broadcast") from None
    if len(gaussians) == 1:
        g = gaussians[0]
        return Gaussian._trusted(g.mean.copy(), g.cov.copy(), g.chol)
    eye = np.eye(d)
    lam = np.zeros(batch + (d, d))
    eta = np.zeros(batch + (d,))
    for g in gaussians:
        # Sigma^{-1} [I, mu] by two triangular solves with the factor of Sigma
        rhs = np.concatenate([np.broadcast_to(eye, g.batch_shape + (d, d)),
                              g.mean[..., None]], axis=-1)
        sol = _cho_solve(g.chol, rhs)
        lam = lam + sol[..., :d]
        eta = eta + sol[..., d]
    lam = 0.5 * (lam + np.swapaxes(lam, -1, -2))
    L = cholesky_factors(lam, "the product's precision")
    rhs = np.concatenate([np.broadcast_to(eye, batch + (d, d)), eta[..., None]], axis=-1)
    sol = _cho_solve(L, rhs)
    cov = 0.5 * (sol[..., :d] + np.swapaxes(sol[..., :d], -1, -2))
    g = Gaussian._trusted(sol[..., d], cov)
    g._precision = lam
    return g
