r"""Force-space distance between one identified environment and many stored ones (numba).

For a query model q and a stored model e (KV 3.5 or HC 3.8, parameters θ = (k, λ, n) with
covariances Σ), on the query's penetration range [δ0, δ1] cut into G cells of width h::

    δ_j  = δ0 + (j + 1/2) h                 cell midpoints; φ_j = the fraction of cell j that
                                             lies in e's penetration range (0..1)
    <.>  = mean over v uniform on [a, b]     the velocity range the two share (the query's
                                             when they share none)
    ΔF   = F_q(δ_j, v) - F_e(δ_j, v)         linear in v, so <ΔF²> is exact in closed form
    σ²_j = <J_q Σ_q J_qᵀ> + <J_e Σ_e J_eᵀ>   mean predicted-force variance (J = ∂F/∂θ), exact
    w_j  = φ_j / (σ²_j + (ε S)²)
    d    = sqrt(Σ w_j <ΔF²>_j / Σ w_j) / S
    z    = sqrt(Σ φ_j <ΔF²>_j / (σ²_j + (ε S)²) / Σ φ_j)

S is the RMS of F_q over the query's own range.  ``d`` is the weighted RMS force difference
relative to the query's force scale; ``z`` is the same difference in units of the predicted
force's standard deviation.  When the penetration ranges do not overlap, every cell counts
(φ = 1) and the overlap is reported as 0.

Both models are linear in v at fixed δ: F = A + B v with (A, B) = (K δ, D) for KV and
(k δⁿ, λ δⁿ) for HC, and J = u + v w.  With m1 = <v> and m2 = <v²>::

    <(A + B v)²> = A² + 2 A B m1 + B² m2,   <J Σ Jᵀ> = uΣuᵀ + 2 m1 uΣwᵀ + m2 wΣwᵀ
"""
import math

import numpy as np
from numba import njit

#: Query/entry row: model code (codes.MODELS: 0 KV, 1 HC), k, λ, n, δ0, δ1 [m], v0, v1 [m/s].
MATCH_NAMES = ("model", "k", "l", "n", "d0", "d1", "v0", "v1")
# --- generated: slots MATCH_NAMES MT_ N_MATCH ---
MT_MODEL = 0
MT_K = 1
MT_L = 2
MT_N = 3
MT_D0 = 4
MT_D1 = 5
MT_V0 = 6
MT_V1 = 7
N_MATCH = 8
# --- end generated ---
#: Output columns: distance d, separation z, overlap.
OUT_NAMES = ("distance", "sigma", "overlap")
# --- generated: slots OUT_NAMES MO_ N_MATCH_OUT ---
MO_DISTANCE = 0
MO_SIGMA = 1
MO_OVERLAP = 2
N_MATCH_OUT = 3
# --- end generated ---


@njit(cache=True, fastmath=True, inline="always")
def _mean_variance(c, u0, u2, w1, w2, m1, m2):
    """<J Σ Jᵀ> over v for J = (u0, 0, u2) + v (0, w1, w2); Σ packed (s00 s01 s02 s11 s12 s22)."""
    uu = c[0] * u0 * u0 + 2.0 * c[2] * u0 * u2 + c[5] * u2 * u2
    uw = c[1] * u0 * w1 + c[2] * u0 * w2 + c[4] * u2 * w1 + c[5] * u2 * w2
    ww = c[3] * w1 * w1 + 2.0 * c[4] * w1 * w2 + c[5] * w2 * w2
    return uu + 2.0 * m1 * uw + m2 * ww


@njit(cache=True, fastmath=True)
def match_distances(q, qcov, models, cov, grid, eps, out):
    """Distances of the query ``q`` to every row of ``models``.

    Parameters
    ----------
    q : float64[N_MATCH]
        The query (``MT_*`` slots).
    qcov : float64[6]
        Its packed covariance (s00, s01, s02, s11, s12, s22) over (k, λ, n).
    models : float64[E, N_MATCH]
    cov : float64[E, 6]
    grid : int
        Penetration cells G.
    eps : float
        Relative force floor ε of the weights.
    out : float64[E, N_MATCH_OUT]
        Distance d (-), separation z (standard deviations of the predicted force), overlap
        (the fraction of the query's penetration range that e covers).
    """
    E = models.shape[0]
    mq, kq, lq, nq = int(q[MT_MODEL]), q[MT_K], q[MT_L], q[MT_N]
    d0, d1, qv0, qv1 = q[MT_D0], q[MT_D1], q[MT_V0], q[MT_V1]
    h = (d1 - d0) / grid
    # per cell: the query's terms (independent of the entry)
    dj = np.empty(grid)
    lj = np.empty(grid)
    qa = np.empty(grid)
    qb = np.empty(grid)
    qvu = np.empty(grid)
    qvw = np.empty(grid)
    qvv = np.empty(grid)
    phi_j = np.empty(grid)
    m1 = 0.5 * (qv0 + qv1)
    m2 = (qv0 * qv0 + qv0 * qv1 + qv1 * qv1) / 3.0
    acc = 0.0
    for j in range(grid):
        d = d0 + (j + 0.5) * h
        lnd = math.log(d) if d > 0.0 else -745.0
        if mq == 1:  # HC: u = (δⁿ, 0, k δⁿ ln δ), w = (0, δⁿ, λ δⁿ ln δ)
            xq = math.exp(nq * lnd)
            A, B, u0, u2, w1, w2 = kq * xq, lq * xq, xq, kq * xq * lnd, xq, lq * xq * lnd
        else:  # KV: u = (δ, 0, 0), w = (0, 1, 0)
            A, B, u0, u2, w1, w2 = kq * d, lq, d, 0.0, 1.0, 0.0
        dj[j], lj[j], qa[j], qb[j] = d, lnd, A, B
        # the three quadratic forms of the query's variance, combined per entry's (m1, m2)
        qvu[j] = _mean_variance(qcov, u0, u2, w1, w2, 0.0, 0.0)
        qvw[j] = 0.5 * (_mean_variance(qcov, u0, u2, w1, w2, 1.0, 0.0) - qvu[j])
        qvv[j] = _mean_variance(qcov, u0, u2, w1, w2, 0.0, 1.0) - qvu[j]
        acc += A * A + 2.0 * A * B * m1 + B * B * m2
    S = math.sqrt(acc / grid)
    if not S > 0.0:
        S = 1.0
    floor = (eps * S) ** 2
    for e in range(E):
        me = int(models[e, MT_MODEL])
        ke, le, ne = models[e, MT_K], models[e, MT_L], models[e, MT_N]
        ed0, ed1 = models[e, MT_D0], models[e, MT_D1]
        c = cov[e]
        a = max(qv0, models[e, MT_V0])
        b = min(qv1, models[e, MT_V1])
        if a > b:
            a, b = qv0, qv1
        e1 = 0.5 * (a + b)
        e2 = (a * a + a * b + b * b) / 3.0
        # overlap φ of each cell [d - h/2, d + h/2] with [ed0, ed1]
        covered = 0.0
        for j in range(grid):
            phi_j[j] = max(min(dj[j] + 0.5 * h, ed1) - max(dj[j] - 0.5 * h, ed0), 0.0) / h
            covered += phi_j[j]
        if covered <= 0.0:
            for j in range(grid):
                phi_j[j] = 1.0
        num = 0.0
        den = 0.0
        znum = 0.0
        zden = 0.0
        vq = e1 * 2.0
        hc = me == 1
        for j in range(grid):
            # F = A + B v and J = (u0, 0, u2) + v (0, w1, w2) of the entry at δ_j
            if hc:  # Hunt-Crossley (3.8): one exp per cell
                x = math.exp(ne * lj[j])
                A, B, u0, u2, w1, w2 = ke * x, le * x, x, ke * x * lj[j], x, le * x * lj[j]
            else:  # Kelvin-Voigt (3.5)
                A, B, u0, u2, w1, w2 = ke * dj[j], le, dj[j], 0.0, 1.0, 0.0
            dA = qa[j] - A
            dB = qb[j] - B
            var = (qvu[j] + vq * qvw[j] + e2 * qvv[j] + floor
                   + _mean_variance(c, u0, u2, w1, w2, e1, e2))
            df2 = dA * dA + vq * dA * dB + dB * dB * e2
            w = phi_j[j] / var
            num += w * df2
            den += w
            znum += phi_j[j] * df2 / var
            zden += phi_j[j]
        out[e, MO_DISTANCE] = math.sqrt(num / den) / S
        out[e, MO_SIGMA] = math.sqrt(znum / zden)
        out[e, MO_OVERLAP] = covered / grid
