"""numba kernels of one datagram of the estimation service: :func:`process_datagram` (validate
the samples, track the sequence, derive the velocity, detect the contact, update the
estimator, reply, log) and the reply it writes (:func:`fill_reply`, with the standard
deviations of :func:`parameter_std` / :func:`profile_std`); the array layouts are those of
:mod:`.layout`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import detection as K
from ..estimation import profile_ls as pls
from ..estimation import recursive as rls
from ..filters import pseudo_derivative_step
from .layout import (ACCEPTED, CF_DET, CF_ENV, CF_EST, CF_EST0, CF_GPD, CF_KIND, CF_LOG,
                     CF_MINUPD, CF_MODE, CF_STDMODE, CF_LOGPAR, CONTACT_KNOWN,
                     CONTACT_THRESHOLD, EST_PROFILE, FIELDS, G_ACCEPTED, G_LOGPOS, G_LOST,
                     G_REJ_NON_FINITE, G_REJ_TIME, G_SAMPLES, HEADER, L_DELTA, L_EPISODE, L_F,
                     L_KEY, L_REPLY, L_REPLY_T, L_SEQ, L_STREAM, L_T, L_V, L_VU, L_X,
                     REJECT_NON_FINITE, REJECT_TIME_ORDER, REPLY_SIZE, RING, ST_DET, ST_EST,
                     ST_RING, ST_ROW, STATUS_NOT_READY, STATUS_REJECTED, STATUS_VALID,
                     STD_DOUBLE_STAGE, STD_KALMAN, STD_NONE, SV_CONTACT, SV_EPISODE,
                     SV_EXPECT, SV_FRESH, SV_G, SV_ID, SV_INC, SV_KEY, SV_LOST, SV_RPOS,
                     SV_SAMPLES, SV_STARTED, SV_TLAST, SV_VPD, SV_XC, SV_XINT, VERSION)

NAN = math.nan
_JIT = dict(cache=True, fastmath=False)


@njit(**_JIT)
def parameter_std(state, prm, mode, log_par, out):
    """Standard deviations of (stiffness, damping, exponent) into ``out[0:3]``.

    The compiled twin of ``palpate.estimation.estimator.Estimator.std``: σ²·P, where ``mode`` says
    how the covariance is read (:data:`STD_KALMAN`: the Kalman filter's P is the covariance
    itself; :data:`STD_DOUBLE_STAGE`: the stage-2 residual variance scales the exponent's;
    :data:`STD_NONE`: the normalised gradient has no covariance, NaN) and ``log_par`` that
    theta is [ln k, λ/k, n] (delta method).
    """
    if mode == STD_NONE:
        out[0] = NAN
        out[1] = NAN
        out[2] = NAN
        return
    p = int(prm[rls.M_P])
    s2 = 1.0 if mode == STD_KALMAN else state[rls.S_S2]
    c00 = s2 * state[rls.S_P]
    c01 = s2 * state[rls.S_P + 1]
    c11 = s2 * state[rls.S_P + 4]
    c22 = s2 * state[rls.S_P + 8]
    if mode == STD_DOUBLE_STAGE:
        c22 = state[rls.S_S2N] * state[rls.S_P + 8]
    k, lam, n = rls.physical(state, prm)
    if log_par:
        out[0] = abs(k) * math.sqrt(max(c00, 0.0))
        vl = lam * lam * c00 + 2.0 * lam * k * c01 + k * k * c11
        out[1] = math.sqrt(max(vl, 0.0))
        out[2] = math.sqrt(max(c22, 0.0))
    else:
        out[0] = math.sqrt(max(c00, 0.0))
        out[1] = math.sqrt(max(c11, 0.0))
        out[2] = math.sqrt(max(c22, 0.0)) if p > 2 else 0.0


@njit(**_JIT)
def profile_std(state, stats, out):
    """Standard deviations of the profile least-squares estimate into ``out[0:3]``: the
    compiled twin of ``palpate.estimation.profile_ls.HuntCrossleyProfileLS.std`` (σ² S⁻¹ at the
    best grid exponent, σ² 2/cost''(n) for n; NaN where not identifiable)."""
    out[0] = NAN
    out[1] = NAN
    out[2] = NAN
    nobs = state[pls.S_COUNT]
    if nobs <= 3.0:
        return
    j = int(state[pls.S_BEST])
    s2 = state[pls.S_COST] / (nobs - 3.0)
    s00 = stats[0, j]
    s01 = stats[1, j]
    s11 = stats[2, j]
    det = s00 * s11 - s01 * s01
    if s11 == 0.0 or not det > 1e-12 * s00 * s11:
        if s00 > 0.0:
            out[0] = math.sqrt(abs(s2 / s00))
    else:
        out[0] = math.sqrt(abs(s2 * s11 / det))
        out[1] = math.sqrt(abs(s2 * s00 / det))
    curv = state[pls.S_CURV]
    if curv > 0.0:
        out[2] = math.sqrt(abs(2.0 * s2 / curv))


@njit(**_JIT)
def _updates(conf, est):
    """Estimator updates since the episode start."""
    if int(conf[CF_KIND]) == EST_PROFILE:
        return est[pls.S_COUNT]
    return est[rls.S_NUPD]


@njit(**_JIT)
def reset_stream(conf, st, buf):
    """Restore a stream's estimator, detector and derivative to their start (keeps the
    stream number, its counters and sequence tracking)."""
    for j in range(ST_EST - ST_DET):
        st[ST_DET + j] = 0.0
    for j in range(rls.STATE_SIZE):
        st[ST_EST + j] = conf[CF_EST0 + j]
    buf[:, :] = 0.0
    st[SV_TLAST] = NAN
    st[SV_XINT] = 0.0
    st[SV_VPD] = 0.0
    st[SV_CONTACT] = 0.0
    st[SV_XC] = conf[CF_ENV] if int(conf[CF_MODE]) == CONTACT_KNOWN else NAN
    st[SV_INC] = 0.0
    st[SV_STARTED] = 0.0
    st[SV_G] = NAN
    st[SV_RPOS] = 0.0


@njit(**_JIT)
def _delayed(st, tq):
    """(x, f) at time ``tq`` by linear interpolation in the stream's delay ring, as
    ``numpy.interp`` (clamped to the oldest/newest sample held)."""
    n = int(st[SV_RPOS])
    held = n if n < RING else RING
    # newest first: find the newest sample with t <= tq
    j = n - 1
    k = 0
    while k < held:
        r = ST_RING + 3 * (j % RING)
        if st[r] <= tq:
            break
        j -= 1
        k += 1
    if k == held:  # before the oldest sample held
        r = ST_RING + 3 * ((n - held) % RING)
        return st[r + 1], st[r + 2]
    r = ST_RING + 3 * (j % RING)
    tj, xj, fj = st[r], st[r + 1], st[r + 2]
    if k == 0 or tq == tj:  # at or after the newest sample, or exactly on a sample
        return xj, fj
    r1 = ST_RING + 3 * ((j + 1) % RING)
    t1, x1, f1 = st[r1], st[r1 + 1], st[r1 + 2]
    sx = (x1 - xj) / (t1 - tj)
    sf = (f1 - fj) / (t1 - tj)
    xq = sx * (tq - tj) + xj
    if xq != xq:
        xq = sx * (tq - t1) + x1
    fq = sf * (tq - tj) + fj
    if fq != fq:
        fq = sf * (tq - t1) + f1
    return xq, fq


@njit(**_JIT)
def fill_reply(conf, st, buf, seq, status, reply):
    """The 13-double reply of §10 from the stream's current state."""
    est = st[ST_EST:ST_EST + rls.STATE_SIZE]
    prm = conf[CF_EST:CF_EST + rls.PARAM_SIZE]
    reply[0] = VERSION
    reply[1] = seq
    reply[2] = status
    reply[3] = st[SV_TLAST]
    reply[4] = st[SV_INC]
    reply[5] = st[SV_XC] if st[SV_CONTACT] != 0.0 else NAN
    if _updates(conf, est) > 0.0:
        if int(conf[CF_KIND]) == EST_PROFILE:
            reply[6] = est[pls.S_K]
            reply[7] = est[pls.S_LAM]
            reply[8] = est[pls.S_N]
            reply[9] = est[pls.S_FHAT]
            profile_std(est, buf, reply[10:13])
        else:
            k, lam, n = rls.physical(est, prm)
            reply[6] = k
            reply[7] = lam
            reply[8] = n
            reply[9] = est[rls.S_FHAT]
            parameter_std(est, prm, int(conf[CF_STDMODE]), conf[CF_LOGPAR] != 0.0,
                          reply[10:13])
    else:  # no update yet in this episode: unknown
        for j in range(6, REPLY_SIZE):
            reply[j] = NAN


@njit(**_JIT)
def process_datagram(conf, st, buf, req, m, reply, log, stats):
    """Process one well-formed request ``req = [1, sequence, t1, x1, v1, f1, ...]`` of ``m``
    samples for the stream ``st``; write the reply; return ACCEPTED, REJECT_NON_FINITE or
    REJECT_TIME_ORDER.  The caller has checked the length, the version and that the sequence
    is a non-negative integer.  A rejected request changes no estimator, detector or
    derivative state (only the sequence tracking, so that it is not counted as lost)."""
    seq = req[1]
    new_episode = seq == 0.0 or st[SV_FRESH] != 0.0
    # -- validation (before anything changes)
    code = ACCEPTED
    for i in range(m):
        b = HEADER + FIELDS * i
        t = req[b]
        x = req[b + 1]
        v = req[b + 2]
        f = req[b + 3]
        if not (abs(t) < math.inf and abs(x) < math.inf and abs(f) < math.inf) \
                or abs(v) == math.inf:
            code = REJECT_NON_FINITE
            break
    if code == ACCEPTED:
        tprev = -math.inf if new_episode else st[SV_TLAST]
        for i in range(m):
            t = req[HEADER + FIELDS * i]
            if not t > tprev:
                code = REJECT_TIME_ORDER
                break
            tprev = t
    # -- sequence tracking
    if not new_episode:
        expect = st[SV_EXPECT]
        if seq > expect:
            st[SV_LOST] += seq - expect
            stats[G_LOST] += seq - expect
        if seq >= expect:
            st[SV_EXPECT] = seq + 1.0
    if code != ACCEPTED:
        stats[G_REJ_NON_FINITE if code == REJECT_NON_FINITE else G_REJ_TIME] += 1.0
        fill_reply(conf, st, buf, seq, STATUS_REJECTED, reply)
        return code
    if new_episode:
        if st[SV_FRESH] == 0.0:
            reset_stream(conf, st, buf)
        st[SV_FRESH] = 0.0
        st[SV_EPISODE] += 1.0
        st[SV_EXPECT] = seq + 1.0
    # -- samples
    prm = conf[CF_EST:CF_EST + rls.PARAM_SIZE]
    est = st[ST_EST:ST_EST + rls.STATE_SIZE]
    row = st[ST_ROW:ST_ROW + rls.TRACE_COLS]
    det_prm = conf[CF_DET:CF_DET + K.TH_NPARAMS]
    det = st[ST_DET:ST_DET + K.TH_NSTATE]
    det_out = np.empty((1, K.C_NCOLS))
    det_in = np.empty(3)
    profile = int(conf[CF_KIND]) == EST_PROFILE
    # the profile estimator's samples of this datagram, solved once after the last one
    # (update_block_final: the same statistics and final estimate as one solve per sample)
    gathered = np.empty((3, m if profile else 0))
    pd = gathered[0]
    pv = gathered[1]
    pf = gathered[2]
    npro = 0
    threshold = int(conf[CF_MODE]) == CONTACT_THRESHOLD
    gpd = conf[CF_GPD]
    logging = conf[CF_LOG] != 0.0
    pos0 = int(stats[G_LOGPOS])
    xint = st[SV_XINT]
    vpd = st[SV_VPD]
    for i in range(m):
        b = HEADER + FIELDS * i
        t = req[b]
        x = req[b + 1]
        v = req[b + 2]
        f = req[b + 3]
        # pseudo-derivative of the position (Appendix A: v = G (x - x_int), trapezoidal
        # integration of v into x_int), with the samples' own time steps; G defaults to
        # 2 pi / (20 dt) from the episode's first step (as palpate.identification.streaming)
        if st[SV_STARTED] == 0.0:
            xint = x
            vpd = 0.0
            st[SV_STARTED] = 1.0
            st[SV_G] = gpd if gpd > 0.0 else NAN
        else:
            dt = t - st[SV_TLAST]
            if st[SV_G] != st[SV_G]:
                st[SV_G] = 2.0 * math.pi / (20.0 * dt)
            vpd, xint = pseudo_derivative_step(st[SV_G], dt, x, xint, vpd)
        r = ST_RING + 3 * (int(st[SV_RPOS]) % RING)
        st[r] = t
        st[r + 1] = x
        st[r + 2] = f
        st[SV_RPOS] += 1.0
        if v == v:
            vu = v
            xu = x
            fu = f
        else:  # derived velocity: x and f delayed by the derivative's delay 1/G
            vu = vpd
            if st[SV_G] == st[SV_G]:
                xu, fu = _delayed(st, t - 1.0 / st[SV_G])
            else:  # first sample: nothing earlier
                xu = x
                fu = f
        # contact and penetration; the estimator sees the samples in contact only (as
        # palpate.identification.streaming.StreamingIdentifier)
        if threshold:
            det_in[0] = t
            det_in[1] = xu
            det_in[2] = fu
            K.threshold_detector_process(det_prm, det, det_in[0:1], det_in[1:2],
                                          det_in[2:3], det_out)
            touching = det_out[0, K.C_FLAG] != 0.0
            if det_out[0, K.C_EVENT] == K.EVENT_CONTACT:
                st[SV_CONTACT] = 1.0
                st[SV_XC] = det_out[0, K.C_EVENT_POSITION]  # this press's contact position
        else:
            touching = xu > conf[CF_ENV]
            if touching:
                st[SV_CONTACT] = 1.0
        delta = 0.0
        if touching:
            delta = xu - st[SV_XC]
            if not delta > 0.0:
                delta = 0.0
            if profile:
                pd[npro] = delta
                pv[npro] = vu
                pf[npro] = fu
                npro += 1
            else:
                rls.update_one(est, prm, buf, delta, vu, fu, row)
        st[SV_INC] = 1.0 if delta > 0.0 else 0.0
        st[SV_TLAST] = t
        if logging:
            r = pos0 + i
            log[r, L_STREAM] = st[SV_ID]
            log[r, L_KEY] = st[SV_KEY]
            log[r, L_EPISODE] = st[SV_EPISODE]
            log[r, L_SEQ] = seq
            log[r, L_T] = t
            log[r, L_X] = x
            log[r, L_V] = v
            log[r, L_F] = f
            log[r, L_VU] = vu
            log[r, L_DELTA] = delta
    if npro > 0:
        pls.update_block_final(prm, buf, est, pd[:npro], pv[:npro], pf[:npro])
    st[SV_XINT] = xint
    st[SV_VPD] = vpd
    st[SV_SAMPLES] += m
    stats[G_SAMPLES] += m
    stats[G_ACCEPTED] += 1.0
    # -- status and reply
    status = STATUS_VALID
    if st[SV_CONTACT] == 0.0 or _updates(conf, est) < max(conf[CF_MINUPD], 1.0):
        status = STATUS_NOT_READY
    fill_reply(conf, st, buf, seq, status, reply)
    if not (abs(reply[6]) < math.inf and abs(reply[7]) < math.inf and abs(reply[8]) < math.inf):
        reply[2] = STATUS_NOT_READY
    if logging:
        for i in range(m):
            r = pos0 + i
            log[r, L_REPLY] = reply[2]
            for j in range(4, REPLY_SIZE):
                log[r, L_REPLY + j - 3] = reply[j]
            log[r, L_REPLY_T] = reply[3]
        stats[G_LOGPOS] = pos0 + m
    return ACCEPTED

