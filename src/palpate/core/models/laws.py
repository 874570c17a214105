"""The terms of the stateless environment laws, shared by every force computation.

Kelvin-Voigt (3.5) and Hunt-Crossley (3.8) as (spring, damper) forces at a penetration
``d > 0`` (m) and rate ``v`` (m/s), in the listing's order of operations.  Used by
:func:`palpate.core.models.environment.contact_force` (the closed loop and :mod:`palpate.models`)
and by the elasto-plastic law (:mod:`.elastoplastic`), whose elastic part is one of them.
"""

from numba import njit

from ..arithmetic import power
from ..jit import INLINE


@njit(**INLINE)
def kelvin_voigt_terms(K, D, d, v):
    """(3.5): ``(K d, D v)`` in N."""
    return K * d, D * v


@njit(**INLINE)
def hunt_crossley_terms(k, lam, n, d, v, ln_d):
    """(3.8): ``(k d^n, lambda d^n v)`` in N; ``ln_d`` = ln d, used by the fast arithmetic
    (:mod:`palpate.core.simulation.arithmetic_fast`) to share the logarithm, ignored by the
    listing's."""
    xn = power(d, ln_d, n)
    return k * xn, lam * xn * v
