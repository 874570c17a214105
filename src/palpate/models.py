r"""Environment models (thesis ch. 3 and 6) and their energy analysis.

Three frozen dataclasses give the contact force ``F`` (N, compressive, >= 0; docs/contracts.md)
as a function of the penetration ``delta = x_slave - x_env`` (m) and its rate ``delta_dot``
(m/s):

* :class:`KelvinVoigt` — spring K parallel to damper D (3.5): ``F = K delta + D delta_dot``;
* :class:`HuntCrossley` — depth-dependent damping (3.8): ``F = k delta^n + lambda delta^n
  delta_dot``;
* :class:`ElastoPlastic` — elastic (KV or HC) up to yield, linear hardening, permanent set,
  rupture with softening (figures 1.7, 1.8, 6.1).  History dependent: its kernel is
  :func:`palpate.core.models.elastoplastic.elastoplastic_force`.

All forces are zero for ``delta < 0``.  The tensile part (``F < 0`` while the surface is still
penetrated and retracting fast: KV whenever ``K delta + D delta_dot < 0``, HC when
``delta_dot < -k/lambda``) is **clipped to zero by default** (``clip=True``) because a passive
surface cannot pull; ``clip=False`` returns the raw piecewise laws (3.5)/(3.8), which is what the
energy balance (3.6, with its tensile area H3) and the restitution formula (3.7) assume.

Energy analysis (§3.3-3.5) works for any model and trajectory: :func:`power_flow` (3.4),
:func:`energy_analysis` (H1, H2, H3, dissipated energy 3.6 / 3.10, loop area),
:func:`hysteresis_loop`, restitution from closed forms (:meth:`KelvinVoigt.restitution` 3.7,
:meth:`HuntCrossley.restitution` 3.11) and from a simulated impact (:func:`simulate_impact`).
scipy is imported lazily inside the functions that need it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .core import codes

__all__ = [
    "KelvinVoigt", "HuntCrossley", "ElastoPlastic", "MODELS",
    "power_flow", "hysteresis_loop", "energy_analysis", "EnergyAnalysis",
    "simulate_impact", "Impact", "restitution_coefficient",
]


def _check_positive(name, value, allow_zero=False, allow_inf=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return v


def _arrays(delta, delta_dot):
    d = np.asarray(delta, dtype=float)
    v = np.asarray(delta_dot, dtype=float)
    return np.broadcast_arrays(d, v)


def _law_force(model, delta, delta_dot, clip):
    """Force of a stateless model through the kernel the closed loop uses
    (:func:`palpate.core.models.environment.contact_force`), broadcast over the inputs."""
    from .core.models.environment import contact_force_many
    d, v = _arrays(delta, delta_dot)
    flat_d = np.ascontiguousarray(d, dtype=float).ravel()
    out = np.empty_like(flat_d)
    contact_force_many(model.code, model.stiffness, model.damping, model.exponent, flat_d,
                       np.ascontiguousarray(v, dtype=float).ravel(), _NO_STATE, _NO_STATE, out)
    f = out.reshape(d.shape)
    return np.maximum(f, 0.0) if clip else f


_NO_STATE = np.zeros(0)


class _Model:
    """What every environment model has: its registry ``name``, the kernel ``code``
    (:data:`palpate.core.codes.ENVIRONMENT_MODELS`) and the physical parameters."""

    name = ""
    code = -1
    #: ``environment.*`` defaults of a scenario with this model (the listing's for KV and HC).
    scenario_defaults: dict = {}

    @property
    def parameters(self) -> dict:
        """``stiffness``, ``damping`` and ``exponent`` (KV: 1)."""
        return {"stiffness": self.stiffness, "damping": self.damping, "exponent": self.exponent}

    def _check_law(self):
        object.__setattr__(self, "stiffness", _check_positive("stiffness", self.stiffness))
        object.__setattr__(self, "damping", _check_positive("damping", self.damping,
                                                            allow_zero=True))


@dataclass(frozen=True)
class KelvinVoigt(_Model):
    """Kelvin-Voigt environment (3.5): linear spring ``stiffness`` K (N/m) parallel to a linear
    damper ``damping`` D (N s/m).

    ``F = K delta + D delta_dot`` for ``delta >= 0``, else 0.  The impact shock force at
    ``delta = 0`` (``D v_i``) and the tensile force at release are the physical
    inconsistencies discussed in §3.4.

    Parameters
    ----------
    stiffness : float
        Spring K (N/m).
    damping : float
        Damper D (N s/m).
    """

    stiffness: float
    damping: float = 0.0
    name = "kelvin-voigt"
    scenario_defaults = {"stiffness": 1000.0, "damping": 100.0, "exponent": 1.0}
    code = codes.MODEL_KELVIN_VOIGT

    def __post_init__(self):
        self._check_law()

    @property
    def exponent(self) -> float:
        """Always 1 (docs/contracts.md, "Units and signs")."""
        return 1.0

    def force(self, delta, delta_dot, clip=True):
        """Contact force (3.5), N, vectorised over broadcastable ``delta`` (m), ``delta_dot``
        (m/s).

        ``clip=True`` removes the tensile part (``F >= 0``); ``clip=False`` is the raw law.

        Parameters
        ----------
        delta : array_like
            Penetration δ (m).
        delta_dot : array_like
            Penetration rate δ̇ (m/s).
        clip : bool
            Remove the tensile part (``F >= 0``); ``False`` gives the raw law.
        """
        return _law_force(self, delta, delta_dot, clip)

    def restitution(self, mass, impact_speed=None):
        """Coefficient of restitution (3.7): ``e = exp(-D pi / sqrt(4 m K - D^2))``.

        Independent of ``impact_speed`` (accepted for symmetry with :class:`HuntCrossley`).
        Derived for separation at ``delta = 0`` with the tensile force allowed (half a damped
        period of the linear oscillator).  Returns 0 when the contact is (critically) overdamped,
        ``D^2 >= 4 m K``.

        Parameters
        ----------
        mass : float
            Mass (kg).
        impact_speed : float, optional
            Impact speed (m/s); unused.
        """
        m = _check_positive("mass", mass)
        disc = 4.0 * m * self.stiffness - self.damping ** 2
        if disc <= 0.0:
            return 0.0
        return math.exp(-self.damping * math.pi / math.sqrt(disc))


@dataclass(frozen=True)
class HuntCrossley(_Model):
    """Hunt-Crossley environment (3.8): ``F = k delta^n + lambda delta^n delta_dot``.

    Parameters
    ----------
    stiffness : float   k, N/m^n
    damping : float     lambda, N s/m^(n+1)
    exponent : float    n (> 0; typically 1 < n < 2, set by the contact geometry)

    With ``damping = 0`` and ``exponent = 1`` this is a linear spring.  The equivalent KV
    coefficients (3.9) are ``K = k delta^(n-1)``, ``D = lambda delta^n``.
    """

    stiffness: float
    damping: float = 0.0
    exponent: float = 1.5
    name = "hunt-crossley"
    scenario_defaults = {"stiffness": 1e5, "damping": 1e4, "exponent": 1.2}
    code = codes.MODEL_HUNT_CROSSLEY

    def __post_init__(self):
        self._check_law()
        object.__setattr__(self, "exponent", _check_positive("exponent", self.exponent))

    def force(self, delta, delta_dot, clip=True):
        """Contact force (3.8), N, vectorised.  ``clip=True`` removes the tensile part that
        appears when ``delta_dot < -k/lambda``; ``clip=False`` is the raw law.

        Parameters
        ----------
        delta : array_like
            Penetration δ (m).
        delta_dot : array_like
            Penetration rate δ̇ (m/s).
        clip : bool
            Remove the tensile part (``F >= 0``); ``False`` gives the raw law.
        """
        return _law_force(self, delta, delta_dot, clip)

    def equivalent_kelvin_voigt(self, delta):
        """Local KV coefficients (3.9): ``(K, D) = (k delta^(n-1), lambda delta^n)``.

        Parameters
        ----------
        delta : array_like
            Penetration δ (m).
        """
        d = np.maximum(np.asarray(delta, dtype=float), 0.0)
        return self.stiffness * d ** (self.exponent - 1.0), self.damping * d ** self.exponent

    def restitution(self, mass=None, impact_speed=None):
        """Coefficient of restitution (3.11): ``e = 1 - (2 lambda / 3 k) v_i``.

        First-order approximation in ``alpha = lambda v_i / k`` (Hunt & Crossley, Marhefka &
        Orin): valid for ``alpha << 1``; independent of the mass and of n.  Clipped at 0.

        Parameters
        ----------
        mass : float, optional
            Mass (kg); unused (accepted for symmetry with :class:`KelvinVoigt`).
        impact_speed : float
            Impact speed v_i (m/s).
        """
        v = _check_positive("impact_speed", impact_speed)
        return max(0.0, 1.0 - 2.0 * self.damping * v / (3.0 * self.stiffness))


_DAMPING_MODELS = ("kelvin-voigt", "hunt-crossley")


@dataclass(frozen=True)
class ElastoPlastic(_Model):
    r"""Elasto-plastic environment: elastic, yield, plastic flow with hardening, rupture.

    ::

        F (N)                                  (figs 1.7, 1.8, 6.1)
         ^            hardening K_t    F_u  x rupture
         |                 ____-------'    |\
     F_y |------------x----                |  \  softening
         |          / :yield     /         |    \   exp(-(delta-delta_u)/l_s)
         |        /   :        / unloading |      \______ F_res
         |      / k   :      /  (slope k)  |
         |    /       :    /               |
         |  /         :  /                 |
         |/___________:/___________________|_______________> delta (m)
         0       delta_y p = permanent set delta_u

    Loading follows the backbone: elastic ``k delta^n`` (KV: n = 1) up to the yield point
    (``yield_force`` F_y or ``yield_depth`` delta_y = (F_y/k)^(1/n)), then
    ``F_y + K_t (delta - delta_y)``.  Unloading and reloading are elastic from the permanent set
    ``p = delta_max - (F_max/k)^(1/n)`` (KV: ``delta_max - F_max/k``), which persists after
    release.  Beyond ``ultimate_depth`` delta_u (or ``ultimate_force`` F_u, converted to
    ``delta_u = delta_y + (F_u - F_y)/K_t``) the backbone softens exponentially to
    ``residual_force`` over ``softening_length`` (0: immediate collapse).  Damping
    (``damping_model``) acts only while the elastic deformation ``delta - p`` is positive; the
    total force is clipped to ``>= 0``.

    Parameters
    ----------
    stiffness : float          k, N/m^n (elastic)
    damping : float            D (KV, N s/m) or lambda (HC, N s/m^(n+1)); default 0
    exponent : float           n; default 1
    damping_model : str        "kelvin-voigt" (D delta_dot) or "hunt-crossley" (lambda e^n
    delta_dot) yield_force, yield_depth : float   exactly one, N or m
    hardening : float          tangent stiffness after yield K_t, N/m, ``0 <= K_t <`` the elastic
                               tangent ``n k delta_y^(n-1)``
    ultimate_depth, ultimate_force : float or None   at most one; None: no rupture
    residual_force : float     N, force floor after rupture; default 0
    softening_length : float   m; default 0
    yield_force : float, optional
        Force at yield (N); or give ``yield_depth``.
    """

    stiffness: float
    damping: float = 0.0
    exponent: float = 1.0
    damping_model: str = "kelvin-voigt"
    yield_force: float | None = None
    yield_depth: float | None = None
    hardening: float = 0.0
    ultimate_depth: float | None = None
    ultimate_force: float | None = None
    residual_force: float = 0.0
    softening_length: float = 0.0
    name = "elasto-plastic"
    scenario_defaults = {"stiffness": 11200.0, "damping": 10.0, "exponent": 1.0}
    code = codes.MODEL_ELASTO_PLASTIC

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        k = _check_positive("stiffness", self.stiffness)
        set_("stiffness", k)
        set_("damping", _check_positive("damping", self.damping, allow_zero=True))
        n = _check_positive("exponent", self.exponent)
        set_("exponent", n)
        if self.damping_model not in _DAMPING_MODELS:
            raise ValueError(f"damping_model must be one of {_DAMPING_MODELS}, got {self.damping_model!r}")
        if (self.yield_force is None) == (self.yield_depth is None):
            raise ValueError("yield_force or yield_depth: give exactly one")
        if self.yield_force is not None:
            fy = _check_positive("yield_force", self.yield_force)
            dy = (fy / k) ** (1.0 / n)
        else:
            dy = _check_positive("yield_depth", self.yield_depth)
            fy = k * dy ** n
        set_("yield_force", fy)
        set_("yield_depth", dy)
        kt = _check_positive("hardening", self.hardening, allow_zero=True)
        tangent = n * k * dy ** (n - 1.0)
        if kt >= tangent:
            raise ValueError(f"hardening must be below the elastic tangent at yield ({tangent:g} N/m), got {kt!r}")
        set_("hardening", kt)
        if self.ultimate_depth is not None and self.ultimate_force is not None:
            raise ValueError("ultimate_depth or ultimate_force: give at most one")
        du = math.inf
        if self.ultimate_depth is not None:
            du = _check_positive("ultimate_depth", self.ultimate_depth)
            if du <= dy:
                raise ValueError(f"ultimate_depth must exceed the yield depth {dy:g} m, got {du!r}")
        elif self.ultimate_force is not None:
            fu = _check_positive("ultimate_force", self.ultimate_force)
            if fu <= fy or kt == 0.0:
                raise ValueError("ultimate_force must exceed yield_force and needs hardening > 0, "
                                 f"got ultimate_force={fu!r}")
            du = dy + (fu - fy) / kt
        set_("ultimate_depth", None if math.isinf(du) else du)
        set_("ultimate_force", None if math.isinf(du) else fy + kt * (du - dy))
        fr = _check_positive("residual_force", self.residual_force, allow_zero=True)
        if not math.isinf(du) and fr > self.ultimate_force:
            raise ValueError(f"residual_force must not exceed the rupture force {self.ultimate_force:g} N, got {fr!r}")
        set_("residual_force", fr)
        set_("softening_length", _check_positive("softening_length", self.softening_length, allow_zero=True))


    def params(self) -> np.ndarray:
        """Parameter array for :func:`palpate.core.models.elastoplastic.elastoplastic_force`."""
        from .core.models.elastoplastic import make_params
        return make_params(self.stiffness, self.damping, self.exponent,
                           self.damping_model == "hunt-crossley", self.yield_depth, self.hardening,
                           math.inf if self.ultimate_depth is None else self.ultimate_depth,
                           self.residual_force, self.softening_length)

    @staticmethod
    def initial_state() -> np.ndarray:
        """Fresh state array (virgin material), layout ``EP_S_*``."""
        from .core.models.elastoplastic import make_state
        return make_state()

    def force(self, delta, delta_dot, state=None):
        """Force along a trajectory (history dependent), N.

        ``delta``, ``delta_dot`` are 1-D sequences in time order; ``state`` (from
        :meth:`initial_state`) is updated in place if given, else a virgin state is used.

        Parameters
        ----------
        delta : array_like
            Penetration δ (m).
        delta_dot : array_like
            Penetration rate δ̇ (m/s).
        state : ndarray, optional
            History state from :meth:`initial_state`, updated in place.
        """
        from .core.models.elastoplastic import elastoplastic_force_many
        d, v = _arrays(delta, delta_dot)
        d = np.ascontiguousarray(np.atleast_1d(d).ravel())
        v = np.ascontiguousarray(np.atleast_1d(v).ravel())
        if state is None:
            state = self.initial_state()
        out = np.empty_like(d)
        elastoplastic_force_many(self.params(), state, d, v, out)
        return out

    def backbone(self, delta):
        """Monotonic-loading spring force B(delta), N (no damping), vectorised.

        Parameters
        ----------
        delta : array_like
            Penetration δ (m).
        """
        d = np.maximum(np.asarray(delta, dtype=float), 0.0)
        f = np.where(d <= self.yield_depth, self.stiffness * d ** self.exponent,
                     self.yield_force + self.hardening * (d - self.yield_depth))
        if self.ultimate_depth is not None:
            du, fu, fr = self.ultimate_depth, self.ultimate_force, self.residual_force
            if self.softening_length > 0:
                soft = fr + (fu - fr) * np.exp(-(d - du) / self.softening_length)
            else:
                soft = np.full_like(d, fr)
            f = np.where(d >= du, soft, f)
        return f

    def permanent_set(self, max_penetration):
        """Closed-form permanent set after loading to ``max_penetration`` and releasing (m).

        ``p = delta_max - (B(delta_max)/k)^(1/n)`` beyond yield, else 0 (before rupture).

        Parameters
        ----------
        max_penetration : float
            Largest penetration reached (m).
        """
        d = np.asarray(max_penetration, dtype=float)
        b = self.backbone(d)
        p = d - (b / self.stiffness) ** (1.0 / self.exponent)
        return np.where(d > self.yield_depth, p, 0.0)


# --------------------------------------------------------------------------- energy analysis

#: Environment models by ``environment.model`` name (codes in :mod:`palpate.core.codes`).
MODELS: dict[str, type] = {cls.name: cls for cls in (KelvinVoigt, HuntCrossley, ElastoPlastic)}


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
    m = _check_positive("mass", mass)
    vi = _check_positive("impact_speed", impact_speed)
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
