"""Array layouts of the detection kernels (:mod:`palpate.core.detection`).

Constants are generated from the names tuples by :mod:`palpate.core.slots`.
"""

# ----------------------------------------------------------------------------- shared output
#: Columns of ``out`` of the contact detectors, float64[n, C_NCOLS].
CONTACT_OUT_NAMES = (
    "flag",            # contact flag after this sample (0/1)
    "event",           # EVENT_NONE, EVENT_CONTACT (declared at this sample) or EVENT_RELEASE
    "event_time",      # event time (s; back-dated / refined onset for contact), NaN otherwise
    "event_position",  # slave position at that time (m), NaN when no event
    "magnitude",       # raw Goertzel |X| of the last completed window (dither; NaN before)
    "phase",           # phase of that window, rad, referenced to the analysis start (dither)
)
# --- generated: slots CONTACT_OUT_NAMES C_ C_NCOLS ---
C_FLAG = 0
C_EVENT = 1
C_EVENT_TIME = 2
C_EVENT_POSITION = 3
C_MAGNITUDE = 4
C_PHASE = 5
C_NCOLS = 6
# --- end generated ---

#: Event codes of the contact detectors (column C_EVENT).
EVENT_NONE = 0
EVENT_CONTACT = 1
EVENT_RELEASE = 2

# ----------------------------------------------------------------------------- threshold
#: Parameters of :func:`~palpate.core.detection.threshold.threshold_detector_process`.
THRESHOLD_PARAM_NAMES = (
    "threshold",        # N; trigger needs f >= threshold
    "arm_time",         # s; and t > arm_time (strict), as Appendix A
    "release",          # N; release when f < release for release_samples samples (NaN: latched)
    "release_samples",
    "rearm",            # 1: trigger again after a release
)
# --- generated: slots THRESHOLD_PARAM_NAMES TH_ TH_NPARAMS ---
TH_THRESHOLD = 0
TH_ARM_TIME = 1
TH_RELEASE = 2
TH_RELEASE_SAMPLES = 3
TH_REARM = 4
TH_NPARAMS = 5
# --- end generated ---

THRESHOLD_STATE_NAMES = ("triggered", "flag", "low_run")
# --- generated: slots THRESHOLD_STATE_NAMES TS_ TH_NSTATE ---
TS_TRIGGERED = 0
TS_FLAG = 1
TS_LOW_RUN = 2
TH_NSTATE = 3
# --- end generated ---

# ----------------------------------------------------------------------------- dither
#: Parameters of :func:`~palpate.core.detection.dither.dither_detector_process`.
DITHER_PARAM_NAMES = (
    "decimation",        # D, boxcar decimation factor
    "window",            # N, analysis samples per Goertzel window
    "omega",             # rad per analysis sample
    "start_time",        # s, dither start: the window grid starts at the first t >= it
    "skip_windows",      # ignored after the start
    "learn_windows",     # their mean magnitude / circular mean phase = the free level
    "contact_fraction",  # contact after contact_windows windows below fraction x free
    "contact_windows",
    "release_fraction",  # release after release_windows windows above it (hysteresis)
    "release_windows",
    "phase_threshold",   # rad, > 0: a phase shift this large (and |X| < release) also counts
    "search_back",       # windows before the first attenuated one searched for the onset
    "refine_exponent",   # n of the post-contact force model (<= 0: searched)
    "refine_step",       # 1: allow a step at the onset in that model
    "amplification",     # > 1: a window above this multiple of the free level also counts
)
# --- generated: slots DITHER_PARAM_NAMES DP_ DP_NPARAMS ---
DP_DECIMATION = 0
DP_WINDOW = 1
DP_OMEGA = 2
DP_START_TIME = 3
DP_SKIP_WINDOWS = 4
DP_LEARN_WINDOWS = 5
DP_CONTACT_FRACTION = 6
DP_CONTACT_WINDOWS = 7
DP_RELEASE_FRACTION = 8
DP_RELEASE_WINDOWS = 9
DP_PHASE_THRESHOLD = 10
DP_SEARCH_BACK = 11
DP_REFINE_EXPONENT = 12
DP_REFINE_STEP = 13
DP_AMPLIFICATION = 14
DP_NPARAMS = 15
# --- end generated ---

#: State of the dither detector.
DITHER_STATE_NAMES = (
    "started",
    "sample",            # loop samples processed since the analysis start
    "dec_acc", "dec_cnt",  # boxcar decimation
    "s1", "s2",          # Goertzel recursion w(n-1), w(n-2)
    "gcnt",              # analysis samples in the current window
    "win",               # completed windows
    "mag", "phase",      # last window
    "free_sum", "free_re", "free_im", "free_n",  # learning the free level
    "mag_free", "phase_free", "learned",
    "contact", "low_run", "high_run",
    "run_first",         # index of the first attenuated window of the current run
    "event_time", "event_position", "event_coarse_time",  # last contact
    "refine_lo", "refine_hi", "declared_sample",  # its change-point search (sample indices)
    "cmag_sum", "cmag_n",  # mean in-contact magnitude
    "a_last",            # last usable acceleration (stands in for a bad sample)
    "rejected",          # samples with a non-finite or absurd input
)
# --- generated: slots DITHER_STATE_NAMES DT_ DP_NSTATE ---
DT_STARTED = 0
DT_SAMPLE = 1
DT_DEC_ACC = 2
DT_DEC_CNT = 3
DT_S1 = 4
DT_S2 = 5
DT_GCNT = 6
DT_WIN = 7
DT_MAG = 8
DT_PHASE = 9
DT_FREE_SUM = 10
DT_FREE_RE = 11
DT_FREE_IM = 12
DT_FREE_N = 13
DT_MAG_FREE = 14
DT_PHASE_FREE = 15
DT_LEARNED = 16
DT_CONTACT = 17
DT_LOW_RUN = 18
DT_HIGH_RUN = 19
DT_RUN_FIRST = 20
DT_EVENT_TIME = 21
DT_EVENT_POSITION = 22
DT_EVENT_COARSE_TIME = 23
DT_REFINE_LO = 24
DT_REFINE_HI = 25
DT_DECLARED_SAMPLE = 26
DT_CMAG_SUM = 27
DT_CMAG_N = 28
DT_A_LAST = 29
DT_REJECTED = 30
DP_NSTATE = 31
# --- end generated ---

#: Columns of the dither detector's ring of the last loop samples.
RING_NAMES = ("time", "position", "force")
# --- generated: slots RING_NAMES RING_ RING_NCOLS ---
RING_TIME = 0
RING_POSITION = 1
RING_FORCE = 2
RING_NCOLS = 3
# --- end generated ---

# ----------------------------------------------------------------------------- deformation
#: Parameters of :func:`~palpate.core.detection.deformation.deformation_detector_process`.
DEFORMATION_PARAM_NAMES = (
    "settle",            # samples of the settle window
    "tolerance",         # stable: std and half-window drift both <= tol |mean|
    "check",             # evaluate stability every that many samples
    "drop_fraction",     # drop when k_hat < (1 - fraction) k_ref
    "hold",              # samples the drop must persist
    "after",             # samples after the hold before the event is reported
    "average",           # stiffness_after = mean k_hat over the last that many samples
    "relearn",           # 1: forget k_ref when valid drops to 0
    "min_stiffness",     # the reference must exceed it
    "rupture_fraction",  # force below (1 - fraction) x its peak
    "rupture_min_force",  # peak needed, N
    "rupture_depth",     # position must exceed the position at the peak by this, m
    "rupture_hold",      # samples the force must stay collapsed
)
# --- generated: slots DEFORMATION_PARAM_NAMES DF_ DF_NPARAMS ---
DF_SETTLE = 0
DF_TOLERANCE = 1
DF_CHECK = 2
DF_DROP_FRACTION = 3
DF_HOLD = 4
DF_AFTER = 5
DF_AVERAGE = 6
DF_RELEARN = 7
DF_MIN_STIFFNESS = 8
DF_RUPTURE_FRACTION = 9
DF_RUPTURE_MIN_FORCE = 10
DF_RUPTURE_DEPTH = 11
DF_RUPTURE_HOLD = 12
DF_NPARAMS = 13
# --- end generated ---

DEFORMATION_STATE_NAMES = (
    "rpos", "rcount", "since_check",  # ring of recent estimates
    "ref", "learned",                 # elastic reference k_ref
    "run", "run_time", "run_pos",     # current run below the drop level
    "pending", "pend_count", "avg_sum", "avg_n",  # confirmed drop waiting to be reported
    "flag",
    "peak_f", "peak_x", "rup_run", "rup_time", "rup_pos", "ruptured",  # rupture
    "prev_valid",
    "ev_time", "ev_pos", "ev_before",  # drop being reported
    "armed",                          # rupture detection armed (reference learned)
    "rejected",                       # samples with a non-finite or absurd input, skipped
)
# --- generated: slots DEFORMATION_STATE_NAMES DFS_ DF_NSTATE ---
DFS_RPOS = 0
DFS_RCOUNT = 1
DFS_SINCE_CHECK = 2
DFS_REF = 3
DFS_LEARNED = 4
DFS_RUN = 5
DFS_RUN_TIME = 6
DFS_RUN_POS = 7
DFS_PENDING = 8
DFS_PEND_COUNT = 9
DFS_AVG_SUM = 10
DFS_AVG_N = 11
DFS_FLAG = 12
DFS_PEAK_F = 13
DFS_PEAK_X = 14
DFS_RUP_RUN = 15
DFS_RUP_TIME = 16
DFS_RUP_POS = 17
DFS_RUPTURED = 18
DFS_PREV_VALID = 19
DFS_EV_TIME = 20
DFS_EV_POS = 21
DFS_EV_BEFORE = 22
DFS_ARMED = 23
DFS_REJECTED = 24
DF_NSTATE = 25
# --- end generated ---

#: Columns of ``out`` of the deformation detector, float64[n, DO_NCOLS].
DEFORMATION_OUT_NAMES = (
    "reference",     # k_ref, NaN until learned
    "flag",          # 1 after a drop was confirmed, latched until reset
    "event",         # 0 none, EVENT_PLASTIC, EVENT_RUPTURE or EVENT_DROP
    "ev_time",       # onset of the drop or of the collapse, s
    "ev_position",   # m
    "ev_before", "ev_after",  # N/m
    "ev_reduction",  # 1 - after / before
    "ev_force",      # rupture: peak force before the collapse, N
)
# --- generated: slots DEFORMATION_OUT_NAMES DO_ DO_NCOLS ---
DO_REFERENCE = 0
DO_FLAG = 1
DO_EVENT = 2
DO_EV_TIME = 3
DO_EV_POSITION = 4
DO_EV_BEFORE = 5
DO_EV_AFTER = 6
DO_EV_REDUCTION = 7
DO_EV_FORCE = 8
DO_NCOLS = 9
# --- end generated ---

#: Event codes of the deformation detector (column DO_EVENT).
EVENT_PLASTIC = 1
EVENT_RUPTURE = 2
EVENT_DROP = 3
