"""Index layouts shared by the closed-loop kernel and its Python driver.

Kernels take packed ``float64`` arrays; these module-level integer constants name the slots
(numba folds them into the compiled code as compile-time constants).  The names tuples are
the single source of truth: the constants below are generated from them.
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
    "identification_mode",    # 0 last sample, 1 average
    "identification_from",    # start of the averaging window [s]
    "operator_profile",       # 0 appendix-a, 1 constant, 2 sine, 3 ramp, 4 from-file
    "operator_force",         # F_CMD [N]
    "operator_frequency",     # f [Hz]
    "operator_start_time",    # start of the operator force [s]
    "operator_ramp_time",     # ramp duration [s]
    "approach_force_ratio",   # 0.001
    "dither_amplitude",       # 0.04 [N], listing's master dither
    "dither_frequency",       # fd [Hz]
    "environment_model",      # 0 KV, 1 HC, 2 elasto-plastic
    "environment_position",   # X_ENV [m]
    "stiffness",              # Ke or K
    "damping",                # De or Lambda
    "exponent",               # n (HC)
    "forgetting_update",      # UPDATE (0/1)
    "alpha1",
    "alpha2",
    "alpha3",
    "initial_stiffness",      # KINIT
    "initial_damping",        # LINIT
    "initial_exponent",       # NINIT
    "initial_covariance",     # GAMMA
    "exponent_initial_covariance",  # r = 0.001
    "stage1",                 # KL_EST 0/1/2
    "stage2",                 # N_EST 0/1/2
    "penetration_reference",  # 0 true position, 1 detected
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
    "countermeasure",          # 0 none, 1 hold operator force, 2 limit force, 3 retract
    "countermeasure_force",    # force limit for 2 [N]
    "countermeasure_active",   # set by the driver when the deformation detector fires
    "hand_damping",            # damping of the operator's hand on the master [N s/m]
)

#: Loop-carried state of the closed-loop kernel (``state`` array).
STATE_NAMES = (
    "ddx_com_res", "ddx_dif_res", "dx_dif_res", "x_dif_res",
    "eFm_dob", "eFs_dob", "Fs", "Fd",
    "ddxm_res", "ddxs_res", "dxm_res", "dxs_res", "xm_res", "xs_res",
    "xm_int", "xs_int", "dxm_int", "dxs_int",
    "Ddxm_res", "Ddxs_res", "Dddxm_res", "Dddxs_res",
    "Fm_int", "Fs_int", "Fm_intr", "Fs_intr", "Fs_intr2",
    "eFm_dis", "eFs_dis", "dis_sum_m", "dis_sum_s", "dis_count",
    "trigger", "time_c", "ex_env", "contact", "deltaX",
    "en", "beta", "ek", "elambda", "r11", "r12", "r22", "r",
    "eF", "eF_err", "Fm_res", "Fs_res", "counter", "Fm_held",
)

#: Logged columns: the contract of design.md section 4, then extra columns.
LOG_NAMES = (
    "time", "x_master", "x_slave", "v_master", "v_slave", "v_master_pd", "v_slave_pd",
    "f_operator", "f_contact", "f_master_dob", "f_slave_dob", "f_master_rfob",
    "f_slave_rfob", "penetration", "contact", "x_contact", "f_hat", "f_error", "k_hat",
    "lambda_hat", "n_hat", "beta",
    # beyond the contract
    "f_master_disturbance", "f_slave_disturbance", "f_slave_rfob_fast", "f_dither",
    "a_slave_pd",
)

#: Full-rate samples the driver may request for estimators and detectors outside the kernel.
TRACE_NAMES = ("penetration", "v_slave_pd", "f_slave_rfob", "contact", "a_slave_pd",
               "x_slave_measured", "f_contact", "time", "k_hat")

for _prefix, _names in (("P_", PARAM_NAMES), ("S_", STATE_NAMES), ("L_", LOG_NAMES),
                        ("TR_", TRACE_NAMES)):
    for _i, _n in enumerate(_names):
        globals()[_prefix + _n.upper()] = _i

N_PARAMS = len(PARAM_NAMES)
N_STATE = len(STATE_NAMES)
N_LOG = len(LOG_NAMES)
N_TRACE = len(TRACE_NAMES)
