"""Every printed and glued output of every chapter, against its reference.

The strict build executes each notebook once; this test compares what it
printed with ``tests/book/outputs/<chapter>.txt`` under nbval's comparison
rules (see ``outputs.py``). A change to the code that alters any number a
chapter shows fails here, not only when it breaks a claim check; when the
change is intended, renew the references with ``make outputs-reference``
(after a build) and commit the diff, which shows every number that moved.
"""
from __future__ import annotations

import difflib
import os
from pathlib import Path

import pytest

from outputs import executed_text, reference_path  # the same folder
from test_executed_notebooks import EXECUTED, _chapter_notebooks


@pytest.mark.parametrize("chapter", _chapter_notebooks())
def test_outputs_match_the_reference(chapter):
    if not (EXECUTED / (chapter + ".ipynb")).is_file():
        pytest.fail(f"{chapter}: no executed copy in {EXECUTED}: run the strict build first")
    ref = reference_path(chapter)
    assert ref.is_file(), (f"{chapter}: no reference outputs ({ref}); "
                           "create them with `make outputs-reference` after a build")
    got = executed_text(EXECUTED, chapter)
    want = ref.read_text(encoding="utf-8")
    if got != want:
        diff = list(difflib.unified_diff(want.splitlines(), got.splitlines(),
                                         "reference", "this build", lineterm="", n=1))
        shown = "\n".join(diff[:60]) + ("\n..." if len(diff) > 60 else "")
        pytest.fail(f"{chapter}: outputs differ from {ref.name} "
                    f"({sum(l.startswith('+') for l in diff) - 1} lines changed); "
                    f"if intended, run `make outputs-reference`:\n{shown}")
