"""No-arg estimators are right for a recording of unknown material (design.md §6, issue 9):
clean synthetic recordings at 1 kHz and 10 kHz, true velocity, about 5000 contact samples."""
import numpy as np
import pytest

from palpate.estimation.recursive import HuntCrossleyGaussNewton, HuntCrossleyLog, KelvinVoigtRLS

K, D = 2500.0, 35.0                 # N/m, N s/m
KH, LAM, NH = 2.0e4, 600.0, 1.4     # N/m^n, N s/m^(n+1), -


def presses(fs, n=5000, presses=6.5):
    """n samples of repeated presses, 0.01-2 mm deep, at the rate fs (Hz)."""
    t = np.arange(n) / fs
    w = 2 * np.pi * presses * fs / n
    return 1e-5 + 1e-3 * (1 - np.cos(w * t)), 1e-3 * w * np.sin(w * t)


@pytest.mark.parametrize("fs", [1000.0, 10000.0])
def test_kelvin_voigt_no_arg_within_1_percent(fs):
    d, v = presses(fs)
    e = KelvinVoigtRLS()
    e.update_many(d, v, K * d + D * v)
    assert e.parameters["stiffness"] == pytest.approx(K, rel=1e-2)
    assert e.parameters["damping"] == pytest.approx(D, rel=1e-2)


@pytest.mark.parametrize("cls", [HuntCrossleyLog, HuntCrossleyGaussNewton])
@pytest.mark.parametrize("fs", [1000.0, 10000.0])
def test_hunt_crossley_no_arg(fs, cls):
    d, v = presses(fs)
    e = cls()
    e.update_many(d, v, (KH + LAM * v) * d ** NH)
    p = e.parameters
    assert p["stiffness"] == pytest.approx(KH, rel=1e-2)
    assert p["exponent"] == pytest.approx(NH, rel=1e-2)
    assert p["damping"] == pytest.approx(LAM, rel=5e-2)


@pytest.mark.parametrize("method", ["kelvin-voigt", "log", "gauss-newton"])
def test_presets_keep_the_listing_tuning(method):
    """The scenario path passes the listing's values explicitly, whatever the class defaults."""
    from palpate.scenario.options import estimator_from_scenario
    from palpate.scenario.schema import load_scenario
    e = estimator_from_scenario(load_scenario("appendix-a", {"estimator.method": method}))
    assert e.options["initial_covariance"] == 100.0
    assert e.options["forgetting"] == "error-dependent"
    assert e.options["forgetting_factor"] == 0.99
