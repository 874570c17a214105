"""``palpate db list|show|export|import|delete DB``: the haptic database (docs/database.md).

DB is a SQLite file or ``postgresql://...``.  Entries are named by id or by name.
"""
from __future__ import annotations

import math

from .common import print_json


def register(sub) -> None:
    db = sub.add_parser("db", help="list, show, export, import or delete entries of a haptic "
                        "database")
    actions = db.add_subparsers(dest="action", required=True,
                                parser_class=sub._parser_class)
    ls = actions.add_parser("list", help="one line per entry (--json: a list)")
    ls.add_argument("db", metavar="DB", help="a SQLite file or postgresql://...")
    ls.add_argument("--tag", help="only entries with this tag")
    ls.add_argument("--json", action="store_true", help="print a JSON list on stdout")
    show = actions.add_parser("show", help="everything stored about an entry")
    show.add_argument("db", metavar="DB")
    show.add_argument("entry", metavar="ENTRY", help="id or name")
    show.add_argument("--json", action="store_true")
    ex = actions.add_parser("export", help="write entries and their signals as one portable "
                            "file (a zip that 'palpate db import' reads)")
    ex.add_argument("db", metavar="DB")
    ex.add_argument("entries", metavar="ENTRY", nargs="+", help="ids or names")
    ex.add_argument("-o", "--output", metavar="FILE", required=True,
                    help="the export file (e.g. soft-tissue.palpate.zip)")
    ex.add_argument("--json", action="store_true")
    im = actions.add_parser("import", help="add the entries of an export file")
    im.add_argument("db", metavar="DB")
    im.add_argument("file", metavar="FILE")
    im.add_argument("--json", action="store_true")
    rm = actions.add_parser("delete", help="delete entries (and signal files nothing else "
                            "references)")
    rm.add_argument("db", metavar="DB")
    rm.add_argument("entries", metavar="ENTRY", nargs="+", help="ids or names")
    rm.add_argument("--json", action="store_true")
    db.set_defaults(func=run)


def _fmt(x) -> str:
    return "nan" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.6g}"


def run(args) -> int:
    from ...database import open_database
    create = args.action == "import"
    if create:  # a bad export file must not leave a new, empty database behind
        from ...database.store import read_export
        read_export(args.file)[0].close()
    with open_database(args.db, create=create) as db:
        if args.action == "list":
            entries = db.entries(tag=args.tag)
            if args.json:
                print_json([e.brief() for e in entries])
            else:
                for e in entries:
                    p = e.parameters
                    tags = f"  [{', '.join(e.tags)}]" if e.tags else ""
                    print(f"{e.id:>5}  {e.name}  {e.model}  k={_fmt(p['stiffness'])} "
                          f"damping={_fmt(p['damping'])} n={_fmt(p['exponent'])}{tags}")
        elif args.action == "show":
            e = db.get(args.entry)
            if args.json:
                print_json(e.to_json())
            else:
                p, sd = e.parameters, e.std
                print(f"entry {e.id}: {e.name} ({e.model}, {e.method}), created "
                      f"{e.created_at} by palpate {e.palpate_version}")
                for k in p:
                    print(f"  {k:<10} {_fmt(p[k])} ± {_fmt(sd.get(k))}"
                          + ("" if e.identifiable.get(k, True) else "  (not identifiable)"))
                print(f"  penetration {_fmt(e.penetration_range[0])}..."
                      f"{_fmt(e.penetration_range[1])} m, velocity "
                      f"{_fmt(e.velocity_range[0])}...{_fmt(e.velocity_range[1])} m/s")
                print(f"  contact at {_fmt(e.contact.get('time'))} s, "
                      f"{_fmt(e.contact.get('position'))} m; fit rmse {_fmt(e.fit.get('rmse'))}"
                      f" N, nrmse {_fmt(e.fit.get('nrmse'))}")
                s = e.source
                print(f"  source: {s.get('kind')} {s.get('path') or ''} sha256 {s.get('sha256')}")
                print(f"  signals: {e.signals_rows} rows, sha256 {e.signals_sha256}")
                for w in e.warnings:
                    print(f"  warning: {w}")
        elif args.action == "export":
            path = db.export(args.entries, args.output)
            if args.json:
                print_json({"output": str(path), "entries": [db.get(r).id for r in args.entries]})
            else:
                print(f"{path}: {len(args.entries)} entries")
        elif args.action == "import":
            entries = db.import_file(args.file)
            if args.json:
                print_json([e.brief() for e in entries])
            else:
                for e in entries:
                    print(f"imported {e.name} as entry {e.id}")
        elif args.action == "delete":
            targets = [db.get(r) for r in args.entries]  # all known before anything is deleted
            for e in targets:
                db.delete(e.id)
            if args.json:
                print_json({"deleted": [e.id for e in targets]})
            else:
                for e in targets:
                    print(f"deleted entry {e.id} ({e.name})")
    return 0


# -- shared by the commands that add entries (simulate, identify) --------------------------------
def add_store_options(parser) -> None:
    """``--store DB [--name N] [--tag T ...]``."""
    parser.add_argument("--store", metavar="DB", help="add the result as an entry of the "
                        "haptic database DB (SQLite file or postgresql://...)")
    parser.add_argument("--name", help="entry name (default: the recording's or scenario's)")
    parser.add_argument("--tag", dest="tags", action="append", default=[], metavar="T",
                        help="tag the entry (repeatable)")


def open_store(args):
    """Open the ``--store`` database before the work starts, so that a bad DB fails first."""
    if not getattr(args, "store", None):
        return None
    from ...database import open_database
    return open_database(args.store)


def store_result(db, args, obj) -> dict | None:
    """Store ``obj`` (a Run or an identification); the ``"stored"`` JSON or None."""
    if db is None:
        return None
    with db:
        e = db.store(obj, name=args.name, tags=args.tags)
    return {"id": e.id, "name": e.name, "db": db.name, "signals_sha256": e.signals_sha256}


def add_match_options(parser) -> None:
    """``--match DB [--top K]``."""
    parser.add_argument("--match", metavar="DB", help="rank the entries of the haptic database "
                        "DB by their force-space distance to this estimate (docs/database.md)")
    parser.add_argument("--top", type=int, metavar="K", help="only the K nearest entries")


def open_match(args):
    """Open the ``--match`` database (it must exist) before the work starts."""
    if not getattr(args, "match", None):
        return None
    if args.top is not None and args.top < 1:
        from ...errors import PalpateInputError
        raise PalpateInputError(f"--top {args.top}: must be at least 1")
    from ...database import open_database
    return open_database(args.match, create=False)


def match_result(db, args, obj, summary: dict) -> None:
    """Add ``"match"`` (nearest first) and ``"match_gap"`` to ``summary``."""
    if db is None:
        return
    from ...database import gap
    from ...database.entries import entry_from_identification
    with db:
        matcher = db.matcher()
    query, _ = entry_from_identification(obj, name="query")
    ranking = matcher.rank(query, top=args.top)
    summary["match"] = ranking
    summary["match_gap"] = gap(ranking)
