"""Contact detectors (thesis ch. 5), over the streaming kernels of
:mod:`palpate.core.detection`: the force threshold with arm time (§5.1, Appendix A,
:class:`ThresholdContactDetector`) and the dither (5.1) + Goertzel (5.3) attenuation of the
slave acceleration (§5.2, :class:`DitherContactDetector`), their per-block
:class:`ContactResult` and the registry :data:`CONTACT_DETECTORS`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .validation import as_series, number

__all__ = ["ContactResult", "ThresholdContactDetector", "DitherContactDetector",
           "CONTACT_DETECTORS"]


@dataclass(frozen=True)
class ContactResult:
    """Per-sample output of a contact detector for one block.

    Attributes
    ----------
    flag : bool ndarray (n,)          contact state after each sample
    magnitude : ndarray (n,)          raw Goertzel ``|X|`` of the last completed window (NaN for
                                      the threshold detector / before the first window)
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
        self.threshold = number("threshold", threshold)
        self.arm_time = number("arm_time", arm_time)
        self.release = None if release is None else number("release", release)
        self.release_samples = number("release_samples", release_samples, lo=1, integer=True)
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
        """Process one block of loop samples.

        Parameters
        ----------
        t : array_like, shape (n,)
            Time [s].
        x : array_like, shape (n,)
            Slave position [m] (the detected environment position is ``x`` at the trigger).
        f : array_like, shape (n,)
            Contact force (estimate) [N], compressive-positive.

        Returns
        -------
        ContactResult
            The contact flag after each sample and the events of the block (no Goertzel
            magnitudes or phases: NaN).
        """
        from ..core import detection as K
        tt = as_series("t", t)
        n = tt.shape[0]
        xx, ff = as_series("x", x, n), as_series("f", f, n)
        out = np.empty((n, K.C_NCOLS))
        K.threshold_detector_process(self.params, self.state, tt, xx, ff, out)
        ev = _contact_events(out)
        self.events.extend(ev)
        nan = np.full(n, np.nan)
        return ContactResult(flag=out[:, K.C_FLAG] != 0, magnitude=nan, magnitude_amplitude=nan,
                             phase=nan, phase_difference=nan, events=ev)

    def summary(self, true_position=None) -> dict:
        """Summary fields ``contact.*`` (time, position, and position_error if the truth is
        given).

        Parameters
        ----------
        true_position : float, optional
            The environment's true position [m]; when given (and a contact was detected),
            ``position_error = position - true_position`` [m] is added.

        Returns
        -------
        dict
            ``method``, ``time`` [s] and ``position`` [m] of the first contact (None without
            one), and ``position_error`` [m].
        """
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
        self.loop_rate = number("loop_rate", loop_rate, lo=0, lo_open=True)
        self.analysis_rate = number("analysis_rate", analysis_rate, lo=0, lo_open=True,
                                  hi=self.loop_rate)
        ratio = self.loop_rate / self.analysis_rate
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(f"analysis_rate must divide loop_rate ({self.loop_rate:g} Hz), "
                             f"got {analysis_rate!r}")
        self.decimation = int(round(ratio))
        self.dither_frequency = number("dither_frequency", dither_frequency, lo=0, lo_open=True,
                                     hi=self.analysis_rate / 2, hi_open=True)
        self.dither_amplitude = number("dither_amplitude", dither_amplitude, lo=0)
        self.window = number("window", window, lo=2, integer=True)
        self.start_time = number("start_time", start_time)
        self.skip_windows = number("skip_windows", skip_windows, lo=0, integer=True)
        self.learn_windows = number("learn_windows", learn_windows, lo=1, integer=True)
        self.contact_fraction = number("contact_fraction", contact_fraction, lo=0, lo_open=True,
                                     hi=1, hi_open=True)
        self.contact_windows = number("contact_windows", contact_windows, lo=1, integer=True)
        self.release_fraction = number("release_fraction", release_fraction,
                                     lo=self.contact_fraction, hi=1)
        self.release_windows = number("release_windows", release_windows, lo=1, integer=True)
        self.phase_threshold = number("phase_threshold", phase_threshold, lo=0, hi=np.pi)
        self.refine = bool(refine)
        self.search_back = number("search_back", search_back, lo=0, integer=True)
        self.refine_exponent = number("refine_exponent", refine_exponent, lo=0)
        self.refine_step = bool(refine_step)
        self.amplification = number("amplification", amplification, lo=0)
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
        """Dither force (5.1) ``A_d sin(omega_d (t - start_time))`` for ``t >= start_time``, N.

        Parameters
        ----------
        t : float or array_like
            Time [s].

        Returns
        -------
        float or ndarray
            The dither force [N] (``A_d = dither_amplitude``, ``omega_d = 2 pi
            dither_frequency``), 0 before ``start_time``; the shape of ``t``.
        """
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
        """Learned free-motion raw magnitude ``|X|`` (NaN until learned)."""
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
        t : array_like, shape (n,)
            Time [s], at ``loop_rate``.
        x : array_like, shape (n,)
            Slave position [m].
        a : array_like, shape (n,)
            Slave acceleration [m/s^2] (decimated and analysed at the dither frequency).
        f : array_like, shape (n,), optional
            Contact force estimate [N], for the change-point refinement of the onset; zeros
            if None (default).

        Returns
        -------
        ContactResult
            Per-sample contact flag, Goertzel magnitude (raw and as an amplitude [m/s^2]),
            phase and phase difference [rad], and the events of the block.
        """
        from ..core import detection as K
        tt = as_series("t", t)
        n = tt.shape[0]
        xx, aa = as_series("x", x, n), as_series("a", a, n)
        ff = np.zeros(n) if f is None else as_series("f", f, n)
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

        ``magnitude_free`` / ``magnitude_contact`` are raw ``|X|`` (thesis Table 5.2
        convention), ``*_amplitude`` the same as ``2|X|/N`` (m/s^2);
        ``reduction = 1 - contact/free``.

        Parameters
        ----------
        true_position : float, optional
            The environment's true position [m]; when given (and a contact was detected),
            ``position_error = position - true_position`` [m] is added.

        Returns
        -------
        dict
            ``method``, ``time`` [s], ``position`` [m], the magnitudes above, ``reduction``
            [-] and ``position_error`` [m].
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
