"""Contact detection (thesis ch. 5) and deformation / rupture detection (ch. 6).

Public classes over the streaming kernels of :mod:`palpate.core.detection`; each ``process``
call handles one block of loop samples (any length) and returns a result dataclass, and
``events`` accumulates the events as dicts.  All quantities in SI units, signs as
docs/contracts.md ("Units and signs").

* :class:`ThresholdContactDetector` — force threshold with arm time (§5.1, Appendix A).
* :class:`DitherContactDetector` — dither (5.1) + Goertzel (5.3) attenuation of the slave
  acceleration (§5.2), hysteresis, back-dated and change-point-refined onset.
* :class:`DeformationDetector` — stiffness-drop (plastic deformation) and force-collapse (rupture)
  detection on the online stiffness estimate (ch. 6).
* :func:`goertzel`, :func:`sliding_goertzel` — single-bin DFT per window / per sample.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "goertzel", "sliding_goertzel",
    "ThresholdContactDetector", "DitherContactDetector", "DeformationDetector",
    "ContactResult", "DeformationResult", "CONTACT_DETECTORS",
]


def _num(name, value, lo=None, hi=None, lo_open=False, hi_open=False, integer=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if math.isnan(v) or math.isinf(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if integer and v != int(v):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(f"{name} must be {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ValueError(f"{name} must be {'<' if hi_open else '<='} {hi}, got {value!r}")
    return int(v) if integer else v


def _series(name, x, n=None):
    """One input series as contiguous float64: TypeError for non-numeric input, ValueError for
    more than one dimension or the wrong length."""
    raw = np.asarray(x)
    if raw.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be real numbers, got {type(x).__name__} of dtype "
                        f"{raw.dtype}")
    if raw.ndim > 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {raw.shape}")
    a = np.ascontiguousarray(raw, dtype=np.float64).reshape(-1)
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name} must have {n} samples, got {a.shape[0]}")
    return a


# ============================================================================ Goertzel

def goertzel(x, fs, f, N, normalise=False):
    """Goertzel algorithm (5.3) on consecutive windows of ``N`` samples.

    Parameters
    ----------
    x : array_like, shape (M,)   signal (trailing ``M % N`` samples are ignored)
    fs : float                   sample rate, Hz
    f : float                    analysed frequency, Hz (bin ``k = N f / fs``, non-integer allowed)
    N : int                      window length
    normalise : bool             return ``2 X / N`` (amplitude of a sinusoid on an integer bin)
                                 instead of the raw ``X``

    Returns
    -------
    complex ndarray, shape (M // N,)
        ``X_j = sum_n x[jN + n] exp(-2j pi f n / fs)`` (window-local phase); for integer ``k``
        this is ``numpy.fft.fft(x[jN:(j+1)N])[k]``.
    """
    from ..core.detection.goertzel import goertzel_blocks
    fs = _num("fs", fs, lo=0, lo_open=True)
    f = _num("f", f, lo=0)
    N = _num("N", N, lo=1, integer=True)
    xx = _series("x", x)
    out = goertzel_blocks(xx, 2.0 * np.pi * f / fs, N)
    return out * (2.0 / N) if normalise else out


def sliding_goertzel(x, fs, f, N, normalise=False):
    """Sliding single-bin DFT: value over the last ``N`` samples at every sample.

    Equals :func:`goertzel` at every window end (``out[N-1::N]``); the first ``N-1`` outputs
    use a zero-padded window.  Stable formulation, see
    :func:`palpate.core.detection.goertzel.sliding_goertzel`.
    """
    from ..core.detection.goertzel import sliding_goertzel as _sg, SG_HEADER
    fs = _num("fs", fs, lo=0, lo_open=True)
    f = _num("f", f, lo=0)
    N = _num("N", N, lo=1, integer=True)
    xx = _series("x", x)
    state = np.zeros(SG_HEADER + N)
    out = np.empty(xx.shape[0], dtype=np.complex128)
    _sg(xx, 2.0 * np.pi * f / fs, N, state, out)
    return out * (2.0 / N) if normalise else out


# ============================================================================ results

@dataclass(frozen=True)
class ContactResult:
    """Per-sample output of a contact detector for one block.

    Attributes
    ----------
    flag : bool ndarray (n,)          contact state after each sample
    magnitude : ndarray (n,)          raw Goertzel |X| of the last completed window (NaN for the
                                      threshold detector / before the first window)
    magnitude_amplitude : ndarray (n,) ``2|X|/N``: amplitude of the dither acceleration, m/s^2
    phase : ndarray (n,)              window phase referenced to the analysis start, rad
    phase_difference : ndarray (n,)   phase minus the learned free-motion phase, wrapped, rad
    events : list of dict             events of this block
    """

    flag: np.ndarray = field(repr=False)
    magnitude: np.ndarray = field(repr=False)
    magnitude_amplitude: np.ndarray = field(repr=False)
    phase: np.ndarray = field(repr=False)
    phase_difference: np.ndarray = field(repr=False)
    events: list


def _contact_events(out, kind_contact="contact"):
    from ..core import detection as K
    ev = []
    for i in np.nonzero(out[:, K.C_EVENT])[0]:
        code = int(out[i, K.C_EVENT])
        ev.append({"type": kind_contact if code == K.EVENT_CONTACT else "release",
                   "time": float(out[i, K.C_EVENT_TIME]),
                   "position": float(out[i, K.C_EVENT_POSITION])})
    return ev


class _ContactBase:
    """What the closed loop needs of a contact detector run beside it
    (:class:`palpate.simulation.online.OnlinePipeline`): ``process(t, x, a, f)`` on each block of
    loop samples, ``contact``, ``events`` (dicts with ``type``, ``time``, ``position``, optionally
    ``coarse_time``), ``summary()``, and the two attributes below."""

    method = ""
    #: ``(amplitude [N], frequency [Hz], start [s])`` of a dither the loop must add to the
    #: slave's current reference for this detector (5.1), or None.
    excitation = None
    #: Time [s] before the declared onset from which the force change point is searched.
    onset_uncertainty = 0.0
    #: True when the closed-loop kernel runs this detector itself (no object beside the loop).
    in_kernel = False

    def __init__(self):
        self.events: list = []
        self.reset()

    def refined_onset(self):
        """``(time [s], position [m])`` of the last contact's onset as this detector would
        refine it, or None (no contact, or no refinement of its own)."""
        return None

    def kernels_ahead(self) -> list:
        """``[(dispatcher, argument types)]`` of the kernels :meth:`process` calls, for a
        compiler in another process (:func:`palpate.simulation.compilation.compile_ahead`)."""
        return []

    @property
    def contact(self) -> bool:
        """Current contact state."""
        return bool(self._flag())

    @property
    def contact_time(self):
        """Time of the first contact event (s), or None."""
        c = [e for e in self.events if e["type"] == "contact"]
        return c[0]["time"] if c else None

    @property
    def contact_position(self):
        """Detected environment position of the first contact event (m), or None."""
        c = [e for e in self.events if e["type"] == "contact"]
        return c[0]["position"] if c else None


class ThresholdContactDetector(_ContactBase):
    """Force-threshold contact detection (§5.1), as in Appendix A.

    Contact is triggered at the first sample with ``t > arm_time`` and ``f >= threshold``; the
    detected position is the slave position at that sample.  The force needed to cross the
    threshold makes the detected position lag the true one by about ``threshold / K`` (plus
    the noise-dependent margin; fig. 5.2: ~120 µm).

    Parameters
    ----------
    threshold : float, default 0.1     N
    arm_time : float, default 0.3      s (detection disabled before, e.g. during the DOB
                                       identification standstill)
    release : float or None            N; if given, the flag drops after ``release_samples``
                                       samples with ``f < release`` (None: latched, Appendix A)
    release_samples : int, default 1
    rearm : bool, default False        trigger again after a release
    """

    method = "threshold"
    #: ``contact.*`` scenario keys -> constructor keywords (in the loop the kernel's own trigger
    #: runs with them, :func:`palpate.core.detection.threshold.threshold_crossed`).
    scenario_keys = {"force_threshold": "threshold", "arm_time": "arm_time"}
    in_kernel = True

    def __init__(self, threshold=0.1, arm_time=0.3, release=None, release_samples=1, rearm=False):
        from ..core import detection as K
        self.threshold = _num("threshold", threshold)
        self.arm_time = _num("arm_time", arm_time)
        self.release = None if release is None else _num("release", release)
        self.release_samples = _num("release_samples", release_samples, lo=1, integer=True)
        self.rearm = bool(rearm)
        self.params = K.threshold_params(self.threshold, self.arm_time,
                                         np.nan if self.release is None else self.release,
                                         self.release_samples, self.rearm)
        super().__init__()

    def reset(self):
        """Forget all history."""
        from ..core import detection as K
        self.state = K.threshold_init()
        self.events = []

    def _flag(self):
        from ..core import detection as K
        return self.state[K.TS_FLAG]

    def process(self, t, x, f) -> ContactResult:
        """Process one block: time ``t`` (s), slave position ``x`` (m), force ``f`` (N)."""
        from ..core import detection as K
        tt = _series("t", t)
        n = tt.shape[0]
        xx, ff = _series("x", x, n), _series("f", f, n)
        out = np.empty((n, K.C_NCOLS))
        K.threshold_detector_process(self.params, self.state, tt, xx, ff, out)
        ev = _contact_events(out)
        self.events.extend(ev)
        nan = np.full(n, np.nan)
        return ContactResult(flag=out[:, K.C_FLAG] != 0, magnitude=nan, magnitude_amplitude=nan,
                             phase=nan, phase_difference=nan, events=ev)

    def summary(self, true_position=None) -> dict:
        """Summary fields ``contact.*`` (time, position, and position_error if the truth is given)."""
        s = {"method": self.method, "time": self.contact_time, "position": self.contact_position}
        if true_position is not None and s["position"] is not None:
            s["position_error"] = s["position"] - float(true_position)
        return s


class DitherContactDetector(_ContactBase):
    """Dither + Goertzel contact detection (§5.2), defaults of preset ``dither-5.2.2``.

    The slave acceleration is decimated from ``loop_rate`` to ``analysis_rate`` by boxcar
    averaging (gain 0.9959 and phase lag 0.154 rad at 10 Hz for 10 kHz -> 200 Hz), and the
    Goertzel recursion (5.3) evaluates the ``dither_frequency`` bin on consecutive windows of
    ``window`` analysis samples, starting at ``start_time`` (the dither start).  After
    ``skip_windows`` windows the free-motion level is the mean of ``learn_windows`` window
    magnitudes.  Contact: ``contact_windows`` consecutive windows below
    ``contact_fraction`` x free level; release: ``release_windows`` consecutive windows above
    ``release_fraction`` x free level (hysteresis).  The onset is back-dated to the first
    attenuated window and, with ``refine=True``, refined by a least-squares hinge change point
    ``f = c [+ s H(t - tau)] + b ((t - tau)+)^n`` on the force over that window and
    ``search_back`` windows before it; the event position is the slave position at the onset.

    Magnitudes: ``magnitude`` is the raw ``|X|`` (the thesis' Table 5.2 convention: a
    0.1 m/s^2 dither acceleration gives ~1 for N = 20); ``magnitude_amplitude = 2|X|/N`` is
    the dither acceleration amplitude (m/s^2).  The phase (referenced to the analysis start)
    and its difference to the free-motion phase (fig. 5.7) are the second cue; with
    ``phase_threshold > 0`` a window whose phase moved by at least that much and whose
    magnitude is below ``release_fraction`` x free also counts as attenuated.

    Parameters
    ----------
    loop_rate : float, default 1e4          Hz, rate of the samples given to :meth:`process`
    analysis_rate : float, default 200      Hz (Table 5.1 "sampling frequency"); must divide
                                            ``loop_rate``
    dither_frequency : float, default 10    Hz (Table 5.1)
    dither_amplitude : float, default 0.1   N (Table 5.1; used by :meth:`dither`)
    window : int, default 20                N (Table 5.1)
    start_time : float, default 0.5         s, dither start
    skip_windows, learn_windows : int, default 1, 3
    contact_fraction : float, default 0.3
    contact_windows : int, default 2
    release_fraction : float, default 0.6
    release_windows : int, default 2
    phase_threshold : float, default 0      rad (0: phase cue off)
    refine : bool, default True             False: the events' onset is the first attenuated
                                            window (for a caller that refines it otherwise:
                                            the change point is then only computed, and
                                            compiled, if :meth:`refined_onset` is called)
    search_back : int, default 1
    refine_exponent : float, default 0.0  exponent n of the post-contact force ramp; 0 searches
                                          n in {1, 1.1, ..., 2} (use 1 for KV, the HC
                                          exponent if known)
    amplification : float, default 0         > 1: a window whose magnitude exceeds this multiple
                                          of the free level also counts as contact (a soft
                                          contact resonating near the dither amplifies it,
                                          (5.2)); release then needs the magnitude back below
                                          ``1 + (amplification - 1)/2`` x free; 0: off
    refine_step : bool, default True      also consider a force step at the onset (KV damping
                                          force D v), accepted only when it beats the pure
                                          ramp fit clearly (5-sigma residual test)
    """

    method = "dither"
    #: ``contact.*`` scenario keys -> constructor keywords.
    scenario_keys = {"analysis_rate": "analysis_rate", "dither_frequency": "dither_frequency",
                     "dither_amplitude": "dither_amplitude", "window": "window",
                     "dither_start": "start_time", "contact_fraction": "contact_fraction",
                     "contact_windows": "contact_windows", "release_fraction": "release_fraction",
                     "release_windows": "release_windows", "amplification": "amplification",
                     "phase_threshold": "phase_threshold"}

    def __init__(self, loop_rate=1e4, analysis_rate=200.0, dither_frequency=10.0,
                 dither_amplitude=0.1, window=20, start_time=0.5, skip_windows=1,
                 learn_windows=3, contact_fraction=0.3, contact_windows=2,
                 release_fraction=0.6, release_windows=2, phase_threshold=0.0, refine=True,
                 search_back=1, refine_exponent=0.0, refine_step=True, amplification=0.0):
        from ..core import detection as K
        self.loop_rate = _num("loop_rate", loop_rate, lo=0, lo_open=True)
        self.analysis_rate = _num("analysis_rate", analysis_rate, lo=0, lo_open=True,
                                  hi=self.loop_rate)
        ratio = self.loop_rate / self.analysis_rate
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(f"analysis_rate must divide loop_rate ({self.loop_rate:g} Hz), "
                             f"got {analysis_rate!r}")
        self.decimation = int(round(ratio))
        self.dither_frequency = _num("dither_frequency", dither_frequency, lo=0, lo_open=True,
                                     hi=self.analysis_rate / 2, hi_open=True)
        self.dither_amplitude = _num("dither_amplitude", dither_amplitude, lo=0)
        self.window = _num("window", window, lo=2, integer=True)
        self.start_time = _num("start_time", start_time)
        self.skip_windows = _num("skip_windows", skip_windows, lo=0, integer=True)
        self.learn_windows = _num("learn_windows", learn_windows, lo=1, integer=True)
        self.contact_fraction = _num("contact_fraction", contact_fraction, lo=0, lo_open=True,
                                     hi=1, hi_open=True)
        self.contact_windows = _num("contact_windows", contact_windows, lo=1, integer=True)
        self.release_fraction = _num("release_fraction", release_fraction,
                                     lo=self.contact_fraction, hi=1)
        self.release_windows = _num("release_windows", release_windows, lo=1, integer=True)
        self.phase_threshold = _num("phase_threshold", phase_threshold, lo=0, hi=np.pi)
        self.refine = bool(refine)
        self.search_back = _num("search_back", search_back, lo=0, integer=True)
        self.refine_exponent = _num("refine_exponent", refine_exponent, lo=0)
        self.refine_step = bool(refine_step)
        self.amplification = _num("amplification", amplification, lo=0)
        if 0 < self.amplification <= 1:
            raise ValueError(f"amplification must be 0 (off) or > 1, got {amplification!r}")
        self.params = K.dither_params(self.loop_rate, self.analysis_rate, self.dither_frequency,
                                      self.window, self.start_time, self.skip_windows,
                                      self.learn_windows, self.contact_fraction,
                                      self.contact_windows, self.release_fraction,
                                      self.release_windows, self.phase_threshold,
                                      self.search_back, self.refine_exponent,
                                      self.refine_step, self.amplification)
        super().__init__()

    def reset(self):
        """Forget all history (free level, contact state, events)."""
        from ..core import detection as K
        self.state, self.ring = K.dither_init(self.params)
        self.events = []
        self._search = None   # the last contact's onset search (samples kept from the ring)
        self._coarse = None   # its (time, position) before refinement
        self._refined = None

    def _declared(self, row):
        """A contact was declared at the sample of ``out`` row ``row``: keep the samples of its
        onset search and, with ``refine``, refine the event's onset now."""
        from ..core import detection as K
        self._search = K.onset_search(self.state, self.ring)
        self._coarse = (float(self.state[K.DT_EVENT_TIME]),
                        float(self.state[K.DT_EVENT_POSITION]))
        self._refined = None
        if self.refine:
            t, x = self.refined_onset()
            self.state[K.DT_EVENT_TIME] = row[K.C_EVENT_TIME] = t
            self.state[K.DT_EVENT_POSITION] = row[K.C_EVENT_POSITION] = x

    def refined_onset(self):
        """``(time [s], position [m])`` of the last declared contact's onset refined by the
        change point (:func:`palpate.core.detection.change_point.hinge_change_point`, over the
        first attenuated window and ``search_back`` windows before it), whether or not this
        detector refines its events itself; the first attenuated window's start when no rising
        force is found; None before a contact.  Computed once per contact, on first use."""
        if self._search is None:
            return None
        if self._refined is None:
            from ..core import detection as K
            j = K.refine_onset(self.params, self._search)
            t, x = self._search[0], self._search[1]
            self._refined = (float(t[j]), float(x[j])) if j >= 0 else self._coarse
        return self._refined

    def _flag(self):
        from ..core import detection as K
        return self.state[K.DT_CONTACT]

    def kernels_ahead(self) -> list:
        """``[(dispatcher, argument types)]`` of the kernel that :meth:`process` calls (its
        window analysis included), for a compiler in another process
        (:func:`palpate.simulation.compilation.compile_ahead`)."""
        from numba import typeof
        from ..core import detection as K
        series = typeof(np.empty(0))
        sig = (typeof(self.params), typeof(self.state), typeof(self.ring),
               series, series, series, series, typeof(np.empty((0, K.C_NCOLS))))
        return [(K.dither_detector_process, sig)]

    def dither(self, t):
        """Dither force (5.1) ``A_d sin(omega_d (t - start_time))`` for ``t >= start_time``, N."""
        tt = np.asarray(t, dtype=float)
        return np.where(tt >= self.start_time,
                        self.dither_amplitude * np.sin(2 * np.pi * self.dither_frequency
                                                       * (tt - self.start_time)), 0.0)

    @property
    def rejected(self) -> int:
        """Samples with a non-finite or absurd t, x, a or f (the last usable values stood in)."""
        from ..core import detection as K
        return int(self.state[K.DT_REJECTED])

    @property
    def magnitude_free(self):
        """Learned free-motion raw magnitude |X| (NaN until learned)."""
        from ..core import detection as K
        return float(self.state[K.DT_MAG_FREE])

    @property
    def magnitude_contact(self):
        """Mean raw magnitude over the windows of the last contact (NaN before)."""
        from ..core import detection as K
        n = self.state[K.DT_CMAG_N]
        return float(self.state[K.DT_CMAG_SUM] / n) if n > 0 else float("nan")

    def process(self, t, x, a, f=None) -> ContactResult:
        """Process one block of loop samples.

        Parameters
        ----------
        t : (n,) s;  x : (n,) slave position, m;  a : (n,) slave acceleration, m/s^2
        f : (n,) contact force estimate, N (for the change-point refinement; zeros if None)
        """
        from ..core import detection as K
        tt = _series("t", t)
        n = tt.shape[0]
        xx, aa = _series("x", x, n), _series("a", a, n)
        ff = np.zeros(n) if f is None else _series("f", f, n)
        out = np.empty((n, K.C_NCOLS))
        i = 0
        while i < n:  # the kernel stops at each declared contact
            i += K.dither_detector_process(self.params, self.state, self.ring, tt[i:], xx[i:],
                                           aa[i:], ff[i:], out[i:])
            if out[i - 1, K.C_EVENT] == K.EVENT_CONTACT:
                self._declared(out[i - 1])
        ev = _contact_events(out)
        for e in ev:
            if e["type"] == "contact":
                e["coarse_time"] = float(self.state[K.DT_EVENT_COARSE_TIME])
        self.events.extend(ev)
        mag = out[:, K.C_MAGNITUDE]
        ph = out[:, K.C_PHASE]
        dphi = np.angle(np.exp(1j * (ph - self.state[K.DT_PHASE_FREE])))
        return ContactResult(flag=out[:, K.C_FLAG] != 0, magnitude=mag,
                             magnitude_amplitude=mag * (2.0 / self.window), phase=ph,
                             phase_difference=dphi, events=ev)

    @property
    def excitation(self):
        """The slave dither (5.1) this detector analyses: ``(A_d [N], f_d [Hz], start [s])``."""
        return (self.dither_amplitude, self.dither_frequency, self.start_time)

    @property
    def onset_uncertainty(self):
        """One analysis window [s]: the onset lies at most this far before the first
        attenuated window."""
        return self.window / self.analysis_rate

    def summary(self, true_position=None) -> dict:
        """Summary fields ``contact.*`` of a run.

        ``magnitude_free`` / ``magnitude_contact`` are raw |X| (thesis Table 5.2 convention),
        ``*_amplitude`` the same as ``2|X|/N`` (m/s^2); ``reduction = 1 - contact/free``.
        """
        free, cont = self.magnitude_free, self.magnitude_contact
        s = {"method": self.method, "time": self.contact_time, "position": self.contact_position,
             "magnitude_free": free, "magnitude_contact": cont,
             "magnitude_free_amplitude": free * 2.0 / self.window,
             "magnitude_contact_amplitude": cont * 2.0 / self.window,
             "reduction": 1.0 - cont / free if free > 0 else float("nan")}
        if true_position is not None and s["position"] is not None:
            s["position_error"] = s["position"] - float(true_position)
        return s


#: Contact detectors by ``contact.method`` name.
CONTACT_DETECTORS: dict[str, type] = {cls.method: cls for cls in (ThresholdContactDetector,
                                                                   DitherContactDetector)}


@dataclass(frozen=True)
class DeformationResult:
    """Per-sample output of :class:`DeformationDetector` for one block.

    Attributes
    ----------
    reference : ndarray (n,)   learned elastic stiffness k_ref, N/m (NaN while not learned)
    flag : bool ndarray (n,)   a stiffness drop has been confirmed (latched until reset)
    trigger : bool ndarray (n,) True at the sample where a drop was confirmed (countermeasure)
    events : list of dict      plastic-deformation / rupture events reported in this block
    """

    reference: np.ndarray = field(repr=False)
    flag: np.ndarray = field(repr=False)
    trigger: np.ndarray = field(repr=False)
    events: list


class DeformationDetector:
    """Plastic-deformation and rupture detection on the online stiffness estimate (ch. 6).

    The converged elastic stiffness ``k_ref`` is learned once the estimate is stable within
    ``tolerance`` over ``settle_time`` (standard deviation and drift between the two halves of
    the window both ``<= tolerance |mean|``); a drop below
    ``(1 - drop_fraction) k_ref`` held for ``hold_time`` confirms plastic flow (``trigger``: the
    moment to start a countermeasure); after ``after_time`` more the event
    ``{"type": "plastic-deformation", "time", "position", "stiffness_before", "stiffness_after",
    "reduction"}`` is reported with ``time``/``position`` at the start of the drop,
    ``stiffness_after`` the mean estimate over the last ``average_time`` and
    ``reduction = 1 - after/before`` (Table 6.1: 96.6%).  Detection latency is therefore
    ``hold_time`` (trigger) and ``hold_time + after_time`` (report) after the estimate falls.

    Rupture: ``{"type": "rupture", "time", "position", "force"}`` when, while in contact, the
    force falls below ``(1 - rupture_fraction)`` x its peak (peak >= ``rupture_min_force``)
    while the slave is more than ``rupture_depth`` beyond the position of the peak, for
    ``rupture_hold_time``; ``force`` is the peak force before the collapse.  Rupture detection
    is armed once the elastic reference has been learned in the current contact, so the
    decaying impact shock of a damped contact is not mistaken for a collapse.

    Parameters
    ----------
    sample_rate : float, default 1e4    Hz of the samples given to :meth:`process`
    settle_time : float, default 0.2    s
    tolerance : float, default 0.05
    check_time : float, default 0.01    s between stability checks
    drop_fraction : float, default 0.5
    hold_time : float, default 0.02     s
    after_time : float, default 0.05    s
    average_time : float, default 0.01  s
    relearn : bool, default True        forget k_ref when contact is lost
    min_stiffness : float, default 0    N/m
    rupture_fraction : float, default 0.5
    rupture_min_force : float, default 0.5   N
    rupture_depth : float, default 1e-4      m
    rupture_hold_time : float, default 0.005 s
    """

    def __init__(self, sample_rate=1e4, settle_time=0.2, tolerance=0.05, check_time=0.01,
                 drop_fraction=0.5, hold_time=0.02, after_time=0.05, average_time=0.01,
                 relearn=True, min_stiffness=0.0, rupture_fraction=0.5, rupture_min_force=0.5,
                 rupture_depth=1e-4, rupture_hold_time=0.005):
        from ..core import detection as K
        self.sample_rate = _num("sample_rate", sample_rate, lo=0, lo_open=True)
        pos = dict(lo=0, lo_open=True)
        self.settle_time = _num("settle_time", settle_time, **pos)
        self.tolerance = _num("tolerance", tolerance, **pos)
        self.check_time = _num("check_time", check_time, **pos)
        self.drop_fraction = _num("drop_fraction", drop_fraction, lo=0, lo_open=True, hi=1,
                                  hi_open=True)
        self.hold_time = _num("hold_time", hold_time, **pos)
        self.after_time = _num("after_time", after_time, **pos)
        self.average_time = _num("average_time", average_time, lo=0, lo_open=True,
                                 hi=self.after_time)
        self.relearn = bool(relearn)
        self.min_stiffness = _num("min_stiffness", min_stiffness, lo=0)
        self.rupture_fraction = _num("rupture_fraction", rupture_fraction, lo=0, lo_open=True,
                                     hi=1, hi_open=True)
        self.rupture_min_force = _num("rupture_min_force", rupture_min_force, lo=0)
        self.rupture_depth = _num("rupture_depth", rupture_depth, lo=0)
        self.rupture_hold_time = _num("rupture_hold_time", rupture_hold_time, **pos)
        self.params = K.deformation_params(
            self.sample_rate, self.settle_time, self.tolerance, self.check_time,
            self.drop_fraction, self.hold_time, self.after_time, self.average_time, self.relearn,
            self.min_stiffness, self.rupture_fraction, self.rupture_min_force, self.rupture_depth,
            self.rupture_hold_time)
        self.reset()

    def reset(self):
        """Forget all history."""
        from ..core import detection as K
        self.state, self.ring = K.deformation_init(self.params)
        self.events: list = []

    @property
    def rejected(self) -> int:
        """Samples skipped for a non-finite or absurd t, x, f or (while valid) k."""
        from ..core import detection as K
        return int(self.state[K.DFS_REJECTED])

    @property
    def reference(self):
        """Learned elastic stiffness k_ref (N/m), NaN while not learned."""
        from ..core import detection as K
        return float(self.state[K.DFS_REF]) if self.state[K.DFS_LEARNED] else float("nan")

    def process(self, t, x, f, k, valid=None) -> DeformationResult:
        """Process one block.

        Parameters
        ----------
        t : (n,) s;  x : (n,) slave position, m;  f : (n,) contact force, N
        k : (n,) stiffness estimate, N/m (NaN: invalid sample)
        valid : (n,) bool/0-1, contact flag; default all True
        """
        from ..core import detection as K
        tt = _series("t", t)
        n = tt.shape[0]
        xx, ff, kk = _series("x", x, n), _series("f", f, n), _series("k", k, n)
        vv = np.ones(n) if valid is None else _series("valid", valid, n)
        out = np.empty((n, K.DO_NCOLS))
        K.deformation_detector_process(self.params, self.state, self.ring, tt, xx, ff, kk, vv, out)
        ev = []
        for i in np.nonzero(out[:, K.DO_EVENT] == K.EVENT_PLASTIC)[0].tolist() + \
                np.nonzero(out[:, K.DO_EVENT] == K.EVENT_RUPTURE)[0].tolist():
            if out[i, K.DO_EVENT] == K.EVENT_PLASTIC:
                ev.append({"type": "plastic-deformation", "time": float(out[i, K.DO_EV_TIME]),
                           "position": float(out[i, K.DO_EV_POSITION]),
                           "stiffness_before": float(out[i, K.DO_EV_BEFORE]),
                           # an elastic model fitted to the onset of plastic flow can
                           # dip below zero: a finding, reported as it is (not clipped)
                           "stiffness_after": float(out[i, K.DO_EV_AFTER]),
                           "reduction": float(out[i, K.DO_EV_REDUCTION]),
                           "reported_time": float(tt[i])})
            else:
                ev.append({"type": "rupture", "time": float(out[i, K.DO_EV_TIME]),
                           "position": float(out[i, K.DO_EV_POSITION]),
                           "force": float(out[i, K.DO_EV_FORCE]),
                           "reported_time": float(tt[i])})
        ev.sort(key=lambda e: e["reported_time"])
        self.events.extend(ev)
        return DeformationResult(reference=out[:, K.DO_REFERENCE], flag=out[:, K.DO_FLAG] != 0,
                                 trigger=out[:, K.DO_EVENT] == K.EVENT_DROP, events=ev)


def _shape_fits(tt, ff, taus, post):
    """Squared residuals (taus × exponents m in {1, 1.25, ..., 2.5}) of the three shapes of a
    rise (ramp on ``tt[post:]``; offset + ramp; offset + step + ramp), inf where a constraint
    fails: :func:`palpate.core.detection.change_point.rise_shape_residuals`."""
    from ..core.detection.change_point import RISE_EXPONENTS, rise_shape_residuals
    shape = (taus.size, RISE_EXPONENTS)
    ramp, both, step = np.empty(shape), np.empty(shape), np.empty(shape)
    rise_shape_residuals(np.ascontiguousarray(tt, dtype=float),
                         np.ascontiguousarray(ff, dtype=float),
                         np.ascontiguousarray(taus, dtype=float), int(post), ramp, both, step)
    return ramp, both, step


def warm_up_force_onset() -> None:
    """Compile (or load) the kernel of :func:`force_onset`'s shape fit for the argument types
    it is called with, without calling it."""
    from numba import float64, int64
    from ..core.detection.change_point import rise_shape_residuals
    v, m = float64[::1], float64[:, ::1]
    rise_shape_residuals.compile((v, v, v, int64, m, m, m))


def _best_tau(taus, R):
    """The onset of least residual (the first in (tau, m) order)."""
    return float(taus[np.unravel_index(int(np.argmin(R)), R.shape)[0]])


def force_onset(t, f, x, search_from, search_to, baseline_until, k_sigma=6.0,
                min_rise=0.02, lag=0.0, fit_span=10.0):
    """Back-date a contact onset on the force: a noise-adaptive change point refined by the
    shape of the rising force.

    1. Free-motion band: the median of ``f`` over ``t < baseline_until`` plus
       ``max(k_sigma * sigma, min_rise)``, ``sigma`` the robust (MAD) standard deviation there.
    2. Crossing: the first sample in ``[search_from, search_to]`` from which the force stays
       above the band to ``search_to``, walked back to the last sample not above
       ``median + max(2 sigma, min_rise / 4)``.
    3. Shape: on the samples from the earliest candidate onset until the force reaches
       ``fit_span`` times the band height, least squares of the hinge
       ``f - median = b ((t - tau)+)^m`` over a grid of onsets ``tau`` before the crossing and
       exponents ``m`` in {1, 1.25, ..., 2.5} (KV ramp to Hunt-Crossley ``k (v t)^n``, with a
       little extra curvature for the observer's low-pass), and of the same with a step,
       ``+ s H(t - tau)``, ``s >= 0``: a Kelvin-Voigt contact starts with the damping force
       ``D v`` at impact, which a ramp alone would place too early (by ``D v / (K v)`` s).
       The step model is kept only when it lowers the residual by more than 25 residual
       variances (a 5-sigma test).  The onset is the best ``tau`` minus ``lag``, the
       observer's delay of a ramp (1/Gobs).

    Parameters
    ----------
    t, f, x : ndarray
        Time [s], contact force [N] and slave position [m], same length.
    search_from, search_to : float
        Search interval [s] (e.g. one window before the first attenuated window, and the
        declaration).
    baseline_until : float
        End of the free-motion stretch used for the band [s].
    lag : float
        Delay of the force measurement [s] (RFOB: 1/Gobs), removed from the onset.

    Returns
    -------
    (time, position) or None
        The onset and the slave position there (linearly interpolated); None when no onset is
        found (e.g. no free-motion samples, or the force is not above the band at the end).
    """
    t = _series("t", t)
    f, x = _series("f", f, t.shape[0]), _series("x", x, t.shape[0])
    good = np.isfinite(t) & np.isfinite(f) & np.isfinite(x)
    if not good.all():  # one bad sample costs one sample
        t, f, x = t[good], f[good], x[good]
    free = t < baseline_until
    if free.sum() < 10:
        return None
    med = float(np.median(f[free]))
    sigma = 1.4826 * float(np.median(np.abs(f[free] - med)))
    height = max(k_sigma * sigma, min_rise)
    band = med + height
    idx = np.flatnonzero((t >= search_from) & (t <= search_to))
    if idx.size == 0:
        return None
    above = f[idx] > band
    if not above[-1]:
        return None
    below = np.flatnonzero(~above)
    start = idx[below[-1] + 1] if below.size else idx[0]
    j = start
    floor = med + max(2.0 * sigma, 0.25 * min_rise)
    while j > idx[0] and f[j - 1] > floor:
        j -= 1
    # shape fit on the rise
    end = j
    while end < idx[-1] and f[end] - med < fit_span * height:
        end += 1
    tj = t[j]
    onset = tj
    if end - j >= 5:
        dt = t[1] - t[0] if t.size > 1 else 1e-4
        span = max(t[end] - tj, dt)
        taus = np.linspace(tj - 2.0 * span, tj, 201)
        # the ramp alone on the rise; against a step at the onset on a window from the
        # earliest candidate onset (not before the search), where the samples before an
        # onset stay at the baseline
        w0 = min(max(int(np.searchsorted(t, taus[0], "left")), int(idx[0])), j)
        tt, ff = t[w0:end + 1], f[w0:end + 1] - med
        ramp, both, step = _shape_fits(tt, ff, taus, j - w0)
        if np.isfinite(ramp).any():
            onset = _best_tau(taus, ramp)
            ra, rs = float(np.min(both)), float(np.min(step))
            if np.isfinite(rs) and ra - rs > 25.0 * ra / tt.size:  # a 5-sigma better fit
                onset = _best_tau(taus, step)
    onset -= lag
    if onset < t[0]:
        onset = t[0]
    return float(onset), float(np.interp(onset, t, x))
