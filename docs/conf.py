"""Sphinx configuration of flapmav's documentation site (``make docs``).

The pages are MyST Markdown. The environment pages and the CLI reference are generated
from the core's tables and the argument parsers when the site is built (``generate.py``,
into ``_generated/``); the API reference is autodoc's, from the docstrings.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import generate  # noqa: E402

import flapmav_env  # noqa: E402

project = "flapmav"
author = "the flapmav developers"
copyright = "2026, the flapmav developers"
release = flapmav_env.__version__

# sphinx-mathjax-offline copies MathJax into the site, so that the model's equations render
# with no network.
extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
myst_enable_extensions = ["dollarmath", "amsmath", "deflist", "colon_fence"]
myst_heading_anchors = 4
html_theme = "furo"
html_title = f"flapmav {release}"
html_static_path: list[str] = []
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
nitpicky = False
smartquotes = False  # the pages quote the core's docs as they are
suppress_warnings = ["myst.header"]

generate.write_all(HERE / "_generated")
