"""numba kernel of the UDP estimation service (``palpate serve``, design.md §10).

One call of :func:`process_datagram` handles one well-formed request of ``m`` samples for one
stream: it validates the samples, resets the stream at sequence 0, counts sequence gaps, derives
the velocity where the sender gave NaN (the controller's pseudo-derivative, Appendix A), detects
the contact (known environment position, or the force threshold of §5.1), updates the estimator
(:mod:`palpate.core.rls`, the same per-sample step as ``Estimator.update_many``), writes the
13-double reply and, optionally, one log row per sample.  The Python loop never touches the
samples.

Packed arrays (layouts ``CF_*``, ``SV_*``, ``G_*`` below):

* ``conf``  -- read-only server configuration: contact mode, environment position, derivative
  cutoff, convergence rule, then the threshold detector's parameters at :data:`CF_DET` and the
  estimator's ``prm`` at :data:`CF_EST`;
* ``st``    -- one stream's state: sequence/time/derivative/contact slots, then the threshold
  detector's state at :data:`ST_DET`, the estimator's ``state`` at :data:`ST_EST` and a scratch
  trace row at :data:`ST_ROW`;
* ``buf``   -- the estimator's ring buffer (sliding-window method; ``(1, 4)`` otherwise);
* ``stats`` -- server-wide counters (lost datagrams, samples, rejections, log write position).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import detection as _d
from . import rls as _k

# ----------------------------------------------------------------------------- wire format
VERSION = 1.0
MAX_SAMPLES = 256
HEADER = 2           # version, sequence
FIELDS = 4           # t, x, v, f per sample
REPLY_SIZE = 13
REPLY_NAMES = ("version", "sequence", "status", "t", "in_contact", "contact_position",
               "stiffness", "damping", "exponent", "force_estimate", "std_stiffness",
               "std_damping", "std_exponent")
STATUS_VALID, STATUS_NOT_READY, STATUS_REJECTED = 0, 1, 2

# kernel return codes
ACCEPTED, REJECT_NON_FINITE, REJECT_TIME_ORDER = 0, 1, 2

# ----------------------------------------------------------------------------- conf layout
CONTACT_KNOWN, CONTACT_THRESHOLD = 0, 1
CF_MODE = 0          # CONTACT_KNOWN or CONTACT_THRESHOLD
CF_ENV = 1           # environment position (m), CONTACT_KNOWN
CF_GPD = 2           # pseudo-derivative cutoff (rad/s)
CF_MINUPD = 3        # estimator updates in the episode before status 0
CF_LOG = 4           # 1: write log rows
CF_DET = 8           # threshold detector params (TH_NPARAMS)
CF_EST = 16          # estimator prm (PARAM_SIZE)
CONF_SIZE = CF_EST + _k.PARAM_SIZE

# ----------------------------------------------------------------------------- stream layout
SV_FRESH = 0         # 1 until the stream's first accepted datagram
SV_EXPECT = 1        # expected next sequence number
SV_TLAST = 2         # time of the last accepted sample (s)
SV_XINT = 3          # pseudo-derivative integrator (m)
SV_VPD = 4           # last pseudo-derivative velocity (m/s)
SV_EPISODE = 5       # episode number (1 = first)
SV_CONTACT = 6       # 1 once contact was declared in the episode
SV_XC = 7            # contact position (m), NaN before
SV_INC = 8           # in contact at the last sample (penetration > 0)
SV_LOST = 9          # datagrams lost on this stream
SV_SAMPLES = 10      # accepted samples on this stream
SV_ID = 11           # stream number (log column ``stream``)
SV_STARTED = 12      # 1 once the episode has a sample
ST_DET = 16
ST_EST = ST_DET + 8
ST_ROW = ST_EST + _k.STATE_SIZE
STREAM_SIZE = ST_ROW + _k.TRACE_COLS

# ----------------------------------------------------------------------------- counters
G_LOST = 0
G_SAMPLES = 1
G_ACCEPTED = 2
G_REJ_NON_FINITE = 3
G_REJ_TIME = 4
G_LOGPOS = 5
STATS_SIZE = 8

# ----------------------------------------------------------------------------- log columns
LOG_NAMES = ("stream", "episode", "sequence", "time", "position", "velocity", "force",
             "velocity_used", "penetration", "status", "in_contact", "contact_position",
             "stiffness", "damping", "exponent", "force_estimate", "std_stiffness",
             "std_damping", "std_exponent", "reply_time")
L_STREAM, L_EPISODE, L_SEQ, L_T, L_X, L_V, L_F, L_VU, L_DELTA = range(9)
L_REPLY = 9          # status .. std_exponent: reply[2] and reply[4:13]
L_REPLY_T = 19
LOG_COLS = len(LOG_NAMES)

NAN = math.nan
_JIT = dict(cache=True, fastmath=False)


@njit(**_JIT)
def parameter_std(state, prm, out):
    """Standard deviations of (stiffness, damping, exponent) into ``out[0:3]``.

    The compiled twin of ``palpate.estimators.Estimator.std``: σ²·P (the Kalman filter's P is
    the covariance itself; the double stage uses its stage-2 residual variance for the
    exponent; the logarithmic parameterisations use the delta method).  NaN for the
    normalised gradient, which has no covariance.
    """
    method = int(prm[_k.M_METHOD])
    if method == _k.NLMS:
        out[0] = NAN
        out[1] = NAN
        out[2] = NAN
        return
    p = int(prm[_k.M_P])
    s2 = 1.0 if method == _k.KALMAN else state[_k.S_S2]
    c00 = s2 * state[_k.S_P]
    c01 = s2 * state[_k.S_P + 1]
    c11 = s2 * state[_k.S_P + 4]
    c22 = s2 * state[_k.S_P + 8]
    if method == _k.DS:
        c22 = state[_k.S_S2N] * state[_k.S_P + 8]
    k, lam, n = _k.physical(state, prm)
    log_par = method == _k.GN or (method != _k.DS and int(prm[_k.M_MODEL]) == _k.MODEL_LOG)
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
def reset_stream(conf, st, buf):
    """Restore a stream's estimator, detector and derivative to their start (keeps the
    stream number, its counters and sequence tracking)."""
    for j in range(_d.TH_NSTATE):
        st[ST_DET + j] = 0.0
    _k.init_state(conf[CF_EST:CF_EST + _k.PARAM_SIZE], st[ST_EST:ST_EST + _k.STATE_SIZE], buf)
    st[SV_TLAST] = NAN
    st[SV_XINT] = 0.0
    st[SV_VPD] = 0.0
    st[SV_CONTACT] = 0.0
    st[SV_XC] = conf[CF_ENV] if int(conf[CF_MODE]) == CONTACT_KNOWN else NAN
    st[SV_INC] = 0.0
    st[SV_STARTED] = 0.0


@njit(**_JIT)
def fill_reply(conf, st, seq, status, reply):
    """The 13-double reply of §10 from the stream's current state."""
    est = st[ST_EST:ST_EST + _k.STATE_SIZE]
    prm = conf[CF_EST:CF_EST + _k.PARAM_SIZE]
    reply[0] = VERSION
    reply[1] = seq
    reply[2] = status
    reply[3] = st[SV_TLAST]
    reply[4] = st[SV_INC]
    reply[5] = st[SV_XC] if st[SV_CONTACT] != 0.0 else NAN
    k, lam, n = _k.physical(est, prm)
    reply[6] = k
    reply[7] = lam
    reply[8] = n
    if est[_k.S_NUPD] > 0.0:
        reply[9] = est[_k.S_FHAT]
        parameter_std(est, prm, reply[10:13])
    else:
        reply[9] = NAN
        reply[10] = NAN
        reply[11] = NAN
        reply[12] = NAN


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
        fill_reply(conf, st, seq, STATUS_REJECTED, reply)
        return code
    if new_episode:
        if st[SV_FRESH] == 0.0:
            reset_stream(conf, st, buf)
        st[SV_FRESH] = 0.0
        st[SV_EPISODE] += 1.0
        st[SV_EXPECT] = seq + 1.0
    # -- samples
    prm = conf[CF_EST:CF_EST + _k.PARAM_SIZE]
    est = st[ST_EST:ST_EST + _k.STATE_SIZE]
    row = st[ST_ROW:ST_ROW + _k.TRACE_COLS]
    det_prm = conf[CF_DET:CF_DET + _d.TH_NPARAMS]
    det = st[ST_DET:ST_DET + _d.TH_NSTATE]
    det_out = np.empty((1, _d.C_NCOLS))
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
        # pseudo-derivative of the position (Appendix A: v = Gpd (x - x_int), trapezoidal
        # integration of v into x_int), with the samples' own time steps
        if st[SV_STARTED] == 0.0:
            xint = x
            vpd = 0.0
            st[SV_STARTED] = 1.0
        else:
            vn = gpd * (x - xint)
            xint += (t - st[SV_TLAST]) * (vpd + vn) * 0.5
            vpd = vn
        vu = v if v == v else vpd
        # contact and penetration
        if threshold:
            _d.threshold_detector_process(det_prm, det, req[b:b + 1], req[b + 1:b + 2],
                                          req[b + 3:b + 4], det_out)
            if det[_d.TS_TRIGGERED] != 0.0 and st[SV_CONTACT] == 0.0:
                st[SV_CONTACT] = 1.0
                st[SV_XC] = det[_d.TS_POSITION]
        elif x > conf[CF_ENV]:
            st[SV_CONTACT] = 1.0
        delta = 0.0
        if st[SV_CONTACT] != 0.0:
            delta = x - st[SV_XC]
            if not delta > 0.0:
                delta = 0.0
        st[SV_INC] = 1.0 if delta > 0.0 else 0.0
        _k.update_one(est, prm, buf, delta, vu, f, row)
        st[SV_TLAST] = t
        if logging:
            r = pos0 + i
            log[r, L_STREAM] = st[SV_ID]
            log[r, L_EPISODE] = st[SV_EPISODE]
            log[r, L_SEQ] = seq
            log[r, L_T] = t
            log[r, L_X] = x
            log[r, L_V] = v
            log[r, L_F] = f
            log[r, L_VU] = vu
            log[r, L_DELTA] = delta
    st[SV_XINT] = xint
    st[SV_VPD] = vpd
    st[SV_SAMPLES] += m
    stats[G_SAMPLES] += m
    stats[G_ACCEPTED] += 1.0
    # -- status and reply
    status = STATUS_VALID
    if st[SV_CONTACT] == 0.0 or est[_k.S_NUPD] < conf[CF_MINUPD]:
        status = STATUS_NOT_READY
    fill_reply(conf, st, seq, status, reply)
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
