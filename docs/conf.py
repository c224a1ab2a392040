"""Sphinx configuration of safeswarm's documentation (``sphinx-build -W docs docs/_build``).

Sphinx with numpydoc, because the docstrings are numpydoc already and the peers users know
(numpy, scipy, python-control) document that way; autosummary writes one page per public
name from each subpackage's ``__all__``; MyST lets the guides stay Markdown, as the README
was; sphinx-gallery runs every script of ``examples/`` at build time, so an example that
breaks breaks the build. ``nitpicky`` makes a reference to a name that does not exist a
warning, and ``-W`` makes every warning an error.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import inspect
import os
import re
import sys
from pathlib import Path
from typing import Any

from docutils import nodes
from docutils.transforms import Transform

import safeswarm

ROOT = Path(__file__).resolve().parent.parent

project = "safeswarm"
author = "the safeswarm developers"
copyright = "2026, the safeswarm developers"
release = version = safeswarm.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
# description.md is the package's long description, not a page
exclude_patterns = ["_build", "description.md"]
nitpicky = True
# no intersphinx (the build runs offline): names of numpy, xarray, ... in signatures are not
# resolved, so the signatures carry no annotations (the docstrings state every type)
autodoc_typehints = "none"
autosummary_generate = True
templates_path = ["_templates"]
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3

sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r".*\.py",  # run every example, not only plot_*.py
    "download_all_examples": False,
    "remove_config_comments": True,
    "matplotlib_animations": False,
}

html_theme = "alabaster"
html_title = f"safeswarm {release}"
html_static_path: list[str] = []
os.environ.setdefault("MPLBACKEND", "Agg")


_NOT_FOUND = object()


def _lookup(dotted: str) -> Any:
    """The object ``dotted`` names (a module, or an attribute chain below one)."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            value = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for name in parts[cut:]:
            if hasattr(value, name):
                value = getattr(value, name)
            elif dataclasses.is_dataclass(value) and name in _field_names(value):
                value = dataclasses.MISSING  # a field without a class-level default
            else:
                return _NOT_FOUND
        return value
    return _NOT_FOUND


def _field_names(cls: Any) -> set[str]:
    return {field.name for field in dataclasses.fields(cls)}


_DOCSTRING_OF = re.compile(r"docstring of (?P<name>[\w.]+)")


def _candidates(node: Any) -> list[str]:
    """The names a Python reference may mean, as Sphinx's own search and a reader try them.

    As written; in the documented object's class and module; in the module that defines
    that object (whose imports count); for a summary line of the API tables, which has no
    object, in any module of the package or a class of one.
    """
    target = node["reftarget"].removeprefix("~").removeprefix(".").rstrip("}")
    if target.startswith("<class '") and target.endswith("'>"):
        target = target[len("<class '") : -2]
    module, cls = node.get("py:module"), node.get("py:class")
    names = [target]
    if module and cls:
        names.append(f"{module}.{cls}.{target}")
    if module:
        names.append(f"{module}.{target}")
    found = _DOCSTRING_OF.search(node.source or "")
    owner = _lookup(found["name"]) if found else _NOT_FOUND
    if owner is not _NOT_FOUND:
        home = owner.__name__ if inspect.ismodule(owner) else getattr(owner, "__module__", None)
        if home:
            names.append(f"{home}.{target}")
        if inspect.isclass(owner):
            names.append(f"{owner.__module__}.{owner.__qualname__}.{target}")
    else:  # a summary line of the API tables: a module of the package, or a class in one
        head = target.split(".")[0]
        for name, mod in list(sys.modules.items()):
            if not name.startswith("safeswarm."):
                continue
            if hasattr(mod, head):
                names.append(f"{name}.{target}")
            names += [f"{name}.{attr}.{target}" for attr, value in vars(mod).items()
                      if inspect.isclass(value) and hasattr(value, head)]  # fmt: skip
    return names


def _undocumented_but_real(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """Resolve a reference to a name that exists but has no page of its own, as plain text.

    The API reference documents each subpackage's public names; docstrings also name
    private helpers and modules of the package, and names of numpy, scipy or statsmodels
    (no intersphinx offline). Such a reference is kept as literal text when the name
    imports. A name that does not exist stays unresolved, so ``nitpicky`` and ``-W`` fail
    the build on it.
    """
    if node.get("refdomain") != "py":
        return None
    if any(_lookup(name) is not _NOT_FOUND for name in _candidates(node)):
        return contnode
    return None


def write_cli_page(path: Path) -> None:
    """Write the command line's page from its parser: each command's ``--help``, as printed.

    The page is made at every build (it is not in git), so it cannot drift from the code.
    """
    from safeswarm.cli import _COMMANDS, _parser

    os.environ["COLUMNS"] = "100"  # argparse wraps at the terminal's width
    lines = [
        "# Command line", "",
        "Every command, with the help it prints (`safeswarm COMMAND --help`). "
        "`python -m safeswarm` is the same command.", "",
        "```text", _parser("").format_help().rstrip(), "```", "",
    ]  # fmt: skip
    for name in _COMMANDS:
        parser = _parser(name)
        action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        lines += [f"## `safeswarm {name}`", "", "```text",
                  action.choices[name].format_help().rstrip(), "```", ""]  # fmt: skip
    path.write_text("\n".join(lines), encoding="utf-8")


class NormBars(Transform):
    """Read ``|x|`` in a docstring as the norm it means, not as an undefined substitution.

    The docstrings write their maths as plain text, where ``|q_i - q_j|`` is a norm; reST
    would read it as a substitution reference and fail. A reference to a substitution that no
    page defines is put back as the text it was, bars included (before docutils' own
    substitution step, priority 220, would report it).
    """

    default_priority = 219

    def apply(self) -> None:
        """Put every undefined substitution reference back as its text."""
        defined = self.document.substitution_defs
        for ref in list(self.document.findall(nodes.substitution_reference)):
            if ref["refname"] not in defined and ref["refname"].lower() not in defined:
                ref.replace_self(nodes.Text(f"|{ref.astext()}|"))


def setup(app: Any) -> None:
    """Write the command line's page and connect the reference check."""
    write_cli_page(Path(app.srcdir) / "cli.md")
    app.add_transform(NormBars)
    app.connect("missing-reference", _undocumented_but_real)
