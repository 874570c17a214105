"""``palpate replay RECORDING --to HOST:PORT``: stream a recording into ``palpate serve``.

The recording is read by the readers of ``palpate identify``
(:func:`palpate.recordings.read_recording`, same column options); samples go out in datagrams of
``--batch`` samples, in real time (the recording's own time stamps), at ``--rate`` samples per
second, or, with ``--rate 0``, as fast as the server answers (one datagram in flight).  The replies
are written in sequence order.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from ...errors import PalpateInputError
from .common import print_json
from .identify import add_column_options
from ..._numbers import finite_or_none


def register(sub) -> None:
    p = sub.add_parser("replay", help="stream a recording into a palpate serve instance",
                       description="Send a recording's samples to 'palpate serve' over UDP "
                       "and write the replies (docs/serve.md).")
    p.add_argument("recording", help="CSV/TSV/.dat, Parquet or MATLAB .mat recording")
    add_column_options(p)
    p.add_argument("--to", required=True, metavar="HOST:PORT", help="the server's address")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="samples per second (default: real time, from the recording's time "
                        "stamps; 0: as fast as the server answers)")
    p.add_argument("--batch", type=int, default=1, metavar="M",
                   help="samples per datagram, 1..256 (default 1)")
    p.add_argument("--timeout", type=float, default=1.0, metavar="S",
                   help="seconds to wait for a reply (default 1)")
    p.add_argument("-o", "--output", metavar="REPLIES.csv",
                   help="write the replies (one row per datagram) to CSV, TSV or Parquet")
    p.add_argument("--json", action="store_true", help="print a summary as JSON on stdout")
    p.set_defaults(func=run)


def parse_address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    try:
        p = int(port)
    except ValueError:
        p = -1
    if not sep or not host or not 0 < p <= 65535:
        raise PalpateInputError(f"--to {text!r}: expected HOST:PORT, e.g. 127.0.0.1:47800")
    return host, p


def replay(t, x, v, f, address, *, rate=None, batch=1, timeout=1.0):
    """Send the samples to ``address``; return ``(replies (n_datagrams, 13) with NaN rows for
    missing replies, round-trip times in s (NaN for missing), elapsed s)``."""
    from ...service.client import EstimatorClient, encode_request
    from ...core.service.server import REPLY_SIZE
    n = t.shape[0]
    nd = (n + batch - 1) // batch
    replies = np.full((nd, REPLY_SIZE), np.nan)
    sent = np.zeros(nd)
    rtt = np.full(nd, np.nan)
    client = EstimatorClient(*address, timeout=timeout, blocking=rate == 0)

    def collect(r, now):
        if r is not None and 0 <= r.sequence < nd and math.isnan(rtt[r.sequence]):
            replies[r.sequence] = r
            rtt[r.sequence] = now - sent[r.sequence]

    start = time.perf_counter()
    with client:
        for k in range(nd):
            i, j = k * batch, min((k + 1) * batch, n)
            if rate is None:
                target = start + (t[i] - t[0])
            elif rate > 0:
                target = start + i / rate
            else:
                target = 0.0
            while True:  # wait for the send time, reading replies meanwhile
                left = target - time.perf_counter()
                if left <= 0:
                    break
                if left > 2e-3:
                    time.sleep(left - 1e-3)
                _drain(client, collect)
            data = encode_request(k, t[i:j], x[i:j], v[i:j], f[i:j])
            sent[k] = time.perf_counter()
            client.send_datagram(data)
            if rate == 0:
                try:
                    r = client.wait(k, timeout)
                except TimeoutError:
                    raise PalpateInputError(f"--to {address[0]}:{address[1]}: no reply within "
                                            f"{timeout} s to datagram {k}") from None
                except ConnectionRefusedError:
                    raise PalpateInputError(f"--to {address[0]}:{address[1]}: no server "
                                            "there") from None
                collect(r, time.perf_counter())
            else:
                _drain(client, collect)
        deadline = time.perf_counter() + timeout
        while np.isnan(rtt).any() and time.perf_counter() < deadline:
            import select
            select.select([client._sock], [], [], max(0.0, deadline - time.perf_counter()))
            _drain(client, collect)
    return replies, rtt, time.perf_counter() - start


def _drain(client, collect):
    """Collect every reply already received (never waits)."""
    from ...service.client import decode_reply
    sock, buf = client._sock, client._rbuf
    while True:
        try:
            n = sock.recv_into(buf)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            return
        if n == 104:
            collect(decode_reply(buf), time.perf_counter())


def run(args) -> int:
    from ...core.service.server import REPLY_NAMES
    from ...recordings.io import read_recording
    address = parse_address(args.to)
    if not 1 <= args.batch <= 256:
        raise PalpateInputError(f"--batch {args.batch}: must be in 1..256")
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate >= 0):
        raise PalpateInputError(f"--rate {args.rate}: must be a non-negative number of "
                                "samples per second")
    if not args.timeout > 0:
        raise PalpateInputError(f"--timeout {args.timeout}: must be positive (s)")
    out = None
    if args.output:
        from pathlib import Path
        from ...recordings.io import format_of
        out = Path(args.output)
        format_of(out)
        if not out.parent.is_dir():
            raise PalpateInputError(f"{out}: directory {out.parent} does not exist")
    rec = read_recording(args.recording, time=args.time, position=args.position,
                         force=args.force, velocity=args.velocity,
                         position_scale=args.position_scale, force_scale=args.force_scale)
    v = rec.v if rec.v is not None else np.full(rec.t.shape[0], np.nan)
    replies, rtt, elapsed = replay(rec.t, rec.x, v, rec.f, address, rate=args.rate,
                                   batch=args.batch, timeout=args.timeout)
    got = ~np.isnan(rtt)
    if out is not None:
        from ...recordings.io import write_signals
        write_signals(out, {name: replies[got, j] for j, name in enumerate(REPLY_NAMES)},
                      metadata={"replay": {"recording": str(args.recording), "to": args.to}})
    last = replies[got][-1] if got.any() else None
    summary = {
        "recording": str(args.recording), "to": f"{address[0]}:{address[1]}",
        "samples": int(rec.t.shape[0]), "datagrams": int(rtt.shape[0]),
        "replies": int(got.sum()), "missing": int((~got).sum()),
        "rejected": int(np.sum(replies[got, 2] == 2)),
        "velocity": "recording" if rec.v is not None else "server",
        "final": None if last is None else {name: finite_or_none(last[j]) for j, name in
                                            enumerate(REPLY_NAMES)},
        "rtt_us": _pct(rtt[got] * 1e6), "elapsed_s": elapsed,
    }
    if args.json:
        print_json(summary)
    else:
        fin = summary["final"]
        msg = f"replay: {summary['datagrams']} datagrams, {summary['replies']} replies, " \
              f"{summary['missing']} missing"
        if fin:
            msg += (f"; final status {int(fin['status'])}: k={fin['stiffness']:.6g} "
                    f"damping={fin['damping']:.6g} n={fin['exponent']:.6g}")
        sys.stderr.write(msg + "\n")
    return 0



def _pct(a):
    if a.size == 0:
        return None
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max())}
