"""The optional dependencies, by extra, and the one error that names the extra to install.

``pip install lfdtext`` installs what the models need (numpy, scipy,
threadpoolctl, joblib, tqdm) and defusedxml for the ink files. Each other
part imports its libraries through :func:`require`, so that a missing one fails at first use with an
:class:`ImportError` that says which extra brings it::

    pip install "lfdtext[robot]"    # pinocchio, MuJoCo, meshcat: lfdtext.robot
    pip install "lfdtext[plot]"     # matplotlib: the chapters' figures
    pip install "lfdtext[fast]"     # numba: QGMR's compiled responsibilities
    pip install "lfdtext[cluster]"  # Dask distributed: lfdtext.sweep on a cluster
"""
from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["EXTRAS", "MissingExtraError", "as_missing_extra", "require"]

#: The top-level modules each extra installs (``pin`` installs ``pinocchio``).
EXTRAS: dict[str, tuple[str, ...]] = {
    "robot": ("pinocchio", "mujoco", "meshcat"),
    "plot": ("matplotlib",),
    "fast": ("numba",),
    "cluster": ("distributed", "dask"),
}


class MissingExtraError(ModuleNotFoundError):
    """A library of one of lfdtext's extras is not installed."""


def _message(module: str, extra: str) -> str:
    return (f"{module} is not installed; it comes with lfdtext's extra {extra!r}: "
            f"pip install \"lfdtext[{extra}]\"")


def as_missing_extra(exc: ModuleNotFoundError) -> MissingExtraError | None:
    """``exc`` as a :class:`MissingExtraError` if the missing module belongs to an extra, else None."""
    if isinstance(exc, MissingExtraError):
        return exc
    missing = exc.name or ""
    top = missing.partition(".")[0]
    for extra, modules in EXTRAS.items():
        if top in modules:
            return MissingExtraError(_message(missing, extra), name=exc.name)
    return None


def require(module: str, extra: str) -> ModuleType:
    """Import ``module``, which the extra ``extra`` installs.

    Parameters
    ----------
    module : str
        Dotted module name, e.g. ``"pinocchio"`` or ``"matplotlib.pyplot"``.
    extra : str
        The extra of lfdtext that installs it (a key of :data:`EXTRAS`).

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    MissingExtraError
        If the module (or the package it belongs to) is not installed; the
        message gives the ``pip install "lfdtext[extra]"`` line. Any other
        failure while importing an installed module propagates unchanged.
    """
    if extra not in EXTRAS or module.partition(".")[0] not in EXTRAS[extra]:
        raise ValueError(f"extra must be the extra that installs {module!r}, got {extra!r}")
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        missing = exc.name or ""
        if not (module == missing or module.startswith(missing + ".")):
            raise            # an installed module that needs something else
        raise MissingExtraError(_message(module, extra), name=missing) from exc
