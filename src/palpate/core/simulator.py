"""Closed-loop kernel of the acceleration-based bilateral teleoperation system (chapter 2).

One call advances the whole loop by a block of steps: two linear motors with trapezoidal
integration, pseudo-derivatives (cutoff Gpd), a DOB and an RFOB per motor (figure 2.6), the
bilateral controller in common and differential modes (2.4-2.8), the operator force profile,
the environment (3.5, 3.8), the force-threshold contact trigger (5.1) and the listing's
double-stage estimator with the error-dependent forgetting factor (4.23, 4.27).

The order of floating-point operations is exactly that of the thesis' Appendix A, so that the
defaults reproduce ``thesis_appendix_a.c`` bit for bit (fastmath is off).  Options beyond the
listing (nominal vs actual plant, friction, ripple, quantization, noise, the slave dither,
alternative operator profiles) are only evaluated when switched on, so they cannot perturb the
listing's arithmetic.
"""
import math
import types

from numba import njit

from . import layout as L
from .elastoplastic import elastoplastic_force
from .rls import listing_stage1

PI = 3.14159265358979323846


@njit(cache=True, fastmath=False)
def _operator_force(profile, t, t0, amplitude, frequency, ramp_time, table_t, table_f):
    """Operator force for the time-based profiles (1 constant, 2 sine, 3 ramp, 4 from-file)."""
    if t <= t0:
        return 0.0
    if profile == 1:
        return amplitude
    if profile == 2:
        return amplitude * (0.5 * math.cos(2 * PI * frequency * (t - t0) - PI) + 0.6)
    if profile == 3:
        s = (t - t0) / ramp_time
        return amplitude * (s if s < 1.0 else 1.0)
    return _interp(t - t0, table_t, table_f)


@njit(cache=True, fastmath=False)
def _interp(x, xp, fp):
    """Linear interpolation in a strictly increasing table, held constant outside it."""
    n = xp.shape[0]
    if x <= xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    w = (x - xp[lo]) / (xp[hi] - xp[lo])
    return fp[lo] + w * (fp[hi] - fp[lo])


@njit(cache=True, fastmath=False)
def _sign(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@njit(cache=True, fastmath=False)
def _quantize(x, q):
    return math.floor(x / q + 0.5) * q


# Compile-time switches read by the template; each compiled kernel gets its own values
# (see :func:`kernel_for`).  These module-level values are only the listing's defaults.
SW_ENVIRONMENT, SW_STAGE1, SW_STAGE2, SW_UPDATE, SW_PD, SW_PROFILE, SW_EXTRAS = \
    1, 1, 1, True, True, 0, False


def _run_block_template(p, s, i0, n, log, row0, noise, table_t, table_f, trace, env_p, env_s):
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
    PD = SW_PD
    Gpd = p[L.P_DERIVATIVE_CUTOFF]
    t_id = p[L.P_IDENTIFICATION_TIME]
    id_average = p[L.P_IDENTIFICATION_MODE] != 0.0
    t_id_from = p[L.P_IDENTIFICATION_FROM]
    profile = SW_PROFILE
    F_CMD = p[L.P_OPERATOR_FORCE]
    FSIN = p[L.P_OPERATOR_FREQUENCY]
    t_op = p[L.P_OPERATOR_START_TIME]
    ramp_time = p[L.P_OPERATOR_RAMP_TIME]
    approach = p[L.P_APPROACH_FORCE_RATIO]
    dither_amp = p[L.P_DITHER_AMPLITUDE]
    fd = p[L.P_DITHER_FREQUENCY]
    env_model = SW_ENVIRONMENT
    X_ENV = p[L.P_ENVIRONMENT_POSITION]
    Ke = p[L.P_STIFFNESS]
    De = p[L.P_DAMPING]
    NEXP = p[L.P_EXPONENT]
    update = SW_UPDATE
    alpha1 = p[L.P_ALPHA1]
    alpha2 = p[L.P_ALPHA2]
    alpha3 = p[L.P_ALPHA3]
    kl_est = SW_STAGE1
    n_est = SW_STAGE2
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
    if not SW_EXTRAS:  # compile-time: the listing's configuration, no option can be on
        quantized = noisy = nonideal = slave_dither = external = detected_ref = False
        cm_active = do_trace = hand = False

    # --- state ---------------------------------------------------------------------------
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
    Ddxm_res = s[L.S_DDXM_RES]
    Ddxs_res = s[L.S_DDXS_RES]
    Dddxm_res = s[L.S_DDDXM_RES]
    Dddxs_res = s[L.S_DDDXS_RES]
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


    Ddxm_temp = 0.0
    Ddxs_temp = 0.0
    Dddxm_temp = 0.0
    Dddxs_temp = 0.0
    eFm_ext = Fm_res
    eFs_ext = Fs_res
    eFs_ext2 = 0.0
    Fm = 0.0
    row = row0

    for k in range(n):
        i = i0 + k
        time = i * T
        # --- controller (2.7, 2.8) ----------------------------------------------------------
        ddx_com_ref = -1 * (Kf * ddx_com_res)
        ddx_dif_ref = Ka * ddx_dif_res + Kv * dx_dif_res + Kp * x_dif_res
        ddxm_ref = (ddx_com_ref - ddx_dif_ref) / 2
        ddxs_ref = (ddx_com_ref + ddx_dif_ref) / 2
        Fm_ref = Mn * ddxm_ref + eFm_dob
        Fs_ref = Mn * ddxs_ref + eFs_dob
        if slave_dither and time >= sd_t0:
            # (5.1): the dither is part of the current reference, so the observers see it
            Fs_ref += sd_amp * math.sin(2 * PI * sd_f * (time - sd_t0))
        # --- operator force ---------------------------------------------------------------
        if profile == 0:
            if time > t_op:
                if trigger:
                    Fm = F_CMD * (0.5 * math.cos(2 * PI * FSIN * (time - time_c) - PI) + 0.6)
                else:
                    Fm = approach * F_CMD
                    Fd = dither_amp * math.sin(2 * PI * fd * time)
            else:
                Fm = 0.0
                Fd = 0.0
        else:
            Fm = _operator_force(profile, time, t_op, F_CMD, FSIN, ramp_time, table_t, table_f)
        if cm_active:
            if cm_mode == 1:
                Fm = Fm_held
            elif cm_mode == 2:
                if Fm > cm_force:
                    Fm = cm_force
            elif cm_mode == 3:
                Fm = -cm_force
        else:
            Fm_held = Fm
        if hand:
            Fm -= hand_b * dxm_res
        # --- plant: motors with trapezoidal integration -----------------------------------
        Fm_tot = Fm_ref * kt_ratio + (Fm + FMDIS) + Fd
        Fs_tot = Fs_ref * kt_ratio + (Fs + FSDIS)
        if nonideal:
            ripple = Kt * ripple_amp * math.sin(2 * PI * ripple_f * time)
            Fm_tot += ripple - (Fc * _sign(dxm_res) + Bv * dxm_res)
            Fs_tot += ripple - (Fc * _sign(dxs_res) + Bv * dxs_res)
        if noisy:
            Fm_tot += Kt * noise[k, 0]
            Fs_tot += Kt * noise[k, 1]
        ddxm_temp = Fm_tot / M
        ddxs_temp = Fs_tot / M
        dxm_temp = dxm_res + (ddxm_temp + ddxm_res) * T * 0.5
        dxs_temp = dxs_res + (ddxs_temp + ddxs_res) * T * 0.5
        xm_temp = xm_res + (dxm_temp + dxm_res) * T * 0.5
        xs_temp = xs_res + (dxs_temp + dxs_res) * T * 0.5
        # measured positions (encoder)
        if quantized:
            xm_meas = _quantize(xm_temp, q_enc)
            xs_meas = _quantize(xs_temp, q_enc)
        else:
            xm_meas = xm_temp
            xs_meas = xs_temp
        # --- pseudo-derivative ------------------------------------------------------------
        if PD:
            Ddxm_temp = Gpd * (xm_meas - xm_int)
            Ddxs_temp = Gpd * (xs_meas - xs_int)
            xm_int += T * (Ddxm_res + Ddxm_temp) * 0.5
            xs_int += T * (Ddxs_res + Ddxs_temp) * 0.5
            Dddxm_temp = Gpd * (Ddxm_temp - dxm_int)
            Dddxs_temp = Gpd * (Ddxs_temp - dxs_int)
            dxm_int += T * (Dddxm_res + Dddxm_temp) * 0.5
            dxs_int += T * (Dddxs_res + Dddxs_temp) * 0.5
        # --- environment (3.5, 3.8) -------------------------------------------------------
        if xs_temp > X_ENV:
            if env_model == 0:
                fKe = Ke
                fDe = De
                Fs = -(fKe * (xs_temp - X_ENV) + fDe * (dxs_temp))
            elif env_model == 1:
                xn = math.pow(xs_temp - X_ENV, NEXP)
                fKe = Ke * xn
                fDe = De * xn
                Fs = -(fKe + fDe * dxs_temp)
            else:
                Fs = -elastoplastic_force(env_p, env_s, xs_temp - X_ENV, dxs_temp)
        else:
            Fs = 0.0
        # --- DOB and RFOB (figure 2.6) ----------------------------------------------------
        eFm_dob = Fm_int - Ddxm_temp * Mn * Gobs
        Fm_int += ((Fm_ref + Ddxm_temp * Mn * Gobs) - Fm_int) * Gobs * T
        eFs_dob = Fs_int - Ddxs_temp * Mn * Gobs
        Fs_int += ((Fs_ref + Ddxs_temp * Mn * Gobs) - Fs_int) * Gobs * T
        if time < t_id:
            # the RFOB follows the DOB during the standstill, which keeps the motors still
            eFm_dis = eFm_dob
            eFs_dis = eFs_dob
            if id_average and time >= t_id_from:
                dis_sum_m += eFm_dob
                dis_sum_s += eFs_dob
                dis_count += 1.0
        elif id_average and dis_count > 0.0:
            # section 7.2: the mean over the window rejects the 50 Hz ripple; hold it
            eFm_dis = dis_sum_m / dis_count
            eFs_dis = dis_sum_s / dis_count
            dis_count = -dis_count  # held from now on
        eFm_ext = -(Fm_intr - Ddxm_temp * Mn * Gobs)
        Fm_intr += ((Fm_ref + Ddxm_temp * Mn * Gobs) - Fm_intr - eFm_dis) * Gobs * T
        eFs_ext = Fs_intr - Ddxs_temp * Mn * Gobs
        Fs_intr += ((Fs_ref + Ddxs_temp * Mn * Gobs) - Fs_intr - eFs_dis) * Gobs * T
        eFs_ext2 = Fs_intr2 - Ddxs_temp * Mn * Greac
        Fs_intr2 += ((Fs_ref + Ddxs_temp * Mn * Greac) - Fs_intr2 - eFs_dis) * Greac * T
        if noisy:
            eFs_ext += noise[k, 2]
        # --- contact (5.1) and penetration ------------------------------------------------
        # with an external detector the driver sets trigger, time_c and ex_env between blocks
        if not external and time > t_arm and eFs_ext >= f_th and ex_env == 0:
            contact = True
            trigger = True
            ex_env = xs_meas
            time_c = time
        if detected_ref:
            if trigger and xs_meas > ex_env:
                deltaX = xs_meas - ex_env
        elif xs_meas > X_ENV:
            deltaX = xs_meas - X_ENV
        if deltaX > 0 and eFs_ext > 0 and (trigger or not detected_ref):
            contact = True
        else:
            contact = False
        # --- double-stage estimator (4.24, 4.27) with forgetting (4.23) --------------------
        if contact:
            mu1 = math.pow(deltaX, en)
            mu2 = mu1 * Ddxs_temp
            eF = mu1 * ek + mu2 * elambda
            eF_err = eFs_ext - eF
            ek, elambda, r11, r12, r22 = listing_stage1(kl_est, ek, elambda, r11, r12, r22,
                                                        mu1, mu2, eF_err, beta)
            if n_est == 0:
                phi = math.log(eFs_ext / (ek + elambda * Ddxs_temp))
                mu = math.log(deltaX)
                r = r / (beta + mu * r * mu)
                q = r * mu
                theta = en + q * (phi - mu * en)
                if theta < 1:
                    theta = 1.0
                en = theta
            elif n_est == 1:
                phi = math.log(eFs_ext / (ek + elambda * Ddxs_temp))
                mu = math.log(deltaX)
                q = r * mu / (beta + mu * r * mu)
                err = phi - mu * en
                theta = en + q * err
                if theta < 1:
                    theta = 1.0
                r = (r - r * q * mu) / beta
                en = theta
            if update:
                beta = 1 - alpha1 * (0.5 + (math.atan(alpha2 * (abs(eF_err) - alpha3))) / PI)
        # --- shift registers and feedback signals -----------------------------------------
        ddxm_res = ddxm_temp
        ddxs_res = ddxs_temp
        dxm_res = dxm_temp
        dxs_res = dxs_temp
        xm_res = xm_temp
        xs_res = xs_temp
        Fm_res = eFm_ext
        Fs_res = eFs_ext
        if PD:
            Dddxm_res = Dddxm_temp
            Dddxs_res = Dddxs_temp
            Ddxm_res = Ddxm_temp
            Ddxs_res = Ddxs_temp
        ddxm_f = -Fm_res / Mn
        ddxs_f = Fs_res / Mn
        ddx_com_res = ddxm_f + ddxs_f
        if PD:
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
            trace[k, L.TR_PENETRATION] = deltaX
            trace[k, L.TR_V_SLAVE_PD] = Ddxs_temp
            trace[k, L.TR_F_SLAVE_RFOB] = eFs_ext
            trace[k, L.TR_CONTACT] = 1.0 if contact else 0.0
            trace[k, L.TR_A_SLAVE_PD] = Dddxs_temp
            trace[k, L.TR_X_SLAVE_MEASURED] = xs_meas
            trace[k, L.TR_F_CONTACT] = -Fs
            trace[k, L.TR_TIME] = time
            trace[k, L.TR_K_HAT] = ek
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
    s[L.S_DDXM_RES] = Ddxm_res
    s[L.S_DDXS_RES] = Ddxs_res
    s[L.S_DDDXM_RES] = Dddxm_res
    s[L.S_DDDXS_RES] = Dddxs_res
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
    return row


# --- compile-time specialisation ------------------------------------------------------------
#: Switches frozen into each compiled kernel, as (global name, parameter slot).
SWITCHES = (("SW_ENVIRONMENT", L.P_ENVIRONMENT_MODEL), ("SW_STAGE1", L.P_STAGE1),
            ("SW_STAGE2", L.P_STAGE2), ("SW_UPDATE", L.P_FORGETTING_UPDATE),
            ("SW_PD", L.P_PSEUDO_DERIVATIVE), ("SW_PROFILE", L.P_OPERATOR_PROFILE))
_KERNELS = {}


#: Parameter slots of the options beyond the listing; all zero means SW_EXTRAS can be off.
EXTRA_SLOTS = (L.P_ENCODER_RESOLUTION, L.P_NOISE_ENABLED, L.P_NONIDEAL_PLANT,
               L.P_SLAVE_DITHER_AMPLITUDE, L.P_EXTERNAL_CONTACT, L.P_PENETRATION_REFERENCE,
               L.P_COUNTERMEASURE, L.P_HAND_DAMPING)


def switches_of(p, tracing=False):
    """Compile-time switches: (model, stage1, stage2, update, PD, operator profile, extras)."""
    extras = tracing or any(p[slot] != 0.0 for slot in EXTRA_SLOTS)
    return tuple(int(p[slot]) for _, slot in SWITCHES) + (int(extras),)


def kernel_for(switches):
    """The closed-loop kernel compiled for one combination of the listing's switches.

    Like the listing's ``#if`` blocks, the environment model, the estimator stages, the
    forgetting update, the pseudo-derivative and the "options beyond the listing" flag are
    compile-time constants: each combination is its own numba function (own cache file), so
    the loop carries no dead branches.  Returns a dispatcher with the signature of
    :func:`_run_block_template`.
    """
    kern = _KERNELS.get(switches)
    if kern is None:
        env, st1, st2, upd, pd, prof, extras = switches
        g = dict(_run_block_template.__globals__)
        g.update(SW_ENVIRONMENT=env, SW_STAGE1=st1, SW_STAGE2=st2, SW_UPDATE=bool(upd),
                 SW_PD=bool(pd), SW_PROFILE=prof, SW_EXTRAS=bool(extras))
        fn = types.FunctionType(_run_block_template.__code__, g, "run_block")
        name = f"run_block_e{env}_k{st1}_n{st2}_u{upd}_p{pd}_o{prof}_x{extras}"
        fn.__qualname__ = fn.__name__ = name
        fn.__doc__ = _run_block_template.__doc__
        fn.__module__ = __name__
        kern = _KERNELS[switches] = njit(cache=True, fastmath=False)(fn)
    return kern


def run_block(p, s, i0, n, log, row0, noise, table_t, table_f, trace, env_p, env_s):
    """Dispatch to the specialised kernel for ``p`` (see :func:`_run_block_template`)."""
    return kernel_for(switches_of(p, trace.shape[0] > 0))(p, s, i0, n, log, row0, noise, table_t,
                                                           table_f, trace, env_p, env_s)
