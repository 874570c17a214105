"""Contact and deformation figures: force and threshold (fig. 5.1), position and detected
surface (5.2), acceleration with the dither (5.8), the Goertzel magnitude (5.9), stiffness
and penetration around a deformation (6.2), and a rupture with its three regimes (§1.3.2)."""
from __future__ import annotations

import numpy as np

from ._common import (as_view, contact_window, figure_function, finish_time_axes, in_window,
    legend, mark_events, new_axes, set_robust_ylim, unit_of_stiffness)
from .style import COLORS

__all__ = ["plot_contact_force", "plot_contact_position", "plot_dither_acceleration",
           "plot_goertzel", "goertzel_track", "plot_deformation", "plot_rupture",
           "material_regimes"]


def _approach_window(v, before=0.4, after=0.3):
    t = v.t
    tc = v.contact_time or v.true_contact_time
    if tc is None:
        return float(t[0]), float(t[-1])
    return max(float(t[0]), tc - before), min(float(t[-1]), tc + after)


@figure_function
def plot_contact_force(run, ax=None, window=None):
    """Slave force (RFOB), the detection threshold and the contact flag (fig. 5.1).

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    window : tuple of float, optional
        Time window ``(t0, t1)`` in s; default: around the contact.
    """
    v = as_view(run)
    fig, (a,) = new_axes(ax, nrows=1, height=1.6)
    s, t = v.signals, v.t
    window = window or _approach_window(v)
    sel = in_window(t, window)
    a.plot(t[sel], s["f_slave_rfob"][sel], color=COLORS["master"], label="slave RFOB $F$")
    a.plot(t[sel], s["f_contact"][sel], ":", color=COLORS["truth"], lw=0.8, label="true $F_S$")
    thr = v.get("contact.force_threshold")
    if v.get("contact.method", "threshold") == "threshold" and thr is not None:
        a.axhline(thr, color=COLORS["threshold"], ls="--", lw=0.8,
                  label=f"threshold $F_{{th}}$ = {thr:g} N")
    lim = set_robust_ylim(a, t[sel], [s["f_slave_rfob"][sel]], lo=0, hi=100,
                          include=(0, thr), mark=False)
    flag = s["contact"][sel]
    if lim is not None:
        a.fill_between(t[sel], 0, 1, where=flag > 0, transform=a.get_xaxis_transform(),
                       color=COLORS["shade"], alpha=0.15, lw=0, label="contact flag")
    a.set_ylabel("force [N]")
    finish_time_axes([a], v, window, loc="upper left", which=("contact",))
    return fig


@figure_function
def plot_contact_position(run, ax=None, window=None):
    """Slave position, the true surface and the detected one (fig. 5.2), in mm; the offset
    x̂_ENV − x_ENV is written in µm.

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    window : tuple of float, optional
        Time window ``(t0, t1)`` in s; default: around the contact.
    """
    v = as_view(run)
    fig, (a,) = new_axes(ax, nrows=1, height=1.6)
    s, t = v.signals, v.t
    window = window or _approach_window(v)
    sel = in_window(t, window)
    a.plot(t[sel], s["x_slave"][sel] * 1e3, color=COLORS["slave"], label="slave $x_S$")
    xe = v.get("environment.position")
    xc = v.contact_position
    if xe is not None:
        a.axhline(xe * 1e3, color=COLORS["truth"], ls="--", lw=0.8,
                  label=f"surface $x_{{ENV}}$ = {xe:g} m")
    if xc is not None:
        off = "" if xe is None else f", offset {(xc - xe) * 1e6:+.1f} µm"
        a.axhline(xc * 1e3, color=COLORS["event"], ls=":", lw=0.9,
                  label=f"detected $\\hat x_{{ENV}}$ = {xc:.5f} m{off}")
    a.set_ylabel("position [mm]")
    finish_time_axes([a], v, window, loc="upper left", which=("contact",))
    return fig


@figure_function
def plot_dither_acceleration(run, ax=None, window=None):
    """Slave acceleration (pseudo-derivative) and the dither force (fig. 5.8).  Two axes.

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    window : tuple of float, optional
        Time window ``(t0, t1)`` in s; default: around the contact.
    """
    v = as_view(run)
    fig, (a, b) = new_axes(ax, nrows=2, height=1.3)
    s, t = v.signals, v.t
    start = v.get("contact.dither_start", 0.5)
    tc = v.contact_time or v.true_contact_time or float(t[-1])
    window = window or (max(float(t[0]), start - 0.1), min(float(t[-1]), tc + 0.5))
    sel = in_window(t, window)
    acc = s["a_slave_pd"]
    a.plot(t[sel], acc[sel], color=COLORS["master"], lw=0.7, label="slave acceleration")
    set_robust_ylim(a, t[sel], [acc[sel]], lo=0.5, hi=99.5)
    a.set_ylabel("acceleration [m/s$^2$]")
    d = s.get("f_dither")
    if d is not None:
        b.plot(t[sel], d[sel], color=COLORS["slave"], lw=0.7, label="dither force $A_d \\sin\\omega_d t$")
    b.set_ylabel("dither [N]")
    finish_time_axes([a, b], v, window, loc="upper right", which=("contact", "dither start"))
    return fig


def goertzel_track(view, signal="a_slave_pd"):
    """Goertzel magnitude and phase of the dither bin on consecutive windows, recomputed from
    the logged rows: boxcar decimation to ``contact.analysis_rate``, windows of
    ``contact.window`` samples from ``contact.dither_start`` (5.3).

    Returns ``(t_end, magnitude, phase)``: window end times [s], raw ``|X|`` (Table 5.2
    convention) [m/s²], phase [rad].  The in-loop detector decimates the full-rate signal;
    from the logged rows (every ``log_every`` steps) the values agree only approximately.

    Parameters
    ----------
    view : RunView
        The run (:func:`as_view`).
    signal : str
        The logged acceleration signal to analyse.
    """
    from ..detection.detectors import goertzel
    v = as_view(view)
    t = v.t
    x = np.asarray(v.signals[signal], dtype=float)
    dt_log = float(np.median(np.diff(t)))
    rate = v.get("contact.analysis_rate", 200.0)
    q = max(int(round(1.0 / (rate * dt_log))), 1)
    start = v.get("contact.dither_start", 0.5)
    i0 = int(np.searchsorted(t, start - 1e-12))
    m = (len(x) - i0) // q
    if m < 2:
        return np.empty(0), np.empty(0), np.empty(0)
    dec = x[i0:i0 + m * q].reshape(m, q).mean(axis=1)
    td = t[i0:i0 + m * q].reshape(m, q)[:, -1]
    N = int(v.get("contact.window", 20))
    X = goertzel(dec, 1.0 / (q * dt_log), v.get("contact.dither_frequency", 10.0), N)
    tend = td[N - 1::N][:len(X)]
    return tend, np.abs(X), np.angle(X)


@figure_function
def plot_goertzel(run, ax=None, window=None):
    """Magnitude of the dither-frequency component of the slave acceleration (fig. 5.9), with
    the free-motion and in-contact levels of the in-loop detector (Table 5.2) and the contact
    threshold; the phase below (fig. 5.7's second cue).  Two axes.

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    window : tuple of float, optional
        Time window ``(t0, t1)`` in s; default: around the contact.
    """
    v = as_view(run)
    fig, (a, b) = new_axes(ax, nrows=2, height=1.3)
    te, mag, ph = goertzel_track(v)
    a.step(te, mag, where="post", color=COLORS["master"], label="|X| (from logged rows)")
    c = v.summary.get("contact") or {}
    free, cont = c.get("magnitude_free"), c.get("magnitude_contact")
    if free is not None:
        a.axhline(free, color=COLORS["truth"], ls="--", lw=0.8, label=f"free {free:.4f}")
        frac = v.get("contact.contact_fraction", 0.3)
        a.axhline(frac * free, color=COLORS["threshold"], ls=":", lw=0.8,
                  label=f"contact below {frac:g} × free")
    if cont is not None:
        red = c.get("reduction")
        lab = f"contact {cont:.4f}" + (f" (−{100 * red:.1f} %)" if red is not None else "")
        a.axhline(cont, color=COLORS["second"], ls="--", lw=0.8, label=lab)
    set_robust_ylim(a, te, [mag], lo=0, hi=90, include=(0, free))
    a.set_ylabel("magnitude |X| [m/s$^2$]")
    b.step(te, np.degrees(ph), where="post", color=COLORS["slave"], label="phase")
    b.set_ylabel("phase [deg]")
    b.set_xlabel("time [s]")
    if window is not None:
        a.set_xlim(*window)
    legend(a, loc="upper right")
    mark_events(a, v, which=("contact",))
    return fig


@figure_function
def plot_deformation(run, ax=None, window=None):
    """Estimated stiffness and penetration depth around a plastic deformation (fig. 6.2).

    The thesis draws the penetration × 10⁶ on the stiffness axis; here it has its own axis
    (mm, right).  The deformation events and the countermeasure are marked; the stiffness
    before and after the event is written.

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    window : tuple of float, optional
        Time window ``(t0, t1)`` in s; default: around the contact.
    """
    v = as_view(run)
    fig, (a,) = new_axes(ax, nrows=1, height=1.9)
    s, t = v.signals, v.t
    window = window or contact_window(v, before=0.05)
    sel = in_window(t, window)
    k = s["k_hat"]
    a.plot(t[sel], k[sel], color=COLORS["estimate"], label="estimated stiffness $\\hat K$")
    tr = v.truth.get("stiffness")
    if tr is not None:
        a.axhline(tr, color=COLORS["truth"], ls="--", lw=0.8, label=f"elastic {tr:g}")
    hard = v.get("environment.hardening")
    if v.model == "elasto-plastic" and hard is not None:
        a.axhline(hard, color=COLORS["second"], ls="--", lw=0.8, label=f"hardening {hard:g}")
    late = sel & (t > window[0] + 0.05)
    set_robust_ylim(a, t[sel], [k[late]], lo=1, hi=99, include=(0, tr), mark=True)
    a.set_ylabel(f"stiffness [{unit_of_stiffness(v)}]")
    a.set_xlabel("time [s]")
    b = a.twinx()
    b.plot(t[sel], s["penetration"][sel] * 1e3, color=COLORS["slave"], lw=0.9,
           label="penetration $\\delta$")
    b.set_ylabel("penetration [mm]")
    b.grid(False)
    b.spines["right"].set_visible(True)
    for e in v.summary.get("events") or []:
        if e.get("stiffness_before") is not None:
            a.annotate(f"{e['stiffness_before']:.0f} → {e['stiffness_after']:.0f} N/m",
                       (e["time"], 0.5), xycoords=("data", "axes fraction"), fontsize=6,
                       xytext=(3, 0), textcoords="offset points", color=COLORS["event"])
    h1, l1 = a.get_legend_handles_labels()
    h2, l2 = b.get_legend_handles_labels()
    a.legend(h1 + h2, l1 + l2, loc="lower left")
    a.set_xlim(*window)
    mark_events(a, v, window)
    return fig


def material_regimes(view):
    """``[(t0, t1, name)]``: the elastic, plastic and broken stretches of an elasto-plastic run,
    from the slave's penetration against the model's yield and rupture depths.

    Parameters
    ----------
    view : RunView
        The run (:func:`as_view`).
    """
    from ..models import ElastoPlastic
    v = as_view(view)
    if v.model != "elasto-plastic":
        return []
    g = v.get
    m = ElastoPlastic(stiffness=g("environment.stiffness"), damping=g("environment.damping", 0.0),
                      exponent=g("environment.exponent", 1.0),
                      damping_model=g("environment.elastic_model", "kelvin-voigt"),
                      yield_force=g("environment.yield_force"),
                      yield_depth=None if g("environment.yield_force") is not None
                      else g("environment.yield_depth"),
                      hardening=g("environment.hardening", 0.0),
                      ultimate_depth=g("environment.ultimate_depth"),
                      ultimate_force=None if g("environment.ultimate_depth") is not None
                      else g("environment.ultimate_force"),
                      residual_force=g("environment.residual_force", 0.0),
                      softening_length=g("environment.softening_length", 0.0))
    t = v.t
    d = np.maximum.accumulate(np.maximum(np.asarray(v.signals["x_slave"])
                                         - g("environment.position"), 0.0))
    code = np.where(d > m.yield_depth, 1, 0)
    if m.ultimate_depth is not None:
        code = np.where(d >= m.ultimate_depth, 2, code)
    names = ("elastic", "plastic", "broken")
    out = []
    start = 0
    for i in range(1, len(code) + 1):
        if i == len(code) or code[i] != code[start]:
            out.append((float(t[start]), float(t[i - 1]), names[code[start]]))
            start = i
    return out


@figure_function
def plot_rupture(run, ax=None, window=None):
    """Force, penetration and stiffness estimate of a press through yield to rupture, the
    elastic, plastic and broken regimes shaded (§1.3.2, figs 1.7, 1.8).  Three axes.

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    window : tuple of float, optional
        Time window ``(t0, t1)`` in s; default: around the contact.
    """
    v = as_view(run)
    fig, axes = new_axes(ax, nrows=3, height=1.1)
    s, t = v.signals, v.t
    if window is None:
        window = contact_window(v, before=0.05)
        cm = (v.summary.get("countermeasure") or {}).get("time")
        if cm is not None:   # the press and what follows the countermeasure
            window = (window[0], min(window[1], cm + 0.25 * (cm - window[0])))
    sel = in_window(t, window)
    a, b, c = axes
    a.plot(t[sel], s["f_contact"][sel], color=COLORS["slave"], label="contact force $F_S$")
    a.plot(t[sel], s["f_slave_rfob"][sel], "--", color=COLORS["master"], lw=0.8,
           label="slave RFOB")
    a.set_ylabel("force [N]")
    b.plot(t[sel], s["penetration"][sel] * 1e3, color=COLORS["slave"], label="penetration")
    b.set_ylabel("penetration [mm]")
    c.plot(t[sel], s["k_hat"][sel], color=COLORS["estimate"], label="$\\hat K$")
    late = sel & (t > window[0] + 0.05)
    set_robust_ylim(c, t[sel], [s["k_hat"][late]], include=(0,))
    c.set_ylabel(f"stiffness [{unit_of_stiffness(v)}]")
    c.set_xlabel("time [s]")
    shade = {"elastic": COLORS["second"], "plastic": COLORS["slave"], "broken": COLORS["event"]}
    for t0, t1, name in material_regimes(v):
        lo, hi = max(t0, window[0]), min(t1, window[1])
        if hi <= lo:
            continue
        for axis in axes:
            axis.axvspan(lo, hi, color=shade[name], alpha=0.10, lw=0)
        a.annotate(name, ((lo + hi) / 2, 0.97), xycoords=("data", "axes fraction"),
                   ha="center", va="top", fontsize=6, color=shade[name])
    for axis in axes:
        legend(axis, loc="lower right")
    a.set_xlim(*window)
    mark_events(c, v, window, label=True)
    return fig
