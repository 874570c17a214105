"""Identify an environment from a recording: ``palpate.identify(recording, ...)``.

The pipeline (docs/identify.md):

1. read the recording (:func:`palpate.recordings.read_recording`) or take arrays, in SI units;
2. detect the force sign per file (the contact force grows with the position, design.md §2)
   and the sensor's free-motion level (tare);
3. run the online part once over the whole recording: :class:`palpate.identification.streaming.
   StreamingIdentifier` (velocity from the controller's pseudo-derivative unless a column or
   the Savitzky-Golay option gives it; contact at a known position or by a force threshold
   with back-dated onsets; episodes; one estimator of :mod:`palpate.estimation.recursive`);
4. check identifiability on the samples the estimator used: when δⁿ and δⁿδ̇ are (nearly)
   collinear, e.g. at constant-speed compression, the damping cannot be separated from the
   stiffness; then the elastic part is fitted alone and λ (or D) is reported as not
   identifiable;
5. fit the same samples offline with :func:`scipy.optimize.least_squares`
   (:mod:`palpate.estimation.fitting`), overall and per episode, and compare.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import PalpateInputError
from ..recordings.reader import Recording, read_recording
from .streaming import MODELS, StreamingIdentifier, make_estimator
from .._numbers import finite_or_none

__all__ = ["identify", "Identification", "IDENTIFIABILITY_LIMIT"]

#: Largest |cosine| between the stiffness and damping regressors (δⁿ, δⁿδ̇) over the used
#: samples for which the damping is reported (above it: condition number > ~4e3).
IDENTIFIABILITY_LIMIT = 0.9995

_VELOCITY = ("pseudo-derivative", "savitzky-golay")


@dataclass
class Identification:
    """Result of :func:`identify`.

    Attributes
    ----------
    summary : dict
        JSON-ready summary (design.md §5): ``model``, ``method``, ``parameters``, ``std``,
        ``identifiable``, ``contact``, ``fit`` (rmse, nrmse of the online parameters on the used
        samples), ``samples``, ``offline`` (least-squares fit and the online-vs-offline
        difference), ``episodes``, ``warnings``, ``velocity`` (source), ``force``
        (``sign_flipped``, ``offset``), ``sign_flipped``, ``range``, ``recording``.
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
        :func:`identify` started in the background when it was given ``output=path``."""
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
        """Force against penetration with the fitted models (see :mod:`palpate.plots`)."""
        from ..plots import plot_identification
        return plot_identification(self, ax=ax)


class _Reader:
    """``func(*args)`` in a worker thread (a path) or at once (arrays, a Recording);
    :meth:`result` returns its value or raises its exception in the calling thread."""

    def __init__(self, func, *args):
        self._value = self._error = None
        if isinstance(args[0], (str, Path)):
            import threading
            self._thread = threading.Thread(target=self._run, args=(func, args), daemon=True,
                                            name="palpate-read")
            self._thread.start()
        else:
            self._thread = None
            self._run(func, args)

    def _run(self, func, args):
        try:
            self._value = func(*args)
        except BaseException as exc:  # re-raised by result() in the caller's thread
            self._error = exc

    def wait(self):
        if self._thread is not None:
            self._thread.join()

    def result(self):
        self.wait()
        if self._error is not None:
            raise self._error
        return self._value


def _as_recording(recording, time, position, force, velocity, position_scale, force_scale,
                  threads=True):
    if isinstance(recording, Recording):
        return recording
    if isinstance(recording, (str, Path)):
        missing = [n for n, c in (("time", time), ("position", position), ("force", force))
                   if c is None]
        if missing:
            raise PalpateInputError(f"{recording}: give the column of " + ", ".join(
                f"--{m}" for m in missing) + " (see 'palpate inspect')")
        return read_recording(recording, time=time, position=position, force=force,
                              velocity=velocity, position_scale=position_scale,
                              force_scale=force_scale, threads=threads)
    if isinstance(recording, dict):
        r = recording
        return Recording.from_arrays(r["t"], np.asarray(r["x"]) * position_scale,
                                     np.asarray(r["f"]) * force_scale,
                                     None if r.get("v") is None else
                                     np.asarray(r["v"]) * position_scale)
    if isinstance(recording, (tuple, list)) and len(recording) in (3, 4):
        t, x, f = recording[:3]
        v = recording[3] if len(recording) == 4 else None
        return Recording.from_arrays(t, np.asarray(x, float) * position_scale,
                                     np.asarray(f, float) * force_scale,
                                     None if v is None else np.asarray(v, float) * position_scale)
    raise PalpateInputError("recording must be a path, a Recording, a dict with t, x, f (v) "
                            "or a tuple (t, x, f[, v])")


def _parse_range(r):
    if r is None:
        return None
    if isinstance(r, str):
        lo, sep, hi = r.partition(":")
        try:
            r = (float(lo) if lo.strip() else 0.0, float(hi) if hi.strip() else math.inf)
        except ValueError:
            raise PalpateInputError(f"--range {r!r}: expected DMIN:DMAX in m, e.g. 0:0.01") from None
        if not sep:
            raise PalpateInputError(f"--range {r!r}: expected DMIN:DMAX in m, e.g. 0:0.01")
    lo, hi = (float(a) for a in r)
    if not (0.0 <= lo < hi):
        raise PalpateInputError(f"--range {lo}:{hi}: needs 0 <= DMIN < DMAX (m)")
    return lo, hi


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
    position_scale, force_scale : float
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
        Bad recording, column or option (one line naming it).
    """
    if model not in MODELS:
        raise PalpateInputError(f"unknown --model {model!r}; allowed: kv, hc")
    if env_position is not None and contact is not None:
        raise PalpateInputError("--env-position and --contact exclude each other: give the "
                                "known environment position or a contact detection method")
    if contact not in (None, "threshold"):
        raise PalpateInputError(f"--contact {contact!r}: allowed: threshold")
    if velocity_method not in _VELOCITY:
        raise PalpateInputError(f"--velocity-method {velocity_method!r}: allowed: "
                                + ", ".join(_VELOCITY))
    if force_sign not in ("auto", "keep", "flip"):
        raise PalpateInputError(f"--force-sign {force_sign!r}: allowed: auto, keep, flip")
    rng_ = _parse_range(range)
    opts = dict(options or {})
    import time as _time
    clock = [_time.perf_counter()]
    timings = {}

    def lap(name):
        now = _time.perf_counter()
        timings[name] = timings.get(name, 0.0) + now - clock[0]
        clock[0] = now

    # The file is read in a worker thread (the CSV/Parquet readers run without the GIL) while
    # this one checks the method and options, which loads the compiled kernels (numba's
    # start-up, on the first call in a process: then the file is parsed in one thread, as
    # pyarrow's pool would take the core numba needs).  Bad options are still reported
    # before anything about the file.
    starting = "palpate.core.estimation.recursive" not in sys.modules
    reader = _Reader(_as_recording, recording, time, position, force, velocity, position_scale,
                     force_scale, not starting)
    try:
        make_estimator(model, method, opts)  # unknown method/option: fail before reading
    except BaseException:
        reader.wait()
        raise
    rec = reader.result()
    lap("read")
    t, x = rec.t, rec.x
    n = t.shape[0]
    fs = float(rec.source.get("sample_rate") or 1.0 / np.median(np.diff(t)))
    dt = 1.0 / fs
    warnings: list[str] = []

    # -- force sign and tare -------------------------------------------------------------
    f = rec.f
    flipped = False
    if force_sign == "flip":
        flipped = True
    elif force_sign == "auto" and np.ptp(x) > 0 and np.ptp(f) > 0:
        flipped = bool(np.corrcoef(x, f)[0, 1] < 0)
    if flipped:
        f = -f
    if tare == "auto":
        if env_position is not None:
            free = x < float(env_position)
            if free.sum() < 10:
                free = None
        else:
            # the positions farthest from the environment, if the force does not rise there
            # (it does when the recording starts in contact, e.g. a compression test)
            free = x <= np.quantile(x, 0.02)
            if free.sum() >= 10 and np.ptp(x[free]) > 0 and np.ptp(f[free]) > 0 \
                    and np.corrcoef(x[free], f[free])[0, 1] > 0.5:
                free = None
        offset = float(np.median(f[free])) if free is not None and free.sum() else 0.0
    elif tare in ("none", None):
        offset = 0.0
    else:
        try:
            offset = float(tare)
        except (TypeError, ValueError):
            raise PalpateInputError(f"--tare {tare!r}: allowed: auto, none or a force in N") from None
    f = f - offset

    # -- velocity --------------------------------------------------------------------------
    if rec.v is not None:
        v = rec.v
        vel = {"source": "column", "column": rec.source.get("columns", {}).get("velocity")}
    elif velocity_method == "savitzky-golay":
        from scipy.signal import savgol_filter
        w = savgol_window if savgol_window is not None else max(5, int(round(0.02 * fs)) | 1)
        w = int(w)
        if w < 5 or w % 2 == 0 or w > n:
            raise PalpateInputError(f"--savgol-window {w}: must be odd, >= 5 and at most the "
                                    f"number of samples ({n})")
        v = savgol_filter(x, w, 3, deriv=1, delta=dt)
        vel = {"source": "savitzky-golay", "window": w, "polyorder": 3}
    else:
        v = np.full(n, math.nan)
        G = derivative_cutoff if derivative_cutoff is not None else 2 * math.pi * fs / 20.0
        vel = {"source": "pseudo-derivative", "cutoff": float(G), "delay": 1.0 / float(G)}

    # -- threshold ---------------------------------------------------------------------
    if env_position is None:
        if force_threshold is None:
            df = np.diff(f)[::max(1, n // 100000)]  # noise: MAD of the steps (subsampled)
            noise = 1.4826 * float(np.median(np.abs(df - np.median(df)))) / math.sqrt(2.0)
            thr = max(0.1, 6.0 * noise, 0.1 * float(np.percentile(f, 99.5)))
        else:
            thr = float(force_threshold)
            if not (math.isfinite(thr) and thr > 0):
                raise PalpateInputError(f"--force-threshold {force_threshold!r}: must be positive (N)")
    else:
        thr = 0.1

    # -- online pass(es) ---------------------------------------------------------------------
    est_opts = dict(opts)
    probe = make_estimator(model, method, est_opts)
    if "sample_time" in type(probe)._defaults and "sample_time" not in est_opts:
        est_opts["sample_time"] = dt
    kw = dict(env_position=env_position, force_threshold=thr,
              std_every=max(128, int(round(fs / 10.0))),
              velocity="pseudo-derivative", derivative_cutoff=vel.get("cutoff"),
              penetration_range=rng_, options=est_opts)
    lap("prepare")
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
    signals = {k: out[k] for k in ("time", "penetration", "velocity", "force", "stiffness",
                                   "damping", "exponent", "std_stiffness", "std_damping",
                                   "std_exponent", "f_hat", "contact_position")}
    signals["in_contact"] = out["in_contact"].astype(np.int8)
    signals["episode"] = out["episode"]
    signals["status"] = out["status"]
    if elastic:
        signals["damping"] = np.full(n, math.nan)
        signals["std_damping"] = np.full(n, math.nan)
    lap("online")
    pending = None
    if output is not None:
        from ..recordings.io import BackgroundWrite
        pending = BackgroundWrite(output, signals)
    # -- results (meanwhile the estimates are being written) -------------------------------
    try:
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
        if params.get("exponent") is not None and mname == "hunt-crossley" and lo_n is not None \
                and (params["exponent"] <= lo_n or params["exponent"] >= hi_n):
            warnings.append(f"the exponent {params['exponent']:.6g} is at the bound of the "
                            f"estimator's range [{lo_n}, {hi_n}] (options min_exponent, "
                            "max_exponent)")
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
            offline = _offline(mname, du, vu, fu, elastic)
            if params["stiffness"] is not None:
                fit = _fit_metrics(mname, params, du, vu, fu)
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
                    ep["offline"] = _episode_fit(mname, d_all[a:b][m], v_all[a:b][m],
                                                 f_all[a:b][m], elastic)
                except ValueError:
                    ep["offline"] = None
            else:
                ep["offline"] = None
            episodes.append(ep)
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
            "velocity": vel,
            "velocity_source": vel["source"],
            "force": {"sign_flipped": flipped, "offset": offset},
            "sign_flipped": flipped,
            "range": list(rng_) if rng_ else None,
            "recording": {k: rec.source.get(k) for k in ("path", "sha256", "format", "columns",
                                                          "scales", "sample_rate", "duration")},
        }
        if offline is not None:
            od = _fit_dict(offline, elastic)
            od["difference"] = {k: (None if params.get(k) is None or od["parameters"].get(k) in
                                    (None, 0.0) else (params[k] - od["parameters"][k])
                                    / abs(od["parameters"][k]))
                                for k in ("stiffness", "damping", "exponent")}
            summary["offline"] = od
        lap("offline")
        result = Identification(summary=summary, signals=signals, source=dict(rec.source),
                                options=dict(ident.estimator_options), offline=offline,
                                timings=timings)
    except BaseException:
        if pending is not None:
            pending.abort()
        raise
    result._pending = pending
    return result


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
    if MODELS[model] == "kelvin-voigt":
        return 1.0
    ok = (d > 0) & (f > 0)
    if ok.sum() < 3 or np.ptp(np.log(d[ok])) == 0:
        return 1.0
    return float(np.clip(np.polyfit(np.log(d[ok]), np.log(f[ok]), 1)[0], 0.5, 5.0))


def _offline(model, d, v, f, elastic):
    from ..estimation.fitting import fit_hunt_crossley, fit_kelvin_voigt
    if model == "kelvin-voigt":
        return fit_kelvin_voigt(d, v, f, elastic=elastic)
    return fit_hunt_crossley(d, v, f, elastic=elastic)


def _episode_fit(model, d, v, f, elastic):
    """Per-episode offline fit: Kelvin-Voigt is linear, so its least-squares solution comes
    from numpy.linalg.lstsq directly; Hunt-Crossley uses scipy's least_squares."""
    if model != "kelvin-voigt":
        return _fit_dict(_offline(model, d, v, f, elastic), elastic)
    A = d[:, None] if elastic else np.column_stack((d, v))
    sc = np.sqrt(np.mean(A * A, axis=0))
    sc[sc == 0] = 1.0
    th, *_ = np.linalg.lstsq(A / sc, f, rcond=None)
    th = th / sc
    res = f - A @ th
    rmse = float(np.sqrt(np.mean(res ** 2)))
    rngf = float(np.ptp(f))
    par = {"stiffness": finite_or_none(th[0]),
           "damping": None if elastic else finite_or_none(th[1]), "exponent": 1.0}
    return {"parameters": par, "rmse": finite_or_none(rmse),
            "nrmse": finite_or_none(rmse / rngf) if rngf else None,
            "samples": int(f.size), "method": "numpy.linalg.lstsq"}


def _fit_dict(r, elastic):
    par = {k: finite_or_none(v) for k, v in r.parameters.items()}
    std = {k: finite_or_none(v) for k, v in r.std.items()}
    if elastic:
        par["damping"] = std["damping"] = None
    return {"parameters": par, "std": std, "rmse": finite_or_none(r.rmse),
            "nrmse": finite_or_none(r.nrmse),
            "samples": r.samples, "success": r.success}


def _fit_metrics(model, p, d, v, f):
    k = p["stiffness"]
    lam = p["damping"] or 0.0
    n = 1.0 if model == "kelvin-voigt" else p["exponent"]
    fh = (k + lam * v) * d ** n if model == "hunt-crossley" else k * d + lam * v
    res = f - fh
    rmse = float(np.sqrt(np.mean(res ** 2)))
    rngf = float(np.ptp(f))
    return {"rmse": finite_or_none(rmse),
            "nrmse": finite_or_none(rmse / rngf) if rngf > 0 else None}
