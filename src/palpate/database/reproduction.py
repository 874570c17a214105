"""Virtual reproduction of a stored environment to an operator (thesis figures 1.2c and 1.4).

``reproduce(entry)`` renders a stored environment to the master: the same plant, DOB, RFOB
and acceleration-based bilateral control as the closed loop (same scenario keys), the real
environment replaced by the stored model.  Two renderings (docs/database.md, "Virtual
reproduction"):

``"bilateral"`` (default)
    the master feels the model through the bilateral coupling it felt in teleoperation: a
    *virtual slave* (the scenario's slave motor, its DOB and RFOB) follows the master through
    the position loop of (2.8) and touches the stored model at the stored contact position;
    its RFOB force is fed back to the master through the force loop of (2.7).  It is computed
    by the closed loop's own kernel (:func:`palpate.simulation.simulate`) with the stored
    model as the environment, so it cannot drift from the closed loop.
``"direct"``
    the master alone (:mod:`palpate.core.database.reproduction`): the model's force at the master's
    own penetration past the stored contact position is fed back as the slave's reaction force,
    with no differential mode (the ideal transparent rendering of figure 1.4).

When the entry's source is a simulated run, the reproduction is compared with it
(:func:`fidelity`).
"""
from __future__ import annotations

import dataclasses
import math
import time as _time

import numpy as np

from ..errors import PalpateInputError
from .._numbers import finite_or_none

__all__ = ["reproduce", "Reproduction", "fidelity", "RENDERINGS", "REPRODUCTION_COLUMNS"]

#: Renderings of the stored model (see the module docstring).
RENDERINGS = ("bilateral", "direct")

#: Columns of a reproduction (both renderings).  ``penetration`` is the master's,
#: ``max(x_master - x_contact, 0)`` [m]; ``x_virtual``, ``v_virtual`` [m, m/s] the point where
#: the model is rendered (the virtual slave's position and velocity; the master's position
#: and pseudo-derivative velocity in the direct rendering), ``virtual_penetration`` its
#: penetration (from the measured position in the direct rendering), ``contact`` 1 where it is > 0,
#: ``f_virtual`` [N] the model's force there and ``f_feedback`` [N] the force fed back to the
#: master's force loop as the slave's reaction (the virtual slave's RFOB; ``f_virtual`` itself in
#: the direct rendering).
REPRODUCTION_COLUMNS = ("time", "x_master", "v_master", "v_master_pd", "f_operator",
                        "f_master_dob", "f_master_rfob", "f_master_disturbance", "f_dither",
                        "penetration", "x_contact", "x_virtual", "v_virtual",
                        "virtual_penetration", "contact", "f_virtual", "f_feedback")


@dataclasses.dataclass
class Reproduction:
    """Result of :func:`reproduce`.

    Attributes
    ----------
    entry : Entry
    scenario : Scenario
        The scenario that was run (for the bilateral rendering, with the stored model as its
        environment).
    rendering : str
        "bilateral" or "direct".
    signals : dict of str to ndarray
        :data:`REPRODUCTION_COLUMNS`: time [s], x_master [m], v_master, v_master_pd [m/s],
        f_operator, f_master_dob, f_master_rfob (the force the operator feels) [N],
        penetration (the master's) [m], x_virtual, virtual_penetration [m], f_virtual (the
        rendered model force), f_feedback [N], ...
    summary : dict
        JSON-ready: entry, rendering, rendered model, scenario, steps, contact, fidelity,
        warnings.
    source_signals : dict or None
        The source run's signals (simulated sources).
    """

    entry: object
    scenario: object
    signals: dict
    summary: dict
    source_signals: dict | None = None
    elapsed: float = 0.0
    rendering: str = "bilateral"

    def plot(self, ax=None):
        """The force the operator feels, reproduction and source run, in one figure."""
        return plot_reproduction(self, ax=ax)


def _source_scenario(entry, overrides: dict):
    from ..scenario.schema import build_scenario, load_scenario
    sc = entry.source.get("scenario") if entry.source.get("kind") == "simulation" else None
    if sc:
        base = build_scenario(entry.source.get("path") or entry.name, sc, "", None)
        return base.with_overrides(**overrides) if overrides else base
    return load_scenario("appendix-a", overrides)


def _rendered(entry, warnings: list, surface: float) -> tuple[np.ndarray, dict]:
    from ..core.database import reproduction as V
    p = dict(entry.parameters)
    ident = entry.identifiable or {}
    for key in ("stiffness", "damping", "exponent"):
        if key == "exponent" and entry.model == "kelvin-voigt":
            continue
        if not ident.get(key, True):
            warnings.append(f"{key} was not identifiable (std {entry.std.get(key)!r}): "
                            f"reproduced with the identified value {p[key]:.6g}")
    src_env = ((entry.source.get("scenario") or {}).get("environment") or {}).get("model")
    if entry.source.get("kind") == "simulation" and src_env == "elasto-plastic":
        warnings.append(f"the source run's environment is elasto-plastic; the stored "
                        f"{entry.model} model has no yield or rupture, so the reproduction "
                        "shows neither")
    if not (math.isfinite(p["damping"]) and p["damping"] >= 0.0):
        warnings.append(f"damping {p['damping']:.6g} is not physical (negative or not "
                        "finite): reproduced with damping 0")
        p["damping"] = 0.0
    if entry.source.get("kind") == "simulation":
        pos = entry.contact.get("position")
        if pos is None or not math.isfinite(pos):
            raise PalpateInputError(f"entry {entry.id} ({entry.name}): no contact position "
                                    "stored; cannot render it")
    else:
        # a recording's positions are in its own frame (a lever, a test machine): the surface
        # is placed where the scenario puts the environment, ahead of the master
        pos = float(surface)
        warnings.append(f"the source is a recording: its surface is rendered at the "
                        f"scenario's environment.position = {pos:g} m")
    env = np.zeros(V.N_VIRTUAL_ENV)
    env[V.VE_MODEL] = 0 if entry.model == "kelvin-voigt" else 1
    env[V.VE_STIFFNESS] = p["stiffness"]
    env[V.VE_DAMPING] = p["damping"]
    env[V.VE_EXPONENT] = 1.0 if entry.model == "kelvin-voigt" else p["exponent"]
    env[V.VE_POSITION] = pos
    return env, {"model": entry.model, "parameters": p, "contact_position": pos}


def reproduce(entry, source_signals: dict | None = None, *, operator: str | None = None,
              overrides: dict | None = None, rendering: str = "bilateral") -> Reproduction:
    """Reproduce a stored environment to the master.

    Parameters
    ----------
    entry : palpate.database.Entry
    source_signals : dict, optional
        The source run's signals, for the fidelity (``Database.source_signals(entry)``).
    operator : str, optional
        Operator profile (``palpate.scenario.OPERATOR_PROFILES``: "appendix-a", "constant",
        "sine", "ramp", "from-file", "piecewise"); default: the source run's (appendix-a when
        the source is a recording).
    overrides : dict, optional
        ``{"section.key": value}`` scenario overrides (e.g. ``operator.force``,
        ``simulation.steps``, ``plant.slave_disturbance`` for the virtual slave).
    rendering : {"bilateral", "direct"}
        Through a virtual slave and the bilateral coupling (default), or at the master's own
        penetration (the master alone); see the module docstring.

    Returns
    -------
    Reproduction
    """
    from ..scenario.schema import OPERATOR_PROFILES
    if rendering not in RENDERINGS:
        raise PalpateInputError(f"--rendering {rendering!r}: unknown rendering; allowed: "
                                + ", ".join(RENDERINGS))
    ov = dict(overrides or {})
    if operator is not None:
        if operator not in OPERATOR_PROFILES:
            raise PalpateInputError(f"--operator {operator!r}: unknown profile; allowed: "
                                    + ", ".join(OPERATOR_PROFILES))
        ov["operator.profile"] = operator
    sc = _source_scenario(entry, ov)
    warnings: list[str] = []
    env, rendered = _rendered(entry, warnings, sc.environment.position)
    if rendering == "direct":
        sc, sig, contact_time, diverged, elapsed = _run_direct(sc, env)
    else:
        sc, sig, contact_time, diverged, elapsed = _run_bilateral(sc, rendered)
    summary = {
        "entry": {"id": entry.id, "name": entry.name, "model": entry.model,
                  "parameters": dict(entry.parameters)},
        "rendering": rendering,
        "rendered": rendered,
        "scenario": sc.name, "operator": sc.operator.profile, "steps": sc.simulation.steps,
        "sample_time": sc.simulation.sample_time,
        "contact": {"time": contact_time, "position": rendered["contact_position"]},
        "max_penetration": (finite_or_none(np.max(sig["penetration"])) if sig["time"].size
                            else None),
        "max_force": finite_or_none(np.max(sig["f_master_rfob"])) if sig["time"].size else None,
        "fidelity": None,
        "warnings": warnings,
    }
    if diverged is not None:
        summary["diverged"] = diverged
    rep = Reproduction(entry=entry, scenario=sc, signals=sig, summary=summary,
                       source_signals=source_signals, elapsed=elapsed, rendering=rendering)
    if source_signals is not None:
        summary["fidelity"] = fidelity(rep, source_signals)
    return rep


def _run_direct(sc, env):
    """The master alone against the model at its own penetration (core.virtual)."""
    from ..core.database import reproduction as V
    from ..simulation.closed_loop import operator_table, kernel_parameters
    p = kernel_parameters(sc)
    s = np.zeros(V.N_VIRTUAL_STATE)
    s[V.VS_COUNTER] = sc.simulation.log_every
    steps, count = sc.simulation.steps, sc.simulation.log_every
    log = np.empty(((steps - 1) // count + 1, V.N_VIRTUAL_LOG))
    table_t, table_f = operator_table(sc)
    if sc.plant.current_noise > 0:
        noise = np.random.default_rng(sc.simulation.seed).standard_normal((steps, 1))
        noise *= sc.plant.current_noise
    else:
        noise = np.empty((0, 1))
    t0 = _time.perf_counter()
    rows = V.run_virtual_block(p, env, s, 0, steps, log, 0, noise, table_t, table_f)
    elapsed = _time.perf_counter() - t0
    raw = {n: log[:rows, j] for j, n in enumerate(V.VIRTUAL_LOG_NAMES)}
    diverged = first_divergence(raw, count)
    if diverged is not None:  # keep what came before (design: exit code 3)
        keep = diverged.pop("row")
        raw = {k: v[:keep] for k, v in raw.items()}
    x_c = env[V.VE_POSITION]
    sig = {k: raw[k] for k in REPRODUCTION_COLUMNS if k in raw and k != "penetration"}
    sig["penetration"] = np.maximum(raw["x_master"] - x_c, 0.0)
    sig["x_virtual"] = raw["x_master"]
    sig["v_virtual"] = raw["v_master_pd"]
    sig["virtual_penetration"] = raw["penetration"]  # measured (encoder) position
    sig["f_feedback"] = raw["f_virtual"]
    sig = {k: sig[k] for k in REPRODUCTION_COLUMNS}
    contact_time = float(s[V.VS_TIME_C]) if s[V.VS_TRIGGER] != 0.0 else None
    return sc, sig, contact_time, diverged, elapsed


def _run_bilateral(sc, rendered):
    """The master and a virtual slave in the closed loop, the stored model as environment."""
    from ..simulation.closed_loop import simulate
    p = rendered["parameters"]
    hc = rendered["model"] != "kelvin-voigt"
    x_c = rendered["contact_position"]
    run_sc = sc.with_overrides(**{
        "environment.model": rendered["model"],
        "environment.stiffness": float(p["stiffness"]),
        "environment.damping": float(p["damping"]),
        "environment.exponent": float(p["exponent"]) if hc else None,
        "environment.position": float(x_c)})
    run = simulate(run_sc)
    r = run.signals
    sig = {k: r[k] for k in ("time", "x_master", "v_master", "v_master_pd", "f_operator",
                             "f_master_dob", "f_master_rfob", "f_master_disturbance",
                             "f_dither")}
    sig["penetration"] = np.maximum(r["x_master"] - x_c, 0.0)
    sig["x_contact"] = np.full(r["time"].shape, float(x_c))
    sig["x_virtual"] = r["x_slave"]
    sig["v_virtual"] = r["v_slave"]
    sig["virtual_penetration"] = np.maximum(r["x_slave"] - x_c, 0.0)
    sig["contact"] = (r["x_slave"] > x_c).astype(float)
    sig["f_virtual"] = r["f_contact"]
    sig["f_feedback"] = r["f_slave_rfob"]
    sig = {k: sig[k] for k in REPRODUCTION_COLUMNS}
    return run_sc, sig, run.summary["contact"]["time"], run.diverged, run.elapsed


def first_divergence(sig: dict, log_every: int) -> dict | None:
    """The first logged row with a non-finite value: ``{"time", "step", "signal", "row"}``.

    Parameters
    ----------
    sig : dict of ndarray
        The reproduction's logged columns (``time`` in s first).
    log_every : int
        Steps per logged row.

    Returns
    -------
    dict or None
        None when every value is finite.
    """
    bad = None
    for name, v in sig.items():
        idx = np.flatnonzero(~np.isfinite(v))
        if idx.size and (bad is None or idx[0] < bad[0]):
            bad = (int(idx[0]), name)
    if bad is None:
        return None
    row, name = bad
    t = sig["time"][row] if np.isfinite(sig["time"][row]) else None
    return {"time": None if t is None else float(t), "step": row * log_every, "signal": name,
            "row": row}


def fidelity(rep: Reproduction, source: dict) -> dict | None:
    """Compare a reproduction with its source run, over the source's contact.

    The contact is the source run's logged rows with ``penetration`` > 0 (from the slave's
    first touch on: the listing holds the penetration while out of the surface); the master's
    penetration is ``max(x_master - x_c, 0)`` with ``x_c``
    the rendered contact position, in both runs.

    ``force_nrmse``: RMS difference of the master's RFOB force (the force the operator feels)
    over the contact, divided by the range of the source's force there.
    ``penetration_error``: RMS difference of the master's penetration over the contact, sample
    by sample, divided by the range of the source's master penetration there.
    ``peak_penetration_error``: ``|max δ_rep - max δ_src| / max δ_src`` of the same.
    ``contact_onset``: the first contact row's time in each run [s] (the reproduction's: where
    the rendered model is first touched).  Returns None when the source lacks the columns or
    its time base differs.
    """
    need = ("time", "x_master", "f_master_rfob", "penetration")
    if any(k not in source for k in need):
        return None
    n = min(len(source["time"]), len(rep.signals["time"]))
    if n == 0 or not np.allclose(source["time"][:n], rep.signals["time"][:n], rtol=0,
                                 atol=1e-9):
        return None
    xc = rep.summary["rendered"]["contact_position"]
    contact = np.asarray(source["penetration"][:n]) > 0
    if contact.sum() < 2:
        return None
    f_src = np.asarray(source["f_master_rfob"][:n])[contact]
    f_rep = rep.signals["f_master_rfob"][:n][contact]
    d_src = np.maximum(np.asarray(source["x_master"][:n]) - xc, 0.0)[contact]
    d_rep = np.maximum(rep.signals["x_master"][:n] - xc, 0.0)[contact]
    peak = float(d_src.max())
    f_rng, d_rng = float(np.ptp(f_src)), float(np.ptp(d_src))
    touched = np.flatnonzero(rep.signals["contact"] > 0)
    return {
        "force_nrmse": finite_or_none(np.sqrt(np.mean((f_rep - f_src) ** 2)) / f_rng) if f_rng > 0
        else None,
        "penetration_error": finite_or_none(np.sqrt(np.mean((d_rep - d_src) ** 2)) / d_rng)
        if d_rng > 0 else None,
        "peak_penetration_error": (finite_or_none(abs(d_rep.max() - peak) / peak) if peak > 0
                                   else None),
        "samples": int(contact.sum()),
        "max_penetration": {"source": peak, "reproduction": float(d_rep.max())},
        "contact_onset": {"source": float(source["time"][np.flatnonzero(contact)[0]]),
                          "reproduction": float(rep.signals["time"][touched[0]])
                          if touched.size else None},
    }


def plot_reproduction(rep: Reproduction, ax=None):
    """The force the operator feels and the master's penetration, reproduction and source run.

    With ``ax=None`` a figure of two panels (force [N], penetration [mm] against time [s]);
    with ``ax`` given, the forces only on it.  Returns the Figure.
    """
    import matplotlib
    if ax is None:
        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
        fig, (ax, ax_d) = plt.subplots(2, 1, figsize=(8, 5.2), sharex=True)
    else:
        fig, ax_d = ax.figure, None
    s = rep.signals
    src = rep.source_signals
    xc = rep.summary["rendered"]["contact_position"]
    if src is not None and "f_master_rfob" in src:
        ax.plot(src["time"], src["f_master_rfob"], label="source run: master force")
    ax.plot(s["time"], s["f_master_rfob"], "--", label="reproduction: master force")
    ax.plot(s["time"], s["f_virtual"], color="0.5", lw=0.8, label="rendered model force")
    ax.set_ylabel("force [N]")
    ax.set_title(f"reproduction of entry {rep.entry.id} ({rep.entry.name}), "
                 f"{rep.rendering} rendering")
    ax.legend(loc="best", fontsize=8)
    if ax_d is not None:
        if src is not None and "x_master" in src:
            ax_d.plot(src["time"], 1e3 * np.maximum(np.asarray(src["x_master"]) - xc, 0.0),
                      label="source run: master penetration")
        ax_d.plot(s["time"], 1e3 * s["penetration"], "--",
                  label="reproduction: master penetration")
        ax_d.set_ylabel("penetration [mm]")
        ax_d.legend(loc="best", fontsize=8)
    (ax_d if ax_d is not None else ax).set_xlabel("time [s]")
    return fig
