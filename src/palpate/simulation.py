"""``simulate(scenario) -> Run``: the closed loop of chapter 2 driven from a scenario.

The numba kernel :func:`palpate.core.simulator.run_block` advances the loop by blocks; this
module packs the scenario into the kernel's parameter array, runs the blocks (with a progress
bar on a terminal), and turns the logged rows into signals and a summary.
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
import time as _time
from pathlib import Path

import numpy as np

from .core import codes as C
from .core import layout as L
from .errors import DivergenceError, PalpateInputError
from .online import BLOCK_STEPS as ONLINE_BLOCK_STEPS, OPEN_BLOCK_STEPS as ONLINE_OPEN_BLOCK_STEPS
from .online import OnlinePipeline
from .options import IN_KERNEL_METHOD
from .scenario import Scenario, load_scenario

__all__ = ["simulate", "Run", "kernel_parameters", "initial_state", "memory_budget", "log_bytes"]

#: Steps per kernel call: long enough to amortise the call, short enough for a progress bar.
BLOCK_STEPS = 1_000_000
#: Steps per kernel call when the log is streamed: one block of rows is all that is held.
STREAM_BLOCK_STEPS = 100_000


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
        # a library estimator replaces the in-loop one's outputs, which never feed back: one
        # compiled kernel serves every library configuration
        p[L.P_FORGETTING_LAW] = C.FF_ERROR
        p[L.P_STAGE1] = p[L.P_STAGE2] = C.STAGE_STANDARD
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
    from .core.simulator.divergence import STATE_SIZE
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
    diverged : dict or None
        ``{"time", "step", "signal"}`` of the first non-finite or absurd value when the loop
        diverged (the signals stop just before it), else None.
    """

    scenario: Scenario
    signals: dict
    summary: dict
    elapsed: float = 0.0
    diverged: dict | None = None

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


def memory_budget() -> int:
    """Default memory budget of a run held in memory: half the available RAM (bytes)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024 // 2
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError, AttributeError):
        return 2**62


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024.0


def log_bytes(sc: Scenario) -> int:
    """Bytes of the logged signals of a run held in memory."""
    rows = (sc.simulation.steps - 1) // sc.simulation.log_every + 1
    return rows * L.N_LOG * 8


def simulate(scenario: Scenario | str | Path = "appendix-a", *, progress: bool | None = None,
             strict: bool = False, sink=None, keep_signals: bool | None = None,
             max_memory: int | None = None, **overrides) -> Run:
    """Simulate the bilateral system on a scenario.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A scenario, a preset name or a TOML file.
    progress : bool, optional
        Show a progress bar on stderr (default: only when stderr is a terminal and the run
        takes more than about 2 s).
    strict : bool
        Raise :class:`~palpate.errors.DivergenceError` (with the run) when the loop diverges;
        by default the run is returned with ``run.diverged`` set.
    sink : callable, optional
        ``sink(chunk)`` receives the logged rows block by block (``{name: array}``, e.g.
        :meth:`palpate.io.SignalWriter.write`), so that a run of any length needs bounded
        memory.
    keep_signals : bool, optional
        Keep the signals in ``run.signals`` (default: True without ``sink``, False with it).
    max_memory : int, optional
        Budget in bytes for the signals held in memory (default: half the available RAM);
        a run needing more is refused before it starts (PalpateInputError naming the size).
    **overrides
        ``section__key=value`` overrides, as in :func:`~palpate.scenario.load_scenario`.

    Returns
    -------
    Run
    """
    from .core.simulator import run_block
    from .core.simulator.divergence import STATE_LIMIT, diverged_slot

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, **overrides)
    elif overrides:
        scenario = scenario.with_overrides(**overrides)
    sc = scenario
    keep = sink is None if keep_signals is None else bool(keep_signals)
    steps = sc.simulation.steps
    count = sc.simulation.log_every
    rows = (steps - 1) // count + 1
    if keep:
        budget = memory_budget() if max_memory is None else int(max_memory)
        need = log_bytes(sc)
        if need > budget:
            raise PalpateInputError(
                f"simulation.steps={steps}: the log of {rows} rows needs {_size(need)} of memory, "
                f"more than the budget of {_size(budget)}"
                + (" (half the available RAM)" if max_memory is None else "")
                + "; stream it to a file (palpate simulate -o RUN.parquet, or sink=), raise "
                "simulation.log_every, or raise the budget (--max-memory / max_memory=)")
    p = kernel_parameters(sc)
    s = initial_state(sc)
    env_p, env_s = _environment_arrays(sc)
    table_t, table_f = _operator_table(sc)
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
    whole = keep and sink is None
    if not whole:
        block = min(block, STREAM_BLOCK_STEPS)
    trace = np.empty((block if online.active else 0, L.N_TRACE))
    # the whole log at once (in memory), or one block of rows reused (streamed)
    log = np.empty((rows if whole else (block - 1) // count + 2, L.N_LOG))
    acc = _SummaryAccumulator(sc)
    kept: list[np.ndarray] = []
    bar = _Progress(steps, progress)
    row = 0            # next free row of ``log``
    base = 0           # global index of log row 0
    diverged = None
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
        first = row
        try:
            row = run_block(p, s, i0, n, log, row, noise, table_t, table_f, tr, env_p, env_s)
            slot = diverged_slot(s)
        except ZeroDivisionError:
            # numba's Python error model: a division by zero in the loop (where the C listing
            # would go on with inf): a divergence; the rows logged so far are kept
            row = first + _rows_logged(log, first, base, count, sc.simulation.sample_time,
                                       min(log.shape[0] - first, n // count + 1))
            slot = -1
        if slot is None and online.active:
            online.process(i0, n, tr, log, s, row_base=base)
        bar.update(n)
        if slot is not None:
            rows_blk = log[first:row]
            bad = ~(np.abs(rows_blk) < STATE_LIMIT)
            bad_rows = np.flatnonzero(bad.any(axis=1))
            if bad_rows.size:
                r = int(bad_rows[0])
                col = int(np.flatnonzero(bad[r])[0])
                step = (base + first + r) * count
                diverged = {"time": step * sc.simulation.sample_time, "step": step,
                            "signal": L.LOG_NAMES[col]}
                row = first + r
            elif slot < 0:  # a division by zero after the last logged row
                step = (base + row) * count
                diverged = {"time": step * sc.simulation.sample_time, "step": step,
                            "signal": "division by zero"}
            else:  # only the state shows it, at the end of the block
                step = i0 + n - 1
                diverged = {"time": step * sc.simulation.sample_time, "step": step,
                            "signal": L.STATE_NAMES[slot]}
        if not whole:
            chunk = {name: log[:row, j] for j, name in enumerate(L.LOG_NAMES)}
            acc.feed(chunk, s)
            if sink is not None:
                sink(chunk)
            if keep:
                kept.append(log[:row].copy())
            base += row
            row = 0
        if diverged is not None:
            break
    elapsed = _time.perf_counter() - t0
    bar.close()
    if whole:
        signals = {name: log[:row, j] for j, name in enumerate(L.LOG_NAMES)}
        acc.feed(signals, s)
    elif keep:
        full = np.concatenate(kept) if kept else np.empty((0, L.N_LOG))
        signals = {name: full[:, j] for j, name in enumerate(L.LOG_NAMES)}
    else:
        signals = {}
    summary = acc.result(s, diverged)
    online.summarize(summary, s)
    if sc.environment.model == "elasto-plastic":
        from .core import elastoplastic as E
        summary["environment"] = {"permanent_set": _clean(env_s[E.EP_S_SET]),
                                  "max_penetration": _clean(env_s[E.EP_S_DMAX]),
                                  "yielded": bool(env_s[E.EP_S_YIELDED]),
                                  "ruptured": bool(env_s[E.EP_S_RUPTURED])}
    if diverged is not None:
        summary["diverged"] = diverged
        for key in summary["estimator"]["converge_time_2pct"]:
            summary["estimator"]["converge_time_2pct"][key] = None
    run = Run(scenario=sc, signals=signals, summary=summary, elapsed=elapsed, diverged=diverged)
    if diverged is not None and strict:
        raise DivergenceError(run)
    return run


def _rows_logged(log, first, base, count, T, m):
    """How many rows from ``log[first]`` a kernel call wrote before it raised: the rows whose
    time is exactly the kernel's ``i * T`` of their step."""
    if m <= 0:
        return 0
    steps = (base + first + np.arange(m)) * count
    ok = log[first:first + m, L.L_TIME] == steps * T
    return int(m if ok.all() else np.flatnonzero(~ok)[0])


def _environment_arrays(sc: Scenario):
    """Parameters and state of the elasto-plastic law (zeros for KV and HC)."""
    from .core import elastoplastic as E
    from .options import environment_from_scenario
    model = environment_from_scenario(sc)
    if model is None:
        return np.zeros(E.EP_NPARAMS), np.zeros(E.EP_NSTATE)
    return model.params(), np.zeros(E.EP_NSTATE)


class _Convergence:
    """First time after which an estimate stays within ``tol`` (relative) of the truth, fed
    chunk by chunk; a non-finite estimate is never within it."""

    def __init__(self, truth, tol=0.02):
        self.truth, self.tol = truth, tol
        self.value = None
        self.seen = False

    def feed(self, t, est):
        if self.truth == 0 or len(t) == 0:
            return
        bad = ~(np.abs(est - self.truth) <= self.tol * abs(self.truth))
        if bad.any():
            last = np.flatnonzero(bad)[-1]
            self.value = None if last == len(t) - 1 else float(t[last + 1])
        elif not self.seen or self.value is None:
            self.value = float(t[0])
        self.seen = True


def _converge_time(t, est, truth, tol=0.02):
    """First time after which ``est`` stays within ``tol`` (relative) of ``truth`` (None if it
    never settles there, or is not finite at the end)."""
    c = _Convergence(truth, tol)
    c.feed(t, est)
    return c.value


def _clean(x):
    x = float(x)
    return x if math.isfinite(x) else None


class _Stats:
    """RMS and maximum absolute value, fed chunk by chunk."""

    def __init__(self):
        self.sum2, self.max, self.n = 0.0, 0.0, 0

    def feed(self, x):
        if len(x):
            self.sum2 += float(np.sum(x * x))
            self.max = max(self.max, float(np.max(np.abs(x))))
            self.n += len(x)

    def result(self):
        if self.n == 0:
            return {"rms": None, "max_abs": None}
        return {"rms": _clean(math.sqrt(self.sum2 / self.n)), "max_abs": _clean(self.max)}


class _SummaryAccumulator:
    """The JSON summary of a run, from its logged rows fed block by block."""

    _COLUMNS = (("stiffness", "k_hat"), ("damping", "lambda_hat"), ("exponent", "n_hat"))

    def __init__(self, sc: Scenario):
        self.sc = sc
        env = sc.environment
        self.truth = {"stiffness": env.stiffness, "damping": env.damping,
                      "exponent": env.exponent if env.model == "hunt-crossley" else 1.0}
        self.conv = {key: _Convergence(self.truth[key]) for key, _ in self._COLUMNS}
        self.tracking, self.transparency = _Stats(), _Stats()
        self.final_err = float("nan")

    def feed(self, sig: dict, state: np.ndarray) -> None:
        t = sig["time"]
        if len(t) == 0:
            return
        if state[L.S_TRIGGER] != 0.0:
            after = t >= state[L.S_TIME_C]
            for key, col in self._COLUMNS:
                self.conv[key].feed(t[after], sig[col][after])
        settled = t >= self.sc.simulation.transient_time
        self.tracking.feed(sig["x_master"][settled] - sig["x_slave"][settled])
        self.transparency.feed(sig["f_operator"][settled] - sig["f_contact"][settled])
        self.final_err = sig["f_error"][-1]

    def result(self, state: np.ndarray, diverged=None) -> dict:
        sc, env = self.sc, self.sc.environment
        triggered = state[L.S_TRIGGER] != 0.0
        estimate = {"stiffness": _clean(state[L.S_EK]), "damping": _clean(state[L.S_ELAMBDA]),
                    "exponent": _clean(state[L.S_EN])}
        conv = {}
        if triggered:
            conv = {key: (None if diverged else self.conv[key].value) for key, _ in self._COLUMNS}
        contact_time = _clean(state[L.S_TIME_C]) if triggered else None
        position = _clean(state[L.S_EX_ENV]) if triggered else None
        contact = {"method": sc.contact.method, "time": contact_time, "position": position}
        if position is not None:
            contact["position_error"] = position - env.position
        return {
            "scenario": sc.name,
            "steps": sc.simulation.steps,
            "sample_time": sc.simulation.sample_time,
            "contact": contact,
            "estimate": estimate,
            "estimator": {"method": sc.estimator.method, "truth": self.truth,
                          "converge_time_2pct": conv, "final_force_error": _clean(self.final_err),
                          "final_beta": _clean(state[L.S_BETA])},
            "events": [],
            "disturbance": {"master": _clean(state[L.S_EFM_DIS]),
                            "slave": _clean(state[L.S_EFS_DIS])},
            "tracking_error": self.tracking.result(),
            "force_error": self.transparency.result(),
        }


def summarize(sc: Scenario, sig: dict, state: np.ndarray) -> dict:
    """The JSON summary of a run (docs/contracts.md, command line)."""
    acc = _SummaryAccumulator(sc)
    acc.feed(sig, state)
    return acc.result(state)
