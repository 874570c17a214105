"""palpate sweep (issue 13): specs, metrics, the resumable table, local pool and Dask."""
import json
import math
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from palpate import simulate
from palpate.studies import SweepSpecError, load_spec, studies, sweep
from palpate.studies.metrics import SUMMARY_FIELDS, cramer_rao_bound, fisher_information

EXAMPLE = '''
base = "kv-7.4.1"
combine = "grid"                      # or "zip"
[set]                                 # fixed overrides for every run
"simulation.steps" = 20000
[vary]
"environment.stiffness" = [500.0, 1000.0, 2000.0]
"estimator.initial_stiffness" = { log = [1e2, 1e4], num = 3 }
"simulation.seed" = { seeds = 2 }     # seeds 0..N-1
[metrics]
k = "estimate.stiffness"
k_err = { relative_error = ["estimate.stiffness", "environment.stiffness"] }
'''

# 12 runs of ~0.3 s each (dither detection with force noise): long enough to interrupt
TWELVE = '''
base = "dither-5.2.2"
[set]
"simulation.steps" = 360000  # ~0.2 s a run: the tests below act while runs are left
"plant.force_noise" = 0.01
[vary]
"environment.stiffness" = [3e4, 1e5, 3e5]
"simulation.seed" = { seeds = 4 }
[metrics]
position_error = "contact.position_error"
k = "estimate.stiffness"
k_err = { relative_error = ["k", "environment.stiffness"] }
'''


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "palpate", *map(str, args)],
                          capture_output=True, text=True, timeout=kw.pop("timeout", 240), **kw)


def _write(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_issue_example_works_as_written(tmp_path):
    import palpate
    assert palpate.sweep is sweep  # the library entry point
    spec = _write(tmp_path, EXAMPLE)
    df = palpate.sweep(spec, workers=1, progress=False)
    assert list(df.columns) == ["environment.stiffness", "estimator.initial_stiffness",
                                "simulation.seed", "k", "k_err", "status", "error", "run_id"]
    assert len(df) == 18 and (df["status"] == "ok").all() and df["error"].isna().all()
    assert df["run_id"].is_unique
    assert sorted(set(df["estimator.initial_stiffness"])) == pytest.approx([1e2, 1e3, 1e4])
    np.testing.assert_array_equal(df["k_err"], (df["k"] - df["environment.stiffness"])
                                  / df["environment.stiffness"])
    # the same numbers as palpate.simulate in this process
    row = df.iloc[7]
    run = simulate("kv-7.4.1", simulation__steps=20000,
                   environment__stiffness=row["environment.stiffness"],
                   estimator__initial_stiffness=row["estimator.initial_stiffness"],
                   simulation__seed=int(row["simulation.seed"]))
    assert row["k"] == run.summary["estimate"]["stiffness"]


def test_ranges_distributions_seeds_grid_and_zip():
    doc = {"base": "kv-7.4.1", "combine": [["estimator.initial_stiffness",
                                            "estimator.initial_damping"]],
           "vary": {"estimator.initial_stiffness": {"uniform": [1e2, 1e3], "num": 4, "seed": 7},
                    "estimator.initial_damping": {"log_uniform": [1.0, 1e3], "num": 4,
                                                  "seed": 8},
                    "environment.stiffness": {"linear": [500.0, 1500.0], "num": 3},
                    "environment.damping": {"normal": [100.0, 5.0], "num": 2, "seed": 9},
                    "simulation.seed": {"seeds": 2, "start": 5}},
           "metrics": {"k": "estimate.stiffness"}}
    spec = load_spec(doc)
    assert len(spec.runs) == 4 * 3 * 2 * 2
    k0 = np.random.default_rng(7).uniform(1e2, 1e3, 4)
    d0 = np.exp(np.random.default_rng(8).uniform(0.0, math.log(1e3), 4))
    de = np.random.default_rng(9).normal(100.0, 5.0, 2)
    first = spec.runs[0].values
    assert first["estimator.initial_stiffness"] == k0[0]
    assert first["estimator.initial_damping"] == pytest.approx(d0[0], rel=1e-15)
    # zipped: the i-th stiffness always pairs with the i-th damping
    pairs = {(r.values["estimator.initial_stiffness"], r.values["estimator.initial_damping"])
             for r in spec.runs}
    assert len(pairs) == 4
    assert {r.values["environment.stiffness"] for r in spec.runs} == {500.0, 1000.0, 1500.0}
    assert {r.values["environment.damping"] for r in spec.runs} == set(de)
    assert {r.values["simulation.seed"] for r in spec.runs} == {5, 6}
    # the scenario each run ships holds the varied values
    assert spec.runs[3].scenario["environment"]["damping"] == spec.runs[3].values[
        "environment.damping"]
    zipped = load_spec({"base": "kv-7.4.1", "combine": "zip",
                        "vary": {"environment.stiffness": [1e3, 2e3],
                                 "environment.damping": {"log": [10.0, 1e3], "num": 2}}})
    assert [r.values for r in zipped.runs] == [
        {"environment.stiffness": 1e3, "environment.damping": 10.0},
        {"environment.stiffness": 2e3, "environment.damping": pytest.approx(1e3)}]


@pytest.mark.parametrize("study", ["noise", "deformation-false-alarms", "dither-detection",
                                   "initial-conditions-7.4"])
def test_fast_scenario_expansion_equals_the_full_build(study):
    from palpate.studies.spec import BASE_KEY, _run_scenario
    spec = load_spec(study)
    for r in spec.runs:
        full = r.base.with_overrides(**{k: v for k, v in r.values.items() if k != BASE_KEY})
        assert _run_scenario(r.base, r.values)[1] == full.to_dict()


BAD_SPECS = {
    "unknown top-level key": ('base = "kv-7.4.1"\nbasis = 1\n', "unknown top-level key 'basis'"),
    "unknown scenario key": ('[vary]\n"environment.stifness" = [1.0, 2.0]\n',
                             "unknown scenario key 'environment.stifness'"),
    "unknown set key": ('[set]\n"simulation.step" = 10\n', "'simulation.step'"),
    "bad log range": ('[vary]\n"environment.stiffness" = { log = [0.0, 1e4], num = 3 }\n',
                      "bounds must be > 0"),
    "bad num": ('[vary]\n"environment.stiffness" = { linear = [1.0, 2.0], num = 0 }\n',
                "'num' must be an integer >= 1"),
    "unknown law option": ('[vary]\n"environment.stiffness" = { uniform = [1.0, 2.0], num = 2,'
                           ' sed = 1 }\n', "unknown option 'sed'"),
    "value out of range": ('[vary]\n"plant.mass" = [0.5, -1.0]\n', "'plant.mass' must be > 0"),
    "zip lengths": ('combine = "zip"\n[vary]\n"plant.mass" = [0.5, 1.0]\n'
                    '"environment.stiffness" = [1.0, 2.0, 3.0]\n', "as many values"),
    "missing metric": ('[metrics]\nk = "estimate.stifness"\n', "'estimate.stifness'"),
    "missing operand": ('[metrics]\ne = { relative_error = ["estimate.stiffness", "truth.k"] }\n',
                        "operand 'truth.k'"),
    "unknown derived metric": ('[metrics]\ne = { rel_err = ["a", "b"] }\n', "exactly one"),
    "unknown signal": ('[metrics]\ns = { final_std = "k_hatt", last = 1.0 }\n',
                       "no logged signal 'k_hatt'"),
    "unknown base": ('base = "kv-7.4.9"\n', "kv-7.4.9: cannot read scenario"),
}


@pytest.mark.parametrize("name", list(BAD_SPECS))
def test_bad_specs_are_rejected_before_any_run(tmp_path, name):
    text, expected = BAD_SPECS[name]
    with pytest.raises(SweepSpecError, match=None) as exc:
        load_spec(_write(tmp_path, text))
    assert expected in str(exc.value) and "\n" not in str(exc.value)


def test_bad_spec_on_the_command_line_exits_2_with_one_line(tmp_path):
    # a valid grid with one bad value in its last run: nothing runs, nothing is written
    spec = _write(tmp_path, '[set]\n"simulation.steps" = 5000\n[vary]\n'
                  '"simulation.steps_" = [1]\n')
    out = tmp_path / "r.parquet"
    p = _cli("sweep", spec, "-o", out)
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert "simulation.steps_" in p.stderr and "Traceback" not in p.stderr
    assert not out.exists() and not (tmp_path / "r.parquet.parts").exists()
    spec2 = _write(tmp_path, '[vary]\n"environment.stiffness" = [1e3, 2e3, -1.0]\n', "b.toml")
    p = _cli("sweep", spec2, "-o", out)
    assert p.returncode == 2 and "run 2" in p.stderr and p.stderr.count("\n") == 1
    assert not out.exists() and not (tmp_path / "r.parquet.parts").exists()
    p = _cli("sweep", spec2, "-o", tmp_path / "r.csv")
    assert p.returncode == 2 and "Parquet" in p.stderr
    p = _cli("sweep", spec2, "-o", out, "--scheduler", "nowhere")
    assert p.returncode == 2 and "--scheduler" in p.stderr


def test_a_diverging_run_is_recorded_failed_and_the_others_complete(tmp_path):
    spec = _write(tmp_path, '''
base = "kv-7.4.1"
[set]
"simulation.steps" = 10000
[vary]
"controller.position_gain" = [5000.0, 1e9, 2000.0]
[metrics]
k = "estimate.stiffness"
''')
    out = tmp_path / "r.parquet"
    p = _cli("sweep", spec, "-o", out, "--workers", "1", "--json")
    assert p.returncode == 0, p.stderr
    info = json.loads(p.stdout)
    assert info["ok"] == 2 and info["failed"] == 1
    df = pd.read_parquet(out)
    assert list(df["status"]) == ["ok", "failed", "ok"]
    assert "non-finite" in df["error"][1] or "diverged" in df["error"][1]
    assert df["error"][[0, 2]].isna().all() and np.isfinite(df["k"][[0, 2]]).all()


def test_signal_metrics_and_kept_signals(tmp_path):
    spec = {"base": "kv-7.4.1", "set": {"simulation.steps": 20000, "plant.force_noise": 0.02},
            "vary": {"simulation.seed": {"seeds": 2}},
            "metrics": {"k_std": {"final_std": "k_hat", "last": 0.5},
                        "t_contact": {"first_crossing": ["f_contact", 0.1]},
                        "crlb_k": {"crlb": "stiffness"},
                        "n_events": "events"}}
    df = sweep(spec, workers=1, keep_signals=tmp_path / "sig", progress=False)
    for _, row in df.iterrows():
        run = simulate("kv-7.4.1", simulation__steps=20000, plant__force_noise=0.02,
                       simulation__seed=int(row["simulation.seed"]))
        t, k = run.signals["time"], run.signals["k_hat"]
        assert row["k_std"] == np.std(k[t >= t[-1] - 0.5])
        assert row["t_contact"] == t[np.argmax(run.signals["f_contact"] >= 0.1)]
        assert row["n_events"] == 0
        assert 0 < row["crlb_k"] < 1e3
        kept = pd.read_parquet(tmp_path / "sig" / f"{row['run_id']}.parquet")
        np.testing.assert_array_equal(kept["k_hat"], k)


def test_cramer_rao_bound_is_the_spread_of_an_efficient_estimator():
    """Linear KV regression with white noise: least squares attains the bound (Monte Carlo)."""
    rng = np.random.default_rng(3)
    n, K, D, sigma = 400, 2e3, 30.0, 0.05
    delta = 1e-3 * (1 + np.sin(np.linspace(0, 6, n)))
    rate = np.gradient(delta, 1e-3)
    sc = {"environment": {"model": "kelvin-voigt", "stiffness": K, "damping": D,
                          "exponent": 1.0},
          "plant": {"force_noise": sigma, "encoder_resolution": 0.0},
          "controller": {"pseudo_derivative": False}, "simulation": {"log_every": 1}}
    signals = {"penetration": delta, "v_slave": rate}
    bound = cramer_rao_bound(sc, signals, "stiffness")
    X = np.column_stack([delta, rate])
    est = [np.linalg.lstsq(X, X @ [K, D] + sigma * rng.standard_normal(n), rcond=None)[0][0]
           for _ in range(3000)]
    assert np.std(est) == pytest.approx(bound, rel=0.05)
    info, names = fisher_information(sc, signals)
    np.testing.assert_allclose(info, X.T @ X / sigma**2, rtol=1e-12)


def test_summary_catalogue_covers_the_presets_summaries():
    def paths(d, prefix=""):
        for k, v in d.items():
            p = f"{prefix}{k}"
            if isinstance(v, dict):
                yield from paths(v, p + ".")
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                yield from paths(v[0], p + ".0.")
            else:
                yield p
    from palpate.studies.metrics import path_exists
    for preset in ("kv-7.4.1", "dither-5.2.2", "clay-6.2"):
        summary = simulate(preset, simulation__steps=8000 if preset != "clay-6.2"
                           else 40000).summary
        for p in paths(summary):
            assert path_exists(p), f"{preset}: summary field {p} missing from SUMMARY_FIELDS"
    assert "diverged" in SUMMARY_FIELDS


def test_preset_studies_load_and_list():
    items = studies()
    assert set(items) >= {"initial-conditions-7.4", "noise", "dither-detection",
                          "deformation-false-alarms"}
    for name in items:
        spec = load_spec(name)
        assert spec.runs and spec.metrics and spec.figures, name
    p = _cli("sweep", "--list")
    assert p.returncode == 0 and "initial-conditions-7.4" in p.stdout
    p = _cli("sweep", "--show", "noise")
    assert p.returncode == 0 and load_spec(__import__("tomllib").loads(p.stdout)).runs


def test_figures_from_the_spec_and_automatic(tmp_path):
    spec = _write(tmp_path, EXAMPLE.replace('"simulation.steps" = 20000',
                                            '"simulation.steps" = 5000'))
    p = _cli("sweep", spec, "-o", tmp_path / "r.parquet", "--workers", "1", "--figures",
             tmp_path / "fig", "--json")
    assert p.returncode == 0, p.stderr
    names = sorted(Path(f).name for f in json.loads(p.stdout)["figures"])
    assert names == ["00-heatmap-k.png", "01-box-k.png", "02-heatmap-k_err.png",
                     "03-box-k_err.png"]
    assert all((tmp_path / "fig" / n).stat().st_size > 10_000 for n in names)
    bad = EXAMPLE + '[[figure]]\nkind = "heatmap"\nmetric = "k"\nx = "environment.stiffness"\n'
    with pytest.raises(SweepSpecError, match="needs 'y'"):
        load_spec(_write(tmp_path, bad, "bad.toml"))


# --- resumable, interruptible, distributed -------------------------------------------------

@pytest.fixture(scope="module")
def twelve(tmp_path_factory):
    d = tmp_path_factory.mktemp("twelve")
    spec = d / "twelve.toml"
    spec.write_text(TWELVE)
    out = d / "baseline.parquet"
    p = _cli("sweep", spec, "-o", out, "--workers", "1", "--json")
    assert p.returncode == 0, p.stderr
    df = pd.read_parquet(out)
    assert len(df) == 12 and (df["status"] == "ok").all()
    return spec, df


def _wait_for_parts(parts: Path, proc, timeout=120.0):
    import pyarrow.parquet as pq
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        files = sorted(parts.glob("part-*.parquet")) if parts.is_dir() else []
        if files:
            try:
                return sum(pq.read_metadata(f).num_rows for f in files)
            except OSError:
                pass
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("no results appeared")


def test_sigint_then_resume_runs_each_run_once(twelve, tmp_path):
    spec, baseline = twelve
    out = tmp_path / "r.parquet"
    proc = subprocess.Popen([sys.executable, "-m", "palpate", "sweep", str(spec), "-o",
                             str(out), "--workers", "1", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_parts(out.with_name("r.parquet.parts"), proc)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert not out.exists()
    p = _cli("sweep", spec, "-o", out, "--workers", "1", "--json")
    assert p.returncode == 0, p.stderr
    info = json.loads(p.stdout)
    assert 0 < info["reused"] < 12 and info["reused"] + info["ran"] == 12
    df = pd.read_parquet(out)
    assert df["run_id"].is_unique
    pd.testing.assert_frame_equal(df, baseline)
    assert not out.with_name("r.parquet.parts").exists()
    # a finished sweep run again runs nothing
    info = json.loads(_cli("sweep", spec, "-o", out, "--json").stdout)
    assert info["ran"] == 0 and info["reused"] == 12


def test_killed_client_then_resume(twelve, tmp_path):
    """SIGKILL of the client: its workers exit by themselves, the parts on disk are reused."""
    import psutil
    spec, baseline = twelve
    out = tmp_path / "r.parquet"
    proc = subprocess.Popen([sys.executable, "-m", "palpate", "sweep", str(spec), "-o",
                             str(out), "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_parts(out.with_name("r.parquet.parts"), proc)
        workers = _children(proc.pid)
        proc.kill()
        proc.communicate(timeout=30)
    finally:
        proc.kill()
    gone, alive = psutil.wait_procs(workers, timeout=15)
    assert not alive, f"orphaned workers: {alive}"
    p = _cli("sweep", spec, "-o", out, "--workers", "2", "--json")
    assert p.returncode == 0, p.stderr
    info = json.loads(p.stdout)
    assert info["reused"] > 0 and info["reused"] + info["ran"] == 12
    pd.testing.assert_frame_equal(pd.read_parquet(out), baseline)


def _children(pid):
    import psutil
    return [c for c in psutil.Process(pid).children(recursive=True)
            if "resource_tracker" not in " ".join(c.cmdline())]


def test_local_pool_survives_a_killed_worker(twelve, tmp_path):
    spec, baseline = twelve
    out = tmp_path / "r.parquet"
    proc = subprocess.Popen([sys.executable, "-m", "palpate", "sweep", str(spec), "-o",
                             str(out), "--workers", "2", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        done = _wait_for_parts(out.with_name("r.parquet.parts"), proc)
        assert done < 12
        workers = _children(proc.pid)
        assert len(workers) == 2
        workers[0].kill()
        stdout, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    pd.testing.assert_frame_equal(pd.read_parquet(out), baseline)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster(tmp_path):
    """A real scheduler and two worker processes on 127.0.0.1 (no nanny: a kill is a kill)."""
    dask = Path(sys.executable).with_name("dask")
    cmd = [str(dask)] if dask.exists() else [sys.executable, "-m", "dask"]
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path / "dask.log", "w")
    procs = [subprocess.Popen(cmd + ["scheduler", "--host", "127.0.0.1", "--port", str(port),
                                     "--no-dashboard"], stdout=log, stderr=log)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                cmd + ["worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                       "--host", "127.0.0.1", "--death-timeout", "60"],
                stdout=log, stderr=log))
        from distributed import Client
        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        yield address, procs[1:]
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


def _kill_mid_sweep(address, victim, proc, parts, timeout=120.0):
    """Kill the worker process ``victim`` once the sweep has finished a batch and ``victim``
    holds one of its unfinished batches: asked of the scheduler, not guessed from the clock."""
    from distributed import Client

    def sweep_tasks(dask_scheduler):  # local: pickled by value for the scheduler
        """On the scheduler: the sweep's tasks it holds, those finished, each worker's."""
        mine = [ts for key, ts in dask_scheduler.tasks.items()
                if str(key).startswith("palpate-sweep-")]
        return {"held": len(mine), "finished": sum(ts.state == "memory" for ts in mine),
                "processing": {ws.pid: sum(str(ts.key).startswith("palpate-sweep-")
                                           for ts in ws.processing)
                               for ws in dask_scheduler.workers.values()}}

    with Client(address, timeout=30) as c:
        t0, most, st = time.monotonic(), 0, None
        while time.monotonic() - t0 < timeout:
            st = c.run_on_scheduler(sweep_tasks)
            most = max(most, st["held"])
            some_done = st["finished"] > 0 or st["held"] < most or (
                parts.is_dir() and any(parts.glob("part-*.parquet")))
            if some_done and st["processing"].get(victim.pid, 0) > 0:
                victim.kill()
                return st
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.01)
    raise AssertionError(f"the sweep never had a batch done while the victim held one: {st}")


@pytest.mark.extra("dask")
def test_dask_cluster_gives_the_same_table_and_survives_a_killed_worker(twelve, tmp_path,
                                                                        dask_cluster):
    spec, baseline = twelve
    address, workers = dask_cluster
    out = tmp_path / "dask.parquet"
    p = _cli("sweep", spec, "-o", out, "--scheduler", address, "--json")
    assert p.returncode == 0, p.stderr
    pd.testing.assert_frame_equal(pd.read_parquet(out), baseline)

    out2 = tmp_path / "dask-killed.parquet"
    proc = subprocess.Popen([sys.executable, "-m", "palpate", "sweep", str(spec), "-o",
                             str(out2), "--scheduler", address, "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        st = _kill_mid_sweep(address, workers[0], proc,
                             out2.with_name("dask-killed.parquet.parts"))
        workers[0].wait(timeout=10)
        stdout, err = proc.communicate(timeout=180)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert workers[0].returncode is not None and st["processing"][workers[0].pid] > 0
    table = pd.read_parquet(out2)
    failed = table.loc[table["status"] != "ok", ["run_id", "error"]].to_dict("records")
    assert json.loads(stdout)["failed"] == 0, (failed, err[-2000:])
    pd.testing.assert_frame_equal(table, baseline)


def test_dask_local_cluster_matches_the_local_pool(tmp_path):
    spec = _write(tmp_path, EXAMPLE.replace("seeds = 2", "seeds = 1").replace(
        '"simulation.steps" = 20000', '"simulation.steps" = 5000\n"plant.force_noise" = 0.01'))
    local = sweep(spec, workers=2, progress=False)
    dask = sweep(spec, workers=2, scheduler="local", progress=False)
    pd.testing.assert_frame_equal(local, dask)


def test_a_grown_spec_reuses_the_finished_runs_and_a_relative_base(tmp_path):
    (tmp_path / "soft.toml").write_text('base = "kv-7.4.1"\n[environment]\nstiffness = 300.0\n'
                                        '[simulation]\nsteps = 5000\n')
    small = ('base = "soft.toml"\n[vary]\n"environment.damping" = [10.0, 20.0]\n'
             '[metrics]\nk = "estimate.stiffness"\n'
             'truth = "environment.stiffness"\n')
    spec = _write(tmp_path, small)
    out = tmp_path / "r.parquet"
    stats = {}
    first = sweep(spec, out, workers=1, progress=True, stats=stats)
    assert stats["ran"] == 2 and (first["truth"] == 300.0).all()
    spec.write_text(small.replace("[10.0, 20.0]", "[10.0, 20.0, 40.0]"))
    grown = sweep(spec, out, workers=1, progress=False, stats=stats)
    assert stats["reused"] == 2 and stats["ran"] == 1 and len(grown) == 3
    pd.testing.assert_frame_equal(grown.iloc[:2], first)
    # other metrics over the same parts folder are refused, not mixed
    (tmp_path / "r.parquet.parts").mkdir()
    (tmp_path / "r.parquet.parts" / "manifest.json").write_text('{"metrics": "other"}')
    with pytest.raises(Exception, match="other \\[metrics\\]"):
        sweep(spec, out, workers=1, progress=False)
