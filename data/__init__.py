"""The data sets shipped with lfdtext, one folder each with its README (provenance, licence).

This folder is installed as the package ``lfdtext.data`` (``pyproject.toml``
maps it), so that :mod:`lfdtext.datasets` finds the files through
:mod:`importlib.resources` in an installed wheel as in a checkout.
"""
