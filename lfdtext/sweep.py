"""Run a grid of independent, seeded sessions on one machine or on a Dask cluster.

A *session* is a function ``session(params, seed) -> dict`` of one grid
point (a dict of JSON-serialisable settings) and an integer seed, returning
a small dict of results (numbers, strings, small arrays). :func:`run_grid`
runs every point of a grid through joblib (``n_jobs`` processes on this
machine) or through a Dask ``distributed`` scheduler (``dask_address`` or
``client``), and returns one row per point, in grid order:
``{**params, "seed": seed, **result}``.

Guarantees
----------
* **The same rows whatever the number of workers.** A point's seed is derived
  from the grid's ``seed`` and the point's own settings (a SHA-256 of their
  canonical JSON fed to :class:`numpy.random.SeedSequence`), never from the
  order in which workers pick up work; rows are returned in grid order.
* **Resumable.** With ``cache_dir``, every finished session is written at
  once, by the calling process, to its own ``.npz`` file named by the hash of
  its settings and seed (written to a temporary file and renamed, so a file
  is either complete or absent). Running the grid again loads the finished
  sessions and computes only the missing ones; an interrupted grid (an
  exception, a killed job) loses nothing that had finished.
* **Never stale.** The files are kept in a subfolder of ``cache_dir`` named
  by a fingerprint of the code (by default a digest of the package's
  source, version included: :func:`code_fingerprint`), so sessions finished by
  another version of lfdtext are not reused: their subfolder is left alone,
  named in a warning, and the sessions are computed again. Pass
  ``fingerprint`` to choose the tag yourself (for instance to keep a long
  grid's sessions across an edit known not to change them).
* **Corrupt files are recomputed.** Every session file carries the sha256
  of its content. A file that cannot be read (truncated, flipped bytes,
  garbage, empty), whose checksum does not match (a value altered after the
  fact), whose entries have the wrong types or whose stored settings do not
  match its name is reported with a :class:`RuntimeWarning` naming the file,
  deleted and computed again; it never stops the run.
* **Resumed rows are fresh rows.** A result is stored with a description
  of its types, so a resumed row holds exactly what the session returned:
  Python ``float``/``int``/``bool``/``str``/``None`` stay Python values,
  numpy scalars keep their dtype (``np.float32`` stays ``np.float32``),
  arrays keep dtype and shape (a 0-d array stays an array), lists and tuples
  (nested, of any of these) stay lists and tuples. Anything else (a dict, an
  object) is refused with a :class:`TypeError`, with or without a cache.
* **Contained.** A ``fingerprint`` is a strict name (letters, digits and
  ``._+-``, starting with a letter or digit, at most 80 characters); the
  session folder must resolve to a direct child of ``cache_dir`` (a symlink
  leading elsewhere is refused), and session files are named by their hex
  key only.
* **No leftovers.** Files are written through
  :func:`lfdtext.persistence.atomic_write` (a temporary file in the same
  folder, flushed, fsynced, renamed) while holding an advisory lock on the
  temporary file; a temporary file left by a killed writer (unlocked) is
  removed by the next run (:func:`remove_abandoned_temporaries`).
* **Workers end with their parent.** Each joblib (loky) worker process
  watches its parent (:data:`PARENT_POLL_SECONDS`) and exits once the parent
  is gone, even after ``kill -9``, so no orphaned worker keeps computing;
  loky's resource trackers then end too. Measured: ``kill -9`` of a parent
  with ``n_jobs=2`` (both workers inside a session) left no process after
  0.15-1.03 s, on 2 cores at load average 12 (without the watch, all four
  were still running 15 s later). A worker still starting up when its
  parent dies exits as soon as its start-up is over.

The session function must be importable by the workers (defined in a module,
not in a notebook cell or ``__main__``, for processes and Dask) and must not
depend on global state.
"""
from __future__ import annotations

import hashlib
import importlib
import io
import json
import os
import re
import threading
import time
import warnings
import zipfile
from pathlib import Path
from types import ModuleType
from typing import IO, Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from lfdtext.persistence import atomic_write, check_npy_member, source_digest

try:   # advisory locks tell a live writer's temporary file from an abandoned one
    fcntl: ModuleType | None = importlib.import_module("fcntl")
except ImportError:   # pragma: no cover - not on POSIX
    fcntl = None

__all__ = ["run_grid", "expand_grid", "session_seed", "session_key", "code_fingerprint",
           "session_folder", "check_fingerprint", "locked_atomic_write",
           "remove_abandoned_temporaries"]

_FORMAT = 2
#: A fingerprint: a file name that cannot be ``.``, ``..``, hidden or contain a separator.
_FINGERPRINT = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,79}")
#: Entries of a session file: its description, its checksum and its arrays.
_ENTRY = re.compile(r"(__meta__|__sha256__|a[0-9]{1,6})\.npy")
#: Largest session file read back (bytes): far above any session's results.
_MAX_FILE_BYTES = 1 << 30
#: Age (s) below which an unlocked temporary file is left alone: it may have
#: just been created by a writer that has not taken its lock yet (a gap of
#: microseconds; 5 s leaves room for a stalled, heavily loaded machine).
TEMP_GRACE_SECONDS = 5.0
#: Without advisory locks (not POSIX), the age after which a temporary file is abandoned.
TEMP_MAX_AGE_SECONDS = 600.0


def expand_grid(axes: Mapping[str, Sequence[Any]], *, repeats: int | None = None,
                repeat_key: str = "repeat") -> list[dict[str, Any]]:
    """All combinations of the values of ``axes`` (in the given key order, last key fastest).

    Parameters
    ----------
    axes : mapping of str to sequence
        The values of each setting.
    repeats : int, optional
        Add a setting ``repeat_key`` running over ``range(repeats)``, so that
        each combination is run ``repeats`` times with different seeds.
    repeat_key : str, default "repeat"

    Returns
    -------
    list of dict

    Raises
    ------
    ValueError
        If an axis is empty, ``repeats`` < 1, or ``repeat_key`` is already
        an axis.
    """
    items = [(str(k), list(v)) for k, v in axes.items()]
    for k, v in items:
        if not v:
            raise ValueError(f"axis {k!r} of the grid has no values")
    if repeats is not None:
        if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
            raise ValueError(f"repeats must be an int >= 1, got {repeats!r}")
        if repeat_key in axes:
            raise ValueError(f"repeat_key {repeat_key!r} is already an axis of the grid")
        items.append((repeat_key, list(range(repeats))))
    points: list[dict[str, Any]] = [{}]
    for k, values in items:
        points = [{**p, k: v} for p in points for v in values]
    return points


def _canonical(params: Mapping[str, Any]) -> str:
    try:
        return json.dumps(_plain(dict(params)), sort_keys=True, separators=(",", ":"),
                          allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"grid point {params!r} is not JSON-serialisable ({exc})") from None


def _plain(value: Any) -> Any:
    """numpy scalars and tuples -> plain JSON types."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def session_key(params: Mapping[str, Any], seed: int = 0) -> str:
    """Hex SHA-256 of a grid point's canonical JSON and the grid's seed (the cache file's name)."""
    text = f"{_FORMAT}|{int(seed)}|{_canonical(params)}"
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def code_fingerprint() -> str:
    """The default ``fingerprint`` of :func:`run_grid`: ``"src-"`` and 16 hex digits of
    :func:`lfdtext.persistence.source_digest` (which covers the version string too)."""
    return f"src-{source_digest()[:16]}"


def session_seed(params: Mapping[str, Any], seed: int = 0) -> int:
    """The seed of one session: a function of the grid's seed and the point's settings only.

    ``SeedSequence(seed, spawn_key=<words of the settings' SHA-256>)``
    generates one 32-bit word, usable as any library's ``random_state``.
    """
    digest = hashlib.sha256(_canonical(params).encode("utf-8")).digest()
    words = tuple(int.from_bytes(digest[i:i + 4], "little") for i in range(0, 32, 4))
    ss = np.random.SeedSequence(int(seed), spawn_key=words)
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def check_fingerprint(fingerprint: Any) -> str:
    """``fingerprint`` if it is a safe folder name, else an error.

    A fingerprint is 1 to 80 characters among letters, digits and ``._+-``,
    the first a letter or digit: never ``.``, ``..``, a hidden name or a path.

    Raises
    ------
    TypeError
        If ``fingerprint`` is not a str.
    ValueError
        If it is empty or breaks the rule above.
    """
    if not isinstance(fingerprint, str):
        raise TypeError(f"fingerprint must be a str, got {type(fingerprint).__name__}")
    if not _FINGERPRINT.fullmatch(fingerprint):
        raise ValueError(f"fingerprint must be 1 to 80 letters, digits or '._+-' starting with a "
                         f"letter or digit (a plain folder name), got {fingerprint!r}")
    return fingerprint


def session_folder(cache_dir: str | os.PathLike, fingerprint: str | None = None) -> Path:
    """The folder of ``cache_dir`` that holds the sessions computed by this code.

    Its name is ``fingerprint`` (default :func:`code_fingerprint`), checked
    by :func:`check_fingerprint`.

    Raises
    ------
    TypeError, ValueError
        For a bad ``fingerprint`` (:func:`check_fingerprint`).
    ValueError
        If the folder exists but resolves outside ``cache_dir`` (a symlink
        leading elsewhere).
    """
    tag = code_fingerprint() if fingerprint is None else check_fingerprint(fingerprint)
    root = Path(cache_dir)
    folder = root / tag
    if folder.resolve().parent != root.resolve():
        raise ValueError(f"cache_dir: the session folder {str(folder)!r} resolves to "
                         f"{str(folder.resolve())!r}, outside {str(root.resolve())!r}")
    return folder


# ------------------------------------------------------------------ temporary files
def locked_atomic_write(path: str | os.PathLike, write_fn: Callable[[IO[bytes]], Any]) -> Path:
    """:func:`lfdtext.persistence.atomic_write`, holding an advisory lock on the temporary file.

    The lock (``flock``, released by the system when the writer ends, even
    by ``kill -9``) tells :func:`remove_abandoned_temporaries` that the
    writer is alive.
    """
    def locked(fh: IO[bytes]) -> None:
        if fcntl is not None:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        write_fn(fh)

    return atomic_write(path, locked)


def _abandoned(path: Path, now: float) -> bool:
    """Whether the temporary file ``path`` was left by a writer that is gone."""
    try:
        age = now - path.stat().st_mtime
        if age < TEMP_GRACE_SECONDS:
            return False
        if fcntl is None:
            return age > TEMP_MAX_AGE_SECONDS
        with open(path, "rb") as fh:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:   # locked: its writer is still at work
                return False
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
        return True
    except OSError:   # gone already (renamed by its writer or removed by another run)
        return False


def remove_abandoned_temporaries(folder: str | os.PathLike, patterns: Sequence[str]
                                 ) -> list[Path]:
    """Delete the temporary files of ``folder`` matching ``patterns`` whose writer is gone.

    A temporary file is abandoned when no process holds its lock
    (:func:`locked_atomic_write`) and it is at least
    :data:`TEMP_GRACE_SECONDS` old (a writer takes its lock right after
    creating the file); without advisory locks, when it is older than
    :data:`TEMP_MAX_AGE_SECONDS`.

    Returns
    -------
    list of Path
        The files removed.
    """
    root, now = Path(folder), time.time()
    removed: list[Path] = []
    if not root.is_dir():
        return removed
    for pattern in patterns:
        for path in root.glob(pattern):
            if path.is_file() and not path.is_symlink() and _abandoned(path, now):
                try:
                    path.unlink()
                    removed.append(path)
                except FileNotFoundError:
                    pass
    return removed


#: Temporary files of a session folder (``.<key>.npz.<random>.tmp`` from
#: :func:`lfdtext.persistence.atomic_write`, ``<key>.<random>.tmp`` from earlier versions).
_SESSION_TEMPS = ("*.tmp",)


# ------------------------------------------------------------------ result types
_PLAIN = (type(None), bool, int, float, str)   # JSON keeps each of them exactly
_ARRAY_KINDS = "biufcUS"


def _encode(value: Any, arrays: dict[str, np.ndarray], where: str) -> dict[str, Any]:
    """Describe ``value`` in JSON, its arrays and numpy scalars moved to ``arrays``."""
    kind = type(value)
    if kind in _PLAIN:   # floats too: JSON writes repr (exact), NaN and Infinity included
        return {"t": "py", "v": value}
    if kind is np.ndarray or (isinstance(value, np.generic) and kind is value.dtype.type):
        if value.dtype.kind not in _ARRAY_KINDS:
            raise TypeError(f"session result {where} holds {value.dtype} values; it is not a "
                            "number, string or array of numbers, booleans or strings")
        name = f"a{len(arrays)}"
        arrays[name] = np.asarray(value)
        return {"t": "ndarray" if kind is np.ndarray else "numpy", "k": name,
                "dtype": value.dtype.str, "shape": list(np.shape(value))}
    if kind in (list, tuple):
        if all(type(v) in _PLAIN for v in value):
            return {"t": kind.__name__, "plain": list(value)}
        return {"t": kind.__name__,
                "v": [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(value)]}
    raise TypeError(f"session result {where} is a {kind.__name__}: it is not a number, string "
                    "or array (or a list or tuple of them)")


def _decode(desc: Any, arrays: Mapping[str, np.ndarray]) -> Any:
    """The value :func:`_encode` described as ``desc`` (ValueError if ``desc`` is damaged)."""
    if not isinstance(desc, dict) or not isinstance(desc.get("t"), str):
        raise ValueError(f"damaged type description {desc!r}")
    kind = desc["t"]
    if kind == "py" and type(desc.get("v")) in _PLAIN:
        return desc["v"]
    if kind in ("ndarray", "numpy") and desc.get("k") in arrays:
        a = arrays[desc["k"]]
        if a.dtype.kind not in _ARRAY_KINDS or a.dtype.str != desc.get("dtype") \
                or list(a.shape) != desc.get("shape") or (kind == "numpy" and a.ndim != 0):
            raise ValueError(f"entry {desc['k']!r} is {a.dtype} of shape {a.shape}, not the "
                             f"{kind} described ({desc.get('dtype')}, {desc.get('shape')})")
        return a if kind == "ndarray" else a[()]
    if kind in ("list", "tuple"):
        make = list if kind == "list" else tuple
        if isinstance(desc.get("plain"), list) and all(type(v) in _PLAIN for v in desc["plain"]):
            return make(desc["plain"])
        if isinstance(desc.get("v"), list):
            return make(_decode(d, arrays) for d in desc["v"])
    raise ValueError(f"damaged type description {desc!r}")


def _checked_result(result: Mapping[str, Any]) -> tuple[list, dict[str, np.ndarray]]:
    """The type descriptions ``[[key, desc], ...]`` and the arrays of a session's result."""
    arrays: dict[str, np.ndarray] = {}
    described = []
    for key, value in result.items():
        if type(key) is not str:
            raise TypeError(f"session result keys must be str, got {key!r}")
        described.append([key, _encode(value, arrays, repr(key))])
    return described, arrays


# ------------------------------------------------------------------ session files
def _digest(entries: Mapping[str, np.ndarray]) -> str:
    """sha256 of the entries of a session file (names, dtypes, shapes and bytes)."""
    h = hashlib.sha256()
    for name in sorted(entries):
        a = np.ascontiguousarray(entries[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _write_session(path: Path, params: Mapping[str, Any], seed: int,
                   result: Mapping[str, Any]) -> None:
    described, arrays = _checked_result(result)
    meta = json.dumps({"format": _FORMAT, "params": _canonical(params), "seed": int(seed),
                       "result": described}, ensure_ascii=True)
    # Any: numpy's stub types every keyword of savez as its allow_pickle flag
    entries: dict[str, Any] = {"__meta__": np.asarray(meta), **arrays}
    entries["__sha256__"] = np.asarray(_digest(entries))
    buf = io.BytesIO()
    np.savez(buf, **entries)
    locked_atomic_write(path, lambda fh: fh.write(buf.getbuffer()))


def _load_entries(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a session file, every size and CRC checked before reading."""
    if path.is_symlink() or not path.is_file():
        raise ValueError("not a regular file")
    size = path.stat().st_size
    if size > _MAX_FILE_BYTES:
        raise ValueError(f"{size} bytes, more than the {_MAX_FILE_BYTES} a session file holds")
    raw = path.read_bytes()
    entries = {}
    with zipfile.ZipFile(io.BytesIO(raw)) as zf:
        infos = zf.infolist()
        for info in infos:
            if not _ENTRY.fullmatch(info.filename) or info.compress_type != zipfile.ZIP_STORED \
                    or info.file_size > size:
                raise ValueError(f"unexpected entry {info.filename!r}")
        bad = zf.testzip()
        if bad is not None:
            raise ValueError(f"entry {bad!r} fails its CRC")
        for info in infos:
            check_npy_member(zf, info)
            with zf.open(info) as fh:
                entries[info.filename[:-4]] = np.lib.format.read_array(fh, allow_pickle=False)
    return entries


def _verified_result(entries: Mapping[str, np.ndarray], params: Mapping[str, Any],
                     seed: int) -> dict[str, Any]:
    """The result a session file holds, after its checksum, settings and types are checked."""
    stored = entries.get("__sha256__")
    if stored is None or stored.shape != () or stored.dtype.kind != "U":
        raise ValueError("no checksum")
    if str(stored) != _digest({k: v for k, v in entries.items() if k != "__sha256__"}):
        raise ValueError("the checksum does not match the content (altered or damaged)")
    meta_entry = entries.get("__meta__")
    if meta_entry is None or meta_entry.shape != () or meta_entry.dtype.kind != "U":
        raise ValueError("no description")
    meta = json.loads(str(meta_entry))
    if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
        raise ValueError("another file format")
    if meta.get("params") != _canonical(params) or meta.get("seed") != int(seed):
        raise ValueError("stored settings differ")
    described = meta.get("result")
    if not isinstance(described, list) or not all(
            isinstance(d, list) and len(d) == 2 and isinstance(d[0], str) for d in described):
        raise ValueError("damaged result description")
    arrays = {k: v for k, v in entries.items() if not k.startswith("__")}
    return {key: _decode(desc, arrays) for key, desc in described}


def _read(path: Path, params: Mapping[str, Any], seed: int) -> dict[str, Any] | None:
    """The result a session file holds, or None (with a warning, the file removed) if it is
    damaged, altered or not this point's. Any failure to read it counts as damage."""
    try:
        return _verified_result(_load_entries(path), params, seed)
    except Exception as exc:   # noqa: BLE001 - zipfile and numpy raise many kinds on damage
        warnings.warn(f"corrupt session file {str(path)!r} ({type(exc).__name__}: {exc}); "
                      "recomputing it", RuntimeWarning, stacklevel=4)
        try:
            path.unlink()
        except OSError:   # gone already, or not a file: writing it again will tell
            pass
        return None


# ------------------------------------------------------------------ running
def _run_one(session: Callable, params: dict[str, Any], seed: int) -> dict[str, Any]:
    result = session(dict(params), seed)
    if not isinstance(result, Mapping):
        raise TypeError(f"a session must return a dict, got {type(result).__name__}")
    clash = set(result) & (set(params) | {"seed"})
    if clash:
        raise ValueError(f"session results {sorted(clash)} clash with the grid's settings")
    _checked_result(result)   # refuse what could not be stored, cache or not
    return dict(result)


def _run_indexed(i: int, session: Callable, params: dict[str, Any], seed: int
                 ) -> tuple[int, dict[str, Any]]:
    return i, _run_one(session, params, seed)


#: How often (s) a worker process checks that the process that started it is alive
#: (a ``getppid`` call: no measurable cost; the delay after a parent's death is at most this).
PARENT_POLL_SECONDS = 0.5


def _parent_alive(parent_pid: int, direct: bool) -> bool:
    if direct:   # an orphan is adopted by another process: its parent pid changes
        return os.getppid() == parent_pid
    try:
        os.kill(parent_pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # alive, owned by someone else
        return True
    return True


def _watch_parent(parent_pid: int) -> None:
    """Initializer of the joblib workers: end this process once ``parent_pid`` is gone.

    A daemon thread polls every :data:`PARENT_POLL_SECONDS` and calls
    :func:`os._exit` when the parent has died (``kill -9`` included), so no
    orphaned worker keeps computing. Nothing is done in the parent itself
    (thread and sequential backends).
    """
    if os.getpid() == parent_pid:
        return
    direct = os.getppid() == parent_pid
    if not _parent_alive(parent_pid, direct):
        os._exit(1)

    def watch() -> None:
        while _parent_alive(parent_pid, direct):
            time.sleep(PARENT_POLL_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="lfdtext-parent-watch", daemon=True).start()


def _progress(total: int, initial: int, progress: bool, desc: str | None) -> Any:
    if progress:
        from tqdm.auto import tqdm
    else:   # tqdm.auto warns on import in a notebook without ipywidgets
        from tqdm import tqdm

    return tqdm(total=total, initial=initial, disable=not progress, desc=desc, leave=False)


def run_grid(session: Callable[[dict[str, Any], int], Mapping[str, Any]],
             grid: Iterable[Mapping[str, Any]], *, seed: int = 0, n_jobs: int = 1,
             dask_address: str | None = None, client: Any = None,
             cache_dir: str | os.PathLike | None = None, progress: bool = True,
             desc: str | None = None, fingerprint: str | None = None) -> list[dict[str, Any]]:
    """Run ``session`` at every point of ``grid``; one row per point, in grid order.

    Parameters
    ----------
    session : callable
        ``session(params, seed) -> dict`` (see the module notes).
    grid : iterable of dict
        The grid points (e.g. from :func:`expand_grid`); distinct points.
    seed : int, default 0
        The grid's seed (>= 0); each session's seed is :func:`session_seed`.
    n_jobs : int, default 1
        joblib workers (processes; -1 for all cores). Ignored with Dask.
    dask_address : str, optional
        Address of a Dask ``distributed`` scheduler (``"tcp://host:8786"``);
        a client is opened and closed here.
    client : distributed.Client, optional
        An open client (e.g. on a ``LocalCluster``). Not with ``dask_address``.
    cache_dir : path, optional
        Folder of the finished sessions (created if missing); without it
        nothing is kept on disk.
    progress : bool, default True
        Show a tqdm progress bar.
    desc : str, optional
        The progress bar's label.
    fingerprint : str, optional
        Tag of the code that computes the sessions, part of every cache
        file's name; by default :func:`code_fingerprint`. Sessions stored
        under another tag are not reused. A plain folder name
        (:func:`check_fingerprint`).

    Returns
    -------
    list of dict
        ``{**params, "seed": session_seed, **result}`` for each point.

    Raises
    ------
    ValueError
        For repeated grid points, a bad ``n_jobs`` / ``seed`` /
        ``fingerprint``, both ``dask_address`` and ``client``, a session
        folder resolving outside ``cache_dir``, or a result key equal to a
        setting.
    TypeError
        If ``session`` is not callable, a point is not JSON-serialisable or a
        result is not a dict (str keys) of numbers, strings, arrays and lists
        or tuples of them (module notes).

    Warns
    -----
    RuntimeWarning
        Naming each damaged or altered session file (it is recomputed), and
        the folders of sessions computed by other code.
    Exception
        Whatever a session raises; the sessions finished before it are kept
        in ``cache_dir``.
    """
    _check_arguments(session, seed, n_jobs, dask_address, client, fingerprint)
    points = [dict(p) for p in grid]
    keys = [session_key(p, seed) for p in points]
    if len(set(keys)) != len(keys):
        raise ValueError("the grid holds repeated points (add a 'repeat' setting to run a point "
                         "several times)")
    seeds = [session_seed(p, seed) for p in points]
    folder = None if cache_dir is None else _open_folder(Path(cache_dir), fingerprint)
    results: list[dict[str, Any] | None] = ([None] * len(points) if folder is None
                                            else _resume(folder, points, keys, seeds))
    todo = [i for i, r in enumerate(results) if r is None]

    def finish(i: int, result: dict[str, Any]) -> None:
        if folder is not None:
            _write_session(folder / f"{keys[i]}.npz", points[i], seeds[i], result)
        results[i] = result

    bar = _progress(len(points), len(points) - len(todo), progress, desc)
    try:
        if todo and (dask_address is not None or client is not None):
            _run_dask(session, points, seeds, todo, finish, bar, dask_address, client)
        elif todo:
            _run_joblib(session, points, seeds, todo, finish, bar, int(n_jobs))
    finally:
        bar.close()
    finished = [r for r in results if r is not None]
    assert len(finished) == len(points)   # a session that failed has raised
    return [{**p, "seed": s, **r} for p, s, r in zip(points, seeds, finished)]


def _check_arguments(session: Any, seed: Any, n_jobs: Any, dask_address: str | None,
                     client: Any, fingerprint: str | None) -> None:
    if not callable(session):
        raise TypeError(f"session must be callable, got {type(session).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, (int, np.integer)) or n_jobs == 0 \
            or n_jobs < -1:
        raise ValueError(f"n_jobs must be a positive int or -1, got {n_jobs!r}")
    if dask_address is not None and client is not None:
        raise ValueError("give either dask_address or client, not both")
    if fingerprint is not None:
        check_fingerprint(fingerprint)


def _resume(folder: Path, points: list[dict[str, Any]], keys: list[str], seeds: list[int]
            ) -> list[dict[str, Any] | None]:
    """The stored result of each point (None where there is none, or it was damaged)."""
    results: list[dict[str, Any] | None] = [None] * len(points)
    for i, (p, k, s) in enumerate(zip(points, keys, seeds)):
        path = folder / f"{k}.npz"
        if path.exists() or path.is_symlink():
            results[i] = _read(path, p, s)
    return results


def _open_folder(root: Path, fingerprint: str | None) -> Path:
    """The session folder of ``root`` (created), its abandoned temporary files removed and
    the folders of other code named in a warning."""
    folder = session_folder(root, fingerprint)
    folder.mkdir(parents=True, exist_ok=True)
    folder = session_folder(root, fingerprint)   # checked again, now that it exists
    remove_abandoned_temporaries(folder, _SESSION_TEMPS)
    stale = sorted(d.name for d in root.iterdir()
                   if d.is_dir() and d.name != folder.name and any(d.glob("*.npz")))
    if stale:
        warnings.warn(f"sessions in {root} from other code ({', '.join(stale)}) are not "
                      f"reused; this code's sessions go to {folder.name}", RuntimeWarning,
                      stacklevel=3)
    return folder


def _run_joblib(session: Callable, points: list[dict[str, Any]], seeds: list[int],
                todo: list[int], finish: Callable[[int, dict[str, Any]], None], bar: Any,
                n_jobs: int) -> None:
    if n_jobs == 1:
        for i in todo:
            finish(i, _run_one(session, points[i], seeds[i]))
            bar.update(1)
        return
    from joblib import Parallel, delayed

    # the initializer reaches loky's worker processes; other backends ignore it
    parallel = Parallel(n_jobs=n_jobs, return_as="generator_unordered",
                        initializer=_watch_parent, initargs=(os.getpid(),))
    jobs = (delayed(_run_indexed)(i, session, points[i], seeds[i]) for i in todo)
    for i, result in parallel(jobs):
        finish(i, result)
        bar.update(1)


def _run_dask(session: Callable, points: list[dict[str, Any]], seeds: list[int],
              todo: list[int], finish: Callable[[int, dict[str, Any]], None], bar: Any,
              address: str | None, client: Any) -> None:
    from lfdtext._extras import require
    distributed = require("distributed", "cluster")   # pip install "lfdtext[cluster]"
    Client, as_completed = distributed.Client, distributed.as_completed

    own = client is None
    if own:
        client = Client(address)
    try:
        futures = {client.submit(_run_one, session, points[i], seeds[i], pure=False): i
                   for i in todo}
        try:
            for fut in as_completed(futures):
                finish(futures[fut], fut.result())
                bar.update(1)
        finally:
            client.cancel(list(futures))
    finally:
        if own:
            client.close()
