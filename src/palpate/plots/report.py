"""One self-contained HTML report of a run or an identification output.

``palpate report RUN -o report.html`` reads a file written by
:func:`palpate.recordings.io.write_signals` (Parquet keeps the scenario or recording and the
summary in its metadata; CSV/TSV only the signals) and writes a single HTML file that opens
offline: no script, no external style sheet, font or image; the figures are embedded as base64 PNG.
It holds

* the estimates with their standard deviations where the summary has them, and the truth;
* the recording description, and the summary table (every field of the run or
  identification summary, flattened);
* the figures that apply (:func:`palpate.plots.applicable_kinds`), or, for other signal
  tables, one time plot per column;
* the scenario echoed key by key, other metadata, and the list of columns.
"""
from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path

import numpy as np

from ..errors import PalpateInputError

__all__ = ["build_report", "write_report", "render_html"]

_CSS = """
body{font-family:Georgia,'Times New Roman',serif;max-width:60em;margin:2em auto;padding:0 1em;
color:#222;line-height:1.4}
h1{font-size:1.5em;margin-bottom:.2em}h2{font-size:1.15em;border-bottom:1px solid #ccc;
margin-top:1.6em}
table{border-collapse:collapse;font-size:.85em;margin:.5em 0}
td,th{border:1px solid #ddd;padding:.15em .6em;text-align:left;vertical-align:top;
max-width:36em;overflow-wrap:anywhere}
th{background:#f3f3f3}td.num{text-align:right;font-family:monospace}
figure{display:inline-block;margin:.6em .8em .6em 0;vertical-align:top}
figure img{width:26em;max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.8em;color:#555;max-width:32em}
.match{color:#0a7d28;font-weight:bold}.nomatch{color:#b42318;font-weight:bold}
.meta{color:#666;font-size:.85em}
"""


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        return "NaN" if math.isnan(x) else f"{x:.6g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x) for x in v) if len(v) <= 8 else f"[{len(v)} items]"
    return str(v)


def _flatten(d, prefix=""):
    out = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out += _flatten(v, key + ".")
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):
                out += _flatten(x, f"{key}[{i}].")
        else:
            out.append((key, v))
    return out


def _table(rows, head=("key", "value")) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = []
    for row in rows:
        cells = []
        for c in row:
            num = isinstance(c, (int, float, np.number)) and not isinstance(c, bool)
            cells.append(f'<td class="num">{html.escape(_fmt(c))}</td>' if num
                         else f"<td>{html.escape(_fmt(c))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{h}</tr>{''.join(body)}</table>"


def figure_png(fig, dpi=150) -> bytes:
    """A Figure as PNG bytes (house style)."""
    from . import style
    buf = io.BytesIO()
    with style():
        fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def img_tag(png: bytes, alt: str) -> str:
    b64 = base64.b64encode(png).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{b64}">'


def render_html(title: str, sections: list[tuple[str, str]], subtitle: str = "") -> str:
    """A complete HTML document from ``(heading, inner html)`` sections."""
    from .._version import __version__
    parts = [f"<h2>{html.escape(h)}</h2>\n{body}" for h, body in sections]
    sub = f'<p class="meta">{html.escape(subtitle)}</p>' if subtitle else ""
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"
            f"<h1>{html.escape(title)}</h1>{sub}"
            f'<p class="meta">palpate {html.escape(__version__)}</p>'
            + "\n".join(parts) + "</body></html>\n")


_STD_KEYS = ("std", "standard_deviation", "parameters_std")


def _estimates(summary: dict):
    est = summary.get("estimate") or summary.get("parameters") or {}
    std = {}
    for where in (summary, summary.get("estimator") or {}):
        for key in _STD_KEYS:
            if isinstance(where.get(key), dict):
                std = where[key]
                break
        if std:
            break
    truth = (summary.get("estimator") or {}).get("truth") or {}
    rows = []
    for k in ("stiffness", "damping", "exponent"):
        if k in est:
            rows.append((k, est.get(k), std.get(k), truth.get(k)))
    return rows


def _generic_figures(signals: dict):
    """One time plot per numeric column (for signal tables that are not palpate runs)."""
    from ._common import new_axes
    from . import style
    names = [n for n in signals if n != "time"]
    t = np.asarray(signals["time"], dtype=float) if "time" in signals \
        else np.arange(len(next(iter(signals.values()))), dtype=float)
    xlabel = "time [s]" if "time" in signals else "sample [-]"
    figs = []
    with style():
        for name in names[:12]:
            y = np.asarray(signals[name], dtype=float)
            fig, (a,) = new_axes(None, nrows=1, height=1.4)
            a.plot(t, y)
            a.set_xlabel(xlabel)
            a.set_ylabel(f"{name} [{_unit_guess(name)}]")
            figs.append((name, fig))
    return figs


_UNITS = {"x": "m", "position": "m", "penetration": "m", "v": "m/s", "velocity": "m/s",
          "f": "N", "force": "N", "k_hat": "N/m^n", "stiffness": "N/m^n",
          "lambda_hat": "N s/m^(n+1)", "damping": "N s/m^(n+1)", "n_hat": "-",
          "exponent": "-", "beta": "-", "contact": "-"}


def _unit_guess(name: str) -> str:
    if name in _UNITS:
        return _UNITS[name]
    head = name.split("_")[0]
    return _UNITS.get(head, "as recorded")


def build_report(signals: dict, metadata: dict, title: str | None = None,
                 source: str = "") -> str:
    """The report of one signal table and its metadata, as an HTML string."""
    from .. import plots
    summary = dict(metadata.get("summary") or metadata.get("identification") or {})
    scenario = metadata.get("scenario")
    recording = metadata.get("recording")
    name = summary.get("scenario") or (recording or {}).get("path") or Path(source).stem
    title = title or f"palpate report: {name}"
    head, tail = [], []
    est = _estimates(summary)
    if est:
        head.append(("Estimates", _table(est, head=("parameter", "estimate", "std",
                                                    "truth"))))
    if scenario:
        rows = [(f"{sec}.{k}", v) for sec, keys in scenario.items() if isinstance(keys, dict)
                for k, v in keys.items()]
        tail.append(("Scenario", _table(rows)))
    if recording:
        head.append(("Recording", _table(_flatten(recording))))
    other = {k: v for k, v in metadata.items()
             if k not in ("scenario", "recording", "summary", "identification")}
    if other:
        tail.append(("Metadata", _table(_flatten(other))))
    if summary:
        head.append(("Summary", _table(_flatten(summary))))
    n = len(next(iter(signals.values()))) if signals else 0
    tail.append(("Signals", f"<p>{n} rows; columns: "
                 f"{html.escape(', '.join(signals))}</p>"))
    figs = []
    if {"time", "x_master", "x_slave", "f_operator", "f_contact"} <= set(signals):
        view = plots.as_view((signals, metadata))
        for kind in plots.applicable_kinds(view):
            try:
                figs.append((kind, plots.KINDS[kind](view)))
            except (KeyError, ValueError) as exc:  # a column this figure needs is absent
                figs.append((kind, None, str(exc)))
    elif signals:
        figs = _generic_figures(signals)
    items = []
    for entry in figs:
        kind, fig = entry[0], entry[1]
        if fig is None:
            items.append(f"<p>{html.escape(kind)}: not drawn ({html.escape(entry[2])})</p>")
            continue
        doc = (plots.KINDS[kind].__doc__ or "").strip().split("\n\n")[0] \
            if kind in plots.KINDS else kind
        items.append(f"<figure>{img_tag(figure_png(fig), kind)}"
                     f"<figcaption><b>{html.escape(kind)}</b>: "
                     f"{html.escape(' '.join(doc.split()))}</figcaption></figure>")
    sections = head + ([("Figures", "\n".join(items))] if items else []) + tail
    return render_html(title, sections, subtitle=str(source))


def write_report(run_path, output, title: str | None = None) -> Path:
    """Read a run or identification output and write its HTML report atomically.

    Raises
    ------
    PalpateInputError
        When the input cannot be read (naming the file).
    """
    from ..recordings.io import atomic_path, read_signals
    src = Path(run_path)
    if not src.exists():
        raise PalpateInputError(f"{src}: no such file")
    try:
        signals, metadata = read_signals(src)
    except PalpateInputError:
        raise
    except Exception as exc:  # pyarrow / numpy parse errors
        raise PalpateInputError(f"{src}: cannot read signals: {exc}") from None
    if not signals:
        raise PalpateInputError(f"{src}: no columns")
    text = build_report(signals, metadata, title=title, source=str(src))
    out = Path(output)
    with atomic_path(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return out
