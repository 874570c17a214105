"""The :class:`Scenario`, a validated set of every key of :data:`~.keys.SCHEMA`, and
:func:`build_scenario`, which makes one from the raw tables of a file, a preset and overrides
(model-dependent defaults resolved, every detector and estimator constraint checked)."""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from .keys import SCHEMA
from .values import coerce_value

__all__ = ["Scenario", "build_scenario", "normalise_overrides", "apply_overrides"]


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

    Parameters
    ----------
    name : str
        The scenario's name (a preset's, or a file's stem).
    values : dict of dict
        ``{section: {key: value}}`` for every key of :data:`SCHEMA`, validated and in SI
        units (each section is also an attribute: ``scenario.plant.mass``).
    description : str, default ""
        One line.
    base_dir : Path, optional
        Directory against which relative paths (``operator.file``) are resolved; default
        None.
    explicit : dict, optional
        ``{section: {key: value}}`` of the keys given (file, base preset and overrides), for
        :meth:`given` and :meth:`with_overrides` (copied); default none.
    layers : dict, optional
        ``"section.key"`` -> where it was given (base presets < the file < each override),
        for :meth:`given`; default none.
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

        Parameters
        ----------
        section : str
            A section of :data:`SCHEMA` (``"contact"``, ``"estimator"`` ...).
        since : str, optional
            A key of that section; default None: every given key.  When that key was not
            given, every given key too.

        Returns
        -------
        set of str
            The keys (without the section).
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
        """A new scenario with ``section__key=value`` or ``{"section.key": value}`` overrides.

        The overrides are applied to the keys this scenario was given and the result is
        validated again (as :func:`load_scenario`); this scenario is left unchanged.

        Parameters
        ----------
        **overrides
            ``section__key=value`` keywords (``plant__mass=0.5``), or ``"section.key"`` keys
            passed as ``**{"plant.mass": 0.5}``; values in the key's SI unit.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            For a key not written ``section.key``, an unknown key or an invalid value.
        """
        raw = copy.deepcopy(self._explicit)
        ov = normalise_overrides(overrides)
        apply_overrides(raw, ov)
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



def normalise_overrides(overrides) -> dict[str, Any]:
    """``{"section.key": value}`` from overrides written ``section__key`` (keyword arguments)
    or ``"section.key"``; a key without either stays as it is (and is refused by
    :func:`apply_overrides`)."""
    out = {}
    for k, v in dict(overrides).items():
        dotted = k if "." in k else k.replace("__", ".", 1)
        out[dotted] = v
    return out


def apply_overrides(raw: dict, overrides: dict[str, Any]) -> None:
    """Set each ``"section.key": value`` of ``overrides`` in the raw tables ``raw`` (in place).

    Raises
    ------
    ScenarioError
        For a key not written ``section.key``, or a section of ``raw`` that is not a table.
    """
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
    """Validate raw scenario tables into a :class:`Scenario`.

    Parameters
    ----------
    name : str
        The scenario's name (a preset's, or a file's stem).
    raw : dict
        ``{section: {key: value}}`` as given (file, base preset and overrides merged).
    description : str
        One line.
    base_dir : Path or None
        Directory against which relative paths (``operator.file``) are resolved.
    layers : dict, optional
        ``"section.key"`` -> where it was given (base presets < the file < each override), for
        :meth:`Scenario.given`.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        For an unknown section or key, a wrong type or value, or a constraint between keys.
    """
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


def _format_allowed(section: str) -> str:
    return ", ".join(SCHEMA[section])
