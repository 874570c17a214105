"""Reproduction of the thesis' simulated figures and tables (chapters 5-7, and §1.3.2).

Each :class:`Item` runs its preset(s), draws the figure(s) with the same content as the
thesis, and puts the thesis' number or claim beside palpate's, with ``match`` and, where
they differ, the explanation.  ``palpate thesis [--only ID] [-o DIR] [--json]`` writes the
figures (PNG and SVG) and ``thesis.html``; ``--json`` prints
``{"items": [{"id", "title", "thesis", "palpate", "match", "explanation", "figures"}]}``.

The criteria of ``match`` are stated in each item's ``criterion``; they compare what the
thesis states (a number, or a claim such as "converges from any initial value"), not the
thesis' plots pixel by pixel.

The items live by chapter -- :mod:`.contact_models` (chapters 3, 4), :mod:`.detection`
(chapters 5, 6 and §1.3.2), :mod:`.bilateral` and :mod:`.estimation` (chapter 7) -- beside the
data class :class:`Item` and its number formatting (:mod:`.item`) and the HTML page
(:mod:`.page`); this module holds the registry (:data:`ITEMS`, :data:`ALIASES`) and runs the
items, and answers for all of their names.
"""
from __future__ import annotations

# names of this module before the split that it keeps (hence F401 is silenced)
import math  # noqa: F401
from dataclasses import dataclass, field  # noqa: F401
from pathlib import Path

import numpy as np  # noqa: F401

from .bilateral import fig_7_4, fig_7_5, fig_7_6, sec_7_4
from .contact_models import fig_3_4, fig_3_5, fig_4_1
from .detection import fig_5_2, rupture_1_3_2, table_5_2, table_6_1
from .estimation import (fig_7_9, fig_7_10, fig_7_11, fig_7_12, fig_7_15, fig_7_16, fig_7_19,
                         fig_7_25, fig_7_27, fig_7_28)
from .item import Item
from .page import write_html

__all__ = ["Item", "ITEMS", "run_items", "normalise_id", "write_html"]


class _Runs:
    """Simulations shared between items (one run per preset and overrides)."""

    def __init__(self):
        self.cache = {}

    def __call__(self, preset, **overrides):
        from ..simulation.closed_loop import simulate
        key = (preset, tuple(sorted(overrides.items())))
        if key not in self.cache:
            self.cache[key] = simulate(preset, progress=False, **overrides)
        return self.cache[key]


#: The items in thesis order.
ITEMS = {
    "fig-3.4": fig_3_4, "fig-3.5": fig_3_5, "fig-4.1": fig_4_1,
    "fig-5.2": fig_5_2, "table-5.2": table_5_2, "table-6.1": table_6_1,
    "fig-7.4": fig_7_4, "fig-7.5": fig_7_5, "fig-7.6": fig_7_6, "sec-7.4": sec_7_4,
    "fig-7.9": fig_7_9,
    "fig-7.10": fig_7_10, "fig-7.11": fig_7_11, "fig-7.12": fig_7_12, "fig-7.15": fig_7_15,
    "fig-7.16": fig_7_16, "fig-7.19": fig_7_19, "fig-7.25": fig_7_25, "fig-7.27": fig_7_27,
    "fig-7.28": fig_7_28, "rupture-1.3.2": rupture_1_3_2,
}

#: Thesis numbers that another item covers.
ALIASES = {"fig-5.1": "fig-5.2", "fig-5.7": "table-5.2", "fig-5.8": "table-5.2",
           "fig-5.9": "table-5.2", "fig-6.2": "table-6.1", "fig-7.17": "fig-7.16",
           "fig-7.18": "fig-7.16", "fig-7.20": "fig-7.19", "fig-7.26": "fig-7.25",
           "rupture": "rupture-1.3.2", "fig-1.7": "rupture-1.3.2", "fig-1.8": "rupture-1.3.2"}


def normalise_id(text: str) -> str:
    """``7.15`` / ``fig-7.15`` / ``Fig 7.15`` / ``table-5.2`` -> the item id.

    Parameters
    ----------
    text : str
        An item id or thesis number as written by a user (case, blanks and underscores
        ignored; a bare number is a figure); an alias (:data:`ALIASES`) names the item that
        covers it.

    Returns
    -------
    str
        A key of :data:`ITEMS`.

    Raises
    ------
    PalpateInputError
        For an unknown item (listing the known ones).
    """
    from ..errors import PalpateInputError
    t = text.strip().lower().replace(" ", "-").replace("_", "-")
    if t and t[0].isdigit():
        t = "fig-" + t
    t = t.replace("figure-", "fig-")
    if t in ITEMS:
        return t
    if t in ALIASES:
        return ALIASES[t]
    raise PalpateInputError(f"--only {text!r}: unknown thesis item (known: "
                            + ", ".join(list(ITEMS) + list(ALIASES)) + ")")


def run_items(only=None, directory=None, formats=("png", "svg")) -> list[Item]:
    """Run the items (all, or the ids in ``only``); write their figures into ``directory``.

    Parameters
    ----------
    only : iterable of str, optional
        Item ids or thesis numbers (as :func:`normalise_id` reads them); default: every item,
        in thesis order.
    directory : str or Path, optional
        Where to write the figures (created), as ``<id>-<name>.<format>``; default None:
        nothing is written.
    formats : sequence of str, default ("png", "svg")
        The file formats of each figure.

    Returns
    -------
    list of Item
        The items run (their ``files`` filled in when written).

    Raises
    ------
    AssertionError
        When an item does not match and has no explanation.
    """
    from ..plots import save_figure
    ids = list(ITEMS) if not only else list(dict.fromkeys(normalise_id(o) for o in only))
    runs = _Runs()
    out = []
    for i in ids:
        item = ITEMS[i](runs)
        if not item.match and not item.explanation:
            raise AssertionError(f"thesis item {i} does not match and has no explanation")
        if directory is not None:
            d = Path(directory)
            d.mkdir(parents=True, exist_ok=True)
            for name, fig in item.figures:
                item.files += [str(p) for p in save_figure(fig, d / f"{i}-{name}", formats)]
        out.append(item)
    return out
