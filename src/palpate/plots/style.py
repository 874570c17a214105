"""House style of palpate's figures: a paper figure, legible at one column width.

A column of a two-column paper is about 3.5 in (89 mm) wide; at that size text must stay at
7-9 pt.  :func:`style` is a context manager (``with palpate.plots.style(): ...``) that sets the
matplotlib rcParams for the block; every figure function of :mod:`palpate.plots` draws inside
it, so the figures look the same whoever calls them.  :func:`use` applies the style globally.

Colours: master blue, slave orange, truth black dashed, error grey, events red/purple, from
the colour-blind-safe Okabe-Ito palette.
"""
from __future__ import annotations

import contextlib

__all__ = ["style", "use", "RC", "COLUMN_WIDTH", "PAGE_WIDTH", "COLORS"]

#: One column of a two-column paper [in].
COLUMN_WIDTH = 3.5
#: Full text width [in].
PAGE_WIDTH = 7.16

#: Okabe-Ito colours by role.
COLORS = {
    "master": "#0072B2",   # blue
    "slave": "#E69F00",    # orange
    "truth": "#000000",
    "error": "#7F7F7F",
    "estimate": "#0072B2",
    "second": "#009E73",   # green
    "third": "#CC79A7",    # purple
    "event": "#D55E00",    # vermillion
    "threshold": "#D55E00",
    "shade": "#56B4E9",    # sky blue
}

RC = {
    "figure.dpi": 100,
    "savefig.dpi": 300,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.02,
    "font.family": "serif",
    "font.serif": ["STIXGeneral", "DejaVu Serif", "Times New Roman"],
    "mathtext.fontset": "stix",
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "legend.fontsize": 6.5,
    "legend.frameon": True,
    "legend.framealpha": 0.85,
    "legend.edgecolor": "0.8",
    "legend.handlelength": 1.8,
    "legend.borderaxespad": 0.3,
    "axes.linewidth": 0.6,
    "axes.grid": True,
    "grid.color": "0.88",
    "grid.linewidth": 0.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.prop_cycle": None,  # filled below
    "lines.linewidth": 1.0,
    "lines.markersize": 3,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "axes.formatter.limits": (-3, 4),
    "axes.formatter.use_mathtext": True,
    "svg.fonttype": "path",
}


def _rc():
    from cycler import cycler
    rc = dict(RC)
    rc["axes.prop_cycle"] = cycler(color=[COLORS[k] for k in
                                          ("master", "slave", "second", "third", "event",
                                           "shade", "error")])
    return rc


@contextlib.contextmanager
def style():
    """Context manager: palpate's rcParams for the figures drawn inside the block."""
    import matplotlib
    with matplotlib.rc_context(_rc()):
        yield


def use():
    """Apply palpate's style globally (``matplotlib.rcParams.update``)."""
    import matplotlib
    matplotlib.rcParams.update(_rc())
