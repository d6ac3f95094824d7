"""The book's typesetting, measured in Chromium at a desktop (1400 px) and a
phone (420 px) width: equations, figures, glued numbers, tables, code and
text.

The rules hold on every page except those in ``PENDING`` (chapters not yet
set in the book's figure and table style); a chapter leaves ``PENDING`` when
it is, and from then on the rules are checked on it. The rules that the
site's style sheet alone guarantees (no bold glued numbers, every display
equation inside its own box, one search box) hold on every page.
"""
from __future__ import annotations

import re
import struct
import time
import zlib
from pathlib import Path

import pytest

from lfdtext.experiments._display import MIN_TEXT_KEY, MIN_TEXT_PX

from test_pages import TYPESET_PAGES, _load, check_render  # the same folder (on the path)

#: Chapters not yet set in the book's figure and table style.
PENDING: set[str] = set()
WIDTHS = (1400, 420)
# TYPESET_PAGES, the pages measured: the chapters and the book's own pages. The
# API reference's pages (generated from docstrings) are checked by
# test_api_reference.py instead, except its landing page.
MAX_CODE_LINE = 88

_MEASURE_JS = r"""
const art = document.querySelector('article.bd-article') || document.querySelector('main');
const aw = art.getBoundingClientRect();
const visible = e => !!(e.offsetWidth || e.offsetHeight || e.getClientRects().length);
const maths = Array.from(art.querySelectorAll('div.math')).map(d => {
  const c = d.querySelector('mjx-container');
  const n = d.querySelector('span.eqno');
  if (!c) return null;
  const r = c.getBoundingClientRect();
  const box = getComputedStyle(c).overflowX;
  return {id: d.id, right: r.right, art_right: aw.right,
          eqno_left: n ? n.getBoundingClientRect().left : null,
          scroll: c.scrollWidth > c.clientWidth + 1, box: box,
          overlap: n ? (r.right > n.getBoundingClientRect().left + 1 && r.top < n.getBoundingClientRect().bottom
                        && r.bottom > n.getBoundingClientRect().top) : false};
}).filter(x => x);
const figs = Array.from(art.querySelectorAll('img')).filter(i => !i.closest('.sidebar')).map(i => {
  const f = i.closest('figure');
  const cap = f ? f.querySelector('figcaption') : null;
  return {src: i.getAttribute('src'), alt: i.getAttribute('alt') || '',
          shown: i.getBoundingClientRect().width,
          natural: i.naturalWidth,
          in_figure: !!f, number: cap ? (cap.querySelector('.caption-number') || {}).textContent || '' : '',
          caption: cap ? cap.textContent.trim() : ''};
});
const glue = Array.from(document.querySelectorAll('span.pasted-text'))
  .filter(s => parseInt(getComputedStyle(s).fontWeight) >= 600).map(s => s.textContent);
const tables = Array.from(art.querySelectorAll('table')).map(t => ({
  width: t.scrollWidth, column: aw.width,
  head: (t.querySelector('tr') || {}).textContent || ''}));
const code = Array.from(art.querySelectorAll('div.cell_input pre'))
  .filter(visible).flatMap(p => p.textContent.split('\n'));
const searches = Array.from(document.querySelectorAll(
  'form.bd-search, button.search-button-field, .search-button-field')).filter(visible).length;
const body = Array.from(art.querySelectorAll('p, li, figcaption, td, th, h1, h2, h3, dt, dd'))
  .filter(e => !e.closest('pre, .highlight')).map(e => e.innerText).join('\n');
const side = (document.querySelector('.bd-sidebar-primary') || {innerText: ''}).innerText;
const cells = Array.from(art.querySelectorAll('td')).map(c => c.innerText);
return {maths, figs, glue, tables, code, searches, body, side, cells,
        favicon: !!document.querySelector('link[rel="icon"]')};
"""


def _png_text(path: Path) -> dict[str, str]:
    data = path.read_bytes()
    out, pos = {}, 8
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + n]
        if kind == b"tEXt":
            k, _, v = chunk.partition(b"\0")
            out[k.decode("latin-1")] = v.decode("latin-1")
        elif kind == b"zTXt":
            k, _, v = chunk.partition(b"\0")
            out[k.decode("latin-1")] = zlib.decompress(v[1:]).decode("latin-1")
        pos += 12 + n
    return out


def _measure(browser, html_dir: Path, page: str) -> dict[int, dict]:
    """The page's measurements at each of :data:`WIDTHS`, loaded once and resized,
    and (under ``"render"``) its state as loaded, for the render checks."""
    path = html_dir / (page + ".html")
    if not path.is_file():
        pytest.fail(f"{page} was not built ({path} missing)")
    browser.set_window_size(WIDTHS[0], 1000)
    out: dict = {"render": _load(browser, path)}
    for width in WIDTHS:
        browser.set_window_size(width, 1000)
        time.sleep(0.3)   # let the layout settle at the new width
        out[width] = browser.execute_script(_MEASURE_JS)
    return out


@pytest.fixture(scope="module")
def measured(browser, html_dir):
    out = {}
    for p in TYPESET_PAGES:
        for w, m in _measure(browser, html_dir, p).items():
            out[(p, w)] = m
    browser.set_window_size(1280, 900)
    return out


@pytest.mark.parametrize("page", TYPESET_PAGES)
def test_page_renders(measured, html_dir, page):
    check_render(page, html_dir / (page + ".html"), measured[(page, "render")])


@pytest.mark.parametrize("page", TYPESET_PAGES)
def test_style_sheet_rules_hold_everywhere(measured, page):
    for width in WIDTHS:
        m = measured[(page, width)]
        assert not m["glue"], f"{page} @{width}px: glued numbers in bold: {m['glue'][:5]}"
        for eq in m["maths"]:
            assert eq["box"] in ("auto", "scroll"), (
                f"{page} @{width}px: equation {eq['id'] or '(unnumbered)'} has no scroll box")
            assert not eq["overlap"], (
                f"{page} @{width}px: equation {eq['id']} runs under its number")
            assert eq["right"] <= eq["art_right"] + 1, (
                f"{page} @{width}px: equation {eq['id']} runs out of the column")
        assert m["searches"] <= 1, f"{page} @{width}px: {m['searches']} search boxes"
        assert m["favicon"], f"{page}: no favicon"


@pytest.mark.parametrize("page", [p for p in TYPESET_PAGES if p not in PENDING])
def test_page_is_typeset(measured, html_dir, page):
    desk = measured[(page, 1400)]
    wide = [e["id"] for e in desk["maths"] if e["scroll"]]
    assert not wide, f"{page}: equations wider than the column at 1400 px: {wide}"
    for f in desk["figs"]:
        src = f["src"]
        assert f["in_figure"] and f["number"].strip(), f"{page}: figure {src} has no number"
        assert len(f["caption"]) > len(f["number"]) + 10, f"{page}: figure {src} has no caption"
        alt = f["alt"].strip()
        assert alt and not re.search(r"[0-9a-f]{32}", alt) and len(alt) > 15, (
            f"{page}: figure {src} has no descriptive alt text ({alt!r})")
        png = (html_dir / page).parent / src
        if png.suffix == ".png":
            meta = _png_text(png)
            assert MIN_TEXT_KEY in meta, f"{page}: figure {src} was not drawn by book_figure"
            natural_css = f["natural"] / 2
            shown_px = float(meta[MIN_TEXT_KEY]) * f["shown"] / natural_css
            assert shown_px >= MIN_TEXT_PX - 0.05, (
                f"{page}: smallest text of figure {f['number']} shows at {shown_px:.1f} px")
    for t in desk["tables"]:
        assert t["width"] <= t["column"] + 1, (
            f"{page}: table '{t['head'][:40]}' is {t['width']:.0f} px wide "
            f"in a {t['column']:.0f}-px column")
    long = [ln for ln in desk["code"] if len(ln) > MAX_CODE_LINE]
    assert not long, f"{page}: visible code lines over {MAX_CODE_LINE} characters: {long[:3]}"
    for pattern, text, what in (
            (r"\b[a-z]{4,}\(s\)", desk["body"], "template text"),   # "set(s)", not "sin(s)"
            (r"PI\^BB", desk["body"], "a literal caret"),
            (r"^\s*-?(nan|inf)\s*$", "\n".join(desk["cells"]), "a bare nan/inf table cell")):
        hits = re.findall(r".{0,30}" + pattern + r".{0,30}", text, flags=re.M)
        assert not hits, f"{page}: {what}: {hits[:3]}"
    if "notebooks/pibb" not in PENDING:
        assert "PI^BB" not in desk["side"], "the sidebar shows a literal caret in PI^BB"
