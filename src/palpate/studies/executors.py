"""Where the runs of a sweep execute: a local process pool, or a Dask cluster.

Both executors take batches of run tasks (:func:`palpate.studies.runner.execute_batch`) and
call back with each batch's results as they complete, keeping a bounded number of batches in
flight. Both warm the numba cache once per worker, and both survive a worker that dies: Dask
reschedules the batch itself; the local pool (``concurrent.futures`` breaks on a dead worker)
is restarted and the unfinished batches are submitted again. The results depend on the
scenarios only, never on the worker or the order, so every executor gives the same table.
"""
from __future__ import annotations

import collections
import multiprocessing
import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from .runner import execute_batch, warm_up

__all__ = ["LocalPool", "DaskExecutor", "default_workers", "make_executor", "MAX_ATTEMPTS"]

#: A batch whose worker died this many times is recorded as failed (it may be the cause).
MAX_ATTEMPTS = 4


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


def _died(batch, attempts):
    msg = f"the worker process died while running it ({attempts} times)"
    return [{"index": t["index"], "run_id": t["run_id"], "status": "failed", "error": msg,
             "metrics": {}} for t in batch]


class LocalPool:
    """A pool of worker processes on this machine (``spawn``; one numba warm-up each).

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: one per core).
    warm : dict, optional
        Scenario values to warm the numba cache with (default: ``appendix-a``).
    """

    name = "local"

    def __init__(self, workers: int | None = None, warm: dict | None = None):
        self.workers = workers or default_workers()
        self.warm = warm
        self._pool = None
        self.restarts = 0

    def _start(self):
        ctx = multiprocessing.get_context("spawn")
        self._pool = ProcessPoolExecutor(self.workers, mp_context=ctx,
                                         initializer=_init_worker, initargs=(self.warm,))

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, exc_type, *_):
        self.close(kill=exc_type is not None)

    def start(self):
        """Start the processes and wait until each has warmed up."""
        if self._pool is None:
            self._start()
            # one empty batch per worker: returns once the initializers ran
            futures = [self._pool.submit(execute_batch, []) for _ in range(self.workers)]
            wait(futures)
            if any(f.exception() is not None for f in futures):
                exc = next(f.exception() for f in futures if f.exception() is not None)
                self.close(kill=True)
                raise RuntimeError(f"the sweep's worker processes could not start: {exc}")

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

    def run(self, batches, on_result, window: int | None = None):
        """Execute ``batches`` (lists of tasks); ``on_result(results)`` per finished batch."""
        self.start()
        fresh = iter(batches)
        pending = collections.deque()   # batches to submit again, first

        def more():
            if not pending:
                nxt = next(fresh, None)
                if nxt is not None:
                    pending.append(nxt)
            return bool(pending)

        window = window or 2 * self.workers
        inflight = {}
        attempts = collections.Counter()
        while more() or inflight:
            broken = False
            try:
                while len(inflight) < window and more():
                    f = self._pool.submit(execute_batch, pending[0][1])
                    inflight[f] = pending.popleft()
            except BrokenProcessPool:
                broken = True
                if not inflight:  # died before anything was in flight: blame the next batch
                    self._retry(*pending.popleft(), attempts, pending, on_result)
            if not broken:
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for f in done:
                    i, batch = inflight.pop(f)
                    try:
                        results = f.result()
                    except BrokenProcessPool:
                        broken = True
                        self._retry(i, batch, attempts, pending, on_result)
                    else:
                        on_result(results)
            if broken:
                # every batch in flight is lost with the pool, except those already finished
                for f, (i, batch) in list(inflight.items()):
                    if f.done() and not f.cancelled() and f.exception() is None:
                        on_result(f.result())
                    else:
                        self._retry(i, batch, attempts, pending, on_result)
                inflight.clear()
                self.close(kill=True)
                self.restarts += 1
                self._start()

    @staticmethod
    def _retry(i, batch, attempts, pending, on_result):
        attempts[i] += 1
        if attempts[i] >= MAX_ATTEMPTS:
            on_result(_died(batch, attempts[i]))
        else:
            pending.appendleft((i, batch))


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

    def __init__(self, address: str = "local", workers: int | None = None,
                 warm: dict | None = None):
        self.address = address
        self.workers = workers or default_workers()
        self.warm = warm
        self.client = None
        self.cluster = None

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
            saved = dict(os.environ)
            key = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"
            try:
                with dask.config.set({key: None}):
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
        """How many runs execute at once (the cluster's threads)."""
        self.start()
        return sum(self.client.nthreads().values()) or 1

    def close(self):
        client, self.client = self.client, None
        if client is not None:
            client.close()
        cluster, self.cluster = self.cluster, None
        if cluster is not None:
            cluster.close()

    def run(self, batches, on_result, window: int | None = None):
        """Execute ``batches`` on the cluster; ``on_result(results)`` per finished batch."""
        from distributed import as_completed
        from distributed.client import FutureCancelledError
        self.start()
        threads = sum(self.client.nthreads().values()) or 1
        window = window or 4 * threads
        fresh = iter(batches)
        futures = {}

        def submit(item):
            i, batch = item
            key = f"palpate-sweep-{batch[0]['run_id']}-{len(batch)}"
            f = self.client.submit(execute_batch, batch, key=key, pure=False, retries=0)
            futures[f] = (i, batch)
            return f

        first = []
        for nxt in fresh:
            first.append(submit(nxt))
            if len(first) >= window:
                break
        ac = as_completed(first)
        try:
            for f in ac:
                i, batch = futures.pop(f)
                try:
                    results = f.result()
                except (FutureCancelledError, Exception) as exc:
                    # KilledWorker: the workers running the batch died too many times
                    from .runner import _one_line
                    results = [{"index": t["index"], "run_id": t["run_id"], "status": "failed",
                                "error": f"dask: {_one_line(exc)}", "metrics": {}}
                               for t in batch]
                on_result(results)
                f.release()
                nxt = next(fresh, None)
                if nxt is not None:
                    ac.add(submit(nxt))
        except BaseException:
            self.client.cancel(list(futures))
            raise


def make_executor(workers: int | None = None, scheduler: str | None = None,
                  warm: dict | None = None):
    """The executor for ``--workers``/``--scheduler``: a :class:`LocalPool` by default."""
    if scheduler:
        return DaskExecutor(scheduler, workers, warm)
    return LocalPool(workers, warm)
