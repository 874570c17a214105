"""Sweep machinery speed: local pool 1 vs 2 workers, overhead vs a loop, Dask vs the pool.

A 40-run sweep of ``appendix-a``-sized runs (100 000 steps each; the environment stiffness
varied log-uniformly so that every run differs). Each round times, interleaved:

- ``loop``: ``palpate.simulate`` on the 40 scenarios (built beforehand) in a loop in this
  process: the issue's baseline;
- ``inproc``: what the sweep does, without a pool: expand and validate the spec, then, per run,
  rebuild its scenario, simulate, check it and evaluate its metrics
  (:func:`~palpate.studies.runner.execute_run`), then the results table. pool1 - inproc is
  the cost of the process pool itself; inproc - loop that of the work the loop skips;
- ``pool1`` / ``pool2``: ``palpate.sweep`` on a started local pool of 1 / 2 workers;
- ``dask2``: ``palpate.sweep`` on a started Dask ``LocalCluster`` of 2 worker processes;

and, as a control, the same runs split over 2 independent processes started together against
1 process: the parallel speed-up the machine itself gives at the moment (the ceiling).

Executors are started (and their numba caches warmed) once, outside the timings; their start-up
time is printed separately. Printed: medians, the median paired ratios (speed-up pool1/pool2,
overhead pool1/loop - 1, dask2/pool2) and runs per second. Targets (issue 13): speed-up >= 1.85,
overhead <= 5 %, dask2/pool2 <= 1.15. The speed-up needs two idle cores: on a loaded machine
it measures the load.

Usage: python benchmarks/bench_sweep.py [--runs 40] [--rounds 5] [--steps 100000]
                                        [--kernel exact|fast]
"""
from __future__ import annotations

import argparse
import statistics
import time

from palpate import simulate
from palpate.scenario import SCHEMA
from palpate.studies import load_spec, sweep
from palpate.studies.executors import DaskExecutor, LocalPool
from palpate.studies.runner import execute_run, scenario_from_dict
from palpate.studies.store import results_table


def make_spec(runs: int, steps: int, kernel: str | None) -> dict:
    fixed = {"simulation.steps": steps}
    if kernel is not None:
        if "kernel" in SCHEMA["simulation"]:
            fixed["simulation.kernel"] = kernel
        else:
            print(f"note: this palpate has no simulation.kernel key; --kernel {kernel} ignored")
    return {"base": "appendix-a", "set": fixed,
            "vary": {"environment.stiffness": {"log_uniform": [3e4, 3e5], "num": runs,
                                               "seed": 0}},
            "metrics": {"k": "estimate.stiffness",
                        "k_err": {"relative_error": ["k", "environment.stiffness"]}}}


def _ceiling_worker(values, barrier, queue):
    scs = [scenario_from_dict(v) for v in values]
    simulate(scs[0], progress=False)
    barrier.wait()
    t0 = time.perf_counter()
    for sc in scs:
        simulate(sc, progress=False)
    queue.put(time.perf_counter() - t0)


def ceiling(values: list, procs: int) -> float:
    """Wall time of ``procs`` independent processes simulating ``values`` split between them,
    started together: the machine's own parallel ceiling, without any sweep machinery."""
    import multiprocessing
    ctx = multiprocessing.get_context("spawn")
    barrier, queue = ctx.Barrier(procs), ctx.Queue()
    parts = [values[i::procs] for i in range(procs)]
    ps = [ctx.Process(target=_ceiling_worker, args=(p, barrier, queue)) for p in parts]
    for p in ps:
        p.start()
    times = [queue.get(timeout=600) for _ in ps]
    for p in ps:
        p.join()
    return max(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--kernel", choices=("exact", "fast"), default=None)
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster")
    args = ap.parse_args()

    doc = make_spec(args.runs, args.steps, args.kernel)
    spec = load_spec(doc)
    scenarios = [scenario_from_dict(r.scenario, r.name) for r in spec.runs]
    simulate(scenarios[0])  # compile / load the kernel in this process

    def loop():
        for sc in scenarios:
            simulate(sc, progress=False)

    def inproc():
        sp = load_spec(doc)
        done = {}
        for r in sp.runs:
            out = execute_run({"index": r.index, "run_id": r.run_id, "name": r.name,
                               "scenario": r.scenario, "metrics": sp.metrics,
                               "keep_signals": None})
            done[r.run_id] = out
        return results_table(sp, done)

    values = [r.scenario for r in spec.runs]
    c1 = statistics.median(ceiling(values, 1) for _ in range(3))
    c2 = statistics.median(ceiling(values, 2) for _ in range(3))

    executors = {}
    startup = {}
    for name, make in (("pool1", lambda: LocalPool(1, spec.runs[0].scenario)),
                       ("pool2", lambda: LocalPool(2, spec.runs[0].scenario)),
                       ("dask2", lambda: DaskExecutor("local", 2, spec.runs[0].scenario))):
        if name == "dask2" and args.no_dask:
            continue
        t0 = time.perf_counter()
        ex = make()
        ex.start()
        sweep(doc, executor=ex, progress=False)  # the first sweep: lazy imports on the workers
        startup[name] = time.perf_counter() - t0
        executors[name] = ex

    times = {"loop": [], "inproc": []} | {k: [] for k in executors}
    cpu = {"loop": [], "pool1": []}
    try:
        for _ in range(args.rounds):
            t0, c0 = time.perf_counter(), time.process_time()
            loop()
            times["loop"].append(time.perf_counter() - t0)
            cpu["loop"].append(time.process_time() - c0)
            t0 = time.perf_counter()
            inproc()
            times["inproc"].append(time.perf_counter() - t0)
            for name, ex in executors.items():
                t0 = time.perf_counter()
                st = {}
                df = sweep(doc, executor=ex, progress=False, stats=st)
                times[name].append(time.perf_counter() - t0)
                if name == "pool1":
                    cpu["pool1"].append(st["worker_cpu"] + st["client_cpu"])
                assert (df["status"] == "ok").all() and len(df) == args.runs
    finally:
        for ex in executors.values():
            ex.close()

    n = args.runs
    print(f"{n} runs x {args.steps} steps, {args.rounds} interleaved rounds "
          f"(executor start-up incl. warm-up: "
          + ", ".join(f"{k} {v:.2f} s" for k, v in startup.items()) + ")")
    for name, t in times.items():
        med = statistics.median(t)
        print(f"  {name:6s} median {med * 1e3:8.1f} ms   {n / med:7.1f} runs/s   "
              f"{med / n * 1e3:6.2f} ms/run")

    def ratio(a, b):
        return statistics.median(x / y for x, y in zip(times[a], times[b]))

    sp = ratio("pool1", "pool2")
    ov = ratio("pool1", "loop") - 1
    per_run = statistics.median((x - y) / n for x, y in zip(times["pool1"], times["loop"]))
    print(f"speed-up pool2 vs pool1: {sp:.3f}x (target >= 1.85); this machine's ceiling now: "
          f"{c1 / c2:.3f}x (2 independent processes vs 1, no sweep machinery)")
    print(f"overhead pool1 vs simulate loop: {ov * 100:+.1f} % ({per_run * 1e3:+.2f} ms/run; "
          "target <= 5 %)")
    print(f"  of which the work the loop skips (inproc vs loop): "
          f"{(ratio('inproc', 'loop') - 1) * 100:+.1f} %; the pool itself (pool1 vs inproc): "
          f"{(ratio('pool1', 'inproc') - 1) * 100:+.1f} %")
    cov = statistics.median(x / y for x, y in zip(cpu["pool1"], cpu["loop"])) - 1
    print(f"CPU time, pool1 (worker runs + client) vs simulate loop: {cov * 100:+.1f} % "
          "(less sensitive to other load than wall time)")
    if "dask2" in times:
        print(f"dask LocalCluster(2) / pool2: {ratio('dask2', 'pool2'):.3f} (target <= 1.15)")


if __name__ == "__main__":
    main()
