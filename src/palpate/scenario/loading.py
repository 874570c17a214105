"""Scenarios loaded: the built-in presets (``presets/*.toml``, :func:`presets`) and
:func:`load_scenario` from a preset name or a TOML file (which may start from a preset with
``base = "name"``), with overrides."""
from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from .build import Scenario, apply_overrides, build_scenario, normalise_overrides
from .keys import SCHEMA
from .values import read_toml

__all__ = ["load_scenario", "presets", "MAX_SCENARIO_BYTES"]

#: Largest scenario file (bytes).
MAX_SCENARIO_BYTES = 1 * 2**20


def _preset_files() -> dict[str, Any]:
    root = resources.files("palpate.scenario") / "presets"
    return {p.name[:-5]: p for p in root.iterdir() if p.name.endswith(".toml")}


def presets() -> dict[str, str]:
    """Built-in preset names and their one-line descriptions."""
    out = {}
    for name, path in sorted(_preset_files().items()):
        out[name] = tomllib.loads(path.read_text()).get("description", "")
    return out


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
    ov = normalise_overrides(overrides or {})
    ov.update(normalise_overrides(kw_overrides))
    apply_overrides(raw, ov)
    layers.update(dict.fromkeys(ov, 1))
    return build_scenario(name, raw, description, base_dir, layers)


def _load_raw(path_or_preset, _depth=0):
    files = _preset_files()
    text_name = str(path_or_preset)
    if text_name in files:
        origin, text = f"preset '{text_name}'", files[text_name].read_text()
        base_dir, name = None, text_name
    else:
        path = Path(path_or_preset)
        if not path.suffix and not path.exists():
            raise ScenarioError(f"unknown scenario '{text_name}': not a preset "
                                f"({', '.join(sorted(files))}) nor a TOML file")
        from ..recordings.io import read_text
        text = read_text(path, "scenario", ScenarioError, limit=MAX_SCENARIO_BYTES)
        origin, base_dir, name = str(path), path.parent, path.stem
    doc = read_toml(text, origin)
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
