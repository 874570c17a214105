"""``palpate simulate SCENARIO``: run the closed loop on a preset or a TOML scenario."""
from __future__ import annotations

from pathlib import Path

from ..errors import PalpateInputError
from .common import add_set_option, parse_overrides, print_json
from .db import add_store_options, open_store, store_result


def register(sub) -> None:
    sim = sub.add_parser("simulate", help="simulate the bilateral system on a scenario")
    sim.add_argument("scenario", help="a TOML file or a preset name (see 'palpate scenarios')")
    add_set_option(sim)
    sim.add_argument("-o", "--output", metavar="RUN", help="write the signals to RUN.parquet, "
                     "RUN.csv or RUN.tsv")
    sim.add_argument("--figures", metavar="DIR", help="write figures (PNG) into DIR")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    sim.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    add_store_options(sim)
    sim.set_defaults(func=run)


def run(args) -> int:
    from ..scenario import load_scenario
    from ..simulation import simulate

    scenario = load_scenario(args.scenario, parse_overrides(args.overrides))
    out = Path(args.output) if args.output else None
    if out is not None:
        from ..io import _format_of
        _format_of(out)
        if not out.parent.exists():
            raise PalpateInputError(f"{out}: directory {out.parent} does not exist")
    db = open_store(args)
    result = simulate(scenario, progress=False if args.no_progress else None)
    stored = store_result(db, args, result)
    if stored is not None:
        result.summary["stored"] = stored
    if out is not None:
        from ..io import write_signals
        write_signals(out, result.signals,
                      metadata={"scenario": scenario.to_dict(), "summary": result.summary})
    if args.figures:
        from .. import plots
        plots.write_run_figures(result, args.figures)
    if args.json:
        print_json(result.summary)
    elif out is None:
        s = result.summary
        est = s["estimate"]
        print(f"{s['scenario']}: {s['steps']} steps; contact at "
              f"{s['contact']['time']} s, {s['contact']['position']} m; "
              f"k={est['stiffness']:.6g} lambda={est['damping']:.6g} n={est['exponent']:.6g}")
    return 0
