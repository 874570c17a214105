"""Plastic-deformation (stiffness drop) and rupture (force collapse) detection (chapter 6).

After a reported plastic-deformation event the reference is re-learned.  Rupture detection
is armed once a reference has been learned in the current contact (so the impact shock force
of a KV contact, which decays while the penetration grows, is not a rupture); the force peak
is tracked from then on.
"""
import numpy as np
import numba as nb

from ..jit import JIT
from ..samples import usable
from .layout import (DFS_ARMED, DFS_AVG_N, DFS_AVG_SUM, DFS_EV_BEFORE, DFS_EV_POS, DFS_EV_TIME,
    DFS_FLAG, DFS_LEARNED, DFS_PEAK_F, DFS_PEAK_X, DFS_PENDING, DFS_PEND_COUNT, DFS_PREV_VALID,
    DFS_RCOUNT, DFS_REF, DFS_REJECTED, DFS_RPOS, DFS_RUN, DFS_RUN_POS, DFS_RUN_TIME, DFS_RUPTURED,
    DFS_RUP_POS, DFS_RUP_RUN, DFS_RUP_TIME, DFS_SINCE_CHECK, DF_AFTER, DF_AVERAGE, DF_CHECK,
    DF_DROP_FRACTION, DF_HOLD, DF_MIN_STIFFNESS, DF_NPARAMS, DF_NSTATE, DF_RELEARN,
    DF_RUPTURE_DEPTH, DF_RUPTURE_FRACTION, DF_RUPTURE_HOLD, DF_RUPTURE_MIN_FORCE, DF_SETTLE,
    DF_TOLERANCE, DO_EVENT, DO_EV_AFTER, DO_EV_BEFORE, DO_EV_FORCE, DO_EV_POSITION,
    DO_EV_REDUCTION, DO_EV_TIME, DO_FLAG, DO_NCOLS, DO_REFERENCE, EVENT_DROP, EVENT_PLASTIC,
    EVENT_RUPTURE)

NAN = np.nan


@nb.njit(**JIT)
def _clear_do(out, i):
    for c in range(DO_NCOLS):
        out[i, c] = NAN
    out[i, DO_EVENT] = 0.0


@nb.njit(**JIT)
def deformation_detector_process(params, state, ring, t, x, f, k, valid, out):
    """Plastic-deformation (stiffness drop) and rupture (force collapse) detection (ch. 6).

    Parameters
    ----------
    params : float64[DF_NPARAMS]
    state : float64[DF_NSTATE], ring : float64[DF_SETTLE]   from :func:`deformation_init`
    t, x, f, k : float64[n]   time (s), slave position (m), contact force (N), stiffness
        estimate (N/m; NaN is treated as invalid)
    valid : float64[n]        1 while in contact / the estimate is running, else 0
    out : float64[n, DO_NCOLS]

    Returns
    -------
    int : number of events (codes 1, 2 and 3) in the block
    """
    S = int(params[DF_SETTLE])
    tol = params[DF_TOLERANCE]
    check = params[DF_CHECK]
    keep = 1.0 - params[DF_DROP_FRACTION]
    hold = params[DF_HOLD]
    after = params[DF_AFTER]
    avg = params[DF_AVERAGE]
    nev = 0
    for i in range(t.shape[0]):
        _clear_do(out, i)
        ki = k[i]
        if not (usable(t[i]) and usable(x[i]) and usable(f[i])) or (
                valid[i] != 0.0 and not usable(ki)):
            # one bad sample costs one sample: skipped, the state kept as it was
            state[DFS_REJECTED] += 1.0
            out[i, DO_REFERENCE] = state[DFS_REF] if state[DFS_LEARNED] != 0.0 else NAN
            out[i, DO_FLAG] = state[DFS_FLAG]
            continue
        ok = valid[i] != 0.0
        if not ok:
            if state[DFS_PREV_VALID] != 0.0:
                state[DFS_RCOUNT] = 0.0
                state[DFS_RUN] = 0.0
                state[DFS_RUP_RUN] = 0.0
                state[DFS_PEAK_F] = 0.0
                state[DFS_RUPTURED] = 0.0
                state[DFS_ARMED] = 0.0
                if params[DF_RELEARN] != 0.0 and state[DFS_PENDING] == 0.0:
                    state[DFS_LEARNED] = 0.0
                    state[DFS_REF] = NAN
            state[DFS_PREV_VALID] = 0.0
        else:
            state[DFS_PREV_VALID] = 1.0
            # ---- ring of estimates and stability / reference learning
            pos = int(state[DFS_RPOS])
            ring[pos] = ki
            pos += 1
            if pos == S:
                pos = 0
            state[DFS_RPOS] = pos
            if state[DFS_RCOUNT] < S:
                state[DFS_RCOUNT] += 1.0
            state[DFS_SINCE_CHECK] += 1.0
            if state[DFS_RCOUNT] >= S and state[DFS_SINCE_CHECK] >= check and state[DFS_RUN] == 0.0 \
                    and state[DFS_PENDING] == 0.0:
                state[DFS_SINCE_CHECK] = 0.0
                sm = 0.0
                sq = 0.0
                h1 = 0.0
                half = S // 2
                for q in range(S):
                    v = ring[(pos + q) % S]          # chronological order
                    sm += v
                    sq += v * v
                    if q < half:
                        h1 += v
                mean = sm / S
                var = sq / S - mean * mean
                sd = np.sqrt(var) if var > 0.0 else 0.0
                m1 = h1 / half if half > 0 else mean
                m2 = (sm - h1) / (S - half)
                lim = tol * abs(mean)
                if sd <= lim and abs(m2 - m1) <= lim and mean > params[DF_MIN_STIFFNESS]:
                    if state[DFS_LEARNED] == 0.0:
                        state[DFS_REF] = mean
                        state[DFS_LEARNED] = 1.0
                        state[DFS_ARMED] = 1.0
                    elif abs(mean - state[DFS_REF]) <= tol * state[DFS_REF]:
                        state[DFS_REF] = 0.5 * (state[DFS_REF] + mean)
            # ---- drop detection
            if state[DFS_PENDING] != 0.0:
                state[DFS_PEND_COUNT] += 1.0
                if state[DFS_PEND_COUNT] > after - avg:
                    state[DFS_AVG_SUM] += ki
                    state[DFS_AVG_N] += 1.0
                if state[DFS_PEND_COUNT] >= after:
                    before = state[DFS_EV_BEFORE]
                    kaft = state[DFS_AVG_SUM] / state[DFS_AVG_N]
                    out[i, DO_EVENT] = EVENT_PLASTIC
                    out[i, DO_EV_TIME] = state[DFS_EV_TIME]
                    out[i, DO_EV_POSITION] = state[DFS_EV_POS]
                    out[i, DO_EV_BEFORE] = before
                    out[i, DO_EV_AFTER] = kaft
                    out[i, DO_EV_REDUCTION] = 1.0 - kaft / before
                    nev += 1
                    state[DFS_PENDING] = 0.0
                    state[DFS_LEARNED] = 0.0
                    state[DFS_REF] = NAN
                    state[DFS_RCOUNT] = 0.0
                    state[DFS_RUN] = 0.0
            elif state[DFS_LEARNED] != 0.0:
                if ki < keep * state[DFS_REF]:
                    if state[DFS_RUN] == 0.0:
                        state[DFS_RUN_TIME] = t[i]
                        state[DFS_RUN_POS] = x[i]
                    state[DFS_RUN] += 1.0
                    if state[DFS_RUN] >= hold:
                        state[DFS_PENDING] = 1.0
                        state[DFS_PEND_COUNT] = 0.0
                        state[DFS_AVG_SUM] = 0.0
                        state[DFS_AVG_N] = 0.0
                        state[DFS_FLAG] = 1.0
                        state[DFS_EV_TIME] = state[DFS_RUN_TIME]
                        state[DFS_EV_POS] = state[DFS_RUN_POS]
                        state[DFS_EV_BEFORE] = state[DFS_REF]
                        out[i, DO_EVENT] = EVENT_DROP
                        out[i, DO_EV_TIME] = state[DFS_RUN_TIME]
                        out[i, DO_EV_POSITION] = state[DFS_RUN_POS]
                        out[i, DO_EV_BEFORE] = state[DFS_REF]
                        out[i, DO_EV_AFTER] = ki
                        out[i, DO_EV_REDUCTION] = 1.0 - ki / state[DFS_REF]
                        nev += 1
                else:
                    state[DFS_RUN] = 0.0
            # ---- rupture: force collapses while the position keeps growing
            fi = f[i]
            if state[DFS_RUPTURED] == 0.0 and state[DFS_ARMED] != 0.0:
                if fi > state[DFS_PEAK_F]:
                    state[DFS_PEAK_F] = fi
                    state[DFS_PEAK_X] = x[i]
                    state[DFS_RUP_RUN] = 0.0
                elif state[DFS_PEAK_F] >= params[DF_RUPTURE_MIN_FORCE] and \
                        fi < (1.0 - params[DF_RUPTURE_FRACTION]) * state[DFS_PEAK_F]:
                    # collapse onset: first sample below the fraction of the peak
                    if state[DFS_RUP_RUN] == 0.0:
                        state[DFS_RUP_TIME] = t[i]
                        state[DFS_RUP_POS] = x[i]
                    state[DFS_RUP_RUN] += 1.0
                    if state[DFS_RUP_RUN] >= params[DF_RUPTURE_HOLD] and \
                            x[i] > state[DFS_PEAK_X] + params[DF_RUPTURE_DEPTH]:
                        if out[i, DO_EVENT] == 0.0:
                            state[DFS_RUPTURED] = 1.0
                            out[i, DO_EVENT] = EVENT_RUPTURE
                            out[i, DO_EV_TIME] = state[DFS_RUP_TIME]
                            out[i, DO_EV_POSITION] = state[DFS_RUP_POS]
                            out[i, DO_EV_FORCE] = state[DFS_PEAK_F]
                            nev += 1
                else:
                    state[DFS_RUP_RUN] = 0.0
        out[i, DO_REFERENCE] = state[DFS_REF] if state[DFS_LEARNED] != 0.0 else NAN
        out[i, DO_FLAG] = state[DFS_FLAG]
    return nev
