"""numba kernel of the UDP estimation service (``palpate serve``, docs/contracts.md, "Online
estimation service").

:func:`serve_loop` is the whole receive loop (libc ``recvfrom``/``sendto``, request checks,
the stream table with LRU eviction and idle expiry, the processing-time histogram), run
without the GIL; Python never touches the samples.  Each well-formed request goes to
:func:`~palpate.core.service.datagram.process_datagram`, which handles its ``m`` samples for
one stream: it validates the samples, resets the stream at sequence 0, counts sequence gaps,
derives the velocity where the sender gave NaN (the controller's pseudo-derivative, Appendix
A), detects the contact (known environment position, or the force threshold of §5.1), updates
the estimator (:mod:`palpate.core.estimation.recursive`, the same per-sample step as
``Estimator.update_many``; the profile least squares, :mod:`palpate.core.estimation.profile_ls`,
gets the datagram's samples in contact in one ``update_block_final`` call, one solve of its
grid per datagram and bit for bit the estimate of a solve per sample), writes the 13-double
reply and, optionally, one log row per sample.

The kernels are in three modules; this one answers for the names of all three:

* :mod:`.layout` -- the wire format and the layouts of the packed arrays (``CF_*``, ``SV_*``,
  ``G_*``, ``L_*``, ``CT_*``):

  * ``conf``  -- read-only server configuration: contact mode, environment position,
    derivative cutoff, convergence rule, then the threshold detector's parameters at
    :data:`CF_DET` and the estimator's ``prm`` at :data:`CF_EST`;
  * ``st``    -- one stream's state: sequence/time/derivative/contact slots, then the threshold
    detector's state at :data:`ST_DET`, the estimator's ``state`` at :data:`ST_EST` and a
    scratch trace row at :data:`ST_ROW`;
  * ``buf``   -- the estimator's array: the sliding window's ring buffer (``(1, 4)`` for the
    other RLS methods) or the profile estimator's per-exponent statistics ``(5, m)``;
  * ``stats`` -- server-wide counters (lost datagrams, samples, rejections, log write
    position);

* :mod:`.datagram` -- one datagram: :func:`process_datagram`, :func:`fill_reply`,
  :func:`reset_stream`, :func:`parameter_std`, :func:`profile_std`;
* this module -- the receive loop.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from ..estimation import profile_ls as pls  # noqa: F401  (a name of this module before)
from ..estimation import recursive as rls  # noqa: F401  (a name of this module before)
from .datagram import (NAN, fill_reply, parameter_std, process_datagram,  # noqa: F401
                       profile_std, reset_stream)
from .layout import *  # noqa: F403  (the layouts, defined here before)
from .layout import (CT_IDLE_NS, CT_LOG_CAP, CT_MAX_STREAMS, CT_NEXT_ID, CT_NEXT_SWEEP,
                     CT_PENDING, CT_STOP, CT_SWEEP_NS, CT_TICK_NS, CT_USE, G_DATAGRAMS,
                     G_EVICTED, G_EXPIRED, G_LOGPOS, G_MAL_COUNT, G_MAL_LENGTH, G_MAL_SEQUENCE,
                     G_MAL_VERSION, G_REPLIES, G_SEND_ERRORS, G_STREAMS, HIST_BINS,
                     MAX_SAMPLES, REPLY_SIZE, RET_LOG_FULL, RET_RECV_ERROR, RET_STOP, RET_TICK,
                     SV_ID, SV_KEY, VERSION)

_JIT = dict(cache=True, fastmath=False)

# ============================================================================ receive loop
# libc, resolved by name when the compiled code is loaded (so the cache stays valid);
# pointers are passed as integers (same calling convention on every 64-bit ABI numba targets).
_recvfrom = types.ExternalFunction("recvfrom", types.intp(types.int32, types.intp, types.uintp,
                                                          types.int32, types.intp, types.intp))
_sendto = types.ExternalFunction("sendto", types.intp(types.int32, types.intp, types.uintp,
                                                      types.int32, types.intp, types.uint32))
_clock_gettime = types.ExternalFunction("clock_gettime", types.int32(types.int32, types.intp))
CLOCK_MONOTONIC = 1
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
