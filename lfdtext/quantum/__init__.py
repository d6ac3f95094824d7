"""Quantum-statistical Gaussian mixtures and regression (QGMM, QGMR).

Chatzis, Korkinof and Demiris (2012) replace the diagonal density matrix hidden
in a Gaussian mixture by a non-diagonal one. For a point ``x`` with
log-weighted component densities ``d_k = log pi_k + log N(x | mu_k, Sigma_k)``
they build the symmetric ``K x K`` matrix

.. math::

    A(x) = -H(x) = \\begin{bmatrix} d_1 & \\gamma & \\cdots \\\\
        \\gamma & d_2 & \\cdots \\\\ \\vdots & & \\ddots \\end{bmatrix}
        = \\operatorname{diag}(d - \\gamma) + \\gamma\\,\\mathbf 1\\mathbf 1^T

(eqs. 21 and 32) and use the density matrix ``rho(x) = exp(A) / tr exp(A)``.
Its diagonal are the *quantum responsibilities* (eqs. 27 and 33)

.. math::

    \\psi_k(x) = \\frac{[\\exp A(x)]_{kk}}{\\operatorname{tr} \\exp A(x)},

which reduce to the classical posterior ``pi_k N_k / sum_j pi_j N_j`` at
``gamma = 0``.

Computing them
--------------
:func:`responsibilities` never exponentiates raw densities: it shifts every
row by its maximum (``exp(A - c I) = e^{-c} exp(A)``) and works with the
eigen-decomposition of the shifted matrix. Because ``A`` is a diagonal matrix
plus the rank-one matrix ``gamma 1 1^T``, its eigenvalues are the roots of the
secular equation

.. math::

    1 + \\gamma \\sum_k \\frac{1}{(d_k - \\gamma) - \\lambda} = 0,

one in each gap between consecutive poles ``d_k - gamma`` and one above the
largest, and the eigenvector of ``lambda`` has components proportional to
``1 / (d_k - gamma - lambda)``. Each root is found relative to its nearest
pole (so that it keeps full relative accuracy however close the poles are) by
a bracketed rational-interpolation iteration, in ``O(K)`` work per root and
step. Eigenvalues that lie more than ~37 nats below the largest one carry a
weight below ``1e-16`` and are skipped, so the cost per point is ``O(K m)``
with ``m`` the number of components within that distance (at most ``O(K^2)``).
All rows and roots are iterated at once, in blocks of rows, and every root
is verified at the end by an exact evaluation of the secular function (one
Newton correction that must be negligible); the rare rows that fail are
recomputed by a slower, step-by-step safeguarded solver. When numba is
installed the same roots are found by a compiled loop over rows (one row at
a time: no per-call overhead, so :meth:`QGMR.predict_one` uses it too), and
rows where many eigenvalues carry weight (overlapping components) take the
diagonal of ``exp(A)`` from a rational approximation of ``exp`` (7 pairs
of complex poles) applied through the resolvent instead, whose diagonal is
closed-form for a diagonal-plus-rank-one matrix (Sherman-Morrison), in
``O(K)`` work per pole. A batched
:func:`numpy.linalg.eigh` path (``method="eigh"``) is the reference and is
also used for ``gamma < 0``; without numba it also serves at most 8 rows and
:meth:`QGMR.predict_one` asks LAPACK (``dsyevr``) for the few eigenpairs that
carry weight. numba comes with the extra ``fast`` (``pip install
"lfdtext[fast]"``). On the letter G (8 components, 2,600 points, one BLAS
thread) a fit took 0.08 s with it and 0.46 s without, predicting 10^4 points
13 ms against 134-147 ms and one point 0.12-0.15 ms against 0.22-0.26 ms;
loading the compiled kernel from numba's cache costs about 1.4 s once per
process (compiling it, the first time, about 10 s).

Models
------
:class:`QGMM`
    a Gaussian mixture fitted with the estimators (24)-(26), which are EM's
    M-step with the quantum responsibilities (27) in place of the classical
    posterior; convergence is monitored on the approximate log-likelihood (23).
:class:`QGMR`
    Gaussian mixture regression whose weights are the quantum
    responsibilities (33) of the input-marginal QGMM (31)-(32); the local
    linear models (29) and the ``phi^2`` covariance (30) are those of
    :class:`lfdtext.gmr.GMR`.

Layout
------
``lfdtext.quantum.density``
    density matrices, the Born rule and the public functions
    :func:`responsibilities`, :func:`log_trace_exp`, :func:`density_matrices`;
``lfdtext.quantum.models``
    :class:`QGMM` and :class:`QGMR`;
``_solvers``, ``_secular`` and ``_kernel`` (private)
    the eigh reference, the one-point LAPACK path, the numpy secular-equation
    solvers, the compiled row solver and the one selector that every caller
    goes through.

References
----------
Chatzis, S. P., Korkinof, D. and Demiris, Y. (2012). A quantum-statistical
approach toward robot learning by demonstration. *IEEE Transactions on
Robotics* 28(6), 1371-1381.
"""
from __future__ import annotations

from lfdtext.quantum.density import density_matrices, log_trace_exp, responsibilities
from lfdtext.quantum.models import QGMM, QGMR

__all__ = [
    "responsibilities",
    "log_trace_exp",
    "density_matrices",
    "QGMM",
    "QGMR",
]
