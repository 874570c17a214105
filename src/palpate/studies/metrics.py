"""Metrics of a sweep: summary fields by dotted path, and named derived metrics.

A metric is one of

- a dotted path into the run's summary (``"estimate.stiffness"``, ``"contact.position_error"``,
  ``"events.0.time"``; a list such as ``"events"`` gives its length), or into the run's scenario
  (``"environment.stiffness"``, or explicitly ``"scenario.environment.stiffness"``);
- a table naming a derived metric: ``relative_error``, ``abs_relative_error``, ``error``,
  ``absolute_error``, ``ratio`` over two operands (each a path, the name of another metric or a
  number); ``count`` of a summary list (optionally of one event ``type``); signal statistics over
  the last ``last`` seconds (``final_mean``, ``final_std``, ``final_rms_error``);
  ``first_crossing`` (first time a logged signal reaches a level); and ``crlb``, the Cramér–Rao
  lower bound on the standard deviation of an estimated parameter.

Paths are checked against :data:`SUMMARY_FIELDS` (and the scenario keys) before any run starts.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..core.simulation.layout import LOG_NAMES
from ..errors import SweepSpecError
from ..scenario.schema import SCHEMA

__all__ = ["Metric", "parse_metrics", "SUMMARY_FIELDS", "DERIVED", "fisher_information",
           "cramer_rao_bound", "evaluate_metrics"]

_EVENT = {"type": None, "time": None, "position": None, "stiffness_before": None,
          "stiffness_after": None, "reduction": None, "reported_time": None}
_PARAMS = {"stiffness": None, "damping": None, "exponent": None}
#: Every field a run's summary can hold (``[dict]``: a list of such dicts).
SUMMARY_FIELDS: dict = {
    "scenario": None, "steps": None, "sample_time": None,
    "contact": {"method": None, "time": None, "position": None, "position_error": None,
                "magnitude_free": None, "magnitude_contact": None,
                "magnitude_free_amplitude": None, "magnitude_contact_amplitude": None,
                "reduction": None, "window_time": None, "declared_time": None},
    "estimate": dict(_PARAMS),
    "estimator": {"method": None, "truth": dict(_PARAMS), "converge_time_2pct": dict(_PARAMS),
                  "final_force_error": None, "final_beta": None, "true_contact_time": None,
                  "force_error": {"rms": None, "max_abs": None}, "std": dict(_PARAMS),
                  "rejected_samples": None, "clamped": None},
    "warnings": None,
    "events": [_EVENT],
    "disturbance": {"master": None, "slave": None},
    "tracking_error": {"rms": None, "max_abs": None},
    "force_error": {"rms": None, "max_abs": None},
    "countermeasure": {"mode": None, "time": None},
    "deformation": {"elastic_stiffness": None},
    "environment": {"permanent_set": None, "max_penetration": None, "yielded": None,
                    "ruptured": None},
    "diverged": {"time": None, "step": None, "signal": None},
}

#: Derived metrics over two operands: ``{name = [a, b]}``.
_BINARY = {
    "relative_error": lambda a, b: (a - b) / b,
    "abs_relative_error": lambda a, b: abs(a - b) / abs(b),
    "error": lambda a, b: a - b,
    "absolute_error": lambda a, b: abs(a - b),
    "ratio": lambda a, b: a / b,
    "less_than": lambda a, b: float(a < b) if not (math.isnan(a) or math.isnan(b)) else math.nan,
}
_SIGNAL_STATS = ("final_mean", "final_std", "final_rms_error")
DERIVED = tuple(_BINARY) + ("count", "missing") + _SIGNAL_STATS + ("first_crossing", "crlb")


def _summary_path_ok(parts: list[str]) -> bool:
    node: Any = SUMMARY_FIELDS
    for p in parts:
        if isinstance(node, list):
            if not p.isdigit():
                return False
            node = node[0]
        elif isinstance(node, dict):
            if p not in node:
                return False
            node = node[p]
        else:
            return False
    return True


def _scenario_path(path: str) -> tuple[str, str] | None:
    p = path[len("scenario."):] if path.startswith("scenario.") else path
    s, dot, k = p.partition(".")
    if dot and s in SCHEMA and k in SCHEMA[s]:
        return s, k
    return None


def path_exists(path: str) -> bool:
    """Whether ``path`` names a summary field or a scenario key."""
    if path.startswith("scenario."):
        return _scenario_path(path) is not None
    return _summary_path_ok(path.split(".")) or _scenario_path(path) is not None


def lookup(path: str, summary: dict, scenario: dict):
    """The value of a path: the summary first, then the scenario (None when absent)."""
    if not path.startswith("scenario."):
        node: Any = summary
        found = True
        for p in path.split("."):
            if isinstance(node, list) and p.isdigit():
                i = int(p)
                if i >= len(node):
                    return None
                node = node[i]
            elif isinstance(node, dict) and p in node:
                node = node[p]
            else:
                found = False
                break
        if found:
            return len(node) if isinstance(node, list) else node
        if _summary_path_ok(path.split(".")) and _scenario_path(path) is None:
            return None
    sk = _scenario_path(path)
    if sk is None:
        return None
    return scenario.get(sk[0], {}).get(sk[1])


def _num(v):
    if v is None or isinstance(v, (str, list, dict)):
        return math.nan
    return float(v)


@dataclasses.dataclass
class Metric:
    """One metric of ``[metrics]``: its name, kind and arguments."""

    name: str
    kind: str                    # "path" or one of DERIVED
    args: list
    options: dict
    needs_signals: bool = False

    def check(self, origin: str, scenario: dict | None) -> None:
        """Raise :class:`SweepSpecError` if a path or signal does not exist."""
        where = f"{origin}: [metrics] '{self.name}'"
        if self.kind in ("path", "missing"):
            if not path_exists(self.args[0]):
                raise SweepSpecError(f"{where}: no summary field or scenario key "
                                     f"'{self.args[0]}' (summary fields: "
                                     f"{', '.join(SUMMARY_FIELDS)})")
        elif self.kind in _SIGNAL_STATS or self.kind == "first_crossing":
            if self.args[0] not in LOG_NAMES:
                raise SweepSpecError(f"{where}: no logged signal '{self.args[0]}' "
                                     f"(signals: {', '.join(LOG_NAMES)})")
        elif self.kind == "crlb":
            if self.args[0] not in ("stiffness", "damping", "exponent"):
                raise SweepSpecError(f"{where}: 'crlb' names a parameter: stiffness, "
                                     f"damping or exponent; got {self.args[0]!r}")
        elif self.kind == "count":
            node = SUMMARY_FIELDS.get(self.args[0])
            if not isinstance(node, list):
                raise SweepSpecError(f"{where}: 'count' needs a summary list (events), got "
                                     f"{self.args[0]!r}")


def parse_metrics(origin: str, table: dict) -> dict[str, Metric]:
    """Parse ``[metrics]``; operands may name earlier or later metrics, paths or numbers."""
    out: dict[str, Metric] = {}
    names = set(table)
    for name, rule in table.items():
        where = f"{origin}: [metrics] '{name}'"
        if isinstance(rule, str):
            out[name] = Metric(name, "path", [rule], {})
            continue
        if not isinstance(rule, dict):
            raise SweepSpecError(f"{where}: expected a summary path or a table naming a "
                                 f"derived metric ({', '.join(DERIVED)}), got {rule!r}")
        kinds = [k for k in rule if k in DERIVED]
        if len(kinds) != 1:
            raise SweepSpecError(f"{where}: give exactly one derived metric of "
                                 f"{', '.join(DERIVED)}; got {', '.join(rule) or 'none'}")
        kind = kinds[0]
        allowed = {kind} | ({"last"} if kind in _SIGNAL_STATS else set()) \
            | ({"type"} if kind == "count" else set()) \
            | ({"relative"} if kind == "crlb" else set())
        extra = [k for k in rule if k not in allowed]
        if extra:
            raise SweepSpecError(f"{where}: unknown option '{extra[0]}' for '{kind}' "
                                 f"(allowed: {', '.join(sorted(allowed))})")
        arg = rule[kind]
        opts = {k: v for k, v in rule.items() if k != kind}
        if kind in _BINARY or kind == "first_crossing" or kind == "final_rms_error":
            if not isinstance(arg, list) or len(arg) != 2 or not all(
                    isinstance(a, (str, int, float)) and not isinstance(a, bool) for a in arg):
                raise SweepSpecError(f"{where}: '{kind}' takes two operands [a, b] (paths, "
                                     f"metric names or numbers), got {arg!r}")
            if kind in ("first_crossing", "final_rms_error") and not isinstance(arg[0], str):
                raise SweepSpecError(f"{where}: '{kind}' needs a signal name first")
            args = list(arg)
        else:
            if not isinstance(arg, str):
                raise SweepSpecError(f"{where}: '{kind}' takes a name, got {arg!r}")
            args = [arg]
        if "last" in opts and (isinstance(opts["last"], bool) or not isinstance(
                opts["last"], (int, float)) or not opts["last"] > 0):
            raise SweepSpecError(f"{where}: 'last' must be a duration > 0 [s], got "
                                 f"{opts['last']!r}")
        if "relative" in opts and not isinstance(opts["relative"], bool):
            raise SweepSpecError(f"{where}: 'relative' must be true or false")
        m = Metric(name, kind, args, opts,
                   needs_signals=kind in _SIGNAL_STATS or kind in ("first_crossing", "crlb"))
        operands = args[1:] if kind in ("first_crossing", "final_rms_error") else \
            (args if kind in _BINARY else [])
        for a in operands:
            if isinstance(a, str) and a not in names and not path_exists(a):
                raise SweepSpecError(f"{where}: operand '{a}' is neither a metric, a summary "
                                     "field nor a scenario key")
            if a == name:
                raise SweepSpecError(f"{where}: refers to itself")
        out[name] = m
    _check_cycles(origin, out)
    return out


def _deps(m: Metric, names) -> list[str]:
    ops = m.args if m.kind in _BINARY else (m.args[1:] if m.kind in ("first_crossing",
                                                                      "final_rms_error") else [])
    return [a for a in ops if isinstance(a, str) and a in names]


def _check_cycles(origin, metrics):
    state = {}

    def visit(n, chain):
        if state.get(n) == 2:
            return
        if state.get(n) == 1:
            raise SweepSpecError(f"{origin}: [metrics] circular definition: "
                                 f"{' -> '.join(chain + [n])}")
        state[n] = 1
        for d in _deps(metrics[n], metrics):
            visit(d, chain + [n])
        state[n] = 2

    for n in metrics:
        visit(n, [])


# --- Cramér–Rao lower bound ---------------------------------------------------------------

def _regressors(sc: dict, signals: dict):
    """Penetration δ [m], its rate δ̇ [m/s] and the contact mask of the logged rows."""
    delta = np.asarray(signals["penetration"])
    v = np.asarray(signals["v_slave_pd"] if sc["controller"]["pseudo_derivative"]
                   else signals["v_slave"])
    mask = (delta > 0) & np.isfinite(delta) & np.isfinite(v)
    return delta[mask], v[mask]


def fisher_information(sc: dict, signals: dict) -> tuple[np.ndarray, list[str]]:
    """Fisher information of the environment parameters from a run's own regressors.

    The force measurement is modelled as f_i = g(δ_i, δ̇_i; θ) + e_i with white Gaussian
    e_i of variance σ_i² = σ_f² + (∂g/∂δ)² q²/12: ``plant.force_noise`` σ_f on the observer's
    force (the simulator adds it there) and the encoder quantisation q =
    ``plant.encoder_resolution`` propagated through the force law's slope. Then
    I = Σ_i J_iᵀ J_i / σ_i², with J the gradient of g at the true parameters: [δ, δ̇] for
    Kelvin-Voigt (3.5), [δⁿ, δⁿδ̇, (k + λδ̇) δⁿ ln δ] for Hunt-Crossley (3.8). The sum runs
    over every sample in contact: the logged rows, each standing for ``simulation.log_every``
    samples.

    Returns
    -------
    I : ndarray, shape (p, p)
        In units of 1/parameter²; all zeros means no contact.
    names : list of str
        The parameters of the rows (stiffness, damping[, exponent]).
    """
    env, pl = sc["environment"], sc["plant"]
    d, dd = _regressors(sc, signals)
    k, lam = env["stiffness"], env["damping"]
    if env["model"] == "hunt-crossley":
        n = env["exponent"]
        dn = d ** n
        J = np.column_stack([dn, dn * dd, (k + lam * dd) * dn * np.log(d)])
        slope = (k + lam * dd) * n * d ** (n - 1.0)
        names = ["stiffness", "damping", "exponent"]
    else:  # Kelvin-Voigt; the elastic law of the elasto-plastic model before yield
        J = np.column_stack([d, dd])
        slope = np.full_like(d, k)
        names = ["stiffness", "damping"]
    var = pl["force_noise"] ** 2 + slope ** 2 * pl["encoder_resolution"] ** 2 / 12.0
    if np.all(var == 0.0):
        return np.full((len(names), len(names)), np.inf), names
    weight = sc["simulation"]["log_every"] / var
    info = (J * weight[:, None]).T @ J
    return 0.5 * (info + info.T), names


def cramer_rao_bound(sc: dict, signals: dict, parameter: str) -> float:
    """Lower bound on the standard deviation of an unbiased estimate of ``parameter``.

    sqrt((I⁻¹)_jj) with I from :func:`fisher_information`; 0 for noise-free data, NaN when
    the run never touched the environment or the information is singular.
    """
    info, names = fisher_information(sc, signals)
    if parameter not in names:  # Kelvin-Voigt's exponent is fixed at 1: known exactly
        return 0.0
    j = names.index(parameter)
    if np.isinf(info).all():
        return 0.0
    if not np.any(info):
        return math.nan
    try:
        cov = np.linalg.inv(info)
    except np.linalg.LinAlgError:
        return math.nan
    v = cov[j, j]
    return math.sqrt(v) if v >= 0 and math.isfinite(v) else math.nan


# --- evaluation (on the worker) -----------------------------------------------------------

def _signal_tail(signals, name, last):
    t = np.asarray(signals["time"])
    x = np.asarray(signals[name])
    if last is None:
        return x
    return x[t >= t[-1] - last] if len(t) else x


def evaluate_metrics(metrics: dict[str, Metric], summary: dict, scenario: dict,
                     signals: dict | None) -> dict:
    """The values of every metric for one run (floats, ints, bools, strings or None)."""
    values: dict = {}

    def operand(a):
        if not isinstance(a, str):
            return float(a)
        if a in metrics:
            return _num(value(a))
        return _num(lookup(a, summary, scenario))

    def value(name):
        if name in values:
            return values[name]
        m = metrics[name]
        with np.errstate(all="ignore"):
            if m.kind == "path":
                v = lookup(m.args[0], summary, scenario)
            elif m.kind in _BINARY:
                a, b = operand(m.args[0]), operand(m.args[1])
                try:
                    v = _BINARY[m.kind](a, b)
                except ZeroDivisionError:
                    v = math.nan
            elif m.kind == "missing":
                v = 1.0 if math.isnan(_num(lookup(m.args[0], summary, scenario))) else 0.0
            elif m.kind == "count":
                items = summary.get(m.args[0]) or []
                t = m.options.get("type")
                v = sum(1 for e in items if t is None or e.get("type") == t)
            elif m.kind == "crlb":
                v = cramer_rao_bound(scenario, signals, m.args[0])
                if m.options.get("relative"):
                    v = v / abs(scenario["environment"][m.args[0]]) \
                        if m.args[0] != "exponent" or scenario["environment"]["model"] \
                        == "hunt-crossley" else 0.0
            elif m.kind == "first_crossing":
                level = operand(m.args[1])
                x = np.asarray(signals[m.args[0]])
                hit = np.flatnonzero(x >= level)
                v = float(signals["time"][hit[0]]) if len(hit) else None
            else:
                x = _signal_tail(signals, m.args[0], m.options.get("last"))
                if m.kind == "final_mean":
                    v = float(np.mean(x)) if len(x) else None
                elif m.kind == "final_std":
                    v = float(np.std(x)) if len(x) else None
                else:
                    ref = operand(m.args[1])
                    v = float(np.sqrt(np.mean((x - ref) ** 2))) if len(x) else None
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        if isinstance(v, np.generic):
            v = v.item()
        values[name] = v
        return v

    try:
        return {name: value(name) for name in metrics}
    finally:
        # ``value`` and ``operand`` refer to each other: a reference cycle that would keep the
        # run's signals and summary alive until the next garbage collection (and the next run
        # would then allocate its log afresh, ~8 % of an appendix-a run)
        del operand, value
