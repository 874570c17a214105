"""The block template of the closed-loop kernel (chapter 2).

:func:`run_block_template` is plain Python: :func:`palpate.core.simulation.closed_loop.kernel_for`
compiles one numba function from it per combination of the compile-time switches ``SW_*`` below
(the listing's ``#if`` blocks), with this module's globals replaced by the chosen values.  The same
mechanism lets a variant kernel replace any global the template uses (a section, a shared
kernel, :func:`block_check`) at compile time.

The state variables are loaded from and stored into ``s`` by code generated from
``layout.STATE_NAMES`` (:mod:`palpate.core.slots`), so every one is loaded and stored.
"""
from .. import layout as L
from ...arithmetic import OSC_UNSET, log_penetration, per_mass, rotation, sine
from ...codes import (FF_ERROR, FS_MEASURED, FS_RFOB, FS_TRUE, MODEL_HUNT_CROSSLEY,
    PROFILE_APPENDIX_A, STAGE_STANDARD)
from ...detection.threshold import threshold_crossed
from ...models.environment import contact_force
from ...jit import PI
from ...estimation.recursive.double_stage import listing_double_stage
from .divergence import block_check  # the per-block hook (a variant may replace it)
from .sections import (controller, countermeasure, dob, friction, listing_operator,
    measured_motor, operator_force, rfob)

# Compile-time switches read by the template; each compiled kernel gets its own values
# (see :func:`palpate.core.simulation.closed_loop.kernel_for`).  These values are the listing's
# defaults.
SW_ENVIRONMENT = MODEL_HUNT_CROSSLEY
SW_STAGE1 = STAGE_STANDARD
SW_STAGE2 = STAGE_STANDARD
SW_FORGETTING = FF_ERROR
SW_PD = True
SW_PROFILE = PROFILE_APPENDIX_A
SW_EXTRAS = False
#: An imperfect plant or sensors (current or force noise, friction, torque ripple, encoder
#: quantisation); False compiles those options out of a kernel that has other extras.
SW_PLANT = False


def run_block_template(p, s, i0, n, log, row0, noise, table_t, table_f, trace, env_p, env_s):
    """Advance the closed loop by ``n`` steps starting at global step ``i0``.

    Parameters
    ----------
    p : float64[N_PARAMS]
        Packed parameters (see ``layout.PARAM_NAMES``); SI units.
    s : float64[N_STATE]
        Loop-carried state, updated in place.
    i0, n : int
        First global step index and number of steps.
    log : float64[rows, N_LOG]
        Logged rows (every ``log_every`` steps, counter logic of the listing).
    row0 : int
        Index of the next free row of ``log``.
    noise : float64[n, 3] or float64[0, 3]
        Current noise of master and slave [A] and slave force-measurement noise [N].
    table_t, table_f : float64[:]
        Operator force table for the "from-file" profile (time from start [s], force [N]).
    trace : float64[n, N_TRACE] or float64[0, N_TRACE]
        Full-rate samples for estimators and detectors run outside the kernel.
    env_p, env_s : float64[:]
        Parameters and state of the elasto-plastic environment (``core.elastoplastic``).

    Returns
    -------
    int
        Index of the next free row of ``log``.
    """
    # --- parameters ---------------------------------------------------------------------
    T = p[L.P_SAMPLE_TIME]
    Mn = p[L.P_MASS]
    M = p[L.P_ACTUAL_MASS]
    kt_ratio = p[L.P_FORCE_CONSTANT_RATIO]
    Kt = p[L.P_ACTUAL_FORCE_CONSTANT]
    FMDIS = p[L.P_MASTER_DISTURBANCE]
    FSDIS = p[L.P_SLAVE_DISTURBANCE]
    Kf = p[L.P_FORCE_GAIN]
    Kp = p[L.P_POSITION_GAIN]
    Kv = p[L.P_VELOCITY_GAIN]
    Ka = p[L.P_ACCELERATION_GAIN]
    Gobs = p[L.P_DOB_CUTOFF]
    Greac = p[L.P_RFOB_CUTOFF]
    Gpd = p[L.P_DERIVATIVE_CUTOFF]
    t_id = p[L.P_IDENTIFICATION_TIME]
    id_average = p[L.P_IDENTIFICATION_MODE] != 0.0
    t_id_from = p[L.P_IDENTIFICATION_FROM]
    F_CMD = p[L.P_OPERATOR_FORCE]
    FSIN = p[L.P_OPERATOR_FREQUENCY]
    t_op = p[L.P_OPERATOR_START_TIME]
    ramp_time = p[L.P_OPERATOR_RAMP_TIME]
    approach = p[L.P_APPROACH_FORCE_RATIO]
    dither_amp = p[L.P_DITHER_AMPLITUDE]
    fd = p[L.P_DITHER_FREQUENCY]
    X_ENV = p[L.P_ENVIRONMENT_POSITION]
    Ke = p[L.P_STIFFNESS]
    De = p[L.P_DAMPING]
    NEXP = p[L.P_EXPONENT]
    alpha1 = p[L.P_ALPHA1]
    alpha2 = p[L.P_ALPHA2]
    alpha3 = p[L.P_ALPHA3]
    detected_ref = p[L.P_PENETRATION_REFERENCE] != 0.0
    f_th = p[L.P_FORCE_THRESHOLD]
    t_arm = p[L.P_ARM_TIME]
    Fc = p[L.P_COULOMB_FRICTION]
    Bv = p[L.P_VISCOUS_FRICTION]
    ripple_amp = p[L.P_RIPPLE_AMPLITUDE]
    ripple_f = p[L.P_RIPPLE_FREQUENCY]
    q_enc = p[L.P_ENCODER_RESOLUTION]
    quantized = q_enc > 0.0
    noisy = p[L.P_NOISE_ENABLED] != 0.0
    nonideal = p[L.P_NONIDEAL_PLANT] != 0.0
    sd_amp = p[L.P_SLAVE_DITHER_AMPLITUDE]
    sd_f = p[L.P_SLAVE_DITHER_FREQUENCY]
    sd_t0 = p[L.P_SLAVE_DITHER_START]
    slave_dither = sd_amp != 0.0
    external = p[L.P_EXTERNAL_CONTACT] != 0.0
    cm_mode = int(p[L.P_COUNTERMEASURE])
    cm_force = p[L.P_COUNTERMEASURE_FORCE]
    cm_active = p[L.P_COUNTERMEASURE_ACTIVE] != 0.0
    COUNT = int(p[L.P_LOG_EVERY])
    hand_b = p[L.P_HAND_DAMPING]
    hand = hand_b != 0.0
    do_trace = trace.shape[0] > 0
    force_signal = int(p[L.P_FORCE_SIGNAL])
    id_hold = p[L.P_IDENTIFICATION_HOLD] != 0.0
    # a library estimator runs beside the loop (palpate.simulation.online): the in-loop one is not
    # run
    in_loop_estimator = p[L.P_LIBRARY_ESTIMATOR] == 0.0
    if not SW_EXTRAS:  # compile-time: the listing's configuration, no option can be on
        quantized = noisy = nonideal = slave_dither = external = detected_ref = False
        cm_active = do_trace = hand = id_hold = False
        in_loop_estimator = True
        force_signal = FS_RFOB
    if not SW_PLANT:  # compile-time: an ideal plant and ideal sensors
        quantized = noisy = nonideal = False
    # phase advance of one step of each oscillator (used by the fast arithmetic only)
    rot_op = rotation(2 * PI * FSIN * T)
    rot_dither = rotation(2 * PI * fd * T)
    rot_sd = rotation(2 * PI * sd_f * T)
    rot_ripple = rotation(2 * PI * ripple_f * T)

    # --- state ---------------------------------------------------------------------------
    # --- generated: load L.STATE_NAMES s L.S_ L.STATE_KINDS ---
    ddx_com_res = s[L.S_DDX_COM_RES]
    ddx_dif_res = s[L.S_DDX_DIF_RES]
    dx_dif_res = s[L.S_DX_DIF_RES]
    x_dif_res = s[L.S_X_DIF_RES]
    eFm_dob = s[L.S_EFM_DOB]
    eFs_dob = s[L.S_EFS_DOB]
    Fs = s[L.S_FS]
    Fd = s[L.S_FD]
    ddxm_res = s[L.S_DDXM_RES]
    ddxs_res = s[L.S_DDXS_RES]
    dxm_res = s[L.S_DXM_RES]
    dxs_res = s[L.S_DXS_RES]
    xm_res = s[L.S_XM_RES]
    xs_res = s[L.S_XS_RES]
    xm_int = s[L.S_XM_INT]
    xs_int = s[L.S_XS_INT]
    dxm_int = s[L.S_DXM_INT]
    dxs_int = s[L.S_DXS_INT]
    Ddxm_res = s[L.S_PD_VM_RES]
    Ddxs_res = s[L.S_PD_VS_RES]
    Dddxm_res = s[L.S_PD_AM_RES]
    Dddxs_res = s[L.S_PD_AS_RES]
    Fm_int = s[L.S_FM_INT]
    Fs_int = s[L.S_FS_INT]
    Fm_intr = s[L.S_FM_INTR]
    Fs_intr = s[L.S_FS_INTR]
    Fs_intr2 = s[L.S_FS_INTR2]
    eFm_dis = s[L.S_EFM_DIS]
    eFs_dis = s[L.S_EFS_DIS]
    dis_sum_m = s[L.S_DIS_SUM_M]
    dis_sum_s = s[L.S_DIS_SUM_S]
    dis_count = s[L.S_DIS_COUNT]
    trigger = s[L.S_TRIGGER] != 0.0
    time_c = s[L.S_TIME_C]
    ex_env = s[L.S_EX_ENV]
    contact = s[L.S_CONTACT] != 0.0
    deltaX = s[L.S_DELTAX]
    en = s[L.S_EN]
    beta = s[L.S_BETA]
    ek = s[L.S_EK]
    elambda = s[L.S_ELAMBDA]
    r11 = s[L.S_R11]
    r12 = s[L.S_R12]
    r22 = s[L.S_R22]
    r = s[L.S_R]
    eF = s[L.S_EF]
    eF_err = s[L.S_EF_ERR]
    Fm_res = s[L.S_FM_RES]
    Fs_res = s[L.S_FS_RES]
    counter = int(s[L.S_COUNTER])
    Fm_held = s[L.S_FM_HELD]
    # --- end generated ---

    Ddxm_temp = 0.0
    Ddxs_temp = 0.0
    Dddxm_temp = 0.0
    Dddxs_temp = 0.0
    eFm_ext = Fm_res
    eFs_ext = Fs_res
    eFs_ext2 = 0.0
    Fm = 0.0
    row = row0
    # oscillators (cos, sin, next step) of the fast arithmetic and the shared ln(penetration)
    osc_op = OSC_UNSET
    osc_dither = OSC_UNSET
    osc_sd = OSC_UNSET
    osc_ripple = OSC_UNSET
    ln_env = 0.0
    ln_deltaX = log_penetration(deltaX) if deltaX > 0.0 else 0.0

    for k in range(n):
        i = i0 + k
        time = i * T
        # --- controller (2.7, 2.8) ----------------------------------------------------------
        Fm_ref, Fs_ref = controller(Kf, Ka, Kv, Kp, Mn, ddx_com_res, ddx_dif_res, dx_dif_res,
                                    x_dif_res, eFm_dob, eFs_dob)
        if id_hold and time < t_id:
            # hold both motors at the start position during the standstill identification:
            # the common mode of bilateral control is force-controlled and would keep the
            # drift the observers' start-up transient leaves (x_ENV = 0 of section 7.4)
            Fm_ref -= Mn * (Kp * xm_res + Kv * (Ddxm_res if SW_PD else dxm_res))
            Fs_ref -= Mn * (Kp * xs_res + Kv * (Ddxs_res if SW_PD else dxs_res))
        if slave_dither and time >= sd_t0:
            # (5.1): the dither is part of the current reference, so the observers see it
            sd, osc_sd = sine(2 * PI * sd_f * (time - sd_t0), rot_sd, k, osc_sd)
            Fs_ref += sd_amp * sd
        # --- operator force ---------------------------------------------------------------
        if SW_PROFILE == PROFILE_APPENDIX_A:
            Fm, Fd, osc_op, osc_dither = listing_operator(
                time, t_op, trigger, time_c, F_CMD, FSIN, approach, dither_amp, fd, Fd, k,
                rot_op, osc_op, rot_dither, osc_dither)
        else:
            Fm, osc_op = operator_force(SW_PROFILE, time, t_op, F_CMD, FSIN, ramp_time,
                                        table_t, table_f, k, rot_op, osc_op)
        if cm_active:
            Fm = countermeasure(cm_mode, Fm, Fm_held, cm_force)
        else:
            Fm_held = Fm
        if hand:
            Fm -= hand_b * dxm_res
        # --- plant: motors with trapezoidal integration -----------------------------------
        Fm_tot = Fm_ref * kt_ratio + (Fm + FMDIS) + Fd
        Fs_tot = Fs_ref * kt_ratio + (Fs + FSDIS)
        if nonideal:
            rp, osc_ripple = sine(2 * PI * ripple_f * time, rot_ripple, k, osc_ripple)
            ripple = Kt * ripple_amp * rp
            Fm_tot += ripple - friction(Fc, Bv, dxm_res)
            Fs_tot += ripple - friction(Fc, Bv, dxs_res)
        if noisy:
            Fm_tot += Kt * noise[k, 0]
            Fs_tot += Kt * noise[k, 1]
        # plants, encoders (measured positions) and pseudo-derivatives
        ddxm_temp, dxm_temp, xm_temp, xm_meas, Ddxm_temp, Dddxm_temp, xm_int, dxm_int = \
            measured_motor(Fm_tot, M, T, ddxm_res, dxm_res, xm_res, quantized, q_enc, SW_PD,
                           Gpd, xm_int, dxm_int, Ddxm_temp, Dddxm_temp, Ddxm_res, Dddxm_res)
        ddxs_temp, dxs_temp, xs_temp, xs_meas, Ddxs_temp, Dddxs_temp, xs_int, dxs_int = \
            measured_motor(Fs_tot, M, T, ddxs_res, dxs_res, xs_res, quantized, q_enc, SW_PD,
                           Gpd, xs_int, dxs_int, Ddxs_temp, Dddxs_temp, Ddxs_res, Dddxs_res)
        # --- environment (3.5, 3.8) -------------------------------------------------------
        if xs_temp > X_ENV:
            d_env = xs_temp - X_ENV
            ln_env = log_penetration(d_env)  # shared with the estimator (fast arithmetic)
            Fs = -contact_force(SW_ENVIRONMENT, Ke, De, NEXP, d_env, ln_env, dxs_temp, env_p,
                                env_s)
        else:
            Fs = 0.0
        # --- DOB and RFOB (figure 2.6) ----------------------------------------------------
        eFm_dob, Fm_int = dob(Fm_int, Fm_ref, Ddxm_temp, Mn, Gobs, T)
        eFs_dob, Fs_int = dob(Fs_int, Fs_ref, Ddxs_temp, Mn, Gobs, T)
        if time < t_id:
            # the RFOB follows the DOB during the standstill, which keeps the motors still
            eFm_dis = eFm_dob
            eFs_dis = eFs_dob
            if id_average and time >= t_id_from:
                dis_sum_m += eFm_dob
                dis_sum_s += eFs_dob
                dis_count += 1.0
        elif id_average and dis_count > 0.0:
            # the mean over the window rejects the 50 Hz ripple (section 7.2); hold it
            eFm_dis = dis_sum_m / dis_count
            eFs_dis = dis_sum_s / dis_count
            dis_count = -dis_count  # held from now on
        eFm_ext, Fm_intr = rfob(Fm_intr, Fm_ref, Ddxm_temp, Mn, Gobs, T, eFm_dis)
        eFm_ext = -eFm_ext
        eFs_ext, Fs_intr = rfob(Fs_intr, Fs_ref, Ddxs_temp, Mn, Gobs, T, eFs_dis)
        eFs_ext2, Fs_intr2 = rfob(Fs_intr2, Fs_ref, Ddxs_temp, Mn, Greac, T, eFs_dis)
        if noisy:
            eFs_ext += noise[k, 2]
        # --- contact (5.1) and penetration ------------------------------------------------
        # with an external detector the driver sets trigger, time_c and ex_env between blocks
        if not external and ex_env == 0 and threshold_crossed(time, eFs_ext, t_arm, f_th):
            trigger = True
            ex_env = xs_meas
            time_c = time
        if detected_ref:
            if trigger and xs_meas > ex_env:
                deltaX = xs_meas - ex_env
                ln_deltaX = log_penetration(deltaX)
        elif xs_meas > X_ENV:
            deltaX = xs_meas - X_ENV
            # unquantized, xs_meas is xs_temp: ln_env of this step is ln(deltaX)
            ln_deltaX = log_penetration(deltaX) if quantized else ln_env
        # the force the estimator sees: the RFOB (listing), a force sensor or the truth
        f_est = eFs_ext
        if force_signal == FS_TRUE:
            f_est = -Fs
        elif force_signal == FS_MEASURED:
            f_est = -Fs + noise[k, 2] if noisy else -Fs
        contact = deltaX > 0 and f_est > 0 and (trigger or not detected_ref)
        # --- double-stage estimator (4.24, 4.27) with forgetting (4.23) --------------------
        if contact and in_loop_estimator:
            ek, elambda, en, r11, r12, r22, r, beta, eF, eF_err = listing_double_stage(
                SW_STAGE1, SW_STAGE2, SW_FORGETTING == FF_ERROR, deltaX, ln_deltaX, Ddxs_temp, f_est,
                ek, elambda, en, r11, r12, r22, r, beta, alpha1, alpha2, alpha3)
        # --- shift registers and feedback signals -----------------------------------------
        ddxm_res = ddxm_temp
        ddxs_res = ddxs_temp
        dxm_res = dxm_temp
        dxs_res = dxs_temp
        xm_res = xm_temp
        xs_res = xs_temp
        Fm_res = eFm_ext
        Fs_res = eFs_ext
        if SW_PD:
            Dddxm_res = Dddxm_temp
            Dddxs_res = Dddxs_temp
            Ddxm_res = Ddxm_temp
            Ddxs_res = Ddxs_temp
        ddx_com_res = per_mass(-Fm_res, Mn) + per_mass(Fs_res, Mn)
        if SW_PD:
            ddx_dif_res = Dddxm_res - Dddxs_res
            dx_dif_res = Ddxm_res - Ddxs_res
        else:
            ddx_dif_res = ddxm_res - ddxs_res
            dx_dif_res = dxm_res - dxs_res
        if quantized:
            x_dif_res = xm_meas - xs_meas
        else:
            x_dif_res = xm_res - xs_res
        if do_trace:
            tr = trace[k]
            tr[L.TR_PENETRATION] = deltaX
            tr[L.TR_V_SLAVE_PD] = Ddxs_temp
            tr[L.TR_F_SLAVE_RFOB] = eFs_ext
            tr[L.TR_CONTACT] = 1.0 if contact else 0.0
            tr[L.TR_A_SLAVE_PD] = Dddxs_temp
            tr[L.TR_X_SLAVE_MEASURED] = xs_meas
            tr[L.TR_F_CONTACT] = -Fs
            tr[L.TR_TIME] = time
            tr[L.TR_K_HAT] = ek
        # --- logging (every COUNT steps from step 0, as the listing's counter) -------------
        if counter < COUNT:
            counter += 1
        else:
            if row < log.shape[0]:
                lg = log[row]
                lg[L.L_TIME] = time
                lg[L.L_X_MASTER] = xm_res
                lg[L.L_X_SLAVE] = xs_res
                lg[L.L_V_MASTER] = dxm_res
                lg[L.L_V_SLAVE] = dxs_res
                lg[L.L_V_MASTER_PD] = Ddxm_res
                lg[L.L_V_SLAVE_PD] = Ddxs_res
                lg[L.L_F_OPERATOR] = Fm
                lg[L.L_F_CONTACT] = -Fs
                lg[L.L_F_MASTER_DOB] = eFm_dob
                lg[L.L_F_SLAVE_DOB] = eFs_dob
                lg[L.L_F_MASTER_RFOB] = Fm_res
                lg[L.L_F_SLAVE_RFOB] = Fs_res
                lg[L.L_PENETRATION] = deltaX
                lg[L.L_CONTACT] = 1.0 if contact else 0.0
                lg[L.L_X_CONTACT] = ex_env
                lg[L.L_F_HAT] = eF
                lg[L.L_F_ERROR] = eF_err
                lg[L.L_K_HAT] = ek
                lg[L.L_LAMBDA_HAT] = elambda
                lg[L.L_N_HAT] = en
                lg[L.L_BETA] = beta
                lg[L.L_F_MASTER_DISTURBANCE] = eFm_dis
                lg[L.L_F_SLAVE_DISTURBANCE] = eFs_dis
                lg[L.L_F_SLAVE_RFOB_FAST] = eFs_ext2
                lg[L.L_F_DITHER] = Fd
                lg[L.L_A_SLAVE_PD] = Dddxs_res
            row += 1
            counter = 1

    # --- store state ------------------------------------------------------------------------
    # --- generated: store L.STATE_NAMES s L.S_ L.STATE_KINDS ---
    s[L.S_DDX_COM_RES] = ddx_com_res
    s[L.S_DDX_DIF_RES] = ddx_dif_res
    s[L.S_DX_DIF_RES] = dx_dif_res
    s[L.S_X_DIF_RES] = x_dif_res
    s[L.S_EFM_DOB] = eFm_dob
    s[L.S_EFS_DOB] = eFs_dob
    s[L.S_FS] = Fs
    s[L.S_FD] = Fd
    s[L.S_DDXM_RES] = ddxm_res
    s[L.S_DDXS_RES] = ddxs_res
    s[L.S_DXM_RES] = dxm_res
    s[L.S_DXS_RES] = dxs_res
    s[L.S_XM_RES] = xm_res
    s[L.S_XS_RES] = xs_res
    s[L.S_XM_INT] = xm_int
    s[L.S_XS_INT] = xs_int
    s[L.S_DXM_INT] = dxm_int
    s[L.S_DXS_INT] = dxs_int
    s[L.S_PD_VM_RES] = Ddxm_res
    s[L.S_PD_VS_RES] = Ddxs_res
    s[L.S_PD_AM_RES] = Dddxm_res
    s[L.S_PD_AS_RES] = Dddxs_res
    s[L.S_FM_INT] = Fm_int
    s[L.S_FS_INT] = Fs_int
    s[L.S_FM_INTR] = Fm_intr
    s[L.S_FS_INTR] = Fs_intr
    s[L.S_FS_INTR2] = Fs_intr2
    s[L.S_EFM_DIS] = eFm_dis
    s[L.S_EFS_DIS] = eFs_dis
    s[L.S_DIS_SUM_M] = dis_sum_m
    s[L.S_DIS_SUM_S] = dis_sum_s
    s[L.S_DIS_COUNT] = dis_count
    s[L.S_TRIGGER] = 1.0 if trigger else 0.0
    s[L.S_TIME_C] = time_c
    s[L.S_EX_ENV] = ex_env
    s[L.S_CONTACT] = 1.0 if contact else 0.0
    s[L.S_DELTAX] = deltaX
    s[L.S_EN] = en
    s[L.S_BETA] = beta
    s[L.S_EK] = ek
    s[L.S_ELAMBDA] = elambda
    s[L.S_R11] = r11
    s[L.S_R12] = r12
    s[L.S_R22] = r22
    s[L.S_R] = r
    s[L.S_EF] = eF
    s[L.S_EF_ERR] = eF_err
    s[L.S_FM_RES] = Fm_res
    s[L.S_FS_RES] = Fs_res
    s[L.S_COUNTER] = counter
    s[L.S_FM_HELD] = Fm_held
    # --- end generated ---
    block_check(p, s, log, row0, row)
    return row
