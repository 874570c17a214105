"""Reproduction of the thesis' simulated figures and tables (``palpate thesis``).

* :mod:`.items` -- one function per figure or table, run on its preset and checked against
  the thesis' value; the HTML page of the results (figures: :mod:`palpate.plots`).
"""
from __future__ import annotations

from .._lazy import lazy_exports

__all__ = ["Item", "ITEMS", "run_items", "normalise_id", "write_html"]

__getattr__, __dir__ = lazy_exports(__name__, dict.fromkeys(__all__, "items"), rest="items")
