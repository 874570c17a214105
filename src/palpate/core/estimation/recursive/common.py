"""State handling shared by every estimator family: start, covariance restart, physical
parameters from the internal theta, the bounds of the log parameterisation (on what is
reported; projected consistently with P for Gauss-Newton) and the running residual variance.
"""
import math

from numba import njit

from ...codes import DS, GN, REG_LOG
from ...jit import JIT_NONRT, LEAF_NONRT
from .layout import (M_BETA0, M_CMAX, M_METHOD, M_MODEL, M_NMAX, M_NMIN, M_P0, M_TH0, S_BETA,
    S_FCOLD, S_GAP, S_NUPD, S_P, S_S2, S_TH)


#: Bounds of ln k in the logarithmic parameterisations (keep exp(theta) finite).
LNK_MIN, LNK_MAX = -30.0, 60.0


def init_state(prm, state, buf):
    """Reset ``state`` (and ``buf``) to the start described by ``prm``.

    Plain NumPy: called from Python once per (re)start, so it costs no compilation.
    """
    state[:] = 0.0
    buf[:, :] = 0.0
    state[S_TH:S_TH + 3] = prm[M_TH0:M_TH0 + 3]
    if log_parameterised(prm):
        # a start outside the bounds starts on them (the prior's mean; P is the prior's
        # spread): the recursion itself is never clipped (bounded_log_parameters)
        for i, (lo, hi) in enumerate(log_bounds(prm)):
            state[S_TH + i] = min(max(state[S_TH + i], lo), hi)
    state[S_P:S_P + 9:4] = prm[M_P0:M_P0 + 3]  # the diagonal of the 3 x 3 P
    state[S_BETA] = prm[M_BETA0]
    state[S_FCOLD] = 1.0
    state[S_GAP] = 1e300  # "long gap" before the very first contact


def log_parameterised(prm) -> bool:
    """Whether the estimator of ``prm`` keeps theta = [ln k, lambda / k, n] (4.32): the log
    and Gauss-Newton methods, and the Kalman, NLMS and sliding-window regressions with
    ``model="log"``.  Plain Python (on the ``prm`` array)."""
    method = int(prm[M_METHOD])
    return method == GN or (method != DS and int(prm[M_MODEL]) == REG_LOG)


def log_bounds(prm) -> tuple:
    """The ``(low, high)`` bounds of the three coordinates of the log parameterisation, as
    :func:`theta_bound` gives them to the kernels (plain Python, for callers outside numba)."""
    return ((LNK_MIN, LNK_MAX), (-prm[M_CMAX], prm[M_CMAX]), (prm[M_NMIN], prm[M_NMAX]))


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
def theta_bound(i, prm):
    """``(low, high)`` of the logarithmic parameterisation's coordinate ``i``: ln k within
    [-30, 60] (exp finite), lambda / k within [-CMAX, CMAX] (s), n within [n_min, n_max]."""
    if i == 0:
        return LNK_MIN, LNK_MAX
    if i == 1:
        return -prm[M_CMAX], prm[M_CMAX]
    return prm[M_NMIN], prm[M_NMAX]


@njit(**LEAF_NONRT)
def bounded_log_parameters(state, prm):
    """(k, lambda, n) of the logarithmic parameterisation with each coordinate of theta
    clipped to :func:`theta_bound`: the bounds apply to what is *reported*, never to the
    recursion's own state (a linear regression's theta is its least-squares solution; clipping
    it would leave theta and P inconsistent, and the estimate would not recover)."""
    th0 = state[S_TH]
    th1 = state[S_TH + 1]
    th2 = state[S_TH + 2]
    lo, hi = theta_bound(0, prm)
    th0 = lo if th0 < lo else (hi if th0 > hi else th0)
    lo, hi = theta_bound(1, prm)
    th1 = lo if th1 < lo else (hi if th1 > hi else th1)
    lo, hi = theta_bound(2, prm)
    th2 = lo if th2 < lo else (hi if th2 > hi else th2)
    return log_parameters(th0, th1, th2)


@njit(**LEAF_NONRT)
def project_theta(state, prm):
    """Bring theta of the log parameterisation back within :func:`theta_bound`, consistently
    with the covariance: a coordinate ``i`` past its bound ``b`` moves the whole estimate by
    ``-P[:, i] (theta_i - b) / P[i, i]`` (the estimate conditioned on theta_i = b, as a
    perfect measurement would; Simon 2010, "Kalman filtering with state constraints"), so the
    correlated coordinates move with it, and P is left as it is.  For the Gauss-Newton
    estimator, whose regressors depend on theta."""
    for i in range(3):
        lo, hi = theta_bound(i, prm)
        t = state[S_TH + i]
        d = t - lo if t < lo else (t - hi if t > hi else 0.0)
        if d != 0.0:
            pii = state[S_P + 4 * i]
            if pii > 0.0 and pii < 1e300:
                for j in range(3):
                    state[S_TH + j] -= state[S_P + 3 * j + i] / pii * d
            state[S_TH + i] = t - d  # exactly on the bound
