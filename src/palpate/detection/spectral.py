"""Single-bin DFTs of a signal (Goertzel, (5.3)): per window (:func:`goertzel`) and sliding,
per sample (:func:`sliding_goertzel`); kernels :mod:`palpate.core.detection.goertzel`.
"""
from __future__ import annotations

import numpy as np

from .validation import as_series, number

__all__ = ["goertzel", "sliding_goertzel"]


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
    fs = number("fs", fs, lo=0, lo_open=True)
    f = number("f", f, lo=0)
    N = number("N", N, lo=1, integer=True)
    xx = as_series("x", x)
    out = goertzel_blocks(xx, 2.0 * np.pi * f / fs, N)
    return out * (2.0 / N) if normalise else out


def sliding_goertzel(x, fs, f, N, normalise=False):
    """Sliding single-bin DFT: value over the last ``N`` samples at every sample.

    Equals :func:`goertzel` at every window end (``out[N-1::N]``); the first ``N-1`` outputs
    use a zero-padded window.  Stable formulation, see
    :func:`palpate.core.detection.goertzel.sliding_goertzel`.

    Parameters
    ----------
    x : array_like, shape (M,)
        The signal.
    fs : float
        Sample rate [Hz].
    f : float
        Analysed frequency [Hz] (bin ``k = N f / fs``, non-integer allowed).
    N : int
        Window length [samples].
    normalise : bool, default False
        Return ``2 X / N`` (amplitude of a sinusoid on an integer bin) instead of the raw
        ``X``.

    Returns
    -------
    complex ndarray, shape (M,)
        The single-bin DFT of the ``N`` samples ending at each sample (window-local phase).
    """
    from ..core.detection.goertzel import SG_HEADER, sliding_goertzel as kernel
    fs = number("fs", fs, lo=0, lo_open=True)
    f = number("f", f, lo=0)
    N = number("N", N, lo=1, integer=True)
    xx = as_series("x", x)
    state = np.zeros(SG_HEADER + N)
    out = np.empty(xx.shape[0], dtype=np.complex128)
    kernel(xx, 2.0 * np.pi * f / fs, N, state, out)
    return out * (2.0 / N) if normalise else out
