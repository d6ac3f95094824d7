"""DS-GMR: a spring-damper that follows an attractor path learned by GMR.

The controlled point ``x`` is pulled by a virtual spring towards a moving
attractor ``mu(t)`` and slowed by a damper (Calinon et al., 2012, panel "DS-GMR model"),

.. math::

    m\\,\\ddot x = K_P(t)\\,(\\mu(t) - x) - K_V(t)\\,\\dot x + f_{ext}(t). \\tag{1}

From demonstrations, the attractor point that would have produced each
recorded movement under fixed gains ``k_P``, ``k_V`` (the boat pulling a
water-skier along the recorded path) is

.. math::

    y(t) = x(t) + \\frac{m\\,\\ddot x(t) + k_V\\,\\dot x(t)}{k_P}, \\tag{2}

(:func:`virtual_attractor`). A GMR (or TP-GMR for new frames) on ``[t, y]``
gives the attractor path ``mu(t)`` with its covariance ``Sigma(t)``
(:func:`attractor_path`); where the demonstrations agree the spring is
stiff, where they vary it is soft: ``K_P(t)`` has the eigenvectors of
``Sigma(t)`` and eigenvalues that grow with the precision ``1/sigma_i(t)``,
mapped affinely from the range they take along the whole path into
``[k_min, k_max]``, and ``K_V = 2 sqrt(K_P)`` (critical damping for unit
mass), both full matrices (:func:`stiffness_profile`, Eq. (3)).
:func:`simulate` integrates (1) exactly for gains, attractor and force held
constant over each step (matrix exponential), so a push can be applied
mid-movement.

Beside the spring-damper, :func:`lqr_track` follows the same attractor path
with a minimal-intervention controller: a finite-horizon linear-quadratic
regulator of the point mass whose tracking cost at step ``t`` is weighed by
the precision ``Sigma(t)^{-1}``, so it corrects firmly where the
demonstrations agree and hardly at all along directions where they vary
(Eq. (4)).

References
----------
Calinon, S., Li, Z., Alizadeh, T., Tsagarakis, N. G. and Caldwell, D. G.
(2012). Statistical dynamical systems for skills acquisition in humanoids.
*IEEE-RAS International Conference on Humanoid Robots* (poster).

The equation numbers (1)-(4) are this module's own; the poster numbers none.
Book: chapter :doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`, eqs.
:math:numref:`eq-ds-spring`,
:math:numref:`eq-ds-attractor`, :math:numref:`eq-ds-stiffness` and :math:numref:`eq-ds-lqr`.
"""
from __future__ import annotations

import inspect
from typing import Any

import numpy as np
from scipy.linalg import expm

from lfdtext.gaussian import Gaussian
from lfdtext.validation import check_array, check_float

__all__ = ["virtual_attractor", "attractor_path", "stiffness_profile", "simulate",
           "lqr_gains", "lqr_track"]


def virtual_attractor(x: Any, dt: float, k_p: Any, k_v: Any, mass: float = 1.0
                      ) -> np.ndarray:
    """Attractor points that reproduce a recorded path ``x`` under given gains, Eq. (2).

    With gains that vary along the path (matrices ``K_P(t)``, ``K_V(t)``,
    e.g. from :func:`stiffness_profile`) the attractor is
    ``y = x + K_P^{-1}(m x'' + K_V x')``, solved per step (no inverse).

    Parameters
    ----------
    x : array_like of shape (T, D)
        One demonstration, sampled every ``dt``.
    dt : float
    k_p, k_v : float, or array_like of shape (T, D, D)
        Stiffness and damping used for learning (e.g. ``k_p = 100``,
        ``k_v = 2 sqrt(k_p)``), or one matrix per step (``K_P`` symmetric
        positive definite).
    mass : float, default 1.0

    Returns
    -------
    ndarray of shape (T, D)
        Velocities and accelerations by second-order central differences
        (:func:`numpy.gradient`).

    Notes
    -----
    Implements Eq. (2) of :mod:`lfdtext.dsgmr`; book: chapter
    :doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`, eq.
    :math:numref:`eq-ds-attractor`.
    """
    x = check_array(x, "x", ndim=2, min_rows=3)
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    mass = check_float(mass, "mass", minimum=0.0, strict_minimum=True)
    n, d = x.shape
    v = np.gradient(x, dt, axis=0, edge_order=2)
    a = np.gradient(v, dt, axis=0, edge_order=2)
    if np.ndim(k_p) == 0 and np.ndim(k_v) == 0:
        k_p = check_float(k_p, "k_p", minimum=0.0, strict_minimum=True)
        k_v = check_float(k_v, "k_v", minimum=0.0)
        return x + (mass * a + k_v * v) / k_p
    Kp = check_array(k_p, "k_p", ndim=3)
    Kv = check_array(k_v, "k_v", ndim=3)
    for name, G in (("k_p", Kp), ("k_v", Kv)):
        if G.shape != (n, d, d):
            raise ValueError(f"{name} must be a float or have shape ({n}, {d}, {d}), "
                             f"got {G.shape}")
    rhs = mass * a + np.einsum("tij,tj->ti", Kv, v)
    try:
        np.linalg.cholesky(0.5 * (Kp + np.swapaxes(Kp, 1, 2)))
    except np.linalg.LinAlgError:
        raise ValueError("k_p must hold symmetric positive definite matrices") from None
    return x + np.linalg.solve(Kp, rhs[..., None])[..., 0]


def _takes_frames(model: Any) -> bool:
    """Whether ``model.predict`` takes new frames ``(x, A, b)`` (a TPGMR) or not (a GMR)."""
    predict = getattr(model, "predict", None)
    if not callable(predict):
        raise TypeError(f"model must be a fitted GMR or TPGMR, got {type(model).__name__}")
    try:
        params = inspect.signature(predict).parameters
    except (TypeError, ValueError):
        return False
    return "A" in params and "b" in params


def attractor_path(model: Any, t: Any, A: Any = None, b: Any = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Attractor means ``mu(t)`` and covariances ``Sigma(t)`` from a time-driven regressor.

    Parameters
    ----------
    model : lfdtext.gmr.GMR or lfdtext.tpgmm.TPGMR
        Fitted with time as its only input.
    t : array_like of shape (T,)
    A, b : array_like, optional
        New frames, for a :class:`~lfdtext.tpgmm.TPGMR` (required then).

    Returns
    -------
    mean : ndarray of shape (T, D)
    cov : ndarray of shape (T, D, D)

    Notes
    -----
    The GMR moments of the attractor (Eqs. (4)-(8) of Chatzis et al. (2012)
    through :class:`lfdtext.gmr.GMR`); book: chapter
    :doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`, eq. :math:numref:`eq-ds-path`.
    """
    tv = check_array(t, "t", ndim=1)[:, None]
    framed = _takes_frames(model)
    if (A is None) != (b is None):
        raise ValueError("A and b must be given together (both or neither)")
    if framed and A is None:
        raise ValueError(f"model is a {type(model).__name__}, whose prediction needs the new "
                         "frames: give A and b")
    if not framed and A is not None:
        raise ValueError(f"A and b are only for a task-parameterised model (TPGMR); model is "
                         f"a {type(model).__name__}, whose prediction takes no frames")
    if framed:
        mean, cov = model.predict(tv, A, b, return_cov=True)
    else:
        mean, cov = model.predict(tv, return_cov=True)
    mean = np.asarray(mean)
    return (mean[:, None] if mean.ndim == 1 else mean), cov


def stiffness_profile(cov: Any, k_min: float, k_max: float, scaling: str = "linear"
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and damping matrices from the attractor's covariances, Eq. (3).

    With ``Sigma(t) = V diag(sigma_i) V^T`` (:func:`numpy.linalg.eigh`, no
    inverse), the precision eigenvalues ``lambda_i = 1/sigma_i`` are mapped
    affinely from their range over all ``t`` and ``i``,
    ``[lambda_lo, lambda_hi]``, to ``[k_min, k_max]``:

    .. math::

        k_i(t) = k_{min} + (k_{max} - k_{min})
                 \\frac{\\lambda_i(t) - \\lambda_{lo}}{\\lambda_{hi} - \\lambda_{lo}},\\quad
        K_P = V\\,\\mathrm{diag}(k_i)\\,V^\\top,\\quad
        K_V = V\\,\\mathrm{diag}(2\\sqrt{k_i})\\,V^\\top .            \\tag{3}

    With ``scaling="log"`` the map is affine in ``log lambda`` and
    ``log k`` instead (``k = k_min (k_max / k_min)^u`` with ``u`` the
    position of ``log lambda`` in its range), which keeps the contrast along
    the path when the variance spans orders of magnitude (a linear map then
    leaves all but the stiffest instants near ``k_min``). If every
    eigenvalue is the same, ``K_P = k_max I``.

    Parameters
    ----------
    cov : array_like of shape (T, D, D)
        Symmetric positive definite.
    k_min, k_max : float
        ``0 < k_min <= k_max``.
    scaling : {"linear", "log"}, default "linear"

    Returns
    -------
    K_P, K_V : ndarray of shape (T, D, D)
        Symmetric positive definite; ``K_V @ K_V = 4 K_P``.

    Notes
    -----
    Implements Eq. (3) of :mod:`lfdtext.dsgmr`; book: chapter
    :doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`, eq.
    :math:numref:`eq-ds-stiffness`.
    """
    S = check_array(cov, "cov", ndim=3)
    if S.shape[1] != S.shape[2]:
        raise ValueError(f"cov must have shape (T, D, D), got {S.shape}")
    k_min = check_float(k_min, "k_min", minimum=0.0, strict_minimum=True)
    k_max = check_float(k_max, "k_max", minimum=k_min)
    sig, V = np.linalg.eigh(0.5 * (S + np.swapaxes(S, 1, 2)))
    if np.any(sig <= 0.0):
        raise ValueError("cov must be positive definite (an eigenvalue is <= 0)")
    if scaling not in ("linear", "log"):
        raise ValueError(f"scaling must be 'linear' or 'log', got {scaling!r}")
    lam = 1.0 / sig
    lo, hi = lam.min(), lam.max()
    if hi - lo <= 1e-12 * hi:
        k = np.full_like(lam, k_max)
    elif scaling == "linear":
        k = k_min + (k_max - k_min) * (lam - lo) / (hi - lo)
    else:
        u = np.log(lam / lo) / np.log(hi / lo)
        k = k_min * (k_max / k_min) ** u
    K_P = np.einsum("tij,tj,tkj->tik", V, k, V)
    K_V = np.einsum("tij,tj,tkj->tik", V, 2.0 * np.sqrt(k), V)
    return 0.5 * (K_P + np.swapaxes(K_P, 1, 2)), 0.5 * (K_V + np.swapaxes(K_V, 1, 2))


def simulate(target: Any, K_P: Any, K_V: Any, dt: float, x0: Any = None, v0: Any = None,
             force: Any = None, mass: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the spring-damper (1) along an attractor path.

    Over step ``n`` (from ``t_n`` to ``t_n + dt``) the attractor, gains and
    external force are held at their values of step ``n`` and the linear
    system is solved exactly (matrix exponential of the augmented system).

    Parameters
    ----------
    target : array_like of shape (T, D)
        Attractor ``mu(t_n)``.
    K_P, K_V : array_like of shape (T, D, D) or (D, D)
        Stiffness and damping (a single matrix is used at every step).
    dt : float
    x0, v0 : array_like of shape (D,), optional
        Initial state; default ``target[0]`` and zero.
    force : array_like of shape (T, D), optional
        External force (e.g. a push: nonzero over a few steps).
    mass : float, default 1.0

    Returns
    -------
    x, v : ndarray of shape (T, D)
        States at ``t_0 ... t_{T-1}`` (``x[0] = x0``).

    Notes
    -----
    Implements Eq. (1) of :mod:`lfdtext.dsgmr`; book: chapter
    :doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`, eq. :math:numref:`eq-ds-spring`.
    """
    mu = check_array(target, "target", ndim=2)
    n, d = mu.shape
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    mass = check_float(mass, "mass", minimum=0.0, strict_minimum=True)

    def gains(value: Any, name: str) -> np.ndarray:
        G = check_array(value, name, ndim=(2, 3))
        if G.shape[-2:] == (d, d) and G.ndim == 2:
            G = np.broadcast_to(G, (n, d, d))
        if G.shape != (n, d, d):
            raise ValueError(f"{name} must have shape ({d}, {d}) or ({n}, {d}, {d}), got {G.shape}")
        return G

    Kp, Kv = gains(K_P, "K_P"), gains(K_V, "K_V")
    f = np.zeros((n, d)) if force is None else check_array(force, "force", ndim=2)
    if f.shape != (n, d):
        raise ValueError(f"force must have shape ({n}, {d}), got {f.shape}")
    x = np.empty((n, d))
    v = np.empty((n, d))
    for name, value, default in (("x0", x0, mu[0]), ("v0", v0, np.zeros(d))):
        arr = default if value is None else check_array(value, name, ndim=1)
        if arr.shape != (d,):
            raise ValueError(f"{name} must have shape ({d},), got {arr.shape}")
        (x if name == "x0" else v)[0] = arr
    # Over one step, z = (x, v) follows z' = F z + G u with u = K_P mu + f held
    # constant: z_{j+1} = Phi z_j + Gamma u_j, with Phi and Gamma read off the
    # exponential of the block matrix [[F, G], [0, 0]] dt.
    M = np.zeros((3 * d, 3 * d))
    M[:d, d:2 * d] = np.eye(d)
    M[d:2 * d, 2 * d:] = np.eye(d) / mass
    u = np.einsum("tij,tj->ti", Kp, mu) + f
    constant = bool(np.all(Kp == Kp[0]) and np.all(Kv == Kv[0]))
    E = None
    for j in range(n - 1):
        if E is None or not constant:
            M[d:2 * d, :d] = -Kp[j] / mass
            M[d:2 * d, d:2 * d] = -Kv[j] / mass
            E = expm(M * dt)
        z = E[:2 * d, :2 * d] @ np.concatenate([x[j], v[j]]) + E[:2 * d, 2 * d:] @ u[j]
        x[j + 1], v[j + 1] = z[:d], z[d:]
    return x, v


def _double_integrator(d: int, dt: float, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of ``m x'' = u`` for a zero-order-hold ``u``: state (x, v)."""
    I = np.eye(d)
    A = np.block([[I, dt * I], [np.zeros((d, d)), I]])
    B = np.vstack([0.5 * dt * dt * I, dt * I]) / mass
    return A, B


def lqr_gains(target: Any, cov: Any, dt: float, control_cost: float = 1e-2,
              mass: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    r"""Feedback and feedforward of the minimal-intervention tracker, Eq. (4).

    The point mass ``z_{t+1} = A z_t + B u_t`` (state ``z = (x, v)``, the
    exact discretisation of ``m x'' = u`` with ``u`` held over each step)
    minimises

    .. math::

        \sum_{t=0}^{T-1} (x_t - \mu_t)^\top \Sigma_t^{-1} (x_t - \mu_t)
        + r\, u_t^\top u_t                                        \tag{4}

    (velocities free). Backward Riccati recursion of the cost-to-go
    ``z^T P_t z - 2 p_t^T z``: with ``Q_t = blockdiag(Sigma_t^{-1}, 0)``,
    ``P_{T-1} = Q_{T-1}``, ``p_{T-1} = Q_{T-1} (mu_{T-1}, 0)``, and for
    ``t < T - 1``

    .. math::

        K_t = (rI + B^\top P_{t+1} B)^{-1} B^\top P_{t+1} A,\quad
        k_t = (rI + B^\top P_{t+1} B)^{-1} B^\top p_{t+1},

        P_t = Q_t + A^\top P_{t+1} (A - B K_t),\quad
        p_t = Q_t (\mu_t, 0) + (A - B K_t)^\top p_{t+1},

    and the control is ``u_t = -K_t z_t + k_t``.

    Parameters
    ----------
    target : array_like of shape (T, D)
    cov : array_like of shape (T, D, D)
        Attractor covariances (their inverses weigh the tracking error,
        through ``lfdtext.gaussian.Gaussian.precision``).
    dt : float
    control_cost : float, default 1e-2
        ``r`` (> 0).
    mass : float, default 1.0

    Returns
    -------
    K : ndarray of shape (T - 1, D, 2 D)
    k : ndarray of shape (T - 1, D)

    Notes
    -----
    Implements Eq. (4) of :mod:`lfdtext.dsgmr`; book: chapter
    :doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`, eq. :math:numref:`eq-ds-lqr`.
    """
    mu = check_array(target, "target", ndim=2, min_rows=2)
    n, d = mu.shape
    S = check_array(cov, "cov", ndim=3)
    if S.shape != (n, d, d):
        raise ValueError(f"cov must have shape ({n}, {d}, {d}), got {S.shape}")
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    r = check_float(control_cost, "control_cost", minimum=0.0, strict_minimum=True)
    mass = check_float(mass, "mass", minimum=0.0, strict_minimum=True)
    lam = Gaussian(mu, S).precision
    A, B = _double_integrator(d, dt, mass)
    Q = np.zeros((n, 2 * d, 2 * d))
    Q[:, :d, :d] = lam
    q = np.zeros((n, 2 * d))
    q[:, :d] = np.einsum("tij,tj->ti", lam, mu)
    K = np.empty((n - 1, d, 2 * d))
    k = np.empty((n - 1, d))
    P, p = Q[-1], q[-1]
    for t in range(n - 2, -1, -1):
        H = r * np.eye(d) + B.T @ P @ B
        K[t] = np.linalg.solve(H, B.T @ P @ A)
        k[t] = np.linalg.solve(H, B.T @ p)
        closed = A - B @ K[t]
        P = Q[t] + A.T @ P @ closed
        P = 0.5 * (P + P.T)
        p = q[t] + closed.T @ p
    return K, k


def lqr_track(target: Any, cov: Any, dt: float, control_cost: float = 1e-2, x0: Any = None,
              v0: Any = None, force: Any = None, mass: float = 1.0
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reproduce with the minimal-intervention tracker of :func:`lqr_gains`.

    The external ``force`` (T, D) acts like the control (held over each
    step); the controller sees the perturbed state at the next step.

    Returns
    -------
    x, v : ndarray of shape (T, D)
    u : ndarray of shape (T - 1, D)
        The controls (forces).

    Notes
    -----
    The controller of Eq. (4) of :mod:`lfdtext.dsgmr`; book: chapter
    :doc:`Dynamical systems from GMR: DS-GMR </notebooks/dsgmr>`, eq. :math:numref:`eq-ds-lqr`.
    """
    K, k = lqr_gains(target, cov, dt, control_cost, mass)
    mu = np.asarray(target, dtype=np.float64)
    n, d = mu.shape
    f = np.zeros((n, d)) if force is None else check_array(force, "force", ndim=2)
    if f.shape != (n, d):
        raise ValueError(f"force must have shape ({n}, {d}), got {f.shape}")
    A, B = _double_integrator(d, dt, mass)
    z = np.empty((n, 2 * d))
    for name, value, default, sl in (("x0", x0, mu[0], slice(0, d)),
                                     ("v0", v0, np.zeros(d), slice(d, 2 * d))):
        arr = default if value is None else check_array(value, name, ndim=1)
        if arr.shape != (d,):
            raise ValueError(f"{name} must have shape ({d},), got {arr.shape}")
        z[0, sl] = arr
    u = np.empty((n - 1, d))
    for t in range(n - 1):
        u[t] = k[t] - K[t] @ z[t]
        z[t + 1] = A @ z[t] + B @ (u[t] + f[t])
    return z[:, :d], z[:, d:], u
