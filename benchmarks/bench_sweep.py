"""Sweep machinery speed: local pool 1 vs 2 workers, overhead vs a loop, Dask vs the pool.

A 40-run sweep of ``appendix-a``-sized runs (100 000 steps each; the environment stiffness
varied log-uniformly so that every run differs). Each round times, in a shuffled order:

- ``loop``: ``palpate.simulate`` on the 40 scenarios (built beforehand) in a loop in this
  process: the issue's baseline;
- ``inproc``: what the sweep does, without a pool: expand and validate the spec, then, per run,
  rebuild its scenario, simulate, check it and evaluate its metrics
  (:func:`~palpate.studies.runner.execute_run`), then the results table. pool1 - inproc is
  the cost of the process pool itself; inproc - loop that of the work the loop skips;
- ``pool1`` / ``pool2``: ``palpate.sweep`` on a started local pool of 1 / 2 workers;
- ``dask2``: ``palpate.sweep`` on a started Dask ``LocalCluster`` of 2 worker processes;
- ``raw1`` / ``raw2``: the control, the machine's own parallel ceiling at that moment: the same
  runs split over 1 / 2 plain processes (started once, scenarios built, kernel loaded), each
  told to go by a pipe and answering with nothing but its time: no sweep machinery.

Executors are started (and their numba caches warmed) once, outside the timings; their start-up
time is printed separately. ``palpate.sweep`` is timed whole: spec expansion, batching,
dispatch, the results and the table (no ``-o``: no Parquet parts are written). Printed: the
load average, medians, runs per second, and the paired per-round ratios as median [quartiles]:
speed-up pool1/pool2 beside raw1/raw2 in the same rounds, overhead pool1/loop - 1, dask2/pool2;
the same from the fastest quartile of each configuration (the times least disturbed by other
jobs); and CPU time per run (less sensitive to other load than wall time). Targets (issue 13):
speed-up >= 1.85, overhead <= 5 %, dask2/pool2 <= 1.15. The speed-up needs two idle cores: on
a loaded machine it measures the load (read it against raw1/raw2).

With ``--whole`` it times instead what a user runs, whole ``palpate sweep SPEC --workers W``
processes (issue 23: a 320-run sweep of ``kv-7.4.1`` at 10^5 steps; ``--preset``, ``--runs``,
``--steps``), W = 1 and 2, with the workers forked from the warmed client (the default) and
spawned (``PALPATE_SWEEP_START=spawn``, as before), interleaved in a shuffled order per round;
it prints the medians, the speed-up 1 -> 2 workers of each (target >= 1.8) and, separately, the
pool's start-up (``LocalPool(W).start()`` in this process, warm-up included).

Usage: python benchmarks/bench_sweep.py [--runs 40] [--rounds 15] [--steps 100000]
                                        [--kernel exact|fast] [--no-dask] [--seed 0]
       python benchmarks/bench_sweep.py --whole [--preset kv-7.4.1] [--runs 320]
                                        [--rounds 3]
"""
from __future__ import annotations

import argparse
import os
import random
import statistics
import time

from palpate import simulate
from palpate.scenario.schema import SCHEMA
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


def _raw_worker(values, conn):
    """A plain process: build its scenarios, load the kernel, then simulate them on each 'go'."""
    scs = [scenario_from_dict(v) for v in values]
    simulate(scs[0], progress=False)
    conn.send("ready")
    while conn.recv() == "go":
        t0 = time.perf_counter()
        for sc in scs:
            simulate(sc, progress=False)
        conn.send(time.perf_counter() - t0)


class RawProcesses:
    """``procs`` independent processes simulating ``values`` split between them (the ceiling)."""

    def __init__(self, values: list, procs: int):
        import multiprocessing
        ctx = multiprocessing.get_context("spawn")
        self.conns, self.procs = [], []
        for i in range(procs):
            a, b = ctx.Pipe()
            p = ctx.Process(target=_raw_worker, args=(values[i::procs], b), daemon=True)
            p.start()
            self.conns.append(a)
            self.procs.append(p)
        for c in self.conns:
            assert c.recv() == "ready"

    def __call__(self):
        for c in self.conns:
            c.send("go")
        for c in self.conns:
            c.recv()

    def close(self):
        for c, p in zip(self.conns, self.procs):
            c.send("stop")
            p.join(timeout=10)


def _quartiles(xs):
    q = statistics.quantiles(xs, n=4) if len(xs) > 1 else [xs[0]] * 3
    return q[0], statistics.median(xs), q[2]


def whole(args) -> None:
    """Whole ``palpate sweep`` processes, 1 and 2 workers, forked and spawned workers."""
    import shutil
    import subprocess
    import sys
    import tempfile

    runs = args.runs if args.runs != 40 else 320
    rounds = args.rounds if args.rounds != 15 else 3
    tmp = tempfile.mkdtemp(prefix="palpate-bench-sweep-")
    spec = os.path.join(tmp, "spec.toml")
    with open(spec, "w") as fh:
        fh.write(f'base = "{args.preset}"\n[set]\n"simulation.steps" = {args.steps}\n'
                 f'[vary."environment.stiffness"]\nlog_uniform = [3e3, 3e4]\n'
                 f'num = {runs}\nseed = 0\n[metrics]\nk = "estimate.stiffness"\n')
    exe = shutil.which("palpate") or [sys.executable, "-m", "palpate"]
    exe = [exe] if isinstance(exe, str) else exe
    cases = {f"{start}-w{w}": (start, w) for start in ("fork", "spawn") for w in (1, 2)}

    def run(start, w):
        env = dict(os.environ, PALPATE_SWEEP_START=start)
        out = os.path.join(tmp, "results.parquet")
        if os.path.exists(out):
            os.remove(out)  # a sweep resumes from its table: start afresh
        t0 = time.perf_counter()
        subprocess.run(exe + ["sweep", spec, "--workers", str(w), "--no-progress", "-o", out],
                       env=env, check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0

    run("fork", 2)  # the numba cache filled, the bytecode compiled
    times = {k: [] for k in cases}
    rng = random.Random(args.seed)
    for _ in range(rounds):
        order = list(cases)
        rng.shuffle(order)
        for k in order:
            times[k].append(run(*cases[k]))
    print(f"{runs} runs of {args.preset} at {args.steps} steps, whole `palpate sweep` processes, "
          f"{rounds} rounds, load average before {os.getloadavg()[0]:.2f}")
    for k, v in times.items():
        each = ", ".join(f"{x:.2f}" for x in v)
        print(f"  {k:10s} median {statistics.median(v):7.2f} s  ({each})")
    for start in ("fork", "spawn"):
        r = [a / b for a, b in zip(times[f"{start}-w1"], times[f"{start}-w2"])]
        print(f"  speed-up 1 -> 2 workers, {start:5s}: median {statistics.median(r):.3f} "
              f"(min {min(r):.3f}, max {max(r):.3f})   (target >= 1.8)")
    # the pool's own start-up, apart
    from palpate.studies import executors
    for start in ("fork", "spawn"):
        os.environ["PALPATE_SWEEP_START"] = start
        for w in (1, 2):
            t = []
            for _ in range(3):
                t0 = time.perf_counter()
                pool = LocalPool(w, None)
                pool.start()
                t.append(time.perf_counter() - t0)
                pool.close()
            print(f"  pool start-up ({start}, {w} worker{'s' * (w > 1)}): median "
                  f"{statistics.median(t):.2f} s (method used: {executors.start_method()})")
    os.environ.pop("PALPATE_SWEEP_START", None)
    shutil.rmtree(tmp, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--kernel", choices=("exact", "fast"), default=None)
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster")
    ap.add_argument("--seed", type=int, default=0, help="of the order shuffled in each round")
    ap.add_argument("--whole", action="store_true",
                    help="time whole `palpate sweep` processes, fork vs spawn (issue 23)")
    ap.add_argument("--preset", default="kv-7.4.1", help="base preset of --whole")
    args = ap.parse_args()
    if args.whole:
        return whole(args)
    load0 = os.getloadavg()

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
    cases = {"loop": loop, "inproc": inproc}
    startup, closers = {}, []
    cpu, split = {}, {}
    try:
        for name, procs in (("raw1", 1), ("raw2", 2)):
            t0 = time.perf_counter()
            raw = RawProcesses(values, procs)
            closers.append(raw.close)
            startup[name] = time.perf_counter() - t0
            cases[name] = raw
        for name, make in (("pool1", lambda: LocalPool(1, spec.runs[0].scenario)),
                           ("pool2", lambda: LocalPool(2, spec.runs[0].scenario)),
                           ("dask2", lambda: DaskExecutor("local", 2, spec.runs[0].scenario))):
            if name == "dask2" and args.no_dask:
                continue
            t0 = time.perf_counter()
            ex = make()
            ex.start()
            closers.append(ex.close)
            sweep(doc, executor=ex, progress=False)  # the first sweep: lazy imports on workers
            startup[name] = time.perf_counter() - t0

            def run_sweep(ex=ex, name=name):
                st = {}
                df = sweep(doc, executor=ex, progress=False, stats=st)
                assert (df["status"] == "ok").all() and len(df) == args.runs
                cpu.setdefault(name, []).append(st["worker_cpu"] + st["client_cpu"])
                split.setdefault(name, []).append((st["worker_cpu"], st["client_cpu"]))
            cases[name] = run_sweep

        # what this process spends while nobody runs (the in-process Dask scheduler and
        # nannies): part of every configuration's "this process" CPU below
        c0, t0 = time.process_time(), time.perf_counter()
        time.sleep(2.0)
        idle = (time.process_time() - c0) / (time.perf_counter() - t0)
        times = {k: [] for k in cases}
        order = list(cases)
        rng = random.Random(args.seed)
        for _ in range(args.rounds):
            rng.shuffle(order)
            for name in order:
                c0 = time.process_time()
                t0 = time.perf_counter()
                cases[name]()
                times[name].append(time.perf_counter() - t0)
                if name == "loop":
                    cpu.setdefault("loop", []).append(time.process_time() - c0)
    finally:
        for close in reversed(closers):
            close()
    load1 = os.getloadavg()

    n = args.runs
    kernel = args.kernel or "exact (default)"
    print(f"{n} runs x {args.steps} steps, kernel {kernel}, {args.rounds} rounds in shuffled "
          f"order; load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} before, "
          f"{load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f} after")
    print("start-up incl. warm-up (not timed below): "
          + ", ".join(f"{k} {v:.2f} s" for k, v in startup.items()))
    for name, t in times.items():
        lo, med, hi = _quartiles(t)
        print(f"  {name:6s} median {med * 1e3:8.1f} ms [{lo * 1e3:7.1f} .. {hi * 1e3:7.1f}]  "
              f"{n / med:7.1f} runs/s   {med / n * 1e3:6.2f} ms/run")

    def ratio(a, b, shift=0.0):
        return _quartiles([x / y - shift for x, y in zip(times[a], times[b])])

    def fmt(q, pct=False):
        if pct:
            return f"{q[1] * 100:+.1f} % [{q[0] * 100:+.1f} .. {q[2] * 100:+.1f}]"
        return f"{q[1]:.3f} [{q[0]:.3f} .. {q[2]:.3f}]"

    print("paired per-round ratios, median [quartiles]:")
    sp, ceil = ratio("pool1", "pool2"), ratio("raw1", "raw2")
    rel = _quartiles([(a / b) / (c / d) for a, b, c, d in
                      zip(times["pool1"], times["pool2"], times["raw1"], times["raw2"])])
    print(f"  speed-up pool1/pool2      {fmt(sp)}   (target >= 1.85)")
    print(f"  machine's ceiling raw1/raw2 {fmt(ceil)} (2 plain processes vs 1, same rounds)")
    print(f"  speed-up / ceiling        {fmt(rel)}")
    print(f"  overhead pool1/loop - 1   {fmt(ratio('pool1', 'loop', 1.0), True)}   "
          "(target <= 5 %)")
    print(f"    the work the loop skips, inproc/loop - 1  {fmt(ratio('inproc', 'loop', 1), True)}")
    print(f"    the pool itself, pool1/inproc - 1         {fmt(ratio('pool1', 'inproc', 1), True)}")
    print(f"    raw1/loop - 1 (a process of its own)      {fmt(ratio('raw1', 'loop', 1), True)}")
    if "dask2" in times:
        print(f"  dask2/pool2               {fmt(ratio('dask2', 'pool2'))}   (target <= 1.15)")
    # the fastest quartile of each: the estimate least disturbed by other jobs (unpaired)
    q1 = {k: _quartiles(v)[0] for k, v in times.items()}
    line = (f"fastest quartile of each: speed-up {q1['pool1'] / q1['pool2']:.3f}, ceiling "
            f"{q1['raw1'] / q1['raw2']:.3f}, overhead {(q1['pool1'] / q1['loop'] - 1) * 100:+.1f} %")
    if "dask2" in q1:
        line += f", dask2/pool2 {q1['dask2'] / q1['pool2']:.3f}"
    print(line)
    print("CPU time per run (workers' runs + this process), median:")
    for name in ("loop", "pool1", "pool2", "dask2"):
        if name in cpu:
            print(f"  {name:6s} {statistics.median(cpu[name]) / n * 1e3:6.2f} ms/run")
    print(f"  (this process idle: {idle * 1e3:.1f} ms of CPU per second, in every figure)")
    for name in ("pool2", "dask2"):
        if name in split:
            w, c = (statistics.median(x) for x in zip(*split[name]))
            print(f"  {name}: workers {w / n * 1e3:.2f} ms/run, this process {c * 1e3:.1f} ms "
                  "per sweep")
    c = {k: statistics.median(v) for k, v in cpu.items()}
    line = f"  pool1/loop - 1 {(c['pool1'] / c['loop'] - 1) * 100:+.1f} %"
    line += f", pool2/pool1 - 1 {(c['pool2'] / c['pool1'] - 1) * 100:+.1f} %"
    if "dask2" in c:
        line += f", dask2/pool2 - 1 {(c['dask2'] / c['pool2'] - 1) * 100:+.1f} %"
    print(line)


if __name__ == "__main__":
    main()
