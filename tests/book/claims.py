"""Mutation test of the chapters' claim checks, run inside the build's kernels.

Every ``assert`` in a chapter states a reading of its results ("A is lower
than B in every data set", "within 15 %", "10 of 10 splits"). A check binds
only if it fails when its reading is false. This module makes each check
prove that while the strict build executes the chapter:

* an IPython AST transformer rewrites every ``assert TEST, MESSAGE`` of a
  cell into a call that evaluates ``TEST`` as written (and raises
  ``AssertionError(MESSAGE)`` as ``assert`` does) and then evaluates it once
  more for every *atom* of the test with that atom's outcome reversed;
* an atom is one comparison (each link of a chain ``a < b < c`` separately;
  elementwise over arrays) or, where a test has none at a boolean position, a
  predicate call (``np.allclose(...)``, ``x.any()``) or a bare value;
* the mutations of an atom set its outcome to false, and then to true, for
  every element at once (for a single comparison one of the two is its
  reversal: "the guarded value lies on the other side of the bound the
  sentence states"; for an elementwise comparison they are "no element
  satisfies it" and "every element does", so ``np.all``, ``any(...)``,
  shares and counts all turn); the check must fail under at least one of
  them: its test must be falsy, or raise. An atom under which the test stays
  true both ways is a *survivor*: that part of the check cannot fail (an
  ``or`` with a branch that always holds, a condition that does not reach
  the verdict);
* comparisons that only select elements (a mask inside ``x[...]``) are not
  readings and are left alone;
* a check whose message starts with ``"identity"`` states something true by
  construction (an algebraic identity, a property of the method); it still
  runs, but is not mutated or counted.

The verdicts go, one JSON file per kernel, to ``$LFDTEXT_CLAIMS_DIR``; each
record names its cell by the SHA-256 of the cell's source, so
``tests/test_claims.py`` can place it in its chapter. The kernels load this
module through an IPython start-up file that the Makefile writes into the
build's own ``IPYTHONDIR`` (``_build/ipython``), and only in the strict build.
"""
from __future__ import annotations

import ast
import hashlib
import json
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

#: a check whose message starts with this is an identity: run, not mutated
IDENTITY_PREFIX = "identity"
_CLAIM = "__lfdtext_claim"
_ATOM = "__lfdtext_atom"
_FLIP = "__lfdtext_flip"


def cell_key(source: str) -> str:
    """The key of a cell: SHA-256 of its source as the notebook stores it."""
    return hashlib.sha256(source.encode("utf-8")).hexdigest()


def _is_identity(message: ast.expr | None) -> bool:
    if isinstance(message, ast.Constant) and isinstance(message.value, str):
        return message.value.startswith(IDENTITY_PREFIX)
    if isinstance(message, ast.JoinedStr) and message.values:
        first = message.values[0]
        return (isinstance(first, ast.Constant) and isinstance(first.value, str)
                and first.value.startswith(IDENTITY_PREFIX))
    return False


def _has_reading(node: ast.AST) -> bool:
    """Whether a comparison occurs in ``node`` outside the slices of subscripts."""
    if isinstance(node, ast.Compare):
        return True
    if isinstance(node, ast.Subscript):
        return _has_reading(node.value)
    return any(_has_reading(child) for child in ast.iter_child_nodes(node))


class _Atoms(ast.NodeTransformer):
    """Wrap every atom of an assert's test in ``__lfdtext_atom(flip, i, expr)``."""

    def __init__(self) -> None:
        self.kinds: list[str] = []

    def _wrap(self, node: ast.expr, kind: str) -> ast.expr:
        i = len(self.kinds)
        self.kinds.append(kind)
        return ast.Call(ast.Name(_ATOM, ast.Load()),
                        [ast.Name(_FLIP, ast.Load()), ast.Constant(i), node], [])

    def visit_Subscript(self, node: ast.Subscript) -> ast.expr:
        node.value = self.visit(node.value)  # a mask in the slice selects, it is no reading
        return node

    def visit_Compare(self, node: ast.Compare) -> ast.expr:
        node = self.generic_visit(node)  # comparisons nested in operands first
        links = []
        left = node.left
        for op, right in zip(node.ops, node.comparators):
            links.append(self._wrap(ast.Compare(left, [op], [right]), "compare"))
            left = right
        return links[0] if len(links) == 1 else ast.BoolOp(ast.And(), links)

    def boolean(self, node: ast.expr) -> ast.expr:
        """Transform a node at a boolean position (the test, and/or, not)."""
        if isinstance(node, ast.BoolOp):
            node.values = [self.boolean(v) for v in node.values]
            return node
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            node.operand = self.boolean(node.operand)
            return node
        if _has_reading(node):
            return self.visit(node)
        kind = "predicate" if isinstance(node, ast.Call) else "value"
        return self._wrap(node, kind)


class ClaimTransformer(ast.NodeTransformer):
    """The IPython AST transformer: every assert becomes a mutation-tested claim."""

    def visit_Assert(self, node: ast.Assert) -> ast.stmt:
        identity = _is_identity(node.msg)
        text = ast.unparse(node.test)[:200]
        atoms = _Atoms()
        test = node.test if identity else atoms.boolean(node.test)
        args = ast.arguments(posonlyargs=[], args=[ast.arg(_FLIP)], kwonlyargs=[],
                             kw_defaults=[], defaults=[])
        message = node.msg if node.msg is not None else ast.Constant(None)
        call = ast.Call(ast.Name(_CLAIM, ast.Load()), [
            ast.Constant(node.lineno),
            ast.Lambda(args, test),
            ast.Lambda(ast.arguments(posonlyargs=[], args=[], kwonlyargs=[],
                                     kw_defaults=[], defaults=[]), message),
            ast.Constant(",".join(atoms.kinds)), ast.Constant(identity),
            ast.Constant(text),
        ], [])
        return ast.copy_location(ast.Expr(call), node)


def atom(flip: tuple[int, bool] | None, i: int, value: Any) -> Any:
    """The atom's value, or, when ``flip = (i, outcome)`` names it, that outcome everywhere."""
    if flip is None or flip[0] != i:
        return value
    if isinstance(value, np.ndarray):
        return np.full(value.shape, flip[1])
    return flip[1]


class Recorder:
    """The verdicts of one kernel's checks, kept in a JSON file."""

    def __init__(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / f"claims-{os.getpid()}.json"
        self.cell = ""
        self.records: dict[str, dict[str, Any]] = {}
        self.changed = False

    def pre_run_cell(self, info: Any) -> None:
        self.cell = cell_key(info.raw_cell)

    def claim(self, lineno: int, test: Callable[[Any], Any],
              message: Callable[[], Any], atom_kinds: str, identity: bool,
              text: str) -> None:
        if not test(None):
            text_ = message()
            raise AssertionError() if text_ is None else AssertionError(text_)
        kinds = atom_kinds.split(",") if atom_kinds else []
        key = f"{self.cell}:{lineno}"
        rec = self.records.setdefault(key, {
            "cell": self.cell, "line": lineno, "test": text, "identity": identity,
            "kinds": kinds, "evaluations": 0, "survived": [], "raised": []})
        rec["evaluations"] += 1
        self.changed = True
        for i in range(0 if identity else len(kinds)):
            if not any(self._fails(test, (i, outcome), rec) for outcome in (False, True)):
                if i not in rec["survived"]:
                    rec["survived"].append(i)

    @staticmethod
    def _fails(test: Callable[[Any], Any], flip: tuple[int, bool], rec: dict[str, Any]) -> bool:
        """Whether the check fails (is falsy, or raises) under one mutation."""
        try:
            return not test(flip)
        except Exception as exc:  # the mutated check fails by raising
            if flip[0] not in rec["raised"]:
                rec["raised"].append(flip[0])
                rec.setdefault("errors", []).append(type(exc).__name__)
            return True

    def post_run_cell(self, result: Any) -> None:
        """Write the verdicts after a cell that checked something (not after every cell)."""
        if not self.changed:
            return
        self.changed = False
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(list(self.records.values())), encoding="utf-8")
        os.replace(tmp, self.path)


def install(ip: Any, folder: Path) -> Recorder:
    """Register the transformer and the recorder in an IPython shell."""
    recorder = Recorder(folder)
    ip.ast_transformers.append(ClaimTransformer())
    ip.user_ns[_CLAIM] = recorder.claim
    ip.user_ns[_ATOM] = atom
    ip.events.register("pre_run_cell", recorder.pre_run_cell)
    ip.events.register("post_run_cell", recorder.post_run_cell)
    return recorder
