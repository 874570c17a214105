"""``palpate sweep SPEC.toml -o RESULTS.parquet``: a study over scenario grids and seeds."""
from __future__ import annotations

import re
from pathlib import Path

from ...errors import PalpateInputError
from .common import print_json


def register(sub) -> None:
    sw = sub.add_parser("sweep", help="run a sweep over scenario grids and seeds "
                        "(docs/sweep.md); --list shows the preset studies")
    sw.add_argument("spec", nargs="?", help="a sweep spec TOML or a preset study name")
    sw.add_argument("-o", "--output", metavar="RESULTS",
                    help="results table (.parquet); resumable: the same command again runs "
                    "only the missing runs")
    sw.add_argument("--workers", type=int, metavar="N",
                    help="worker processes (default: one per core)")
    sw.add_argument("--scheduler", metavar="ADDRESS",
                    help="tcp://host:port of a running Dask scheduler, or 'local' for an "
                    "in-process Dask LocalCluster")
    sw.add_argument("--keep-signals", metavar="DIR",
                    help="write every run's signals to DIR/RUN_ID.parquet")
    sw.add_argument("--figures", metavar="DIR", help="write the study's figures (PNG) to DIR")
    sw.add_argument("--batch", type=int, metavar="N", help="runs per task (default: automatic)")
    sw.add_argument("--json", action="store_true", help="print what the sweep did as JSON")
    sw.add_argument("--list", action="store_true", help="list the preset studies")
    sw.add_argument("--show", metavar="STUDY", help="print a preset study's TOML (to copy and "
                    "edit)")
    sw.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    sw.set_defaults(func=run)


def _check_scheduler(address: str) -> None:
    if address == "local":
        return
    if not re.fullmatch(r"(tcp|tls|inproc|ucx|ws|wss)://[^\s/]+(:\d+)?/?", address):
        raise PalpateInputError(f"--scheduler {address!r}: expected 'local' or an address "
                                "such as tcp://127.0.0.1:8786")


def run(args) -> int:
    from ...studies import load_spec, studies, sweep

    if args.show:
        from ...studies.spec import study_text
        print(study_text(args.show), end="")
        return 0
    if args.list:
        items = studies()
        width = max(len(n) for n in items)
        for name, desc in items.items():
            print(f"{name:<{width}}  {desc}")
        return 0
    if not args.spec:
        raise PalpateInputError("sweep: give a SPEC (a TOML file or a study, see "
                                "'palpate sweep --list')")
    if args.workers is not None and args.workers < 1:
        raise PalpateInputError(f"--workers {args.workers}: must be >= 1")
    if args.batch is not None and args.batch < 1:
        raise PalpateInputError(f"--batch {args.batch}: must be >= 1")
    if args.scheduler:
        _check_scheduler(args.scheduler)
    if args.output is None:
        raise PalpateInputError("sweep: give the results table with -o RESULTS.parquet")
    out = Path(args.output)
    if out.suffix.lower() not in (".parquet", ".pq"):
        raise PalpateInputError(f"{out}: the results table is written as Parquet (.parquet)")
    if not out.parent.is_dir():
        raise PalpateInputError(f"{out}: directory {out.parent} does not exist")
    for opt, d in (("--figures", args.figures), ("--keep-signals", args.keep_signals)):
        if d is not None and Path(d).exists() and not Path(d).is_dir():
            raise PalpateInputError(f"{opt} {d}: exists and is not a directory")
    spec = load_spec(args.spec)            # every key, range and metric, before any run
    stats: dict = {}
    df = sweep(spec, out, workers=args.workers, scheduler=args.scheduler,
               keep_signals=args.keep_signals, batch=args.batch,
               progress=False if args.no_progress else None, stats=stats)
    figures = []
    if args.figures:
        from ...studies.figures import write_figures
        figures = [str(p) for p in write_figures(df, spec, args.figures)]
    executor = f"dask {args.scheduler}" if args.scheduler else "local"
    if args.json:
        print_json({"spec": spec.name, "output": str(out), "executor": executor,
                    "workers": args.workers, **stats, "figures": figures})
    else:
        print(f"{spec.name}: {stats['runs']} runs ({stats['reused']} done before, "
              f"{stats['ran']} now; {stats['ok']} ok, {stats['failed']} failed) in "
              f"{stats['elapsed']:.1f} s -> {out}")
    return 0
