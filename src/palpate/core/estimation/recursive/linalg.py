"""Linear algebra of the estimators on the packed state: rank-1 RLS and Kalman updates of
P (3x3, row-major at ``S_P``), trace bound, and the sliding window's normal equations with a
Jacobi-scaled Cholesky solve.
"""
import math

from numba import njit

from ...codes import AW_DIRECTIONAL, AW_NONE
from ...jit import INLINE_NONRT, JIT_NONRT, LEAF_NONRT
from .layout import M_AW, M_MAXTR, M_Q, M_RNOISE, S_P, S_SCR, S_SWB, S_SWG, S_TH


@njit(**LEAF_NONRT)
def p_times(state, p0, p1, p2):
    """``a = P psi`` for the covariance P at ``S_P``."""
    P = S_P
    return (state[P] * p0 + state[P + 1] * p1 + state[P + 2] * p2,
            state[P + 3] * p0 + state[P + 4] * p1 + state[P + 5] * p2,
            state[P + 6] * p0 + state[P + 7] * p1 + state[P + 8] * p2)


@njit(**LEAF_NONRT)
def add_to_theta(state, d0, d1, d2):
    """``theta += d``."""
    state[S_TH] += d0
    state[S_TH + 1] += d1
    state[S_TH + 2] += d2


@njit(**LEAF_NONRT)
def mirror_upper(state):
    """Copy P's upper triangle onto its lower one (P symmetric by construction)."""
    P = S_P
    state[P + 3] = state[P + 1]
    state[P + 6] = state[P + 2]
    state[P + 7] = state[P + 5]


@njit(**LEAF_NONRT)
def bound_trace(state, prm):
    """Scale P back onto ``trace(P) <= max_trace`` when anti-windup is on (backstop for the
    Kalman Q and round-off)."""
    if prm[M_AW] != AW_NONE:  # backstop (Kalman Q, round-off): scale back onto the bound
        P = S_P
        tr = state[P] + state[P + 4] + state[P + 8]
        if tr > prm[M_MAXTR]:
            sc = prm[M_MAXTR] / tr
            for i in range(9):
                state[P + i] *= sc


@njit(**INLINE_NONRT)
def symmetrise_bound(state, prm):
    """Mirror the mean of P's off-diagonal pairs and bound its trace (:func:`bound_trace`)."""
    P = S_P
    for i in range(3):
        for j in range(i + 1, 3):
            m = 0.5 * (state[P + 3 * i + j] + state[P + 3 * j + i])
            state[P + 3 * i + j] = m
            state[P + 3 * j + i] = m
    bound_trace(state, prm)


@njit(**INLINE_NONRT)
def rls_update(state, prm, p0, p1, p2, e, beta):
    """RLS with forgetting (4.24) in the symmetric form P <- (P - a a^T / den) / beta.

    a = P psi, den = beta + psi^T a, L = a / den, theta += L e.  With anti-windup
    "directional" only the excited direction is forgotten:
    P <- P - eps a a^T / (beta + r), eps = 1 - (1 - beta) / r, r = psi^T P psi.
    """
    P = S_P
    if prm[M_AW] != AW_NONE and state[P] + state[P + 4] + state[P + 8] >= prm[M_MAXTR]:
        beta = 1.0  # bounded trace: no forgetting while trace(P) is at its bound
    a0, a1, a2 = p_times(state, p0, p1, p2)
    r = p0 * a0 + p1 * a1 + p2 * a2
    den = beta + r
    g = e / den
    add_to_theta(state, a0 * g, a1 * g, a2 * g)
    if prm[M_AW] == AW_DIRECTIONAL:
        if r > 0.0:
            c = (1.0 - (1.0 - beta) / r) / den
            state[P] -= c * a0 * a0
            state[P + 1] -= c * a0 * a1
            state[P + 2] -= c * a0 * a2
            state[P + 4] -= c * a1 * a1
            state[P + 5] -= c * a1 * a2
            state[P + 8] -= c * a2 * a2
            mirror_upper(state)
    else:
        ib = 1.0 / beta
        ig = 1.0 / den
        state[P] = (state[P] - a0 * a0 * ig) * ib
        state[P + 1] = (state[P + 1] - a0 * a1 * ig) * ib
        state[P + 2] = (state[P + 2] - a0 * a2 * ig) * ib
        state[P + 4] = (state[P + 4] - a1 * a1 * ig) * ib
        state[P + 5] = (state[P + 5] - a1 * a2 * ig) * ib
        state[P + 8] = (state[P + 8] - a2 * a2 * ig) * ib
        mirror_upper(state)
    # P is symmetric by construction (upper triangle mirrored); bound its trace if asked
    bound_trace(state, prm)


@njit(**INLINE_NONRT)
def kalman_update(state, prm, p0, p1, p2, e):
    """Kalman filter for random-walk parameters: theta_k = theta_{k-1} + w, y = psi^T theta + v."""
    P = S_P
    a0, a1, a2 = p_times(state, p0, p1, p2)
    den = prm[M_RNOISE] + p0 * a0 + p1 * a1 + p2 * a2
    g = e / den
    add_to_theta(state, a0 * g, a1 * g, a2 * g)
    state[P] = state[P] - a0 * a0 / den + prm[M_Q]
    state[P + 1] = state[P + 1] - a0 * a1 / den
    state[P + 2] = state[P + 2] - a0 * a2 / den
    state[P + 4] = state[P + 4] - a1 * a1 / den + prm[M_Q + 1]
    state[P + 5] = state[P + 5] - a1 * a2 / den
    state[P + 8] = state[P + 8] - a2 * a2 / den + prm[M_Q + 2]
    mirror_upper(state)
    symmetrise_bound(state, prm)


@njit(**JIT_NONRT)
def accumulate(state, a0, a1, a2, y, sign):
    """Add (sign = 1) or remove (sign = -1) one row [a0, a1, a2 | y] from the sliding window's
    normal equations G = sum psi psi^T (upper triangle), b = sum psi y."""
    G = S_SWG
    B = S_SWB
    state[G] += sign * (a0 * a0)
    state[G + 1] += sign * (a0 * a1)
    state[G + 2] += sign * (a0 * a2)
    state[G + 4] += sign * (a1 * a1)
    state[G + 5] += sign * (a1 * a2)
    state[G + 8] += sign * (a2 * a2)
    state[B] += sign * (a0 * y)
    state[B + 1] += sign * (a1 * y)
    state[B + 2] += sign * (a2 * y)


@njit(**JIT_NONRT)
def chol_solve(state, p):
    """theta = G^-1 b and P = G^-1 for the sliding window (Jacobi-scaled Cholesky, p <= 3).

    Returns False (state untouched) when G is not numerically positive definite.
    """
    d = S_SCR          # scale factors (3)
    L = S_SCR + 3      # Cholesky factor, row-major 3x3
    inv = S_SCR + 12   # inverse of the scaled Gram, row-major 3x3
    z = S_SCR + 21     # work vector (3)
    for i in range(21):
        state[S_SCR + 3 + i] = 0.0
    for i in range(p):
        gii = state[S_SWG + 4 * i]
        if not gii > 0.0:
            return False
        state[d + i] = math.sqrt(gii)
    for i in range(p):
        for j in range(i + 1):
            s = state[S_SWG + 3 * i + j] / (state[d + i] * state[d + j])
            for k in range(j):
                s -= state[L + 3 * i + k] * state[L + 3 * j + k]
            if i == j:
                if not s > 1e-13:
                    return False
                state[L + 4 * i] = math.sqrt(s)
            else:
                state[L + 3 * i + j] = s / state[L + 4 * j]
    # inverse of the scaled Gram, column by column (forward then back substitution)
    for c in range(p):
        for i in range(p):
            s = 1.0 if i == c else 0.0
            for k in range(i):
                s -= state[L + 3 * i + k] * state[z + k]
            state[z + i] = s / state[L + 4 * i]
        for i in range(p - 1, -1, -1):
            s = state[z + i]
            for k in range(i + 1, p):
                s -= state[L + 3 * k + i] * state[inv + 3 * k + c]
            state[inv + 3 * i + c] = s / state[L + 4 * i]
    for i in range(p):
        acc = 0.0
        for j in range(p):
            pij = state[inv + 3 * i + j] / (state[d + i] * state[d + j])
            state[S_P + 3 * i + j] = pij
            acc += pij * state[S_SWB + j]
        state[S_TH + i] = acc
    return True
