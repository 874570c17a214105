"""Reproduction of the thesis' simulated figures and tables (``palpate thesis``).

* :mod:`.items` -- the registry of the items, one function per figure or table, run on its
  preset and checked against the thesis' value (figures: :mod:`palpate.plots`); the functions
  by chapter in :mod:`.contact_models` (chapters 3, 4), :mod:`~palpate.thesis.detection`
  (chapters 5, 6, §1.3.2), :mod:`.bilateral` and :mod:`~palpate.thesis.estimation`
  (chapter 7);
* :mod:`.item` -- the data class :class:`Item` and the rounding of the reported numbers;
* :mod:`.page` -- the HTML page of the results.
"""
from __future__ import annotations

from .._lazy import lazy_exports

__all__ = ["Item", "ITEMS", "run_items", "normalise_id", "write_html"]

__getattr__, __dir__ = lazy_exports(__name__, {
    "Item": "item", **dict.fromkeys(["ITEMS", "run_items", "normalise_id"], "items"),
    "write_html": "page"}, rest="items")
