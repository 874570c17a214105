"""What a worker does: rebuild a run's scenario, simulate it, return its metrics only.

These functions run in worker processes (the local pool or Dask workers). A task ships the
scenario's values, never a trace; the per-sample signals stay on the worker unless the sweep
asks to keep them (``keep_signals``), and then the worker writes them itself.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

__all__ = ["execute_batch", "execute_pickled", "execute_run", "warm_up", "scenario_from_dict"]


def scenario_from_dict(values: dict, name: str = "sweep", *, trusted: bool = False):
    """A :class:`~palpate.scenario.Scenario` from :meth:`Scenario.to_dict` values.

    ``trusted``: the values come from a validated scenario (the sweep validated every run
    before shipping it), so they are taken as they are; otherwise they are validated again.
    """
    from ..scenario.schema import SCHEMA, Scenario, load_scenario
    if not trusted:
        flat = {f"{s}.{k}": v for s, keys in values.items() for k, v in keys.items()}
        sc = load_scenario("appendix-a", flat)
        sc.name = name
        return sc
    full = {s: {k: values.get(s, {}).get(k, spec.default) for k, spec in keys.items()}
            for s, keys in SCHEMA.items()}
    sc = Scenario(name, full)
    # every key counts as given, as in the validated scenario; Scenario(explicit=values) would
    # deep-copy the task's own dict (0.1 ms, 1.5 % of a fast-kernel appendix-a run)
    sc._explicit = values
    return sc


def warm_up(values: dict | None | bool) -> None:
    """Load (or compile) the numba kernels a sweep's runs need, once per worker process.

    Runs the first scenario of the sweep (``values``; None: ``appendix-a``; False: nothing)
    for a few blocks' worth of steps, which loads the same kernel specialisations from the
    numba cache as the full runs.
    """
    if values is False:
        return
    from ..simulation.closed_loop import simulate
    if values is None:
        values = {}
    short = {s: dict(k) for s, k in values.items()}
    sim = short.setdefault("simulation", {})
    sim["steps"] = min(int(sim.get("steps", 100000)), 2000)
    try:
        simulate(scenario_from_dict(short, "warm-up"), progress=False)
    except Exception:  # a run that fails is reported by the run itself, not the warm-up
        pass


def _first_non_finite(signals: dict) -> str | None:
    """Where a run's signals stop being finite: 'signal x_slave from t = 0.31 s', or None.

    A closed loop that produced NaN or inf stays non-finite, so the last logged row decides
    (one value per signal); the first bad sample is then located for the message.
    """
    if all(len(x) == 0 or math.isfinite(x[-1]) for x in signals.values()):
        return None
    t = signals["time"]
    first, which = None, None
    for name, x in signals.items():
        bad = ~np.isfinite(x)
        if bad.any():
            i = int(np.argmax(bad))
            if first is None or i < first:
                first, which = i, name
    return f"non-finite signal '{which}' from t = {float(t[first]):.6g} s"


def _diverged_message(d) -> str:
    if isinstance(d, dict):
        parts = [f"{k} = {d[k]}" for k in ("time", "step", "signal") if d.get(k) is not None]
        return "diverged" + (f" ({', '.join(parts)})" if parts else "")
    return "diverged"


def execute_run(task: dict) -> dict:
    """Simulate one run and evaluate its metrics.

    Parameters
    ----------
    task : dict
        ``index``, ``run_id``, ``name``, ``scenario`` (values), ``metrics``
        (``{name: Metric}``) and ``keep_signals`` (a directory or None).

    Returns
    -------
    dict
        ``index``, ``run_id``, ``status`` ("ok" or "failed"), ``error`` (one line or None),
        ``metrics`` (``{name: value}``), ``elapsed`` (wall) and ``cpu`` (process time) [s]. An
        exception or a divergence of the run is a failed run, never an exception of the sweep.
    """
    from .metrics import evaluate_metrics
    from ..simulation.closed_loop import simulate
    t0, c0 = time.perf_counter(), time.process_time()
    out = {"index": task["index"], "run_id": task["run_id"], "status": "ok", "error": None,
           "metrics": {}}
    try:
        sc = scenario_from_dict(task["scenario"], task.get("name", "sweep"), trusted=True)
        run = simulate(sc, progress=False)
    except Exception as exc:
        out.update(status="failed", error=one_line(exc))
        out["elapsed"], out["cpu"] = time.perf_counter() - t0, time.process_time() - c0
        return out
    summary = run.summary
    problem = None
    if getattr(run, "diverged", None):
        problem = _diverged_message(getattr(run, "diverged"))
    elif summary.get("diverged"):
        problem = _diverged_message(summary["diverged"])
    else:
        problem = _first_non_finite(run.signals)
    if problem:
        out.update(status="failed", error=problem)
    try:
        out["metrics"] = evaluate_metrics(task["metrics"], summary, task["scenario"],
                                          run.signals)
    except Exception as exc:
        out.update(status="failed", error=(problem + "; " if problem else "")
                   + f"metrics: {one_line(exc)}")
    if task.get("keep_signals"):
        from ..recordings.io import write_signals
        write_signals(Path(task["keep_signals"]) / f"{task['run_id']}.parquet", run.signals,
                      metadata={"scenario": task["scenario"], "summary": summary,
                                "run_id": task["run_id"]})
    out["elapsed"], out["cpu"] = time.perf_counter() - t0, time.process_time() - c0
    return out


def execute_batch(tasks: list[dict]) -> list[dict]:
    """:func:`execute_run` over a batch of runs (one round trip to the worker)."""
    return [execute_run(t) for t in tasks]


def execute_pickled(blob: bytes) -> list[dict]:
    """:func:`execute_batch` of a pickled batch: what the executors send. One ``bytes``
    argument is opaque to Dask, whose graph construction otherwise walks every nested
    container of a task's arguments (40 runs in 11 batches: the first run starts 6 ms after
    ``Client.map`` instead of 14 ms)."""
    import pickle
    return execute_batch(pickle.loads(blob))


def one_line(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__
