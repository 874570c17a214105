"""Scenario options beyond the listing: they default off and behave physically."""
import numpy as np
import pytest

from palpate import load_scenario, simulate
from palpate.core.simulation import layout as L
from palpate.core.models.elastoplastic import EP_NPARAMS, EP_NSTATE
from palpate.core.simulation.closed_loop import run_block
from palpate.simulation.closed_loop import initial_state, kernel_parameters

SHORT = {"simulation__steps": 30000}


def _deviation(run_a, run_b):
    return np.max(np.abs(run_a.signals["x_slave"] - run_b.signals["x_slave"]))


def _differential_decay(dob_cutoff, **plant):
    """x_M - x_S after a 1 mm offset, free motion, no operator force (kernel called once)."""
    sc = load_scenario("appendix-a", {"controller.dob_cutoff": dob_cutoff,
                                      "plant.master_disturbance": 0.0,
                                      "plant.slave_disturbance": 0.0,
                                      "environment.position": 1.0, "operator.start_time": 10.0,
                                      "simulation.log_every": 1,
                                      **{f"plant.{k}": v for k, v in plant.items()}})
    p, s = kernel_parameters(sc), initial_state(sc)
    s[L.S_XM_RES] = s[L.S_XM_INT] = s[L.S_X_DIF_RES] = 1e-3
    n = 2000
    log = np.empty((n, L.N_LOG))
    run_block(p, s, 0, n, log, 0, np.empty((0, 3)), np.zeros(1), np.zeros(1),
              np.empty((0, L.N_TRACE)), np.zeros(EP_NPARAMS), np.zeros(EP_NSTATE))
    return log[:, L.L_TIME], log[:, L.L_X_MASTER] - log[:, L.L_X_SLAVE]


def test_dob_compensates_mass_and_force_constant_mismatch():
    # nominal differential mode (2.7): x'' + Kv x' + Kp x = 0, Kv = 200, Kp = 5000
    r1, r2 = -100 + np.sqrt(5000), -100 - np.sqrt(5000)
    err = {}
    for g in (600.0, 30.0):
        t, ideal = _differential_decay(g)
        _, real = _differential_decay(g, actual_mass=0.65, actual_force_constant=30.0)
        closed = 1e-3 * (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r2 - r1)
        err[g] = (np.max(np.abs(ideal - closed)), np.max(np.abs(real - closed)))
    # with the DOB at 600 rad/s a 30 % heavier motor with a 9 % weaker Kt still follows the
    # nominal closed loop within 1 % of the offset; a 30 rad/s DOB leaves 3x more error
    assert err[600.0][0] < 1e-5 and err[600.0][1] < 1e-5
    assert err[30.0][1] > 2.5 * err[600.0][1]


def test_averaged_identification_rejects_supply_ripple():
    ripple = {"plant__ripple_amplitude": 0.01}  # 0.33 N of 50 Hz ripple at Kt = 33 N/A
    last = simulate("appendix-a", **ripple, **SHORT).summary["disturbance"]
    avg = simulate("appendix-a", controller__disturbance_identification="average",
                   **ripple, **SHORT).summary["disturbance"]
    # true constant disturbances are FMDIS = 2 N, FSDIS = 1 N (the DOB sees them negated)
    assert abs(avg["master"] + 2.0) < 1e-3 and abs(avg["slave"] + 1.0) < 1e-3
    assert abs(last["master"] + 2.0) > 0.05  # the last sample catches a ripple phase


def test_ideal_options_off_reproduce_defaults_exactly():
    a = simulate("appendix-a", **SHORT)
    b = simulate("appendix-a", plant__actual_mass=0.5, plant__actual_force_constant=33.0,
                 plant__coulomb_friction=0.0, plant__ripple_amplitude=0.0, **SHORT)
    for name in a.signals:
        np.testing.assert_array_equal(a.signals[name], b.signals[name])


def test_friction_is_compensated_by_the_dob():
    track = {}
    for g in (600.0, 60.0):
        short = {"controller__dob_cutoff": g, "simulation__transient_time": 0.3, **SHORT}
        ideal = simulate("appendix-a", **short).summary["tracking_error"]["rms"]
        fric = simulate("appendix-a", plant__coulomb_friction=0.5, plant__viscous_friction=2.0,
                        **short).summary["tracking_error"]["rms"]
        track[g] = (ideal, fric)
    # 0.5 N Coulomb + 2 N s/m viscous friction: the 600 rad/s DOB keeps tracking at the
    # frictionless level, a 60 rad/s DOB lets it grow by an order of magnitude
    assert track[600.0][1] < 1.5 * track[600.0][0]
    assert track[60.0][1] > 10 * track[600.0][1]


def test_encoder_quantization_gives_multiples_of_the_resolution():
    q = 1e-7  # Table 7.2
    run = simulate("appendix-a", plant__encoder_resolution=q, **SHORT)
    x_c = run.summary["contact"]["position"]
    assert x_c is not None and abs(x_c / q - round(x_c / q)) < 1e-6
    # the pseudo-derivative of a quantized position moves in steps of Gpd * q
    fine = {"simulation__log_every": 1, "simulation__steps": 2000}
    v = simulate("appendix-a", plant__encoder_resolution=q, **fine).signals["v_slave_pd"]
    ideal = simulate("appendix-a", **fine).signals["v_slave_pd"]
    rough, smooth = np.std(np.diff(v, 2)), np.std(np.diff(ideal, 2))
    assert rough > 50 * smooth and rough < 4000 * q * 4


def test_noise_is_seeded():
    noisy = {"plant__force_noise": 0.05, "plant__current_noise": 1e-3, **SHORT}
    a = simulate("appendix-a", simulation__seed=7, **noisy)
    b = simulate("appendix-a", simulation__seed=7, **noisy)
    c = simulate("appendix-a", simulation__seed=8, **noisy)
    np.testing.assert_array_equal(a.signals["x_slave"], b.signals["x_slave"])
    assert not np.array_equal(a.signals["x_slave"], c.signals["x_slave"])
    # the slave RFOB carries the 0.05 N measurement noise on top of the smooth force
    resid = np.diff(a.signals["f_slave_rfob"][:2000], 2)
    assert 0.05 < np.std(resid) / np.sqrt(6) < 0.2


@pytest.mark.parametrize("profile, expected", [
    ("constant", lambda t: 4.0 * (t > 0.25)),
    ("ramp", lambda t: 4.0 * np.clip((t - 0.25) / 0.5, 0, 1) * (t > 0.25)),
    ("sine", lambda t: 4.0 * (0.5 * np.cos(2 * np.pi * 1.0 * (t - 0.25) - np.pi) + 0.6)
     * (t > 0.25)),
])
def test_operator_profiles(profile, expected):
    run = simulate("appendix-a", operator__profile=profile, operator__force=4.0,
                   operator__ramp_time=0.5, **SHORT)
    t = run.signals["time"]
    np.testing.assert_allclose(run.signals["f_operator"], expected(t), atol=1e-12)


def test_operator_force_from_file(tmp_path):
    f = tmp_path / "push.csv"
    f.write_text("time,force\n0,0\n1,5\n2,5\n")
    run = simulate("appendix-a", operator__profile="from-file", operator__file=str(f), **SHORT)
    t = run.signals["time"]
    expect = np.where(t > 0.25, np.interp(t - 0.25, [0, 1, 2], [0, 5, 5]), 0.0)
    np.testing.assert_allclose(run.signals["f_operator"], expect, atol=1e-12)


def test_tracking_and_transparency_summary():
    run = simulate("table-7.3")
    s, sig = run.summary, run.signals
    settled = sig["time"] >= 0.5
    err = sig["x_master"][settled] - sig["x_slave"][settled]
    assert s["tracking_error"]["rms"] == pytest.approx(np.sqrt(np.mean(err ** 2)))
    # bilateral control holds x_M - x_S at tens of micrometres and F_M + F_S near zero (2.2, 2.3)
    assert s["tracking_error"]["max_abs"] < 5e-4
    assert s["force_error"]["rms"] < 0.5
