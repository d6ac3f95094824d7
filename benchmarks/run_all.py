"""Run every benchmark in this folder and print their ratios in one table.

Each ``bench_*.py`` module has a ``main()`` that measures lfdtext against a
reference implementation in the same run and returns ``{name: ratio}``.
Usage: ``python benchmarks/run_all.py [NAME ...]``.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the benchmarks share timing.py


def main(argv: list[str] | None = None) -> int:
    names = argv if argv else None
    rows = []
    for path in sorted(HERE.glob("bench_*.py")):  # timing.py is a helper, not a benchmark
        if names and path.stem not in names and path.stem.removeprefix("bench_") not in names:
            continue
        print(f"\n=== {path.stem} ===", flush=True)
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        argv_saved, sys.argv = sys.argv, [str(path)]  # each main() parses its own defaults
        try:
            result = module.main() or {}
        finally:
            sys.argv = argv_saved
        rows += [(path.stem, k, v) for k, v in result.items()]
    print("\n=== summary ===")
    for bench, key, value in rows:
        print(f"{bench:22s} {key:48s} {value:10.3f}" if isinstance(value, float)
              else f"{bench:22s} {key:48s} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
