"""The elasto-plastic environment of chapter 6 (figures 1.7, 1.8, 6.1): elastic up to yield,
hardening, permanent set, rupture with softening; and :data:`MODELS`, every model by name."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import codes

from .laws import ContactModel, HuntCrossley, KelvinVoigt, broadcast_penetration, check_positive

__all__ = ["ElastoPlastic", "MODELS"]

_DAMPING_MODELS = ("kelvin-voigt", "hunt-crossley")


@dataclass(frozen=True)
class ElastoPlastic(ContactModel):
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
        k = check_positive("stiffness", self.stiffness)
        set_("stiffness", k)
        set_("damping", check_positive("damping", self.damping, allow_zero=True))
        n = check_positive("exponent", self.exponent)
        set_("exponent", n)
        if self.damping_model not in _DAMPING_MODELS:
            raise ValueError(f"damping_model must be one of {_DAMPING_MODELS}, got {self.damping_model!r}")
        if (self.yield_force is None) == (self.yield_depth is None):
            raise ValueError("yield_force or yield_depth: give exactly one")
        if self.yield_force is not None:
            fy = check_positive("yield_force", self.yield_force)
            dy = (fy / k) ** (1.0 / n)
        else:
            dy = check_positive("yield_depth", self.yield_depth)
            fy = k * dy ** n
        set_("yield_force", fy)
        set_("yield_depth", dy)
        kt = check_positive("hardening", self.hardening, allow_zero=True)
        tangent = n * k * dy ** (n - 1.0)
        if kt >= tangent:
            raise ValueError(f"hardening must be below the elastic tangent at yield ({tangent:g} N/m), got {kt!r}")
        set_("hardening", kt)
        if self.ultimate_depth is not None and self.ultimate_force is not None:
            raise ValueError("ultimate_depth or ultimate_force: give at most one")
        du = math.inf
        if self.ultimate_depth is not None:
            du = check_positive("ultimate_depth", self.ultimate_depth)
            if du <= dy:
                raise ValueError(f"ultimate_depth must exceed the yield depth {dy:g} m, got {du!r}")
        elif self.ultimate_force is not None:
            fu = check_positive("ultimate_force", self.ultimate_force)
            if fu <= fy or kt == 0.0:
                raise ValueError("ultimate_force must exceed yield_force and needs hardening > 0, "
                                 f"got ultimate_force={fu!r}")
            du = dy + (fu - fy) / kt
        set_("ultimate_depth", None if math.isinf(du) else du)
        set_("ultimate_force", None if math.isinf(du) else fy + kt * (du - dy))
        fr = check_positive("residual_force", self.residual_force, allow_zero=True)
        if not math.isinf(du) and fr > self.ultimate_force:
            raise ValueError(f"residual_force must not exceed the rupture force {self.ultimate_force:g} N, got {fr!r}")
        set_("residual_force", fr)
        set_("softening_length", check_positive("softening_length", self.softening_length, allow_zero=True))


    def params(self) -> np.ndarray:
        """Parameter array for :func:`palpate.core.models.elastoplastic.elastoplastic_force`."""
        from ..core.models.elastoplastic import make_params
        return make_params(self.stiffness, self.damping, self.exponent,
                           self.damping_model == "hunt-crossley", self.yield_depth, self.hardening,
                           math.inf if self.ultimate_depth is None else self.ultimate_depth,
                           self.residual_force, self.softening_length)

    @staticmethod
    def initial_state() -> np.ndarray:
        """Fresh state array (virgin material), layout ``EP_S_*``."""
        from ..core.models.elastoplastic import make_state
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
        from ..core.models.elastoplastic import elastoplastic_force_many
        d, v = broadcast_penetration(delta, delta_dot)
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
