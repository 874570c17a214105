"""Command line: outputs, JSON summary, one-line errors with exit code 2 and no partial file."""
import json
import subprocess
import sys

import numpy as np
import pytest

from palpate.cli.entry import main
from palpate.recordings.io import read_signals

SIGNALS = ("time x_master x_slave v_master v_slave v_master_pd v_slave_pd f_operator f_contact "
           "f_master_dob f_slave_dob f_master_rfob f_slave_rfob penetration contact x_contact "
           "f_hat f_error k_hat lambda_hat n_hat beta").split()


def test_simulate_parquet_and_json(tmp_path, capsys):
    out = tmp_path / "run.parquet"
    assert main(["simulate", "appendix-a", "--set", "simulation.steps=20000", "-o", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("scenario", "steps", "contact", "estimate", "events"):
        assert key in summary
    assert summary["steps"] == 20000
    assert set(summary["estimate"]) == {"stiffness", "damping", "exponent"}
    signals, meta = read_signals(out)
    assert list(signals)[:len(SIGNALS)] == SIGNALS
    assert len(signals["time"]) == 2000
    assert meta["summary"]["steps"] == 20000


def test_csv_round_trips_exactly(tmp_path):
    from palpate import simulate
    run = simulate("appendix-a", simulation__steps=5000)
    out = tmp_path / "run.csv"
    assert main(["simulate", "appendix-a", "--set", "simulation.steps=5000", "-o", str(out)]) == 0
    signals, _ = read_signals(out)
    for name in SIGNALS:
        np.testing.assert_array_equal(signals[name], run.signals[name])


@pytest.mark.parametrize("args, fragment", [
    (["--set", "plant.nope=1"], "unknown key 'plant.nope'"),
    (["--set", "plant.mass=abc"], "key 'plant.mass' must be a number"),
    (["--set", "simulation.sample_time=0"], "key 'simulation.sample_time' must be > 0"),
    (["--set", "environment.model=maxwell"], "key 'environment.model' must be one of"),
    (["--set", "novalue"], "expected KEY=VALUE"),
])
def test_bad_scenario_exit_2_one_line_no_output(tmp_path, capsys, args, fragment):
    out = tmp_path / "run.parquet"
    assert main(["simulate", "appendix-a", *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_malformed_toml_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[environment]\nmodel = \n")
    out = tmp_path / "run.csv"
    assert main(["simulate", str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and err.count("\n") == 1 and not out.exists()


def test_argparse_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_module_entry_point_and_scenarios():
    res = subprocess.run([sys.executable, "-m", "palpate", "scenarios"], capture_output=True,
                         text=True, check=True)
    lines = res.stdout.strip().splitlines()
    assert any(line.startswith("appendix-a") for line in lines)
    assert all(len(line.split(None, 1)) == 2 for line in lines)


@pytest.mark.parametrize("fast", ["1", "0"])
def test_executable_exit_keeps_output_and_code(tmp_path, fast):
    # the prompt exit (os._exit once the command returned) must flush what was printed and
    # keep the exit code, exactly like the normal interpreter teardown
    import json
    import os
    env = {**os.environ, "PALPATE_FAST_EXIT": fast}
    out = tmp_path / "run.csv"
    ok = subprocess.run([sys.executable, "-m", "palpate", "simulate", "appendix-a", "--set",
                         "simulation.steps=2000", "-o", str(out), "--json"],
                        capture_output=True, text=True, env=env)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["scenario"] == "appendix-a" and out.exists()
    bad = subprocess.run([sys.executable, "-m", "palpate", "simulate", "no-such-preset"],
                         capture_output=True, text=True, env=env)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and bad.stdout == ""


def test_figures_are_written(tmp_path):
    figs = tmp_path / "figs"
    assert main(["simulate", "kv-7.4.1", "--set", "simulation.steps=20000", "--figures",
                 str(figs)]) == 0
    written = sorted(p.name for p in figs.iterdir())
    assert {"estimates.png", "forces.png", "positions.png", "beta.png"} <= set(written)
    assert all((figs / n).stat().st_size > 10_000 for n in written)
