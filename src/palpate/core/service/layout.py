"""Layouts of the packed arrays of the estimation service's kernels (:mod:`.datagram`,
:mod:`.server`), and the wire format of a request and its reply (docs/contracts.md §10).

* wire format: ``VERSION``, ``MAX_SAMPLES``, ``HEADER``, ``FIELDS``, the 13-double reply
  (``REPLY_NAMES``), its ``STATUS_*`` and the kernel's return codes;
* ``conf`` (``CF_*``): the read-only server configuration;
* ``st`` (``SV_*``, ``ST_*``): one stream's state;
* ``stats`` (``G_*``): the kernel's counters, then the receive loop's;
* the log columns (``LOG_NAMES``, ``L_*``), the covariance read modes (``STD_*``);
* ``ctl`` (``CT_*``): the receive loop's control slots, its return codes (``RET_*``) and its
  processing-time histogram.
"""
from __future__ import annotations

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
CF_KIND = 5          # EST_RLS (palpate.core.estimation.recursive) or EST_PROFILE
#                      (palpate.core.estimation.profile_ls)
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


STD_GENERIC, STD_KALMAN, STD_DOUBLE_STAGE, STD_NONE = 0, 1, 2, 3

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
