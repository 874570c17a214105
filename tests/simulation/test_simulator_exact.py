"""The simulator reproduces the thesis' Appendix A C program bit for bit (issue 2).

Each configuration is compiled with gcc ``-DNAME=value`` and run; the same configuration is
run through palpate via the scenario keys of design.md section 3, and every logged signal is
compared.  Together the configurations cover every switch of the listing.
"""
import numpy as np
import pytest

from palpate import simulate
from palpate.simulation.reference import compile_reference, run_reference, scenario_overrides

CONFIGS = [
    {},  # the listing as printed: HC, KL_EST=1, N_EST=1, UPDATE=1, PD=1
    {"ENVIRONMENT": 0, "KL_EST": 0, "N_EST": 0, "UPDATE": 0, "PD": 0},
    {"ENVIRONMENT": 1, "KL_EST": 2, "N_EST": 2, "UPDATE": 1, "PD": 1, "COUNT": 7, "STEP": 30001},
    {"ENVIRONMENT": 0, "KL_EST": 1, "N_EST": 2, "UPDATE": 0, "PD": 1, "COUNT": 3, "STEP": 40003,
     "Ke": 5000, "De": 50},
    {"ENVIRONMENT": 1, "KL_EST": 0, "N_EST": 1, "UPDATE": 1, "PD": 0, "COUNT": 13, "STEP": 60001,
     "NEXP": 1.5, "K": 20000, "Lambda": 3000, "X_ENV": 0.015},
    {"ENVIRONMENT": 1, "KL_EST": 1, "N_EST": 0, "UPDATE": 0, "PD": 1, "COUNT": 1, "STEP": 25001,
     "Kp": 3000, "Kv": 150, "Ka": 0.5, "Gobs": 800, "Greac": 1500, "Gpd": 3000,
     "F_CMD": 8, "FSIN": 2, "fd": 120, "BETA": 0.995, "alpha1": 0.04, "alpha2": 300,
     "alpha3": 1.5, "KINIT": 2e3, "LINIT": 50, "NINIT": 1.3, "GAMMA": 50},
    {"ENVIRONMENT": 0, "KL_EST": 2, "N_EST": 1, "UPDATE": 1, "PD": 0, "COUNT": 11, "STEP": 20001,
     "T": 0.0002, "Mn": 0.7, "FMDIS": 1.5, "FSDIS": -0.5, "Kf": 2},
]


def _ids(cfg):
    return ",".join(f"{k}={v}" for k, v in cfg.items()) or "listing"


@pytest.mark.parametrize("defines", CONFIGS, ids=[_ids(c) for c in CONFIGS])
def test_bit_exact_against_appendix_a(defines, reference_source, tmp_path):
    exe = compile_reference(defines, tmp_path, reference_source)
    ref = run_reference(exe, tmp_path)
    run = simulate("appendix-a", progress=False,
                   **{k.replace(".", "__", 1): v for k, v in scenario_overrides(defines).items()})
    assert set(ref) <= set(run.signals)
    n_rows = len(ref["time"])
    assert n_rows == len(run.signals["time"]) == (int(defines.get("STEP", 100000)) - 1) // int(
        defines.get("COUNT", 10)) + 1
    for name, expected in ref.items():
        got = run.signals[name]
        # 1e-12 relative is the allowed budget; the port is designed to be exact (0 difference)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0, err_msg=name)
    exact = sum(np.array_equal(run.signals[n], ref[n]) for n in ref)
    assert exact == len(ref), "every signal should be bit-identical"


def test_configurations_cover_every_switch():
    seen = {k: set() for k in ("ENVIRONMENT", "KL_EST", "N_EST", "UPDATE", "PD")}
    defaults = {"ENVIRONMENT": 1, "KL_EST": 1, "N_EST": 1, "UPDATE": 1, "PD": 1}
    for cfg in CONFIGS:
        for k in seen:
            seen[k].add(int(cfg.get(k, defaults[k])))
    assert seen == {"ENVIRONMENT": {0, 1}, "KL_EST": {0, 1, 2}, "N_EST": {0, 1, 2},
                    "UPDATE": {0, 1}, "PD": {0, 1}}
    assert any(int(c.get("COUNT", 10)) != 10 for c in CONFIGS)
    assert any(int(c.get("STEP", 100000)) % 2 == 1 for c in CONFIGS)
