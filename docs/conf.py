"""Sphinx configuration of the pihyst API reference.

Build: ``python -m sphinx -W -b html docs OUT`` (``.ci/run`` builds it with warnings as errors,
into a folder outside the checkout). The API pages are drawn from the numpydoc docstrings; the
project's notes (``*.md``) are read by myst-parser.
"""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

import pihyst

project = "pihyst"
author = "the pihyst developers"
copyright = "the pihyst developers, MIT licence"
release = version = pihyst.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

# The notes link to files of the repository (README.md, tests/...) that are not pages here.
myst_heading_anchors = 3
suppress_warnings = ["myst.xref_missing"]

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc Parameters sections say the types
autodoc_mock_imports: list[str] = []

numpydoc_show_class_members = False  # autodoc lists the members; no autosummary stubs
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_title = f"pihyst {release}"
html_static_path: list[str] = []
