"""Every function of ``lfdtext`` is short enough to read at once: at most 80 lines.

A function's length runs from its first decorator (or its ``def``) to its
last line, less its docstring. Every module is parsed with :mod:`ast`
(nothing is imported or run), nested functions and methods included.
"""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "lfdtext"
MAX_LINES = 80

#: Functions still being split, by (path under lfdtext/, name), with the reason.
#: An entry that is no longer too long must be removed (see the last test).
ALLOWED: dict[tuple[str, str], str] = {}


def _docstring_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines from the docstring's first line to the first statement after it."""
    body = node.body
    if (len(body) > 1 and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str)):
        return body[1].lineno - body[0].lineno
    return 0


def function_lengths(root: Path = PACKAGE) -> dict[tuple[str, str, int], int]:
    """Length of every function under ``root``, by (relative path, name, line)."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = node.decorator_list[0].lineno if node.decorator_list else node.lineno
                length = node.end_lineno - first + 1 - _docstring_lines(node)
                out[(rel, node.name, node.lineno)] = length
    return out


def _too_long() -> dict[tuple[str, str, int], int]:
    return {key: n for key, n in function_lengths().items() if n > MAX_LINES}


def test_no_function_is_longer_than_80_lines():
    bad = {key: n for key, n in _too_long().items() if key[:2] not in ALLOWED}
    listing = "\n".join(f"  lfdtext/{path}:{line} {name}: {n} lines"
                        for (path, name, line), n in sorted(bad.items()))
    assert not bad, f"functions over {MAX_LINES} lines (split them into stages):\n{listing}"


def test_every_allowed_function_is_still_too_long():
    long_now = {key[:2] for key in _too_long()}
    stale = sorted(set(ALLOWED) - long_now)
    assert not stale, f"no longer over {MAX_LINES} lines, remove from ALLOWED: {stale}"


def test_the_measure_counts_decorators_and_skips_docstrings(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(78))
    (tmp_path / "m.py").write_text(
        "import functools\n\n"
        "@functools.lru_cache\n"
        "def decorated():\n"
        '    """Two lines\n    of docstring."""\n'
        f"{body}\n"
        "    return 0\n\n\n"
        "def short():\n    return 1\n",
        encoding="utf-8")
    lengths = {name: n for (_, name, _), n in function_lengths(tmp_path).items()}
    assert lengths == {"decorated": 81, "short": 2}
