"""The book's ink recorder, driven in Chromium by a pen that replays human letters.

Two letters of ``data/letters2d``, twice each, (real tablet recordings) are written into the
page's writing box through W3C pointer actions, the samples are downloaded as
InkML through the page's own button, and the file is read back with
:func:`lfdtext.writing.ink.read_ink`: the same labels, one stroke per letter, and
the same points within the page's sampling (the actions move by whole CSS pixels,
and a browser may merge moves that fall in one frame); ``lfdtext teach`` learns a
letter library from the downloaded file.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lfdtext.datasets import load_letters2d
from lfdtext.cli import main
from lfdtext.writing.hands import LetterLibrary
from lfdtext.writing.ink import read_ink

LETTERS = "cs"
PRESSURE = 0.625


def _pen_path(letter: str, size: float) -> np.ndarray:
    """The letter's first demonstration fitted into the middle 70 % of the box, in whole
    CSS pixels (x right, y down), consecutive repeats dropped."""
    demo = load_letters2d(letter)[0]
    lo, hi = demo.min(0), demo.max(0)
    span = float(np.max(hi - lo))
    xy = 0.15 * size + 0.7 * size * (demo - lo) / span
    px = np.column_stack([xy[:, 0], size - xy[:, 1]]).round().astype(int)
    keep = np.r_[True, np.any(np.diff(px, axis=0) != 0, axis=1)]
    return px[keep]


def _write(browser, box, path: np.ndarray) -> None:
    from selenium.webdriver.common.actions import interaction
    from selenium.webdriver.common.actions.action_builder import ActionBuilder
    from selenium.webdriver.common.actions.pointer_input import PointerInput

    browser.execute_script("arguments[0].scrollIntoView({block: 'center'});", box)
    rect = browser.execute_script("const r = arguments[0].getBoundingClientRect();"
                                  "return [r.width, r.height];", box)
    cx, cy = int(rect[0] // 2), int(rect[1] // 2)
    pen = PointerInput(interaction.POINTER_PEN, "pen")
    actions = ActionBuilder(browser, mouse=pen, duration=5)
    actions.pointer_action.move_to(box, int(path[0, 0]) - cx, int(path[0, 1]) - cy)
    actions.pointer_action.pointer_down(pressure=PRESSURE)
    for x, y in path[1:]:
        actions.pointer_action.move_to(box, int(x) - cx, int(y) - cy, pressure=PRESSURE)
    actions.pointer_action.pointer_up()
    actions.perform()


def _wait_for(folder: Path, pattern: str, timeout: float = 20.0) -> Path:
    end = time.time() + timeout
    while time.time() < end:
        done = [p for p in folder.glob(pattern) if not p.name.endswith(".crdownload")]
        if done:
            return done[0]
        time.sleep(0.2)
    pytest.fail(f"no {pattern} downloaded into {folder}")


def test_recorder_round_trip(browser, html_dir):
    from selenium.webdriver.common.by import By

    page = html_dir / "book" / "recorder.html"
    assert page.is_file(), "the recorder page is missing from the built book"
    downloads = Path(tempfile.mkdtemp(prefix="lfdtext-ink-"))
    browser.execute_cdp_cmd("Page.setDownloadBehavior",
                            {"behavior": "allow", "downloadPath": str(downloads)})
    browser.get(page.as_uri())
    root = browser.find_element(By.CSS_SELECTOR, ".ink-recorder")
    field = lambda name: root.find_element(By.CSS_SELECTOR, f"[data-ink={name}]")   # noqa: E731
    field("letters").clear()
    field("letters").send_keys(LETTERS)
    field("repeats").clear()
    field("repeats").send_keys("2")
    field("name").clear()
    field("name").send_keys("replayed")
    field("restart").click()
    box = root.find_element(By.CSS_SELECTOR, "canvas.ink-box")
    size = browser.execute_script("return arguments[0].getBoundingClientRect().height;", box)
    paths = {}
    for letter in LETTERS + LETTERS:
        assert f"\u201c{letter}\u201d" in field("prompt").text
        paths[letter] = _pen_path(letter, size)
        _write(browser, box, paths[letter])
        field("accept").click()
    assert "All 4 samples written" in field("prompt").text
    field("download").click()
    ink_file = _wait_for(downloads, "replayed.inkml")
    samples = read_ink(ink_file)

    assert [s.label for s in samples] == list(LETTERS + LETTERS)
    # the command line learns a hand from the downloaded file
    assert main(["teach", str(ink_file), "--out", str(downloads / "hand.npz")]) == 0
    assert sorted(LetterLibrary.load(downloads / "hand.npz").letters_) == sorted(LETTERS)
    for s in samples:
        assert s.channels == ("X", "Y", "T", "F") and len(s.traces) == 1
        got = s.traces[0]
        sent = paths[s.label].astype(float)
        sent_up = np.column_stack([sent[:, 0], size - sent[:, 1]])   # the page writes y upwards
        near_sent, _ = cKDTree(sent_up).query(got[:, :2])
        near_got, _ = cKDTree(got[:, :2]).query(sent_up)
        assert near_sent.max() <= 1.0, f"{s.label}: a recorded point no pen move made"
        assert np.mean(near_got <= 1.0) >= 0.9, f"{s.label}: pen moves missing from the file"
        assert np.all(np.diff(got[:, 2]) >= 0), f"{s.label}: time runs backwards"
        np.testing.assert_allclose(got[:, 3], PRESSURE, atol=1e-3)
