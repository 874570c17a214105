"""Sweep specifications: a base scenario, the keys to vary, how to combine them, the metrics.

A specification is a TOML document (docs/sweep.md)::

    base = "kv-7.4.1"                     # a preset or a scenario TOML (relative to the spec)
    combine = "grid"                      # "grid", "zip", or groups: [["a", "b"], ["c"]]
    [set]                                 # fixed overrides for every run
    "simulation.steps" = 20000
    [vary]
    "environment.stiffness" = [500.0, 1000.0, 2000.0]
    "estimator.initial_stiffness" = { log = [1e2, 1e4], num = 3 }
    "simulation.seed" = { seeds = 2 }     # seeds 0..N-1
    [metrics]
    k = "estimate.stiffness"
    k_err = { relative_error = ["estimate.stiffness", "environment.stiffness"] }

:func:`load_spec` validates everything (every key, range, metric and every run's scenario)
before any run starts, and raises :class:`SweepSpecError` (a
:class:`~palpate.errors.PalpateInputError`: one line, exit code 2 on the command line) naming
the table and key at fault.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
import tomllib
import zlib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError, SweepSpecError
from ..scenario.schema import SCHEMA, Scenario, load_scenario

__all__ = ["SweepSpec", "SweepRun", "SweepSpecError", "load_spec", "studies", "run_id",
           "TOP_LEVEL_KEYS"]

TOP_LEVEL_KEYS = ("description", "base", "combine", "seed", "set", "vary", "metrics", "figure")
#: The pseudo-key ``base`` may be varied over preset names (or scenario files).
BASE_KEY = "base"
_DISTRIBUTIONS = ("linear", "log", "uniform", "log_uniform", "normal", "seeds", "values")


@dataclasses.dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: its index in the spec, the varied values and the scenario's hash.

    The full scenario is rebuilt on demand (:attr:`scenario`), so that a sweep of millions of
    runs holds only their varied values in memory.

    Attributes
    ----------
    index : int
        Position of the run in the expanded spec (the row order of the results table).
    values : dict
        ``{varied key: value}``.
    run_id : str
        Hash of the scenario (:func:`run_id`): the key that makes a sweep resumable.
    name : str
        Name of the base scenario.
    """

    index: int
    values: dict
    run_id: str
    name: str
    base: Scenario = dataclasses.field(repr=False, compare=False)

    @property
    def scenario(self) -> dict:
        """Every key of the run's scenario (:meth:`Scenario.to_dict`): what a worker gets."""
        return _run_scenario(self.base, self.values)[1]


#: Keys whose value changes the defaults of others (scenario._build): a run that varies one
#: of them is built in full; the others are validated key by key and substituted.
_STRUCTURAL = {"environment.model", "operator.profile", "operator.file",
               "operator.start_time", "controller.disturbance_identification_time"}


@functools.lru_cache(maxsize=64)
def _base_dict(base: Scenario) -> dict:
    return base.to_dict()


def _run_scenario(base: Scenario, combo: dict) -> tuple[Scenario | None, dict]:
    overrides = {k: v for k, v in combo.items() if k != BASE_KEY}
    if not _STRUCTURAL.intersection(overrides) and base.operator.profile != "from-file":
        from ..scenario.schema import coerce_value
        d = {s: dict(v) for s, v in _base_dict(base).items()}
        for key, value in overrides.items():
            section, k = key.split(".", 1)
            v = coerce_value(key, SCHEMA[section][k], value)
            if v is None:
                d[section].pop(k, None)
            else:
                d[section][k] = v
        return None, d
    sc = base.with_overrides(**overrides)
    d = sc.to_dict()
    if sc.operator.profile == "from-file" and sc.base_dir is not None:
        f = Path(d["operator"]["file"])
        if not f.is_absolute():
            d["operator"]["file"] = str((sc.base_dir / f).resolve())
    return sc, d


def run_id(scenario: Scenario | dict) -> str:
    """The hash of a scenario's values: 16 hex digits of SHA-256 over its canonical JSON.

    Parameters
    ----------
    scenario : Scenario or dict
        The scenario or its values.
    """
    d = scenario.to_dict() if isinstance(scenario, Scenario) else scenario
    text = json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclasses.dataclass
class SweepSpec:
    """A validated sweep specification.

    Attributes
    ----------
    name, description : str
    base : str
        The base scenario (a preset name or a path).
    varied : list of str
        The varied keys, in the order of ``[vary]`` (one results column each).
    runs : list of SweepRun
        Every run, in order.
    metrics : dict
        ``{name: Metric}`` (:mod:`palpate.studies.metrics`), in the order of ``[metrics]``.
    figures : list of dict
        The ``[[figure]]`` tables (what ``--figures`` draws; automatic when empty).
    source : dict
        The TOML document, as read.
    origin : str
        Where the spec came from (a path or a preset name).
    seed_keys : list of str
        Keys drawn per seed.
    """

    name: str
    description: str
    base: str
    varied: list
    runs: list
    metrics: dict
    figures: list
    source: dict
    origin: str
    seed_keys: list = dataclasses.field(default_factory=list)

    def metrics_fingerprint(self) -> str:
        """A hash of the metric definitions: stored results are reused only under the same."""
        text = json.dumps(self.source.get("metrics", {}), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def column_kinds(self) -> dict:
        """``{varied key: scenario key kind}`` ("float", "int", "bool", "str", ...)."""
        out = {}
        for key in self.varied:
            if key == BASE_KEY:
                out[key] = "str"
            else:
                s, k = key.split(".", 1)
                out[key] = SCHEMA[s][k].kind
        return out


def _err(origin: str, msg: str) -> SweepSpecError:
    return SweepSpecError(f"{origin}: {msg}")


def _study_files() -> dict:
    root = resources.files("palpate.studies") / "presets"
    return {p.name[:-5]: p for p in root.iterdir() if p.name.endswith(".toml")}


def studies() -> dict[str, str]:
    """The preset studies shipped with palpate: ``{name: description}``."""
    return {name: tomllib.loads(p.read_text()).get("description", "")
            for name, p in sorted(_study_files().items())}


def study_text(name: str) -> str:
    """The TOML text of a preset study."""
    files = _study_files()
    if name not in files:
        raise SweepSpecError(f"unknown study '{name}' (studies: {', '.join(sorted(files))})")
    return files[name].read_text()


def _read(spec) -> tuple[dict, str, str, Path | None]:
    """``(document, name, origin, directory)`` of a spec: a study name, a path or a dict."""
    if isinstance(spec, dict):
        return spec, spec.get("name", "sweep"), "sweep spec", None
    files = _study_files()
    text_name = str(spec)
    if text_name in files:
        text, origin, base_dir, name = files[text_name].read_text(), f"study '{text_name}'", \
            None, text_name
    else:
        path = Path(spec)
        if not path.suffix and not path.exists():
            raise SweepSpecError(f"unknown sweep spec '{text_name}': not a study "
                                 f"({', '.join(sorted(files))}) nor a TOML file")
        try:
            text = path.read_text()
        except OSError as exc:
            raise SweepSpecError(f"{path}: cannot read sweep spec: {exc.strerror}") from None
        origin, base_dir, name = str(path), path.parent, path.stem
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepSpecError(f"{origin}: malformed TOML: {exc}") from None
    return doc, name, origin, base_dir


def _check_scenario_key(origin: str, table: str, key: str) -> None:
    if key == BASE_KEY and table == "vary":
        return
    section, dot, name = key.partition(".")
    if not dot or section not in SCHEMA or name not in SCHEMA[section]:
        hint = f"sections: {', '.join(SCHEMA)}" if section not in SCHEMA else \
            f"allowed in [{section}]: {', '.join(SCHEMA[section])}"
        raise _err(origin, f"[{table}] unknown scenario key '{key}' ({hint})")


def _number(origin, where, v, what="a number"):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(origin, f"{where} must be {what}, got {v!r}")
    return float(v)


def _key_seed(default_seed: int, key: str) -> list:
    """A per-key default seed, so that two keys drawn from the same law are independent."""
    return [default_seed, zlib.crc32(key.encode())]


def expand_values(origin: str, key: str, rule: Any, default_seed: int = 0) -> list:
    """The values of one varied key (a list, a range, a distribution or ``seeds``)."""
    where = f"[vary] '{key}'"
    if isinstance(rule, list):
        if not rule:
            raise _err(origin, f"{where}: the list of values is empty")
        return list(rule)
    if not isinstance(rule, dict):
        if isinstance(rule, (int, float, str, bool)):
            return [rule]
        raise _err(origin, f"{where}: expected a list of values or a table "
                   f"({', '.join(_DISTRIBUTIONS)}), got {rule!r}")
    laws = [k for k in rule if k in _DISTRIBUTIONS]
    if len(laws) != 1:
        raise _err(origin, f"{where}: give exactly one of {', '.join(_DISTRIBUTIONS)}, "
                   f"got {', '.join(rule) or 'none'}")
    law = laws[0]
    allowed = {"seeds": {"seeds", "start"}, "values": {"values"},
               "linear": {"linear", "num"}, "log": {"log", "num"}}.get(
                   law, {law, "num", "seed"})
    extra = [k for k in rule if k not in allowed]
    if extra:
        raise _err(origin, f"{where}: unknown option '{extra[0]}' for '{law}' "
                   f"(allowed: {', '.join(sorted(allowed))})")
    if law == "values":
        return expand_values(origin, key, rule["values"], default_seed)
    if law == "seeds":
        n, start = rule["seeds"], rule.get("start", 0)
        for what, v in (("seeds", n), ("start", start)):
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if what == "seeds" else 0):
                raise _err(origin, f"{where}: '{what}' must be an integer >= "
                           f"{1 if what == 'seeds' else 0}, got {v!r}")
        return list(range(start, start + n))
    num = rule.get("num")
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        raise _err(origin, f"{where}: 'num' must be an integer >= 1, got {num!r}")
    pair = rule[law]
    if not isinstance(pair, list) or len(pair) != 2:
        raise _err(origin, f"{where}: '{law}' must be a pair [a, b], got {pair!r}")
    a, b = (_number(origin, f"{where}: '{law}' bounds", v) for v in pair)
    if law in ("log", "log_uniform") and (a <= 0 or b <= 0):
        raise _err(origin, f"{where}: '{law}' bounds must be > 0, got {pair!r}")
    if law in ("linear", "log") and num == 1 and a != b:
        raise _err(origin, f"{where}: a range of num = 1 needs equal bounds, got {pair!r}")
    if law == "uniform" and not a < b or law == "log_uniform" and not a < b:
        raise _err(origin, f"{where}: '{law}' needs a < b, got {pair!r}")
    if law == "normal" and b < 0:
        raise _err(origin, f"{where}: 'normal' is [mean, std] with std >= 0, got {pair!r}")
    if law == "linear":
        return [float(v) for v in np.linspace(a, b, num)]
    if law == "log":
        return [float(v) for v in np.geomspace(a, b, num)]
    seed = rule.get("seed")
    if seed is None:
        seed = _key_seed(default_seed, key)
    elif isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _err(origin, f"{where}: 'seed' must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(seed)
    if law == "uniform":
        x = rng.uniform(a, b, num)
    elif law == "log_uniform":
        x = np.exp(rng.uniform(math.log(a), math.log(b), num))
    else:
        x = rng.normal(a, b, num)
    return [float(v) for v in x]


def _groups(origin: str, combine, keys: list) -> list[list[str]]:
    """The zip groups of ``combine``: keys of a group are zipped, groups are crossed."""
    if combine == "grid":
        return [[k] for k in keys]
    if combine == "zip":
        return [list(keys)] if keys else []
    if not isinstance(combine, list):
        raise _err(origin, f"key 'combine' must be \"grid\", \"zip\" or a list of groups of "
                   f"varied keys, got {combine!r}")
    seen, groups = set(), []
    for g in combine:
        g = [g] if isinstance(g, str) else g
        if not isinstance(g, list) or not g or not all(isinstance(k, str) for k in g):
            raise _err(origin, f"key 'combine': a group must be a list of varied keys, "
                       f"got {g!r}")
        for k in g:
            if k not in keys:
                raise _err(origin, f"key 'combine' names '{k}', which is not in [vary]")
            if k in seen:
                raise _err(origin, f"key 'combine' names '{k}' twice")
            seen.add(k)
        groups.append(g)
    groups += [[k] for k in keys if k not in seen]
    return groups


def _combine(origin, groups, values) -> list[dict]:
    blocks = []
    for g in groups:
        lengths = {k: len(values[k]) for k in g}
        if len(set(lengths.values())) > 1:
            raise _err(origin, "zipped keys must have as many values each, got "
                       + ", ".join(f"'{k}': {n}" for k, n in lengths.items()))
        n = len(values[g[0]])
        blocks.append([{k: values[k][i] for k in g} for i in range(n)])
    runs = []
    for combo in itertools.product(*blocks):
        d = {}
        for part in combo:
            d.update(part)
        runs.append(d)
    return runs


def load_spec(spec) -> SweepSpec:
    """Read and validate a sweep specification, and expand it into runs.

    Parameters
    ----------
    spec : str, Path, dict or SweepSpec
        A study name (:func:`studies`), a TOML file, or the parsed TOML document.

    Returns
    -------
    SweepSpec

    Raises
    ------
    SweepSpecError
        Naming the table and key at fault: an unknown top-level key or scenario key, a bad
        range, zipped keys of unequal lengths, a metric that does not exist, or a run whose
        scenario is invalid.
    """
    from .metrics import parse_metrics
    if isinstance(spec, SweepSpec):
        return spec
    doc, name, origin, spec_dir = _read(spec)
    for k in doc:
        if k not in TOP_LEVEL_KEYS:
            raise _err(origin, f"unknown top-level key '{k}' (allowed: "
                       f"{', '.join(TOP_LEVEL_KEYS)})")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise _err(origin, "key 'description' must be a string")
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _err(origin, f"key 'seed' must be a non-negative integer, got {seed!r}")
    for table in ("set", "vary", "metrics"):
        if not isinstance(doc.get(table, {}), dict):
            raise _err(origin, f"'{table}' must be a table, e.g. [{table}]")
    fixed = doc.get("set", {})
    vary = doc.get("vary", {})
    for key in fixed:
        _check_scenario_key(origin, "set", key)
    for key in vary:
        _check_scenario_key(origin, "vary", key)
        if key in fixed:
            raise _err(origin, f"key '{key}' is both in [set] and in [vary]")
    base = doc.get("base", "appendix-a")
    if not isinstance(base, str):
        raise _err(origin, f"key 'base' must be a preset name or a scenario file, got {base!r}")
    if BASE_KEY in vary and "base" in doc:
        raise _err(origin, "key 'base' is both at the top level and in [vary]")

    @functools.lru_cache(maxsize=None)  # per base name, not per run
    def resolve_base(b):
        p = Path(b)
        if spec_dir is not None and p.suffix and not p.is_absolute():
            p = spec_dir / p
            if p.exists():
                return str(p)
        return b

    values = {k: expand_values(origin, k, rule, seed) for k, rule in vary.items()}
    groups = _groups(origin, doc.get("combine", "grid"), list(vary))
    combos = _combine(origin, groups, values)
    metrics = parse_metrics(origin, doc.get("metrics", {}))
    for m in metrics:
        if m in vary or m in ("status", "error", "run_id"):
            raise _err(origin, f"[metrics] '{m}': the name is taken by a results column")
    figures = doc.get("figure", [])
    if isinstance(figures, dict):
        figures = [figures]
    if not isinstance(figures, list) or not all(isinstance(f, dict) for f in figures):
        raise _err(origin, "'figure' must be a table or an array of tables [[figure]]")
    from .figures import check_figures
    check_figures(origin, figures, list(vary), list(metrics))

    bases: dict[str, Scenario] = {}
    runs, seen = [], {}
    for i, combo in enumerate(combos):
        b = resolve_base(combo.get(BASE_KEY, base))
        if b not in bases:
            try:
                bases[b] = load_scenario(b, dict(fixed))
            except ScenarioError as exc:
                where = "[vary] 'base'" if BASE_KEY in combo else "key 'base' (with [set])"
                raise _err(origin, f"{where}: {exc}") from None
        try:
            sc, d = _run_scenario(bases[b], combo)
        except ScenarioError as exc:
            shown = ", ".join(f"{k}={v!r}" for k, v in combo.items())
            raise _err(origin, f"[vary] run {i} ({shown}): {exc}") from None
        rid = run_id(d)
        if rid in seen:
            raise _err(origin, f"runs {seen[rid]} and {i} have the same scenario (a key is "
                       "varied over equal values, or varies nothing)")
        seen[rid] = i
        runs.append(SweepRun(index=i, values=dict(combo), run_id=rid, name=bases[b].name,
                             base=bases[b]))
    for m in metrics.values():
        m.check(origin, runs[0].scenario if runs else None)
    seed_keys = [k for k in vary if k == "simulation.seed"]
    return SweepSpec(name=name, description=description, base=base, varied=list(vary),
                     runs=runs, metrics=metrics, figures=figures, source=doc, origin=origin,
                     seed_keys=seed_keys)
