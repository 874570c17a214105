"""Slot layouts of the closed-loop kernel and its Python driver.

Kernels take packed ``float64`` arrays; the names tuples below are the single source of truth
and the integer constants after each are generated from them by :mod:`palpate.core.slots`
(``python -m palpate.core.slots``).  Codes stored in parameter slots are those of
:mod:`palpate.core.codes`.
"""

#: Parameter slots of the closed-loop kernel (``params`` array).
PARAM_NAMES = (
    "sample_time",            # T [s]
    "log_every",              # COUNT
    "mass",                   # Mn, nominal mass [kg]
    "actual_mass",            # real mass of each motor [kg]
    "force_constant_ratio",   # Kt_real / Kt_nominal (exactly 1.0 when equal)
    "actual_force_constant",  # Kt_real [N/A]
    "master_disturbance",     # FMDIS [N]
    "slave_disturbance",      # FSDIS [N]
    "force_gain",             # Kf
    "position_gain",          # Kp [1/s^2]
    "velocity_gain",          # Kv [1/s]
    "acceleration_gain",      # Ka
    "dob_cutoff",             # Gobs [rad/s]
    "rfob_cutoff",            # Greac [rad/s]
    "pseudo_derivative",      # PD (0/1)
    "derivative_cutoff",      # Gpd [rad/s]
    "identification_time",    # 0.25 s standstill
    "identification_mode",    # codes.IDENTIFICATION_MODES
    "identification_from",    # start of the averaging window [s]
    "operator_profile",       # codes.OPERATOR_PROFILES
    "operator_force",         # F_CMD [N]
    "operator_frequency",     # f [Hz]
    "operator_start_time",    # start of the operator force [s]
    "operator_ramp_time",     # ramp duration [s]
    "approach_force_ratio",   # 0.001
    "dither_amplitude",       # 0.04 [N], listing's master dither
    "dither_frequency",       # fd [Hz]
    "environment_model",      # codes.ENVIRONMENT_MODELS
    "environment_position",   # X_ENV [m]
    "stiffness",              # Ke or K
    "damping",                # De or Lambda
    "exponent",               # n (HC)
    "forgetting_law",         # codes.FORGETTING_LAWS (UPDATE: constant or error-dependent)
    "alpha1",
    "alpha2",
    "alpha3",
    "stage1",                 # KL_EST, codes.STAGES
    "stage2",                 # N_EST, codes.STAGES
    "penetration_reference",  # codes.PENETRATION_REFERENCES
    "force_threshold",        # 0.1 [N]
    "arm_time",               # 0.3 [s]
    "coulomb_friction",       # [N]
    "viscous_friction",       # [N s/m]
    "ripple_amplitude",       # supply ripple on the motor current [A]
    "ripple_frequency",       # [Hz]
    "encoder_resolution",     # [m], 0 = ideal
    "noise_enabled",          # 1 when a noise block is supplied
    "nonideal_plant",         # 1 when friction or ripple is on
    "slave_dither_amplitude",  # dither on the slave current reference, as force [N]
    "slave_dither_frequency",  # [Hz]
    "slave_dither_start",      # [s]
    "external_contact",        # 1: contact/trigger decided outside the kernel (dither method)
    "countermeasure",          # codes.COUNTERMEASURES
    "countermeasure_force",    # force limit for 2 [N]
    "countermeasure_active",   # set by the driver when the deformation detector fires
    "hand_damping",            # damping of the operator's hand on the master [N s/m]
    "force_signal",            # codes.FORCE_SIGNALS: force the in-loop estimator sees
    "identification_hold",     # 1: hold both motors at 0 during the standstill identification
    "library_estimator",       # 1: a library estimator runs beside the loop (palpate.simulation.online);
                               # the in-loop double-stage is not run (its slots stay at start)
)

# --- generated: slots PARAM_NAMES P_ N_PARAMS ---
P_SAMPLE_TIME = 0
P_LOG_EVERY = 1
P_MASS = 2
P_ACTUAL_MASS = 3
P_FORCE_CONSTANT_RATIO = 4
P_ACTUAL_FORCE_CONSTANT = 5
P_MASTER_DISTURBANCE = 6
P_SLAVE_DISTURBANCE = 7
P_FORCE_GAIN = 8
P_POSITION_GAIN = 9
P_VELOCITY_GAIN = 10
P_ACCELERATION_GAIN = 11
P_DOB_CUTOFF = 12
P_RFOB_CUTOFF = 13
P_PSEUDO_DERIVATIVE = 14
P_DERIVATIVE_CUTOFF = 15
P_IDENTIFICATION_TIME = 16
P_IDENTIFICATION_MODE = 17
P_IDENTIFICATION_FROM = 18
P_OPERATOR_PROFILE = 19
P_OPERATOR_FORCE = 20
P_OPERATOR_FREQUENCY = 21
P_OPERATOR_START_TIME = 22
P_OPERATOR_RAMP_TIME = 23
P_APPROACH_FORCE_RATIO = 24
P_DITHER_AMPLITUDE = 25
P_DITHER_FREQUENCY = 26
P_ENVIRONMENT_MODEL = 27
P_ENVIRONMENT_POSITION = 28
P_STIFFNESS = 29
P_DAMPING = 30
P_EXPONENT = 31
P_FORGETTING_LAW = 32
P_ALPHA1 = 33
P_ALPHA2 = 34
P_ALPHA3 = 35
P_STAGE1 = 36
P_STAGE2 = 37
P_PENETRATION_REFERENCE = 38
P_FORCE_THRESHOLD = 39
P_ARM_TIME = 40
P_COULOMB_FRICTION = 41
P_VISCOUS_FRICTION = 42
P_RIPPLE_AMPLITUDE = 43
P_RIPPLE_FREQUENCY = 44
P_ENCODER_RESOLUTION = 45
P_NOISE_ENABLED = 46
P_NONIDEAL_PLANT = 47
P_SLAVE_DITHER_AMPLITUDE = 48
P_SLAVE_DITHER_FREQUENCY = 49
P_SLAVE_DITHER_START = 50
P_EXTERNAL_CONTACT = 51
P_COUNTERMEASURE = 52
P_COUNTERMEASURE_FORCE = 53
P_COUNTERMEASURE_ACTIVE = 54
P_HAND_DAMPING = 55
P_FORCE_SIGNAL = 56
P_IDENTIFICATION_HOLD = 57
P_LIBRARY_ESTIMATOR = 58
N_PARAMS = 59
# --- end generated ---

#: Loop-carried state of the closed-loop kernel (``state`` array).
STATE_NAMES = (
    "ddx_com_res", "ddx_dif_res", "dx_dif_res", "x_dif_res",
    "eFm_dob", "eFs_dob", "Fs", "Fd",
    "ddxm_res", "ddxs_res", "dxm_res", "dxs_res", "xm_res", "xs_res",
    "xm_int", "xs_int", "dxm_int", "dxs_int",
    # pseudo-derivative velocity and acceleration (the listing's D prefix; their constants
    # need a name of their own, ddxm_res would also make S_DDXM_RES)
    "Ddxm_res=PD_VM_RES", "Ddxs_res=PD_VS_RES", "Dddxm_res=PD_AM_RES", "Dddxs_res=PD_AS_RES",
    "Fm_int", "Fs_int", "Fm_intr", "Fs_intr", "Fs_intr2",
    "eFm_dis", "eFs_dis", "dis_sum_m", "dis_sum_s", "dis_count",
    "trigger", "time_c", "ex_env", "contact", "deltaX",
    "en", "beta", "ek", "elambda", "r11", "r12", "r22", "r",
    "eF", "eF_err", "Fm_res", "Fs_res", "counter", "Fm_held",
)

#: State variables that the kernel keeps as bool or int between loads and stores.
STATE_KINDS = {"trigger": "bool", "contact": "bool", "counter": "int"}

# --- generated: slots STATE_NAMES S_ N_STATE ---
S_DDX_COM_RES = 0
S_DDX_DIF_RES = 1
S_DX_DIF_RES = 2
S_X_DIF_RES = 3
S_EFM_DOB = 4
S_EFS_DOB = 5
S_FS = 6
S_FD = 7
S_DDXM_RES = 8
S_DDXS_RES = 9
S_DXM_RES = 10
S_DXS_RES = 11
S_XM_RES = 12
S_XS_RES = 13
S_XM_INT = 14
S_XS_INT = 15
S_DXM_INT = 16
S_DXS_INT = 17
S_PD_VM_RES = 18
S_PD_VS_RES = 19
S_PD_AM_RES = 20
S_PD_AS_RES = 21
S_FM_INT = 22
S_FS_INT = 23
S_FM_INTR = 24
S_FS_INTR = 25
S_FS_INTR2 = 26
S_EFM_DIS = 27
S_EFS_DIS = 28
S_DIS_SUM_M = 29
S_DIS_SUM_S = 30
S_DIS_COUNT = 31
S_TRIGGER = 32
S_TIME_C = 33
S_EX_ENV = 34
S_CONTACT = 35
S_DELTAX = 36
S_EN = 37
S_BETA = 38
S_EK = 39
S_ELAMBDA = 40
S_R11 = 41
S_R12 = 42
S_R22 = 43
S_R = 44
S_EF = 45
S_EF_ERR = 46
S_FM_RES = 47
S_FS_RES = 48
S_COUNTER = 49
S_FM_HELD = 50
N_STATE = 51
# --- end generated ---

#: Logged columns: the contract of docs/contracts.md (signals), then extra columns.
LOG_NAMES = (
    "time", "x_master", "x_slave", "v_master", "v_slave", "v_master_pd", "v_slave_pd",
    "f_operator", "f_contact", "f_master_dob", "f_slave_dob", "f_master_rfob",
    "f_slave_rfob", "penetration", "contact", "x_contact", "f_hat", "f_error", "k_hat",
    "lambda_hat", "n_hat", "beta",
    # beyond the contract
    "f_master_disturbance", "f_slave_disturbance", "f_slave_rfob_fast", "f_dither",
    "a_slave_pd",
)

# --- generated: slots LOG_NAMES L_ N_LOG ---
L_TIME = 0
L_X_MASTER = 1
L_X_SLAVE = 2
L_V_MASTER = 3
L_V_SLAVE = 4
L_V_MASTER_PD = 5
L_V_SLAVE_PD = 6
L_F_OPERATOR = 7
L_F_CONTACT = 8
L_F_MASTER_DOB = 9
L_F_SLAVE_DOB = 10
L_F_MASTER_RFOB = 11
L_F_SLAVE_RFOB = 12
L_PENETRATION = 13
L_CONTACT = 14
L_X_CONTACT = 15
L_F_HAT = 16
L_F_ERROR = 17
L_K_HAT = 18
L_LAMBDA_HAT = 19
L_N_HAT = 20
L_BETA = 21
L_F_MASTER_DISTURBANCE = 22
L_F_SLAVE_DISTURBANCE = 23
L_F_SLAVE_RFOB_FAST = 24
L_F_DITHER = 25
L_A_SLAVE_PD = 26
N_LOG = 27
# --- end generated ---

#: Full-rate samples the driver may request for estimators and detectors outside the kernel.
TRACE_NAMES = ("penetration", "v_slave_pd", "f_slave_rfob", "contact", "a_slave_pd",
               "x_slave_measured", "f_contact", "time", "k_hat")

# --- generated: slots TRACE_NAMES TR_ N_TRACE ---
TR_PENETRATION = 0
TR_V_SLAVE_PD = 1
TR_F_SLAVE_RFOB = 2
TR_CONTACT = 3
TR_A_SLAVE_PD = 4
TR_X_SLAVE_MEASURED = 5
TR_F_CONTACT = 6
TR_TIME = 7
TR_K_HAT = 8
N_TRACE = 9
# --- end generated ---
