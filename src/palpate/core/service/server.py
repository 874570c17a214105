"""numba kernel of the UDP estimation service (``palpate serve``, design.md §10).

One call of :func:`process_datagram` handles one well-formed request of ``m`` samples for one
stream: it validates the samples, resets the stream at sequence 0, counts sequence gaps, derives
the velocity where the sender gave NaN (the controller's pseudo-derivative, Appendix A), detects
the contact (known environment position, or the force threshold of §5.1), updates the estimator
(:mod:`palpate.core.estimation.recursive`, the same per-sample step as ``Estimator.update_many``;
the profile least squares, :mod:`palpate.core.estimation.profile_ls`, gets the datagram's samples
in contact in one ``update_block_final`` call, one solve of its grid per datagram and bit for bit
the estimate of a solve per sample), writes the 13-double reply and, optionally, one log row per
sample. :func:`serve_loop` is the whole receive loop (libc ``recvfrom``/``sendto``, request checks,
the stream table with LRU eviction and idle expiry, the processing-time histogram), run
without the GIL; Python never touches the samples.

Packed arrays (layouts ``CF_*``, ``SV_*``, ``G_*`` below):

* ``conf``  -- read-only server configuration: contact mode, environment position, derivative
  cutoff, convergence rule, then the threshold detector's parameters at :data:`CF_DET` and the
  estimator's ``prm`` at :data:`CF_EST`;
* ``st``    -- one stream's state: sequence/time/derivative/contact slots, then the threshold
  detector's state at :data:`ST_DET`, the estimator's ``state`` at :data:`ST_EST` and a scratch
  trace row at :data:`ST_ROW`;
* ``buf``   -- the estimator's array: the sliding window's ring buffer (``(1, 4)`` for the other
  RLS methods) or the profile estimator's per-exponent statistics ``(5, m)``;
* ``stats`` -- server-wide counters (lost datagrams, samples, rejections, log write position).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from .. import detection as _d
from ..estimation import profile_ls as pls
from ..estimation import recursive as rls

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
CF_GPD = 2           # pseudo-derivative cutoff (rad/s); 0: 2 pi / (20 dt) from the first step
CF_MINUPD = 3        # estimator updates in the episode before status 0
CF_LOG = 4           # 1: write log rows
CF_KIND = 5          # EST_RLS (palpate.core.estimation.recursive) or EST_PROFILE (palpate.core.estimation.profile_ls)
CF_LOGPAR = 6        # 1: the estimator's theta is [ln k, lambda/k, n] (log, gauss-newton)
CF_STDMODE = 7       # STD_* of parameter_std
CF_DET = 8           # threshold detector params (TH_NPARAMS)
CF_EST = 16          # estimator prm (PARAM_SIZE; the profile estimator's P_SIZE)
CF_EST0 = CF_EST + rls.PARAM_SIZE   # the estimator's initial state (what a reset restores)
CONF_SIZE = CF_EST0 + rls.STATE_SIZE
EST_RLS, EST_PROFILE = 0, 1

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
SV_KEY = 13          # sender key (IPv4 address << 16 | port), log column ``key``
SV_G = 14            # pseudo-derivative cutoff of the episode (rad/s), NaN until known
SV_RPOS = 15         # samples pushed into the delay ring (next write at SV_RPOS % RING)
ST_DET = 16
ST_EST = ST_DET + 8                # (threshold detector state: TH_NSTATE <= 8 slots)
ST_ROW = ST_EST + rls.STATE_SIZE
ST_RING = ST_ROW + rls.TRACE_COLS   # delay ring: RING rows of (t, x, f)
RING = 256
STREAM_SIZE = ST_RING + 3 * RING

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
             "std_damping", "std_exponent", "reply_time", "key")
L_STREAM, L_EPISODE, L_SEQ, L_T, L_X, L_V, L_F, L_VU, L_DELTA = range(9)
L_REPLY = 9          # status .. std_exponent: reply[2] and reply[4:13]
L_REPLY_T = 19
L_KEY = 20           # sender key (the log writer turns it into address and port)
LOG_COLS = len(LOG_NAMES)

NAN = math.nan
_JIT = dict(cache=True, fastmath=False)


STD_GENERIC, STD_KALMAN, STD_DOUBLE_STAGE, STD_NONE = 0, 1, 2, 3


@njit(**_JIT)
def parameter_std(state, prm, mode, log_par, out):
    """Standard deviations of (stiffness, damping, exponent) into ``out[0:3]``.

    The compiled twin of ``palpate.estimation.recursive.Estimator.std``: σ²·P, where ``mode`` says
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
    det_prm = conf[CF_DET:CF_DET + _d.TH_NPARAMS]
    det = st[ST_DET:ST_DET + _d.TH_NSTATE]
    det_out = np.empty((1, _d.C_NCOLS))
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
            vn = st[SV_G] * (x - xint)
            xint += dt * (vpd + vn) * 0.5
            vpd = vn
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
            _d.threshold_detector_process(det_prm, det, det_in[0:1], det_in[1:2],
                                          det_in[2:3], det_out)
            touching = det_out[0, _d.C_FLAG] != 0.0
            if det_out[0, _d.C_EVENT] == _d.EVENT_CONTACT:
                st[SV_CONTACT] = 1.0
                st[SV_XC] = det_out[0, _d.C_EVENT_POSITION]  # this press's contact position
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


# ============================================================================ receive loop
# libc, resolved by name when the compiled code is loaded (so the cache stays valid);
# pointers are passed as integers (same calling convention on every 64-bit ABI numba targets).
_recvfrom = types.ExternalFunction("recvfrom", types.intp(types.int32, types.intp, types.uintp,
                                                          types.int32, types.intp, types.intp))
_sendto = types.ExternalFunction("sendto", types.intp(types.int32, types.intp, types.uintp,
                                                      types.int32, types.intp, types.uint32))
_clock_gettime = types.ExternalFunction("clock_gettime", types.int32(types.int32, types.intp))
CLOCK_MONOTONIC = 1

# control slots (int64 ``ctl``), set by Python
CT_STOP = 0          # 1: return RET_STOP after the current receive
CT_MAX_STREAMS = 1
CT_IDLE_NS = 2       # idle timeout (ns)
CT_TICK_NS = 3       # return to Python at least this often (ns) (signals, log, statistics)
CT_NEXT_ID = 4       # next stream number
CT_USE = 5           # LRU clock
CT_PENDING = 6       # length of a received datagram not yet processed (log was full), or -1
CT_NEXT_SWEEP = 7    # time of the next idle sweep (ns)
CT_SWEEP_NS = 8
CT_LOG_CAP = 9       # log rows (0: no log)
CTL_SIZE = 12

# server counters (float64 ``stats`` beyond the kernel's G_*)
G_DATAGRAMS = 8
G_REPLIES = 9
G_MAL_LENGTH = 10
G_MAL_COUNT = 11
G_MAL_VERSION = 12
G_MAL_SEQUENCE = 13
G_STREAMS = 14
G_EVICTED = 15
G_EXPIRED = 16
G_SEND_ERRORS = 17
SERVER_STATS_SIZE = 20

RET_STOP, RET_TICK, RET_RECV_ERROR, RET_LOG_FULL = 0, 1, 2, 3
HIST_BINS = 1200     # processing time histogram: bins of 1/100 decade from 1 ns
_TWO53 = 9007199254740992.0


@njit(**_JIT)
def _now(ts):
    _clock_gettime(CLOCK_MONOTONIC, ts.ctypes.data)
    return ts[0] * 1000000000 + ts[1]


@njit(**_JIT)
def _sweep(ctl, index, keys, seen, active, stats, now):
    """End the streams silent for longer than the idle timeout."""
    limit = now - ctl[CT_IDLE_NS]
    for s in range(active.shape[0]):
        if active[s] != 0 and seen[s] < limit:
            active[s] = 0
            del index[keys[s]]
            stats[G_EXPIRED] += 1.0


@njit(**_JIT)
def _open_stream(ctl, index, keys, used, active, states, bufs, template, stats, key):
    """A slot for a new stream: a free one, else the least recently used one (evicted)."""
    slot = -1
    n_active = 0
    lru = -1
    for s in range(active.shape[0]):
        if active[s] != 0:
            n_active += 1
            if lru < 0 or used[s] < used[lru]:
                lru = s
        elif slot < 0 and s < ctl[CT_MAX_STREAMS]:
            slot = s
    if slot < 0 or n_active >= ctl[CT_MAX_STREAMS]:
        slot = lru
        del index[keys[slot]]
        stats[G_EVICTED] += 1.0
    st = states[slot]
    for j in range(st.shape[0]):
        st[j] = template[j]
    b = bufs[slot]
    for i in range(b.shape[0]):
        for j in range(b.shape[1]):
            b[i, j] = 0.0
    st[SV_ID] = ctl[CT_NEXT_ID]
    st[SV_KEY] = key
    ctl[CT_NEXT_ID] += 1
    keys[slot] = key
    active[slot] = 1
    index[key] = slot
    stats[G_STREAMS] += 1.0
    return slot


@njit(cache=True, fastmath=False, nogil=True)
def serve_loop(fd, ctl, conf, template, index, keys, used, seen, active, states, bufs,
               req, addr, alen, reply, log, stats, hist, ts):
    """Receive, check, process and answer datagrams until a stop request, a tick (at most
    ``ctl[CT_TICK_NS]`` after entry), a receive error/timeout, or a full log.

    ``req`` is the float64 receive buffer (its bytes hold the datagram), ``addr``/``alen``
    the sender's ``sockaddr_in``.  The stream table maps the sender key
    ``(IPv4 address << 16) | port`` to a slot of ``states``/``bufs``.  Runs without the GIL.
    """
    entry = _now(ts)
    nbytes = req.shape[0] * 8
    while True:
        if ctl[CT_PENDING] >= 0:
            n = ctl[CT_PENDING]
            ctl[CT_PENDING] = -1
        else:
            alen[0] = 16
            n = _recvfrom(fd, req.ctypes.data, nbytes, 0, addr.ctypes.data, alen.ctypes.data)
        t0 = _now(ts)
        if ctl[CT_STOP] != 0:
            return RET_STOP
        if n < 0:
            return RET_RECV_ERROR
        # idle streams end before this datagram is handled, so its reply already reflects it
        if t0 > ctl[CT_NEXT_SWEEP]:
            _sweep(ctl, index, keys, seen, active, stats, t0)
            ctl[CT_NEXT_SWEEP] = t0 + ctl[CT_SWEEP_NS]
        stats[G_DATAGRAMS] += 1.0
        if n < 16 or (n - 16) % 32 != 0:
            stats[G_MAL_LENGTH] += 1.0
        else:
            m = (n - 16) // 32
            seq = req[1]
            if m == 0 or m > MAX_SAMPLES:
                stats[G_MAL_COUNT] += 1.0
            elif req[0] != VERSION:
                stats[G_MAL_VERSION] += 1.0
            elif not (seq >= 0.0 and seq <= _TWO53) or seq != math.floor(seq):
                stats[G_MAL_SEQUENCE] += 1.0
            else:
                if ctl[CT_LOG_CAP] > 0 and stats[G_LOGPOS] + m > ctl[CT_LOG_CAP]:
                    ctl[CT_PENDING] = n
                    stats[G_DATAGRAMS] -= 1.0
                    return RET_LOG_FULL
                port = (np.int64(addr[2]) << 8) | np.int64(addr[3])
                ip = ((np.int64(addr[4]) << 24) | (np.int64(addr[5]) << 16)
                      | (np.int64(addr[6]) << 8) | np.int64(addr[7]))
                key = (ip << 16) | port
                if key in index:
                    slot = index[key]
                else:
                    slot = _open_stream(ctl, index, keys, used, active, states, bufs,
                                        template, stats, key)
                ctl[CT_USE] += 1
                used[slot] = ctl[CT_USE]
                seen[slot] = t0
                process_datagram(conf, states[slot], bufs[slot], req, m, reply, log, stats)
                if _sendto(fd, reply.ctypes.data, REPLY_SIZE * 8, 0, addr.ctypes.data,
                           alen[0]) < 0:
                    stats[G_SEND_ERRORS] += 1.0
                else:
                    stats[G_REPLIES] += 1.0
                t1 = _now(ts)
                dt = t1 - t0
                b = int(math.log10(dt) * 100.0) if dt > 0 else 0
                hist[b if b < HIST_BINS else HIST_BINS - 1] += 1
        if t0 - entry > ctl[CT_TICK_NS]:
            return RET_TICK
