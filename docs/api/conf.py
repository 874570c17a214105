"""Sphinx configuration of palpate's API reference (built from the docstrings, numpydoc style).

Build (warnings are errors; no network needed)::

    python -m sphinx -W --keep-going -b html docs/api /tmp/palpate-api-html
"""
import os
import sys

# the source tree, when palpate is not installed (an installed palpate is used otherwise)
sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "src")))

project = "palpate"
author = "palpate contributors"
copyright = "palpate contributors"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
]

# offline: no intersphinx, no remote images
intersphinx_mapping = {}
html_theme = "alabaster"
html_static_path = []
templates_path = []
exclude_patterns = ["_build"]

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc Parameters sections say the types
numpydoc_show_class_members = False  # members are documented by autodoc below each class
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks = set()  # tests/test_docstrings.py checks the Parameters sections
