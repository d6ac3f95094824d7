"""Sphinx helpers for the API reference: each public object documented once.

The package re-exports many objects (``lfdtext.GMR`` is ``lfdtext.gmr.GMR``,
``lfdtext.approximators.RBFN`` lives in the private ``_rbfn`` module). The
reference documents every object on one page only, under one public name, its
*home*: the module that defines it when that module is one of the documented
modules (``lfdtext_api_modules``), otherwise the first documented module that
exports it. This extension provides

* the ``lfdtext-module`` directive: a module's docstring, a summary table of
  everything the module exports (linking to each object's home), and the
  entries of the objects whose home it is;
* cross-references by any public alias (``lfdtext.gp.gpr.GPR``) resolved to
  the home entry;
* numpydoc parameters written without a type get the annotation's type
  (unless it is ``Any``), so each parameter is listed once with its type;
* the ``[docs]`` links of the viewcode source pages point at existing ids:
  viewcode builds them from the first module that documented an object of
  the source file, which need not be the home of every object in it.
"""
from __future__ import annotations

import importlib
import inspect
import re
from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx import addnodes
from sphinx.ext.viewcode import _get_full_modname
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

_HOMES: dict[tuple, str] | None = None


def _key(name: str, obj: Any) -> tuple:
    if inspect.isclass(obj) or inspect.isfunction(obj):
        return ("obj", getattr(obj, "__module__", ""), getattr(obj, "__qualname__", name))
    return ("data", id(obj), name)


def _exports(module: str) -> list[str]:
    mod = importlib.import_module(module)
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n, o in vars(mod).items() if not n.startswith("_")
                 and getattr(o, "__module__", None) == module]
    return [n for n in names if not n.startswith("__")]


def _extras(config) -> dict[str, list[str]]:
    return {m: list(v) for m, v in (config.lfdtext_api_extra_members or {}).items()}


def homes(config) -> dict[tuple, str]:
    """Map each documented object's key to its home name ``module.name``."""
    global _HOMES
    if _HOMES is not None:
        return _HOMES
    modules = list(config.lfdtext_api_modules)
    extras = _extras(config)
    found: dict[tuple, list[str]] = {}
    for module in modules:
        mod = importlib.import_module(module)
        for name in _exports(module) + extras.get(module, []):
            found.setdefault(_key(name, getattr(mod, name)), []).append(f"{module}.{name}")
    result = {}
    for key, names in found.items():
        if key[0] == "obj":
            defining = [n for n in names if n.rsplit(".", 1)[0] == key[1]]
            result[key] = defining[0] if defining else names[0]
        else:  # a constant: the deepest module naming it (a package re-exports)
            result[key] = max(names, key=lambda n: n.count("."))
    _HOMES = result
    return result


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if inspect.isfunction(obj) or inspect.isbuiltin(obj) or callable(obj):
        return "function"
    return "data"


def _stop_classes(cls: type) -> str:
    """Bases whose members are not shown: everything outside lfdtext, and
    BaseEstimator (get_params/set_params are the shared contract)."""
    stop = {"BaseEstimator", "object"}
    for base in cls.__mro__[1:]:
        if not getattr(base, "__module__", "").startswith("lfdtext"):
            stop.add(base.__name__)
    return ", ".join(sorted(stop))


class ModuleDirective(SphinxDirective):
    """``.. lfdtext-module:: lfdtext.mixture`` -- see the module docstring."""

    required_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        module = self.arguments[0]
        config = self.env.config
        if module not in config.lfdtext_api_modules:
            raise self.error(f"{module} is not listed in lfdtext_api_modules")
        mod = importlib.import_module(module)
        home = homes(config)
        names = _exports(module) + _extras(config).get(module, [])
        lines = [f".. automodule:: {module}", "   :no-members:", ""]
        if names:
            # autosummary names its entries relative to the current module
            lines += [".. rubric:: Contents", "", ".. py:currentmodule:: None", "",
                      ".. autosummary::", "   :nosignatures:", ""]
            lines += [f"   ~{home[_key(n, getattr(mod, n))]}" for n in names]
            lines += ["", f".. py:currentmodule:: {module}", ""]
        for name in names:
            obj = getattr(mod, name)
            if home[_key(name, obj)] != f"{module}.{name}":
                continue
            kind = _kind(obj)
            lines.append(f".. auto{kind}:: {module}.{name}")
            if kind in ("class", "exception"):
                lines += ["   :members:", f"   :inherited-members: {_stop_classes(obj)}"]
            lines.append("")
        node = nodes.section()
        node.document = self.state.document
        nested_parse_with_titles(self.state, StringList(lines, source=f"<{module}>"), node)
        return node.children


# -- parameter types from annotations -------------------------------------

_SECTION = re.compile(r"^(Parameters|Other Parameters)\s*$")


def _annotations(obj: Any) -> dict[str, str]:
    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return {}
    out = {}
    for name, prm in sig.parameters.items():
        ann = prm.annotation
        if ann is inspect.Parameter.empty or prm.kind in (prm.VAR_POSITIONAL, prm.VAR_KEYWORD):
            continue
        text = ann if isinstance(ann, str) else inspect.formatannotation(ann)
        if text not in ("Any", "typing.Any"):
            out[name] = text
    return out


def clean_docstring(app, what, name, obj, options, lines: list[str]) -> None:
    """Drop what a docstring does not say about the object itself.

    A constant without a doc comment would show its type's docstring (an
    array shows numpy's ndarray text); a module's "References" heading
    becomes a rubric, so the page contents list the module's sections only
    and the pages do not all define the label ``references``.
    """
    if what in ("data", "attribute") and not inspect.isclass(obj) and lines:
        own = [line.strip() for doc in (type(obj).__doc__, getattr(obj, "__doc__", None))
               if isinstance(doc, str) for line in doc.strip().splitlines()[:3]]
        first = next((line.strip() for line in lines if line.strip()), "")
        if first and first in own:
            lines[:] = []
    if what == "module":
        for i in range(len(lines) - 1):
            if lines[i].strip() == "References" and set(lines[i + 1].strip()) == {"-"} \
                    and len(lines[i + 1].strip()) >= len("References"):
                lines[i], lines[i + 1] = ".. rubric:: References", ""


def add_annotation_types(app, what, name, obj, options, lines: list[str]) -> None:
    """Give a numpydoc parameter entry written without a type its annotation."""
    if what not in ("function", "method", "class", "exception") or not lines:
        return
    anns = _annotations(obj)
    if not anns:
        return
    if what in ("function", "method") and not any(
            _SECTION.match(line) and set(nxt.strip()) == {"-"}
            for line, nxt in zip(lines, lines[1:])):
        # no parameter documented: list the annotated ones with their types
        typed = [(n, t) for n, t in anns.items() if n not in ("self", "cls", "return")]
        if typed:
            lines += ["", "Parameters", "----------"] + [f"{n} : {t}" for n, t in typed]
        return
    i = 0
    while i < len(lines) - 1:
        if _SECTION.match(lines[i]) and set(lines[i + 1].strip()) == {"-"}:
            indent = len(lines[i]) - len(lines[i].lstrip())
            j = i + 2
            while j < len(lines):
                line = lines[j]
                stripped = line.strip()
                if stripped and len(line) - len(line.lstrip()) == indent:
                    if j + 1 < len(lines) and set(lines[j + 1].strip()) == {"-"}:
                        break  # next section
                    if " : " not in line and not stripped.endswith(":"):
                        entries = [e.strip().lstrip("*") for e in stripped.split(",")]
                        types = {anns.get(e) for e in entries}
                        if len(types) == 1 and None not in types:
                            lines[j] = f"{line.rstrip()} : {types.pop()}"
                j += 1
            i = j
        else:
            i += 1


# -- cross-references by alias ---------------------------------------------

def _lookup(target: str) -> tuple[Any, str] | None:
    """Import ``target`` and return (top-level object, rest of the path)."""
    parts = target.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        rest = parts[cut:]
        try:
            top = getattr(obj, rest[0])
            inner = top
            for attr in rest[1:]:
                inner = getattr(inner, attr)
        except AttributeError:
            return None
        return top, ".".join(rest)
    return None


def resolve_alias(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    if not target.startswith("lfdtext."):
        return None
    found = _lookup(target)
    if found is None:
        return None
    if any(part.startswith("_") for part in target.split(".")):
        # a private module or object exists but has no entry: its name, unlinked
        return contnode
    top, rest = found
    head = rest.split(".", 1)[0]
    home = homes(env.config).get(_key(head, top))
    if home is None:
        return None
    new = home + rest[len(head):]
    if new == target:
        return None
    domain = env.get_domain("py")
    node = node.deepcopy()
    node["reftarget"] = new
    return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], new,
                               node, contnode)


# -- viewcode back-links -------------------------------------------------------

def add_viewcode_ids(app, doctree, docname) -> None:
    modules = getattr(app.env, "_viewcode_modules", None)
    if not modules:
        return
    for sig in doctree.findall(addnodes.desc_signature):
        module, fullname = sig.get("module"), sig.get("fullname")
        if not module or not fullname:
            continue
        source = _get_full_modname(module, fullname)
        entry = modules.get(source) if source else None
        if not entry:
            continue
        _, _, used, refname = entry
        alias = f"{refname}.{fullname}"
        if used.get(fullname) == docname and alias not in sig["ids"]:
            sig["ids"].append(alias)


def check_coverage(app, env) -> None:
    """Warn (an error in the strict build) about an object that a public
    module exports but no page documents, e.g. a new module not yet listed."""
    from sphinx.util import logging
    import pkgutil

    logger = logging.getLogger(__name__)
    known = homes(app.config)
    package = importlib.import_module("lfdtext")
    public = ["lfdtext"] + [m.name for m in pkgutil.walk_packages(package.__path__, "lfdtext.")
                            if not any(p.startswith("_") for p in m.name.split("."))]
    for module in public:
        try:
            names = _exports(module)
        except ImportError:  # an optional dependency missing: nothing to list
            continue
        mod = importlib.import_module(module)
        for name in names:
            if _key(name, getattr(mod, name)) not in known:
                logger.warning(f"{module}.{name} is exported but has no entry in the API "
                               "reference: list its module in lfdtext_api_modules")


def setup(app):
    app.add_config_value("lfdtext_api_modules", [], "env")
    app.add_config_value("lfdtext_api_extra_members", {}, "env")
    app.add_directive("lfdtext-module", ModuleDirective)
    app.connect("autodoc-process-docstring", clean_docstring, priority=400)
    app.connect("autodoc-process-docstring", add_annotation_types, priority=400)
    app.connect("missing-reference", resolve_alias)
    app.connect("doctree-resolved", add_viewcode_ids)
    app.connect("env-check-consistency", check_coverage)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
