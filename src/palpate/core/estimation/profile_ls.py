"""Kernel of the profile least-squares Hunt-Crossley estimator (palpate.estimation.profile_ls).

For each exponent n_j = n0 + j h of a grid, the exact (forgetting-weighted) least-squares
sufficient statistics of F = k δ^n_j + λ δ^n_j δ̇ are accumulated:
S_j = Σ w ψψᵀ, b_j = Σ w ψ f, c = Σ w f², ψ = [δ^n_j, δ^n_j δ̇];  cost_j = c − b_jᵀ S_j⁻¹ b_j.
The estimate is the grid minimum refined by a parabola through its neighbours.

Two entry points share every arithmetic operation on the statistics:

* :func:`update_block` -- an estimate after every sample (``palpate identify``'s per-sample
  output, the a-priori prediction of each sample with the estimate of all before it);
* :func:`update_block_final` -- one estimate per block (``palpate serve``: a reply carries the
  estimate after the datagram's last sample).  The statistics are the same numbers bit for bit
  (each statistic sees the same sequence of IEEE operations, in sample order: the block is
  only swept in tiles of :data:`TILE` samples per pass over the exponents), so the estimate
  after the block's last sample, and the a-priori prediction of that sample, are bit-identical
  to :func:`update_block`'s.

Layout: ``stats[r, j]`` (5, m), one contiguous row per statistic (S11, S12, S22, b1, b2) with
the exponents innermost, so that the per-sample accumulation is a vectorised loop; the powers
δ^n_j come from :func:`powers` (a doubling scheme, depth log2 m, vectorised), not from a serial
``p *= δ^h`` chain.  fastmath is off: no reassociation and no fused multiply-add, so the
vectorised and scalar code paths round alike.
"""
from __future__ import annotations

import math

import numpy as np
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
#: samples per pass over the statistics in :func:`accumulate` (loads/stores per sample / TILE)
TILE = 4


@njit(cache=True, fastmath=False)
def powers(prm, d, out):
    """``out[j] = d ** (n0 + j h)`` for j < m (d > 0), by doubling: out[0] = exp(n0 ln d),
    then out[s:2s] = out[0:s] · r_s with r_1 = exp(h ln d) and r_2s = r_s², s = 1, 2, 4, ...
    (one log, two exp, m − 1 products in vectorised loops, log2 m squarings; the relative
    error of out[j] is a few (j + log2 j) ulp, as a serial ``p *= d**h`` chain's, whose m − 1
    dependent products it replaces)."""
    m = int(prm[P_M])
    lnd = math.log(d)
    out[0] = math.exp(prm[P_N0] * lnd)
    r = math.exp(prm[P_STEP] * lnd)
    span = 1
    while span < m:
        cnt = min(span, m - span)
        src = out[0:cnt]
        dst = out[span:span + cnt]
        for j in range(cnt):
            dst[j] = src[j] * r
        r = r * r
        span *= 2


@njit(cache=True, fastmath=False, inline="always")
def _pass4(stats, pw, i, v, f, beta, m):
    """Add samples i..i+3 (powers pw[i..i+3], velocities v, forces f) to all exponents'
    statistics, in sample order, in one pass: s ← s·β + term per sample and statistic."""
    s0 = stats[0]
    s1 = stats[1]
    s2 = stats[2]
    s3 = stats[3]
    s4 = stats[4]
    p0 = pw[i]
    p1 = pw[i + 1]
    p2 = pw[i + 2]
    p3 = pw[i + 3]
    v0, v1, v2, v3 = v[i], v[i + 1], v[i + 2], v[i + 3]
    f0, f1, f2, f3 = f[i], f[i + 1], f[i + 2], f[i + 3]
    for j in range(m):
        a0, a1, a2, a3, a4 = s0[j], s1[j], s2[j], s3[j], s4[j]
        p = p0[j]
        pp = p * p
        pf = p * f0
        ppv = pp * v0
        a0 = a0 * beta + pp
        a1 = a1 * beta + ppv
        a2 = a2 * beta + ppv * v0
        a3 = a3 * beta + pf
        a4 = a4 * beta + pf * v0
        p = p1[j]
        pp = p * p
        pf = p * f1
        ppv = pp * v1
        a0 = a0 * beta + pp
        a1 = a1 * beta + ppv
        a2 = a2 * beta + ppv * v1
        a3 = a3 * beta + pf
        a4 = a4 * beta + pf * v1
        p = p2[j]
        pp = p * p
        pf = p * f2
        ppv = pp * v2
        a0 = a0 * beta + pp
        a1 = a1 * beta + ppv
        a2 = a2 * beta + ppv * v2
        a3 = a3 * beta + pf
        a4 = a4 * beta + pf * v2
        p = p3[j]
        pp = p * p
        pf = p * f3
        ppv = pp * v3
        s0[j] = a0 * beta + pp
        s1[j] = a1 * beta + ppv
        s2[j] = a2 * beta + ppv * v3
        s3[j] = a3 * beta + pf
        s4[j] = a4 * beta + pf * v3


@njit(cache=True, fastmath=False, inline="always")
def _pass1(stats, pw, i, v, f, beta, m):
    """Add sample i to all exponents' statistics (the one-sample case of :func:`_pass4`)."""
    s0 = stats[0]
    s1 = stats[1]
    s2 = stats[2]
    s3 = stats[3]
    s4 = stats[4]
    p0 = pw[i]
    v0 = v[i]
    f0 = f[i]
    for j in range(m):
        p = p0[j]
        pp = p * p
        pf = p * f0
        ppv = pp * v0
        s0[j] = s0[j] * beta + pp
        s1[j] = s1[j] * beta + ppv
        s2[j] = s2[j] * beta + ppv * v0
        s3[j] = s3[j] * beta + pf
        s4[j] = s4[j] * beta + pf * v0


@njit(cache=True, fastmath=False)
def accumulate_one(prm, stats, pw, v, f):
    """Add one sample (powers ``pw[0]`` from :func:`powers`, velocity ``v[0]``, force
    ``f[0]``) to the statistics: per statistic s ← s·β + term, term = (p², p²v, p²v², p f,
    p f v), p = δ^n_j.  (With β = 1, s·β = s exactly: the same numbers as :func:`accumulate`,
    where the compiler drops that product.)"""
    _pass1(stats, pw, 0, v, f, prm[P_BETA], int(prm[P_M]))


@njit(cache=True, fastmath=False)
def accumulate(prm, stats, pw, v, f, n):
    """Add samples 0..n−1 (rows of ``pw``, velocities ``v``, forces ``f``) to the statistics,
    in order, :data:`TILE` samples per pass over the exponents (:func:`_pass4`: for each
    statistic exactly the operations of :func:`accumulate_one` on those samples in turn, so
    the statistics do not depend on the tiling), the rest one by one."""
    m = int(prm[P_M])
    beta = prm[P_BETA]
    i = 0
    if beta == 1.0:
        while i + TILE <= n:
            _pass4(stats, pw, i, v, f, 1.0, m)
            i += TILE
        while i < n:
            _pass1(stats, pw, i, v, f, 1.0, m)
            i += 1
    else:
        while i + TILE <= n:
            _pass4(stats, pw, i, v, f, beta, m)
            i += TILE
        while i < n:
            _pass1(stats, pw, i, v, f, beta, m)
            i += 1


@njit(cache=True, fastmath=False)
def _gated(prm, d, f, v):
    """Whether a sample updates the estimator: δ > min_penetration, f > min_force, v finite."""
    return d > prm[P_MINPEN] and f > prm[P_MINF] and math.isfinite(v)


@njit(cache=True, fastmath=False)
def _predict(state, d, v, f):
    """A-priori prediction of a gated sample with the current estimate (S_FHAT, S_ERR)."""
    if state[S_COUNT] > 0.0 and math.isfinite(state[S_K]):
        fh = (state[S_K] + state[S_LAM] * v) * d ** state[S_N]
    else:
        fh = 0.0
    state[S_FHAT] = fh
    state[S_ERR] = f - fh


@njit(cache=True, fastmath=False, error_model="numpy")
def _cost(s11, s12, s22, b1, b2, c):
    """Residual cost c − bᵀS⁻¹b of one exponent (≥ 0), and whether S is regular (else the
    elastic part alone, λ = 0: cost c − b1²/s11); inf when s11 is not positive.  Branch-free,
    the expressions of :func:`_costs` (bit for bit); :func:`_solve` uses it."""
    det = s11 * s22 - s12 * s12
    q = (s22 * b1 - s12 * b2) * b1 + (s11 * b2 - s12 * b1) * b2     # det · bᵀS⁻¹b
    full = (det > 1e-12 * s11 * s22) & (s22 != 0.0)
    cf = c - q / det
    cf = 0.0 if cf < 0.0 else cf
    ce = c - (b1 / s11) * b1
    ce = ce if ce > 0.0 else 0.0
    cost = cf if full else ce
    return (cost if s11 > 0.0 else math.inf), full


@njit(cache=True, fastmath=False, error_model="numpy")
def _costs(stats, c, m, out):
    """out[j] = the cost of exponent j where S_j is regular (:func:`_cost`'s expression),
    inf where s11 is not positive, and −1 where only the elastic part is fitted (rare: the
    caller computes that one with :func:`_cost`); one vectorised division per exponent."""
    s0 = stats[0]
    s1 = stats[1]
    s2 = stats[2]
    s3 = stats[3]
    s4 = stats[4]
    for j in range(m):
        s11 = s0[j]
        s12 = s1[j]
        s22 = s2[j]
        b1 = s3[j]
        b2 = s4[j]
        det = s11 * s22 - s12 * s12
        q = (s22 * b1 - s12 * b2) * b1 + (s11 * b2 - s12 * b1) * b2
        full = (det > 1e-12 * s11 * s22) & (s22 != 0.0)
        cf = c - q / det
        cf = 0.0 if cf < 0.0 else cf
        cf = cf if full else -1.0
        out[j] = cf if s11 > 0.0 else math.inf


@njit(cache=True, fastmath=False)
def _solve(stats, j, c):
    """(k, λ, cost) of exponent j; cost = inf when S_j is singular (the cost is bit for bit
    :func:`_costs`'s)."""
    s11 = stats[0, j]
    s12 = stats[1, j]
    s22 = stats[2, j]
    b1 = stats[3, j]
    b2 = stats[4, j]
    cost, full = _cost(s11, s12, s22, b1, b2, c)
    if not (s11 > 0.0):
        return 0.0, 0.0, cost
    if not full:
        # damping not excited (e.g. a zero velocity): the elastic part alone, lambda = 0
        return b1 / s11, 0.0, cost
    det = s11 * s22 - s12 * s12
    return (s22 * b1 - s12 * b2) / det, (s11 * b2 - s12 * b1) / det, cost


@njit(cache=True, fastmath=False)
def _estimate(prm, stats, state, work):
    """The estimate from the statistics: the grid exponent of least cost (``work``: m
    scratch doubles), refined by the parabola through its neighbours' costs; state[S_K,
    S_LAM, S_N, S_BEST, S_COST, S_CURV].  Unchanged when no exponent has a finite cost."""
    m = int(prm[P_M])
    c = state[S_C]
    _costs(stats, c, m, work)
    best = -1
    bc = math.inf
    for j in range(m):
        cj = work[j]
        if cj == -1.0:  # damping not excited at this exponent: the elastic fit's cost
            cj = _cost(stats[0, j], stats[1, j], stats[2, j], stats[3, j], stats[4, j], c)[0]
        if cj < bc:
            bc = cj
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
    """Process samples sequentially with an estimate after each: theta[i] = (k, λ, n) after
    sample i (and, with ``want_trace``, the per-sample record ``trace[i, T_*]``)."""
    m = int(prm[P_M])
    beta = prm[P_BETA]
    pw = np.empty((1, m))
    work = np.empty(m)
    one_v = np.empty(1)
    one_f = np.empty(1)
    for i in range(x.shape[0]):
        d = x[i]
        vi = v[i]
        fi = f[i]
        upd = False
        if _gated(prm, d, fi, vi):
            _predict(state, d, vi, fi)
            state[S_C] = state[S_C] * beta + fi * fi
            powers(prm, d, pw[0])
            one_v[0] = vi
            one_f[0] = fi
            accumulate_one(prm, stats, pw, one_v, one_f)
            state[S_COUNT] += 1.0
            _estimate(prm, stats, state, work)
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


@njit(cache=True, fastmath=False)
def update_block_final(prm, stats, state, x, v, f):
    """Process a block of samples with one estimate, after its last sample; returns the
    number of samples that passed the gate.

    The statistics and the final state (estimate, S_FHAT/S_ERR: the a-priori prediction of the
    block's last gated sample with the estimate of all samples before it) are bit-identical to
    :func:`update_block` on the same samples: the gated samples before the last one are
    accumulated in tiles (:func:`accumulate`), the estimate is solved once before the last
    gated sample (for its prediction, only when samples were added since the last solve) and
    once after it."""
    m = int(prm[P_M])
    beta = prm[P_BETA]
    n = x.shape[0]
    last = -1
    ngated = 0
    for i in range(n):
        if _gated(prm, x[i], f[i], v[i]):
            last = i
            ngated += 1
    if last < 0:
        return 0
    # one scratch block (small for a single sample: less memory to touch per datagram)
    rows = min(TILE, ngated)
    scratch = np.empty((rows + 1, m))
    pw = scratch[:rows]
    work = scratch[rows]
    tvf = np.empty((2, TILE))
    tv = tvf[0]
    tf = tvf[1]
    k = 0
    count = 0
    for i in range(last):
        d = x[i]
        if _gated(prm, d, f[i], v[i]):
            state[S_C] = state[S_C] * beta + f[i] * f[i]
            state[S_COUNT] += 1.0
            powers(prm, d, pw[k])
            tv[k] = v[i]
            tf[k] = f[i]
            k += 1
            count += 1
            if k == TILE:
                accumulate(prm, stats, pw, tv, tf, k)
                k = 0
    if k > 0:
        accumulate(prm, stats, pw, tv, tf, k)
    if count > 0:
        _estimate(prm, stats, state, work)
    d = x[last]
    _predict(state, d, v[last], f[last])
    state[S_C] = state[S_C] * beta + f[last] * f[last]
    powers(prm, d, pw[0])
    tv[0] = v[last]
    tf[0] = f[last]
    accumulate_one(prm, stats, pw, tv, tf)
    state[S_COUNT] += 1.0
    _estimate(prm, stats, state, work)
    return count + 1
