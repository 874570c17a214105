"""``palpate thesis --json``: the reproduction table against the thesis' numbers."""
import json
import subprocess
import sys

import pytest


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("thesis")
    res = subprocess.run([sys.executable, "-m", "palpate", "thesis", "-o", str(out), "--json"],
                         capture_output=True, text=True, check=True)
    data = json.loads(res.stdout)
    return {it["id"]: it for it in data["items"]}, out


def test_every_simulated_item_is_present(table):
    items, _ = table
    assert {"fig-5.2", "table-5.2", "table-6.1", "fig-7.4", "fig-7.5", "fig-7.6", "fig-7.9",
            "fig-7.10", "fig-7.11", "fig-7.12", "fig-7.15", "fig-7.16", "fig-7.19",
            "fig-7.25", "fig-7.27", "fig-7.28", "rupture-1.3.2", "fig-3.4", "fig-3.5",
            "fig-4.1", "sec-7.4"} <= set(items)
    for it in items.values():
        assert set(it) >= {"id", "thesis", "palpate", "match", "explanation", "figures"}
        assert it["thesis"] and it["palpate"]
        assert any(f.endswith(".png") for f in it["figures"])
        assert any(f.endswith(".svg") for f in it["figures"])


def test_table_5_2_reduction(table):
    it = table[0]["table-5.2"]
    assert it["thesis"]["reduction"] == 0.973
    assert it["palpate"]["reduction"] >= 0.95 and it["match"]


def test_bilateral_force_and_position_errors(table):
    items = table[0]
    f = items["fig-7.4"]
    assert f["match"] and f["palpate"]["force_error_max_constant_N"] < 0.01   # "reaches zero"
    assert 0 < f["palpate"]["force_error_rms_sine_over_F"] < 0.05            # "a small error"
    d = items["fig-7.5"]                                   # (7.1), (7.2): 12 N and 10 N
    assert d["match"] and abs(d["palpate"]["master_dob"] - 12.0) < 0.01
    assert abs(d["palpate"]["master_rfob"] - 10.0) < 0.01
    assert abs(d["palpate"]["master_disturbance"] - 2.0) < 1e-3
    assert abs(d["palpate"]["slave_disturbance"] - 1.0) < 1e-3
    p = items["fig-7.6"]
    assert p["match"] and p["palpate"]["tracking_error_max_um"] < 100


def test_x_env_zero_with_the_hold(table):
    it = table[0]["sec-7.4"]
    assert it["match"]
    assert abs(it["palpate"]["held"]["slave_disturbance"] - 1.0) < 1e-3
    assert it["palpate"]["listing_without_hold"]["slave_disturbance"] < 0   # the drift


def test_minimum_penetration_kept(table):
    it = table[0]["fig-7.27"]
    assert it["match"] and it["palpate"]["lowest_penetration_um"] >= 100


def test_log_method_from_any_start(table):
    it = table[0]["fig-7.25"]
    assert it["match"] and len(it["palpate"]["starts"]) == 3
    for k, lam, n in zip(it["palpate"]["stiffness"], it["palpate"]["damping"],
                         it["palpate"]["exponent"]):
        assert abs(k - 1e4) < 500 and abs(lam - 1e3) < 100 and abs(n - 1.2) < 0.024
    # the same values from every start: insensitive to the initial condition
    assert max(it["palpate"]["stiffness"]) - min(it["palpate"]["stiffness"]) < 100


def test_fig_7_15_configuration(table):
    it = table[0]["fig-7.15"]
    assert it["match"]
    for k, lam in zip(it["palpate"]["stiffness"], it["palpate"]["damping"]):
        assert abs(k - 1e4) < 200 and abs(lam - 1e3) < 20
    # the listing's own estimator biases lambda negative: shown side by side
    assert all(lam < 0 for lam in it["palpate"]["listing_in_kernel_damping"])
    assert all(abs(lam - 1e3) < 10 for lam in
               it["palpate"]["in_kernel_true_force_P0_1e8_damping"])
    assert "observer" in it["explanation"]


def test_kelvin_voigt_items(table):
    items = table[0]
    assert items["fig-7.10"]["match"] and items["fig-7.12"]["match"]


def test_explanations_where_different(table):
    for it in table[0].values():
        if not it["match"]:
            assert len(it["explanation"].strip()) > 40, it["id"]
    assert "built in" in table[0]["table-6.1"]["explanation"]


def test_html_written(table):
    _, out = table
    text = (out / "thesis.html").read_text()
    assert "fig-7.15" in text and "data:image/png;base64," in text


def test_only_and_bad_id(tmp_path):
    res = subprocess.run([sys.executable, "-m", "palpate", "thesis", "--only", "7.6", "-o",
                          str(tmp_path), "--json"], capture_output=True, text=True, check=True)
    ids = [it["id"] for it in json.loads(res.stdout)["items"]]
    assert ids == ["fig-7.6"]
    res = subprocess.run([sys.executable, "-m", "palpate", "thesis", "--only", "fig-9.9",
                          "-o", str(tmp_path)], capture_output=True, text=True)
    assert res.returncode == 2 and "fig-9.9" in res.stderr


def test_model_items_against_closed_forms(table):
    items = table[0]
    kv = items["fig-3.4"]["palpate"]["restitution"]
    assert kv[0] == pytest.approx(items["fig-3.4"]["thesis"]["restitution_3_7"], abs=1e-6)
    assert kv[0] == pytest.approx(kv[1], abs=1e-6)          # independent of the speed (3.7)
    hc = items["fig-3.5"]
    assert hc["match"] and hc["palpate"]["restitution"][0] > hc["palpate"]["restitution"][1]
    assert items["fig-4.1"]["palpate"]["beta_at_alpha3"] == pytest.approx(0.975, abs=1e-9)
