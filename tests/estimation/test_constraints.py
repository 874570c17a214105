"""Bounds of the estimators never corrupt their state (issue 24, section 1).

A noisy 1 kHz / 10 kHz Hunt-Crossley press (k = 24 000 N/m^n, lambda = 1.5e5 N s/m^(n+1),
n = 1.3, a 0.1 um encoder, 0.05 N force noise and a 0.02 N ripple at 50 Hz, the true velocity)
drives the logarithmic RLS past its bounds in its first samples (P0 = 1e6).  Clipping the
state there used to leave theta and P inconsistent for good (k = 84 instead of 24 000, with no
warning).  The bounds now act on what is reported, so the online estimate is the batch least
squares of the same regression (numpy.linalg.lstsq), and Gauss-Newton, projected consistently
with P, lands near the batch nonlinear fit (scipy.optimize.least_squares).
"""
import numpy as np
import pytest
from scipy.optimize import least_squares

import palpate
from palpate.estimation import HuntCrossleyGaussNewton, HuntCrossleyLog, KelvinVoigtRLS

K, LAM, N = 24000.0, 1.5e5, 1.3


def noisy_recording(fs, seed=0, duration=10.0):
    """(t, quantised penetration, true velocity, noisy force) of five 2 mm presses."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / fs)
    d = 2e-3 * (0.5 - 0.5 * np.cos(2 * np.pi * 0.5 * t))
    v = np.gradient(d, t)
    dq = np.round(d / 1e-7) * 1e-7
    f = (K + LAM * v) * np.maximum(d, 0.0) ** N
    f = f + 0.05 * rng.standard_normal(t.size) + 0.02 * np.sin(2 * np.pi * 50 * t)
    return t, dq, v, f


def noisy_press(fs, seed=0):
    """The contact samples of :func:`noisy_recording` (the estimators' default gate)."""
    t, d, v, f = noisy_recording(fs, seed)
    m = (d > 1e-4) & (f > 0.1)
    return t[m], d[m], v[m], f[m]


@pytest.mark.parametrize("fs", [1000.0, 10000.0])
def test_log_rls_through_its_bounds_is_the_batch_fit(fs):
    _, d, v, f = noisy_press(fs)
    e = HuntCrossleyLog(sample_time=1 / fs)
    tr = e.trace(d, v, f)
    # the first updates overshoot: what is reported sits on a bound for a while
    assert np.any(tr.exponent == 10.0) or np.any(tr.exponent == 0.0)
    A = np.column_stack([np.ones(d.size), v, np.log(d)])
    y = np.log(f)
    ls = np.linalg.lstsq(A, y, rcond=None)[0]
    p = e.parameters
    theta = [np.log(p["stiffness"]), p["damping"] / p["stiffness"], p["exponent"]]
    # RLS from theta0 with P0 = 1e6 I (no forgetting) is exactly the ridge solution
    # (A'A + I/P0)^-1 (A'y + theta0/P0); the prior's pull is ~1e-5 of lambda/k here
    th0 = np.array([np.log(1000.0), 0.1, 1.5])
    ridge = np.linalg.solve(A.T @ A + np.eye(3) / 1e6, A.T @ y + th0 / 1e6)
    np.testing.assert_allclose(theta, ridge, rtol=1e-7)
    np.testing.assert_allclose(theta, ls, rtol=1e-4)
    assert abs(p["stiffness"] / K - 1) < 0.05 and abs(p["exponent"] / N - 1) < 0.02
    assert e.clamped == () and e.rejected_updates == 0


@pytest.mark.parametrize("fs", [1000.0, 10000.0])
def test_gauss_newton_projected_with_its_covariance_near_the_batch_nonlinear_fit(fs):
    _, d, v, f = noisy_press(fs)
    e = HuntCrossleyGaussNewton(sample_time=1 / fs)
    e.update_many(d, v, f)
    ref = least_squares(lambda q: (q[0] + q[1] * v) * d ** q[2] - f, [1e4, 1e5, 1.5],
                        x_scale=[1e4, 1e5, 1.0]).x
    p = e.parameters
    assert abs(p["stiffness"] / ref[0] - 1) < 0.02
    assert abs(p["exponent"] / ref[2] - 1) < 0.005
    assert abs(p["damping"] / ref[1] - 1) < 0.1
    assert e.clamped == ()


def test_a_bound_changes_what_is_reported_not_the_state():
    _, d, v, f = noisy_press(1000.0)
    free = HuntCrossleyLog(sample_time=1e-3, max_damping_ratio=1e9)
    tight = HuntCrossleyLog(sample_time=1e-3, max_damping_ratio=1.0)  # truth: lambda/k = 6.25
    th_free = free.update_many(d, v, f)
    th_tight = tight.update_many(d, v, f)
    np.testing.assert_array_equal(th_free, th_tight)  # the recursion never saw the bound
    pf, pt = free.parameters, tight.parameters
    assert pt["stiffness"] == pf["stiffness"] and pt["exponent"] == pf["exponent"]
    assert pt["damping"] == pytest.approx(1.0 * pt["stiffness"], rel=1e-12)
    assert tight.clamped == ("damping",) and free.clamped == ()


def test_kelvin_voigt_has_no_bounds():
    _, d, v, f = noisy_press(1000.0)
    e = KelvinVoigtRLS(sample_time=1e-3)
    e.update_many(d, v, f)
    assert e.clamped == ()


def test_identify_warns_and_marks_a_parameter_on_a_bound():
    t, d, v, f = noisy_recording(1000.0)
    x = d + 0.01
    res = palpate.identify((t, x, f), velocity=v, model="hc", method="log", env_position=0.01,
                           options={"max_damping_ratio": 1.0})
    s = res.summary
    assert s["clamped"] == ["damping"]
    assert any(w.startswith("the damping ends on a bound") for w in s["warnings"])
    free = palpate.identify((t, x, f), velocity=v, model="hc", method="log", env_position=0.01)
    assert free.summary["clamped"] == []
    assert not any("ends on a bound" in w for w in free.summary["warnings"])


def test_simulate_warns_when_its_library_estimator_ends_on_a_bound(monkeypatch):
    # hc-7.4.3's environment has lambda / k = 0.11 s: a bound of 0.05 s holds the damping
    monkeypatch.setitem(HuntCrossleyLog._defaults, "max_damping_ratio", 0.05)
    run = palpate.simulate("hc-7.4.3", estimator__method="log", progress=False)
    s = run.summary
    assert s["estimator"]["clamped"] == ["damping"]
    assert s["estimate"]["damping"] == pytest.approx(0.05 * s["estimate"]["stiffness"])
    assert any(w.startswith("the estimated damping ends on a bound") for w in s["warnings"])
    monkeypatch.undo()
    free = palpate.simulate("hc-7.4.3", estimator__method="log", progress=False).summary
    assert free["estimator"]["clamped"] == [] and free["warnings"] == []
    # the bound never reached the recursion, only its start (the prior's mean: the default
    # lambda0 / k0 = 0.1 s starts on the 0.05 s bound), whose pull is ~1e-9 here
    assert free["estimate"]["stiffness"] == pytest.approx(s["estimate"]["stiffness"], rel=1e-7)
    assert free["estimate"]["exponent"] == pytest.approx(s["estimate"]["exponent"], rel=1e-7)
