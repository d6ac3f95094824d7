"""Discrete dynamic movement primitives (DMPs).

A DMP drives each dimension of a movement with a critically damped spring
towards the goal ``g`` and bends the path with a learned forcing term that is
a function of a phase variable, not of time:

.. math::

    \\tau \\dot z = \\alpha\\,(\\beta\\,(g - y) - z) + S\\, h(t)\\, f(x(t)), \\qquad
    \\tau \\dot y = z,

    f(x) = \\frac{\\sum_i w_i\\, \\psi_i(x)}{\\sum_i \\psi_i(x)},\\qquad
    \\psi_i(x) = \\exp(-h_i (x - c_i)^2).

Two phase/gating systems are available:

``variant="ijspeert"``
    The exponential canonical system ``tau dx/dt = -alpha_s x`` (phase from 1
    down to ``exp(-alpha_s)``), with the gating equal to the phase, ``h = x``
    (Ijspeert et al. 2013; eqs 7-13 of Li, Yang & Giannetti 2019).
``variant="munzer"``
    A linear phase ``x = min(t / tau, 1)`` and a sigmoid gating
    ``h(t) = 1 / (1 + exp(alpha_h (t / tau - 1)))`` (Kulvicius et al. 2012, as
    used by Munzer, Stulp & Sigaud, eqs 1-4), which gives evenly spread
    regression inputs.

The spatial scaling ``S`` maps the forcing term learned for the demonstrated
start and goal onto a new start and goal. ``scaling="diagonal"`` is the
classic per-dimension factor ``(g' - y0') / (g - y0)``; it divides by zero
when a demonstration ends where it started (handled: the factor falls back to
1) and mirrors a dimension whose displacement changes sign. ``"similarity"``
rotates and scales the whole displacement vector instead, so a stroke
generalised to a new direction is turned, never mirrored. ``"none"`` keeps
the learned forcing unchanged. An explicit ``scale`` passed to
:meth:`DMP.rollout` overrides all three.

The forcing term is fitted by ridge least squares on the normalised radial
basis functions (``forcing="ls"``) or, as Li et al. do for several
demonstrations, by Gaussian mixture regression from the phase to the forcing
values of all demonstrations (``forcing="gmr"``, using :class:`lfdtext.gmr.GMR`).

Rollouts integrate the linear transformation system exactly between samples
(zero-order hold of the forcing term at the step's midpoint), batched over
any number of starts and goals, in time and memory linear in the number of
samples (:func:`integrate_states`): a minute at 1 kHz (60 001 samples) takes
tens of milliseconds and under 4 MB (``benchmarks/bench_dmp_rollout.py``).
A rollout may have at most ``MAX_STEPS`` = 10^8 samples and return at most
``MAX_VALUES`` = 10^9 values; larger requests are refused before anything
is allocated.

Forcing terms from any function approximator
--------------------------------------------
``DMP(approximator=...)`` learns the forcing term of each dimension with a
copy of any model of :mod:`lfdtext.approximators` (LWR, LWPR, GMR, RBFN,
iRFRLS), fitted from the phase to the gating-free forcing values, as
Munzer, Stulp & Sigaud do ([1]_, Eq. 4). The selected parameter blocks of
all dimensions form one vector (:meth:`DMP.parameter_vector`,
:meth:`DMP.with_parameter_vector`), and :meth:`DMP.rollout_batch` integrates
the movements of many such vectors at once (all samples of a policy-search
update in one vectorised call).

The paper's Eqs. 1, 3 and 4 need corrections:

* Eq. 1 writes the spring as ``alpha (beta (x - g) - xdot)``. With
  ``alpha beta > 0`` that term pushes the state *away* from the goal (the
  system is unstable); the spring must be ``beta (g - x)``. Its time
  scaling is also inconsistent (``tau xddot`` beside an unscaled
  ``xdot``); the consistent second-order form is
  ``tau^2 xddot = alpha (beta (g - x) - tau xdot) + h f``, which is the
  first-order system at the top of this module.
* Eq. 3, ``hdot = -alpha_h e^{u} / (1 + e^{u})^2`` with
  ``u = (alpha_h / Delta_t) (T - t)``: the expression is even in ``u``, so
  the sign of its exponent does not matter, and with ``h(0) = 1`` it
  integrates to the decreasing sigmoid
  ``h(t) = 1 / (1 + exp(alpha_h (t - T) / Delta_t))`` used here (with the
  time normalised by the duration, ``(t - T) / Delta_t -> t / tau - 1``).
  What is inconsistent is the prefactor: the derivative of that sigmoid is
  ``-(alpha_h / Delta_t) e^u / (1 + e^u)^2``; the paper drops the
  ``1 / Delta_t``.
* Eq. 4 solves the unstable Eq. 1 for ``f``; with the corrected spring the
  regression target is
  ``f = (tau^2 xddot - alpha (beta (g - x) - tau xdot)) / h``.

References
----------
.. [1] Munzer, T., Stulp, F. and Sigaud, O. (2014). Non-linear regression
   algorithms for motor skill acquisition: a comparison. *JFPDA*.
"""
from __future__ import annotations

from functools import lru_cache
from typing import Any, Literal, overload

import numpy as np
from scipy.linalg import expm, toeplitz

from lfdtext.approximators._base import MixtureOfLinearModels, split_parameter_vectors
from lfdtext.base import BaseEstimator, SaveLoadMixin, check_is_fitted
from lfdtext.persistence import json_safe_params
from lfdtext.validation import (check_array, check_float, check_int, check_magnitude,
                                check_random_state)

__all__ = ["DMP", "similarity_matrix"]

_VARIANTS = ("ijspeert", "munzer")
_SCALINGS = ("diagonal", "similarity", "none")
_FORCINGS = ("ls", "gmr")

#: Most samples one rollout may have (``duration / dt + 1``): 10^8 samples of a
#: 2-D movement are 1.6 GB of positions (a minute at 1 kHz is 60 001).
MAX_STEPS = 10**8
#: Most values (movements x samples x dimensions) one rollout call may return
#: (8 GB of float64).
MAX_VALUES = 10**9
_BLOCK = 64    # steps per block of the blocked recurrence (integrate_states)
_ONE_BLOCK = 256  # horizons up to this many steps are integrated as one block
_CHUNK = 2048  # samples per chunk when the forcing term is evaluated
_KERNELS: dict = {}


def similarity_matrix(d_from: np.ndarray, d_to: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Rotation-and-scaling matrix ``M`` with ``M @ d_from = d_to``.

    The rotation acts in the plane spanned by the two vectors (identity on its
    orthogonal complement). If either vector is (numerically) zero the
    identity is returned: a movement that ends where it starts has no
    direction to turn.

    Parameters
    ----------
    d_from, d_to : ndarray of shape (D,)
    tol : float
        Norms below ``tol`` count as zero.

    Returns
    -------
    ndarray of shape (D, D)

    Raises
    ------
    ValueError
        If the vectors are not 1-D of the same length, hold NaN or infinity,
        or ``tol`` is negative or not finite.

    Notes
    -----
    Implements the similarity scaling that replaces the diagonal one implied by
    Eqs. (10)-(11) of Li, Yang & Giannetti (2019); book: chapter
    :doc:`Writing new characters </notebooks/writing_new_characters>`, eq.
    :math:numref:`eq-write-similarity`.
    """
    a = check_array(d_from, "d_from", ndim=1)
    b = check_array(d_to, "d_to", ndim=1)
    if a.size != b.size:
        raise ValueError(f"d_from and d_to must have the same length, got {a.size} and {b.size}")
    tol = check_float(tol, "tol", minimum=0.0)
    D = a.size
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < tol or nb < tol:
        return np.eye(D)
    if D == 1:
        return np.array([[b[0] / a[0]]])
    u, v = a / na, b / nb
    c = float(np.clip(u @ v, -1.0, 1.0))
    if c > 1.0 - 1e-15:
        R = np.eye(D)
    elif c < -1.0 + 1e-12:
        # half turn in the plane of u and any unit vector w orthogonal to u
        e = np.eye(D)[int(np.argmin(np.abs(u)))]
        w = e - (e @ u) * u
        w /= np.linalg.norm(w)
        R = np.eye(D) - 2.0 * np.outer(u, u) - 2.0 * np.outer(w, w)
    else:
        K = np.outer(v, u) - np.outer(u, v)
        R = np.eye(D) + K + (K @ K) / (1.0 + c)
    return (nb / na) * R


@lru_cache(maxsize=64)
def _exact_step_maps(alpha: float, beta: float, tau: float, dt: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The exact one-step maps ``A`` (2, 2) and ``b`` (2,) of ``[e, z]``, ``e = y - g``.

    They discretise ``tau de/dt = z``, ``tau dz/dt = -alpha (beta e + z) + f``
    with the forcing ``f`` held over a step of ``dt``, by the exponential of
    the augmented (3, 3) matrix. Cached (the arrays are read-only).
    """
    M = np.zeros((3, 3))
    M[0, 1] = 1.0 / tau
    M[1, 0] = -alpha * beta / tau
    M[1, 1] = -alpha / tau
    M[1, 2] = 1.0 / tau
    E = expm(M * dt)
    A, b = E[:2, :2].copy(), E[:2, 2].copy()
    A.flags.writeable = b.flags.writeable = False
    return A, b


def _matrix_powers(A: np.ndarray, n: int) -> np.ndarray:
    """``A^0 ... A^(n-1)`` of a small square matrix, shape (n, d, d), by doubling."""
    P = np.empty((n, *A.shape))
    P[0] = np.eye(A.shape[0])
    filled, Ak = 1, A
    while filled < n:
        m = min(filled, n - filled)
        P[filled:filled + m] = P[:m] @ Ak
        filled += m
        Ak = Ak @ Ak
    return P


def _step_response(Ad: np.ndarray, Bd: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``Ad^k`` for ``k = 0..n-1`` (n, 2, 2) and the impulse response ``Ad^m Bd``,
    ``m = 0..n-2`` (n - 1, 2): the free and the forced parts of the unrolled recurrence."""
    P = _matrix_powers(Ad, n)
    return P, P[:-1] @ Bd


def _lower_toeplitz(h: np.ndarray) -> np.ndarray:
    """The lower-triangular Toeplitz matrix with first column ``h``: ``(H f)_k = sum_{j<=k} h_{k-j} f_j``."""
    return toeplitz(h, np.zeros(len(h)))


def _block_kernels(Ad: np.ndarray, Bd: np.ndarray, L: int) -> tuple[np.ndarray, np.ndarray]:
    """``Ad^k`` for ``k = 0..L`` (L + 1, 2, 2) and the lower-triangular Toeplitz
    matrices (2, L, L) of the impulse responses of ``e`` and ``z`` within a block of
    ``L`` steps. Cached (read-only) per ``(Ad, Bd, L)``."""
    key = (Ad.tobytes(), Bd.tobytes(), L)
    hit = _KERNELS.get(key)
    if hit is not None:
        return hit
    P, h = _step_response(Ad, Bd, L + 1)
    H = np.stack([_lower_toeplitz(h[:, 0]), _lower_toeplitz(h[:, 1])])
    P.flags.writeable = H.flags.writeable = False
    if len(_KERNELS) >= 16:
        _KERNELS.clear()
    _KERNELS[key] = (P, H)
    return P, H


def _one_block(Ad: np.ndarray, Bd: np.ndarray, e0: np.ndarray, f: np.ndarray,
               shape: tuple[int, ...], velocity: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`integrate_states` for a short horizon: the whole convolution at once,
    ``[e, z]_k = (Ad^k)[:, 0] e0 + sum_{j<k} (Ad^(k-1-j) Bd) f_j``, in the caller's layout."""
    n = shape[-2]
    P, H = _block_kernels(Ad, Bd, max(n - 1, 1))
    out = []
    for i in range(2 if velocity else 1):
        x = np.empty(shape)
        x[..., 0, :] = e0 if i == 0 else 0.0
        if n > 1:
            x[..., 1:, :] = np.matmul(H[i, :n - 1, :n - 1], f)
            x[..., 1:, :] += P[1:n, i, 0, None] * e0[..., None, :]
        out.append(x)
    return out[0], (out[1] if velocity else None)


@overload
def integrate_states(Ad: np.ndarray, Bd: np.ndarray, e0: np.ndarray, f: np.ndarray,
                     *, velocity: Literal[True] = ...) -> tuple[np.ndarray, np.ndarray]: ...
@overload
def integrate_states(Ad: np.ndarray, Bd: np.ndarray, e0: np.ndarray, f: np.ndarray,
                     *, velocity: bool) -> tuple[np.ndarray, np.ndarray | None]: ...
def integrate_states(Ad: np.ndarray, Bd: np.ndarray, e0: np.ndarray, f: np.ndarray,
                     *, velocity: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """All states of ``[e, z]_{k+1} = Ad [e, z]_k + Bd f_k`` from ``[e0, 0]``, in O(n).

    Parameters
    ----------
    Ad : ndarray of shape (2, 2)
    Bd : ndarray of shape (2,)
        The exact one-step maps of the transformation system (``_exact_step_maps``).
    e0 : ndarray of shape (..., D)
        Initial ``e = y - g``; the initial ``z`` is 0.
    f : ndarray of shape (..., n - 1, D)
        Forcing value held over each step.
    velocity : bool, default True
        Whether to return ``z`` too (``None`` otherwise, which saves its memory).

    Returns
    -------
    e, z : ndarray of shape (..., n, D)
        Sample 0 is the initial state.

    Notes
    -----
    Unrolled, ``[e, z]_k = Ad^k [e, z]_0 + sum_{j<k} Ad^(k-1-j) Bd f_j``: the
    free response plus the forcing convolved with the impulse response
    ``Ad^m Bd``. Up to 256 steps that is one product with the lower-triangular
    Toeplitz matrix of the response. Longer horizons are cut into blocks of
    ``L = 64`` steps: within each block the same product (all blocks in one
    call) plus the free response of the state at the block's start, the
    states at the blocks' starts following from one another by ``Ad^L``.
    Time is O(n L) = O(n), memory O(n + L^2) (the dense convolution needed
    two (n - 1, n - 1) matrices), and the result is the dense convolution's
    to round-off (``tests/test_dmp.py`` checks 1e-12).
    """
    f = np.asarray(f, dtype=float)
    e0 = np.asarray(e0, dtype=float)
    n = f.shape[-2] + 1
    D = np.broadcast_shapes(e0.shape[-1:], f.shape[-1:])[0]
    lead = np.broadcast_shapes(e0.shape[:-1], f.shape[:-2])
    if n - 1 <= _ONE_BLOCK:
        return _one_block(Ad, Bd, e0, f, lead + (n, D), velocity)
    # one column per movement and dimension, time along the rows
    M = int(np.prod(lead, dtype=np.int64)) * D
    F = np.moveaxis(np.broadcast_to(f, lead + (n - 1, D)), -2, 0).reshape(n - 1, M)
    states = [np.empty((n, M)) for _ in range(2 if velocity else 1)]
    s = np.zeros((2, M))                         # [e, z] at the start of a block
    s[0] = np.broadcast_to(e0, lead + (D,)).reshape(-1)
    states[0][0] = s[0]
    if velocity:
        states[1][0] = 0.0
    L = _BLOCK
    P, H = _block_kernels(Ad, Bd, L)
    done = 0
    while done < n - 1:                          # full blocks at once, then the rest
        m = L if n - 1 - done >= L else n - 1 - done
        nb = (n - 1 - done) // m
        Fb = F[done:done + nb * m].reshape(nb, m, M)
        ends = np.empty((nb, 2, M))              # forced part of each block's last state
        for i, x in enumerate(states):
            blk = x[done + 1:done + 1 + nb * m].reshape(nb, m, M)
            np.matmul(H[i, :m, :m], Fb, out=blk)
            ends[:, i] = blk[:, -1]
        if not velocity:
            ends[:, 1] = H[1, m - 1, :m] @ Fb
        starts = np.empty((nb, 2, M))            # state at each block's start
        Am = P[m]
        for j in range(nb):
            starts[j] = s
            s = Am @ s + ends[j]
        for i, x in enumerate(states):
            blk = x[done + 1:done + 1 + nb * m].reshape(nb, m, M)
            blk += P[None, 1:m + 1, i, 0, None] * starts[:, None, 0]
            blk += P[None, 1:m + 1, i, 1, None] * starts[:, None, 1]
        done += nb * m

    def unflatten(x: np.ndarray) -> np.ndarray:
        # a copy only for a batch (one movement's columns are already in place)
        return np.ascontiguousarray(np.moveaxis(x.reshape((n,) + lead + (D,)), 0, -2))

    return unflatten(states[0]), (unflatten(states[1]) if velocity else None)


class DMP(SaveLoadMixin, BaseEstimator):
    """Discrete dynamic movement primitive, one transformation system per dimension.

    Parameters
    ----------
    n_basis : int, default 30
        Number of normalised radial basis functions of the forcing term.
    alpha : float, default 25.0
        Damping gain of the transformation system (``c`` in Li et al.'s eq 10).
    beta : float, optional
        Stiffness ratio; default ``alpha / 4`` (critical damping). The spring
        constant of Li et al.'s eq 10 is ``k = alpha * beta``.
    variant : {"ijspeert", "munzer"}, default "ijspeert"
        Exponential phase gated by itself, or linear phase with sigmoid gating.
    alpha_s : float, default 4.6
        Decay rate of the exponential phase (``variant="ijspeert"``); the phase
        ends at ``exp(-alpha_s)`` (0.01 by default).
    alpha_h : float, default 10.0
        Steepness of the sigmoid gating (``variant="munzer"``).
    scaling : {"diagonal", "similarity", "none"}, default "diagonal"
        How a new start and goal scale the forcing term (see the module notes).
    forcing : {"ls", "gmr"}, default "ls"
        Fit the forcing term by ridge least squares on the basis functions, or
        by Gaussian mixture regression over all demonstrations.
    n_components : int, default 10
        Number of Gaussians when ``forcing="gmr"``.
    regularization : float, default 1e-8
        Ridge penalty of the least-squares forcing term (``forcing="ls"``),
        relative to the mean diagonal of the normal equations.
    random_state : None, int or numpy.random.Generator
        Seed for the GMR's EM initialisation (``forcing="gmr"`` only).
    approximator : estimator from :mod:`lfdtext.approximators`, optional
        If given, the forcing term of each dimension is a fitted copy of it
        (the model passed is not changed), learned from the phase to the
        forcing values divided by the gating (see the module notes); it then
        carries its own settings, so ``n_basis``, ``regularization``, ``n_components``
        and ``random_state`` are not used, and ``forcing`` must stay
        ``"ls"``. ``None`` (default) keeps the built-in forcing terms.

    Attributes
    ----------
    start_, goal_ : ndarray of shape (n_dims,)
        Start and goal of the (mean) demonstration.
    tau_ : float
        Duration of the demonstrations in seconds.
    dt_ : float
        Their mean sampling period.
    n_dims_ : int
    centers_, widths_ : ndarray of shape (n_basis,)
        Basis-function centres and widths in phase units.
    weights_ : ndarray of shape (n_basis, n_dims)
        Forcing-term weights (``forcing="ls"``).
    gmr_ : lfdtext.gmr.GMR
        Phase-to-forcing regression (``forcing="gmr"``).
    approximators_ : list of lfdtext.approximators models
        One fitted copy of ``approximator`` per dimension (phase to
        gating-free forcing value), when ``approximator`` is given.
    n_demos_ : int
    """

    def __init__(
        self,
        n_basis: int = 30,
        *,
        alpha: float = 25.0,
        beta: float | None = None,
        variant: str = "ijspeert",
        alpha_s: float = 4.6,
        alpha_h: float = 10.0,
        scaling: str = "diagonal",
        forcing: str = "ls",
        n_components: int = 10,
        regularization: float = 1e-8,
        random_state: int | np.random.Generator | None = None,
        approximator: MixtureOfLinearModels | None = None,
    ) -> None:
        self.n_basis = n_basis
        self.alpha = alpha
        self.beta = beta
        self.variant = variant
        self.alpha_s = alpha_s
        self.alpha_h = alpha_h
        self.scaling = scaling
        self.forcing = forcing
        self.n_components = n_components
        self.regularization = regularization
        self.random_state = random_state
        self.approximator = approximator

    # ------------------------------------------------------------------ helpers
    def _check_params(self) -> None:
        check_int(self.n_basis, "n_basis", minimum=2)
        check_float(self.alpha, "alpha", minimum=0.0, strict_minimum=True)
        if self.beta is not None:
            check_float(self.beta, "beta", minimum=0.0, strict_minimum=True)
        if self.variant not in _VARIANTS:
            raise ValueError(f"variant must be one of {_VARIANTS}, got {self.variant!r}")
        check_float(self.alpha_s, "alpha_s", minimum=0.0, strict_minimum=True)
        check_float(self.alpha_h, "alpha_h", minimum=0.0, strict_minimum=True)
        if self.scaling not in _SCALINGS:
            raise ValueError(f"scaling must be one of {_SCALINGS}, got {self.scaling!r}")
        if self.forcing not in _FORCINGS:
            raise ValueError(f"forcing must be one of {_FORCINGS}, got {self.forcing!r}")
        check_int(self.n_components, "n_components", minimum=1)
        check_float(self.regularization, "regularization", minimum=0.0)
        if self.approximator is not None:
            from lfdtext.approximators import MixtureOfLinearModels

            if not isinstance(self.approximator, MixtureOfLinearModels):
                raise TypeError("approximator must be a model of lfdtext.approximators (LWR, "
                                f"LWPR, GMRApproximator, RBFN, IRFRLS), got "
                                f"{type(self.approximator).__name__}")
            if self.forcing != "ls":
                raise ValueError(f"forcing={self.forcing!r} and an approximator exclude each "
                                 "other: the approximator is the forcing term")

    @property
    def _beta(self) -> float:
        return self.alpha / 4.0 if self.beta is None else float(self.beta)

    def _times(self, t: Any, tau: Any) -> tuple[np.ndarray, float]:
        """Checked times and duration for :meth:`phase` and :meth:`gating`."""
        self._check_params()
        if tau is None:
            check_is_fitted(self, "tau_")
            tau = self.tau_
        tau = check_float(tau, "tau", minimum=0.0, strict_minimum=True)
        t = check_array(t, "t", ndim=(0, 1, 2, 3), min_rows=0)
        return t, tau

    def phase(self, t: np.ndarray, tau: float | None = None) -> np.ndarray:
        """Phase ``x(t)`` of the canonical system for times ``t`` (seconds).

        Parameters
        ----------
        t : array_like
            Times since the start of the movement (finite).
        tau : float, optional
            Movement duration, > 0 (default: the demonstrations' ``tau_``).

        Raises
        ------
        ValueError
            If ``t`` holds NaN or infinity, ``tau`` is not a finite number
            > 0, or a parameter (``alpha_s``, ...) is invalid.

        Notes
        -----
        Implements Eq. (9) of Li, Yang & Giannetti (2019) (``variant="ijspeert"``,
        solved in closed form); book: chapter
        :doc:`DMPs learned from repeated strokes </notebooks/dmp_strokes>`, eq.
        :math:numref:`eq-dmp-canonical`.
        """
        t, tau = self._times(t, tau)
        if self.variant == "ijspeert":
            return np.exp(-self.alpha_s * t / tau)
        return np.minimum(t / tau, 1.0)

    def gating(self, t: np.ndarray, tau: float | None = None) -> np.ndarray:
        """Gating ``h(t)`` that fades the forcing term out (the phase itself, or a sigmoid).

        Parameters and errors as for :meth:`phase`.

        Notes
        -----
        The factor ``h`` of the transformation system; book: chapter
        :doc:`DMPs learned from repeated strokes </notebooks/dmp_strokes>`, eq.
        :math:numref:`eq-dmp-transform`. The sigmoid is
        among Eqs. (1)-(4) of Munzer, Stulp & Sigaud (2014).
        """
        t, tau = self._times(t, tau)
        if self.variant == "ijspeert":
            return np.exp(-self.alpha_s * t / tau)
        return 1.0 / (1.0 + np.exp(self.alpha_h * (t / tau - 1.0)))

    def basis(self, x: np.ndarray) -> np.ndarray:
        """Normalised radial basis functions at phases ``x``; shape (len(x), n_basis).

        Raises
        ------
        ValueError
            If ``x`` holds NaN or infinity.

        Notes
        -----
        Implements the normalised basis of Eq. (13) of Li, Yang & Giannetti
        (2019); book: chapter
        :doc:`DMPs learned from repeated strokes </notebooks/dmp_strokes>`, eq.
        :math:numref:`eq-dmp-forcing`.
        """
        check_is_fitted(self, "centers_")
        x = check_array(x, "x", ndim=(0, 1, 2), min_rows=0).reshape(-1)
        logits = -self.widths_[None, :] * (x[:, None] - self.centers_[None, :]) ** 2
        logits -= logits.max(axis=1, keepdims=True)
        psi = np.exp(logits)
        return psi / psi.sum(axis=1, keepdims=True)

    def _make_basis(self) -> None:
        n = self.n_basis
        if self.variant == "ijspeert":
            # centres evenly spaced in time, hence geometrically in phase
            centers = np.exp(-self.alpha_s * np.linspace(0.0, 1.0, n))
        else:
            centers = np.linspace(0.0, 1.0, n)
        gaps = np.abs(np.diff(centers))
        gaps = np.append(gaps, gaps[-1])
        self.centers_ = centers
        self.widths_ = 0.5 / gaps**2

    def _scale_matrix(self, d_from: np.ndarray, d_to: np.ndarray) -> np.ndarray:
        if self.scaling == "none":
            return np.eye(d_from.size)
        if self.scaling == "similarity":
            return similarity_matrix(d_from, d_to, tol=1e-9 * self._amplitude)
        small = np.abs(d_from) <= 1e-6 * self._amplitude
        s = np.where(small, 1.0, d_to / np.where(small, 1.0, d_from))
        return np.diag(s)

    @property
    def _amplitude(self) -> float:
        return max(float(self.amplitude_), 1e-300)

    def _forcing_ref(self, t: np.ndarray, tau: float) -> np.ndarray:
        """Forcing term (demonstration frame, gating applied) at times t; (len(t), D).

        Evaluated ``_CHUNK`` samples at a time, so that the basis functions of a
        long movement never exist all at once (memory O(len(t) D))."""
        if t.size <= _CHUNK:
            return self._forcing_chunk(t, tau)
        out = np.empty((t.size, self.n_dims_))
        for a in range(0, t.size, _CHUNK):
            out[a:a + _CHUNK] = self._forcing_chunk(t[a:a + _CHUNK], tau)
        return out

    def _forcing_chunk(self, t: np.ndarray, tau: float) -> np.ndarray:
        x = self.phase(t, tau)
        gate = self.gating(t, tau)[:, None]
        if self.approximator is not None:
            return gate * np.column_stack([m.predict(x) for m in self.approximators_])
        if self.forcing == "ls":
            return gate * (self.basis(x) @ self.weights_)
        return gate * self.gmr_.predict(x[:, None])

    # ---------------------------------------------------------------- fitting
    def fit(self, t: np.ndarray, Y: np.ndarray) -> "DMP":
        """Learn the forcing term from one or several demonstrations.

        Parameters
        ----------
        t : array_like of shape (T,)
            Strictly increasing sample times (seconds), shared by all
            demonstrations.
        Y : array_like of shape (T,), (T, D) or (n_demos, T, D)
            Positions. Several demonstrations must share the time grid (align
            them first, e.g. with :func:`lfdtext.align.dtw_align`); each keeps
            its own start and goal, and is mapped onto the mean start and goal
            with the chosen ``scaling`` before the forcing terms are pooled.

        Returns
        -------
        self

        Notes
        -----
        Solves Eqs. (10)-(11) of Li, Yang & Giannetti (2019) for the forcing
        term along the demonstrations and fits the weights of Eq. (12) to it;
        book: chapter :doc:`DMPs learned from repeated strokes </notebooks/dmp_strokes>`, eqs.
        :math:numref:`eq-dmp-transform` and :math:numref:`eq-dmp-forcing`.
        """
        self._check_params()
        t = check_array(t, "t", ndim=1, min_rows=3)
        check_magnitude(t, "t", remedy="give the times in seconds from the movement's start")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        Y = check_array(Y, "Y", ndim=(1, 2, 3), min_rows=1)
        if Y.ndim == 1:
            Y = Y[None, :, None]
        elif Y.ndim == 2:
            Y = Y[None]
        n_demos, T, D = Y.shape
        if T != t.size:
            raise ValueError(f"Y must have {t.size} samples along its time axis (len(t)), got {T}")
        tt = t - t[0]
        tau = float(tt[-1])
        yd = np.gradient(Y, tt, axis=1, edge_order=2)
        ydd = np.gradient(yd, tt, axis=1, edge_order=2)
        starts, goals = Y[:, 0, :], Y[:, -1, :]
        F = tau**2 * ydd - self.alpha * (self._beta * (goals[:, None, :] - Y) - tau * yd)

        self.n_dims_ = D
        self.n_demos_ = n_demos
        self.tau_ = tau
        self.dt_ = tau / (T - 1)
        self.start_ = starts.mean(axis=0)
        self.goal_ = goals.mean(axis=0)
        self.amplitude_ = float(np.max(np.ptp(Y, axis=1))) if T > 1 else 0.0
        self._make_basis()
        d_ref = self.goal_ - self.start_
        F_ref = np.empty_like(F)
        for k in range(n_demos):
            S = self._scale_matrix(d_ref, goals[k] - starts[k])
            F_ref[k] = np.linalg.lstsq(S, F[k].T, rcond=None)[0].T
        x = self.phase(tt, tau)
        gate = self.gating(tt, tau)
        if self.approximator is not None:
            # Munzer et al.'s Eq. 4 (corrected): targets f = F / h, input the phase
            X_in = np.tile(x, n_demos)
            targets = (F_ref / gate[None, :, None]).reshape(-1, D)
            base = self.approximator
            self.approximators_ = [type(base)(**base.get_params()).fit(X_in, targets[:, k])
                                   for k in range(D)]
            return self
        if self.forcing == "ls":
            Phi = gate[:, None] * self.basis(x)  # (T, n_basis)
            A = n_demos * (Phi.T @ Phi)
            ridge = self.regularization * max(np.trace(A) / A.shape[0], 1e-300)
            A[np.diag_indices_from(A)] += ridge
            b = Phi.T @ F_ref.sum(axis=0)
            self.weights_ = np.linalg.solve(A, b)
        else:
            from lfdtext.gmr import GMR  # models may depend on models, never the reverse

            X_in = np.tile(x, n_demos)[:, None]
            Y_out = (F_ref / gate[None, :, None]).reshape(-1, D)
            self.gmr_ = GMR(self.n_components,
                            random_state=check_random_state(self.random_state)).fit(X_in, Y_out)
        return self

    # ---------------------------------------------------------------- rollout
    def rollout(
        self,
        start: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        duration: float | None = None,
        dt: float | None = None,
        scale: Any = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate the DMP from ``start`` towards ``goal``.

        Parameters
        ----------
        start, goal : array_like of shape (D,) or (B, D), optional
            New start and goal (default: the demonstrated ones). Giving a
            batch of ``B`` starts and/or goals rolls out ``B`` movements at once.
        duration : float, optional
            Movement duration ``tau`` in seconds, finite and > 0 (default
            ``tau_``). The path is unchanged; only its speed changes.
        dt : float, optional
            Output sampling period, finite and > 0 (default ``dt_`` scaled
            with the duration). The last sample is at ``duration`` (rounded
            to the grid). ``duration / dt + 1`` samples, at most
            ``MAX_STEPS`` = 10^8 (1.6 GB of positions in 2-D).
        scale : float, array_like of shape (D,) or (D, D), optional
            Explicit spatial scaling of the forcing term, overriding
            ``scaling`` (e.g. a target's size over the demonstration's size).

        Returns
        -------
        t : ndarray of shape (n,)
        Y : ndarray of shape (n, D), or (B, n, D) for a batch

        Raises
        ------
        ValueError
            If ``start`` or ``goal`` has the wrong length or batch size or is
            not finite, ``duration`` or ``dt`` is not > 0 and finite, ``dt``
            is not smaller than ``duration``, the rollout would have more than
            ``MAX_STEPS`` samples or return more than ``MAX_VALUES`` = 10^9
            values (``B n D``), or ``scale`` has the wrong shape or is not
            finite. All are checked before anything is allocated.
        TypeError
            If ``duration`` or ``dt`` is not a real number, or ``scale`` holds
            strings.

        Notes
        -----
        Time and memory are O(B n D) (see :func:`integrate_states`).
        Integrates Eqs. (10)-(11) of Li, Yang & Giannetti (2019) with the
        phase of Eq. (9); book: chapter
        :doc:`DMPs learned from repeated strokes </notebooks/dmp_strokes>`,
        eqs. :math:numref:`eq-dmp-transform` and :math:numref:`eq-dmp-canonical`; with
        ``scaling="similarity"`` the forcing term is mapped by eq.
        :math:numref:`eq-write-similarity` of chapter
        :doc:`Writing new characters </notebooks/writing_new_characters>`.
        """
        check_is_fitted(self, "tau_")
        starts, goals, batched = self._check_ends(start, goal)
        tau, dt, n, t = self._time_grid(duration, dt, n_movements=starts.shape[0])
        S = self._rollout_scales(scale, starts, goals)                # (B, D, D)
        # exact discretisation of d/dt [e, z] = A [e, z] + [0, f / tau], e = y - g
        Ad, Bd = _exact_step_maps(self.alpha, self._beta, tau, dt)
        f_ref = self._forcing_ref(t[:-1] + 0.5 * dt, tau)  # (n-1, D)
        f = np.einsum("bij,nj->bni", S, f_ref)  # (B, n-1, D)
        del f_ref
        Y, _ = integrate_states(Ad, Bd, starts - goals, f, velocity=False)  # (B, n, D)
        del f
        Y += goals[:, None, :]
        Y[:, 0] = starts
        return t, (Y if batched else Y[0])

    def _check_ends(self, start: Any, goal: Any) -> tuple[np.ndarray, np.ndarray, bool]:
        """Starts and goals of a rollout as (B, D) arrays, and whether a batch was given."""
        D = self.n_dims_
        batched = False
        starts = self.start_ if start is None else check_array(start, "start", ndim=(1, 2))
        goals = self.goal_ if goal is None else check_array(goal, "goal", ndim=(1, 2))
        for name, arr in (("start", starts), ("goal", goals)):
            if arr.shape[-1] != D:
                raise ValueError(f"{name} must have {D} value(s) per movement, got shape {arr.shape}")
            batched |= arr.ndim == 2
        starts = np.atleast_2d(starts)
        goals = np.atleast_2d(goals)
        if starts.shape[0] != goals.shape[0] and 1 not in (starts.shape[0], goals.shape[0]):
            raise ValueError(f"start and goal batch sizes differ: {starts.shape[0]} and {goals.shape[0]}")
        B = max(starts.shape[0], goals.shape[0])
        return np.broadcast_to(starts, (B, D)), np.broadcast_to(goals, (B, D)), batched

    def _rollout_scales(self, scale: Any, starts: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The spatial scaling of each movement, (B, D, D): ``scale`` checked, or ``scaling``'s."""
        B, D = starts.shape
        if scale is None:
            d_ref = self.goal_ - self.start_
            return np.stack([self._scale_matrix(d_ref, goals[b] - starts[b]) for b in range(B)])
        if isinstance(scale, (str, bytes)):
            raise TypeError(f"scale must be a number or an array of numbers, got a string "
                            f"({scale!r})")
        S = check_array(scale, "scale", ndim=(0, 1, 2), min_rows=0)
        if S.ndim == 0:
            S = S * np.eye(D)
        elif S.shape == (D,):
            S = np.diag(S)
        elif S.shape != (D, D):
            raise ValueError(f"scale must be a number, shape ({D},) or ({D}, {D}), got {S.shape}")
        return np.broadcast_to(S, (B, D, D))

    # ---------------------------------------------------------------- parameter vectors
    def _check_approximators(self) -> None:
        check_is_fitted(self, "tau_")
        if self.approximator is None:
            raise ValueError("parameter vectors need a DMP fitted with an approximator "
                             "(DMP(approximator=...)); this one has built-in forcing terms")

    def parameter_vector_size(self, selector: Any) -> int:
        """Length of :meth:`parameter_vector` for ``selector``."""
        self._check_approximators()
        return int(sum(m.parameter_vector_size(selector) for m in self.approximators_))

    def parameter_vector(self, selector: Any) -> np.ndarray:
        """The selected blocks of every dimension's forcing term, as one vector.

        Dimension by dimension, each part as
        :meth:`lfdtext.approximators.MixtureOfLinearModels.parameter_vector`
        lays it out (blocks in the fixed order offsets, slopes, positions,
        shapes, priors).

        Parameters
        ----------
        selector : str or iterable of str
            E.g. ``("offsets", "slopes")`` (Munzer, Stulp & Sigaud 2014, Table 2).

        Returns
        -------
        ndarray of shape (P,)
        """
        self._check_approximators()
        return np.concatenate([m.parameter_vector(selector) for m in self.approximators_])

    def _split_thetas(self, thetas: Any, selector: Any, name: str
                      ) -> tuple[list[np.ndarray], bool]:
        self._check_approximators()
        return split_parameter_vectors(self.approximators_, thetas, selector, name, "dimension")

    def with_parameter_vector(self, theta: Any, selector: Any) -> "DMP":
        """A new DMP whose forcing terms take the selected blocks from ``theta``.

        ``self`` is not changed.

        Parameters
        ----------
        theta : array_like of shape (P,)
        selector : str or iterable of str

        Returns
        -------
        DMP
        """
        import copy

        parts, _ = self._split_thetas(np.asarray(theta), selector, "theta")
        if np.ndim(theta) != 1:
            raise ValueError(f"theta must be 1-D, got shape {np.shape(theta)}")
        new = copy.copy(self)
        new.approximators_ = [m.with_parameter_vector(part[0], selector)
                              for m, part in zip(self.approximators_, parts)]
        return new

    def rollout_batch(self, thetas: Any, selector: Any, start: Any = None, goal: Any = None,
                      duration: float | None = None, dt: float | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Roll out one movement per parameter vector, all at once.

        The forcing terms of all vectors are evaluated by one
        :meth:`~lfdtext.approximators.MixtureOfLinearModels.predict_batch`
        per dimension and integrated together, so the ``S`` samples of a
        policy-search update cost one call. Equivalent to
        ``[self.with_parameter_vector(th, selector).rollout(start, goal,
        duration, dt) for th in thetas]``.

        Parameters
        ----------
        thetas : array_like of shape (S, P), or (P,)
        selector : str or iterable of str
        start, goal : array_like of shape (D,), optional
            One start and goal for all vectors (default: the demonstrated ones).
        duration, dt : float, optional
            As for :meth:`rollout` (at most ``MAX_STEPS`` samples, and
            ``S n D`` at most ``MAX_VALUES``, checked before allocating).

        Returns
        -------
        t : ndarray of shape (n,)
        Y : ndarray of shape (S, n, D), or (n, D) for a single ``(P,)`` theta
        """
        parts, single = self._split_thetas(thetas, selector, "thetas")
        D = self.n_dims_
        starts = self.start_ if start is None else check_array(start, "start", ndim=1)
        goals = self.goal_ if goal is None else check_array(goal, "goal", ndim=1)
        for name, arr in (("start", starts), ("goal", goals)):
            if arr.shape != (D,):
                raise ValueError(f"{name} must have shape ({D},), got {arr.shape}")
        tau, dt, n, t = self._time_grid(duration, dt, n_movements=parts[0].shape[0])
        tm = t[:-1] + 0.5 * dt
        f_ref = np.empty((parts[0].shape[0], n - 1, D))
        for a in range(0, n - 1, _CHUNK):      # chunks keep the basis functions small
            x = self.phase(tm[a:a + _CHUNK], tau)
            gate = self.gating(tm[a:a + _CHUNK], tau)
            for k, (m, part) in enumerate(zip(self.approximators_, parts)):
                f_ref[:, a:a + _CHUNK, k] = m.predict_batch(x, part, selector)[..., 0] * gate
        S = self._scale_matrix(self.goal_ - self.start_, goals - starts)
        f = np.einsum("ij,snj->sni", S, f_ref)                    # (S, n-1, D)
        del f_ref
        Ad, Bd = _exact_step_maps(self.alpha, self._beta, tau, dt)
        Y, _ = integrate_states(Ad, Bd, starts - goals, f, velocity=False)
        Y += goals
        Y[:, 0] = starts
        return t, (Y[0] if single else Y)

    def _time_grid(self, duration: Any, dt: Any, n_movements: int = 1
                   ) -> tuple[float, float, int, np.ndarray]:
        """``(tau, dt, n, t)``: the duration and step (defaults: the demonstration's, the
        step scaled with the duration), the number of samples and their times.

        Refuses, before allocating anything, more than ``MAX_STEPS`` samples or
        more than ``MAX_VALUES`` values for ``n_movements`` movements."""
        tau = self.tau_ if duration is None else check_float(
            duration, "duration", minimum=0.0, strict_minimum=True)
        dt = self.dt_ * tau / self.tau_ if dt is None else check_float(
            dt, "dt", minimum=0.0, strict_minimum=True)
        steps = tau / dt                       # finite / positive: may overflow to inf
        if not steps + 1.0 <= MAX_STEPS:
            raise ValueError(f"duration / dt = {tau:g} / {dt:g} gives {steps + 1.0:.4g} samples; "
                             f"a rollout may have at most MAX_STEPS = {MAX_STEPS:.0e} samples "
                             "(increase dt or shorten duration)")
        n = int(round(steps)) + 1
        if n < 2:
            raise ValueError(f"dt={dt:g} must be smaller than duration={tau:g}")
        if n_movements * n * self.n_dims_ > MAX_VALUES:
            raise ValueError(f"{n_movements} movement(s) of {n} samples (duration / dt = "
                             f"{tau:g} / {dt:g}) in {self.n_dims_} dimension(s) are "
                             f"{n_movements * n * self.n_dims_:.4g} values; a rollout call may "
                             f"return at most MAX_VALUES = {MAX_VALUES:.0e} (roll out fewer "
                             "movements at a time, or increase dt)")
        return tau, dt, n, np.arange(n) * dt

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "tau_"

    def _state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        params = self.get_params()
        base = params.pop("approximator")
        arrays = {"start": self.start_, "goal": self.goal_, "tau": np.array(self.tau_),
                  "dt": np.array(self.dt_), "amplitude": np.array(self.amplitude_),
                  "n_demos": np.array(self.n_demos_)}
        meta: dict[str, Any] = {"params": json_safe_params(params), "approximator": None}
        if base is not None:
            meta["approximator"] = {"kind": type(base).__name__,
                                    "params": json_safe_params(base.get_params()), "fitted": []}
            for k, m in enumerate(self.approximators_):
                a, sub = m._state()
                arrays.update({f"approx{k}.{name}": v for name, v in a.items()})
                meta["approximator"]["fitted"].append(sub)
        elif self.forcing == "ls":
            arrays["weights"] = self.weights_
        else:
            a, meta["gmr"] = self.gmr_._state()
            arrays.update({f"gmr_{name}": v for name, v in a.items()})
        return arrays, meta

    @classmethod
    def _from_state(cls, state: Any) -> "DMP":
        """Rebuild from saved arrays: valid parameters, finite start and goal of one
        dimension count, positive duration and step, and forcing terms (weights
        (n_basis, D), a GMR from the phase to D outputs, or D approximators of one
        input and one output) that agree with them."""
        meta = state.params
        params = dict(meta.get("params") or {})
        spec = meta.get("approximator")
        kinds = _approximator_kinds()
        if spec is not None:
            if not isinstance(spec, dict) or spec.get("kind") not in kinds:
                raise ValueError(f"the approximator must be one of {sorted(kinds)}, got {spec!r}")
            params["approximator"] = state.build(kinds[spec["kind"]], spec.get("params"))
        model = state.build(cls, params)
        model._check_params()
        start = state.array("start", ndim=1)
        D = start.size
        if D == 0:
            raise ValueError("start must have at least one dimension")
        model.start_, model.goal_ = start, state.array("goal", (D,))
        model.tau_ = state.scalar("tau")
        model.dt_ = state.scalar("dt")
        if model.tau_ <= 0.0 or not 0.0 < model.dt_ <= model.tau_:
            raise ValueError(f"tau and dt must satisfy 0 < dt <= tau, got {model.tau_}, "
                             f"{model.dt_}")
        model.amplitude_ = state.scalar("amplitude", minimum=0.0)
        model.n_demos_ = state.scalar("n_demos", int, minimum=1)
        model.n_dims_ = D
        model._make_basis()
        if spec is not None:
            fitted = spec.get("fitted")
            if not isinstance(fitted, list) or len(fitted) != D:
                raise ValueError(f"the approximator header must list {D} fitted models")
            model.approximators_ = [kinds[spec["kind"]]._from_state(state.sub(f"approx{k}.", s))
                                    for k, s in enumerate(fitted)]
            if any(m.n_features_in_ != 1 or m.n_outputs_ != 1 for m in model.approximators_):
                raise ValueError("every saved approximator must map the phase to one value")
        elif model.forcing == "ls":
            model.weights_ = state.array("weights", (model.n_basis, D))
        else:
            from lfdtext.gmr import GMR  # models may depend on models, never the reverse

            model.gmr_ = GMR._from_state(state.sub("gmr_", meta.get("gmr")))
            if model.gmr_.n_features_in_ != 1 or model.gmr_.n_outputs_ != D:
                raise ValueError(f"the saved GMR must map the phase to {D} outputs")
        return model


def _approximator_kinds() -> dict[str, type[MixtureOfLinearModels]]:
    """The approximator classes a saved DMP's forcing terms may be, by name."""
    from lfdtext.approximators import PerOutput

    return PerOutput._kinds()
