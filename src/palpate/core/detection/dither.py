"""Dither + Goertzel contact detection (section 5.2).

The slave acceleration is decimated by D (boxcar mean) and the Goertzel recursion (5.3)
evaluates the dither bin on consecutive windows of N analysis samples, at
``omega = 2 pi f_d D / f_s`` rad/sample; the window grid starts at the first sample with
``t >= start_time``.  A contact is declared after ``contact_windows`` attenuated windows and
back-dated to the first of them.  The kernel stops at the sample where it declares a contact,
so that the caller can refine the onset on the ring of recent forces before later samples
overwrite it (:func:`refine_onset`, the change point of :func:`.change_point.hinge_change_point`),
then go on with the rest of the block.  Compiling the detector therefore does not compile the
change point, which a caller with its own refinement may never need.
"""
import numpy as np
import numba as nb

from ..jit import INLINE, JIT
from ..samples import usable
from .goertzel import decimate_step, goertzel_output, goertzel_step
from .change_point import hinge_change_point
from .layout import (C_EVENT, C_EVENT_POSITION, C_EVENT_TIME, C_FLAG, C_MAGNITUDE, C_NCOLS,
    C_PHASE, DP_AMPLIFICATION, DP_CONTACT_FRACTION, DP_CONTACT_WINDOWS, DP_DECIMATION,
    DP_LEARN_WINDOWS, DP_NPARAMS, DP_NSTATE, DP_OMEGA, DP_PHASE_THRESHOLD, DP_REFINE_EXPONENT,
    DP_REFINE_STEP, DP_RELEASE_FRACTION, DP_RELEASE_WINDOWS, DP_SEARCH_BACK, DP_SKIP_WINDOWS,
    DP_START_TIME, DP_WINDOW, DT_A_LAST, DT_CMAG_N, DT_CMAG_SUM, DT_CONTACT, DT_DEC_ACC,
    DT_DEC_CNT, DT_DECLARED_SAMPLE, DT_EVENT_COARSE_TIME, DT_EVENT_POSITION, DT_EVENT_TIME,
    DT_FREE_IM, DT_FREE_N, DT_FREE_RE, DT_FREE_SUM, DT_GCNT, DT_HIGH_RUN, DT_LEARNED, DT_LOW_RUN,
    DT_MAG, DT_MAG_FREE, DT_PHASE, DT_PHASE_FREE, DT_REFINE_HI, DT_REFINE_LO, DT_REJECTED,
    DT_RUN_FIRST, DT_S1, DT_S2, DT_SAMPLE, DT_STARTED, DT_WIN, EVENT_CONTACT, EVENT_NONE,
    EVENT_RELEASE, RING_FORCE, RING_NCOLS, RING_POSITION, RING_TIME)

NAN = np.nan


@nb.njit(**INLINE)
def _ring_index(s, L):
    return int(s % L)


@nb.njit(**JIT)
def _dither_window(params, state, ring):
    """Evaluate a completed window; returns the event code (0/1/2) and sets event fields."""
    N = int(params[DP_WINDOW])
    D = int(params[DP_DECIMATION])
    omega = params[DP_OMEGA]
    yr, yi = goertzel_output(state[DT_S1], state[DT_S2], omega)
    w = state[DT_WIN]                              # index of this window
    # window-local X = exp(-j omega (N-1)) y; absolute phase adds -omega * (w N)
    ph = -omega * (N - 1.0) - omega * (w * N)
    ph = np.fmod(ph, 2.0 * np.pi)
    xr = yr * np.cos(ph) - yi * np.sin(ph)
    xi = yr * np.sin(ph) + yi * np.cos(ph)
    mag = np.sqrt(xr * xr + xi * xi)
    phase = np.arctan2(xi, xr)
    state[DT_MAG] = mag
    state[DT_PHASE] = phase
    state[DT_WIN] = w + 1.0
    skip = params[DP_SKIP_WINDOWS]
    nlearn = params[DP_LEARN_WINDOWS]
    if state[DT_LEARNED] == 0.0:
        if w >= skip:
            state[DT_FREE_SUM] += mag
            state[DT_FREE_RE] += xr / (mag if mag > 0.0 else 1.0)
            state[DT_FREE_IM] += xi / (mag if mag > 0.0 else 1.0)
            state[DT_FREE_N] += 1.0
            if state[DT_FREE_N] >= nlearn:
                state[DT_MAG_FREE] = state[DT_FREE_SUM] / state[DT_FREE_N]
                state[DT_PHASE_FREE] = np.arctan2(state[DT_FREE_IM], state[DT_FREE_RE])
                state[DT_LEARNED] = 1.0
        return 0
    free = state[DT_MAG_FREE]
    amp = params[DP_AMPLIFICATION]
    low = mag < params[DP_CONTACT_FRACTION] * free or (amp > 1.0 and mag > amp * free)
    pth = params[DP_PHASE_THRESHOLD]
    if pth > 0.0 and not low:
        dphi = phase - state[DT_PHASE_FREE]
        dphi = np.arctan2(np.sin(dphi), np.cos(dphi))
        if abs(dphi) >= pth and mag < params[DP_RELEASE_FRACTION] * free:
            low = True
    if state[DT_CONTACT] == 0.0:
        if low:
            if state[DT_LOW_RUN] == 0.0:
                state[DT_RUN_FIRST] = w
            state[DT_LOW_RUN] += 1.0
            if state[DT_LOW_RUN] >= params[DP_CONTACT_WINDOWS]:
                # declare contact; back-date to the first attenuated window
                L = ring.shape[0]
                ND = N * D
                now = state[DT_SAMPLE] - 1.0           # loop index of the current sample
                first = state[DT_RUN_FIRST]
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
                # the change point (refine_onset, from Python) searches [lo, hi] on the
                # forces from lo to now; until then the onset is the coarse one
                rc = _ring_index(coarse, L)
                state[DT_EVENT_COARSE_TIME] = ring[rc, RING_TIME]
                state[DT_EVENT_TIME] = ring[rc, RING_TIME]
                state[DT_EVENT_POSITION] = ring[rc, RING_POSITION]
                state[DT_REFINE_LO] = lo
                state[DT_REFINE_HI] = hi
                state[DT_DECLARED_SAMPLE] = now
                state[DT_CONTACT] = 1.0
                state[DT_LOW_RUN] = 0.0
                state[DT_HIGH_RUN] = 0.0
                state[DT_CMAG_SUM] = mag
                state[DT_CMAG_N] = 1.0
                return EVENT_CONTACT
        else:
            state[DT_LOW_RUN] = 0.0
        return 0
    # in contact
    if mag > params[DP_RELEASE_FRACTION] * free and (
            amp <= 1.0 or mag < (1.0 + 0.5 * (amp - 1.0)) * free):
        state[DT_HIGH_RUN] += 1.0
        if state[DT_HIGH_RUN] >= params[DP_RELEASE_WINDOWS]:
            state[DT_CONTACT] = 0.0
            state[DT_HIGH_RUN] = 0.0
            state[DT_LOW_RUN] = 0.0
            return EVENT_RELEASE
    else:
        state[DT_HIGH_RUN] = 0.0
        state[DT_CMAG_SUM] += mag
        state[DT_CMAG_N] += 1.0
    return 0


@nb.njit(**JIT)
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
    int : samples processed: ``n``, or fewer when a contact was declared at the last of them
        (``out[returned - 1, C_EVENT] == EVENT_CONTACT``; call :func:`refine_onset` now if
        wanted, then again with the rest of the block)
    """
    D = int(params[DP_DECIMATION])
    N = int(params[DP_WINDOW])
    coeff = 2.0 * np.cos(params[DP_OMEGA])
    L = ring.shape[0]
    for i in range(t.shape[0]):
        out[i, C_EVENT] = EVENT_NONE
        out[i, C_EVENT_TIME] = NAN
        out[i, C_EVENT_POSITION] = NAN
        ti = t[i]
        if not usable(ti):  # a sample without a time: skipped
            state[DT_REJECTED] += 1.0
            out[i, C_FLAG] = state[DT_CONTACT]
            out[i, C_MAGNITUDE] = state[DT_MAG]
            out[i, C_PHASE] = state[DT_PHASE]
            continue
        ai, xi, fi = a[i], x[i], f[i]
        if not (usable(ai) and usable(xi) and usable(fi)):
            # one bad sample costs one sample: the last usable values stand in for it, so the
            # window grid and the free level are untouched
            state[DT_REJECTED] += 1.0
            prev = _ring_index(state[DT_SAMPLE] - 1.0, L)
            if not usable(ai):
                ai = state[DT_A_LAST]
            if not usable(xi):
                xi = ring[prev, RING_POSITION] if state[DT_SAMPLE] > 0.0 else 0.0
            if not usable(fi):
                fi = ring[prev, RING_FORCE] if state[DT_SAMPLE] > 0.0 else 0.0
        state[DT_A_LAST] = ai
        if state[DT_STARTED] == 0.0 and ti >= params[DP_START_TIME]:
            state[DT_STARTED] = 1.0
        if state[DT_STARTED] != 0.0:
            s = state[DT_SAMPLE]
            r = _ring_index(s, L)
            ring[r, RING_TIME] = ti
            ring[r, RING_POSITION] = xi
            ring[r, RING_FORCE] = fi
            state[DT_SAMPLE] = s + 1.0
            acc, cnt, ready, y = decimate_step(state[DT_DEC_ACC], state[DT_DEC_CNT], ai, D)
            state[DT_DEC_ACC] = acc
            state[DT_DEC_CNT] = cnt
            if ready:
                state[DT_S1], state[DT_S2] = goertzel_step(state[DT_S1], state[DT_S2], coeff, y)
                state[DT_GCNT] += 1.0
                if state[DT_GCNT] >= N:
                    ev = _dither_window(params, state, ring)
                    state[DT_S1] = 0.0
                    state[DT_S2] = 0.0
                    state[DT_GCNT] = 0.0
                    if ev == EVENT_CONTACT:
                        out[i, C_EVENT] = EVENT_CONTACT
                        out[i, C_EVENT_TIME] = state[DT_EVENT_TIME]
                        out[i, C_EVENT_POSITION] = state[DT_EVENT_POSITION]
                        out[i, C_FLAG] = state[DT_CONTACT]
                        out[i, C_MAGNITUDE] = state[DT_MAG]
                        out[i, C_PHASE] = state[DT_PHASE]
                        return i + 1  # the ring still holds the samples of the onset search
                    elif ev == EVENT_RELEASE:
                        out[i, C_EVENT] = EVENT_RELEASE
                        out[i, C_EVENT_TIME] = ti
                        out[i, C_EVENT_POSITION] = xi
        out[i, C_FLAG] = state[DT_CONTACT]
        out[i, C_MAGNITUDE] = state[DT_MAG]
        out[i, C_PHASE] = state[DT_PHASE]
    return t.shape[0]


def onset_search(state, ring):
    """The samples of the last declared contact's change-point search, while the ring still
    holds them (right after :func:`dither_detector_process` returned at the declaration):
    ``(t, x, f, hi)``, the ring rows from the search start to the declaration in order (s, m,
    N) and the last candidate onset (index into them)."""
    L = ring.shape[0]
    lo = int(state[DT_REFINE_LO])
    idx = np.arange(lo, int(state[DT_DECLARED_SAMPLE]) + 1) % L
    rows = ring[idx]
    return (rows[:, RING_TIME].copy(), rows[:, RING_POSITION].copy(),
            np.ascontiguousarray(rows[:, RING_FORCE]), int(state[DT_REFINE_HI]) - lo)


def refine_onset(params, search):
    """Index of the change-point onset (:func:`.change_point.hinge_change_point`) in the samples
    of :func:`onset_search`, or -1 (no rising force, or nothing to search)."""
    _, _, f, hi = search
    if hi <= 0:
        return -1
    return hinge_change_point(f, 0, hi, float(params[DP_REFINE_EXPONENT]),
                              bool(params[DP_REFINE_STEP] != 0.0))
