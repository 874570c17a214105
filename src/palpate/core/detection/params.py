"""Parameter and state arrays of the detection kernels, built from keyword values (no
validation: the classes of :mod:`palpate.detection` validate).
"""
import numpy as np

from .layout import (DFS_PEAK_F, DFS_REF, DF_AFTER, DF_AVERAGE, DF_CHECK, DF_DROP_FRACTION,
    DF_HOLD, DF_MIN_STIFFNESS, DF_NPARAMS, DF_NSTATE, DF_RELEARN, DF_RUPTURE_DEPTH,
    DF_RUPTURE_FRACTION, DF_RUPTURE_HOLD, DF_RUPTURE_MIN_FORCE, DF_SETTLE, DF_TOLERANCE,
    DP_AMPLIFICATION, DP_CONTACT_FRACTION, DP_CONTACT_WINDOWS, DP_DECIMATION, DP_LEARN_WINDOWS,
    DP_NPARAMS, DP_NSTATE, DP_OMEGA, DP_PHASE_THRESHOLD, DP_REFINE, DP_REFINE_EXPONENT,
    DP_REFINE_STEP, DP_RELEASE_FRACTION, DP_RELEASE_WINDOWS, DP_SEARCH_BACK, DP_SKIP_WINDOWS,
    DP_START_TIME, DP_WINDOW, DT_EVENT_COARSE_TIME, DT_EVENT_POSITION, DT_EVENT_TIME, DT_MAG,
    DT_MAG_FREE, DT_PHASE, DT_PHASE_FREE, RING_NCOLS, TH_ARM_TIME, TH_NPARAMS, TH_NSTATE,
    TH_REARM, TH_RELEASE, TH_RELEASE_SAMPLES, TH_THRESHOLD)

NAN = np.nan


def threshold_params(threshold=0.1, arm_time=0.3, release=np.nan, release_samples=1, rearm=False):
    p = np.zeros(TH_NPARAMS)
    p[TH_THRESHOLD] = threshold
    p[TH_ARM_TIME] = arm_time
    p[TH_RELEASE] = release
    p[TH_RELEASE_SAMPLES] = release_samples
    p[TH_REARM] = 1.0 if rearm else 0.0
    return p


def threshold_init():
    return np.zeros(TH_NSTATE)


def dither_params(loop_rate=1e4, analysis_rate=200.0, dither_frequency=10.0, window=20,
                  start_time=0.5, skip_windows=1, learn_windows=3, contact_fraction=0.3,
                  contact_windows=2, release_fraction=0.6, release_windows=2,
                  phase_threshold=0.0, refine=True, search_back=1, refine_exponent=0.0, refine_step=True,
                  amplification=0.0):
    p = np.zeros(DP_NPARAMS)
    D = int(round(loop_rate / analysis_rate))
    p[DP_DECIMATION] = D
    p[DP_WINDOW] = window
    p[DP_OMEGA] = 2.0 * np.pi * dither_frequency * D / loop_rate
    p[DP_START_TIME] = start_time
    p[DP_SKIP_WINDOWS] = skip_windows
    p[DP_LEARN_WINDOWS] = learn_windows
    p[DP_CONTACT_FRACTION] = contact_fraction
    p[DP_CONTACT_WINDOWS] = contact_windows
    p[DP_RELEASE_FRACTION] = release_fraction
    p[DP_RELEASE_WINDOWS] = release_windows
    p[DP_PHASE_THRESHOLD] = phase_threshold
    p[DP_REFINE] = 1.0 if refine else 0.0
    p[DP_SEARCH_BACK] = search_back
    p[DP_REFINE_EXPONENT] = refine_exponent
    p[DP_REFINE_STEP] = 1.0 if refine_step else 0.0
    p[DP_AMPLIFICATION] = amplification
    return p


def dither_ring_length(params):
    """Loop samples the ring must hold for the back-dating search."""
    return int((params[DP_CONTACT_WINDOWS] + params[DP_SEARCH_BACK] + 2)
               * params[DP_WINDOW] * params[DP_DECIMATION])


def dither_init(params):
    """``(state, ring)`` for :func:`dither_detector_process`."""
    state = np.zeros(DP_NSTATE)
    state[DT_MAG] = NAN
    state[DT_PHASE] = NAN
    state[DT_EVENT_TIME] = NAN
    state[DT_EVENT_POSITION] = NAN
    state[DT_EVENT_COARSE_TIME] = NAN
    state[DT_MAG_FREE] = NAN
    state[DT_PHASE_FREE] = NAN
    ring = np.zeros((dither_ring_length(params), RING_NCOLS))
    return state, ring


def deformation_params(sample_rate=1e4, settle_time=0.2, tolerance=0.05, check_time=0.01,
                       drop_fraction=0.5, hold_time=0.02, after_time=0.05, average_time=0.01,
                       relearn=True, min_stiffness=0.0, rupture_fraction=0.5,
                       rupture_min_force=0.5, rupture_depth=1e-4, rupture_hold_time=0.005):
    p = np.zeros(DF_NPARAMS)
    s = lambda v: max(1, int(round(v * sample_rate)))  # noqa: E731
    p[DF_SETTLE] = s(settle_time)
    p[DF_TOLERANCE] = tolerance
    p[DF_CHECK] = s(check_time)
    p[DF_DROP_FRACTION] = drop_fraction
    p[DF_HOLD] = s(hold_time)
    p[DF_AFTER] = s(after_time)
    p[DF_AVERAGE] = min(s(average_time), p[DF_AFTER])
    p[DF_RELEARN] = 1.0 if relearn else 0.0
    p[DF_MIN_STIFFNESS] = min_stiffness
    p[DF_RUPTURE_FRACTION] = rupture_fraction
    p[DF_RUPTURE_MIN_FORCE] = rupture_min_force
    p[DF_RUPTURE_DEPTH] = rupture_depth
    p[DF_RUPTURE_HOLD] = s(rupture_hold_time)
    return p


def deformation_init(params):
    """``(state, ring)`` for :func:`deformation_detector_process`."""
    state = np.zeros(DF_NSTATE)
    state[DFS_REF] = NAN
    state[DFS_PEAK_F] = 0.0
    ring = np.zeros(int(params[DF_SETTLE]))
    return state, ring
