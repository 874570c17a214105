"""``palpate report RUN -o report.html``: one self-contained HTML report of a run."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("report", help="write a self-contained HTML report of a run or an "
                       "identification output")
    p.add_argument("run", help="a run or identification output (.parquet with its metadata, "
                   ".csv or .tsv)")
    p.add_argument("-o", "--output", metavar="HTML",
                   help="the report to write (default: RUN with the suffix .html)")
    p.add_argument("--title", help="title of the report")
    p.set_defaults(func=run)


def run(args) -> int:
    from ...errors import PalpateInputError
    from ...plots.report import write_report
    out = Path(args.output) if args.output else Path(args.run).with_suffix(".html")
    if out.suffix.lower() not in (".html", ".htm"):
        raise PalpateInputError(f"{out}: the report must be an .html file")
    write_report(args.run, out, title=args.title)
    print(out)
    return 0
