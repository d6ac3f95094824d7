"""The API reference as built (run after the build): pages of a readable size,
each object documented once with its parameters typed, equation references
resolved, and no link anywhere on the site pointing at a missing anchor.

These checks read the HTML files; they need no browser. Run them with
``pytest tests/browser/test_api_reference.py -s`` to see the page weights.
"""
from __future__ import annotations

import collections
import importlib
import os
import re
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urldefrag

import pytest
import yaml

ROOT = Path(os.environ.get("LFDTEXT_BOOK_ROOT", Path(__file__).resolve().parents[2]))
MAX_PAGE = 300_000  # bytes of HTML


def _api_pages() -> list[str]:
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text(encoding="utf-8"))
    files: list[str] = []

    def walk(entries):
        for e in entries or []:
            if e.get("file", "").startswith("book/api"):
                files.append(e["file"])
            walk(e.get("sections"))

    for part in toc.get("parts", []):
        walk(part.get("chapters"))
    return files


API_PAGES = _api_pages()


class _Page(HTMLParser):
    """The ids, links, object entries and visible text of one HTML page."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.hrefs: list[str] = []
        self.objects: list[tuple[str, str]] = []  # (id, class of the <dl>)
        self.classifiers: list[str] = []
        self.text: list[str] = []
        self._dl: list[str] = []
        self._in_classifier = 0
        self._skip = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("id", "name"):
            if a.get(key):
                self.ids.add(a[key])
        if tag == "a" and a.get("href"):
            self.hrefs.append(a["href"])
        if tag == "dl":
            self._dl.append(a.get("class") or "")
        if tag == "dt" and a.get("id") and self._dl and self._dl[-1].startswith("py "):
            self.objects.append((a["id"], self._dl[-1]))
        if tag == "span" and "classifier" in (a.get("class") or "").split():
            self._in_classifier += 1
            self.classifiers.append("")
        if tag in ("script", "style"):
            self._skip += 1

    def handle_endtag(self, tag):
        if tag == "dl" and self._dl:
            self._dl.pop()
        if tag == "span" and self._in_classifier:
            self._in_classifier -= 1
        if tag in ("script", "style") and self._skip:
            self._skip -= 1

    def handle_data(self, data):
        if self._skip:
            return
        self.text.append(data)
        if self._in_classifier:
            self.classifiers[-1] += data


_CACHE: dict[Path, _Page] = {}


def _parse(path: Path) -> _Page:
    if path not in _CACHE:
        page = _Page()
        page.feed(path.read_text(encoding="utf-8"))
        _CACHE[path] = page
    return _CACHE[path]


@pytest.fixture(scope="module")
def api(html_dir) -> dict[str, _Page]:
    assert API_PAGES, "the table of contents lists no page under book/api"
    missing = [p for p in API_PAGES if not (html_dir / f"{p}.html").is_file()]
    assert not missing, f"API pages not built: {missing}"
    return {p: _parse(html_dir / f"{p}.html") for p in API_PAGES}


def test_page_weights(html_dir):
    """Every API page is at most 300 KB of HTML; all page weights are printed."""
    weights = sorted(((p.stat().st_size, p.relative_to(html_dir).as_posix())
                      for p in html_dir.rglob("*.html")), reverse=True)
    print("\nHTML page weights (KB):")
    for size, name in weights:
        print(f"  {size / 1000:8.1f}  {name}")
    heavy = {p: (html_dir / f"{p}.html").stat().st_size for p in API_PAGES
             if (html_dir / f"{p}.html").stat().st_size > MAX_PAGE}
    assert not heavy, f"API pages over {MAX_PAGE} bytes: {heavy}"


def _resolve(dotted: str):
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


def test_each_object_documented_once(api):
    """No entry id appears twice, and no class or function has two entries
    under two names (a re-export documented beside its home)."""
    ids = collections.Counter(i for page in api.values() for i, _ in page.objects)
    twice = sorted(i for i, n in ids.items() if n > 1)
    assert not twice, f"documented more than once: {twice}"
    by_object = collections.defaultdict(list)
    for page in api.values():
        for ident, kind in page.objects:
            if kind.split()[1] not in ("class", "function", "exception"):
                continue
            obj = _resolve(ident)
            by_object[(getattr(obj, "__module__", ""), obj.__qualname__)].append(ident)
    aliases = {k: v for k, v in by_object.items() if len(v) > 1}
    assert not aliases, f"one object documented under several names: {aliases}"
    assert len(ids) > 300, f"only {len(ids)} entries in the API reference"


def test_no_inherited_builtins(api):
    """Exception classes do not list BaseException's methods; no entry for
    a dunder name (a dataclass field or method shown a second time)."""
    bad = [i for page in api.values() for i, _ in page.objects
           if i.rsplit(".", 1)[-1] in ("add_note", "with_traceback", "args")
           or i.rsplit(".", 1)[-1].startswith("__")]
    assert not bad, f"inherited built-in members documented: {bad}"


def test_parameters_listed_once_with_types(api, html_dir):
    """One parameter list per entry, no parameter typed ``Any``."""
    for name, page in api.items():
        text = "".join(page.text)
        any_types = [c for c in page.classifiers if re.fullmatch(r"\s*Any\s*", c)]
        assert not any_types, f"{name}: {len(any_types)} parameters typed Any"
        assert "(Any)" not in text, f"{name}: a parameter is typed (Any)"
        source = (html_dir / f"{name}.html").read_text(encoding="utf-8")
        # from one signature to the next: the entry's own fields
        entries = source.split('<dt class="sig sig-object py"')[1:]
        twice = [e[e.index('id="') + 4:].split('"', 1)[0] for e in entries
                 if e.count('>Parameters<span class="colon">') > 1]
        assert not twice, f"{name}: parameters listed twice in {twice[:10]}"


def test_equation_references_are_links(api):
    """References to the chapters' equations render as numbers, never as raw
    labels such as "(eq-gmm-density)"."""
    for name, page in api.items():
        text = "".join(page.text)
        raw = sorted(set(re.findall(r"\(eq-[\w-]+\)|\beq-[a-z][\w-]*", text)))
        assert not raw, f"{name}: unresolved equation labels {raw[:10]}"
    n_links = sum(h.count("#equation-") for page in api.values() for h in page.hrefs)
    assert n_links > 50, f"only {n_links} links to chapter equations in the API reference"


def test_no_broken_internal_anchors(html_dir):
    """Every internal link (including the source pages' [docs] links) points to
    an existing page and, when it has a #fragment, to an id on that page."""
    broken = []
    pages = sorted(html_dir.rglob("*.html"))
    for path in pages:
        for href in _parse(path).hrefs:
            if re.match(r"^[a-z][a-z0-9+.-]*:", href) or href.startswith("//"):
                continue  # external (http:, mailto:, javascript:, ...)
            target, fragment = urldefrag(href)
            target_path = (path.parent / unquote(target)).resolve() if target else path
            if target and not target_path.exists():
                broken.append((path.relative_to(html_dir).as_posix(), href, "no such file"))
                continue
            if not fragment or target_path.suffix != ".html":
                continue
            if unquote(fragment) not in _parse(target_path).ids:
                broken.append((path.relative_to(html_dir).as_posix(), href, "no such id"))
    summary = collections.Counter(p for p, _, _ in broken)
    assert not broken, (f"{len(broken)} broken internal links, by page {dict(summary)}; "
                        f"first: {broken[:15]}")
