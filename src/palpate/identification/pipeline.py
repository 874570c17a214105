"""Identify an environment from a recording: ``palpate.identify(recording, ...)``.

The pipeline (docs/identify.md), one named step each:

1. check the arguments and read the recording (:func:`palpate.recordings.read_recording`) or
   take arrays, in SI units (:mod:`.arguments`; the file is read in a worker thread while the
   estimator is checked, :func:`_read`);
2. detect the force sign per file (the contact force grows with the position,
   docs/contracts.md, "Units and signs") and the sensor's free-motion level (tare); derive the
   velocity unless a column gives it; choose the contact threshold (:mod:`.preprocessing`);
3. run the online part once over the whole recording (:func:`_online`):
   :class:`palpate.identification.streaming.StreamingIdentifier` (velocity from the
   controller's pseudo-derivative unless a column or the Savitzky-Golay option gives it;
   contact at a known position or by a force threshold with back-dated onsets; episodes; one
   estimator of :mod:`palpate.estimation.recursive`);
4. check identifiability on the samples the estimator used: when δⁿ and δⁿδ̇ are (nearly)
   collinear, e.g. at constant-speed compression, the damping cannot be separated from the
   stiffness; then the elastic part is fitted alone and λ (or D) is reported as not
   identifiable (also :func:`_online`);
5. fit the same samples offline with :func:`scipy.optimize.least_squares`
   (:mod:`.offline`, :mod:`palpate.estimation.fitting`), overall and per episode, and
   compare (:func:`_summarise`).

Errors about an argument name the Python parameter (``model=``, ``env_position=``) and list it
in :attr:`PalpateInputError.parameters <palpate.errors.PalpateInputError>`; ``palpate
identify`` shows its flags instead.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .arguments import BackgroundRead, as_recording, check_arguments, parse_range
from .checks import self_checks
from .offline import episode_fit, fit_dict, fit_metrics, offline_fit
from .preprocessing import (contact_threshold, correct_force_sign, derive_velocity,
                            tare_offset)
from .streaming import MODELS, StreamingIdentifier, make_estimator

# names this module defined or imported before its split, still importable from here
from ..errors import PalpateInputError  # noqa: F401
from ..recordings.reader import Recording, read_recording  # noqa: F401
from .._numbers import finite_or_none  # noqa: F401

__all__ = ["identify", "Identification", "IDENTIFIABILITY_LIMIT"]

#: Largest |cosine| between the stiffness and damping regressors (δⁿ, δⁿδ̇) over the used
#: samples for which the damping is reported (above it: condition number > ~4e3).
IDENTIFIABILITY_LIMIT = 0.9995


@dataclass
class Identification:
    """Result of :func:`identify`.

    Attributes
    ----------
    summary : dict
        JSON-ready summary (docs/contracts.md, "Command line"): ``model``, ``method``,
        ``parameters``, ``std``, ``identifiable``, ``contact``, ``fit`` (rmse, nrmse of the
        online parameters on the used samples), ``samples``, ``offline`` (least-squares fit
        and the online-vs-offline difference), ``episodes``, ``warnings``, ``velocity``
        (source), ``force`` (``sign_flipped``, ``offset``), ``sign_flipped``, ``range``,
        ``recording``.
    signals : dict of ndarray
        Per-sample ``time``, ``penetration``, ``velocity``, ``force`` (as the estimator saw
        them: sign-corrected, tared, delay-matched), ``stiffness``, ``damping``, ``exponent``,
        ``std_stiffness``, ``std_damping``, ``std_exponent``, ``f_hat``, ``in_contact``,
        ``contact_position``, ``episode``, ``status``.
    source : dict
        The recording's source (path, sha256, format, columns, scales, units ...).
    options : dict
        The estimator options used.
    offline : FitResult or None
        The offline least-squares fit.
    timings : dict
        Wall time (s) of the steps: ``read``, ``prepare``, ``online``, ``offline``.
    """

    summary: dict
    signals: dict = field(repr=False)
    source: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    offline: object = field(default=None, repr=False)
    timings: dict = field(default_factory=dict, repr=False)

    @property
    def parameters(self) -> dict:
        return self.summary["parameters"]

    def write(self, path, metadata=None):
        """Write the per-sample estimates (and std) as CSV/TSV/Parquet, atomically (with the
        summary as it is now in the Parquet metadata).  Completes the write that
        :func:`identify` started in the background when it was given ``output=path``.

        Parameters
        ----------
        path : str or Path
            Output file (``.parquet``, ``.csv`` or ``.tsv``).  When it is the ``output`` given
            to :func:`identify`, the write started there is completed; any other path
            abandons that write and writes anew.
        metadata : dict, optional
            More entries of the Parquet metadata (stored as JSON under ``palpate``, beside
            ``summary``); default none.

        Returns
        -------
        Path
            The file written.
        """
        from ..recordings.io import write_signals
        meta = {"summary": self.summary, **(metadata or {})}
        pending = self.__dict__.pop("_pending", None)
        if pending is not None:
            if pending.path == Path(path):
                return pending.finish(meta)
            pending.abort()
        return write_signals(path, self.signals, metadata=meta)

    def discard(self):
        """Abandon the write started by :func:`identify` (``output=``), leaving no file."""
        pending = self.__dict__.pop("_pending", None)
        if pending is not None:
            pending.abort()

    def plot(self, ax=None):
        """Force against penetration with the fitted models (see :mod:`palpate.plots`).

        Parameters
        ----------
        ax : matplotlib Axes or sequence of Axes, optional
            Axes to draw into; default: a new figure in the house style.

        Returns
        -------
        matplotlib.figure.Figure
            The figure (:func:`palpate.plots.plot_identification`).
        """
        from ..plots import plot_identification
        return plot_identification(self, ax=ax)


def identify(recording, *, time=None, position=None, force=None, velocity=None,
             position_scale=1.0, force_scale=1.0, model="hc", method=None,
             env_position=None, contact=None, force_threshold=None,
             velocity_method="pseudo-derivative", derivative_cutoff=None, savgol_window=None,
             range=None, force_sign="auto", tare="auto", options=None,
             output=None) -> Identification:
    """Identify stiffness, damping (and Hunt-Crossley exponent) from a recording.

    Parameters
    ----------
    recording : str, Path, Recording, dict or tuple
        A file (then ``time``, ``position``, ``force`` and optionally ``velocity`` name its
        columns, see :func:`palpate.recordings.read_recording`), a
        :class:`~palpate.recordings.Recording`, a dict with ``t``, ``x``, ``f`` (``v``) or a tuple
        ``(t, x, f[, v])`` of arrays in SI units (s, m, N, m/s).
    time, position, force : str or int, optional
        Column specifications of a file (name, 0-based index or MATLAB path, see
        :func:`palpate.recordings.read_recording`): time (s), slave position (m) and contact
        force (N) after unit conversion; needed for a file, ignored for arrays.
    velocity : str or int, optional
        Column of the penetration rate (m/s); default: derived (``velocity_method``).
    position_scale, force_scale : float, default 1.0
        Multiply position (and velocity) and force (after unit conversion).
    model : "hc" or "kv"
        Hunt-Crossley (3.8) or Kelvin-Voigt (3.5).
    method : str, optional
        Online estimator (:data:`palpate.estimation.recursive.ESTIMATORS`); default "gauss-newton"
        (force-domain, unbiased) for HC and "kelvin-voigt" for KV.
    env_position : float, optional
        Known environment position (m); exclusive with ``contact``.
    contact : "threshold", optional
        Force-threshold contact detection (the default when no ``env_position`` is given).
    force_threshold : float, optional
        Contact threshold (N, above the tare); default: the larger of 0.1 N, 6 σ of the
        force noise and 10 % of the 99.5th force percentile.
    velocity_method : "pseudo-derivative" or "savitzky-golay"
        How the velocity is derived when no velocity column is given: the controller's
        causal pseudo-derivative (streamable; default) or the non-causal Savitzky-Golay
        derivative (:func:`scipy.signal.savgol_filter`, cubic, ``savgol_window`` samples,
        default about 20 ms).
    savgol_window : int, optional
        Window of the Savitzky-Golay derivative (samples; odd, >= 5 and at most the number of
        samples); default ``max(5, round(0.02 fs) | 1)``, about 20 ms.
    derivative_cutoff : float, optional
        Pseudo-derivative cutoff (rad/s); default 2π fs / 20.
    range : "DMIN:DMAX" or (float, float), optional
        Only penetrations in [DMIN, DMAX] (m) are used (estimator and fit).
    force_sign : "auto", "keep" or "flip"
        "auto" flips the force when it falls with the position.
    tare : "auto", "none" or float
        Free-motion force level subtracted from the force: "auto" takes the median force over
        the samples farthest from the environment (below ``env_position`` when given, else the
        lowest 2 % of positions).
    options : dict, optional
        Estimator options (strictly checked against the method); ``sample_time`` defaults to
        the recording's median step.
    output : str or Path, optional
        Where :meth:`Identification.write` will write the per-sample estimates: a Parquet
        file is then encoded in a worker thread while the offline fit runs, and
        ``write(output)`` only adds the summary and moves it into place (``discard()``
        abandons it).

    Returns
    -------
    Identification

    Raises
    ------
    PalpateInputError
        Bad recording, column or option (one line naming it).  An error about an argument
        names the parameter as ``name=`` (``"unknown model='maxwell'; allowed: kv, hc"``) and
        lists it in ``err.parameters`` (``("model",)``); errors of the estimator's method and
        options (:func:`~palpate.identification.streaming.make_estimator`) and of the
        recording's columns (:func:`~palpate.recordings.read_recording`) keep the wording of
        their own functions.
    """
    check_arguments(model=model, env_position=env_position, contact=contact,
                    velocity_method=velocity_method, force_sign=force_sign)
    rng_ = parse_range(range)
    opts = dict(options or {})
    laps = _Laps()
    rec = _read(recording, (time, position, force, velocity), position_scale, force_scale,
                model, method, opts)
    laps("read")
    t, x = rec.t, rec.x
    n = t.shape[0]
    fs = float(rec.source.get("sample_rate") or 1.0 / np.median(np.diff(t)))
    dt = 1.0 / fs
    warnings: list[str] = []
    f, flipped = correct_force_sign(x, rec.f, force_sign)
    offset = tare_offset(x, f, tare, env_position)
    f = f - offset
    v, vel = derive_velocity(rec, x, fs, dt, velocity_method, savgol_window, derivative_cutoff)
    thr = contact_threshold(f, env_position, force_threshold)
    prep = _Prepared(flipped=flipped, offset=offset, velocity=vel, threshold=thr,
                     range=rng_, env_position=env_position)
    kw = _identifier_options(model, method, opts, dt, fs, prep)
    laps("prepare")
    online = _online(model, method, kw, (t, x, v, f), rng_, warnings)
    signals = _signals(online, n)
    laps("online")
    pending = None
    if output is not None:
        from ..recordings.io import BackgroundWrite
        pending = BackgroundWrite(output, signals)
    try:  # the results, while the estimates are being written
        summary, offline = _summarise(model, online, prep, rec, warnings)
        laps("offline")
        result = Identification(summary=summary, signals=signals, source=dict(rec.source),
                                options=dict(online.ident.estimator_options), offline=offline,
                                timings=laps.timings)
    except BaseException:
        if pending is not None:
            pending.abort()
        raise
    result._pending = pending
    return result


class _Laps:
    """Wall time (s) of the named steps, each from the end of the one before
    (:attr:`Identification.timings`)."""

    def __init__(self):
        import time as _time
        self._clock = _time.perf_counter
        self._last = self._clock()
        self.timings: dict[str, float] = {}

    def __call__(self, name: str) -> None:
        now = self._clock()
        self.timings[name] = self.timings.get(name, 0.0) + now - self._last
        self._last = now


@dataclass
class _Prepared:
    """What the steps before the online pass decided (:mod:`.preprocessing`)."""

    flipped: bool              # the force's sign was flipped
    offset: float              # tare subtracted from the force [N]
    velocity: dict             # where the velocity comes from (derive_velocity)
    threshold: float           # contact force threshold [N]
    range: tuple | None        # penetration range [m]
    env_position: float | None  # known environment position [m]


@dataclass
class _Online:
    """The online pass: the identifier, its outputs, the samples its estimator used, whether
    only the elastic part was identifiable and the regressors' |cosine|."""

    ident: StreamingIdentifier
    out: dict
    used: np.ndarray
    elastic: bool
    cosine: float | None


def _read(recording, columns, position_scale, force_scale, model, method, opts):
    """The recording, read in a worker thread while this one checks the method and options.

    The CSV/Parquet readers run without the GIL; checking the options loads the compiled
    kernels (numba's start-up, on the first call in a process: then the file is parsed in one
    thread, as pyarrow's pool would take the core numba needs).  Bad options are still
    reported before anything about the file.
    """
    time, position, force, velocity = columns
    starting = "palpate.core.estimation.recursive" not in sys.modules
    reader = BackgroundRead(as_recording, recording, time, position, force, velocity,
                            position_scale, force_scale, not starting)
    try:
        make_estimator(model, method, opts)  # unknown method/option: fail before reading
    except BaseException:
        reader.wait()
        raise
    return reader.result()


def _identifier_options(model, method, opts, dt, fs, prep: _Prepared) -> dict:
    """Keyword arguments of the :class:`StreamingIdentifier`: the estimator's options (its
    ``sample_time`` defaults to the recording's median step ``dt``, s), the contact, the
    covariance's period (about 0.1 s of samples at ``fs``, Hz) and the velocity."""
    est_opts = dict(opts)
    probe = make_estimator(model, method, est_opts)
    if "sample_time" in type(probe)._defaults and "sample_time" not in est_opts:
        est_opts["sample_time"] = dt
    return dict(env_position=prep.env_position, force_threshold=prep.threshold,
                std_every=max(128, int(round(fs / 10.0))),
                velocity="pseudo-derivative", derivative_cutoff=prep.velocity.get("cutoff"),
                penetration_range=prep.range, options=est_opts)


def _online(model, method, kw, samples, rng_, warnings) -> _Online:
    """The online pass over the recording, and again for the elastic part alone when the
    damping is not identifiable (|cosine| of δⁿ and δⁿδ̇ > :data:`IDENTIFIABILITY_LIMIT`);
    the identifier's warnings are appended to ``warnings``."""
    t, x, v, f = samples
    ident = StreamingIdentifier(model, method, **kw)
    out = ident.process(t, x, v, f)
    used = _used_samples(ident, out, rng_)
    elastic = False
    cosine = None
    if used.sum() >= 3:
        d_u, v_u = out["_d"][used], out["velocity"][used]
        n_ref = _exponent_guess(model, d_u, out["force"][used])
        u1 = d_u ** n_ref
        u2 = u1 * v_u
        den = float(np.linalg.norm(u1) * np.linalg.norm(u2))
        cosine = abs(float(u1 @ u2) / den) if den > 0 else 1.0
        if cosine > IDENTIFIABILITY_LIMIT:
            elastic = True
            name = "lambda" if MODELS[model] == "hunt-crossley" else "D"
            warnings.append(f"the excitation cannot separate damping from stiffness (|cos| of "
                            f"the regressors = {cosine:.6f} > {IDENTIFIABILITY_LIMIT}, e.g. "
                            f"constant-speed compression): {name} is not identifiable; the "
                            "elastic part is fitted alone")
            ident = StreamingIdentifier(model, method, elastic_only=True, **kw)
            out = ident.process(t, x, v, f)
            used = _used_samples(ident, out, rng_)
    warnings.extend(ident.warnings)
    return _Online(ident, out, used, elastic, cosine)


def _signals(online: _Online, n: int) -> dict:
    """The per-sample signals of :attr:`Identification.signals` (no damping when only the
    elastic part was identifiable)."""
    out = online.out
    signals = {k: out[k] for k in ("time", "penetration", "velocity", "force", "stiffness",
                                   "damping", "exponent", "std_stiffness", "std_damping",
                                   "std_exponent", "f_hat", "contact_position")}
    signals["in_contact"] = out["in_contact"].astype(np.int8)
    signals["episode"] = out["episode"]
    signals["status"] = out["status"]
    if online.elastic:
        signals["damping"] = np.full(n, math.nan)
        signals["std_damping"] = np.full(n, math.nan)
    return signals


def _summarise(model, online: _Online, prep: _Prepared, rec, warnings):
    """The summary of :attr:`Identification.summary` (warnings about the exponent's bounds and
    missing contacts added) and the offline fit of the used samples (None below 3)."""
    ident, out, used, elastic = online.ident, online.out, online.used, online.elastic
    thr, offset, env_position = prep.threshold, prep.offset, prep.env_position
    cosine, vel, flipped, rng_ = online.cosine, prep.velocity, prep.flipped, prep.range
    nused = int(used.sum())
    mname = MODELS[model]
    params = ident.parameters if nused > 0 else {"stiffness": None, "damping": None,
                                                 "exponent": None}
    stds = ident.std if nused > 0 else {"stiffness": None, "damping": None, "exponent": None}
    if elastic:
        params["damping"] = None
        stds["damping"] = None
    if mname == "kelvin-voigt" and params["exponent"] is not None:
        stds["exponent"] = 0.0
    eo = ident.estimator.options
    lo_n, hi_n = eo.get("min_exponent"), eo.get("max_exponent")
    exponent_on_bound = (params.get("exponent") is not None and mname == "hunt-crossley"
                         and lo_n is not None
                         and (params["exponent"] <= lo_n or params["exponent"] >= hi_n))
    if exponent_on_bound:
        warnings.append(f"the exponent {params['exponent']:.6g} is at the bound of the "
                        f"estimator's range [{lo_n}, {hi_n}] (options min_exponent, "
                        "max_exponent)")
    clamped = tuple(getattr(ident.estimator, "clamped", ())) if nused > 0 else ()
    for name in clamped:
        if name != "exponent" or not exponent_on_bound:  # (said above, with its range)
            warnings.append(f"the {name} ends on a bound of the estimator (its reported value "
                            "is the bound, not an estimate: options max_damping_ratio, "
                            "min_exponent, max_exponent)")
    if not ident.episodes:
        warnings.append("no contact found in the recording (force never reached the threshold "
                        f"{thr:.6g} N" + (" above the tare" if offset else "") + ")"
                        if env_position is None else "no contact found: the position never "
                        f"exceeds env_position={env_position} m")
    elif nused < 3:
        warnings.append(f"only {nused} samples were used by the estimator: no estimate")
        params = {"stiffness": None, "damping": None, "exponent": None}
    offline, fit = None, {"rmse": None, "nrmse": None}
    d_all, v_all, f_all = out["_d"], out["velocity"], out["force"]
    if nused >= 3:
        du, vu, fu = d_all[used], v_all[used], f_all[used]
        offline = offline_fit(mname, du, vu, fu, elastic)
        if params["stiffness"] is not None:
            fit = fit_metrics(mname, params, du, vu, fu)
    episodes = _episodes(mname, online)
    first = ident.episodes[0] if ident.episodes else None
    summary = {
        "model": mname,
        "method": ident.method,
        "parameters": params,
        "std": stds,
        "identifiable": {"stiffness": nused >= 3, "damping": (nused >= 3 and not elastic),
                         "exponent": nused >= 3},
        "regressor_cosine": cosine,
        "contact": {"method": "known" if env_position is not None else "threshold",
                    "time": first["onset_time"] if first else None,
                    "position": first["contact_position"] if first else None,
                    "force_threshold": thr if env_position is None else None,
                    "episodes": len(ident.episodes)},
        "fit": fit,
        "samples": nused,
        "offline": None,
        "episodes": episodes,
        "warnings": warnings,
        "clamped": list(clamped),
        "velocity": vel,
        "velocity_source": vel["source"],
        "force": {"sign_flipped": flipped, "offset": offset},
        "sign_flipped": flipped,
        "range": list(rng_) if rng_ else None,
        "recording": {k: rec.source.get(k) for k in ("path", "sha256", "format", "columns",
                                                      "scales", "sample_rate", "duration")},
    }
    if offline is not None:
        od = fit_dict(offline, elastic)
        od["difference"] = {k: (None if params.get(k) is None or od["parameters"].get(k) in
                                (None, 0.0) else (params[k] - od["parameters"][k])
                                / abs(od["parameters"][k]))
                            for k in ("stiffness", "damping", "exponent")}
        summary["offline"] = od
    found, summary["suspect"] = self_checks(summary)
    warnings.extend(found)
    for name in clamped:
        summary["suspect"].setdefault(name, []).append("bound")
    return summary, offline


def _episodes(mname, online: _Online) -> list:
    """Per episode: its times, contact position and used samples, the online parameters at
    its end and the offline fit of its own samples (:func:`.offline.episode_fit`, from 10
    samples)."""
    ident, out, used, elastic = online.ident, online.out, online.used, online.elastic
    d_all, v_all, f_all = out["_d"], out["velocity"], out["force"]
    episodes = []
    for e, (a, b) in zip(ident.episodes, out["_ranges"]):
        m = used[a:b] & (out["_episode"][a:b] == e["index"])
        ep = {"index": e["index"], "onset_time": e["onset_time"],
              "declared_time": e["declared_time"], "end_time": e["end_time"],
              "contact_position": e["contact_position"], "samples": int(m.sum()),
              "online": e.get("online") or (ident.parameters if e["end_time"] is None
                                           else None)}
        if elastic and ep["online"]:
            ep["online"] = {**ep["online"], "damping": None}
        if m.sum() >= 10:
            try:
                ep["offline"] = episode_fit(mname, d_all[a:b][m], v_all[a:b][m],
                                            f_all[a:b][m], elastic)
            except ValueError:
                ep["offline"] = None
        else:
            ep["offline"] = None
        episodes.append(ep)
    return episodes


def _used_samples(ident, out, rng_):
    """Samples the estimator saw (replayed onsets included), with δ and the episode index
    stored in ``out["_d"]``, ``out["_episode"]``; returns the gate mask."""
    n = out["time"].shape[0]
    d = np.zeros(n)
    ep = np.full(n, -1)
    t = out["time"]
    ranges = []
    for e in ident.episodes:
        a = int(np.searchsorted(t, e["onset_time"], "left"))
        b = n if e["end_time"] is None else int(np.searchsorted(t, e["end_time"], "left"))
        ranges.append((a, b))
        if ident.env_position is not None:
            sel = out["episode"][a:b] == e["index"]
            d[a:b] = np.where(sel, out["penetration"][a:b], d[a:b])
            ep[a:b] = np.where(sel, e["index"], ep[a:b])
        else:
            d[a:b] = np.maximum(out["position"][a:b] - e["contact_position"], 0.0)
            ep[a:b] = e["index"]
    o = ident.estimator.options
    mask = (ep >= 0) & (d > float(o.get("min_penetration") or 0.0)) \
        & (out["force"] > float(o.get("min_force") or 0.0))
    if rng_ is not None:
        mask &= (d >= rng_[0]) & (d <= rng_[1])
    out["_d"] = d
    out["_episode"] = ep
    out["_ranges"] = ranges
    return mask


def _exponent_guess(model, d, f):
    """An exponent n for the identifiability check: 1 for Kelvin-Voigt, else the slope of
    log F over log δ on the samples where both are positive, clipped to [0.5, 5]."""
    if MODELS[model] == "kelvin-voigt":
        return 1.0
    ok = (d > 0) & (f > 0)
    if ok.sum() < 3 or np.ptp(np.log(d[ok])) == 0:
        return 1.0
    return float(np.clip(np.polyfit(np.log(d[ok]), np.log(f[ok]), 1)[0], 0.5, 5.0))
