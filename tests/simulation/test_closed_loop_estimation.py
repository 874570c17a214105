"""Estimators in the closed loop: presets kv-7.4.1, hc-7.4.2 and hc-7.4.3."""
import numpy as np
import pytest

from palpate import simulate


def _initial_conditions(n=20, seed=0):
    """k0 and lambda0 spread over two decades each (log-uniform), n0 uniform in [1, 2]."""
    rng = np.random.default_rng(seed)
    return [(10 ** rng.uniform(3, 5), 10 ** rng.uniform(2, 4), rng.uniform(1.0, 2.0))
            for _ in range(n)]


def _final(preset, method, k0, l0, n0):
    run = simulate(preset, estimator__method=method, estimator__initial_stiffness=k0,
                   estimator__initial_damping=l0, estimator__initial_exponent=n0)
    e = run.summary["estimate"]
    return np.array([e["stiffness"], e["damping"], e["exponent"]])


@pytest.mark.parametrize("k0, d0", [(5e3, 10.0), (200.0, 500.0)])
def test_kv_7_4_1_converges_one_second_after_contact(k0, d0):
    run = simulate("kv-7.4.1", estimator__initial_stiffness=k0, estimator__initial_damping=d0)
    s, tc = run.signals, run.summary["contact"]["time"]
    i = np.searchsorted(s["time"], tc + 1.0)
    assert abs(s["k_hat"][i] / 1e3 - 1) < 0.01      # K within 1 %
    assert abs(s["lambda_hat"][i] / 1e2 - 1) < 0.05  # D within 5 %
    assert np.max(np.abs(s["f_error"][i:])) < 1.0    # force error < 1 N (thesis: < 1 N)
    conv = run.summary["estimator"]["converge_time_2pct"]
    assert conv["stiffness"] is not None and conv["stiffness"] < tc + 1.0
    for name in ("k_hat", "lambda_hat", "n_hat", "f_hat", "beta"):
        assert np.all(np.isfinite(s[name]))


def test_observer_matched_filtering_removes_the_kv_damping_bias_in_closed_loop():
    matched = simulate("kv-7.4.1", environment__damping=10.0).summary["estimate"]["damping"]
    plain = simulate("kv-7.4.1", environment__damping=10.0,
                     estimator__observer_matched=False).summary["estimate"]["damping"]
    # the RFOB lag looks like negative damping of about -K/Gobs = -1.7 N s/m
    assert abs(matched / 10.0 - 1) < 0.02
    assert plain < 10.0 - 1.0


def test_hc_7_4_3_converges_from_any_initial_condition():
    ics = _initial_conditions()
    truth = np.array([1e4, 1e3, 1.2])
    log = np.abs(np.array([_final("hc-7.4.3", "log", *ic) for ic in ics]) / truth - 1)
    gn = np.abs(np.array([_final("hc-7.4.3", "gauss-newton", *ic) for ic in ics]) / truth - 1)
    print(f"\n20 initial conditions, max |relative error| (k, lambda, n): log {log.max(0)}, "
          f"gauss-newton {gn.max(0)}")
    # the logarithmic method "converges regardless of the initial condition" on k and n
    assert np.all(log[:, 0] < 0.02) and np.all(log[:, 2] < 0.02)
    # the unbiased nonlinear estimator with observer-matched filtering also gets lambda
    assert np.all(gn[:, 0] < 0.02) and np.all(gn[:, 2] < 0.02) and np.all(gn[:, 1] < 0.10)


def test_observer_matching_removes_the_hunt_crossley_damping_bias():
    errs = {}
    for label, ov in (("matched", {}),
                      ("no inertia term", {"estimator__inertia_compensation": False}),
                      ("unfiltered", {"estimator__observer_matched": False})):
        lam = simulate("hc-7.4.3", estimator__method="gauss-newton", **ov).summary[
            "estimate"]["damping"]
        errs[label] = lam / 1e3 - 1
    print(f"\nlambda relative error: {errs}")
    assert abs(errs["matched"]) < 0.05
    assert errs["no inertia term"] < -0.15       # pseudo-derivative residual of the RFOB
    assert errs["unfiltered"] < -1.0             # observer lag: lambda comes out negative


def test_noisy_data_unbiased_estimator_beats_the_log_method():
    noisy = {"plant__force_noise": 0.05, "plant__encoder_resolution": 1e-7}
    truth = np.array([1e4, 1e3, 1.2])
    rms = {"gauss-newton": [], "log": []}
    for seed in range(6):
        for method in rms:  # same seed: the same closed-loop data for both estimators
            run = simulate("hc-7.4.3", estimator__method=method, simulation__seed=seed, **noisy)
            s = run.signals
            last = s["time"] > s["time"][-1] - 3.0
            est = np.column_stack([s["k_hat"][last], s["lambda_hat"][last], s["n_hat"][last]])
            rms[method].append(np.sqrt(np.mean(((est - truth) / truth) ** 2, axis=0)))
    gn, lg = np.mean(rms["gauss-newton"], axis=0), np.mean(rms["log"], axis=0)
    print(f"\nnoisy, mean over 6 seeds of the RMS relative error over the last 3 s "
          f"(k, lambda, n): gauss-newton {gn}, log {lg}")
    assert np.all(gn < lg)


def test_hc_7_4_2_double_stage_depends_on_the_initial_condition():
    ics = _initial_conditions()
    double = np.array([_final("hc-7.4.2", "double-stage", *ic) for ic in ics])
    log = np.array([_final("hc-7.4.3", "log", *ic) for ic in ics])
    spread_double = np.std(double / np.array([1e4, 1e3, 1.2]), axis=0)
    spread_log = np.std(log / np.array([1e4, 1e3, 1.2]), axis=0)
    print(f"\nrelative spread (k, lambda, n): double-stage {spread_double}, log {spread_log}")
    assert np.all(spread_double > spread_log)


@pytest.mark.parametrize("method", ["kalman", "nlms", "sliding-window", "gauss-newton",
                                    "double-stage-rls"])
def test_every_library_method_runs_in_the_loop_without_nan(method):
    run = simulate("hc-7.4.3", estimator__method=method, simulation__steps=30000)
    for name in ("k_hat", "lambda_hat", "n_hat", "f_hat", "f_error", "beta"):
        assert np.all(np.isfinite(run.signals[name])), name
