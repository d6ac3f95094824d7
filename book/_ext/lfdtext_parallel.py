"""Sphinx addition of the book: its notebooks executed by parallel Sphinx readers.

With ``jobs > 1`` (``book/build.py --jobs N``) Sphinx reads documents in N
processes, each executing the notebooks it reads. Left to itself it cuts the
documents, in name order, into a few consecutive chunks of about fifteen,
one process per chunk: the chapters would land in one or two chunks and run
mostly one after the other. Here

* every notebook is a chunk of its own and the notebooks are read first,
  the longest first (longest-processing-time order, from the execution times
  of the last build of this checkout, ``_build/execution-times.json``, or
  else the times of a reference build kept in ``execution_times.json`` beside
  this file), so the processes stay busy until the last chapter ends; the
  other pages follow in Sphinx's own chunks;
* two extensions that are safe in parallel but do not say so are declared
  safe (undeclared, they make Sphinx read and write serially and warn, which
  the strict build treats as an error): sphinx_multitoc_numbering only
  replaces the table-of-contents collector's ``assign_section_numbers``, which
  Sphinx runs in the main process after the readers' environments are merged;
  sphinx_jupyterbook_latex does nothing unless the builder is LaTeX's.

At the end of a build the notebooks' execution times are written to
``_build/execution-times.json`` (refresh the reference copy by copying it
here). The order changes only when the notebooks run, never what they give.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import sphinx.builders as sphinx_builders

REFERENCE_TIMES = Path(__file__).with_name("execution_times.json")
PARALLEL_SAFE_UNDECLARED = {
    "sphinx_multitoc_numbering": lambda app: True,
    "sphinx_jupyterbook_latex": lambda app: app.builder.format != "latex",
}
_sphinx_make_chunks = sphinx_builders.make_chunks
_own_chunk: set[str] = set()


def make_chunks(arguments, nproc, maxbatch=10):
    """Sphinx's chunks, but every executed notebook in a chunk of its own, first."""
    own = [[a] for a in arguments if a in _own_chunk]
    rest = [a for a in arguments if a not in _own_chunk]
    return own + (_sphinx_make_chunks(rest, nproc, maxbatch) if rest else [])


def _times_file(app) -> Path:
    return Path(app.outdir).parent / "execution-times.json"


def _load_times(app) -> dict[str, float]:
    for path in (_times_file(app), REFERENCE_TIMES):
        try:
            times = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(times, dict) and all(isinstance(v, (int, float)) for v in times.values()):
            return {str(k): float(v) for k, v in times.items()}
    return {}


def _declare_parallel_safe(app) -> None:
    for name, safe in PARALLEL_SAFE_UNDECLARED.items():
        ext = app.extensions.get(name)
        if ext is not None and safe(app):
            ext.parallel_read_safe = ext.parallel_write_safe = True


def _order(app, env, docnames: list[str]) -> None:
    if app.parallel <= 1:
        return
    notebooks = [d for d in docnames if str(env.doc2path(d)).endswith(".ipynb")]
    times = _load_times(app)
    notebooks.sort(key=lambda d: -times.get(d, 0.0))
    _own_chunk.clear()
    _own_chunk.update(notebooks)
    others = [d for d in docnames if d not in _own_chunk]
    docnames[:] = notebooks + others


def _write_times(app, exception) -> None:
    if exception is not None:
        return
    from myst_nb.sphinx_ import NbMetadataCollector

    times = {}
    for docname in sorted(app.env.all_docs):
        data = NbMetadataCollector.get_exec_data(app.env, docname)
        if data and data.get("runtime") is not None:
            times[docname] = round(float(data["runtime"]), 1)
    if times:
        path = _times_file(app)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(times, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        os.replace(tmp, path)


def setup(app):
    sphinx_builders.make_chunks = make_chunks
    app.connect("builder-inited", _declare_parallel_safe)
    app.connect("env-before-read-docs", _order)
    app.connect("build-finished", _write_times)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
