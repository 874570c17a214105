"""Thesis items of the bilateral control in chapter 7: the forces and the master-slave force
error (fig. 7.4), the observers' initial transient (7.1, 7.2) (fig. 7.5), the positions
(fig. 7.6) and the disturbances identified at standstill with x_ENV = 0 (section 7.4).
"""
from __future__ import annotations

import numpy as np

from .item import Item, relative_error, rms, rounded, significant

__all__ = ["fig_7_4", "fig_7_5", "fig_7_6", "sec_7_4"]


def _plots():
    from .. import plots
    return plots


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
    e_sine = rms(e[sine])
    F = r.scenario.operator.segments[0]["force"]
    return Item(
        "fig-7.4", "Bilateral control: forces and the master-slave force error under a "
        "constant force, then a sine (fig. 7.4)", "bilateral-7.4",
        thesis={"force_error_constant": "reaches zero after a short transient",
                "force_error_sine": "a small error persists"},
        palpate={"force_error_max_constant_N": rounded(e_const, 6),
                 "force_error_rms_sine_N": rounded(e_sine, 4),
                 "force_error_rms_sine_over_F": rounded(e_sine / F, 4)},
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
        palpate={"master_dob": rounded(dob, 6), "master_rfob": rounded(rfob, 6),
                 "master_disturbance": rounded(-dist["master"], 6),
                 "slave_disturbance": rounded(-dist["slave"], 6),
                 "F_M": rounded(s["f_operator"][i], 6),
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
        palpate={"tracking_error_rms_um": rounded(tr["rms"] * 1e6, 3),
                 "tracking_error_max_um": rounded(tr["max_abs"] * 1e6, 3)},
        match=bool(tr["max_abs"] < 1e-4),
        criterion="|x_M - x_S| below 0.1 mm after the transient",
        figures=[("positions", plots.plot_positions(r))])


def sec_7_4(runs):
    listing = runs("kv-7.10", controller__hold_during_identification=False)
    held = runs("kv-7.10")
    d0, d1 = listing.summary["disturbance"], held.summary["disturbance"]
    e0, e1 = listing.summary["estimate"], held.summary["estimate"]
    ok = abs(d1["master"] + 2.0) < 1e-3 and abs(d1["slave"] + 1.0) < 1e-3 and \
        relative_error(e1["stiffness"], 1e3) < 0.02
    return Item(
        "sec-7.4", "x_ENV = 0 (section 7.4): the disturbances identified at standstill, then "
        "the estimation from the first motion", "kv-7.10",
        thesis={"x_env": 0.0, "master_disturbance": 2.0, "slave_disturbance": 1.0},
        palpate={"held": {"master_disturbance": rounded(-d1["master"], 5),
                          "slave_disturbance": rounded(-d1["slave"], 5),
                          "stiffness": significant(e1["stiffness"]),
                          "damping": significant(e1["damping"])},
                 "listing_without_hold": {"master_disturbance": rounded(-d0["master"], 5),
                                          "slave_disturbance": rounded(-d0["slave"], 5),
                                          "stiffness": significant(e0["stiffness"]),
                                          "damping": significant(e0["damping"])}},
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
