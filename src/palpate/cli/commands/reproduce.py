"""``palpate reproduce DB ENTRY``: render a stored environment to the master.

The master (same plant, DOB, RFOB and acceleration-based control as the closed loop, same
scenario keys) pushes against the stored model, rendered through a virtual slave and the
bilateral coupling (``--rendering bilateral``, default) or at the master's own penetration past
the stored contact position (``--rendering direct``).  With a simulated source run, ``--json``
reports the fidelity (:func:`palpate.database.reproduction.fidelity`).
"""
from __future__ import annotations

from pathlib import Path

from ...errors import PalpateInputError
from .common import add_set_option, parse_overrides, print_json


def register(sub) -> None:
    rp = sub.add_parser("reproduce", help="reproduce a stored environment to the operator "
                        "(the master against the stored model)")
    rp.add_argument("db", metavar="DB", help="a SQLite file or postgresql://...")
    rp.add_argument("entry", metavar="ENTRY", help="entry id or name")
    rp.add_argument("--operator", metavar="PROFILE", help="operator profile: appendix-a, "
                    "constant, sine, ramp, from-file, piecewise (default: the source run's)")
    rp.add_argument("--rendering", metavar="R", default="bilateral",
                    help="bilateral (default): the model touched by a virtual slave that "
                    "follows the master through the bilateral controller, as in "
                    "teleoperation; direct: the model at the master's own penetration")
    add_set_option(rp)
    rp.add_argument("-o", "--output", metavar="RUN", help="write the signals to RUN.parquet, "
                    "RUN.csv or RUN.tsv")
    rp.add_argument("--figures", metavar="DIR", help="write reproduction.png into DIR")
    rp.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    rp.set_defaults(func=run)


def run(args) -> int:
    from ...database import open_database
    from ...database.reproduction import reproduce
    out = Path(args.output) if args.output else None
    if out is not None:
        from ...recordings.io import format_of
        format_of(out)
        if not out.parent.exists():
            raise PalpateInputError(f"{out}: directory {out.parent} does not exist")
    if args.figures and not Path(args.figures).parent.exists():
        raise PalpateInputError(f"{args.figures}: directory {Path(args.figures).parent} does "
                                "not exist")
    with open_database(args.db, create=False) as db:
        entry = db.get(args.entry)
        source = db.source_signals(entry)
    rep = reproduce(entry, source, operator=args.operator,
                    overrides=parse_overrides(args.overrides), rendering=args.rendering)
    if out is not None:
        from ...recordings.io import write_signals
        write_signals(out, rep.signals, metadata={"scenario": rep.scenario.to_dict(),
                                                  "summary": rep.summary})
    if args.figures:
        fig_dir = Path(args.figures)
        fig_dir.mkdir(exist_ok=True)
        from ...recordings.io import atomic_path
        fig = rep.plot()
        with atomic_path(fig_dir / "reproduction.png") as tmp:
            fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight")
        rep.summary["figures"] = [str(fig_dir / "reproduction.png")]
    if args.json:
        print_json(rep.summary)
    else:
        s = rep.summary
        fid = s["fidelity"]
        line = (f"entry {entry.id} ({entry.name}) reproduced ({s['rendering']} rendering): "
                f"max penetration "
                f"{s['max_penetration']} m, max force {s['max_force']} N")
        if fid:
            line += (f"; fidelity: force nrmse {_pct(fid['force_nrmse'])}, penetration "
                     f"nrmse {_pct(fid['penetration_error'])}")
        print(line)
        for w in s["warnings"]:
            print(f"warning: {w}")
    if "diverged" in rep.summary:
        d = rep.summary["diverged"]
        import sys
        sys.stderr.write(f"palpate: the reproduction diverged at t={d['time']} s (step "
                         f"{d['step']}, {d['signal']}); kept up to there\n")
        return 3
    return 0


def _pct(x) -> str:
    return "n/a" if x is None else f"{x:.3%}"
