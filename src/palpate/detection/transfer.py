"""Dither-to-acceleration transfer functions (thesis §5.2, eq. 5.2, fig. 5.7).

With the dither force ``F_d`` acting on a mass ``M`` (kg):

* free motion:  ``G_nc(s) = A(s)/F_d(s) = 1 / M``
* in contact with a Kelvin-Voigt environment (D N s/m, K N/m):
  ``G_c(s) = s^2 / (M s^2 + D s + K)``

(the thesis prints ``M s^s``; the denominator is ``M s^2``).  Below the contact resonance
``sqrt(K/M)`` the contact gain falls as ``omega^2 / K``: the dither is absorbed and the
acceleration component at the dither frequency nearly vanishes (Table 5.2: -97.3%); the phase
moves from 0 (free) towards +180° (contact, low frequency), the second cue of fig. 5.7.

Bilateral loop: with ideal position coupling and force servoing (acceleration-based bilateral
control with ideal DOBs) master and slave move as one body, so pass
``mass = M_master + M_slave`` (1 kg for Appendix A: 0.1 N -> 0.1 m/s^2, raw Goertzel ``|X|`` ~ 1
for N = 20, matching Table 5.2).  The finite-gain loop is left to the simulator.

python-control (``control.tf``) or ``scipy.signal`` are imported lazily.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["dither_transfer", "frequency_response", "attenuation", "choose_dither_frequency"]


def _pos(name, v, allow_zero=False):
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'} and finite, got {v!r}")
    return x


def _coeffs(mass, stiffness, damping, contact):
    m = _pos("mass", mass)
    if not contact:
        return [1.0], [m]
    k = _pos("stiffness", stiffness)
    d = _pos("damping", damping, allow_zero=True)
    return [1.0, 0.0, 0.0], [m, d, k]


def dither_transfer(mass, stiffness=None, damping=0.0, contact=True, backend="control"):
    """Transfer function dither force -> acceleration (5.2).

    Parameters
    ----------
    mass : float, kg
    stiffness, damping : float   environment K (N/m), D (N s/m); needed when ``contact``
    contact : bool               ``G_c`` (True) or ``G_nc`` (False)
    backend : {"control", "scipy"}  returns ``control.TransferFunction`` or
                                    ``scipy.signal.TransferFunction``
    """
    num, den = _coeffs(mass, stiffness, damping, contact)
    if backend == "control":
        import control
        return control.tf(num, den)
    if backend == "scipy":
        from scipy import signal
        return signal.TransferFunction(num, den)
    raise ValueError(f"backend must be 'control' or 'scipy', got {backend!r}")


def frequency_response(mass, frequency, stiffness=None, damping=0.0, contact=True):
    """Gain and phase of (5.2) at ``frequency`` (Hz, scalar or array).

    Evaluated with python-control (``TransferFunction`` called at ``s = j 2 pi f``).

    Parameters
    ----------
    mass : float
        M = M_master + M_slave (kg).
    frequency : float or array_like
        Frequency (Hz).
    stiffness : float, optional
        Environment stiffness K (N/m), for ``contact=True``.
    damping : float
        Environment damping D (N s/m).
    contact : bool
        The contact transfer function G_c; ``False``: free motion G_nc.

    Returns
    -------
    magnitude : ndarray   ``|G(j omega)|``, (m/s^2)/N
    phase : ndarray       arg G(j omega), rad in (-pi, pi]
    """
    f = np.atleast_1d(np.asarray(frequency, dtype=float))
    if np.any(~np.isfinite(f)) or np.any(f < 0):
        raise ValueError("frequency must be finite and >= 0")
    g = dither_transfer(mass, stiffness, damping, contact, backend="control")
    h = np.asarray(g(1j * 2.0 * np.pi * f), dtype=complex).reshape(f.shape)
    if np.ndim(frequency) == 0:
        return float(np.abs(h[0])), float(np.angle(h[0]))
    return np.abs(h), np.angle(h)


def attenuation(mass, frequency, stiffness, damping=0.0):
    """Contact / free gain ratio ``|G_c| / |G_nc| = |M s^2 / (M s^2 + D s + K)|`` at ``frequency``
    (Hz).

    The expected Goertzel magnitude ratio (1 - reduction) for a rigidly held contact.

    Parameters
    ----------
    mass : float
        M = M_master + M_slave (kg).
    frequency : float or array_like
        Dither frequency (Hz).
    stiffness : float
        Environment stiffness K (N/m).
    damping : float
        Environment damping D (N s/m).
    """
    m1, _ = frequency_response(mass, frequency, stiffness, damping, contact=True)
    m0, _ = frequency_response(mass, frequency, contact=False)
    return m1 / m0


def choose_dither_frequency(mass, stiffness, damping=0.0, analysis_rate=200.0, window=20,
                            min_frequency=None, max_attenuation=0.05):
    """Choose the dither frequency for the Goertzel contact detector (§5.2 guidelines).

    The attenuation ``|G_c/G_nc|`` grows with frequency below the contact resonance, so the best
    frequency is the lowest admissible one; admissible means an integer Goertzel bin
    ``f = k analysis_rate / window`` (no leakage, phase stable window to window), ``k >= 1``
    (at least one period per window: time resolution), ``f >= min_frequency`` if given, and
    ``f < analysis_rate / 2``.  For Table 5.1 (200 Hz, N = 20) this gives 10 Hz.

    Parameters
    ----------
    mass : float, kg (use M_master + M_slave for the coupled bilateral pair)
    stiffness, damping : float   the softest environment to be detected, N/m, N s/m
    analysis_rate : float, Hz
    window : int
        Goertzel window (samples at ``analysis_rate``).
    min_frequency : float or None, Hz
    max_attenuation : float      required ``|G_c/G_nc|`` (0.05: >= 95% reduction)

    Returns
    -------
    dict with ``frequency`` (Hz), ``bin`` (k), ``attenuation``, ``reduction`` (1 - attenuation),
    ``feasible`` (attenuation <= max_attenuation), and ``candidates`` (list of (f, attenuation)).
    """
    fa = _pos("analysis_rate", analysis_rate)
    try:
        N = int(window)
    except (TypeError, ValueError):
        raise ValueError(f"window must be an integer >= 2, got {window!r}") from None
    if N < 2 or N != window:
        raise ValueError(f"window must be an integer >= 2, got {window!r}")
    fmin = 0.0 if min_frequency is None else _pos("min_frequency", min_frequency, allow_zero=True)
    ks = np.arange(1, (N - 1) // 2 + 1)
    fk = ks * fa / N
    keep = fk >= fmin
    if not np.any(keep):
        raise ValueError(f"min_frequency must be below the Nyquist bin {fk[-1]:g} Hz, got {min_frequency!r}")
    att = np.atleast_1d(attenuation(mass, fk[keep], stiffness, damping))
    i = int(np.argmin(att))
    return {"frequency": float(fk[keep][i]), "bin": int(ks[keep][i]),
            "attenuation": float(att[i]), "reduction": float(1.0 - att[i]),
            "feasible": bool(att[i] <= max_attenuation),
            "candidates": [(float(a), float(b)) for a, b in zip(fk[keep], att)]}
