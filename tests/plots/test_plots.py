"""Figure functions: units on every axis, robust limits, applicable kinds, files, no window."""
import re
import subprocess
import sys

import numpy as np
import pytest

import palpate
from palpate import plots
from palpate.models import HuntCrossley, KelvinVoigt

UNIT = re.compile(r"\[[^\]]+\]")


@pytest.fixture(scope="module")
def runs():
    return {
        "hc": palpate.simulate("hc-7.4.2", simulation__steps=25000),
        "log": palpate.simulate("hc-7.4.3", simulation__steps=25000),
        "kv": palpate.simulate("kv-7.4.1", simulation__steps=20000),
        "dither": palpate.simulate("dither-5.2.2", simulation__steps=16000),
        "clay": palpate.simulate("clay-6.2", simulation__steps=9000),
        "rupture": palpate.simulate("rupture-1.3.2", simulation__steps=12000),
    }


def _check_units(fig):
    assert fig.axes, "a figure without axes"
    xl = [a.get_xlabel() for a in fig.axes if a.get_xlabel()]
    assert xl and all(UNIT.search(x) for x in xl), xl
    for a in fig.axes:
        y = a.get_ylabel()
        assert UNIT.search(y), f"y label without unit: {y!r}"
        shared = a.get_shared_x_axes().get_siblings(a)
        assert any(UNIT.search(s.get_xlabel()) for s in shared) or \
            any(UNIT.search(b.get_xlabel()) for b in fig.axes if b.bbox.bounds[0] ==
                a.bbox.bounds[0]), "an axes with no time/abscissa unit"


def _kinds_for(name):
    return {"hc": ["forces", "transient", "positions", "estimates", "beta", "exponent-beta",
                   "estimated-force", "conditions", "penetration", "contact-force",
                   "contact-position"],
            "log": ["condition-4.33", "penetration", "estimates"],
            "kv": ["estimates", "beta", "estimated-force"],
            "dither": ["dither", "goertzel", "contact-position"],
            "clay": ["deformation"],
            "rupture": ["rupture"]}[name]


@pytest.mark.parametrize("name", ["hc", "log", "kv", "dither", "clay", "rupture"])
def test_every_run_figure_has_units(runs, name):
    for kind in _kinds_for(name):
        fig = plots.KINDS[kind](runs[name])
        _check_units(fig)


def test_every_kind_is_covered():
    covered = set().union(*(_kinds_for(n) for n in
                            ("hc", "log", "kv", "dither", "clay", "rupture")))
    assert covered == set(plots.KINDS)


def test_theory_figures_have_units():
    for fig in (plots.plot_hysteresis(KelvinVoigt(1000.0, 100.0), 1.0, 0.1),
                plots.plot_hysteresis(HuntCrossley(1e4, 1e3, 1.2), 1.0, 0.1),
                plots.plot_dither_bode(1.0, 1e5, 1e3), plots.plot_forgetting_law()):
        _check_units(fig)


def test_kv_has_kv_units_and_no_exponent_panel(runs):
    fig = plots.plot_estimates(runs["kv"])
    assert len(fig.axes) == 2
    assert "[N/m]" in fig.axes[0].get_ylabel() and "[N s/m]" in fig.axes[1].get_ylabel()
    fig = plots.plot_estimates(runs["hc"])
    assert len(fig.axes) == 3 and "m$^{1.2}$" in fig.axes[0].get_ylabel()


def test_truth_dashed_and_master_slave_distinguishable(runs):
    fig = plots.plot_estimates(runs["hc"])
    truth = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("truth")]
    assert truth and truth[0].get_linestyle() == "--"
    fig = plots.plot_positions(runs["hc"])
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    m, s = lines["master $x_M$"], lines["slave $x_S$"]
    assert (m.get_color(), m.get_linestyle()) != (s.get_color(), s.get_linestyle())


def test_robust_limits_ignore_a_spike_and_mark_it():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 2001)
    y = 1e4 + rng.normal(0, 5, t.size)
    y[100] = -1e4   # an impact spike
    lo, hi = plots.robust_limits([y])
    assert lo > 9900 and hi < 10100   # the converged band, not the spike
    fig, (a,) = plots._common.new_axes(None)
    a.plot(t, y)
    plots._common.set_robust_ylim(a, t, [y])
    assert [ln for ln in a.get_lines() if ln.get_label() == "_transient"]
    assert any("-1e+04" in tx.get_text() for tx in a.texts)


def test_convergence_window_starts_near_contact(runs):
    r = runs["hc"]
    fig = plots.plot_estimates(r)
    x0, x1 = fig.axes[0].get_xlim()
    assert abs(x0 - (r.summary["contact"]["time"] - 0.1)) < 1e-9
    assert x1 == pytest.approx(r.signals["time"][-1])


def test_events_are_labelled(runs):
    fig = plots.plot_deformation(runs["clay"])
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "contact" in texts and "plastic deformation" in texts


def test_run_plot_hands_off_and_files(runs, tmp_path):
    fig = runs["kv"].plot("beta")
    assert "forgetting factor" in fig.axes[0].get_ylabel()
    assert len(runs["kv"].plot().axes) == 4
    with pytest.raises(ValueError):
        runs["kv"].plot("nope")
    paths = plots.write_run_figures(runs["kv"], tmp_path, kinds=["positions"],
                                    formats=("png", "svg"))
    assert [p.name for p in paths] == ["positions.png", "positions.svg"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in paths[1].read_bytes()[:400]


def test_regimes_of_the_rupture(runs):
    names = [n for _, _, n in plots.material_regimes(runs["rupture"])]
    assert names[:3] == ["elastic", "plastic", "broken"]


def test_no_window_is_opened():
    code = ("import sys, palpate; from palpate import plots;"
            "r = palpate.simulate('kv-7.4.1', simulation__steps=15000);"
            "[plots.KINDS[k](r) for k in plots.applicable_kinds(r)];"
            "plots.plot_forgetting_law();"
            "print('pyplot' if 'matplotlib.pyplot' in sys.modules else 'no-pyplot')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=None)
    assert out.stdout.strip() == "no-pyplot"


def test_conditions_closed_form():
    from palpate.estimation.conditions import conditions
    x = np.array([0.0, 1e-3, 2e-3])
    v = np.array([0.0, 0.01, -0.02])
    k, lam, n = 1e4, 1e3, 1.2
    f = (k + lam * v) * x ** n
    sig = {"penetration": x, "v_slave_pd": v, "f_slave_rfob": f,
           "k_hat": np.full(3, k), "lambda_hat": np.full(3, lam), "n_hat": np.full(3, n)}
    c = conditions(sig, {"stiffness": k, "damping": lam, "exponent": n})
    assert np.isnan(c["lhs_4_28"][0])
    np.testing.assert_allclose(c["lhs_4_28"][1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(c["x_delta_n"][1:], 1.0)
    np.testing.assert_allclose(c["cond_4_33"][1:], np.abs(lam * v[1:] / k))
