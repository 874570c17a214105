"""``palpate identify RECORDING``: identify the environment of a recording
(docs/contracts.md, "Command line").

Parsing and output only; the work is :func:`palpate.identify`.  The options are added by
small functions (``add_*``) so that other commands can reuse or extend them.
"""
from __future__ import annotations

from pathlib import Path

from ...errors import PalpateInputError
from .common import flag_wording, parse_overrides, print_json
from .db import (add_match_options, add_store_options, match_result, open_match, open_store,
    store_result)


def add_column_options(p) -> None:
    """``--time/--position/--force/--velocity`` and the scales."""
    p.add_argument("--time", required=True, metavar="COL",
                   help="time column: name, 0-based index or .mat path (e.g. scope.time)")
    p.add_argument("--position", required=True, metavar="COL",
                   help="slave position column (e.g. 'Compression (mm)', scope.signals[0]:1)")
    p.add_argument("--force", required=True, metavar="COL", help="contact force column")
    p.add_argument("--velocity", metavar="COL", help="velocity column (default: derived)")
    p.add_argument("--position-scale", type=float, default=1.0, metavar="S",
                   help="multiply the position (and velocity) in SI units, e.g. a lever arm "
                   "0.075 m for an angle in rad")
    p.add_argument("--force-scale", type=float, default=1.0, metavar="S",
                   help="multiply the force in SI units, e.g. 13.333 (1/0.075 m) for N m")


def add_model_options(p) -> None:
    """``--model/--method/--option``."""
    p.add_argument("--model", default="hc", help="kv (Kelvin-Voigt) or hc (Hunt-Crossley, "
                   "default)")
    p.add_argument("--method", help="online estimator (default: profile for hc, "
                   "kelvin-voigt for kv; any of palpate.estimation.recursive)")
    p.add_argument("--option", dest="options", action="append", default=[],
                   metavar="KEY=VALUE", help="estimator option, e.g. --option "
                   "forgetting_factor=0.999 (repeatable)")


def add_contact_options(p) -> None:
    """``--env-position | --contact threshold [--force-threshold]``, velocity and range."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--env-position", type=float, metavar="X",
                   help="known environment position (m, after --position-scale)")
    g.add_argument("--contact", choices=["threshold"],
                   help="detect contacts by a force threshold (the default)")
    p.add_argument("--force-threshold", type=float, metavar="F",
                   help="contact force threshold (N); default: adaptive")
    p.add_argument("--force-sign", choices=["auto", "keep", "flip"], default="auto",
                   help="make the force compressive-positive (default auto: per file)")
    p.add_argument("--tare", default="auto", metavar="auto|none|F",
                   help="free-motion force level to subtract (default auto)")
    p.add_argument("--velocity-method", choices=["pseudo-derivative", "savitzky-golay"],
                   default="pseudo-derivative", help="velocity when no column is given")
    p.add_argument("--derivative-cutoff", type=float, metavar="G",
                   help="pseudo-derivative cutoff (rad/s); default 2 pi fs / 20")
    p.add_argument("--savgol-window", type=int, metavar="N",
                   help="Savitzky-Golay window (odd number of samples); default ~20 ms")
    p.add_argument("--range", metavar="DMIN:DMAX",
                   help="use only penetrations in [DMIN, DMAX] (m), e.g. 0:0.01")


def register(sub) -> None:
    p = sub.add_parser("identify", help="identify stiffness, damping and exponent from a "
                       "recording (CSV, Parquet, MATLAB)")
    p.add_argument("recording", help="CSV/TSV/.dat, Parquet or MATLAB .mat file")
    add_column_options(p)
    add_model_options(p)
    add_contact_options(p)
    p.add_argument("-o", "--output", metavar="ESTIMATES",
                   help="write per-sample estimates and std (.csv, .tsv or .parquet)")
    p.add_argument("--figures", metavar="DIR", help="write figures (PNG) into DIR")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    add_store_options(p)
    add_match_options(p)
    p.set_defaults(func=run)


def parse_options(items) -> dict:
    """``KEY=VALUE`` estimator options (values parsed like scenario values)."""
    return parse_overrides(items, "--option", "forgetting_factor=0.999")


def check_output(path) -> Path | None:
    """Validate an output path before any work (format, directory)."""
    if path is None:
        return None
    from ...recordings.io import format_of
    out = Path(path)
    format_of(out)
    if not out.parent.exists():
        raise PalpateInputError(f"{out}: directory {out.parent} does not exist")
    return out


#: Parameter of :func:`palpate.identify` -> its flag (errors naming ``model=`` say ``--model``).
FLAGS = {"time": "--time", "position": "--position", "force": "--force",
         "velocity": "--velocity", "position_scale": "--position-scale",
         "force_scale": "--force-scale", "model": "--model", "method": "--method",
         "env_position": "--env-position", "contact": "--contact",
         "force_threshold": "--force-threshold", "force_sign": "--force-sign", "tare": "--tare",
         "velocity_method": "--velocity-method", "derivative_cutoff": "--derivative-cutoff",
         "savgol_window": "--savgol-window", "range": "--range", "options": "--option",
         "output": "--output"}


def identify_args(args) -> dict:
    """The keyword arguments of :func:`palpate.identify` from parsed arguments."""
    return dict(time=args.time, position=args.position, force=args.force,
                velocity=args.velocity, position_scale=args.position_scale,
                force_scale=args.force_scale, model=args.model, method=args.method,
                env_position=args.env_position, contact=args.contact,
                force_threshold=args.force_threshold, force_sign=args.force_sign,
                tare=args.tare, velocity_method=args.velocity_method,
                derivative_cutoff=args.derivative_cutoff, savgol_window=args.savgol_window,
                range=args.range, options=parse_options(args.options))


def run(args) -> int:
    from ...identification.pipeline import identify
    out = check_output(args.output)
    store, match = open_store(args), open_match(args)
    # the estimates are encoded into ``out`` while the offline fit runs
    with flag_wording(FLAGS):
        result = identify(args.recording, **identify_args(args), output=out)
    try:
        match_result(match, args, result, result.summary)  # before storing into the same DB
        stored = store_result(store, args, result)
    except BaseException:
        result.discard()
        raise
    if stored is not None:
        result.summary["stored"] = stored
    if out is not None:
        result.write(out)
    if args.figures:
        from ... import plots
        plots.write_identification_figures(result, args.figures)
    if args.json:
        print_json(result.summary)
    else:
        print_text(result.summary)
    return 0


def print_text(s) -> None:
    """A human-readable summary (stdout)."""
    import sys
    p = s["parameters"]

    def g(v):
        return "n/a" if v is None else f"{v:.6g}"

    print(f"{s['model']} ({s['method']}): stiffness={g(p['stiffness'])} "
          f"damping={g(p['damping'])} exponent={g(p['exponent'])}; "
          f"{s['contact']['episodes']} episode(s), {s['samples']} samples, "
          f"nrmse={g(s['fit']['nrmse'])}")
    if s.get("offline"):
        o = s["offline"]["parameters"]
        print(f"offline least squares: stiffness={g(o['stiffness'])} damping={g(o['damping'])} "
              f"exponent={g(o['exponent'])}; nrmse={g(s['offline']['nrmse'])}")
    for i, m in enumerate(s.get("match") or [], start=1):
        print(f"match {i}: entry {m['id']} ({m['name']}) distance {g(m['distance'])}")
    if s.get("stored"):
        print(f"stored as entry {s['stored']['id']} ({s['stored']['name']})")
    for w in s["warnings"]:
        sys.stderr.write(f"palpate: warning: {w}\n")
