"""The claim transformer of the book's mutation test (tests/book/claims.py).

Hand-written checks whose survivors are known: a check that binds has none,
an ``or`` with a branch that always holds, a bound that does not reach the
verdict and an identity are told apart.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "book"))
from claims import ClaimTransformer, Recorder, atom  # noqa: E402


def _run(code: str, tmp_path, **ns):
    recorder = Recorder(tmp_path)
    recorder.cell = "cell"
    tree = ast.fix_missing_locations(ClaimTransformer().visit(ast.parse(code)))
    ns.update(np=np, __lfdtext_claim=recorder.claim, __lfdtext_atom=atom)
    exec(compile(tree, "<cell>", "exec"), ns)
    return {r["line"]: r for r in recorder.records.values()}


def test_binding_checks_have_no_survivors(tmp_path):
    recs = _run("assert np.all(a < b), 'every'\n"
                "assert 0 < a[0] < 10\n"
                "assert int(np.sum(a > 1)) >= 2\n"
                "assert np.allclose(a + 1, b) and not np.any(np.isnan(a))\n",
                tmp_path, a=np.array([1.0, 2.0, 3.0]), b=np.array([2.0, 3.0, 4.0]))
    assert [len(recs[k]["kinds"]) for k in (1, 2, 3, 4)] == [1, 2, 2, 2]
    assert all(not r["survived"] for r in recs.values())


def test_branch_that_always_holds_survives(tmp_path):
    recs = _run("assert x < 5 or x > -1\nassert x < 5 or True\n", tmp_path, x=1.0)
    assert recs[1]["survived"] == [0, 1]  # each branch alone holds
    assert 0 in recs[2]["survived"]


def test_check_in_a_loop_is_mutated_at_every_pass(tmp_path):
    recs = _run("for v in xs:\n    assert v > 0 or v == 2\n", tmp_path, xs=[1, 2, 3])
    assert recs[2]["evaluations"] == 3
    # v > 0 holds at every pass whatever v == 2 says, and at v = 2 the converse
    assert sorted(recs[2]["survived"]) == [0, 1]


def test_any_share_and_count_turn_with_every_element(tmp_path):
    recs = _run("assert any(k > 2 for k in xs)\n"
                "assert np.mean(a <= 1) > np.mean(b <= 1) + 0.3\n"
                "assert (a >= 2).sum() < a.size\n", tmp_path,
                xs=[1, 3], a=np.array([0.0, 0.5, 3.0]), b=np.array([0.0, 3.0, 4.0]))
    assert all(not r["survived"] for r in recs.values())


def test_masks_are_not_mutated(tmp_path):
    recs = _run("assert np.allclose(lam[lam > 1e-12], [0.4, 0.6])\n", tmp_path,
                lam=np.array([0.0, 0.4, 0.6]))
    assert recs[1]["kinds"] == ["predicate"] and not recs[1]["survived"]


def test_identity_runs_but_is_not_mutated(tmp_path):
    recs = _run("assert x == x, 'identity: reflexive'\n", tmp_path, x=1.0)
    assert recs[1]["identity"] and recs[1]["kinds"] == [] and recs[1]["evaluations"] == 1


def test_false_check_raises_its_message(tmp_path):
    with pytest.raises(AssertionError, match="prose: lower"):
        _run("assert x < 0, 'prose: lower'\n", tmp_path, x=1.0)
    with pytest.raises(AssertionError):
        _run("assert x < 0\n", tmp_path, x=1.0)


def test_mutation_that_raises_counts_as_failing(tmp_path):
    recs = _run("assert d[k] > 0 if k in d else False\n", tmp_path, d={"a": 1}, k="a")
    assert not recs[1]["survived"]


def test_verdicts_are_written_whole(tmp_path):
    recorder = Recorder(tmp_path)
    recorder.records, recorder.changed = {"c:1": {"line": 1}}, True
    recorder.post_run_cell(None)
    assert recorder.path.read_text(encoding="utf-8") == '[{"line": 1}]'
    assert not list(tmp_path.glob("*.tmp"))


def test_a_cell_without_checks_writes_nothing(tmp_path):
    recorder = Recorder(tmp_path)
    recorder.post_run_cell(None)
    assert not recorder.path.exists()
