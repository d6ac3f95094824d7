"""Saving fitted models as plain ``.npz`` files (no pickle).

A model file holds its numeric arrays under their own names plus four
small entries:

``__format__``
    the string ``"lfdtext-model"``;
``__kind__``
    the model class (``"GMM"``, ``"GMR"``, ...), checked on load so that a
    file of one kind cannot be read as another;
``__version__``
    the file-format version (an integer, currently ``1``);
``__params__``
    the estimator's ``__init__`` parameters (and any other plain metadata) as
    a JSON string.

Files are read with ``allow_pickle=False``, so loading never executes code.
"""
from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

__all__ = ["FORMAT_TAG", "FORMAT_VERSION", "save_model", "load_model", "json_safe_params"]

FORMAT_TAG = "lfdtext-model"
FORMAT_VERSION = 1
_RESERVED = ("__format__", "__kind__", "__version__", "__params__")


def json_safe_params(params: dict[str, Any]) -> dict[str, Any]:
    """Copy of ``params`` that JSON can store.

    Values JSON cannot represent (for instance a ``numpy.random.Generator``
    passed as ``random_state``) are replaced by ``None``; numpy scalars become
    Python numbers.
    """
    out: dict[str, Any] = {}
    for key, value in params.items():
        if isinstance(value, np.generic):
            value = value.item()
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            value = None
        out[key] = value
    return out


def save_model(path: str | os.PathLike, kind: str, arrays: dict[str, np.ndarray],
               params: dict[str, Any]) -> None:
    """Write ``arrays`` and ``params`` to ``path`` as an uncompressed ``.npz``.

    Parameters
    ----------
    path : str or path-like
        Destination. numpy appends ``.npz`` if the name lacks it.
    kind : str
        The model kind written to ``__kind__``.
    arrays : dict of str to ndarray
        Numeric arrays (no object arrays).
    params : dict
        JSON-serialisable metadata (see :func:`json_safe_params`).
    """
    for name in arrays:
        if name in _RESERVED:
            raise ValueError(f"arrays: the name {name!r} is reserved")
    payload = {name: np.asarray(a) for name, a in arrays.items()}
    for name, a in payload.items():
        if a.dtype == object:
            raise ValueError(f"arrays: {name!r} is an object array and cannot be saved")
    payload["__format__"] = np.array(FORMAT_TAG)
    payload["__kind__"] = np.array(kind)
    payload["__version__"] = np.array(FORMAT_VERSION)
    payload["__params__"] = np.array(json.dumps(params))
    np.savez(path, **payload)


def load_model(path: str | os.PathLike, kind: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a file written by :func:`save_model`, checking its kind.

    Returns
    -------
    arrays : dict of str to ndarray
    params : dict

    Raises
    ------
    ValueError
        If the file is not an lfdtext model file, was written by a newer
        format version, or holds a model of another kind.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            contents = {name: data[name] for name in data.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"path: cannot read an lfdtext model from {path!r}: {exc}") from None
    if "__format__" not in contents or str(contents["__format__"]) != FORMAT_TAG:
        raise ValueError(f"path: {path!r} is not an lfdtext model file")
    if any(name not in contents for name in _RESERVED):
        raise ValueError(f"path: {path!r} is not an lfdtext model file (header entries missing)")
    version = int(contents["__version__"])
    if version > FORMAT_VERSION:
        raise ValueError(
            f"path: {path!r} uses format version {version}; this lfdtext reads up to {FORMAT_VERSION}"
        )
    found = str(contents["__kind__"])
    if found != kind:
        raise ValueError(f"path: {path!r} holds a {found} model, not a {kind}")
    params = json.loads(str(contents["__params__"]))
    arrays = {k: v for k, v in contents.items() if k not in _RESERVED}
    return arrays, params
