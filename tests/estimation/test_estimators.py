"""Open-loop tests of the streaming estimators (palpate.estimation.recursive,
palpate.core.estimation.recursive).

All data are closed-form synthetic signals; randomness only through seeded default_rng.
"""
import math

import numpy as np
import pytest

from palpate.estimation import recursive as est
from palpate.estimation.recursive import (ESTIMATORS, EstimatorTrace, HuntCrossleyDoubleStage,
    HuntCrossleyGaussNewton, HuntCrossleyLog, KalmanRLS, KelvinVoigtRLS, NormalizedGradient,
    SlidingWindowLS, make_estimator)

T = 1e-4
K_HC, LAM, N_EXP = 1e5, 1e4, 1.2
G_OBS = 600.0


def motion(n, mean=2e-3, amp=1e-3, hz=2.0):
    t = np.arange(n) * T
    w = 2 * np.pi * hz
    return mean + amp * np.sin(w * t), amp * w * np.cos(w * t)


def hc(x, v, k=K_HC, lam=LAM, n=N_EXP):
    xp = np.clip(x, 0.0, None)
    return np.where(x > 0, (k + lam * v) * xp ** n, 0.0)


def observer(u, a=G_OBS * T):
    """The listing's RFOB discretization: y_k = y_{k-1} + (u_{k-1} - y_{k-1}) G T."""
    y = np.zeros_like(u)
    for i in range(1, u.size):
        y[i] = y[i - 1] + (u[i - 1] - y[i - 1]) * a
    return y


def rel_err(p, k=K_HC, lam=LAM, n=N_EXP):
    return (abs(p["stiffness"] / k - 1), abs(p["damping"] / lam - 1), abs(p["exponent"] / n - 1))


# ------------------------------------------------------------------------------------------
# Appendix A replay
def _replay_data(n=4000, seed=4):
    rng = np.random.default_rng(seed)
    x, v = motion(n, mean=1.5e-3, amp=2e-3, hz=3.0)  # leaves contact part of the time
    f = hc(x, v) + 0.05 * rng.standard_normal(n)
    return x, v, f


def test_double_stage_gates_like_the_listing_and_update_loop_equals_block():
    """(The estimates themselves are the compiled listing's: tests/estimation/test_double_stage_listing.py.)"""
    x, v, f = _replay_data()
    opts = dict(forgetting="constant", forgetting_factor=0.995, anti_windup="none",
                min_penetration=0.0, min_force=0.0)
    tr = HuntCrossleyDoubleStage(**opts).trace(x, v, f)
    np.testing.assert_array_equal(tr.updated, (x > 0) & (f > 0))
    assert 0 < tr.updated.sum() < x.size
    e = HuntCrossleyDoubleStage(**opts)
    th = np.array([e.update(a, b, c) for a, b, c in zip(x, v, f)])
    np.testing.assert_array_equal(th, tr.theta)


# ------------------------------------------------------------------------------------------
# closed-form references
def test_kv_rls_equals_lstsq():
    rng = np.random.default_rng(7)
    x, v = motion(6000)
    f = 1000 * x + 100 * v + 0.02 * rng.standard_normal(x.size)
    assert np.all(f > 0)
    e = KelvinVoigtRLS(forgetting="constant", forgetting_factor=1.0, initial_covariance=1e8,
                       initial_stiffness=0.0, initial_damping=0.0, anti_windup="none")
    th = e.update_many(x, v, f)
    A = np.column_stack([x, v])
    for n in (2000, 6000):
        ls = np.linalg.lstsq(A[:n], f[:n], rcond=None)[0]
        np.testing.assert_allclose(th[n - 1], ls, rtol=1e-6)


def test_log_rls_equals_lstsq():
    rng = np.random.default_rng(8)
    x, v = motion(6000)
    f = hc(x, v) * np.exp(0.01 * rng.standard_normal(x.size))
    e = HuntCrossleyLog(forgetting="constant", forgetting_factor=1.0, initial_covariance=1e8,
                        initial_stiffness=1.0, initial_damping=0.0, initial_exponent=0.0,
                        anti_windup="none", min_exponent=-1e9, max_exponent=1e9,
                        max_damping_ratio=1e9)
    th = e.update_many(x, v, f)
    A = np.column_stack([np.ones_like(x), v, np.log(x)])
    ls = np.linalg.lstsq(A, np.log(f), rcond=None)[0]
    np.testing.assert_allclose(th[-1], ls, rtol=1e-6)


@pytest.mark.extra("padasip")
@pytest.mark.parametrize("beta", [1.0, 0.995])
def test_agrees_with_padasip_filter_rls(beta):
    import padasip as pa
    rng = np.random.default_rng(9)
    x, v = motion(3000)
    f = hc(x, v) * np.exp(0.01 * rng.standard_normal(x.size))
    P0 = 10.0
    e = HuntCrossleyLog(forgetting="constant", forgetting_factor=beta, initial_covariance=P0,
                        initial_stiffness=1.0, initial_damping=0.0, initial_exponent=0.0,
                        anti_windup="none", min_exponent=-1e9, max_exponent=1e9,
                        max_damping_ratio=1e9)
    th = e.update_many(x, v, f)
    # padasip: R0 = I/eps, w += R_new x e with R_new = (R - R x x^T R / (mu + x^T R x)) / mu
    flt = pa.filters.FilterRLS(3, mu=beta, eps=1.0 / P0, w="zeros")
    ref = np.empty_like(th)
    for i, (a, b, c) in enumerate(zip(x, v, f)):
        flt.adapt(math.log(c), np.array([1.0, b, math.log(a)]))
        ref[i] = flt.w
    np.testing.assert_allclose(th, ref, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(e.P, flt.R, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("model", ["kelvin-voigt", "log", "hunt-crossley"])
def test_sliding_window_equals_lstsq_on_last_n(model):
    rng = np.random.default_rng(10)
    x, v = motion(2600, hz=3.0)
    f = hc(x, v) + 0.05 * rng.standard_normal(x.size)
    N = 500
    e = SlidingWindowLS(model=model, window=N, initial_exponent=N_EXP)
    th = e.update_many(x, v, f)
    if model == "kelvin-voigt":
        A, y = np.column_stack([x, v]), f
    elif model == "log":
        A, y = np.column_stack([np.ones_like(x), v, np.log(x)]), np.log(f)
    else:
        A, y = np.column_stack([x ** N_EXP, x ** N_EXP * v]), f
    for end in (N, 1234, 1999, 2000, 2600):
        ls = np.linalg.lstsq(A[end - N:end], y[end - N:end], rcond=None)[0]
        np.testing.assert_allclose(th[end - 1], ls, rtol=1e-7)
    G = A[-N:].T @ A[-N:]
    np.testing.assert_allclose(e.P, np.linalg.inv(G), rtol=1e-6)


# ------------------------------------------------------------------------------------------
# pure-function twin, update loop, reset
_OPTS = {"kelvin-voigt": {}, "double-stage": {}, "log": {}, "kalman": {}, "nlms": {},
         "sliding-window": {"window": 50}, "gauss-newton": {"observer_cutoff": G_OBS},
         "unbiased": {}}


@pytest.mark.parametrize("method", list(ESTIMATORS))
def test_pure_twin_and_update_loop_agree_with_class(method):
    rng = np.random.default_rng(12)
    x, v = motion(400, mean=0.8e-3)
    f = np.clip(hc(x, v) + 0.05 * rng.standard_normal(x.size), 0, None)
    e = make_estimator(method, **_OPTS[method])
    th_block = e.update_many(x, v, f)
    th_run = est.run(method, x, v, f, **_OPTS[method])
    np.testing.assert_allclose(th_run, th_block, rtol=1e-12, atol=0)
    s = est.initial_state(method, **_OPTS[method])
    s0 = s.state.copy()
    th_step = []
    for a, b, c in zip(x, v, f):
        s, th = est.step(s, a, b, c)
        th_step.append(th)
    np.testing.assert_allclose(np.array(th_step), th_block, rtol=1e-12, atol=0)
    e.reset()
    th_loop = np.array([e.update(a, b, c) for a, b, c in zip(x, v, f)])
    np.testing.assert_allclose(th_loop, th_block, rtol=1e-12, atol=0)
    tr = make_estimator(method, **_OPTS[method]).trace(x, v, f)
    np.testing.assert_allclose(tr.theta, th_block, rtol=1e-12, atol=0)
    # the functional API never mutates its input state
    assert np.array_equal(est.initial_state(method, **_OPTS[method]).state, s0)


def test_reset_and_reset_covariance():
    x, v = motion(2000)
    f = hc(x, v)
    e = HuntCrossleyLog()
    th0, P0, b0 = e.theta, e.P, e.beta
    e.update_many(x, v, f)
    assert not np.allclose(e.theta, th0)
    e.reset_covariance()
    np.testing.assert_array_equal(e.P, P0)
    assert not np.allclose(e.theta, th0)
    e.reset()
    np.testing.assert_array_equal(e.theta, th0)
    np.testing.assert_array_equal(e.P, P0)
    assert e.beta == b0


def test_covariance_reset_at_contact_onset():
    x1, v1 = motion(3000)
    x = np.concatenate([x1, np.zeros(500), x1])
    v = np.concatenate([v1, np.zeros(500), v1])
    f = hc(x, v)
    e = HuntCrossleyLog(covariance_reset="contact-onset", reset_gap=100, forgetting="constant",
                        forgetting_factor=1.0)
    e.update_many(x[:3500], v[:3500], f[:3500])
    before = np.trace(e.P)
    assert before < 10.0
    e.update(x[3500], v[3500], f[3500])  # the onset: P restarts from P0, then one update
    assert np.trace(e.P) > 200.0  # P0 = 100 I, reduced along one direction only
    plain = HuntCrossleyLog(forgetting="constant", forgetting_factor=1.0)
    plain.update_many(x[:3501], v[:3501], f[:3501])
    assert np.trace(plain.P) < before


# ------------------------------------------------------------------------------------------
# observer-matched regressor filtering
def _observer_data(n=50000):
    x, v = motion(n)
    return x, v, observer(hc(x, v))


def test_observer_lag_biases_damping_and_matched_filtering_removes_it():
    x, v, f = _observer_data()
    lin = dict(stage2="fixed", initial_exponent=N_EXP, forgetting="constant",
               forgetting_factor=1.0, initial_covariance=1e12)
    plain = HuntCrossleyDoubleStage(**lin)
    plain.update_many(x, v, f)
    assert plain.parameters["damping"] < -LAM  # strongly negative "damping" from the lag
    errs = {}
    for disc in ("euler-delayed", "euler", "exact"):
        m = HuntCrossleyDoubleStage(**lin, observer_cutoff=G_OBS, sample_time=T,
                                    observer_discretization=disc)
        m.update_many(x, v, f)
        errs[disc] = rel_err(m.parameters)
    assert max(errs["euler-delayed"]) < 1e-3  # regression exact: well within 1 %
    assert errs["euler-delayed"][1] < errs["euler"][1] and errs["euler-delayed"][1] < errs["exact"][1]


@pytest.mark.parametrize("method", ["kelvin-voigt", "sliding-window", "kalman"])
def test_observer_matched_linear_regressions(method):
    x, v = motion(30000)
    if method == "kelvin-voigt":
        f = observer(1000 * x + 100 * v)
        opts = dict(forgetting="constant", forgetting_factor=1.0, initial_covariance=1e12)
        truth = (1000.0, 100.0, 1.0)
    else:
        f = observer(hc(x, v))
        opts = dict(model="hunt-crossley", initial_exponent=N_EXP, min_penetration=0.0,
                    min_force=0.0)
        opts.update({"window": 5000} if method == "sliding-window" else
                    {"initial_covariance": 1e12, "process_noise": 0.0, "measurement_noise": 1e-4})
        truth = (K_HC, LAM, N_EXP)
    e = make_estimator(method, observer_cutoff=G_OBS, sample_time=T, **opts)
    e.update_many(x, v, f)
    assert max(rel_err(e.parameters, *truth)) < 1e-2


def test_gauss_newton_with_observer_matched_output_is_unbiased():
    x, v, f = _observer_data()
    gn = HuntCrossleyGaussNewton(observer_cutoff=G_OBS, sample_time=T, forgetting="constant",
                                 forgetting_factor=0.999)
    gn.update_many(x, v, f)
    assert max(rel_err(gn.parameters)) < 1e-2
    unmatched = HuntCrossleyGaussNewton(forgetting="constant", forgetting_factor=0.999)
    unmatched.update_many(x, v, f)
    assert unmatched.parameters["damping"] < 0  # without the option the lag shows as damping < 0
    log = HuntCrossleyLog(observer_cutoff=G_OBS, forgetting="constant", forgetting_factor=0.999)
    log.update_many(x, v, f)
    assert rel_err(gn.parameters)[1] < rel_err(log.parameters)[1]


# ------------------------------------------------------------------------------------------
# convergence from 20 initial conditions, noisy data
def _initial_conditions(count=20, seed=2024):
    rng = np.random.default_rng(seed)
    return [(10 ** rng.uniform(4, 6), 10 ** rng.uniform(3, 5), rng.uniform(1, 2))
            for _ in range(count)]


@pytest.mark.parametrize("method, with_observer", [("log", False), ("gauss-newton", False),
                                                   ("gauss-newton", True)])
def test_converges_from_20_initial_conditions(method, with_observer):
    x, v = motion(50000)
    f = observer(hc(x, v)) if with_observer else hc(x, v)
    opts = {"observer_cutoff": G_OBS} if with_observer else {}
    worst = np.zeros(3)
    for k0, l0, n0 in _initial_conditions():
        e = make_estimator(method, initial_stiffness=k0, initial_damping=l0, initial_exponent=n0,
                           **opts)
        th = e.update_many(x, v, f)
        assert np.all(np.isfinite(th))
        worst = np.maximum(worst, rel_err(e.parameters))
    assert worst[0] < 1e-2 and worst[2] < 1e-2
    assert worst[1] < 0.10, worst


@pytest.mark.parametrize("with_observer", [False, True])
def test_noisy_data_nonlinear_beats_log(with_observer):
    n = 90000
    x, v = motion(n, amp=1.5e-3)
    f0 = observer(hc(x, v)) if with_observer else hc(x, v)
    xq = np.round(x / 1e-7) * 1e-7  # 0.1 um position quantization
    opts = dict(forgetting="constant", forgetting_factor=0.9999,
                observer_cutoff=G_OBS if with_observer else None)
    errs = {"log": [], "gauss-newton": []}
    for seed in range(6):
        f = f0 + 0.05 * np.random.default_rng(seed).standard_normal(n)  # 0.05 N force noise
        for method in errs:
            tr = make_estimator(method, **opts).trace(xq, v, f)
            h = slice(2 * n // 3, None)  # the last 3 s: the start-up transient has decayed
            errs[method].append([np.sqrt(np.mean((tr.stiffness[h] / K_HC - 1) ** 2)),
                                 np.sqrt(np.mean((tr.damping[h] / LAM - 1) ** 2)),
                                 np.sqrt(np.mean((tr.exponent[h] / N_EXP - 1) ** 2))])
    rms = {m: np.sqrt(np.mean(np.square(e), axis=0)) for m, e in errs.items()}
    assert np.all(rms["gauss-newton"] < rms["log"]), rms


# ------------------------------------------------------------------------------------------
# robustness over 1e6 samples
_ROBUST = {
    "kelvin-voigt": {}, "double-stage": {"anti_windup": "trace"}, "log": {},
    "kalman": {}, "nlms": {}, "sliding-window": {}, "gauss-newton": {},
}


def _check_bounded(e, th):
    assert np.all(np.isfinite(th))
    P = e.P
    assert np.all(np.isfinite(P))
    np.testing.assert_array_equal(P, P.T)
    if e.options.get("anti_windup", "none") != "none":
        mt = e._prm[est.rls.M_MAXTR]
        assert np.trace(P) <= mt * (1 + 1e-12)
    assert all(math.isfinite(p) for p in e.parameters.values())


@pytest.mark.parametrize("method", list(_ROBUST))
def test_no_contact_million_samples(method):
    n = 1_000_000
    z = np.zeros(n)
    e = make_estimator(method, **_ROBUST[method])
    th0 = e.theta
    th = e.update_many(z, z, z)
    _check_bounded(e, th)
    np.testing.assert_array_equal(th[-1], th0)


@pytest.mark.parametrize("method", list(_ROBUST))
@pytest.mark.parametrize("anti_windup", ["trace", "directional"])
def test_constant_penetration_no_excitation_million_samples(method, anti_windup):
    n = 1_000_000
    x = np.full(n, 2e-3)
    v = np.zeros(n)
    f = hc(x, v)
    opts = dict(_ROBUST[method])
    cls = ESTIMATORS[method]
    if "anti_windup" in cls._defaults:
        opts.update(anti_windup=anti_windup)
    if "forgetting" in cls._defaults:
        opts.update(forgetting="constant", forgetting_factor=0.99)  # worst case for windup
    e = make_estimator(method, **opts)
    bound = max(1e6, np.trace(e.P))  # the anti-windup bound: trace of the initial covariance
    th = e.update_many(x, v, f)
    _check_bounded(e, th)
    assert np.max(np.abs(np.linalg.eigvalsh(e.P))) <= bound
    fh = e.trace(x[:10], v[:10], f[:10]).f_hat
    if method not in ("nlms", "sliding-window"):  # (the window stays rank deficient)
        assert np.allclose(fh, f[:10], rtol=1e-2)  # whatever it learnt explains the force


@pytest.mark.parametrize("method", ["kelvin-voigt", "log", "gauss-newton"])
def test_stiffness_step_reconverges_within_half_a_second(method):
    n = 1_000_000
    x, v = motion(n)
    t = np.arange(n) * T
    t_step = 50.0
    if method == "kelvin-voigt":
        K = np.where(t < t_step, 1000.0, 2000.0)
        f = K * x + 100.0 * v
        opts = {"alpha3": 0.2}  # error threshold of 4.23 scaled to the KV forces (~2 N)
    else:
        K = np.where(t < t_step, K_HC, 2 * K_HC)
        f = (K + LAM * v) * x ** N_EXP
        opts = {}
    # the listing's tuning: error-dependent forgetting (4.23), which tracks a change of
    # material, and P0 = 100 (the no-arg defaults are for a stationary recording)
    e = make_estimator(method, forgetting="error-dependent", forgetting_factor=0.99,
                       initial_covariance=100.0, **opts)
    tr = e.trace(x, v, f)
    assert np.all(np.isfinite(tr.stiffness)) and np.all(np.isfinite(e.P))
    before = (t > t_step - 1.0) & (t < t_step)
    after = t >= t_step + 0.5
    assert np.max(np.abs(tr.stiffness[before] / K[before] - 1)) < 0.02
    assert np.max(np.abs(tr.stiffness[after] / K[after] - 1)) < 0.02  # converged within 2 %
    assert np.min(tr.beta[(t > t_step) & (t < t_step + 0.1)]) < 0.96  # the law reacted


# ------------------------------------------------------------------------------------------
# API details
def test_registry_and_factory_errors():
    assert set(ESTIMATORS) == {"kelvin-voigt", "double-stage", "log", "kalman", "nlms",
                               "sliding-window", "gauss-newton", "unbiased"}
    assert ESTIMATORS["unbiased"] is HuntCrossleyGaussNewton
    with pytest.raises(ValueError, match="unknown estimator method 'foo'.*kelvin-voigt"):
        make_estimator("foo")
    with pytest.raises(ValueError, match="no option 'bogus'.*forgetting_factor"):
        make_estimator("log", bogus=1)
    with pytest.raises(ValueError, match="forgetting='sometimes'.*error-dependent"):
        make_estimator("log", forgetting="sometimes")
    with pytest.raises(ValueError, match="stage1='x'.*appendix-basic"):
        make_estimator("double-stage", stage1="x")
    with pytest.raises(ValueError, match="observer_discretization"):
        make_estimator("kelvin-voigt", observer_discretization="tustin")
    with pytest.raises(ValueError, match="forgetting_factor"):
        make_estimator("kelvin-voigt", forgetting_factor=1.5)
    # an option of another estimator is refused too, by name: nothing is dropped silently
    with pytest.raises(ValueError, match="no option 'stage1'.*allowed options"):
        make_estimator("kelvin-voigt", stage1="standard")


@pytest.mark.parametrize("method", list(ESTIMATORS))
def test_defaults_and_attributes(method):
    e = make_estimator(method)
    p = e.parameters
    assert set(p) == {"stiffness", "damping", "exponent"}
    assert e.theta.shape == (e._p,) and e.P.shape == (e._p, e._p)
    assert 0 < e.beta <= 1
    if method == "kelvin-voigt":
        assert p["exponent"] == 1.0
    else:
        assert p["stiffness"] == pytest.approx(1e3) and p["damping"] == pytest.approx(1e2)
    assert repr(e) == (f"{type(e).__name__}(stiffness={p['stiffness']:.6g}, "
                       f"damping={p['damping']:.6g}, exponent={p['exponent']:.6g}, "
                       f"beta={e.beta:.6g})")


def test_trace_fields_gate_and_monitors():
    x, v = motion(4000, mean=0.5e-3, amp=1e-3)
    f = hc(x, v)
    e = HuntCrossleyLog()
    tr = e.trace(x, v, f)
    assert isinstance(tr, EstimatorTrace)
    for name in ("stiffness", "damping", "exponent", "f_hat", "error", "beta", "updated",
                 "cond_4_28", "cond_4_29", "cond_4_33", "cond_4_34"):
        assert getattr(tr, name).shape == (x.size,)
    assert tr.updated.dtype == bool
    gate = (x > 1e-4) & (f > 0.1)
    np.testing.assert_array_equal(tr.updated, gate)
    assert np.all(tr.cond_4_33[~gate] == 0)
    assert tr.monitors == ("cond_4_33", "cond_4_34")
    # 4.33 is |lambda v / k| with the estimates after each update, on every updated sample
    np.testing.assert_allclose(tr.cond_4_33[gate],
                               np.abs(tr.damping * v / tr.stiffness)[gate], rtol=1e-12)
    i = np.flatnonzero(gate)[-1]
    # once converged, 4.34 is small
    assert tr.cond_4_34[i] < 1e-2
    ds = HuntCrossleyDoubleStage().trace(x, v, f)
    assert set(ds.monitors) == {"cond_4_28", "cond_4_29", "cond_4_33", "cond_4_34"}
    assert np.all(np.isfinite(ds.cond_4_28))
    # 4.29's monitor is the stage-2 a-priori error |ln(F / ((k + lambda v) x^n))|: k and
    # lambda of this sample's stage 1, n of the previous sample
    up = np.flatnonzero(ds.updated)[1:]
    n_prev = np.r_[np.nan, ds.exponent[:-1]]
    a_priori = np.abs(np.log(f[up] / ((ds.stiffness[up] + ds.damping[up] * v[up])
                                     * x[up] ** n_prev[up])))
    np.testing.assert_allclose(ds.cond_4_29[up], a_priori, rtol=1e-9)
    assert np.all(ds.cond_4_29[~ds.updated] == 0)


def test_exponential_forgetting_law():
    x, v = motion(3000)
    f = hc(x, v)
    e = HuntCrossleyLog(forgetting="exponential", exponential_alpha=0.04, exponential_rate=10.0)
    tr = e.trace(x, v, f)
    t = np.arange(x.size) * T  # first update at sample 0
    np.testing.assert_allclose(tr.beta, 1 - 0.04 * np.exp(-10.0 * t), rtol=1e-12)


def test_error_dependent_law_values():
    e = KelvinVoigtRLS(forgetting="error-dependent", alpha1=0.05, alpha2=500.0, alpha3=2.0)
    e.update(1e-3, 0.0, 1e3 * 1e-3 + 100.0)  # huge error -> beta -> 1 - alpha1
    assert e.beta == pytest.approx(0.95, abs=1e-4)
    e.update(1e-3, 0.0, e.parameters["stiffness"] * 1e-3)  # tiny error -> beta -> 1
    assert e.beta == pytest.approx(1.0, abs=1e-4)


def test_parameter_std_matches_ordinary_least_squares():
    rng = np.random.default_rng(21)
    x, v = motion(20000)
    sigma = 0.05
    f = 1000 * x + 100 * v + sigma * rng.standard_normal(x.size) + 1.0  # keep f > 0
    e = KelvinVoigtRLS(forgetting="constant", forgetting_factor=1.0, initial_covariance=1e8,
                       anti_windup="none")
    A = np.column_stack([x, v])
    e.update_many(x, v, f - 1.0 + 1.0)
    ls, res, *_ = np.linalg.lstsq(A, f, rcond=None)
    s2 = res[0] / (x.size - 2)
    ols_std = np.sqrt(np.diag(s2 * np.linalg.inv(A.T @ A)))
    std = e.std
    assert std["stiffness"] == pytest.approx(ols_std[0], rel=0.25)
    assert std["damping"] == pytest.approx(ols_std[1], rel=0.25)
    assert e.parameters_std == std
    log = HuntCrossleyLog()
    log.update_many(x, v, hc(x, v) * np.exp(0.001 * rng.standard_normal(x.size)))
    assert all(s > 0 and math.isfinite(s) for s in log.std.values())
    assert all(math.isnan(s) for s in NormalizedGradient().std.values())


def test_kalman_tracks_random_walk_parameters():
    x, v = motion(100000)
    t = np.arange(x.size) * T
    k = K_HC * (1 + 0.2 * t / t[-1])
    f = (k + LAM * v) * x ** N_EXP
    e = KalmanRLS(process_noise=[1e-7, 1e-12, 1e-10], measurement_noise=1e-6)
    tr = e.trace(x, v, f)
    assert abs(tr.stiffness[-1] / k[-1] - 1) < 0.01


def test_nlms_converges_on_kelvin_voigt():
    x, v = motion(100000, hz=5.0)
    f = 1000 * x + 100 * v
    e = NormalizedGradient(model="kelvin-voigt", step_size=1.0, initial_stiffness=500.0,
                           initial_damping=10.0)
    e.update_many(x, v, f)
    assert e.parameters["stiffness"] == pytest.approx(1000.0, rel=0.02)


def test_inputs_are_validated():
    e = HuntCrossleyLog()
    with pytest.raises(ValueError, match="same length"):
        e.update_many([1e-3, 2e-3], [0.0], [1.0, 2.0])
    th = e.update_many([1e-3], [0.0], [np.nan])  # NaN force: skipped, nothing leaks
    assert np.all(np.isfinite(th))
    th = e.update(np.inf, 0.0, 1.0)  # an infinite sample is skipped before any filter
    assert np.all(np.isfinite(th)) and e.rejected == 2 and e.rejected_updates == 0
    np.testing.assert_array_equal(e.P, HuntCrossleyLog().P)
    ds = HuntCrossleyDoubleStage()
    ds.update(1e-3, 1e308, 1e308)  # absurd: skipped (issue 8, tests/contracts/test_robustness.py)
    assert ds.rejected == 1 and all(map(math.isfinite, ds.parameters.values()))
    # a usable sample whose update overflows is a rejected candidate: theta kept, P restarts
    ds.update(1e-3, 9e11, 9e11)
    ds.update(1e-3, -9e11, 9e11)
    assert all(map(math.isfinite, ds.parameters.values()))
    assert np.all(np.isfinite(ds.P))


def test_kernel_arrays_allow_calls_from_numba_code():
    from numba import njit

    from palpate.core.estimation import recursive as rls

    @njit
    def loop(state, prm, buf, row, x, v, f):
        for i in range(x.size):
            rls.update_one(state, prm, buf, x[i], v[i], f[i], row)

    x, v = motion(2000)
    f = hc(x, v)
    a, b = HuntCrossleyLog(), HuntCrossleyLog()
    loop(*a.kernel_arrays, x, v, f)
    np.testing.assert_array_equal(a.theta, b.update_many(x, v, f)[-1])


@pytest.mark.parametrize("method", list(_ROBUST))
def test_garbage_inputs_never_leak_non_finite_values(method):
    rng = np.random.default_rng(99)
    n = 200_000
    x = rng.choice([-1e-3, 0.0, 1e-9, 2e-3, 1e3, np.inf, np.nan], n) * rng.uniform(0, 2, n)
    v = rng.choice([-1e3, -1.0, 0.0, 0.01, 1e3, np.inf, np.nan], n)
    f = rng.choice([-5.0, 0.0, 1e-6, 30.0, 1e12, np.inf, np.nan], n)
    for aw in ("trace", "directional"):
        opts = dict(_ROBUST[method])
        if "anti_windup" in ESTIMATORS[method]._defaults:
            opts["anti_windup"] = aw
        e = make_estimator(method, **opts)
        tr = e.trace(x, v, f)
        assert np.all(np.isfinite(tr.theta))
        for name in ("stiffness", "damping", "exponent", "beta", "f_hat", "error", "cond_4_28",
                     "cond_4_29", "cond_4_33", "cond_4_34"):
            assert np.all(np.isfinite(getattr(tr, name))), name
        assert np.all(np.isfinite(e.P))
