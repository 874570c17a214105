"""palpate sweep (issue 13): how runs are batched, and the local pool's retries per run."""
import math
import os

import pytest

from palpate.studies import MAX_BATCH, MAX_BATCH_STEPS, batch_sizes
from palpate.studies.executors import ALONE_DEATHS, LocalPool


@pytest.mark.parametrize("n, workers", [(1, 1), (12, 2), (40, 1), (40, 2), (400, 2),
                                        (1000, 8), (7, 16)])
def test_guided_batches_cover_every_run_once_large_first_single_last(n, workers):
    sizes = batch_sizes([100_000] * n, workers)
    assert sum(sizes) == n and min(sizes) >= 1 and max(sizes) <= MAX_BATCH
    assert all(a >= b for a, b in zip(sizes, sizes[1:]))   # large first, never growing
    assert sizes[-1] == 1                                    # the workers end together
    left = n
    for k in sizes:  # each batch is ceil(remaining / (2 workers)), within the caps
        assert k == min(MAX_BATCH, math.ceil(left / (2 * workers)))
        left -= k


def test_batches_are_bounded_in_steps_and_can_be_fixed():
    steps = [10**6] * 30 + [10**7] + [10] * 9
    sizes = batch_sizes(steps, 2)
    starts = [0]
    for k in sizes:
        starts.append(starts[-1] + k)
    for a, b in zip(starts, starts[1:]):
        assert b - a == 1 or sum(steps[a:b]) <= MAX_BATCH_STEPS  # one long run: alone
    assert sum(sizes) == len(steps)
    assert batch_sizes([1] * 10, 4, size=3) == [3, 3, 3, 1]
    assert batch_sizes([], 2) == []


POISON = "poison"


def kill_on_poison(tasks):
    """A worker function: results for every run, except that the poisoned one kills it."""
    out = []
    for t in tasks:
        if t["run_id"] == POISON:
            os._exit(3)
        out.append({"index": t["index"], "run_id": t["run_id"], "status": "ok",
                    "error": None, "metrics": {"pid": os.getpid()}})
    return out


def test_a_run_that_kills_its_worker_fails_alone_and_the_others_of_its_batch_complete():
    ids = [f"r{i}" for i in range(9)]
    ids.insert(3, POISON)
    tasks = [{"index": i, "run_id": r} for i, r in enumerate(ids)]
    batches = [(0, tasks[:6]), (1, tasks[6:8]), (2, tasks[8:])]
    got = []
    with LocalPool(2, warm=False) as pool:
        pool.run(iter(batches), got.extend, fn=kill_on_poison)
        restarts = pool.restarts
    by_id = {}
    for r in got:
        assert r["run_id"] not in by_id, f"{r['run_id']} reported twice"
        by_id[r["run_id"]] = r
    assert set(by_id) == set(ids)
    assert all(by_id[r]["status"] == "ok" for r in ids if r != POISON)
    bad = by_id[POISON]
    assert bad["status"] == "failed" and "worker process died" in bad["error"]
    # killed once in its batch, once beside other single runs, then ALONE_DEATHS times alone
    assert restarts == 2 + ALONE_DEATHS and f"({2 + ALONE_DEATHS} times)" in bad["error"]


def test_default_batches_travel_as_one_opaque_pickle():
    # the executors send a batch of the default function as one bytes object (Dask walks
    # every nested container of a task's arguments), and the worker gets the same results
    from palpate.studies import load_spec
    from palpate.studies.executors import _call
    from palpate.studies.runner import execute_batch, execute_pickled
    spec = load_spec({"base": "appendix-a", "set": {"simulation.steps": 2000},
                      "vary": {"environment.stiffness": [5e4, 2e5]},
                      "metrics": {"k": "estimate.stiffness"}})
    tasks = [{"index": r.index, "run_id": r.run_id, "name": r.name, "scenario": r.scenario,
              "metrics": spec.metrics, "keep_signals": None} for r in spec.runs]
    fn, arg = _call(execute_batch, tasks)
    assert fn is execute_pickled and isinstance(arg, bytes)
    strip = [{k: v for k, v in r.items() if k not in ("elapsed", "cpu")} for r in fn(arg)]
    assert strip == [{k: v for k, v in r.items() if k not in ("elapsed", "cpu")}
                     for r in execute_batch(tasks)]
    assert all(r["status"] == "ok" for r in strip)
    assert _call(kill_on_poison, tasks) == (kill_on_poison, tasks)   # other functions: as is


@pytest.mark.parametrize("n, workers, steps", [(40, 2, 100_000), (400, 2, 100_000),
                                               (12, 2, 2_000), (37, 4, 250_000),
                                               (5, 2, 3_000_000)])
def test_guided_batches_with_a_minimum_chunk(n, workers, steps):
    # GSS(k): a batch holds at least min_steps (within the caps and two batches per worker)
    from palpate.studies import DASK_MIN_BATCH_STEPS
    sizes = batch_sizes([steps] * n, workers, min_steps=DASK_MIN_BATCH_STEPS)
    assert sum(sizes) == n and min(sizes) >= 1
    share = math.ceil(n / (2 * workers))
    plain = batch_sizes([steps] * n, workers)
    for k in sizes[:-1]:
        assert (k * steps >= DASK_MIN_BATCH_STEPS or k >= share or k == MAX_BATCH
                or (k + 1) * steps > MAX_BATCH_STEPS)
        assert k * steps <= max(MAX_BATCH_STEPS, steps)
    assert len(sizes) <= len(plain)                       # fewer tasks, never more
    assert len(sizes) >= min(n, 2 * workers)              # each worker keeps two batches
    if (n, workers, steps) == (40, 2, 100_000):
        assert sizes == [10, 10, 10, 10] and plain == [10, 8, 6, 4, 3, 3, 2, 1, 1, 1, 1]


def test_only_dask_batches_with_a_minimum():
    from palpate.studies import DASK_MIN_BATCH_STEPS
    from palpate.studies.executors import DaskExecutor
    assert DaskExecutor("local", 2).min_batch_steps == DASK_MIN_BATCH_STEPS
    assert getattr(LocalPool(2), "min_batch_steps", 0) == 0
