"""Thesis items of the detection chapters: threshold (§5.1, figs 5.1-5.2) and dither +
Goertzel (§5.2, Table 5.2, figs 5.7-5.9) contact detection, the stiffness drop at a plastic
deformation (Table 6.1, fig. 6.2) and the rupture (§1.3.2, figs 1.7-1.8) in the loop.
"""
from __future__ import annotations

import numpy as np

from .item import Item, relative_error, rounded, significant

__all__ = ["fig_5_2", "table_5_2", "table_6_1", "rupture_1_3_2"]


# ------------------------------------------------------------------------------ chapter 5
def fig_5_2(runs):
    from .. import plots
    r = runs("threshold-5.1")
    c = r.summary["contact"]
    off = c["position"] - r.scenario.environment.position
    return Item(
        "fig-5.2", "Threshold detection: force and threshold (5.1), detected surface (5.2)",
        "threshold-5.1",
        thesis={"x_env": 0.02, "x_env_detected": 0.02012, "offset_um": 120.0},
        palpate={"x_env": r.scenario.environment.position,
                 "x_env_detected": rounded(c["position"], 7), "offset_um": rounded(off * 1e6, 1),
                 "threshold_N": r.scenario.contact.force_threshold},
        match=bool(off > 0 and abs(off * 1e6 - 120.0) <= 60.0),
        criterion="the detected surface lies beyond the true one by 120 ± 60 µm",
        explanation=("The thesis does not give the environment of figs 5.1-5.2; on the soft "
                     "environment of section 7.4 a 0.1 N threshold is reached "
                     f"{off * 1e6:.0f} µm into the material (the offset grows as the "
                     "threshold over the stiffness, (F_th/k)^(1/n))."),
        figures=[("force-threshold", plots.plot_contact_force(r)),
                 ("position", plots.plot_contact_position(r))])


def table_5_2(runs):
    from .. import plots
    r = runs("dither-5.2.2")
    c = r.summary["contact"]
    red = c["reduction"]
    k, d = r.scenario.environment.stiffness, r.scenario.environment.damping
    return Item(
        "table-5.2", "Dither + Goertzel: 10 Hz magnitude in free motion and in contact "
        "(Table 5.2, figs 5.7-5.9)", "dither-5.2.2",
        thesis={"magnitude_free": 0.999626, "magnitude_contact": 0.027220, "reduction": 0.973},
        palpate={"magnitude_free": rounded(c["magnitude_free"]),
                 "magnitude_contact": rounded(c["magnitude_contact"]),
                 "reduction": rounded(red, 4),
                 "contact_position_error_um": rounded(c["position_error"] * 1e6, 2)},
        match=bool(red >= 0.95),
        criterion="magnitude reduction >= 95 % (thesis 97.3 %)",
        explanation=("" if red >= 0.973 else
                     f"Reduction {100 * red:.1f} % against 97.3 %: the in-contact level "
                     "includes the windows right after the impact, where the derivative "
                     "transient the thesis mentions ('a brief discontinuity') still rings; "
                     "the free level agrees to 1 %."),
        figures=[("acceleration-dither", plots.plot_dither_acceleration(r)),
                 ("goertzel", plots.plot_goertzel(r)),
                 ("bode", plots.plot_dither_bode(mass=2 * r.scenario.plant.mass,
                                                 stiffness=k, damping=d,
                                                 dither_frequency=r.scenario.contact.dither_frequency))])


# ------------------------------------------------------------------------------ chapter 6
def _flow_stiffness(run):
    """Median stiffness estimate during plastic flow: after the deformation event (+50 ms)
    while the slave still penetrates faster than 1 mm/s."""
    s = run.signals
    ev = [e for e in run.summary["events"] if e["type"] == "plastic-deformation"]
    if not ev:
        return None, None
    t = s["time"]
    sel = (t > ev[0]["time"] + 0.05) & (s["v_slave_pd"] > 1e-3)
    return (float(np.median(s["k_hat"][sel])) if sel.any() else None), ev[0]


def table_6_1(runs):
    from .. import plots
    r = runs("table-6.1")
    k_flow, ev = _flow_stiffness(r)
    before = ev["stiffness_before"] if ev else None
    red = 1 - k_flow / before if (k_flow is not None and before) else None
    p = runs("clay-plasticine")
    kp, evp = _flow_stiffness(p)
    ok = before is not None and relative_error(before, 11196.69) < 0.02 and k_flow is not None \
        and relative_error(k_flow, 380.08) < 0.25
    return Item(
        "table-6.1", "Stiffness before and after a plastic deformation (Table 6.1, fig. 6.2)",
        "table-6.1",
        thesis={"stiffness_before": 11196.692148, "stiffness_after": 380.078845,
                "reduction": 0.966},
        palpate={"stiffness_before": significant(before),
                 "stiffness_during_flow": significant(k_flow),
                 "reduction": rounded(red, 4),
                 "stiffness_at_detection": significant(ev["stiffness_after"]) if ev else None,
                 "plasticine_before": significant(evp["stiffness_before"]) if evp else None,
                 "plasticine_during_flow": significant(kp),
                 "plasticine_inputs": {"stiffness": 2508.0, "yield_force": 0.94,
                                       "hardening": 50.0}},
        match=bool(ok),
        criterion="before within 2 % of 11 197 N/m and the flow estimate within 25 % of "
                  "380 N/m",
        explanation=(
            "Partly built in: the preset's 11 200 N/m and 380 N/m hardening are inputs taken "
            "from Table 6.1. The estimate at the detection itself is negative "
            f"({ev['stiffness_after']:.0f} N/m; a Kelvin-Voigt fit with no force offset "
            "meets the yield knee) and is reported unclipped; the thesis' 380 N/m is the "
            "estimate during the plastic flow, read here as the median over the flow "
            "(v > 1 mm/s). The first-principles plasticine (not from the table) gives "
            f"{evp['stiffness_before']:.0f} -> {kp:.0f} N/m." if ev and evp and kp else
            "no deformation event"),
        figures=[("stiffness-penetration", plots.plot_deformation(r)),
                 ("plasticine", plots.plot_deformation(p))])


# ---------------------------------------------------------------------------- section 1.3.2
def rupture_1_3_2(runs):
    from .. import plots
    r = runs("rupture-1.3.2")
    ev = [e for e in r.summary["events"] if e["type"] == "rupture"]
    from ..plots import material_regimes
    reg = material_regimes(r)
    onset = next((t0 for t0, _, n in reg if n == "broken"), None)
    env = r.summary.get("environment", {})
    pal = {"rupture_onset_s": rounded(onset, 4),
           "rupture_detected_s": rounded(ev[0]["reported_time"], 4) if ev else None,
           "max_penetration_mm": rounded(env.get("max_penetration", float("nan")) * 1e3, 3),
           "ultimate_depth_mm": rounded((r.scenario.environment.ultimate_depth
                                   - 0.0) * 1e3, 3)}
    delay = (ev[0]["reported_time"] - onset) if ev and onset is not None else None
    past = env.get("max_penetration", float("inf")) - r.scenario.environment.ultimate_depth
    pal["detection_delay_ms"] = rounded(delay * 1e3, 2) if delay is not None else None
    pal["travel_past_rupture_mm"] = rounded(past * 1e3, 3)
    ok = delay is not None and delay <= 0.010 and past <= 0.002
    return Item(
        "rupture-1.3.2", "Elastic, plastic, breaking (§1.3.2, figs 1.7-1.8) in the loop",
        "rupture-1.3.2",
        thesis={"regimes": ["elastic", "plastic", "breaking"],
                "goal": "detect the rupture within 10 ms, stop within 2 mm past it"},
        palpate=pal, match=bool(ok),
        criterion="rupture detected within 10 ms of its onset and the slave stopped within "
                  "2 mm past the rupture point",
        explanation=(("Not a thesis number: the thesis describes the three regimes but "
                      "simulates no rupture. " if ok else "")
                     + "The rupture (force fallen by 30 % from its peak while the slave moved "
                     "20 µm beyond it, for 1 ms) starts the countermeasure "
                     "(deformation.countermeasure_on = rupture; retract with 6 N); the "
                     "decision reaches the loop at the next 10 ms block. The plastic "
                     "deformation before it is detected too, but does not stop the press."
                     + ("" if ok else " The criterion is not met here: the detection took "
                        + (f"{delay * 1e3:.1f} ms" if delay is not None else "too long")
                        + f" and the slave travelled {past * 1e3:.2f} mm past the rupture.")),
        figures=[("rupture", plots.plot_rupture(r))])
