"""Matplotlib for the experiments, loaded only when a figure is drawn, and the figure helpers several chapters share."""
from __future__ import annotations

from typing import Any

import numpy as np

from lfdtext._extras import require
from lfdtext.validation import check_array

__all__ = ["pyplot", "closed", "plot_gaussian_ellipses"]


def pyplot() -> Any:
    """Return :mod:`matplotlib.pyplot`, imported on first use (importing an experiment does not).

    Raises an :class:`ImportError` naming the extra ``plot`` when matplotlib is missing.
    """
    return require("matplotlib.pyplot", "plot")


def closed(figs: dict[str, Any]) -> dict[str, Any]:
    """Close every figure of ``figs`` (kept for ``Result.save``, not shown by pyplot); return ``figs``."""
    plt = pyplot()
    for fig in figs.values():
        plt.close(fig)
    return figs


def plot_gaussian_ellipses(ax: Any, means: np.ndarray, covariances: np.ndarray, *,
                           n_std: float = 2.0, **kwargs: Any) -> list:
    """Draw the ``n_std``-sigma ellipse of each 2-D Gaussian on ``ax``.

    Parameters
    ----------
    ax : matplotlib Axes
    means : array_like of shape (K, 2)
    covariances : array_like of shape (K, 2, 2)
    n_std : float, default 2
        Radius in standard deviations (Mahalanobis distance).
    **kwargs
        Passed to :class:`matplotlib.patches.Polygon` (e.g. ``color``, ``alpha``).

    Returns
    -------
    list of matplotlib patches
    """
    from matplotlib.patches import Polygon   # lazy: importing the experiments does not load matplotlib

    means = check_array(means, "means", n_columns=2)
    covariances = check_array(covariances, "covariances", ndim=3)
    if covariances.shape != (means.shape[0], 2, 2):
        raise ValueError(f"covariances must have shape ({means.shape[0]}, 2, 2), "
                         f"got {covariances.shape}")
    kwargs.setdefault("alpha", 0.3)
    angle = np.linspace(0.0, 2.0 * np.pi, 64)
    circle = np.stack([np.cos(angle), np.sin(angle)])
    patches = []
    for mu, cov in zip(means, covariances):
        vals, vecs = np.linalg.eigh(cov)
        pts = mu[:, None] + n_std * (vecs * np.sqrt(np.maximum(vals, 0.0))) @ circle
        patch = Polygon(pts.T, closed=True, **kwargs)
        ax.add_patch(patch)
        patches.append(patch)
    return patches
