"""Density matrices and the Born rule: quantum responsibilities of a mixture.

For a point ``x`` with log-weighted component densities
``d_k = log pi_k + log N(x | mu_k, Sigma_k)``, Chatzis, Korkinof and Demiris
(2012) build the symmetric ``K x K`` matrix

.. math::

    A(x) = -H(x) = \\operatorname{diag}(d - \\gamma) + \\gamma\\,\\mathbf 1\\mathbf 1^T

(their Eqs. (21) and (32)) and the density matrix ``rho(x) = exp(A) / tr exp(A)``.
Its diagonal, the probability of each component by the Born rule, are the
*quantum responsibilities* (Eqs. (27) and (33))

.. math::

    \\psi_k(x) = \\frac{[\\exp A(x)]_{kk}}{\\operatorname{tr} \\exp A(x)},

which reduce to the classical posterior at ``gamma = 0``. Raw densities are
never exponentiated: rows are shifted by their maximum
(``exp(A - c I) = e^{-c} exp(A)``). The solvers are private
(``lfdtext.quantum._solvers``); this module checks the inputs.

References
----------
Chatzis, S. P., Korkinof, D. and Demiris, Y. (2012). A quantum-statistical
approach toward robot learning by demonstration. *IEEE Transactions on
Robotics* 28(6), 1371-1381.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from lfdtext.quantum._solvers import METHODS, _eigh_parts, solve
from lfdtext.validation import check_array, check_float

__all__ = ["responsibilities", "log_trace_exp", "density_matrices"]


# ---------------------------------------------------------------- input checks
def _check_inputs(log_weighted_densities: Any, gamma: Any) -> tuple[np.ndarray, float, bool]:
    d = check_array(log_weighted_densities, "log_weighted_densities", ndim=(1, 2))
    one_d = d.ndim == 1
    if one_d:
        d = d[None, :]
    if d.shape[1] < 1:
        raise ValueError("log_weighted_densities must have at least one column (component)")
    g = check_float(gamma, "gamma")
    return d, g, one_d


def _check_method(method: Any) -> str:
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method must be one of {list(METHODS)}, got {method!r}")
    return method


# ---------------------------------------------------------------- public functions
def responsibilities(log_weighted_densities: Any, gamma: float, *,
                     method: str = "auto") -> np.ndarray:
    """Quantum responsibilities: the diagonal of ``exp(A) / tr exp(A)``.

    For every row ``d`` (``d_k = log pi_k + log N_k(x)``) the matrix ``A`` has
    ``A_kk = d_k`` and ``A_kl = gamma``: implements Eqs. (21), (27) and (33)
    of Chatzis et al.
    (2012). At ``gamma = 0`` this is the classical posterior (a softmax of
    ``d``).

    The returned values are the Born probabilities of the basis states (Eq.
    (12) of Chatzis et al. (2012); book: chapter
    :doc:`Density matrices and the Born rule </notebooks/density_matrices>`, eq.
    :math:numref:`eq-born`); book:
    chapter :doc:`From GMR to QGMR </notebooks/qgmr>`, eqs. :math:numref:`eq-q-resp` and
    :math:numref:`eq-q-resp-eig`, computed from the
    roots of eq. :math:numref:`eq-q-secular` (``method="secular"``) or by ``eigh``.

    Parameters
    ----------
    log_weighted_densities : array_like of shape (N, K) or (K,)
        Log-weighted component densities; any spread is fine (rows are
        shifted by their maximum, raw densities are never exponentiated).
    gamma : float
        Off-diagonal coupling. ``gamma < 0`` is computed by the ``eigh`` path.
    method : {"auto", "secular", "eigh"}, default "auto"
        ``"secular"``: roots of the secular equation of the diagonal-plus-
        rank-one matrix, ``O(K m)`` per point (with numba installed, a
        compiled solver that takes rows with many eigenvalues of weight from
        a rational approximation of ``exp`` through the closed-form
        resolvent instead, ``O(K)`` per point; absolute accuracy ~1e-13); ``"eigh"``: batched dense
        eigen-decomposition (reference); ``"auto"``: ``"secular"``, except
        ``"eigh"`` for at most 8 rows without numba (where the numpy path's
        call overhead dominates).

    Returns
    -------
    ndarray of shape (N, K) (or (K,) for 1-D input)
        Non-negative rows summing to one.
    """
    d, g, one_d = _check_inputs(log_weighted_densities, gamma)
    resp, _ = solve(d, g, _check_method(method))
    return resp[0] if one_d else resp


def log_trace_exp(log_weighted_densities: Any, gamma: float, *,
                  method: str = "auto") -> np.ndarray:
    """``log tr exp(A)`` for every row (the numerator of Eqs. (23) and (31)
    of Chatzis et al., 2012).

    At ``gamma = 0`` this is ``logsumexp(d)``, the GMM log-likelihood; book:
    chapter :doc:`From GMR to QGMR </notebooks/qgmr>`, the numerator of eqs.
    :math:numref:`eq-q-trace-likelihood` and
    :math:numref:`eq-q-approx`.
    Parameters as in :func:`responsibilities`; returns shape (N,) (or a float
    array of shape () for 1-D input).
    """
    d, g, one_d = _check_inputs(log_weighted_densities, gamma)
    _, lt = solve(d, g, _check_method(method))
    return lt[0] if one_d else lt


def density_matrices(log_weighted_densities: Any, gamma: float) -> np.ndarray:
    """The full density matrices ``exp(A) / tr exp(A)``; shape (N, K, K).

    Computed by a batched eigen-decomposition of the row-shifted ``A``
    (``O(K^3)`` per point; for illustrations and tests). Every matrix is
    symmetric positive semidefinite with trace one.

    Implements the normalised exponential of Eq. (18) of Chatzis et al.
    (2012); book: chapter
    :doc:`Density matrices and the Born rule </notebooks/density_matrices>`, eq.
    :math:numref:`eq-dm-exp`.
    """
    d, g, one_d = _check_inputs(log_weighted_densities, gamma)
    s = d - d.max(axis=1, keepdims=True)
    _, V, w = _eigh_parts(s, g)
    rho = np.einsum("nkj,nj,nlj->nkl", V, w, V) / w.sum(axis=1)[:, None, None]
    rho = 0.5 * (rho + np.swapaxes(rho, 1, 2))
    return rho[0] if one_d else rho
