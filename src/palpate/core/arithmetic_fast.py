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

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .jit import INLINE

#: fastmath flags of the fast kernel (LLVM fast-math flags that keep NaN/inf semantics).
FASTMATH = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})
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


# --- exp and log inlined into the loop ---------------------------------------------------
# A call to libm makes the compiler spill every live floating-point register of the loop (all
# are caller-saved); these table-driven versions are inlined instead.  Both are accurate to a
# few ulp on the normal range and fall back to libm outside it (0, negatives, subnormals,
# overflow, inf, NaN), so special values behave exactly as math.exp / math.log.

_EXP_N = 128
#: 2^(j/128), j = 0..127
_EXP_T = np.array([2.0 ** (j / _EXP_N) for j in range(_EXP_N)])
#: 2^m for m = -1022..1023 (index m + 1022)
_EXP_S = np.array([2.0 ** m for m in range(-1022, 1024)])
_LN2_N_HI = float(np.float32(math.log(2.0) / _EXP_N))  # few bits: k * hi is exact
_LN2_N_LO = math.log(2.0) / _EXP_N - _LN2_N_HI
_INV_LN2_N = _EXP_N / math.log(2.0)

_LOG_N = 128
#: c_j ~ 1 / (1 + (j + 1/2)/128) and ln(1/c_j), j = 0..127
_LOG_C = np.array([1.0 / (1.0 + (j + 0.5) / _LOG_N) for j in range(_LOG_N)])
_LOG_L = -np.log(_LOG_C)
_LN2 = math.log(2.0)


@intrinsic
def _bits_of(typingctx, x):
    """The IEEE-754 bits of a float64 as an int64 (a bit cast, no conversion)."""
    if not isinstance(x, types.Float):
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def _float_of(typingctx, b):
    """The float64 whose IEEE-754 bits are the int64 ``b``."""
    if not isinstance(b, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


@njit(**INLINE)
def exp(x):
    """e^x: x = (128 m + j) ln2/128 + r, |r| <= ln2/256, e^x = 2^m 2^(j/128) p(r) (degree 5)."""
    if not (x > -700.0 and x < 700.0):
        return math.exp(x)
    k = math.floor(x * _INV_LN2_N + 0.5)
    r = (x - k * _LN2_N_HI) - k * _LN2_N_LO
    ki = int(k)
    j = ki & (_EXP_N - 1)
    m = (ki - j) // _EXP_N
    p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0)))))
    return _EXP_S[m + 1022] * (_EXP_T[j] * p)


@njit(**INLINE)
def ln(x):
    """ln x: x = 2^e m, m in [1, 2); ln x = e ln2 + ln(1/c_j) + ln(1 + (m c_j - 1)),
    c_j from the top 7 bits of m, |m c_j - 1| < 2^-8 (degree 6 series)."""
    if not (x >= 2.2250738585072014e-308 and x < 1.7976931348623157e308):
        return math.log(x)
    b = _bits_of(x)
    e = (b >> 52) - 1023
    j = (b >> 45) & (_LOG_N - 1)
    m = _float_of((b & 0xFFFFFFFFFFFFF) | 0x3FF0000000000000)
    r = m * _LOG_C[j] - 1.0
    p = r * (1.0 + r * (-0.5 + r * (1.0 / 3.0 + r * (-0.25 + r * (0.2 + r * (-1.0 / 6.0))))))
    return e * _LN2 + (_LOG_L[j] + p)


@njit(**INLINE)
def log_penetration(delta):
    """ln δ, computed once per step and shared."""
    return ln(delta)


@njit(**INLINE)
def power(delta, ln_delta, n):
    """δⁿ from the shared ln δ."""
    return exp(n * ln_delta)


@njit(**INLINE)
def log_of(delta, ln_delta):
    """The shared ln δ."""
    return ln_delta


@njit(**INLINE)
def per_mass(force, mass):
    """``force * (1 / mass)``; the inverse is loop-invariant and hoisted."""
    return force * (1.0 / mass)


#: Globals of the template replaced in the fast kernel (see ``kernel_for``).
REPLACE = {"rotation": rotation, "cosine": cosine, "sine": sine,
           "log_penetration": log_penetration, "power": power, "log_of": log_of, "ln": ln,
           "per_mass": per_mass}
