"""Command line (design.md section 5): parse, build objects, call the API.

Bad input exits with code 2 and one line on stderr naming the file, key, row or column.
"""
from __future__ import annotations

import argparse
import json
import sys

from .errors import PalpateInputError

PROG = "palpate"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Online recognition of environment properties "
                     "through bilateral control (simulate, list scenarios).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="simulate the bilateral system on a scenario")
    sim.add_argument("scenario", help="a TOML file or a preset name (see 'palpate scenarios')")
    sim.add_argument("--set", dest="overrides", action="append", default=[],
                     metavar="KEY=VALUE", help="override a scenario key, e.g. "
                     "--set environment.stiffness=2e3 (repeatable)")
    sim.add_argument("-o", "--output", metavar="RUN", help="write the signals to RUN.parquet, "
                     "RUN.csv or RUN.tsv")
    sim.add_argument("--figures", metavar="DIR", help="write figures (PNG) into DIR")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    sim.add_argument("--no-progress", action="store_true", help="never show a progress bar")

    sc = sub.add_parser("scenarios", help="list the built-in presets, one line each")
    sc.add_argument("--show", metavar="NAME", help="print a preset (all keys) as TOML")
    return parser


def _parse_overrides(items: list[str]) -> dict:
    from .scenario import parse_value
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise PalpateInputError(f"--set {item!r}: expected KEY=VALUE, e.g. "
                                    "environment.stiffness=2e3")
        out[key.strip()] = parse_value(value.strip())
    return out


def _cmd_simulate(args) -> int:
    from pathlib import Path

    from .scenario import load_scenario
    from .simulation import simulate

    overrides = _parse_overrides(args.overrides)
    scenario = load_scenario(args.scenario, overrides)
    out = Path(args.output) if args.output else None
    if out is not None:
        from .io import _format_of
        _format_of(out)
        if not out.parent.exists():
            raise PalpateInputError(f"{out}: directory {out.parent} does not exist")
    run = simulate(scenario, progress=False if args.no_progress else None)
    if out is not None:
        from .io import write_signals
        write_signals(out, run.signals,
                      metadata={"scenario": scenario.to_dict(), "summary": run.summary})
    if args.figures:
        from . import plots
        plots.write_run_figures(run, args.figures)
    if args.json:
        from .io import json_default
        json.dump(run.summary, sys.stdout, default=json_default)
        sys.stdout.write("\n")
    elif out is None:
        s = run.summary
        est = s["estimate"]
        print(f"{s['scenario']}: {s['steps']} steps; contact at "
              f"{s['contact']['time']} s, {s['contact']['position']} m; "
              f"k={est['stiffness']:.6g} lambda={est['damping']:.6g} n={est['exponent']:.6g}")
    return 0


def _cmd_scenarios(args) -> int:
    from .scenario import load_scenario, presets
    if args.show:
        print(load_scenario(args.show).to_toml(), end="")
        return 0
    items = presets()
    width = max(len(n) for n in items)
    for name, desc in items.items():
        print(f"{name:<{width}}  {desc}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "simulate":
            return _cmd_simulate(args)
        return _cmd_scenarios(args)
    except PalpateInputError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"{PROG}: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
