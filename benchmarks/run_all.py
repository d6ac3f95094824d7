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


def main(argv: list[str] | None = None) -> int:
    names = argv if argv else None
    rows = []
    for path in sorted(HERE.glob("bench_*.py")):
        if names and path.stem not in names and path.stem.removeprefix("bench_") not in names:
            continue
        print(f"\n=== {path.stem} ===", flush=True)
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        result = module.main() or {}
        rows += [(path.stem, k, v) for k, v in result.items()]
    print("\n=== summary ===")
    for bench, key, value in rows:
        print(f"{bench:22s} {key:48s} {value:10.3f}" if isinstance(value, float)
              else f"{bench:22s} {key:48s} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
