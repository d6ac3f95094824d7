"""Task-parameterised Gaussian mixtures (TP-GMM) and their regression (TP-GMR).

A task-parameterised model sees every demonstration through ``P`` candidate
frames of reference. Frame ``p`` of demonstration ``m`` is an invertible map
``(A_p, b_p)``; the point ``x`` seen from it is the *local view*

.. math::

    z_p = A_p^{-1}(x - b_p)                                   \\tag{1}

(computed by solving the linear system, never by inverting ``A_p``). Every
component ``k`` holds one Gaussian ``N(mu_pk, Sigma_pk)`` per frame and one
weight ``pi_k`` shared by the frames; its likelihood is the product of the
per-frame likelihoods (Calinon, 2016; Calinon et al., 2012),

.. math::

    p(x) = \\sum_k \\pi_k \\prod_{p=1}^P \\mathcal N(z_p \\mid \\mu_{pk}, \\Sigma_{pk}). \\tag{2}

EM for (2) (:meth:`TPGMM.fit`) shares one responsibility per component and
sample between the frames and re-estimates each frame's Gaussian from the
local views of that frame. Modelling the stacked views with one large
Gaussian instead would learn cross-frame covariances, through which a frame
that does not matter can split the data by demonstration instead of by
phase; the product form (2) cannot.

For new frames ``(A_p, b_p)`` each component's frame Gaussians are mapped to
the world frame (:meth:`lfdtext.gaussian.Gaussian.transform`,
``mu -> A mu + b``, ``Sigma -> A Sigma A^T``) and multiplied
(:func:`lfdtext.gaussian.product`),

.. math::

    \\hat\\Sigma_k = \\Big(\\sum_p (A_p\\Sigma_{pk}A_p^\\top)^{-1}\\Big)^{-1},\\qquad
    \\hat\\mu_k = \\hat\\Sigma_k \\sum_p (A_p\\Sigma_{pk}A_p^\\top)^{-1}(A_p\\mu_{pk}+b_p), \\tag{3}

which gives an ordinary GMM in the world frame (:meth:`TPGMM.to_gmm`).
:class:`TPGMR` conditions that GMM on the input dimensions (Gaussian mixture
regression, :class:`lfdtext.gmr.GMR`), or, with ``order="gmr-then-product"``,
runs GMR in every frame and multiplies the per-frame predictions.

The transformed precision is ``A^{-T} Sigma^{-1} A^{-1}``: only for an
orthogonal ``A`` does it equal ``A Sigma^{-1} A^T``, so the code never
assumes that form and is right for scaled and sheared frames too.

References
----------
Calinon, S. (2016). A tutorial on task-parameterized movement learning and
retrieval. *Intelligent Service Robotics* 9(1), 1-29 (frames, EM over the
product of per-frame likelihoods, reproduction by products of Gaussians).

Calinon, S., Li, Z., Alizadeh, T., Tsagarakis, N. G. and Caldwell, D. G.
(2012). Statistical dynamical systems for skills acquisition in humanoids.
*IEEE-RAS International Conference on Humanoid Robots* (poster: projection
of a Gaussian into a frame, reproduction through products of Gaussians, EM).

The equation numbers (1)-(3) are this module's own; the poster numbers none.
Book: chapter :doc:`Task-parameterised Gaussian mixtures </notebooks/tpgmm>`, eqs.
:math:numref:`eq-tp-local`,
:math:numref:`eq-tp-likelihood` and :math:numref:`eq-tp-world`.
"""
from __future__ import annotations

from lfdtext.tpgmm.frames import local_views, time_frames
from lfdtext.tpgmm.mixture import TPGMM
from lfdtext.tpgmm.regression import TPGMR

__all__ = ["TPGMM", "TPGMR", "local_views", "time_frames"]
