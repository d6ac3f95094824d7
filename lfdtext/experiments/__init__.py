"""The book's experiments as package code, one module per chapter.

A chapter's module bears the chapter's name (``notebooks/gmm.ipynb`` ->
``lfdtext.experiments.gmm`` -> ``lfdtext reproduce gmm`` ->
``tests/test_experiments_gmm.py``; the three chapters of Part IV share
``writing``) and is split in three steps:

* ``compute(scale, progress) -> Data``: the numbers, as a small dataclass
  declared in the module (its fields are the experiment's documented results);
* ``tables(data) -> dict[str, Table]`` and, where the chapter has them,
  ``figures(data) -> dict[str, Figure]``: the presentation;
* ``run(scale, progress) -> Result``: the three together, registered under the
  chapter's name with :func:`register`.

Notebooks call them at the scale given by :func:`get_scale` (``"default"``,
sized for the book build, or ``"full"``, as in the paper); the command line
runs ``run`` with ``lfdtext reproduce CHAPTER [--full] [--out DIR]``. This
package is the top of the import graph below the command line: nothing in
``lfdtext`` imports it, and importing it sets nothing up (no matplotlib, no
MuJoCo); figures call :func:`use_cjk_font` when they are drawn.
"""
from __future__ import annotations

import csv
import importlib
import io
import os
import pkgutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from lfdtext._threads import single_blas_thread
from lfdtext.persistence import atomic_write
from lfdtext.experiments._fonts import use_cjk_font

__all__ = [
    "SCALES",
    "check_scale",
    "use_cjk_font",
    "single_blas_thread",
    "Table",
    "Result",
    "register",
    "registry",
    "get_scale",
    "run_experiment",
]

SCALES = ("default", "full")

_REGISTRY: dict[str, tuple[str, Callable[..., "Result"]]] = {}



def check_scale(scale: Any) -> str:
    """``scale`` if it is one of :data:`SCALES`, else a ValueError naming it."""
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {SCALES}, got {scale!r}")
    return scale


@dataclass
class Table:
    """A small result table: column names and rows of values.

    Cells hold the values themselves (numbers stay numbers, as written to
    CSV); they are formatted only when shown (:meth:`to_markdown`): with the
    column's entry of ``formats`` if it has one (a format spec such as
    ``".3g"``), else floats to 4 significant digits; ``None`` (no value)
    shows as a dash and is an empty CSV cell.

    Attributes
    ----------
    columns : list of str
    rows : list of list
    caption : str
    formats : dict of str to str
        Format spec of some columns, by name.
    """

    columns: Sequence[str]
    rows: list[Sequence[Any]] = field(default_factory=list)
    caption: str = ""
    formats: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.columns = list(self.columns)
        for r in self.rows:
            if len(r) != len(self.columns):
                raise ValueError(
                    f"rows: every row needs {len(self.columns)} values, got {len(r)}"
                )
        self.formats = dict(self.formats)
        unknown = sorted(set(self.formats) - set(self.columns))
        if unknown:
            raise ValueError(f"formats: {unknown} are not columns of the table")

    @staticmethod
    def _fmt(v: Any, spec: str | None = None) -> str:
        if v is None:
            return "—"
        if spec is not None:
            return format(v, spec)
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    def to_markdown(self, with_caption: bool = False) -> str:
        """The table as GitHub-flavoured Markdown, after its caption in bold if ``with_caption``."""
        head = "| " + " | ".join(self.columns) + " |"
        sep = "| " + " | ".join("---" for _ in self.columns) + " |"
        specs = [self.formats.get(c) for c in self.columns]
        body = ["| " + " | ".join(self._fmt(v, s) for v, s in zip(r, specs)) + " |"
                for r in self.rows]
        table = "\n".join([head, sep, *body])
        if with_caption and self.caption:
            return f"**{self.caption}**\n\n{table}"
        return table

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write the table as CSV (to a temporary file renamed onto ``path``)."""
        buf = io.StringIO(newline="")
        w = csv.writer(buf)
        w.writerow(self.columns)
        w.writerows(self.rows)
        data = buf.getvalue().encode("utf-8")
        atomic_write(path, lambda fh: fh.write(data))

    def column(self, name: str) -> list[Any]:
        """The values of one column."""
        return [r[self.columns.index(name)] for r in self.rows]

    def _repr_markdown_(self) -> str:
        return self.to_markdown(with_caption=True)


@dataclass
class Result:
    """What an experiment's ``run`` returns: named tables and figures, and its data.

    Attributes
    ----------
    tables : dict of str to Table
    figures : dict of str to matplotlib Figure
    data : dataclass or None
        What the experiment's ``compute`` returned (a dataclass declared in the
        experiment's module, e.g. ``lfdtext.experiments.gmm.GMMData``).
    """

    tables: dict[str, Table] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    data: Any = None

    def save(self, out_dir: str | os.PathLike) -> list[Path]:
        """Write tables (CSV and Markdown) and figures (PNG) into ``out_dir``, each file
        to a temporary file renamed onto its name."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        written: list[Path] = []
        for name, table in self.tables.items():
            table.to_csv(out / f"{name}.csv")
            text = (table.to_markdown(with_caption=True) + "\n").encode("utf-8")
            atomic_write(out / f"{name}.md", lambda fh, text=text: fh.write(text))
            written += [out / f"{name}.csv", out / f"{name}.md"]
        for name, fig in self.figures.items():
            atomic_write(out / f"{name}.png",
                         lambda fh, fig=fig: fig.savefig(fh, format="png", dpi=120,
                                                         bbox_inches="tight"))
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
    """Run a registered experiment by name (its chapter's name; ``-`` may stand for ``_``)."""
    reg = registry()
    key = name.replace("-", "_") if isinstance(name, str) and name not in reg else name
    if key not in reg:
        raise ValueError(f"name must be one of {sorted(reg)}, got {name!r}")
    check_scale(scale)
    return reg[key][1](scale=scale, progress=progress)
