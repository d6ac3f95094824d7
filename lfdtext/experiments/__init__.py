"""The book's experiments as package code, one function per chapter.

Each chapter module registers a function ``run(scale, progress) -> Result``
under the chapter's name with :func:`register`. Notebooks call it at the
scale given by :func:`get_scale` (``"default"``, sized for the book build, or
``"full"``, as in the paper); the command line runs it with
``lfdtext reproduce CHAPTER [--full] [--out DIR]``.
"""
from __future__ import annotations

import csv
import importlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

__all__ = [
    "SCALES",
    "Table",
    "Result",
    "register",
    "registry",
    "get_scale",
    "run_experiment",
]

SCALES = ("default", "full")

_REGISTRY: dict[str, tuple[str, Callable[..., "Result"]]] = {}

try:  # figures show the poem's characters: give matplotlib a CJK fallback font
    from lfdtext.experiments._fonts import use_cjk_font

    use_cjk_font()
except ImportError:  # pragma: no cover - matplotlib is a dependency
    pass


@dataclass
class Table:
    """A small result table: column names and rows of values.

    Attributes
    ----------
    columns : list of str
    rows : list of list
    caption : str
    """

    columns: Sequence[str]
    rows: list[Sequence[Any]] = field(default_factory=list)
    caption: str = ""

    def __post_init__(self) -> None:
        self.columns = list(self.columns)
        for r in self.rows:
            if len(r) != len(self.columns):
                raise ValueError(
                    f"rows: every row needs {len(self.columns)} values, got {len(r)}"
                )

    @staticmethod
    def _fmt(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    def to_markdown(self) -> str:
        """The table as GitHub-flavoured Markdown."""
        head = "| " + " | ".join(self.columns) + " |"
        sep = "| " + " | ".join("---" for _ in self.columns) + " |"
        body = ["| " + " | ".join(self._fmt(v) for v in r) + " |" for r in self.rows]
        return "\n".join([head, sep, *body])

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write the table as CSV."""
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            w.writerows(self.rows)

    def column(self, name: str) -> list[Any]:
        """The values of one column."""
        return [r[self.columns.index(name)] for r in self.rows]

    def _repr_markdown_(self) -> str:
        return (f"**{self.caption}**\n\n" if self.caption else "") + self.to_markdown()


@dataclass
class Result:
    """What an experiment produces: named tables, figures and raw arrays."""

    tables: dict[str, Table] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)

    def save(self, out_dir: str | os.PathLike) -> list[Path]:
        """Write tables (CSV and Markdown) and figures (PNG) into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        written: list[Path] = []
        for name, table in self.tables.items():
            table.to_csv(out / f"{name}.csv")
            (out / f"{name}.md").write_text(table._repr_markdown_() + "\n", encoding="utf-8")
            written += [out / f"{name}.csv", out / f"{name}.md"]
        for name, fig in self.figures.items():
            fig.savefig(out / f"{name}.png", dpi=120, bbox_inches="tight")
            written.append(out / f"{name}.png")
        return written


def register(name: str, summary: str) -> Callable[[Callable[..., Result]], Callable[..., Result]]:
    """Decorator: make ``run(scale="default", progress=False)`` reachable by ``name``."""

    def deco(fn: Callable[..., Result]) -> Callable[..., Result]:
        _REGISTRY[name] = (summary, fn)
        return fn

    return deco


def registry() -> dict[str, tuple[str, Callable[..., Result]]]:
    """All registered experiments: name -> (summary, run function)."""
    import pkgutil

    for info in pkgutil.iter_modules(__path__):
        if not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")
    return dict(sorted(_REGISTRY.items()))


def get_scale(default: str = "default") -> str:
    """The experiment scale: ``$LFDTEXT_SCALE`` if set, else ``default``."""
    scale = os.environ.get("LFDTEXT_SCALE", default)
    if scale not in SCALES:
        raise ValueError(f"LFDTEXT_SCALE must be one of {SCALES}, got {scale!r}")
    return scale


def run_experiment(name: str, scale: str = "default", progress: bool = False) -> Result:
    """Run a registered experiment by name."""
    reg = registry()
    if name not in reg:
        raise ValueError(f"name must be one of {sorted(reg)}, got {name!r}")
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {SCALES}, got {scale!r}")
    return reg[name][1](scale=scale, progress=progress)
