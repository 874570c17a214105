"""Reproduction of the thesis' simulated figures and tables (chapters 5-7, and §1.3.2).

Each :class:`Item` runs its preset(s), draws the figure(s) with the same content as the
thesis, and puts the thesis' number or claim beside palpate's, with ``match`` and, where
they differ, the explanation.  ``palpate thesis [--only ID] [-o DIR] [--json]`` writes the
figures (PNG and SVG) and ``thesis.html``; ``--json`` prints
``{"items": [{"id", "title", "thesis", "palpate", "match", "explanation", "figures"}]}``.

The criteria of ``match`` are stated in each item's ``criterion``; they compare what the
thesis states (a number, or a claim such as "converges from any initial value"), not the
thesis' plots pixel by pixel.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Item", "ITEMS", "run_items", "normalise_id", "write_html"]


@dataclass
class Item:
    """One reproduced figure or table."""

    id: str
    title: str
    preset: str
    thesis: dict
    palpate: dict
    match: bool
    criterion: str
    explanation: str = ""
    figures: list = field(default_factory=list)   # [(name, Figure)] before writing
    files: list = field(default_factory=list)     # written paths (str)

    def to_json(self) -> dict:
        return {"id": self.id, "title": self.title, "preset": self.preset,
                "thesis": self.thesis, "palpate": self.palpate, "match": bool(self.match),
                "criterion": self.criterion, "explanation": self.explanation,
                "figures": list(self.files)}


def _plots():
    from .. import plots
    return plots


class _Runs:
    """Simulations shared between items (one run per preset and overrides)."""

    def __init__(self):
        self.cache = {}

    def __call__(self, preset, **overrides):
        from ..simulation.closed_loop import simulate
        key = (preset, tuple(sorted(overrides.items())))
        if key not in self.cache:
            self.cache[key] = simulate(preset, progress=False, **overrides)
        return self.cache[key]


def _r(x, nd=6):
    if x is None:
        return None
    x = float(x)
    return round(x, nd) if math.isfinite(x) else None


def _sig(x, n=5):
    if x is None or not math.isfinite(float(x)):
        return None
    return float(f"{float(x):.{n}g}")


def _after(run, dt=0.5):
    s = run.signals
    tc = run.summary["contact"]["time"]
    return s["time"] >= (tc if tc is not None else 0.0) + dt


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else None


def _rel(a, b):
    return abs(a - b) / abs(b)


# ------------------------------------------------------------------------- chapters 3, 4
def fig_3_4(runs):
    from .. import plots
    from ..models import KelvinVoigt, energy_analysis, restitution_coefficient, simulate_impact
    m = KelvinVoigt(1000.0, 10.0)
    e, h3 = [], []
    for v in (0.05, 0.2):
        imp = simulate_impact(m, 1.0, v)
        e.append(imp.restitution)
        h3.append(energy_analysis(imp.time, imp.delta, imp.force, imp.delta_dot).H3)
    e37 = restitution_coefficient(m, 1.0, 0.1)
    ok = all(abs(x - e37) < 1e-6 for x in e) and all(h > 0 for h in h3)
    return Item(
        "fig-3.4", "Kelvin-Voigt impact: shock at impact, tension at release, H3 > 0, "
        "restitution independent of the speed (fig. 3.4, 3.6, 3.7)", "(model: K=1000 N/m, "
        "D=10 N s/m, m=1 kg)",
        thesis={"H3": "> 0", "restitution": "e = exp(-D pi / sqrt(4 m K - D^2)) (3.7), "
                "independent of v_i", "restitution_3_7": _r(e37, 9)},
        palpate={"impact_speeds": [0.05, 0.2], "restitution": [_r(x, 9) for x in e],
                 "H3_J": [_sig(h) for h in h3]},
        match=bool(ok), criterion="simulated e equals (3.7) to 1e-6 at both speeds, H3 > 0",
        figures=[("hysteresis-power", plots.plot_hysteresis(m, 1.0, 0.1))])


def fig_3_5(runs):
    from .. import plots
    from ..models import HuntCrossley, energy_analysis, restitution_coefficient, simulate_impact
    m = HuntCrossley(1e4, 1e3, 1.2)
    e, e311, h3, h1 = [], [], [], []
    for v in (0.05, 0.2):
        imp = simulate_impact(m, 1.0, v)
        en = energy_analysis(imp.time, imp.delta, imp.force, imp.delta_dot)
        e.append(imp.restitution)
        e311.append(restitution_coefficient(m, 1.0, v))
        h3.append(en.H3)
        h1.append(en.H1)
    ok = all(abs(a - b) < 2e-3 for a, b in zip(e, e311)) and \
        all(h < 1e-5 * x for h, x in zip(h3, h1)) and e[0] > e[1]
    return Item(
        "fig-3.5", "Hunt-Crossley impact: a closed loop, no power into the material during "
        "restitution, restitution falling with the speed (fig. 3.5, 3.10, 3.11)",
        "(model: k=1e4, lambda=1e3, n=1.2, m=1 kg)",
        thesis={"H3": 0.0, "restitution": "e = 1 - 2 lambda v_i / (3 k) (3.11)",
                "restitution_3_11": [_r(x, 6) for x in e311]},
        palpate={"impact_speeds": [0.05, 0.2], "restitution": [_r(x, 6) for x in e],
                 "H3_over_H1": [_sig(h / x) for h, x in zip(h3, h1)]},
        match=bool(ok), criterion="simulated e within 2e-3 of (3.11) (a first-order formula), "
        "H3 < 1e-5 H1 (quadrature noise), e decreasing with v_i",
        explanation="(3.11) is the first-order expansion in lambda v_i / k; the simulated "
                    "impact differs from it by the second-order term.",
        figures=[("hysteresis-power", plots.plot_hysteresis(m, 1.0, 0.1))])


def fig_4_1(runs):
    from .. import plots
    from ..plots import forgetting_law
    a1, a2, a3 = 0.05, 500.0, 2.0
    b = forgetting_law([0.0, a3, 100.0], a1, a2, a3)
    ok = abs(b[1] - (1 - a1 / 2)) < 1e-12 and abs(b[2] - (1 - a1)) < 1e-4 and b[0] > 1 - 1e-4
    return Item(
        "fig-4.1", "Error-dependent forgetting law (4.23) (fig. 4.1)", "(law: listing's "
        "alpha1..3)",
        thesis={"small_error": "beta -> 1", "large_error": "beta -> 1 - alpha1 = 0.95",
                "at_alpha3": 0.975},
        palpate={"beta_at_0N": _r(b[0], 6), "beta_at_alpha3": _r(b[1], 9),
                 "beta_at_100N": _r(b[2], 6)},
        match=bool(ok), criterion="beta(0) > 0.9999, beta(alpha3) = 1 - alpha1/2, "
        "beta(100 N) = 1 - alpha1 to 1e-4",
        figures=[("forgetting-law", plots.plot_forgetting_law(alpha1=a1, alpha2=a2, alpha3=a3))])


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
                 "x_env_detected": _r(c["position"], 7), "offset_um": _r(off * 1e6, 1),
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
        palpate={"magnitude_free": _r(c["magnitude_free"]),
                 "magnitude_contact": _r(c["magnitude_contact"]), "reduction": _r(red, 4),
                 "contact_position_error_um": _r(c["position_error"] * 1e6, 2)},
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
    ok = before is not None and _rel(before, 11196.69) < 0.02 and k_flow is not None \
        and _rel(k_flow, 380.08) < 0.25
    return Item(
        "table-6.1", "Stiffness before and after a plastic deformation (Table 6.1, fig. 6.2)",
        "table-6.1",
        thesis={"stiffness_before": 11196.692148, "stiffness_after": 380.078845,
                "reduction": 0.966},
        palpate={"stiffness_before": _sig(before), "stiffness_during_flow": _sig(k_flow),
                 "reduction": _r(red, 4),
                 "stiffness_at_detection": _sig(ev["stiffness_after"]) if ev else None,
                 "plasticine_before": _sig(evp["stiffness_before"]) if evp else None,
                 "plasticine_during_flow": _sig(kp),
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


# ------------------------------------------------------------------------------ chapter 7
def _segments_times(r):
    """(end of the constant segment, end of the run) of the piecewise profile [s]."""
    op = r.scenario.operator
    return op.start_time + op.segments[0]["duration"], float(r.signals["time"][-1])


def fig_7_4(runs):
    from .. import plots
    r = runs("bilateral-7.4")
    s, t = r.signals, r.signals["time"]
    t_sine, t_end = _segments_times(r)
    e = s["f_operator"] - s["f_contact"]
    const = (t > t_sine - 0.5) & (t <= t_sine)       # the last 0.5 s of the constant force
    sine = t > t_sine + 0.5
    e_const = float(np.max(np.abs(e[const])))
    e_sine = _rms(e[sine])
    F = r.scenario.operator.segments[0]["force"]
    return Item(
        "fig-7.4", "Bilateral control: forces and the master-slave force error under a "
        "constant force, then a sine (fig. 7.4)", "bilateral-7.4",
        thesis={"force_error_constant": "reaches zero after a short transient",
                "force_error_sine": "a small error persists"},
        palpate={"force_error_max_constant_N": _r(e_const, 6),
                 "force_error_rms_sine_N": _r(e_sine, 4),
                 "force_error_rms_sine_over_F": _r(e_sine / F, 4)},
        match=bool(e_const < 0.01 and 0.0 < e_sine < 0.05 * F),
        criterion="|F_M - F_S| < 0.01 N at the end of the constant segment; under the sine "
                  "an rms error above 0 and below 5 % of the force",
        explanation=("The error under the sine comes from the force loop's finite gain "
                     "(K_F = 1), as the thesis says; the sine's amplitude (5 N about 10 N, "
                     "1 Hz) is palpate's choice, the thesis does not give it."),
        figures=[("forces", plots.plot_forces(r))])


def fig_7_5(runs):
    from .. import plots
    r = runs("bilateral-7.4")
    s, t = r.signals, r.signals["time"]
    t_sine, _ = _segments_times(r)
    i = int(np.searchsorted(t, t_sine - 0.01))
    dob, rfob = -s["f_master_dob"][i], s["f_master_rfob"][i]
    dist = r.summary["disturbance"]
    ok = abs(dob - 12.0) < 0.01 and abs(rfob - 10.0) < 0.01 and abs(-dist["master"] - 2) < 1e-3
    return Item(
        "fig-7.5", "Initial transient: DOB = F + F_dist (7.1), RFOB = F (7.2) (fig. 7.5)",
        "bilateral-7.4",
        thesis={"master_dob": 12.0, "master_rfob": 10.0, "master_disturbance": 2.0,
                "F_M": 10.0},
        palpate={"master_dob": _r(dob, 6), "master_rfob": _r(rfob, 6),
                 "master_disturbance": _r(-dist["master"], 6),
                 "slave_disturbance": _r(-dist["slave"], 6),
                 "F_M": _r(s["f_operator"][i], 6),
                 "logged_f_master_dob_sign": "-(F_M + F_M_dist)"},
        match=bool(ok), criterion="master DOB 12 N and RFOB 10 N within 0.01 N under the "
        "constant 10 N, disturbance 2 N",
        explanation=("The listing logs the master DOB with the opposite sign, eFm_dob = "
                     "-(F_M + F_M_dist) (the master motor's force opposes the operator's); the "
                     "figure draws -eFm_dob."),
        figures=[("initial-transient", plots.plot_initial_transient(
            r, window=(0.0, r.scenario.operator.start_time + 0.5)))])


def fig_7_6(runs):
    from .. import plots
    r = runs("bilateral-7.4")
    tr = r.summary["tracking_error"]
    return Item(
        "fig-7.6", "Bilateral control: master and slave positions overlap (fig. 7.6)",
        "bilateral-7.4",
        thesis={"positions": "overlap after a short transition"},
        palpate={"tracking_error_rms_um": _r(tr["rms"] * 1e6, 3),
                 "tracking_error_max_um": _r(tr["max_abs"] * 1e6, 3)},
        match=bool(tr["max_abs"] < 1e-4),
        criterion="|x_M - x_S| below 0.1 mm after the transient",
        figures=[("positions", plots.plot_positions(r))])


def sec_7_4(runs):
    listing = runs("kv-7.10", controller__hold_during_identification=False)
    held = runs("kv-7.10")
    d0, d1 = listing.summary["disturbance"], held.summary["disturbance"]
    e0, e1 = listing.summary["estimate"], held.summary["estimate"]
    ok = abs(d1["master"] + 2.0) < 1e-3 and abs(d1["slave"] + 1.0) < 1e-3 and \
        _rel(e1["stiffness"], 1e3) < 0.02
    return Item(
        "sec-7.4", "x_ENV = 0 (section 7.4): the disturbances identified at standstill, then "
        "the estimation from the first motion", "kv-7.10",
        thesis={"x_env": 0.0, "master_disturbance": 2.0, "slave_disturbance": 1.0},
        palpate={"held": {"master_disturbance": _r(-d1["master"], 5),
                          "slave_disturbance": _r(-d1["slave"], 5),
                          "stiffness": _sig(e1["stiffness"]), "damping": _sig(e1["damping"])},
                 "listing_without_hold": {"master_disturbance": _r(-d0["master"], 5),
                                          "slave_disturbance": _r(-d0["slave"], 5),
                                          "stiffness": _sig(e0["stiffness"]),
                                          "damping": _sig(e0["damping"])}},
        match=bool(ok), criterion="with controller.hold_during_identification: disturbances "
        "2 N and 1 N within 1 mN, K within 2 %",
        explanation=("The listing's motors drift during the standstill (the common mode is "
                     "force-controlled and keeps the velocity of the observers' start-up "
                     "transient), so at x_ENV = 0 the slave presses into the surface and its "
                     "DOB reads the contact force as disturbance "
                     f"({-d0['slave']:+.3f} N instead of 1 N). Holding both motors at 0 during "
                     "the identification (a scenario key, off in appendix-a) makes the "
                     "thesis' setup work."),
        figures=[("held", _plots().plot_positions(held, window=(0.0, 0.6))),
                 ("listing-drift", _plots().plot_positions(listing, window=(0.0, 0.6)))])


def fig_7_9(runs):
    from .. import plots
    r = runs("kv-7.10")
    tr = r.summary["tracking_error"]
    return Item("fig-7.9", "Kelvin-Voigt run: positions overlap (fig. 7.9)", "kv-7.10",
                thesis={"positions": "master and slave overlay"},
                palpate={"tracking_error_rms_um": _r(tr["rms"] * 1e6, 3)},
                match=bool(tr["max_abs"] < 1e-4),
                criterion="|x_M - x_S| below 0.1 mm after the transient",
                figures=[("positions", plots.plot_positions(r))])


def fig_7_10(runs):
    from .. import plots
    r = runs("kv-7.10")
    est = r.summary["estimate"]
    conv = r.summary["estimator"]["converge_time_2pct"]
    tc = r.summary["contact"]["time"]
    ok = _rel(est["stiffness"], 1e3) < 0.02 and _rel(est["damping"], 1e2) < 0.02
    return Item(
        "fig-7.10", "Kelvin-Voigt estimates converge rapidly (fig. 7.10)", "kv-7.10",
        thesis={"stiffness": 1000.0, "damping": 100.0},
        palpate={"stiffness": _sig(est["stiffness"]), "damping": _sig(est["damping"]),
                 "converge_2pct_after_contact_s": {
                     k: _r(conv[k] - tc, 3) if conv.get(k) is not None else None
                     for k in ("stiffness", "damping")},
                 "initial": {"stiffness": r.scenario.estimator.initial_stiffness,
                             "damping": r.scenario.estimator.initial_damping}},
        match=bool(ok), criterion="final K, D within 2 % of the truth, started away from it",
        figures=[("estimates", plots.plot_estimates(r))])


def fig_7_11(runs):
    from .. import plots
    r = runs("kv-7.10")
    s = r.signals
    a = s["time"] >= r.summary["contact"]["time"]
    bmin = float(s["beta"][a].min())
    return Item(
        "fig-7.11", "Forgetting factor dips at the start of the estimation, then settles to 1 "
        "(fig. 7.11)", "kv-7.10",
        thesis={"beta_min": 0.998, "beta_final": 1.0},
        palpate={"beta_min": _r(bmin, 6), "beta_final": _r(r.summary["estimator"]["final_beta"], 6)},
        match=bool(abs(bmin - 0.998) < 0.001),
        criterion="minimum beta within 0.001 of 0.998",
        explanation=("" if abs(bmin - 0.998) < 0.001 else
                     f"beta dips to {bmin:.4f}: with alpha1..3 = 0.05, 500, 2 (4.23), beta = "
                     "0.998 means a force error of 1.98 N, just below alpha3; palpate's start "
                     "(K0 = 3000 N/m, D0 = 10 N s/m; the thesis does not give its initial "
                     "values) errs by more than 2 N at first, so beta goes down to "
                     "1 - alpha1 = 0.95. With alpha2 = 500/N, beta changes from 0.999 to "
                     "0.95 within a few mN of alpha3, so any dip between them pins the "
                     "initial force error to 2 N +- 0.01 N (starts closer to the truth, e.g. "
                     "K0 = 2000 N/m, D0 = 100 N s/m, dip only to 0.9998). Settling to 1 is "
                     "reproduced."),
        figures=[("beta", plots.plot_beta(r))])


def fig_7_12(runs):
    from .. import plots
    r = runs("kv-7.10")
    s = r.signals
    a = _after(r, 1.0)
    emax = float(np.max(np.abs(s["f_error"][a])))
    return Item(
        "fig-7.12", "Estimated force against the RFOB: error below 1 N after a short "
        "transient (fig. 7.12)", "kv-7.10",
        thesis={"force_error_max_after_transient": 1.0},
        palpate={"force_error_max_after_1s": _r(emax, 4),
                 "force_error_rms_after_1s": _r(_rms(s["f_error"][a]), 4)},
        match=bool(emax < 1.0), criterion="|F - F_hat| < 1 N from 1 s after contact",
        figures=[("estimated-force", plots.plot_estimated_force(r))])


_STARTS = ((1e3, 1e2), (3e4, 3e3), (1e2, 1e4))


def fig_7_15(runs):
    from .. import plots
    finals, listing, true_force = [], [], []
    for k0, l0 in _STARTS:
        r = runs("hc-7.15", estimator__initial_stiffness=k0, estimator__initial_damping=l0)
        finals.append(r.summary["estimate"])
        q = runs("hc-7.15", estimator__initial_stiffness=k0, estimator__initial_damping=l0,
                 estimator__method="double-stage", estimator__initial_covariance=100.0)
        listing.append(q.summary["estimate"])
        q = runs("hc-7.15", estimator__initial_stiffness=k0, estimator__initial_damping=l0,
                 estimator__method="double-stage", estimator__force_signal="true")
        true_force.append(q.summary["estimate"])
    ok = all(_rel(f["stiffness"], 1e4) < 0.02 and _rel(f["damping"], 1e3) < 0.02
             for f in finals)
    first, *others = [runs("hc-7.15", estimator__initial_stiffness=k0,
                           estimator__initial_damping=l0) for k0, l0 in _STARTS]
    return Item(
        "fig-7.15", "First stage only, n fixed: k and lambda correct from any start "
        "(fig. 7.15)", "hc-7.15",
        thesis={"stiffness": 1e4, "damping": 1e3},
        palpate={"starts": [list(s) for s in _STARTS],
                 "stiffness": [_sig(f["stiffness"]) for f in finals],
                 "damping": [_sig(f["damping"]) for f in finals],
                 "listing_in_kernel_stiffness": [_sig(f["stiffness"]) for f in listing],
                 "listing_in_kernel_damping": [_sig(f["damping"]) for f in listing],
                 "in_kernel_true_force_P0_1e8_damping": [_sig(f["damping"]) for f in
                                                         true_force],
                 "configuration": "estimator.method=double-stage-rls, stage2=fixed, "
                                  "initial_exponent=1.2, initial_covariance=1e8, "
                                  "observer_matched=true"},
        match=bool(ok), criterion="k and lambda within 2 % of the truth from three starts",
        explanation=("Found configuration: the listing's first stage fed the regressors "
                     "filtered like the RFOB (observer matching) and P0 = 1e8. The listing "
                     "itself (in-kernel estimator on the RFOB, GAMMA = 100) gets k right but "
                     "lambda = " + ", ".join(f"{f['damping']:.0f}" for f in listing)
                     + ": the RFOB's low-pass lags the force behind x^n and x^n x_dot, and "
                     "the damping column absorbs the lag. The listing's in-kernel estimator "
                     "fed the true force (estimator.force_signal = true) with P0 = 1e8 gives "
                     "lambda = " + ", ".join(f"{f['damping']:.1f}" for f in true_force)
                     + "; P0 = 100 alone leaves lambda barely moved from its start."),
        figures=[("estimates", plots.plot_estimates(first, exponent=False, compare=others))])


def fig_7_16(runs):
    from .. import plots
    finals, errs = [], []
    starts = ((1e3, 1e2, 1.5), (3e4, 3e3, 1.0), (1e2, 1e4, 2.0))
    for k0, l0, n0 in starts:
        r = runs("hc-7.16", estimator__initial_stiffness=k0, estimator__initial_damping=l0,
                 estimator__initial_exponent=n0)
        finals.append(r.summary["estimate"])
        errs.append(_rms(r.signals["f_error"][_after(r)]))
    ks = [f["stiffness"] for f in finals]
    spread = (max(ks) - min(ks)) / 1e4
    base = runs("hc-7.16")
    ok = spread > 0.1 and max(errs) < 1.0
    return Item(
        "fig-7.16", "Double stage: the converged values depend on the start, the estimated "
        "force still fits (figs 7.16-7.18)", "hc-7.16",
        thesis={"converged_values": "depend greatly on k0, lambda0",
                "estimated_force": "corresponds to the environment force"},
        palpate={"starts": [list(s) for s in starts], "stiffness": [_sig(k) for k in ks],
                 "damping": [_sig(f["damping"]) for f in finals],
                 "exponent": [_sig(f["exponent"]) for f in finals],
                 "stiffness_spread_over_truth": _r(spread, 3),
                 "force_error_rms": [_r(e, 4) for e in errs]},
        match=bool(ok),
        criterion="final k spread over the starts > 10 % of k, and the force error rms < 1 N",
        figures=[("estimates", plots.plot_estimates(base)),
                 ("exponent-beta", plots.plot_exponent_beta(base)),
                 ("estimated-force", plots.plot_estimated_force(base))])


def fig_7_19(runs):
    from .. import plots
    from ..estimation.conditions import conditions
    out = {}
    for name, preset in (("correct", "hc-7.19"), ("incorrect", "hc-7.16")):
        r = runs(preset)
        c = conditions(r.signals, r.summary["estimator"]["truth"])
        late = r.signals["time"] >= r.signals["time"][-1] - 1.0
        a = _after(r)
        ratio = np.nanmedian(np.log10(c["lhs_4_28"][a] / c["rhs_4_28"][a]))
        out[name] = {"x_delta_n_final": _r(np.nanmedian(c["x_delta_n"][late]), 4),
                     "log10_lhs_over_rhs_4_28": _r(ratio, 3),
                     "estimate": {k: _sig(v) for k, v in r.summary["estimate"].items()}}
    ok = abs(out["correct"]["x_delta_n_final"] - 1) < 0.1 and \
        abs(out["incorrect"]["x_delta_n_final"] - 1) > 0.1
    return Item(
        "fig-7.19", "Conditions (4.28), (4.29) in a correct and an incorrect case (figs 7.19, "
        "7.20)", "hc-7.19",
        thesis={"correct": {"x_delta_n_final": 1.0, "4.28": "two sides approximately equal"},
                "incorrect": {"x_delta_n_final": "between 1 and 2",
                              "4.28": "two sides very different"}},
        palpate=out, match=bool(ok),
        criterion="x^dn settles within 0.1 of 1 in the correct case and not in the "
                  "incorrect one",
        explanation=("Computed from the logged rows with the true parameters "
                     "(palpate.estimation.conditions), not logged by the kernel. The correct case starts "
                     "at the truth (the thesis does not say what made its case correct). In "
                     "the incorrect case x^dn settles at "
                     f"{out['incorrect']['x_delta_n_final']}, beyond the thesis' 1-2, "
                     "because n drifts to its lower clamp 1."
                     if out["incorrect"]["x_delta_n_final"] and
                     out["incorrect"]["x_delta_n_final"] > 2 else
                     "Computed from the logged rows with the true parameters."),
        figures=[("correct", plots.plot_conditions(runs("hc-7.19"))),
                 ("incorrect", plots.plot_conditions(runs("hc-7.16")))])


def fig_7_25(runs):
    from .. import plots
    starts = ((1e3, 1e2, 1.5), (3e4, 3e3, 1.0), (1e2, 1e4, 2.0))
    finals = []
    for k0, l0, n0 in starts:
        r = runs("hc-7.25", estimator__initial_stiffness=k0, estimator__initial_damping=l0,
                 estimator__initial_exponent=n0)
        finals.append(r.summary["estimate"])
    ok = all(_rel(f["stiffness"], 1e4) < 0.05 and _rel(f["damping"], 1e3) < 0.10
             and _rel(f["exponent"], 1.2) < 0.02 for f in finals)
    base = runs("hc-7.25")
    others = [runs("hc-7.25", estimator__initial_stiffness=k0, estimator__initial_damping=l0,
                   estimator__initial_exponent=n0) for k0, l0, n0 in starts[1:]]
    lam_bias = max(_rel(f["damping"], 1e3) for f in finals)
    long_est = runs("hc-7.25", simulation__steps=400000).summary["estimate"]
    return Item(
        "fig-7.25", "Logarithmic method: convergence regardless of the start (figs 7.25, "
        "7.26)", "hc-7.25",
        thesis={"stiffness": 1e4, "damping": 1e3, "exponent": 1.2},
        palpate={"starts": [list(s) for s in starts],
                 "stiffness": [_sig(f["stiffness"]) for f in finals],
                 "damping": [_sig(f["damping"]) for f in finals],
                 "exponent": [_sig(f["exponent"]) for f in finals],
                 "at_40s": {k: _sig(v) for k, v in long_est.items()}},
        match=bool(ok),
        criterion="from three starts: k within 5 %, lambda within 10 %, n within 2 % at 10 s",
        explanation=(f"After 10 s lambda is still {100 * lam_bias:.1f} % high, the same from "
                     "every start: it is converging, slowly (beta stays near 1 once the "
                     "force error is small, and the damping term is a small part of F). "
                     f"Continued to 40 s: k = {long_est['stiffness']:.0f}, lambda = "
                     f"{long_est['damping']:.1f}, n = {long_est['exponent']:.4f}."
                     if lam_bias > 0.02 else ""),
        figures=[("estimates", plots.plot_estimates(base, exponent=True, compare=others)),
                 ("exponent-beta", plots.plot_exponent_beta(base))])


def _lowest_penetration(r):
    s = r.signals
    a = _after(r, 0.05)
    pen = s["x_slave"] - r.scenario.environment.position
    j = np.flatnonzero(a)[np.argmin(pen[a])]
    return float(pen[j]), float(s["time"][j])


def fig_7_27(runs):
    from .. import plots
    r = runs("hc-7.27")
    q = runs("hc-7.25")
    m = r.scenario.estimator.min_penetration
    low, at = _lowest_penetration(r)
    low_q, at_q = _lowest_penetration(q)
    kept = low >= m
    return Item(
        "fig-7.27", "Logarithmic method: a minimum penetration is kept (fig. 7.27)",
        "hc-7.27",
        thesis={"minimum_penetration_kept": True},
        palpate={"min_penetration_setting_m": m, "lowest_penetration_um": _r(low * 1e6, 1),
                 "at_time_s": _r(at, 4),
                 "listing_operator_lowest_penetration_um": _r(low_q * 1e6, 1),
                 "listing_operator_at_time_s": _r(at_q, 4),
                 "estimate": {k: _sig(v) for k, v in r.summary["estimate"].items()}},
        match=bool(kept), criterion="the penetration stays above estimator.min_penetration",
        explanation=("With the listing's ideal force-source operator (hc-7.25) the contact "
                     "rings at about 9 Hz and the penetration dips to "
                     f"{low_q * 1e6:.0f} µm at {at_q:.3f} s; an operator hand damping of "
                     "10 N s/m (preset "
                     "hc-7.27, a departure: the thesis states none) removes the ringing, and "
                     f"the penetration stays above {m * 1e3:g} mm (lowest "
                     f"{low * 1e6:.0f} µm)." + ("" if kept else " It still falls below.")),
        figures=[("penetration", plots.plot_penetration(r)),
                 ("listing-operator", plots.plot_penetration(q))])


def fig_7_28(runs):
    from .. import plots
    from ..estimation.conditions import THRESHOLD_4_33, conditions
    r = runs("hc-7.25")
    c = conditions(r.signals, r.summary["estimator"]["truth"])["cond_4_33"]
    a = _after(r, 0.5)
    frac = float(np.nanmean(c[a] > THRESHOLD_4_33))
    early = float(np.nanmax(c[~a & np.isfinite(c)])) if np.isfinite(c[~a]).any() else None
    return Item(
        "fig-7.28", "Condition (4.33) verified except briefly at the start (fig. 7.28)",
        "hc-7.25",
        thesis={"violated": "only briefly at the beginning"},
        palpate={"violated_fraction_after_0.5s": _r(frac, 4),
                 "max_in_first_0.5s": _r(early, 4)},
        match=bool(frac < 0.01), criterion="|lambda x_dot / k| < 0.1 on > 99 % of the samples "
        "from 0.5 s after contact",
        figures=[("condition-4.33", plots.plot_condition_4_33(r))])


def rupture_1_3_2(runs):
    from .. import plots
    r = runs("rupture-1.3.2")
    ev = [e for e in r.summary["events"] if e["type"] == "rupture"]
    from ..plots import material_regimes
    reg = material_regimes(r)
    onset = next((t0 for t0, _, n in reg if n == "broken"), None)
    env = r.summary.get("environment", {})
    pal = {"rupture_onset_s": _r(onset, 4),
           "rupture_detected_s": _r(ev[0]["reported_time"], 4) if ev else None,
           "max_penetration_mm": _r(env.get("max_penetration", float("nan")) * 1e3, 3),
           "ultimate_depth_mm": _r((r.scenario.environment.ultimate_depth
                                   - 0.0) * 1e3, 3)}
    delay = (ev[0]["reported_time"] - onset) if ev and onset is not None else None
    past = env.get("max_penetration", float("inf")) - r.scenario.environment.ultimate_depth
    pal["detection_delay_ms"] = _r(delay * 1e3, 2) if delay is not None else None
    pal["travel_past_rupture_mm"] = _r(past * 1e3, 3)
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


#: The items in thesis order.
ITEMS = {
    "fig-3.4": fig_3_4, "fig-3.5": fig_3_5, "fig-4.1": fig_4_1,
    "fig-5.2": fig_5_2, "table-5.2": table_5_2, "table-6.1": table_6_1,
    "fig-7.4": fig_7_4, "fig-7.5": fig_7_5, "fig-7.6": fig_7_6, "sec-7.4": sec_7_4,
    "fig-7.9": fig_7_9,
    "fig-7.10": fig_7_10, "fig-7.11": fig_7_11, "fig-7.12": fig_7_12, "fig-7.15": fig_7_15,
    "fig-7.16": fig_7_16, "fig-7.19": fig_7_19, "fig-7.25": fig_7_25, "fig-7.27": fig_7_27,
    "fig-7.28": fig_7_28, "rupture-1.3.2": rupture_1_3_2,
}

#: Thesis numbers that another item covers.
ALIASES = {"fig-5.1": "fig-5.2", "fig-5.7": "table-5.2", "fig-5.8": "table-5.2",
           "fig-5.9": "table-5.2", "fig-6.2": "table-6.1", "fig-7.17": "fig-7.16",
           "fig-7.18": "fig-7.16", "fig-7.20": "fig-7.19", "fig-7.26": "fig-7.25",
           "rupture": "rupture-1.3.2", "fig-1.7": "rupture-1.3.2", "fig-1.8": "rupture-1.3.2"}


def normalise_id(text: str) -> str:
    """``7.15`` / ``fig-7.15`` / ``Fig 7.15`` / ``table-5.2`` -> the item id."""
    from ..errors import PalpateInputError
    t = text.strip().lower().replace(" ", "-").replace("_", "-")
    if t and t[0].isdigit():
        t = "fig-" + t
    t = t.replace("figure-", "fig-")
    if t in ITEMS:
        return t
    if t in ALIASES:
        return ALIASES[t]
    raise PalpateInputError(f"--only {text!r}: unknown thesis item (known: "
                            + ", ".join(list(ITEMS) + list(ALIASES)) + ")")


def run_items(only=None, directory=None, formats=("png", "svg")) -> list[Item]:
    """Run the items (all, or the ids in ``only``); write their figures into ``directory``."""
    from ..plots import save_figure
    ids = list(ITEMS) if not only else list(dict.fromkeys(normalise_id(o) for o in only))
    runs = _Runs()
    out = []
    for i in ids:
        item = ITEMS[i](runs)
        if not item.match and not item.explanation:
            raise AssertionError(f"thesis item {i} does not match and has no explanation")
        if directory is not None:
            d = Path(directory)
            d.mkdir(parents=True, exist_ok=True)
            for name, fig in item.figures:
                item.files += [str(p) for p in save_figure(fig, d / f"{i}-{name}", formats)]
        out.append(item)
    return out


def write_html(items, path) -> Path:
    """``thesis.html``: one section per item (thesis against palpate, match, explanation,
    figures embedded as PNG), self-contained."""
    import html as _h
    import json
    from ..recordings.io import atomic_path, json_default
    from ..plots.report import figure_png, img_tag, render_html
    n_match = sum(1 for it in items if it.match)
    rows = "".join(
        f"<tr><td>{_h.escape(it.id)}</td><td>{_h.escape(it.title)}</td>"
        f"<td class=\"{'match' if it.match else 'nomatch'}\">"
        f"{'match' if it.match else 'differs'}</td></tr>" for it in items)
    sections = [("Overview", f"<p>{n_match} of {len(items)} items match.</p>"
                 f"<table><tr><th>id</th><th>content</th><th>result</th></tr>{rows}</table>")]
    for it in items:
        figs = "".join(f"<figure>{img_tag(figure_png(fig), name)}<figcaption>"
                       f"{_h.escape(it.id)} {_h.escape(name)}</figcaption></figure>"
                       for name, fig in it.figures)
        body = (f"<p>preset <code>{_h.escape(it.preset)}</code>; criterion: "
                f"{_h.escape(it.criterion)}; "
                f"<span class=\"{'match' if it.match else 'nomatch'}\">"
                f"{'match' if it.match else 'differs'}</span></p>"
                "<table><tr><th>thesis</th><th>palpate</th></tr><tr>"
                f"<td><pre>{_h.escape(json.dumps(it.thesis, indent=1, default=json_default))}</pre></td>"
                f"<td><pre>{_h.escape(json.dumps(it.palpate, indent=1, default=json_default))}</pre></td>"
                "</tr></table>"
                + (f"<p>{_h.escape(it.explanation)}</p>" if it.explanation else "") + figs)
        sections.append((f"{it.id}: {it.title}", body))
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(render_html("palpate: reproduction of the thesis", sections),
                       encoding="utf-8")
    return path
