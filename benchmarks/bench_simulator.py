"""Closed-loop simulator speed: palpate's numba kernel against the Appendix A C program.

Same configuration on both sides (the listing's defaults with STEP steps); C is compiled with
``gcc -O2 -DWRITE=0`` (no file output, a checksum instead) and palpate logs one row in
``COUNT``.  The two are interleaved over ROUNDS rounds; medians and the median paired ratio
palpate/C are printed.  JIT compilation is excluded (one warm-up call).  The C time is the
wall time of its process (exec + run), measured as the minimum-overhead ``subprocess.run``.

Also times the whole command ``palpate simulate appendix-a -o run.parquet`` with a warm numba
cache, and once with an empty cache (the first-ever run, compiling included).

Usage: python benchmarks/bench_simulator.py [--steps 2000000] [--rounds 7]
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from palpate.core import layout as L
from palpate.core.elastoplastic import EP_NPARAMS, EP_NSTATE
from palpate.core.simulator import run_block
from palpate.reference import compile_reference, find_reference_source
from palpate.scenario import load_scenario
from palpate.simulation import initial_state, kernel_parameters


def time_palpate(steps: int, count: int) -> float:
    sc = load_scenario("appendix-a", {"simulation.steps": steps, "simulation.log_every": count})
    p, s = kernel_parameters(sc), initial_state(sc)
    log = np.empty(((steps - 1) // count + 1, L.N_LOG))
    args = (np.empty((0, 3)), np.zeros(1), np.zeros(1), np.empty((0, L.N_TRACE)),
            np.zeros(EP_NPARAMS), np.zeros(EP_NSTATE))
    t0 = time.perf_counter()
    run_block(p, s, 0, steps, log, 0, *args)
    return time.perf_counter() - t0


def time_c(exe: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run([str(exe)], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def time_command(cmd, env=None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2_000_000)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--count", type=int, default=1000, help="log one row every COUNT steps")
    args = ap.parse_args()
    src = find_reference_source()
    if src is None:
        sys.exit("thesis_appendix_a.c not found (set PALPATE_SHARED)")
    work = Path(tempfile.mkdtemp(prefix="palpate-bench-"))
    exe = compile_reference({"STEP": args.steps, "COUNT": args.count}, work, src, write=False)

    time_palpate(1000, args.count)  # JIT (or cache load), excluded
    c_times, p_times, ratios = [], [], []
    for _ in range(args.rounds):
        tc = time_c(exe)
        tp = time_palpate(args.steps, args.count)
        c_times.append(tc)
        p_times.append(tp)
        ratios.append(tp / tc)
    mc, mp = statistics.median(c_times), statistics.median(p_times)
    print(f"closed loop, {args.steps} steps, log every {args.count}, {args.rounds} rounds")
    print(f"  C (gcc -O2, WRITE=0) median {mc * 1e3:8.2f} ms  ({mc / args.steps * 1e9:.1f} ns/step)")
    print(f"  palpate kernel       median {mp * 1e3:8.2f} ms  ({mp / args.steps * 1e9:.1f} ns/step)")
    print(f"  median paired ratio palpate/C = {statistics.median(ratios):.3f}  (target <= 1.05)")

    cwd = Path(tempfile.mkdtemp(prefix="palpate-cli-"))
    cmd = [sys.executable, "-m", "palpate", "simulate", "appendix-a", "-o",
           str(cwd / "run.parquet")]
    time_command(cmd)  # make sure the cache is warm
    warm = [time_command(cmd) for _ in range(args.rounds)]
    print(f"  'palpate simulate appendix-a -o run.parquet', warm cache: median "
          f"{statistics.median(warm):.3f} s  (target <= 0.8 s)")
    cold = []
    for _ in range(2):
        env = dict(os.environ, NUMBA_CACHE_DIR=tempfile.mkdtemp(prefix="palpate-numba-"))
        cold.append(time_command(cmd, env))
    print(f"  first-ever run (empty numba cache): median {statistics.median(cold):.3f} s  "
          "(target <= 3 s)")


if __name__ == "__main__":
    main()
