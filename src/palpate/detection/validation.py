"""Checks of the detectors' parameters and input series (:mod:`.spectral`, :mod:`.contact`,
:mod:`.deformation`, :mod:`.onset`): a parameter is a finite number within its bounds, an
input series one-dimensional real numbers of the block's length.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["number", "as_series"]


def number(name, value, lo=None, hi=None, lo_open=False, hi_open=False, integer=False):
    """``value`` as a finite float (or int) within the given bounds.

    Parameters
    ----------
    name : str
        The parameter's name, for the messages.
    value : object
        What the caller gave (anything :class:`float` accepts), in the parameter's unit.
    lo, hi : float, optional
        Lower and upper bounds (same unit); None: unbounded.
    lo_open, hi_open : bool
        Exclude the bound itself.
    integer : bool
        Require an integral value and return an int.

    Returns
    -------
    float or int

    Raises
    ------
    ValueError
        For a value that is not a number, not finite, not integral when ``integer``, or out
        of bounds.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if math.isnan(v) or math.isinf(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if integer and v != int(v):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(f"{name} must be {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ValueError(f"{name} must be {'<' if hi_open else '<='} {hi}, got {value!r}")
    return int(v) if integer else v


def as_series(name, x, n=None):
    """One input series as contiguous float64.

    Parameters
    ----------
    name : str
        The input's name (``"t"``, ``"x"``, ``"f"``, ...), for the messages.
    x : array_like
        Real numbers, one sample per element, in the input's unit (s, m, N, ...).
    n : int, optional
        The required number of samples (the block's length).

    Returns
    -------
    ndarray of float64, shape (n,)

    Raises
    ------
    TypeError
        For non-numeric input.
    ValueError
        For more than one dimension or the wrong length.
    """
    raw = np.asarray(x)
    if raw.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be real numbers, got {type(x).__name__} of dtype "
                        f"{raw.dtype}")
    if raw.ndim > 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {raw.shape}")
    a = np.ascontiguousarray(raw, dtype=np.float64).reshape(-1)
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name} must have {n} samples, got {a.shape[0]}")
    return a
