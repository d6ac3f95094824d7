"""The via-point task of Munzer, Stulp & Sigaud, its cost, and its exact optimum.

A two-dimensional DMP starts at ``(0, 0.1)``, is attracted to the goal
``(1, 0.9)`` and should pass close to the via point ``(0.3, 0.7)``. The
demonstration is a cubic polynomial of 0.5 s from start to goal, at rest at
both ends; the DMP learned from it (``tau = 0.5`` s) is integrated for 1 s at
``dt = 0.01`` s (101 samples), and a rollout ``X_0 ... X_100`` costs ([1]_, Eq. 25)

.. math::

    J = 100 \\min_i \\lVert X_i - v \\rVert
        + 10^{-4}\\, \\textstyle\\sum_i \\lVert \\ddot X_i \\rVert^2 \\,/\\, n
        + \\textstyle\\sum_{t_i \\ge \\tau} \\lVert X_i - g \\rVert^2 .

Two conventions for the acceleration term (``convention``):

``"literal"``
    ``n = 1``: eq 25 as printed. The accelerations needed to reach the via
    point and come back are so large that even the optimal trajectory costs
    more than 0.3 (see :meth:`ViapointTask.exact_optimum`), so the paper's
    best final costs (0.041-0.046, Table 3) cannot come from it.
``"per-step"`` (default)
    ``n`` = the number of samples (101): the sum of squared accelerations
    divided by the number of time steps, as the reference implementation
    dmpbbo [2]_ computes it. Table 3's costs are reachable under this convention.

The DMP (eqs 1-3, signs corrected) is that of :class:`lfdtext.dmp.DMP` with
``variant="munzer"``: ``tau z' = alpha (beta (g - y) - z) + h(t) f(phi)``,
``tau y' = z``, linear phase ``phi = min(t / tau, 1)`` and sigmoid gating
``h``. Given one forcing value per step (the forcing term at the step's
middle, held over the step), the positions and the accelerations are an
affine function of these values (the system is linear and is discretised
exactly), which
:class:`ViapointTask` precomputes once, so that a batch of rollouts is two
matrix products. When the forcing values are in turn linear in the
parameters (the offsets and slopes of :mod:`lfdtext.approximators`), the
whole rollout is affine in ``theta``; for every candidate time ``i`` of the
via-point term the cost is then convex in ``theta`` (a norm of an affine map
plus a convex quadratic), and the exact optimum is the best of these
``n`` convex problems, each solved in closed form through its two-variable
dual (:meth:`ViapointTask.exact_optimum`).

References
----------
.. [1] T. Munzer, F. Stulp and O. Sigaud, "Non-linear regression algorithms
   for motor skill acquisition: a comparison".
.. [2] F. Stulp, "DmpBbo: a versatile Python/C++ library for function
   approximation, dynamical movement primitives, and black-box optimization",
   Journal of Open Source Software 4(37), 2019.
"""
from __future__ import annotations

from lfdtext.viapoint.reference import ReferenceDemoTask, reference_demo_costs
from lfdtext.viapoint.sessions import make_approximator, pibb_session, pibb_sessions
from lfdtext.viapoint.task import (GOAL, START, VIAPOINT, AffineRollout, ViapointOptimum,
                                   ViapointTask, check_not_below_optimum, cubic_demonstration)

__all__ = ["ViapointTask", "ViapointOptimum", "AffineRollout", "cubic_demonstration",
           "check_not_below_optimum", "make_approximator", "pibb_session", "pibb_sessions",
           "ReferenceDemoTask",
           "reference_demo_costs", "START", "GOAL", "VIAPOINT"]
