"""Least-squares contact onset in a force series: the two-segment "hinge" change point.

Over the candidate onsets tau the kernel fits ``f = c [+ s H(t - tau)] + b ((t - tau)+)^n`` by
least squares and keeps the tau of least residual with ``b > 0`` (and ``s >= 0``).
"""
import numpy as np
import numba as nb

from ..jit import JIT


@nb.njit(**JIT)
def _hinge_sse(f, j, table, cumt, cumt2, suff, sf, sff, step):
    """Least-squares residual at onset ``j`` of ``c + b g(i - j)`` (``step`` False) or
    ``c + s H(i >= j) + b g(i - j)`` (``step`` True); inf unless ``b > 0`` (and ``s >= 0``)."""
    L = f.shape[0]
    cnt = L - j
    sg = cumt[cnt]
    sgg = cumt2[cnt]
    sh = float(cnt)
    sfh = suff[j]
    sfg = 0.0
    for i in range(j, L):
        sfg += f[i] * table[i - j]
    # 3-parameter normal equations [[L, sh, sg], [sh, sh, sg], [sg, sg, sgg]]
    a11 = float(L)
    a12 = sh
    a13 = sg
    a22 = sh
    a23 = sg
    a33 = sgg
    det = (a11 * (a22 * a33 - a23 * a23) - a12 * (a12 * a33 - a23 * a13)
           + a13 * (a12 * a23 - a22 * a13))
    if not step:
        det2 = a11 * a33 - a13 * a13
        if det2 > 0.0:
            c = (a33 * sf - a13 * sfg) / det2
            b = (a11 * sfg - a13 * sf) / det2
            if b > 0.0:
                return sff - c * sf - b * sfg
        return np.inf
    if det > 1e-12 * a11 * a22 * a33:
        c = (sf * (a22 * a33 - a23 * a23) - a12 * (sfh * a33 - a23 * sfg)
             + a13 * (sfh * a23 - a22 * sfg)) / det
        st = (a11 * (sfh * a33 - a23 * sfg) - sf * (a12 * a33 - a23 * a13)
              + a13 * (a12 * sfg - sfh * a13)) / det
        b = (a11 * (a22 * sfg - sfh * a23) - a12 * (a12 * sfg - sfh * a13)
             + sf * (a12 * a23 - a22 * a13)) / det
        if b > 0.0 and st >= 0.0:
            return sff - c * sf - st * sfh - b * sfg
    return np.inf


@nb.njit(**JIT)
def _hinge_search(f, lo, hi, n, step, out2):
    L = f.shape[0]
    table = np.empty(L)
    cumt = np.zeros(L + 1)
    cumt2 = np.zeros(L + 1)
    for m in range(L):
        g = m / L
        if n != 1.0:
            g = g ** n
        table[m] = g
        cumt[m + 1] = cumt[m] + g
        cumt2[m + 1] = cumt2[m] + g * g
    suff = np.zeros(L + 1)
    for i in range(L - 1, -1, -1):
        suff[i] = suff[i + 1] + f[i]
    sf = suff[0]
    sff = 0.0
    for i in range(L):
        sff += f[i] * f[i]
    stride = max(1, (hi - lo) // 200)
    best = np.inf
    bj = -1
    for j in range(lo, hi + 1, stride):
        e = _hinge_sse(f, j, table, cumt, cumt2, suff, sf, sff, step)
        if e < best:
            best = e
            bj = j
    if bj >= 0 and stride > 1:
        a = max(lo, bj - stride)
        b = min(hi, bj + stride)
        for j in range(a, b + 1):
            e = _hinge_sse(f, j, table, cumt, cumt2, suff, sf, sff, step)
            if e < best:
                best = e
                bj = j
    out2[0] = best
    out2[1] = bj


@nb.njit(**JIT)
def _search_exponents(f, lo, hi, n, step, res):
    """Best (residual, onset) over the exponent ``n`` (> 0) or, for ``n <= 0``, over
    n in {1, 1.1, ..., 2}."""
    best = np.inf
    bj = -1
    nq = 1 if n > 0.0 else 11
    for q in range(nq):
        nn = n if n > 0.0 else 1.0 + 0.1 * q
        _hinge_search(f, lo, hi, nn, step, res)
        if res[0] < best:
            best = res[0]
            bj = int(res[1])
    return best, bj


@nb.njit(**JIT)
def hinge_change_point(f, lo, hi, n, step=False):
    """Least-squares contact onset in a force series (two-segment "hinge" change point).

    Fits ``f[i] = c + s H(i - tau) + b ((i - tau)+ / L)^n`` (constant before the onset tau;
    with ``step``, a step ``s >= 0`` for the KV damping force ``D v`` at impact; rising
    power-law ramp ``b > 0`` after it) for every candidate ``tau`` in ``[lo, hi]`` (coarse
    grid of about 200 candidates, then full resolution around the best) and returns the tau of
    least residual, or -1 if no candidate gives a rising force.  With ``step`` the best step
    model replaces the best ramp-only model only when it lowers the residual by more than 25
    residual variances.  ``n > 0`` fixes the exponent; ``n <= 0`` also searches n in
    {1, 1.1, ..., 2} (KV ramp ... HC-like curvature).
    """
    L = f.shape[0]
    if L < 4 or hi < lo or lo < 0:
        return -1
    if hi > L - 2:
        hi = L - 2
    res = np.empty(2)
    best, bj = np.inf, -1
    with_step = False  # a runtime bool (constant arguments would compile once per value)
    for _ in range(2 if step else 1):
        b, j = _search_exponents(f, lo, hi, n, with_step, res)
        if not with_step:
            best, bj = b, j
            if not best < np.inf:
                break
        elif j >= 0 and best - b > 25.0 * best / L:
            # the step model wins only by a clear margin: 25 residual variances (5 sigma)
            bj = j
        with_step = True
    return bj


#: Exponents of the rise shapes tried by :func:`rise_shape_residuals`: 1, 1.25, ..., 2.5.
RISE_EXPONENTS = 7


@nb.njit(**JIT)
def rise_shape_residuals(tt, ff, taus, post, ramp, both, step):
    """Squared residuals of three shapes of a rising force, for every onset ``taus[i]`` and
    exponent ``m = 1 + 0.25 jm`` (``jm < RISE_EXPONENTS``), into ``ramp``, ``both`` and
    ``step`` (each ``(taus.size, RISE_EXPONENTS)``):

    * ``ramp``: ``ff = b ((tt - tau)+)^m`` (b > 0) on the samples ``tt[post:]`` (the rise);
    * ``both``: ``ff = c + b ((tt - tau)+)^m`` (b > 0) on all samples;
    * ``step``: ``ff = c + s H(tt - tau) + b ((tt - tau)+)^m`` (s >= 0, b > 0) on all samples.

    inf where a constraint fails or the regressors are collinear.  ``tt`` is increasing (s),
    ``ff`` the force above its baseline (N).  Each onset takes one pass over the samples after
    it: the powers come from ``d`` and ``d^(1/4) = sqrt(sqrt(d))`` by repeated products, and
    the residuals from the sums of the normal equations (the step model's 3 x 3 system scaled
    to a unit diagonal, solved by Cramer's rule).
    """
    N = tt.shape[0]
    M = RISE_EXPONENTS
    n = float(N)
    sf = 0.0
    f2 = 0.0
    fp2 = 0.0
    for k in range(N):
        sf += ff[k]
        f2 += ff[k] * ff[k]
        if k >= post:
            fp2 += ff[k] * ff[k]
    gg = np.empty(M)
    gf = np.empty(M)
    sg = np.empty(M)
    ggp = np.empty(M)
    gfp = np.empty(M)
    k0 = 0
    for i in range(taus.shape[0]):
        tau = taus[i]
        while k0 < N and tt[k0] < tau:  # taus increase: the first sample at or after tau
            k0 += 1
        gg[:] = 0.0
        gf[:] = 0.0
        sg[:] = 0.0
        ggp[:] = 0.0
        gfp[:] = 0.0
        hh = 0.0
        hf = 0.0
        for k in range(k0, N):
            d = tt[k] - tau
            q = np.sqrt(np.sqrt(d))
            fk = ff[k]
            hh += 1.0
            hf += fk
            g = d
            if k >= post:
                for jm in range(M):
                    g2 = g * g
                    gf_ = g * fk
                    gg[jm] += g2
                    gf[jm] += gf_
                    sg[jm] += g
                    ggp[jm] += g2
                    gfp[jm] += gf_
                    g *= q
            else:
                for jm in range(M):
                    gg[jm] += g * g
                    gf[jm] += g * fk
                    sg[jm] += g
                    g *= q
        for jm in range(M):
            # ramp on the rise, through the origin
            r = np.inf
            if ggp[jm] > 0.0:
                b = gfp[jm] / ggp[jm]
                if b > 0.0:
                    r = max(fp2 - b * gfp[jm], 0.0)
            ramp[i, jm] = r
            # offset + ramp
            r = np.inf
            det = n * gg[jm] - sg[jm] * sg[jm]
            if det > 1e-10 * n * gg[jm]:
                c = (gg[jm] * sf - sg[jm] * gf[jm]) / det
                b = (n * gf[jm] - sg[jm] * sf) / det
                if b > 0.0:
                    r = max(f2 - c * sf - b * gf[jm], 0.0)
            both[i, jm] = r
            # offset + step + ramp: [c, s, b] on [1, H, g]; H g = g (g > 0 only where H = 1)
            r = np.inf
            if hh > 0.0 and gg[jm] > 0.0:
                d1 = np.sqrt(n)
                d2 = np.sqrt(hh)
                d3 = np.sqrt(gg[jm])
                a12 = hh / (d1 * d2)
                a13 = sg[jm] / (d1 * d3)
                a23 = sg[jm] / (d2 * d3)
                # unit diagonal: det = 1 - a12^2 - a13^2 - a23^2 + 2 a12 a13 a23
                dt = 1.0 - a12 * a12 - a13 * a13 - a23 * a23 + 2.0 * a12 * a13 * a23
                if dt > 1e-10:
                    y1 = sf / d1
                    y2 = hf / d2
                    y3 = gf[jm] / d3
                    # adjugate of [[1, a12, a13], [a12, 1, a23], [a13, a23, 1]]
                    c11 = 1.0 - a23 * a23
                    c12 = a13 * a23 - a12
                    c13 = a12 * a23 - a13
                    c22 = 1.0 - a13 * a13
                    c23 = a12 * a13 - a23
                    c33 = 1.0 - a12 * a12
                    z1 = (c11 * y1 + c12 * y2 + c13 * y3) / dt
                    z2 = (c12 * y1 + c22 * y2 + c23 * y3) / dt
                    z3 = (c13 * y1 + c23 * y2 + c33 * y3) / dt
                    s = z2 / d2
                    b = z3 / d3
                    if s >= 0.0 and b > 0.0:
                        r = max(f2 - (z1 / d1) * sf - s * hf - b * gf[jm], 0.0)
            step[i, jm] = r
