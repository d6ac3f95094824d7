"""Fitted models as byte arrays, so that a session of :func:`lfdtext.sweep.run_grid` can return them.

A session's results are numbers, strings, arrays and lists or tuples of
them (they are written to checksummed ``.npz`` files with their exact types
and sent between processes, :mod:`lfdtext.sweep`). A model with ``save``/``load``
(:class:`lfdtext.mixture.GMM`, :class:`lfdtext.gmr.GMR`,
:class:`lfdtext.quantum.QGMR`) travels as the bytes of its model file: the
parameters come back bit for bit.
"""
from __future__ import annotations

import io
from typing import Any

import numpy as np

__all__ = ["model_bytes", "model_from_bytes"]


def model_bytes(model: Any) -> np.ndarray:
    """The model file of ``model`` (its ``save``) as a 1-D ``uint8`` array."""
    buf = io.BytesIO()
    model.save(buf)
    return np.frombuffer(buf.getvalue(), dtype=np.uint8).copy()


def model_from_bytes(cls: Any, data: np.ndarray) -> Any:
    """The model of class ``cls`` that :func:`model_bytes` turned into ``data``."""
    data = np.asarray(data)
    if data.dtype != np.uint8 or data.ndim != 1:
        raise TypeError(f"data must be a 1-D uint8 array, got {data.dtype} of shape {data.shape}")
    return cls.load(io.BytesIO(data.tobytes()))
