"""Bilateral control figures: forces and their error (figs 7.4, 7.5), positions (7.6, 7.9)."""
from __future__ import annotations

import numpy as np

from ._common import (as_view, figure_function, in_window, legend, mark_events, new_axes,
    set_robust_ylim)
from .style import COLORS

__all__ = ["plot_forces", "plot_initial_transient", "plot_positions"]


@figure_function
def plot_forces(run, ax=None, window=None):
    """Forces of the bilateral loop and the master-slave force error (fig. 7.4).

    Top: the operator force F_M and the contact force F_S (solid), the master and slave RFOB
    estimates (dashed).  Bottom: the error F_M − F_S (grey; thesis: "the error between the
    master force and the slave force").  Two axes.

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
    fig, (a, b) = new_axes(ax, nrows=2, height=1.35)
    s, t = v.signals, v.t
    a.plot(t, s["f_operator"], color=COLORS["master"], label="$F_M$ operator")
    a.plot(t, s["f_contact"], color=COLORS["slave"], label="$F_S$ environment")
    a.plot(t, s["f_master_rfob"], "--", color=COLORS["second"], lw=0.9, label="master RFOB")
    a.plot(t, s["f_slave_rfob"], "--", color=COLORS["third"], lw=0.9, label="slave RFOB")
    err = s["f_operator"] - s["f_contact"]
    b.plot(t, err, color=COLORS["error"], label="$F_M - F_S$")
    b.axhline(0.0, color="k", lw=0.5)
    if window is not None:
        a.set_xlim(*window)
    sel = in_window(t, a.get_xlim() if window is not None else (t[0], t[-1]))
    set_robust_ylim(a, t[sel], [s["f_operator"][sel], s["f_contact"][sel],
                                s["f_slave_rfob"][sel]], lo=0.5, hi=99.5, include=(0,))
    settle = t >= v.get("simulation.transient_time", 0.5)
    set_robust_ylim(b, t[sel & settle], [err[sel & settle]], lo=1, hi=99, include=(0,))
    a.set_ylabel("force [N]")
    b.set_ylabel("error [N]")
    b.set_xlabel("time [s]")
    legend(a, ncol=2)
    mark_events(a, v)
    return fig


@figure_function
def plot_initial_transient(run, ax=None, window=None):
    """The disturbance identification and the first contact (fig. 7.5).

    Master (top) and slave (bottom): the applied force, the disturbance, the DOB (their sum,
    in the thesis' sign convention of (7.1)) and the RFOB (the external force alone, (7.2)).
    The listing logs the master DOB as ``eFm_dob = −(F_M + F_M^dist)`` (its sign follows the
    master motor's force, which opposes the operator's); it is drawn here negated so that
    F_M^DOB = F_M + F_M^dist as in (7.1).  The slave's forces are compressive-positive
    (docs/contracts.md, "Units and signs"), so its DOB is F_S + F_S^dist with
    F_S^dist = −FSDIS.  Two axes.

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
    fig, (a, b) = new_axes(ax, nrows=2, height=1.35)
    s, t = v.signals, v.t
    if window is None:
        tc = v.contact_time or v.true_contact_time or float(t[-1])
        window = (float(t[0]), min(float(t[-1]), tc + 0.5))
    sel = in_window(t, window)
    fm_dist = -s["f_master_disturbance"] if "f_master_disturbance" in s else None
    a.plot(t[sel], s["f_operator"][sel], color=COLORS["master"], label="$F_M$")
    if fm_dist is not None:
        a.plot(t[sel], fm_dist[sel], color=COLORS["second"], label="$F_M^{dist}$ (identified)")
    a.plot(t[sel], -s["f_master_dob"][sel], color=COLORS["event"], lw=0.9,
           label="$F_M^{DOB}$ (= −eFm_dob)")
    a.plot(t[sel], s["f_master_rfob"][sel], "--", color=COLORS["third"], label="$F_M^{RFOB}$")
    b.plot(t[sel], s["f_contact"][sel], color=COLORS["slave"], label="$F_S$")
    if "f_slave_disturbance" in s:
        # the slave's forces are compressive-positive (docs/contracts.md, "Units and signs"):
        # FSDIS = +1 N pushes the slave towards the environment, i.e. -1 N in this convention
        b.plot(t[sel], s["f_slave_disturbance"][sel], color=COLORS["second"],
               label="$F_S^{dist}$ (identified)")
    b.plot(t[sel], s["f_slave_dob"][sel], color=COLORS["event"], lw=0.9, label="$F_S^{DOB}$")
    b.plot(t[sel], s["f_slave_rfob"][sel], "--", color=COLORS["third"], label="$F_S^{RFOB}$")
    for axis in (a, b):
        axis.set_ylabel("force [N]")
        legend(axis, ncol=2)
    a.set_title("master", loc="left", fontsize=7)
    b.set_title("slave", loc="left", fontsize=7)
    b.set_xlabel("time [s]")
    a.set_xlim(*window)
    mark_events(a, v, window)
    return fig


@figure_function
def plot_positions(run, ax=None, window=None):
    """Master and slave positions, the surface and the detected contact (figs 7.6, 7.9), and
    the tracking error x_M − x_S below.  Two axes.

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
    fig, (a, b) = new_axes(ax, nrows=2, height=1.35)
    s, t = v.signals, v.t
    a.plot(t, s["x_master"] * 1e3, color=COLORS["master"], label="master $x_M$")
    a.plot(t, s["x_slave"] * 1e3, "--", color=COLORS["slave"], label="slave $x_S$")
    xe = v.get("environment.position")
    if xe is not None:
        a.axhline(xe * 1e3, color=COLORS["truth"], lw=0.6, ls="--", label="surface $x_{ENV}$")
    if v.contact_position is not None:
        a.axhline(v.contact_position * 1e3, color=COLORS["event"], lw=0.6, ls=":",
                  label="detected $\\hat x_{ENV}$")
    e = (s["x_master"] - s["x_slave"]) * 1e6
    b.plot(t, e, color=COLORS["error"], label="$x_M - x_S$")
    b.axhline(0.0, color="k", lw=0.5)
    if window is not None:
        a.set_xlim(*window)
    settle = t >= v.get("simulation.transient_time", 0.5)
    set_robust_ylim(b, t[settle], [e[settle]], include=(0,))
    a.set_ylabel("position [mm]")
    b.set_ylabel("error [µm]")
    b.set_xlabel("time [s]")
    legend(a)
    mark_events(a, v)
    return fig
