"""Environment force laws shared by the closed-loop kernel and :mod:`palpate.models`.

Kelvin-Voigt (3.5) ``F = K δ + D δ̇``, Hunt-Crossley (3.8) ``F = k δⁿ + λ δⁿ δ̇`` and the
elasto-plastic law of :mod:`.elastoplastic`, selected by the codes of
:data:`palpate.core.codes.ENVIRONMENT_MODELS`; the order of operations is the listing's.
"""
from numba import njit

from ..arithmetic import power
from ..codes import MODEL_HUNT_CROSSLEY, MODEL_KELVIN_VOIGT
from .elastoplastic import elastoplastic_force
from ..jit import INLINE, JIT
from .laws import hunt_crossley_terms, kelvin_voigt_terms


@njit(**INLINE)
def contact_force(model, stiffness, damping, exponent, delta, ln_delta, delta_dot, env_p, env_s):
    """Compressive force (N) of the environment at penetration ``delta`` > 0 (m) and rate
    ``delta_dot`` (m/s); the caller decides whether there is contact.

    ``ln_delta``: ln δ where the caller shares it (the fast arithmetic computes δⁿ from it,
    :mod:`palpate.core.simulation.arithmetic_fast`); the exact arithmetic ignores it.  ``env_p``,
    ``env_s``: parameters and state of the elasto-plastic law (updated in place), unused by the
    other models.
    """
    if model == MODEL_KELVIN_VOIGT:
        spring, damper = kelvin_voigt_terms(stiffness, damping, delta, delta_dot)
        return spring + damper
    if model == MODEL_HUNT_CROSSLEY:
        spring, damper = hunt_crossley_terms(stiffness, damping, exponent, delta, delta_dot,
                                             ln_delta)
        return spring + damper
    return elastoplastic_force(env_p, env_s, delta, delta_dot)


@njit(**JIT)
def contact_force_many(model, stiffness, damping, exponent, delta, delta_dot, env_p, env_s,
                       out):
    """:func:`contact_force` along arrays (``delta >= 0``; 0 elsewhere, NaN included)."""
    for i in range(delta.shape[0]):
        d = delta[i]
        out[i] = contact_force(model, stiffness, damping, exponent, d, 0.0, delta_dot[i],
                               env_p, env_s) if d >= 0.0 else 0.0
