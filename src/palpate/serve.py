"""UDP estimation service: ``palpate serve`` (design.md §10, docs/serve.md).

A real-time controller streams its samples ``(t, x, v, f)`` in datagrams of little-endian
float64 and gets the estimates back, one 13-double reply per well-formed request.  Each sender
``(address, port)`` is a *stream* with its own estimator, contact detector and velocity
derivative; the whole per-datagram work is one call of
:func:`palpate.core.serve.process_datagram` (no Python loop over samples).

* :class:`StreamPipeline` -- the per-stream processing (estimator from the ``identify``
  options, contact, derivative), for the server and for in-process use;
* :class:`Server` -- the socket loop, the stream table (LRU eviction at ``max_streams``, idle
  timeout), the counters, the processing-time histogram and the Parquet log.
"""
from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import signal
import socket
import struct
import tempfile
import threading
import time
from collections import OrderedDict
from pathlib import Path

import numpy as np

from .core import serve as K
from .errors import PalpateInputError

__all__ = ["StreamPipeline", "Server", "estimator_for", "DEFAULT_HOST", "DEFAULT_PORT",
           "MODELS"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 47800
#: ``--model`` -> default ``--method``.
MODELS = {"kv": "kelvin-voigt", "hc": "gauss-newton"}
_KV_METHODS = {"kelvin-voigt"}
_HC_METHODS = {"double-stage", "log", "gauss-newton", "unbiased"}
_REGRESSIONS = {"kalman", "nlms", "sliding-window"}


def estimator_for(model: str | None, method: str | None, options: dict | None = None):
    """Build the estimator of ``--model``/``--method``/``--set`` options: ``(model, estimator)``.

    This is the one place where the server turns command-line options into an estimator
    (``palpate.estimators.make_estimator``); it accepts option names with or without the
    ``estimator.`` prefix of the scenario keys.

    Raises
    ------
    PalpateInputError
        Naming the model, method or option that is not allowed.
    """
    from .estimators import ESTIMATORS, make_estimator
    if model is not None and model not in MODELS:
        raise PalpateInputError(f"--model {model!r}: allowed: " + ", ".join(MODELS))
    if method is None:
        method = MODELS[model or "hc"]
    if method not in ESTIMATORS:
        raise PalpateInputError(f"--method {method!r}: allowed: " + ", ".join(ESTIMATORS))
    if model is None:
        model = "kv" if method in _KV_METHODS else "hc"
    if (model == "kv" and method in _HC_METHODS) or (model == "hc" and method in _KV_METHODS):
        raise PalpateInputError(f"--method {method!r} does not estimate the model {model!r}")
    opts = {}
    for key, value in (options or {}).items():
        opts[key[len("estimator."):] if key.startswith("estimator.") else key] = value
    if method in _REGRESSIONS and "model" not in opts:
        opts["model"] = "kelvin-voigt" if model == "kv" else "log"
    try:
        return model, make_estimator(method, **opts)
    except (ValueError, TypeError) as exc:
        raise PalpateInputError(f"--set: {exc}") from None


class StreamPipeline:
    """What the server does with one stream's samples, as one compiled call per block.

    Per sample: the velocity (the sender's, or the pseudo-derivative of the position where it
    sent NaN), the contact (``env_position`` known, or the force threshold of §5.1 on the
    stream's own samples), the penetration δ = x − x_contact (0 before contact) and one
    estimator update (:meth:`palpate.estimators.Estimator.update_many` on δ, v, f).

    Parameters
    ----------
    model : {"kv", "hc"} or None
        Environment model (default "hc" unless ``method`` is Kelvin-Voigt).
    method : str or None
        An estimator of :data:`palpate.estimators.ESTIMATORS` (default :data:`MODELS`).
    env_position : float or None
        Known environment position (m); None: detect the contact by ``force_threshold``.
    force_threshold : float
        Contact force threshold (N), from the first sample of each episode (default 0.1).
    derivative_cutoff : float
        Cutoff of the pseudo-derivative for samples sent with v = NaN (rad/s, default 4000,
        the listing's Gpd).
    min_updates : int
        Estimator updates in the episode before the status becomes 0 (default 100).
    options : dict
        Estimator options (``--set``), e.g. ``{"forgetting_factor": 0.999}``.
    """

    def __init__(self, model: str | None = None, method: str | None = None, *,
                 env_position: float | None = None, force_threshold: float = 0.1,
                 derivative_cutoff: float = 4000.0, min_updates: int = 100,
                 options: dict | None = None):
        from .core import detection as D
        self.model, self.estimator = estimator_for(model, method, options)
        self.method = self.estimator.method
        conf = np.zeros(K.CONF_SIZE)
        if env_position is None:
            conf[K.CF_MODE] = K.CONTACT_THRESHOLD
            conf[K.CF_ENV] = math.nan
            ft = float(force_threshold)
            if not (math.isfinite(ft) and ft > 0):
                raise PalpateInputError(f"--force-threshold {force_threshold!r}: must be a "
                                        "positive force (N)")
            conf[K.CF_DET:K.CF_DET + D.TH_NPARAMS] = D.threshold_params(ft, -math.inf)
        else:
            x = float(env_position)
            if not math.isfinite(x):
                raise PalpateInputError(f"--env-position {env_position!r}: must be finite (m)")
            conf[K.CF_MODE] = K.CONTACT_KNOWN
            conf[K.CF_ENV] = x
        g = float(derivative_cutoff)
        if not (math.isfinite(g) and g > 0):
            raise PalpateInputError(f"--derivative-cutoff {derivative_cutoff!r}: must be "
                                    "positive (rad/s)")
        conf[K.CF_GPD] = g
        if int(min_updates) != min_updates or min_updates < 0:
            raise PalpateInputError(f"--min-updates {min_updates!r}: must be a non-negative "
                                    "integer")
        conf[K.CF_MINUPD] = float(min_updates)
        state, prm, buf, _ = self.estimator.kernel_arrays
        conf[K.CF_EST:K.CF_EST + prm.size] = prm
        self.conf = conf
        self.env_position = env_position
        self.force_threshold = float(force_threshold)
        self.derivative_cutoff = g
        self.min_updates = int(min_updates)
        self._buf_shape = buf.shape
        tmpl = np.zeros(K.STREAM_SIZE)
        tmpl[K.SV_FRESH] = 1.0
        tb = np.zeros(buf.shape)
        K.reset_stream(conf, tmpl, tb)
        self._template = tmpl

    def describe(self) -> dict:
        """The configuration as a JSON-able dict (log metadata, ``--json``)."""
        return {"model": self.model, "method": self.method,
                "options": {k: v for k, v in self.estimator.options.items()},
                "contact": ({"method": "known", "position": self.env_position}
                            if self.env_position is not None else
                            {"method": "threshold", "force_threshold": self.force_threshold}),
                "derivative_cutoff": self.derivative_cutoff, "min_updates": self.min_updates}

    def new_stream(self, stream_id: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Fresh ``(state, buffer)`` arrays of one stream."""
        st = self._template.copy()
        st[K.SV_ID] = stream_id
        return st, np.zeros(self._buf_shape)

    def run(self, t, x, v, f, *, log: bool = False):
        """Process all samples as one episode in one kernel call (the in-process twin of a
        stream); returns the final :class:`~palpate.client.Reply`, and with ``log=True``
        also the per-sample log columns (:data:`palpate.core.serve.LOG_NAMES`)."""
        from .client import decode_reply
        t, x, v, f = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64).reshape(-1)
                                           for a in (t, x, v, f)))
        n = t.shape[0]
        req = np.empty(2 + 4 * n)
        req[0], req[1] = 1.0, 0.0
        body = req[2:].reshape(n, 4)
        body[:, 0], body[:, 1], body[:, 2], body[:, 3] = t, x, v, f
        st, buf = self.new_stream()
        reply = np.zeros(K.REPLY_SIZE)
        conf = self.conf
        if log:
            conf = conf.copy()
            conf[K.CF_LOG] = 1.0
        rows = np.zeros((n if log else 1, K.LOG_COLS))
        stats = np.zeros(K.STATS_SIZE)
        K.process_datagram(conf, st, buf, req, n, reply, rows, stats)
        r = decode_reply(reply.tobytes())
        if log:
            return r, {name: rows[:, j].copy() for j, name in enumerate(K.LOG_NAMES)}
        return r


# ============================================================================ the log

class _Log:
    """Per-sample log rows in a preallocated chunk, flushed as Parquet row groups into a
    temporary file beside ``path``; :meth:`close` renames it onto ``path`` (atomic)."""

    def __init__(self, path, pipeline_info: dict, chunk_rows: int = 32768):
        self.path = Path(path)
        if self.path.suffix.lower() not in (".parquet", ".pq"):
            raise PalpateInputError(f"--log {path}: the log is Parquet (.parquet)")
        if not self.path.parent.is_dir():
            raise PalpateInputError(f"--log {path}: directory {self.path.parent} does not exist")
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp",
                                   dir=self.path.parent)
        os.close(fd)
        self.tmp = Path(tmp)
        self.rows = np.zeros((int(chunk_rows), K.LOG_COLS))
        self.capacity = int(chunk_rows)
        self.names: dict[int, tuple[str, int]] = {}
        self.written = 0
        self.info = pipeline_info
        self._writer = None
        self._schema = None

    def _table(self, n):
        import pyarrow as pa
        a = self.rows[:n]
        ids = a[:, K.L_STREAM].astype(np.int64)
        uniq, inv = np.unique(ids, return_inverse=True)
        addr = np.array([self.names[i][0] for i in uniq.tolist()], dtype=object)
        port = np.array([self.names[i][1] for i in uniq.tolist()], dtype=np.int32)
        cols = {"stream": ids, "address": pa.array(addr[inv], pa.string()),
                "port": port[inv], "episode": a[:, K.L_EPISODE].astype(np.int64),
                "sequence": a[:, K.L_SEQ].astype(np.int64)}
        for j in range(K.L_T, K.LOG_COLS):
            name = K.LOG_NAMES[j]
            if name == "status":
                cols[name] = a[:, j].astype(np.int8)
            elif name == "in_contact":
                cols[name] = a[:, j] != 0.0
            else:
                cols[name] = a[:, j].copy()
        return pa.table(cols)

    def flush(self, n, active_ids=None):
        import pyarrow.parquet as pq
        if n == 0 and self._writer is not None:
            return
        table = self._table(n)
        if self._writer is None:
            from .io import json_default
            table = table.replace_schema_metadata(
                {"palpate": json.dumps({"serve": self.info}, default=json_default)})
            self._schema = table.schema
            self._writer = pq.ParquetWriter(self.tmp, self._schema)
        else:
            table = table.cast(self._schema)
        if n:
            self._writer.write_table(table)
        self.written += n
        if active_ids is not None:  # forget the names of streams that are gone
            for i in [i for i in self.names if i not in active_ids]:
                del self.names[i]

    def close(self, n):
        self.flush(n)
        self._writer.close()
        os.replace(self.tmp, self.path)

    def abort(self):
        with contextlib.suppress(Exception):
            if self._writer is not None:
                self._writer.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.tmp)


class _Stop(Exception):
    """Raised by the signal handler to leave a blocking receive."""


class _Stream:
    __slots__ = ("st", "buf", "last", "id")

    def __init__(self, st, buf, last, sid):
        self.st, self.buf, self.last, self.id = st, buf, last, sid


_HIST_BINS = 1200           # log10 bins of 1/100 decade: 1 ns .. 1e12 ns


# ============================================================================ the server

class Server:
    """The UDP estimation service.

    The socket is bound by the constructor (a busy port raises :class:`PalpateInputError`);
    :meth:`serve` runs the receive loop until :meth:`stop` (any thread) or, with
    ``handle_signals=True`` in the main thread, SIGINT/SIGTERM; it returns :meth:`statistics`.

    Parameters
    ----------
    pipeline : StreamPipeline
        Estimator, contact and derivative configuration of every stream.
    host, port : str, int
        Address to bind (port 0: any free port; see :attr:`address`).
    max_streams : int
        Streams kept at once; a new sender beyond this evicts the least recently used one.
    idle_timeout : float
        A stream silent for this long (s) is ended.
    log : path or None
        Parquet log of every accepted sample and the reply sent for it.
    log_chunk_rows : int
        Log rows kept in memory before they are flushed as a Parquet row group.
    """

    def __init__(self, pipeline: StreamPipeline, host: str = DEFAULT_HOST,
                 port: int = DEFAULT_PORT, *, max_streams: int = 64, idle_timeout: float = 60.0,
                 log: str | Path | None = None, log_chunk_rows: int = 32768,
                 receive_buffer: int = 4 << 20):
        if int(max_streams) != max_streams or max_streams < 1:
            raise PalpateInputError(f"--max-streams {max_streams!r}: must be a positive integer")
        if not (idle_timeout > 0):
            raise PalpateInputError(f"--idle-timeout {idle_timeout!r}: must be positive (s)")
        if not 0 <= int(port) <= 65535:
            raise PalpateInputError(f"--port {port!r}: must be in 0..65535")
        self.pipeline = pipeline
        self.max_streams = int(max_streams)
        self.idle_timeout = float(idle_timeout)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(receive_buffer))
            sock.bind((host, int(port)))
        except socket.gaierror as exc:
            sock.close()
            raise PalpateInputError(f"--host {host!r}: {exc.strerror}") from None
        except OSError as exc:
            sock.close()
            if exc.errno == errno.EADDRINUSE:
                raise PalpateInputError(f"--port {port}: address {host}:{port} is already in "
                                        "use") from None
            raise PalpateInputError(f"cannot listen on {host}:{port}: {exc.strerror}") from None
        self._sock = sock
        self.address = sock.getsockname()[:2]
        self._log = _Log(log, pipeline.describe(), log_chunk_rows) if log is not None else None
        conf = pipeline.conf.copy()
        if self._log is not None:
            conf[K.CF_LOG] = 1.0
        self._conf = conf
        self._stats = np.zeros(K.STATS_SIZE)
        self._streams: OrderedDict = OrderedDict()
        self._stop = False
        self._in_recv = False
        self._closed = False
        self.counts = dict(datagrams=0, replies=0, length=0, count=0, version=0, sequence=0,
                           streams=0, evicted=0, expired=0, send_errors=0)
        self._hist = [0] * _HIST_BINS
        self._started = None
        self._uptime = 0.0
        self._warm_up()

    # -- public ------------------------------------------------------------------------------
    @property
    def streams(self) -> list[tuple[str, int]]:
        """Addresses of the live streams, least recently used first."""
        return list(self._streams)

    def stop(self) -> None:
        """Ask :meth:`serve` to return (safe from any thread and from a signal handler)."""
        self._stop = True
        with contextlib.suppress(OSError):  # wake the blocking receive
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.sendto(b"", (self.address[0] if self.address[0] != "0.0.0.0"
                               else "127.0.0.1", self.address[1]))

    def serve(self, handle_signals: bool = False) -> dict:
        """Run the receive loop until stopped; finish the log; return the statistics."""
        old = {}
        if handle_signals:
            def handler(signum, frame):
                self._stop = True
                if self._in_recv:
                    raise _Stop
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, handler)
        self._started = time.monotonic()
        try:
            self._loop()
        except BaseException:
            if self._log is not None:
                self._log.abort()
            raise
        finally:
            self._uptime = time.monotonic() - self._started
            for sig, h in old.items():
                signal.signal(sig, h)
            self._sock.close()
            self._closed = True
        if self._log is not None:
            self._log.close(int(self._stats[K.G_LOGPOS]))
            self._stats[K.G_LOGPOS] = 0
        return self.statistics()

    def statistics(self) -> dict:
        """Counters (see docs/serve.md): datagrams, samples, replies, malformed and rejected
        (totals and per category), lost, streams, evicted, expired, processing time."""
        c = self.counts
        s = self._stats
        mal = {k: c[k] for k in ("length", "count", "version", "sequence")}
        rej = {"non_finite": int(s[K.G_REJ_NON_FINITE]), "time_order": int(s[K.G_REJ_TIME])}
        return {
            "address": f"{self.address[0]}:{self.address[1]}",
            "datagrams": c["datagrams"], "samples": int(s[K.G_SAMPLES]),
            "replies": c["replies"], "accepted": int(s[K.G_ACCEPTED]),
            "malformed": sum(mal.values()), "malformed_categories": mal,
            "rejected": sum(rej.values()), "rejected_categories": rej,
            "lost": int(s[K.G_LOST]), "streams": c["streams"],
            "active_streams": len(self._streams), "evicted": c["evicted"],
            "expired": c["expired"], "send_errors": c["send_errors"],
            "processing_time_us": self._percentiles(),
            "uptime_s": self._uptime if self._closed or self._started is None
            else time.monotonic() - self._started,
            "log": None if self._log is None else
            {"path": str(self._log.path), "rows": self._log.written
             + int(s[K.G_LOGPOS])},
            "server": self.pipeline.describe(),
        }

    # -- internals ---------------------------------------------------------------------------
    def _percentiles(self) -> dict:
        h = np.asarray(self._hist, dtype=np.int64)
        n = int(h.sum())
        out = {"count": n}
        if n == 0:
            return {**out, "p50": None, "p90": None, "p99": None, "p99.9": None, "max": None}
        cum = np.cumsum(h)
        for name, q in (("p50", 0.5), ("p90", 0.9), ("p99", 0.99), ("p99.9", 0.999)):
            b = int(np.searchsorted(cum, q * n))
            out[name] = 10.0 ** ((b + 0.5) / 100.0) / 1e3
        out["max"] = 10.0 ** ((int(np.nonzero(h)[0][-1]) + 1) / 100.0) / 1e3
        return out

    def _warm_up(self):
        """Compile (or load from cache) the kernel before the first datagram."""
        st, buf = self.pipeline.new_stream()
        req = np.array([1.0, 0.0, 0.0, 0.0, math.nan, 0.0])
        conf = self._conf.copy()
        conf[K.CF_LOG] = 0.0
        K.process_datagram(conf, st, buf, req, 1, np.zeros(K.REPLY_SIZE),
                           np.zeros((1, K.LOG_COLS)), np.zeros(K.STATS_SIZE))

    def _open(self, addr, now):
        streams = self._streams
        while len(streams) >= self.max_streams:
            streams.popitem(last=False)
            self.counts["evicted"] += 1
        sid = self.counts["streams"]
        self.counts["streams"] = sid + 1
        st, buf = self.pipeline.new_stream(sid)
        s = _Stream(st, buf, now, sid)
        streams[addr] = s
        if self._log is not None:
            self._log.names[sid] = (str(addr[0]), int(addr[1]))
        return s

    def _expire(self, now):
        streams = self._streams
        limit = now - int(self.idle_timeout * 1e9)
        while streams:
            addr, s = next(iter(streams.items()))
            if s.last >= limit:
                break
            del streams[addr]
            self.counts["expired"] += 1

    def _flush_log(self):
        n = int(self._stats[K.G_LOGPOS])
        self._log.flush(n, {s.id for s in self._streams.values()})
        self._stats[K.G_LOGPOS] = 0

    def _loop(self):
        sock = self._sock
        rbuf = bytearray(65536)  # larger than any UDP payload: nothing is truncated
        req = np.frombuffer(rbuf, dtype="<f8")
        reply = np.zeros(K.REPLY_SIZE)
        conf, stats = self._conf, self._stats
        logging = self._log is not None
        if logging:
            log_rows, cap = self._log.rows, self._log.capacity
        else:
            log_rows, cap = np.zeros((1, K.LOG_COLS)), 0
        streams = self._streams
        get, touch = streams.get, streams.move_to_end
        recv_into, sendto = sock.recvfrom_into, sock.sendto
        unpack = struct.Struct("<2d").unpack_from
        kernel = K.process_datagram
        clock = time.perf_counter_ns
        log10 = math.log10
        hist = self._hist
        top = _HIST_BINS - 1
        sweep_every = int(min(1.0, self.idle_timeout / 4) * 1e9)
        next_sweep = clock() + sweep_every
        c = self.counts
        datagrams = replies = n_len = n_count = n_ver = n_seq = 0
        try:
            while True:
                self._in_recv = True
                if self._stop:
                    break
                n, addr = recv_into(rbuf)
                self._in_recv = False
                if self._stop:
                    break
                t0 = clock()
                datagrams += 1
                if n < 16 or (n - 16) & 31:
                    n_len += 1
                    continue
                m = (n - 16) >> 5
                if m == 0 or m > 256:
                    n_count += 1
                    continue
                ver, seq = unpack(rbuf)
                if ver != 1.0:
                    n_ver += 1
                    continue
                if not (0.0 <= seq <= 9007199254740992.0) or not seq.is_integer():
                    n_seq += 1
                    continue
                s = get(addr)
                if s is None:
                    s = self._open(addr, t0)
                else:
                    touch(addr)
                    s.last = t0
                if logging and stats[K.G_LOGPOS] + m > cap:
                    self._flush_log()
                kernel(conf, s.st, s.buf, req, m, reply, log_rows, stats)
                try:
                    sendto(reply, addr)
                    replies += 1
                except OSError:
                    c["send_errors"] += 1
                if t0 > next_sweep:
                    self._expire(t0)
                    next_sweep = t0 + sweep_every
                dt = clock() - t0
                b = int(log10(dt) * 100.0) if dt > 0 else 0
                hist[b if b < top else top] += 1
        except _Stop:
            pass
        finally:
            self._in_recv = False
            c["datagrams"] += datagrams
            c["replies"] += replies
            c["version"] += n_ver
            c["sequence"] += n_seq
            c["count"] += n_count
            c["length"] += n_len
