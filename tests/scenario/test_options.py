"""Strict options: every scenario key reaches the object it configures, for every method, and
a key the chosen method does not take is an error naming it."""
import numpy as np
import pytest

from palpate import load_scenario, simulate
from palpate.core import codes
from palpate.core.simulation import layout as L
from palpate.errors import ScenarioError
from palpate.estimation.recursive import ESTIMATORS
from palpate.simulation.online import OnlinePipeline
from palpate.scenario.options import (IN_KERNEL_ESTIMATOR_KEYS, LOOP_ALIASES,
    estimator_from_scenario, estimator_methods)
from palpate.scenario.schema import SCHEMA
from palpate.simulation.closed_loop import initial_state, kernel_parameters

#: A valid value other than the default for every estimator.* key an estimator takes.
OTHER = {
    "forgetting": "constant", "forgetting_factor": 0.97, "alpha1": 0.04, "alpha2": 400.0,
    "alpha3": 1.5, "initial_stiffness": 2e3, "initial_damping": 50.0, "initial_exponent": 1.3,
    "initial_covariance": 50.0, "exponent_initial_covariance": 0.5,
    "stage1": "appendix-basic", "stage2": "fixed", "min_penetration": 2e-4, "min_force": 0.2,
    "process_noise": 1e-8, "measurement_noise": 1e-3, "window": 500.0,
    "anti_windup": "directional",
}
#: estimator.* keys read by the loop, not by an estimator object.
LOOP = {"method", "penetration_reference", "observer_matched", "observer_delay",
        "inertia_compensation", "force_signal"}
LIBRARY = [m for m in estimator_methods() if m != "double-stage"]


def test_every_estimator_key_is_an_option_or_a_loop_key():
    keys = set(SCHEMA["estimator"])
    options = set().union(*(cls._defaults for cls in ESTIMATORS.values()))
    assert keys - LOOP == set(OTHER) and set(OTHER) <= options
    assert IN_KERNEL_ESTIMATOR_KEYS - LOOP <= set(OTHER)
    for key, value in OTHER.items():
        assert SCHEMA["estimator"][key].default != value, key


@pytest.mark.parametrize("method", LIBRARY)
def test_estimator_keys_reach_the_library_estimator(method):
    cls = ESTIMATORS[LOOP_ALIASES.get(method, method)]
    for key, value in OTHER.items():
        overrides = {"estimator.method": method, f"estimator.{key}": value}
        if key in cls._defaults:
            est = estimator_from_scenario(load_scenario("hc-7.4.2", overrides))
            assert type(est) is cls
            assert est.options[key] == value, key
        else:  # refused when the scenario loads (validated up front), naming the key
            with pytest.raises(ScenarioError, match=rf"'estimator\.{key}' is not an option of "
                                                    rf"estimator\.method '{method}'"):
                load_scenario("hc-7.4.2", overrides)


@pytest.mark.parametrize("method", LIBRARY)
def test_loop_keys_reach_the_pipeline(method):
    sc = load_scenario("hc-7.4.2", {"estimator.method": method})
    est = estimator_from_scenario(sc)
    assert est.options["sample_time"] == sc.simulation.sample_time
    assert est.options["observer_cutoff"] == sc.controller.dob_cutoff  # observer-matched
    sc = sc.with_overrides(**{"estimator.observer_matched": False,
                              "simulation.sample_time": 2e-4})
    est = estimator_from_scenario(sc)
    assert est.options["observer_cutoff"] is None and est.options["sample_time"] == 2e-4
    sc = load_scenario("hc-7.4.2", {"estimator.method": method, "estimator.observer_delay": 2.5,
                                    "estimator.inertia_compensation": False,
                                    "estimator.penetration_reference": "detected"})
    online = OnlinePipeline(sc, kernel_parameters(sc))
    assert online.delay == 2.5 and online._inertia is None and online.detected_reference
    assert kernel_parameters(sc)[L.P_PENETRATION_REFERENCE] == codes.REF_DETECTED


def test_the_issue_example_double_stage_rls_keeps_its_stages():
    sc = load_scenario("hc-7.4.2", {"estimator.method": "double-stage-rls",
                                    "estimator.stage1": "appendix-basic",
                                    "estimator.stage2": "fixed",
                                    "estimator.exponent_initial_covariance": 0.5})
    est = estimator_from_scenario(sc)
    assert (est.options["stage1"], est.options["stage2"]) == ("appendix-basic", "fixed")
    assert est.P[2, 2] == 0.5


#: Where each key the in-loop estimator takes lands: (array, slot, expected value).
IN_KERNEL = {
    "forgetting": ("p", L.P_FORGETTING_LAW, codes.FF_CONSTANT),
    "forgetting_factor": ("s", L.S_BETA, 0.97), "alpha1": ("p", L.P_ALPHA1, 0.04),
    "alpha2": ("p", L.P_ALPHA2, 400.0), "alpha3": ("p", L.P_ALPHA3, 1.5),
    "initial_stiffness": ("s", L.S_EK, 2e3), "initial_damping": ("s", L.S_ELAMBDA, 50.0),
    "initial_exponent": ("s", L.S_EN, 1.3), "initial_covariance": ("s", L.S_R22, 50.0),
    "exponent_initial_covariance": ("s", L.S_R, 0.5),
    "stage1": ("p", L.P_STAGE1, codes.STAGE_BASIC), "stage2": ("p", L.P_STAGE2, codes.STAGE_FIXED),
    "force_signal": ("p", L.P_FORCE_SIGNAL, codes.code(codes.FORCE_SIGNALS, "true")),
}


def test_estimator_keys_reach_the_in_loop_estimator():
    assert set(IN_KERNEL) == IN_KERNEL_ESTIMATOR_KEYS
    for key, value in {**OTHER, "force_signal": "true"}.items():
        if key in IN_KERNEL:
            sc = load_scenario("hc-7.4.2", {f"estimator.{key}": value})
            assert estimator_from_scenario(sc) is None
            where, slot, expected = IN_KERNEL[key]
            arr = kernel_parameters(sc) if where == "p" else initial_state(sc)
            assert arr[slot] == expected, key
        else:  # refused when the scenario loads, naming the key
            with pytest.raises(ScenarioError, match=rf"'estimator\.{key}' is not an option of "
                                                    r"the listing's in-loop estimator"):
                load_scenario("hc-7.4.2", {f"estimator.{key}": value})
    # library-only loop keys, given at another value than their default, are refused too (a
    # key given at its default is accepted, so that a full dump of a scenario loads back)
    for key, value in (("observer_matched", False), ("observer_delay", 2.5),
                       ("inertia_compensation", False)):
        assert SCHEMA["estimator"][key].default != value
        with pytest.raises(ScenarioError, match=rf"'estimator\.{key}'"):
            load_scenario("hc-7.4.2", {f"estimator.{key}": value})


def test_exponential_forgetting_is_refused_in_the_loop_but_runs_in_the_library():
    with pytest.raises(ScenarioError, match="'exponential' is not available"):
        simulate("hc-7.4.2", estimator__forgetting="exponential", simulation__steps=10)
    sc = load_scenario("hc-7.4.2", {"estimator.method": "double-stage-rls",
                                    "estimator.forgetting": "exponential"})
    assert estimator_from_scenario(sc).options["forgetting"] == "exponential"


def test_estimator_values_are_checked_by_the_estimator():
    with pytest.raises(ScenarioError, match="estimator.method 'sliding-window'.*window"):
        simulate("hc-7.4.2", estimator__method="sliding-window", estimator__window=2.0)


#: contact.* keys of the dither method -> the detector's attribute.
DITHER = {"analysis_rate": ("analysis_rate", 100.0), "dither_frequency": ("dither_frequency", 12.0),
          "dither_amplitude": ("dither_amplitude", 0.2), "window": ("window", 10),
          "dither_start": ("start_time", 0.6), "contact_fraction": ("contact_fraction", 0.25),
          "contact_windows": ("contact_windows", 3), "release_fraction": ("release_fraction", 0.7),
          "release_windows": ("release_windows", 3), "amplification": ("amplification", 2.0),
          "phase_threshold": ("phase_threshold", 0.5)}
THRESHOLD = {"force_threshold": (L.P_FORCE_THRESHOLD, 0.3), "arm_time": (L.P_ARM_TIME, 0.4)}


def test_contact_keys_reach_the_detector_or_the_kernel():
    assert set(SCHEMA["contact"]) == {"method"} | set(DITHER) | set(THRESHOLD)
    for key, (attr, value) in DITHER.items():
        sc = load_scenario("dither-5.2.2", {f"contact.{key}": value})
        det = OnlinePipeline(sc, kernel_parameters(sc)).contact
        assert getattr(det, attr) == value, key
        with pytest.raises(ScenarioError, match=rf"'contact\.{key}' is not an option of "
                                                r"contact\.method 'threshold'"):
            OnlinePipeline(*_with_p(load_scenario("hc-7.4.2", {f"contact.{key}": value})))
    for key, (slot, value) in THRESHOLD.items():
        sc = load_scenario("hc-7.4.2", {f"contact.{key}": value})
        assert kernel_parameters(sc)[slot] == value
        assert OnlinePipeline(sc, kernel_parameters(sc)).contact is None
        with pytest.raises(ScenarioError, match=rf"'contact\.{key}' is not an option of "
                                                r"contact\.method 'dither'"):
            OnlinePipeline(*_with_p(load_scenario("dither-5.2.2", {f"contact.{key}": value})))


def _with_p(sc):
    return sc, kernel_parameters(sc)


def test_keys_of_a_base_preset_stay_with_the_method_they_were_given_for():
    # dither-5.2.2 sets the dither keys; switching the method later leaves them unused
    sc = load_scenario("dither-5.2.2", {"contact.method": "threshold",
                                        "estimator.method": "double-stage"})
    online = OnlinePipeline(sc, kernel_parameters(sc))
    assert online.contact is None and online.estimator is None
    # but keys given with (or after) the new method are checked
    with pytest.raises(ScenarioError, match="'contact.window'"):
        OnlinePipeline(*_with_p(load_scenario("dither-5.2.2", {"contact.method": "threshold",
                                                               "contact.window": 30})))


DEFORMATION = {"settle_time": 0.15, "tolerance": 0.04, "drop_fraction": 0.4, "hold_time": 0.03}


def test_deformation_keys_reach_the_detector_and_the_countermeasure():
    for key, value in DEFORMATION.items():
        sc = load_scenario("clay-6.2", {f"deformation.{key}": value})
        det = OnlinePipeline(sc, kernel_parameters(sc)).deformation
        assert getattr(det, key) == value, key
        with pytest.raises(ScenarioError, match=rf"'deformation\.{key}' is not an option of a "
                                                r"scenario with deformation\.enabled false"):
            OnlinePipeline(*_with_p(load_scenario("hc-7.4.2", {f"deformation.{key}": value})))
    sc = load_scenario("clay-6.2", {"deformation.countermeasure": "limit",
                                    "deformation.limit_force": 2.5})
    p = kernel_parameters(sc)
    OnlinePipeline(sc, p)
    assert p[L.P_COUNTERMEASURE] == codes.CM_LIMIT and p[L.P_COUNTERMEASURE_FORCE] == 2.5


#: The listing's settings for a library double stage (its own defaults may differ).
LISTING = {"estimator__observer_matched": False, "estimator__anti_windup": "none",
           "estimator__min_penetration": 0.0, "estimator__min_force": 0.0}


@pytest.mark.parametrize("stage2", codes.STAGES)
@pytest.mark.parametrize("stage1", codes.STAGES)
def test_library_double_stage_in_the_loop_is_the_in_loop_estimator(stage1, stage2):
    """hc-7.4.2 to 0.64 s after contact: the library's double stage beside the loop gives the
    in-kernel estimates (any difference in gating, anti-windup or defaults would show)."""
    ov = dict(simulation__steps=20000, estimator__stage1=stage1, estimator__stage2=stage2)
    kernel = simulate("hc-7.4.2", **ov)
    library = simulate("hc-7.4.2", estimator__method="double-stage-rls", **LISTING, **ov)
    assert kernel.summary["contact"]["time"] == pytest.approx(1.3604)
    for name in ("k_hat", "lambda_hat", "n_hat"):
        np.testing.assert_allclose(library.signals[name], kernel.signals[name], rtol=1e-9,
                                   atol=0, err_msg=name)
    if stage1 != "fixed":
        assert np.ptp(kernel.signals["k_hat"]) > 100.0  # the estimate did move
