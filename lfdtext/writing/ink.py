"""Handwriting in and out: W3C InkML and a plain JSON form.

A recording is a list of :class:`InkSample`: one written sample of a letter
or character, with its label and its traces (pen-down strokes). Each trace
is an array of points, one row per point and one column per channel of
:attr:`InkSample.channels`: ``X`` and ``Y`` always, then ``T`` (time in
seconds) and ``F`` (pen pressure, force) where the recording has them.

InkML (W3C Recommendation, 2011) is the field's exchange format for digital
ink. :func:`read_inkml` reads the part of it that handwriting recorders
write: one ``<traceFormat>`` (top level, or in the ``<definitions>``' first
``<context>``), ``<trace>`` elements of comma-separated points whose values
may carry the explicit (``!``), first-difference (``'``) and
second-difference (``"``) qualifiers, grouped by ``<traceGroup>`` elements
labelled by an ``<annotation type="truth">``. Channels other than X, Y, T
and F are dropped with an :class:`InkWarning`. The file is parsed with
``defusedxml``, which refuses document type declarations, entity expansion
and external references, so a hostile file cannot expand or reach out.

Every reader checks the whole file before it returns: a malformed file
raises one :class:`ValueError` naming the file and the problem, and nothing
is returned half-read. Sizes are checked against :data:`LIMITS` before
anything is allocated for them. Writers write to a temporary file and
rename it (:func:`lfdtext.persistence.atomic_write`).
"""
from __future__ import annotations

import json
import os
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lfdtext.persistence import atomic_write

__all__ = ["InkSample", "InkWarning", "LIMITS", "INKML_NS", "read_inkml", "write_inkml",
           "read_ink_json", "write_ink_json", "read_ink", "write_ink"]

INKML_NS = "http://www.w3.org/2003/InkML"

#: What a reader accepts at most: file bytes, points over all traces, traces
#: over all samples, and characters in a label.
LIMITS = {"bytes": 64 * 2**20, "points": 10_000_000, "traces": 1_000_000, "label": 64}

_KNOWN = ("X", "Y", "T", "F")
_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
_VALUE = re.compile(r"\s*([!'\"]?)\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)")
_JSON_FORMAT = "lfdtext-ink"


class InkWarning(UserWarning):
    """Something in an ink file was ignored (an unknown channel)."""


@dataclass(frozen=True)
class InkSample:
    """One written sample: its label and its traces.

    Attributes
    ----------
    label : str
        What was written (a letter or a character); may be empty.
    traces : tuple of ndarray of shape (n_points, len(channels))
        The pen-down strokes in writing order.
    channels : tuple of str
        Column names: ``("X", "Y")`` then ``"T"`` (seconds) and ``"F"``
        (pressure) where recorded.
    """

    label: str
    traces: tuple[np.ndarray, ...]
    channels: tuple[str, ...] = ("X", "Y", "T")

    def __post_init__(self) -> None:
        channels = tuple(self.channels)
        if channels[:2] != ("X", "Y") or any(c not in _KNOWN for c in channels) \
                or len(set(channels)) != len(channels):
            raise ValueError(f"channels must start with 'X', 'Y' and use only {_KNOWN} "
                             f"once each, got {channels!r}")
        if not isinstance(self.label, str) or len(self.label) > LIMITS["label"]:
            raise ValueError(f"label must be a string of at most {LIMITS['label']} characters, "
                             f"got {self.label!r}")
        traces = []
        for i, tr in enumerate(self.traces):
            a = np.asarray(tr, dtype=float)
            if a.ndim != 2 or a.shape[1] != len(channels) or a.shape[0] < 1:
                raise ValueError(f"traces[{i}] must have shape (n >= 1, {len(channels)}), "
                                 f"got {np.shape(tr)}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"traces[{i}] holds non-finite values")
            traces.append(a)
        if not traces:
            raise ValueError(f"sample {self.label!r} has no traces")
        object.__setattr__(self, "channels", channels)
        object.__setattr__(self, "traces", tuple(traces))

    def column(self, name: str) -> list[np.ndarray]:
        """The ``name`` channel of every trace (a KeyError-free lookup: ValueError if absent)."""
        if name not in self.channels:
            raise ValueError(f"name: this sample has channels {self.channels}, not {name!r}")
        j = self.channels.index(name)
        return [tr[:, j] for tr in self.traces]


# ------------------------------------------------------------------ reading InkML
def read_inkml(path: str | os.PathLike) -> list[InkSample]:
    """Read the samples of an InkML file (see the module docstring for what is read).

    Raises
    ------
    ValueError
        Naming the file and the problem: unreadable, too large, not XML, a
        DTD or entity, no X/Y channels, a non-numeric or wrongly sized
        point, an empty trace, more points or traces than :data:`LIMITS`.
    """
    where = f"path: {str(path)!r}"
    root = _parse_xml(path, where)
    if _local(root.tag) != "ink":
        raise ValueError(f"{where}: the root element is <{_local(root.tag)}>, not <ink>")
    names, scale, keep = _trace_format(root, where)
    budget = {"points": LIMITS["points"], "traces": LIMITS["traces"]}
    samples = []
    for label, traces in _groups(root, where):
        arrays = tuple(_trace_points(tr, names, where, budget)[:, keep] * scale for tr in traces)
        try:
            samples.append(InkSample(label, arrays, tuple(names[j] for j in keep)))
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
    if not samples:
        raise ValueError(f"{where}: the file holds no traces")
    return samples


def _parse_xml(path: str | os.PathLike, where: str) -> ET.Element:
    import defusedxml.ElementTree as DET
    from defusedxml import DefusedXmlException

    try:
        size = os.stat(path).st_size
    except OSError as exc:
        raise ValueError(f"{where}: cannot read it ({exc.strerror})") from None
    if size > LIMITS["bytes"]:
        raise ValueError(f"{where}: {size} bytes is more than the {LIMITS['bytes']} an ink file "
                         f"may have")
    try:
        return DET.parse(os.fspath(path), forbid_dtd=True).getroot()
    except DefusedXmlException as exc:
        raise ValueError(f"{where}: refused ({type(exc).__name__}: {exc})") from None
    except ET.ParseError as exc:
        raise ValueError(f"{where}: not well-formed XML ({exc})") from None
    except (OSError, UnicodeError) as exc:
        raise ValueError(f"{where}: cannot read it ({exc})") from None


def _local(tag: Any) -> str:
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def _children(el: ET.Element, name: str) -> list[ET.Element]:
    return [c for c in el if _local(c.tag) == name]


def _trace_format(root: ET.Element, where: str) -> tuple[list[str], np.ndarray, list[int]]:
    """Channel names of the file's traces, the scale to SI per kept channel, the kept columns."""
    fmt = _children(root, "traceFormat")
    for defs in _children(root, "definitions"):
        for ctx in _children(defs, "context"):
            fmt += _children(ctx, "traceFormat")
        fmt += _children(defs, "traceFormat")
    units: list[str | None]
    if not fmt:
        names, units = ["X", "Y"], [None, None]     # InkML's default trace format
    else:
        chans = [c for c in fmt[0].iter() if _local(c.tag) == "channel"]
        names = [c.get("name", "") for c in chans]
        units = [c.get("units") for c in chans]
    if not {"X", "Y"} <= set(names):
        raise ValueError(f"{where}: the trace format has channels {names}, without X and Y")
    if len(names) > 32 or len(set(names)) != len(names):
        raise ValueError(f"{where}: the trace format's channels {names} repeat or are too many")
    keep = [names.index(c) for c in _KNOWN if c in names]
    dropped = [c for c in names if c not in _KNOWN]
    if dropped:
        warnings.warn(f"{where}: channels {dropped} are not read (only {_KNOWN})",
                      InkWarning, stacklevel=3)
    scale = np.ones(len(keep))
    for k, j in enumerate(keep):
        if names[j] == "T":
            unit = units[j] or "s"
            if unit not in _TIME_UNITS:
                raise ValueError(f"{where}: channel T has units {unit!r}; expected one of "
                                 f"{sorted(_TIME_UNITS)}")
            scale[k] = _TIME_UNITS[unit]
    return names, scale, keep


def _groups(root: ET.Element, where: str) -> list[tuple[str, list[ET.Element]]]:
    """(label, traces) of every trace group holding traces, then the ungrouped traces."""
    out = []
    for group in root.iter():
        if _local(group.tag) != "traceGroup":
            continue
        traces = _children(group, "trace")
        if traces:
            out.append((_label(group, where), traces))
    loose = _children(root, "trace")
    if loose:
        out.append(("", loose))
    return out


def _label(group: ET.Element, where: str) -> str:
    for ann in _children(group, "annotation"):
        if ann.get("type") in ("truth", "label"):
            text = (ann.text or "").strip()
            if len(text) > LIMITS["label"]:
                raise ValueError(f"{where}: a label of {len(text)} characters is longer than "
                                 f"{LIMITS['label']}")
            return text
    return ""


def _trace_points(trace: ET.Element, names: Sequence[str], where: str,
                  budget: dict[str, int]) -> np.ndarray:
    """The points of one ``<trace>``, (n, len(names)), differences undone."""
    text = (trace.text or "").strip()
    points = text.split(",") if text else []
    budget["traces"] -= 1
    budget["points"] -= len(points)
    if budget["traces"] < 0 or budget["points"] < 0:
        raise ValueError(f"{where}: more than {LIMITS['traces']} traces or {LIMITS['points']} "
                         f"points")
    if not points:
        raise ValueError(f"{where}: trace {trace.get('id', '?')!r} is empty")
    n_ch = len(names)
    out = np.empty((len(points), n_ch))
    mode = [""] * n_ch
    last = np.zeros(n_ch)
    vel = np.zeros(n_ch)
    for i, p in enumerate(points):
        tokens = _tokens(p, where, trace, i)
        if len(tokens) != n_ch:
            raise ValueError(f"{where}: trace {trace.get('id', '?')!r}, point {i}: "
                             f"{len(tokens)} values for the {n_ch} channels {list(names)}")
        for j, (q, v) in enumerate(tokens):
            mode[j] = q or mode[j] or "!"
            if i == 0 or mode[j] == "!":
                value = v
            elif mode[j] == "'":
                value = last[j] + v
            else:
                value = last[j] + vel[j] + v
            vel[j] = value - last[j] if i else 0.0
            last[j] = value
            out[i, j] = value
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{where}: trace {trace.get('id', '?')!r} holds values too large "
                         f"for a float")
    return out


def _tokens(point: str, where: str, trace: ET.Element, i: int) -> list[tuple[str, float]]:
    tokens, pos, s = [], 0, point.strip()
    while pos < len(s):
        m = _VALUE.match(s, pos)
        if m is None or m.end() == pos:
            raise ValueError(f"{where}: trace {trace.get('id', '?')!r}, point {i}: "
                             f"{s[pos:pos + 20]!r} is not a number")
        tokens.append((m.group(1), float(m.group(2))))
        pos = m.end()
        while pos < len(s) and s[pos].isspace():
            pos += 1
    return tokens


# ------------------------------------------------------------------ writing InkML
def write_inkml(path: str | os.PathLike, samples: Sequence[InkSample]) -> Path:
    """Write ``samples`` as an InkML file (times in seconds); returns the path.

    All samples must share their channels. Values are written with 17
    significant digits, so :func:`read_inkml` gives the same floats back.
    """
    samples = _check_samples(samples)
    ink = ET.Element("ink", {"xmlns": INKML_NS})
    fmt = ET.SubElement(ink, "traceFormat")
    for name in samples[0].channels:
        attrs = {"name": name, "type": "decimal"}
        if name == "T":
            attrs["units"] = "s"
        ET.SubElement(fmt, "channel", attrs)
    n = 0
    for sample in samples:
        group = ET.SubElement(ink, "traceGroup")
        ET.SubElement(group, "annotation", {"type": "truth"}).text = sample.label
        for tr in sample.traces:
            el = ET.SubElement(group, "trace", {"id": f"t{n}"})
            el.text = ", ".join(" ".join(repr(float(v)) for v in row) for row in tr)
            n += 1
    ET.indent(ink)
    data = ET.tostring(ink, encoding="utf-8", xml_declaration=True)
    return atomic_write(path, lambda fh: fh.write(data))


def _check_samples(samples: Sequence[InkSample]) -> list[InkSample]:
    samples = list(samples)
    if not samples or not all(isinstance(s, InkSample) for s in samples):
        raise ValueError("samples must be a non-empty sequence of InkSample")
    channels = {s.channels for s in samples}
    if len(channels) != 1:
        raise ValueError(f"samples must share their channels, got {sorted(channels)}")
    return samples


# ------------------------------------------------------------------ the JSON form
def write_ink_json(path: str | os.PathLike, samples: Sequence[InkSample]) -> Path:
    """Write ``samples`` as JSON: ``{"format": "lfdtext-ink", "channels": [...], "samples":
    [{"label": ..., "traces": [[[x, y, t], ...], ...]}, ...]}``; returns the path."""
    samples = _check_samples(samples)
    doc = {"format": _JSON_FORMAT, "version": 1, "channels": list(samples[0].channels),
           "samples": [{"label": s.label, "traces": [tr.tolist() for tr in s.traces]}
                       for s in samples]}
    data = json.dumps(doc, ensure_ascii=False).encode("utf-8")
    return atomic_write(path, lambda fh: fh.write(data))


def read_ink_json(path: str | os.PathLike) -> list[InkSample]:
    """Read a file written by :func:`write_ink_json` (or by the book's recorder page)."""
    where = f"path: {str(path)!r}"
    doc = _load_json(path, where)
    if not isinstance(doc, dict) or doc.get("format") != _JSON_FORMAT:
        raise ValueError(f"{where}: not an lfdtext ink file (no \"format\": \"{_JSON_FORMAT}\")")
    channels, raw = doc.get("channels"), doc.get("samples")
    if not isinstance(channels, list) or not isinstance(raw, list) or not raw:
        raise ValueError(f"{where}: \"channels\" and a non-empty \"samples\" list are required")
    budget = {"points": LIMITS["points"], "traces": LIMITS["traces"]}
    samples = []
    for k, s in enumerate(raw):
        if not isinstance(s, dict) or not isinstance(s.get("traces"), list):
            raise ValueError(f"{where}: samples[{k}] must be an object with a \"traces\" list")
        try:
            traces = tuple(_json_trace(tr, len(channels), budget) for tr in s["traces"])
            samples.append(InkSample(s.get("label", ""), traces, tuple(channels)))
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{where}: samples[{k}]: {exc}") from None
    return samples


def _load_json(path: str | os.PathLike, where: str) -> Any:
    try:
        size = os.stat(path).st_size
        if size > LIMITS["bytes"]:
            raise ValueError(f"{where}: {size} bytes is more than the {LIMITS['bytes']} an ink "
                             f"file may have")
        with open(path, "rb") as fh:
            return json.loads(fh.read().decode("utf-8"))
    except OSError as exc:
        raise ValueError(f"{where}: cannot read it ({exc.strerror})") from None
    except (UnicodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{where}: not a JSON file ({exc})") from None


def _json_trace(tr: Any, n_channels: int, budget: dict[str, int]) -> np.ndarray:
    if not isinstance(tr, list) or not tr:
        raise ValueError("a trace must be a non-empty list of points")
    budget["traces"] -= 1
    budget["points"] -= len(tr)
    if budget["traces"] < 0 or budget["points"] < 0:
        raise ValueError(f"more than {LIMITS['traces']} traces or {LIMITS['points']} points")
    if not all(isinstance(p, list) and len(p) == n_channels
               and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in p)
               for p in tr):
        raise ValueError(f"every point must be a list of {n_channels} numbers")
    return np.asarray(tr, dtype=float)


# ------------------------------------------------------------------ by file name
def read_ink(path: str | os.PathLike) -> list[InkSample]:
    """:func:`read_inkml` for ``.inkml``/``.xml`` files, :func:`read_ink_json` for ``.json``."""
    return _by_suffix(path, read_inkml, read_ink_json)(path)


def write_ink(path: str | os.PathLike, samples: Sequence[InkSample]) -> Path:
    """:func:`write_inkml` for ``.inkml``/``.xml`` files, :func:`write_ink_json` for ``.json``."""
    return _by_suffix(path, write_inkml, write_ink_json)(path, samples)


def _by_suffix(path: Any, inkml: Any, as_json: Any) -> Any:
    suffix = Path(path).suffix.lower()
    if suffix in (".inkml", ".xml"):
        return inkml
    if suffix == ".json":
        return as_json
    raise ValueError(f"path: {str(path)!r}: expected a .inkml, .xml or .json file name")
