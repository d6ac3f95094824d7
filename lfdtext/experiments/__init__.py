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

import numpy as np

from lfdtext._threads import single_blas_thread
from lfdtext.persistence import atomic_write
from lfdtext.experiments._fonts import use_cjk_font
from lfdtext.experiments._display import book_figure
from lfdtext.experiments._stats import mean_interval, paired_difference

__all__ = [
    "SCALES",
    "check_scale",
    "use_cjk_font",
    "book_figure",
    "mean_interval",
    "paired_difference",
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
    ``".3g"``), else floats to 3 significant digits; a number that needs an
    exponent shows as :math:`2.35 \\times 10^{-8}`. ``None`` (no value) shows
    as a dash and is an empty CSV cell; a NaN or infinite cell is refused when
    shown (say why a value is missing: use ``None`` and explain it in the
    caption). A table of more than ``max_rows`` rows shows its first rows and
    folds the whole table into a dropdown below them.

    Attributes
    ----------
    columns : list of str
        Column names, as in the CSV header and for :meth:`column`.
    rows : list of list
    caption : str
    formats : dict of str to str
        Format spec of some columns, by name.
    labels : dict of str to str
        Header shown for some columns (MyST Markdown, e.g. ``"$\\Sigma_0$"``),
        by name; the CSV keeps the plain name.
    max_rows : int, default 15
    name : str
        Label of the numbered table in the book (``{numref}`` target); shown
        with its caption as a numbered table when given a caption.
    """

    columns: Sequence[str]
    rows: Sequence[Sequence[Any]] = field(default_factory=list)
    caption: str = ""
    formats: dict[str, str] = field(default_factory=dict)
    labels: dict[str, str] = field(default_factory=dict)
    max_rows: int = 15
    name: str = ""

    def __post_init__(self) -> None:
        self.columns = list(self.columns)
        self.rows = [list(r) for r in self.rows]
        for r in self.rows:
            if len(r) != len(self.columns):
                raise ValueError(
                    f"rows: every row needs {len(self.columns)} values, got {len(r)}"
                )
        self.formats = dict(self.formats)
        self.labels = dict(self.labels)
        for name, given in (("formats", self.formats), ("labels", self.labels)):
            unknown = sorted(set(given) - set(self.columns))
            if unknown:
                raise ValueError(f"{name}: {unknown} are not columns of the table")
        if not isinstance(self.max_rows, int) or self.max_rows < 1:
            raise ValueError(f"max_rows must be a positive int, got {self.max_rows!r}")

    @staticmethod
    def _fmt(v: Any, spec: str | None = None, math: bool = True) -> str:
        if v is None:
            return "—"
        if isinstance(v, (float, np.floating)) and not np.isfinite(v):
            raise ValueError(f"a cell holds {v}: give None and say in the caption why")
        if spec is None:
            if not isinstance(v, (float, np.floating)):
                return str(v)
            spec = ".3g"
        text = format(v, spec)
        mant, e, exp = text.partition("e")
        if math and e and mant.lstrip("+-").replace(".", "").isdigit():
            return f"${mant} \\times 10^{{{int(exp)}}}$"
        return text

    def _markdown_rows(self, rows: Sequence[Sequence[Any]], math: bool) -> str:
        names = [self.labels.get(c, c) if math else c for c in self.columns]
        head = "| " + " | ".join(names) + " |"
        sep = "| " + " | ".join("---" for _ in self.columns) + " |"
        specs = [self.formats.get(c) for c in self.columns]
        body = []
        for i, r in enumerate(rows):
            try:
                body.append("| " + " | ".join(self._fmt(v, s, math) for v, s in zip(r, specs))
                            + " |")
            except ValueError as exc:
                raise ValueError(f"table {self.caption or self.columns}: row {i}: {exc}"
                                 ) from None
        return "\n".join([head, sep, *body])

    def to_markdown(self, with_caption: bool = False, *, book: bool = True) -> str:
        """The table as MyST Markdown, after its caption in bold if ``with_caption``.

        For the book (``book=True``) exponents are typeset and, beyond
        ``max_rows`` rows, the first rows are shown and the whole table is
        folded into a dropdown under them; else (a terminal) every row is
        shown with plain numbers.
        """
        if not book:
            table = self._markdown_rows(self.rows, math=False)
            return f"**{self.caption}**\n\n{table}" if with_caption and self.caption else table
        table = self._markdown_rows(self.rows[: self.max_rows], math=True)
        if with_caption and self.caption:
            name = f":name: {self.name}\n" if self.name else ""
            table = f"::::{{table}} {self.caption}\n{name}\n{table}\n::::"
        if len(self.rows) > self.max_rows:
            table += (f"\n\n:::{{dropdown}} All {len(self.rows)} rows\n"
                      f"{self._markdown_rows(self.rows, math=True)}\n:::")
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
            text = (table.to_markdown(with_caption=True, book=False) + "\n").encode("utf-8")
            atomic_write(out / f"{name}.md", _bytes_writer(text))
            written += [out / f"{name}.csv", out / f"{name}.md"]
        for name, fig in self.figures.items():
            atomic_write(out / f"{name}.png", _png_writer(fig))
            written.append(out / f"{name}.png")
        return written


def _bytes_writer(data: bytes) -> Callable[[Any], object]:
    return lambda fh: fh.write(data)


def _png_writer(fig: Any) -> Callable[[Any], object]:
    return lambda fh: fig.savefig(fh, format="png", dpi=120, bbox_inches="tight")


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
