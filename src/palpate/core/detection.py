"""Streaming contact / deformation / rupture detection kernels (thesis ch. 5 and 6).

Every kernel is called once per block of loop samples (arrays in, arrays out) and keeps its
memory in float64 ``state`` (and ``ring``) arrays, so blocks can have any length, including 1.
Layouts are given by the integer constants below; ``*_init`` helpers allocate the arrays.
Status is reported through the ``out`` columns; kernels never raise.

Output layout shared by the contact detectors: ``out`` is float64[n, C_NCOLS]
  C_FLAG            contact flag after this sample (0/1)
  C_EVENT           0 none, 1 contact declared at this sample, 2 release at this sample
  C_EVENT_TIME      event time (s; back-dated/refined onset for contact), NaN when no event
  C_EVENT_POSITION  slave position at that time (m), NaN when no event
  C_MAGNITUDE       raw Goertzel magnitude |X| of the last completed window (dither; NaN before)
  C_PHASE           phase of that window, rad, referenced to the analysis start (dither; NaN before)

1. Threshold detector (§5.1, Appendix A)
   params[TH_NPARAMS]: TH_THRESHOLD (N), TH_ARM_TIME (s; trigger needs t > arm, strict, and
     f >= threshold, as Appendix A), TH_RELEASE (N; release when f < TH_RELEASE for
     TH_RELEASE_SAMPLES samples; NaN: latched like Appendix A's ``trigger``),
     TH_RELEASE_SAMPLES, TH_REARM (1: trigger again after a release)
   state[TH_NSTATE]: TS_TRIGGERED, TS_FLAG, TS_TIME, TS_POSITION, TS_COUNT, TS_LOW_RUN
   threshold_detector_process(params, state, t, x, f, out) -> int events

2. Dither detector (§5.2): decimation by D (boxcar mean) of the slave acceleration, Goertzel
   (5.3) on consecutive windows of N analysis samples at omega = 2 pi f_d D / f_s rad/sample;
   the window grid starts at the first sample with t >= DP_START_TIME (dither start).
   params[DP_NPARAMS]: DP_DECIMATION (D), DP_WINDOW (N), DP_OMEGA (rad/analysis sample),
     DP_START_TIME (s), DP_SKIP_WINDOWS (ignored after the start), DP_LEARN_WINDOWS (mean of
     their magnitudes = free level |X|_free, circular mean of their phases = free phase),
     DP_CONTACT_FRACTION, DP_CONTACT_WINDOWS (M: contact after M consecutive windows with
     |X| < fraction |X|_free), DP_RELEASE_FRACTION, DP_RELEASE_WINDOWS (release after that many
     consecutive windows with |X| > release_fraction |X|_free: hysteresis),
     DP_PHASE_THRESHOLD (rad, > 0 enables the phase cue: a window with |phase - free phase| >=
     threshold and |X| < release_fraction |X|_free also counts as attenuated; 0 off),
     DP_REFINE (0: onset = start of the first attenuated window; 1: change point on the force
     ring), DP_SEARCH_BACK (windows before the first attenuated one searched for the change
     point), DP_REFINE_EXPONENT (n of the post-contact force model, below; <= 0: searched),
     DP_REFINE_STEP (1: allow a step at the onset in that model),
     DP_AMPLIFICATION (> 1: a window above this multiple of the free level also counts as
     contact, for soft contacts whose resonance lies near the dither; 0: off)
   state[DP_NSTATE]: see DS_* constants (free level DS_MAG_FREE, DS_PHASE_FREE, DS_LEARNED,
     contact DS_CONTACT, last contact DS_EVENT_TIME / DS_EVENT_POSITION / DS_EVENT_COARSE_TIME,
     mean in-contact magnitude DS_CMAG_SUM / DS_CMAG_N, DS_N_CONTACTS)
   ring[L, RING_NCOLS] (RING_TIME, RING_POSITION, RING_FORCE): last L loop samples,
     L = (DP_CONTACT_WINDOWS + DP_SEARCH_BACK + 2) * N * D (see dither_ring_length)
   dither_detector_process(params, state, ring, t, x, a, f, out) -> int events
   Change point (:func:`hinge_change_point`): over the ring from the search start to now, for
   each candidate onset tau in [start of window (first - SEARCH_BACK), end of the first
   attenuated window] the kernel fits f = c [+ s H(t - tau)] + b ((t - tau)+)^n by least
   squares and keeps the tau of least residual with b > 0 (s >= 0) (two-segment "hinge" model;
   DP_REFINE_EXPONENT > 0 fixes n, <= 0 searches n in {1, 1.1, ..., 2}); without a valid fit it
   falls back to the window back-dating.

3. Deformation + rupture detector (ch. 6) on the stiffness estimate stream k_hat.
   params[DF_NPARAMS]: DF_SETTLE (samples of the settle window), DF_TOLERANCE (stable when the
     standard deviation and the difference of the two half-window means are both
     <= tol |mean| over the settle window), DF_CHECK (evaluate stability every
     that many samples), DF_DROP_FRACTION (drop when k_hat < (1 - fraction) k_ref),
     DF_HOLD (samples the drop must persist), DF_AFTER (samples after the hold before the
     event is reported), DF_AVERAGE (stiffness_after = mean k_hat over the last DF_AVERAGE
     samples of the after window), DF_RELEARN (1: forget k_ref when ``valid`` drops to 0),
     DF_MIN_STIFFNESS (reference must exceed it), DF_RUPTURE_FRACTION (force below
     (1 - fraction) x its peak), DF_RUPTURE_MIN_FORCE (peak needed, N), DF_RUPTURE_DEPTH
     (position must exceed the position at the peak by this, m), DF_RUPTURE_HOLD (samples the
     force must stay collapsed; the event time/position are those of the collapse onset)
   state[DF_NSTATE]: DFS_* constants; ring float64[DF_SETTLE] of recent k_hat.
   out float64[n, DO_NCOLS]: DO_REFERENCE (k_ref, NaN until learned), DO_FLAG (1 after a drop
     was confirmed, latched until reset), DO_EVENT (0 none, 3 drop confirmed = countermeasure
     trigger, 1 plastic-deformation event reported, 2 rupture), DO_EV_TIME (onset of the drop or
     of the collapse, s), DO_EV_POSITION (m), DO_EV_BEFORE, DO_EV_AFTER (N/m), DO_EV_REDUCTION
     (1 - after/before), DO_EV_FORCE (rupture: peak force before collapse, N); NaN elsewhere.
   deformation_detector_process(params, state, ring, t, x, f, k, valid, out) -> int events
   After a reported plastic-deformation event the reference is re-learned.  Rupture detection
   is armed once a reference has been learned in the current contact (so the impact shock
   force of a KV contact, which decays while the penetration grows, is not a rupture); the
   force peak is tracked from then on.
"""
from __future__ import annotations

import numpy as np
import numba as nb

NAN = np.nan

# ----------------------------------------------------------------------------- shared output
C_FLAG = 0
C_EVENT = 1
C_EVENT_TIME = 2
C_EVENT_POSITION = 3
C_MAGNITUDE = 4
C_PHASE = 5
C_NCOLS = 6

EVENT_NONE = 0
EVENT_CONTACT = 1
EVENT_RELEASE = 2

# ----------------------------------------------------------------------------- threshold
TH_THRESHOLD = 0
TH_ARM_TIME = 1
TH_RELEASE = 2
TH_RELEASE_SAMPLES = 3
TH_REARM = 4
TH_NPARAMS = 5

TS_TRIGGERED = 0
TS_FLAG = 1
TS_TIME = 2
TS_POSITION = 3
TS_COUNT = 4
TS_LOW_RUN = 5
TH_NSTATE = 6

# ----------------------------------------------------------------------------- dither
DP_DECIMATION = 0
DP_WINDOW = 1
DP_OMEGA = 2
DP_START_TIME = 3
DP_SKIP_WINDOWS = 4
DP_LEARN_WINDOWS = 5
DP_CONTACT_FRACTION = 6
DP_CONTACT_WINDOWS = 7
DP_RELEASE_FRACTION = 8
DP_RELEASE_WINDOWS = 9
DP_PHASE_THRESHOLD = 10
DP_REFINE = 11
DP_SEARCH_BACK = 12
DP_REFINE_EXPONENT = 13
DP_REFINE_STEP = 14
DP_AMPLIFICATION = 15
DP_NPARAMS = 16

DS_STARTED = 0
DS_SAMPLE = 1          # loop samples processed since the analysis start
DS_T_START = 2
DS_DEC_ACC = 3
DS_DEC_CNT = 4
DS_S1 = 5
DS_S2 = 6
DS_GCNT = 7            # analysis samples in the current window
DS_WIN = 8             # completed windows
DS_MAG = 9
DS_PHASE = 10
DS_FREE_SUM = 11
DS_FREE_RE = 12
DS_FREE_IM = 13
DS_FREE_N = 14
DS_MAG_FREE = 15
DS_PHASE_FREE = 16
DS_LEARNED = 17
DS_CONTACT = 18
DS_LOW_RUN = 19
DS_HIGH_RUN = 20
DS_RUN_FIRST = 21      # index of the first attenuated window of the current run
DS_EVENT_TIME = 22
DS_EVENT_POSITION = 23
DS_EVENT_COARSE_TIME = 24
DS_N_CONTACTS = 25
DS_CMAG_SUM = 26
DS_CMAG_N = 27
DS_RELEASE_TIME = 28
DP_NSTATE = 29

RING_TIME = 0
RING_POSITION = 1
RING_FORCE = 2
RING_NCOLS = 3

# ----------------------------------------------------------------------------- deformation
DF_SETTLE = 0
DF_TOLERANCE = 1
DF_CHECK = 2
DF_DROP_FRACTION = 3
DF_HOLD = 4
DF_AFTER = 5
DF_AVERAGE = 6
DF_RELEARN = 7
DF_MIN_STIFFNESS = 8
DF_RUPTURE_FRACTION = 9
DF_RUPTURE_MIN_FORCE = 10
DF_RUPTURE_DEPTH = 11
DF_RUPTURE_HOLD = 12
DF_NPARAMS = 13

DFS_RPOS = 0
DFS_RCOUNT = 1
DFS_SINCE_CHECK = 2
DFS_REF = 3
DFS_LEARNED = 4
DFS_RUN = 5
DFS_RUN_TIME = 6
DFS_RUN_POS = 7
DFS_PENDING = 8
DFS_PEND_COUNT = 9
DFS_AVG_SUM = 10
DFS_AVG_N = 11
DFS_FLAG = 12
DFS_N_EVENTS = 13
DFS_PEAK_F = 14
DFS_PEAK_X = 15
DFS_RUP_RUN = 16
DFS_RUP_TIME = 17
DFS_RUP_POS = 18
DFS_RUPTURED = 19
DFS_PREV_VALID = 20
DFS_EV_TIME = 21
DFS_EV_POS = 22
DFS_EV_BEFORE = 23
DFS_ARMED = 24          # rupture detection armed (reference learned in this contact)
DF_NSTATE = 25

DO_REFERENCE = 0
DO_FLAG = 1
DO_EVENT = 2
DO_EV_TIME = 3
DO_EV_POSITION = 4
DO_EV_BEFORE = 5
DO_EV_AFTER = 6
DO_EV_REDUCTION = 7
DO_EV_FORCE = 8
DO_NCOLS = 9

EVENT_PLASTIC = 1
EVENT_RUPTURE = 2
EVENT_DROP = 3


# ============================================================================= helpers (Python)

def threshold_params(threshold=0.1, arm_time=0.3, release=np.nan, release_samples=1, rearm=False):
    p = np.zeros(TH_NPARAMS)
    p[TH_THRESHOLD] = threshold
    p[TH_ARM_TIME] = arm_time
    p[TH_RELEASE] = release
    p[TH_RELEASE_SAMPLES] = release_samples
    p[TH_REARM] = 1.0 if rearm else 0.0
    return p


def threshold_init():
    return np.zeros(TH_NSTATE)


def dither_params(loop_rate=1e4, analysis_rate=200.0, dither_frequency=10.0, window=20,
                  start_time=0.5, skip_windows=1, learn_windows=3, contact_fraction=0.3,
                  contact_windows=2, release_fraction=0.6, release_windows=2,
                  phase_threshold=0.0, refine=True, search_back=1, refine_exponent=0.0, refine_step=True,
                  amplification=0.0):
    p = np.zeros(DP_NPARAMS)
    D = int(round(loop_rate / analysis_rate))
    p[DP_DECIMATION] = D
    p[DP_WINDOW] = window
    p[DP_OMEGA] = 2.0 * np.pi * dither_frequency * D / loop_rate
    p[DP_START_TIME] = start_time
    p[DP_SKIP_WINDOWS] = skip_windows
    p[DP_LEARN_WINDOWS] = learn_windows
    p[DP_CONTACT_FRACTION] = contact_fraction
    p[DP_CONTACT_WINDOWS] = contact_windows
    p[DP_RELEASE_FRACTION] = release_fraction
    p[DP_RELEASE_WINDOWS] = release_windows
    p[DP_PHASE_THRESHOLD] = phase_threshold
    p[DP_REFINE] = 1.0 if refine else 0.0
    p[DP_SEARCH_BACK] = search_back
    p[DP_REFINE_EXPONENT] = refine_exponent
    p[DP_REFINE_STEP] = 1.0 if refine_step else 0.0
    p[DP_AMPLIFICATION] = amplification
    return p


def dither_ring_length(params):
    """Loop samples the ring must hold for the back-dating search."""
    return int((params[DP_CONTACT_WINDOWS] + params[DP_SEARCH_BACK] + 2)
               * params[DP_WINDOW] * params[DP_DECIMATION])


def dither_init(params):
    """``(state, ring)`` for :func:`dither_detector_process`."""
    state = np.zeros(DP_NSTATE)
    state[DS_MAG] = NAN
    state[DS_PHASE] = NAN
    state[DS_EVENT_TIME] = NAN
    state[DS_EVENT_POSITION] = NAN
    state[DS_EVENT_COARSE_TIME] = NAN
    state[DS_RELEASE_TIME] = NAN
    state[DS_MAG_FREE] = NAN
    state[DS_PHASE_FREE] = NAN
    ring = np.zeros((dither_ring_length(params), RING_NCOLS))
    return state, ring


def deformation_params(sample_rate=1e4, settle_time=0.2, tolerance=0.05, check_time=0.01,
                       drop_fraction=0.5, hold_time=0.02, after_time=0.05, average_time=0.01,
                       relearn=True, min_stiffness=0.0, rupture_fraction=0.5,
                       rupture_min_force=0.5, rupture_depth=1e-4, rupture_hold_time=0.005):
    p = np.zeros(DF_NPARAMS)
    s = lambda v: max(1, int(round(v * sample_rate)))  # noqa: E731
    p[DF_SETTLE] = s(settle_time)
    p[DF_TOLERANCE] = tolerance
    p[DF_CHECK] = s(check_time)
    p[DF_DROP_FRACTION] = drop_fraction
    p[DF_HOLD] = s(hold_time)
    p[DF_AFTER] = s(after_time)
    p[DF_AVERAGE] = min(s(average_time), p[DF_AFTER])
    p[DF_RELEARN] = 1.0 if relearn else 0.0
    p[DF_MIN_STIFFNESS] = min_stiffness
    p[DF_RUPTURE_FRACTION] = rupture_fraction
    p[DF_RUPTURE_MIN_FORCE] = rupture_min_force
    p[DF_RUPTURE_DEPTH] = rupture_depth
    p[DF_RUPTURE_HOLD] = s(rupture_hold_time)
    return p


def deformation_init(params):
    """``(state, ring)`` for :func:`deformation_detector_process`."""
    state = np.zeros(DF_NSTATE)
    state[DFS_REF] = NAN
    state[DFS_PEAK_F] = 0.0
    ring = np.zeros(int(params[DF_SETTLE]))
    return state, ring


# ============================================================================= kernels

@nb.njit(cache=True, fastmath=False)
def threshold_detector_process(params, state, t, x, f, out):
    """Force-threshold contact detection (§5.1) over one block; returns the number of events."""
    th = params[TH_THRESHOLD]
    arm = params[TH_ARM_TIME]
    rel = params[TH_RELEASE]
    nrel = params[TH_RELEASE_SAMPLES]
    nev = 0
    for i in range(t.shape[0]):
        out[i, C_EVENT] = EVENT_NONE
        out[i, C_EVENT_TIME] = NAN
        out[i, C_EVENT_POSITION] = NAN
        out[i, C_MAGNITUDE] = NAN
        out[i, C_PHASE] = NAN
        if state[TS_TRIGGERED] == 0.0:
            if t[i] > arm and f[i] >= th:
                state[TS_TRIGGERED] = 1.0
                state[TS_FLAG] = 1.0
                state[TS_TIME] = t[i]
                state[TS_POSITION] = x[i]
                state[TS_COUNT] += 1.0
                state[TS_LOW_RUN] = 0.0
                out[i, C_EVENT] = EVENT_CONTACT
                out[i, C_EVENT_TIME] = t[i]
                out[i, C_EVENT_POSITION] = x[i]
                nev += 1
        elif state[TS_FLAG] != 0.0 and rel == rel:  # release enabled (not NaN)
            if f[i] < rel:
                state[TS_LOW_RUN] += 1.0
                if state[TS_LOW_RUN] >= nrel:
                    state[TS_FLAG] = 0.0
                    out[i, C_EVENT] = EVENT_RELEASE
                    out[i, C_EVENT_TIME] = t[i]
                    out[i, C_EVENT_POSITION] = x[i]
                    nev += 1
                    if params[TH_REARM] != 0.0:
                        state[TS_TRIGGERED] = 0.0
            else:
                state[TS_LOW_RUN] = 0.0
        out[i, C_FLAG] = state[TS_FLAG]
    return nev


@nb.njit(cache=True, fastmath=False)
def _ring_index(s, L):
    return int(s % L)


@nb.njit(cache=True, fastmath=False)
def _hinge_sse(f, j, table, cumt, cumt2, suff, sf, sff, step):
    """Least-squares residual at onset ``j`` of ``c + b g(i - j)`` (``step`` False) or
    ``c + s H(i >= j) + b g(i - j)`` (``step`` True); inf unless ``b > 0`` (and ``s >= 0``)."""
    L = f.shape[0]
    cnt = L - j
    sg = cumt[cnt]
    sgg = cumt2[cnt]
    sh = float(cnt)
    sfh = suff[j]
    sfg = 0.0
    for i in range(j, L):
        sfg += f[i] * table[i - j]
    # 3-parameter normal equations [[L, sh, sg], [sh, sh, sg], [sg, sg, sgg]]
    a11 = float(L)
    a12 = sh
    a13 = sg
    a22 = sh
    a23 = sg
    a33 = sgg
    det = (a11 * (a22 * a33 - a23 * a23) - a12 * (a12 * a33 - a23 * a13)
           + a13 * (a12 * a23 - a22 * a13))
    if not step:
        det2 = a11 * a33 - a13 * a13
        if det2 > 0.0:
            c = (a33 * sf - a13 * sfg) / det2
            b = (a11 * sfg - a13 * sf) / det2
            if b > 0.0:
                return sff - c * sf - b * sfg
        return np.inf
    if det > 1e-12 * a11 * a22 * a33:
        c = (sf * (a22 * a33 - a23 * a23) - a12 * (sfh * a33 - a23 * sfg)
             + a13 * (sfh * a23 - a22 * sfg)) / det
        st = (a11 * (sfh * a33 - a23 * sfg) - sf * (a12 * a33 - a23 * a13)
              + a13 * (a12 * sfg - sfh * a13)) / det
        b = (a11 * (a22 * sfg - sfh * a23) - a12 * (a12 * sfg - sfh * a13)
             + sf * (a12 * a23 - a22 * a13)) / det
        if b > 0.0 and st >= 0.0:
            return sff - c * sf - st * sfh - b * sfg
    return np.inf


@nb.njit(cache=True, fastmath=False)
def _hinge_search(f, lo, hi, n, step, out2):
    L = f.shape[0]
    table = np.empty(L)
    cumt = np.zeros(L + 1)
    cumt2 = np.zeros(L + 1)
    for m in range(L):
        g = m / L
        if n != 1.0:
            g = g ** n
        table[m] = g
        cumt[m + 1] = cumt[m] + g
        cumt2[m + 1] = cumt2[m] + g * g
    suff = np.zeros(L + 1)
    for i in range(L - 1, -1, -1):
        suff[i] = suff[i + 1] + f[i]
    sf = suff[0]
    sff = 0.0
    for i in range(L):
        sff += f[i] * f[i]
    stride = max(1, (hi - lo) // 200)
    best = np.inf
    bj = -1
    for j in range(lo, hi + 1, stride):
        e = _hinge_sse(f, j, table, cumt, cumt2, suff, sf, sff, step)
        if e < best:
            best = e
            bj = j
    if bj >= 0 and stride > 1:
        a = max(lo, bj - stride)
        b = min(hi, bj + stride)
        for j in range(a, b + 1):
            e = _hinge_sse(f, j, table, cumt, cumt2, suff, sf, sff, step)
            if e < best:
                best = e
                bj = j
    out2[0] = best
    out2[1] = bj


@nb.njit(cache=True, fastmath=False)
def hinge_change_point(f, lo, hi, n, step=False):
    """Least-squares contact onset in a force series (two-segment "hinge" change point).

    Fits ``f[i] = c + s H(i - tau) + b ((i - tau)+ / L)^n`` (constant before the onset tau;
    with ``step``, a step ``s >= 0`` for the KV damping force ``D v`` at impact; rising
    power-law ramp ``b > 0`` after it).  With ``step`` the best step model replaces the best
    ramp-only model only when it lowers the residual by more than 25 residual variances. for every candidate ``tau`` in ``[lo, hi]`` (coarse grid of about
    200 candidates, then full resolution around the best) and returns the tau of least
    residual, or -1 if no candidate gives a rising force.  ``n > 0`` fixes the exponent; ``n <= 0``
    also searches n in {1, 1.1, ..., 2} (KV ramp ... HC-like curvature).
    """
    L = f.shape[0]
    if L < 4 or hi < lo or lo < 0:
        return -1
    if hi > L - 2:
        hi = L - 2
    res = np.empty(2)
    best = np.inf
    bj = -1
    nq = 1 if n > 0.0 else 11
    for q in range(nq):
        nn = n if n > 0.0 else 1.0 + 0.1 * q
        _hinge_search(f, lo, hi, nn, False, res)
        if res[0] < best:
            best = res[0]
            bj = int(res[1])
    if step and best < np.inf:
        best3 = np.inf
        bj3 = -1
        for q in range(nq):
            nn = n if n > 0.0 else 1.0 + 0.1 * q
            _hinge_search(f, lo, hi, nn, True, res)
            if res[0] < best3:
                best3 = res[0]
                bj3 = int(res[1])
        # the step model wins only by a clear margin: 25 residual variances (a 5-sigma test)
        if bj3 >= 0 and best - best3 > 25.0 * best / L:
            bj = bj3
    return bj


@nb.njit(cache=True, fastmath=False)
def _dither_window(params, state, ring, t_now, x_now):
    """Evaluate a completed window; returns the event code (0/1/2) and sets event fields."""
    N = int(params[DP_WINDOW])
    D = int(params[DP_DECIMATION])
    omega = params[DP_OMEGA]
    s1 = state[DS_S1]
    s2 = state[DS_S2]
    yr = s1 - np.cos(omega) * s2
    yi = np.sin(omega) * s2
    w = state[DS_WIN]                              # index of this window
    # window-local X = exp(-j omega (N-1)) y; absolute phase adds -omega * (w N)
    ph = -omega * (N - 1.0) - omega * (w * N)
    ph = np.fmod(ph, 2.0 * np.pi)
    xr = yr * np.cos(ph) - yi * np.sin(ph)
    xi = yr * np.sin(ph) + yi * np.cos(ph)
    mag = np.sqrt(xr * xr + xi * xi)
    phase = np.arctan2(xi, xr)
    state[DS_MAG] = mag
    state[DS_PHASE] = phase
    state[DS_WIN] = w + 1.0
    skip = params[DP_SKIP_WINDOWS]
    nlearn = params[DP_LEARN_WINDOWS]
    if state[DS_LEARNED] == 0.0:
        if w >= skip:
            state[DS_FREE_SUM] += mag
            state[DS_FREE_RE] += xr / (mag if mag > 0.0 else 1.0)
            state[DS_FREE_IM] += xi / (mag if mag > 0.0 else 1.0)
            state[DS_FREE_N] += 1.0
            if state[DS_FREE_N] >= nlearn:
                state[DS_MAG_FREE] = state[DS_FREE_SUM] / state[DS_FREE_N]
                state[DS_PHASE_FREE] = np.arctan2(state[DS_FREE_IM], state[DS_FREE_RE])
                state[DS_LEARNED] = 1.0
        return 0
    free = state[DS_MAG_FREE]
    amp = params[DP_AMPLIFICATION]
    low = mag < params[DP_CONTACT_FRACTION] * free or (amp > 1.0 and mag > amp * free)
    pth = params[DP_PHASE_THRESHOLD]
    if pth > 0.0 and not low:
        dphi = phase - state[DS_PHASE_FREE]
        dphi = np.arctan2(np.sin(dphi), np.cos(dphi))
        if abs(dphi) >= pth and mag < params[DP_RELEASE_FRACTION] * free:
            low = True
    if state[DS_CONTACT] == 0.0:
        if low:
            if state[DS_LOW_RUN] == 0.0:
                state[DS_RUN_FIRST] = w
            state[DS_LOW_RUN] += 1.0
            if state[DS_LOW_RUN] >= params[DP_CONTACT_WINDOWS]:
                # declare contact; back-date to the first attenuated window
                L = ring.shape[0]
                ND = N * D
                now = state[DS_SAMPLE] - 1.0           # loop index of the current sample
                first = state[DS_RUN_FIRST]
                coarse = first * ND
                lo = (first - params[DP_SEARCH_BACK]) * ND
                hi = (first + 1.0) * ND - 1.0
                oldest = now - L + 1.0
                if oldest < 0.0:
                    oldest = 0.0
                if lo < oldest:
                    lo = oldest
                if coarse < oldest:
                    coarse = oldest
                onset = coarse
                if params[DP_REFINE] != 0.0 and hi > lo:
                    m = int(now - lo + 1.0)
                    seg = np.empty(m)
                    for q in range(m):
                        seg[q] = ring[_ring_index(lo + q, L), RING_FORCE]
                    j = hinge_change_point(seg, 0, int(hi - lo), params[DP_REFINE_EXPONENT],
                                           params[DP_REFINE_STEP] != 0.0)
                    if j >= 0:
                        onset = lo + j
                rc = _ring_index(coarse, L)
                ro = _ring_index(onset, L)
                state[DS_EVENT_COARSE_TIME] = ring[rc, RING_TIME]
                state[DS_EVENT_TIME] = ring[ro, RING_TIME]
                state[DS_EVENT_POSITION] = ring[ro, RING_POSITION]
                state[DS_CONTACT] = 1.0
                state[DS_LOW_RUN] = 0.0
                state[DS_HIGH_RUN] = 0.0
                state[DS_N_CONTACTS] += 1.0
                state[DS_CMAG_SUM] = mag
                state[DS_CMAG_N] = 1.0
                return EVENT_CONTACT
        else:
            state[DS_LOW_RUN] = 0.0
        return 0
    # in contact
    if mag > params[DP_RELEASE_FRACTION] * free and (
            amp <= 1.0 or mag < (1.0 + 0.5 * (amp - 1.0)) * free):
        state[DS_HIGH_RUN] += 1.0
        if state[DS_HIGH_RUN] >= params[DP_RELEASE_WINDOWS]:
            state[DS_CONTACT] = 0.0
            state[DS_HIGH_RUN] = 0.0
            state[DS_LOW_RUN] = 0.0
            state[DS_RELEASE_TIME] = t_now
            return EVENT_RELEASE
    else:
        state[DS_HIGH_RUN] = 0.0
        state[DS_CMAG_SUM] += mag
        state[DS_CMAG_N] += 1.0
    return 0


@nb.njit(cache=True, fastmath=False)
def dither_detector_process(params, state, ring, t, x, a, f, out):
    """Dither + Goertzel contact detection (§5.2) over one block of loop samples.

    Parameters
    ----------
    params : float64[DP_NPARAMS]
    state : float64[DP_NSTATE], ring : float64[L, RING_NCOLS]   from :func:`dither_init`
    t, x, a, f : float64[n]   time (s), slave position (m), slave acceleration (m/s^2; e.g. the
        pseudo-derivative), contact force estimate (N; used for the change point only)
    out : float64[n, C_NCOLS]

    Returns
    -------
    int : number of events in the block
    """
    D = int(params[DP_DECIMATION])
    N = int(params[DP_WINDOW])
    coeff = 2.0 * np.cos(params[DP_OMEGA])
    L = ring.shape[0]
    nev = 0
    for i in range(t.shape[0]):
        out[i, C_EVENT] = EVENT_NONE
        out[i, C_EVENT_TIME] = NAN
        out[i, C_EVENT_POSITION] = NAN
        if state[DS_STARTED] == 0.0 and t[i] >= params[DP_START_TIME]:
            state[DS_STARTED] = 1.0
            state[DS_T_START] = t[i]
        if state[DS_STARTED] != 0.0:
            s = state[DS_SAMPLE]
            r = _ring_index(s, L)
            ring[r, RING_TIME] = t[i]
            ring[r, RING_POSITION] = x[i]
            ring[r, RING_FORCE] = f[i]
            state[DS_SAMPLE] = s + 1.0
            state[DS_DEC_ACC] += a[i]
            state[DS_DEC_CNT] += 1.0
            if state[DS_DEC_CNT] >= D:
                y = state[DS_DEC_ACC] / D
                state[DS_DEC_ACC] = 0.0
                state[DS_DEC_CNT] = 0.0
                s0 = y + coeff * state[DS_S1] - state[DS_S2]
                state[DS_S2] = state[DS_S1]
                state[DS_S1] = s0
                state[DS_GCNT] += 1.0
                if state[DS_GCNT] >= N:
                    ev = _dither_window(params, state, ring, t[i], x[i])
                    state[DS_S1] = 0.0
                    state[DS_S2] = 0.0
                    state[DS_GCNT] = 0.0
                    if ev == EVENT_CONTACT:
                        out[i, C_EVENT] = EVENT_CONTACT
                        out[i, C_EVENT_TIME] = state[DS_EVENT_TIME]
                        out[i, C_EVENT_POSITION] = state[DS_EVENT_POSITION]
                        nev += 1
                    elif ev == EVENT_RELEASE:
                        out[i, C_EVENT] = EVENT_RELEASE
                        out[i, C_EVENT_TIME] = t[i]
                        out[i, C_EVENT_POSITION] = x[i]
                        nev += 1
        out[i, C_FLAG] = state[DS_CONTACT]
        out[i, C_MAGNITUDE] = state[DS_MAG]
        out[i, C_PHASE] = state[DS_PHASE]
    return nev


@nb.njit(cache=True, fastmath=False)
def _clear_do(out, i):
    for c in range(DO_NCOLS):
        out[i, c] = NAN
    out[i, DO_EVENT] = 0.0


@nb.njit(cache=True, fastmath=False)
def deformation_detector_process(params, state, ring, t, x, f, k, valid, out):
    """Plastic-deformation (stiffness drop) and rupture (force collapse) detection (ch. 6).

    Parameters
    ----------
    params : float64[DF_NPARAMS]
    state : float64[DF_NSTATE], ring : float64[DF_SETTLE]   from :func:`deformation_init`
    t, x, f, k : float64[n]   time (s), slave position (m), contact force (N), stiffness
        estimate (N/m; NaN is treated as invalid)
    valid : float64[n]        1 while in contact / the estimate is running, else 0
    out : float64[n, DO_NCOLS]

    Returns
    -------
    int : number of events (codes 1, 2 and 3) in the block
    """
    S = int(params[DF_SETTLE])
    tol = params[DF_TOLERANCE]
    check = params[DF_CHECK]
    keep = 1.0 - params[DF_DROP_FRACTION]
    hold = params[DF_HOLD]
    after = params[DF_AFTER]
    avg = params[DF_AVERAGE]
    nev = 0
    for i in range(t.shape[0]):
        _clear_do(out, i)
        ki = k[i]
        ok = valid[i] != 0.0 and ki == ki
        if not ok:
            if state[DFS_PREV_VALID] != 0.0:
                state[DFS_RCOUNT] = 0.0
                state[DFS_RUN] = 0.0
                state[DFS_RUP_RUN] = 0.0
                state[DFS_PEAK_F] = 0.0
                state[DFS_RUPTURED] = 0.0
                state[DFS_ARMED] = 0.0
                if params[DF_RELEARN] != 0.0 and state[DFS_PENDING] == 0.0:
                    state[DFS_LEARNED] = 0.0
                    state[DFS_REF] = NAN
            state[DFS_PREV_VALID] = 0.0
        else:
            state[DFS_PREV_VALID] = 1.0
            # ---- ring of estimates and stability / reference learning
            pos = int(state[DFS_RPOS])
            ring[pos] = ki
            pos += 1
            if pos == S:
                pos = 0
            state[DFS_RPOS] = pos
            if state[DFS_RCOUNT] < S:
                state[DFS_RCOUNT] += 1.0
            state[DFS_SINCE_CHECK] += 1.0
            if state[DFS_RCOUNT] >= S and state[DFS_SINCE_CHECK] >= check and state[DFS_RUN] == 0.0 \
                    and state[DFS_PENDING] == 0.0:
                state[DFS_SINCE_CHECK] = 0.0
                sm = 0.0
                sq = 0.0
                h1 = 0.0
                half = S // 2
                for q in range(S):
                    v = ring[(pos + q) % S]          # chronological order
                    sm += v
                    sq += v * v
                    if q < half:
                        h1 += v
                mean = sm / S
                var = sq / S - mean * mean
                sd = np.sqrt(var) if var > 0.0 else 0.0
                m1 = h1 / half if half > 0 else mean
                m2 = (sm - h1) / (S - half)
                lim = tol * abs(mean)
                if sd <= lim and abs(m2 - m1) <= lim and mean > params[DF_MIN_STIFFNESS]:
                    if state[DFS_LEARNED] == 0.0:
                        state[DFS_REF] = mean
                        state[DFS_LEARNED] = 1.0
                        state[DFS_ARMED] = 1.0
                    elif abs(mean - state[DFS_REF]) <= tol * state[DFS_REF]:
                        state[DFS_REF] = 0.5 * (state[DFS_REF] + mean)
            # ---- drop detection
            if state[DFS_PENDING] != 0.0:
                state[DFS_PEND_COUNT] += 1.0
                if state[DFS_PEND_COUNT] > after - avg:
                    state[DFS_AVG_SUM] += ki
                    state[DFS_AVG_N] += 1.0
                if state[DFS_PEND_COUNT] >= after:
                    before = state[DFS_EV_BEFORE]
                    kaft = state[DFS_AVG_SUM] / state[DFS_AVG_N]
                    out[i, DO_EVENT] = EVENT_PLASTIC
                    out[i, DO_EV_TIME] = state[DFS_EV_TIME]
                    out[i, DO_EV_POSITION] = state[DFS_EV_POS]
                    out[i, DO_EV_BEFORE] = before
                    out[i, DO_EV_AFTER] = kaft
                    out[i, DO_EV_REDUCTION] = 1.0 - kaft / before
                    nev += 1
                    state[DFS_N_EVENTS] += 1.0
                    state[DFS_PENDING] = 0.0
                    state[DFS_LEARNED] = 0.0
                    state[DFS_REF] = NAN
                    state[DFS_RCOUNT] = 0.0
                    state[DFS_RUN] = 0.0
            elif state[DFS_LEARNED] != 0.0:
                if ki < keep * state[DFS_REF]:
                    if state[DFS_RUN] == 0.0:
                        state[DFS_RUN_TIME] = t[i]
                        state[DFS_RUN_POS] = x[i]
                    state[DFS_RUN] += 1.0
                    if state[DFS_RUN] >= hold:
                        state[DFS_PENDING] = 1.0
                        state[DFS_PEND_COUNT] = 0.0
                        state[DFS_AVG_SUM] = 0.0
                        state[DFS_AVG_N] = 0.0
                        state[DFS_FLAG] = 1.0
                        state[DFS_EV_TIME] = state[DFS_RUN_TIME]
                        state[DFS_EV_POS] = state[DFS_RUN_POS]
                        state[DFS_EV_BEFORE] = state[DFS_REF]
                        out[i, DO_EVENT] = EVENT_DROP
                        out[i, DO_EV_TIME] = state[DFS_RUN_TIME]
                        out[i, DO_EV_POSITION] = state[DFS_RUN_POS]
                        out[i, DO_EV_BEFORE] = state[DFS_REF]
                        out[i, DO_EV_AFTER] = ki
                        out[i, DO_EV_REDUCTION] = 1.0 - ki / state[DFS_REF]
                        nev += 1
                else:
                    state[DFS_RUN] = 0.0
            # ---- rupture: force collapses while the position keeps growing
            fi = f[i]
            if state[DFS_RUPTURED] == 0.0 and state[DFS_ARMED] != 0.0:
                if fi > state[DFS_PEAK_F]:
                    state[DFS_PEAK_F] = fi
                    state[DFS_PEAK_X] = x[i]
                    state[DFS_RUP_RUN] = 0.0
                elif state[DFS_PEAK_F] >= params[DF_RUPTURE_MIN_FORCE] and \
                        fi < (1.0 - params[DF_RUPTURE_FRACTION]) * state[DFS_PEAK_F]:
                    # collapse onset: first sample below the fraction of the peak
                    if state[DFS_RUP_RUN] == 0.0:
                        state[DFS_RUP_TIME] = t[i]
                        state[DFS_RUP_POS] = x[i]
                    state[DFS_RUP_RUN] += 1.0
                    if state[DFS_RUP_RUN] >= params[DF_RUPTURE_HOLD] and \
                            x[i] > state[DFS_PEAK_X] + params[DF_RUPTURE_DEPTH]:
                        if out[i, DO_EVENT] == 0.0:
                            state[DFS_RUPTURED] = 1.0
                            out[i, DO_EVENT] = EVENT_RUPTURE
                            out[i, DO_EV_TIME] = state[DFS_RUP_TIME]
                            out[i, DO_EV_POSITION] = state[DFS_RUP_POS]
                            out[i, DO_EV_FORCE] = state[DFS_PEAK_F]
                            nev += 1
                else:
                    state[DFS_RUP_RUN] = 0.0
        out[i, DO_REFERENCE] = state[DFS_REF] if state[DFS_LEARNED] != 0.0 else NAN
        out[i, DO_FLAG] = state[DFS_FLAG]
    return nev
