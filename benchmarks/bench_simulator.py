"""Closed-loop simulator speed: palpate's numba kernel against the Appendix A C program.

Same configuration on both sides (the listing's defaults with STEP steps); C is compiled with
``gcc -O2 -DWRITE=0`` (no file output, a checksum instead) and palpate logs one row in
``COUNT``.  The two are interleaved over ROUNDS rounds; medians and the median paired ratio
palpate/C are printed.  JIT compilation is excluded (one warm-up call).  The C time is the
wall time of its process (exec + run), measured as the minimum-overhead ``subprocess.run``.

``--kernel fast`` times the fast kernel (``simulation.kernel = "fast"``), ``--kernel both`` the two
kernels in the same rounds (C, exact, fast), and also times the fast kernel on
the kv-7.4.1 and hc-7.4.3 presets' closed loops against the exact kernel (kernel calls only,
the library estimators that run beside those presets excluded), and the runs per second of
whole ``palpate.simulate`` calls with each kernel (what a sweep sees).  Pin the process to one CPU
for stable figures (``taskset -c 1 python benchmarks/bench_simulator.py ...``); the load
average is printed, the machine may be shared.

Also times the whole command ``palpate simulate appendix-a -o run.parquet`` with a warm numba
cache, and once with an empty cache (the first-ever run, compiling included); ``--no-cli``
skips that part (see ``benchmarks/bench_startup.py`` for every preset).

Usage: python benchmarks/bench_simulator.py [--steps 2000000] [--rounds 7] [--kernel fast|both]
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

from palpate.core.simulation import layout as L
from palpate.core.simulation.closed_loop import run_block
from palpate.simulation.reference import compile_reference, find_reference_source
from palpate.scenario.schema import load_scenario
from palpate.simulation.parameters import environment_arrays, initial_state, kernel_parameters


def time_palpate(steps: int, count: int, kernel: str = "exact", preset: str = "appendix-a"
                 ) -> float:
    """Wall time of the closed-loop kernel alone on ``preset`` (one block of ``steps``)."""
    sc = load_scenario(preset, {"simulation.steps": steps, "simulation.log_every": count})
    p, s = kernel_parameters(sc), initial_state(sc)
    log = np.empty(((steps - 1) // count + 1, L.N_LOG))
    env_p, env_s = environment_arrays(sc)
    args = (np.empty((0, 3)), np.zeros(1), np.zeros(1), np.empty((0, L.N_TRACE)), env_p, env_s)
    t0 = time.perf_counter()
    run_block(p, s, 0, steps, log, 0, *args, kernel=kernel)
    return time.perf_counter() - t0


def time_c(exe: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run([str(exe)], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def time_command(cmd, env=None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
    return time.perf_counter() - t0


def host_line() -> str:
    """The host as the by-host table of docs/performance.md names it: CPU model, the CPU that
    LLVM compiles for, glibc, numba and llvmlite."""
    import platform

    import llvmlite
    import llvmlite.binding as llvm
    import numba
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            model = next(line.split(":", 1)[1].strip() for line in fh
                         if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    libc = "".join(platform.libc_ver())
    target = numba.config.CPU_NAME or llvm.get_host_cpu_name()  # NUMBA_CPU_NAME, else host
    return (f"host: {model}; LLVM target {target}; {libc}; "
            f"numba {numba.__version__}, llvmlite {llvmlite.__version__}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2_000_000)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--count", type=int, default=1000, help="log one row every COUNT steps")
    ap.add_argument("--kernel", choices=("exact", "fast", "both"), default="exact",
                    help="simulation.kernel timed against the C listing (both: the two "
                         "kernels in the same rounds)")
    ap.add_argument("--no-cli", action="store_true", help="skip the command-line timings")
    args = ap.parse_args()
    src = find_reference_source()
    if src is None:
        sys.exit("thesis_appendix_a.c not found (set PALPATE_SHARED)")
    work = Path(tempfile.mkdtemp(prefix="palpate-bench-"))
    exe = compile_reference({"STEP": args.steps, "COUNT": args.count}, work, src, write=False)

    kernels = ("exact", "fast") if args.kernel == "both" else (args.kernel,)
    for kern in kernels:
        time_palpate(1000, args.count, kern)  # JIT (or cache load), excluded
    load0 = os.getloadavg()[0]
    c_times, p_times, ratios = [], {k: [] for k in kernels}, {k: [] for k in kernels}
    for _ in range(args.rounds):
        tc = time_c(exe)
        c_times.append(tc)
        for kern in kernels:
            tp = time_palpate(args.steps, args.count, kern)
            p_times[kern].append(tp)
            ratios[kern].append(tp / tc)
    mc = statistics.median(c_times)
    print(host_line())
    print(f"closed loop, {args.steps} steps, log every {args.count}, {args.rounds} rounds, "
          f"kernel {args.kernel}; load average {load0:.2f} -> {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} CPUs, affinity {sorted(os.sched_getaffinity(0))}")
    print(f"  C (gcc -O2, WRITE=0) median {mc * 1e3:8.2f} ms  ({mc / args.steps * 1e9:.1f} ns/step)")
    for kern in kernels:
        mp = statistics.median(p_times[kern])
        target = 1.05 if kern == "exact" else 0.6
        print(f"  palpate {kern:<5} kernel median {mp * 1e3:8.2f} ms  "
              f"({mp / args.steps * 1e9:.1f} ns/step)")
        print(f"  median paired ratio palpate {kern}/C = {statistics.median(ratios[kern]):.3f}  "
              f"(target <= {target})")

    if "fast" in kernels:
        for preset in ("kv-7.4.1", "hc-7.4.3"):
            for kern in ("exact", "fast"):
                time_palpate(1000, args.count, kern, preset)
            ex, fa, rs = [], [], []
            for _ in range(args.rounds):
                te = time_palpate(args.steps, args.count, "exact", preset)
                tf = time_palpate(args.steps, args.count, "fast", preset)
                ex.append(te)
                fa.append(tf)
                rs.append(tf / te)
            print(f"  {preset}: exact {statistics.median(ex) / args.steps * 1e9:.1f} ns/step, "
                  f"fast {statistics.median(fa) / args.steps * 1e9:.1f} ns/step, median "
                  f"paired ratio fast/exact = {statistics.median(rs):.3f}")

    if "fast" in kernels:
        # what a sweep sees: whole palpate.simulate calls (scenario, kernel, summary) per second
        from palpate import simulate
        for preset in ("appendix-a", "kv-7.4.1", "hc-7.4.3"):
            rates = {"exact": [], "fast": []}
            for kern in rates:
                simulate(preset, progress=False, simulation__kernel=kern)
            for _ in range(args.rounds):
                for kern in rates:
                    t0 = time.perf_counter()
                    simulate(preset, progress=False, simulation__kernel=kern)
                    rates[kern].append(1.0 / (time.perf_counter() - t0))
            me, mf = statistics.median(rates["exact"]), statistics.median(rates["fast"])
            print(f"  runs per second, palpate.simulate('{preset}') (preset length): exact "
                  f"{me:.1f}, fast {mf:.1f} ({mf / me:.2f}x)")

    if args.no_cli:
        return
    cwd = Path(tempfile.mkdtemp(prefix="palpate-cli-"))
    cmd = [sys.executable, "-m", "palpate", "simulate", "appendix-a", "-o",
           str(cwd / "run.parquet"), "--set", f"simulation.kernel={kernels[-1]}"]
    time_command(cmd)  # make sure the cache is warm
    warm = [time_command(cmd) for _ in range(args.rounds)]
    print(f"  'palpate simulate appendix-a -o run.parquet', warm cache: median "
          f"{statistics.median(warm):.3f} s  (target <= 0.8 s)")
    cold = []
    for _ in range(2):
        env = dict(os.environ, NUMBA_CACHE_DIR=tempfile.mkdtemp(prefix="palpate-numba-"))
        cold.append(time_command(cmd, env))
    print(f"  first-ever run (empty numba cache): median {statistics.median(cold):.3f} s  "
          "(target <= 5 s)")


if __name__ == "__main__":
    main()
