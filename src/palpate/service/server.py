"""UDP estimation service: ``palpate serve`` (docs/contracts.md, "Online estimation
service", docs/serve.md).

A real-time controller streams its samples ``(t, x, v, f)`` in datagrams of little-endian
float64 and gets the estimates back, one 13-double reply per well-formed request.  Each sender
``(address, port)`` is a *stream* with its own estimator, contact detector and velocity
derivative.  The receive loop is compiled (:func:`palpate.core.service.server.serve_loop`): per
datagram it checks the request, finds the stream and runs
:func:`palpate.core.service.server.process_datagram` once for all its samples, then replies; Python
only comes in every 50 ms (signals, stop requests) and to flush the log.

* :class:`StreamPipeline` -- the per-stream processing (estimator from the ``identify``
  options, contact, derivative), for the server and for in-process use;
* :class:`Server` -- socket, stream table (LRU eviction at ``max_streams``, idle timeout),
  counters, processing-time histogram and the Parquet log.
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
import time
from pathlib import Path

import numpy as np

from ..core.numba_fastpaths import compiling
from ..core.service import server as K
from ..errors import PalpateInputError

__all__ = ["StreamPipeline", "Server", "estimator_for", "DEFAULT_HOST", "DEFAULT_PORT"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 47800


def estimator_for(model: str | None, method: str | None, options: dict | None = None):
    """``(model, estimator)`` of ``--model``/``--method``/``--set``, through the same code as
    ``palpate identify`` (:func:`palpate.identification.streaming.make_estimator`); option names
    may carry the ``estimator.`` prefix of the scenario keys.  ``model`` is "kv" or "hc".

    Parameters
    ----------
    model : str, optional
        ``kv`` or ``hc`` (default).
    method : str, optional
        Online estimator; default as ``palpate identify``.
    options : dict, optional
        Estimator options.

    Raises
    ------
    PalpateInputError
        Naming the model, method or option that is not allowed.
    """
    from ..identification.streaming import make_estimator
    if model is None:  # from the method, else Hunt-Crossley
        model = "kv" if method == "kelvin-voigt" else "hc"
    opts = {}
    for key, value in (options or {}).items():
        opts[key[len("estimator."):] if key.startswith("estimator.") else key] = value
    est = make_estimator(model, method, opts)
    return ("kv" if model in ("kv", "kelvin-voigt") else "hc"), est


def _kernel_arrays(est):
    """``(kind, prm, initial state, buffer)`` of a freshly built estimator, for the compiled
    per-datagram step: the RLS family of :mod:`palpate.estimation.recursive` (``kernel_arrays``) or
    the profile least squares of :mod:`palpate.estimation.profile_ls` (its prm, state and
    statistics)."""
    from ..estimation.profile_ls import HuntCrossleyProfileLS
    if isinstance(est, HuntCrossleyProfileLS):
        return K.EST_PROFILE, est._prm.copy(), est._state.copy(), est._stats.copy()
    state, prm, buf, _ = est.kernel_arrays
    return K.EST_RLS, prm.copy(), state.copy(), buf.copy()


def std_mode(est) -> int:
    """How :func:`palpate.core.service.server.parameter_std` reads an estimator's covariance.

    Parameters
    ----------
    est : palpate.estimation.Estimator
        An estimator of the RLS family.

    Returns
    -------
    int
        One of the ``STD_*`` codes of :mod:`palpate.core.service.layout`.
    """
    return {"kalman": K.STD_KALMAN, "double-stage": K.STD_DOUBLE_STAGE,
            "nlms": K.STD_NONE}.get(est.method, K.STD_GENERIC)


class StreamPipeline:
    """What the server does with one stream's samples, as one compiled call per block.

    Per sample: the velocity (the sender's, or the pseudo-derivative of the position where it
    sent NaN), the contact (``env_position`` known, or the force threshold of §5.1 on the
    stream's own samples), the penetration δ = x − x_contact (0 before contact) and one
    estimator update (:meth:`palpate.estimation.recursive.Estimator.update_many` on δ, v, f; the
    profile least squares solves once per block,
    :meth:`palpate.estimation.profile_ls.HuntCrossleyProfileLS.update_block`, with the same final
    estimate).

    Parameters
    ----------
    model : {"kv", "hc"} or None
        Environment model (default "hc" unless ``method`` is Kelvin-Voigt).
    method : str or None
        An estimator of :data:`palpate.estimation.recursive.ESTIMATORS` that fits the model
        (default :data:`palpate.identification.streaming.DEFAULT_METHODS`: kelvin-voigt, profile).
    env_position : float or None
        Known environment position (m); None: detect the contact by ``force_threshold``.
    force_threshold : float
        Contact force threshold (N, default 0.1): a press starts at the first sample with
        f >= threshold (its position is that press's contact position) and ends at the first
        sample with f < threshold / 2 (the release threshold of ``palpate identify``).
    derivative_cutoff : float or None
        Cutoff G of the pseudo-derivative for samples sent with v = NaN (rad/s); None (the
        default, as ``palpate identify``): 2π/(20 dt) from each episode's first step (the
        listing's 4000 rad/s at 10 kHz is G dt = 0.4).  Where the velocity is derived, x and
        f are delayed by the derivative's delay 1/G (linear interpolation) so that the
        regressors stay aligned.
    min_updates : int
        Estimator updates in the episode before the status becomes 0 (default 20, as
        :class:`palpate.identification.streaming.StreamingIdentifier`).
    options : dict
        Estimator options (``--set``), e.g. ``{"forgetting_factor": 0.999}``.
    """

    def __init__(self, model: str | None = None, method: str | None = None, *,
                 env_position: float | None = None, force_threshold: float = 0.1,
                 derivative_cutoff: float | None = None, min_updates: int = 20,
                 options: dict | None = None):
        from ..core.detection.layout import TH_NPARAMS
        from ..core.detection.params import threshold_params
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
            conf[K.CF_DET:K.CF_DET + TH_NPARAMS] = threshold_params(
                ft, -math.inf, release=0.5 * ft, release_samples=1, rearm=True)
        else:
            x = float(env_position)
            if not math.isfinite(x):
                raise PalpateInputError(f"--env-position {env_position!r}: must be finite (m)")
            conf[K.CF_MODE] = K.CONTACT_KNOWN
            conf[K.CF_ENV] = x
        g = 0.0 if derivative_cutoff is None else float(derivative_cutoff)
        if derivative_cutoff is not None and not (math.isfinite(g) and g > 0):
            raise PalpateInputError(f"--derivative-cutoff {derivative_cutoff!r}: must be "
                                    "positive (rad/s)")
        conf[K.CF_GPD] = g
        if int(min_updates) != min_updates or min_updates < 0:
            raise PalpateInputError(f"--min-updates {min_updates!r}: must be a non-negative "
                                    "integer")
        conf[K.CF_MINUPD] = float(min_updates)
        kind, prm, state, buf = _kernel_arrays(self.estimator)
        conf[K.CF_KIND] = kind
        rls_family = kind == K.EST_RLS  # (the profile least squares has no theta of its own)
        conf[K.CF_LOGPAR] = 1.0 if rls_family and self.estimator.log_parameterised else 0.0
        conf[K.CF_STDMODE] = std_mode(self.estimator)
        conf[K.CF_EST:K.CF_EST + prm.size] = prm
        conf[K.CF_EST0:K.CF_EST0 + state.size] = state  # initial state, restored by a reset
        self.conf = conf
        self.env_position = env_position
        self.force_threshold = float(force_threshold)
        self.derivative_cutoff = derivative_cutoff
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
        """Fresh ``(state, buffer)`` arrays of one stream.

        Parameters
        ----------
        stream_id : int
            Id of the stream.
        """
        st = self._template.copy()
        st[K.SV_ID] = stream_id
        return st, np.zeros(self._buf_shape)

    def run(self, t, x, v, f, *, log: bool = False):
        """Process all samples as one episode in one kernel call (the in-process twin of a
        stream); returns the final :class:`~palpate.service.client.Reply`, and with ``log=True``
        also the per-sample log columns (:data:`palpate.core.service.server.LOG_NAMES`).

        Parameters
        ----------
        t : float or array_like
            Sample time (s).
        x : float or array_like
            Position (m).
        v : float or array_like
            Velocity (m/s); NaN lets the server derive it.
        f : float or array_like
            Contact force (N).
        log : bool
            Also return the per-sample log columns.
        """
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

def _key_address(keys: np.ndarray) -> tuple[list, np.ndarray, np.ndarray]:
    """Sender keys ``(IPv4 << 16) | port`` -> (distinct dotted addresses, index of each key
    into them, ports)."""
    keys = keys.astype(np.int64)
    uniq, inv = np.unique(keys >> 16, return_inverse=True)
    names = [".".join(str((u >> s) & 255) for s in (24, 16, 8, 0)) for u in uniq.tolist()]
    return names, inv.astype(np.int32), (keys & 0xFFFF).astype(np.int32)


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
        # load pyarrow's numpy conversion (it imports pandas, ~0.5 s) now, not at shutdown
        import pyarrow as pa
        import pyarrow.parquet  # noqa: F401
        pa.array(np.zeros(1))
        self.capacity = int(chunk_rows)
        self.rows = np.zeros((self.capacity, K.LOG_COLS))
        self.written = 0
        self.info = pipeline_info
        self._writer = None
        self._schema = None

    def _table(self, n):
        import pyarrow as pa
        a = self.rows[:n]
        names, index, port = _key_address(a[:, K.L_KEY])
        address = pa.DictionaryArray.from_arrays(pa.array(index, pa.int32()),
                                                 pa.array(names, pa.string()))
        cols = {"stream": a[:, K.L_STREAM].astype(np.int64),
                "address": address, "port": port,
                "episode": a[:, K.L_EPISODE].astype(np.int64),
                "sequence": a[:, K.L_SEQ].astype(np.int64)}
        for j in range(K.L_T, K.L_KEY):
            name = K.LOG_NAMES[j]
            if name == "status":
                cols[name] = a[:, j].astype(np.int8)
            elif name == "in_contact":
                cols[name] = a[:, j] != 0.0
            else:
                cols[name] = a[:, j].copy()
        return pa.table(cols)

    def flush(self, n):
        """Write the first ``n`` rows of the chunk as one row group."""
        import pyarrow.parquet as pq
        if n == 0 and self._writer is not None:
            return
        table = self._table(n)
        if self._writer is None:
            from ..recordings.io import json_default
            table = table.replace_schema_metadata(
                {"palpate": json.dumps({"serve": self.info}, default=json_default)})
            self._schema = table.schema
            self._writer = pq.ParquetWriter(self.tmp, self._schema)
        else:
            table = table.cast(self._schema)
        if n:
            self._writer.write_table(table)
        self.written += n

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


# ============================================================================ the server

class Server:
    """The UDP estimation service.

    The socket is bound by the constructor (a busy port raises :class:`PalpateInputError`);
    :meth:`serve` runs the receive loop until :meth:`stop` (any thread) or, with
    ``handle_signals=True`` in the main thread, SIGINT/SIGTERM; it returns :meth:`statistics`.

    The loop itself is compiled (:func:`palpate.core.service.server.serve_loop`, without the GIL):
    receive, check, look up the stream, process, reply, for every datagram; it comes back to
    Python at least every 50 ms (signals, stop requests) and when the log chunk is full.

    Parameters
    ----------
    pipeline : StreamPipeline
        Estimator, contact and derivative configuration of every stream.
    host, port : str, int
        IPv4 address to bind (port 0: any free port; see :attr:`address`).
    max_streams : int
        Streams kept at once; a new sender beyond this evicts the least recently used one.
    idle_timeout : float
        A stream silent for this long (s) is ended.
    log : path or None
        Parquet log of every accepted sample and the reply sent for it.
    log_chunk_rows : int
        Log rows kept in memory before they are flushed as a Parquet row group.
    receive_buffer : int
        Socket receive buffer (bytes; capped by the system's ``net.core.rmem_max``).
    """

    def __init__(self, pipeline: StreamPipeline, host: str = DEFAULT_HOST,
                 port: int = DEFAULT_PORT, *, max_streams: int = 64, idle_timeout: float = 60.0,
                 log: str | Path | None = None, log_chunk_rows: int = 32768,
                 receive_buffer: int = 4 << 20):
        from numba import types
        from numba.typed import Dict
        if int(max_streams) != max_streams or not 1 <= max_streams <= 1_000_000:
            raise PalpateInputError(f"--max-streams {max_streams!r}: must be an integer in "
                                    "1..1000000")
        if not (idle_timeout > 0 and math.isfinite(idle_timeout)):
            raise PalpateInputError(f"--idle-timeout {idle_timeout!r}: must be positive (s)")
        if not 0 <= int(port) <= 65535:
            raise PalpateInputError(f"--port {port!r}: must be in 0..65535")
        if int(log_chunk_rows) < K.MAX_SAMPLES:
            raise PalpateInputError(f"--log-chunk-rows {log_chunk_rows!r}: must be at least "
                                    f"{K.MAX_SAMPLES}")
        self.pipeline = pipeline
        self.max_streams = int(max_streams)
        self.idle_timeout = float(idle_timeout)
        self._log = _Log(log, pipeline.describe(), log_chunk_rows) if log is not None else None
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(receive_buffer))
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("ll", 0, 50000))
            sock.bind((host, int(port)))
        except (socket.gaierror, OSError) as exc:
            sock.close()
            if self._log is not None:
                self._log.abort()
            if isinstance(exc, socket.gaierror):
                raise PalpateInputError(f"--host {host!r}: {exc.strerror}") from None
            if exc.errno == errno.EADDRINUSE:
                raise PalpateInputError(f"--port {port}: address {host}:{port} is already in "
                                        "use") from None
            raise PalpateInputError(f"cannot listen on {host}:{port}: {exc.strerror}") from None
        self._sock = sock
        self.address = sock.getsockname()[:2]
        conf = pipeline.conf.copy()
        conf[K.CF_LOG] = 1.0 if self._log is not None else 0.0
        self._conf = conf
        S = self.max_streams
        self._ctl = np.zeros(K.CTL_SIZE, dtype=np.int64)
        self._ctl[K.CT_MAX_STREAMS] = S
        self._ctl[K.CT_IDLE_NS] = int(self.idle_timeout * 1e9)
        self._ctl[K.CT_TICK_NS] = 50_000_000
        self._ctl[K.CT_PENDING] = -1
        self._ctl[K.CT_SWEEP_NS] = int(min(1.0, self.idle_timeout / 4) * 1e9)
        self._ctl[K.CT_LOG_CAP] = self._log.capacity if self._log is not None else 0
        self._index = Dict.empty(key_type=types.int64, value_type=types.int64)
        self._keys = np.zeros(S, dtype=np.int64)
        self._used = np.zeros(S, dtype=np.int64)
        self._seen = np.zeros(S, dtype=np.int64)
        self._active = np.zeros(S, dtype=np.int64)
        self._states = np.zeros((S, K.STREAM_SIZE))
        self._bufs = np.zeros((S,) + tuple(pipeline._buf_shape))
        self._req = np.zeros(65536 // 8)  # larger than any UDP payload: nothing is truncated
        self._addr = np.zeros(16, dtype=np.uint8)
        self._alen = np.zeros(1, dtype=np.uint32)
        self._reply = np.zeros(K.REPLY_SIZE)
        self._log_rows = self._log.rows if self._log is not None else np.zeros((1, K.LOG_COLS))
        self._stats = np.zeros(K.SERVER_STATS_SIZE)
        self._hist = np.zeros(K.HIST_BINS, dtype=np.int64)
        self._ts = np.zeros(2, dtype=np.int64)
        self._stop = False
        self._started = None
        self._uptime = 0.0
        self._running = False
        self._warm_up()

    # -- public ------------------------------------------------------------------------------
    @property
    def streams(self) -> list[tuple[str, int]]:
        """Addresses ``(host, port)`` of the live streams, least recently used first."""
        live = np.nonzero(self._active)[0]
        live = live[np.argsort(self._used[live])]
        names, index, port = _key_address(self._keys[live])
        return [(names[i], int(p)) for i, p in zip(index.tolist(), port.tolist())]

    def stop(self) -> None:
        """Ask :meth:`serve` to return (safe from any thread and from a signal handler)."""
        self._stop = True
        self._ctl[K.CT_STOP] = 1
        with contextlib.suppress(OSError):  # wake the blocking receive at once
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.sendto(b"", ("127.0.0.1" if self.address[0] == "0.0.0.0" else
                               self.address[0], self.address[1]))

    def serve(self, handle_signals: bool = False) -> dict:
        """Run the receive loop until stopped; finish the log; return the statistics.

        Parameters
        ----------
        handle_signals : bool
            Stop on SIGINT and SIGTERM (main thread only).
        """
        old = {}
        if handle_signals:
            def handler(signum, frame):
                self._stop = True
                self._ctl[K.CT_STOP] = 1
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, handler)
        self._started = time.monotonic()
        self._running = True
        try:
            self._run()
            if self._log is not None:
                self._log.close(int(self._stats[K.G_LOGPOS]))
        except BaseException:
            if self._log is not None:
                self._log.abort()
            raise
        finally:
            self._running = False
            self._uptime = time.monotonic() - self._started
            for sig, h in old.items():
                signal.signal(sig, h)
            self._sock.close()
        if self._log is not None:
            self._stats[K.G_LOGPOS] = 0  # flushed into the file by close
        return self.statistics()

    def statistics(self) -> dict:
        """Counters (docs/serve.md): datagrams, samples, replies, malformed and rejected
        (totals and per category), lost, streams, evicted, expired, processing time."""
        s = self._stats
        mal = {"length": int(s[K.G_MAL_LENGTH]), "count": int(s[K.G_MAL_COUNT]),
               "version": int(s[K.G_MAL_VERSION]), "sequence": int(s[K.G_MAL_SEQUENCE])}
        rej = {"non_finite": int(s[K.G_REJ_NON_FINITE]), "time_order": int(s[K.G_REJ_TIME])}
        return {
            "address": f"{self.address[0]}:{self.address[1]}",
            "datagrams": int(s[K.G_DATAGRAMS]), "samples": int(s[K.G_SAMPLES]),
            "replies": int(s[K.G_REPLIES]), "accepted": int(s[K.G_ACCEPTED]),
            "malformed": sum(mal.values()), "malformed_categories": mal,
            "rejected": sum(rej.values()), "rejected_categories": rej,
            "lost": int(s[K.G_LOST]), "streams": int(s[K.G_STREAMS]),
            "active_streams": int(self._active.sum()), "evicted": int(s[K.G_EVICTED]),
            "expired": int(s[K.G_EXPIRED]), "send_errors": int(s[K.G_SEND_ERRORS]),
            "processing_time_us": self._percentiles(),
            "uptime_s": (time.monotonic() - self._started) if self._running
            else self._uptime,
            "log": None if self._log is None else
            {"path": str(self._log.path), "rows": self._log.written + int(s[K.G_LOGPOS])},
            "server": self.pipeline.describe(),
        }

    # -- internals ---------------------------------------------------------------------------
    def _percentiles(self) -> dict:
        h = self._hist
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

    @compiling()  # palpate's compile scope (numba's fast paths)
    def _warm_up(self):
        """Compile (or load from the cache) the kernels before the first datagram."""
        st, buf = self.pipeline.new_stream()
        req = np.array([1.0, 0.0, 0.0, 0.0, math.nan, 0.0])
        conf = self._conf.copy()
        conf[K.CF_LOG] = 0.0
        K.process_datagram(conf, st, buf, req, 1, np.zeros(K.REPLY_SIZE),
                           np.zeros((1, K.LOG_COLS)), np.zeros(K.STATS_SIZE))
        ctl = self._ctl.copy()
        ctl[K.CT_STOP] = 1
        ctl[K.CT_PENDING] = 0  # returns at once: no receive
        self._call(ctl, np.zeros(K.SERVER_STATS_SIZE))

    def _call(self, ctl, stats):
        return K.serve_loop(self._sock.fileno(), ctl, self._conf, self.pipeline._template,
                            self._index, self._keys, self._used, self._seen, self._active,
                            self._states, self._bufs, self._req, self._addr, self._alen,
                            self._reply, self._log_rows, stats, self._hist, self._ts)

    def _run(self):
        ctl, stats = self._ctl, self._stats
        while not self._stop:
            code = self._call(ctl, stats)
            if code == K.RET_LOG_FULL:
                self._log.flush(int(stats[K.G_LOGPOS]))
                stats[K.G_LOGPOS] = 0
            elif code == K.RET_STOP:
                break
