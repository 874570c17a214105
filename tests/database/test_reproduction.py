"""palpate reproduce: the master alone against a stored environment (core.virtual)."""
import json
import subprocess
import sys

import numpy as np
import pytest

from palpate import simulate
from palpate.database import Entry, open_database
from palpate.identification.pipeline import identify
from palpate.recordings.io import read_signals
from palpate.database.reproduction import REPRODUCTION_COLUMNS, reproduce


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "palpate", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


# the two presets of the issue, and a held-out material (stiffer, another exponent)
FIDELITY_CASES = [("kv-7.4.1", "kv", ()), ("hc-7.4.2", "hc", ()),
                  ("hc-7.4.2", "hc", ("environment.stiffness=5e4", "environment.damping=3e3",
                                      "environment.exponent=1.5"))]


@pytest.mark.parametrize("preset,model,overrides", FIDELITY_CASES,
                         ids=["kv-7.4.1", "hc-7.4.2", "hc-k5e4-n1.5"])
def test_reproduction_fidelity_against_the_source_run(tmp_path, preset, model, overrides):
    # the teleoperation run, written as 'palpate simulate -o' streams it
    path = tmp_path / f"{preset}.parquet"
    sets = [a for kv in overrides for a in ("--set", kv)]
    r = _cli("simulate", preset, *sets, "-o", path, "--json")
    assert r.returncode == 0, r.stderr
    src, meta = read_signals(path)
    x_env = meta["scenario"]["environment"]["position"]
    # identify the environment from the run's own logged signals, and store it
    db = tmp_path / "h.db"
    r = _cli("identify", path, "--time", "time", "--position", "x_slave", "--force",
             "f_contact", "--velocity", "v_slave_pd", "--model", model, "--env-position",
             x_env, "--store", db, "--name", preset, "--tag", "fidelity", "--json")
    assert r.returncode == 0, r.stderr
    with open_database(db) as d:
        entry = d.get(json.loads(r.stdout)["stored"]["id"])
        assert entry.source["kind"] == "simulation"
        assert entry.source["scenario"]["operator"]["profile"] == "appendix-a"
        # the source run's own signals are kept, by hash
        np.testing.assert_array_equal(d.source_signals(entry)["x_master"], src["x_master"])
    figs = tmp_path / "figs"
    out = tmp_path / "rep.parquet"
    r = _cli("reproduce", db, preset, "--json", "--figures", figs, "-o", out)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["entry"]["id"] == entry.id and s["operator"] == "appendix-a"
    assert s["rendering"] == "bilateral"
    fid = s["fidelity"]
    assert fid["force_nrmse"] <= 0.05, fid
    assert fid["penetration_error"] <= 0.05, fid           # sample by sample
    assert fid["peak_penetration_error"] <= 0.05, fid
    assert fid["samples"] == int((src["penetration"] > 0).sum())
    assert (figs / "reproduction.png").stat().st_size > 10_000
    sig, meta = read_signals(out)
    assert set(REPRODUCTION_COLUMNS) <= set(sig)
    assert meta["summary"]["fidelity"] == fid
    # the per-sample criterion, recomputed here from its definition (docs/database.md)
    c = src["penetration"] > 0
    xc = entry.contact["position"]
    assert xc == x_env
    d_src = np.maximum(src["x_master"] - xc, 0.0)[c]
    d_rep = np.maximum(sig["x_master"] - xc, 0.0)[c]
    assert np.sqrt(np.mean((d_rep - d_src) ** 2)) / np.ptp(d_src) == pytest.approx(
        fid["penetration_error"], rel=1e-12)
    f_src, f_rep = src["f_master_rfob"][c], sig["f_master_rfob"][c]
    assert np.sqrt(np.mean((f_rep - f_src) ** 2)) / np.ptp(f_src) == pytest.approx(
        fid["force_nrmse"], rel=1e-12)
    # the rendered force is the stored model's (3.5 / 3.8) at the virtual slave's
    # penetration and velocity, and the master's own penetration is logged beside it
    model = entry.environment_model()
    v = sig["contact"] > 0
    np.testing.assert_allclose(sig["f_virtual"][v], model.force(sig["virtual_penetration"][v],
                                                                sig["v_virtual"][v],
                                                                clip=False),
                               rtol=1e-9, atol=1e-12)
    assert (sig["f_virtual"][~v] == 0).all()
    np.testing.assert_array_equal(sig["penetration"], np.maximum(sig["x_master"] - xc, 0.0))
    # the direct rendering (the master alone, the model at its own penetration)
    r = _cli("reproduce", db, preset, "--json", "--rendering", "direct", "-o", out)
    assert r.returncode == 0, r.stderr
    direct = json.loads(r.stdout)
    assert direct["rendering"] == "direct" and direct["fidelity"]["force_nrmse"] <= 0.05
    sig, _ = read_signals(out)
    c = sig["virtual_penetration"] > 0
    np.testing.assert_allclose(sig["f_virtual"][c], model.force(sig["virtual_penetration"][c],
                                                                sig["v_master_pd"][c]),
                               rtol=1e-12, atol=1e-12)
    assert (sig["f_virtual"][~c] == 0).all()
    np.testing.assert_array_equal(sig["f_feedback"], sig["f_virtual"])
    np.testing.assert_array_equal(sig["x_virtual"], sig["x_master"])


def test_simulate_store_then_reproduce_is_faithful_sample_by_sample(tmp_path):
    """The other route to an entry: 'palpate simulate --store' fits the slave's RFOB (with
    the observer's timing and inertia residual modelled), and its HC damping is good enough
    for the per-sample criterion."""
    db = tmp_path / "h.db"
    r = _cli("simulate", "hc-7.4.2", "--store", db, "--json")
    assert r.returncode == 0, r.stderr
    r = _cli("reproduce", db, "1", "--json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["entry"]["parameters"]["damping"] == pytest.approx(1e3, rel=0.01)
    fid = s["fidelity"]
    assert fid["force_nrmse"] <= 0.05 and fid["penetration_error"] <= 0.05, fid


def test_bilateral_rendering_of_the_true_environment_is_the_source_run_bit_for_bit():
    """The virtual slave is the closed loop's: rendered with the source's own environment,
    the reproduction is the source run (the closed-loop kernel, itself bit-exact to the
    listing), so a fidelity below 100 % is only what the stored model misses."""
    run = simulate("hc-7.4.2", simulation__steps=20000)
    e = Entry(name="true", model="hunt-crossley", method="test",
              parameters={"stiffness": 1e4, "damping": 1e3, "exponent": 1.2},
              std={"stiffness": 0.0, "damping": 0.0, "exponent": 0.0},
              covariance=np.zeros((3, 3)), penetration_range=(0.0, 0.01),
              velocity_range=(0.0, 0.0), contact={"time": None, "position": 0.02},
              identifiable={}, id=1,
              source={"kind": "simulation", "scenario": run.scenario.to_dict()})
    rep = reproduce(e, run.signals)
    for name in ("x_master", "v_master_pd", "f_operator", "f_master_rfob"):
        np.testing.assert_array_equal(rep.signals[name], run.signals[name])
    np.testing.assert_array_equal(rep.signals["x_virtual"], run.signals["x_slave"])
    np.testing.assert_array_equal(rep.signals["f_virtual"], run.signals["f_contact"])
    np.testing.assert_array_equal(rep.signals["f_feedback"], run.signals["f_slave_rfob"])
    fid = rep.summary["fidelity"]
    assert fid["force_nrmse"] == 0.0 and fid["penetration_error"] == 0.0
    assert fid["contact_onset"]["source"] == fid["contact_onset"]["reproduction"]
    assert rep.summary["contact"]["time"] == run.summary["contact"]["time"]


def _kv_entry(stiffness, damping, position, identifiable=True):
    return Entry(name="wall", model="kelvin-voigt", method="test",
                 parameters={"stiffness": stiffness, "damping": damping, "exponent": 1.0},
                 std={"stiffness": 1.0, "damping": 1e9 if not identifiable else 0.1,
                      "exponent": 0.0}, covariance=np.zeros((3, 3)),
                 penetration_range=(0.0, 0.01), velocity_range=(0.0, 0.0),
                 contact={"time": None, "position": position},
                 identifiable={"stiffness": True, "damping": identifiable, "exponent": True},
                 id=1)


@pytest.mark.parametrize("rendering", ["bilateral", "direct"])
def test_static_push_on_a_virtual_spring_settles_at_f_over_k(rendering):
    """Constant operator force F on a rendered KV wall: δ → F/K (closed form)."""
    rep = reproduce(_kv_entry(2000.0, 150.0, 0.005), operator="constant",
                    overrides={"operator.force": 4.0, "simulation.steps": 60000},
                    rendering=rendering)
    s = rep.signals
    tail = s["time"] > 5.0
    assert np.mean(s["penetration"][tail]) == pytest.approx(4.0 / 2000.0, rel=1e-3)
    assert np.mean(s["f_master_rfob"][tail]) == pytest.approx(4.0, rel=1e-3)
    assert np.mean(s["virtual_penetration"][tail]) == pytest.approx(4.0 / 2000.0, rel=1e-3)
    assert rep.summary["fidelity"] is None and rep.summary["operator"] == "constant"
    assert rep.summary["rendering"] == rendering


def test_not_identifiable_damping_is_reproduced_as_identified_and_said():
    rep = reproduce(_kv_entry(2000.0, 0.0, 0.005, identifiable=False), operator="constant",
                    overrides={"operator.force": 4.0, "simulation.steps": 30000})
    assert any("damping was not identifiable" in w for w in rep.summary["warnings"])
    assert rep.summary["rendered"]["parameters"]["damping"] == 0.0
    assert np.isfinite(rep.signals["x_master"]).all()


def test_ecoflex_elastic_entry_reproduced_with_its_warning(tmp_path, data_dir):
    db = tmp_path / "eco.db"
    ident = identify(data_dir / "ecoflex" / "EF30_0T_A1.csv", time="Time (s)",
                     position="Compression (mm)", force="Load (N)", range=(0.0, 0.01))
    with open_database(db) as d:
        e = d.store(ident)
        assert e.identifiable["damping"] is False and e.parameters["damping"] == 0.0
    out = tmp_path / "rep.parquet"
    r = _cli("reproduce", db, e.id, "--operator", "ramp", "--set", "operator.force=5",
             "--set", "operator.hand_damping=20", "--set", "simulation.steps=60000", "--json",
             "-o", out)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["fidelity"] is None and s["operator"] == "ramp"
    assert any("damping was not identifiable" in w for w in s["warnings"])
    assert any("recording" in w for w in s["warnings"])  # rendered at environment.position
    sig, _ = read_signals(out)
    p = e.parameters
    tail = sig["time"] > 5.0
    d = sig["virtual_penetration"][tail]
    # settled on the rendered power law (3.8 with λ = 0): F = k δⁿ, felt by the operator
    np.testing.assert_allclose(sig["f_virtual"][tail], p["stiffness"] * d ** p["exponent"],
                               rtol=1e-12)
    np.testing.assert_allclose(sig["f_master_rfob"][tail], sig["f_virtual"][tail], rtol=1e-6)
    assert np.ptp(d) < 1e-9 and 0.5e-3 < d.mean() < 2e-3


def test_bad_operator_profile_exits_2(tmp_path):
    with open_database(tmp_path / "h.db") as d:
        d.store(simulate("kv-7.4.1", simulation__steps=20000))
    r = _cli("reproduce", tmp_path / "h.db", "1", "--operator", "tickle")
    assert r.returncode == 2 and "--operator 'tickle'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = _cli("reproduce", tmp_path / "h.db", "1", "--rendering", "haptic")
    assert r.returncode == 2 and "--rendering 'haptic'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_divergence_is_reported_at_the_first_non_finite_row():
    from palpate.database.reproduction import first_divergence
    sig = {"time": np.arange(10) * 1e-3, "x_master": np.zeros(10), "f_virtual": np.zeros(10)}
    assert first_divergence(sig, 10) is None
    sig["f_virtual"][7] = np.inf
    sig["x_master"][5] = np.nan
    assert first_divergence(sig, 10) == {"time": 0.005, "step": 50, "signal": "x_master", "row": 5}
