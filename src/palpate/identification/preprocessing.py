"""The signals of a recording as the online estimator of :func:`palpate.identify` sees them:
the force's sign and its free-motion level (tare), the velocity, and the contact threshold
(docs/identify.md, "What identify does", steps 1-4).

Errors name the Python parameter at fault as ``name=`` (:class:`~palpate.errors.
PalpateInputError`, ``parameters``).
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import PalpateInputError

__all__ = ["correct_force_sign", "tare_offset", "derive_velocity", "contact_threshold"]


def correct_force_sign(x: np.ndarray, f: np.ndarray, force_sign: str):
    """The contact force made compressive-positive (docs/contracts.md, "Units and signs").

    Parameters
    ----------
    x : ndarray (N,)
        Slave position (m).
    f : ndarray (N,)
        Contact force (N) as recorded.
    force_sign : {"auto", "keep", "flip"}
        "auto" flips the force when it falls as the position rises (negative correlation).

    Returns
    -------
    f : ndarray (N,)
        The force (N), flipped or as given.
    flipped : bool
    """
    flipped = False
    if force_sign == "flip":
        flipped = True
    elif force_sign == "auto" and np.ptp(x) > 0 and np.ptp(f) > 0:
        flipped = bool(np.corrcoef(x, f)[0, 1] < 0)
    if flipped:
        f = -f
    return f, flipped


def tare_offset(x: np.ndarray, f: np.ndarray, tare, env_position) -> float:
    """The free-motion force level (N) to subtract from the force.

    Parameters
    ----------
    x : ndarray (N,)
        Slave position (m).
    f : ndarray (N,)
        Contact force (N), sign-corrected.
    tare : "auto", "none", None or float
        "auto" takes the median force over the samples farthest from the environment: below
        ``env_position`` when it is given (at least 10 samples), else the lowest 2 % of
        positions unless the force still rises with the position there (a recording that
        starts in contact); "none" or None: 0; a number: that level (N).
    env_position : float or None
        Known environment position (m).

    Raises
    ------
    PalpateInputError
        Naming ``tare=`` for anything else.
    """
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
        return float(np.median(f[free])) if free is not None and free.sum() else 0.0
    if tare in ("none", None):
        return 0.0
    try:
        return float(tare)
    except (TypeError, ValueError):
        raise PalpateInputError(f"tare={tare!r}: allowed: auto, none or a force in N",
                                parameters=("tare",)) from None


def derive_velocity(rec, x: np.ndarray, fs: float, dt: float, velocity_method: str,
                    savgol_window, derivative_cutoff):
    """The slave velocity the estimator uses, and where it comes from.

    Parameters
    ----------
    rec : Recording
        Its velocity column, when it has one, is used as it is.
    x : ndarray (N,)
        Slave position (m).
    fs : float
        Sampling rate (Hz); ``dt = 1 / fs`` (s).
    dt : float
    velocity_method : {"pseudo-derivative", "savitzky-golay"}
        Without a column: the controller's causal pseudo-derivative, computed by the
        streaming identifier (here all NaN), or the non-causal Savitzky-Golay derivative
        (:func:`scipy.signal.savgol_filter`, cubic).
    savgol_window : int or None
        Savitzky-Golay window (odd number of samples, >= 5); default about 20 ms.
    derivative_cutoff : float or None
        Pseudo-derivative cutoff G (rad/s); default 2π fs / 20.

    Returns
    -------
    v : ndarray (N,)
        Velocity (m/s), NaN where the streaming identifier derives it.
    source : dict
        ``source`` ("column", "savitzky-golay" or "pseudo-derivative") and its settings
        (``column``; ``window``, ``polyorder``; ``cutoff`` (rad/s), ``delay`` 1/G (s)).

    Raises
    ------
    PalpateInputError
        Naming ``savgol_window=`` for a window that is even, below 5 or longer than the
        recording.
    """
    n = x.shape[0]
    if rec.v is not None:
        return rec.v, {"source": "column", "column": rec.source.get("columns", {}).get("velocity")}
    if velocity_method == "savitzky-golay":
        from scipy.signal import savgol_filter
        w = savgol_window if savgol_window is not None else max(5, int(round(0.02 * fs)) | 1)
        w = int(w)
        if w < 5 or w % 2 == 0 or w > n:
            raise PalpateInputError(f"savgol_window={w}: must be odd, >= 5 and at most the "
                                    f"number of samples ({n})", parameters=("savgol_window",))
        v = savgol_filter(x, w, 3, deriv=1, delta=dt)
        return v, {"source": "savitzky-golay", "window": w, "polyorder": 3}
    v = np.full(n, math.nan)
    G = derivative_cutoff if derivative_cutoff is not None else 2 * math.pi * fs / 20.0
    return v, {"source": "pseudo-derivative", "cutoff": float(G), "delay": 1.0 / float(G)}


def contact_threshold(f: np.ndarray, env_position, force_threshold) -> float:
    """The contact force threshold (N, above the tare).

    Parameters
    ----------
    f : ndarray (N,)
        Contact force (N), sign-corrected and tared.
    env_position : float or None
        With a known environment position the threshold is not used for contact (0.1 N).
    force_threshold : float or None
        The threshold given (N, > 0); default: the largest of 0.1 N, 6 σ of the force noise
        (median absolute deviation of the force's steps) and 10 % of the 99.5th force
        percentile.

    Raises
    ------
    PalpateInputError
        Naming ``force_threshold=`` when it is not positive and finite.
    """
    if env_position is not None:
        return 0.1
    if force_threshold is None:
        n = f.shape[0]
        df = np.diff(f)[::max(1, n // 100000)]  # noise: MAD of the steps (subsampled)
        noise = 1.4826 * float(np.median(np.abs(df - np.median(df)))) / math.sqrt(2.0)
        return max(0.1, 6.0 * noise, 0.1 * float(np.percentile(f, 99.5)))
    thr = float(force_threshold)
    if not (math.isfinite(thr) and thr > 0):
        raise PalpateInputError(f"force_threshold={force_threshold!r}: must be positive (N)",
                                parameters=("force_threshold",))
    return thr
