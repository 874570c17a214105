"""``palpate simulate SCENARIO``: run the closed loop on a preset or a TOML scenario.

Everything that can be refused is refused before the first step (scenario keys, the output
path, the figures folder, the memory a run held in memory would need).  With ``-o`` the log is
streamed to the file block by block, so the run needs bounded memory whatever its length.  A
run that diverges keeps what it has: the output is written with ``"diverged"`` in its
summary (Parquet metadata), one line goes to stderr and the exit code is 3.
"""
from __future__ import annotations

import shutil
import sys

from ...errors import PalpateInputError
from .common import add_set_option, parse_overrides, print_json
from .db import add_store_options, open_store, store_result

#: Exit code of a run that diverged (docs/contracts.md, "Command line").
EXIT_DIVERGED = 3


def _memory(text: str) -> int:
    """``--max-memory`` value: bytes, or with a K/M/G/T suffix (powers of 1024)."""
    import argparse
    t = text.strip().upper().removesuffix("B").removesuffix("I")
    scale = 1
    if t and t[-1] in "KMGT":
        scale = 1024 ** ("KMGT".index(t[-1]) + 1)
        t = t[:-1]
    try:
        v = float(t)
    except ValueError:
        v = float("nan")
    if not (v > 0 and v * scale < 2**63):
        raise argparse.ArgumentTypeError(f"invalid size {text!r} (e.g. 4G, 512M, 1e9)")
    return int(v * scale)


def register(sub) -> None:
    sim = sub.add_parser("simulate", help="simulate the bilateral system on a scenario")
    sim.add_argument("scenario", help="a TOML file or a preset name (see 'palpate scenarios')")
    add_set_option(sim)
    sim.add_argument("-o", "--output", metavar="RUN", help="write the signals to RUN.parquet, "
                     "RUN.csv or RUN.tsv (streamed: any run length in bounded memory)")
    sim.add_argument("--figures", metavar="DIR", help="write figures (PNG) into DIR")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    sim.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    add_store_options(sim)
    sim.add_argument("--max-memory", type=_memory, metavar="SIZE",
                     help="memory budget of the signals held in memory (default: half the "
                     "available RAM), e.g. 2G")
    sim.set_defaults(func=run)


def _fmt(x, spec=".6g"):
    return "n/a" if x is None else format(x, spec)


def run(args) -> int:
    from ...recordings.io import SignalWriter, check_output_dir, check_output_path
    from ...scenario.schema import load_scenario
    from ...simulation.closed_loop import simulate
    from ...core.simulation import layout as L

    scenario = load_scenario(args.scenario, parse_overrides(args.overrides))
    out = None if args.output is None else check_output_path(args.output, "-o")
    figures = None if args.figures is None else check_output_dir(args.figures, "--figures")
    # the figures and the text line need the signals in memory; -o alone streams them
    db = open_store(args)
    keep = figures is not None or db is not None
    writer = None if out is None else SignalWriter(out, L.LOG_NAMES)
    created = None
    try:
        result = simulate(scenario, progress=False if args.no_progress else None,
                          sink=None if writer is None else writer.write, keep_signals=keep
                          if writer is not None else True, max_memory=args.max_memory)
        stored = store_result(db, args, result)
        if stored is not None:
            result.summary["stored"] = stored
        if figures is not None:
            from ... import plots
            if not figures.exists():
                created = figures
            plots.write_run_figures(result, figures)
        if writer is not None:
            try:
                writer.close(metadata={"scenario": scenario.to_dict(), "summary": result.summary})
            except OSError as exc:
                raise PalpateInputError(f"{out}: cannot write: {exc.strerror or exc}") from None
    except BaseException as exc:
        if writer is not None:
            writer.abort()
        if created is not None:
            shutil.rmtree(created, ignore_errors=True)
        if isinstance(exc, OSError) and not isinstance(exc, PalpateInputError):
            raise PalpateInputError(f"{getattr(exc, 'filename', None) or out}: cannot write: "
                                    f"{exc.strerror or exc}") from None
        raise
    s = result.summary
    if args.json:
        print_json(s)
    elif out is None:
        est = s["estimate"]
        c = s["contact"]
        print(f"{s['scenario']}: {s['steps']} steps; contact at {_fmt(c['time'])} s, "
              f"{_fmt(c['position'])} m; k={_fmt(est['stiffness'])} "
              f"lambda={_fmt(est['damping'])} n={_fmt(est['exponent'])}")
    for w in s.get("warnings", ()):
        sys.stderr.write(f"palpate: warning: {w}\n")
    if result.diverged is not None:
        from ...errors import describe_divergence
        sys.stderr.write(f"palpate: {describe_divergence(result.diverged)}; the run stops there"
                         + (f", {out} holds it up to there" if out is not None else "") + "\n")
        return EXIT_DIVERGED
    return 0
