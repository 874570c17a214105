"""State handling shared by every estimator family: start, covariance restart, physical
parameters from the internal theta, clamps and the running residual variance.
"""
import math

from numba import njit

from ...jit import JIT_NONRT, LEAF_NONRT
from .layout import (M_BETA0, M_CMAX, M_NMAX, M_NMIN, M_P0, M_TH0, S_BETA, S_FCOLD, S_GAP, S_NUPD,
    S_P, S_S2, S_TH)


#: Clamp of ln k in the logarithmic parameterisations (keeps exp(theta) finite).
_LNK_MIN, _LNK_MAX = -30.0, 60.0


def init_state(prm, state, buf):
    """Reset ``state`` (and ``buf``) to the start described by ``prm``.

    Plain NumPy: called from Python once per (re)start, so it costs no compilation.
    """
    state[:] = 0.0
    buf[:, :] = 0.0
    state[S_TH:S_TH + 3] = prm[M_TH0:M_TH0 + 3]
    state[S_P:S_P + 9:4] = prm[M_P0:M_P0 + 3]  # the diagonal of the 3 x 3 P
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


@njit(**LEAF_NONRT)
def log_parameters(th0, th1, th2):
    """(k, lambda, n) of the logarithmic parameterisation theta = [ln k, lambda / k, n]."""
    k = math.exp(th0)
    return k, k * th1, th2


@njit(**LEAF_NONRT)
def residual_variance(state, e):
    n = state[S_NUPD] + 1.0
    state[S_NUPD] = n
    w = 1.0 / n if n < 1e4 else 1e-4
    state[S_S2] += (e * e - state[S_S2]) * w


@njit(**LEAF_NONRT)
def clamp_theta(state, prm, log_parameterisation):
    """Keep exponent in [n_min, n_max] and ln k finite (log parameterisation only)."""
    if log_parameterisation:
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
