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

Writing: :func:`atomic_write` (used by :func:`save_model`, and available to
any writer of result files) writes to a temporary file in the destination's
folder, fsyncs it and renames it over the destination, so a file is either
its old or its complete new version, never half of one.

Reading: :func:`load_model` reads every member's npy header (shape, dtype)
before any array and refuses members larger than :data:`MAX_ARRAY_BYTES`
(all together :data:`MAX_TOTAL_BYTES`) or whose declared size disagrees with
the stored one; any damage to the archive is one ValueError
``"path: '<file>': <problem>"``. The arrays are then checked by the model
through a :class:`SavedState` (finite values within :data:`MAX_ABS_VALUE`,
shapes, weights, widths, covariances), see
:class:`lfdtext.base.SaveLoadMixin`.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import IO, Any, Callable, overload

import numpy as np

__all__ = ["check_npy_member", "save_metadata", "new_file_mode", "FORMAT_TAG", "FORMAT_VERSION", "atomic_write", "model_path", "save_model",
           "load_model", "json_safe_params", "source_digest", "SavedState", "MAX_ARRAY_BYTES",
           "MAX_TOTAL_BYTES", "MAX_ABS_VALUE", "load_path", "describe_path", "check_values",
           "check_weights", "check_spd",
           "check_psd"]

FORMAT_TAG = "lfdtext-model"
FORMAT_VERSION = 1
_RESERVED = ("__format__", "__kind__", "__version__", "__params__")


def new_file_mode() -> int:
    """The permissions ``open`` gives a new file under the process's umask (e.g. 0o644).

    Temporary files made by :mod:`tempfile` are private (0o600); a file
    written through one and renamed takes this mode, as if written directly.
    """
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write(path: str | os.PathLike, write_fn: Callable[[IO[bytes]], Any]) -> Path:
    """Write a file so that ``path`` holds either its old content or the complete new one.

    ``write_fn(fh)`` writes the content to ``fh``, a binary file opened on a
    temporary file in the folder of ``path``; the file is then flushed,
    fsynced and renamed onto ``path`` with :func:`os.replace` (atomic on
    POSIX and Windows). On any failure, including ``KeyboardInterrupt``, the
    temporary file is removed and ``path`` is left untouched.

    Parameters
    ----------
    path : str or path-like
        Destination file. Its folder must exist; ``path`` must not be a folder.
    write_fn : callable
        Called once with the open binary file; its return value is ignored.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        If ``path`` is an existing folder or its parent folder does not exist.
    """
    target = Path(path)
    if target.is_dir():
        raise ValueError(f"path: {str(path)!r}: is a folder, not a file name")
    folder = target.parent
    if not folder.is_dir():
        raise ValueError(f"path: {str(path)!r}: the folder {str(folder)!r} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    try:
        os.chmod(tmp, new_file_mode())   # mkstemp's 0600 would outlive the rename
        with os.fdopen(fd, "wb") as fh:
            write_fn(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


def model_path(path: str | os.PathLike) -> Path:
    """The file name a model saved or loaded as ``path`` uses: ``.npz`` appended if missing.

    ``save(p)`` and ``load(p)`` both go through it, so they accept the same names.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or path-like, got {type(path).__name__}")
    target = Path(path)
    if target.suffix != ".npz" and not target.is_dir():
        target = target.with_name(target.name + ".npz")
    return target


def source_digest() -> str:
    """sha256 of the package's Python source files (names and contents, in sorted order).

    Results kept on disk (the stroke-library cache, the sessions of a grid)
    carry it, so that a result computed by other code is never taken for one
    of this code's.
    """
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        digest.update(f.relative_to(root).as_posix().encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()


def save_metadata(metadata: Any) -> dict[str, Any]:
    """The ``metadata`` given to a model's ``save``, as stored: a copy of the dict
    (empty for ``None``); anything but a dict is a TypeError naming it."""
    if metadata is None:
        return {}
    if not isinstance(metadata, dict):
        raise TypeError("metadata must be a dict of JSON values, got "
                        f"{type(metadata).__name__}")
    return dict(metadata)


def json_safe_params(params: dict[str, Any]) -> dict[str, Any]:
    """Copy of ``params`` that JSON can store.

    Values JSON cannot represent (for instance a ``numpy.random.Generator``
    passed as ``random_state``) are replaced by ``None``; numpy scalars become
    Python numbers and numeric arrays nested lists.
    """
    out: dict[str, Any] = {}
    for key, value in params.items():
        if isinstance(value, np.generic):
            value = value.item()
        elif isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            value = value.tolist()
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            value = None
        out[key] = value
    return out


@overload
def save_model(path: str | os.PathLike, kind: str, arrays: dict[str, np.ndarray],
               params: dict[str, Any]) -> Path: ...
@overload
def save_model(path: IO[bytes], kind: str, arrays: dict[str, np.ndarray],
               params: dict[str, Any]) -> IO[bytes]: ...
def save_model(path: str | os.PathLike | IO[bytes], kind: str, arrays: dict[str, np.ndarray],
               params: dict[str, Any]) -> Path | IO[bytes]:
    """Write ``arrays`` and ``params`` to ``path`` as an uncompressed ``.npz``, atomically.

    Parameters
    ----------
    path : str or path-like
        Destination; ``.npz`` is appended if the name lacks it (see
        :func:`model_path`). An existing file is replaced only once the new one
        is complete (:func:`atomic_write`); a folder is refused.
    kind : str
        The model kind written to ``__kind__``.
    arrays : dict of str to ndarray
        Numeric arrays (no object arrays).
    params : dict
        JSON-serialisable metadata (see :func:`json_safe_params`).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    for name in arrays:
        if name in _RESERVED:
            raise ValueError(f"arrays: the name {name!r} is reserved")
    # Any: numpy's stub types every keyword of savez as its allow_pickle flag
    payload: dict[str, Any] = {name: np.asarray(a) for name, a in arrays.items()}
    for name, a in payload.items():
        if a.dtype == object:
            raise ValueError(f"arrays: {name!r} is an object array and cannot be saved")
    payload["__format__"] = np.array(FORMAT_TAG)
    payload["__kind__"] = np.array(kind)
    payload["__version__"] = np.array(FORMAT_VERSION)
    payload["__params__"] = np.array(json.dumps(params))
    if not isinstance(path, (str, os.PathLike)):
        if not hasattr(path, "write"):
            raise TypeError(f"path must be a str or path-like, got {type(path).__name__}")
        np.savez(path, **payload)   # an open binary file (e.g. io.BytesIO): written as it is
        return path
    return atomic_write(model_path(path), lambda fh: np.savez(fh, **payload))


#: Largest array a model file may declare, in bytes (256 MiB); the whole file
#: may hold at most :data:`MAX_TOTAL_BYTES`. Checked on the npy headers before
#: any array is read.
MAX_ARRAY_BYTES = 256 * 2 ** 20
MAX_TOTAL_BYTES = 1024 * 2 ** 20
#: Saved floating-point values must satisfy ``|x| <= MAX_ABS_VALUE`` (about the
#: square root of the largest double, so that squares and products of two saved
#: values stay finite).
MAX_ABS_VALUE = 1e150


def load_path(path: str | os.PathLike | IO[bytes]) -> Path | IO[bytes]:
    """The file :func:`load_model` reads: ``path`` if it exists, else ``path`` + ``.npz``."""
    if not isinstance(path, (str, os.PathLike)):
        if hasattr(path, "read"):
            return path
        raise TypeError(f"path must be a str or path-like, got {type(path).__name__}")
    given = Path(path)
    return given if given.exists() else model_path(given)


def describe_path(path: Any) -> str:
    """The name error messages give a model file: the path, or an open file's ``name``."""
    if hasattr(path, "read") or hasattr(path, "write"):
        return str(getattr(path, "name", f"<{type(path).__name__}>"))
    return str(path)


def check_npy_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> int:
    """Read the npy header of one member of an ``.npz``; return its data size in bytes.

    Raises ValueError, before any array is read, for an npy version other than
    1.0 and 2.0, Python objects, a declared size above :data:`MAX_ARRAY_BYTES`,
    or a declared size that does not fit the member's stored bytes.
    """
    with zf.open(info) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise ValueError(f"member {info.filename!r} has npy format version {version}")
        header_len = fh.tell()
    if dtype.hasobject:
        raise ValueError(f"member {info.filename!r} holds Python objects")
    nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if nbytes > MAX_ARRAY_BYTES:
        raise ValueError(f"member {info.filename!r} declares shape {shape} of {dtype} "
                         f"({nbytes} bytes), more than the limit of {MAX_ARRAY_BYTES} bytes")
    if info.file_size != header_len + nbytes:
        raise ValueError(f"member {info.filename!r} declares shape {shape} of {dtype} "
                         f"({nbytes} bytes) but holds {info.file_size - header_len}")
    return nbytes


def _read_members(path: Any) -> dict[str, np.ndarray]:
    """All arrays of the ``.npz`` at ``path``, their headers checked before reading."""
    if isinstance(path, Path) and path.is_dir():
        raise ValueError("it is a folder, not a file")
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        total = 0
        for info in infos:
            if not info.filename.endswith(".npy"):
                raise ValueError(f"member {info.filename!r} is not an .npy array")
            total += check_npy_member(zf, info)
        if total > MAX_TOTAL_BYTES:
            raise ValueError(f"the arrays total {total} bytes, more than the limit of "
                             f"{MAX_TOTAL_BYTES}")
        contents = {}
        for info in infos:
            with zf.open(info) as fh:
                contents[info.filename[:-4]] = np.lib.format.read_array(fh, allow_pickle=False)
    return contents


def load_model(path: str | os.PathLike | IO[bytes], kind: str
               ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a file written by :func:`save_model`, checking its header.

    ``path`` is read as given if it exists, otherwise with ``.npz`` appended,
    so that it accepts the names :func:`save_model` does. Every member's npy
    header (shape, dtype) is checked against :data:`MAX_ARRAY_BYTES`,
    :data:`MAX_TOTAL_BYTES` and the member's stored size before any array
    is read.

    Returns
    -------
    arrays : dict of str to ndarray
    params : dict

    Raises
    ------
    ValueError
        ``"path: '<file>': <problem>"``: it cannot be read (missing,
        a folder, truncated, damaged or not a zip archive, arrays larger
        than the limits), is not an lfdtext model file, has a damaged header
        (entries of the wrong type, parameters that are not a JSON object),
        was written by a newer format version, or holds a model of another
        kind. The arrays themselves are validated by the model's ``load``.
    """
    file = load_path(path)
    where = f"path: {describe_path(file)!r}"
    try:
        contents = _read_members(file)
    except Exception as exc:  # any damage (zlib, struct, NotImplementedError ...) is one error
        raise ValueError(f"{where}: cannot read an lfdtext model ({type(exc).__name__}: "
                         f"{exc}); the file is missing, truncated, damaged or not an .npz "
                         "archive") from None
    if "__format__" not in contents or _header_str(contents["__format__"]) != FORMAT_TAG:
        raise ValueError(f"{where}: is not an lfdtext model file")
    if any(name not in contents for name in _RESERVED):
        raise ValueError(f"{where}: is not an lfdtext model file (header entries missing)")
    version_entry = np.asarray(contents["__version__"])
    if version_entry.shape != () or version_entry.dtype.kind not in "iu":
        raise ValueError(f"{where}: damaged header (__version__ is not an integer)")
    version = int(version_entry)
    if version > FORMAT_VERSION:
        raise ValueError(
            f"{where}: uses format version {version}; this lfdtext reads up to {FORMAT_VERSION}"
        )
    found = _header_str(contents["__kind__"])
    if found is None:
        raise ValueError(f"{where}: damaged header (__kind__ is not a string)")
    if found != kind:
        raise ValueError(f"{where} holds a {found} model, not a {kind}")
    text = _header_str(contents["__params__"])
    try:
        if text is None:
            raise ValueError("__params__ is not a string")
        params = json.loads(text)
    except ValueError as exc:   # json.JSONDecodeError is a ValueError
        raise ValueError(f"{where}: damaged header (the parameters are not valid JSON: "
                         f"{exc})") from None
    if not isinstance(params, dict):
        raise ValueError(f"{where}: damaged header (the parameters are not a JSON object)")
    arrays = {k: v for k, v in contents.items() if k not in _RESERVED}
    for name, a in arrays.items():
        if a.dtype.kind not in "biuf":
            raise ValueError(f"{where}: array {name!r} holds {a.dtype} values, not numbers")
    return arrays, params


class SavedState:
    """The arrays and parameters of a model file, read through checks.

    A model's ``_from_state`` takes each array with one of the methods below,
    which check it as ``fit`` would have made it; :meth:`finish` then refuses
    arrays nobody took. Every problem is a ``ValueError`` without the file
    name (the model's ``load`` adds it). :meth:`sub` gives a view on the
    arrays of a nested model saved under a prefix.

    Parameters
    ----------
    arrays : dict of str to ndarray
    params : dict
        The JSON parameters of the (sub)model.
    prefix : str, default ""
    """

    def __init__(self, arrays: dict[str, np.ndarray], params: Any, prefix: str = "",
                 _used: set[str] | None = None) -> None:
        if not isinstance(params, dict):
            raise ValueError(f"the parameters{' of ' + prefix if prefix else ''} are not a "
                             "JSON object")
        self._arrays, self.params, self.prefix = arrays, params, prefix
        self._used = set() if _used is None else _used

    def sub(self, prefix: str, params: Any) -> "SavedState":
        """The state of a nested model, saved under ``prefix``, with its ``params``."""
        return SavedState(self._arrays, params, self.prefix + prefix, self._used)

    def has(self, name: str) -> bool:
        """Whether the file holds array ``name``."""
        return self.prefix + name in self._arrays

    def names(self) -> list[str]:
        """Names (without the prefix) of the arrays under this state's prefix."""
        n = len(self.prefix)
        return sorted(k[n:] for k in self._arrays if k.startswith(self.prefix))

    def raw(self, name: str) -> np.ndarray:
        """Array ``name`` unchecked (the caller checks it)."""
        key = self.prefix + name
        if key not in self._arrays:
            raise ValueError(f"array {key!r} missing")
        self._used.add(key)
        return np.asarray(self._arrays[key])

    def array(self, name: str, shape: tuple | None = None, *, ndim: int | None = None,
              kind: str = "f") -> np.ndarray:
        """Array ``name``: of dtype kind ``kind`` (``"f"`` floats, also from integers;
        ``"i"`` integers; ``"b"`` booleans), with ``ndim`` axes or ``shape``
        (``None`` entries are free); floats finite and within ``MAX_ABS_VALUE``."""
        key = self.prefix + name
        a = self.raw(name)
        allowed = {"f": "fiu", "i": "iu", "b": "b"}[kind]
        if a.dtype.kind not in allowed:
            what = {"f": "numbers", "i": "integers", "b": "booleans"}[kind]
            raise ValueError(f"{key} must hold {what}, got dtype {a.dtype}")
        if ndim is not None and a.ndim != ndim:
            raise ValueError(f"{key} must have {ndim} axes, got shape {a.shape}")
        if shape is not None and (a.ndim != len(shape) or any(
                s is not None and s != t for s, t in zip(shape, a.shape))):
            want = tuple("*" if s is None else s for s in shape)
            raise ValueError(f"{key} must have shape {want}, got {a.shape}".replace("'", ""))
        if kind == "f":
            a = a.astype(np.float64, copy=False)
            check_values(a, key)
        return a

    def weights(self, name: str, n: int | None = None) -> np.ndarray:
        """1-D array of ``n`` non-negative weights summing to 1."""
        w = self.array(name, (n,))
        check_weights(w, self.prefix + name)
        return w

    def positive(self, name: str, shape: tuple | None = None, ndim: int | None = None
                 ) -> np.ndarray:
        """Float array whose entries are all > 0 (widths, length scales, variances)."""
        a = self.array(name, shape, ndim=ndim)
        if np.any(a <= 0.0):
            raise ValueError(f"{self.prefix + name} must be > 0, got minimum {a.min():g}")
        return a

    def spd(self, name: str, shape: tuple | None = None) -> np.ndarray:
        """Stack (..., D, D) of symmetric positive definite matrices."""
        a = self.array(name, shape)
        check_spd(a, self.prefix + name)
        return a

    def scalar(self, name: str, kind: type = float, *, allow_nan: bool = False,
               minimum: float | None = None) -> Any:
        """0-d array ``name`` as a Python ``float``, ``int`` or ``bool``."""
        key = self.prefix + name
        a = self.raw(name)
        if a.shape != () or a.dtype.kind not in "biuf":
            raise ValueError(f"{key} must be a numeric scalar, got shape {a.shape}, "
                             f"dtype {a.dtype}")
        value = a.item()
        if kind is float and allow_nan and value != value:
            return float("nan")
        if not np.isfinite(value) or abs(value) > MAX_ABS_VALUE:
            raise ValueError(f"{key} must be finite, got {value!r}")
        if kind is int and not float(value).is_integer():
            raise ValueError(f"{key} must be an integer, got {value!r}")
        if kind is bool and a.dtype.kind != "b":
            raise ValueError(f"{key} must be a boolean, got {value!r}")
        if minimum is not None and value < minimum:
            raise ValueError(f"{key} must be >= {minimum}, got {value!r}")
        return kind(value)

    def param(self, name: str, default: Any = None) -> Any:
        """Header parameter ``name`` (``default`` if absent)."""
        return self.params.get(name, default)

    def agrees(self, name: str, value: Any, what: str) -> None:
        """Refuse a header whose parameter ``name`` is set and differs from ``value``
        (what the arrays say, described by ``what``)."""
        given = self.params.get(name)
        if given is not None and given != value:
            raise ValueError(f"the header's {name}={given!r} disagrees with {what}")

    def build(self, cls: type, params: Any = None) -> Any:
        """``cls(**params)`` (default: this state's parameters), a TypeError made a ValueError."""
        params = self.params if params is None else params
        if not isinstance(params, dict):
            raise ValueError(f"the parameter header of {cls.__name__} is not a JSON object")
        try:
            return cls(**params)
        except TypeError as exc:
            raise ValueError(f"the parameter header does not fit {cls.__name__}: {exc}") from None

    def finish(self) -> None:
        """Refuse arrays of the file that no check took."""
        extra = sorted(set(self._arrays) - self._used)
        if extra:
            raise ValueError(f"unexpected arrays {extra}")


def check_values(a: np.ndarray, name: str) -> None:
    """Refuse NaN, infinity and values beyond ``MAX_ABS_VALUE`` in a float array."""
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} holds NaN or infinity")
    if a.size and np.max(np.abs(a)) > MAX_ABS_VALUE:
        raise ValueError(f"{name} holds values beyond +-{MAX_ABS_VALUE:g} "
                         f"(largest {np.max(np.abs(a)):.3g})")


def check_weights(w: np.ndarray, name: str, atol: float = 1e-8) -> None:
    """Refuse weights that are negative or do not sum to 1 (within ``atol``)."""
    if np.any(w < 0.0):
        raise ValueError(f"{name} must be non-negative, got minimum {w.min():g}")
    if abs(float(np.sum(w)) - 1.0) > atol:
        raise ValueError(f"{name} must sum to 1, got {float(np.sum(w)):.12g}")


def check_psd(a: np.ndarray, name: str) -> None:
    """Refuse a stack (..., D, D) that is not symmetric positive semi-definite
    (eigenvalues >= -1e-10 times the largest)."""
    _check_symmetric(a, name)
    if a.size:
        ev = np.linalg.eigvalsh(a)
        if np.any(ev < -1e-10 * max(float(np.max(np.abs(ev))), np.finfo(float).tiny)):
            raise ValueError(f"{name} must be positive semi-definite, got eigenvalue "
                             f"{ev.min():.3g}")


def _check_symmetric(a: np.ndarray, name: str) -> None:
    if a.ndim < 2 or a.shape[-1] != a.shape[-2]:
        raise ValueError(f"{name} must be square matrices, got shape {a.shape}")
    scale = np.max(np.abs(a)) if a.size else 0.0
    if not np.allclose(a, np.swapaxes(a, -1, -2), rtol=1e-10, atol=1e-12 * scale):
        raise ValueError(f"{name} must be symmetric")


def check_spd(a: np.ndarray, name: str) -> None:
    """Refuse a stack (..., D, D) that is not square, symmetric and positive definite."""
    _check_symmetric(a, name)
    try:
        np.linalg.cholesky(a)
    except np.linalg.LinAlgError:
        raise ValueError(f"{name} must be positive definite") from None


def _header_str(entry: np.ndarray) -> str | None:
    """A 0-d string header entry as ``str``, or ``None`` if it is not one."""
    a = np.asarray(entry)
    if a.shape != () or a.dtype.kind not in "US":
        return None
    return str(a)
