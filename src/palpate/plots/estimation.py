"""Estimation figures: estimates against the truth (figs 7.10, 7.15, 7.16, 7.25), the exponent
and β (7.11, 7.17, 7.26), the estimated force and its error (7.12, 7.18), the validity
conditions (7.19, 7.20, 7.28) and the penetration (7.27)."""
from __future__ import annotations

import numpy as np

from ..estimation.conditions import THRESHOLD_4_33, conditions
from ._common import (as_view, contact_window, figure_function, finish_time_axes, in_window,
    legend, mark_events, new_axes, set_robust_ylim, unit_of_damping, unit_of_stiffness)
from .style import COLORS

__all__ = ["plot_estimates", "plot_beta", "plot_exponent_beta", "plot_estimated_force",
           "plot_conditions", "plot_condition_4_33", "plot_penetration"]


def _estimate_panel(a, v, t, sel, col, key, label, unit):
    y = v.signals[col]
    truth = v.truth.get(key)
    a.plot(t[sel], y[sel], color=COLORS["estimate"], label=f"estimate {label}")
    if truth is not None:
        a.axhline(truth, color=COLORS["truth"], lw=0.8, ls="--", label=f"truth {truth:g}")
    # limits from the converged part: after the first 20 % of the contact window
    tw = t[sel]
    late = sel & (t >= tw[0] + 0.2 * (tw[-1] - tw[0])) if tw.size else sel
    lim = set_robust_ylim(a, t[sel], [y[late]], lo=1, hi=99, include=(truth,), mark=False)
    if lim is not None and truth:
        # at least +-3 % of the truth: a converged estimate shows as converged, not as
        # wobbles magnified to fill the axes
        c, half = 0.5 * (lim[0] + lim[1]), 0.5 * (lim[1] - lim[0])
        half = max(half, 0.03 * abs(truth))
        a.set_ylim(c - half, c + half)
    a.ticklabel_format(axis="y", useOffset=False)
    from ._common import mark_transients
    mark_transients(a, t[sel], y[sel], a.get_ylim())
    a.set_ylabel(f"{label} [{unit}]")
    legend(a)


@figure_function
def plot_estimates(run, ax=None, window=None, exponent=None, compare=()):
    """Estimated parameters against the truth (dashed), in a window around contact.

    Kelvin-Voigt: K̂ [N/m], D̂ [N s/m] (fig. 7.10).  Hunt-Crossley: k̂ [N/m^n],
    λ̂ [N s/m^(n+1)] (figs 7.15, 7.16, 7.25) and n̂ [-] when the exponent is estimated
    (``exponent=None``: decided from the run).  The y limits come from the percentiles of
    the converged part; the transients outside them are marked at the edges.  ``compare``:
    more runs of the same scenario from other initial values, drawn thinner on the same axes
    (figs 7.15, 7.25: "from any start").

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    window : tuple of float, optional
        Time window ``(t0, t1)`` in s; default: around the contact.
    exponent : bool, optional
        Draw the exponent n̂; default: when the run estimates it.
    compare : sequence of Run
        More runs of the same scenario, drawn thinner.
    """
    v = as_view(run)
    if exponent is None:
        exponent = v.exponent_estimated
    rows = 3 if exponent else 2
    fig, axes = new_axes(ax, nrows=rows, height=1.2)
    t = v.t
    window = window or contact_window(v)
    sel = in_window(t, window)
    kv = v.is_kv
    _estimate_panel(axes[0], v, t, sel, "k_hat", "stiffness", "$\\hat K$" if kv else "$\\hat k$",
                    unit_of_stiffness(v))
    _estimate_panel(axes[1], v, t, sel, "lambda_hat", "damping",
                    "$\\hat D$" if kv else "$\\hat\\lambda$", unit_of_damping(v))
    if exponent:
        _estimate_panel(axes[2], v, t, sel, "n_hat", "exponent", "$\\hat n$", "-")
    styles = ("--", ":", "-.")
    for j, other in enumerate(compare):
        o = as_view(other)
        to = o.t
        so = in_window(to, window)
        k0 = o.get("estimator.initial_stiffness")
        l0 = o.get("estimator.initial_damping")
        for a, col in zip(axes, ("k_hat", "lambda_hat", "n_hat")[:rows]):
            a.plot(to[so], o.signals[col][so], styles[j % 3], lw=0.8,
                   color=(COLORS["slave"], COLORS["second"], COLORS["third"])[j % 3],
                   label=f"from $k_0$={k0:g}, $\\lambda_0$={l0:g}")
    if compare:
        k0 = v.get("estimator.initial_stiffness")
        l0 = v.get("estimator.initial_damping")
        for a in axes:
            lines = [ln for ln in a.get_lines() if ln.get_label().startswith("estimate")]
            for ln in lines:
                ln.set_label(f"from $k_0$={k0:g}, $\\lambda_0$={l0:g}")
            if a.get_legend() is not None:
                a.get_legend().remove()
        legend(axes[0], ncol=2, fontsize=5.5)
    axes[rows - 1].set_xlabel("time [s]")
    axes[0].set_xlim(*window)
    mark_events(axes[0], v, window)
    return fig


@figure_function
def plot_beta(run, ax=None, window=None):
    """The forgetting factor β of (4.23) during the estimation (fig. 7.11); its minimum is
    marked and written.  Default window: 0.1 s before to 1 s after contact, where β dips and
    settles (pass ``window`` for the whole run).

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
    fig, (a,) = new_axes(ax, nrows=1, height=1.4)
    t, beta = v.t, v.signals["beta"]
    window = window or contact_window(v, after=1.0)
    sel = in_window(t, window)
    a.plot(t[sel], beta[sel], color=COLORS["estimate"], label="$\\beta$")
    if sel.any():
        j = np.flatnonzero(sel)[np.nanargmin(beta[sel])]
        a.plot(t[j], beta[j], "o", color=COLORS["event"], ms=3,
               label=f"min {beta[j]:.6f} at {t[j]:.3f} s")
    a.axhline(1.0, color=COLORS["truth"], lw=0.6, ls="--")
    a1 = v.get("estimator.alpha1")
    if a1 is not None:
        a.axhline(1.0 - a1, color=COLORS["error"], lw=0.6, ls=":", label=f"$1-\\alpha_1$")
    a.set_ylabel("forgetting factor $\\beta$ [-]")
    a.set_xlabel("time [s]")
    a.set_xlim(*window)
    lo = np.nanmin(beta[sel]) if sel.any() else 0.99
    a.set_ylim(lo - 0.1 * (1 - lo) - 1e-6, 1 + 0.05 * (1 - lo) + 1e-7)
    a.ticklabel_format(axis="y", useOffset=False)
    legend(a, loc="lower right")
    mark_events(a, v, window)
    return fig


@figure_function
def plot_exponent_beta(run, ax=None, window=None):
    """Estimated exponent n̂ against the truth and the forgetting factor β (figs 7.17, 7.26).
    Two axes.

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
    fig, (a, b) = new_axes(ax, nrows=2, height=1.2)
    t = v.t
    window = window or contact_window(v)
    sel = in_window(t, window)
    _estimate_panel(a, v, t, sel, "n_hat", "exponent", "$\\hat n$", "-")
    plot_beta(v, ax=b, window=window)
    a.set_xlim(*window)
    return fig


@figure_function
def plot_estimated_force(run, ax=None, window=None):
    """The force the estimator sees (slave RFOB) against the estimated force f̂, and the
    estimation error f − f̂ (figs 7.12, 7.18).  Two axes.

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
    window = window or contact_window(v)
    sel = in_window(t, window)
    a.plot(t[sel], s["f_slave_rfob"][sel], color=COLORS["slave"], label="slave RFOB $F$")
    a.plot(t[sel], s["f_hat"][sel], "--", color=COLORS["estimate"], label="estimate $\\hat F$")
    a.plot(t[sel], s["f_contact"][sel], ":", color=COLORS["truth"], lw=0.8,
           label="true $F_S$")
    set_robust_ylim(a, t[sel], [s["f_slave_rfob"][sel], s["f_hat"][sel]], lo=0.5, hi=99.5,
                    include=(0,))
    err = s["f_error"]
    b.plot(t[sel], err[sel], color=COLORS["error"], label="$F - \\hat F$")
    b.axhline(0.0, color="k", lw=0.5)
    set_robust_ylim(b, t[sel], [err[sel]], include=(0,))
    a.set_ylabel("force [N]")
    b.set_ylabel("error [N]")
    finish_time_axes([a, b], v, window)
    return fig


@figure_function
def plot_conditions(run, ax=None, window=None):
    """Conditions (4.28) and (4.29) of the double-stage estimator (figs 7.19, 7.20).

    Top: the two sides of (4.28), ``|δk + δλ ẋ|`` and ``|ε1/x^n|`` [N/m^n] (log scale; the condition
    holds while the first is far below the second).  Bottom: x^δn [-], which must stay
    close to 1 for the approximation (4.29).  Computed from the logged signals with the true
    parameters (:func:`palpate.estimation.conditions.conditions`).  Two axes.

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
    t = v.t
    c = conditions(v.signals, v.truth)
    window = window or contact_window(v)
    sel = in_window(t, window)
    a.semilogy(t[sel], c["lhs_4_28"][sel], color=COLORS["master"],
               label="$|\\delta k + \\delta\\lambda \\dot x|$")
    a.semilogy(t[sel], c["rhs_4_28"][sel], color=COLORS["slave"],
               label="$|\\epsilon_1 / x^n|$")
    both = np.concatenate([c["lhs_4_28"][sel], c["rhs_4_28"][sel]])
    both = both[np.isfinite(both) & (both > 0)]
    if both.size:  # robust limits in decades
        lo, hi = np.percentile(np.log10(both), [1, 99.5])
        a.set_ylim(10 ** (lo - 0.3), 10 ** (hi + 0.3))
    a.set_ylabel(f"(4.28) [{unit_of_stiffness(v)}]")
    b.plot(t[sel], c["x_delta_n"][sel], color=COLORS["estimate"], label="$x^{\\delta n}$")
    b.axhline(1.0, color=COLORS["truth"], ls="--", lw=0.8, label="1")
    set_robust_ylim(b, t[sel], [c["x_delta_n"][sel]], include=(1.0,))
    b.set_ylabel("(4.29) $x^{\\delta n}$ [-]")
    finish_time_axes([a, b], v, window)
    return fig


@figure_function
def plot_condition_4_33(run, ax=None, window=None):
    """Condition (4.33) of the logarithmic method, ``|λ̂ ẋ / k̂|`` against its bound 0.1
    (fig. 7.28); the samples above the bound are shaded.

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
    fig, (a,) = new_axes(ax, nrows=1, height=1.5)
    t = v.t
    c = conditions(v.signals, v.truth)["cond_4_33"]
    window = window or contact_window(v)
    sel = in_window(t, window)
    a.plot(t[sel], c[sel], color=COLORS["estimate"], label="$|\\hat\\lambda \\dot x / \\hat k|$")
    a.axhline(THRESHOLD_4_33, color=COLORS["threshold"], ls="--", lw=0.8, label="bound 0.1")
    over = sel & (c > THRESHOLD_4_33)
    if over.any():
        a.fill_between(t[sel], 0, 1, where=over[sel], transform=a.get_xaxis_transform(),
                       color=COLORS["event"], alpha=0.12, lw=0,
                       label=f"violated {100 * over.sum() / max(np.isfinite(c[sel]).sum(), 1):.1f} %")
    set_robust_ylim(a, t[sel], [c[sel]], include=(0, THRESHOLD_4_33))
    a.set_ylabel("(4.33) [-]")
    a.set_xlabel("time [s]")
    a.set_xlim(*window)
    legend(a)
    mark_events(a, v, window)
    return fig


@figure_function
def plot_penetration(run, ax=None, window=None, min_penetration=None):
    """Penetration δ during the estimation with the minimum kept for the logarithmic method
    (fig. 7.27); lift-offs (δ ≤ 0 after contact) are marked.

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    window : tuple of float, optional
        Time window ``(t0, t1)`` in s; default: around the contact.
    min_penetration : float, optional
        Minimum penetration kept (m); default: the scenario's ``estimator.min_penetration``.
    """
    v = as_view(run)
    fig, (a,) = new_axes(ax, nrows=1, height=1.5)
    s, t = v.signals, v.t
    window = window or contact_window(v)
    sel = in_window(t, window)
    xe = v.contact_position if v.get("estimator.penetration_reference") == "detected" \
        else v.get("environment.position")
    delta = (s["x_slave"] - xe) * 1e3 if xe is not None else s["penetration"] * 1e3
    a.plot(t[sel], delta[sel], color=COLORS["slave"], label="penetration $x_S - x_{ENV}$")
    m = v.get("estimator.min_penetration", 0.0) if min_penetration is None else min_penetration
    if m:
        a.axhline(m * 1e3, color=COLORS["threshold"], ls="--", lw=0.8,
                  label=f"minimum {m * 1e3:g} mm")
    a.axhline(0.0, color="k", lw=0.5)
    tc = v.contact_time or v.true_contact_time
    if tc is not None:
        after = sel & (t > tc + 0.05)
        lift = after & (delta <= 0)
        if lift.any():
            j = np.flatnonzero(lift)[np.argmin(delta[lift])]
            a.plot(t[j], delta[j], "v", color=COLORS["event"], ms=4,
                   label=f"lift-off {delta[j] * 1e3:.0f} µm at {t[j]:.3f} s")
    a.set_ylabel("penetration [mm]")
    a.set_xlabel("time [s]")
    a.set_xlim(*window)
    legend(a)
    mark_events(a, v, window)
    return fig
