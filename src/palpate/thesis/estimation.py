"""Thesis items of the estimation in chapter 7: Kelvin-Voigt (figs 7.9-7.12), the double stage
with n fixed and free (figs 7.15-7.18) and its conditions (4.28), (4.29) (figs 7.19-7.20), the
logarithmic method (figs 7.25-7.27) and its condition (4.33) (fig. 7.28).
"""
from __future__ import annotations

import numpy as np

from .item import Item, after_contact, relative_error, rms, rounded, significant

__all__ = ["fig_7_9", "fig_7_10", "fig_7_11", "fig_7_12", "fig_7_15", "fig_7_16", "fig_7_19",
           "fig_7_25", "fig_7_27", "fig_7_28"]


def fig_7_9(runs):
    from .. import plots
    r = runs("kv-7.10")
    tr = r.summary["tracking_error"]
    return Item("fig-7.9", "Kelvin-Voigt run: positions overlap (fig. 7.9)", "kv-7.10",
                thesis={"positions": "master and slave overlay"},
                palpate={"tracking_error_rms_um": rounded(tr["rms"] * 1e6, 3)},
                match=bool(tr["max_abs"] < 1e-4),
                criterion="|x_M - x_S| below 0.1 mm after the transient",
                figures=[("positions", plots.plot_positions(r))])


def fig_7_10(runs):
    from .. import plots
    r = runs("kv-7.10")
    est = r.summary["estimate"]
    conv = r.summary["estimator"]["converge_time_2pct"]
    tc = r.summary["contact"]["time"]
    ok = relative_error(est["stiffness"], 1e3) < 0.02 and \
        relative_error(est["damping"], 1e2) < 0.02
    return Item(
        "fig-7.10", "Kelvin-Voigt estimates converge rapidly (fig. 7.10)", "kv-7.10",
        thesis={"stiffness": 1000.0, "damping": 100.0},
        palpate={"stiffness": significant(est["stiffness"]),
                 "damping": significant(est["damping"]),
                 "converge_2pct_after_contact_s": {
                     k: rounded(conv[k] - tc, 3) if conv.get(k) is not None else None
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
        palpate={"beta_min": rounded(bmin, 6),
                 "beta_final": rounded(r.summary["estimator"]["final_beta"], 6)},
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
    a = after_contact(r, 1.0)
    emax = float(np.max(np.abs(s["f_error"][a])))
    return Item(
        "fig-7.12", "Estimated force against the RFOB: error below 1 N after a short "
        "transient (fig. 7.12)", "kv-7.10",
        thesis={"force_error_max_after_transient": 1.0},
        palpate={"force_error_max_after_1s": rounded(emax, 4),
                 "force_error_rms_after_1s": rounded(rms(s["f_error"][a]), 4)},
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
    ok = all(relative_error(f["stiffness"], 1e4) < 0.02
             and relative_error(f["damping"], 1e3) < 0.02
             for f in finals)
    first, *others = [runs("hc-7.15", estimator__initial_stiffness=k0,
                           estimator__initial_damping=l0) for k0, l0 in _STARTS]
    return Item(
        "fig-7.15", "First stage only, n fixed: k and lambda correct from any start "
        "(fig. 7.15)", "hc-7.15",
        thesis={"stiffness": 1e4, "damping": 1e3},
        palpate={"starts": [list(s) for s in _STARTS],
                 "stiffness": [significant(f["stiffness"]) for f in finals],
                 "damping": [significant(f["damping"]) for f in finals],
                 "listing_in_kernel_stiffness": [significant(f["stiffness"]) for f in listing],
                 "listing_in_kernel_damping": [significant(f["damping"]) for f in listing],
                 "in_kernel_true_force_P0_1e8_damping": [significant(f["damping"]) for f in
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
        errs.append(rms(r.signals["f_error"][after_contact(r)]))
    ks = [f["stiffness"] for f in finals]
    spread = (max(ks) - min(ks)) / 1e4
    base = runs("hc-7.16")
    ok = spread > 0.1 and max(errs) < 1.0
    return Item(
        "fig-7.16", "Double stage: the converged values depend on the start, the estimated "
        "force still fits (figs 7.16-7.18)", "hc-7.16",
        thesis={"converged_values": "depend greatly on k0, lambda0",
                "estimated_force": "corresponds to the environment force"},
        palpate={"starts": [list(s) for s in starts], "stiffness": [significant(k) for k in ks],
                 "damping": [significant(f["damping"]) for f in finals],
                 "exponent": [significant(f["exponent"]) for f in finals],
                 "stiffness_spread_over_truth": rounded(spread, 3),
                 "force_error_rms": [rounded(e, 4) for e in errs]},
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
        a = after_contact(r)
        ratio = np.nanmedian(np.log10(c["lhs_4_28"][a] / c["rhs_4_28"][a]))
        out[name] = {"x_delta_n_final": rounded(np.nanmedian(c["x_delta_n"][late]), 4),
                     "log10_lhs_over_rhs_4_28": rounded(ratio, 3),
                     "estimate": {k: significant(v) for k, v in r.summary["estimate"].items()}}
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
                     "(palpate.estimation.conditions), not logged by the kernel. The correct "
                     "case starts "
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
    ok = all(relative_error(f["stiffness"], 1e4) < 0.05
             and relative_error(f["damping"], 1e3) < 0.10
             and relative_error(f["exponent"], 1.2) < 0.02 for f in finals)
    base = runs("hc-7.25")
    others = [runs("hc-7.25", estimator__initial_stiffness=k0, estimator__initial_damping=l0,
                   estimator__initial_exponent=n0) for k0, l0, n0 in starts[1:]]
    lam_bias = max(relative_error(f["damping"], 1e3) for f in finals)
    long_est = runs("hc-7.25", simulation__steps=400000).summary["estimate"]
    return Item(
        "fig-7.25", "Logarithmic method: convergence regardless of the start (figs 7.25, "
        "7.26)", "hc-7.25",
        thesis={"stiffness": 1e4, "damping": 1e3, "exponent": 1.2},
        palpate={"starts": [list(s) for s in starts],
                 "stiffness": [significant(f["stiffness"]) for f in finals],
                 "damping": [significant(f["damping"]) for f in finals],
                 "exponent": [significant(f["exponent"]) for f in finals],
                 "at_40s": {k: significant(v) for k, v in long_est.items()}},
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
    a = after_contact(r, 0.05)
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
        palpate={"min_penetration_setting_m": m, "lowest_penetration_um": rounded(low * 1e6, 1),
                 "at_time_s": rounded(at, 4),
                 "listing_operator_lowest_penetration_um": rounded(low_q * 1e6, 1),
                 "listing_operator_at_time_s": rounded(at_q, 4),
                 "estimate": {k: significant(v) for k, v in r.summary["estimate"].items()}},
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
    a = after_contact(r, 0.5)
    frac = float(np.nanmean(c[a] > THRESHOLD_4_33))
    early = float(np.nanmax(c[~a & np.isfinite(c)])) if np.isfinite(c[~a]).any() else None
    return Item(
        "fig-7.28", "Condition (4.33) verified except briefly at the start (fig. 7.28)",
        "hc-7.25",
        thesis={"violated": "only briefly at the beginning"},
        palpate={"violated_fraction_after_0.5s": rounded(frac, 4),
                 "max_in_first_0.5s": rounded(early, 4)},
        match=bool(frac < 0.01), criterion="|lambda x_dot / k| < 0.1 on > 99 % of the samples "
        "from 0.5 s after contact",
        figures=[("condition-4.33", plots.plot_condition_4_33(r))])
