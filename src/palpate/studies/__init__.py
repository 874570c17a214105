"""Studies at scale: sweeps over scenario grids and Monte Carlo seeds (docs/sweep.md).

:func:`sweep` expands a specification (:mod:`palpate.studies.spec`) into runs, executes them on
a local process pool or a Dask cluster (:mod:`palpate.studies.executors`), collects the
metrics of each run (:mod:`palpate.studies.metrics`) and returns the results table; with an
``output`` it is appended in chunks and resumable (:mod:`palpate.studies.store`).
"""
from __future__ import annotations

import itertools
import math
import sys
import time
from pathlib import Path

from .spec import SweepSpec, SweepSpecError, load_spec, run_id, studies

__all__ = ["sweep", "load_spec", "SweepSpec", "SweepSpecError", "studies", "run_id",
           "SweepStats", "batch_sizes"]


class SweepStats(dict):
    """What a sweep did: runs, reused, ran, ok, failed, elapsed [s], runs_per_second,
    worker_cpu [s] (CPU time of the runs on the workers) and client_cpu [s] (of this process).
    """


class _Bar:
    """tqdm on stderr when it is a terminal: runs done, runs per second, ETA."""

    def __init__(self, total, initial, enabled):
        self.bar = None
        if (sys.stderr.isatty() if enabled is None else enabled) and total > initial:
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=initial, unit="run", file=sys.stderr,
                            desc="sweep", smoothing=0.1)

    def update(self, n):
        if self.bar is not None:
            self.bar.update(n)

    def close(self):
        if self.bar is not None:
            self.bar.close()


#: Most runs in one task, and most simulated steps (about 0.4 s of ``appendix-a`` runs): a
#: batch's results are recorded when it ends, so this bounds what an interruption or a dead
#: worker loses, and how coarsely the progress bar moves.
MAX_BATCH = 32
MAX_BATCH_STEPS = 4_000_000


def batch_sizes(steps, workers: int, size: int | None = None,
                min_steps: int = 0) -> list[int]:
    """Runs per task, in submission order: ``size`` each, or guided self-scheduling.

    Guided (Polychronopoulos & Kuck, 1987): each batch takes ``ceil(remaining / (2 workers))``
    runs, at most :data:`MAX_BATCH` runs and :data:`MAX_BATCH_STEPS` steps (one run at least):
    large batches first, where they amortise the round trip to the worker, then smaller ones
    down to single runs, so that the workers finish together instead of one idling while
    another ends a full-sized batch. 40 equal runs on 2 workers: 10 8 6 4 3 3 2 1 1 1 1.

    ``min_steps`` is the minimum chunk of guided self-scheduling, GSS(k), in simulated steps:
    a batch takes more runs until it holds that many steps (within the caps, and at most
    ``ceil(runs / (2 workers))`` runs, so that every worker gets two batches), for an executor
    whose cost per task is not small against a run (Dask: :data:`DASK_MIN_BATCH_STEPS`). 40 equal
    runs of 10^5 steps on 2 workers with 10^6: 10 10 10 10.

    Parameters
    ----------
    steps : sequence of int
        ``simulation.steps`` of each run, in order.
    workers : int
        Runs that execute at once.
    size : int, optional
        A fixed batch size instead.
    min_steps : int, optional
        Steps a guided batch holds at least (the last one may hold fewer).
    """
    n, out, i = len(steps), [], 0
    w = max(int(workers), 1)
    share = max(1, math.ceil(n / (2 * w)))  # the minimum leaves each worker two batches
    while i < n:
        if size:
            k = min(size, n - i)
        else:
            k = min(MAX_BATCH, max(1, math.ceil((n - i) / (2 * w))))
            total, j = steps[i], i + 1
            while j < n and j < i + MAX_BATCH and total + steps[j] <= MAX_BATCH_STEPS \
                    and (j < i + k or (total < min_steps and j < i + share)):
                total += steps[j]
                j += 1
            k = j - i
        out.append(k)
        i += k
    return out


#: Dask's minimum batch (:func:`batch_sizes` ``min_steps``): a task costs the in-process
#: scheduler and client about 3 ms of CPU and the worker about 1 ms (measured with 2 workers
#: on 2 CPUs, where that time is taken from the runs), 2-3 % of 10^6 steps of the exact
#: kernel (0.14 s).  Guided batches down to single runs cost a 40-run sweep of 10^5 steps
#: 1.16x the local pool's time; with this minimum (four batches of 10) 1.08x.
DASK_MIN_BATCH_STEPS = 1_000_000


def sweep(spec, output: str | Path | None = None, *, workers: int | None = None,
          scheduler: str | None = None, keep_signals: str | Path | None = None,
          progress: bool | None = None, executor=None, batch: int | None = None,
          stats: dict | None = None):
    """Run a sweep and return its results table.

    Parameters
    ----------
    spec : str, Path, dict or SweepSpec
        A study name (``palpate sweep --list``), a TOML file, its parsed document, or a
        :class:`SweepSpec` from :func:`load_spec`.
    output : str or Path, optional
        A ``.parquet`` file: finished runs are appended in chunks beside it (a
        ``.parts`` folder), and the same call again runs only the missing runs.
    workers : int, optional
        Worker processes (default: one per core).
    scheduler : str, optional
        ``"tcp://host:port"`` of a running Dask scheduler, or ``"local"`` for an in-process
        ``distributed.LocalCluster`` of ``workers`` processes. Default: a local process pool.
    keep_signals : str or Path, optional
        A directory where each worker writes its runs' signals (``RUN_ID.parquet``).
    progress : bool, optional
        A tqdm bar on stderr (default: when stderr is a terminal).
    executor : LocalPool or DaskExecutor, optional
        A started executor to reuse (then ``workers`` and ``scheduler`` are ignored).
    batch : int, optional
        Runs per task (default: from the number of runs and workers).
    stats : dict, optional
        Filled with what the sweep did (:class:`SweepStats` keys).

    Returns
    -------
    pandas.DataFrame
        One row per run: a column per varied key, the metrics, ``status``, ``error``,
        ``run_id``.

    Raises
    ------
    SweepSpecError
        Before any run, for an invalid specification.
    """
    from .executors import make_executor
    from .store import ResultStore, results_table

    t0, c0 = time.perf_counter(), time.process_time()
    spec = load_spec(spec)
    store = ResultStore(output, spec) if output is not None else None
    if keep_signals is not None:
        keep = Path(keep_signals)
        try:
            keep.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SweepSpecError(f"{keep}: cannot create the signals directory: "
                                 f"{exc.strerror}") from None
        keep_signals = str(keep.resolve())
    done = store.load() if store is not None else {}
    reused = len(done)
    todo = [r for r in spec.runs if r.run_id not in done]

    def task(r):
        return {"index": r.index, "run_id": r.run_id, "name": r.name, "scenario": r.scenario,
                "metrics": spec.metrics, "keep_signals": keep_signals}

    ran = 0
    worker_cpu = 0.0
    if todo:
        own = executor is None
        if own:
            executor = make_executor(workers, scheduler, warm=todo[0].scenario)
        bar = None

        def on_result(results):
            nonlocal ran, worker_cpu
            for r in results:
                done[r["run_id"]] = r
                worker_cpu += r.get("cpu", 0.0)
            ran += len(results)
            if store is not None:
                store.add(results)
            bar.update(len(results))

        interrupted = True
        try:
            executor.start()
            steps = [r.values.get("simulation.steps", r.base.simulation.steps) for r in todo]
            sizes = batch_sizes(steps, executor.capacity(), batch,
                                min_steps=getattr(executor, "min_batch_steps", 0))
            starts = [0, *itertools.accumulate(sizes)]
            # built as they are submitted: only the batches in flight hold their scenarios
            batches = ((j, [task(r) for r in todo[starts[j]:starts[j + 1]]])
                       for j in range(len(sizes)))
            bar = _Bar(len(spec.runs), reused, progress)
            executor.run(batches, on_result)
            interrupted = False
        finally:
            if bar is not None:
                bar.close()
            if store is not None:
                store.flush()
            if own:
                if interrupted and hasattr(executor, "pids"):
                    executor.close(kill=True)
                else:
                    executor.close()
    df = results_table(spec, done)
    if store is not None:
        store.finish(df)
    elapsed = time.perf_counter() - t0
    if stats is not None:
        failed = int((df["status"] == "failed").sum()) if len(df) else 0
        stats.update(SweepStats(runs=len(spec.runs), reused=reused, ran=ran,
                                ok=len(df) - failed, failed=failed, elapsed=elapsed,
                                runs_per_second=ran / elapsed if elapsed > 0 else math.nan,
                                worker_cpu=worker_cpu,
                                client_cpu=time.process_time() - c0))
    return df
