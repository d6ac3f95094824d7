"""The package as a user installs it: build, check, install into clean environments, run.

Run by ``make wheel-check`` (part of ``make test``)::

    .venv/bin/python tests/wheel/check_wheel.py

1. ``python -m build`` makes the sdist and, from it, the wheel; ``twine check``
   checks both; the wheel must hold every module of ``lfdtext/`` and every file
   of ``data/`` (the data sets, their READMEs and licences).
2. The wheels of the dependencies are gathered once into ``_build/wheelhouse``
   (at the versions ``.venv`` has, from the machine's package index), so that
   every later run installs with ``--no-index`` and fetches nothing.
3. A virtual environment in a temporary folder outside the repository gets
   the core dependencies only (``pip install lfdtext``) and runs, from that
   folder, the README's Python example, every data set's checksum, the
   writing room without the robot, QGMR without numba, and the errors that
   name a missing extra.
4. The same environment then gets the extra (``pip install "lfdtext[robot]"``),
   builds ``iiwa()`` and checks one inverse-kinematics and one
   inverse-dynamics call against Pinocchio's own forward kinematics and mass
   matrix.

It prints the time of every step and the sizes of the wheel and of the core
installation, and ends with the line ``N passed, N failed``.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WORK = Path(tempfile.gettempdir())   # main() makes a fresh folder there, outside the repository
WHEELHOUSE = ROOT / "_build" / "wheelhouse"
EXTRAS_ABSENT = ("pinocchio", "mujoco", "meshcat", "matplotlib", "numba", "distributed", "sklearn")

CORE_CHECK = r'''
import importlib.util, subprocess, sys, time
t0 = time.perf_counter()
import lfdtext
print(f"import lfdtext: {time.perf_counter() - t0:.3f} s")
assert __REPO__ not in lfdtext.__file__, lfdtext.__file__
absent = __ABSENT__
assert not [m for m in absent if importlib.util.find_spec(m)], "an extra's library is installed"
assert "scipy" not in sys.modules, "import lfdtext loaded scipy"

from lfdtext import datasets
root = datasets.data_dir()
assert "site-packages" in str(root) and __REPO__ not in str(root), root
for rel in datasets.CHECKSUMS:            # every file is in the wheel and matches its sha256
    datasets.data_path(rel)
assert (root / "letters2d" / "COPYING").is_file() and (root / "hanzi" / "ARPHICPL.TXT").is_file()

namespace = {}
exec(compile(__README__, "README.md", "exec"), namespace)   # the README's example, as written
assert namespace["mean"].shape == (50, 2) and namespace["cov"].shape == (50, 2, 2)

import numpy as np
import lfdtext.writing
from lfdtext.robot import WritingPad, default_pad
from lfdtext.writing import StrokeLibrary, classify_stroke, compose_character, synthesize_session
strokes = [s for c in "一二三十" for s in datasets.load_hanzi_medians(c)]
library = StrokeLibrary(3, random_state=0).fit(strokes)
generated = compose_character("土", library)
assert len(generated.strokes) == 3 and all(np.isfinite(s).all() for s in generated.strokes)
assert isinstance(default_pad(), WritingPad)
assert synthesize_session("一", robot=False).positions.shape[1] == 3

from lfdtext import GMR, QGMR
from lfdtext.quantum import _kernel
assert _kernel.kernel() is None             # no numba: the numpy path
t = np.linspace(0, 1, 200)
y = np.column_stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t)])
q = QGMR(n_components=6, max_iter=500, random_state=0).fit(t, y).predict(t)
assert np.sqrt(np.mean((q - y) ** 2)) < 0.1

for name, extra in (("lfdtext.robot.iiwa", "robot"), ("lfdtext.writing.write_text", "robot")):
    module, attr = name.rsplit(".", 1)
    try:
        getattr(__import__(module, fromlist=[attr]), attr)
    except ImportError as exc:
        assert f'pip install "lfdtext[{extra}]"' in str(exc), exc
    else:
        raise AssertionError(f"{name} imported without its extra")
cli = subprocess.run([sys.executable, "-m", "lfdtext", "list"], capture_output=True, text=True)
assert cli.returncode == 2 and cli.stderr.count("\n") == 1 and "lfdtext[robot]" in cli.stderr, cli
print("core checks passed")
'''

ROBOT_CHECK = r'''
import numpy as np
import pinocchio as pin
from lfdtext.robot import iiwa, inverse_kinematics
arm = iiwa()
rng = np.random.default_rng(0)
q_ref = arm.neutral() + 0.3 * rng.standard_normal(arm.nq)
target, _ = arm.forward_kinematics(q_ref)
q = inverse_kinematics(arm, target[None, :])[0]
pin.framesForwardKinematics(arm.model, arm.data, q)        # Pinocchio's own FK of the IK answer
reached = arm.data.oMf[arm.model.getFrameId("pen_tip")].translation
assert np.linalg.norm(reached - target) < 1e-4, (reached, target)
v, a = rng.standard_normal(arm.nq), rng.standard_normal(arm.nq)
M = pin.crba(arm.model, arm.data, q)
M = np.triu(M) + np.triu(M, 1).T
expected = M @ a + pin.nonLinearEffects(arm.model, arm.data, q, v)
np.testing.assert_allclose(arm.inverse_dynamics(q, v, a), expected, rtol=1e-9, atol=1e-9)
print("robot checks passed")
'''


def run(cmd: list, *, cwd: Path | None = None, env: dict | None = None, check: bool = True,
        quiet: bool = False) -> subprocess.CompletedProcess:
    out = subprocess.run([str(c) for c in cmd], cwd=cwd or WORK, env=env or clean_env(),
                         capture_output=True, text=True)
    if not quiet or (check and out.returncode):
        sys.stdout.write(out.stdout[-4000:])
        sys.stdout.write(out.stderr[-4000:])
    if check and out.returncode:
        raise RuntimeError(f"{cmd[:4]} exited with status {out.returncode}")
    return out


def clean_env() -> dict:
    """The caller's environment without what would point Python at the repository."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "LFDTEXT_DATA", "VIRTUAL_ENV", "PYTHONHOME")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


def readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    if not blocks:
        raise RuntimeError("README.md has no Python example")
    return "\n".join(blocks)


def build() -> tuple[Path, Path]:
    dist = WORK / "dist"
    run([sys.executable, "-m", "build", "--outdir", dist, ROOT], cwd=ROOT, quiet=True)
    run([sys.executable, "-m", "twine", "check", "--strict", *sorted(dist.iterdir())])
    (wheel,) = dist.glob("lfdtext-*.whl")
    (sdist,) = dist.glob("lfdtext-*.tar.gz")
    return wheel, sdist


def check_wheel_contents(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "lfdtext").rglob("*.py")
               if "__pycache__" not in p.parts}
    data = {"lfdtext/data/" + p.relative_to(ROOT / "data").as_posix()
            for p in (ROOT / "data").rglob("*")
            if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".py"}
    missing = sorted((modules | data | {"lfdtext/data/__init__.py"}) - names)
    if missing:
        raise RuntimeError(f"the wheel lacks {missing}")


def fill_wheelhouse(wheel: Path) -> None:
    """Wheels of every dependency of ``lfdtext[robot]`` at .venv's versions, fetched once."""
    WHEELHOUSE.mkdir(parents=True, exist_ok=True)
    frozen = run([sys.executable, "-m", "pip", "freeze", "--exclude-editable"], quiet=True).stdout
    pins = [line for line in frozen.splitlines() if re.fullmatch(r"[A-Za-z0-9_.\-]+==\S+", line)]
    constraints = WORK / "constraints.txt"
    constraints.write_text("\n".join(pins) + "\n", encoding="utf-8")
    wanted = [sys.executable, "-m", "pip", "wheel", "--quiet", "--wheel-dir", WHEELHOUSE,
              "-c", constraints, f"{wheel}[robot]"]
    offline = run([*wanted, "--no-index", "--find-links", WHEELHOUSE], check=False, quiet=True)
    if offline.returncode:
        print("wheelhouse: fetching the missing wheels from the package index")
        run(wanted, quiet=True)
    for stale in WHEELHOUSE.glob("lfdtext-*.whl"):
        stale.unlink()


def make_venv(name: str, requirement: str) -> Path:
    venv = WORK / name
    run([sys.executable, "-m", "venv", venv])
    py = venv / "bin" / "python"
    install(py, requirement)
    return py


def install(py: Path, requirement: str) -> Path:
    run([py, "-m", "pip", "install", "--quiet", "--no-compile", "--no-index",
         "--find-links", WHEELHOUSE, requirement], quiet=True)
    return py


def du(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file() and not p.is_symlink())


def main() -> int:
    global WORK
    WORK = Path(tempfile.mkdtemp(prefix="lfdtext-wheel-check-"))
    steps: list[tuple[str, float]] = []
    passed = failed = 0

    def step(name: str, fn, *args):
        nonlocal passed, failed
        t0 = time.perf_counter()
        try:
            value = fn(*args)
        except Exception as exc:   # report every failing step, then fail
            failed += 1
            print(f"FAILED {name}: {exc}")
            value = None
        else:
            passed += 1
        steps.append((name, time.perf_counter() - t0))
        return value

    built = step("build sdist + wheel, twine check", build)
    if built is None:
        print(f"{passed} passed, {failed + 1} failed")
        return 1
    wheel, sdist = built
    step("wheel holds every module and data file", check_wheel_contents, wheel)
    step("wheelhouse", fill_wheelhouse, wheel)
    core = step("install lfdtext (core) into a clean venv", make_venv, "core", str(wheel))
    if core is not None:
        script = (CORE_CHECK.replace("__ABSENT__", repr(EXTRAS_ABSENT))
                  .replace("__REPO__", repr(str(ROOT))).replace("__README__", repr(readme_example())))
        step("core: README example, data, writing, QGMR, extras' errors",
             run, [core, "-c", textwrap.dedent(script)])
        site = next((WORK / "core" / "lib").glob("python*/site-packages"))
        core_size = du(site)
        robot = step("add the extra robot to it", install, core, f"{wheel}[robot]")
        if robot is not None:
            robot_size = du(site)
            step("robot: iiwa(), IK, inverse dynamics", run, [robot, "-c", ROBOT_CHECK])

    for name, seconds in steps:
        print(f"{seconds:7.1f} s  {name}")
    print(f"wheel {wheel.name}: {wheel.stat().st_size / 2**20:.1f} MiB; "
          f"sdist: {sdist.stat().st_size / 2**20:.1f} MiB")
    if core is not None:
        print(f"core install: site-packages {core_size / 2**20:.0f} MiB"
              + (f"; with the extra robot {robot_size / 2**20:.0f} MiB" if robot is not None else ""))
    print(f"{passed} passed, {failed} failed")
    if failed:
        print(f"the environments are left in {WORK}")
    else:
        shutil.rmtree(WORK, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
