"""The scenario keys: :data:`SCHEMA`, every ``section.key`` with its default, type, unit and
check (docs/contracts.md, "Scenario keys").

The defaults are exactly the constants of the thesis' Appendix A listing, so the default
scenario *is* ``appendix-a``; each key's doc names the listing's constant and its unit.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable

from ..core import codes

__all__ = ["Key", "SCHEMA", "MAX_STEPS", "MAX_DETECTOR_TIME", "STAGES", "ENVIRONMENT_MODELS",
           "OPERATOR_PROFILES", "SEGMENT_SHAPES"]


@dataclasses.dataclass(frozen=True)
class Key:
    """Declaration of one scenario key.

    Parameters
    ----------
    default : object
        Default value (``None``: derived from other keys, see the key's doc).
    kind : {"float", "int", "bool", "str", "choice", "path", "float-or-none"}
        Accepted TOML type.
    doc : str
        One line with the unit.
    choices : tuple of str or callable, optional
        Allowed values of a "choice" key; a callable returns them (a registry looked up only
        when the key is given).
    check : callable, optional
        ``check(value) -> str | None``; returns what is wrong, or None.
    """

    default: Any
    kind: str
    doc: str
    choices: tuple | Callable[[], tuple] = ()

    def allowed(self) -> tuple:
        """The allowed values of a "choice" key."""
        return self.choices() if callable(self.choices) else self.choices
    check: Callable[[Any], str | None] | None = None


def _positive(v):
    return None if v > 0 else "must be > 0"


def _non_negative(v):
    return None if v >= 0 else "must be >= 0"


def _at_least_one(v):
    return None if v >= 1 else "must be >= 1"


def _unit_interval(v):
    return None if 0 < v <= 1 else "must be in (0, 1]"


def _exponent(v):
    return None if v > 0 else "must be > 0"


def _at_most(limit, what=""):
    def check(v):
        if not v <= limit:
            return f"must be at most {limit:g}{what}"
        return None
    return check


def _positive_at_most(limit, what=""):
    def check(v):
        return _positive(v) or _at_most(limit, what)(v)
    return check


def _open_unit_interval(v):
    return None if 0 < v < 1 else "must be in (0, 1)"


#: Largest simulation.steps: 1e12 steps (3 years of loop time at 10 kHz).
MAX_STEPS = 10**12
#: Longest learning/holding time of the deformation detector (its rings hold that many seconds).
MAX_DETECTOR_TIME = 100.0


def _steps(v):
    if v < 1:
        return "must be >= 1"
    return None if v <= MAX_STEPS else f"must be at most {MAX_STEPS:.0e}"


def _window(v):
    if not (float(v).is_integer() and 1 <= v <= 1e7):
        return "must be an integer number of samples in [1, 10000000]"
    return None


STAGES = codes.STAGES
ENVIRONMENT_MODELS = codes.ENVIRONMENT_MODELS
#: ``operator.profile``: the kernel's profiles, and "piecewise" (``operator.segments``), which
#: the driver turns into the kernel's interpolation table (as "from-file").
OPERATOR_PROFILES = codes.OPERATOR_PROFILES + ("piecewise",)
SEGMENT_SHAPES = ("constant", "sine", "ramp")


def _estimator_methods() -> tuple:
    from .options import estimator_methods
    return estimator_methods()


def _contact_methods() -> tuple:
    from ..detection.detectors import CONTACT_DETECTORS
    return tuple(CONTACT_DETECTORS)


SCHEMA: dict[str, dict[str, Key]] = {
    "simulation": {
        "sample_time": Key(1e-4, "float", "T, sample time [s]", check=_positive),
        "steps": Key(100000, "int", "STEP, number of time steps", check=_steps),
        "log_every": Key(10, "int", "COUNT, log one row every this many steps",
                         check=_at_least_one),
        "seed": Key(0, "int", "seed of the noise generators (numpy default_rng)",
                    check=_non_negative),
        "transient_time": Key(0.5, "float",
                              "tracking/transparency figures are taken after this time [s]",
                              check=_non_negative),
        "kernel": Key("exact", "choice", "closed-loop kernel: 'exact' (the listing's "
                      "arithmetic, bit-exact) or 'fast' (same model, faster arithmetic, "
                      "within 1e-7; docs/performance.md)", choices=codes.KERNELS),
    },
    "plant": {
        "mass": Key(0.5, "float", "Mn, nominal mass of each motor [kg]", check=_positive),
        "force_constant": Key(33.0, "float", "Kt, nominal force constant [N/A]",
                              check=_positive),
        "actual_mass": Key(None, "float-or-none",
                           "real mass of each motor [kg] (default: nominal)", check=_positive),
        "actual_force_constant": Key(None, "float-or-none",
                                     "real force constant [N/A] (default: nominal)",
                                     check=_positive),
        "master_disturbance": Key(2.0, "float", "FMDIS, constant disturbance on the master [N]"),
        "slave_disturbance": Key(1.0, "float", "FSDIS, constant disturbance on the slave [N]"),
        "coulomb_friction": Key(0.0, "float", "Coulomb friction force of each motor [N]",
                                check=_non_negative),
        "viscous_friction": Key(0.0, "float", "viscous friction of each motor [N s/m]",
                                check=_non_negative),
        "ripple_amplitude": Key(0.0, "float",
                                "supply ripple on the motor current, amplitude [A] (fig. 7.3)",
                                check=_non_negative),
        "ripple_frequency": Key(50.0, "float", "supply ripple frequency [Hz]",
                                check=_positive),
        "encoder_resolution": Key(0.0, "float",
                                  "encoder quantization step [m] (Table 7.2: 1e-7; 0 = ideal)",
                                  check=_non_negative),
        "current_noise": Key(0.0, "float", "white noise on each motor current, std [A]",
                             check=_non_negative),
        "force_noise": Key(0.0, "float", "white noise on the slave RFOB force, std [N]",
                           check=_non_negative),
    },
    "controller": {
        "force_gain": Key(1.0, "float", "Kf, force gain"),
        "position_gain": Key(5000.0, "float", "Kp, position gain [1/s^2]"),
        "velocity_gain": Key(200.0, "float", "Kv, velocity gain [1/s]"),
        "acceleration_gain": Key(0.0, "float", "Ka, acceleration gain"),
        "dob_cutoff": Key(600.0, "float", "Gobs, DOB and RFOB cutoff [rad/s]", check=_positive),
        "rfob_cutoff": Key(2000.0, "float", "Greac, fast RFOB cutoff [rad/s]", check=_positive),
        "pseudo_derivative": Key(True, "bool", "PD, use pseudo-derivative feedback"),
        "derivative_cutoff": Key(4000.0, "float", "Gpd, pseudo-derivative cutoff [rad/s]",
                                 check=_positive),
        "disturbance_identification_time": Key(0.25, "float",
                                               "end of the standstill identification [s]",
                                               check=_non_negative),
        "disturbance_identification": Key("last-sample", "choice",
                                          "capture the DOB at the last standstill sample "
                                          "(listing) or average it (section 7.2)",
                                          choices=codes.IDENTIFICATION_MODES),
        "hold_during_identification": Key(False, "bool",
                                          "hold both motors at their start position during "
                                          "the standstill identification (section 7.2; off "
                                          "in the listing, whose motors drift)"),
        "disturbance_average_from": Key(0.05, "float",
                                        "start of the averaging window [s]",
                                        check=_non_negative),
    },
    "operator": {
        "profile": Key("appendix-a", "choice", "operator force profile",
                       choices=OPERATOR_PROFILES),
        "force": Key(10.0, "float", "F_CMD, force amplitude [N]"),
        "frequency": Key(1.0, "float", "f, frequency of the sinusoidal force [Hz]",
                         check=_non_negative),
        "start_time": Key(None, "float-or-none",
                          "start of the operator force [s] (default: end of identification)",
                          check=_non_negative),
        "ramp_time": Key(1.0, "float", "duration of the 'ramp' profile [s]", check=_positive),
        "file": Key("", "path", "CSV of time [s], force [N] for the 'from-file' profile"),
        "segments": Key(None, "segments",
                        "'piecewise' profile: array of {shape = constant|sine|ramp, "
                        "duration [s], force [N] (level, sine mean or ramp end), "
                        "amplitude [N], frequency [Hz]}, from operator.start_time"),
        "hand_damping": Key(0.0, "float",
                            "damping of the operator's hand holding the master [N s/m] "
                            "(0: an ideal force source, as the listing)",
                            check=_non_negative),
        "approach_force_ratio": Key(0.001, "float",
                                    "approach force before contact, fraction of F_CMD"),
        "dither_amplitude": Key(0.04, "float", "listing's master dither amplitude [N]"),
        "dither_frequency": Key(150.0, "float", "fd, listing's master dither frequency [Hz]",
                                check=_non_negative),
    },
    "environment": {
        "model": Key("hunt-crossley", "choice", "ENVIRONMENT", choices=ENVIRONMENT_MODELS),
        "position": Key(0.02, "float", "X_ENV, position of the environment surface [m]"),
        "stiffness": Key(None, "float-or-none",
                         "Ke (KV) [N/m] or K (HC) [N/m^n]; default depends on the model",
                         check=_non_negative),
        "damping": Key(None, "float-or-none",
                       "De (KV) [N s/m] or Lambda (HC) [N s/m^(n+1)]; default by model",
                       check=_non_negative),
        "exponent": Key(None, "float-or-none", "n (HC); default by model", check=_exponent),
        "elastic_model": Key("kelvin-voigt", "choice",
                             "elastic law of the elasto-plastic model",
                             choices=("kelvin-voigt", "hunt-crossley")),
        "yield_force": Key(None, "float-or-none", "elasto-plastic: yield force [N]",
                           check=_positive),
        "yield_depth": Key(None, "float-or-none", "elasto-plastic: yield depth [m]",
                           check=_positive),
        "hardening": Key(380.0, "float", "elasto-plastic: tangent stiffness after yield [N/m]",
                         check=_non_negative),
        "ultimate_depth": Key(None, "float-or-none",
                              "elasto-plastic: rupture depth [m] (default: none)",
                              check=_positive),
        "ultimate_force": Key(None, "float-or-none",
                              "elasto-plastic: rupture force [N] (default: none)",
                              check=_positive),
        "residual_force": Key(0.0, "float", "elasto-plastic: force left after rupture [N]",
                              check=_non_negative),
        "softening_length": Key(0.0, "float",
                                "elasto-plastic: length of the force collapse [m]",
                                check=_non_negative),
    },
    "estimator": {
        "method": Key("double-stage", "choice", "estimator run on the slave signals",
                      choices=_estimator_methods),
        "forgetting_factor": Key(0.99, "float", "BETA, initial/constant forgetting factor",
                                 check=_unit_interval),
        "forgetting": Key("error-dependent", "choice", "UPDATE: forgetting law (4.23)",
                          choices=codes.FORGETTING_LAWS),
        "alpha1": Key(0.05, "float", "alpha1 of (4.23)"),
        "alpha2": Key(500.0, "float", "alpha2 of (4.23) [1/N]"),
        "alpha3": Key(2.0, "float", "alpha3 of (4.23) [N]"),
        "initial_stiffness": Key(1e3, "float", "KINIT"),
        "initial_damping": Key(1e2, "float", "LINIT"),
        "initial_exponent": Key(1.5, "float", "NINIT"),
        "initial_covariance": Key(100.0, "float", "GAMMA, initial diagonal of P",
                                  check=_positive_at_most(1e100)),
        "exponent_initial_covariance": Key(0.001, "float", "r, initial covariance of n",
                                           check=_positive_at_most(1e100)),
        "stage1": Key("standard", "choice", "KL_EST", choices=STAGES),
        "stage2": Key("standard", "choice", "N_EST", choices=STAGES),
        "penetration_reference": Key("true-position", "choice",
                                     "penetration from the true or the detected position",
                                     choices=codes.PENETRATION_REFERENCES),
        "observer_matched": Key(True, "bool",
                                "filter the regressors through the RFOB's low-pass "
                                "(library methods)"),
        "observer_delay": Key(1.0, "float",
                              "extra delay of the regressors in the observer-matched filter "
                              "[samples]: the environment force reaches the plant one step "
                              "late", check=_non_negative),
        "inertia_compensation": Key(True, "bool",
                                    "observer-matched mode: remove the RFOB's "
                                    "pseudo-derivative inertia residual from the force"),
        "min_penetration": Key(None, "float-or-none",
                               "no update below this penetration [m] (library methods; "
                               "default: the estimator's)", check=_non_negative),
        "min_force": Key(None, "float-or-none", "no update below this force [N] (library "
                         "methods; default: the estimator's)", check=_non_negative),
        "process_noise": Key(None, "float-or-none",
                             "Kalman RLS: random-walk variance per parameter and sample",
                             check=_non_negative),
        "measurement_noise": Key(None, "float-or-none", "Kalman RLS: force noise variance [N^2]",
                                 check=_positive),
        "window": Key(None, "float-or-none", "sliding-window LS: window length [samples]",
                      check=_window),
        "anti_windup": Key(None, "choice", "covariance anti-windup (library methods; "
                           "default: the estimator's)", choices=codes.ANTI_WINDUP),
        "force_signal": Key("rfob", "choice",
                            "force the estimator sees: the slave RFOB (listing), a force "
                            "sensor (true force + plant.force_noise) or the true contact "
                            "force", choices=codes.FORCE_SIGNALS),
    },
    "contact": {
        "method": Key("threshold", "choice", "contact detection",
                      choices=_contact_methods),
        "force_threshold": Key(0.1, "float", "force threshold [N]"),
        "arm_time": Key(0.3, "float", "detection armed after this time [s]",
                        check=_non_negative),
        "dither_amplitude": Key(0.1, "float", "slave dither amplitude, as force [N] (5.1)",
                                check=_non_negative),
        "dither_frequency": Key(10.0, "float", "slave dither frequency [Hz]",
                                check=_positive),
        "dither_start": Key(0.5, "float", "dither start [s]", check=_non_negative),
        "analysis_rate": Key(200.0, "float", "Goertzel analysis rate [Hz]", check=_positive),
        "window": Key(20, "int", "Goertzel window N [samples]", check=_at_least_one),
        "contact_fraction": Key(0.3, "float", "contact below this fraction of the free level",
                                check=_unit_interval),
        "contact_windows": Key(2, "int", "consecutive attenuated windows for contact",
                               check=_at_least_one),
        "release_fraction": Key(0.6, "float", "release above this fraction (hysteresis)",
                                check=_unit_interval),
        "release_windows": Key(2, "int", "consecutive windows for release",
                               check=_at_least_one),
        "phase_threshold": Key(0.0, "float",
                               "second cue (fig. 5.7): a window whose phase moved this far "
                               "from free motion [rad] and is attenuated below the release "
                               "fraction also counts; 0 off", check=_non_negative),
        "amplification": Key(0.0, "float",
                             "> 1: a magnitude above this multiple of the free level also "
                             "means contact (soft contact resonating near the dither); 0 off",
                             check=lambda v: None if v == 0 or v > 1 else "must be 0 or > 1"),
    },
    "deformation": {
        "enabled": Key(False, "bool", "watch the stiffness estimate for plastic deformation"),
        "drop_fraction": Key(0.5, "float", "flag a stiffness drop by more than this fraction",
                             check=_open_unit_interval),
        "hold_time": Key(0.02, "float", "the drop must persist this long [s]",
                         check=_positive_at_most(MAX_DETECTOR_TIME, " s")),
        "settle_time": Key(0.2, "float", "window to learn the converged elastic stiffness [s]",
                           check=_positive_at_most(MAX_DETECTOR_TIME, " s")),
        "tolerance": Key(0.05, "float", "stability tolerance of the elastic estimate",
                         check=_unit_interval),
        "countermeasure": Key("none", "choice", "action when deformation is detected",
                              choices=codes.COUNTERMEASURES),
        "limit_force": Key(1.0, "float", "operator force limit / retract force [N]",
                           check=_non_negative),
        "countermeasure_on": Key("deformation", "choice",
                                 "what starts the countermeasure: the stiffness drop "
                                 "(plastic deformation), the rupture, or the first of both",
                                 choices=("deformation", "rupture", "both")),
        "rupture_fraction": Key(0.5, "float",
                                "rupture: the force fell by more than this fraction of its "
                                "peak", check=_unit_interval),
        "rupture_depth": Key(1e-4, "float",
                             "rupture: ... while the slave is this far beyond the peak [m]",
                             check=_non_negative),
        "rupture_hold_time": Key(0.005, "float", "rupture: ... for this long [s]",
                                 check=_positive),
    },
}
