"""Scenarios: every constant of the thesis' Appendix A, and what lies beyond it, as named keys.

A scenario is a set of ``section.key`` values (docs/contracts.md, "Scenario keys"). It is read
from a TOML file or a built-in preset, overridden with ``--set section.key=value`` (or keyword
arguments of :func:`load_scenario`), and validated against :data:`SCHEMA`: unknown keys, wrong
types and out-of-range values raise :class:`~palpate.errors.ScenarioError` naming the key and
what is allowed. The defaults are exactly the listing's, so the default scenario *is*
``appendix-a``.

This module gathers the scenario's public names under one path; they are defined by

* :mod:`.keys` -- the key table :data:`SCHEMA` (:class:`Key`: default, type, unit, check);
* :mod:`.values` -- a value checked against its key, ``--set`` values and TOML text parsed;
* :mod:`.build` -- :class:`Scenario` and :func:`build_scenario`;
* :mod:`.loading` -- the presets and :func:`load_scenario`.
"""
from __future__ import annotations

from ..errors import ScenarioError  # noqa: F401  (a public name here before the split)
from .build import Scenario, build_scenario
from .keys import (ENVIRONMENT_MODELS, MAX_DETECTOR_TIME, MAX_STEPS, OPERATOR_PROFILES, SCHEMA,
                   SEGMENT_SHAPES, STAGES, Key)
from .loading import MAX_SCENARIO_BYTES, load_scenario, presets
from .values import MAX_TOML_DEPTH, check_segments, coerce_value, parse_value

__all__ = ["Scenario", "load_scenario", "presets", "SCHEMA",
           # and the other public names this module had before it was split
           "Key", "MAX_STEPS", "MAX_DETECTOR_TIME", "STAGES", "ENVIRONMENT_MODELS",
           "OPERATOR_PROFILES", "SEGMENT_SHAPES", "check_segments", "coerce_value",
           "parse_value", "build_scenario", "MAX_SCENARIO_BYTES", "MAX_TOML_DEPTH"]
