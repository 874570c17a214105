"""What counts as a usable measurement sample in the streaming kernels.

A real recording or a live stream has glitches: a NaN from a dropped packet, an inf from a
division in the rig's software, a saturated or garbage value.  Every estimator, observer filter
and detector skips such a sample, counts it, and carries on as if it had not been there: one
bad sample costs one sample.
"""
from numba import njit

from .jit import LEAF_NONRT

__all__ = ["SAMPLE_LIMIT", "usable"]

#: Largest magnitude of a usable sample in SI units (m, m/s, m/s^2, N): 1e12 is far beyond
#: any rig and far below the values at which products of samples overflow.
SAMPLE_LIMIT = 1e12


@njit(**LEAF_NONRT)
def usable(x):
    """True for a finite sample of magnitude below :data:`SAMPLE_LIMIT` (False for NaN)."""
    return abs(x) < SAMPLE_LIMIT
