"""The kernel's inputs from a scenario: the parameter array (``layout.PARAM_NAMES``), the
loop-carried state at step 0, the operator's force table and the environment law's arrays
(kernel: :mod:`palpate.core.simulation`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core import codes
from ..core.simulation import layout as L
from ..core.slots import pack
from ..scenario.build import Scenario
from ..scenario.options import IN_KERNEL_METHOD

__all__ = ["kernel_parameters", "initial_state", "piecewise_table", "operator_table",
           "environment_arrays", "PARAM_KEYS", "PARAM_CODES", "DRIVER_PARAMS"]


#: Kernel parameters copied from a scenario key (layout ``layout.PARAM_NAMES``).
PARAM_KEYS = {
    "sample_time": "simulation.sample_time", "log_every": "simulation.log_every",
    "mass": "plant.mass", "master_disturbance": "plant.master_disturbance",
    "slave_disturbance": "plant.slave_disturbance", "force_gain": "controller.force_gain",
    "position_gain": "controller.position_gain", "velocity_gain": "controller.velocity_gain",
    "acceleration_gain": "controller.acceleration_gain", "dob_cutoff": "controller.dob_cutoff",
    "rfob_cutoff": "controller.rfob_cutoff", "pseudo_derivative": "controller.pseudo_derivative",
    "derivative_cutoff": "controller.derivative_cutoff",
    "identification_time": "controller.disturbance_identification_time",
    "identification_from": "controller.disturbance_average_from",
    "operator_force": "operator.force", "operator_frequency": "operator.frequency",
    "operator_start_time": "operator.start_time", "operator_ramp_time": "operator.ramp_time",
    "approach_force_ratio": "operator.approach_force_ratio",
    "dither_amplitude": "operator.dither_amplitude",
    "dither_frequency": "operator.dither_frequency", "hand_damping": "operator.hand_damping",
    "environment_position": "environment.position", "stiffness": "environment.stiffness",
    "damping": "environment.damping", "exponent": "environment.exponent",
    "alpha1": "estimator.alpha1", "alpha2": "estimator.alpha2", "alpha3": "estimator.alpha3",
    "force_threshold": "contact.force_threshold", "arm_time": "contact.arm_time",
    "coulomb_friction": "plant.coulomb_friction", "viscous_friction": "plant.viscous_friction",
    "ripple_amplitude": "plant.ripple_amplitude", "ripple_frequency": "plant.ripple_frequency",
    "encoder_resolution": "plant.encoder_resolution",
}
#: Kernel parameters holding the code (:mod:`palpate.core.codes`) of a scenario choice.
PARAM_CODES = {
    "identification_mode": ("controller.disturbance_identification", codes.IDENTIFICATION_MODES),
    "environment_model": ("environment.model", codes.ENVIRONMENT_MODELS),
    "forgetting_law": ("estimator.forgetting", codes.FORGETTING_LAWS),
    "stage1": ("estimator.stage1", codes.STAGES), "stage2": ("estimator.stage2", codes.STAGES),
    "penetration_reference": ("estimator.penetration_reference", codes.PENETRATION_REFERENCES),
}
#: Kernel parameters the driver sets while it runs (zero at the start).
DRIVER_PARAMS = ("slave_dither_amplitude", "slave_dither_frequency", "slave_dither_start",
                 "external_contact", "countermeasure", "countermeasure_force",
                 "countermeasure_active")


def kernel_parameters(sc: Scenario) -> np.ndarray:
    """Pack a scenario into the kernel's ``params`` array (``layout.PARAM_NAMES``).

    Parameters
    ----------
    sc : Scenario
        The validated scenario (values in SI units; method names become the kernel's codes,
        :mod:`palpate.core.codes`).

    Returns
    -------
    ndarray of float64
        One value per name of ``PARAM_NAMES``, in that order.  With a library estimator
        (``estimator.method`` other than the in-kernel one) the in-loop estimator is skipped
        and its switches are frozen (constant law, fixed stages).
    """
    values = {name: sc[key] for name, key in PARAM_KEYS.items()}
    values.update({name: codes.code(table, sc[key]) for name, (key, table) in PARAM_CODES.items()})
    values.update(dict.fromkeys(DRIVER_PARAMS, 0.0))
    pl = sc.plant
    kt = pl.actual_force_constant if pl.actual_force_constant is not None else pl.force_constant
    values.update(
        actual_mass=pl.actual_mass if pl.actual_mass is not None else pl.mass,
        # exactly 1.0 for an ideal plant, so the listing's arithmetic is untouched
        force_constant_ratio=1.0 if kt == pl.force_constant else kt / pl.force_constant,
        actual_force_constant=kt,
        noise_enabled=pl.current_noise > 0 or pl.force_noise > 0,
        nonideal_plant=pl.coulomb_friction > 0 or pl.viscous_friction > 0
        or pl.ripple_amplitude > 0,
        # "piecewise" runs as the kernel's table profile (see operator_table)
        operator_profile=codes.PROFILE_FROM_FILE if sc.operator.profile == "piecewise"
        else codes.code(codes.OPERATOR_PROFILES, sc.operator.profile),
        # library methods take the force in palpate.simulation.online
        force_signal=codes.code(codes.FORCE_SIGNALS, sc.estimator.force_signal)
        if sc.estimator.method == IN_KERNEL_METHOD else 0,
        identification_hold=sc.controller.hold_during_identification,
        library_estimator=sc.estimator.method != IN_KERNEL_METHOD)
    if sc.estimator.method != IN_KERNEL_METHOD:
        # a library estimator (palpate.simulation.online) replaces the in-loop one, whose outputs
        # never feed back: the kernel skips it (library_estimator), so its slots stay at their
        # start and cannot show a divergence of an estimator nobody uses; its switches are frozen
        # at the smallest code (fixed stages, constant law), one compiled kernel serving every
        # library configuration
        values.update(forgetting_law=codes.FF_CONSTANT, stage1=codes.STAGE_FIXED,
                      stage2=codes.STAGE_FIXED)
    return pack(L.PARAM_NAMES, **values)


def initial_state(sc: Scenario) -> np.ndarray:
    """The kernel's loop-carried state at step 0 (the listing's initialisers).

    Parameters
    ----------
    sc : Scenario
        The validated scenario: its ``estimator.*`` initial values (exponent, forgetting
        factor, stiffness [N/m^n], damping [N s/m^(n+1)], covariances) and
        ``simulation.log_every``.

    Returns
    -------
    ndarray of float64, shape (STATE_SIZE,)
        The loop state (zeros but the estimator's initial values and the log counter) and
        the divergence flag past it.
    """
    from ..core.simulation.closed_loop.divergence import STATE_SIZE
    s = np.zeros(STATE_SIZE)  # the loop state and the divergence flag past it
    est = sc.estimator
    s[L.S_EN] = est.initial_exponent
    s[L.S_BETA] = est.forgetting_factor
    s[L.S_EK] = est.initial_stiffness
    s[L.S_ELAMBDA] = est.initial_damping
    s[L.S_R11] = est.initial_covariance
    s[L.S_R22] = est.initial_covariance
    s[L.S_R] = est.exponent_initial_covariance
    s[L.S_COUNTER] = sc.simulation.log_every
    return s


def piecewise_table(segments, sample_time, end_time):
    """The interpolation table ``(t, F)`` of a piecewise operator profile, time from the
    profile's start [s], sampled at ``sample_time`` so that the kernel's linear interpolation
    is exact on the loop's sample instants.

    Segments (``operator.segments``): "constant" holds ``force``; "sine" is
    ``force + amplitude sin(2 pi frequency (t - t_start))``; "ramp" goes linearly from the
    previous segment's last value to ``force``.  The last segment without a duration runs to
    ``end_time``.
    """
    ts, fs = [], []
    t0, last = 0.0, 0.0
    for i, seg in enumerate(segments):
        dur = seg["duration"] if seg["duration"] is not None else max(end_time - t0, sample_time)
        n = max(int(round(dur / sample_time)), 1)
        u = np.arange(n + (1 if i == len(segments) - 1 else 0)) * sample_time
        if seg["shape"] == "constant":
            f = np.full(u.shape, seg["force"])
        elif seg["shape"] == "sine":
            f = seg["force"] + seg["amplitude"] * np.sin(2.0 * np.pi * seg["frequency"] * u)
        else:
            f = last + (seg["force"] - last) * np.minimum(u / dur, 1.0)
        ts.append(t0 + u)
        fs.append(f)
        last = seg["force"] if seg["shape"] != "sine" else \
            seg["force"] + seg["amplitude"] * np.sin(2.0 * np.pi * seg["frequency"] * dur)
        t0 += n * sample_time
    return np.concatenate(ts), np.concatenate(fs)


def operator_table(sc: Scenario):
    """The operator's force table ``(t, F)`` that the kernel interpolates: the piecewise
    profile sampled (:func:`piecewise_table`), the ``operator.file`` CSV of a "from-file"
    profile (time [s] from ``operator.start_time``, force [N]; relative to the scenario's
    directory), or one zero sample for the other profiles."""
    op = sc.operator
    if op.profile == "piecewise":
        T = sc.simulation.sample_time
        return piecewise_table(op.segments, T, sc.simulation.steps * T - op.start_time)
    if op.profile != "from-file":
        return np.zeros(1), np.zeros(1)
    from ..recordings.io import read_force_profile
    path = Path(op.file)
    if not path.is_absolute() and sc.base_dir is not None:
        path = sc.base_dir / path
    return read_force_profile(path)


def environment_arrays(sc: Scenario):
    """Parameters and state of the elasto-plastic law (zeros for KV and HC).

    Returns
    -------
    params : ndarray (EP_NPARAMS,)
        :meth:`palpate.models.ElastoPlastic.params` of the scenario's environment.
    state : ndarray (EP_NSTATE,)
        Its state at step 0 (zeros).
    """
    from ..core.models import elastoplastic as E
    from ..scenario.options import environment_from_scenario
    model = environment_from_scenario(sc)
    if model is None:
        return np.zeros(E.EP_NPARAMS), np.zeros(E.EP_NSTATE)
    return model.params(), np.zeros(E.EP_NSTATE)
