"""Function approximators as one family: feature-weighted mixtures of linear models.

Munzer, Stulp & Sigaud [1]_ (Table 1) observe that five regression methods
used for the forcing term of a DMP predict with the same formula,

.. math::

    \\hat y(x) = \\sum_{e=1}^{E} a_e(x)\\,\\bigl(b_e + A_e (x - c_e)\\bigr),

and differ only in the activations ``a_e`` and in how they are fitted:

========================  ==========================  ===========  ==========================
class                     activation ``a_e``          local model  fitted by
========================  ==========================  ===========  ==========================
:class:`LWR`              normalised Gaussians        line         weighted least squares
:class:`LWPR`             normalised Gaussians        line         incremental PLS + D update
:class:`GMRApproximator`  normalised ``pi N``         line         EM on the joint density
:class:`RBFN`             Gaussians (not normalised)  constant     ridge regression
:class:`IRFRLS`           ``cos(omega^T x + phi)``    constant     recursive ridge (QR)
========================  ==========================  ===========  ==========================

Every model exposes this view with :meth:`~MixtureOfLinearModels.model_parameters`
and reads or writes any subset of its parameter blocks as one flat vector,
which is what a policy search optimises ([1]_, Table 2):

* ``selector`` is any non-empty subset of ``("offsets", "slopes",
  "positions", "shapes", "priors")`` (aliases ``"centers"`` for positions,
  ``"widths"`` for shapes); the blocks are concatenated in that fixed order
  whatever the order given (:data:`SELECTORS`, :func:`normalize_selector`).
  A model rejects blocks it does not have (``selectable``): RBFN and IRFRLS
  have no slopes, only GMR has priors.
* ``parameter_vector(selector)`` -> ``(P,)``;
  ``with_parameter_vector(theta, selector)`` -> a new model (the original is
  never changed); ``parameter_vector_size(selector)``, its length;
* ``predict_batch(X, thetas, selector)`` evaluates ``S`` parameter vectors
  ``(S, P)`` in one vectorised call, returning ``(S, N, d_out)``.

:class:`PerOutput` fits one copy of a model per output column (one forcing
term per DMP dimension, as in [1]_; the only way to use :class:`LWPR`, which
learns one output, on several) behind the same vector interface.

Offsets are the value of a local line at the centre of its basis function
([1]_, Sec. 5), widths are the lower Cholesky factors of the basis
covariances (in one dimension, standard deviations). All models follow the
estimator contract of :mod:`lfdtext.base` (``fit(X, y)`` with ``X`` of
shape (N, d_in) or (N,), ``y`` of shape (N,) or (N, d_out); ``predict``;
``score``), and save to / load from ``.npz`` (``save`` / ``load``).

References
----------
.. [1] Munzer, T., Stulp, F. and Sigaud, O. (2014). Non-linear regression
   algorithms for motor skill acquisition: a comparison. *JFPDA*.
"""
from __future__ import annotations

from lfdtext.approximators._base import SELECTORS, MixtureOfLinearModels, normalize_selector
from lfdtext.approximators._gmr import GMRApproximator
from lfdtext.approximators._lwpr import LWPR
from lfdtext.approximators._lwr import LWR
from lfdtext.approximators._per_output import PerOutput
from lfdtext.approximators._rbfn import RBFN
from lfdtext.approximators._rff import IRFRLS

__all__ = ["GMRApproximator", "IRFRLS", "LWPR", "LWR", "MixtureOfLinearModels", "PerOutput",
           "RBFN", "SELECTORS", "normalize_selector"]
