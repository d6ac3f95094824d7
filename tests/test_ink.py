"""InkML and JSON ink: round trips, files as other recorders write them, hostile files."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from lfdtext.datasets import LETTERS2D_DT, load_letters2d
from lfdtext.writing import ink
from lfdtext.writing.ink import InkSample, InkWarning, read_ink, read_inkml, write_ink


def _letters(channels=("X", "Y", "T")):
    out = []
    for label in "ab":
        demo = load_letters2d(label)[0]
        t = np.arange(len(demo)) * LETTERS2D_DT
        cols = [demo[:, 0], demo[:, 1], t, np.linspace(0.2, 0.9, len(demo))][:len(channels)]
        full = np.column_stack(cols)
        out.append(InkSample(label, (full[:90], full[110:]), channels))
    return out


@pytest.mark.parametrize("suffix", [".inkml", ".json"])
@pytest.mark.parametrize("channels", [("X", "Y"), ("X", "Y", "T"), ("X", "Y", "T", "F")])
def test_round_trip_gives_the_same_floats(tmp_path, suffix, channels):
    samples = _letters(channels)
    path = write_ink(tmp_path / f"ink{suffix}", samples)
    back = read_ink(path)
    assert [s.label for s in back] == ["a", "b"]
    for s, b in zip(samples, back):
        assert b.channels == channels
        assert len(b.traces) == 2
        for x, y in zip(s.traces, b.traces):
            np.testing.assert_array_equal(x, y)


FOREIGN = """<?xml version="1.0" encoding="UTF-8"?>
<ink xmlns="http://www.w3.org/2003/InkML">
  <definitions>
    <context xml:id="ctx0">
      <traceFormat>
        <channel name="X" type="decimal"/>
        <channel name="Y" type="decimal"/>
        <channel name="OTx" type="decimal"/>
        <channel name="T" type="integer" units="ms"/>
      </traceFormat>
    </context>
  </definitions>
  <traceGroup>
    <annotation type="truth">x</annotation>
    <trace id="s1">10 20 5 1000, '1 '-2 0 '10, "1 "0 0 "0</trace>
    <trace id="s2">!1.5e1 2E1 0 1030</trace>
  </traceGroup>
  <trace>0 0 0 0</trace>
</ink>
"""


def test_a_file_as_another_recorder_writes_it(tmp_path):
    """Namespace, context, an unknown channel, milliseconds, difference qualifiers.

    Expected values worked by hand from the InkML rules: a qualifier holds for its
    channel until the next one; ' adds the value to the previous one, " adds it to
    the previous first difference as well."""
    path = tmp_path / "foreign.inkml"
    path.write_text(FOREIGN)
    with pytest.warns(InkWarning, match="OTx"):
        samples = read_inkml(path)
    assert [s.label for s in samples] == ["x", ""]
    a = samples[0]
    assert a.channels == ("X", "Y", "T")
    # point 0: 10 20 t=1000 ms; point 1: '1 -2 '10 -> 11 18 1010;
    # point 2: "1 "0 "0 -> x = 11 + 1 + 1 = 13, y = 18 - 2 + 0 = 16, t = 1010 + 10 + 0 = 1020
    np.testing.assert_allclose(a.traces[0], [[10, 20, 1.0], [11, 18, 1.01], [13, 16, 1.02]])
    np.testing.assert_allclose(a.traces[1], [[15, 20, 1.03]])


def _write(tmp_path, text, name="bad.inkml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BAD_INKML = {
    "not xml": "<ink><trace>1 2</ink>",
    "wrong root": "<notink><trace>1 2</trace></notink>",
    "non-numeric": "<ink><trace>1 2, 3 abc</trace></ink>",
    "empty trace": "<ink><trace>1 2</trace><trace>  </trace></ink>",
    "values per point": "<ink><trace>1 2 3</trace></ink>",
    "no traces": "<ink></ink>",
    "no X channel": ('<ink><traceFormat><channel name="Y"/><channel name="T"/></traceFormat>'
                     '<trace>1 2</trace></ink>'),
    "time units": ('<ink><traceFormat><channel name="X"/><channel name="Y"/>'
                   '<channel name="T" units="days"/></traceFormat><trace>1 2 3</trace></ink>'),
    "overflow": "<ink><trace>1e999 2</trace></ink>",
    "entity expansion": ('<?xml version="1.0"?><!DOCTYPE ink [<!ENTITY a "1 2, 1 2, 1 2">'
                         '<!ENTITY b "&a;&a;&a;&a;&a;">]><ink><trace>&b;</trace></ink>'),
    "external entity": ('<?xml version="1.0"?><!DOCTYPE ink [<!ENTITY x SYSTEM '
                        '"file:///etc/passwd">]><ink><trace>&x;</trace></ink>'),
    "dtd": '<?xml version="1.0"?><!DOCTYPE ink SYSTEM "ink.dtd"><ink><trace>1 2</trace></ink>',
}


@pytest.mark.parametrize("case", sorted(BAD_INKML))
def test_malformed_inkml_is_refused_naming_the_file(tmp_path, case):
    path = _write(tmp_path, BAD_INKML[case])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="bad.inkml"):
            read_inkml(path)


def test_sizes_are_checked_before_reading(tmp_path, monkeypatch):
    path = write_ink(tmp_path / "ok.inkml", _letters())
    monkeypatch.setitem(ink.LIMITS, "bytes", 100)
    with pytest.raises(ValueError, match="bytes"):
        read_inkml(path)
    monkeypatch.setitem(ink.LIMITS, "bytes", 2**30)
    monkeypatch.setitem(ink.LIMITS, "points", 50)
    with pytest.raises(ValueError, match="points"):
        read_inkml(path)
    with pytest.raises(ValueError, match="cannot read"):
        read_inkml(tmp_path / "missing.inkml")


BAD_JSON = {
    "not json": "{",
    "other format": '{"format": "x", "channels": ["X", "Y"], "samples": []}',
    "no samples": '{"format": "lfdtext-ink", "channels": ["X", "Y"], "samples": []}',
    "string point": ('{"format": "lfdtext-ink", "channels": ["X", "Y"], '
                     '"samples": [{"label": "a", "traces": [[[1, "2"]]]}]}'),
    "short point": ('{"format": "lfdtext-ink", "channels": ["X", "Y"], '
                    '"samples": [{"label": "a", "traces": [[[1]]]}]}'),
    "empty trace": ('{"format": "lfdtext-ink", "channels": ["X", "Y"], '
                    '"samples": [{"label": "a", "traces": [[]]}]}'),
    "bad channels": ('{"format": "lfdtext-ink", "channels": ["Y", "X"], '
                     '"samples": [{"label": "a", "traces": [[[1, 2]]]}]}'),
}


@pytest.mark.parametrize("case", sorted(BAD_JSON))
def test_malformed_json_is_refused_naming_the_file(tmp_path, case):
    path = _write(tmp_path, BAD_JSON[case], "bad.json")
    with pytest.raises(ValueError, match="bad.json"):
        read_ink(path)


def test_writers_replace_whole_files_and_refuse_bad_samples(tmp_path):
    path = write_ink(tmp_path / "ink.json", _letters())
    before = path.read_bytes()
    with pytest.raises(ValueError, match="share their channels"):
        write_ink(path, _letters() + _letters(("X", "Y")))
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["ink.json"]     # no temporary file left
    with pytest.raises(ValueError, match="expected a .inkml"):
        write_ink(tmp_path / "ink.txt", _letters())
    with pytest.raises(ValueError, match="traces\\[0\\]"):
        InkSample("a", (np.zeros((0, 3)),))
    with pytest.raises(ValueError, match="non-finite"):
        InkSample("a", (np.array([[0.0, np.nan, 0.0]]),))
