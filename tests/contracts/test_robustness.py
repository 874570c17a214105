"""Issue 8: every measured failure of the careless/hostile-user campaign, as a test.

Numbered as in the issue: 1 silent divergence, 2 text output on a NaN estimate, 3 frozen
estimators, 4 size checks, 5 keys refused late, 6 output errors, 7 scenario inputs,
8 detection, 9 estimator options and inputs, 10 minor items.
"""
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import palpate
from palpate.estimation import recursive as E
from palpate.cli.entry import main
from palpate.errors import DivergenceError, RecordingError, ScenarioError
from palpate.recordings.io import read_signals
from palpate.scenario.schema import load_scenario
from palpate.simulation.summary import converge_time

CLI = [sys.executable, "-m", "palpate"]


def _one_error_line(err: str, *fragments):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for frag in fragments:
        assert frag in lines[0], lines[0]


# ------------------------------------------------------------------ 1. silent divergence
UNSTABLE = [
    {"controller.position_gain": 1e9}, {"controller.velocity_gain": 1e7},
    {"simulation.sample_time": 1e-3}, {"controller.dob_cutoff": 1e6},
    {"controller.force_gain": -100.0}, {"controller.acceleration_gain": 10.0},
    {"plant.mass": 1e-9}, {"plant.actual_mass": 1e-6}, {"operator.force": 1e300},
    {"environment.stiffness": 1e308},
]


@pytest.mark.parametrize("override", UNSTABLE, ids=lambda o: "-".join(f"{k}={v}" for k, v in o.items()))
def test_unstable_configuration_is_reported_as_diverged(override):
    sc = load_scenario("appendix-a", dict(override, **{"simulation.steps": 30000}))
    run = palpate.simulate(sc)
    d = run.diverged
    assert d is not None and set(d) == {"time", "step", "signal"}
    assert run.summary["diverged"] == d
    assert d["signal"] in run.signals or d["signal"]  # a logged signal or a state name
    # kept up to there: every kept row is finite, and the run stopped at the divergence
    assert len(run.signals["time"]) == d["step"] // sc.simulation.log_every
    for name, x in run.signals.items():
        assert np.all(np.abs(x) < 1e150), name
    assert d["step"] < 30000
    assert all(v is None for v in run.summary["estimator"]["converge_time_2pct"].values())
    json.dumps(run.summary, allow_nan=False)  # JSON-clean


def test_force_profile_with_1e308_diverges(tmp_path):
    prof = tmp_path / "f.csv"
    prof.write_text("time,force\n0,0\n0.5,10\n1.0,1e308\n2.0,5\n")
    run = palpate.simulate("appendix-a", simulation__steps=30000, operator__profile="from-file",
                           operator__file=str(prof))
    assert run.diverged is not None and 0.5 < run.diverged["time"] < 1.0


#: dither-5.2.2 with a force sensor's noise and a stiff surface (a run of the sweep tests'
#: TWELVE grid): the listing's in-loop double-stage goes NaN at 3.491 s (tiny penetration
#: from the detected contact), the library Kelvin-Voigt estimator of the preset does not.
_STIFF_NOISY = {"simulation.steps": 36000, "plant.force_noise": 0.01,
                "environment.stiffness": 3e5, "simulation.seed": 2}


def test_unused_in_loop_estimator_is_not_a_loop_divergence():
    library = palpate.simulate(load_scenario("dither-5.2.2", _STIFF_NOISY))
    in_loop = palpate.simulate(load_scenario("dither-5.2.2", dict(
        _STIFF_NOISY, **{"estimator.method": "double-stage"})))
    # the in-loop double-stage is part of its run: its blow-up is a divergence
    assert in_loop.diverged is not None and in_loop.diverged["signal"] == "f_hat"
    n = len(in_loop.signals["time"])
    assert n < len(library.signals["time"])
    # ... of the estimator only: the loop is the same run, the estimator never feeds back
    for name in ("x_master", "x_slave", "f_contact", "f_slave_rfob", "x_contact", "contact"):
        np.testing.assert_array_equal(library.signals[name][:n], in_loop.signals[name], name)
    # a library estimator beside the loop: the kernel skips the in-loop one, no divergence
    assert library.diverged is None and "diverged" not in library.summary
    for name, x in library.signals.items():
        assert np.all(np.isfinite(x)), name
    assert all(math.isfinite(v) for v in library.summary["estimate"].values())


def test_diverged_block_keeps_the_library_estimator_outputs(tmp_path):
    # a library estimator updating in contact when the loop diverges: the rows kept from the
    # diverged block hold its outputs (the run cut one step after the last kept row does not
    # diverge and is processed as usual), not the kernel's placeholders
    prof = tmp_path / "f.csv"
    prof.write_text("time,force\n0,0\n0.5,5\n0.7995,5\n0.8,1e308\n")
    ov = {"operator.profile": "from-file", "operator.file": str(prof)}
    run = palpate.simulate(load_scenario("kv-7.4.1", dict(ov, **{"simulation.steps": 30000})))
    assert run.diverged is not None
    last = int(round(run.signals["time"][-1] / run.scenario.simulation.sample_time))
    assert last % 10_000 != 0  # the divergence is inside a block, after its first row
    cut = palpate.simulate(load_scenario("kv-7.4.1", dict(ov, **{"simulation.steps": last + 1})))
    assert cut.diverged is None
    assert np.ptp(cut.signals["k_hat"][-50:]) > 0  # the estimator is updating there
    for name in ("k_hat", "lambda_hat", "f_hat", "f_error", "beta", "penetration"):
        np.testing.assert_array_equal(run.signals[name], cut.signals[name], name)


def test_strict_raises_divergence_error_with_the_run():
    with pytest.raises(DivergenceError) as info:
        palpate.simulate("appendix-a", strict=True, simulation__steps=3000,
                         controller__position_gain=1e9)
    assert info.value.run.diverged["step"] == 50
    assert "diverged" in str(info.value)


def test_stable_presets_never_flagged():
    run = palpate.simulate("appendix-a", simulation__steps=20000)
    assert run.diverged is None and "diverged" not in run.summary


def test_cli_divergence_exit_3_output_written_with_flag(tmp_path, capsys):
    out = tmp_path / "r.parquet"
    rc = main(["simulate", "appendix-a", "--set", "simulation.steps=30000", "--set",
               "controller.position_gain=1e9", "-o", str(out), "--json"])
    cap = capsys.readouterr()
    assert rc == 3
    _one_error_line(cap.err, "diverged", "f_hat", "step 50")
    summary = json.loads(cap.out)
    assert summary["diverged"] == {"time": 0.005, "step": 50, "signal": "f_hat"}
    signals, meta = read_signals(out)
    assert meta["summary"]["diverged"]["step"] == 50
    assert len(signals["time"]) == 5 and np.all(np.isfinite(signals["f_hat"]))
    assert sorted(os.listdir(tmp_path)) == ["r.parquet"]


def test_initial_covariance_1e300_refused_with_key():
    with pytest.raises(ScenarioError, match="estimator.initial_covariance"):
        load_scenario("appendix-a", estimator__initial_covariance=1e300)


def test_convergence_of_an_all_null_estimate_is_null():
    t = np.arange(100) * 1e-3
    assert converge_time(t, np.full(100, np.nan), 1e5) is None
    est = np.full(100, 1e5)
    est[-1] = np.nan  # not finite at the end: never converged
    assert converge_time(t, est, 1e5) is None
    est[-1] = 1e5
    est[10] = np.nan
    assert converge_time(t, est, 1e5) == pytest.approx(t[11])


# ------------------------------------------------------------------ 2. text output
def test_text_output_with_null_estimate_does_not_crash(capsys):
    rc = main(["simulate", "appendix-a", "--set", "simulation.steps=3000", "--set",
               "controller.position_gain=1e9"])
    cap = capsys.readouterr()
    assert rc == 3
    assert "k=n/a" in cap.out and "Traceback" not in cap.err


# ------------------------------------------------------------------ 3. one bad sample
def _stream(n=5000, kind="hc"):
    i = np.arange(n)
    x = 1e-3 + 1e-3 * np.sin(i * 0.01) ** 2
    v = np.gradient(x, 1e-4)
    f = 2000 * x + 50 * v if kind == "kv" else (2e4 + 100 * v) * x ** 1.3
    return x, v, f


_CASES = [(E.KelvinVoigtRLS, {}, "kv"), (E.HuntCrossleyDoubleStage, {}, "hc"),
          (E.HuntCrossleyGaussNewton, {}, "hc"), (E.HuntCrossleyLog, {}, "hc"),
          (E.KalmanRLS, {}, "hc"), (E.NormalizedGradient, {}, "hc"),
          (E.SlidingWindowLS, {"window": 500}, "hc")]


@pytest.mark.parametrize("cls,opts,kind", _CASES, ids=lambda c: getattr(c, "__name__", ""))
@pytest.mark.parametrize("observer", [None, 600.0])
def test_one_bad_sample_costs_one_sample(cls, opts, kind, observer):
    x, v, f = _stream(kind=kind)
    clean = cls(observer_cutoff=observer, **opts)
    ref = clean.update_many(x, v, f)
    for col in range(3):
        for bad in (np.nan, np.inf, -np.inf, 1e300):
            est = cls(observer_cutoff=observer, **opts)
            data = [x.copy(), v.copy(), f.copy()]
            ins = [np.insert(d, 1000, bad if j == col else d[1000]) for j, d in enumerate(data)]
            th = est.update_many(*ins)
            assert est.rejected == 1
            assert np.all(np.isfinite(th))
            # as if the bad sample had not been there: bit for bit the clean run
            np.testing.assert_array_equal(np.delete(th, 1000, axis=0), ref)


def test_kv_observer_not_frozen_after_nan_update():
    # the measured case: after update(1e-3, nan, 1.0), 0 of 4000 clean samples updated it
    est, fresh = E.KelvinVoigtRLS(observer_cutoff=600.0), E.KelvinVoigtRLS(observer_cutoff=600.0)
    est.update(1e-3, np.nan, 1.0)
    x, v, f = _stream(4000, "kv")
    tr, ref = est.trace(x, v, f), fresh.trace(x, v, f)
    assert tr.updated.sum() == ref.updated.sum() > 2000
    np.testing.assert_array_equal(tr.theta, ref.theta)


def test_gauss_newton_not_frozen_by_inf_force():
    est, fresh = E.HuntCrossleyGaussNewton(), E.HuntCrossleyGaussNewton()
    est.update(1e-3, 0.0, np.inf)
    x, v, f = _stream(4000)
    tr, ref = est.trace(x, v, f), fresh.trace(x, v, f)
    assert tr.updated.sum() == ref.updated.sum() > 3900
    np.testing.assert_array_equal(tr.theta, ref.theta)


# ------------------------------------------------------------------ 4. size checks
def test_billion_steps_in_memory_refused_up_front(capsys):
    t0 = time.perf_counter()
    rc = main(["simulate", "appendix-a", "--set", "simulation.steps=1000000000",
               "--max-memory", "1G"])
    err = capsys.readouterr().err
    assert rc == 2 and time.perf_counter() - t0 < 5
    _one_error_line(err, "simulation.steps=1000000000", "GiB", "-o")


def test_memory_budget_default_is_half_the_available_ram():
    from palpate.simulation.closed_loop import memory_budget
    with open("/proc/meminfo") as fh:
        avail = next(int(ln.split()[1]) * 1024 for ln in fh if ln.startswith("MemAvailable"))
    assert abs(memory_budget() - avail / 2) < 0.1 * avail


def test_streamed_run_needs_bounded_memory(tmp_path):
    import tracemalloc
    from palpate.core.simulation import layout as L
    from palpate.recordings.io import SignalWriter
    steps = 3_000_000
    full = (steps // 10) * L.N_LOG * 8  # 65 MB held in memory
    out = tmp_path / "big.parquet"
    with SignalWriter(tmp_path / "warm.parquet", L.LOG_NAMES) as w:  # imports, compiles
        palpate.simulate("appendix-a", simulation__steps=200_000, sink=w.write)
        w.close()
    tracemalloc.start()
    with SignalWriter(out, L.LOG_NAMES) as w:
        run = palpate.simulate("appendix-a", simulation__steps=steps, sink=w.write,
                               max_memory=full // 4)
        w.close({"summary": run.summary})
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 0.25 * full, peak  # one block of rows (2 MB) and a row group (4 MB)
    assert run.signals == {}
    signals, meta = read_signals(out)
    assert len(signals["time"]) == steps // 10
    # the streamed summary equals the in-memory one
    ref = palpate.simulate("appendix-a", simulation__steps=steps)
    np.testing.assert_array_equal(signals["x_slave"], ref.signals["x_slave"])
    assert meta["summary"]["estimate"] == ref.summary["estimate"]
    assert meta["summary"]["contact"] == ref.summary["contact"]
    for key in ("tracking_error", "force_error"):
        for stat, value in ref.summary[key].items():
            assert meta["summary"][key][stat] == pytest.approx(value, rel=1e-12)
    assert meta["summary"]["estimator"]["converge_time_2pct"] == \
        ref.summary["estimator"]["converge_time_2pct"]


@pytest.mark.parametrize("key,value", [("simulation.steps", 2**63),
                                       ("estimator.window", 1e9),
                                       ("deformation.settle_time", 1e9)])
def test_unbounded_sizes_refused_with_key(key, value):
    base = "clay-6.2" if key.startswith("deformation") else "hc-7.4.3"
    ov = {key: value}
    if key == "estimator.window":
        ov["estimator.method"] = "sliding-window"
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario(base, ov)


def test_dev_zero_as_scenario_and_force_file(capsys):
    rc = main(["simulate", "/dev/zero"])
    _one_error_line(capsys.readouterr().err, "/dev/zero")
    assert rc == 2
    with pytest.raises(RecordingError, match="/dev/zero"):
        palpate.simulate("appendix-a", simulation__steps=10, operator__profile="from-file",
                         operator__file="/dev/zero")


# ------------------------------------------------------------------ 5. keys refused late
LATE = [("dither-5.2.2", "contact.window", 1), ("dither-5.2.2", "contact.analysis_rate", 3.0),
        ("dither-5.2.2", "contact.analysis_rate", 20000.0),
        ("dither-5.2.2", "contact.dither_frequency", 150.0),
        ("dither-5.2.2", "contact.release_fraction", 0.1),
        ("dither-5.2.2", "contact.contact_fraction", 1.0),
        ("dither-5.2.2", "contact.phase_threshold", 10.0),
        ("dither-5.2.2", "simulation.sample_time", 3e-4),
        ("clay-6.2", "deformation.hold_time", 0.0), ("clay-6.2", "deformation.drop_fraction", 1.0)]


@pytest.mark.parametrize("preset,key,value", LATE)
def test_detector_constraints_checked_when_the_scenario_loads(preset, key, value):
    with pytest.raises(ScenarioError) as info:
        load_scenario(preset, {key: value})
    msg = str(info.value)
    named = "contact.analysis_rate" if key == "simulation.sample_time" else key
    assert f"'{named}'" in msg
    if key == "simulation.sample_time":
        assert "simulation.sample_time" in msg


# ------------------------------------------------------------------ 6. output errors
def _simulate_cli(tmp_path, capsys, *extra):
    rc = main(["simulate", "appendix-a", "--set", "simulation.steps=2000", *extra])
    return rc, capsys.readouterr().err


@pytest.mark.parametrize("target", ["dir", "file/r.csv", "/proc/r.csv", "long"])
def test_bad_output_path_refused_before_the_run(tmp_path, capsys, target):
    (tmp_path / "dir.csv").mkdir()
    (tmp_path / "file").write_text("x")
    path = {"dir": str(tmp_path / "dir.csv"), "file/r.csv": str(tmp_path / "file" / "r.csv"),
            "/proc/r.csv": "/proc/r.csv", "long": str(tmp_path / ("a" * 300 + ".csv"))}[target]
    before = sorted(os.listdir(tmp_path))
    t0 = time.perf_counter()
    rc, err = _simulate_cli(tmp_path, capsys, "-o", path, "--set", "simulation.steps=100000000")
    assert rc == 2 and time.perf_counter() - t0 < 5  # refused before a 1e8-step run
    _one_error_line(err)
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_output_dir(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    rc, err = _simulate_cli(tmp_path, capsys, "-o", str(ro / "r.csv"))
    assert rc == 2 and os.listdir(ro) == []


def test_figures_pointing_at_a_file_leaves_nothing(tmp_path, capsys):
    (tmp_path / "figs").write_text("x")
    rc, err = _simulate_cli(tmp_path, capsys, "-o", str(tmp_path / "r.parquet"), "--figures",
                            str(tmp_path / "figs"))
    assert rc == 2
    _one_error_line(err, "figs")
    assert sorted(os.listdir(tmp_path)) == ["figs"]


def test_full_disk_leaves_nothing(tmp_path, monkeypatch, capsys):
    import errno
    import pyarrow.parquet as pq

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(pq.ParquetWriter, "write_table", full)
    rc, err = _simulate_cli(tmp_path, capsys, "-o", str(tmp_path / "r.parquet"))
    assert rc == 2
    _one_error_line(err, "No space left on device")
    assert os.listdir(tmp_path) == []


# ------------------------------------------------------------------ 7. scenario inputs
@pytest.mark.parametrize("content", [b"\xff\xfe\x00garbage", "é = 1".encode("latin-1"),
                                     bytes(range(256))])
def test_binary_or_non_utf8_scenario(tmp_path, capsys, content):
    p = tmp_path / "s.toml"
    p.write_bytes(content)
    assert main(["simulate", str(p)]) == 2
    _one_error_line(capsys.readouterr().err, str(p))


def test_non_utf8_force_file(tmp_path):
    p = tmp_path / "f.csv"
    p.write_bytes("0,1\n1,2\n# é".encode("latin-1"))
    with pytest.raises(RecordingError, match="UTF-8"):
        palpate.simulate("appendix-a", simulation__steps=10, operator__profile="from-file",
                         operator__file=str(p))


def test_deeply_nested_toml_one_line(tmp_path, capsys):
    p = tmp_path / "deep.toml"
    p.write_text("a = " + "[" * 100000 + "]" * 100000 + "\n")
    assert main(["simulate", str(p)]) == 2
    _one_error_line(capsys.readouterr().err, "nested")


def test_negative_seed_refused():
    with pytest.raises(ScenarioError, match="simulation.seed"):
        load_scenario("appendix-a", simulation__seed=-1)


# ------------------------------------------------------------------ 8. detection
def test_sliding_goertzel_recovers_within_one_window():
    from palpate.detection.detectors import sliding_goertzel
    n = np.arange(400)
    x = np.cos(2 * np.pi * 10 * n / 200)
    ref = sliding_goertzel(x, 200, 10, 20)
    for bad in (np.nan, np.inf, 1e300):
        y = x.copy()
        y[100] = bad
        out = sliding_goertzel(y, 200, 10, 20)
        assert np.all(np.isfinite(out))
        np.testing.assert_allclose(out[120:], ref[120:], atol=1e-9)


def test_dither_free_level_survives_one_nan():
    from palpate.detection.detectors import DitherContactDetector
    fs = 1e4
    t = np.arange(int(3.0 * fs)) / fs
    amp = np.where(t < 2.0, 0.1, 0.01)  # attenuated from 2 s (contact)
    a = amp * np.sin(2 * np.pi * 10 * (t - 0.5)) * (t >= 0.5)
    x = np.where(t < 2.0, 0.0, (t - 2.0) * 1e-3)
    f = np.where(t < 2.0, 0.0, (t - 2.0) * 10)
    results = []
    for bad in (None, np.nan, np.inf, 1e300):
        det = DitherContactDetector()
        aa = a.copy()
        if bad is not None:
            aa[int(0.75 * fs)] = bad  # while the free level is learned
        det.process(t, x, aa, f)
        results.append((det.contact_time, det.magnitude_free, det.rejected))
    ref = results[0]
    assert ref[0] is not None and ref[0] > 1.9
    for ct, free, rej in results[1:]:
        assert rej == 1 and ct == pytest.approx(ref[0], abs=0.02)
        assert free == pytest.approx(ref[1], rel=0.02)


def test_deformation_event_survives_a_bad_stiffness_sample():
    from palpate.detection.detectors import DeformationDetector
    fs = 1e4
    t = np.arange(int(1.0 * fs)) / fs
    k = np.where(t < 0.6, 1e4, 3e3)
    x = t * 1e-2
    f = k * x
    events = []
    for bad in (None, np.nan, np.inf, -1e300):
        kk = k.copy()
        if bad is not None:
            kk[int(0.601 * fs)] = bad  # right at the drop
        det = DeformationDetector(sample_rate=fs)
        det.process(t, x, f, kk, np.ones_like(t))
        events.append([(e["type"], round(e["time"], 4)) for e in det.events])
    assert events[0] and all(ev == events[0] for ev in events[1:])


def test_force_onset_length_mismatch():
    from palpate.detection.detectors import force_onset
    with pytest.raises(ValueError, match="samples"):
        force_onset(np.arange(10.0), np.zeros(9), np.zeros(10), 0, 1, 0.5)


# ------------------------------------------------------------------ 9. estimator options/inputs
@pytest.mark.parametrize("option,value", [
    ("initial_stiffness", np.nan), ("initial_damping", np.inf), ("min_penetration", np.nan),
    ("min_force", np.nan), ("observer_cutoff", np.inf), ("initial_covariance", 1e308),
    ("initial_covariance", np.nan), ("forgetting_factor", np.nan)])
@pytest.mark.parametrize("cls", [E.KelvinVoigtRLS, E.HuntCrossleyDoubleStage,
                                 E.HuntCrossleyGaussNewton])
def test_non_finite_options_refused_naming_the_option(cls, option, value):
    if option == "initial_damping" and cls is E.HuntCrossleyGaussNewton:
        option = "initial_exponent"
    with pytest.raises(ValueError, match=option):
        cls(**{option: value})


def test_negative_regularization_refused():
    with pytest.raises(ValueError, match="regularization"):
        E.NormalizedGradient(regularization=-1)


@pytest.mark.parametrize("bad", ["1.0", None, 1 + 2j, [1.0]])
def test_non_numeric_update_is_a_fast_type_error(bad):
    est = E.KelvinVoigtRLS()
    est.update(1e-3, 0.0, 1.0)
    t0 = time.perf_counter()
    with pytest.raises(TypeError):
        est.update(bad, 0.0, 1.0)
    with pytest.raises(TypeError):
        est.update_many([1e-3], [0.0], [str(bad)])
    assert time.perf_counter() - t0 < 0.1


def test_ints_and_float32_do_not_recompile():
    from palpate.core.estimation import recursive as rls
    est = E.HuntCrossleyLog()
    est.update(1e-3, 0.0, 1.0)
    est.update_many(np.ones(3) * 1e-3, np.zeros(3), np.ones(3))
    n1, nb = len(rls.update_one.signatures), len(rls.update_block.signatures)
    t0 = time.perf_counter()
    est.update(1, 0, 2)
    est.update(np.float32(1e-3), np.int64(0), np.float16(1.0))
    est.update_many(np.ones(3, dtype=np.float32), np.zeros(3, dtype=np.int32), [1, 2, 3])
    est.update_many(np.ones(6)[::2], np.zeros(3), np.ones(3))  # non-contiguous
    assert time.perf_counter() - t0 < 0.5
    assert (len(rls.update_one.signatures), len(rls.update_block.signatures)) == (n1, nb)


def test_two_dimensional_input_is_a_value_error():
    est = E.KelvinVoigtRLS()
    with pytest.raises(ValueError, match="one-dimensional"):
        est.update_many(np.ones((5, 2)), np.ones((5, 2)), np.ones((5, 2)))


# ------------------------------------------------------------------ 10. minor
@pytest.mark.parametrize("option", ["-o", "--figures"])
def test_empty_output_paths_refused(tmp_path, capsys, option):
    rc, err = _simulate_cli(tmp_path, capsys, option, "")
    assert rc == 2
    _one_error_line(err, option)


def test_output_honours_umask_and_writes_through_symlink(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    code = ("import os, sys; os.umask(0o027); from palpate.cli import main; "
            f"sys.exit(main(['simulate', 'appendix-a', '--set', 'simulation.steps=100', "
            f"'-o', {str(link)!r}]))")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert (os.stat(real).st_mode & 0o777) == 0o640
    assert real.read_text().startswith("time,")
    assert sorted(os.listdir(tmp_path)) == ["link.csv", "real.csv"]


def test_sigterm_during_a_write_leaves_nothing(tmp_path):
    out = tmp_path / "r.csv"
    proc = subprocess.Popen(CLI + ["simulate", "appendix-a", "--set", "simulation.steps=400000000",
                                   "--no-progress", "-o", str(out)],
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # wait for the streamed temporary file
            tmp = [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]
            if tmp and os.path.getsize(tmp_path / tmp[0]) > 0:
                break
            time.sleep(0.05)
        else:
            pytest.fail("no temporary file appeared")
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143
    _one_error_line(err, "terminated")
    assert os.listdir(tmp_path) == []


def test_closed_stdout_pipe_no_traceback():
    r, w = os.pipe()
    os.close(r)  # the reader is gone before palpate writes (``| head -c0``)
    proc = subprocess.run(CLI + ["scenarios"], stdout=w, stderr=subprocess.PIPE, text=True,
                          timeout=60)
    os.close(w)
    assert "Traceback" not in proc.stderr and "Error" not in proc.stderr
    assert proc.returncode == 141


def test_window_message_names_the_given_value():
    with pytest.raises(ScenarioError, match=r"estimator\.window.*1\.5"):
        load_scenario("hc-7.4.3", estimator__method="sliding-window", estimator__window=1.5)
    with pytest.raises(ValueError, match=r"window=1\.5"):
        E.SlidingWindowLS(window=1.5)


def test_damaged_numba_cache_reported_once_and_bypassed(tmp_path):
    mod = tmp_path / "kern8.py"
    mod.write_text("from palpate.core.numba_fastpaths import compiling\nfrom numba import njit\n"
                   "\n@njit(cache=True)\ndef f(x):\n    return 2.0 * x + 1.0\n\n"
                   "with compiling():  # palpate's scope: where palpate loads its kernels\n"
                   "    print(f(3.0))\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))

    def run():
        return subprocess.run([sys.executable, str(mod)], env=env, capture_output=True,
                              text=True, timeout=120)
    assert run().stdout.strip() == "7.0"
    for suffix in (".nbi", ".nbc"):
        files = list((tmp_path / "cache").rglob(f"*{suffix}"))
        assert files
        for p in files:
            p.write_bytes(p.read_bytes()[:12])  # truncated
        first = run()
        assert first.returncode == 0 and first.stdout.strip() == "7.0"
        _one_error_line(first.stderr, "damaged", suffix)
        again = run()  # rebuilt: silent
        assert again.stdout.strip() == "7.0" and again.stderr == ""


def test_version():
    proc = subprocess.run(CLI + ["--version"], capture_output=True, text=True, timeout=60)
    lines = proc.stdout.splitlines()  # the version, then numba's fast paths on or off
    assert proc.returncode == 0 and lines[0] == f"palpate {palpate.__version__}"
    assert len(lines) == 2 and "numba's fast paths are" in lines[1]


def test_detector_inputs_typed():
    from palpate.detection.detectors import ThresholdContactDetector, sliding_goertzel
    with pytest.raises(TypeError):
        sliding_goertzel(["a", "b"], 200, 10, 20)
    with pytest.raises(ValueError, match="one-dimensional"):
        ThresholdContactDetector().process(np.zeros((3, 2)), np.zeros(3), np.zeros(3))


@pytest.mark.parametrize("preset", ["kv-7.4.1", "dither-5.2.2", "clay-6.2", "hc-7.4.3"])
def test_shown_preset_loads_back(tmp_path, preset):
    # every key is given in a full dump; the ones at their default are not errors
    p = tmp_path / "s.toml"
    p.write_text(load_scenario(preset).to_toml())
    assert load_scenario(p).to_dict() == load_scenario(preset).to_dict()


def test_division_by_zero_in_a_kernel_is_a_divergence(tmp_path):
    # a division by zero in the loop (elasto-plastic law) gives inf, as in C: a divergence
    run = palpate.simulate("clay-6.2", simulation__steps=20000, controller__position_gain=1e9)
    assert run.diverged is not None and run.diverged["step"] < 20000
    assert len(run.signals["time"]) >= 1
    for name, x in run.signals.items():
        assert np.all(np.isfinite(x)), name


def test_every_kernel_variant_gets_the_divergence_check():
    # a variant compiled through the hook keeps the check unless it replaces it on purpose
    from palpate.core.simulation.closed_loop import divergence, kernel_for, switches_of
    from palpate.simulation.closed_loop import kernel_parameters
    sw = switches_of(kernel_parameters(load_scenario("appendix-a")))
    kern = kernel_for(sw, variant="issue8-probe", replace={})  # lazy: nothing is compiled
    assert kern.py_func.__globals__["block_check"] is divergence.block_check


def test_block_goertzel_bad_sample_only_affects_its_window():
    from palpate.core.detection.goertzel import GS_REJECTED, GS_SIZE, goertzel_stream
    from palpate.detection.detectors import goertzel
    n = np.arange(200)
    x = np.cos(2 * np.pi * 10 * n / 200)
    ref = goertzel(x, 200, 10, 20)
    y = x.copy()
    y[45] = np.nan
    out = goertzel(y, 200, 10, 20)
    assert np.all(np.isfinite(out))
    keep = np.arange(len(ref)) != 2  # window 2 holds sample 45
    np.testing.assert_allclose(out[keep], ref[keep], atol=1e-12)
    state, res, done = np.zeros(GS_SIZE), np.zeros(200, complex), np.zeros(200, np.uint8)
    goertzel_stream(y, 2 * np.pi * 10 / 200, 20, state, res, done)
    assert state[GS_REJECTED] == 1 and np.all(np.isfinite(res[done == 1]))
