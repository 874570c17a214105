"""Parameter and state arrays of the detection kernels, built from keyword values (no
validation: the classes of :mod:`palpate.detection` validate).
"""
import numpy as np

from ..slots import pack
from .layout import (DEFORMATION_PARAM_NAMES, DITHER_PARAM_NAMES, THRESHOLD_PARAM_NAMES,
    DFS_PEAK_F, DFS_REF, DF_NSTATE, DF_SETTLE, DP_CONTACT_WINDOWS, DP_DECIMATION, DP_NSTATE,
    DP_SEARCH_BACK, DP_WINDOW, DT_EVENT_COARSE_TIME, DT_EVENT_POSITION, DT_EVENT_TIME, DT_MAG,
    DT_MAG_FREE, DT_PHASE, DT_PHASE_FREE, RING_NCOLS, TH_NSTATE)

NAN = np.nan


def threshold_params(threshold=0.1, arm_time=0.3, release=np.nan, release_samples=1, rearm=False):
    """Parameters of the threshold detector (layout ``THRESHOLD_PARAM_NAMES``)."""
    return pack(THRESHOLD_PARAM_NAMES, threshold=threshold, arm_time=arm_time, release=release,
                release_samples=release_samples, rearm=rearm)


def threshold_init():
    return np.zeros(TH_NSTATE)


def dither_params(loop_rate=1e4, analysis_rate=200.0, dither_frequency=10.0, window=20,
                  start_time=0.5, skip_windows=1, learn_windows=3, contact_fraction=0.3,
                  contact_windows=2, release_fraction=0.6, release_windows=2,
                  phase_threshold=0.0, search_back=1, refine_exponent=0.0, refine_step=True,
                  amplification=0.0):
    """Parameters of the dither detector (layout ``DITHER_PARAM_NAMES``); whether its onsets
    are refined is the caller's choice (:func:`.dither.refine_onset`)."""
    D = int(round(loop_rate / analysis_rate))
    return pack(DITHER_PARAM_NAMES, decimation=D, window=window,
                omega=2.0 * np.pi * dither_frequency * D / loop_rate, start_time=start_time,
                skip_windows=skip_windows, learn_windows=learn_windows,
                contact_fraction=contact_fraction, contact_windows=contact_windows,
                release_fraction=release_fraction, release_windows=release_windows,
                phase_threshold=phase_threshold, search_back=search_back,
                refine_exponent=refine_exponent, refine_step=refine_step,
                amplification=amplification)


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
    """Parameters of the deformation detector (layout ``DEFORMATION_PARAM_NAMES``); times in
    s become sample counts (at least 1) at ``sample_rate`` (Hz)."""
    def samples(t):
        return max(1, int(round(t * sample_rate)))
    after = samples(after_time)
    return pack(DEFORMATION_PARAM_NAMES, settle=samples(settle_time), tolerance=tolerance,
                check=samples(check_time), drop_fraction=drop_fraction,
                hold=samples(hold_time), after=after, average=min(samples(average_time), after),
                relearn=relearn, min_stiffness=min_stiffness, rupture_fraction=rupture_fraction,
                rupture_min_force=rupture_min_force, rupture_depth=rupture_depth,
                rupture_hold=samples(rupture_hold_time))


def deformation_init(params):
    """``(state, ring)`` for :func:`deformation_detector_process`."""
    state = np.zeros(DF_NSTATE)
    state[DFS_REF] = NAN
    state[DFS_PEAK_F] = 0.0
    ring = np.zeros(int(params[DF_SETTLE]))
    return state, ring
