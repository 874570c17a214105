"""Shared machinery of the figure functions: the run view, axes, robust limits, events."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .style import COLORS, COLUMN_WIDTH, style


# ---------------------------------------------------------------------------------- run view
@dataclass
class RunView:
    """What the figure functions need from a run, whatever it came from.

    Built by :func:`as_view` from a :class:`palpate.simulation.Run`, or from the
    ``(signals, metadata)`` pair of :func:`palpate.recordings.io.read_signals` (metadata
    ``scenario``: the nested dict of ``Scenario.to_dict()``, ``summary``: the run summary).

    Attributes
    ----------
    signals : dict
        Signal name -> 1-D array.
    config : dict
        The scenario's values.
    summary : dict
        The run's summary.
    name : str
        Name shown in titles.
    """

    signals: dict
    config: dict = field(default_factory=dict)     # section -> key -> value
    summary: dict = field(default_factory=dict)
    name: str = "run"

    def get(self, dotted, default=None):
        """A scenario value by dotted key (``"contact.method"``), else ``default``.

        Parameters
        ----------
        dotted : str
            Dotted scenario key.
        default : object, optional
            Value when the key is absent.
        """
        section, key = dotted.split(".", 1)
        v = self.config.get(section, {}).get(key, default)
        return default if v is None else v

    def has(self, *cols):
        """Whether every one of ``cols`` is a signal of the run.

        Parameters
        ----------
        *cols : str
            Signal names.
        """
        return all(c in self.signals for c in cols)

    @property
    def t(self):
        return np.asarray(self.signals["time"], dtype=float)

    @property
    def model(self) -> str:
        return self.get("environment.model", "hunt-crossley")

    @property
    def is_kv(self) -> bool:
        return self.model == "kelvin-voigt" or (
            self.model == "elasto-plastic"
            and self.get("environment.elastic_model", "kelvin-voigt") == "kelvin-voigt")

    @property
    def truth(self) -> dict:
        tr = (self.summary.get("estimator") or {}).get("truth")
        if tr:
            return dict(tr)
        return {"stiffness": self.get("environment.stiffness"),
                "damping": self.get("environment.damping"),
                "exponent": 1.0 if self.is_kv else self.get("environment.exponent")}

    @property
    def contact_time(self):
        c = self.summary.get("contact") or {}
        return c.get("time")

    @property
    def contact_position(self):
        c = self.summary.get("contact") or {}
        return c.get("position")

    @property
    def true_contact_time(self):
        """First logged time the true contact force is positive (simulation only)."""
        if "f_contact" not in self.signals:
            return None
        f = np.asarray(self.signals["f_contact"])
        i = np.flatnonzero(f > 0)
        return float(self.t[i[0]]) if i.size else None

    @property
    def exponent_estimated(self) -> bool:
        if self.is_kv:
            return False
        if self.get("estimator.stage2") == "fixed" and \
                self.get("estimator.method", "double-stage") in ("double-stage",
                                                                 "double-stage-rls"):
            return False
        n = self.signals.get("n_hat")
        return n is not None and np.nanmax(n) - np.nanmin(n) > 0


def as_view(run) -> RunView:
    """A :class:`RunView` of a Run, a RunView, or a ``(signals, metadata)`` pair.

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    """
    if isinstance(run, RunView):
        return run
    if isinstance(run, tuple) and len(run) == 2:
        signals, md = run
        return RunView(signals=dict(signals), config=dict(md.get("scenario") or {}),
                       summary=dict(md.get("summary") or {}),
                       name=(md.get("summary") or {}).get("scenario", "run"))
    sc = run.scenario
    return RunView(signals=run.signals, config=sc.to_dict(), summary=run.summary, name=sc.name)


# -------------------------------------------------------------------------------------- axes
def new_axes(ax, nrows=1, height=1.45, width=COLUMN_WIDTH, sharex=True, twin=False):
    """``(fig, [axes])``: the given axes (one or a sequence) or a new figure of ``nrows``."""
    if ax is not None:
        axes = list(np.ravel(np.atleast_1d(np.asarray(ax, dtype=object))))
        if len(axes) < nrows:
            raise ValueError(f"this figure needs {nrows} axes, got {len(axes)}")
        return axes[0].figure, axes
    # a bare Figure (no pyplot): never opens a window, renders with Agg/SVG on savefig
    from matplotlib.figure import Figure
    with style():
        fig = Figure(figsize=(width, 0.35 + height * nrows), layout="constrained")
        axes = fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, list(axes)


def figure_function(fn):
    """Decorator: draw inside the house style."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with style():
            return fn(*args, **kwargs)
    return wrapper


# ---------------------------------------------------------------------------- robust limits
def robust_limits(values, lo=1.0, hi=99.0, pad=0.12, include=()):
    """Y limits from the ``lo``-``hi`` percentiles of the finite values, padded, widened to
    contain ``include``; ``None`` when nothing is finite.

    Parameters
    ----------
    values : sequence of array_like
        The plotted values.
    lo : float
        Lower percentile.
    hi : float
        Upper percentile.
    pad : float
        Padding, as a fraction of the span.
    include : sequence of float
        Values the limits must contain.
    """
    parts = [np.asarray(v, dtype=float).ravel() for v in values]
    x = np.concatenate(parts) if parts else np.empty(0)
    x = x[np.isfinite(x)]
    inc = [float(v) for v in include if v is not None and math.isfinite(float(v))]
    if x.size == 0 and not inc:
        return None
    a, b = (np.percentile(x, [lo, hi]) if x.size else (min(inc), max(inc)))
    a, b = min([a] + inc), max([b] + inc)
    span = b - a
    if span <= 0:
        span = abs(a) * 0.1 or 1.0
    return a - pad * span, b + pad * span


def set_robust_ylim(ax, t, series, lo=1.0, hi=99.0, include=(), mark=True):
    """Percentile-based y limits for ``series`` (arrays over ``t``); samples outside are
    marked as transients at the axis edge (triangles, with the extreme value written)."""
    lim = robust_limits(series, lo, hi, include=include)
    if lim is None:
        return None
    ax.set_ylim(*lim)
    if mark:
        for y in series:
            mark_transients(ax, t, y, lim)
    return lim


def mark_transients(ax, t, y, lim, max_labels=2):
    """Mark where ``y`` leaves ``lim``: a triangle at the edge per excursion, and the extreme
    value of the largest excursions written beside it."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    out = np.isfinite(y) & ((y > lim[1]) | (y < lim[0]))
    if not out.any():
        return 0
    idx = np.flatnonzero(out)
    groups = np.split(idx, np.flatnonzero(np.diff(idx) > 5) + 1)
    peaks = []
    for g in groups:
        j = g[np.argmax(np.abs(y[g] - 0.5 * (lim[0] + lim[1])))]
        peaks.append(j)
    peaks = np.asarray(peaks)
    up = y[peaks] > lim[1]
    edge = np.where(up, lim[1], lim[0])
    frac = 0.035 * (lim[1] - lim[0])
    for sel, marker, shift in ((up, "^", -frac), (~up, "v", frac)):
        if sel.any():  # (an empty unclipped line would stretch the layout to the origin)
            ax.plot(t[peaks[sel]], edge[sel] + shift, marker, color=COLORS["event"], ms=3.5,
                    clip_on=False, zorder=5, label="_transient")
    order = np.argsort(-np.abs(y[peaks] - 0.5 * (lim[0] + lim[1])))[:max_labels]
    for j in order:
        k = peaks[j]
        ax.annotate(f"{y[k]:.3g}", (t[k], edge[j]), xytext=(3, -8 if up[j] else 2),
                    textcoords="offset points", fontsize=5.5, color=COLORS["event"])
    return len(peaks)


def contact_window(view: RunView, before=0.1, after=None):
    """Time window of the convergence: from ``before`` s ahead of the (detected, else true)
    contact to the end of the run (or ``after`` s past the contact)."""
    t = view.t
    tc = view.contact_time if view.contact_time is not None else view.true_contact_time
    if tc is None:
        return float(t[0]), float(t[-1])
    a = max(float(t[0]), tc - before)
    b = float(t[-1]) if after is None else min(float(t[-1]), tc + after)
    return a, b


def in_window(t, window):
    return (t >= window[0]) & (t <= window[1])


# ------------------------------------------------------------------------------------ events
def run_events(view: RunView):
    """``[(time, label)]`` of the run's events: identification end, operator start, contact,
    deformation, countermeasure, rupture."""
    ev = []
    tid = view.get("controller.disturbance_identification_time")
    if tid:
        ev.append((float(tid), "DOB id. end"))
    tc = view.contact_time
    if tc is not None:
        ev.append((float(tc), "contact"))
    for e in view.summary.get("events") or []:
        if e.get("time") is not None:
            ev.append((float(e["time"]), str(e.get("type", "event")).replace("-", " ")))
    cm = (view.summary.get("countermeasure") or {}).get("time")
    if cm is not None:
        ev.append((float(cm), "countermeasure"))
    return ev


def mark_events(ax, view: RunView, window=None, label=True, which=None):
    """Vertical dotted lines at the run's events inside the window, labelled at the top."""
    lo, hi = ax.get_xlim() if window is None else window
    done = []
    for t, name in run_events(view):
        if which is not None and name not in which:
            continue
        if not lo <= t <= hi:
            continue
        ax.axvline(t, color=COLORS["event"], lw=0.6, ls=":", zorder=1)
        k = 0
        if label:
            # the lowest row free of the labels nearby (a label spans ~15 % of the width)
            busy = {r for d, r in done if abs(d - t) < 0.18 * (hi - lo)}
            while k in busy:
                k += 1
            ax.annotate(name, (t, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(2, -7 - 7 * k), textcoords="offset points", fontsize=5.5,
                        color=COLORS["event"], rotation=0, va="top")
        done.append((t, k))


def unit_of_stiffness(view: RunView, n=None):
    if view.is_kv:
        return "N/m"
    n = view.truth.get("exponent") if n is None else n
    return f"N/m$^{{{n:g}}}$"


def unit_of_damping(view: RunView, n=None):
    if view.is_kv:
        return "N s/m"
    n = view.truth.get("exponent") if n is None else n
    return f"N s/m$^{{{n + 1:g}}}$"


def legend(ax, **kw):
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        kw.setdefault("loc", "best")
        ax.legend(**kw)


def finish_time_axes(axes, view: RunView, window, loc="best", which=None):
    """The common end of a figure over time: "time [s]" under the last of ``axes`` (which
    share x), the window on the first, a legend on each, and the events marked on the first."""
    axes[-1].set_xlabel("time [s]")
    axes[0].set_xlim(*window)
    for ax in axes:
        legend(ax, loc=loc)
    mark_events(axes[0], view, window, which=which)


def save_figure(fig, path, formats=("png", "svg")) -> list[Path]:
    """Write ``fig`` as ``path.FMT`` for each of ``formats`` (``path`` without the suffix).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or Path
        Output path without the suffix.
    formats : sequence of str
        File formats to write, e.g. ``("png", "svg")``.
    """
    path = Path(path)
    out = []
    with style():
        for fmt in formats:
            p = path.parent / f"{path.name}.{fmt}"
            fig.savefig(p, format=fmt)
            out.append(p)
    return out
