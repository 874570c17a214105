"""Offline reference fits (palpate.estimation.fitting) on closed-form synthetic data."""
import numpy as np
import pytest

from palpate.estimation.fitting import FitResult, fit_hunt_crossley, fit_kelvin_voigt

T = 1e-4
K_HC, LAM, N_EXP = 1e5, 1e4, 1.2


def _motion(n=20000, mean=2e-3, amp=1.5e-3, hz=2.0):
    t = np.arange(n) * T
    w = 2 * np.pi * hz
    return mean + amp * np.sin(w * t), amp * w * np.cos(w * t)


def _observer(u, a):
    y = np.zeros_like(u)
    for i in range(1, u.size):
        y[i] = y[i - 1] + (u[i - 1] - y[i - 1]) * a
    return y


def test_kelvin_voigt_recovers_parameters_and_noise_level():
    rng = np.random.default_rng(11)
    x, v = _motion()
    f = 1000.0 * x + 100.0 * v + 0.01 * rng.standard_normal(x.size)
    r = fit_kelvin_voigt(x, v, f)
    assert isinstance(r, FitResult) and r.success and r.model == "kelvin-voigt"
    assert r.parameters["stiffness"] == pytest.approx(1000.0, rel=1e-3)
    assert r.parameters["damping"] == pytest.approx(100.0, rel=1e-3)
    assert r.parameters["exponent"] == 1.0
    assert r.rmse == pytest.approx(0.01, rel=0.05)
    assert 0 < r.nrmse < 0.01
    # the true values lie within 5 standard deviations
    assert abs(r.parameters["stiffness"] - 1000.0) < 5 * r.std["stiffness"]
    assert abs(r.parameters["damping"] - 100.0) < 5 * r.std["damping"]


def test_kelvin_voigt_matches_lstsq_exactly_on_clean_data():
    x, v = _motion(5000)
    f = 1234.5 * x + 67.8 * v
    r = fit_kelvin_voigt(x, v, f)
    assert r.parameters["stiffness"] == pytest.approx(1234.5, rel=1e-9)
    assert r.parameters["damping"] == pytest.approx(67.8, rel=1e-9)
    assert r.rmse < 1e-9


def test_hunt_crossley_recovers_parameters_with_noise():
    rng = np.random.default_rng(5)
    x, v = _motion()
    f = (K_HC + LAM * v) * x ** N_EXP + 0.05 * rng.standard_normal(x.size)
    r = fit_hunt_crossley(x, v, f)
    assert r.success and r.samples == x.size
    p = r.parameters
    assert p["stiffness"] == pytest.approx(K_HC, rel=1e-3)
    assert p["damping"] == pytest.approx(LAM, rel=2e-2)
    assert p["exponent"] == pytest.approx(N_EXP, rel=1e-4)
    assert r.rmse == pytest.approx(0.05, rel=0.05)
    for name, true in (("stiffness", K_HC), ("damping", LAM), ("exponent", N_EXP)):
        assert 0 < r.std[name] and abs(p[name] - true) < 5 * r.std[name]
    assert r.covariance.shape == (3, 3)
    np.testing.assert_allclose(r.covariance, r.covariance.T, rtol=1e-10, atol=0)


def test_hunt_crossley_with_lambda_zero_and_n_one_is_a_linear_spring():
    x, v = _motion(5000)
    f = 800.0 * x
    r = fit_hunt_crossley(x, v, f)
    assert r.parameters["stiffness"] == pytest.approx(800.0, rel=1e-8)
    assert r.parameters["exponent"] == pytest.approx(1.0, abs=1e-9)
    assert abs(r.parameters["damping"]) < 1e-6


def test_hunt_crossley_from_far_initial_values():
    x, v = _motion(10000)
    f = (K_HC + LAM * v) * x ** N_EXP
    r = fit_hunt_crossley(x, v, f, initial={"stiffness": 1e3, "damping": 1e2, "exponent": 2.0})
    assert r.parameters["stiffness"] == pytest.approx(K_HC, rel=1e-6)
    assert r.parameters["damping"] == pytest.approx(LAM, rel=1e-5)
    assert r.parameters["exponent"] == pytest.approx(N_EXP, rel=1e-7)


def test_observer_option_removes_the_lag_bias():
    x, v = _motion(20000, amp=1e-3)
    f = _observer((K_HC + LAM * v) * x ** N_EXP, 600.0 * T)
    plain = fit_hunt_crossley(x, v, f)
    matched = fit_hunt_crossley(x, v, f, observer_cutoff=600.0, sample_time=T)
    assert plain.parameters["damping"] < 0  # the observer's lag looks like negative damping
    assert matched.parameters["damping"] == pytest.approx(LAM, rel=1e-6)
    assert matched.parameters["stiffness"] == pytest.approx(K_HC, rel=1e-8)
    kv = fit_kelvin_voigt(x, v, _observer(1000 * x + 100 * v, 600.0 * T), observer_cutoff=600.0,
                          sample_time=T)
    assert kv.parameters["damping"] == pytest.approx(100.0, rel=1e-6)


def test_min_penetration_excludes_samples():
    x, v = _motion(4000, mean=0.5e-3, amp=1e-3)
    f = np.where(x > 0, (K_HC + LAM * v) * np.clip(x, 0, None) ** N_EXP, 0.0)
    r = fit_hunt_crossley(x, v, f, min_penetration=1e-4)
    assert r.samples == int(np.sum(x > 1e-4))
    assert r.parameters["exponent"] == pytest.approx(N_EXP, rel=1e-6)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="same length"):
        fit_kelvin_voigt([1e-3, 2e-3], [0, 0, 0], [1, 2])
    with pytest.raises(ValueError, match="fewer than 3"):
        fit_hunt_crossley([-1e-3] * 5, [0] * 5, [0] * 5)
    with pytest.raises(ValueError, match="sample_time"):
        fit_kelvin_voigt([1e-3] * 5, [0] * 5, [1] * 5, observer_cutoff=600.0)
    with pytest.raises(ValueError, match="finite"):
        fit_kelvin_voigt([1e-3, np.nan, 1e-3], [0, 0, 0], [1, 1, 1])
