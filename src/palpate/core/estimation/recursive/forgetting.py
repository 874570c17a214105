"""Forgetting laws of the recursive estimators: constant, exponential (4.22) and
error-dependent (4.23).

:func:`error_forgetting` is the listing's expression, shared by the closed-loop kernel
(:mod:`palpate.core.simulation.closed_loop`) and the library estimators.
"""
import math

from numba import njit

from ...arithmetic import atan
from ...codes import FF_ERROR, FF_EXPONENTIAL
from ...jit import INLINE, LEAF_NONRT, PI
from .layout import M_A1, M_A2, M_A3, M_BETA0, M_EXPA, M_EXPMU, M_FF, S_BETA, S_T


@njit(**INLINE)
def error_forgetting(alpha1, alpha2, alpha3, err):
    """Error-dependent forgetting factor (4.23) from the force error ``err`` (N), in the
    listing's order of operations: ``1 - a1 (1/2 + atan(a2 (|err| - a3)) / pi)``."""
    return 1 - alpha1 * (0.5 + (atan(alpha2 * (abs(err) - alpha3))) / PI)


@njit(**INLINE)
def exponential_forgetting(alpha, rate, t):
    """Exponential forgetting factor (4.22), ``1 - alpha exp(-rate t)``, ``t`` in s."""
    return 1.0 - alpha * math.exp(-rate * t)


@njit(**LEAF_NONRT)
def forgetting_now(state, prm):
    """Forgetting factor for the update of this sample (constant, 4.22, or 4.23 from the last
    error)."""
    law = prm[M_FF]
    if law == FF_EXPONENTIAL:
        b = exponential_forgetting(prm[M_EXPA], prm[M_EXPMU], state[S_T])
        state[S_BETA] = b
        return b
    if law == FF_ERROR:
        return state[S_BETA]
    return prm[M_BETA0]


@njit(**LEAF_NONRT)
def forgetting_after(state, prm, ferr):
    """Error-dependent law (4.23): beta for the *next* sample from this sample's force error."""
    if prm[M_FF] == FF_ERROR:
        state[S_BETA] = error_forgetting(prm[M_A1], prm[M_A2], prm[M_A3], ferr)
