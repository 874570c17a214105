"""Self-checks on identify's result (issue 24): a finding is a warning and marks the parameter."""
import numpy as np
import pytest

import palpate
from palpate.identification.checks import self_checks

MAT = dict(time="scope.time", position="scope.signals[0]:1", force="scope.signals[1]:1")


def _summary(**kw):
    s = {"parameters": {"stiffness": 1000.0, "damping": 10.0, "exponent": 1.0},
         "std": {"stiffness": 1.0, "damping": 0.1, "exponent": 0.0},
         "identifiable": {"stiffness": True, "damping": True, "exponent": True},
         "fit": {"rmse": 0.01, "nrmse": 0.02},
         "offline": {"parameters": {"stiffness": 1000.0, "damping": 10.0, "exponent": 1.0},
                     "std": {"stiffness": 1.0, "damping": 0.1, "exponent": 0.0}}}
    for k, v in kw.items():
        s[k] = v
    return s


def test_a_consistent_result_has_no_finding():
    assert self_checks(_summary()) == ([], {})


@pytest.mark.parametrize("online, offline, std, flagged", [
    (1120.0, 1000.0, 100.0, True),    # 12 %: more than 10 % whatever the spread
    (1050.0, 1000.0, 1.0, True),      # 5 %, 35 sigma
    (1050.0, 1000.0, 30.0, False),    # 5 %, 1.2 sigma
    (1005.0, 1000.0, 0.01, False),    # 0.5 %: below 1 % never, however many sigma
])
def test_online_against_offline(online, offline, std, flagged):
    s = _summary()
    s["parameters"]["stiffness"] = online
    s["offline"]["parameters"]["stiffness"] = offline
    s["std"]["stiffness"] = s["offline"]["std"]["stiffness"] = std / np.sqrt(2)
    warnings, suspect = self_checks(s)
    assert (suspect.get("stiffness") == ["offline"]) is flagged
    assert any("differs from the offline fit" in w for w in warnings) is flagged


def test_poor_nrmse_marks_every_parameter():
    warnings, suspect = self_checks(_summary(fit={"rmse": 1.0, "nrmse": 0.55}))
    assert warnings == ["the fit's NRMSE is 0.55 (over 0.2): the model does not describe the "
                        "recording's force"]
    assert set(suspect) == {"stiffness", "damping", "exponent"}


def test_negative_damping_on_the_rigid_wall_recording(data_dir):
    res = palpate.identify(data_dir / "tue-1dof" / "question1a_rigid.mat", model="kv", **MAT)
    s = res.summary
    assert s["parameters"]["damping"] < 0
    assert "negative" in s["suspect"]["damping"]
    assert any(w.startswith("the damping is negative") for w in s["warnings"])


def test_a_model_that_does_not_fit_warns():
    rng = np.random.default_rng(3)
    t = np.arange(4000) * 1e-3
    x = 1e-3 * (1 - np.cos(2 * np.pi * 0.5 * t))
    # a force at 7 Hz that neither the position nor the velocity (0.5 Hz) explains
    f = np.where(x > 0, 0.2 + 200.0 * x * (1.0 + np.sin(2 * np.pi * 7.0 * t))
                 + 0.01 * rng.standard_normal(t.size), 0.0)
    s = palpate.identify((t, x, f), model="kv", env_position=0.0).summary
    assert s["fit"]["nrmse"] > 0.2
    assert "nrmse" in s["suspect"]["stiffness"]
    assert any("NRMSE" in w for w in s["warnings"])
