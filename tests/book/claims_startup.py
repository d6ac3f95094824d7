"""IPython start-up file of the strict build's kernels (copied by the Makefile).

Loads ``tests/book/claims.py`` from ``$LFDTEXT_CLAIMS_HARNESS`` and installs
its claim transformer; the verdicts go to ``$LFDTEXT_CLAIMS_DIR``.
"""
import importlib.util
import os
from pathlib import Path

_folder = os.environ.get("LFDTEXT_CLAIMS_DIR")
_harness = os.environ.get("LFDTEXT_CLAIMS_HARNESS")
if _folder and _harness:
    _spec = importlib.util.spec_from_file_location(
        "lfdtext_book_claims", Path(_harness) / "claims.py")
    _claims = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(_claims)
    _claims.install(get_ipython(), Path(_folder))  # noqa: F821 (IPython's global)
    del _spec, _claims
del _folder, _harness
