"""Entry points of the estimator kernels: one sample (:func:`update_one`) or a block
(:func:`update_block`), both through the per-sample dispatcher :func:`step`, so a block gives
bit for bit the result of the same samples fed one by one.

The method is a compile-time constant (:data:`METHOD`): :func:`kernels` compiles the two
entry points once per method family (``codes.ESTIMATOR_KERNELS``), on first use, so a run
compiles only the estimator it uses and each kernel holds only its own method's code.
"""
from typing import NamedTuple

from numba import njit

from ...codes import DS, ESTIMATOR_KERNELS, GN, KALMAN, KV, LOG, NLMS, REG_KV, REG_LOG, SW
from ...jit import INLINE_NONRT, JIT_NONRT, specialise
from ...samples import usable
from .common import bounded_log_parameters, reset_covariance
from .double_stage import step_double_stage
from .gauss_newton import step_gauss_newton
from .linear import linear_parameters, step_linear
from .layout import (M_METHOD, M_MINF, M_MINPEN, M_RESET, M_RESETGAP, M_T, S_BACK, S_BETA, S_ERR,
    S_FHAT, S_GAP, S_MON, S_NREJ, S_NSKIP, S_P, S_S2, S_STARTED, S_T, S_TH, TRACE_COLS, T_BETA,
    T_C428, T_C429, T_C433, T_C434, T_ERR, T_FHAT, T_K, T_LAM, T_N, T_UPD)


#: Kernel method names (``prm[M_METHOD]``): one per estimator of
#: :mod:`palpate.estimation.recursive`.
METHOD_NAMES = ESTIMATOR_KERNELS


#: Method code (``codes.ESTIMATOR_KERNELS``) of the compiled entry points, replaced per family
#: by :func:`kernels` so that numba prunes the other families' branches.  -1 in the template:
#: :func:`physical` then reads the method from ``prm[M_METHOD]`` (the generic copy that
#: :mod:`palpate.core.service.server` calls); :func:`step` is only compiled per family.
METHOD = -1


@njit(**JIT_NONRT)
def physical(state, prm):
    """(stiffness, damping, exponent) from the internal theta."""
    method = int(prm[M_METHOD]) if METHOD < 0 else METHOD
    if method == DS:
        return state[S_TH], state[S_TH + 1], state[S_TH + 2]
    if method == GN:
        return bounded_log_parameters(state, prm)
    return linear_parameters(state, prm)


@njit(**INLINE_NONRT)
def trace_row(state, prm, row, upd):
    """The trace row of the current estimate (parameters, f_hat, error, beta, updated flag).

    ``upd`` is a runtime bool: call it with a variable, never the constant ``False``, which
    numba would type as a literal and compile a second time.
    """
    k, lam, n = physical(state, prm)
    row[T_K] = k
    row[T_LAM] = lam
    row[T_N] = n
    row[T_FHAT] = state[S_FHAT]
    row[T_ERR] = state[S_ERR]
    row[T_BETA] = state[S_BETA]
    row[T_UPD] = 1.0 if upd else 0.0


@njit(**INLINE_NONRT)
def step(state, prm, buf, x, v, f, row):
    """Process one sample (filters always run; parameters updated only where the gate passes).

    A non-finite or absurd sample (:func:`palpate.core.samples.usable`) is skipped before it
    reaches any filter or gate, counted in ``S_NSKIP``, and leaves the state as it was.
    """
    if not (usable(x) and usable(v) and usable(f)):
        state[S_NSKIP] += 1.0
        if state[S_MON] != 0.0:
            trace_row(state, prm, row, state[S_MON] < 0.0)  # (False, as a runtime bool)
            row[T_C428] = 0.0
            row[T_C429] = 0.0
            row[T_C433] = 0.0
            row[T_C434] = 0.0
        return False
    gate = x > prm[M_MINPEN] and f > prm[M_MINF]
    if (gate and prm[M_RESET] != 0.0 and state[S_STARTED] != 0.0
            and state[S_GAP] >= prm[M_RESETGAP]):
        reset_covariance(prm, state)  # covariance reset at contact onset
    # backup for the non-finite guard (theta, beta, f_hat, error, residual variance)
    state[S_BACK] = state[0]
    state[S_BACK + 1] = state[1]
    state[S_BACK + 2] = state[2]
    state[S_BACK + 3] = state[S_BETA]
    state[S_BACK + 4] = state[S_FHAT]
    state[S_BACK + 5] = state[S_ERR]
    state[S_BACK + 6] = state[S_S2]
    mon = state[S_MON] != 0.0
    if mon:
        row[T_C428] = 0.0
        row[T_C429] = 0.0
        row[T_C433] = 0.0
        row[T_C434] = 0.0
    if METHOD == DS:
        upd = step_double_stage(state, prm, x, v, f, gate, row)
    elif METHOD == GN:
        upd = step_gauss_newton(state, prm, x, v, f, gate, row)
    else:
        upd = step_linear(state, prm, buf, x, v, f, gate, row)
    if upd:
        # NaN if any is NaN or infinite (a non-finite off-diagonal of P reaches theta at the
        # next update and is caught then)
        acc = (state[S_TH] + state[S_TH + 1] + state[S_TH + 2] + state[S_P] + state[S_P + 4]
               + state[S_P + 8] + state[S_FHAT] + state[S_ERR] + state[S_S2]) * 0.0
        if acc != 0.0 or acc != acc:  # reject the candidate update
            # reject the candidate: restore theta and restart the covariance from P0
            state[0] = state[S_BACK]
            state[1] = state[S_BACK + 1]
            state[2] = state[S_BACK + 2]
            state[S_BETA] = state[S_BACK + 3]
            state[S_FHAT] = state[S_BACK + 4]
            state[S_ERR] = state[S_BACK + 5]
            state[S_S2] = state[S_BACK + 6]
            reset_covariance(prm, state)
            state[S_NREJ] += 1.0
            upd = False
            if mon:
                row[T_C428] = 0.0
                row[T_C429] = 0.0
                row[T_C433] = 0.0
                row[T_C434] = 0.0
    if upd:
        state[S_GAP] = 0.0
        state[S_STARTED] = 1.0
    else:
        state[S_GAP] += 1.0
    if state[S_STARTED] != 0.0:
        state[S_T] += prm[M_T]
    if mon:
        for j in range(T_C428, T_C434 + 1):  # monitors: overflow means "condition violated"
            c = row[j]
            if not abs(c) < 1e300:
                row[j] = 1e300
        trace_row(state, prm, row, upd)
    return upd


@njit(**JIT_NONRT)
def _update_one(state, prm, buf, x, v, f, row):
    """One sample; returns True when the parameters were updated."""
    state[S_MON] = 0.0
    return step(state, prm, buf, x, v, f, row)


@njit(**JIT_NONRT)
def _update_block(state, prm, buf, x, v, f, theta_out, trace_out, want_trace, row):
    """A block of samples: theta after each sample into ``theta_out`` (N, p) and, when
    ``want_trace``, the per-sample trace row (columns ``T_*``) into ``trace_out`` (N, 11);
    ``row`` is a scratch vector of length 11."""
    p = theta_out.shape[1]
    state[S_MON] = 1.0 if want_trace else 0.0
    for i in range(x.shape[0]):
        step(state, prm, buf, x[i], v[i], f[i], row)
        for j in range(p):
            theta_out[i, j] = state[S_TH + j]
        if want_trace:
            for j in range(TRACE_COLS):
                trace_out[i, j] = row[j]
    state[S_MON] = 0.0


class Kernels(NamedTuple):
    """The compiled entry points of one method family."""

    update_one: object
    update_block: object
    #: :func:`physical` of this family (the copy its kernels call: compiled with them).
    physical: object


_FAMILIES = {}

#: The regression model of the families that have only one (compiled in as a constant).
FIXED_MODEL = {KV: REG_KV, LOG: REG_LOG}


def kernels(method: int) -> Kernels:
    """``(update_one, update_block)`` compiled for the method code ``method`` (compiled, or
    loaded from numba's cache, on first use)."""
    k = _FAMILIES.get(method)
    if k is None:
        if not 0 <= method < len(ESTIMATOR_KERNELS):
            raise ValueError(f"no estimator kernel with code {method!r}")
        memo = {}
        tag = f"m{method}"
        frozen = {"METHOD": method, "MODEL": FIXED_MODEL.get(method, -1)}
        k = _FAMILIES[method] = Kernels(
            specialise(_update_one, frozen, tag, memo),
            specialise(_update_block, frozen, tag, memo),
            specialise(physical, frozen, tag, memo))
    return k


def _generic(entry):
    """An njit entry point that picks the family's kernel from ``prm[M_METHOD]`` at run time
    (for callers in numba code; it compiles every family, so Python callers use
    :func:`kernels` instead)."""
    f = [getattr(kernels(code), entry) for code in range(len(ESTIMATOR_KERNELS))]
    assert (KV, DS, LOG, KALMAN, NLMS, SW, GN) == tuple(range(7))
    f0, f1, f2, f3, f4, f5, f6 = f

    def generic(state, prm, *args):
        m = int(prm[M_METHOD])
        if m == KV:
            return f0(state, prm, *args)
        if m == DS:
            return f1(state, prm, *args)
        if m == LOG:
            return f2(state, prm, *args)
        if m == KALMAN:
            return f3(state, prm, *args)
        if m == NLMS:
            return f4(state, prm, *args)
        if m == SW:
            return f5(state, prm, *args)
        return f6(state, prm, *args)

    generic.__name__ = generic.__qualname__ = entry
    generic.__doc__ = _DOCS[entry]
    return njit(**dict(JIT_NONRT, cache=False))(generic)


_DOCS = {
    "update_one": "update_one(state, prm, buf, x, v, f, row): one sample; True when the "
                  "parameters were updated (method from ``prm``, every family compiled).",
    "update_block": "update_block(state, prm, buf, x, v, f, theta_out, trace_out, want_trace, "
                    "row): a block of samples, theta after each into ``theta_out`` (N, p) and, "
                    "when ``want_trace``, the trace into ``trace_out`` (N, 11) (method from "
                    "``prm``, every family compiled)."}


#: Entry points for callers in numba code (compiled lazily, for every family).
update_one = _generic("update_one")
update_block = _generic("update_block")
