"""Linear regressions: Kelvin-Voigt (4.26), logarithmic Hunt-Crossley (4.30-4.32) and HC with
a fixed exponent, updated by RLS (4.24), a Kalman filter, NLMS or an exact sliding window.
"""
import math

from numba import njit

from ...codes import FF_ERROR, KALMAN, KV, NLMS, OBS_OFF, REG_HCN, REG_KV, REG_LOG, SW
from ...jit import INLINE_NONRT, JIT_NONRT
from .common import bounded_log_parameters, residual_variance
from .filters import lowpass
from .forgetting import forgetting_after, forgetting_now
from .linalg import add_to_theta, accumulate, chol_solve, kalman_update, rls_update
from .layout import (M_EPS, M_FF, M_MODEL, M_MU, M_NFIX, M_OBS, M_P, M_WIN, S_ERR, S_FCOLD,
    S_FHAT, S_FU, S_FY, S_MON, S_SWCNT, S_SWG, S_SWPOS, S_SWSINCE, S_TH, T_C433, T_C434)

#: Method code of :func:`step_linear` (KV, LOG, KALMAN, NLMS or SW), a compile-time constant
#: replaced per method by :func:`palpate.core.estimation.recursive.kernels` (branches of the others
#: are pruned).
METHOD = KV
#: Regression model (``codes.REG_*``) when the method family has only one (KV: REG_KV, LOG:
#: REG_LOG), frozen by :func:`palpate.core.estimation.recursive.kernels` so that numba prunes the
#: other models' branches before typing them; -1: read from ``prm[M_MODEL]`` at run time (Kalman,
#: NLMS, SW).
MODEL = -1


@njit(**JIT_NONRT)
def sliding_update(state, prm, buf, p0, p1, p2, y):
    """Exact least squares on the last ``window`` updates (rank-1 add + downdate, recomputed
    from the ring buffer every ``window`` rows to stop round-off drift)."""
    n = int(prm[M_WIN])
    p = int(prm[M_P])
    pos = int(state[S_SWPOS])
    cnt = int(state[S_SWCNT])
    G = S_SWG
    if cnt == n:  # downdate the oldest row
        accumulate(state, buf[pos, 0], buf[pos, 1], buf[pos, 2], buf[pos, 3], -1.0)
    else:
        cnt += 1
    buf[pos, 0] = p0
    buf[pos, 1] = p1
    buf[pos, 2] = p2
    buf[pos, 3] = y
    accumulate(state, p0, p1, p2, y, 1.0)
    pos = (pos + 1) % n
    since = state[S_SWSINCE] + 1.0
    if since >= n:  # exact recomputation
        for i in range(12):
            state[G + i] = 0.0
        for r in range(cnt):
            accumulate(state, buf[r, 0], buf[r, 1], buf[r, 2], buf[r, 3], 1.0)
        since = 0.0
    state[G + 3] = state[G + 1]
    state[G + 6] = state[G + 2]
    state[G + 7] = state[G + 5]
    state[S_SWPOS] = pos
    state[S_SWCNT] = cnt
    state[S_SWSINCE] = since
    chol_solve(state, p)


@njit(**INLINE_NONRT)
def linear_parameters(state, prm):
    """(stiffness, damping, exponent) of the regression ``model`` from the internal theta."""
    model = int(prm[M_MODEL]) if MODEL < 0 else MODEL
    if model == REG_LOG:
        return bounded_log_parameters(state, prm)
    if model == REG_HCN:
        return state[S_TH], state[S_TH + 1], prm[M_NFIX]
    return state[S_TH], state[S_TH + 1], 1.0


@njit(**INLINE_NONRT)
def step_linear(state, prm, buf, x, v, f, gate, row):
    """KV (4.26), logarithmic HC (4.30-4.32), Kalman, NLMS and sliding window regressions;
    the method is the compile-time constant :data:`METHOD`."""
    method = METHOD
    model = int(prm[M_MODEL]) if MODEL < 0 else MODEL
    obs = prm[M_OBS] != OBS_OFF
    if model == REG_LOG:
        valid = x > 0.0 and f > 0.0
        gate = gate and valid
        p0 = 1.0
        if valid:
            p1 = v
            p2 = math.log(x)
            if obs:
                if state[S_FCOLD] != 0.0:  # (re)start the log-regressor filters in steady state
                    state[S_FY + 1] = p1
                    state[S_FU + 1] = p1
                    state[S_FY + 2] = p2
                    state[S_FU + 2] = p2
                    state[S_FCOLD] = 0.0
                else:
                    p1 = lowpass(state, prm, 1, p1)
                    p2 = lowpass(state, prm, 2, p2)
            y = math.log(f)
        else:
            state[S_FCOLD] = 1.0
            p1 = 0.0
            p2 = 0.0
            y = 0.0
    else:
        if x > 0.0:
            if model == REG_KV:
                p0 = x
            else:
                p0 = x ** prm[M_NFIX]
            p1 = p0 * v if model == REG_HCN else v
        else:
            p0 = 0.0
            p1 = 0.0
        p2 = 0.0
        if obs:
            p0 = lowpass(state, prm, 0, p0)
            p1 = lowpass(state, prm, 1, p1)
        y = f
    if not gate:
        return False
    th0 = state[S_TH]
    th1 = state[S_TH + 1]
    th2 = state[S_TH + 2]
    yh = th0 * p0 + th1 * p1 + th2 * p2
    e = y - yh
    if model == REG_LOG:
        # the force prediction is only needed by the error law (4.23) and by the trace
        if prm[M_FF] == FF_ERROR or state[S_MON] != 0.0:
            fh = math.exp(yh) if yh < 700.0 else math.exp(700.0)
        else:
            fh = f
    else:
        fh = yh
    if METHOD == SW:
        beta = 1.0
        sliding_update(state, prm, buf, p0, p1, p2, y)
    elif METHOD == KALMAN:
        beta = 1.0
        kalman_update(state, prm, p0, p1, p2, e)
    elif METHOD == NLMS:
        beta = 1.0
        g = prm[M_MU] * e / (prm[M_EPS] + p0 * p0 + p1 * p1 + p2 * p2)
        add_to_theta(state, g * p0, g * p1, g * p2)
    else:
        beta = forgetting_now(state, prm)
        rls_update(state, prm, p0, p1, p2, e, beta)
    ferr = f - fh
    if METHOD != SW and METHOD != KALMAN and METHOD != NLMS:
        forgetting_after(state, prm, ferr)
    state[S_FHAT] = fh
    state[S_ERR] = ferr
    residual_variance(state, e)
    if model != REG_KV and state[S_MON] != 0.0:
        k, lam, n = linear_parameters(state, prm)
        row[T_C433] = abs(lam * v / k) if k != 0.0 else 0.0
        kx = k * x ** n
        row[T_C434] = abs(ferr) / abs(kx) if kx != 0.0 else 0.0
    return True
