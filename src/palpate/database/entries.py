"""What an entry of the haptic database holds, and how one is made from an identification or a
simulated run.

An :class:`Entry` is an identified environment (model, parameters, their covariance, the
penetration and velocity range over which they were identified, the contact, the fit quality,
method and options) together with a description of its source (:attr:`Entry.source`) and the
sha256 of its per-sample signals (a Parquet file in the database's signal folder).
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import math

import numpy as np

from ..errors import PalpateInputError
from .._numbers import finite_or_none

__all__ = ["Entry", "PARAMETERS", "MODELS", "entry_from_identification", "entry_from_run",
           "identification_of_run", "rfob_regressors"]

#: Parameter order of every covariance matrix: stiffness, damping, exponent.
PARAMETERS = ("stiffness", "damping", "exponent")
MODELS = ("kelvin-voigt", "hunt-crossley")
_MODEL_ALIASES = {"kv": "kelvin-voigt", "hc": "hunt-crossley", "kelvin-voigt": "kelvin-voigt",
                  "hunt-crossley": "hunt-crossley"}


@dataclasses.dataclass
class Entry:
    """An identified environment as stored in the database.

    Attributes
    ----------
    id : int or None
        Database id (None before it is stored).
    name : str
    tags : tuple of str
    model : str
        "kelvin-voigt" (3.5) or "hunt-crossley" (3.8).
    method : str
        Identification method (estimator or offline fit).
    parameters : dict
        ``stiffness`` (N/m or N/m^n), ``damping`` (N s/m or N s/m^(n+1)), ``exponent`` (-).
    std : dict
        Standard deviations of the parameters (NaN where unknown).
    covariance : ndarray, shape (3, 3)
        Covariance of (stiffness, damping, exponent); symmetric, exponent row/column 0 for KV.
    penetration_range, velocity_range : tuple of float
        Range of the penetration δ [m] and its rate δ̇ [m/s] the parameters were identified on.
    force_max : float
        Largest contact force of the identification data [N].
    contact : dict
        ``time`` [s] and ``position`` [m] of the contact (penetration reference).
    fit : dict
        ``rmse`` [N] and ``nrmse`` [-] of the model force against the data.
    samples : int
    options : dict
        Method and estimator options.
    offline : dict or None
        The offline least-squares reference fit, when one was made.
    identifiable : dict
        Per parameter: True when it was identified (finite std below the value's magnitude).
    warnings : list of str
    summary : dict
        The identification's (or run's) complete JSON summary.
    source : dict
        ``kind`` ("recording" or "simulation"), ``sha256``, ``path``, ``format``, ``columns``,
        ``scales``, ``sample_rate`` [Hz], ``duration`` [s], ``units``, ``scenario`` (simulated
        runs), ``signals_sha256`` (a simulated run's own signals).
    signals_sha256 : str
        sha256 of the Parquet file holding the per-sample signals and estimates.
    signals_rows : int
    palpate_version, created_at : str
    """

    name: str
    model: str
    method: str
    parameters: dict
    std: dict
    covariance: np.ndarray
    penetration_range: tuple
    velocity_range: tuple
    force_max: float | None = None
    contact: dict = dataclasses.field(default_factory=dict)
    fit: dict = dataclasses.field(default_factory=dict)
    samples: int | None = None
    options: dict = dataclasses.field(default_factory=dict)
    offline: dict | None = None
    identifiable: dict = dataclasses.field(default_factory=dict)
    warnings: list = dataclasses.field(default_factory=list)
    summary: dict = dataclasses.field(default_factory=dict)
    source: dict = dataclasses.field(default_factory=dict)
    tags: tuple = ()
    id: int | None = None
    signals_sha256: str | None = None
    signals_rows: int | None = None
    palpate_version: str | None = None
    created_at: str | None = None

    def environment_model(self, clip: bool = True):
        """The stored model as a :mod:`palpate.models` object (force in N).

        Parameters
        ----------
        clip : bool
            Clip the tensile force, as :class:`palpate.models.KelvinVoigt` does.
        """
        from ..models import HuntCrossley, KelvinVoigt
        p = self.parameters
        if self.model == "kelvin-voigt":
            return KelvinVoigt(stiffness=p["stiffness"], damping=max(p["damping"], 0.0))
        return HuntCrossley(stiffness=p["stiffness"], damping=max(p["damping"], 0.0),
                            exponent=p["exponent"])

    def brief(self) -> dict:
        """The fields of ``palpate db list --json``."""
        return {"id": self.id, "name": self.name, "model": self.model,
                "parameters": dict(self.parameters), "tags": list(self.tags),
                "source": self.source.get("kind"), "created_at": self.created_at}

    def to_json(self) -> dict:
        """Every field as JSON-ready values (``palpate db show --json``)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return json_ready(out)


def json_ready(o):
    if isinstance(o, dict):
        return {k: json_ready(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [json_ready(v) for v in o]
    if isinstance(o, (np.floating, float)):
        return finite_or_none(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return json_ready(o.tolist())
    return o


def _num(x, default=math.nan) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return default
    return v


def _model_name(name) -> str:
    m = _MODEL_ALIASES.get(str(name).lower())
    if m is None:
        raise PalpateInputError(f"model {name!r} cannot be stored; allowed: "
                                + ", ".join(MODELS))
    return m


def _covariance(model, std, cov=None) -> np.ndarray:
    """A symmetric 3x3 covariance over PARAMETERS, from a full matrix or the std alone."""
    c = np.zeros((3, 3))
    if cov is not None:
        cov = np.asarray(cov, dtype=float)
        k = cov.shape[0]
        if cov.ndim == 2 and cov.shape == (k, k) and k in (2, 3):
            c[:k, :k] = cov  # (stiffness, damping[, exponent]) as the fits order them
    if not np.isfinite(c).all() or not c.any():
        c = np.diag([_num(std.get(p), 0.0) ** 2 for p in PARAMETERS])
    c = np.where(np.isfinite(c), c, 0.0)
    c = 0.5 * (c + c.T)
    if model == "kelvin-voigt":
        c[2, :] = c[:, 2] = 0.0
    return c


def _identifiable(parameters, std, flags=None, model="hunt-crossley") -> dict:
    out = {}
    for p in PARAMETERS:
        if model == "kelvin-voigt" and p == "exponent":
            out[p] = True
            continue
        v, s = _num(parameters.get(p)), _num(std.get(p))
        ok = math.isfinite(v) and math.isfinite(s) and s < abs(v)
        if flags is not None and p in flags and flags[p] is not None:
            ok = ok and bool(flags[p])
        out[p] = bool(ok)
    return out


def _range(x, lo_pct=1.0, hi_pct=99.0):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (0.0, 0.0)
    return (float(np.percentile(x, lo_pct)), float(np.percentile(x, hi_pct)))


def _pick(signals: dict, names):
    for n in names:
        if n in signals:
            return np.asarray(signals[n], dtype=float)
    return None


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="microseconds")


def _finalise(entry: Entry, signals: dict) -> Entry:
    from .._version import __version__
    p = entry.parameters
    for key in PARAMETERS:
        if not math.isfinite(_num(p.get(key))):
            raise PalpateInputError(f"cannot store {entry.name!r}: parameter {key} is not "
                                    "finite (nothing was identified)")
    if not p["stiffness"] > 0:
        raise PalpateInputError(f"cannot store {entry.name!r}: stiffness "
                                f"{p['stiffness']:g} is not positive")
    entry.palpate_version = __version__
    entry.created_at = _now()
    entry.tags = tuple(dict.fromkeys(str(t) for t in entry.tags))
    for t in entry.tags:
        if not t.strip():
            raise PalpateInputError("--tag: a tag must not be empty")
    if not entry.name.strip():
        raise PalpateInputError("--name: a name must not be empty")
    if entry.name.strip().isdigit():
        raise PalpateInputError(f"--name {entry.name!r}: a name must not be all digits (it "
                                "would read as an entry id)")
    if not entry.identifiable.get("damping", True):
        entry.warnings = list(entry.warnings) + [
            f"damping not identifiable: stored as {p['damping']:.6g} (the elastic part is what "
            "was identified)"]
    return entry


def entry_from_identification(ident, name: str | None = None, tags=()) -> tuple[Entry, dict]:
    """An entry from a :class:`palpate.identification.Identification` (``.summary``,
    ``.signals``, ``.source``, ``.options``, ``.offline``); returns ``(entry, signals)``.

    The parameters are the identification's; a damping that was not identifiable (``None``:
    the elastic part was fitted alone) is stored as 0 and flagged.  The covariance is the
    offline least-squares covariance σ² (JᵀJ)⁻¹ on the same samples when there is one (it
    keeps the strong k-n correlation of a power law), else the diagonal of the std.

    Parameters
    ----------
    ident : palpate.identification.Identification
        The result of :func:`palpate.identify`.
    name : str, optional
        Entry name; default: the recording's or scenario's.
    tags : sequence of str
        Tags of the entry.
    """
    s = dict(ident.summary)
    model = _model_name(s.get("model"))
    raw = s.get("parameters") or {}
    par = {k: _num(raw.get(k)) for k in PARAMETERS}
    warnings = list(s.get("warnings") or [])
    flags = dict(s.get("identifiable") or {})
    if model == "kelvin-voigt":
        par["exponent"] = 1.0
    if raw.get("damping") is None and math.isfinite(par["stiffness"]):
        par["damping"] = 0.0
        flags["damping"] = False
    std = {k: _num((s.get("std") or {}).get(k)) for k in PARAMETERS}
    if model == "kelvin-voigt":
        std["exponent"] = 0.0
    cov = _fit_covariance(getattr(ident, "offline", None))
    if cov is not None:
        for i, k in enumerate(PARAMETERS):
            if not math.isfinite(std[k]) and cov[i, i] > 0:
                std[k] = math.sqrt(cov[i, i])
    signals = {k: np.asarray(v) for k, v in dict(ident.signals).items()}
    src = dict(getattr(ident, "source", None) or {})
    source = {"kind": "recording", "sha256": src.get("sha256"), "path": _str(src.get("path")),
              "format": src.get("format"), "columns": src.get("columns"),
              "scales": src.get("scales"), "sample_rate": src.get("sample_rate"),
              "duration": src.get("duration"), "units": src.get("units"), "scenario": None,
              "signals_sha256": None}
    run_meta = _run_metadata(source)
    if run_meta is not None:  # a simulated run written by 'palpate simulate -o RUN.parquet'
        source["kind"] = "simulation"
        source["scenario"] = run_meta.get("scenario")
    if not source["sha256"]:
        raise PalpateInputError("identification has no source sha256: cannot store it")
    delta = _pick(signals, ("penetration", "delta"))
    vel = _pick(signals, ("velocity", "penetration_rate", "delta_dot", "v"))
    force = _pick(signals, ("force", "f", "f_contact"))
    if delta is None:
        raise PalpateInputError("identification has no penetration signal: cannot store it")
    used = np.isfinite(delta) & (delta > 0)
    for key in ("in_contact", "contact", "used"):
        if key in signals:
            used &= np.asarray(signals[key]) != 0
            break
    lim = s.get("range")
    if isinstance(lim, (list, tuple)) and len(lim) == 2:
        used &= (delta >= _num(lim[0], -math.inf)) & (delta <= _num(lim[1], math.inf))
    if not used.any():
        raise PalpateInputError("identification used no sample in contact: nothing to store")
    prange = (0.0, float(np.max(delta[used])))
    vrange = _range(vel[used]) if vel is not None else (0.0, 0.0)
    fmax = float(np.nanmax(force[used])) if force is not None else None
    contact = s.get("contact") or {}
    fit = s.get("fit") or {}
    entry = Entry(
        name=name or _default_name(source), model=model, method=str(s.get("method")),
        parameters=par, std=std, covariance=_covariance(model, std, cov),
        penetration_range=prange, velocity_range=tuple(vrange), force_max=fmax,
        contact={"time": _opt(contact.get("time")), "position": _opt(contact.get("position"))},
        fit={"rmse": _opt(fit.get("rmse")), "nrmse": _opt(fit.get("nrmse"))},
        samples=s.get("samples"), options=dict(getattr(ident, "options", None) or {}),
        offline=s.get("offline"), identifiable=_identifiable(par, std, flags, model),
        warnings=warnings, summary=s, source=source, tags=tuple(tags))
    return _finalise(entry, signals), signals


def _fit_covariance(fit):
    """A FitResult's covariance mapped onto PARAMETERS (its first names are the fitted ones)."""
    if fit is None or getattr(fit, "covariance", None) is None:
        return None
    c = np.asarray(fit.covariance, dtype=float)
    names = list(fit.parameters)[:c.shape[0]]
    if c.ndim != 2 or not np.isfinite(c).all() or any(n not in PARAMETERS for n in names):
        return None
    out = np.zeros((3, 3))
    idx = [PARAMETERS.index(n) for n in names]
    out[np.ix_(idx, idx)] = c
    return out


def _summary_range(s, key):
    r = (s.get("range") or {}).get(key) if isinstance(s.get("range"), dict) else None
    if r is None:
        return None
    if isinstance(r, dict):
        r = (r.get("min"), r.get("max"))
    lo, hi = _num(r[0]), _num(r[1])
    return (lo, hi) if math.isfinite(lo) and math.isfinite(hi) and hi >= lo else None


def _run_metadata(source):
    path = source.get("path")
    if not path or str(source.get("format", "")).lower() not in ("parquet", "pq"):
        return None
    try:
        import pyarrow.parquet as pq
        # the schema's pairs (write_signals) and the footer's (SignalWriter, which
        # 'palpate simulate -o' streams through and which adds them at close)
        meta = dict(pq.read_schema(path).metadata or {})
        meta.update(pq.read_metadata(path).metadata or {})
    except Exception:  # noqa: BLE001 - a recording that is not a palpate run
        return None
    if b"palpate" not in meta:
        return None
    import json
    md = json.loads(meta[b"palpate"])
    return md if isinstance(md, dict) and "scenario" in md else None


def _str(x):
    return None if x is None else str(x)


def _opt(x):
    return finite_or_none(_num(x))


def _default_name(source) -> str:
    from pathlib import Path
    if source.get("path"):
        return Path(source["path"]).stem
    return "entry"


def rfob_regressors(sc, s):
    """The slave's RFOB force and the regressors that it responds to, at the logging rate.

    The RFOB (figure 2.6) low-passes the environment force with a forward-Euler pole at every
    step T; the force of step i reaches it one step late (it enters the plant at the next
    step).  Seen every ``count = log_every`` steps, logged row k is therefore
    ``y_k = c y_(k-1) + sum_j w_j F(step count (k-1) + j - 1)``, with ``c = (1 - g)^count``,
    ``w_j = g (1 - g)^(count-1-j)``, ``g = dob_cutoff T``.  :mod:`palpate.estimation.fitting`
    models it as ``y_k = c y_(k-1) + (1 - c) F_(k-1)``, which holds when the regressors
    (penetration and velocity) are taken at the weights' centroid, ``theta = (sum_j w_j j / sum_j
    w_j - 1)
    / count`` of a logging interval after row k-1 (0.40 for the listing's 600 rad/s, 0.1 ms,
    10 steps); they are interpolated there linearly.  The RFOB's inertia residual
    (``Mn (1/Gpd - 1.5 T) d(a_pd)/dt`` through the same low-pass, see
    :meth:`palpate.simulation.online.OnlinePipeline._compensated`) is removed from the force, from
    the logged ``a_slave_pd``.  Without the two, hc-7.4.2's lambda = 1e3 comes out as 2600;
    with them, within 0.1 %.

    Returns
    -------
    x, v, f : ndarray
        Penetration [m], pseudo-derivative velocity [m/s] at the centroid, compensated RFOB
        force [N], one per logged row.
    a : float
        The RFOB's pole step at the logging rate, ``1 - c`` (observer cutoff ``a / dt``).
    dt : float
        Logging interval [s].
    """
    count, T = sc.simulation.log_every, sc.simulation.sample_time
    g = sc.controller.dob_cutoff * T
    a = 1.0 - (1.0 - g) ** count
    dt = count * T
    w = g * (1.0 - g) ** (count - 1 - np.arange(count))
    theta = (float(np.sum(w * np.arange(count)) / np.sum(w)) - 1.0) / count
    rows = np.arange(len(s["penetration"]), dtype=float)
    x = np.interp(rows + theta, rows, np.asarray(s["penetration"], dtype=float))
    v = np.interp(rows + theta, rows, np.asarray(s["v_slave_pd"], dtype=float))
    f = np.asarray(s["f_slave_rfob"], dtype=float)
    if sc.controller.pseudo_derivative and "a_slave_pd" in s:
        a_pd = np.asarray(s["a_slave_pd"], dtype=float)
        coef = sc.plant.mass * (1.0 / sc.controller.derivative_cutoff - 1.5 * T)
        du = coef * np.diff(a_pd, prepend=a_pd[:1]) / dt
        from ..core.filters import observer_lowpass
        # y_k = y_(k-1) + a (u_(k-1) - y_(k-1)), y_0 = 0: the RFOB's pole at the logging rate
        y = np.empty((du.size, 1))
        observer_lowpass(du.reshape(-1, 1), a, np.zeros(1), y)
        f = f - y[:, 0]
    return x, v, f, a, dt


def identification_of_run(run):
    """Identify the environment of a simulated run from the run's own logged signals.

    The loop's online estimate need not have converged (``hc-7.4.2`` ends far from the truth),
    so the stored parameters are the offline least-squares fit
    (:mod:`palpate.estimation.fitting`) of the slave's RFOB force on the penetration and the
    pseudo-derivative velocity over the contact, fitted through the RFOB's low-pass at the
    logging rate (:func:`rfob_regressors`).  The online estimate is kept in the summary under
    ``online``.

    Returns
    -------
    model : str
    fit : palpate.estimation.fitting.FitResult
    used : ndarray of bool
        The logged rows in contact.
    info : dict
        ``contact`` (time, position), ``cutoff`` (rad/s), ``sample_time`` (s).
    """
    from ..estimation import fitting
    sc, s = run.scenario, run.signals
    kv_methods = ("kelvin-voigt",)
    model = "kelvin-voigt" if sc.estimator.method in kv_methods else "hunt-crossley"
    delta = np.asarray(s["penetration"], dtype=float)
    used = delta > 0
    if used.sum() < 10:
        raise PalpateInputError(f"run {sc.name!r}: fewer than 10 logged samples in contact; "
                                "nothing to store")
    first = int(np.argmax(used))
    start = max(first - 5, 0)
    x, v, f, a, dt = rfob_regressors(sc, s)
    args = (x[start:], v[start:], f[start:])
    try:
        if model == "kelvin-voigt":
            fit = fitting.fit_kelvin_voigt(*args, observer_cutoff=a / dt, sample_time=dt)
        else:
            fit = fitting.fit_hunt_crossley(*args, observer_cutoff=a / dt, sample_time=dt)
    except ValueError as exc:
        raise PalpateInputError(f"run {sc.name!r}: cannot identify the environment: {exc}") \
            from None
    x_ref = np.asarray(s["x_slave"]) - delta
    info = {"contact": {"time": float(s["time"][first]),
                        "position": float(np.median(x_ref[used]))},
            "cutoff": a / dt, "sample_time": dt}
    return model, fit, used, info


def entry_from_run(run, name: str | None = None, tags=(), run_sha256: str | None = None,
                   path=None) -> tuple[Entry, dict]:
    """An entry from a simulated :class:`palpate.simulation.Run`; returns ``(entry, signals)``.

    The environment is identified from the run's own signals (:func:`identification_of_run`).
    The entry's signals are the run's logged signals; the source is the simulated run (its
    scenario, sample rate and duration; ``run_sha256`` is filled in by the store).

    Parameters
    ----------
    run : palpate.simulation.Run
        The simulated run.
    name : str, optional
        Entry name; default: the recording's or scenario's.
    tags : sequence of str
        Tags of the entry.
    run_sha256 : str, optional
        sha256 of the run's file, when it was written.
    path : str or Path, optional
        That file.
    """
    model, fit, used, info = identification_of_run(run)
    sc, s = run.scenario, run.signals
    par = dict(fit.parameters)
    std = dict(fit.std)
    if model == "kelvin-voigt":
        par["exponent"], std["exponent"] = 1.0, 0.0
    cov = _fit_covariance(fit)
    delta = np.asarray(s["penetration"])[used]
    vel = np.asarray(s["v_slave_pd"])[used]
    dt = sc.simulation.log_every * sc.simulation.sample_time
    t = np.asarray(s["time"])
    summary = dict(run.summary)
    summary["online"] = summary.get("estimate")
    source = {"kind": "simulation", "sha256": run_sha256, "path": _str(path),
              "format": "palpate-run", "columns": list(s), "scales": None,
              "sample_rate": 1.0 / dt, "duration": float(t[-1] - t[0]) if t.size else 0.0,
              "units": "SI", "scenario": sc.to_dict(), "signals_sha256": None}
    entry = Entry(
        name=name or sc.name, model=model, method="least-squares",
        parameters=par, std=std, covariance=_covariance(model, std, cov),
        penetration_range=(0.0, float(delta.max())), velocity_range=_range(vel),
        force_max=float(np.max(np.asarray(s["f_slave_rfob"])[used])),
        contact=info["contact"], fit={"rmse": fit.rmse, "nrmse": fit.nrmse},
        samples=fit.samples,
        options={"force": "f_slave_rfob", "penetration": "penetration",
                 "velocity": "v_slave_pd", "observer_cutoff": info["cutoff"],
                 "sample_time": info["sample_time"], "online_method": sc.estimator.method},
        offline={"parameters": par, "std": std, "rmse": fit.rmse, "nrmse": fit.nrmse,
                 "success": fit.success},
        identifiable=_identifiable(par, std, None, model), warnings=[], summary=summary,
        source=source, tags=tuple(tags))
    return _finalise(entry, s), dict(s)
