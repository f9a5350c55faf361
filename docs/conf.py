"""Sphinx configuration of the crowdplan documentation site.

Build from the repository root (what ``.ci/run`` does)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

The API pages are generated at build time by ``sphinx.ext.autosummary`` into
``docs/api/generated/`` (not committed); the design notes are the Markdown
files in ``docs/design/`` (MyST).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # document the working tree, installed or not
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")  # some modules import matplotlib

import crowdplan  # noqa: E402

project = "crowdplan"
author = "crowdplan developers"
copyright = "crowdplan developers"
release = crowdplan.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "myst_parser",
    # docs/_ext: the CLI's --help texts, links to re-exported names, the design notes' glob
    "cli_help",
    "reexports",
    "optional_glob",
]

# No intersphinx: the build runs offline (CI reaches only the package index), so the
# numpy, scipy and Python inventories cannot be fetched; references to them stay text.

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_templates", "figures", "Thumbs.db", ".DS_Store"]
templates_path = ["_templates"]

# -- API reference ------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False  # a package page lists its modules, not re-exports
autosummary_ignore_module_all = True
autodoc_default_options = {
    "members": True,
    "show-inheritance": True,
    "member-order": "bysource",
    # Package __init__s re-export their modules' names in __all__; each object is
    # documented once, on the page of the module that defines it.
    "ignore-module-all": True,
}


def _shadowed_modules(package: str = "crowdplan") -> dict[str, list[str]]:
    """Public submodules hidden by a same-named object of their package, by package.

    ``crowdplan.cli`` re-exports the function ``main`` of its module ``main``, so
    ``crowdplan.cli.main`` names the function and autosummary cannot make the
    module's page; the package template documents such modules on its own page.
    """
    import importlib
    import pkgutil
    import types

    out: dict[str, list[str]] = {}
    root = importlib.import_module(package)
    for info in pkgutil.walk_packages(root.__path__, f"{package}."):
        parent, _, child = info.name.rpartition(".")
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        value = getattr(importlib.import_module(parent), child, None)
        if value is not None and not isinstance(value, types.ModuleType):
            out.setdefault(parent, []).append(info.name)
    return out


autosummary_context = {"shadowed": _shadowed_modules()}  # read by _templates/autosummary

autodoc_typehints = "none"  # numpydoc sections carry the types
autodoc_preserve_defaults = True
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True  # "Attributes" as fields: no second description of dataclass fields
napoleon_attr_annotations = True

# -- Markdown (MyST) ----------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath"]
myst_heading_anchors = 3

# -- HTML ---------------------------------------------------------------------------
html_theme = "furo"
html_title = f"crowdplan {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
