"""State handling shared by every estimator family: start, covariance restart, physical
parameters from the internal theta, clamps and the running residual variance.
"""
import math

from numba import njit

from ..codes import DS, GN, REG_HCN, REG_LOG
from ..jit import INLINE_NONRT, JIT_NONRT
from .layout import (M_BETA0, M_CMAX, M_METHOD, M_MODEL, M_NFIX, M_NMAX, M_NMIN, M_P0, M_TH0,
    S_BETA, S_FCOLD, S_GAP, S_NUPD, S_P, S_S2, S_TH)


#: Clamp of ln k in the logarithmic parameterisations (keeps exp(theta) finite).
_LNK_MIN, _LNK_MAX = -30.0, 60.0


@njit(**JIT_NONRT)
def init_state(prm, state, buf):
    """Reset ``state`` (and ``buf``) to the start described by ``prm``."""
    state[:] = 0.0
    buf[:, :] = 0.0
    for i in range(3):
        state[S_TH + i] = prm[M_TH0 + i]
        state[S_P + 4 * i] = prm[M_P0 + i]
    state[S_BETA] = prm[M_BETA0]
    state[S_FCOLD] = 1.0
    state[S_GAP] = 1e300  # "long gap" before the very first contact


@njit(**JIT_NONRT)
def reset_covariance(prm, state):
    """Restore P to its initial diagonal (theta is kept)."""
    for i in range(9):
        state[S_P + i] = 0.0
    for i in range(3):
        state[S_P + 4 * i] = prm[M_P0 + i]


@njit(**JIT_NONRT)
def physical(state, prm):
    """(stiffness, damping, exponent) from the internal theta."""
    method = int(prm[M_METHOD])
    th0, th1, th2 = state[S_TH], state[S_TH + 1], state[S_TH + 2]
    if method == DS:
        return th0, th1, th2
    if method == GN:
        k = math.exp(th0)
        return k, k * th1, th2
    model = int(prm[M_MODEL])
    if model == REG_LOG:
        k = math.exp(th0)
        return k, k * th1, th2
    if model == REG_HCN:
        return th0, th1, prm[M_NFIX]
    return th0, th1, 1.0


@njit(**INLINE_NONRT)
def residual_variance(state, e):
    n = state[S_NUPD] + 1.0
    state[S_NUPD] = n
    w = 1.0 / n if n < 1e4 else 1e-4
    state[S_S2] += (e * e - state[S_S2]) * w


@njit(**INLINE_NONRT)
def clamp_theta(state, prm, method, model):
    """Keep exponent in [n_min, n_max] and ln k finite (log parameterisation)."""
    if method == GN or model == REG_LOG:
        t = state[S_TH]
        if t < _LNK_MIN:
            state[S_TH] = _LNK_MIN
        elif t > _LNK_MAX:
            state[S_TH] = _LNK_MAX
        c = state[S_TH + 1]
        if c > prm[M_CMAX]:
            state[S_TH + 1] = prm[M_CMAX]
        elif c < -prm[M_CMAX]:
            state[S_TH + 1] = -prm[M_CMAX]
        n = state[S_TH + 2]
        if n < prm[M_NMIN]:
            state[S_TH + 2] = prm[M_NMIN]
        elif n > prm[M_NMAX]:
            state[S_TH + 2] = prm[M_NMAX]
