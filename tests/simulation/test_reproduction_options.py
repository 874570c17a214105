"""Scenario options added for the reproduction of the thesis: the force the in-loop estimator
sees, holding the motors during the disturbance identification, the piecewise operator
profile, and the countermeasure on rupture."""
import math
import re
import tomllib

import numpy as np
import pytest

from palpate import load_scenario, simulate
from palpate.errors import ScenarioError
from palpate.simulation.closed_loop import piecewise_table

SHORT = {"simulation__steps": 30000}


def test_in_loop_estimator_with_the_true_force_is_unbiased():
    # first stage only, n fixed: the RFOB's lag biases lambda; the true force does not
    kw = dict(estimator__method="double-stage", **SHORT)
    rfob = simulate("hc-7.15", **kw).summary["estimate"]
    true = simulate("hc-7.15", estimator__force_signal="true", **kw).summary["estimate"]
    assert rfob["damping"] < 0.0                       # the listing: biased negative
    assert abs(true["stiffness"] / 1e4 - 1) < 1e-3
    assert abs(true["damping"] / 1e3 - 1) < 0.01


def test_measured_force_without_noise_is_the_true_force():
    kw = dict(estimator__method="double-stage", **SHORT)
    a = simulate("hc-7.15", estimator__force_signal="true", **kw)
    b = simulate("hc-7.15", estimator__force_signal="measured", **kw)
    np.testing.assert_array_equal(a.signals["k_hat"], b.signals["k_hat"])
    c = simulate("hc-7.15", estimator__force_signal="measured", plant__force_noise=0.05, **kw)
    assert not np.array_equal(a.signals["k_hat"], c.signals["k_hat"])
    assert abs(c.summary["estimate"]["stiffness"] / 1e4 - 1) < 0.02


def test_force_signal_reaches_library_estimators():
    kw = dict(estimator__initial_covariance=1e8, estimator__observer_matched=False, **SHORT)
    r = simulate("hc-7.15", estimator__force_signal="true", **kw).summary["estimate"]
    assert abs(r["damping"] / 1e3 - 1) < 0.01


@pytest.mark.parametrize("hold", [False, True])
def test_identification_at_x_env_zero(hold):
    r = simulate("kv-7.4.1", environment__position=0.0, operator__profile="sine",
                 controller__hold_during_identification=hold, **SHORT)
    s, d = r.signals, r.summary["disturbance"]
    i = np.searchsorted(s["time"], 0.25)
    if hold:   # the motors stay at 0 and the disturbances come out as set (-FMDIS, -FSDIS)
        assert abs(s["x_slave"][i]) < 1e-6 and abs(s["x_master"][i]) < 1e-6
        assert d["master"] == pytest.approx(-2.0, abs=1e-4)
        assert d["slave"] == pytest.approx(-1.0, abs=1e-3)
        assert abs(r.summary["estimate"]["stiffness"] / 1e3 - 1) < 0.02
    else:      # the listing: the slave drifts into the surface and reads the contact force
        assert s["x_slave"][i] > 1e-3
        assert d["slave"] > 0.0


def test_piecewise_profile_matches_its_closed_form():
    segs = [{"shape": "constant", "duration": 0.5, "force": 4.0},
            {"shape": "ramp", "duration": 0.5, "force": 8.0},
            {"shape": "sine", "force": 8.0, "amplitude": 2.0, "frequency": 2.0}]
    r = simulate("table-7.3", operator__profile="piecewise", operator__segments=segs,
                 simulation__steps=20000)
    t, f = r.signals["time"], r.signals["f_operator"]
    t0 = r.scenario.operator.start_time
    u = t - t0
    expect = np.where(u <= 0, 0.0,
                      np.where(u < 0.5, 4.0,
                               np.where(u < 1.0, 4.0 + 4.0 * (u - 0.5) / 0.5,
                                        8.0 + 2.0 * np.sin(2 * np.pi * 2.0 * (u - 1.0)))))
    np.testing.assert_allclose(f, expect, atol=1e-9)


def test_piecewise_table_is_exact_on_samples():
    tt, ff = piecewise_table([{"shape": "sine", "duration": None, "force": 1.0,
                               "amplitude": 0.5, "frequency": 3.0}], 1e-3, 1.0)
    np.testing.assert_allclose(ff, 1.0 + 0.5 * np.sin(2 * np.pi * 3.0 * tt), atol=1e-15)
    assert tt[-1] == pytest.approx(1.0)


@pytest.mark.parametrize("segments, message", [
    ([], "non-empty array"),
    ([{"shape": "square", "duration": 1.0}], "segments[0].shape"),
    ([{"force": 1.0}, {"force": 2.0}], "segments[0].duration"),
    ([{"force": 1.0, "duration": -1.0}], "segments[0].duration"),
    ([{"force": 1.0, "period": 1.0}], "segments[0].period"),
    ([{"force": "a"}], "segments[0].force"),
])
def test_piecewise_errors_name_the_key(segments, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        load_scenario("table-7.3", operator__profile="piecewise", operator__segments=segments)


def test_piecewise_needs_segments_and_round_trips_as_toml():
    with pytest.raises(ScenarioError, match="operator.segments"):
        load_scenario("table-7.3", operator__profile="piecewise")
    sc = load_scenario("bilateral-7.4")
    doc = tomllib.loads(sc.to_toml())
    assert doc["operator"]["segments"][0] == {"shape": "constant", "duration": 2.0,
                                              "force": 10.0, "amplitude": 0.0,
                                              "frequency": 0.0}


def test_rupture_stops_the_slave_in_the_loop():
    from palpate.plots import material_regimes
    r = simulate("rupture-1.3.2", simulation__steps=12000)
    onset = next(t0 for t0, _, name in material_regimes(r) if name == "broken")
    ev = [e for e in r.summary["events"] if e["type"] == "rupture"]
    assert ev and ev[0]["reported_time"] - onset <= 0.010          # detected within 10 ms
    past = r.summary["environment"]["max_penetration"] - r.scenario.environment.ultimate_depth
    assert past <= 0.002                                           # stopped within 2 mm
    assert r.summary["countermeasure"]["time"] == pytest.approx(ev[0]["reported_time"])


def test_deformation_after_is_not_clipped():
    r = simulate("table-6.1", simulation__steps=9000)
    ev = [e for e in r.summary["events"] if e["type"] == "plastic-deformation"][0]
    assert ev["stiffness_after"] < 0.0 and ev["reduction"] > 1.0
    assert math.isfinite(ev["stiffness_after"])
