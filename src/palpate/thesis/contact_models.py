"""Thesis items of chapters 3 and 4: the contact models' impacts (figs 3.4-3.11: hysteresis,
restitution (3.7), (3.11)) and the error-dependent forgetting law (4.23) (fig. 4.1).
"""
from __future__ import annotations

from .item import Item, rounded, significant

__all__ = ["fig_3_4", "fig_3_5", "fig_4_1"]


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
                "independent of v_i", "restitution_3_7": rounded(e37, 9)},
        palpate={"impact_speeds": [0.05, 0.2], "restitution": [rounded(x, 9) for x in e],
                 "H3_J": [significant(h) for h in h3]},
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
                "restitution_3_11": [rounded(x, 6) for x in e311]},
        palpate={"impact_speeds": [0.05, 0.2], "restitution": [rounded(x, 6) for x in e],
                 "H3_over_H1": [significant(h / x) for h, x in zip(h3, h1)]},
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
        palpate={"beta_at_0N": rounded(b[0], 6), "beta_at_alpha3": rounded(b[1], 9),
                 "beta_at_100N": rounded(b[2], 6)},
        match=bool(ok), criterion="beta(0) > 0.9999, beta(alpha3) = 1 - alpha1/2, "
        "beta(100 N) = 1 - alpha1 to 1e-4",
        figures=[("forgetting-law", plots.plot_forgetting_law(alpha1=a1, alpha2=a2, alpha3=a3))])
