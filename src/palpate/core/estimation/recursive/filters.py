"""Observer-matched regressor filters: the RFOB's discrete low-pass applied to the regressors,
so that they see the same dynamics as the observed force.
"""
import math

from numba import njit

from ...codes import OBS_EULER
from ...jit import INLINE_NONRT
from .layout import M_OBS, M_OBSA, S_FU, S_FY, S_HCM, S_HCM_N


@njit(**dict(INLINE_NONRT, inline="always"))  # inlined: ``ch`` is a constant at each call
def lowpass(state, prm, ch, u):
    """One step of the observer-matched discrete low-pass on channel ``ch``; returns its output.

    euler-delayed: y_k = y_{k-1} + (u_{k-1} - y_{k-1}) G T   (the listing's RFOB)
    euler:         y_k = y_{k-1} + (u_k     - y_{k-1}) G T
    exact (ZOH):   y_k = y_{k-1} + (u_{k-1} - y_{k-1}) (1 - exp(-G T))
    """
    mode = prm[M_OBS]
    y = state[S_FY + ch]
    if mode == OBS_EULER:
        y = y + (u - y) * prm[M_OBSA]
    else:
        y = y + (state[S_FU + ch] - y) * prm[M_OBSA]
    state[S_FY + ch] = y
    state[S_FU + ch] = u
    return y


@njit(**INLINE_NONRT)
def hc_moments(state, prm, x, v, n):
    """Observer-matched moments of the HC model for exponent n (state slots ``S_HCM``).

    Returns (A0, A1, B0, B1) with A_j = LP(x^n ln^j x), B_j = LP(x^n v ln^j x).
    """
    # Filtered moments A_j = LP(x^n ln^j x), B_j = LP(x^n v ln^j x), j = 0, 1, and the
    # previous inputs.  They were built with the exponent n_f of the last sample; shift them
    # to the current n: the stored inputs exactly (factor x_{k-1}^d), the filter states by
    # exp(d L) with L = A1/A0 the filter-weighted mean of ln x (exact while ln x varies
    # little over the filter memory), so that a changing n leaves no stale states behind.
    b = S_HCM
    d = n - state[S_HCM_N]
    if d != 0.0:
        if state[b] > 0.0:
            sf = math.exp(d * (state[b + 1] / state[b]))
            for q in range(4):
                state[b + q] *= sf
        if state[b + 4] > 0.0:
            su = math.exp(d * (state[b + 5] / state[b + 4]))
            for q in range(4, 8):
                state[b + q] *= su
        state[S_HCM_N] = n
    if x > 0.0:
        lx = math.log(x)
        a0 = x ** n
    else:
        lx = 0.0
        a0 = 0.0
    a1 = a0 * lx
    mode = prm[M_OBS]
    ga = prm[M_OBSA]
    for j in range(4):  # channels: A0, A1, B0, B1
        uj = a0 if j == 0 else (a1 if j == 1 else (a0 * v if j == 2 else a1 * v))
        if mode == OBS_EULER:
            state[b + j] += (uj - state[b + j]) * ga
        else:
            state[b + j] += (state[b + 4 + j] - state[b + j]) * ga
        state[b + 4 + j] = uj
    return state[b], state[b + 1], state[b + 2], state[b + 3]
