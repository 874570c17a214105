"""Where the runs of a sweep execute: a local process pool, or a Dask cluster.

Both executors take batches of run tasks (:func:`palpate.studies.runner.execute_batch`) and
call back with each batch's results as they complete, keeping a bounded number of batches in
flight. Both warm the numba cache once per worker, and both survive a worker that dies: Dask
reschedules the batch itself; the local pool (``concurrent.futures`` breaks on a dead worker)
is restarted and the runs of the unfinished batches are submitted again, one by one. The
results depend on the scenarios only, never on the worker, the batching or the order, so
every executor gives the same table.
"""
from __future__ import annotations

import collections
import itertools
import multiprocessing
import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from . import DASK_MIN_BATCH_STEPS
from .runner import execute_batch, execute_pickled, warm_up

__all__ = ["LocalPool", "DaskExecutor", "default_workers", "make_executor", "start_method",
           "ALONE_DEATHS"]

#: A run whose worker died this many times while it ran alone is recorded as failed.
ALONE_DEATHS = 2


def default_workers() -> int:
    """As many workers as this process may use cores."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _exit_with_parent(parent: int, period: float = 1.0) -> None:
    """A daemon thread that ends this worker when the client process is gone (killed)."""
    import threading

    def watch():
        while True:
            time.sleep(period)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="palpate-parent-watch", daemon=True).start()


def _init_worker(warm):
    # Ctrl-C goes to the whole process group: the client handles it, the workers must not
    # record the interrupted run as failed.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is not None and parent.pid is not None:
        _exit_with_parent(parent.pid)
    warm_up(warm)


def _worker_pid() -> int:
    return os.getpid()


def _call(fn, tasks):
    """``(function, argument)`` that runs ``fn(tasks)`` on a worker: for the default batch
    function, the batch pickled into one opaque ``bytes``
    (:func:`~palpate.studies.runner.execute_pickled`)."""
    if fn is execute_batch:
        import pickle
        return execute_pickled, pickle.dumps(tasks, pickle.HIGHEST_PROTOCOL)
    return fn, tasks


def _died(batch, attempts):
    msg = f"the worker process died while running it ({attempts} times)"
    return [{"index": t["index"], "run_id": t["run_id"], "status": "failed", "error": msg,
             "metrics": {}} for t in batch]


def start_method() -> str:
    """How :class:`LocalPool` starts its workers: ``"fork"`` where the platform has it and
    this process runs no other thread (a forked copy of a multi-threaded process may hold a
    lock that no thread will release), else ``"spawn"``.  ``PALPATE_SWEEP_START=spawn``
    forces new interpreters."""
    import threading
    forced = os.environ.get("PALPATE_SWEEP_START", "").strip().lower()
    if forced == "spawn":
        return "spawn"
    if "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1:
        return "fork"
    return "spawn"


class LocalPool:
    """A pool of worker processes on this machine, warmed up once (:func:`start_method`:
    forked from this process after it loaded the kernels, or spawned, one warm-up each).

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: one per core).
    warm : dict or False, optional
        Scenario values to warm the numba cache with (default: ``appendix-a``; False: none).
    """

    name = "local"
    #: Guided batches down to single runs (a pool task costs little).
    min_batch_steps = 0

    def __init__(self, workers: int | None = None, warm: dict | None = None):
        self.workers = workers or default_workers()
        self.warm = warm
        self._pool = None
        self.restarts = 0
        self.start_method = None

    def _start(self):
        method = start_method()
        if method == "fork":
            # the workers are copies of this process: warmed here once, they start with numba,
            # the kernels' modules and their machine code loaded (a spawned worker imports
            # and loads them itself, ~1.4 s of a sweep's wall time on 2 CPUs)
            warm_up(self.warm)
        self.start_method = method
        self._pool = ProcessPoolExecutor(self.workers,
                                         mp_context=multiprocessing.get_context(method),
                                         initializer=_init_worker,
                                         initargs=(self.warm if method == "spawn" else False,))

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, exc_type, *_):
        self.close(kill=exc_type is not None)

    def start(self):
        """Start the processes and wait until each has warmed up."""
        if self._pool is None:
            self._start()
            # a task runs once its worker's initializer did: probe until every worker answered
            seen = set()
            while len(seen) < self.workers:
                futures = [self._pool.submit(_worker_pid) for _ in range(self.workers)]
                wait(futures)
                exc = next((f.exception() for f in futures if f.exception() is not None), None)
                if exc is not None:
                    self.close(kill=True)
                    raise RuntimeError(f"the sweep's worker processes could not start: {exc}")
                seen.update(f.result() for f in futures)
                if len(seen) < self.workers:
                    time.sleep(0.02)

    def close(self, kill: bool = False):
        """Stop the workers (``kill``: at once, without finishing their runs)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if kill:
            for p in list(getattr(pool, "_processes", {}).values()):
                if p.is_alive():
                    p.terminate()
        pool.shutdown(wait=True, cancel_futures=True)

    def capacity(self) -> int:
        """How many runs execute at once."""
        return self.workers

    def pids(self) -> list[int]:
        """Process ids of the workers (for tests and monitoring)."""
        return [p.pid for p in getattr(self._pool, "_processes", {}).values()]

    def run(self, batches, on_result, window: int | None = None, fn=execute_batch):
        """Execute ``batches`` (``(key, tasks)`` pairs); ``on_result(results)`` per batch.

        ``fn(tasks) -> results`` runs on the workers (default: :func:`execute_batch`).

        A worker that dies breaks the whole ``concurrent.futures`` pool: the pool is restarted,
        and every batch in flight that had not finished is lost. Its runs are submitted again
        one by one, so that a run that kills its worker cannot take a batch of others with it;
        a run lost twice is then run alone (nothing else in flight), where a death can only be
        its own, and after ``ALONE_DEATHS`` such deaths it is recorded as failed.
        """
        self.start()
        fresh = iter(batches)
        pending = collections.deque()   # single runs lost with a broken pool: submitted first
        alone = collections.deque()     # runs lost twice: each runs with nothing else in flight
        losses = collections.Counter()  # run_id -> batches lost with it
        deaths = collections.Counter()  # run_id -> deaths while it ran alone
        window = window or 2 * self.workers
        inflight = {}                   # future -> (key, tasks, ran alone)

        def lose(item):
            key, tasks, was_alone = item
            for t in reversed(tasks):
                rid = t["run_id"]
                if was_alone:
                    deaths[rid] += 1
                    if deaths[rid] >= ALONE_DEATHS:
                        on_result(_died([t], losses[rid] + deaths[rid]))
                    else:
                        alone.appendleft((key, [t], True))
                else:
                    losses[rid] += 1
                    if losses[rid] >= 2:
                        alone.appendleft((key, [t], True))
                    else:
                        pending.appendleft((key, [t], False))

        def take():
            if any(it[2] for it in inflight.values()):
                return None  # a run is on its own
            if alone:
                return alone.popleft() if not inflight else None
            if pending:
                return pending.popleft()
            nxt = next(fresh, None)
            return None if nxt is None else (nxt[0], nxt[1], False)

        while True:
            broken = False
            item = None
            try:
                while len(inflight) < window:
                    item = take()
                    if item is None:
                        break
                    inflight[self._pool.submit(*_call(fn, item[1]))] = item
                    if item[2]:
                        break
                    item = None
            except BrokenProcessPool:
                broken = True
                if inflight:  # not submitted: not its fault
                    (alone if item[2] else pending).appendleft(item)
                else:  # the pool broke with nothing in flight: bound the restarts
                    lose(item)
            if not broken:
                if not inflight:
                    break
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for f in done:
                    item = inflight.pop(f)
                    try:
                        results = f.result()
                    except BrokenProcessPool:
                        broken = True
                        lose(item)
                    else:
                        on_result(results)
            if broken:
                # every batch in flight is lost with the pool, except those already finished
                for f, item in list(inflight.items()):
                    if f.done() and not f.cancelled() and f.exception() is None:
                        on_result(f.result())
                    else:
                        lose(item)
                inflight.clear()
                self.close(kill=True)
                self.restarts += 1
                self._start()


class _WarmUpPlugin:
    """A Dask worker plugin: warm the numba cache when a worker starts."""

    def __init__(self, warm):
        self.warm = warm

    def setup(self, worker):
        warm_up(self.warm)


class DaskExecutor:
    """Runs on a Dask cluster: a running scheduler's address, or ``"local"``.

    ``"local"`` starts an in-process :class:`distributed.LocalCluster` of ``workers`` worker
    processes with one thread each.
    """

    name = "dask"
    #: Guided batches hold at least this many steps (:data:`palpate.studies.DASK_MIN_BATCH_STEPS`).
    min_batch_steps = DASK_MIN_BATCH_STEPS

    def __init__(self, address: str = "local", workers: int | None = None,
                 warm: dict | None = None):
        self.address = address
        self.workers = workers or default_workers()
        self.warm = warm
        self.client = None
        self.cluster = None
        self._threads = None

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    def start(self):
        if self.client is not None:
            return
        from ..errors import PalpateInputError
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise PalpateInputError("--scheduler needs dask.distributed: pip install "
                                    "'palpate[dask]'") from None
        if self.address == "local":
            import dask
            # Dask's nannies give their workers MALLOC_TRIM_THRESHOLD_=65536; a fixed trim
            # threshold also stops glibc's dynamic mmap threshold, so every run's log and
            # block arrays are mapped and page-faulted afresh: +10 % CPU per appendix-a run.
            # Not for the local cluster (a value in the environment still wins). The nannies
            # live in this process and write their variables into os.environ: undone below.
            # Nor the workers' statistical profiler (a thread that samples the stacks every
            # 10 ms, with the GIL), and slower health ticks, system monitors (for the
            # dashboard, which this cluster has not) and memory checks: a worker waiting idle
            # then costs 0.5 % of a core instead of 2 %, this process 1.5 % instead of 2.7 %.
            saved = dict(os.environ)
            config = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                      "distributed.worker.profile.enabled": False,
                      "distributed.admin.tick.interval": "200ms",
                      "distributed.admin.system-monitor.interval": "2s",
                      "distributed.worker.memory.monitor-interval": "500ms"}
            try:
                with dask.config.set(config):
                    self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                                processes=True, dashboard_address=None,
                                                host="127.0.0.1")
            finally:
                for k in set(os.environ) - set(saved):
                    del os.environ[k]
                os.environ.update(saved)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(self.address, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise PalpateInputError(f"--scheduler {self.address}: cannot connect to the "
                                        f"Dask scheduler: {exc}") from None
        from distributed.diagnostics.plugin import WorkerPlugin

        class WarmUp(_WarmUpPlugin, WorkerPlugin):
            name = "palpate-warm-up"

        self.client.register_plugin(WarmUp(self.warm), name="palpate-warm-up")

    def capacity(self) -> int:
        """How many runs execute at once (the cluster's threads; asked once per sweep)."""
        self.start()
        self._threads = sum(self.client.nthreads().values()) or 1
        return self._threads

    def close(self):
        client, self.client = self.client, None
        if client is not None:
            client.close()
        cluster, self.cluster = self.cluster, None
        if cluster is not None:
            cluster.close()

    def run(self, batches, on_result, window: int | None = None, fn=execute_batch):
        """Execute ``batches`` (``(key, tasks)`` pairs) on the cluster; ``on_result(results)``
        per finished batch.

        The results are gathered by :class:`distributed.as_completed` in the background
        (``with_results``), overlapped with the runs, instead of a blocking ``Future.result()``
        each. Batches are submitted by ``Client.map``, many in one message to the scheduler;
        the window keeps about 4 batches per thread in the scheduler's queue, and Dask hands a
        worker its next batch as it finishes one.
        """
        from distributed import as_completed
        self.start()
        threads = getattr(self, "_threads", None) or self.capacity()
        self._threads = None  # the next sweep asks again (workers may come and go)
        window = window or 4 * threads
        fresh = iter(batches)
        futures = {}

        def submit(count):
            """Up to ``count`` more batches, in one ``update-graph`` message (``Client.map``)."""
            items = list(itertools.islice(fresh, count))
            if not items:
                return []
            keys = [f"palpate-sweep-{b[0]['run_id']}-{len(b)}-{i}" for i, b in items]
            calls = [_call(fn, b) for _, b in items]
            fs = self.client.map(calls[0][0], [c[1] for c in calls], key=keys, pure=False,
                                 retries=0)
            futures.update(zip(fs, items))
            return fs

        ac = as_completed(submit(window), with_results=True, raise_errors=False)
        try:
            for f, res in ac:
                i, batch = futures.pop(f)
                if f.status != "finished":
                    # KilledWorker: the workers running the batch died too many times
                    from .runner import one_line
                    exc = res[1] if isinstance(res, tuple) else res
                    res = [{"index": t["index"], "run_id": t["run_id"], "status": "failed",
                            "error": f"dask: {one_line(exc)}", "metrics": {}} for t in batch]
                on_result(res)
                f.release()
                if len(futures) <= window // 2:  # refill the window, half of it at a time
                    ac.update(submit(window - len(futures)))
        except BaseException:
            self.client.cancel(list(futures))
            raise


def make_executor(workers: int | None = None, scheduler: str | None = None,
                  warm: dict | None = None):
    """The executor for ``--workers``/``--scheduler``: a :class:`LocalPool` by default."""
    if scheduler:
        return DaskExecutor(scheduler, workers, warm)
    return LocalPool(workers, warm)
