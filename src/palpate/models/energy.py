"""Energy analysis of a contact (thesis §3.3-3.5): power flow (3.4), hysteresis loops, the
energies H1-H3 and the dissipated energy (3.6, 3.10)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .elastoplastic import ElastoPlastic

__all__ = ["power_flow", "hysteresis_loop", "energy_analysis", "EnergyAnalysis"]


def power_flow(force, velocity):
    """Power flowing into the environment (3.4), ``P = F x_dot`` (W); positive into it.

    Parameters
    ----------
    force : array_like
        Contact force F (N).
    velocity : array_like
        Velocity ẋ (m/s).
    """
    return np.asarray(force, dtype=float) * np.asarray(velocity, dtype=float)


def hysteresis_loop(model, delta, delta_dot, clip=True):
    """Force-penetration loop of a trajectory: returns ``(delta, F)`` arrays (fig. 3.4a, 3.5a).

    Parameters
    ----------
    model : KelvinVoigt, HuntCrossley or ElastoPlastic
        The environment model.
    delta : array_like
        Penetration δ (m).
    delta_dot : array_like
        Penetration rate δ̇ (m/s).
    clip : bool
        Remove the tensile part (``F >= 0``); ``False`` gives the raw law.
    """
    d = np.asarray(delta, dtype=float)
    if isinstance(model, ElastoPlastic):
        return d, model.force(d, delta_dot)
    return d, model.force(d, delta_dot, clip=clip)


@dataclass(frozen=True)
class EnergyAnalysis:
    """Energy balance of one contact (§3.3-3.5), J.

    Attributes
    ----------
    power : ndarray            P(t) = F x_dot (3.4), W
    H1 : float                 energy into the environment during compression (x_dot > 0)
    H2 : float                 energy returned to the mass during restitution (P < 0), >= 0
    H3 : float                 energy into the environment during restitution (P > 0), >= 0
    dissipated : float         Delta H = H1 - H2 + H3 (3.6); for HC H3 = 0 (3.10)
    loop_area : float          closed-path integral of F d(delta) (trapezoid), equals
    ``dissipated``
    t_max : float              time of maximum penetration (compression/restitution split)
    """

    power: np.ndarray = field(repr=False)
    H1: float
    H2: float
    H3: float
    dissipated: float
    loop_area: float
    t_max: float


def _trapz(y, x):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def energy_analysis(time, delta, force, delta_dot=None):
    """Energy balance of a contact trajectory (3.4, 3.6, 3.10).

    Parameters
    ----------
    time : (N,) s, increasing
    delta : (N,) m penetration
    force : (N,) N contact force (from any model, or measured)
    delta_dot : (N,) m/s, optional; default ``numpy.gradient(delta, time)``

    The compression phase runs to the maximum penetration; the power integrals use the
    trapezoid rule, so for a closed trajectory ``dissipated == loop_area`` up to discretisation.
    """
    t = np.asarray(time, dtype=float)
    d = np.asarray(delta, dtype=float)
    f = np.asarray(force, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError("time must be a 1-D array with at least 2 samples")
    if d.shape != t.shape:
        raise ValueError(f"delta must have shape {t.shape}, got {d.shape}")
    if f.shape != t.shape:
        raise ValueError(f"force must have shape {t.shape}, got {f.shape}")
    if np.any(np.diff(t) <= 0):
        raise ValueError("time must be strictly increasing")
    v = np.gradient(d, t) if delta_dot is None else np.asarray(delta_dot, dtype=float)
    if v.shape != t.shape:
        raise ValueError(f"delta_dot must have shape {t.shape}, got {v.shape}")
    p = power_flow(f, v)
    im = int(np.argmax(d))
    h1 = _trapz(p[: im + 1], t[: im + 1])
    pr, tr = p[im:], t[im:]
    h2 = -_trapz(np.minimum(pr, 0.0), tr)
    h3 = _trapz(np.maximum(pr, 0.0), tr)
    area = _trapz(f, d)
    return EnergyAnalysis(power=p, H1=h1, H2=h2, H3=h3, dissipated=h1 - h2 + h3,
                          loop_area=area, t_max=float(t[im]))
