"""The learned stroke library kept on disk, so that ``lfdtext write`` does not relearn it.

Learning the library from the synthesised poem session takes seconds; the
result depends only on the stroke data, the library settings and the code.
:func:`cached_library` keeps it in one ``.npz`` file (written by
:meth:`~lfdtext.writing.strokes.StrokeLibrary.save`, no pickle) together
with a key: the sha256 of the data checksums, the settings, the package
version and the package's source (so that a changed module, even under an
unchanged version number, is not answered with a library the old code learned). A file that cannot be read,
fails validation or carries another key is never used: a
:class:`LibraryCacheWarning` says why, and the library is learned again and
the file replaced. Any failure to read the file (a damaged zip header
included) counts as unusable, never as an error. Files are written by
:meth:`~lfdtext.writing.strokes.StrokeLibrary.save` (a temporary file in the
same folder, fsynced and renamed, :func:`lfdtext.persistence.atomic_write`),
so a reader never sees half a file; the writer holds an advisory lock on the
cache folder meanwhile, and the next call removes the temporary files a
killed writer left behind (those found while no writer holds the lock).

Two libraries can be cached side by side: the poem's (``teach="poem"``, the
default) and the one learned from the extended teaching set
(``teach="extended"``, :func:`lfdtext.writing.teaching.teaching_library`),
whose key also covers the character frequencies that choose the set.
"""
from __future__ import annotations

import hashlib
import importlib
import json
import os
import time
import warnings
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
from typing import Iterator

from lfdtext import __version__
from lfdtext.datasets import CHECKSUMS, data_path
from lfdtext.persistence import source_digest
from lfdtext.writing.playback import default_library
from lfdtext.writing.strokes import BEND_EDGES, StrokeLibrary
from lfdtext.writing.teaching import TEACHING_SETS, teaching_library

try:   # the folder lock tells a live writer from a killed one
    fcntl: ModuleType | None = importlib.import_module("fcntl")
except ImportError:   # pragma: no cover - not on POSIX
    fcntl = None

__all__ = ["LibraryCacheWarning", "DATA_FILES", "CACHE_FILE", "CACHE_FILES", "TEACH_DATA_FILES",
           "TEMP_PATTERNS", "default_cache_dir", "source_digest", "library_key", "cached_library",
           "remove_abandoned_temporaries"]

#: The shipped data files the default library is learned from.
DATA_FILES = ("hanzi/medians.npz",)
#: Name of the cache file inside the cache folder.
CACHE_FILE = "stroke-library.npz"
#: Cache file of each teaching set.
CACHE_FILES = {"poem": CACHE_FILE, "extended": "stroke-library-extended.npz"}
#: The shipped data files each teaching set's library is learned from.
TEACH_DATA_FILES = {"poem": DATA_FILES, "extended": DATA_FILES + ("charfreq/char_freq.tsv",)}
#: Temporary files a writer of the cache leaves if it is killed: those of
#: :func:`lfdtext.persistence.atomic_write` and those of earlier versions.
TEMP_PATTERNS = tuple(f".{name}.*.tmp" for name in CACHE_FILES.values()) + (".stroke-library-*.npz",)
#: Without advisory locks (not POSIX), the age (s) after which a temporary file is abandoned.
TEMP_MAX_AGE_SECONDS = 600.0


class LibraryCacheWarning(UserWarning):
    """A cached stroke library was unusable (unreadable, invalid or stale) and is rebuilt."""


def default_cache_dir() -> Path:
    """The per-user cache folder: ``$XDG_CACHE_HOME/lfdtext``, else ``~/.cache/lfdtext``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "lfdtext"


def library_key(settings: dict, data_files: tuple = DATA_FILES) -> str:
    """sha256 naming what the library depends on.

    The inputs are the checksums of ``data_files`` (the ones
    :mod:`lfdtext.datasets` verifies each file against, so a changed data set
    with its new checksum changes the key), ``settings``, the package version
    and :func:`source_digest`.
    """
    if not isinstance(settings, dict):
        raise TypeError(f"settings must be a dict, got {type(settings).__name__}")
    inputs = {"data": {rel: CHECKSUMS[rel] for rel in data_files},
              "settings": settings, "version": __version__, "source": source_digest()}
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


@contextmanager
def _folder_lock(folder: Path, *, wait: bool) -> Iterator[bool]:
    """Hold the advisory lock of ``folder``; yields whether it was obtained (``wait=False``
    gives up at once if another process holds it). Released by the system if we are killed."""
    if fcntl is None:
        yield not wait
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        yield True
    finally:
        os.close(fd)


def remove_abandoned_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Delete the temporary files (:data:`TEMP_PATTERNS`) of ``folder`` left by killed writers.

    They are removed only while no writer holds the folder's lock (a writer
    holds it from before it creates its temporary file until after the
    rename); without advisory locks, once older than :data:`TEMP_MAX_AGE_SECONDS`.

    Returns
    -------
    list of Path
        The files removed.
    """
    root = Path(folder)
    removed: list[Path] = []
    if not root.is_dir():
        return removed
    with _folder_lock(root, wait=False) as held:
        if not held:   # a writer is at work: its temporary file is not abandoned
            return removed
        for pattern in TEMP_PATTERNS:
            for tmp in root.glob(pattern):
                try:
                    if fcntl is None and time.time() - tmp.stat().st_mtime <= TEMP_MAX_AGE_SECONDS:
                        continue
                    if tmp.is_file() and not tmp.is_symlink():
                        tmp.unlink()
                        removed.append(tmp)
                except FileNotFoundError:   # removed by another process meanwhile
                    pass
    return removed


def _save_atomic(library: StrokeLibrary, path: Path, key: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with _folder_lock(path.parent, wait=True):
        library.save(path, metadata={"key": key})   # a temporary file, fsynced and renamed


def _read_cached(path: Path, key: str) -> StrokeLibrary | None:
    """The library of the cache file if it is usable and carries ``key``, else None (warned)."""
    try:
        lib = StrokeLibrary.load(path)
        stored = lib.metadata_.get("key")
    except Exception as exc:   # noqa: BLE001 - any damage (zipfile raises many kinds) is a rebuild
        warnings.warn(f"the cached stroke library {str(path)!r} is unusable and is rebuilt: "
                      f"{type(exc).__name__}: {exc}", LibraryCacheWarning, stacklevel=3)
        return None
    if stored == key:
        return lib
    warnings.warn(f"the cached stroke library {str(path)!r} is stale (made from other "
                  "data, settings or package code) and is rebuilt",
                  LibraryCacheWarning, stacklevel=3)
    return None


def cached_library(cache_dir: str | os.PathLike | None = None, *, use_cache: bool = True,
                   n_components: int = 20, repeats: int = 2, random_state: int = 0,
                   teach: str = "poem") -> StrokeLibrary:
    """The stroke library, read from the cache if it is valid, else learned and cached.

    Parameters
    ----------
    cache_dir : path-like, optional
        Folder of the cache file (default :func:`default_cache_dir`).
    use_cache : bool, default True
        ``False`` learns the library and neither reads nor writes a file.
    n_components, repeats, random_state : int
        Settings of :func:`~lfdtext.writing.playback.default_library`; part of the key,
        with the library's context settings
        (``StrokeLibrary(min_context_repeats=...)``,
        :data:`~lfdtext.writing.strokes.BEND_EDGES`).
    teach : {"poem", "extended"}, default "poem"
        Which teaching set the library is learned from: the poem's first half
        (:func:`~lfdtext.writing.playback.default_library`) or the extended set
        (:func:`~lfdtext.writing.teaching.teaching_library`); each has its own
        file (:data:`CACHE_FILES`).

    Returns
    -------
    StrokeLibrary

    Raises
    ------
    ValueError
        If ``teach`` is not one of ``"poem"``, ``"extended"``.

    Warns
    -----
    LibraryCacheWarning
        If the cache file exists but is unreadable, invalid or was made from
        other inputs (it is then rebuilt), or if it cannot be written.
    """
    if teach not in TEACHING_SETS:
        raise ValueError(f"teach must be one of {TEACHING_SETS}, got {teach!r}")
    settings = {"n_components": n_components, "repeats": repeats, "random_state": random_state}
    # the library's own settings that the learners leave at their defaults (context primitives)
    defaults = StrokeLibrary()
    key_settings = {**settings, "min_context_repeats": defaults.min_context_repeats,
                    "bend_edges": list(BEND_EDGES)}

    def learn() -> StrokeLibrary:
        if teach == "poem":
            return default_library(**settings)[0]
        return teaching_library(teach, **settings)[0]

    if not use_cache:
        return learn()
    data_files = TEACH_DATA_FILES[teach]
    for rel in data_files:
        data_path(rel)   # a data file that fails its checksum is an error, cached or not
    key = (library_key(key_settings) if teach == "poem"
           else library_key({**key_settings, "teach": teach}, data_files))
    path = Path(default_cache_dir() if cache_dir is None else cache_dir) / CACHE_FILES[teach]
    try:
        remove_abandoned_temporaries(path.parent)
    except OSError:   # an unreadable folder: reading and writing below say so
        pass
    if path.exists():
        lib = _read_cached(path, key)
        if lib is not None:
            return lib
    lib = learn()
    try:
        _save_atomic(lib, path, key)
    except OSError as exc:
        warnings.warn(f"the stroke library could not be cached in {str(path.parent)!r}: {exc}",
                      LibraryCacheWarning, stacklevel=2)
    return lib
