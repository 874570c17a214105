"""Scenarios: every constant of the thesis' Appendix A, and what lies beyond it, as named keys.

* :mod:`.keys` -- the keys, their defaults, units and checks (:data:`SCHEMA`);
* :mod:`.values` -- a value checked against its key; ``--set`` values and TOML text parsed;
* :mod:`.build` -- :class:`Scenario`, and :func:`build_scenario` that validates one;
* :mod:`.loading` -- :func:`load_scenario` from a preset or a TOML file, :func:`presets`;
* :mod:`.schema` -- all of these names under one path (the module before its split);
* :mod:`.options` -- from a scenario to the objects it configures (estimator, detectors);
* ``presets/`` -- the presets' TOML files (``palpate scenarios``).
"""
from __future__ import annotations

from .._lazy import lazy_exports

__all__ = ["Scenario", "load_scenario", "presets", "SCHEMA"]

__getattr__, __dir__ = lazy_exports(__name__, {"Scenario": "build", "load_scenario": "loading",
                                               "presets": "loading", "SCHEMA": "keys"},
                                    rest="schema")
