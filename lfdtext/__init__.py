"""lfdtext: robot learning from demonstration, the package behind the book.

The models follow scikit-learn's estimator contract (``fit`` returns ``self``,
fitted attributes end in ``_``, parameters are set in ``__init__`` only).

The estimators are imported from their modules on first use (``from lfdtext
import GMR`` loads the mixture and regression modules, not the Gaussian
processes), so that ``import lfdtext`` itself takes a few tens of
milliseconds.
"""
from __future__ import annotations

from lfdtext._lazy import lazy_attributes

__version__ = "0.1.0"

_LAZY = {
    "GMM": "lfdtext.mixture",
    "GMR": "lfdtext.gmr",
    "QGMM": "lfdtext.quantum",
    "QGMR": "lfdtext.quantum",
    "DMP": "lfdtext.dmp",
    "GPR": "lfdtext.gp",
    "MultiTaskGP": "lfdtext.gp",
    "nmse": "lfdtext.gp",
    "TPGMM": "lfdtext.tpgmm",
    "TPGMR": "lfdtext.tpgmm",
    "PIBB": "lfdtext.pibb",
}

__all__ = ["DMP", "GPR", "MultiTaskGP", "nmse", "GMM", "GMR", "PIBB", "QGMM", "QGMR", "TPGMM", "TPGMR",
           "__version__"]


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals())
