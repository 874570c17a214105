"""The controller's discrete filters: the observers' first-order low-pass, as a kernel (no
scipy.signal at run time), and one step of the pseudo-derivative.

The listing discretises the DOB and RFOB low-pass ``g / (s + g)`` as
``y_k = y_{k-1} + (u_{k-1} - y_{k-1}) a`` with ``a = g T`` (Appendix A; thesis eq. 2.5/2.7).
The same recursion is needed outside the loop: to pass a regressor through the observer in
the offline fit (:mod:`palpate.estimation.fitting`) and to model the RFOB's inertia residual in the
online estimator (:mod:`palpate.simulation.online`).  ``scipy.signal.lfilter([0, a], [1, a - 1],
u)`` computes it too, but importing ``scipy.signal`` costs ~0.5 s of every process's start-up.
"""
from __future__ import annotations

from numba import njit

from .jit import INLINE


@njit(**INLINE)
def pseudo_derivative_step(G, dt, x, x_int, v_prev):
    """One step of the pseudo-derivative ``G s / (s + G)`` of Appendix A (cutoff ``G`` rad/s).

    ``v = G (x - x_int)``, then ``x_int += dt (v_prev + v) / 2`` (trapezoidal integration of
    the output), in the listing's order of operations.  The closed loop applies it twice per
    step (velocity, then acceleration, :func:`palpate.core.simulation.closed_loop.sections.
    pseudo_derivative`); the streaming identifier and ``serve`` once per sample, with the
    samples' own time steps.

    Parameters
    ----------
    G : float
        Cutoff [rad/s].
    dt : float
        Time step [s].
    x : float
        Input of this step (a position [m], or a velocity [m/s] for the second stage).
    x_int : float
        Integrator state (the input's low-passed value).
    v_prev : float
        Output of the previous step.

    Returns
    -------
    (float, float)
        The output ``v`` (the input's derivative) and the updated ``x_int``.
    """
    v = G * (x - x_int)
    x_int += dt * (v_prev + v) * 0.5
    return v, x_int


@njit(cache=True, fastmath=False)
def observer_lowpass(u, a, state, y):
    """Filter the columns of ``u`` (n, c) into ``y`` (n, c).

    ``state`` (c,) holds the next output (``y_0``; zero for a filter at rest) and is updated in
    place, so that consecutive blocks filter like one block.  The update is written as
    lfilter's transposed direct form, ``z = a u_k - (a - 1) y_k``.
    """
    am1 = a - 1.0
    for j in range(u.shape[1]):
        z = state[j]
        for k in range(u.shape[0]):
            y[k, j] = z
            z = a * u[k, j] - am1 * z
        state[j] = z
