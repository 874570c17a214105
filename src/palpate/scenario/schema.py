"""Scenarios: every constant of the thesis' Appendix A, and what lies beyond it, as named keys.

A scenario is a set of ``section.key`` values (docs/contracts.md, "Scenario keys"). It is read
from a TOML file or a built-in preset, overridden with ``--set section.key=value`` (or keyword
arguments of :func:`load_scenario`), and validated against :data:`SCHEMA`: unknown keys, wrong
types and out-of-range values raise :class:`~palpate.errors.ScenarioError` naming the key and
what is allowed. The defaults are exactly the listing's, so the default scenario *is*
``appendix-a``.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Callable

from ..core import codes
from ..errors import ScenarioError

__all__ = ["Scenario", "load_scenario", "presets", "SCHEMA"]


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


def check_segments(key: str, value) -> list:
    """Validate ``operator.segments``: a list of tables ``{shape, duration, force, amplitude,
    frequency}``; every segment but the last needs a ``duration`` > 0.  Returns plain dicts
    with the defaults filled in (ScenarioError naming ``key[i].field`` otherwise)."""
    if not isinstance(value, list) or not value or \
            not all(isinstance(v, dict) for v in value):
        raise ScenarioError(f"key '{key}' must be a non-empty array of tables, e.g. "
                            "[{shape = \"constant\", duration = 2.0, force = 10.0}, "
                            "{shape = \"sine\", force = 6.0, amplitude = 5.0, "
                            "frequency = 1.0}]")
    out = []
    allowed = ("shape", "duration", "force", "amplitude", "frequency")
    for i, seg in enumerate(value):
        name = f"{key}[{i}]"
        bad = sorted(set(seg) - set(allowed))
        if bad:
            raise ScenarioError(f"unknown key '{name}.{bad[0]}' (allowed: {', '.join(allowed)})")
        shape = seg.get("shape", "constant")
        if shape not in SEGMENT_SHAPES:
            raise ScenarioError(f"key '{name}.shape' must be one of "
                                f"{', '.join(SEGMENT_SHAPES)}; got {shape!r}")
        d = {"shape": shape}
        for field, default in (("duration", None), ("force", 0.0), ("amplitude", 0.0),
                               ("frequency", 0.0)):
            v = seg.get(field, default)
            if v is not None:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or \
                        not math.isfinite(float(v)):
                    raise ScenarioError(f"key '{name}.{field}' must be a finite number, "
                                        f"got {v!r}")
                v = float(v)
            d[field] = v
        if d["duration"] is None and i < len(value) - 1:
            raise ScenarioError(f"key '{name}.duration' is needed (only the last segment "
                                "may run to the end)")
        if d["duration"] is not None and d["duration"] <= 0:
            raise ScenarioError(f"key '{name}.duration' must be > 0, got {d['duration']!r}")
        if d["frequency"] < 0:
            raise ScenarioError(f"key '{name}.frequency' must be >= 0")
        out.append(d)
    return out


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


def _format_allowed(section: str) -> str:
    return ", ".join(SCHEMA[section])


def coerce_value(key: str, spec: Key, value: Any) -> Any:
    """Check the TOML type of ``value`` against ``spec`` and return the normalised value."""
    kind = spec.kind
    if kind in ("float", "float-or-none"):
        if value is None and kind == "float-or-none":
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"key '{key}' must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ScenarioError(f"key '{key}' must be finite, got {value!r}")
    elif kind == "int":
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"key '{key}' must be an integer, got {value!r}")
    elif kind == "bool":
        if not isinstance(value, bool):
            raise ScenarioError(f"key '{key}' must be true or false, got {value!r}")
    elif kind == "segments":
        return None if value is None else check_segments(key, value)
    elif kind in ("str", "path", "choice"):
        if not isinstance(value, str):
            raise ScenarioError(f"key '{key}' must be a string, got {value!r}")
        if kind == "choice" and value not in spec.allowed():
            raise ScenarioError(
                f"key '{key}' must be one of {', '.join(spec.allowed())}; got {value!r}")
    if spec.check is not None and value is not None:
        problem = spec.check(value)
        if problem:
            raise ScenarioError(f"key '{key}' {problem}, got {value!r}")
    return value


class _Section:
    """Read-only attribute view of one scenario section."""

    def __init__(self, name: str, values: dict):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_values", values)

    def __getattr__(self, item):
        try:
            return self._values[item]
        except KeyError:
            raise AttributeError(f"scenario section '{self._name}' has no key '{item}'") from None

    def __setattr__(self, key, value):
        raise AttributeError("scenarios are immutable; use Scenario.with_overrides")

    def __repr__(self):
        return f"<{self._name} {self._values}>"


class Scenario:
    """A validated scenario: ``scenario.plant.mass``, ``scenario["plant.mass"]``.

    Build one with :func:`load_scenario`.  ``values`` holds every key of :data:`SCHEMA` with
    model-dependent defaults already resolved.
    """

    def __init__(self, name: str, values: dict[str, dict[str, Any]], description: str = "",
                 base_dir: Path | None = None, explicit: dict | None = None,
                 layers: dict | None = None):
        self.name = name
        self._explicit = copy.deepcopy(explicit or {})  # the keys given, for with_overrides
        # "section.key" -> where it was given: base presets < the file < each override
        self._layers = dict(layers or {})
        self.description = description
        self.base_dir = base_dir
        self.values = values
        for section, vals in values.items():
            object.__setattr__(self, section, _Section(section, vals))

    def given(self, section: str, since: str | None = None) -> set:
        """The keys of ``section`` set by the scenario file, its base preset or an override
        (the others hold their defaults).

        With ``since`` (a key of the section), only the keys given where that key was given or
        later: a base preset's dither settings are not "given" to the threshold method that an
        override selects instead.
        """
        keys = set(self._explicit.get(section, {}))
        if since is None or since not in keys:
            return keys
        first = self._layers.get(f"{section}.{since}", 0)
        return {k for k in keys if self._layers.get(f"{section}.{k}", 0) >= first}

    def is_default(self, dotted: str) -> bool:
        """Whether the key ``"section.key"`` holds its schema default (given or not).

        Parameters
        ----------
        dotted : str
            The scenario key, for example ``"contact.threshold"``.
        """
        section, key = dotted.split(".", 1)
        return self.values[section][key] == SCHEMA[section][key].default

    def __getitem__(self, dotted: str):
        section, key = dotted.split(".", 1)
        return self.values[section][key]

    def to_dict(self) -> dict:
        """Nested plain dict of every key (``None`` values omitted, as TOML has no null)."""
        return {s: {k: v for k, v in vals.items() if v is not None}
                for s, vals in self.values.items()}

    def to_toml(self) -> str:
        """The scenario as a TOML document that :func:`load_scenario` reads back."""
        lines = [f'description = {_toml_value(self.description)}']
        for section, vals in self.to_dict().items():
            lines.append(f"\n[{section}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in vals.items()]
        return "\n".join(lines) + "\n"

    def with_overrides(self, **overrides) -> "Scenario":
        """A new scenario with ``section__key=value`` or ``{"section.key": value}`` overrides."""
        raw = copy.deepcopy(self._explicit)
        ov = _normalise_overrides(overrides)
        _apply_overrides(raw, ov)
        layer = max(self._layers.values(), default=0) + 1
        layers = dict(self._layers, **{k: layer for k in ov})
        return build_scenario(self.name, raw, self.description, self.base_dir, layers)

    def __repr__(self):
        return f"Scenario({self.name!r})"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()
                               if x is not None) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    s = str(v).replace("\\", "\\\\").replace('"', '\\"')
    return f'"{s}"'


def parse_value(text: str):
    """Parse the VALUE of ``--set KEY=VALUE`` as TOML; a bare word stays a string."""
    if _toml_depth(text) > MAX_TOML_DEPTH:
        raise ScenarioError(f"value {text[:40]!r}...: nested more than {MAX_TOML_DEPTH} levels")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return text


def _normalise_overrides(overrides) -> dict[str, Any]:
    out = {}
    for k, v in dict(overrides).items():
        dotted = k if "." in k else k.replace("__", ".", 1)
        out[dotted] = v
    return out


def _apply_overrides(raw: dict, overrides: dict[str, Any]) -> None:
    for dotted, value in overrides.items():
        if "." not in dotted:
            raise ScenarioError(f"key '{dotted}' must be written section.key "
                                f"(sections: {', '.join(SCHEMA)})")
        section, key = dotted.split(".", 1)
        raw.setdefault(section, {})
        if not isinstance(raw[section], dict):
            raise ScenarioError(f"'{section}' must be a table of keys")
        raw[section][key] = value


def build_scenario(name: str, raw: dict, description: str, base_dir: Path | None,
           layers: dict | None = None) -> Scenario:
    values: dict[str, dict[str, Any]] = {}
    for section, keys in raw.items():
        if section not in SCHEMA:
            raise ScenarioError(f"unknown section '{section}' (allowed: {', '.join(SCHEMA)})")
        if not isinstance(keys, dict):
            raise ScenarioError(f"'{section}' must be a table of keys, got {keys!r}")
        for key in keys:
            if key not in SCHEMA[section]:
                raise ScenarioError(f"unknown key '{section}.{key}' "
                                    f"(allowed in [{section}]: {_format_allowed(section)})")
    for section, keys in SCHEMA.items():
        given = raw.get(section, {})
        values[section] = {k: (coerce_value(f"{section}.{k}", spec, given[k]) if k in given
                               else spec.default) for k, spec in keys.items()}
    env = values["environment"]
    from ..models import MODELS  # model-dependent defaults, declared by each model
    for k, v in MODELS[env["model"]].scenario_defaults.items():
        if env[k] is None:
            env[k] = v
    if values["operator"]["start_time"] is None:
        values["operator"]["start_time"] = values["controller"]["disturbance_identification_time"]
    if values["operator"]["profile"] == "piecewise" and not values["operator"]["segments"]:
        raise ScenarioError("key 'operator.segments' must list the segments when "
                            "operator.profile is 'piecewise'")
    if values["operator"]["profile"] == "from-file" and not values["operator"]["file"]:
        raise ScenarioError("key 'operator.file' must name a CSV when operator.profile "
                            "is 'from-file'")
    sc = Scenario(name, values, description, base_dir, explicit=raw, layers=layers)
    from .options import validate_scenario
    validate_scenario(sc)  # every detector/estimator constraint now, with its key named
    return sc


def _preset_files() -> dict[str, Any]:
    root = resources.files("palpate.scenario") / "presets"
    return {p.name[:-5]: p for p in root.iterdir() if p.name.endswith(".toml")}


def presets() -> dict[str, str]:
    """Built-in preset names and their one-line descriptions."""
    out = {}
    for name, path in sorted(_preset_files().items()):
        out[name] = tomllib.loads(path.read_text()).get("description", "")
    return out


#: Largest scenario file (bytes) and deepest nesting of tables/arrays in it.
MAX_SCENARIO_BYTES = 1 * 2**20
MAX_TOML_DEPTH = 32


def _toml_depth(text: str) -> int:
    """An upper bound of the nesting depth of brackets/braces (strings not parsed)."""
    depth = best = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            if depth > best:
                best = depth
                if best > MAX_TOML_DEPTH:
                    return best
        elif ch in "]}":
            depth = max(depth - 1, 0)
    return best


def _read_toml(text: str, origin: str) -> dict:
    if _toml_depth(text) > MAX_TOML_DEPTH:
        raise ScenarioError(f"{origin}: TOML nested more than {MAX_TOML_DEPTH} levels deep")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{origin}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{origin}: TOML nested too deeply") from None


def load_scenario(path_or_preset: str | Path = "appendix-a", overrides: dict | None = None,
                  **kw_overrides) -> Scenario:
    """Load a scenario from a TOML file or a preset name, then apply overrides.

    Parameters
    ----------
    path_or_preset : str or Path
        A preset name (see :func:`presets`) or the path of a TOML file.  A TOML file may say
        ``base = "preset-name"`` to start from a preset.
    overrides : dict, optional
        ``{"section.key": value}``.
    **kw_overrides
        ``section__key=value`` (e.g. ``environment__stiffness=2e3``).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        For an unknown preset or key, a wrong type, an out-of-range value or malformed TOML.
    """
    raw, name, description, base_dir, layers = _load_raw(path_or_preset)
    ov = _normalise_overrides(overrides or {})
    ov.update(_normalise_overrides(kw_overrides))
    _apply_overrides(raw, ov)
    layers.update(dict.fromkeys(ov, 1))
    return build_scenario(name, raw, description, base_dir, layers)


def _load_raw(path_or_preset, _depth=0):
    files = _preset_files()
    text_name = str(path_or_preset)
    if text_name in files:
        origin, text, base_dir, name = f"preset '{text_name}'", files[text_name].read_text(), None, text_name
    else:
        path = Path(path_or_preset)
        if not path.suffix and not path.exists():
            raise ScenarioError(f"unknown scenario '{text_name}': not a preset "
                                f"({', '.join(sorted(files))}) nor a TOML file")
        from ..recordings.io import read_text
        text = read_text(path, "scenario", ScenarioError, limit=MAX_SCENARIO_BYTES)
        origin, base_dir, name = str(path), path.parent, path.stem
    doc = _read_toml(text, origin)
    description = doc.pop("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"{origin}: key 'description' must be a string")
    base = doc.pop("base", None)
    raw: dict = {}
    layers: dict = {}
    if base is not None:
        if not isinstance(base, str) or base not in files or _depth > 4:
            raise ScenarioError(f"{origin}: key 'base' must be a preset name "
                                f"({', '.join(sorted(files))}), got {base!r}")
        raw, _, base_description, _, layers = _load_raw(base, _depth + 1)
        description = description or base_description
    for section, keys in doc.items():
        if not isinstance(keys, dict):
            raise ScenarioError(f"{origin}: unknown top-level key '{section}' "
                                f"(allowed: description, base, [{'], ['.join(SCHEMA)}])")
        raw.setdefault(section, {}).update(keys)
        layers.update(dict.fromkeys((f"{section}.{k}" for k in keys), -_depth))
    return raw, name, description, base_dir, layers
