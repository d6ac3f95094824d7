"""The book's parallel build: notebooks in chunks of their own, longest first
(book/_ext/lfdtext_parallel.py), and the build script's one option (book/build.py)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "book" / "_ext"))
import lfdtext_parallel as par  # noqa: E402
from sphinx.util.parallel import make_chunks as sphinx_make_chunks  # noqa: E402


class _Env:
    def doc2path(self, docname):
        return Path(docname + (".ipynb" if docname.startswith("notebooks/") else ".md"))


def _app(tmp_path, parallel=2):
    return SimpleNamespace(parallel=parallel, outdir=str(tmp_path / "html"))


def test_notebooks_first_longest_first_each_in_its_own_chunk(tmp_path):
    (tmp_path / "execution-times.json").write_text(json.dumps(
        {"notebooks/a": 5.0, "notebooks/b": 50.0, "notebooks/c": 20.0}), encoding="utf-8")
    pages = [f"book/p{i:02d}" for i in range(30)]
    docnames = ["notebooks/a", *pages, "notebooks/b", "notebooks/c", "notebooks/new"]
    par._order(_app(tmp_path), _Env(), docnames)
    assert docnames[:4] == ["notebooks/b", "notebooks/c", "notebooks/a", "notebooks/new"]
    assert docnames[4:] == pages
    chunks = par.make_chunks(docnames, 2)
    assert chunks[:4] == [[d] for d in docnames[:4]]
    assert chunks[4:] == sphinx_make_chunks(pages, 2)          # the pages as Sphinx cuts them
    assert sorted(sum(chunks, [])) == sorted(docnames)          # every document exactly once


def test_serial_build_keeps_sphinx_order(tmp_path):
    docnames = ["book/x", "notebooks/a"]
    par._order(_app(tmp_path, parallel=1), _Env(), docnames)
    assert docnames == ["book/x", "notebooks/a"]


@pytest.mark.parametrize("content", ["not json", '["a"]', '{"notebooks/a": "slow"}'])
def test_unreadable_times_fall_back_to_the_reference(tmp_path, content):
    (tmp_path / "execution-times.json").write_text(content, encoding="utf-8")
    reference = json.loads(par.REFERENCE_TIMES.read_text(encoding="utf-8"))
    assert par._load_times(_app(tmp_path)) == reference


def test_undeclared_extensions_are_declared_safe_only_where_they_are():
    ext = {n: SimpleNamespace(parallel_read_safe=None, parallel_write_safe=None)
           for n in par.PARALLEL_SAFE_UNDECLARED}
    par._declare_parallel_safe(SimpleNamespace(extensions=ext,
                                               builder=SimpleNamespace(format="latex")))
    assert ext["sphinx_multitoc_numbering"].parallel_read_safe is True
    assert ext["sphinx_jupyterbook_latex"].parallel_read_safe is None   # LaTeX: left alone


@pytest.mark.parametrize("jobs", ["0", "two", None])
def test_build_script_refuses_a_bad_jobs_value_in_one_line(jobs):
    args = [sys.executable, str(ROOT / "book" / "build.py"), "--jobs"] + ([jobs] if jobs else [])
    run = subprocess.run(args, capture_output=True, text=True, cwd=ROOT)
    assert run.returncode != 0
    assert run.stderr.strip() == "book/build.py: --jobs takes a positive whole number"
