"""Named sections of the closed-loop step (chapter 2), inlined into the block template.

Each function is one block of the thesis' diagram, on scalars, in the listing's exact order of
floating-point operations (the template in :mod:`.template` must stay bit-exact to Appendix
A).  They are ``inline="always"``: numba splices them into the loop, so the compiled kernel is
the same as one long function.
"""
import math

from numba import njit

from ...arithmetic import cosine, per_mass, sine
from ...filters import pseudo_derivative_step
from ...codes import CM_HOLD, CM_LIMIT, CM_RETRACT, PROFILE_CONSTANT, PROFILE_RAMP, PROFILE_SINE
from ...jit import INLINE, PI


@njit(**INLINE)
def controller(Kf, Ka, Kv, Kp, Mn, ddx_com_res, ddx_dif_res, dx_dif_res, x_dif_res, eFm_dob,
               eFs_dob):
    """Bilateral control in common and differential modes (2.7, 2.8) with the DOBs'
    compensation: returns the force references ``(Fm_ref, Fs_ref)`` (N)."""
    ddx_com_ref = -1 * (Kf * ddx_com_res)
    ddx_dif_ref = Ka * ddx_dif_res + Kv * dx_dif_res + Kp * x_dif_res
    ddxm_ref = (ddx_com_ref - ddx_dif_ref) / 2
    ddxs_ref = (ddx_com_ref + ddx_dif_ref) / 2
    return Mn * ddxm_ref + eFm_dob, Mn * ddxs_ref + eFs_dob


@njit(**INLINE)
def listing_operator(time, t_op, trigger, time_c, F_CMD, FSIN, approach, dither_amp, fd, Fd,
                     k, rot_op, osc_op, rot_dither, osc_dither):
    """The listing's operator: a small approach force with the master dither ``Fd`` until
    contact, then ``F_CMD (cos(2 pi f (t - t_c) - pi)/2 + 0.6)``.

    ``k``, ``rot_*``, ``osc_*``: local step and oscillators of the arithmetic helpers
    (:mod:`palpate.core.arithmetic`).  Returns ``(Fm, Fd, osc_op, osc_dither)``.
    """
    if time > t_op:
        if trigger:
            c, osc_op = cosine(2 * PI * FSIN * (time - time_c) - PI, rot_op, k, osc_op)
            return F_CMD * (0.5 * c + 0.6), Fd, osc_op, osc_dither
        s, osc_dither = sine(2 * PI * fd * time, rot_dither, k, osc_dither)
        return approach * F_CMD, dither_amp * s, osc_op, osc_dither
    return 0.0, 0.0, osc_op, osc_dither


@njit(**INLINE)
def operator_force(profile, t, t0, amplitude, frequency, ramp_time, table_t, table_f, k, rot,
                   osc):
    """Operator force (N) of the time-based profiles (constant, sine, ramp, from-file) and the
    oscillator of the sine profile: ``(F, osc)``."""
    if t <= t0:
        return 0.0, osc
    if profile == PROFILE_CONSTANT:
        return amplitude, osc
    if profile == PROFILE_SINE:
        c, osc = cosine(2 * PI * frequency * (t - t0) - PI, rot, k, osc)
        return amplitude * (0.5 * c + 0.6), osc
    if profile == PROFILE_RAMP:
        s = (t - t0) / ramp_time
        return amplitude * (s if s < 1.0 else 1.0), osc
    return interp(t - t0, table_t, table_f), osc


@njit(**INLINE)
def interp(x, xp, fp):
    """Linear interpolation in a strictly increasing table, held constant outside it."""
    n = xp.shape[0]
    if x <= xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    w = (x - xp[lo]) / (xp[hi] - xp[lo])
    return fp[lo] + w * (fp[hi] - fp[lo])


@njit(**INLINE)
def countermeasure(mode, Fm, Fm_held, limit):
    """Operator force once a deformation was detected: hold the last force, limit it, or
    retract with ``-limit`` (codes.COUNTERMEASURES)."""
    if mode == CM_HOLD:
        return Fm_held
    if mode == CM_LIMIT:
        return limit if Fm > limit else Fm
    if mode == CM_RETRACT:
        return -limit
    return Fm


@njit(**INLINE)
def friction(Fc, Bv, v):
    """Coulomb plus viscous friction of a motor (N) at velocity ``v`` (m/s)."""
    sign = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    return Fc * sign + Bv * v


@njit(**INLINE)
def motor(F_tot, M, T, ddx_res, dx_res, x_res):
    """A linear motor of mass ``M`` with trapezoidal integration: ``(ddx, dx, x)``."""
    ddx = per_mass(F_tot, M)
    dx = dx_res + (ddx + ddx_res) * T * 0.5
    x = x_res + (dx + dx_res) * T * 0.5
    return ddx, dx, x


@njit(**INLINE)
def quantize(x, q):
    """Encoder quantization to steps of ``q`` (m)."""
    return math.floor(x / q + 0.5) * q


@njit(**INLINE)
def pseudo_derivative(Gpd, T, x_meas, x_int, dx_int, Dx_res, Ddx_res):
    """Pseudo-derivatives (cutoff Gpd) of the measured position: velocity and acceleration
    ``(Dx, Ddx)`` and the integrator states ``(x_int, dx_int)``."""
    Dx, x_int = pseudo_derivative_step(Gpd, T, x_meas, x_int, Dx_res)
    Ddx, dx_int = pseudo_derivative_step(Gpd, T, Dx, dx_int, Ddx_res)
    return Dx, Ddx, x_int, dx_int


@njit(**INLINE)
def measured_motor(F_tot, M, T, ddx_res, dx_res, x_res, quantized, q_enc, pd, Gpd, x_int,
                   dx_int, Dx, Ddx, Dx_res, Ddx_res):
    """One motor's step as its controller sees it: the plant (:func:`motor`), the encoder
    (:func:`quantize`, where ``quantized``) and, with ``pd``, the pseudo-derivatives of the
    measured position (:func:`pseudo_derivative`; without, ``Dx`` and ``Ddx`` are returned as
    given).  The master and slave of the closed loop and the master of the database's direct
    rendering (:mod:`palpate.core.database.reproduction`) all step through it.

    Returns
    -------
    tuple of float
        ``(ddx, dx, x, x_meas, Dx, Ddx, x_int, dx_int)``: the plant's acceleration [m/s^2],
        velocity [m/s] and position [m], the measured position [m], the pseudo-derivative
        velocity [m/s] and acceleration [m/s^2] and the two integrator states.
    """
    ddx, dx, x = motor(F_tot, M, T, ddx_res, dx_res, x_res)
    x_meas = quantize(x, q_enc) if quantized else x
    if pd:
        Dx, Ddx, x_int, dx_int = pseudo_derivative(Gpd, T, x_meas, x_int, dx_int, Dx_res,
                                                   Ddx_res)
    return ddx, dx, x, x_meas, Dx, Ddx, x_int, dx_int


@njit(**INLINE)
def dob(F_int, F_ref, Dx, Mn, G, T):
    """Disturbance observer (figure 2.6) with cutoff ``G``: ``(estimate, F_int)``."""
    est = F_int - Dx * Mn * G
    F_int += ((F_ref + Dx * Mn * G) - F_int) * G * T
    return est, F_int


@njit(**INLINE)
def rfob(F_int, F_ref, Dx, Mn, G, T, F_dis):
    """Reaction force observer (figure 2.6): the DOB minus the identified disturbance
    ``F_dis``; returns ``(estimate, F_int)``."""
    est = F_int - Dx * Mn * G
    F_int += ((F_ref + Dx * Mn * G) - F_int - F_dis) * G * T
    return est, F_int
