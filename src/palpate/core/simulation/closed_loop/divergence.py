"""Divergence check of the closed loop, run once per block (docs/contracts.md, "Command
line": "a run that diverges stops there").

:func:`block_check` is the template's per-block hook (:mod:`.template`): it scans the stored
loop state for a non-finite or absurd value (magnitude ``>= STATE_LIMIT`` in SI units) and
records the first offending slot in one slot past the loop state, ``S_DIVERGED``, which the
driver reads after each block.  It costs one pass over ``N_STATE`` numbers per block, nothing
per step, and it never changes the loop's arithmetic, so every kernel variant keeps its
results bit for bit.

The loop state includes the in-loop double-stage estimator's slots (``en`` ... ``eF_err``): for
``estimator.method = "double-stage"`` the listing's estimator is part of the run, and its
blow-up is one.  With a library estimator the kernel does not run the in-loop one (parameter
``library_estimator``), so those slots keep their start values; the library estimator beside
the loop (:mod:`palpate.simulation.online`) keeps its own estimates finite (its non-finite guard)
and is not loop state.

The driver allocates ``s`` with :data:`STATE_SIZE` slots
(:func:`palpate.simulation.initial_state`); a caller passing the bare ``N_STATE`` slots gets no
check (the hook tests the length).
"""
from numba import njit

from .. import layout as L
from ...jit import INLINE

__all__ = ["block_check", "STATE_LIMIT", "S_DIVERGED", "STATE_SIZE", "diverged_slot"]

#: A loop state of this magnitude or more is not a physical state of the rig (positions in m,
#: velocities in m/s, forces in N, covariances): the loop has diverged.  Far above every value
#: a stable run reaches (covariances of 1e100 at most, see ``estimator.initial_covariance``),
#: far below overflow, so the run stops before inf and NaN spread through the log.
STATE_LIMIT = 1e150
#: Slot past the loop state: 0 while healthy, else 1 + index of the first bad state slot.
S_DIVERGED = L.N_STATE
#: Length of the state array the driver allocates.
STATE_SIZE = L.N_STATE + 1


@njit(**INLINE)
def block_check(p, s, log, row0, row):
    """Flag the first non-finite or absurd slot of the stored loop state in ``s[S_DIVERGED]``
    (kept once set).  Arguments as the template's hook; ``p``, ``log`` and the rows are
    unused (the driver locates the first bad logged row itself)."""
    if s.shape[0] > S_DIVERGED and s[S_DIVERGED] == 0.0:
        for j in range(L.N_STATE):
            if not abs(s[j]) < STATE_LIMIT:  # also catches NaN
                s[S_DIVERGED] = j + 1.0
                break
    return None


def diverged_slot(s):
    """Index of the first bad state slot flagged by :func:`block_check`, or None."""
    if s.shape[0] <= S_DIVERGED or s[S_DIVERGED] == 0.0:
        return None
    return int(s[S_DIVERGED]) - 1
