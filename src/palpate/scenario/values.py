"""Scenario values: a TOML value checked against its key's declaration
(:func:`coerce_value`), the ``operator.segments`` table (:func:`check_segments`), and TOML
text parsed within bounds (:func:`parse_value` for ``--set KEY=VALUE``, :func:`read_toml` for
a scenario file)."""
from __future__ import annotations

import math
import tomllib
from typing import Any

from ..errors import ScenarioError
from .keys import SEGMENT_SHAPES, Key

__all__ = ["check_segments", "coerce_value", "parse_value", "read_toml", "MAX_TOML_DEPTH"]

#: Deepest nesting of tables/arrays in a scenario file or a ``--set`` value.
MAX_TOML_DEPTH = 32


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


def parse_value(text: str):
    """Parse the VALUE of ``--set KEY=VALUE`` as TOML; a bare word stays a string."""
    if _toml_depth(text) > MAX_TOML_DEPTH:
        raise ScenarioError(f"value {text[:40]!r}...: nested more than {MAX_TOML_DEPTH} levels")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return text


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


def read_toml(text: str, origin: str) -> dict:
    """Parse a scenario file's TOML ``text``, nested at most :data:`MAX_TOML_DEPTH` levels.

    Parameters
    ----------
    text : str
        The file's content.
    origin : str
        Where it comes from (a path, ``preset 'name'``), named in the error.

    Raises
    ------
    ScenarioError
        For malformed or too deeply nested TOML.
    """
    if _toml_depth(text) > MAX_TOML_DEPTH:
        raise ScenarioError(f"{origin}: TOML nested more than {MAX_TOML_DEPTH} levels deep")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{origin}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{origin}: TOML nested too deeply") from None
