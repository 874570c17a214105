"""palpate reproduce: the master alone against a stored environment (core.virtual)."""
import json
import subprocess
import sys

import numpy as np
import pytest

from palpate import simulate
from palpate.database import Entry, open_database
from palpate.identification import identify
from palpate.io import read_signals, write_signals
from palpate.reproduction import reproduce


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "palpate", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("preset,model", [("kv-7.4.1", "kv"), ("hc-7.4.2", "hc")])
def test_reproduction_fidelity_against_the_source_run(tmp_path, preset, model):
    run = simulate(preset)
    path = tmp_path / f"{preset}.parquet"
    write_signals(path, run.signals, metadata={"scenario": run.scenario.to_dict(),
                                               "summary": run.summary})
    # identify the environment from the run's own logged signals, and store it
    db = tmp_path / "h.db"
    r = _cli("identify", path, "--time", "time", "--position", "x_slave", "--force",
             "f_contact", "--velocity", "v_slave_pd", "--model", model, "--env-position",
             run.scenario.environment.position, "--store", db, "--name", preset, "--tag",
             "fidelity", "--json")
    assert r.returncode == 0, r.stderr
    with open_database(db) as d:
        entry = d.get(json.loads(r.stdout)["stored"]["id"])
        assert entry.source["kind"] == "simulation"
        assert entry.source["scenario"]["operator"]["profile"] == "appendix-a"
        # the source run's own signals are kept, by hash
        np.testing.assert_array_equal(d.source_signals(entry)["x_master"],
                                      run.signals["x_master"])
    figs = tmp_path / "figs"
    out = tmp_path / "rep.parquet"
    r = _cli("reproduce", db, preset, "--json", "--figures", figs, "-o", out)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["entry"]["id"] == entry.id and s["operator"] == "appendix-a"
    fid = s["fidelity"]
    assert fid["force_nrmse"] <= 0.05, fid
    assert fid["penetration_error"] <= 0.05, fid
    assert (figs / "reproduction.png").stat().st_size > 10_000
    sig, meta = read_signals(out)
    assert {"time", "x_master", "f_master_rfob", "f_virtual", "penetration"} <= set(sig)
    assert meta["summary"]["fidelity"] == fid
    # the rendered force is the stored model's (3.5 / 3.8) at the master's penetration
    model = entry.environment_model()
    c = sig["penetration"] > 0
    np.testing.assert_allclose(sig["f_virtual"][c], model.force(sig["penetration"][c],
                                                                sig["v_master_pd"][c]),
                               rtol=1e-12, atol=1e-12)
    assert (sig["f_virtual"][~c] == 0).all()


def _kv_entry(stiffness, damping, position, identifiable=True):
    return Entry(name="wall", model="kelvin-voigt", method="test",
                 parameters={"stiffness": stiffness, "damping": damping, "exponent": 1.0},
                 std={"stiffness": 1.0, "damping": 1e9 if not identifiable else 0.1,
                      "exponent": 0.0}, covariance=np.zeros((3, 3)),
                 penetration_range=(0.0, 0.01), velocity_range=(0.0, 0.0),
                 contact={"time": None, "position": position},
                 identifiable={"stiffness": True, "damping": identifiable, "exponent": True},
                 id=1)


def test_static_push_on_a_virtual_spring_settles_at_f_over_k():
    """Constant operator force F on a rendered KV wall: δ → F/K (closed form)."""
    rep = reproduce(_kv_entry(2000.0, 150.0, 0.005), operator="constant",
                    overrides={"operator.force": 4.0, "simulation.steps": 60000})
    s = rep.signals
    tail = s["time"] > 5.0
    assert np.mean(s["penetration"][tail]) == pytest.approx(4.0 / 2000.0, rel=1e-3)
    assert np.mean(s["f_master_rfob"][tail]) == pytest.approx(4.0, rel=1e-3)
    assert rep.summary["fidelity"] is None and rep.summary["operator"] == "constant"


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
    d = sig["penetration"][tail]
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


def test_divergence_is_reported_at_the_first_non_finite_row():
    from palpate.reproduction import _divergence
    sig = {"time": np.arange(10) * 1e-3, "x_master": np.zeros(10), "f_virtual": np.zeros(10)}
    assert _divergence(sig, 10) is None
    sig["f_virtual"][7] = np.inf
    sig["x_master"][5] = np.nan
    assert _divergence(sig, 10) == {"time": 0.005, "step": 50, "signal": "x_master", "row": 5}
