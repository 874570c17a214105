"""Units of a recording's columns: the known units (:data:`UNITS`), a unit read from a header
name (``Load (N)``, ``Position [mm]``) and its factor to SI for a column's role."""
from __future__ import annotations

import re

__all__ = ["UNITS", "parse_unit", "si_factor"]

#: Known units: name -> (quantity, factor to SI).
UNITS: dict[str, tuple[str, float]] = {
    "m": ("length", 1.0), "mm": ("length", 1e-3), "cm": ("length", 1e-2),
    "um": ("length", 1e-6), "µm": ("length", 1e-6), "μm": ("length", 1e-6),
    "nm": ("length", 1e-9), "in": ("length", 0.0254),
    "n": ("force", 1.0), "kn": ("force", 1e3), "mn": ("force", 1e-3),
    "lbf": ("force", 4.4482216152605),
    "s": ("time", 1.0), "sec": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6),
    "µs": ("time", 1e-6), "min": ("time", 60.0), "h": ("time", 3600.0),
    "m/s": ("velocity", 1.0), "mm/s": ("velocity", 1e-3), "mm/min": ("velocity", 1e-3 / 60.0),
    "cm/s": ("velocity", 1e-2), "um/s": ("velocity", 1e-6),
}
_ROLE_QUANTITY = {"time": "time", "position": "length", "force": "force", "velocity": "velocity"}
_UNIT_RE = re.compile(r"^(.*?)\s*[\(\[]\s*([^\(\)\[\]]+?)\s*[\)\]]\s*(.*)$")


def parse_unit(name: str) -> tuple[str, str | None]:
    """Split ``"Load (N)"`` or ``"Position [mm]"`` into ``("Load", "N")``; ``(name, None)``
    when the name carries no unit.

    Parameters
    ----------
    name : str
        A column's header name; the unit is the text in its first parentheses or brackets
        (text after them stays in the base name).

    Returns
    -------
    base : str
        The name without the unit (surrounding blanks removed).
    unit : str or None
        The unit as written (not checked against :data:`UNITS`), or None.
    """
    m = _UNIT_RE.match(name.strip())
    if not m:
        return name.strip(), None
    base = (m.group(1) + (" " + m.group(3) if m.group(3) else "")).strip()
    return base, m.group(2).strip()


def si_factor(unit: str | None, role: str) -> tuple[float, str | None]:
    """The factor converting a column's unit to SI for its role.

    Parameters
    ----------
    unit : str or None
        The unit as read (``"mm"``, ``"kN"``; case and spaces ignored), or None.
    role : {"time", "position", "force", "velocity"}
        What the column holds; a known unit of another quantity is not converted.

    Returns
    -------
    factor : float
        Multiplies the column's values into SI (s, m, N, m/s); 1 for no unit, an unknown
        unit or a unit of another quantity.
    note : None
        Reserved (always None).
    """
    if unit is None:
        return 1.0, None
    known = UNITS.get(unit.strip().lower().replace(" ", ""))
    if known is None:
        return 1.0, None
    qty, factor = known
    if qty != _ROLE_QUANTITY[role]:
        return 1.0, None
    return factor, None
