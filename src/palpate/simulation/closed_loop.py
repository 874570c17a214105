"""``simulate(scenario) -> Run``: the closed loop of chapter 2 driven from a scenario.

The numba kernel :func:`palpate.core.simulation.closed_loop.run_block` advances the loop by blocks;
this module packs the scenario into the kernel's parameter array, runs the blocks (with a progress
bar on a terminal), and turns the logged rows into signals and a summary.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import sys
import time as _time
from pathlib import Path

import numpy as np

from ..core import codes as C
from ..core.simulation import layout as L
from ..core.slots import pack
from ..errors import DivergenceError, PalpateInputError, ScenarioError
from .online import OPEN_BLOCK_STEPS as ONLINE_OPEN_BLOCK_STEPS
from .online import OnlinePipeline
from ..scenario.options import IN_KERNEL_METHOD
from ..scenario.schema import Scenario, load_scenario

__all__ = ["simulate", "Run", "kernel_parameters", "initial_state", "memory_budget", "log_bytes"]

#: Steps per kernel call: long enough to amortise the call, short enough for a progress bar.
BLOCK_STEPS = 1_000_000
#: Steps per kernel call when the log is streamed: one block of rows is all that is held.
STREAM_BLOCK_STEPS = 100_000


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
    "identification_mode": ("controller.disturbance_identification", C.IDENTIFICATION_MODES),
    "environment_model": ("environment.model", C.ENVIRONMENT_MODELS),
    "forgetting_law": ("estimator.forgetting", C.FORGETTING_LAWS),
    "stage1": ("estimator.stage1", C.STAGES), "stage2": ("estimator.stage2", C.STAGES),
    "penetration_reference": ("estimator.penetration_reference", C.PENETRATION_REFERENCES),
}
#: Kernel parameters the driver sets while it runs (zero at the start).
DRIVER_PARAMS = ("slave_dither_amplitude", "slave_dither_frequency", "slave_dither_start",
                 "external_contact", "countermeasure", "countermeasure_force",
                 "countermeasure_active")


def kernel_parameters(sc: Scenario) -> np.ndarray:
    """Pack a scenario into the kernel's ``params`` array (``layout.PARAM_NAMES``)."""
    values = {name: sc[key] for name, key in PARAM_KEYS.items()}
    values.update({name: C.code(table, sc[key]) for name, (key, table) in PARAM_CODES.items()})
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
        # "piecewise" runs as the kernel's table profile (see _operator_table)
        operator_profile=C.PROFILE_FROM_FILE if sc.operator.profile == "piecewise"
        else C.code(C.OPERATOR_PROFILES, sc.operator.profile),
        # library methods take the force in palpate.simulation.online
        force_signal=C.code(C.FORCE_SIGNALS, sc.estimator.force_signal)
        if sc.estimator.method == IN_KERNEL_METHOD else 0,
        identification_hold=sc.controller.hold_during_identification,
        library_estimator=sc.estimator.method != IN_KERNEL_METHOD)
    if sc.estimator.method != IN_KERNEL_METHOD:
        # a library estimator (palpate.simulation.online) replaces the in-loop one, whose outputs
        # never feed back: the kernel skips it (library_estimator), so its slots stay at their
        # start and cannot show a divergence of an estimator nobody uses; its switches are frozen
        # at the smallest code (fixed stages, constant law), one compiled kernel serving every
        # library configuration
        values.update(forgetting_law=C.FF_CONSTANT, stage1=C.STAGE_FIXED,
                      stage2=C.STAGE_FIXED)
    return pack(L.PARAM_NAMES, **values)


def initial_state(sc: Scenario) -> np.ndarray:
    """The kernel's loop-carried state at step 0 (the listing's initialisers)."""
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


def _operator_table(sc: Scenario):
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
        from .. import plots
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
        :meth:`palpate.recordings.io.SignalWriter.write`), so that a run of any length needs
        bounded memory.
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
    from ..core.simulation.closed_loop import run_block
    from ..core.simulation.closed_loop.divergence import STATE_LIMIT, diverged_slot
    from ..core.numba_fastpaths import compiling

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
    if online.contact is not None:  # a detector beside the loop decides the contact
        p[L.P_EXTERNAL_CONTACT] = 1.0
        if online.contact.excitation is not None:  # (5.1) on the slave's current reference
            (p[L.P_SLAVE_DITHER_AMPLITUDE], p[L.P_SLAVE_DITHER_FREQUENCY],
             p[L.P_SLAVE_DITHER_START]) = online.contact.excitation
    # the largest block: short ones while a decision beside the loop may still reach it
    # (online.block_steps), long ones after
    capacity = ONLINE_OPEN_BLOCK_STEPS if online.active else BLOCK_STEPS
    whole = keep and sink is None
    if not whole:
        capacity = min(capacity, STREAM_BLOCK_STEPS)
    trace = np.empty((capacity if online.active else 0, L.N_TRACE))
    # the whole log at once (in memory), or one block of rows reused (streamed)
    log = np.empty((rows if whole else (capacity - 1) // count + 2, L.N_LOG))
    if online.active:
        _compile_in_parallel(sc, p, s, log, trace, env_p, env_s, table_t, table_f, online)
    acc = _SummaryAccumulator(sc)
    kept: list[np.ndarray] = []
    bar = _Progress(steps, progress)
    row = 0            # next free row of ``log``
    base = 0           # global index of log row 0
    diverged = None
    t0 = _time.perf_counter()
    i0 = 0
    while i0 < steps:
        n = min(online.block_steps(s) if online.active else capacity, capacity, steps - i0)
        if noisy:
            noise = rng.standard_normal((n, 3))
            noise[:, 0:2] *= sc.plant.current_noise
            noise[:, 2] *= sc.plant.force_noise
        else:
            noise = np.empty((0, 3))
        tr = trace[:n] if online.active else trace
        first = row
        # (both kernels divide as IEEE does, like the listing: a division by zero gives inf or
        # NaN, which the per-block check reports as a divergence)
        with compiling() if i0 == 0 else contextlib.nullcontext():  # (palpate's kernels)
            row = run_block(p, s, i0, n, log, row, noise, table_t, table_f, tr, env_p, env_s,
                            kernel=sc.simulation.kernel)
            slot = diverged_slot(s)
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
            if online.active and row > first:
                # the estimator and detectors beside the loop see the samples up to the last
                # kept row, so that row holds their outputs, not the kernel's placeholders
                m = (base + row - 1) * count - i0 + 1
                online.process(i0, m, tr[:m], log, s, row_base=base)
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
        i0 += n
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
        from ..core.models import elastoplastic as E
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


def _compile_in_parallel(sc, p, s, log, trace, env_p, env_s, table_t, table_f, online):
    """On a first run, compile the closed-loop kernel in a child process while this one
    compiles the estimator and detectors beside the loop
    (:func:`palpate.simulation.compilation.compile_ahead`; nothing happens when the loop's kernel
    is cached or there is one CPU)."""
    from numba import typeof

    from .compilation import compile_ahead
    from ..core.simulation.closed_loop import kernel_for, switches_of

    switches = switches_of(p, True)
    kernel = sc.simulation.kernel
    noise = np.empty((trace.shape[0] if p[L.P_NOISE_ENABLED] != 0.0 else 0, 3))
    args = (p, s, 0, trace.shape[0], log, 0, noise, table_t, table_f, trace, env_p, env_s)
    ahead = compile_ahead(("simulator", switches, kernel), kernel_for(switches, kernel=kernel),
                          tuple(typeof(a) for a in args), before=online.kernels_ahead())
    if ahead is not None:
        online.warm_up()
        if ahead.running():
            # idle until the child is done: load what the end of a run needs meanwhile (the
            # Parquet writer of palpate.recordings.io, ~0.15 s of imports)
            with contextlib.suppress(ImportError):
                import pyarrow.parquet  # noqa: F401
        ahead.wait()


def _environment_arrays(sc: Scenario):
    """Parameters and state of the elasto-plastic law (zeros for KV and HC)."""
    from ..core.models import elastoplastic as E
    from ..scenario.options import environment_from_scenario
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
    """RMS and maximum absolute value, fed chunk by chunk.

    The squares are summed in fixed segments of :attr:`SEGMENT` values, whatever the chunks,
    so that the result does not depend on how the run was cut into blocks (in memory or
    streamed, short blocks while a decision may reach the loop, long ones after).
    """

    SEGMENT = 1 << 16

    def __init__(self):
        self.sum2, self.max, self.n = 0.0, 0.0, 0
        self._pending, self._count = [], 0  # values not yet in a complete segment

    def feed(self, x):
        if len(x):
            x = np.array(x, dtype=float)  # (a copy: the caller's buffer is reused)
            self.max = max(self.max, float(np.max(np.abs(x))))
            self.n += len(x)
            self._pending.append(x)
            self._count += len(x)
            if self._count >= self.SEGMENT:
                values = np.concatenate(self._pending)
                full = len(values) - len(values) % self.SEGMENT
                for i in range(0, full, self.SEGMENT):
                    seg = values[i:i + self.SEGMENT]
                    self.sum2 += float(np.sum(seg * seg))
                self._pending = [values[full:]]
                self._count = len(values) - full

    def result(self):
        if self.n == 0:
            return {"rms": None, "max_abs": None}
        sum2 = self.sum2
        if self._count:
            rest = np.concatenate(self._pending)
            sum2 += float(np.sum(rest * rest))
        return {"rms": _clean(math.sqrt(sum2 / self.n)), "max_abs": _clean(self.max)}


class _SummaryAccumulator:
    """The JSON summary of a run, from its logged rows fed block by block."""

    _COLUMNS = (("stiffness", "k_hat"), ("damping", "lambda_hat"), ("exponent", "n_hat"))

    def __init__(self, sc: Scenario):
        self.sc = sc
        env = sc.environment
        self.truth = {"stiffness": env.stiffness, "damping": env.damping,
                      "exponent": env.exponent if env.model == "hunt-crossley" else 1.0}
        # The exponent has a convergence time only where it is estimated (not for
        # Kelvin-Voigt nor a fixed stage 2).
        est = sc.estimator
        self.columns = self._COLUMNS[:2]
        if env.model == "hunt-crossley" and est.method != "kelvin-voigt" and not (
                est.stage2 == "fixed" and est.method in ("double-stage", "double-stage-rls")):
            self.columns = self._COLUMNS
        self.conv = {key: _Convergence(self.truth[key]) for key, _ in self.columns}
        self.tracking, self.transparency, self.estimator_error = _Stats(), _Stats(), _Stats()
        self.final_err = float("nan")
        # the true contact: first logged row with a positive contact force (known in
        # simulation), so that a false or late trigger cannot shift the convergence times
        self.true_contact = None

    def feed(self, sig: dict, state: np.ndarray) -> None:
        t = sig["time"]
        if len(t) == 0:
            return
        if self.true_contact is None:
            touching = np.flatnonzero(sig["f_contact"] > 0.0)
            if touching.size:
                self.true_contact = float(t[touching[0]])
        if self.true_contact is not None:
            after = t >= self.true_contact
            for key, col in self.columns:
                self.conv[key].feed(t[after], sig[col][after])
            # the estimator's own error F - F_hat, in contact only (held at 0 before)
            self.estimator_error.feed(sig["f_error"][after])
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
        if self.true_contact is not None:
            conv = {key: (None if diverged else self.conv[key].value) for key, _ in self.columns}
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
                          "true_contact_time": self.true_contact,
                          "converge_time_2pct": conv, "final_force_error": _clean(self.final_err),
                          "force_error": self.estimator_error.result(),
                          "final_beta": _clean(state[L.S_BETA])},
            "events": [],
            "disturbance": {"master": _clean(state[L.S_EFM_DIS]),
                            "slave": _clean(state[L.S_EFS_DIS])},
            "tracking_error": self.tracking.result(),
            # the bilateral force error F_M - F_S (operator against environment, after
            # simulation.transient_time): transparency, not the estimator's error
            "force_error": self.transparency.result(),
        }


def summarize(sc: Scenario, sig: dict, state: np.ndarray) -> dict:
    """The JSON summary of a run (docs/contracts.md, command line)."""
    acc = _SummaryAccumulator(sc)
    acc.feed(sig, state)
    return acc.result(state)
