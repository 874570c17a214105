"""Force-threshold contact detection (section 5.1, Appendix A).
"""
import numba as nb
import numpy as np

from ..jit import INLINE, JIT
from .layout import (C_EVENT, C_EVENT_POSITION, C_EVENT_TIME, C_FLAG, C_MAGNITUDE, C_PHASE,
    EVENT_CONTACT, EVENT_NONE, EVENT_RELEASE, TH_ARM_TIME, TH_REARM, TH_RELEASE,
    TH_RELEASE_SAMPLES, TH_THRESHOLD, TS_FLAG, TS_LOW_RUN, TS_TRIGGERED)

NAN = np.nan


@nb.njit(**INLINE)
def threshold_crossed(t, f, arm_time, threshold):
    """The force-threshold trigger of Appendix A (5.1): armed strictly after ``arm_time`` (s),
    fired by ``f >= threshold`` (N).  Shared with the closed-loop kernel."""
    return t > arm_time and f >= threshold


@nb.njit(**JIT)
def threshold_detector_process(params, state, t, x, f, out):
    """Force-threshold contact detection (§5.1) over one block; returns the number of events."""
    th = params[TH_THRESHOLD]
    arm = params[TH_ARM_TIME]
    rel = params[TH_RELEASE]
    nrel = params[TH_RELEASE_SAMPLES]
    nev = 0
    for i in range(t.shape[0]):
        out[i, C_EVENT] = EVENT_NONE
        out[i, C_EVENT_TIME] = NAN
        out[i, C_EVENT_POSITION] = NAN
        out[i, C_MAGNITUDE] = NAN
        out[i, C_PHASE] = NAN
        if state[TS_TRIGGERED] == 0.0:
            if threshold_crossed(t[i], f[i], arm, th):
                state[TS_TRIGGERED] = 1.0
                state[TS_FLAG] = 1.0
                state[TS_LOW_RUN] = 0.0
                out[i, C_EVENT] = EVENT_CONTACT
                out[i, C_EVENT_TIME] = t[i]
                out[i, C_EVENT_POSITION] = x[i]
                nev += 1
        elif state[TS_FLAG] != 0.0 and rel == rel:  # release enabled (not NaN)
            if f[i] < rel:
                state[TS_LOW_RUN] += 1.0
                if state[TS_LOW_RUN] >= nrel:
                    state[TS_FLAG] = 0.0
                    out[i, C_EVENT] = EVENT_RELEASE
                    out[i, C_EVENT_TIME] = t[i]
                    out[i, C_EVENT_POSITION] = x[i]
                    nev += 1
                    if params[TH_REARM] != 0.0:
                        state[TS_TRIGGERED] = 0.0
            else:
                state[TS_LOW_RUN] = 0.0
        out[i, C_FLAG] = state[TS_FLAG]
    return nev
