"""Sphinx configuration: ``make docs`` builds the site into ``docs/_build/html``.

The API reference is autodoc of the installed package, so build it after ``pip install
".[docs]"`` (or ``make dev``). The pages are Markdown (MyST); the docstrings are numpydoc.
Nothing is fetched at build time: no intersphinx.
"""

from __future__ import annotations

import re
from importlib import metadata
from pathlib import Path

from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]

project = "egocomp"
author = "the egocomp authors"
copyright = "2026, the egocomp authors"
# The one version is Cargo.toml's; the installed package reports it.
_cargo = (ROOT / "Cargo.toml").read_text(encoding="utf-8")
_package = re.search(r"^\[package\]$(.*?)(?:^\[|\Z)", _cargo, re.M | re.S)
_version = _package and re.search(r'^version\s*=\s*"([^"]+)"', _package.group(1), re.M)
if not _version:
    raise RuntimeError("Cargo.toml has no [package] version")
release = _version.group(1)
version = release
installed = metadata.version("egocomp")
if Version(installed) != Version(release):  # maturin writes Cargo's version as PEP 440
    raise RuntimeError(
        f"the installed egocomp is {installed} but Cargo.toml says {release}: reinstall (make dev) before make docs"
    )

extensions = [
    "sphinx.ext.autodoc",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build"]

# autodoc: what egocomp.__all__ lists, in source order; type hints in the signatures.
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "signature"
autodoc_preserve_defaults = True

# numpydoc: the docstrings list their attributes themselves; no autosummary tables of members.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

html_theme = "pydata_sphinx_theme"
html_title = f"egocomp {release}"
html_static_path = ["_static"]
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
}
html_show_sourcelink = False
