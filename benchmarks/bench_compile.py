"""The compiling work of a first run, measured in a way a noisy machine cannot move: the number
of Python function calls (deterministic for a given tree), beside the CPU seconds.

On a shared VM the wall-clock time of a first run moves by tens of percent from one minute to
the next (``bench_startup.py`` measures it, interleaved).  Nearly all of a first run's
compiling is numba's Python front end (typing, SSA, lowering), so the count of Python calls
that ``cProfile`` makes of ``palpate simulate NAME`` in a fresh numba cache follows the
compiling work closely and comes out the same on every run; ``--baseline SRC`` runs another
source tree for a before/after.  The closed loop's kernel is compiled in the same process
(``PALPATE_COMPILE_AHEAD=0``) so that one process does all the work.

``--leave-out`` measures instead, for each of numba's fast paths
(:mod:`palpate.core.numba_fastpaths`), a first run with every one but that one, interleaved with
a run with all of them and one with none (``PALPATE_NUMBA_FASTPATHS=0``), without cProfile: the
CPU seconds a fast path saves is its median minus the median of "all".

Usage: python benchmarks/bench_compile.py [--presets appendix-a,kv-7.4.1,...] [--rounds 1]
       [--baseline SRC] [--leave-out]
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

PRESETS = ("appendix-a", "kv-7.4.1", "hc-7.4.3", "dither-5.2.2", "dither-hc-7.4.3", "clay-6.2")

CHILD = """
import cProfile, os, pstats, sys, time
out, left_out = sys.argv[2], sys.argv[3]
sys.argv = ["palpate", "simulate", sys.argv[1], "-o", out, "--no-progress"]
from palpate.cli import main
if left_out:
    from palpate.core import numba_fastpaths
    numba_fastpaths.LEFT_OUT.update(left_out.split(","))
profile = cProfile.Profile() if os.environ.get("BENCH_PROFILE", "1") == "1" else None
cpu = time.process_time()
if profile is not None:
    profile.enable()
try:
    main()
except SystemExit:
    pass
if profile is not None:
    profile.disable()
cpu = time.process_time() - cpu
print(pstats.Stats(profile).total_calls if profile is not None else 0, cpu)
"""


def first_run(name: str, work: Path, src: str | None, left_out: str = "",
              profile: bool = True, fastpaths: bool = True) -> tuple[int, float]:
    """(Python calls, CPU seconds) of one first run of ``name`` in a fresh numba cache."""
    cache = tempfile.mkdtemp(prefix="numba-", dir=work)
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, PALPATE_COMPILE_AHEAD="0",
               BENCH_PROFILE="1" if profile else "0",
               PALPATE_NUMBA_FASTPATHS="1" if fastpaths else "0")
    if src:
        env["PYTHONPATH"] = src
    try:
        res = subprocess.run([sys.executable, "-c", CHILD, name, str(work / "run.parquet"),
                              left_out],
                             env=env, capture_output=True, text=True, check=True)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    calls, cpu = res.stdout.split()[-2:]
    return int(calls), float(cpu)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--baseline", metavar="SRC", default=None,
                    help="also measure this source tree (PYTHONPATH=SRC), interleaved")
    ap.add_argument("--leave-out", action="store_true",
                    help="CPU seconds with each fast path left out (see above)")
    args = ap.parse_args()
    if args.leave_out:
        return leave_out(args)
    trees = [("this", None)] + ([("baseline", args.baseline)] if args.baseline else [])
    work = Path(tempfile.mkdtemp(prefix="palpate-compile-"))
    names = args.presets.split(",")
    calls = {(t, n): [] for t, _ in trees for n in names}
    cpu = {(t, n): [] for t, _ in trees for n in names}
    for r in range(args.rounds):
        for name in names:
            for tree, src in (trees if r % 2 == 0 else trees[::-1]):
                c, s = first_run(name, work, src)
                calls[tree, name].append(c)
                cpu[tree, name].append(s)
    print(f"first run of palpate simulate NAME, compile-ahead off ({args.rounds} rounds; "
          "Python calls are deterministic, CPU seconds are medians)")
    head = "".join(f"{'calls ' + t + ' [M]':>21}{'CPU ' + t + ' [s]':>18}" for t, _ in trees)
    if args.baseline:
        head += f"{'calls ratio':>13}"
    print(f"  {'preset':<16}{head}")
    for name in names:
        cells = "".join(f"{statistics.median(calls[t, name]) / 1e6:>21.2f}"
                        f"{statistics.median(cpu[t, name]):>18.2f}" for t, _ in trees)
        if args.baseline:
            ratio = statistics.median(calls["this", name]) / statistics.median(
                calls["baseline", name])
            cells += f"{ratio:>13.3f}"
        print(f"  {name:<16}{cells}")
    shutil.rmtree(work, ignore_errors=True)


def leave_out(args):
    from palpate.core import numba_fastpaths

    configs = [("all", ""), ("none", None)] + [(f"-{n}", n) for n, _ in
                                                numba_fastpaths._BUILDERS]
    work = Path(tempfile.mkdtemp(prefix="palpate-compile-"))
    for name in args.presets.split(","):
        cpu = {c: [] for c, _ in configs}
        for r in range(args.rounds):
            for config, left in (configs if r % 2 == 0 else configs[::-1]):
                cpu[config].append(first_run(name, work, args.baseline, left or "",
                                             profile=False, fastpaths=left is not None)[1])
        base = statistics.median(cpu["all"])
        print(f"{name}: first run CPU [s], compile-ahead off, medians of {args.rounds} "
              "(gain = config - all)")
        for config, _ in configs:
            m = statistics.median(cpu[config])
            print(f"  {config:<20}{m:>8.2f}{m - base:>+8.2f}   "
                  + " ".join(f"{x:.2f}" for x in cpu[config]), flush=True)
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
