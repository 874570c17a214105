"""Kernels of the streaming identifier (palpate.identification.streaming): float64 arrays in SI units."""
from __future__ import annotations

from numba import njit

from ..filters import pseudo_derivative_step

# pseudo-derivative state: [initialised, last x integral I, last output v]
PD_INIT, PD_INT, PD_V, PD_SIZE = 0, 1, 2, 3


@njit(cache=True, fastmath=False)
def pseudo_derivative(state, G, t, x, t_prev, out):
    """The controller's pseudo-derivative (Appendix A, cutoff G rad/s) with per-sample steps.

    v_k = G (x_k - I), I += dt_k (v_{k-1} + v_k) / 2, dt_k = t_k - t_{k-1}; the first sample
    starts at rest (I = x_0, v_0 = 0).  ``t_prev`` is the time of the sample before ``t[0]``
    (ignored before the first sample).  Returns the index of the first sample whose step has
    ``G dt >= 2`` (the recursion is unstable there), or -1.
    """
    bad = -1
    for k in range(t.shape[0]):
        if state[PD_INIT] == 0.0:
            state[PD_INIT] = 1.0
            state[PD_INT] = x[k]
            state[PD_V] = 0.0
            out[k] = 0.0
            t_prev = t[k]
            continue
        dt = t[k] - t_prev
        if G * dt >= 2.0 and bad < 0:
            bad = k
        v, state[PD_INT] = pseudo_derivative_step(G, dt, x[k], state[PD_INT], state[PD_V])
        state[PD_V] = v
        out[k] = v
        t_prev = t[k]
    return bad
