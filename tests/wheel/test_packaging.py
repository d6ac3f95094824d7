"""What the wheel holds and what needs an extra, checked without building anything.

The build and the clean installations themselves are checked by
``tests/wheel/check_wheel.py`` (``make wheel-check``).
"""
from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from lfdtext._extras import EXTRAS, MissingExtraError, as_missing_extra, require

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
#: distribution names whose top-level module has another name
MODULE_OF = {"pin": "pinocchio", "dask[distributed]": "distributed"}


def _name(requirement: str) -> str:
    for stop in "<>=!~ ;":
        requirement = requirement.split(stop)[0]
    return requirement.strip()


def test_every_package_directory_is_packaged():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "lfdtext").rglob("__init__.py")
             if "__pycache__" not in p.parts}
    assert listed - {"lfdtext.data"} == found, (
        "pyproject.toml's [tool.setuptools] packages must list every package of lfdtext/")
    assert PYPROJECT["tool"]["setuptools"]["package-dir"] == {"lfdtext.data": "data"}
    assert (ROOT / "data" / "__init__.py").is_file()


def test_core_dependencies_are_what_the_models_need():
    core = {_name(r) for r in PYPROJECT["project"]["dependencies"]}
    assert core == {"numpy", "scipy", "threadpoolctl", "joblib", "tqdm", "defusedxml"}
    extras = PYPROJECT["project"]["optional-dependencies"]
    for extra, modules in EXTRAS.items():
        names = {MODULE_OF.get(_name(r), _name(r)) for r in extras[extra]}
        assert set(modules) - {"dask"} <= names, (extra, names)
    assert {"build", "twine"} <= {_name(r) for r in extras["test"]}


def test_require_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pinocchio", None)     # as if not installed
    with pytest.raises(MissingExtraError, match=r'pip install "lfdtext\[robot\]"') as info:
        require("pinocchio", "robot")
    assert isinstance(info.value, ImportError) and info.value.name == "pinocchio"
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)   # even if imported before
    with pytest.raises(MissingExtraError, match=r"matplotlib\.pyplot .*lfdtext\[plot\]"):
        require("matplotlib.pyplot", "plot")
    with pytest.raises(ValueError, match="extra"):
        require("pinocchio", "plot")
    assert require("mujoco", "robot").__name__ == "mujoco"   # installed: the module itself


def test_a_plain_missing_module_is_named_by_its_extra():
    """What the command line prints when a module of an extra fails to import directly."""
    exc = as_missing_extra(ModuleNotFoundError("No module named 'matplotlib'", name="matplotlib.pyplot"))
    assert isinstance(exc, MissingExtraError) and 'pip install "lfdtext[plot]"' in str(exc)
    assert as_missing_extra(ModuleNotFoundError("x", name="a_module_that_is_nowhere")) is None
    same = MissingExtraError("m", name="numba")
    assert as_missing_extra(same) is same


def test_an_installed_module_that_fails_is_not_blamed_on_the_extra(tmp_path, monkeypatch):
    (tmp_path / "meshcat").mkdir()
    (tmp_path / "meshcat" / "__init__.py").write_text("import a_module_that_is_nowhere\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "meshcat", raising=False)
    with pytest.raises(ModuleNotFoundError, match="a_module_that_is_nowhere") as info:
        require("meshcat", "robot")
    assert not isinstance(info.value, MissingExtraError)
    monkeypatch.delitem(sys.modules, "meshcat", raising=False)


BLOCK = "import sys\nfor m in ('pinocchio', 'mujoco', 'meshcat', 'matplotlib', 'numba'): sys.modules[m] = None\n"


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", BLOCK + code], capture_output=True, text=True,
                          cwd=ROOT)


def test_writing_and_the_pad_without_the_robot_stack():
    out = _python("import lfdtext, lfdtext.writing\n"
                  "from lfdtext.writing import StrokeLibrary, segment_strokes, compose_character\n"
                  "from lfdtext.robot import WritingPad, default_pad\n"
                  "assert isinstance(default_pad(), WritingPad)\n"
                  "try:\n    from lfdtext.robot import iiwa\n"
                  "except ImportError as exc:\n    print(exc)\n")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ("pinocchio is not installed; it comes with lfdtext's extra "
                                  "'robot': pip install \"lfdtext[robot]\"")


def test_command_without_the_robot_stack_is_one_line():
    out = _python("from lfdtext.__main__ import main\nsys.exit(main(['list']))\n")
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and 'pip install "lfdtext[robot]"' in out.stderr
