"""``simulate(scenario) -> Run``: the closed loop of chapter 2 driven from a scenario.

The numba kernel :func:`palpate.core.simulation.closed_loop.run_block` advances the loop by
blocks.  :func:`simulate` runs in named steps:

1. :func:`_checked_memory` -- refuse a run whose log would not fit the memory budget;
2. :func:`_prepare` -- the kernel's inputs (:mod:`.parameters`), the pipeline beside the loop
   (:mod:`.online`), the block schedule and the log buffers (:class:`_Loop`);
3. :func:`_run_blocks` -- the blocks, with the progress bar on a terminal, the divergence
   located (:func:`_divergence`) and the rows fed to the summary and the sink;
4. :func:`_assemble` -- the :class:`Run`: signals, summary (:mod:`.summary`) and divergence.
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
import time as _time
from pathlib import Path

import numpy as np

from .._numbers import finite_or_none
from ..core.simulation import layout as L
from ..errors import DivergenceError, PalpateInputError
from ..scenario.build import Scenario
from ..scenario.loading import load_scenario
from .online import OPEN_BLOCK_STEPS as ONLINE_OPEN_BLOCK_STEPS
from .online import OnlinePipeline
from .parameters import environment_arrays, initial_state, kernel_parameters, operator_table
from .summary import SummaryAccumulator

# names this module defined or imported before its split, still importable from here
from ..errors import ScenarioError  # noqa: F401
from ..scenario.options import IN_KERNEL_METHOD  # noqa: F401
from .parameters import DRIVER_PARAMS, PARAM_CODES, PARAM_KEYS, piecewise_table  # noqa: F401
from .summary import summarize  # noqa: F401

__all__ = ["simulate", "Run", "kernel_parameters", "initial_state", "memory_budget", "log_bytes"]

#: Steps per kernel call: long enough to amortise the call, short enough for a progress bar.
BLOCK_STEPS = 1_000_000
#: Steps per kernel call when the log is streamed: one block of rows is all that is held.
STREAM_BLOCK_STEPS = 100_000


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
        """Plot the run (see :mod:`palpate.plots`).

        Parameters
        ----------
        kind : str, default "overview"
            A figure name of :data:`palpate.plots.KINDS`, or ``"overview"`` (positions and
            forces).
        ax : matplotlib Axes or sequence of Axes, optional
            Axes to draw into; default: a new figure in the house style.

        Returns
        -------
        matplotlib.figure.Figure
            The figure (:func:`palpate.plots.plot_run`).
        """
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
    """Bytes of the logged signals of a run held in memory.

    Parameters
    ----------
    sc : Scenario
        The scenario: ``simulation.steps`` and ``simulation.log_every`` (one logged row every
        ``log_every`` steps).

    Returns
    -------
    int
        ``rows * N_LOG * 8``: float64 values of every logged signal [bytes].
    """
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
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, **overrides)
    elif overrides:
        scenario = scenario.with_overrides(**overrides)
    sc = scenario
    keep = sink is None if keep_signals is None else bool(keep_signals)
    if keep:
        _checked_memory(sc, max_memory)
    loop = _prepare(sc, keep, sink)
    signals, acc, diverged, elapsed = _run_blocks(loop, sink, progress)
    return _assemble(loop, signals, acc, diverged, elapsed, strict)


def _checked_memory(sc: Scenario, max_memory: int | None) -> None:
    """Refuse a run whose log, held in memory, needs more than ``max_memory`` bytes (default:
    :func:`memory_budget`), before anything is allocated."""
    steps = sc.simulation.steps
    rows = (steps - 1) // sc.simulation.log_every + 1
    budget = memory_budget() if max_memory is None else int(max_memory)
    need = log_bytes(sc)
    if need > budget:
        raise PalpateInputError(
            f"simulation.steps={steps}: the log of {rows} rows needs {_size(need)} of memory, "
            f"more than the budget of {_size(budget)}"
            + (" (half the available RAM)" if max_memory is None else "")
            + "; stream it to a file (palpate simulate -o RUN.parquet, or sink=), raise "
            "simulation.log_every, or raise the budget (--max-memory / max_memory=)")


@dataclasses.dataclass
class _Loop:
    """What the blocks of one run share: the kernel's arrays, the pipeline beside the loop and
    the block schedule (made by :func:`_prepare`)."""

    sc: Scenario
    p: np.ndarray          # kernel parameters (layout.PARAM_NAMES)
    s: np.ndarray          # loop-carried state (and the divergence flag past it)
    env_p: np.ndarray      # elasto-plastic parameters and state
    env_s: np.ndarray
    table_t: np.ndarray    # operator force table (s, N)
    table_f: np.ndarray
    rng: np.random.Generator
    noisy: bool            # draw current and force noise
    online: OnlinePipeline
    capacity: int          # largest block [steps]
    whole: bool            # the whole log in memory (else one block of rows, reused)
    keep: bool             # keep the signals in the run
    trace: np.ndarray      # per-step trace for the pipeline beside the loop
    log: np.ndarray        # logged rows


def _prepare(sc: Scenario, keep: bool, sink) -> _Loop:
    """The kernel's inputs, the pipeline beside the loop, the block schedule and the log
    buffers of a run (and, on a first run, the kernels compiled in parallel)."""
    steps = sc.simulation.steps
    count = sc.simulation.log_every
    rows = (steps - 1) // count + 1
    p = kernel_parameters(sc)
    s = initial_state(sc)
    env_p, env_s = environment_arrays(sc)
    table_t, table_f = operator_table(sc)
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
    return _Loop(sc, p, s, env_p, env_s, table_t, table_f, rng, noisy, online, capacity, whole,
                 keep, trace, log)


def _run_blocks(loop: _Loop, sink, progress):
    """Run the blocks until the last step or a divergence.

    Returns
    -------
    signals : dict
        The logged columns (empty when neither kept nor held whole).
    acc : SummaryAccumulator
        Fed every logged row.
    diverged : dict or None
        Where the loop diverged (:func:`_divergence`).
    elapsed : float
        Wall time of the blocks [s].
    """
    from ..core.numba_fastpaths import compiling
    from ..core.simulation.closed_loop import run_block
    from ..core.simulation.closed_loop.divergence import diverged_slot

    sc, p, s, online, log, trace = loop.sc, loop.p, loop.s, loop.online, loop.log, loop.trace
    steps = sc.simulation.steps
    count = sc.simulation.log_every
    capacity, whole, keep = loop.capacity, loop.whole, loop.keep
    acc = SummaryAccumulator(sc)
    kept: list[np.ndarray] = []
    bar = _Progress(steps, progress)
    row = 0            # next free row of ``log``
    base = 0           # global index of log row 0
    diverged = None
    t0 = _time.perf_counter()
    i0 = 0
    while i0 < steps:
        n = min(online.block_steps(s) if online.active else capacity, capacity, steps - i0)
        if loop.noisy:
            noise = loop.rng.standard_normal((n, 3))
            noise[:, 0:2] *= sc.plant.current_noise
            noise[:, 2] *= sc.plant.force_noise
        else:
            noise = np.empty((0, 3))
        tr = trace[:n] if online.active else trace
        first = row
        # (both kernels divide as IEEE does, like the listing: a division by zero gives inf or
        # NaN, which the per-block check reports as a divergence)
        with compiling() if i0 == 0 else contextlib.nullcontext():  # (palpate's kernels)
            row = run_block(p, s, i0, n, log, row, noise, loop.table_t, loop.table_f, tr,
                            loop.env_p, loop.env_s, kernel=sc.simulation.kernel)
            slot = diverged_slot(s)
            if slot is None and online.active:
                online.process(i0, n, tr, log, s, row_base=base)
        bar.update(n)
        if slot is not None:
            diverged, row = _divergence(loop, slot, i0, n, first, row, base)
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
    return signals, acc, diverged, elapsed


def _divergence(loop: _Loop, slot: int, i0: int, n: int, first: int, row: int, base: int):
    """Where a block that set the divergence flag diverged: ``({"time", "step", "signal"},
    rows kept)``.  The first logged row of the block holding a non-finite or absurd value
    ends the log; else a division by zero after the last logged row (``slot < 0``), or the
    state slot that shows it at the end of the block."""
    from ..core.simulation.closed_loop.divergence import STATE_LIMIT

    sc, count = loop.sc, loop.sc.simulation.log_every
    rows_blk = loop.log[first:row]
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
    return diverged, row


def _assemble(loop: _Loop, signals: dict, acc: SummaryAccumulator, diverged, elapsed: float,
              strict: bool) -> Run:
    """The :class:`Run`: the summary with what the pipeline beside the loop adds, the
    elasto-plastic environment's end state and the divergence (then no convergence time);
    :class:`~palpate.errors.DivergenceError` with the run when ``strict``."""
    sc, s, env_s = loop.sc, loop.s, loop.env_s
    summary = acc.result(s, diverged)
    loop.online.summarize(summary, s)
    summary.setdefault("warnings", [])  # the self-checks (issue 24): always a list
    if sc.environment.model == "elasto-plastic":
        from ..core.models import elastoplastic as E
        summary["environment"] = {"permanent_set": finite_or_none(env_s[E.EP_S_SET]),
                                  "max_penetration": finite_or_none(env_s[E.EP_S_DMAX]),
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
