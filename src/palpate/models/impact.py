"""Impacts (thesis §3.3-3.5): a mass hitting the environment, simulated, and the coefficient of
restitution from the closed forms (3.7, 3.11) or from the simulated impact.  scipy is imported
lazily inside the functions that need it."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .elastoplastic import ElastoPlastic
from .laws import HuntCrossley, KelvinVoigt, check_positive

__all__ = ["simulate_impact", "Impact", "restitution_coefficient"]


@dataclass(frozen=True)
class Impact:
    """Result of :func:`simulate_impact`: trajectory during contact and outcome.

    Attributes
    ----------
    time : ndarray
        Time from impact (s).
    delta : ndarray
        Penetration (m).
    delta_dot : ndarray
        Penetration rate (m/s).
    force : ndarray
        Contact force (N).
    impact_speed : float
        Speed at impact (m/s).
    exit_speed : float
        Speed at separation (m/s).
    restitution : float
        Coefficient of restitution ``-exit_speed / impact_speed``.
    contact_time : float
        Duration of the contact (s).
    separated : bool
        Whether the mass separated within the integration.
    """

    time: np.ndarray = field(repr=False)
    delta: np.ndarray = field(repr=False)
    delta_dot: np.ndarray = field(repr=False)
    force: np.ndarray = field(repr=False)
    impact_speed: float
    exit_speed: float
    restitution: float
    contact_time: float
    separated: bool


def simulate_impact(model, mass, impact_speed, separation="position", rtol=1e-10, points=2000):
    """Impact of a free mass on the environment: ``m delta_ddot = -F(delta, delta_dot)``.

    Integrated with ``scipy.integrate.solve_ivp`` (DOP853) from ``delta = 0``,
    ``delta_dot = impact_speed`` until separation; ``e = -v_out / v_in``.

    Parameters
    ----------
    model : KelvinVoigt or HuntCrossley (stateless models)
    mass : float, kg
    impact_speed : float, m/s (> 0)
    separation : {"position", "force"}
        "position": the raw law with tensile force, separation when ``delta`` returns to 0 (the
        assumption behind 3.7); "force": no tension, separation when the force reaches 0.
    rtol : float
        Relative tolerance of the integrator.
    points : int
        Samples of the returned trajectory.
    """
    from scipy.integrate import solve_ivp

    if isinstance(model, ElastoPlastic) or not hasattr(model, "force"):
        raise ValueError("model must be a stateless KelvinVoigt or HuntCrossley")
    m = check_positive("mass", mass)
    vi = check_positive("impact_speed", impact_speed)
    if separation not in ("position", "force"):
        raise ValueError(f"separation must be 'position' or 'force', got {separation!r}")
    n = getattr(model, "exponent", 1.0)
    k = model.stiffness
    dmax = ((n + 1.0) * m * vi ** 2 / (2.0 * k)) ** (1.0 / (n + 1.0))
    keff = k * dmax ** (n - 1.0)
    period = 2.0 * math.pi * math.sqrt(m / keff)

    def raw(d, v):
        return float(model.force(d, v, clip=False))

    def rhs(t, y):
        f = raw(y[0], y[1])
        if separation == "force":
            f = max(f, 0.0)
        return [y[1], -f / m]

    def ev_pos(t, y):
        return y[0]

    def ev_force(t, y):
        if y[0] <= 0.0:
            return y[0]
        return raw(y[0], y[1]) if y[1] < 0.0 else abs(raw(y[0], y[1])) + y[0]

    ev = ev_pos if separation == "position" else ev_force
    ev.terminal = True
    ev.direction = -1
    t_end = 50.0 * period
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, vi], method="DOP853", rtol=rtol,
                    atol=[dmax * rtol, vi * rtol], events=ev, dense_output=True,
                    max_step=period / 50.0)
    separated = sol.t_events[0].size > 0
    tc = float(sol.t_events[0][0]) if separated else float(sol.t[-1])
    yend = sol.y_events[0][0] if separated else sol.y[:, -1]
    vout = float(yend[1])
    tt = np.linspace(0.0, tc, points)
    yy = sol.sol(tt)
    ff = model.force(yy[0], yy[1], clip=(separation == "force"))
    e = max(0.0, -vout / vi) if separated else 0.0
    return Impact(time=tt, delta=yy[0], delta_dot=yy[1], force=ff, impact_speed=vi,
                  exit_speed=vout, restitution=e, contact_time=tc, separated=separated)


def restitution_coefficient(model, mass=None, impact_speed=None, method="closed-form",
                            separation="position"):
    """Coefficient of restitution of ``model``: closed form (3.7 KV, 3.11 HC) or simulated.

    ``method="simulation"`` integrates :func:`simulate_impact` (needs ``mass`` and
    ``impact_speed``).

    Parameters
    ----------
    model : KelvinVoigt, HuntCrossley or ElastoPlastic
        The environment model.
    mass : float, optional
        Mass (kg); needed by ``method="simulation"`` and by Kelvin-Voigt.
    impact_speed : float, optional
        Impact speed (m/s).
    method : {"closed-form", "simulation"}
        Closed form or :func:`simulate_impact`.
    separation : {"position", "force"}
        Separation criterion of the simulation (see :func:`simulate_impact`).
    """
    if method == "closed-form":
        if isinstance(model, KelvinVoigt):
            return model.restitution(mass)
        if isinstance(model, HuntCrossley):
            return model.restitution(mass, impact_speed)
        raise ValueError(f"model must be KelvinVoigt or HuntCrossley for the closed form, got {type(model).__name__}")
    if method == "simulation":
        return simulate_impact(model, mass, impact_speed, separation=separation).restitution
    raise ValueError(f"method must be 'closed-form' or 'simulation', got {method!r}")
