"""Force-space distance between one identified environment and many stored ones (numba).

For a query model q and a stored model e (KV 3.5 or HC 3.8, parameters θ = (k, λ, n) with
covariances Σ), on the query's penetration range [δ0, δ1] and velocity range [v0, v1]::

    δ_j   = δ0 + (j + 1/2) (δ1 - δ0) / G,  j = 0..G-1   (midpoints), kept where e has data
    v     ∈ {a, (a+b)/2, b}, Simpson weights 1/6, 4/6, 1/6, [a, b] = shared velocity range
    ΔF    = F_q(δ_j, v) - F_e(δ_j, v)
    σ²    = J_q Σ_q J_qᵀ + J_e Σ_e J_eᵀ + (ε S)²       (J = ∂F/∂θ: predicted-force variance)
    d     = sqrt(Σ w ΔF² / Σ w) / S,   w = 1/σ²
    z     = sqrt(Σ ω ΔF²/σ² / Σ ω)                       (ω: the quadrature weights)

S is the RMS of F_q over the query's whole grid.  F is linear in v and σ² quadratic, so
Simpson's rule is exact in v.  When the two ranges share no penetration, the whole query grid
is used and the overlap is reported as 0.
"""
import math

from numba import njit

#: Query/entry layout: model code (0 KV, 1 HC), k, λ, n, δ0, δ1, v0, v1.
(M_MODEL, M_K, M_L, M_N, M_D0, M_D1, M_V0, M_V1) = range(8)
N_MATCH = 8
#: Output columns.
(OUT_DISTANCE, OUT_SIGMA, OUT_OVERLAP) = range(3)


@njit(cache=True, fastmath=False, inline="always")
def _force_and_jacobian(model, k, lam, n, d, lnd, xn, v):
    """F (N) and ∂F/∂(k, λ, n) of KV (xn = δ) or HC (xn = δⁿ) at (δ, v)."""
    if model == 0:
        return k * d + lam * v, d, v, 0.0
    f = xn * (k + lam * v)
    return f, xn, xn * v, f * lnd


@njit(cache=True, fastmath=False, inline="always")
def _variance(c, j0, j1, j2):
    """J Σ Jᵀ with Σ packed as (s00, s01, s02, s11, s12, s22)."""
    return (c[0] * j0 * j0 + c[3] * j1 * j1 + c[5] * j2 * j2
            + 2.0 * (c[1] * j0 * j1 + c[2] * j0 * j2 + c[4] * j1 * j2))


@njit(cache=True, fastmath=False)
def match_distances(q, qcov, models, cov, grid, eps, out):
    """Distances of the query ``q`` to every row of ``models``.

    Parameters
    ----------
    q : float64[N_MATCH]
        The query (``M_*`` slots).
    qcov : float64[6]
        Its packed covariance (s00, s01, s02, s11, s12, s22) over (k, λ, n).
    models : float64[E, N_MATCH]
    cov : float64[E, 6]
    grid : int
        Penetration midpoints G.
    eps : float
        Relative force floor ε of the weights.
    out : float64[E, 3]
        Distance d (-), separation z (predicted-force standard deviations), overlap (0..1).
    """
    E = models.shape[0]
    mq, kq, lq, nq = int(q[M_MODEL]), q[M_K], q[M_L], q[M_N]
    d0, d1, qv0, qv1 = q[M_D0], q[M_D1], q[M_V0], q[M_V1]
    h = (d1 - d0) / grid
    sw = (1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0)
    # query force scale S (RMS over its own grid)
    acc = 0.0
    for j in range(grid):
        d = d0 + (j + 0.5) * h
        lnd = math.log(d) if d > 0.0 else -745.0
        xq = math.exp(nq * lnd) if mq == 1 else d
        for m in range(3):
            v = qv0 + 0.5 * m * (qv1 - qv0)
            f = _force_and_jacobian(mq, kq, lq, nq, d, lnd, xq, v)[0]
            acc += sw[m] * f * f
    S = math.sqrt(acc / grid)
    if not S > 0.0:
        S = 1.0
    floor = (eps * S) ** 2
    for e in range(E):
        me = int(models[e, M_MODEL])
        ke, le, ne = models[e, M_K], models[e, M_L], models[e, M_N]
        ed0, ed1 = models[e, M_D0], models[e, M_D1]
        a = max(qv0, models[e, M_V0])
        b = min(qv1, models[e, M_V1])
        if a > b:
            a, b = qv0, qv1
        kept = 0
        for j in range(grid):
            d = d0 + (j + 0.5) * h
            if ed0 <= d <= ed1:
                kept += 1
        use_all = kept == 0
        sw_num = 0.0
        sw_den = 0.0
        z_num = 0.0
        z_den = 0.0
        for j in range(grid):
            d = d0 + (j + 0.5) * h
            if not use_all and not (ed0 <= d <= ed1):
                continue
            lnd = math.log(d) if d > 0.0 else -745.0
            xq = math.exp(nq * lnd) if mq == 1 else d
            xe = math.exp(ne * lnd) if me == 1 else d
            for m in range(3):
                v = a + 0.5 * m * (b - a)
                fq, q0, q1, q2 = _force_and_jacobian(mq, kq, lq, nq, d, lnd, xq, v)
                fe, e0, e1, e2 = _force_and_jacobian(me, ke, le, ne, d, lnd, xe, v)
                var = _variance(qcov, q0, q1, q2) + _variance(cov[e], e0, e1, e2) + floor
                df2 = (fq - fe) * (fq - fe)
                w = sw[m] / var
                sw_num += w * df2
                sw_den += w
                z_num += sw[m] * df2 / var
                z_den += sw[m]
        out[e, OUT_DISTANCE] = math.sqrt(sw_num / sw_den) / S
        out[e, OUT_SIGMA] = math.sqrt(z_num / z_den)
        out[e, OUT_OVERLAP] = kept / grid
