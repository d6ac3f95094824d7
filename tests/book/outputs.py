"""The printed outputs of an executed chapter, as the text nbval compares.

Every number a chapter prints or glues into its prose is part of its
outputs; ``tests/book/outputs/<chapter>.txt`` holds them as the reference
build printed them, and ``test_outputs.py`` compares the strict build's
executed copy with it, so a change that alters any printed number fails
until the reference is renewed (``make outputs-reference``) and the change
is seen in the diff.

The comparison follows nbval's conventions: the text of streams, of results and
of displayed data (``text/plain``, ``text/markdown``, ``text/latex``), and
the glued values, each passed through the regular expressions of an nbval
sanitize file (``tests/book/sanitize.cfg``, nbval's ``regex:``/``replace:``
format, read with nbval's own parser); images and HTML are not compared
(nbval skips images too); a cell tagged ``nbval-ignore-output`` is not
compared, and ``nbval-skip`` cells are left out.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

from nbval.plugin import get_sanitize_patterns

HERE = Path(__file__).resolve().parent
SANITIZE = HERE / "sanitize.cfg"
REFERENCE = HERE / "outputs"
TEXT_MIMES = ("text/plain", "text/markdown", "text/latex")
GLUE_PREFIX = "application/papermill.record/"


def sanitize_patterns() -> list[tuple[str, str]]:
    return get_sanitize_patterns(SANITIZE.read_text(encoding="utf-8"))


def _text(value) -> str:
    return "".join(value) if isinstance(value, list) else str(value)


def _stderr(text: str) -> str:
    """A stderr stream as compared: its distinct lines, sorted.

    Python shows a warning once per process and place; a chapter whose grid
    runs in worker processes shows it once for every worker that met it, and
    how many did depends on the scheduling, so only which warnings came is
    compared, not how often or in which order."""
    return "".join(line + "\n" for line in sorted(set(text.splitlines())) if line.strip())


def _entries(output: dict) -> list[str]:
    """An output's compared text. A stream's blank lines are not compared: when
    the kernel splits a printed line from its newline into two messages,
    myst-nb's merge of the two for the page adds a blank line."""
    kind = output.get("output_type")
    if kind == "stream" and output.get("name") == "stderr":
        return [f"stderr:\n{_stderr(_text(output.get('text', '')))}"]
    if kind == "stream":
        text = re.sub(r"\n\s*\n", "\n", _text(output.get("text", "")))
        return [f"{output.get('name', 'stdout')}:\n{text}"]
    if kind == "error":
        return [f"error: {output.get('ename')}: {output.get('evalue')}"]
    data = output.get("data", {})
    glue = output.get("metadata", {}).get("scrapbook", {}).get("name")
    out = []
    for mime in TEXT_MIMES:
        for key in (GLUE_PREFIX + mime, mime):
            if key in data:
                label = f"glue {glue}" if glue else mime
                out.append(f"{label} [{mime}]: {_text(data[key])}")
                break
    return out


def _coalesced(outputs: list[dict]) -> list[dict]:
    """Consecutive outputs of one stream joined into one, as nbval compares them:
    how a kernel splits a cell's printing into messages varies from run to run.

    The build's executed copy may hold a stream already merged for the page
    followed by the message merged into it (myst-nb merges the first output
    in place and keeps the list); such a repeat is the page's text once.
    """
    out: list[dict] = []
    for o in outputs:
        if (o.get("output_type") == "stream" and out and out[-1].get("output_type") == "stream"
                and out[-1].get("name") == o.get("name")):
            head, tail = _text(out[-1].get("text", "")), _text(o.get("text", ""))
            if not head.endswith(tail.rstrip() + "\n"):
                out[-1] = {**out[-1], "text": head + tail}
        else:
            out.append(o)
    return out


def _sanitized(text: str, patterns: list[tuple[str, str]]) -> str:
    for regex, replace in patterns:
        text = re.sub(regex, replace, text, flags=re.MULTILINE)
    return text.rstrip()


def chapter_text(notebook: dict, patterns: list[tuple[str, str]],
                 glue: dict | None = None, ignored: frozenset = frozenset()) -> str:
    """The compared text of an executed notebook: one block per code cell with
    outputs, then the glued values (the build keeps them beside the notebook,
    in ``<chapter>.glue.json``), by name."""
    blocks = []
    for i, cell in enumerate(notebook["cells"]):
        if cell["cell_type"] != "code":
            continue
        tags = cell.get("metadata", {}).get("tags", [])
        if "nbval-skip" in tags or "nbval-ignore-output" in tags or cell.get("id") in ignored:
            continue
        entries = [e for o in _coalesced(cell.get("outputs", [])) for e in _entries(o)]
        if not entries:
            continue
        blocks.append(f"=== cell {cell.get('id', i)}\n"
                      + _sanitized("\n".join(entries), patterns))
    if glue:
        values = [e for name in sorted(glue) for e in _entries(glue[name])]
        blocks.append("=== glued values\n" + _sanitized("\n".join(values), patterns))
    return "\n".join(blocks) + "\n"


def executed_text(executed_dir: Path, chapter: str) -> str:
    """:func:`chapter_text` of the build's executed copy of ``chapter``."""
    nb = json.loads((executed_dir / (chapter + ".ipynb")).read_text(encoding="utf-8"))
    glue_file = executed_dir / (chapter + ".glue.json")
    glue = json.loads(glue_file.read_text(encoding="utf-8")) if glue_file.is_file() else {}
    return chapter_text(nb, sanitize_patterns(), glue, _ignored_cells(chapter))


def _ignored_cells(chapter: str) -> frozenset:
    """Ids of the cells the chapter's source tags ``nbval-skip`` or ``nbval-ignore-output``."""
    source = HERE.parents[1] / (chapter + ".ipynb")
    if not source.is_file():
        return frozenset()
    cells = json.loads(source.read_text(encoding="utf-8"))["cells"]
    return frozenset(c.get("id") for c in cells
                     if {"nbval-skip", "nbval-ignore-output"} & set(c.get("metadata", {}).get("tags", [])))


def reference_path(chapter: str) -> Path:
    return REFERENCE / (Path(chapter).name + ".txt")


def write_references(executed_dir: Path, chapters: list[str]) -> list[Path]:
    from lfdtext.persistence import atomic_write

    REFERENCE.mkdir(exist_ok=True)
    written = []
    for ch in chapters:
        data = executed_text(executed_dir, ch).encode("utf-8")
        atomic_write(reference_path(ch), lambda fh, data=data: fh.write(data))
        written.append(reference_path(ch))
    return written
