"""Figures of an identification (:class:`palpate.identification.Identification`): the force
against the penetration with the online and offline models, and the online estimates."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ._common import figure_function, legend, new_axes, save_figure


def _model_force(model, parameters, d, v):
    """Force (N) of the identified model (3.5) or (3.8) at penetration ``d`` (m) and rate
    ``v`` (m/s); None where no stiffness was identified (a non-identifiable λ counts as 0)."""
    if parameters is None or parameters.get("stiffness") is None:
        return None
    lam = parameters.get("damping") or 0.0
    if model == "kelvin-voigt":
        return parameters["stiffness"] * d + lam * v
    return (parameters["stiffness"] + lam * v) * d ** parameters["exponent"]


@figure_function
def plot_identification(ident, ax=None):
    """Force (N) against penetration (mm) on the contact samples, with the online and the
    offline least-squares models evaluated on the same samples.

    Parameters
    ----------
    ident : palpate.identification.Identification
        The result of :func:`palpate.identify`.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    """
    fig, (a,) = new_axes(ax, nrows=1, height=2.4)
    s = ident.signals
    m = s["in_contact"].astype(bool)
    d, v, f = s["penetration"][m], s["velocity"][m], s["force"][m]
    a.plot(d * 1e3, f, ".", ms=1.5, color="0.6", label="recording (contact)")
    summary = ident.summary
    order = np.argsort(d)
    for label, p, ls in (("online " + summary["method"], summary["parameters"], "-"),
                         ("offline least squares",
                          (summary.get("offline") or {}).get("parameters"), "--")):
        fh = _model_force(summary["model"], p, d, v)
        if fh is not None:
            a.plot(d[order] * 1e3, fh[order], ls=ls, lw=1, label=label)
    a.set_xlabel("penetration δ [mm]")
    a.set_ylabel("contact force [N]")
    legend(a, loc="upper left")
    return fig


@figure_function
def plot_identification_estimates(ident, ax=None):
    """Online stiffness, damping and exponent against time (s).

    Parameters
    ----------
    ident : palpate.identification.Identification
        The result of :func:`palpate.identify`.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    """
    kv = ident.summary["model"] == "kelvin-voigt"
    rows = (("stiffness", "N/m"), ("damping", "N s/m")) if kv else \
        (("stiffness", "N/m^n"), ("damping", "N s/m^(n+1)"), ("exponent", "1"))
    fig, axes = new_axes(ax, nrows=len(rows))
    s = ident.signals
    for a, (key, unit) in zip(axes, rows):
        a.plot(s["time"], s[key], lw=1)
        a.set_ylabel(f"{key} [{unit}]")
    axes[-1].set_xlabel("time [s]")
    return fig


def write_identification_figures(ident, directory, formats=("png",)) -> list[Path]:
    """Write ``force_penetration`` and ``estimates`` figures into ``directory`` (created).

    Parameters
    ----------
    ident : palpate.identification.Identification
        The result of :func:`palpate.identify`.
    directory : str or Path
        Output folder (created).
    formats : sequence of str
        File formats to write, e.g. ``("png", "svg")``.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fn in (("force_penetration", plot_identification),
                     ("estimates", plot_identification_estimates)):
        paths += save_figure(fn(ident), out / name, formats)
    return paths
