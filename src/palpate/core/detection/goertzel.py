"""Goertzel kernels (thesis eq. 5.3): block, streaming-block and sliding, plus decimation.

Conventions
-----------
``omega`` is the bin frequency in rad/sample, ``omega = 2*pi*f_d/f_s``; the bin index
``k = N*f_d/f_s`` may be non-integer.  Every kernel returns the raw window DTFT value

    X = sum_{n=0}^{N-1} x[n0 + n] * exp(-1j*omega*n)            (window-local phase)

which for integer ``k`` equals ``numpy.fft.fft(window)[k]`` exactly (up to rounding).  The
thesis' (5.3) uses ``m = N f_d / f_s`` (printed as ``2 f_d / f_s``, which is the same number only
for its Table 5.1 values N = 20, f_s = 200 Hz, f_d = 10 Hz: m = 1).

Magnitude normalisation: the raw ``|X|`` of a sinusoid ``A cos(omega n + phi)`` with integer
``k`` is ``A*N/2``; the amplitude-normalised magnitude is ``2|X|/N = A``.  The thesis' free-motion
level 0.9996 (Table 5.2) is the raw ``|X|`` (0.1 N dither on the 1 kg of the coupled master +
slave gives 0.1 m/s^2, times N/2 = 10).  Callers report both.

The "absolute" phase used by the detectors is referenced to sample 0 of the stream,
``X_abs = X * exp(-1j*omega*n0)``, so that ``A cos(omega n + phi)`` reads ``phi`` in every window.

All kernels are ``@njit(cache=True, fastmath=False)``; the per-sample steps
(:func:`goertzel_step`, :func:`goertzel_output`, :func:`decimate_step`) are shared with the dither
detector (:mod:`palpate.core.detection.dither`).
"""
from __future__ import annotations

import numpy as np
import numba as nb

from ..jit import INLINE, JIT
from ..samples import usable

__all__ = [
    "goertzel_blocks", "goertzel_stream", "sliding_goertzel",
    "decimate_mean", "decimate_pick",
    "goertzel_step", "goertzel_output", "decimate_step",
    "GS_S1", "GS_S2", "GS_COUNT", "GS_START", "GS_SAMPLE", "GS_REJECTED", "GS_SIZE",
    "SG_POS", "SG_COUNT", "SG_SAMPLE", "SG_ACC_RE", "SG_ACC_IM", "SG_REJECTED", "SG_HEADER",
    "DM_ACC", "DM_COUNT", "DM_SIZE",
]

_TWO_PI = 2.0 * np.pi

#: State of :func:`goertzel_stream` (zeros to start).
STREAM_STATE_NAMES = (
    "s1",      # w(n-1)
    "s2",      # w(n-2)
    "count",   # samples accumulated in the current window
    "start",   # stream index of the current window's first sample
    "sample",  # stream index of the next sample
    "rejected",  # non-finite or absurd samples, counted as 0
)
# --- generated: slots STREAM_STATE_NAMES GS_ GS_SIZE ---
GS_S1 = 0
GS_S2 = 1
GS_COUNT = 2
GS_START = 3
GS_SAMPLE = 4
GS_REJECTED = 5
GS_SIZE = 6
# --- end generated ---

#: Header of the state of :func:`sliding_goertzel`; the ring of the last N samples follows it.
SLIDING_STATE_NAMES = (
    "pos",     # ring write position
    "count",   # samples seen, saturates at N
    "sample",  # stream index of the next sample
    "acc_re",  # running sum of x[m] cos(omega m) over the last N samples
    "acc_im",  # running sum of -x[m] sin(omega m)
    "rejected",  # non-finite or absurd samples, counted as 0 (they leave with the window)
)
# --- generated: slots SLIDING_STATE_NAMES SG_ SG_HEADER ---
SG_POS = 0
SG_COUNT = 1
SG_SAMPLE = 2
SG_ACC_RE = 3
SG_ACC_IM = 4
SG_REJECTED = 5
SG_HEADER = 6
# --- end generated ---

#: State of :func:`decimate_mean`.
DECIMATE_STATE_NAMES = ("acc", "count")
# --- generated: slots DECIMATE_STATE_NAMES DM_ DM_SIZE ---
DM_ACC = 0
DM_COUNT = 1
DM_SIZE = 2
# --- end generated ---


@nb.njit(**INLINE)
def goertzel_step(s1, s2, coeff, x):
    """One step of the Goertzel recursion (5.3), ``w(n) = x(n) + 2 cos(omega) w(n-1) - w(n-2)``
    with ``coeff = 2 cos(omega)``; returns ``(w(n), w(n-1))``."""
    return x + coeff * s1 - s2, s1


@nb.njit(**INLINE)
def goertzel_output(s1, s2, omega):
    """``y = w(N-1) - exp(-j omega) w(N-2)`` as ``(re, im)``: the window's DTFT value up to the
    phase factor ``exp(-j omega (N-1))``."""
    return s1 - np.cos(omega) * s2, np.sin(omega) * s2


@nb.njit(**INLINE)
def decimate_step(acc, count, x, D):
    """One input of the boxcar-mean decimation by ``D``: ``(acc, count, ready, mean)``; when
    ``ready`` the mean of the last D inputs is ``mean`` and the accumulator restarts."""
    acc += x
    count += 1
    if count >= D:
        return 0.0, 0, True, acc / D
    return acc, count, False, 0.0


@nb.njit(**JIT)
def _finish(s1, s2, omega, N):
    """Complete (5.3) after N recursion steps: X = exp(-j w (N-1)) (w(N-1) - exp(-j w) w(N-2))."""
    yr, yi = goertzel_output(s1, s2, omega)
    ph = -omega * (N - 1.0)
    c = np.cos(ph)
    s = np.sin(ph)
    return complex(yr * c - yi * s, yr * s + yi * c)


@nb.njit(**JIT)
def goertzel_blocks(x, omega, N):
    """Goertzel (5.3) over consecutive windows ``x[j*N:(j+1)*N]``.

    Parameters
    ----------
    x : float64[:]
    omega : float  bin frequency, rad/sample
    N : int        window length

    Returns
    -------
    complex128[len(x)//N]  window-local DTFT value of each full window (a non-finite or absurd
    sample counts as 0, so it only affects its own window).
    """
    nw = x.shape[0] // N
    out = np.empty(nw, dtype=np.complex128)
    coeff = 2.0 * np.cos(omega)
    for j in range(nw):
        s1 = 0.0
        s2 = 0.0
        base = j * N
        for n in range(N):
            xn = x[base + n]
            s1, s2 = goertzel_step(s1, s2, coeff, xn if usable(xn) else 0.0)
        out[j] = _finish(s1, s2, omega, N)
    return out


@nb.njit(**JIT)
def goertzel_stream(x, omega, N, state, out, done):
    """Streaming block Goertzel: windows may straddle calls.

    Parameters
    ----------
    x : float64[:]          new samples
    omega, N                as in :func:`goertzel_blocks`
    state : float64[GS_SIZE] updated in place (zeros to start)
    out : complex128[:]     receives the window value at each sample ending a window
                            (window-local phase); untouched elsewhere
    done : uint8[:]         set to 1 where a window ended, 0 elsewhere

    Returns
    -------
    int : number of windows completed in this call
    """
    coeff = 2.0 * np.cos(omega)
    s1 = state[GS_S1]
    s2 = state[GS_S2]
    cnt = int(state[GS_COUNT])
    nwin = 0
    for i in range(x.shape[0]):
        if cnt == 0:
            state[GS_START] = state[GS_SAMPLE]
        xi = x[i]
        if not usable(xi):  # one bad sample: counted as 0 in its window only
            xi = 0.0
            state[GS_REJECTED] += 1.0
        s1, s2 = goertzel_step(s1, s2, coeff, xi)
        cnt += 1
        state[GS_SAMPLE] += 1.0
        if cnt == N:
            out[i] = _finish(s1, s2, omega, N)
            done[i] = 1
            nwin += 1
            s1 = 0.0
            s2 = 0.0
            cnt = 0
        else:
            done[i] = 0
    state[GS_S1] = s1
    state[GS_S2] = s2
    state[GS_COUNT] = cnt
    return nwin


@nb.njit(**JIT)
def sliding_goertzel(x, omega, N, state, out):
    """Sliding single-bin DFT, updated every sample, window-local phase.

    Stable formulation: the kernel keeps the absolute-phase running sum
    ``A_n = sum_{m=n-N+1}^{n} x[m] exp(-j omega m)`` with phasors evaluated directly from
    ``omega*m mod 2 pi`` (no recursive rotation, so no growth/decay of rounding errors), and
    returns ``X_n = A_n exp(j omega (n-N+1))``, the value of :func:`goertzel_blocks` on the window
    ending at sample n.  Before N samples have been seen the window is zero-padded on the left.
    A non-finite or absurd sample (:func:`palpate.core.samples.usable`) counts as 0 and is
    counted in ``state[SG_REJECTED]``: the outputs stay finite and are exact again once it has
    left the window (N samples later).

    Parameters
    ----------
    x : float64[:]
    omega : float, rad/sample
    N : int
    state : float64[SG_HEADER + N], updated in place (zeros to start)
    out : complex128[len(x)]
    """
    pos = int(state[SG_POS])
    cnt = int(state[SG_COUNT])
    n = state[SG_SAMPLE]
    ar = state[SG_ACC_RE]
    ai = state[SG_ACC_IM]
    for i in range(x.shape[0]):
        ph = np.fmod(omega * n, _TWO_PI)
        xn = x[i]
        if not usable(xn):  # one bad sample: counted as 0, gone after N samples
            xn = 0.0
            state[SG_REJECTED] += 1.0
        ar += xn * np.cos(ph)
        ai -= xn * np.sin(ph)
        if cnt == N:
            old = state[SG_HEADER + pos]
            pho = np.fmod(omega * (n - N), _TWO_PI)
            ar -= old * np.cos(pho)
            ai += old * np.sin(pho)
        else:
            cnt += 1
        state[SG_HEADER + pos] = xn
        pos += 1
        if pos == N:
            pos = 0
        phs = np.fmod(omega * (n - N + 1.0), _TWO_PI)
        c = np.cos(phs)
        s = np.sin(phs)
        out[i] = complex(ar * c - ai * s, ar * s + ai * c)
        n += 1.0
    state[SG_POS] = pos
    state[SG_COUNT] = cnt
    state[SG_SAMPLE] = n
    state[SG_ACC_RE] = ar
    state[SG_ACC_IM] = ai


@nb.njit(**JIT)
def decimate_mean(x, D, state, out):
    """Boxcar-average decimation by D (10 kHz loop -> 200 Hz analysis: D = 50).

    Each output is the mean of D consecutive input samples (a first-order anti-alias filter,
    gain ``|sin(pi f D/fs)/(D sin(pi f/fs))|`` = 0.9959 at 10 Hz for D = 50, fs = 10 kHz;
    delay (D-1)/2 input samples).  Blocks may straddle calls through ``state`` (float64[DM_SIZE]).

    Returns the number of outputs written to ``out`` (``out`` needs len(x)//D + 1 slots).
    """
    acc = state[DM_ACC]
    cnt = int(state[DM_COUNT])
    k = 0
    for i in range(x.shape[0]):
        acc, cnt, ready, y = decimate_step(acc, cnt, x[i], D)
        if ready:
            out[k] = y
            k += 1
    state[DM_ACC] = acc
    state[DM_COUNT] = cnt
    return k


@nb.njit(**JIT)
def decimate_pick(x, D, offset):
    """Every D-th sample starting at ``offset`` (no anti-alias filtering)."""
    n = 0
    if x.shape[0] > offset:
        n = (x.shape[0] - offset + D - 1) // D
    out = np.empty(n)
    for j in range(n):
        out[j] = x[offset + j * D]
    return out
