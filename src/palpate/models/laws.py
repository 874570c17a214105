"""The stateless contact laws of chapter 3: Kelvin-Voigt (3.5) and Hunt-Crossley (3.8), their
common base and the parameter checks every model uses."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import codes

__all__ = ["ContactModel", "KelvinVoigt", "HuntCrossley", "check_positive",
           "broadcast_penetration", "law_force", "NO_STATE"]


def check_positive(name, value, allow_zero=False, allow_inf=False):
    """``float(value)`` if it is a valid non-negative parameter, else ValueError naming it.

    Parameters
    ----------
    name : str
        The parameter's name, for the message.
    value : float
        The value to check.
    allow_zero, allow_inf : bool
        Whether 0 (else it must be > 0) and +inf are allowed.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return v


def broadcast_penetration(delta, delta_dot):
    """``delta`` (m) and ``delta_dot`` (m/s) as float arrays broadcast to one shape.

    Parameters
    ----------
    delta, delta_dot : array_like
        Penetration [m] and its rate [m/s].
    """
    d = np.asarray(delta, dtype=float)
    v = np.asarray(delta_dot, dtype=float)
    return np.broadcast_arrays(d, v)


def law_force(model, delta, delta_dot, clip):
    """Force (N) of a stateless model through the kernel the closed loop uses
    (:func:`palpate.core.models.environment.contact_force`), broadcast over the inputs.

    Parameters
    ----------
    model : KelvinVoigt or HuntCrossley
        The law.
    delta, delta_dot : array_like
        Penetration [m] and its rate [m/s].
    clip : bool
        Clip the tensile part to zero (a passive surface cannot pull).
    """
    from ..core.models.environment import contact_force_many
    d, v = broadcast_penetration(delta, delta_dot)
    flat_d = np.ascontiguousarray(d, dtype=float).ravel()
    out = np.empty_like(flat_d)
    contact_force_many(model.code, model.stiffness, model.damping, model.exponent, flat_d,
                       np.ascontiguousarray(v, dtype=float).ravel(), NO_STATE, NO_STATE, out)
    f = out.reshape(d.shape)
    return np.maximum(f, 0.0) if clip else f


NO_STATE = np.zeros(0)


class ContactModel:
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
        object.__setattr__(self, "stiffness", check_positive("stiffness", self.stiffness))
        object.__setattr__(self, "damping", check_positive("damping", self.damping,
                                                            allow_zero=True))



@dataclass(frozen=True)
class KelvinVoigt(ContactModel):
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
        return law_force(self, delta, delta_dot, clip)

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
        m = check_positive("mass", mass)
        disc = 4.0 * m * self.stiffness - self.damping ** 2
        if disc <= 0.0:
            return 0.0
        return math.exp(-self.damping * math.pi / math.sqrt(disc))


@dataclass(frozen=True)
class HuntCrossley(ContactModel):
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
        object.__setattr__(self, "exponent", check_positive("exponent", self.exponent))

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
        return law_force(self, delta, delta_dot, clip)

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
        v = check_positive("impact_speed", impact_speed)
        return max(0.0, 1.0 - 2.0 * self.damping * v / (3.0 * self.stiffness))
