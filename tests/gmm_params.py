"""Random, well-conditioned mixture parameters shared by the GMM and GMR tests."""
from __future__ import annotations

import numpy as np


def random_gmm_params(k: int, d: int, seed: int, mean_scale: float):
    """Weights (k,), means (k, d) with spread ``mean_scale``, SPD covariances (k, d, d)."""
    rng = np.random.default_rng(seed)
    w = rng.dirichlet(np.ones(k))
    mu = rng.normal(scale=mean_scale, size=(k, d))
    B = rng.normal(size=(k, d, d))
    cov = B @ np.swapaxes(B, 1, 2) + 0.3 * np.eye(d)
    return w, mu, cov
