"""Causal, chunking-invariant online identification of a contact from a sample stream.

:class:`StreamingIdentifier` turns samples ``(t, x, v, f)`` -- time (s), slave position (m,
positive towards the environment), velocity (m/s, NaN to have it derived) and contact force
(N, compressive-positive, docs/contracts.md, "Units and signs") -- into per-sample estimates
of the environment:

1. **velocity**: where ``v`` is NaN, the controller's pseudo-derivative (Appendix A, cutoff
   ``derivative_cutoff``) of ``x``; ``x`` and ``f`` are then delayed by the filter's low-frequency
   delay 1/G (linear interpolation in time) so that the regressors stay aligned;
2. **contact**: a known ``env_position``, or a force threshold with hysteresis; at each
   declaration the onset is back-dated on the force (:func:`palpate.detection.force_onset`),
   the penetration is measured from the slave position there, and the samples between onset
   and declaration are fed to the estimator (so nothing of the press is lost).  Each press is
   an *episode* with its own contact position (rigs drift);  a force rise while the slave moves
   away from the environment is not a contact;
3. **estimation**: one estimator of :mod:`palpate.estimation.recursive` (built by
:func:`make_estimator`)
   runs over all episodes; its standard deviations are evaluated every ``std_every`` samples.

Everything is carried in the object's state, so that processing a stream in chunks of any size
gives the same output as one call on the whole stream (``palpate serve`` relies on it); the
numerics are one kernel call per block (and a little Python per contact event).
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import PalpateInputError
from .._numbers import finite_or_none

__all__ = ["StreamingIdentifier", "make_estimator", "methods", "MODELS", "DEFAULT_METHODS", "OUTPUTS"]

#: Model names (and aliases) -> canonical name.
MODELS = {"kv": "kelvin-voigt", "kelvin-voigt": "kelvin-voigt",
          "hc": "hunt-crossley", "hunt-crossley": "hunt-crossley"}
#: Default online method per model: for Hunt-Crossley the force-domain profile least squares
#: (:mod:`palpate.estimation.profile_ls`), which fits real soft materials better than the
#: log-linearised regression (4.31) and does not stall like a recursive Gauss-Newton.
DEFAULT_METHODS = {"kelvin-voigt": "kelvin-voigt", "hunt-crossley": "profile"}
_METHOD_MODELS = {"kelvin-voigt": ("kelvin-voigt",), "double-stage": ("hunt-crossley",),
                  "log": ("hunt-crossley",), "gauss-newton": ("hunt-crossley",),
                  "profile": ("hunt-crossley",),
                  "unbiased": ("hunt-crossley",), "kalman": ("kelvin-voigt", "hunt-crossley"),
                  "nlms": ("kelvin-voigt", "hunt-crossley"),
                  "sliding-window": ("kelvin-voigt", "hunt-crossley")}
#: Keys of the dict returned by :meth:`StreamingIdentifier.process` (per-sample arrays).
OUTPUTS = ("time", "position", "penetration", "velocity", "force", "stiffness", "damping", "exponent",
           "std_stiffness", "std_damping", "std_exponent", "f_hat", "in_contact",
           "contact_position", "episode", "updated", "status")


def methods() -> dict:
    """Online methods: :data:`palpate.estimation.recursive.ESTIMATORS` plus "profile"
    (:class:`palpate.estimation.profile_ls.HuntCrossleyProfileLS`)."""
    from ..estimation.recursive import ESTIMATORS
    from ..estimation.profile_ls import HuntCrossleyProfileLS
    return {**ESTIMATORS, "profile": HuntCrossleyProfileLS}


def make_estimator(model, method=None, options=None):
    """Build the online estimator for a model and method, strictly checking its options.

    Parameters
    ----------
    model : str
        "kv" / "kelvin-voigt" or "hc" / "hunt-crossley".
    method : str, optional
        Any method of :func:`methods` that fits the model; None takes
        :data:`DEFAULT_METHODS`.  The generic regressions ("kalman", "nlms", "sliding-window")
        get ``model="kelvin-voigt"`` for KV and ``"log"`` for HC unless ``options`` says.
    options : dict, optional
        Constructor options of the estimator class.

    Raises
    ------
    PalpateInputError
        Naming the unknown model, method or option (and the allowed ones) or the bad value;
        the parameters as ``model=`` and ``method=`` (``err.parameters``), which the command
        line shows as its flags.
    """
    registry = methods()
    if model not in MODELS:
        raise PalpateInputError(f"unknown model={model!r}; allowed: kv, hc",
                                parameters=("model",))
    model = MODELS[model]
    method = DEFAULT_METHODS[model] if method is None else method
    if method not in registry:
        raise PalpateInputError(f"unknown method={method!r}; allowed: " + ", ".join(registry),
                                parameters=("method",))
    if model not in _METHOD_MODELS[method]:
        raise PalpateInputError(f"method={method!r} does not fit model="
                                f"{'kv' if model == 'kelvin-voigt' else 'hc'}; it fits "
                                + " or ".join(_METHOD_MODELS[method]),
                                parameters=("method", "model"))
    cls = registry[method]
    opts = dict(options or {})
    if "model" in cls._defaults and "model" not in opts:
        opts["model"] = "kelvin-voigt" if model == "kelvin-voigt" else "log"
    if opts.get("model") == "kelvin-voigt" and model != "kelvin-voigt":
        raise PalpateInputError(f"the option 'model': 'kelvin-voigt' of method={method!r} does "
                                "not fit model=hc", parameters=("method", "model"))
    unknown = sorted(set(opts) - set(cls._defaults))
    if unknown:
        raise PalpateInputError(f"option {unknown[0]!r} is not an option of method={method!r}; "
                                "allowed: " + ", ".join(sorted(cls._defaults)),
                                parameters=("method",))
    try:
        return cls(**opts)
    except (ValueError, TypeError) as exc:
        raise PalpateInputError(f"method={method!r}: {exc}", parameters=("method",)) from None


def _check_positive(name, value, allow_none=False):
    if value is None and allow_none:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PalpateInputError(f"option {name}={value!r} must be a number") from None
    if not (math.isfinite(v) and v > 0):
        raise PalpateInputError(f"option {name}={value!r} must be positive and finite")
    return v


class StreamingIdentifier:
    """Online identification from a stream of ``(t, x, v, f)`` samples (module docstring).

    Parameters
    ----------
    model : str
        "kv" or "hc" (see :func:`make_estimator`).
    method : str, optional
        Estimator method; default :data:`DEFAULT_METHODS`.
    env_position : float, optional
        Known environment position (m): δ = max(x − env_position, 0), no detection.
    contact : "threshold" or None
        Contact detection when ``env_position`` is None.
    force_threshold : float
        Contact when ``f - force_offset >= force_threshold`` (N).
    release_threshold : float, optional
        Release below this (N); default half the threshold.
    velocity : "pseudo-derivative" or None
        How a NaN velocity is replaced; None: every velocity must be given.
    derivative_cutoff : float, optional
        Pseudo-derivative cutoff G (rad/s); default 2π/(20 dt) from the first step dt (a
        twentieth of the sampling rate; the listing's 4000 rad/s at 10 kHz is about G dt = 0.4).
        Needs G dt < 2.
    force_offset : float
        Subtracted from every force (N), e.g. a sensor's free-motion level.
    penetration_range : (float, float), optional
        Only samples with δ in [min, max] (m) update the estimator.
    elastic_only : bool
        Feed δ̇ = 0 to the estimator (the damping stays at its initial value): for recordings
        whose excitation cannot separate damping from stiffness.
    history : int
        Samples kept for back-dating a contact onset (and replayed into the estimator).
    std_every : int
        The standard deviations are evaluated at every ``std_every``-th sample (exact there)
        and held in between.
    min_updates : int
        Status 0 (valid) once the estimator made this many updates.
    options : dict, optional
        Estimator options (strictly checked).  ``sample_time`` defaults to the first step.
    """

    def __init__(self, model="hc", method=None, *, env_position=None, contact="threshold",
                 force_threshold=0.1, release_threshold=None, velocity="pseudo-derivative",
                 derivative_cutoff=None, force_offset=0.0, penetration_range=None,
                 elastic_only=False, history=4096, std_every=128, min_updates=20,
                 options=None):
        self.model = MODELS.get(model, model)
        self.options = dict(options or {})
        self._model_arg = model
        probe = make_estimator(model, method, self.options)
        self.method = probe.method if method is None else method
        if env_position is not None:
            env_position = float(env_position)
            if not math.isfinite(env_position):
                raise PalpateInputError(f"option env_position={env_position!r} must be finite")
        elif contact != "threshold":
            raise PalpateInputError(f"contact={contact!r}: give env_position or "
                                    "contact='threshold'")
        self.env_position = env_position
        self.contact = None if env_position is not None else "threshold"
        self.force_threshold = _check_positive("force_threshold", force_threshold)
        self.release_threshold = 0.5 * self.force_threshold if release_threshold is None \
            else _check_positive("release_threshold", release_threshold)
        if self.release_threshold > self.force_threshold:
            raise PalpateInputError("option release_threshold must not exceed force_threshold")
        if velocity not in ("pseudo-derivative", None):
            raise PalpateInputError(f"velocity={velocity!r}: allowed 'pseudo-derivative' or None")
        self.velocity = velocity
        self.derivative_cutoff = _check_positive("derivative_cutoff", derivative_cutoff, True)
        self.force_offset = float(force_offset)
        if penetration_range is not None:
            lo, hi = (float(a) for a in penetration_range)
            if not (0.0 <= lo < hi):
                raise PalpateInputError(f"penetration range {lo}:{hi} must have 0 <= min < max (m)")
            penetration_range = (lo, hi)
        self.penetration_range = penetration_range
        self.elastic_only = bool(elastic_only)
        self.history = int(history)
        self.std_every = int(std_every)
        self.min_updates = int(min_updates)
        if self.history < 16 or self.std_every < 1 or self.min_updates < 0:
            raise PalpateInputError("options history >= 16, std_every >= 1, min_updates >= 0")
        self.reset()

    # ----------------------------------------------------------------------------- state
    def reset(self):
        """Forget everything: a new stream (estimator, filters, contact state, episodes)."""
        self.estimator = make_estimator(self._model_arg, self.method, self.options)
        self._pd = np.zeros(3)
        self._G = self.derivative_cutoff
        self._t_last = None
        self._n = 0                       # samples processed
        self._updates = 0
        self.estimator.reset()
        self._dh = np.zeros((0, 3))       # delay history: t, x, f
        self._hist = np.zeros((0, 5))     # back-dating history: t, x, v, f, state (1 = free)
        self._in_contact = False
        self._suppressed = False          # a rejected rise: wait for the release
        self._xc = math.nan
        self._episode = -1
        self._std = (math.nan, math.nan, math.nan)
        self.episodes: list[dict] = []
        self.warnings: list[str] = []
        self.estimator_options = dict(self.estimator.options)

    @property
    def velocity_cutoff(self):
        """The pseudo-derivative cutoff in use (rad/s), once known."""
        return self._G

    # --------------------------------------------------------------------------- process
    def process(self, t, x, v, f) -> dict:
        """Process a block of samples; returns per-sample arrays (keys :data:`OUTPUTS`).

        Parameters
        ----------
        t, x, v, f : array_like (n,)
            Time (s, strictly increasing across calls), slave position (m), velocity (m/s;
            NaN to derive it), contact force (N, compressive-positive).

        Raises
        ------
        PalpateInputError
            Non-finite t, x or f, time not increasing, or a NaN velocity with
            ``velocity=None``; nothing is changed then.
        """
        t = np.ascontiguousarray(t, dtype=np.float64).reshape(-1)
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        v = np.ascontiguousarray(v, dtype=np.float64).reshape(-1)
        f = np.ascontiguousarray(f, dtype=np.float64).reshape(-1)
        n = t.shape[0]
        if not (x.shape[0] == v.shape[0] == f.shape[0] == n):
            raise PalpateInputError(f"t, x, v, f must have the same length, got {n}, "
                                    f"{x.shape[0]}, {v.shape[0]}, {f.shape[0]}")
        for name, a in (("t", t), ("x", x), ("f", f)):
            if not np.all(np.isfinite(a)):
                i = int(np.argmax(~np.isfinite(a)))
                raise PalpateInputError(f"sample {self._n + i}: {name} is not finite ({a[i]})")
        if np.isinf(v).any():
            i = int(np.argmax(np.isinf(v)))
            raise PalpateInputError(f"sample {self._n + i}: v is infinite")
        if n == 0:
            return {k: np.zeros(0) for k in OUTPUTS}
        tt = t if self._t_last is None else np.concatenate(([self._t_last], t))
        if np.any(np.diff(tt) <= 0):
            i = int(np.argmax(np.diff(tt) <= 0)) + (0 if self._t_last is None else -1) + 1
            raise PalpateInputError(f"sample {self._n + i}: time {t[i]!r} is not after the "
                                    "previous sample")
        need = np.isnan(v)
        if need.any() and self.velocity is None:
            i = int(np.argmax(need))
            raise PalpateInputError(f"sample {self._n + i}: velocity is NaN and velocity "
                                    "derivation is off")
        # default pseudo-derivative cutoff from the first step (whatever the chunking)
        if self._G is None and (n >= 2 or self._t_last is not None):
            dt = float(t[1] - t[0]) if self._t_last is None else float(t[0] - self._t_last)
            self._G = 2.0 * math.pi / (20.0 * dt)
        out = self._run(t, x, v, f, need)
        self._t_last = float(t[-1])
        self._n += n
        return out

    def _run(self, t, x, v, f, need):
        n = t.shape[0]
        from ..core.identification.streaming import pseudo_derivative
        G = self._G if self._G is not None else 1.0  # first lone sample: its v is 0 anyway
        vpd = np.empty(n)
        bad = pseudo_derivative(self._pd, G, t, x, self._t_last if self._t_last is not None
                                else 0.0, vpd)
        if bad >= 0 and need[bad:].any():
            raise PalpateInputError(
                f"derivative_cutoff={G:.6g} rad/s is too high for a step of "
                f"{t[bad] - (t[bad - 1] if bad > 0 else self._t_last):.6g} s at sample "
                f"{self._n + bad} (needs cutoff * step < 2)")
        # delay x and f by the pseudo-derivative's delay 1/G where the velocity is derived;
        # the history always keeps the bracket of the next query times (chunking-invariant)
        tau = 1.0 / G
        if self._dh.shape[0]:
            T_all = np.concatenate((self._dh[:, 0], t))
            X_all = np.concatenate((self._dh[:, 1], x))
            F_all = np.concatenate((self._dh[:, 2], f))
        else:
            T_all, X_all, F_all = t, x, f
        fresh = False  # whether xu, fu, vu are new arrays (else they are the caller's)
        xu, fu, vu = x, f, v
        if need.any():
            tq = t - tau
            xu = np.interp(tq, T_all, X_all)
            fu = np.interp(tq, T_all, F_all)
            vu = vpd
            if not need.all():
                given = ~need
                xu[given], fu[given], vu[given] = x[given], f[given], v[given]
            fresh = True
        if self._G is not None:
            keep = max(int(np.searchsorted(T_all, T_all[-1] - tau, "right")) - 2, 0)
        else:
            keep = 0
        self._dh = np.column_stack((T_all[keep:], X_all[keep:], F_all[keep:]))
        if self.force_offset != 0.0:
            fu = fu - self.force_offset
        elif not fresh:
            fu = fu.copy()
        if not fresh:
            xu, vu = xu.copy(), np.array(vu, dtype=float, copy=True)
        o = {k: np.full(n, math.nan) for k in OUTPUTS
             if k not in ("time", "position", "velocity", "force", "in_contact", "episode",
                          "updated", "status", "penetration")}
        o["time"] = t.copy()
        o["position"] = xu
        o["velocity"] = vu
        o["force"] = fu
        o["in_contact"] = np.zeros(n, dtype=bool)
        o["episode"] = np.full(n, -1, dtype=np.int64)
        o["updated"] = np.zeros(n, dtype=bool)
        o["status"] = np.ones(n, dtype=np.int64)
        o["penetration"] = np.zeros(n)
        if self.env_position is not None:
            self._run_known(o, xu, vu, fu)
        else:
            self._run_threshold(o, t, xu, vu, fu)
        if self.episodes:
            counts = np.bincount(o["episode"] + 1, minlength=len(self.episodes) + 1)[1:]
            for e in np.flatnonzero(counts):
                self.episodes[int(e)]["samples"] += int(counts[e])
        return o

    # ------------------------------------------------------------------- contact modes
    def _run_known(self, o, x, v, f):
        n = x.shape[0]
        t = o["time"]
        d = np.maximum(x - self.env_position, 0.0)
        inside = d > 0.0
        o["in_contact"][:] = inside
        o["contact_position"][:] = self.env_position
        o["penetration"][:] = d
        prev = np.concatenate(([self._in_contact], inside[:-1]))
        starts = inside & ~prev
        o["episode"][:] = np.where(inside, self._episode + np.cumsum(starts), -1)
        cuts = np.flatnonzero(inside != prev)
        bounds = [0, *[int(c) for c in cuts if c > 0], n]
        for a, b in zip(bounds[:-1], bounds[1:]):
            if inside[a] and not (prev[a]):
                self._start_episode(t[a], t[a], self.env_position)
            elif not inside[a] and prev[a]:
                self._end_episode(t[a])
            self._feed(o, a, b, d if inside[a] else None, v, f)
        self._in_contact = bool(inside[-1])

    def _run_threshold(self, o, t, x, v, f):
        n = t.shape[0]
        thr, rel = self.force_threshold, self.release_threshold
        free = np.zeros(n)
        H = self._history_until  # history rows (t, x, v, f, free) up to a block sample
        dbuf = np.zeros(n)
        cp = o["contact_position"]
        pos = 0
        while pos < n:
            if not self._in_contact and not self._suppressed:
                i = _first(f, pos, thr, True)
                free[pos:i] = 1.0
                cp[pos:i] = self._xc
                self._feed(o, pos, i, None, v, f)
                if i == n:
                    break
                self._declare(H(t, x, v, f, free, i), o, i)
                pos = i
                if not self._in_contact:
                    continue
            j = _first(f, pos, rel, False)
            cp[pos:j] = self._xc
            if self._in_contact:
                dbuf[pos:j] = np.maximum(x[pos:j] - self._xc, 0.0)
                o["in_contact"][pos:j] = True
                o["episode"][pos:j] = self._episode
                self._feed(o, pos, j, dbuf, v, f)
            else:  # suppressed rise: wait for the release without estimating
                self._feed(o, pos, j, None, v, f)
            if j < n:
                if self._in_contact:
                    self._end_episode(t[j])
                self._in_contact = False
                self._suppressed = False
                free[j] = 1.0
            pos = j
        self._hist = H(t, x, v, f, free, n - 1)

    def _history_until(self, t, x, v, f, free, i):
        """The last ``history`` samples up to block sample i (inclusive), with the carried
        history before the block."""
        lo = max(0, i + 1 - self.history)
        rows = np.column_stack((t[lo:i + 1], x[lo:i + 1], v[lo:i + 1], f[lo:i + 1],
                                free[lo:i + 1]))
        need = self.history - rows.shape[0]
        if need > 0 and self._hist.shape[0]:
            rows = np.vstack((self._hist[-need:], rows))
        return rows

    def _declare(self, H, o, i):
        """Force above the threshold at block sample i: back-date the onset, check the
        approach, start an episode and replay the samples since the onset."""
        from ..detection.detectors import force_onset
        th, xh, vh, fh, free = H[:, 0], H[:, 1], H[:, 2], H[:, 3], H[:, 4]
        k = H.shape[0] - 1
        # this rise: from the last free sample at or below a quarter of the threshold
        floor = 0.25 * self.force_threshold
        low = np.flatnonzero((fh[:k] <= floor) & (free[:k] == 1.0))
        j0 = int(low[-1]) + 1 if low.size else 0
        # free-motion samples before the rise, since the last contact
        nonfree = np.flatnonzero(free[:j0] == 0.0)
        b0 = int(nonfree[-1]) + 1 if nonfree.size else 0
        onset = None
        if j0 - b0 >= 20:  # the first half of the free stretch is the free-motion band
            half = (b0 + j0) // 2
            # long stretches are thinned so that the shape fit of force_onset stays cheap: the
            # free part to ~200 samples; the rise and the stretch before it where the fit
            # places candidate onsets (twice the rise) keep the full rate (up to ~1500
            # samples), since the onset cannot be placed more finely than their spacing
            full0 = max(b0, min(half, j0 - 2 * (k - j0) - 10))
            qr = max(1, -(-(k - full0) // 1500))
            rise = np.arange(k, full0 - 1, -qr)[::-1]
            qf = max(1, -(-(rise[0] - b0) // 200))
            sel = np.concatenate((np.arange(rise[0] - qf, b0 - 1, -qf)[::-1], rise))
            found = force_onset(th[sel], fh[sel], xh[sel], search_from=th[half],
                                search_to=th[k], baseline_until=th[half])
            if found is not None:
                onset = found
        if onset is None:
            jj = max(j0 - 1, 0)
            onset = (float(th[jj]), float(xh[jj]))
        t_on, x_on = onset
        s = int(np.searchsorted(th, t_on, "left"))
        s = min(max(s, 0), k)
        if k > s + 1 and float(np.mean(vh[s:k + 1])) <= 0.0:
            self._suppressed = True
            self.warnings.append(f"force rise at t={th[k]:.6g} s while the slave moves away "
                                 "from the environment: not counted as a contact")
            return
        self._in_contact = True
        self._xc = float(x_on)
        self._start_episode(t_on, float(th[k]), self._xc)
        if k > s:  # replay the press since the onset (already past: outputs unchanged)
            d = np.maximum(xh[s:k] - self._xc, 0.0)
            self._estimate(d, vh[s:k], fh[s:k], None, 0)
            self.episodes[-1]["replayed"] = int(k - s)

    def _start_episode(self, t_on, t_decl, xc):
        self._episode = len(self.episodes)
        self.episodes.append({"index": self._episode, "onset_time": float(t_on),
                              "declared_time": float(t_decl), "end_time": None,
                              "contact_position": float(xc), "samples": 0, "replayed": 0,
                              "updates_before": self._updates})

    def _end_episode(self, t_end):
        if self.episodes and self.episodes[-1]["end_time"] is None:
            e = self.episodes[-1]
            e["end_time"] = float(t_end)
            e["online"] = self._parameters()

    def _parameters(self):
        if self._updates == 0:
            return {"stiffness": None, "damping": None, "exponent": None}
        p = self.estimator.parameters
        return {k: finite_or_none(v) for k, v in p.items()}

    # -------------------------------------------------------------------- estimation
    def _estimate(self, d, v, f, o, base):
        """Feed samples to the estimator; fill outputs from ``base`` when ``o`` is given."""
        vv = np.zeros_like(v) if self.elastic_only else v
        if self.penetration_range is not None:
            lo, hi = self.penetration_range
            out_of = (d < lo) | (d > hi)
            if out_of.any():
                d = np.where(out_of, 0.0, d)
        if o is None:
            tr = self.estimator.trace(d, vv, f)
            self._updates += int(tr.updated.sum())
            return tr
        return self.estimator.trace(d, vv, f)

    def _feed(self, o, a, b, d_full, v, f):
        """Outputs of block samples [a, b): estimator updates where in contact, held values
        elsewhere, std every ``std_every`` samples (absolute), status."""
        if b <= a:
            return
        every = self.std_every
        pos = a
        while pos < b:
            absolute = self._n + pos
            nxt = min(b, pos + (every - absolute % every))
            if d_full is None:
                self._hold(o, pos, nxt)
            else:
                sl = slice(pos, nxt)
                d = d_full[sl]
                o["penetration"][sl] = d
                tr = self._estimate(d, v[sl], f[sl], o, pos)
                upd = tr.updated
                cum = self._updates + np.cumsum(upd)
                self._updates = int(cum[-1])
                o["updated"][sl] = upd
                started = cum > 0
                for key in ("stiffness", "damping", "exponent", "f_hat"):
                    o[key][sl] = np.where(started, getattr(tr, key), math.nan)
                o["status"][sl] = np.where((cum >= max(self.min_updates, 1)) &
                                           np.isfinite(tr.stiffness), 0, 1)
                for j, key in enumerate(("std_stiffness", "std_damping", "std_exponent")):
                    o[key][sl] = self._std[j]
            if (self._n + nxt) % every == 0:
                self._refresh_std()
                for j, key in enumerate(("std_stiffness", "std_damping", "std_exponent")):
                    o[key][nxt - 1] = self._std[j]
            pos = nxt

    def _hold(self, o, a, b):
        sl = slice(a, b)
        if self._updates > 0:
            p = self.estimator.parameters
            o["stiffness"][sl] = p["stiffness"]
            o["damping"][sl] = p["damping"]
            o["exponent"][sl] = p["exponent"]
            ok = self._updates >= max(self.min_updates, 1) and math.isfinite(p["stiffness"])
            o["status"][sl] = 0 if ok else 1
        for j, key in enumerate(("std_stiffness", "std_damping", "std_exponent")):
            o[key][sl] = self._std[j]

    def _refresh_std(self):
        if self._updates == 0:
            return
        s = self.estimator.std
        self._std = tuple(float(s[k]) if math.isfinite(s[k]) else math.nan
                          for k in ("stiffness", "damping", "exponent"))

    # ----------------------------------------------------------------------- results
    @property
    def updates(self) -> int:
        """Estimator updates so far."""
        return self._updates

    @property
    def parameters(self) -> dict:
        """Current estimates (None before the first update)."""
        return self._parameters()

    @property
    def std(self) -> dict:
        """Current standard deviations (evaluated now)."""
        if self._updates == 0:
            return {"stiffness": None, "damping": None, "exponent": None}
        s = self.estimator.std
        return {k: finite_or_none(v) for k, v in s.items()}


def _first(f, pos, level, above):
    """The first index ``i >= pos`` with ``f[i] >= level`` (``above``) or ``f[i] < level``,
    else ``f.size``; scanned in growing chunks, so that a recording of many presses costs
    one pass rather than one pass over the rest per press."""
    n = f.shape[0]
    step = 4096
    while pos < n:
        seg = f[pos:pos + step]
        hit = np.flatnonzero(seg >= level if above else seg < level)
        if hit.size:
            return pos + int(hit[0])
        pos += step
        step = min(2 * step, 1 << 20)
    return n
