"""The ``lfdtext`` command line.

``lfdtext list`` names the experiments; ``lfdtext reproduce CHAPTER [--full]
[--out DIR]`` runs one and writes its tables (CSV, Markdown) and figures (PNG).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Sequence

__all__ = ["main"]


def _cmd_list(args: argparse.Namespace) -> int:
    from lfdtext.experiments import registry

    for name, (summary, _) in registry().items():
        print(f"{name:28s} {summary}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    os.environ.setdefault("MPLBACKEND", "Agg")
    from lfdtext.experiments import registry, run_experiment

    reg = registry()
    if args.chapter not in reg:
        print(f"lfdtext: unknown chapter {args.chapter!r}; choose one of: "
              + ", ".join(reg), file=sys.stderr)
        return 2
    scale = "full" if args.full else "default"
    t0 = time.perf_counter()
    result = run_experiment(args.chapter, scale=scale, progress=True)
    out = args.out or os.path.join("reproduce", args.chapter, scale)
    written = result.save(out)
    for name, table in result.tables.items():
        print(f"\n{table.caption or name}\n{table.to_markdown()}")
    print(f"\nwrote {len(written)} files to {out} in {time.perf_counter() - t0:.1f} s")
    return 0


def _cmd_write(args: argparse.Namespace) -> int:
    os.environ.setdefault("MPLBACKEND", "Agg")
    from lfdtext.writing import write_text

    t0 = time.perf_counter()
    try:
        gen, plan = write_text(args.text, args.html, verbose=True)
    except ValueError as exc:
        print(f"lfdtext write: {exc}", file=sys.stderr)
        return 2
    from lfdtext.writing import character_distance

    for g in gen:
        m, M = character_distance(g)
        print(f"{g.char}: {len(g.strokes)} strokes, distance to the medians mean {m:.2f} %, max {M:.2f} % of the box")
    where = f", animation in {args.html}" if args.html else ""
    print(f"wrote {len(gen)} character(s) in {time.perf_counter() - t0:.1f} s{where}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lfdtext", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    sp = sub.add_parser("list", help="list the reproducible experiments")
    sp.set_defaults(func=_cmd_list)
    sp = sub.add_parser("reproduce", help="run one chapter's experiment")
    sp.add_argument("chapter", help="experiment name (see 'lfdtext list')")
    sp.add_argument("--full", action="store_true", help="run at the paper's full scale")
    sp.add_argument("--out", default=None, help="output folder (default reproduce/CHAPTER/SCALE)")
    sp.set_defaults(func=_cmd_reproduce)
    sp = sub.add_parser("write", help="let the iiwa write characters from the learned strokes")
    sp.add_argument("text", help="characters to write (any of the 9,574 in data/hanzi)")
    sp.add_argument("--html", default=None, help="save the meshcat animation to this file")
    sp.set_defaults(func=_cmd_write)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lfdtext`` console script."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
