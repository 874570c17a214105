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

# Modules being split on other branches, whose docstrings write absolute values as plain
# ``|x|`` (docutils reads a substitution there). Their text is left alone until the split lands;
# here only, such bars are escaped. Clear this set after the merge and put the bars in double
# backquotes in the new modules (as in palpate.detection.transfer).
PENDING_RST = {"palpate.detection.detectors", "palpate.estimation.recursive"}
_BARS = __import__("re").compile(r"(?<![\S|`])\|(?=[^\s|])([^|\n`]*?[^\s|\\])\|(?![\w|`])")


def _escape_bars(app, what, name, obj, options, lines):
    owner = getattr(obj, "fget", None) or getattr(obj, "__func__", None) or obj  # properties
    module = getattr(owner, "__module__", None) or (name if what == "module" else "")
    if module in PENDING_RST:
        lines[:] = [_BARS.sub(r"\\|\1\\|", line) for line in lines]


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars, priority=400)
