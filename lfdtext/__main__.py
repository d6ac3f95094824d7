"""The ``lfdtext`` command and ``python -m lfdtext``: :func:`lfdtext.cli.main`, and one line when an extra is missing.

The command line drives the robot and draws figures, so it needs the extras
``robot`` and ``plot``; in an installation without them it says which to
install (``pip install "lfdtext[robot]"``) and exits with status 2 instead of
printing a traceback.
"""
from __future__ import annotations

import sys
from typing import Sequence

from lfdtext._extras import as_missing_extra


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; a missing extra is one line on stderr and exit status 2."""
    try:
        from lfdtext.cli import main as cli_main
        return cli_main(argv)
    except ModuleNotFoundError as exc:
        missing = as_missing_extra(exc)
        if missing is None:
            raise
        print(f"lfdtext: {missing}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
