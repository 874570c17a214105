"""Recursive Gauss-Newton (prediction-error) Hunt-Crossley estimator on F = (k + λ v) x^n.
"""
import math

from numba import njit

from ...codes import OBS_OFF
from ...jit import JIT_NONRT
from .common import project_theta, residual_variance
from .filters import hc_moments
from .forgetting import forgetting_after, forgetting_now
from .linalg import rls_update
from .layout import (M_OBS, M_STEPK, M_STEPN, M_WEIGHT, S_ERR, S_FHAT, S_FSCALE, S_MON, S_TH,
    T_C433, T_C434)


@njit(**JIT_NONRT)
def step_gauss_newton(state, prm, x, v, f, gate, row):
    """Recursive Gauss-Newton (prediction-error) HC estimator on F = (k + lambda v) x^n.

    theta = [ln k, c = lambda/k, n];  F_hat = k (F1 + c F2) with F1 = LP(x^n), F2 = LP(x^n v)
    (LP = observer-matched low-pass, identity when off).  Residual e = ln f - ln F_hat of the
    exact model, Jacobian psi = [1, k F2 / F_hat, k F3 / F_hat], F3 = LP(x^n ln x) + c LP(x^n v ln
    x), optionally weighted by w = F_hat / F_scale (F_scale a slow mean of f; w = 1 while the
    relative error exceeds 5 %) so that near convergence the cost is the force
    squared error (maximum likelihood for additive force noise).
    """
    obs = prm[M_OBS] != OBS_OFF
    lnk = state[S_TH]
    c = state[S_TH + 1]
    n = state[S_TH + 2]
    k = math.exp(lnk)
    if obs:
        A0, A1, B0, B1 = hc_moments(state, prm, x, v, n)
        F1 = A0
        F2 = B0
        F3 = A1 + c * B1
    elif x > 0.0:
        F1 = x ** n
        F2 = F1 * v
        F3 = (1.0 + c * v) * F1 * math.log(x)
    else:
        F1 = 0.0
        F2 = 0.0
        F3 = 0.0
    fh = k * (F1 + c * F2)
    if not (gate and fh > 1e-12):
        return False
    beta = forgetting_now(state, prm)
    e = math.log(f) - math.log(fh)
    p0 = 1.0
    p1 = k * F2 / fh
    p2 = k * F3 / fh
    if prm[M_WEIGHT] == 1.0:
        sc = state[S_FSCALE]
        sc = f if sc <= 0.0 else sc + (f - sc) * 1e-3
        state[S_FSCALE] = sc
        # force weighting only near convergence (relative error < 5 %): in transients (start,
        # step changes) heavy weights on badly linearised samples would dominate the memory
        if abs(e) < 0.05:
            w = fh / sc
            w = 0.1 if w < 0.1 else (10.0 if w > 10.0 else w)
        else:
            w = 1.0
        p0 *= w
        p1 *= w
        p2 *= w
        ew = e * w
    else:
        ew = e
    rls_update(state, prm, p0, p1, p2, ew, beta)
    # trust region: scale the step so that |d ln k| <= STEPK and |d n| <= STEPN (keeps direction)
    d0 = state[S_TH] - lnk
    d1 = state[S_TH + 1] - c
    d2 = state[S_TH + 2] - n
    sc = max(1.0, abs(d0) / prm[M_STEPK], abs(d2) / prm[M_STEPN])
    if sc > 1.0:
        state[S_TH] = lnk + d0 / sc
        state[S_TH + 1] = c + d1 / sc
        state[S_TH + 2] = n + d2 / sc
    project_theta(state, prm)
    ferr = f - fh
    forgetting_after(state, prm, ferr)
    state[S_FHAT] = fh
    state[S_ERR] = ferr
    residual_variance(state, ew)
    if state[S_MON] == 0.0:
        return True
    kn = math.exp(state[S_TH])
    row[T_C433] = abs(state[S_TH + 1] * v)
    xn = kn * x ** state[S_TH + 2]
    row[T_C434] = abs(ferr) / xn if xn > 0.0 else 0.0
    return True
