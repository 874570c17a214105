"""Arithmetic helpers of the fast closed-loop kernel (``simulation.kernel = "fast"``).

Same model, same template (:mod:`.closed_loop.template`), other arithmetic (the exact
versions are in :mod:`palpate.core.arithmetic`):

* the sine and cosine of the operator profile, the dithers and the ripple advance by a
  rotation recurrence, reseeded from ``math.cos``/``math.sin`` at the start of every block,
  every :data:`RESEED_STEPS` steps and whenever the oscillator was not used on the previous
  step (its phase reference may have changed, e.g. at the contact trigger);
* ln δ is computed once per step and shared by the environment force (δⁿ = exp(n ln δ)),
  the in-loop estimator's regressor (δ^n̂ = exp(n̂ ln δ)) and its stage 2 (ln δ);
* exp and ln are inlined (glibc's table algorithms, within 1 ulp, special values as libm):
  no libm call is left in the loop, so its state stays in registers;
* divisions by constants (the masses) are multiplications by their inverse (hoisted out of
  the loop), and divisions follow IEEE (:data:`OPTIONS`);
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

from .arithmetic_tables import LOG_OFF, EXP_SBITS, EXP_TAIL, LOG_INVC, LOG_LOGC
from ..jit import INLINE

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


# --- exp and log in the loop ---------------------------------------------------------------
# libm's exp and log are calls, and x86-64 has no callee-saved floating-point registers: around
# each call the loop spills and reloads every live value (about a hundred loads and stores per
# step for the four calls).  These are the algorithms of glibc's exp and log (ARM
# optimized-routines; 128-entry tables in :mod:`.arithmetic_tables`), within 1 ulp, with their
# special ranges handled in line as well, so that the loop holds no call at all.  They are
# inlined with the kernel's fastmath flags; the two steps whose order of operations is their
# accuracy (the rounding to an integer by adding 1.5 * 2^52, and the rounding error of
# ``hi = w + r`` in log) are behind ``llvm.arithmetic.fence``, which reassociation cannot
# cross, and the reductions are explicit fused multiply-adds.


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


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (llvm.fma)."""
    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)
    return types.float64(types.float64, types.float64, types.float64), codegen


@intrinsic
def _fence(typingctx, x):
    """``x``, with no reassociation across (llvm.arithmetic.fence)."""
    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.arithmetic.fence", [d],
                                              ir.FunctionType(d, [d]))
        return builder.call(fn, args)
    return types.float64(types.float64), codegen


_EXP_SB = np.array(EXP_SBITS, dtype=np.int64)
_EXP_T = np.array(EXP_TAIL)
_INV_LN2_N = float.fromhex("0x1.71547652b82fep7")  # 128 / ln 2
_NEG_LN2_HI_N = float.fromhex("-0x1.62e42fefa0000p-8")  # ln2/128, 36 bits: k * hi is exact
_NEG_LN2_LO_N = float.fromhex("-0x1.cf79abc9e3b3ap-47")
_SHIFT = float.fromhex("0x1.8p52")  # z + SHIFT rounds z to an integer in the low bits
_TWO_1009 = 2.0 ** 1009
_TWO_M1022 = 2.0 ** -1022


@njit(**INLINE)
def exp(x):
    """e^x (within 1 ulp): x = k ln2/128 + r, |r| <= ln2/256, e^x = 2^(k/128) e^r, 2^(k/128)
    from the table and e^r by its Taylor polynomial of degree 5 (truncation below 1e-18).
    For |x| >= 512 the scale is applied in two factors, so overflow gives inf and underflow
    subnormals or 0; NaN gives NaN (as libm)."""
    if not abs(x) <= 1000.0:  # far beyond overflow and underflow, or NaN
        if x != x:
            return x
        return math.inf if x > 0.0 else 0.0
    kd = _fence(x * _INV_LN2_N + _SHIFT)
    ki = _bits_of(kd)
    kd = kd - _SHIFT
    r = _fma(kd, _NEG_LN2_LO_N, _fma(kd, _NEG_LN2_HI_N, x))
    j = ki & 127
    sbits = _EXP_SB[j] + (ki << 45)
    r2 = r * r
    tmp = _EXP_T[j] + r + r2 * (0.5 + r * (1.0 / 6.0)) + r2 * r2 * (1.0 / 24.0 + r * (1.0 / 120.0))
    if abs(x) < 512.0:
        scale = _float_of(sbits)
        return scale + scale * tmp
    if x > 0.0:  # 2^k overflows the exponent field: 2^(k - 1009) 2^1009
        scale = _float_of(sbits - (1009 << 52))
        return (scale + scale * tmp) * _TWO_1009
    scale = _float_of(sbits + (1022 << 52))  # subnormal result: 2^(k + 1022) 2^-1022
    return (scale + scale * tmp) * _TWO_M1022


_LOG_IC = np.array(LOG_INVC)
_LOG_LC = np.array(LOG_LOGC)
_LN2_HI = float.fromhex("0x1.62e42fefa3800p-1")  # k * hi is exact
_LN2_LO = float.fromhex("0x1.ef35793c76730p-45")
_LOG_NEAR1_LO = 0x3FEE000000000000  # bits of 1 - 1/16
_LOG_NEAR1_HI = 0x3FF1090000000000  # bits of 1 + 0x1.09p-4
_LOG_EXPONENT = -(1 << 52)  # 0xfff0000000000000 as int64
_TWO_52 = 2.0 ** 52
#: Taylor coefficients of ln(1 + r) / r^2 - ... from r^16 down to r^2: (-1)^(m+1) / m.
_LOG1P_C = np.array([(1.0 if m % 2 else -1.0) / m for m in range(16, 1, -1)])


@njit(**INLINE)
def ln(x):
    """ln x (within 1 ulp): x = 2^k z, z in [0.6875, 1.375); ln x = k ln2 + ln c + ln(z/c),
    c the centre of z's table interval (``-ln c`` and ``1/c`` from the table), z/c - 1 by one
    fused multiply-add (|r| < 2^-8), ln(1 + r) by its Taylor polynomial of degree 7.  Within
    1/16 of 1, ln(1 + r) with r = x - 1 (exact) by Taylor's polynomial of degree 16.  0 gives
    -inf, negative numbers and NaN NaN, inf inf, subnormals are scaled (as libm)."""
    ix = _bits_of(x)
    if ix >= _LOG_NEAR1_LO and ix < _LOG_NEAR1_HI:
        r = x - 1.0
        p = _LOG1P_C[0]
        for m in range(1, _LOG1P_C.shape[0]):
            p = _LOG1P_C[m] + r * p
        return r + r * (r * p)
    k0 = 0
    if ix < 0x0010000000000000 or ix >= 0x7FF0000000000000:
        if x == 0.0:
            return -math.inf
        if not x > 0.0:  # negative or NaN
            return math.nan
        if x == math.inf:
            return x
        ix = _bits_of(x * _TWO_52)  # subnormal: scaled into the normal range
        k0 = 52
    tmp = ix - LOG_OFF
    i = (tmp >> 45) & 127
    kd = float((tmp >> 52) - k0)
    z = _float_of(ix - (tmp & _LOG_EXPONENT))
    r = _fma(z, _LOG_IC[i], -1.0)
    w = kd * _LN2_HI + _LOG_LC[i]
    hi = _fence(w + r)
    lo = (w - hi) + r + kd * _LN2_LO
    r2 = r * r
    return (lo + r2 * (-0.5)
            + r * r2 * (1.0 / 3.0 + r * (-0.25) + r2 * (0.2 + r * (-1.0 / 6.0) + r2 * (1.0 / 7.0)))
            + hi)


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
           "log_penetration": log_penetration, "power": power, "log_of": log_of, "ln": ln,
           "atan": atan, "per_mass": per_mass}
