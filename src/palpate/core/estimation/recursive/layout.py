"""Array layouts of the estimator kernels (:mod:`palpate.core.estimation.recursive`).

An estimator is fully described by

* ``state`` -- float64[STATE_SIZE] (``S_*`` slots), mutated in place;
* ``prm``   -- float64[PARAM_SIZE] (``M_*`` slots), read only;
* ``buf``   -- float64 ``(window, 4)`` ring buffer of the sliding-window method (``(1, 4)``
  otherwise);
* ``row``   -- float64[TRACE_COLS] (``T_*`` columns), the per-sample trace record.

The constants are generated from the names tuples by :mod:`palpate.core.slots`.
"""

#: Loop-carried estimator state.
STATE_NAMES = (
    "th:3",      # theta (internal parameter vector)
    "p:9",       # P[3x3] row-major (double stage: stage-1 block + P[2,2] = stage-2 r)
    "beta",      # forgetting factor to be used by the next update
    "t",         # time since the first update (s)
    "started",   # 1 after the first update
    "fhat",      # last predicted force (N)
    "err",       # last force error f - f_hat (N)
    "s2",        # running a-priori residual variance (regression units)
    "nupd",      # number of updates
    "gap",       # consecutive samples without an update
    "fy:4",      # observer-matched filter outputs, 4 channels
    "fu:4",      # previous filter inputs, 4 channels
    "fcold",     # 1 = log-regressor filter must be re-initialised at the next valid sample
    "fscale",    # slow force scale of the weighted Gauss-Newton method (N)
    "nrej",      # number of rejected (non-finite) candidate updates
    "swpos",     # sliding window: next write position
    "swcnt",     # sliding window: rows held
    "swsince",   # sliding window: rows added since the last exact recomputation
    "swg:9",     # sliding window: Gram matrix [3x3]
    "swb:3",     # sliding window: sum of psi*y
    "s2n",       # double stage: running stage-2 residual variance (log units)
    "mon",       # 1 while a trace is recorded (monitors and trace row are only computed then)
    "back:7",    # backup for the non-finite guard (theta, beta, f_hat, error, s2)
    "hcm:8",     # observer-matched HC moments A0, A1, B0, B1 and their previous inputs
    "hcm_n",     # exponent the HC moments were built with
    "scr:24",    # scratch of the sliding-window solve (scale 3, factor 9, inverse 9, work 3)
    "nskip",     # number of input samples skipped (non-finite or absurd x, v or f)
)
# --- generated: slots STATE_NAMES S_ STATE_SIZE ---
S_TH = 0
S_P = 3
S_BETA = 12
S_T = 13
S_STARTED = 14
S_FHAT = 15
S_ERR = 16
S_S2 = 17
S_NUPD = 18
S_GAP = 19
S_FY = 20
S_FU = 24
S_FCOLD = 28
S_FSCALE = 29
S_NREJ = 30
S_SWPOS = 31
S_SWCNT = 32
S_SWSINCE = 33
S_SWG = 34
S_SWB = 43
S_S2N = 46
S_MON = 47
S_BACK = 48
S_HCM = 55
S_HCM_N = 63
S_SCR = 64
S_NSKIP = 88
STATE_SIZE = 89
# --- end generated ---

#: Read-only parameters.
PARAM_NAMES = (
    "method",    # codes.ESTIMATOR_KERNELS
    "model",     # codes.REGRESSIONS (generic linear methods)
    "ff",        # codes.FORGETTING_LAWS
    "beta0",     # constant forgetting factor, and the first beta of the error law
    "a1", "a2", "a3",   # alpha1..3 of (4.23)
    "expa", "expmu",    # alpha and mu of (4.22)
    "t",         # sample time (s)
    "minpen", "minf",   # update gate: penetration (m) and force (N)
    "obs", "obsa",      # codes.OBSERVER_DISCRETIZATIONS and its low-pass coefficient
    "aw", "maxtr",      # codes.ANTI_WINDUP and the trace bound
    "stage1", "stage2",  # codes.STAGES of the double stage
    "nmin", "nmax",     # exponent clamp
    "mu", "eps",        # NLMS step size and regularisation
    "rnoise",    # Kalman measurement noise variance
    "q:3",       # Kalman process noise per parameter
    "win",       # sliding window length (samples)
    "reset", "resetgap",  # covariance reset at contact onset, and the gap that makes an onset
    "weight",    # Gauss-Newton force weighting (0/1)
    "th0:3",     # initial theta
    "p0:3",      # initial covariance diagonal
    "p",         # number of parameters
    "nfix",      # exponent of the fixed-exponent HC regression
    "stepk", "stepn",   # Gauss-Newton trust region: max |d ln k|, |d n| per sample
    "cmax",      # log parameterisations: |lambda / k| <= CMAX (s)
)
# --- generated: slots PARAM_NAMES M_ PARAM_SIZE ---
M_METHOD = 0
M_MODEL = 1
M_FF = 2
M_BETA0 = 3
M_A1 = 4
M_A2 = 5
M_A3 = 6
M_EXPA = 7
M_EXPMU = 8
M_T = 9
M_MINPEN = 10
M_MINF = 11
M_OBS = 12
M_OBSA = 13
M_AW = 14
M_MAXTR = 15
M_STAGE1 = 16
M_STAGE2 = 17
M_NMIN = 18
M_NMAX = 19
M_MU = 20
M_EPS = 21
M_RNOISE = 22
M_Q = 23
M_WIN = 26
M_RESET = 27
M_RESETGAP = 28
M_WEIGHT = 29
M_TH0 = 30
M_P0 = 33
M_P = 36
M_NFIX = 37
M_STEPK = 38
M_STEPN = 39
M_CMAX = 40
PARAM_SIZE = 41
# --- end generated ---

#: Columns of the per-sample trace record.
TRACE_NAMES = ("k", "lam", "n", "fhat", "err", "beta", "upd", "c428", "c429", "c433", "c434")
# --- generated: slots TRACE_NAMES T_ TRACE_COLS ---
T_K = 0
T_LAM = 1
T_N = 2
T_FHAT = 3
T_ERR = 4
T_BETA = 5
T_UPD = 6
T_C428 = 7
T_C429 = 8
T_C433 = 9
T_C434 = 10
TRACE_COLS = 11
# --- end generated ---
