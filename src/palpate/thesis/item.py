"""One reproduced figure or table of the thesis (:class:`Item`), and the numbers an item
reports beside the thesis' ones: rounded (:func:`rounded`, :func:`significant`), over the
stretch after the contact (:func:`after_contact`), as an rms (:func:`rms`) or a relative
error (:func:`relative_error`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Item", "rounded", "significant", "after_contact", "rms", "relative_error"]


@dataclass
class Item:
    """One reproduced figure or table.

    Attributes
    ----------
    id : str
        The item's id (``"fig-7.15"``, ``"table-5.2"``, ``"rupture-1.3.2"``).
    title : str
        What the item shows, with its thesis number.
    preset : str
        The preset (scenario) its runs use.
    thesis : dict
        The thesis' numbers or claims (JSON-ready; units in the key names where they are not
        SI, e.g. ``_um``).
    palpate : dict
        palpate's numbers beside them (JSON-ready, same conventions).
    match : bool
        Whether palpate reproduces the thesis by ``criterion``.
    criterion : str
        The comparison that decides ``match``.
    explanation : str, default ""
        Why palpate differs, required when ``match`` is False.
    figures : list of (str, matplotlib.figure.Figure), default []
        The figures by name, before they are written.
    files : list of str, default []
        The paths written (:func:`~palpate.thesis.run_items` with a directory).
    """

    id: str
    title: str
    preset: str
    thesis: dict
    palpate: dict
    match: bool
    criterion: str
    explanation: str = ""
    figures: list = field(default_factory=list)   # [(name, Figure)] before writing
    files: list = field(default_factory=list)     # written paths (str)

    def to_json(self) -> dict:
        """The item as JSON-ready dict (``palpate thesis --json``): every field but the
        figure objects, with ``figures`` the written paths (``files``)."""
        return {"id": self.id, "title": self.title, "preset": self.preset,
                "thesis": self.thesis, "palpate": self.palpate, "match": bool(self.match),
                "criterion": self.criterion, "explanation": self.explanation,
                "figures": list(self.files)}


def rounded(x, nd=6):
    """``x`` rounded to ``nd`` decimals, as a JSON-ready float.

    Parameters
    ----------
    x : float or None
        A reported value (in its own unit).
    nd : int
        Decimals kept.

    Returns
    -------
    float or None
        None for None, NaN or an infinite ``x``.
    """
    if x is None:
        return None
    x = float(x)
    return round(x, nd) if math.isfinite(x) else None


def significant(x, n=5):
    """``x`` to ``n`` significant digits, as a JSON-ready float.

    Parameters
    ----------
    x : float or None
        A reported value (in its own unit).
    n : int
        Significant digits kept.

    Returns
    -------
    float or None
        None for None, NaN or an infinite ``x``.
    """
    if x is None or not math.isfinite(float(x)):
        return None
    return float(f"{float(x):.{n}g}")


def after_contact(run, dt=0.5):
    """The samples of a run from ``dt`` after its detected contact.

    Parameters
    ----------
    run : palpate.simulation.Run
        A simulated run (its ``signals["time"]`` and ``summary["contact"]["time"]``).
    dt : float
        Time after the contact (s); from ``dt`` after t = 0 when no contact was detected.

    Returns
    -------
    ndarray of bool
        One flag per sample.
    """
    s = run.signals
    tc = run.summary["contact"]["time"]
    return s["time"] >= (tc if tc is not None else 0.0) + dt


def rms(x):
    """Root mean square of ``x`` (in the unit of ``x``), or None for no samples.

    Parameters
    ----------
    x : array_like
        The samples.

    Returns
    -------
    float or None
    """
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else None


def relative_error(a, b):
    """``|a - b| / |b|``: the relative error of ``a`` against the reference ``b``.

    Parameters
    ----------
    a, b : float
        The value and its reference (same unit; ``b`` non-zero).

    Returns
    -------
    float
    """
    return abs(a - b) / abs(b)
