"""``jupyter-book build`` reading the chapters in parallel Sphinx processes.

Jupyter Book 1.x's command line has no ``-j``; its ``build_sphinx`` takes
``jobs``. This runs the same command line with ``jobs`` set, so that each
Sphinx reader process executes its own share of the notebooks:

    python book/build.py --jobs 2 build . -n -W --keep-going
"""
from __future__ import annotations

import functools
import sys


def main(argv: list[str]) -> None:
    jobs = 1
    if argv[:1] == ["--jobs"]:
        if len(argv) < 2 or not argv[1].isdigit() or int(argv[1]) < 1:
            sys.exit("book/build.py: --jobs takes a positive whole number")
        jobs, argv = int(argv[1]), argv[2:]
    import jupyter_book.sphinx as jb_sphinx
    from jupyter_book.cli.main import main as jupyter_book

    jb_sphinx.build_sphinx = functools.partial(jb_sphinx.build_sphinx, jobs=jobs)
    sys.argv = ["jupyter-book", *argv]
    jupyter_book()


if __name__ == "__main__":
    main(sys.argv[1:])
