"""numba kernels of the online estimators (thesis chapter 4, eqs 4.18-4.34, and beyond).

Everything here works on raw float64 arrays in SI units.  An estimator is fully described by

* ``state`` -- float64 vector of length :data:`STATE_SIZE` (layout ``S_*`` below), mutated in place;
* ``prm``   -- float64 vector of length :data:`PARAM_SIZE` (layout ``M_*`` below), read only;
* ``buf``   -- float64 ``(window, 4)`` ring buffer of the sliding-window method (``(1, 4)`` otherwise).

There are exactly two entry points, both ``@njit(cache=True, fastmath=False)``:

* :func:`update_one` -- one sample (what ``Estimator.update`` calls);
* :func:`update_block` -- a block of samples, writing theta after each sample and, optionally,
  the per-sample trace (what ``update_many`` and ``trace`` call).

Both run the same per-sample function :func:`_step`, so a block gives bit-for-bit the result of
the same samples fed one by one.  No exceptions are used for control flow: a failed gate or a
non-finite candidate update is rejected: theta is restored, P restarts from P0 and the
rejection is counted in ``state[S_NREJ]``.
"""
from __future__ import annotations

import math

from numba import njit

# --------------------------------------------------------------------------------------------
# method and option codes
KV, DS, LOG, KALMAN, NLMS, SW, GN = 0, 1, 2, 3, 4, 5, 6
MODEL_KV, MODEL_LOG, MODEL_HCN = 0, 1, 2  # regression of the generic linear methods
FF_CONSTANT, FF_EXPONENTIAL, FF_ERROR = 0, 1, 2
OBS_OFF, OBS_EULER_DELAYED, OBS_EULER, OBS_EXACT = 0, 1, 2, 3
AW_NONE, AW_TRACE, AW_DIRECTIONAL = 0, 1, 2
STAGE_BASIC, STAGE_STANDARD, STAGE_FIXED = 0, 1, 2

# --------------------------------------------------------------------------------------------
# state layout
S_TH = 0        # theta[0:3] (internal parameter vector)
S_P = 3         # P[3x3] row-major (double stage: stage-1 block + P[2,2] = stage-2 r)
S_BETA = 12     # forgetting factor to be used by the next update
S_T = 13        # time since the first update (s)
S_STARTED = 14  # 1 after the first update
S_FHAT = 15     # last predicted force (N)
S_ERR = 16      # last force error f - f_hat (N)
S_S2 = 17       # running a-priori residual variance (regression units)
S_NUPD = 18     # number of updates
S_GAP = 19      # consecutive samples without an update
S_FY = 20       # observer-matched filter outputs, 4 channels (20..23)
S_FU = 24       # previous filter inputs, 4 channels (24..27)
S_FCOLD = 28    # 1 = log-regressor filter must be re-initialised at the next valid sample
S_FSCALE = 29   # slow force scale of the weighted Gauss-Newton method (N)
S_NREJ = 30     # number of rejected (non-finite) candidate updates
S_SWPOS = 31    # sliding window: next write position
S_SWCNT = 32    # sliding window: rows held
S_SWSINCE = 33  # sliding window: rows added since the last exact recomputation
S_SWG = 34      # sliding window: Gram matrix [3x3] (34..42)
S_SWB = 43      # sliding window: sum of psi*y (43..45)
S_S2N = 46      # double stage: running stage-2 residual variance (log units)
S_MON = 47      # 1 while a trace is recorded (monitors and trace row are only computed then)
S_BACK = 48     # scratch: backup for the non-finite guard (48..54)
S_SCR = 66      # scratch of the sliding-window solve (66..89)
STATE_SIZE = 90

# parameter layout
M_METHOD = 0
M_MODEL = 1
M_FF = 2
M_BETA0 = 3
M_A1, M_A2, M_A3 = 4, 5, 6
M_EXPA, M_EXPMU = 7, 8
M_T = 9
M_MINPEN, M_MINF = 10, 11
M_OBS, M_OBSA = 12, 13
M_AW, M_MAXTR = 14, 15
M_STAGE1, M_STAGE2 = 16, 17
M_NMIN, M_NMAX = 18, 19
M_MU, M_EPS = 20, 21
M_RNOISE = 22
M_Q = 23        # 23..25 process noise per parameter
M_WIN = 26
M_RESET, M_RESETGAP = 27, 28
M_WEIGHT = 29
M_TH0 = 30      # 30..32 initial theta
M_P0 = 33       # 33..35 initial covariance diagonal
M_P = 36        # number of parameters
M_NFIX = 37     # exponent of the fixed-exponent HC regression
M_STEPK, M_STEPN = 38, 39  # Gauss-Newton trust region: max |d ln k|, |d n| per sample
M_CMAX = 40     # log parameterisations: |lambda / k| <= CMAX (s)
PARAM_SIZE = 44

# trace columns
T_K, T_LAM, T_N, T_FHAT, T_ERR, T_BETA, T_UPD, T_C428, T_C429, T_C433, T_C434 = range(11)
TRACE_COLS = 11

# _nrt=False: the kernels never allocate, and without the reference-counting runtime the calls
# between these small functions cost nothing (with it, ~100 ns/sample of atomic increfs).
_JIT = dict(cache=True, fastmath=False, _nrt=False)


@njit(inline="always", **_JIT)
def listing_stage1(variant, ek, elambda, r11, r12, r22, mu1, mu2, eF_err, beta):
    """Stage 1 of the double-stage estimator (4.24, 4.27), in the listing's exact order of
    operations: "appendix-basic" (KL_EST 0), "standard" (1) or "fixed" (2, no update).

    Shared by the library estimator and the closed-loop kernel (which must stay bit-exact to
    Appendix A).  Returns ``(k, lambda, r11, r12, r22)``; P = [[r11, r12], [r12, r22]].
    """
    if variant == STAGE_BASIC:
        beta_sum = beta + mu1 * (r11 * mu1 + r12 * mu2) + mu2 * (r12 * mu1 + r22 * mu2)
        r11 = r11 / beta_sum
        r12 = r12 / beta_sum
        r22 = r22 / beta_sum
        q1 = r11 * mu1 + r12 * mu2
        q2 = r12 * mu1 + r22 * mu2
        theta1 = ek + q1 * eF_err
        theta2 = elambda + q2 * eF_err
        return theta1, theta2, r11, r12, r22
    if variant == STAGE_STANDARD:
        q1t = r11 * mu1 + r12 * mu2
        q2t = r12 * mu1 + r22 * mu2
        beta_sum = beta + mu1 * q1t + mu2 * q2t
        q1 = q1t / beta_sum
        q2 = q2t / beta_sum
        theta1 = ek + q1 * eF_err
        theta2 = elambda + q2 * eF_err
        r11t = r11 - r11 * q1 * mu1 - r12 * q1 * mu2
        r12t = r12 - r12 * q1 * mu1 - r22 * q1 * mu2
        r22t = r22 - r12 * q2 * mu1 - r22 * q2 * mu2
        return theta1, theta2, r11t / beta, r12t / beta, r22t / beta
    return ek, elambda, r11, r12, r22

_JITI = dict(_JIT, inline="always")  # small per-sample helpers: inlined at the numba-IR level

_PI = 3.14159265358979323846  # the listing's PI
_TINY = 1e-300
_LNK_MIN, _LNK_MAX = -30.0, 60.0


@njit(**_JIT)
def init_state(prm, state, buf):
    """Reset ``state`` (and ``buf``) to the start described by ``prm``."""
    state[:] = 0.0
    buf[:, :] = 0.0
    for i in range(3):
        state[S_TH + i] = prm[M_TH0 + i]
        state[S_P + 4 * i] = prm[M_P0 + i]
    state[S_BETA] = prm[M_BETA0]
    state[S_FCOLD] = 1.0
    state[S_GAP] = 1e300  # "long gap" before the very first contact


@njit(**_JIT)
def reset_covariance(prm, state):
    """Restore P to its initial diagonal (theta is kept)."""
    for i in range(9):
        state[S_P + i] = 0.0
    for i in range(3):
        state[S_P + 4 * i] = prm[M_P0 + i]


@njit(**_JITI)
def _lowpass(state, prm, ch, u):
    """One step of the observer-matched discrete low-pass on channel ``ch``; returns its output.

    euler-delayed: y_k = y_{k-1} + (u_{k-1} - y_{k-1}) G T   (the listing's RFOB)
    euler:         y_k = y_{k-1} + (u_k     - y_{k-1}) G T
    exact (ZOH):   y_k = y_{k-1} + (u_{k-1} - y_{k-1}) (1 - exp(-G T))
    """
    mode = prm[M_OBS]
    y = state[S_FY + ch]
    if mode == OBS_EULER:
        y = y + (u - y) * prm[M_OBSA]
    else:
        y = y + (state[S_FU + ch] - y) * prm[M_OBSA]
    state[S_FY + ch] = y
    state[S_FU + ch] = u
    return y


@njit(**_JITI)
def _forgetting_now(state, prm):
    """Forgetting factor for the update of this sample (constant, 4.22, or 4.23 from last error)."""
    law = prm[M_FF]
    if law == FF_EXPONENTIAL:
        b = 1.0 - prm[M_EXPA] * math.exp(-prm[M_EXPMU] * state[S_T])
        state[S_BETA] = b
        return b
    if law == FF_ERROR:
        return state[S_BETA]
    return prm[M_BETA0]


@njit(**_JITI)
def _forgetting_after(state, prm, ferr):
    """Error-dependent law (4.23): beta for the *next* sample from this sample's force error."""
    if prm[M_FF] == FF_ERROR:
        state[S_BETA] = 1.0 - prm[M_A1] * (0.5 + (math.atan(prm[M_A2] * (abs(ferr) - prm[M_A3]))) / _PI)


@njit(**_JITI)
def _bound_trace(state, prm):
    if prm[M_AW] != AW_NONE:  # backstop (Kalman Q, round-off): scale back onto the bound
        P = S_P
        tr = state[P] + state[P + 4] + state[P + 8]
        if tr > prm[M_MAXTR]:
            sc = prm[M_MAXTR] / tr
            for i in range(9):
                state[P + i] *= sc


@njit(**_JITI)
def _symmetrise_bound(state, prm):
    P = S_P
    for i in range(3):
        for j in range(i + 1, 3):
            m = 0.5 * (state[P + 3 * i + j] + state[P + 3 * j + i])
            state[P + 3 * i + j] = m
            state[P + 3 * j + i] = m
    if prm[M_AW] != AW_NONE:  # backstop (Kalman Q, round-off): scale back onto the bound
        tr = state[P] + state[P + 4] + state[P + 8]
        if tr > prm[M_MAXTR]:
            sc = prm[M_MAXTR] / tr
            for i in range(9):
                state[P + i] *= sc


@njit(**_JITI)
def _rls(state, prm, p0, p1, p2, e, beta):
    """RLS with forgetting (4.24) in the symmetric form P <- (P - a a^T / den) / beta.

    a = P psi, den = beta + psi^T a, L = a / den, theta += L e.  With anti-windup
    "directional" only the excited direction is forgotten:
    P <- P - eps a a^T / (beta + r), eps = 1 - (1 - beta) / r, r = psi^T P psi.
    """
    P = S_P
    if prm[M_AW] != AW_NONE and state[P] + state[P + 4] + state[P + 8] >= prm[M_MAXTR]:
        beta = 1.0  # bounded trace: no forgetting while trace(P) is at its bound
    a0 = state[P] * p0 + state[P + 1] * p1 + state[P + 2] * p2
    a1 = state[P + 3] * p0 + state[P + 4] * p1 + state[P + 5] * p2
    a2 = state[P + 6] * p0 + state[P + 7] * p1 + state[P + 8] * p2
    r = p0 * a0 + p1 * a1 + p2 * a2
    den = beta + r
    g = e / den
    state[S_TH] += a0 * g
    state[S_TH + 1] += a1 * g
    state[S_TH + 2] += a2 * g
    if prm[M_AW] == AW_DIRECTIONAL:
        if r > 0.0:
            c = (1.0 - (1.0 - beta) / r) / den
            state[P] -= c * a0 * a0
            state[P + 1] -= c * a0 * a1
            state[P + 2] -= c * a0 * a2
            state[P + 4] -= c * a1 * a1
            state[P + 5] -= c * a1 * a2
            state[P + 8] -= c * a2 * a2
            state[P + 3] = state[P + 1]
            state[P + 6] = state[P + 2]
            state[P + 7] = state[P + 5]
    else:
        ib = 1.0 / beta
        ig = 1.0 / den
        state[P] = (state[P] - a0 * a0 * ig) * ib
        state[P + 1] = (state[P + 1] - a0 * a1 * ig) * ib
        state[P + 2] = (state[P + 2] - a0 * a2 * ig) * ib
        state[P + 4] = (state[P + 4] - a1 * a1 * ig) * ib
        state[P + 5] = (state[P + 5] - a1 * a2 * ig) * ib
        state[P + 8] = (state[P + 8] - a2 * a2 * ig) * ib
        state[P + 3] = state[P + 1]
        state[P + 6] = state[P + 2]
        state[P + 7] = state[P + 5]
    # P is symmetric by construction (upper triangle mirrored); bound its trace if asked
    _bound_trace(state, prm)


@njit(**_JITI)
def _kalman(state, prm, p0, p1, p2, e):
    """Kalman filter for random-walk parameters: theta_k = theta_{k-1} + w, y = psi^T theta + v."""
    P = S_P
    a0 = state[P] * p0 + state[P + 1] * p1 + state[P + 2] * p2
    a1 = state[P + 3] * p0 + state[P + 4] * p1 + state[P + 5] * p2
    a2 = state[P + 6] * p0 + state[P + 7] * p1 + state[P + 8] * p2
    den = prm[M_RNOISE] + p0 * a0 + p1 * a1 + p2 * a2
    g = e / den
    state[S_TH] += a0 * g
    state[S_TH + 1] += a1 * g
    state[S_TH + 2] += a2 * g
    state[P] = state[P] - a0 * a0 / den + prm[M_Q]
    state[P + 1] = state[P + 1] - a0 * a1 / den
    state[P + 2] = state[P + 2] - a0 * a2 / den
    state[P + 4] = state[P + 4] - a1 * a1 / den + prm[M_Q + 1]
    state[P + 5] = state[P + 5] - a1 * a2 / den
    state[P + 8] = state[P + 8] - a2 * a2 / den + prm[M_Q + 2]
    state[P + 3] = state[P + 1]
    state[P + 6] = state[P + 2]
    state[P + 7] = state[P + 5]
    _symmetrise_bound(state, prm)


@njit(**_JIT)
def _chol_solve(state, p):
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


@njit(**_JIT)
def _accumulate(state, a0, a1, a2, y, sign):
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


@njit(**_JIT)
def _sliding(state, prm, buf, p0, p1, p2, y):
    """Exact least squares on the last ``window`` updates (rank-1 add + downdate, recomputed
    from the ring buffer every ``window`` rows to stop round-off drift)."""
    n = int(prm[M_WIN])
    p = int(prm[M_P])
    pos = int(state[S_SWPOS])
    cnt = int(state[S_SWCNT])
    G = S_SWG
    if cnt == n:  # downdate the oldest row
        _accumulate(state, buf[pos, 0], buf[pos, 1], buf[pos, 2], buf[pos, 3], -1.0)
    else:
        cnt += 1
    buf[pos, 0] = p0
    buf[pos, 1] = p1
    buf[pos, 2] = p2
    buf[pos, 3] = y
    _accumulate(state, p0, p1, p2, y, 1.0)
    pos = (pos + 1) % n
    since = state[S_SWSINCE] + 1.0
    if since >= n:  # exact recomputation
        for i in range(12):
            state[G + i] = 0.0
        for r in range(cnt):
            _accumulate(state, buf[r, 0], buf[r, 1], buf[r, 2], buf[r, 3], 1.0)
        since = 0.0
    state[G + 3] = state[G + 1]
    state[G + 6] = state[G + 2]
    state[G + 7] = state[G + 5]
    state[S_SWPOS] = pos
    state[S_SWCNT] = cnt
    state[S_SWSINCE] = since
    _chol_solve(state, p)


@njit(**_JITI)
def _clamp_theta(state, prm, method, model):
    """Keep exponent in [n_min, n_max] and ln k finite (log parameterisation)."""
    if method == GN or model == MODEL_LOG:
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


@njit(**_JIT)
def physical(state, prm):
    """(stiffness, damping, exponent) from the internal theta."""
    method = int(prm[M_METHOD])
    th0, th1, th2 = state[S_TH], state[S_TH + 1], state[S_TH + 2]
    if method == DS:
        return th0, th1, th2
    if method == GN:
        k = math.exp(th0)
        return k, k * th1, th2
    model = int(prm[M_MODEL])
    if model == MODEL_LOG:
        k = math.exp(th0)
        return k, k * th1, th2
    if model == MODEL_HCN:
        return th0, th1, prm[M_NFIX]
    return th0, th1, 1.0


@njit(**_JITI)
def _residual_var(state, e):
    n = state[S_NUPD] + 1.0
    state[S_NUPD] = n
    w = 1.0 / n if n < 1e4 else 1e-4
    state[S_S2] += (e * e - state[S_S2]) * w


@njit(**_JITI)
def _hc_moments(state, prm, x, v, n):
    """Observer-matched moments of the HC model for exponent n (state scratch S_SCR..+12).

    Returns (A0, A1, B0, B1) with A_j = LP(x^n ln^j x), B_j = LP(x^n v ln^j x).
    """
    # Filtered moments A_j = LP(x^n ln^j x), B_j = LP(x^n v ln^j x), j = 0, 1, and the
    # previous inputs.  They were built with the exponent n_f of the last sample; shift them
    # to the current n: the stored inputs exactly (factor x_{k-1}^d), the filter states by
    # exp(d L) with L = A1/A0 the filter-weighted mean of ln x (exact while ln x varies
    # little over the filter memory), so that a changing n leaves no stale states behind.
    b = S_SCR
    d = n - state[b + 12]
    if d != 0.0:
        if state[b] > 0.0:
            sf = math.exp(d * (state[b + 1] / state[b]))
            for q in range(4):
                state[b + q] *= sf
        if state[b + 4] > 0.0:
            su = math.exp(d * (state[b + 5] / state[b + 4]))
            for q in range(4, 8):
                state[b + q] *= su
        state[b + 12] = n
    if x > 0.0:
        lx = math.log(x)
        a0 = x ** n
    else:
        lx = 0.0
        a0 = 0.0
    a1 = a0 * lx
    mode = prm[M_OBS]
    ga = prm[M_OBSA]
    for j in range(4):  # channels: A0, A1, B0, B1
        uj = a0 if j == 0 else (a1 if j == 1 else (a0 * v if j == 2 else a1 * v))
        if mode == OBS_EULER:
            state[b + j] += (uj - state[b + j]) * ga
        else:
            state[b + j] += (state[b + 4 + j] - state[b + j]) * ga
        state[b + 4 + j] = uj
    return state[b], state[b + 1], state[b + 2], state[b + 3]


@njit(**_JIT)
def _step_ds(state, prm, x, v, f, gate, row):
    """Double-stage HC estimator (4.27), operation for operation as Appendix A (KL_EST/N_EST)."""
    P = S_P
    obs = prm[M_OBS] != OBS_OFF
    ek = state[S_TH]
    elambda = state[S_TH + 1]
    en = state[S_TH + 2]
    F1 = 0.0
    F2 = 0.0
    F3 = 0.0
    if obs:  # regressor filters run on every sample
        A0, A1, B0, B1 = _hc_moments(state, prm, x, v, en)
        F1 = A0
        F2 = B0
        F3 = ek * A1 + elambda * B1
    if not gate:
        return False
    beta = _forgetting_now(state, prm)
    if obs:
        mu1 = F1
        mu2 = F2
    else:
        mu1 = x ** en
        mu2 = mu1 * v
    eF = mu1 * ek + mu2 * elambda
    eF_err = f - eF
    r11 = state[P]
    r12 = state[P + 1]
    r22 = state[P + 4]
    if prm[M_AW] != AW_NONE and r11 + r22 + state[P + 8] >= prm[M_MAXTR]:
        beta = 1.0  # bounded trace (anti-windup on): no forgetting while at the bound
    ek, elambda, r11, r12, r22 = listing_stage1(int(prm[M_STAGE1]), ek, elambda, r11, r12, r22,
                                                mu1, mu2, eF_err, beta)
    st2 = prm[M_STAGE2]
    r = state[P + 8]
    err2 = 0.0
    phi = 0.0
    mu = 0.0
    ok = False
    if st2 != STAGE_FIXED:
        if obs:
            fo = ek * F1 + elambda * F2
            ok = fo > 0.0 and F3 != 0.0
            if ok:
                err2 = math.log(f / fo)
                mu = F3 / fo
        else:
            den = ek + elambda * v
            ok = den > 0.0
            if ok:
                phi = math.log(f / den)
                mu = math.log(x)
                err2 = phi - mu * en
        if ok:
            if st2 == STAGE_BASIC:
                r = r / (beta + mu * r * mu)
                q = r * mu
                if obs:
                    theta = en + q * err2
                else:
                    theta = en + q * (phi - mu * en)
            else:
                q = r * mu / (beta + mu * r * mu)
                theta = en + q * err2
                r = (r - r * q * mu) / beta
            if theta < prm[M_NMIN]:
                theta = prm[M_NMIN]
            if theta > prm[M_NMAX]:
                theta = prm[M_NMAX]
            en = theta
    # commit (the NaN guard in _step restores the previous state if anything is non-finite)
    dk = ek - state[S_TH]
    dl = elambda - state[S_TH + 1]
    state[S_TH] = ek
    state[S_TH + 1] = elambda
    state[S_TH + 2] = en
    state[P] = r11
    state[P + 1] = r12
    state[P + 3] = r12
    state[P + 4] = r22
    state[P + 8] = r
    if prm[M_AW] != AW_NONE:
        _symmetrise_bound(state, prm)
    _forgetting_after(state, prm, eF_err)
    state[S_FHAT] = eF
    state[S_ERR] = eF_err
    _residual_var(state, eF_err)
    if ok:
        nn = state[S_NUPD]
        state[S_S2N] += (err2 * err2 - state[S_S2N]) * (1.0 / nn if nn < 1e4 else 1e-4)
    if state[S_MON] == 0.0:
        return True
    # monitors: 4.28 proxy (stage-1 correction vs eps1/x^n), 4.29 via stage-2 error ~ dn*ln(x)
    xn = x ** en
    s1 = abs(eF_err / mu1) if mu1 != 0.0 else 0.0
    row[T_C428] = abs(dk + dl * v) / s1 if s1 > 0.0 else 0.0
    row[T_C429] = abs(err2)
    row[T_C433] = abs(elambda * v / ek) if ek != 0.0 else 0.0
    row[T_C434] = abs(eF_err) / abs(ek * xn) if ek * xn != 0.0 else 0.0
    return True


@njit(**_JIT)
def _step_gn(state, prm, x, v, f, gate, row):
    """Recursive Gauss-Newton (prediction-error) HC estimator on F = (k + lambda v) x^n.

    theta = [ln k, c = lambda/k, n];  F_hat = k (F1 + c F2) with F1 = LP(x^n), F2 = LP(x^n v)
    (LP = observer-matched low-pass, identity when off).  Residual e = ln f - ln F_hat of the
    exact model, Jacobian psi = [1, k F2 / F_hat, k F3 / F_hat], F3 = LP(x^n ln x) + c LP(x^n v ln x),
    optionally weighted by w = F_hat / F_scale (F_scale a slow mean of f; w = 1 while the
    relative error exceeds 5 %) so that near convergence the cost is the force
    squared error (maximum likelihood for additive force noise).
    """
    obs = prm[M_OBS] != OBS_OFF
    lnk = state[S_TH]
    c = state[S_TH + 1]
    n = state[S_TH + 2]
    k = math.exp(lnk)
    if obs:
        A0, A1, B0, B1 = _hc_moments(state, prm, x, v, n)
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
    beta = _forgetting_now(state, prm)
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
    _rls(state, prm, p0, p1, p2, ew, beta)
    # trust region: scale the step so that |d ln k| <= STEPK and |d n| <= STEPN (keeps direction)
    d0 = state[S_TH] - lnk
    d1 = state[S_TH + 1] - c
    d2 = state[S_TH + 2] - n
    sc = max(1.0, abs(d0) / prm[M_STEPK], abs(d2) / prm[M_STEPN])
    if sc > 1.0:
        state[S_TH] = lnk + d0 / sc
        state[S_TH + 1] = c + d1 / sc
        state[S_TH + 2] = n + d2 / sc
    _clamp_theta(state, prm, GN, 0)
    ferr = f - fh
    _forgetting_after(state, prm, ferr)
    state[S_FHAT] = fh
    state[S_ERR] = ferr
    _residual_var(state, ew)
    if state[S_MON] == 0.0:
        return True
    kn = math.exp(state[S_TH])
    row[T_C433] = abs(state[S_TH + 1] * v)
    xn = kn * x ** state[S_TH + 2]
    row[T_C434] = abs(ferr) / xn if xn > 0.0 else 0.0
    return True


@njit(**_JITI)
def _step_linear(state, prm, buf, x, v, f, gate, row, method):
    """KV (4.26), logarithmic HC (4.30-4.32), Kalman, NLMS and sliding window regressions."""
    model = int(prm[M_MODEL])
    obs = prm[M_OBS] != OBS_OFF
    if model == MODEL_LOG:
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
                    p1 = _lowpass(state, prm, 1, p1)
                    p2 = _lowpass(state, prm, 2, p2)
            y = math.log(f)
        else:
            state[S_FCOLD] = 1.0
            p1 = 0.0
            p2 = 0.0
            y = 0.0
    else:
        if x > 0.0:
            if model == MODEL_KV:
                p0 = x
            else:
                p0 = x ** prm[M_NFIX]
            p1 = p0 * v if model == MODEL_HCN else v
        else:
            p0 = 0.0
            p1 = 0.0
        p2 = 0.0
        if obs:
            p0 = _lowpass(state, prm, 0, p0)
            p1 = _lowpass(state, prm, 1, p1)
        y = f
    if not gate:
        return False
    th0 = state[S_TH]
    th1 = state[S_TH + 1]
    th2 = state[S_TH + 2]
    yh = th0 * p0 + th1 * p1 + th2 * p2
    e = y - yh
    if model == MODEL_LOG:
        # the force prediction is only needed by the error law (4.23) and by the trace
        if prm[M_FF] == FF_ERROR or state[S_MON] != 0.0:
            fh = math.exp(yh) if yh < 700.0 else math.exp(700.0)
        else:
            fh = f
    else:
        fh = yh
    if method == SW:
        beta = 1.0
        _sliding(state, prm, buf, p0, p1, p2, y)
    elif method == KALMAN:
        beta = 1.0
        _kalman(state, prm, p0, p1, p2, e)
    elif method == NLMS:
        beta = 1.0
        g = prm[M_MU] * e / (prm[M_EPS] + p0 * p0 + p1 * p1 + p2 * p2)
        state[S_TH] += g * p0
        state[S_TH + 1] += g * p1
        state[S_TH + 2] += g * p2
    else:
        beta = _forgetting_now(state, prm)
        _rls(state, prm, p0, p1, p2, e, beta)
    _clamp_theta(state, prm, method, model)
    ferr = f - fh
    if method != SW and method != KALMAN and method != NLMS:
        _forgetting_after(state, prm, ferr)
    state[S_FHAT] = fh
    state[S_ERR] = ferr
    _residual_var(state, e)
    if model != MODEL_KV and state[S_MON] != 0.0:
        k, lam, n = physical(state, prm)
        row[T_C433] = abs(lam * v / k) if k != 0.0 else 0.0
        kx = k * x ** n
        row[T_C434] = abs(ferr) / abs(kx) if kx != 0.0 else 0.0
    return True


@njit(**_JITI)
def _step(state, prm, buf, x, v, f, row):
    """Process one sample (filters always run; parameters updated only where the gate passes)."""
    method = int(prm[M_METHOD])
    gate = x > prm[M_MINPEN] and f > prm[M_MINF]
    if gate and prm[M_RESET] != 0.0 and state[S_STARTED] != 0.0 and state[S_GAP] >= prm[M_RESETGAP]:
        reset_covariance(prm, state)  # covariance reset at contact onset
    # backup for the non-finite guard (theta, beta, f_hat, error, residual variance)
    state[S_BACK] = state[0]
    state[S_BACK + 1] = state[1]
    state[S_BACK + 2] = state[2]
    state[S_BACK + 3] = state[S_BETA]
    state[S_BACK + 4] = state[S_FHAT]
    state[S_BACK + 5] = state[S_ERR]
    state[S_BACK + 6] = state[S_S2]
    mon = state[S_MON] != 0.0
    if mon:
        row[T_C428] = 0.0
        row[T_C429] = 0.0
        row[T_C433] = 0.0
        row[T_C434] = 0.0
    if method == DS:
        upd = _step_ds(state, prm, x, v, f, gate, row)
    elif method == GN:
        upd = _step_gn(state, prm, x, v, f, gate, row)
    else:
        upd = _step_linear(state, prm, buf, x, v, f, gate, row, method)
    if upd:
        # NaN if any is NaN or infinite (a non-finite off-diagonal of P reaches theta at the
        # next update and is caught then)
        acc = (state[S_TH] + state[S_TH + 1] + state[S_TH + 2] + state[S_P] + state[S_P + 4]
               + state[S_P + 8] + state[S_FHAT] + state[S_ERR] + state[S_S2]) * 0.0
        if acc != 0.0 or acc != acc:  # reject the candidate update
            # reject the candidate: restore theta and restart the covariance from P0
            state[0] = state[S_BACK]
            state[1] = state[S_BACK + 1]
            state[2] = state[S_BACK + 2]
            state[S_BETA] = state[S_BACK + 3]
            state[S_FHAT] = state[S_BACK + 4]
            state[S_ERR] = state[S_BACK + 5]
            state[S_S2] = state[S_BACK + 6]
            reset_covariance(prm, state)
            state[S_NREJ] += 1.0
            upd = False
            if mon:
                row[T_C428] = 0.0
                row[T_C429] = 0.0
                row[T_C433] = 0.0
                row[T_C434] = 0.0
    if upd:
        state[S_GAP] = 0.0
        state[S_STARTED] = 1.0
    else:
        state[S_GAP] += 1.0
    if state[S_STARTED] != 0.0:
        state[S_T] += prm[M_T]
    if mon:
        for j in range(T_C428, T_C434 + 1):  # monitors: overflow means "condition violated"
            c = row[j]
            if not abs(c) < 1e300:
                row[j] = 1e300
        k, lam, n = physical(state, prm)
        row[T_K] = k
        row[T_LAM] = lam
        row[T_N] = n
        row[T_FHAT] = state[S_FHAT]
        row[T_ERR] = state[S_ERR]
        row[T_BETA] = state[S_BETA]
        row[T_UPD] = 1.0 if upd else 0.0
    return upd


@njit(**_JIT)
def update_one(state, prm, buf, x, v, f, row):
    """One sample; returns True when the parameters were updated."""
    state[S_MON] = 0.0
    return _step(state, prm, buf, x, v, f, row)


@njit(**_JIT)
def update_block(state, prm, buf, x, v, f, theta_out, trace_out, want_trace, row):
    """A block of samples: theta after each sample into ``theta_out`` (N, p) and, when
    ``want_trace``, the per-sample trace row (columns ``T_*``) into ``trace_out`` (N, 11);
    ``row`` is a scratch vector of length 11."""
    p = theta_out.shape[1]
    state[S_MON] = 1.0 if want_trace else 0.0
    for i in range(x.shape[0]):
        _step(state, prm, buf, x[i], v[i], f[i], row)
        for j in range(p):
            theta_out[i, j] = state[S_TH + j]
        if want_trace:
            for j in range(TRACE_COLS):
                trace_out[i, j] = row[j]
    state[S_MON] = 0.0
