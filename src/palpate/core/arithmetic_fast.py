"""Arithmetic helpers of the fast closed-loop kernel (``simulation.kernel = "fast"``).

Same model, same template (:mod:`.simulator.template`), other arithmetic (the exact
versions are in :mod:`.arithmetic`):

* the sine and cosine of the operator profile, the dithers and the ripple advance by a
  rotation recurrence, reseeded from ``math.cos``/``math.sin`` at the start of every block,
  every :data:`RESEED_STEPS` steps and whenever the oscillator was not used on the previous
  step (its phase reference may have changed, e.g. at the contact trigger);
* ln δ is computed once per step and shared by the environment force (δⁿ = exp(n ln δ)),
  the in-loop estimator's regressor (δ^n̂ = exp(n̂ ln δ)) and its stage 2 (ln δ);
* divisions by constants (the masses) are multiplications by their inverse (hoisted out of
  the loop);
* the kernel is compiled with :data:`FASTMATH` (reassociation, contraction, reciprocals,
  approximate functions, no signed zeros) but never ``nnan``/``ninf``: NaN and infinity still
  propagate, so a per-block divergence check sees them.

π is the listing's constant in both kernels (the C listing recomputes ``4 atan(1)``).
"""
import math

from numba import njit

from .jit import INLINE

#: fastmath flags of the fast kernel (LLVM fast-math flags that keep NaN/inf semantics).
FASTMATH = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})
#: Other numba options of the fast kernel: IEEE division (x / 0 is ±inf or NaN, caught by the
#: per-block divergence check) instead of a test and a branch to ZeroDivisionError before
#: every division.
OPTIONS = {"error_model": "numpy"}
#: An oscillator is reseeded from math.cos/math.sin at least every this many steps.
RESEED_STEPS = 4096
_RESEED_MASK = RESEED_STEPS - 1


@njit(**INLINE)
def rotation(step_phase):
    """``(cos, sin)`` of the phase advance of one step (rad), once per block."""
    return math.cos(step_phase), math.sin(step_phase)


@njit(**INLINE)
def _advance(phase, rot, k, osc):
    c, s, k_next = osc
    if k_next != k or (k & _RESEED_MASK) == 0:
        c = math.cos(phase)
        s = math.sin(phase)
    cw, sw = rot
    return c, s, (c * cw - s * sw, s * cw + c * sw, k + 1.0)


@njit(**INLINE)
def cosine(phase, rot, k, osc):
    """``(cos(phase), osc)``: the recurrence's value at local step ``k``."""
    c, s, osc = _advance(phase, rot, k, osc)
    return c, osc


@njit(**INLINE)
def sine(phase, rot, k, osc):
    """``(sin(phase), osc)``: the recurrence's value at local step ``k``."""
    c, s, osc = _advance(phase, rot, k, osc)
    return s, osc


@njit(**INLINE)
def log_penetration(delta):
    """ln δ, computed once per step and shared."""
    return math.log(delta)


@njit(**INLINE)
def power(delta, ln_delta, n):
    """δⁿ from the shared ln δ."""
    return math.exp(n * ln_delta)


@njit(**INLINE)
def log_of(delta, ln_delta):
    """The shared ln δ."""
    return ln_delta


# Cephes' atan (S. L. Moshier): three ranges, a rational function of degree 4/5 in x^2;
# within 2 ulp.  Inlined, it takes less time on the estimator's chain than libm.
_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - float(pi/2)
_P0, _P1, _P2, _P3, _P4 = (-8.750608600031904122785e-1, -1.615753718733365076637e1,
                           -7.500855792314704667340e1, -1.228866684490136173410e2,
                           -6.485021904942025371773e1)
_Q0, _Q1, _Q2, _Q3, _Q4 = (2.485846490142306297962e1, 1.650270098316988542046e2,
                           4.328810604912902668951e2, 4.853903996359136964868e2,
                           1.945506571482613964425e2)


@njit(**INLINE)
def atan(a):
    """Arc tangent (rad), inlined (NaN gives NaN, ±inf gives ±pi/2)."""
    x = abs(a)
    if x > _T3P8:
        y = math.pi / 2
        extra = _MOREBITS
        x = -1.0 / x
    elif x <= 0.66:
        y = 0.0
        extra = 0.0
    else:
        y = math.pi / 4
        extra = 0.5 * _MOREBITS
        x = (x - 1.0) / (x + 1.0)
    z = x * x
    num = (((_P0 * z + _P1) * z + _P2) * z + _P3) * z + _P4
    den = ((((z + _Q0) * z + _Q1) * z + _Q2) * z + _Q3) * z + _Q4
    r = y + ((x * (z * num / den) + x) + extra)
    return -r if a < 0.0 else r


@njit(**INLINE)
def per_mass(force, mass):
    """``force * (1 / mass)``; the inverse is loop-invariant and hoisted."""
    return force * (1.0 / mass)


#: Globals of the template replaced in the fast kernel (see ``kernel_for``).
REPLACE = {"rotation": rotation, "cosine": cosine, "sine": sine,
           "log_penetration": log_penetration, "power": power, "log_of": log_of, "atan": atan,
           "per_mass": per_mass}
