"""Loaders for the data sets shipped in ``data/``, each checked against its sha256.

The files live in the repository's ``data/`` folder (each with a README giving
its provenance and licence), which is installed as the package
``lfdtext.data``: they are found through :mod:`importlib.resources`, in a
wheel as in a checkout (``pip install -e .``). Set the environment variable
``LFDTEXT_DATA`` to use a copy elsewhere. Every loader verifies the file's
checksum before reading it and never unpickles anything.
"""
from __future__ import annotations

import hashlib
import importlib.resources
import json
import os
from functools import lru_cache
from pathlib import Path
from typing import overload

import numpy as np

from lfdtext.validation import check_int

__all__ = [
    "DataFileError",
    "data_dir",
    "data_path",
    "load_letters2d",
    "LETTERS2D_DT",
    "load_sarcos",
    "sarcos_split",
    "load_hanzi",
    "load_hanzi_medians",
    "hanzi_archive",
    "iiwa_urdf_path",
    "iiwa_model_dir",
    "POEM_TAUGHT",
    "POEM_GENERATED",
]

#: sha256 of every shipped data file, relative to the data folder.
CHECKSUMS: dict[str, str] = {
    "charfreq/char_freq.tsv": "7c93c50a9c720f61b167c2d7367fbe6ecaea22742d8c74bd217bc5c6c2f86da7",
    "hanzi/medians.npz": "8efbe7311a35504379dcddef335eff3f06e35b2d6b9cdeb19ec0bcba40a57f04",
    "hanzi/poem.json": "e60d30d705e9d59a604a30c688329c9c63b3aa65e60b428ce717d25950f9dcc6",
    "letters2d/letters2d.npz": "597e0980149d68a9f2bfc18deda78df78f413db4e8e6aa5ed4cf2aad969071aa",
    "robots/kuka_iiwa/meshes/link_0.mtl": "6e35bcf7fe06b2a05c3c8e8456c4b14d41728cb454a2aa426833a2c504baf3aa",
    "robots/kuka_iiwa/meshes/link_0.obj": "e495e8fe803853bbb65938ffcff870d901f789362057973936fc8fd43d307050",
    "robots/kuka_iiwa/meshes/link_0.stl": "541e131185c398ba4562f94ddf988ec349cf50b78c07ddef0bce22b55f0292d3",
    "robots/kuka_iiwa/meshes/link_1.mtl": "6e35bcf7fe06b2a05c3c8e8456c4b14d41728cb454a2aa426833a2c504baf3aa",
    "robots/kuka_iiwa/meshes/link_1.obj": "75c9b665dd044f61906c673c8d998a05b089b4ec33004789e2f0ede4fccee0ef",
    "robots/kuka_iiwa/meshes/link_1.stl": "9539f9491e1abf7c01e8abae5eaba878771e4a3ada41e76ebeb39cce922d2818",
    "robots/kuka_iiwa/meshes/link_2.mtl": "6e35bcf7fe06b2a05c3c8e8456c4b14d41728cb454a2aa426833a2c504baf3aa",
    "robots/kuka_iiwa/meshes/link_2.obj": "faa936a81988397e0f13b5cfe8e9d567f2b11253d70509ea2686cf4c577ffb35",
    "robots/kuka_iiwa/meshes/link_2.stl": "75d61826aa89de769935eafca2da207d51f5b0e72dbd52758e46ba6835e9206e",
    "robots/kuka_iiwa/meshes/link_3.mtl": "6e35bcf7fe06b2a05c3c8e8456c4b14d41728cb454a2aa426833a2c504baf3aa",
    "robots/kuka_iiwa/meshes/link_3.obj": "28cb1d299f91ca112cc922ed175746d93c69523cd2dbc0d8853b8d65d90706e5",
    "robots/kuka_iiwa/meshes/link_3.stl": "88aa914d0396e8ec0b744c98f71264062e5a3d8c5eedcd0f6c124c7c5ce2545b",
    "robots/kuka_iiwa/meshes/link_4.mtl": "6e35bcf7fe06b2a05c3c8e8456c4b14d41728cb454a2aa426833a2c504baf3aa",
    "robots/kuka_iiwa/meshes/link_4.obj": "72d770418620ddaf689d3bd48936231560b92b952ae9761e03070bbe98c2146a",
    "robots/kuka_iiwa/meshes/link_4.stl": "505815a8ee3175103e748566ad3257e77abd9823055898147493d4d20946faf8",
    "robots/kuka_iiwa/meshes/link_5.mtl": "6e35bcf7fe06b2a05c3c8e8456c4b14d41728cb454a2aa426833a2c504baf3aa",
    "robots/kuka_iiwa/meshes/link_5.obj": "18125b239be2b56a1733812717dbbbcf70f15121f21a3bb845a3bbb228d35bc8",
    "robots/kuka_iiwa/meshes/link_5.stl": "e26c3cbefa46e24ed02cc0dfe86bc7c89e53675623f8fee007d7860a48d2fa80",
    "robots/kuka_iiwa/meshes/link_6.mtl": "6e35bcf7fe06b2a05c3c8e8456c4b14d41728cb454a2aa426833a2c504baf3aa",
    "robots/kuka_iiwa/meshes/link_6.obj": "fce98398a502844137c5d73e6526121932c5d5c554677582a459191a5495cbe8",
    "robots/kuka_iiwa/meshes/link_6.stl": "f29869219bdf92a0bac2004aaab5ec22e645fedfb0fc5d4776b663fab1b22f37",
    "robots/kuka_iiwa/meshes/link_7.mtl": "6e35bcf7fe06b2a05c3c8e8456c4b14d41728cb454a2aa426833a2c504baf3aa",
    "robots/kuka_iiwa/meshes/link_7.obj": "8256c76e8703ab92a92289cdecf281c743d9054e0c50ad61202ce35fdf332d76",
    "robots/kuka_iiwa/meshes/link_7.stl": "13a2c25ba8a1ae6b6d5d1c13b6f58bb8ce76ce5b61403698ddc9281edc139645",
    "robots/kuka_iiwa/model.urdf": "5c13c5b4bb88b5265223e0ec9a7706cbf81e9bb21cc0e18534273755a041788c",
    "sarcos/sarcos.npz": "794259eb8cbf2cdaed8f8fda82e1a4fe868e06b1b44dec69a8dc5e784fcc8024",
}

#: The first half of the poem (taught by demonstration) and the second (generated).
POEM_TAUGHT = "一去二三里烟村四五家"
POEM_GENERATED = "亭台六七座八九十枝花"

LETTERS = tuple("ABCDEFGHIJKLMNOPQRSTUVWXYZ")

#: Sampling period of the 2-D letters demonstrations, in seconds.
LETTERS2D_DT = 0.01


class DataFileError(FileNotFoundError):
    """A shipped data file is missing or does not match its checksum."""


def data_dir() -> Path:
    """The folder holding the data sets: ``$LFDTEXT_DATA`` if set, else the package ``lfdtext.data``.

    Raises
    ------
    DataFileError
        If the package's files are not on the file system (e.g. imported from
        a zip archive) and ``$LFDTEXT_DATA`` is not set.
    """
    env = os.environ.get("LFDTEXT_DATA")
    if env:
        return Path(env)
    root = importlib.resources.files("lfdtext.data")
    if not isinstance(root, Path):
        raise DataFileError(f"the data files of lfdtext are not on the file system ({root}); "
                            "install the package unpacked or set $LFDTEXT_DATA to a copy of them")
    return root


@lru_cache(maxsize=None)
def _sha256_matches(path: str, size: int, mtime_ns: int, expected: str) -> bool:
    # keyed on size and mtime so that a file changed on disk is hashed again
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest() == expected


def data_path(relative: str) -> Path:
    """Absolute path of a shipped data file after checking its sha256.

    Parameters
    ----------
    relative : str
        Path below the data folder, e.g. ``"sarcos/sarcos.npz"``.

    Raises
    ------
    DataFileError
        If the file is missing or its checksum differs from the recorded one.
    """
    if relative not in CHECKSUMS:
        raise ValueError(f"relative must name a shipped data file, got {relative!r}")
    path = data_dir() / relative
    if not path.is_file():
        raise DataFileError(
            f"data file {path} is missing; the package lfdtext.data (the repository's data/ "
            "folder) or $LFDTEXT_DATA must hold it"
        )
    stat = path.stat()
    if not _sha256_matches(str(path), stat.st_size, stat.st_mtime_ns, CHECKSUMS[relative]):
        raise DataFileError(
            f"data file {path} is corrupted: its sha256 differs from {CHECKSUMS[relative]}"
        )
    return path


@overload
def load_letters2d(letter: None = None) -> dict[str, np.ndarray]: ...
@overload
def load_letters2d(letter: str) -> np.ndarray: ...
def load_letters2d(letter: str | None = None) -> dict[str, np.ndarray] | np.ndarray:
    """Real 2-D handwriting demonstrations (PbDlib "2Dletters", GPL v3).

    Parameters
    ----------
    letter : str, optional
        One of ``"A"`` ... ``"Z"``. If given, return that letter's positions.

    Returns
    -------
    ndarray of shape (n_demos, 200, 2) or dict
        With ``letter``: the pen positions of all its demonstrations (time step
        0.01 s). Without: a dict ``{"A_x": ..., "A_dx": ..., "A_ddx": ..., ...}``.
    """
    path = data_path("letters2d/letters2d.npz")
    if letter is not None:
        if not isinstance(letter, str) or letter.upper() not in LETTERS:
            raise ValueError(f"letter must be one of 'A'...'Z', got {letter!r}")
        with np.load(path, allow_pickle=False) as d:
            return d[f"{letter.upper()}_x"].copy()
    with np.load(path, allow_pickle=False) as d:
        return {k: d[k].copy() for k in d.files}


def load_sarcos() -> tuple[np.ndarray, np.ndarray]:
    """The real SARCOS inverse-dynamics data (official test set, 4449 rows).

    Returns
    -------
    X : ndarray of shape (4449, 21)
        Joint positions (0:7), velocities (7:14), accelerations (14:21).
    Y : ndarray of shape (4449, 7)
        Joint torques.

    Notes
    -----
    Only the official *test* set is public in a redistributable size; code that
    needs training data splits these rows and says so.
    """
    path = data_path("sarcos/sarcos.npz")
    with np.load(path, allow_pickle=False) as d:
        return d["X_test"].copy(), d["Y_test"].copy()


def sarcos_split(n_test: int = 1000,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split the SARCOS rows into a training pool and held-out test rows.

    The split is fixed by ``seed``: the chapters of Part III draw their
    training sets from ``pool`` and score every model on the same ``test``
    rows.

    Parameters
    ----------
    n_test : int, default 1000
        Number of held-out rows.
    seed : int, default 0
        Seed of the fixed permutation.

    Returns
    -------
    X : ndarray of shape (4449, 21)
        Joint positions, velocities, accelerations.
    Y : ndarray of shape (4449, 7)
        Joint torques.
    pool : ndarray of int
        Row indices training sets are drawn from.
    test : ndarray of int
        Held-out row indices.
    """
    X, Y = load_sarcos()
    n_test = check_int(n_test, "n_test", minimum=1, maximum=len(X) - 100)
    perm = np.random.default_rng(seed).permutation(len(X))
    return X, Y, np.sort(perm[n_test:]), np.sort(perm[:n_test])



def load_hanzi(chars: str | None = None) -> dict[str, list[np.ndarray]]:
    """Stroke medians of the poem's 20 characters (Make Me a Hanzi, Arphic PL).

    Parameters
    ----------
    chars : str, optional
        Characters to return (default: all 20, in poem order).

    Returns
    -------
    dict
        character -> list of strokes in writing order, each an (n_points, 2)
        float array in the glyph frame (1024 box, y up, top-left at (0, 900)).
    """
    path = data_path("hanzi/poem.json")
    with open(path, encoding="utf-8") as fh:
        raw = json.load(fh)
    keys = list(raw) if chars is None else list(chars)
    out = {}
    for c in keys:
        if c not in raw:
            raise ValueError(f"chars: no stroke data for {c!r} in the poem set; "
                             "use load_hanzi_medians for other characters")
        out[c] = [np.asarray(m, dtype=float) for m in raw[c]["medians"]]
    return out


@lru_cache(maxsize=2)
def _hanzi_archive_read(path: str, size: int, mtime_ns: int
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    with np.load(path, allow_pickle=False) as d:
        arrays = (d["chars"], d["char_stroke_start"], d["stroke_point_start"], d["points"])
    for a in arrays:
        a.flags.writeable = False       # shared by every caller in this process
    return arrays


def hanzi_archive() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The arrays of ``data/hanzi/medians.npz``, read once per process (read-only).

    Returns ``(chars, char_stroke_start, stroke_point_start, points)``:
    character ``chars[i]`` has strokes ``char_stroke_start[i]`` up to
    ``char_stroke_start[i + 1]``, and stroke ``s`` the points
    ``points[stroke_point_start[s]:stroke_point_start[s + 1]]``. The file is
    read again when its size or modification time changes (and its
    checksum is checked as by :func:`lfdtext.datasets.data_path`).
    """
    path = data_path("hanzi/medians.npz")
    stat = path.stat()
    return _hanzi_archive_read(str(path), stat.st_size, stat.st_mtime_ns)


def load_hanzi_medians(char: str) -> list[np.ndarray]:
    """Stroke medians of any of the 9,574 characters in ``data/hanzi/medians.npz``.

    Raises
    ------
    ValueError
        If ``char`` is not a single character or has no data.
    """
    if not isinstance(char, str) or len(char) != 1:
        raise ValueError(f"char must be a single character, got {char!r}")
    chars, cs, ps, pts = hanzi_archive()
    i = int(np.searchsorted(chars, char))
    if i >= chars.size or chars[i] != char:
        raise ValueError(f"char {char!r} has no stroke data in data/hanzi/medians.npz")
    return [pts[ps[s]:ps[s + 1]].astype(float) for s in range(cs[i], cs[i + 1])]


def iiwa_model_dir() -> Path:
    """Folder of the KUKA iiwa model (URDF and meshes), every file checksum-verified."""
    for rel in CHECKSUMS:
        if rel.startswith("robots/kuka_iiwa/"):
            data_path(rel)
    return data_dir() / "robots" / "kuka_iiwa"


def iiwa_urdf_path() -> Path:
    """Path of the KUKA LBR iiwa 7-DOF URDF (BSD-2, from pybullet_data)."""
    iiwa_model_dir()
    return data_path("robots/kuka_iiwa/model.urdf")
