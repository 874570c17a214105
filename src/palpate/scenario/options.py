"""Strict options: scenario keys and caller keywords reach the object they configure.

Every estimator, contact detector and deformation detector that a scenario configures is built
by one function of this module.  A key the chosen method does not take is an error that names
it (``ScenarioError``); nothing is dropped silently.  Each option's default is declared once:
library options in their class (:mod:`palpate.estimation.recursive`, :mod:`palpate.detection`), the
listing's constants in the scenario schema (:mod:`palpate.scenario`), which the in-loop
estimator runs with and passes on to a library estimator.
"""
from __future__ import annotations

import inspect
import re

from ..errors import ScenarioError

__all__ = ["estimator_from_scenario", "contact_detector_from_scenario",
           "deformation_detector_from_scenario", "environment_from_scenario", "validate_scenario", "estimator_methods", "IN_KERNEL_METHOD",
           "IN_KERNEL_ESTIMATOR_KEYS"]

#: ``estimator.method`` of the listing's estimator inside the loop (no library object).
IN_KERNEL_METHOD = "double-stage"
#: Loop names of library estimators whose registry name is taken by the in-loop method.
LOOP_ALIASES = {"double-stage-rls": "double-stage"}
#: ``estimator.*`` keys the in-loop estimator takes (the listing's constants).
IN_KERNEL_ESTIMATOR_KEYS = frozenset({
    "forgetting", "forgetting_factor", "alpha1", "alpha2", "alpha3", "initial_stiffness",
    "initial_damping", "initial_exponent", "initial_covariance", "exponent_initial_covariance",
    "stage1", "stage2", "force_signal"})
#: ``estimator.*`` keys read by the loop itself, for any method / for library methods.
_LOOP_KEYS = frozenset({"method", "penetration_reference"})
_LIBRARY_LOOP_KEYS = frozenset({"observer_matched", "observer_delay", "inertia_compensation",
                                "force_signal"})


def estimator_methods() -> tuple:
    """``estimator.method`` values: the in-loop double stage first, then the library estimators
    of :data:`palpate.estimation.recursive.ESTIMATORS` (their double stage as
    "double-stage-rls")."""
    from ..estimation.recursive import ESTIMATORS
    alias = {v: k for k, v in LOOP_ALIASES.items()}
    return (IN_KERNEL_METHOD,) + tuple(alias.get(name, name) for name in ESTIMATORS)


def _check_given(sc, section: str, takes, label: str, since: str | None = "method") -> None:
    """ScenarioError naming the first key of ``[section]`` given (where ``section.since`` was
    given, or later) but not taken.  A key given at its schema default changes nothing and
    is not an error (a full dump, ``Scenario.to_toml()``, loads back)."""
    bad = sorted(k for k in sc.given(section, since) - set(takes)
                 if not sc.is_default(f"{section}.{k}"))
    if bad:
        raise ScenarioError(f"key '{section}.{bad[0]}' is not an option of {label} "
                            f"(it takes: {', '.join(sorted(takes))})")


_NAMED = re.compile(r"(?:^|\boption )(?P<kw>[a-z_0-9]+)(?:=| must| has)")


def _build(cls, options: dict, label: str, keys: dict | None = None):
    """``cls(**options)``; a refused option becomes a ScenarioError naming its scenario key
    (``keys``: constructor keyword -> dotted scenario key)."""
    try:
        return cls(**options)
    except (TypeError, ValueError) as exc:
        msg = str(exc).replace("loop_rate", "the loop rate 1/simulation.sample_time")
        m = _NAMED.search(msg.partition(": ")[2] if msg.startswith(cls.__name__) else msg)
        if keys and m and m.group("kw") in keys:
            raise ScenarioError(f"key '{keys[m.group('kw')]}' ({label}): {msg}") from None
        raise ScenarioError(f"{label}: {msg}") from None


def environment_from_scenario(sc):
    """The elasto-plastic law of ``sc`` (:class:`palpate.models.ElastoPlastic`), or None for
    the Kelvin-Voigt and Hunt-Crossley laws the kernel evaluates itself."""
    env = sc.environment
    if env.model != "elasto-plastic":
        return None
    from ..models import ElastoPlastic
    try:
        return ElastoPlastic(stiffness=env.stiffness, damping=env.damping, exponent=env.exponent,
                             damping_model=env.elastic_model, yield_force=env.yield_force,
                             yield_depth=env.yield_depth, hardening=env.hardening,
                             ultimate_depth=env.ultimate_depth,
                             ultimate_force=env.ultimate_force,
                             residual_force=env.residual_force,
                             softening_length=env.softening_length)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"environment (elasto-plastic): {exc}") from None


def validate_scenario(sc) -> None:
    """Build (and drop) everything ``sc`` configures beside the loop, so that every constraint
    an estimator or detector would raise on later is a ScenarioError naming its key now."""
    rate = 1.0 / sc.simulation.sample_time
    environment_from_scenario(sc)
    estimator_from_scenario(sc)
    contact_detector_from_scenario(sc, rate)
    deformation_detector_from_scenario(sc, rate)


def estimator_from_scenario(sc):
    """The library estimator that ``sc`` runs beside the loop, or None for the in-loop method.

    Every ``estimator.*`` key the estimator class takes is passed (keys whose value is None
    leave the class default); ``sample_time`` comes from ``simulation.sample_time`` and, with
    ``observer_matched``, ``observer_cutoff`` from ``controller.dob_cutoff``.

    Raises
    ------
    ScenarioError
        Naming a key given in ``[estimator]`` that the chosen method does not take, or a value
        the estimator refuses.
    """
    est = sc.estimator
    method = est.method
    if method == IN_KERNEL_METHOD:
        _check_given(sc, "estimator", IN_KERNEL_ESTIMATOR_KEYS | _LOOP_KEYS,
                     "the listing's in-loop estimator (estimator.method 'double-stage')")
        if est.forgetting == "exponential":
            raise ScenarioError("key 'estimator.forgetting' = 'exponential' is not available in "
                                "the listing's in-loop estimator (estimator.method "
                                "'double-stage'); use 'constant', 'error-dependent' or the "
                                "library's 'double-stage-rls'")
        return None
    from ..estimation.recursive import ESTIMATORS
    cls = ESTIMATORS[LOOP_ALIASES.get(method, method)]
    takes = set(cls._defaults)
    _check_given(sc, "estimator", (takes & set(sc.values["estimator"])) | _LOOP_KEYS
                 | _LIBRARY_LOOP_KEYS, f"estimator.method '{method}'")
    opts = {k: v for k, v in sc.values["estimator"].items() if k in takes and v is not None}
    if "window" in opts and float(opts["window"]).is_integer():
        opts["window"] = int(opts["window"])
    opts["sample_time"] = sc.simulation.sample_time
    opts["observer_cutoff"] = sc.controller.dob_cutoff if est.observer_matched else None
    keys = {k: f"estimator.{k}" for k in opts}
    keys.update(sample_time="simulation.sample_time", observer_cutoff="controller.dob_cutoff")
    return _build(cls, opts, f"estimator.method '{method}'", keys)


def _keyword_options(cls, section: dict, keys: dict) -> dict:
    """Constructor keywords of ``cls`` from scenario ``keys`` (scenario key -> keyword)."""
    params = inspect.signature(cls).parameters
    missing = [kw for kw in keys.values() if kw not in params]
    if missing:  # a wiring error, not a user's
        raise TypeError(f"{cls.__name__} has no parameter {missing[0]!r}")
    return {kw: section[key] for key, kw in keys.items()}


def contact_detector_from_scenario(sc, loop_rate: float, refine: bool = True):
    """The contact detector that ``sc`` runs beside the loop, or None when the loop's own
    force-threshold trigger (5.1) decides (``contact.method = "threshold"``).

    ``loop_rate`` (Hz) is the rate of the samples the detector gets.  ``refine=False``: the
    caller refines the onset itself, so a detector that can refine its own (the dither
    detector's change point) is built without it.  Raises ScenarioError naming a
    ``[contact]`` key the chosen method does not take.
    """
    from ..detection.detectors import CONTACT_DETECTORS
    method = sc.contact.method
    cls = CONTACT_DETECTORS[method]
    _check_given(sc, "contact", set(cls.scenario_keys) | {"method"},
                 f"contact.method '{method}'")
    if cls.in_kernel:
        return None
    opts = _keyword_options(cls, sc.values["contact"], cls.scenario_keys)
    if not refine and "refine" in inspect.signature(cls).parameters:
        opts["refine"] = False
    keys = {kw: f"contact.{key}" for key, kw in cls.scenario_keys.items()}
    return _build(cls, dict(opts, loop_rate=loop_rate), f"contact.method '{method}'", keys)


#: ``deformation.*`` keys -> :class:`palpate.detection.DeformationDetector` keywords; the
#: countermeasure keys act on the loop.
DEFORMATION_KEYS = {"settle_time": "settle_time", "tolerance": "tolerance",
                    "drop_fraction": "drop_fraction", "hold_time": "hold_time",
                    "rupture_fraction": "rupture_fraction", "rupture_depth": "rupture_depth",
                    "rupture_hold_time": "rupture_hold_time"}
_DEFORMATION_LOOP_KEYS = {"enabled", "countermeasure", "limit_force", "countermeasure_on"}


def deformation_detector_from_scenario(sc, sample_rate: float):
    """The deformation detector of ``sc`` (None unless ``deformation.enabled``); ScenarioError
    naming a ``[deformation]`` key given while the detector is off."""
    from ..detection.detectors import DeformationDetector
    if not sc.deformation.enabled:
        _check_given(sc, "deformation", {"enabled"}, "a scenario with deformation.enabled false",
                     since="enabled")
        return None
    _check_given(sc, "deformation", set(DEFORMATION_KEYS) | _DEFORMATION_LOOP_KEYS,
                 "the deformation detector", since=None)
    opts = _keyword_options(DeformationDetector, sc.values["deformation"], DEFORMATION_KEYS)
    keys = {kw: f"deformation.{key}" for key, kw in DEFORMATION_KEYS.items()}
    return _build(DeformationDetector, dict(opts, sample_rate=sample_rate),
                  "deformation detector", keys)
