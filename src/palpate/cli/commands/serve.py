"""``palpate serve``: the UDP estimation service of docs/contracts.md, "Online estimation
service" (docs/serve.md)."""
from __future__ import annotations

import os
import sys

from .common import flag_wording, parse_overrides, print_json


def add_estimator_options(parser) -> None:
    """``--model``, ``--method``, ``--env-position | --contact``, ``--force-threshold`` and
    ``--set``: the estimator options shared with ``palpate identify``."""
    parser.add_argument("--model", choices=("kv", "hc"), default=None,
                        help="environment model: kv (Kelvin-Voigt) or hc (Hunt-Crossley, "
                             "default)")
    parser.add_argument("--method", default=None, metavar="NAME",
                        help="online estimator, as palpate identify (default: profile for hc, "
                             "kelvin-voigt for kv; any of palpate.estimation.recursive)")
    contact = parser.add_mutually_exclusive_group()
    contact.add_argument("--env-position", type=float, default=None, metavar="X",
                         help="known environment position (m); penetration = x - X")
    contact.add_argument("--contact", choices=("threshold",), default=None,
                         help="detect the contact by a force threshold (default)")
    parser.add_argument("--force-threshold", type=float, default=0.1, metavar="F",
                        help="contact force threshold (N, default 0.1)")
    parser.add_argument("--derivative-cutoff", type=float, default=None, metavar="RAD_S",
                        help="pseudo-derivative cutoff for samples sent with v = NaN "
                             "(rad/s; default 2 pi / (20 dt) from the first time step)")
    parser.add_argument("--set", "--option", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="estimator option, as palpate identify's "
                        "--option, e.g. --set forgetting_factor=0.999 (repeatable)")


def register(sub) -> None:
    p = sub.add_parser("serve", help="UDP estimation service for an external control loop",
                       description="Estimate the environment online for controllers that "
                       'stream their samples over UDP (docs/contracts.md, "Online estimation '
                       'service", docs/serve.md).')
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=47800,
                   help="UDP port (default 47800; 0 picks a free one, reported on stderr)")
    add_estimator_options(p)
    p.add_argument("--min-updates", type=int, default=20, metavar="N",
                   help="estimator updates in an episode before status 0 (default 20)")
    p.add_argument("--max-streams", type=int, default=64, metavar="N",
                   help="streams kept at once; the least recently used is evicted (default 64)")
    p.add_argument("--idle-timeout", type=float, default=60.0, metavar="S",
                   help="end a stream silent for S seconds (default 60)")
    p.add_argument("--log", metavar="RUN.parquet",
                   help="write every accepted sample and its reply to Parquet (at shutdown)")
    p.add_argument("--log-chunk-rows", type=int, default=32768, metavar="N",
                   help="log rows held in memory before a flush (default 32768)")
    p.add_argument("--json", action="store_true",
                   help="print the statistics as one JSON object on stdout at shutdown")
    p.set_defaults(func=run)


#: Parameter of :class:`palpate.service.StreamPipeline` -> its flag (for the errors).
FLAGS = {"model": "--model", "method": "--method", "env_position": "--env-position",
         "force_threshold": "--force-threshold", "derivative_cutoff": "--derivative-cutoff",
         "min_updates": "--min-updates", "options": "--set"}


def pipeline_from_args(args):
    from ...service.server import StreamPipeline
    with flag_wording(FLAGS):
        return StreamPipeline(args.model, args.method, env_position=args.env_position,
                              force_threshold=args.force_threshold,
                              derivative_cutoff=args.derivative_cutoff,
                              min_updates=getattr(args, "min_updates", 20),
                              options=parse_overrides(args.overrides))


def run(args) -> int:
    from ...errors import PalpateInputError
    from ...service.server import Server
    if args.log_chunk_rows < 256:
        raise PalpateInputError("--log-chunk-rows must be at least 256")
    pipeline = pipeline_from_args(args)
    server = Server(pipeline, args.host, args.port, max_streams=args.max_streams,
                    idle_timeout=args.idle_timeout, log=args.log,
                    log_chunk_rows=args.log_chunk_rows)
    host, port = server.address
    sys.stderr.write(f"palpate serve: listening on {host}:{port} ({pipeline.model}, "
                     f"{pipeline.method})\n")
    sys.stderr.flush()
    stats = server.serve(handle_signals=True)
    if args.json:
        print_json(stats)
    else:
        sys.stderr.write(f"palpate serve: {stats['datagrams']} datagrams, {stats['samples']} "
                         f"samples, {stats['replies']} replies, {stats['malformed']} malformed, "
                         f"{stats['rejected']} rejected, {stats['lost']} lost\n")
    # The log is complete and the statistics are out: end the process now.  Tearing down the
    # interpreter with the compiled kernels loaded takes 0.5-1 s, and SIGINT/SIGTERM must stop
    # the service within 1 s.  (The Python API, Server.serve(), never exits the process.)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
