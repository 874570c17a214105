"""Figures of runs and models (matplotlib; no window is ever opened: figures are bare
``matplotlib.figure.Figure`` objects rendered by Agg or SVG on save).

One function per figure content of the thesis; every function takes ``ax=None`` (an axes or a
sequence of axes to draw into, else a new figure in the house style :mod:`.style`) and
returns its Figure; every axis carries its unit.  Run figures accept a
:class:`~palpate.simulation.Run`, or the ``(signals, metadata)`` pair of
:func:`palpate.recordings.io.read_signals`.

==========================  =====================================  ==========================
function                    content                                thesis
==========================  =====================================  ==========================
plot_forces                 forces, master-slave force error       fig. 7.4
plot_initial_transient      DOB, RFOB, disturbances at the start   fig. 7.5
plot_positions              positions, tracking error              figs 7.6, 7.9
plot_estimates              estimates against the truth            figs 7.10, 7.15, 7.16, 7.25
plot_beta                   forgetting factor                      fig. 7.11
plot_exponent_beta          exponent and forgetting factor         figs 7.17, 7.26
plot_estimated_force        estimated force and its error          figs 7.12, 7.18
plot_conditions             conditions (4.28), (4.29)              figs 7.19, 7.20
plot_condition_4_33         condition (4.33)                       fig. 7.28
plot_penetration            penetration, minimum kept              fig. 7.27
plot_contact_force          force and threshold                    fig. 5.1
plot_contact_position       position and detected surface          fig. 5.2
plot_dither_acceleration    acceleration and dither                fig. 5.8
plot_goertzel               Goertzel magnitude and phase           fig. 5.9, Table 5.2
plot_deformation            stiffness and penetration              fig. 6.2, Table 6.1
plot_rupture                force, penetration, k, regimes         figs 1.7, 1.8
plot_hysteresis             hysteresis loop and power flow         figs 3.4, 3.5
plot_dither_bode            Bode of the dither transfer functions  fig. 5.7
plot_forgetting_law         forgetting law (4.23)                  fig. 4.1
plot_identification         force-penetration of a recording       (identify)
==========================  =====================================  ==========================
"""
from __future__ import annotations

from pathlib import Path

from ._common import RunView, as_view, robust_limits, save_figure
from .bilateral import plot_forces, plot_initial_transient, plot_positions
from .detection import (goertzel_track, material_regimes, plot_contact_force,
    plot_contact_position, plot_deformation, plot_dither_acceleration, plot_goertzel,
    plot_rupture)
from .identification import (plot_identification, plot_identification_estimates,
    write_identification_figures)
from .estimation import (plot_beta, plot_condition_4_33, plot_conditions, plot_estimated_force,
    plot_estimates, plot_exponent_beta, plot_penetration)
from .style import COLUMN_WIDTH, style, use
from .theory import forgetting_law, plot_dither_bode, plot_forgetting_law, plot_hysteresis

__all__ = [
    "plot_forces", "plot_initial_transient", "plot_positions", "plot_estimates", "plot_beta",
    "plot_exponent_beta", "plot_estimated_force", "plot_conditions", "plot_condition_4_33",
    "plot_penetration", "plot_contact_force", "plot_contact_position",
    "plot_dither_acceleration", "plot_goertzel", "goertzel_track", "plot_deformation",
    "plot_rupture", "material_regimes", "plot_hysteresis", "plot_dither_bode",
    "plot_forgetting_law", "forgetting_law", "plot_run", "KINDS", "applicable_kinds",
    "write_run_figures", "save_figure", "style", "use", "as_view", "RunView",
    "robust_limits", "COLUMN_WIDTH", "plot_identification", "plot_identification_estimates",
    "write_identification_figures",
]

#: ``run.plot(kind)`` names and their functions.
KINDS = {
    "forces": plot_forces,
    "transient": plot_initial_transient,
    "positions": plot_positions,
    "estimates": plot_estimates,
    "beta": plot_beta,
    "exponent-beta": plot_exponent_beta,
    "estimated-force": plot_estimated_force,
    "conditions": plot_conditions,
    "condition-4.33": plot_condition_4_33,
    "penetration": plot_penetration,
    "contact-force": plot_contact_force,
    "contact-position": plot_contact_position,
    "dither": plot_dither_acceleration,
    "goertzel": plot_goertzel,
    "deformation": plot_deformation,
    "rupture": plot_rupture,
}


def applicable_kinds(run) -> list[str]:
    """The figure kinds that apply to a run (e.g. no Goertzel figure without a dither).

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    """
    v = as_view(run)
    kinds = ["forces", "positions"]
    contact = v.contact_time is not None or v.true_contact_time is not None
    if contact:
        kinds += ["estimates", "beta", "estimated-force"]
        if v.exponent_estimated:
            kinds.append("exponent-beta")
        if not v.is_kv:
            method = v.get("estimator.method", "double-stage")
            kinds.append("conditions" if method in ("double-stage", "double-stage-rls")
                         else "condition-4.33")
            kinds.append("penetration")
    if v.get("contact.method") == "dither" and v.has("a_slave_pd"):
        kinds += ["dither", "goertzel"]
    else:
        kinds.append("contact-force")
    kinds.append("contact-position")
    if v.model == "elasto-plastic":
        kinds.append("rupture" if v.get("environment.ultimate_depth") is not None
                     or v.get("environment.ultimate_force") is not None else "deformation")
    return kinds


def plot_run(run, kind="overview", ax=None):
    """One figure of a run by name (:data:`KINDS`), or "overview" (positions and forces).

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    kind : str
        A name of :data:`KINDS`, or ``"overview"``.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw into; default: a new figure in the house style.
    """
    if kind in KINDS:
        return KINDS[kind](run, ax=ax)
    if kind != "overview":
        raise ValueError(f"kind must be one of overview, {', '.join(KINDS)}; got {kind!r}")
    from ._common import new_axes
    with style():
        fig, axes = new_axes(ax, nrows=4, height=1.2)
        plot_positions(run, ax=axes[0:2])
        plot_forces(run, ax=axes[2:4])
    return fig


def write_run_figures(run, directory, kinds=None, formats=("png",)) -> list[Path]:
    """Write the figures of a run into ``directory`` (created): ``KIND.png`` (and the other
    ``formats``, e.g. ``("png", "svg")``) for each of ``kinds`` (default: the applicable
    ones, :func:`applicable_kinds`).  Returns the written paths.

    Parameters
    ----------
    run : Run or RunView or tuple
        A :class:`palpate.simulation.Run`, a :class:`RunView`, or the ``(signals, metadata)`` pair
        of :func:`palpate.recordings.read_signals`.
    directory : str or Path
        Output folder (created).
    kinds : sequence of str, optional
        Figure kinds (:data:`KINDS`).
    formats : sequence of str
        File formats to write, e.g. ``("png", "svg")``.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind in (kinds or applicable_kinds(run)):
        fig = KINDS[kind](run)
        paths += save_figure(fig, out / kind, formats)
    return paths
