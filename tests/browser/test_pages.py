"""The built book, opened in headless Chromium: every page loads offline, its
mathematics is typeset by the vendored MathJax, and its figures are shown."""
from __future__ import annotations

import os
import re
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(os.environ.get("LFDTEXT_BOOK_ROOT", Path(__file__).resolve().parents[2]))


def _toc_files() -> list[str]:
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text(encoding="utf-8"))
    files = [toc["root"]]

    def walk(entries):
        for e in entries or []:
            if "file" in e:
                files.append(e["file"])
            walk(e.get("sections"))

    for part in toc.get("parts", []):
        walk(part.get("chapters"))
    walk(toc.get("chapters"))
    return files


PAGES = _toc_files()

_STATE_JS = r"""
const maths = Array.from(document.querySelectorAll('.math'));
const imgs = Array.from(document.querySelectorAll('article img, main img'));
const res = performance.getEntriesByType('resource').map(r => r.name);
return {
  ready: document.readyState,
  mathjax: typeof window.MathJax !== 'undefined' && !!window.MathJax.startup,
  n_math: maths.length,
  n_typeset: maths.filter(m => m.querySelector('mjx-container')).length,
  n_merror: document.querySelectorAll('mjx-merror').length,
  n_img: imgs.length,
  bad_img: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src')),
  remote: res.filter(u => /^https?:/.test(u)),
  frames: Array.from(document.querySelectorAll('iframe[src]')).map(f => f.getAttribute('src')),
  title: document.title,
  text_len: (document.querySelector('main') || document.body).innerText.length,
};
"""


def _load(browser, path: Path) -> dict:
    browser.get(path.as_uri())
    deadline = time.time() + 60
    state = browser.execute_script(_STATE_JS)
    while time.time() < deadline:
        state = browser.execute_script(_STATE_JS)
        if state["ready"] == "complete" and state["n_typeset"] == state["n_math"] \
                and not state["bad_img"]:
            break
        time.sleep(0.1)
    return state


#: The pages the typesetting check loads (the chapters and the book's own pages;
#: of the API reference only its landing page): test_typesetting.py checks
#: that they render from the same load; this file loads the others.
TYPESET_PAGES = [p for p in PAGES if not p.startswith("book/api/") or p == "book/api/index"]


def check_render(page: str, path: Path, state: dict) -> None:
    """The page loads offline, typesets its mathematics and shows its images
    and embedded pages (``state`` from :func:`_load`)."""
    source = path.read_text(encoding="utf-8")
    remote_tags = re.findall(
        r'<(?:script|img|iframe)\b[^>]*\bsrc="(https?://[^"]+)"'
        r'|<link\b[^>]*rel="stylesheet"[^>]*href="(https?://[^"]+)"', source)
    assert not remote_tags, f"{page}: loads remote resources {remote_tags}"
    assert state["text_len"] > 200, f"{page}: page body is (nearly) empty"
    assert not state["remote"], f"{page}: fetched remote resources {state['remote']}"
    if state["n_math"]:
        assert state["mathjax"], f"{page}: MathJax did not load"
        assert state["n_typeset"] == state["n_math"], (
            f"{page}: only {state['n_typeset']} of {state['n_math']} formulas typeset"
        )
        assert state["n_merror"] == 0, f"{page}: MathJax reported {state['n_merror']} errors"
    assert not state["bad_img"], f"{page}: images not shown: {state['bad_img']}"
    for src in state["frames"]:
        target = (path.parent / src.split("#")[0]).resolve()
        assert target.is_file(), f"{page}: embedded page {src} is missing from the built book"
    if page.startswith("notebooks/"):   # a chapter shows a figure and typesets equations
        assert state["n_img"] >= 1, f"{page}: no figure on the page"
        assert state["n_math"] >= 1, f"{page}: no mathematics on the page"


@pytest.mark.parametrize("page", [p for p in PAGES if p not in TYPESET_PAGES])
def test_page_renders(browser, html_dir, page):
    path = html_dir / (page + ".html")
    assert path.is_file(), f"{page} was not built ({path} missing)"
    check_render(page, path, _load(browser, path))


def test_bibliography_and_api_pages(browser, html_dir):
    bib = _load(browser, html_dir / "book" / "bibliography.html")
    assert bib["text_len"] > 500
    src = (html_dir / "book" / "bibliography.html").read_text(encoding="utf-8")
    assert "Chatzis" in src and "Yeung" in src
    for page, name in (("mixtures", "lfdtext.mixture.GMM"), ("gmr", "lfdtext.gmr.GMR"),
                       ("datasets", "lfdtext.datasets.load_sarcos")):
        api = (html_dir / "book" / "api" / f"{page}.html").read_text(encoding="utf-8")
        assert f'id="{name}"' in api, f"API page {page} lacks {name}"


_ANIMATION_JS = r"""
if (typeof viewer === 'undefined') { return {viewer: false}; }
const a = viewer.animator;
let meshes = 0;
viewer.scene.traverse(o => { if (o.isMesh || o.isLine) { meshes += 1; } });
const gl = viewer.renderer ? viewer.renderer.getContext() : null;
return {
  viewer: true,
  webgl: !!gl && !gl.isContextLost(),
  meshes: meshes,
  actions: a && a.actions ? a.actions.length : 0,
  duration: a ? a.duration : 0,
  time: a && a.mixer ? a.mixer.time : null,
};
"""


def _embedded_animations(html_dir: Path) -> list[Path]:
    found = set()
    for page in PAGES:
        path = html_dir / (page + ".html")
        if not path.is_file():
            continue
        for src in re.findall(r'<iframe\b[^>]*\bsrc="([^"]+)"', path.read_text(encoding="utf-8")):
            if not src.startswith(("http://", "https://")):
                found.add((path.parent / src.split("#")[0]).resolve())
    return sorted(found)


def test_animations_play(webgl_browser, html_dir):
    """Every meshcat animation embedded in a chapter loads its scene in WebGL and plays.

    The page is opened on its own; the check waits until the recorded frames are
    loaded (a non-empty clip on the animator), then reads the animation clock
    twice and requires it to advance, so a page that loads but stands still, or
    whose scene is empty, fails.
    """
    pages = _embedded_animations(html_dir)
    assert pages, "no chapter embeds an animation"
    for path in pages:
        webgl_browser.get(path.as_uri())
        deadline = time.time() + 60
        state = webgl_browser.execute_script(_ANIMATION_JS)
        while time.time() < deadline and not (state.get("viewer") and state.get("actions")):
            time.sleep(0.1)
            state = webgl_browser.execute_script(_ANIMATION_JS)
        assert state.get("viewer"), f"{path.name}: meshcat viewer did not start"
        assert state["webgl"], f"{path.name}: no WebGL context"
        assert state["meshes"] >= 5, f"{path.name}: scene nearly empty ({state['meshes']} objects)"
        assert state["actions"] > 0 and state["duration"] > 0, f"{path.name}: no animation clip"
        webgl_browser.execute_script("viewer.animator.play();")
        t0 = webgl_browser.execute_script(_ANIMATION_JS)["time"]
        time.sleep(0.5)
        t1 = webgl_browser.execute_script(_ANIMATION_JS)["time"]
        assert t1 is not None and t0 is not None and t1 != t0, \
            f"{path.name}: the animation does not advance ({t0} -> {t1})"
