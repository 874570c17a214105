"""Scenarios: every constant of the thesis' Appendix A, and what lies beyond it, as named keys.

* :mod:`.schema` -- the keys, their defaults and checks (:data:`SCHEMA`), :class:`Scenario`,
  and :func:`load_scenario` from a preset or a TOML file;
* :mod:`.options` -- from a scenario to the objects it configures (estimator, detectors);
* ``presets/`` -- the presets' TOML files (``palpate scenarios``).
"""
from __future__ import annotations

from .._lazy import lazy_exports

__all__ = ["Scenario", "load_scenario", "presets", "SCHEMA"]

__getattr__, __dir__ = lazy_exports(__name__, dict.fromkeys(__all__, "schema"), rest="schema")
