"""Arithmetic helpers of the closed-loop template: the listing's (exact) versions.

The closed-loop block template (:mod:`.simulation.closed_loop.template`) computes its
transcendental functions and its divisions through these helpers, so that a variant kernel can swap
the arithmetic without a second copy of the model (:mod:`.simulation.arithmetic_fast` holds the
fast versions, chosen at compile time by :func:`palpate.core.simulation.closed_loop.kernel_for`).
Here every helper is the listing's operation: ``math.cos``/``math.sin`` of the phase, ``pow(δ,
n)``, ``log(δ)``, division by the mass, so the exact kernel stays bit-exact to Appendix A.  The
extra arguments (the rotation of one step, the oscillator state, the shared logarithm) are those
the fast versions use; here they pass through untouched, and numba drops them from the compiled
loop.

Oscillators: ``osc = (cos, sin, next step)`` is the state of a rotation recurrence; ``rot =
(cos, sin)`` of the phase advance of one step (from :func:`rotation`).
"""
import math

from numba import njit

from .jit import INLINE

#: Oscillator state before its first use (no valid step).
OSC_UNSET = (0.0, 0.0, -1.0)


@njit(**INLINE)
def rotation(step_phase):
    """Rotation of one step of phase ``step_phase`` (rad), used by the fast oscillators."""
    return 0.0, 0.0


@njit(**INLINE)
def cosine(phase, rot, k, osc):
    """``(cos(phase), osc)`` at local step ``k`` of the block."""
    return math.cos(phase), osc


@njit(**INLINE)
def sine(phase, rot, k, osc):
    """``(sin(phase), osc)`` at local step ``k`` of the block."""
    return math.sin(phase), osc


@njit(**INLINE)
def log_penetration(delta):
    """ln δ where a fast kernel shares it (δⁿ and the estimator's ln δ); unused here."""
    return 0.0


@njit(**INLINE)
def power(delta, ln_delta, n):
    """δⁿ: the listing's ``pow(δ, n)``."""
    return math.pow(delta, n)


@njit(**INLINE)
def log_of(delta, ln_delta):
    """ln δ: the listing's ``log(δ)``."""
    return math.log(delta)


@njit(**INLINE)
def ln(x):
    """Natural logarithm: the listing's ``log(x)`` (the fast arithmetic's is inlined)."""
    return math.log(x)


@njit(**INLINE)
def atan(x):
    """Arc tangent (rad): the listing's ``atan(x)``."""
    return math.atan(x)


@njit(**INLINE)
def per_mass(force, mass):
    """Acceleration ``force / mass`` (m/s²)."""
    return force / mass
