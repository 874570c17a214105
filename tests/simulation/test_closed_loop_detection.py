"""Contact and deformation detection in the closed loop."""
import numpy as np
import pytest

from palpate import simulate

NOISE = {"plant__force_noise": 0.05, "plant__ripple_amplitude": 0.01,
         "plant__encoder_resolution": 1e-7}


def _true_contact_time(run):
    s = run.signals
    return s["time"][np.flatnonzero(s["f_contact"] > 0)[0]]


@pytest.mark.parametrize("noise", [{}, NOISE], ids=["clean", "noisy"])
def test_dither_5_2_2_reduction_and_position(noise):
    dither = simulate("dither-5.2.2", simulation__seed=1, **noise)
    threshold = simulate("dither-5.2.2", simulation__seed=1, contact__method="threshold",
                         **noise)
    c, th = dither.summary["contact"], threshold.summary["contact"]
    print(f"\n[{'noisy' if noise else 'clean'}] dither: reduction {c['reduction']:.4f} "
          f"({c['magnitude_free']:.4f} -> {c['magnitude_contact']:.4f}), position error "
          f"{c['position_error'] * 1e6:.1f} um; threshold 0.1 N: position error "
          f"{th['position_error'] * 1e6:.1f} um, time {th['time']}")
    assert c["method"] == "dither"
    assert c["reduction"] >= 0.95                       # thesis: 97.3 %
    assert abs(c["position_error"]) < 20e-6             # within 20 um of the truth
    assert 0.9 < c["magnitude_free"] < 1.1              # thesis Table 5.2: 0.9996
    assert c["time"] >= 0.5 and c["declared_time"] > c["time"]
    assert abs(c["time"] - _true_contact_time(dither)) < 0.05


def test_dither_no_false_contact_in_free_motion():
    false = 0
    for seed in range(20):
        run = simulate("dither-5.2.2", environment__position=1.0, simulation__seed=seed,
                       simulation__steps=20000, **NOISE)
        false += run.summary["contact"]["time"] is not None
        assert run.summary["contact"]["magnitude_free"] > 0.5
    assert false == 0


def test_detected_reference_never_uses_the_true_position():
    a = simulate("dither-5.2.2")
    # moving the true environment without telling the estimator moves the estimate's
    # reference with the detected contact, not with environment.position
    b = simulate("dither-5.2.2", environment__position=0.0025)
    assert abs(b.summary["contact"]["position"] - 0.0025) < 20e-6
    assert abs(a.summary["contact"]["position"] - 0.002) < 20e-6
    for run in (a, b):
        assert abs(run.summary["estimate"]["stiffness"] / 1e5 - 1) < 0.15


def _yield_time(run):
    s = run.signals
    return s["time"][np.flatnonzero(s["f_contact"] >= run.scenario.environment.yield_force)[0]]


def test_clay_6_2_plastic_deformation_detected_and_limited():
    fine = {"simulation__log_every": 1}
    held = simulate("clay-6.2", **fine)
    free = simulate("clay-6.2", deformation__countermeasure="none", **fine)
    ev = [e for e in held.summary["events"] if e["type"] == "plastic-deformation"]
    assert len(ev) == 1
    ev = ev[0]
    t_yield = _yield_time(held)
    print(f"\nclay-6.2: before {ev['stiffness_before']:.0f} N/m, after "
          f"{ev['stiffness_after']:.0f} N/m, reduction {ev['reduction']:.3f}; yield at "
          f"{t_yield:.4f} s, drop at {ev['time']:.4f} s, countermeasure at "
          f"{held.summary['countermeasure']['time']:.4f} s; max penetration "
          f"{held.summary['environment']['max_penetration'] * 1e3:.2f} mm (hold) vs "
          f"{free.summary['environment']['max_penetration'] * 1e3:.2f} mm (none)")
    assert abs(ev["stiffness_before"] / 11200 - 1) < 0.03    # Table 6.1: 11 197 N/m
    assert ev["reduction"] >= 0.90                            # Table 6.1: 96.6 %
    assert 0 <= ev["time"] - t_yield < 0.1                    # within 100 ms of yield onset
    assert held.summary["countermeasure"]["time"] - t_yield < 0.1
    # the countermeasure stops most of the further plastic penetration
    p_held = held.summary["environment"]["permanent_set"]
    p_free = free.summary["environment"]["permanent_set"]
    assert p_held < 0.25 * p_free


@pytest.mark.parametrize("preset", ["kv-7.4.1", "hc-7.4.2"])
def test_no_deformation_event_on_elastic_environments(preset):
    noisy = {"plant__force_noise": 0.05, "plant__encoder_resolution": 1e-7,
             "deformation__enabled": True}
    events, learned = 0, 0
    for seed in range(20):
        run = simulate(preset, simulation__seed=seed, **noisy)
        events += len(run.summary["events"])
        learned += run.summary["deformation"]["elastic_stiffness"] is not None
    assert events == 0
    # the detector did watch a converged estimate (not a vacuous zero)
    assert learned >= (20 if preset == "kv-7.4.1" else 5)


def test_hunt_crossley_estimation_from_the_detected_position_only():
    run = simulate("dither-hc-7.4.3")
    c, e = run.summary["contact"], run.summary["estimate"]
    print(f"\ndither-hc-7.4.3: magnitude {c['magnitude_free']:.3f} -> {c['magnitude_contact']:.3f}, "
          f"position error {c['position_error'] * 1e6:.1f} um; estimate {e}")
    assert abs(c["position_error"]) < 20e-6
    assert abs(e["stiffness"] / 1e4 - 1) < 0.03
    assert abs(e["damping"] / 1e3 - 1) < 0.10
    assert abs(e["exponent"] / 1.2 - 1) < 0.01
