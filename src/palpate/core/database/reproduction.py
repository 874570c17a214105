"""Master-only kernel: the operator's motor against a virtual environment (figures 1.2c, 1.4).

This is the ``"direct"`` rendering of :func:`palpate.database.reproduction.reproduce`; its default,
``"bilateral"``, renders the model through a virtual slave in the closed loop's own kernel.

The closed loop of :mod:`palpate.core.simulation.closed_loop` with the slave replaced by a
rendering of a stored environment model.  The master keeps its plant (trapezoidal integration), its
pseudo-derivative, its DOB and its RFOB (figure 2.6), the operator profile and the
force-threshold trigger (5.1).  The bilateral controller (2.7, 2.8) sees a virtual slave that
sits exactly at the master's position (so the differential mode is zero) and whose reaction
force is the model's force at the master's penetration past the stored contact position::

    delta = x_master - x_contact,   F_v = K delta + D delta_dot          (KV, 3.5)
                                    F_v = (k + lambda delta_dot) delta^n  (HC, 3.8)

clipped at zero (a passive surface cannot pull).  The acceleration reference of the master is
then the closed loop's (2.7, 2.8) with ``ddx_dif_ref = 0``::

    ddxm_ref = -Kf (F_v - F_M_rfob) / (2 Mn)

The parameters are the closed loop's packed array (``palpate.simulation.kernel_parameters``,
slots of :mod:`palpate.core.simulation.layout`), so every scenario key of the master side means the
same here, and every section is the closed loop's own
(:mod:`palpate.core.simulation.closed_loop.sections`: the master's plant, encoder and
pseudo-derivative are one call of ``measured_motor``, as in the loop, beside ``controller``,
``dob``, ``rfob`` and the operator profiles; :func:`palpate.core.models.environment.
contact_force`, :func:`palpate.core.detection.threshold.threshold_crossed`), so the two cannot
drift apart.
"""
import math

from numba import njit

from ..simulation import layout as L
from ..arithmetic import OSC_UNSET, rotation
from ..codes import PROFILE_APPENDIX_A
from ..detection.threshold import threshold_crossed
from ..models.environment import contact_force
from ..jit import INLINE, JIT, PI
from ..simulation.closed_loop.sections import (controller, dob, friction, listing_operator,
    measured_motor, operator_force, rfob)

#: Virtual environment (``env`` array): model code (codes.MODELS: 0 KV, 1 HC), K or k [N/m^n],
#: D or lambda [N s/m^(n+1)], n [-], contact position [m].
ENV_NAMES = ("model", "stiffness", "damping", "exponent", "position")
# --- generated: slots ENV_NAMES VE_ N_VIRTUAL_ENV ---
VE_MODEL = 0
VE_STIFFNESS = 1
VE_DAMPING = 2
VE_EXPONENT = 3
VE_POSITION = 4
N_VIRTUAL_ENV = 5
# --- end generated ---

#: Logged columns of a reproduction (names of docs/contracts.md, "Logged signals" where they
#: exist).
VIRTUAL_LOG_NAMES = ("time", "x_master", "v_master", "v_master_pd", "f_operator",
                     "f_master_dob", "f_master_rfob", "f_virtual", "penetration", "contact",
                     "x_contact", "f_master_disturbance", "f_dither")
# --- generated: slots VIRTUAL_LOG_NAMES VL_ N_VIRTUAL_LOG ---
VL_TIME = 0
VL_X_MASTER = 1
VL_V_MASTER = 2
VL_V_MASTER_PD = 3
VL_F_OPERATOR = 4
VL_F_MASTER_DOB = 5
VL_F_MASTER_RFOB = 6
VL_F_VIRTUAL = 7
VL_PENETRATION = 8
VL_CONTACT = 9
VL_X_CONTACT = 10
VL_F_MASTER_DISTURBANCE = 11
VL_F_DITHER = 12
N_VIRTUAL_LOG = 13
# --- end generated ---

#: Loop-carried state (``state`` array): zeros at step 0 except ``counter`` = log_every.
STATE_NAMES = ("ddx_com_res", "ddxm_res", "dxm_res", "xm_res", "xm_int", "dxm_int",
               "Ddxm_res=DDXM_PD", "Dddxm_res=DDDXM_PD", "Fm_int", "Fm_intr", "eFm_dob",
               "eFm_dis", "dis_sum", "dis_count", "Fm_res", "Fd", "trigger", "time_c",
               "counter")
STATE_KINDS = {"trigger": "bool", "counter": "int"}
# --- generated: slots STATE_NAMES VS_ N_VIRTUAL_STATE ---
VS_DDX_COM_RES = 0
VS_DDXM_RES = 1
VS_DXM_RES = 2
VS_XM_RES = 3
VS_XM_INT = 4
VS_DXM_INT = 5
VS_DDXM_PD = 6
VS_DDDXM_PD = 7
VS_FM_INT = 8
VS_FM_INTR = 9
VS_EFM_DOB = 10
VS_EFM_DIS = 11
VS_DIS_SUM = 12
VS_DIS_COUNT = 13
VS_FM_RES = 14
VS_FD = 15
VS_TRIGGER = 16
VS_TIME_C = 17
VS_COUNTER = 18
N_VIRTUAL_STATE = 19
# --- end generated ---


@njit(**INLINE)
def virtual_force(env, delta, delta_dot):
    """Force of the rendered model (3.5 / 3.8) at penetration ``delta`` [m], rate [m/s]; N, >= 0."""
    if delta <= 0.0:
        return 0.0
    f = contact_force(int(env[VE_MODEL]), env[VE_STIFFNESS], env[VE_DAMPING], env[VE_EXPONENT],
                      delta, math.log(delta), delta_dot, env, env)
    return f if f > 0.0 else 0.0


@njit(**JIT)
def run_virtual_block(p, env, s, i0, n, log, row0, noise, table_t, table_f):
    """Advance the master against the virtual environment by ``n`` steps from step ``i0``.

    Parameters
    ----------
    p : float64[N_PARAMS]
        The closed loop's packed parameters (``core.layout.PARAM_NAMES``); SI units.
    env : float64[N_VIRTUAL_ENV]
        The rendered model and its contact position (``VE_*`` slots).
    s : float64[N_VIRTUAL_STATE]
        Loop-carried state, updated in place.
    i0, n : int
        First global step and number of steps.
    log : float64[rows, N_VIRTUAL_LOG]
        Logged rows (every ``log_every`` steps from step 0, as the listing's counter).
    row0 : int
        Next free row of ``log``.
    noise : float64[n, 1] or float64[0, 1]
        Master current noise [A].
    table_t, table_f : float64[:]
        Operator force table of the "from-file" profile.

    Returns
    -------
    int
        Next free row of ``log``.
    """
    T = p[L.P_SAMPLE_TIME]
    Mn = p[L.P_MASS]
    M = p[L.P_ACTUAL_MASS]
    kt_ratio = p[L.P_FORCE_CONSTANT_RATIO]
    Kt = p[L.P_ACTUAL_FORCE_CONSTANT]
    FMDIS = p[L.P_MASTER_DISTURBANCE]
    Kf = p[L.P_FORCE_GAIN]
    Gobs = p[L.P_DOB_CUTOFF]
    PD = p[L.P_PSEUDO_DERIVATIVE] != 0.0
    Gpd = p[L.P_DERIVATIVE_CUTOFF]
    t_id = p[L.P_IDENTIFICATION_TIME]
    id_average = p[L.P_IDENTIFICATION_MODE] != 0.0
    t_id_from = p[L.P_IDENTIFICATION_FROM]
    profile = int(p[L.P_OPERATOR_PROFILE])
    F_CMD = p[L.P_OPERATOR_FORCE]
    FSIN = p[L.P_OPERATOR_FREQUENCY]
    t_op = p[L.P_OPERATOR_START_TIME]
    ramp_time = p[L.P_OPERATOR_RAMP_TIME]
    approach = p[L.P_APPROACH_FORCE_RATIO]
    dither_amp = p[L.P_DITHER_AMPLITUDE]
    fd = p[L.P_DITHER_FREQUENCY]
    f_th = p[L.P_FORCE_THRESHOLD]
    t_arm = p[L.P_ARM_TIME]
    Fc = p[L.P_COULOMB_FRICTION]
    Bv = p[L.P_VISCOUS_FRICTION]
    ripple_amp = p[L.P_RIPPLE_AMPLITUDE]
    ripple_f = p[L.P_RIPPLE_FREQUENCY]
    q_enc = p[L.P_ENCODER_RESOLUTION]
    nonideal = p[L.P_NONIDEAL_PLANT] != 0.0
    hand_b = p[L.P_HAND_DAMPING]
    COUNT = int(p[L.P_LOG_EVERY])
    noisy = noise.shape[0] > 0
    x_c = env[VE_POSITION]

    # --- generated: load STATE_NAMES s VS_ STATE_KINDS ---
    ddx_com_res = s[VS_DDX_COM_RES]
    ddxm_res = s[VS_DDXM_RES]
    dxm_res = s[VS_DXM_RES]
    xm_res = s[VS_XM_RES]
    xm_int = s[VS_XM_INT]
    dxm_int = s[VS_DXM_INT]
    Ddxm_res = s[VS_DDXM_PD]
    Dddxm_res = s[VS_DDDXM_PD]
    Fm_int = s[VS_FM_INT]
    Fm_intr = s[VS_FM_INTR]
    eFm_dob = s[VS_EFM_DOB]
    eFm_dis = s[VS_EFM_DIS]
    dis_sum = s[VS_DIS_SUM]
    dis_count = s[VS_DIS_COUNT]
    Fm_res = s[VS_FM_RES]
    Fd = s[VS_FD]
    trigger = s[VS_TRIGGER] != 0.0
    time_c = s[VS_TIME_C]
    counter = int(s[VS_COUNTER])
    # --- end generated ---
    Ddxm_temp = 0.0
    Dddxm_temp = 0.0
    Fm = 0.0
    Fv = 0.0
    delta = 0.0
    row = row0
    # the operator's oscillators (the exact arithmetic evaluates sin/cos directly)
    rot_op = rotation(2 * PI * FSIN * T)
    rot_dither = rotation(2 * PI * fd * T)
    osc_op = OSC_UNSET
    osc_dither = OSC_UNSET
    for k in range(n):
        time = (i0 + k) * T
        # --- controller (2.7, 2.8); the virtual slave sits on the master: no differential mode
        Fm_ref = controller(Kf, 0.0, 0.0, 0.0, Mn, ddx_com_res, 0.0, 0.0, 0.0, eFm_dob, 0.0)[0]
        # --- operator force (profiles of the closed loop) ---------------------------------
        if profile == PROFILE_APPENDIX_A:
            Fm, Fd, osc_op, osc_dither = listing_operator(
                time, t_op, trigger, time_c, F_CMD, FSIN, approach, dither_amp, fd, Fd, k,
                rot_op, osc_op, rot_dither, osc_dither)
        else:
            Fm, osc_op = operator_force(profile, time, t_op, F_CMD, FSIN, ramp_time, table_t,
                                        table_f, k, rot_op, osc_op)
        if hand_b != 0.0:
            Fm -= hand_b * dxm_res
        # --- plant: the master motor ------------------------------------------------------
        Fm_tot = Fm_ref * kt_ratio + (Fm + FMDIS) + Fd
        if nonideal:
            Fm_tot += Kt * ripple_amp * math.sin(2 * PI * ripple_f * time) \
                - friction(Fc, Bv, dxm_res)
        if noisy:
            Fm_tot += Kt * noise[k, 0]
        # the closed loop's master step: plant, encoder, pseudo-derivative (without PD the
        # observers see 0, as in the closed loop)
        ddxm_temp, dxm_temp, xm_temp, xm_meas, Ddxm_temp, Dddxm_temp, xm_int, dxm_int = \
            measured_motor(Fm_tot, M, T, ddxm_res, dxm_res, xm_res, q_enc > 0.0, q_enc, PD, Gpd,
                           xm_int, dxm_int, Ddxm_temp, Dddxm_temp, Ddxm_res, Dddxm_res)
        # --- DOB and RFOB (figure 2.6) ----------------------------------------------------
        eFm_dob, Fm_int = dob(Fm_int, Fm_ref, Ddxm_temp, Mn, Gobs, T)
        if time < t_id:
            eFm_dis = eFm_dob
            if id_average and time >= t_id_from:
                dis_sum += eFm_dob
                dis_count += 1.0
        elif id_average and dis_count > 0.0:
            eFm_dis = dis_sum / dis_count
            dis_count = -dis_count
        eFm_ext, Fm_intr = rfob(Fm_intr, Fm_ref, Ddxm_temp, Mn, Gobs, T, eFm_dis)
        eFm_ext = -eFm_ext
        # --- virtual environment at the master's penetration, threshold trigger (5.1) -----
        delta = xm_meas - x_c
        Fv = virtual_force(env, delta, Ddxm_temp)
        if not trigger and threshold_crossed(time, Fv, t_arm, f_th):
            trigger = True
            time_c = time
        # --- shift registers and feedback -------------------------------------------------
        ddxm_res = ddxm_temp
        dxm_res = dxm_temp
        xm_res = xm_temp
        Fm_res = eFm_ext
        if PD:
            Ddxm_res = Ddxm_temp
            Dddxm_res = Dddxm_temp
        ddx_com_res = -Fm_res / Mn + Fv / Mn
        # --- logging (every COUNT steps from step 0) --------------------------------------
        if counter < COUNT:
            counter += 1
        else:
            if row < log.shape[0]:
                lg = log[row]
                lg[VL_TIME] = time
                lg[VL_X_MASTER] = xm_res
                lg[VL_V_MASTER] = dxm_res
                lg[VL_V_MASTER_PD] = Ddxm_res
                lg[VL_F_OPERATOR] = Fm
                lg[VL_F_MASTER_DOB] = eFm_dob
                lg[VL_F_MASTER_RFOB] = Fm_res
                lg[VL_F_VIRTUAL] = Fv
                lg[VL_PENETRATION] = delta if delta > 0.0 else 0.0
                lg[VL_CONTACT] = 1.0 if delta > 0.0 else 0.0
                lg[VL_X_CONTACT] = x_c
                lg[VL_F_MASTER_DISTURBANCE] = eFm_dis
                lg[VL_F_DITHER] = Fd
            row += 1
            counter = 1

    # --- generated: store STATE_NAMES s VS_ STATE_KINDS ---
    s[VS_DDX_COM_RES] = ddx_com_res
    s[VS_DDXM_RES] = ddxm_res
    s[VS_DXM_RES] = dxm_res
    s[VS_XM_RES] = xm_res
    s[VS_XM_INT] = xm_int
    s[VS_DXM_INT] = dxm_int
    s[VS_DDXM_PD] = Ddxm_res
    s[VS_DDDXM_PD] = Dddxm_res
    s[VS_FM_INT] = Fm_int
    s[VS_FM_INTR] = Fm_intr
    s[VS_EFM_DOB] = eFm_dob
    s[VS_EFM_DIS] = eFm_dis
    s[VS_DIS_SUM] = dis_sum
    s[VS_DIS_COUNT] = dis_count
    s[VS_FM_RES] = Fm_res
    s[VS_FD] = Fd
    s[VS_TRIGGER] = 1.0 if trigger else 0.0
    s[VS_TIME_C] = time_c
    s[VS_COUNTER] = counter
    # --- end generated ---
    return row
