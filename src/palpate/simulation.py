"""``simulate(scenario) -> Run``: the closed loop of chapter 2 driven from a scenario.

The numba kernel :func:`palpate.core.simulator.run_block` advances the loop by blocks; this
module packs the scenario into the kernel's parameter array, runs the blocks (with a progress
bar on a terminal), and turns the logged rows into signals and a summary.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time as _time
from pathlib import Path

import numpy as np

from .core import codes as C
from .core import layout as L
from .errors import ScenarioError
from .online import BLOCK_STEPS as ONLINE_BLOCK_STEPS, OPEN_BLOCK_STEPS as ONLINE_OPEN_BLOCK_STEPS
from .online import OnlinePipeline
from .options import IN_KERNEL_METHOD
from .scenario import Scenario, load_scenario

__all__ = ["simulate", "Run", "kernel_parameters", "initial_state"]

#: Steps per kernel call: long enough to amortise the call, short enough for a progress bar.
BLOCK_STEPS = 1_000_000


def kernel_parameters(sc: Scenario) -> np.ndarray:
    """Pack a scenario into the kernel's ``params`` array (``layout.PARAM_NAMES``)."""
    p = np.zeros(L.N_PARAMS)
    pl, ct, op, env, est, con = sc.plant, sc.controller, sc.operator, sc.environment, \
        sc.estimator, sc.contact
    p[L.P_SAMPLE_TIME] = sc.simulation.sample_time
    p[L.P_LOG_EVERY] = sc.simulation.log_every
    p[L.P_MASS] = pl.mass
    p[L.P_ACTUAL_MASS] = pl.actual_mass if pl.actual_mass is not None else pl.mass
    kt = pl.actual_force_constant if pl.actual_force_constant is not None else pl.force_constant
    # exactly 1.0 for an ideal plant, so the listing's arithmetic is untouched
    p[L.P_FORCE_CONSTANT_RATIO] = 1.0 if kt == pl.force_constant else kt / pl.force_constant
    p[L.P_ACTUAL_FORCE_CONSTANT] = kt
    p[L.P_MASTER_DISTURBANCE] = pl.master_disturbance
    p[L.P_SLAVE_DISTURBANCE] = pl.slave_disturbance
    p[L.P_FORCE_GAIN] = ct.force_gain
    p[L.P_POSITION_GAIN] = ct.position_gain
    p[L.P_VELOCITY_GAIN] = ct.velocity_gain
    p[L.P_ACCELERATION_GAIN] = ct.acceleration_gain
    p[L.P_DOB_CUTOFF] = ct.dob_cutoff
    p[L.P_RFOB_CUTOFF] = ct.rfob_cutoff
    p[L.P_PSEUDO_DERIVATIVE] = float(ct.pseudo_derivative)
    p[L.P_DERIVATIVE_CUTOFF] = ct.derivative_cutoff
    p[L.P_IDENTIFICATION_TIME] = ct.disturbance_identification_time
    p[L.P_IDENTIFICATION_MODE] = C.code(C.IDENTIFICATION_MODES, ct.disturbance_identification)
    p[L.P_IDENTIFICATION_FROM] = ct.disturbance_average_from
    p[L.P_OPERATOR_PROFILE] = C.code(C.OPERATOR_PROFILES, op.profile)
    p[L.P_OPERATOR_FORCE] = op.force
    p[L.P_OPERATOR_FREQUENCY] = op.frequency
    p[L.P_OPERATOR_START_TIME] = op.start_time
    p[L.P_OPERATOR_RAMP_TIME] = op.ramp_time
    p[L.P_APPROACH_FORCE_RATIO] = op.approach_force_ratio
    p[L.P_DITHER_AMPLITUDE] = op.dither_amplitude
    p[L.P_DITHER_FREQUENCY] = op.dither_frequency
    p[L.P_HAND_DAMPING] = op.hand_damping
    p[L.P_ENVIRONMENT_MODEL] = C.code(C.ENVIRONMENT_MODELS, env.model)
    p[L.P_ENVIRONMENT_POSITION] = env.position
    p[L.P_STIFFNESS] = env.stiffness
    p[L.P_DAMPING] = env.damping
    p[L.P_EXPONENT] = env.exponent
    p[L.P_FORGETTING_LAW] = C.code(C.FORGETTING_LAWS, est.forgetting)
    p[L.P_ALPHA1] = est.alpha1
    p[L.P_ALPHA2] = est.alpha2
    p[L.P_ALPHA3] = est.alpha3
    p[L.P_STAGE1] = C.code(C.STAGES, est.stage1)
    p[L.P_STAGE2] = C.code(C.STAGES, est.stage2)
    if est.method != IN_KERNEL_METHOD:
        # a library estimator replaces the in-loop one's outputs, which never feed back: the
        # in-loop estimator is compiled out (fixed stages, constant law), one compiled kernel
        # serves every library configuration
        p[L.P_FORGETTING_LAW] = C.FF_CONSTANT
        p[L.P_STAGE1] = p[L.P_STAGE2] = C.STAGE_FIXED
    p[L.P_PENETRATION_REFERENCE] = C.code(C.PENETRATION_REFERENCES, est.penetration_reference)
    p[L.P_FORCE_THRESHOLD] = con.force_threshold
    p[L.P_ARM_TIME] = con.arm_time
    p[L.P_COULOMB_FRICTION] = pl.coulomb_friction
    p[L.P_VISCOUS_FRICTION] = pl.viscous_friction
    p[L.P_RIPPLE_AMPLITUDE] = pl.ripple_amplitude
    p[L.P_RIPPLE_FREQUENCY] = pl.ripple_frequency
    p[L.P_ENCODER_RESOLUTION] = pl.encoder_resolution
    p[L.P_NOISE_ENABLED] = float(pl.current_noise > 0 or pl.force_noise > 0)
    p[L.P_NONIDEAL_PLANT] = float(pl.coulomb_friction > 0 or pl.viscous_friction > 0
                                  or pl.ripple_amplitude > 0)
    return p


def initial_state(sc: Scenario) -> np.ndarray:
    """The kernel's loop-carried state at step 0 (the listing's initialisers)."""
    s = np.zeros(L.N_STATE)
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


def _operator_table(sc: Scenario):
    op = sc.operator
    if op.profile != "from-file":
        return np.zeros(1), np.zeros(1)
    from .io import read_force_profile
    path = Path(op.file)
    if not path.is_absolute() and sc.base_dir is not None:
        path = sc.base_dir / path
    return read_force_profile(path)


@dataclasses.dataclass
class Run:
    """Result of :func:`simulate`.

    Attributes
    ----------
    scenario : Scenario
    signals : dict of str to ndarray
        The logged columns of docs/contracts.md (signals; then extra columns), one row every
        ``simulation.log_every`` steps from step 0; SI units.
    summary : dict
        JSON-ready summary: scenario, steps, contact, estimate, events, tracking, ...
    elapsed : float
        Wall time of the kernel calls [s].
    """

    scenario: Scenario
    signals: dict
    summary: dict
    elapsed: float = 0.0

    def plot(self, kind: str = "overview", ax=None):
        """Plot the run (see :mod:`palpate.plots`)."""
        from . import plots
        return plots.plot_run(self, kind=kind, ax=ax)


class _Progress:
    """A tqdm bar on stderr, shown only on a terminal and only for runs longer than ~2 s."""

    def __init__(self, total: int, enabled: bool | None):
        self.total = total
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.bar = None
        self.t0 = _time.perf_counter()
        self.done = 0

    def update(self, n: int):
        self.done += n
        if not self.enabled:
            return
        if self.bar is None:
            elapsed = _time.perf_counter() - self.t0
            if elapsed * self.total / max(self.done, 1) < 2.0:
                return
            from tqdm import tqdm
            self.bar = tqdm(total=self.total, initial=self.done - n, unit="step",
                            unit_scale=True, file=sys.stderr, desc="simulate")
        self.bar.update(n)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def simulate(scenario: Scenario | str | Path = "appendix-a", *, progress: bool | None = None,
             **overrides) -> Run:
    """Simulate the bilateral system on a scenario.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A scenario, a preset name or a TOML file.
    progress : bool, optional
        Show a progress bar on stderr (default: only when stderr is a terminal and the run
        takes more than about 2 s).
    **overrides
        ``section__key=value`` overrides, as in :func:`~palpate.scenario.load_scenario`.

    Returns
    -------
    Run
    """
    from .core.simulator import run_block

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, **overrides)
    elif overrides:
        scenario = scenario.with_overrides(**overrides)
    sc = scenario
    steps = sc.simulation.steps
    count = sc.simulation.log_every
    p = kernel_parameters(sc)
    s = initial_state(sc)
    env_p, env_s = _environment_arrays(sc)
    table_t, table_f = _operator_table(sc)
    rows = (steps - 1) // count + 1
    log = np.empty((rows, L.N_LOG))
    rng = np.random.default_rng(sc.simulation.seed)
    noisy = p[L.P_NOISE_ENABLED] != 0.0
    online = OnlinePipeline(sc, p)
    if sc.contact.method == "dither":
        c = sc.contact
        p[L.P_EXTERNAL_CONTACT] = 1.0
        p[L.P_SLAVE_DITHER_AMPLITUDE] = c.dither_amplitude
        p[L.P_SLAVE_DITHER_FREQUENCY] = c.dither_frequency
        p[L.P_SLAVE_DITHER_START] = c.dither_start
    block = (ONLINE_BLOCK_STEPS if online.feeds_back else ONLINE_OPEN_BLOCK_STEPS) \
        if online.active else BLOCK_STEPS
    trace = np.empty((block if online.active else 0, L.N_TRACE))
    bar = _Progress(steps, progress)
    row = 0
    t0 = _time.perf_counter()
    for i0 in range(0, steps, block):
        n = min(block, steps - i0)
        if noisy:
            noise = rng.standard_normal((n, 3))
            noise[:, 0:2] *= sc.plant.current_noise
            noise[:, 2] *= sc.plant.force_noise
        else:
            noise = np.empty((0, 3))
        tr = trace[:n] if online.active else trace
        row = run_block(p, s, i0, n, log, row, noise, table_t, table_f, tr, env_p, env_s,
                        kernel=sc.simulation.kernel)
        if online.active:
            online.process(i0, n, tr, log, s)
        bar.update(n)
    elapsed = _time.perf_counter() - t0
    bar.close()
    signals = {name: log[:row, j] for j, name in enumerate(L.LOG_NAMES)}
    summary = summarize(sc, signals, s)
    online.summarize(summary, s)
    if sc.environment.model == "elasto-plastic":
        from .core import elastoplastic as E
        summary["environment"] = {"permanent_set": float(env_s[E.EP_S_SET]),
                                  "max_penetration": float(env_s[E.EP_S_DMAX]),
                                  "yielded": bool(env_s[E.EP_S_YIELDED]),
                                  "ruptured": bool(env_s[E.EP_S_RUPTURED])}
    return Run(scenario=sc, signals=signals, summary=summary, elapsed=elapsed)


def _environment_arrays(sc: Scenario):
    """Parameters and state of the elasto-plastic law (zeros for KV and HC)."""
    from .core import elastoplastic as E
    if sc.environment.model != "elasto-plastic":
        return np.zeros(E.EP_NPARAMS), np.zeros(E.EP_NSTATE)
    from .models import ElastoPlastic
    env = sc.environment
    try:
        model = ElastoPlastic(stiffness=env.stiffness, damping=env.damping,
                              exponent=env.exponent,
                              damping_model=env.elastic_model,
                              yield_force=env.yield_force, yield_depth=env.yield_depth,
                              hardening=env.hardening, ultimate_depth=env.ultimate_depth,
                              ultimate_force=env.ultimate_force,
                              residual_force=env.residual_force,
                              softening_length=env.softening_length)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"environment (elasto-plastic): {exc}") from None
    return model.params(), np.zeros(E.EP_NSTATE)


def _converge_time(t, est, truth, tol=0.02):
    """First time after which ``est`` stays within ``tol`` (relative) of ``truth``."""
    if truth == 0 or len(t) == 0:
        return None
    bad = np.abs(est - truth) > tol * abs(truth)
    if not bad.any():
        return float(t[0])
    last = np.flatnonzero(bad)[-1]
    return None if last == len(t) - 1 else float(t[last + 1])


def _clean(x):
    x = float(x)
    return x if math.isfinite(x) else None


def summarize(sc: Scenario, sig: dict, state: np.ndarray) -> dict:
    """The JSON summary of a run (docs/contracts.md, command line)."""
    t = sig["time"]
    triggered = state[L.S_TRIGGER] != 0.0
    env = sc.environment
    truth = {"stiffness": env.stiffness, "damping": env.damping,
             "exponent": env.exponent if env.model == "hunt-crossley" else 1.0}
    estimate = {"stiffness": _clean(state[L.S_EK]), "damping": _clean(state[L.S_ELAMBDA]),
                "exponent": _clean(state[L.S_EN])}
    conv = {}
    if triggered:
        after = t >= state[L.S_TIME_C]
        for key, col in (("stiffness", "k_hat"), ("damping", "lambda_hat"),
                         ("exponent", "n_hat")):
            conv[key] = _converge_time(t[after], sig[col][after], truth[key])
    settled = t >= sc.simulation.transient_time
    tracking = sig["x_master"][settled] - sig["x_slave"][settled]
    transparency = sig["f_operator"][settled] - sig["f_contact"][settled]

    def stats(x):
        if len(x) == 0:
            return {"rms": None, "max_abs": None}
        return {"rms": _clean(np.sqrt(np.mean(x * x))), "max_abs": _clean(np.max(np.abs(x)))}

    contact_time = _clean(state[L.S_TIME_C]) if triggered else None
    position = _clean(state[L.S_EX_ENV]) if triggered else None
    contact = {"method": sc.contact.method, "time": contact_time, "position": position}
    if position is not None:
        contact["position_error"] = position - env.position
    final_err = sig["f_error"][-1] if len(t) else float("nan")
    return {
        "scenario": sc.name,
        "steps": sc.simulation.steps,
        "sample_time": sc.simulation.sample_time,
        "contact": contact,
        "estimate": estimate,
        "estimator": {"method": sc.estimator.method, "truth": truth,
                      "converge_time_2pct": conv, "final_force_error": _clean(final_err),
                      "final_beta": _clean(state[L.S_BETA])},
        "events": [],
        "disturbance": {"master": _clean(state[L.S_EFM_DIS]),
                        "slave": _clean(state[L.S_EFS_DIS])},
        "tracking_error": stats(tracking),
        "force_error": stats(transparency),
    }
