"""The chapters' claim checks fail when their readings are false (mutation test).

The strict build (``make book-strict``) executes every chapter with the
claim transformer of ``tests/book/claims.py`` installed in its kernels: each
``assert`` runs as written and then once per atom (a comparison, a predicate
or a bare value) with that atom's outcome reversed, and must fail every time.
This test reads the verdicts (``_build/claims``), places every check in its
chapter by its cell, and requires that

* every assert of every chapter ran in the build (none left unreached, but
  for those under an ``if`` on ``SCALE``, which check another scale's
  readings and are counted apart),
* no atom survived its mutation (0 survivors),

and prints, chapter by chapter, the checks, their atoms, the identities (checks
whose message starts with "identity": true by construction, run but not
mutated or counted) and the survivors. Run after the build:
``make book-strict executed`` (``make test`` does both).
"""
from __future__ import annotations

import ast
import json
import os
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CLAIMS = Path(os.environ.get("LFDTEXT_CLAIMS_DIR", ROOT / "_build" / "claims"))
sys.path.insert(0, str(ROOT / "tests" / "book"))
from claims import cell_key  # noqa: E402


def _chapters() -> list[str]:
    """The chapter notebooks of ``_toc.yml`` (those under ``$LFDTEXT_CLAIMS_CHAPTERS``, if set)."""
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text(encoding="utf-8"))
    files = [c["file"] for part in toc.get("parts", []) for c in part.get("chapters", [])]
    files = [f for f in files if (ROOT / (f + ".ipynb")).exists()]
    only = os.environ.get("LFDTEXT_CLAIMS_CHAPTERS")
    if only:
        prefix = only.removesuffix(".ipynb")
        files = [f for f in files if f == prefix or f.startswith(prefix.rstrip("/") + "/")]
        if not files:
            pytest.fail(f"LFDTEXT_CLAIMS_CHAPTERS={only!r} names no chapter of _toc.yml")
    return files


def _asserts(source: str) -> list[tuple[int, bool]]:
    """The asserts of a cell as the kernel parses it: (line, only at another scale).

    An assert inside an ``if`` whose condition reads ``SCALE`` checks a
    reading of another scale than the build's; it may go unreached.
    """
    from IPython.core.inputtransformer2 import TransformerManager

    tree = ast.parse(TransformerManager().transform_cell(source))
    found: list[tuple[int, bool]] = []

    def walk(node: ast.AST, scaled: bool) -> None:
        if isinstance(node, ast.Assert):
            found.append((node.lineno, scaled))
        inner = scaled or (isinstance(node, ast.If) and "SCALE" in ast.unparse(node.test))
        for child in ast.iter_child_nodes(node):
            walk(child, inner)

    walk(tree, False)
    return sorted(found)


def _records() -> dict[str, dict]:
    files = sorted(CLAIMS.glob("claims-*.json"))
    if not files:
        pytest.fail(f"no claim verdicts in {CLAIMS}: run the strict build first "
                    "(make book-strict)")
    out: dict[str, dict] = {}
    for f in files:
        for rec in json.loads(f.read_text(encoding="utf-8")):
            out[f"{rec['cell']}:{rec['line']}"] = rec
    return out


def _chapter_tally(chapter: str, records: dict[str, dict]) -> dict:
    nb = json.loads((ROOT / (chapter + ".ipynb")).read_text(encoding="utf-8"))
    tally = {"checks": 0, "identities": 0, "atoms": 0, "raised": 0,
             "unreached": [], "other scale": [], "survivors": []}
    for i, cell in enumerate(c for c in nb["cells"] if c["cell_type"] == "code"):
        source = "".join(cell["source"])
        if "assert" not in source:
            continue
        key = cell_key(source)
        for line, scaled in _asserts(source):
            rec = records.get(f"{key}:{line}")
            if rec is None:
                tally["other scale" if scaled else "unreached"].append(
                    f"code cell {i}, line {line}")
                continue
            if rec["identity"]:
                tally["identities"] += 1
                continue
            tally["checks"] += 1
            tally["atoms"] += len(rec["kinds"])
            tally["raised"] += len(rec["raised"])
            tally["survivors"] += [f"code cell {i}, line {line}: {rec['test']} "
                                   f"(atom {k}: {rec['kinds'][k]})" for k in rec["survived"]]
    return tally


def test_every_check_fails_when_its_reading_is_false(capsys):
    records = _records()
    rows, problems = [], []
    for chapter in _chapters():
        t = _chapter_tally(chapter, records)
        rows.append((chapter.split("/")[-1], t["checks"], t["atoms"], t["identities"],
                     len(t["other scale"]), len(t["survivors"]), len(t["unreached"])))
        problems += [f"{chapter}: survivor {s}" for s in t["survivors"]]
        problems += [f"{chapter}: not run in the build: {u}" for u in t["unreached"]]
    total = [sum(r[k] for r in rows) for k in range(1, 7)]
    with capsys.disabled():
        print("\nclaim checks of the chapters, mutation-tested as they ran:")
        print(f"  {'chapter':<24} {'checks':>6} {'atoms':>6} {'identities':>10} "
              f"{'other scale':>11} {'survivors':>9} {'unreached':>9}")
        for r in rows + [("total", *total)]:
            print(f"  {r[0]:<24} {r[1]:>6} {r[2]:>6} {r[3]:>10} {r[4]:>11} {r[5]:>9} {r[6]:>9}")
    assert total[0] > 0, "no claim check was counted"
    assert not problems, "\n".join(problems)
