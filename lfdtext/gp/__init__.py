"""Gaussian-process regression: single-task (GPR) and multi-task (ICM).

:class:`GPR` is the standard GP regressor with a squared-exponential ARD
kernel whose hyperparameters maximise the log marginal likelihood (analytic
gradients, L-BFGS-B with restarts). Given a 2-D target it fits one
independent GP per column, each with its own hyperparameters.

:class:`MultiTaskGP` is the intrinsic coregionalisation model of Bonilla et
al.: ``cov(f_k(x), f_l(x')) = K^f_kl k^x(x, x')`` with a free-form PSD task
covariance ``K^f = L L^T`` and one noise variance per task. With all tasks
observed at the same inputs the ``nm x nm`` covariance is
``C = K^f (x) K^x + D (x) I``; whitening by ``D^{-1/2}`` and the
eigendecompositions ``K^x = U_x L_x U_x^T`` and
``D^{-1/2} K^f D^{-1/2} = U_f L_f U_f^T`` diagonalise it,

.. math::

    C = (D^{1/2} U_f \\otimes U_x)(L_f \\otimes L_x + I)(D^{1/2} U_f \\otimes U_x)^T,

so solves, log-determinants and gradients cost ``O(n^3 + n^2 m + m^3)``
instead of ``O(n^3 m^3)``; the ``nm x nm`` matrix is never formed. The
hyperparameter search uses this eigendecomposition (its gradient needs
``U_x``); conditioning on the data at the learned hyperparameters needs only
the blocks ``lf_i K^x + I`` of the rotated basis, and from four tasks on
gets them from one orthogonal reduction of ``K^x`` to a band matrix, which
costs less than the eigendecomposition and runs at the rate of matrix
products.

:class:`LGPR` is the local GP regression of Nguyen-Tuong, Seeger and Peters:
local GPs allocated by a kernel-activation threshold, each with its own
hyperparameters, blended by their activations.

Vectors over all tasks follow the paper's ordering (task-major, i.e. the
column-stacked ``vec`` of an ``(n, m)`` array), and ``(A (x) B) vec(X) =
vec(B X A^T)`` turns every Kronecker product into two small matrix products.
"""
from __future__ import annotations

from lfdtext.gp._common import CholeskyError, jittered_cholesky, nmse
from lfdtext.gp.gpr import GPR, gpr_neg_log_marginal_likelihood
from lfdtext.gp.local import LGPR
from lfdtext.gp.multitask import MultiTaskGP, multitask_neg_log_marginal_likelihood

__all__ = [
    "CholeskyError",
    "jittered_cholesky",
    "nmse",
    "gpr_neg_log_marginal_likelihood",
    "multitask_neg_log_marginal_likelihood",
    "GPR",
    "MultiTaskGP",
    "LGPR",
]
