"""Back-dating of a contact onset on the force (:func:`force_onset`): a noise-adaptive change
point refined by the shape of the rising force (kernel
:func:`palpate.core.detection.change_point.rise_shape_residuals`).
"""
from __future__ import annotations

import numpy as np

from .validation import as_series

__all__ = ["force_onset", "warm_up_force_onset"]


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
    k_sigma : float, default 6.0
        Height of the free-motion band in robust standard deviations of the force [-].
    min_rise : float, default 0.02
        Least height of the band [N] (a noise-free baseline still needs a rise).
    lag : float, default 0.0
        Delay of the force measurement [s] (RFOB: 1/Gobs), removed from the onset.
    fit_span : float, default 10.0
        The shape fit covers the rise until the force reaches this multiple of the band
        height above the median [-].

    Returns
    -------
    (time, position) or None
        The onset and the slave position there (linearly interpolated); None when no onset is
        found (e.g. no free-motion samples, or the force is not above the band at the end).
    """
    t = as_series("t", t)
    f, x = as_series("f", f, t.shape[0]), as_series("x", x, t.shape[0])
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
