"""Small numeric helpers shared by the JSON, database and summary writers."""
from __future__ import annotations

import math

__all__ = ["finite_or_none"]


def finite_or_none(x) -> float | None:
    """``float(x)`` when it is finite, else None (JSON has no NaN or infinity; SQL's NULL).

    Parameters
    ----------
    x : float, numpy scalar or None
        The value; None gives None.
    """
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None
