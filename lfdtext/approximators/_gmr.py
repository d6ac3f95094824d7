"""Gaussian mixture regression seen as a mixture of linear models."""
from __future__ import annotations

from typing import Any

import numpy as np

from lfdtext.approximators._base import MixtureOfLinearModels
from lfdtext.gmr import GMR

__all__ = ["GMRApproximator"]


class GMRApproximator(MixtureOfLinearModels):
    """GMR ([1]_, Eqs. 15-19) fitted by :class:`lfdtext.gmr.GMR`, in the Table-1 view.

    The joint GMM on ``[x, y]`` is fitted by EM (:class:`lfdtext.gmr.GMR`); its
    conditional expectation is the mixture of local lines
    ``sum_e h_e(x) (mu_{e,y} + A_e (x - mu_{e,x}))`` with
    ``A_e = Sigma_{e,yx} Sigma_{e,x}^{-1}`` and the responsibilities
    ``h_e`` of Eq. 18. So the centres are the input means ``mu_{e,x}``, the
    widths the lower Cholesky factors of the input covariances
    ``Sigma_{e,x}``, the offsets (the lines' values at the centres) the
    output means ``mu_{e,y}``, the priors the mixture weights ``pi_e``.
    The paper's Eqs. 17 and 19 write ``Sigma_{d,Y}^{-1}`` where the
    regression needs ``Sigma_{d,X}^{-1}`` (the inverse *input* covariance);
    the latter is used.

    Parameters
    ----------
    n_components : int, default 5
        Number of Gaussians (the paper's ``D``).
    n_init : int, default 1
        EM runs from different initialisations (at least 1); the best is
        kept. Passed to :class:`lfdtext.gmr.GMR` (and so to
        :class:`lfdtext.mixture.GMM`).
    max_iter : int, default 100
        Maximum EM iterations per run. Passed to :class:`lfdtext.gmr.GMR` (and so to
        :class:`lfdtext.mixture.GMM`).
    tol : float, default 1e-6
        Convergence threshold on the mean log-likelihood per sample. Passed
        to :class:`lfdtext.gmr.GMR` (and so to :class:`lfdtext.mixture.GMM`).
    reg_covar : float, default 1e-6
        Added to the diagonal of every covariance. Passed to
        :class:`lfdtext.gmr.GMR` (and so to :class:`lfdtext.mixture.GMM`).
    init : {"kmeans++", "kmeans", "random"}, default "kmeans++"
        First responsibilities. Passed to :class:`lfdtext.gmr.GMR` (and so to
        :class:`lfdtext.mixture.GMM`).
    random_state : None, int or numpy.random.Generator
        Seed of the initialisation. Passed to :class:`lfdtext.gmr.GMR` (and so to
        :class:`lfdtext.mixture.GMM`).

    Attributes
    ----------
    gmr_ : lfdtext.GMR
        The fitted regressor the view was read from (dropped by
        :meth:`with_parameter_vector`, whose model no longer matches it).
    n_iter_ : int
        EM iterations of the kept run.
    centers_, widths_, offsets_, slopes_, priors_, n_basis_, n_features_in_,
    n_outputs_, output_1d_

    Notes
    -----
    Implements Eqs. (15)-(19) of Munzer, Stulp & Sigaud (2014); book: chapter
    :doc:`One family of function approximators </notebooks/approximators>`, eq.
    :math:numref:`eq-fa-gmr`.

    References
    ----------
    .. [1] Munzer, T., Stulp, F. and Sigaud, O. (2014). Non-linear regression
       algorithms for motor skill acquisition: a comparison. *JFPDA*.
    """

    _density = True
    _full_shapes = True
    _blocks = ("offsets", "slopes", "positions", "shapes", "priors")
    _state_attributes = ("gmr_",)

    _size_param = "n_components"

    def __init__(self, n_components: int = 5, *, n_init: int = 1, max_iter: int = 100,
                 tol: float = 1e-6, reg_covar: float = 1e-6, init: str = "kmeans++",
                 random_state: int | np.random.Generator | None = None) -> None:
        self.n_components = n_components
        self.n_init = n_init
        self.max_iter = max_iter
        self.tol = tol
        self.reg_covar = reg_covar
        self.init = init
        self.random_state = random_state

    def fit(self, X: Any, y: Any) -> "GMRApproximator":
        """Fit the joint GMM by EM and read the local linear models from it.

        Parameters
        ----------
        X : array_like of shape (N, d_in) or (N,)
        y : array_like of shape (N,) or (N, d_out)

        Returns
        -------
        self
        """
        Xa, ya, out1d = self._check_training_data(X, y, self)
        gmr = GMR(**self.get_params()).fit(Xa, ya)
        gmm = gmr.gmm_
        i, o = gmr.in_dims_, gmr.out_dims_
        A, _ = gmr.local_models_
        self.gmr_ = gmr
        self.n_iter_ = int(gmr.n_iter_)
        self._set_representation(offsets=gmm.means_[:, o].copy(), slopes=A.copy(),
                                 positions=gmm.means_[:, i].copy(),
                                 shapes=gmr.input_cholesky_.copy(),
                                 priors=gmm.weights_.copy(), n_features=Xa.shape[1],
                                 n_outputs=ya.shape[1], output_1d=out1d)
        return self
