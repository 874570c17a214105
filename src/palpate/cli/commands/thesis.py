"""``palpate thesis [--only ID] [-o DIR] [--json]``: reproduce the thesis' simulated figures."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("thesis", help="reproduce the thesis' simulated figures and tables, "
                       "side by side with the thesis' numbers")
    p.add_argument("--only", action="append", metavar="ID", default=[],
                   help="only this item, e.g. fig-7.15, 7.15, table-5.2 (repeatable)")
    p.add_argument("-o", "--output", metavar="DIR", default="thesis",
                   help="directory for the figures (PNG, SVG) and thesis.html "
                   "(default: ./thesis)")
    p.add_argument("--json", action="store_true",
                   help='print {"items": [...]} as JSON on stdout')
    p.set_defaults(func=run)


def run(args) -> int:
    from ...errors import PalpateInputError
    from ...thesis.items import normalise_id, run_items, write_html
    from .common import print_json
    for o in args.only:
        normalise_id(o)   # bad ids fail before any work
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise PalpateInputError(f"{out}: not a directory")
    if not out.parent.exists():
        raise PalpateInputError(f"{out}: directory {out.parent} does not exist")
    items = run_items(args.only or None, out)
    html = write_html(items, out / "thesis.html")
    if args.json:
        print_json({"items": [it.to_json() for it in items], "html": str(html)})
    else:
        for it in items:
            print(f"{it.id:14s} {'match ' if it.match else 'DIFFERS'}  {it.title}")
        print(html)
    return 0
