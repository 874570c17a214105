"""Figures of the models and laws themselves (no run needed): the hysteresis loop and power
flow of an impact (figs 3.4, 3.5), the Bode diagram of the dither transfer functions (5.7) and
the error-dependent forgetting law (4.1)."""
from __future__ import annotations

import numpy as np

from ._common import figure_function, legend, new_axes
from .style import COLORS

__all__ = ["plot_hysteresis", "plot_dither_bode", "plot_forgetting_law", "forgetting_law"]


@figure_function
def plot_hysteresis(model, mass=1.0, impact_speed=0.1, ax=None, separation="position"):
    """Impact of a mass on ``model``: a) the hysteresis loop F(δ), b) the power flow P = F ẋ
    (3.4) with the energies H1, H2, H3 shaded (figs 3.4 for Kelvin-Voigt, 3.5 for
    Hunt-Crossley).  Uses :func:`palpate.models.simulate_impact` and
    :func:`palpate.models.energy_analysis`.  Two axes (side by side when new).

    Parameters
    ----------
    model : KelvinVoigt or HuntCrossley
    mass : float, kg
    impact_speed : float, m/s
    separation : {"position", "force"}   see :func:`~palpate.models.simulate_impact`
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    """
    from ..models import energy_analysis, simulate_impact
    imp = simulate_impact(model, mass, impact_speed, separation=separation)
    en = energy_analysis(imp.time, imp.delta, imp.force, imp.delta_dot)
    if ax is None:
        from matplotlib.figure import Figure
        from .style import COLUMN_WIDTH
        fig = Figure(figsize=(COLUMN_WIDTH * 1.6, 1.8), layout="constrained")
        a, b = fig.subplots(1, 2)
    else:
        fig, (a, b) = new_axes(ax, nrows=2)
    d_mm = imp.delta * 1e3
    a.plot(d_mm, imp.force, color=COLORS["master"])
    im = int(np.argmax(imp.delta))
    a.annotate("compression", (d_mm[im // 2], imp.force[im // 2]), fontsize=6,
               xytext=(-30, 6), textcoords="offset points")
    a.annotate("restitution", (d_mm[(im + len(d_mm)) // 2], imp.force[(im + len(d_mm)) // 2]),
               fontsize=6, xytext=(4, -10), textcoords="offset points")
    a.axhline(0, color="k", lw=0.5)
    a.set_xlabel("penetration $\\delta$ [mm]")
    a.set_ylabel("force $F$ [N]")
    a.set_title("a) hysteresis loop", loc="left", fontsize=7)
    t_ms = imp.time * 1e3
    p = en.power
    b.plot(t_ms, p, color=COLORS["slave"])
    comp = imp.time <= en.t_max
    b.fill_between(t_ms, 0, p, where=comp, color=COLORS["second"], alpha=0.3, lw=0,
                   label=f"$H_1$ = {en.H1 * 1e3:.3g} mJ")
    b.fill_between(t_ms, 0, p, where=~comp & (p < 0), color=COLORS["master"], alpha=0.3, lw=0,
                   label=f"$H_2$ = {en.H2 * 1e3:.3g} mJ")
    if en.H3 > 1e-12 * max(en.H1, 1e-30):
        b.fill_between(t_ms, 0, p, where=~comp & (p > 0), color=COLORS["event"], alpha=0.4,
                       lw=0, label=f"$H_3$ = {en.H3 * 1e3:.3g} mJ")
    b.axhline(0, color="k", lw=0.5)
    b.set_xlabel("time [ms]")
    b.set_ylabel("power $P = F\\dot x$ [W]")
    b.set_title(f"b) power flow, e = {imp.restitution:.3f}", loc="left", fontsize=7)
    legend(b, loc="upper right")
    return fig


@figure_function
def plot_dither_bode(mass=1.0, stiffness=1e5, damping=1e3, ax=None, dither_frequency=10.0,
                     frequency=None):
    """Bode diagram of the dither-to-acceleration transfer functions (5.2, fig. 5.7): free
    motion G_nc = 1/M and contact G_c = s²/(M s² + D s + K), via python-control
    (:func:`palpate.detection.transfer.frequency_response`); the dither frequency and the
    attenuation there are marked.  Two axes (magnitude [dB re 1 (m/s²)/N], phase [deg]).

    Parameters
    ----------
    mass : float
        Mass (kg).
    stiffness : float
        Environment stiffness K (N/m).
    damping : float
        Environment damping D (N s/m).
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    dither_frequency : float
        Dither frequency marked (Hz).
    frequency : array_like, optional
        Frequencies (Hz); default 0.1 to 1000 Hz.
    """
    from ..detection.transfer import attenuation, frequency_response
    fig, (a, b) = new_axes(ax, nrows=2, height=1.3)
    f = np.logspace(-1, 3, 600) if frequency is None else np.asarray(frequency, dtype=float)
    m0, p0 = frequency_response(mass, f, contact=False)
    m1, p1 = frequency_response(mass, f, stiffness, damping, contact=True)
    a.semilogx(f, 20 * np.log10(m0), color=COLORS["master"], label="$G^a_{nc}$ free")
    a.semilogx(f, 20 * np.log10(m1), "--", color=COLORS["slave"],
               label=f"$G^a_c$ contact (K={stiffness:g} N/m, D={damping:g} N s/m)")
    b.semilogx(f, np.degrees(p0), color=COLORS["master"])
    b.semilogx(f, np.degrees(np.unwrap(p1)), "--", color=COLORS["slave"])
    if dither_frequency:
        att = attenuation(mass, dither_frequency, stiffness, damping)
        for axis in (a, b):
            axis.axvline(dither_frequency, color=COLORS["event"], lw=0.6, ls=":")
        g_d, _ = frequency_response(mass, dither_frequency, stiffness, damping, contact=True)
        a.plot([dither_frequency], [20 * np.log10(g_d)], "o", color=COLORS["event"], ms=3)
        a.annotate(f"$f_d$ = {dither_frequency:g} Hz: ×{att:.3f} (−{100 * (1 - att):.1f} %)",
                   (dither_frequency, 20 * np.log10(g_d)), fontsize=6, xytext=(5, 2),
                   textcoords="offset points", color=COLORS["event"])
    a.set_ylabel("gain [dB re (m/s$^2$)/N]")
    b.set_ylabel("phase [deg]")
    b.set_xlabel("frequency [Hz]")
    legend(a, loc="lower right")
    return fig


def forgetting_law(error, alpha1=0.05, alpha2=500.0, alpha3=2.0):
    """The error-dependent forgetting factor (4.23):
    ``β = 1 − α1 (atan(α2 (|ε| − α3))/π + 1/2)``; ``error`` in N, α2 in 1/N, α3 in N.

    Parameters
    ----------
    error : float or array_like
        Estimation error ε (N).
    alpha1 : float
        α1 (dimensionless).
    alpha2 : float
        α2 (1/N).
    alpha3 : float
        α3 (N).
    """
    e = np.abs(np.asarray(error, dtype=float))
    return 1.0 - alpha1 * (np.arctan(alpha2 * (e - alpha3)) / np.pi + 0.5)


@figure_function
def plot_forgetting_law(ax=None, alpha1=0.05, alpha2=500.0, alpha3=2.0, variations=True,
                        error=None):
    """The forgetting law β(ε) of (4.23) (fig. 4.1) with the listing's α1, α2, α3 and, with
    ``variations``, the effect of each parameter (half and double).

    Parameters
    ----------
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    alpha1 : float
        α1 (dimensionless).
    alpha2 : float
        α2 (1/N).
    alpha3 : float
        α3 (N).
    variations : bool
        Also draw each parameter halved or doubled.
    error : array_like, optional
        Errors ε (N) on the x axis.
    """
    fig, (a,) = new_axes(ax, nrows=1, height=1.8)
    e = np.linspace(0, 2.5 * alpha3, 800) if error is None else np.asarray(error, dtype=float)
    a.plot(e, forgetting_law(e, alpha1, alpha2, alpha3), color=COLORS["master"], lw=1.3,
           label=f"$\\alpha_1$={alpha1:g}, $\\alpha_2$={alpha2:g}/N, $\\alpha_3$={alpha3:g} N")
    if variations:
        styles = [("--", COLORS["slave"]), (":", COLORS["second"]), ("-.", COLORS["third"])]
        for (ls, col), (name, kw) in zip(styles, (
                ("$\\alpha_1$ × 2", dict(alpha1=2 * alpha1)),
                ("$\\alpha_2$ ÷ 100", dict(alpha2=alpha2 / 100)),
                ("$\\alpha_3$ ÷ 2", dict(alpha3=alpha3 / 2)))):
            p = dict(alpha1=alpha1, alpha2=alpha2, alpha3=alpha3)
            p.update(kw)
            a.plot(e, forgetting_law(e, **p), ls, color=col, label=name)
    a.axhline(1 - alpha1, color=COLORS["error"], lw=0.5, ls=":")
    a.set_xlabel("force error $|\\varepsilon|$ [N]")
    a.set_ylabel("forgetting factor $\\beta$ [-]")
    a.ticklabel_format(axis="y", useOffset=False)
    legend(a, loc="lower left")
    return fig
