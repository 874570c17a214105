"""Figures of runs (matplotlib, Agg backend).  Every function takes ``ax=None`` and returns the
Figure; every axis carries its unit.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_positions", "plot_forces", "plot_estimates", "plot_run", "write_run_figures",
           "plot_identification", "plot_identification_estimates", "write_identification_figures"]


def _axes(ax, nrows=1):
    import matplotlib
    if ax is None:
        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(nrows, 1, sharex=True, figsize=(8, 2.6 * nrows),
                                 squeeze=False)
        return fig, list(axes[:, 0])
    axes = list(np.atleast_1d(ax))
    return axes[0].figure, axes


def plot_positions(run, ax=None):
    """Master and slave positions, environment and detected contact position (figs 7.6, 5.2)."""
    fig, (a,) = _axes(ax)
    s = run.signals
    a.plot(s["time"], s["x_master"] * 1e3, label="master $x_M$")
    a.plot(s["time"], s["x_slave"] * 1e3, "--", label="slave $x_S$")
    a.axhline(run.scenario.environment.position * 1e3, color="k", lw=0.8,
              label="environment $x_{env}$")
    if run.summary["contact"].get("position") is not None:
        a.axhline(run.summary["contact"]["position"] * 1e3, color="C3", lw=0.8, ls=":",
                  label="detected contact")
    a.set_xlabel("time [s]")
    a.set_ylabel("position [mm]")
    a.legend(loc="best", fontsize=8)
    return fig


def plot_forces(run, ax=None):
    """Operator, contact and observer forces, and the transparency error F_M - F_c (fig. 7.4)."""
    fig, (a,) = _axes(ax)
    s = run.signals
    a.plot(s["time"], s["f_operator"], label="operator $F_M$")
    a.plot(s["time"], s["f_contact"], label="contact force $F_c$")
    a.plot(s["time"], s["f_slave_rfob"], "--", label="slave RFOB")
    a.plot(s["time"], s["f_operator"] - s["f_contact"], color="0.5", lw=0.8,
           label="$F_M - F_c$")
    a.set_xlabel("time [s]")
    a.set_ylabel("force [N]")
    a.legend(loc="best", fontsize=8)
    return fig


def plot_estimates(run, ax=None):
    """Estimated parameters against the truth, and the forgetting factor (figs 7.10, 7.16)."""
    fig, axes = _axes(ax, nrows=4)
    s, truth = run.signals, run.summary["estimator"]["truth"]
    rows = (("k_hat", "stiffness", "stiffness $\\hat k$ [N/m$^n$]"),
            ("lambda_hat", "damping", "damping $\\hat\\lambda$ [N s/m$^{n+1}$]"),
            ("n_hat", "exponent", "exponent $\\hat n$ [-]"))
    for a, (col, key, label) in zip(axes, rows):
        a.plot(s["time"], s[col], label="estimate")
        a.axhline(truth[key], color="k", lw=0.8, ls="--", label="truth")
        a.set_ylabel(label)
        a.legend(loc="best", fontsize=8)
    axes[3].plot(s["time"], s["beta"])
    axes[3].set_ylabel("forgetting factor $\\beta$ [-]")
    axes[3].set_xlabel("time [s]")
    return fig


_KINDS = {"positions": plot_positions, "forces": plot_forces, "estimates": plot_estimates}


def plot_run(run, kind="overview", ax=None):
    """One figure of a run: "positions", "forces", "estimates" or "overview" (positions and
    forces)."""
    if kind in _KINDS:
        return _KINDS[kind](run, ax=ax)
    if kind != "overview":
        raise ValueError(f"kind must be one of overview, {', '.join(_KINDS)}; got {kind!r}")
    fig, axes = _axes(ax, nrows=2)
    plot_positions(run, ax=axes[0])
    plot_forces(run, ax=axes[1])
    return fig


def write_run_figures(run, directory) -> list[Path]:
    """Write positions.png, forces.png and estimates.png into ``directory`` (created)."""
    import matplotlib.pyplot as plt
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind, fn in _KINDS.items():
        fig = fn(run)
        fig.tight_layout()
        path = out / f"{kind}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


# ------------------------------------------------------------------ identification figures
def _model_force(model, p, d, v):
    if p is None or p.get("stiffness") is None:
        return None
    lam = p.get("damping") or 0.0
    if model == "kelvin-voigt":
        return p["stiffness"] * d + lam * v
    return (p["stiffness"] + lam * v) * d ** p["exponent"]


def plot_identification(ident, ax=None):
    """Force against penetration on the contact samples, with the online and offline models
    evaluated on the same samples (:class:`palpate.identification.Identification`)."""
    fig, axes = _axes(ax)
    a = axes[0]
    s = ident.signals
    m = s["in_contact"].astype(bool)
    d, v, f = s["penetration"][m], s["velocity"][m], s["force"][m]
    a.plot(d * 1e3, f, ".", ms=2, color="0.6", label="recording (contact)")
    summ = ident.summary
    o = np.argsort(d)
    for label, p, style in (("online " + summ["method"], summ["parameters"], "-"),
                            ("offline least squares",
                             (summ.get("offline") or {}).get("parameters"), "--")):
        fh = _model_force(summ["model"], p, d, v)
        if fh is not None:
            a.plot(d[o] * 1e3, fh[o], style, lw=1, label=label)
    a.set_xlabel("penetration δ [mm]")
    a.set_ylabel("contact force [N]")
    a.legend(loc="upper left", fontsize=8)
    return fig


def plot_identification_estimates(ident, ax=None):
    """Online stiffness, damping and exponent against time."""
    fig, axes = _axes(ax, nrows=3)
    s = ident.signals
    t = s["time"]
    for a, key, unit in zip(axes, ("stiffness", "damping", "exponent"),
                            ("N/m^n", "N s/m^(n+1)", "-")):
        a.plot(t, s[key], lw=1)
        a.set_ylabel(f"{key} [{unit}]")
    axes[-1].set_xlabel("time [s]")
    return fig


def write_identification_figures(ident, directory) -> list[Path]:
    """Write force_penetration.png and estimates.png into ``directory`` (created)."""
    import matplotlib.pyplot as plt
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fn in (("force_penetration", plot_identification),
                     ("estimates", plot_identification_estimates)):
        fig = fn(ident)
        fig.tight_layout()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
