"""Double-stage Hunt-Crossley estimator (4.27, Diolaiti et al.) as in the thesis' Appendix A.

Stage 1 (:func:`listing_stage1`) and stage 2 (:func:`listing_stage2`) are shared with the
closed-loop kernel, which must stay bit-exact to the listing.
"""
import math

from numba import njit

from ...arithmetic import ln, log_of, power
from ...codes import AW_NONE, OBS_OFF, STAGE_BASIC, STAGE_FIXED, STAGE_STANDARD
from ...jit import INLINE_NONRT, JIT_NONRT
from .common import residual_variance
from .filters import hc_moments
from .forgetting import error_forgetting, forgetting_after, forgetting_now
from .linalg import symmetrise_bound
from .layout import (M_AW, M_MAXTR, M_NMAX, M_NMIN, M_OBS, M_STAGE1, M_STAGE2, S_ERR, S_FHAT,
    S_MON, S_NUPD, S_P, S_S2N, S_TH, T_C428, T_C429, T_C433, T_C434)


@njit(**INLINE_NONRT)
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


@njit(**INLINE_NONRT)
def listing_stage2(variant, en, r, mu, err, beta, nmin, nmax):
    """Stage 2 of the double-stage estimator (4.27): scalar RLS on the exponent, in the
    listing's exact order of operations: "appendix-basic" (N_EST 0), "standard" (1) or
    "fixed" (2, no update).

    ``mu`` is the regressor (ln δ, or its observer-matched counterpart), ``err`` the a-priori
    error (``ln(F / (k + λ v)) - mu n``), ``beta`` the forgetting factor (4.23).  The updated
    exponent is clamped to ``[nmin, nmax]`` (the listing: ``n >= 1``).  Shared by the library
    estimator and the closed-loop kernel.  Returns ``(n, r)``.
    """
    if variant == STAGE_BASIC:
        r = r / (beta + mu * r * mu)
        q = r * mu
        theta = en + q * err
    elif variant == STAGE_STANDARD:
        q = r * mu / (beta + mu * r * mu)
        theta = en + q * err
        r = (r - r * q * mu) / beta
    else:
        return en, r
    if theta < nmin:
        theta = nmin
    if theta > nmax:
        theta = nmax
    return theta, r


@njit(**INLINE_NONRT)
def listing_double_stage(stage1, stage2, error_law, x, ln_x, v, f, ek, elambda, en, r11, r12,
                         r22, r, beta, alpha1, alpha2, alpha3):
    """One update of the listing's in-loop double-stage estimator (4.24, 4.27) with the
    error-dependent forgetting factor (4.23) when ``error_law``: penetration ``x`` (m), its
    rate ``v`` (m/s) and the RFOB force ``f`` (N).  Exactly Appendix A's operations with the
    exact arithmetic (:mod:`palpate.core.arithmetic`); ``ln_x`` is ln x where the closed loop
    shares it (the fast arithmetic), ignored by the exact one.

    Returns ``(k, lambda, n, r11, r12, r22, r, beta, f_hat, f_error)``.
    """
    mu1 = power(x, ln_x, en)
    mu2 = mu1 * v
    eF = mu1 * ek + mu2 * elambda
    eF_err = f - eF
    ek, elambda, r11, r12, r22 = listing_stage1(stage1, ek, elambda, r11, r12, r22, mu1, mu2,
                                                eF_err, beta)
    if stage2 != STAGE_FIXED:
        phi = ln(f / (ek + elambda * v))
        mu = log_of(x, ln_x)
        en, r = listing_stage2(stage2, en, r, mu, phi - mu * en, beta, 1.0, math.inf)
    if error_law:
        beta = error_forgetting(alpha1, alpha2, alpha3, eF_err)
    return ek, elambda, en, r11, r12, r22, r, beta, eF, eF_err


@njit(**JIT_NONRT)
def step_double_stage(state, prm, x, v, f, gate, row):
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
        A0, A1, B0, B1 = hc_moments(state, prm, x, v, en)
        F1 = A0
        F2 = B0
        F3 = ek * A1 + elambda * B1
    if not gate:
        return False
    beta = forgetting_now(state, prm)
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
            en, r = listing_stage2(int(st2), en, r, mu, err2, beta, prm[M_NMIN], prm[M_NMAX])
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
        symmetrise_bound(state, prm)
    forgetting_after(state, prm, eF_err)
    state[S_FHAT] = eF
    state[S_ERR] = eF_err
    residual_variance(state, eF_err)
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
