"""The package's import graph runs one way: data -> models -> robot -> writing -> experiments -> cli.

Every module of ``lfdtext`` is given its layer in :data:`LAYERS`; a module may
import from its own layer or a lower one, never from a higher one, and the
graph of imports between modules has no cycle. Imports are read from the
source with :mod:`ast` (nothing is executed), including imports inside
functions and ``if TYPE_CHECKING:`` blocks, since a deferred import that runs
back up is still a dependency that runs back up.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "lfdtext"

ORDER = ("data", "models", "robot", "writing", "experiments", "cli")

#: The layer of every module. A name ending in ``.*`` stands for a subpackage
#: and every module inside it.
LAYERS = {
    # data: reading data files, checking inputs, aligning and filtering recordings
    "lfdtext.datasets": "data",
    "lfdtext._extras": "data",   # the optional libraries by extra, and their error message
    "lfdtext._lazy": "data",     # package names imported on first use
    "lfdtext.validation": "data",
    "lfdtext.align": "data",
    "lfdtext.persistence": "data",
    "lfdtext.sweep": "data",   # the grid runner: knows nothing of the models
    # models: the estimators and the mathematics they share
    "lfdtext": "models",
    "lfdtext.base": "models",
    "lfdtext.planar": "models",
    "lfdtext.kernels": "models",
    "lfdtext.gaussian": "models",
    "lfdtext.mixture": "models",
    "lfdtext.gmr": "models",
    "lfdtext.quantum": "models",
    "lfdtext.quantum.*": "models",
    "lfdtext.gp": "models",
    "lfdtext.gp.*": "models",
    "lfdtext.dmp": "models",
    "lfdtext.approximators": "models",
    "lfdtext.approximators.*": "models",
    "lfdtext._em": "models",
    "lfdtext._threads": "models",
    "lfdtext.tpgmm": "models",
    "lfdtext.tpgmm.*": "models",
    "lfdtext.dsgmr": "models",
    "lfdtext.dsgmr.*": "models",
    "lfdtext.pibb": "models",
    "lfdtext.viapoint": "models",
    "lfdtext.viapoint.*": "models",
    # robot: the iiwa in Pinocchio, MuJoCo and meshcat
    "lfdtext.robot": "robot",
    "lfdtext.robot.model": "robot",
    "lfdtext.robot.ik": "robot",
    "lfdtext.robot.workspace": "robot",
    "lfdtext.robot.excitation": "robot",
    "lfdtext.robot.simulation": "robot",
    "lfdtext.robot.animation": "robot",
    "lfdtext.robot.timing": "robot",
    "lfdtext.robot.impedance": "robot",
    # writing: teaching the robot to write characters
    "lfdtext.writing": "writing",
    "lfdtext.writing.demonstrations": "writing",
    "lfdtext.writing.ink": "writing",
    "lfdtext.writing.hands": "writing",
    "lfdtext.writing.segmentation": "writing",
    "lfdtext.writing.strokes": "writing",
    "lfdtext.writing.composition": "writing",
    "lfdtext.writing.compound": "writing",
    "lfdtext.writing.playback": "writing",
    "lfdtext.writing.library_cache": "writing",
    "lfdtext.writing.teaching": "writing",
    "lfdtext.writing.layout": "writing",
    "lfdtext.writing.tp_strokes": "writing",
    "lfdtext.writing.kinematics": "writing",
    # experiments: one module per chapter, plus the framework and the figures' fonts
    "lfdtext.experiments": "experiments",
    "lfdtext.experiments._fonts": "experiments",
    "lfdtext.experiments._figures": "experiments",
    "lfdtext.experiments._display": "experiments",
    "lfdtext.experiments._stats": "experiments",
    "lfdtext.experiments._sessions": "experiments",
    "lfdtext.experiments.rigid_body_dynamics": "experiments",
    "lfdtext.experiments.gmm": "experiments",
    "lfdtext.experiments.gmr": "experiments",
    "lfdtext.experiments.qgmr_experiments": "experiments",
    "lfdtext.experiments._qgmr_demonstrations": "experiments",
    "lfdtext.experiments.multitask_gp": "experiments",
    "lfdtext.experiments.writing": "experiments",
    "lfdtext.experiments.tpgmm": "experiments",
    "lfdtext.experiments.tp_writing": "experiments",
    "lfdtext.experiments.dsgmr": "experiments",
    "lfdtext.experiments.approximators": "experiments",
    "lfdtext.experiments.pibb": "experiments",
    "lfdtext.experiments.real_hands": "experiments",
    # cli: the command line
    "lfdtext.cli": "cli",
    "lfdtext.__main__": "cli",
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))
            if "__pycache__" not in p.parts}


def layer_of(name: str) -> str | None:
    if name in LAYERS:
        return LAYERS[name]
    parts = name.split(".")
    for i in range(len(parts) - 1, 0, -1):
        key = ".".join(parts[:i]) + ".*"
        if key in LAYERS:
            return LAYERS[key]
    return None


def imported_modules(name: str, path: Path, known: set[str]) -> set[str]:
    """The ``lfdtext`` modules that ``name`` (the module at ``path``) imports."""
    is_package = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # "from pkg import sub" imports the submodule pkg.sub when there is one
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod
                       for a in node.names]
        else:
            continue
        for t in targets:
            if t == "lfdtext" or t.startswith("lfdtext."):
                while t not in known and "." in t:   # "import lfdtext.robot.model.x" -> module
                    t = t.rsplit(".", 1)[0]
                if t != name:
                    out.add(t)
    return out


MODULES = package_modules()
GRAPH = {name: imported_modules(name, path, set(MODULES)) for name, path in MODULES.items()}


def test_every_module_has_a_layer():
    missing = sorted(n for n in MODULES if layer_of(n) is None)
    assert not missing, (
        f"modules without a layer: {missing}. Add each to LAYERS in tests/test_layering.py "
        f"with one of {ORDER} (the lowest layer whose modules are all it needs)")
    assert set(LAYERS.values()) <= set(ORDER)


def test_imports_never_run_back_up():
    wrong = []
    for name, deps in GRAPH.items():
        here = layer_of(name)
        if here is None:
            continue   # reported by test_every_module_has_a_layer
        for dep in sorted(deps):
            there = layer_of(dep)
            if there is not None and ORDER.index(there) > ORDER.index(here):
                wrong.append(f"{name} ({here}) imports {dep} ({there})")
    assert not wrong, "imports from a higher layer:\n" + "\n".join(wrong)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of nodes (first == last), or None (depth-first search)."""
    state: dict[str, int] = {}   # 1 = on the current path, 2 = finished
    stack: list[str] = []

    def visit(u: str) -> list[str] | None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if v not in state:
                found = visit(v)
                if found:
                    return found
        state[u] = 2
        stack.pop()
        return None

    for u in sorted(graph):
        if u not in state:
            found = visit(u)
            if found:
                return found
    return None


def test_no_import_cycle():
    cycle = find_cycle(GRAPH)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


# ------------------------------------------------------- the checker itself can fail
def test_checker_finds_a_cycle_and_an_upward_import(tmp_path):
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    pkg = tmp_path / "lfdtext"
    (pkg / "robot").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "robot" / "__init__.py").write_text("from .model import Arm\n")
    src = pkg / "robot" / "model.py"
    src.write_text("import numpy\n\ndef f():\n    from lfdtext.experiments import gmm\n")
    known = {"lfdtext", "lfdtext.robot", "lfdtext.robot.model", "lfdtext.experiments",
             "lfdtext.experiments.gmm"}
    assert imported_modules("lfdtext.robot.model", src, known) == {"lfdtext.experiments.gmm"}
    assert imported_modules("lfdtext.robot", pkg / "robot" / "__init__.py", known) == {
        "lfdtext.robot.model"}
    assert layer_of("lfdtext.quantum.solvers") == "models"
    assert layer_of("lfdtext.newthing") is None


@pytest.mark.parametrize("name", ["lfdtext.robot", "lfdtext.writing", "lfdtext.experiments"])
def test_rooms_do_not_load_heavy_viewers_on_import(name):
    """Importing a room loads neither MuJoCo, meshcat nor matplotlib (checked in a fresh interpreter)."""
    import subprocess
    import sys

    code = (f"import sys, {name}; "
            "print(sorted(m for m in ('mujoco', 'meshcat', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
