"""Kernel of the profile least-squares Hunt-Crossley estimator (palpate.profile_ls).

For each exponent n_j of a grid, the exact (forgetting-weighted) least-squares sufficient
statistics of F = k δ^n_j + λ δ^n_j δ̇ are accumulated:
S_j = Σ w ψψᵀ, b_j = Σ w ψ f, c = Σ w f², ψ = [δ^n_j, δ^n_j δ̇];  cost_j = c − b_jᵀ S_j⁻¹ b_j.
The estimate is the grid minimum refined by a parabola through its neighbours.
"""
from __future__ import annotations

import math

from numba import njit

# prm layout
P_N0, P_STEP, P_M, P_BETA, P_MINPEN, P_MINF = 0, 1, 2, 3, 4, 5
P_SIZE = 6
# state layout (scalars); the per-exponent statistics live in stats[5, m]
S_C, S_COUNT, S_K, S_LAM, S_N, S_FHAT, S_ERR, S_BEST, S_COST, S_CURV, S_NREJ = range(11)
S_SIZE = 11
# trace columns
T_K, T_LAM, T_N, T_FHAT, T_ERR, T_UPD = range(6)
T_COLS = 6


@njit(cache=True, fastmath=False)
def _solve(stats, j, c):
    """(k, λ, cost) of exponent j; cost = inf when S_j is singular."""
    s11 = stats[0, j]
    s12 = stats[1, j]
    s22 = stats[2, j]
    det = s11 * s22 - s12 * s12
    if not (s11 > 0.0):
        return 0.0, 0.0, math.inf
    b1 = stats[3, j]
    b2 = stats[4, j]
    if not (det > 1e-12 * s11 * s22) or s22 == 0.0:
        # damping not excited (e.g. a zero velocity): the elastic part alone, lambda = 0
        k = b1 / s11
        cost = c - k * b1
        return k, 0.0, cost if cost > 0.0 else 0.0
    k = (s22 * b1 - s12 * b2) / det
    lam = (s11 * b2 - s12 * b1) / det
    cost = c - (k * b1 + lam * b2)
    if cost < 0.0:
        cost = 0.0
    return k, lam, cost


@njit(cache=True, fastmath=False)
def _estimate(prm, stats, state):
    m = int(prm[P_M])
    c = state[S_C]
    best = -1
    bc = math.inf
    for j in range(m):
        k, lam, cost = _solve(stats, j, c)
        if cost < bc:
            bc = cost
            best = j
    if best < 0:
        return
    k, lam, cost = _solve(stats, best, c)
    n0 = prm[P_N0]
    h = prm[P_STEP]
    n = n0 + best * h
    curv = math.nan
    if 0 < best < m - 1:
        k1, l1, c1 = _solve(stats, best - 1, c)
        k2, l2, c2 = _solve(stats, best + 1, c)
        den = c1 - 2.0 * cost + c2
        if den > 0.0 and math.isfinite(den):
            u = 0.5 * (c1 - c2) / den          # in (-0.5, 0.5) grid steps
            curv = den / (h * h)
            n = n + u * h
            # interpolate ln k and λ/k between the grid neighbours
            if u < 0.0:
                ka, la, w = k1, l1, -u
            else:
                ka, la, w = k2, l2, u
            if k > 0.0 and ka > 0.0:
                lk = (1.0 - w) * math.log(k) + w * math.log(ka)
                ck = (1.0 - w) * (lam / k) + w * (la / ka)
                k = math.exp(lk)
                lam = ck * k
    state[S_K] = k
    state[S_LAM] = lam
    state[S_N] = n
    state[S_BEST] = best
    state[S_COST] = bc
    state[S_CURV] = curv


@njit(cache=True, fastmath=False)
def update_block(prm, stats, state, x, v, f, theta, trace, want_trace):
    """Process samples sequentially; theta[i] = (k, λ, n) after sample i."""
    m = int(prm[P_M])
    beta = prm[P_BETA]
    n0 = prm[P_N0]
    h = prm[P_STEP]
    for i in range(x.shape[0]):
        d = x[i]
        vi = v[i]
        fi = f[i]
        upd = False
        if d > prm[P_MINPEN] and fi > prm[P_MINF] and math.isfinite(vi):
            # a-priori prediction with the current estimate
            if state[S_COUNT] > 0.0 and math.isfinite(state[S_K]):
                fh = (state[S_K] + state[S_LAM] * vi) * d ** state[S_N]
            else:
                fh = 0.0
            state[S_FHAT] = fh
            state[S_ERR] = fi - fh
            if beta != 1.0:
                state[S_C] *= beta
                for j in range(m):
                    for r in range(5):
                        stats[r, j] *= beta
            state[S_C] += fi * fi
            p = d ** n0
            ratio = d ** h
            for j in range(m):
                q = p * vi
                stats[0, j] += p * p
                stats[1, j] += p * q
                stats[2, j] += q * q
                stats[3, j] += p * fi
                stats[4, j] += q * fi
                p *= ratio
            state[S_COUNT] += 1.0
            _estimate(prm, stats, state)
            upd = True
        theta[i, 0] = state[S_K]
        theta[i, 1] = state[S_LAM]
        theta[i, 2] = state[S_N]
        if want_trace:
            trace[i, T_K] = state[S_K]
            trace[i, T_LAM] = state[S_LAM]
            trace[i, T_N] = state[S_N]
            trace[i, T_FHAT] = state[S_FHAT]
            trace[i, T_ERR] = state[S_ERR]
            trace[i, T_UPD] = 1.0 if upd else 0.0
