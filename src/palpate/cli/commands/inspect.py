"""``palpate inspect FILE [--json]``: what a recording holds."""
from __future__ import annotations

from .common import print_json


def register(sub) -> None:
    p = sub.add_parser("inspect", help="list the columns or variables of a recording, their "
                       "shapes, units, sampling rate and NaN counts")
    p.add_argument("file", help="CSV/TSV/.dat, Parquet or MATLAB .mat file")
    p.add_argument("--json", action="store_true", help="print the description as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from ...recordings.io import inspect_file
    d = inspect_file(args.file)
    if args.json:
        print_json(d)
        return 0
    print(f"{d['path']}: {d['format']}")
    for m in d.get("metadata") or []:
        print(f"  metadata: {m}")
    rows = d.get("columns") or d.get("variables") or []
    for r in rows:
        name = r.get("name", r.get("path"))
        idx = f"[{r['index']}] " if "index" in r else ""
        unit = f" ({r['unit']})" if r.get("unit") and r["unit"] not in str(name) else ""
        shape = "x".join(str(s) for s in r.get("shape", [])) or "scalar"
        extra = ""
        if "value" in r:
            extra = f" = {r['value']:.6g}"
        elif r.get("type") == "float64":
            mn, mx = r.get("min"), r.get("max")
            extra = (f"  min {mn:.6g} max {mx:.6g}" if mn is not None else "") + \
                    f"  NaN {r.get('nan', 0)}" + (f"  inf {r['inf']}" if r.get("inf") else "")
        elif r.get("type"):
            extra = f"  {r['type']}"
        print(f"  {idx}{name}{unit}: {shape}{extra}")
    tm = d.get("time")
    if tm:
        print(f"  time {tm['column']}: {tm['samples']} samples, {tm['sample_rate']:.6g} Hz "
              f"(jitter {tm['jitter']:.3g}), duration {tm['duration']:.6g} s"
              + ("" if tm["monotonic"] else ", NOT strictly increasing"))
    return 0
