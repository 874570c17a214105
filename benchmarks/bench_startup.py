"""Startup of ``palpate simulate NAME -o run.parquet``: the first run and the warm run.

For each preset, ROUNDS times: the command with an empty numba cache (a new
``NUMBA_CACHE_DIR``, Python bytecode already compiled), then the same command again with that
now-filled cache (the warm run).  Medians over the rounds are printed, with the load average
(the machine may be shared).  A warm-up run before the measurements compiles the bytecode.

``--baseline SRC`` also times another source tree (e.g. ``/work/main/src``, run with
``PYTHONPATH=SRC``) interleaved with this one, so that a before/after comparison sees the same
machine load.  ``--no-ahead`` also times the first runs with ``PALPATE_COMPILE_AHEAD=0`` (the
closed loop's kernel compiled in this process rather than in a child beside it).

The floor of a warm run is printed too: a bare ``import numpy, numba`` process calling one
cached njit function (numba's own start-up), the same with ``pyarrow.parquet`` imported, and
the same loaded within palpate's compile scope (``palpate.core.numba_fastpaths.compiling``:
no ``scipy.linalg`` import for numba's BLAS probe; importing palpate alone changes nothing).
``PYTHONDONTWRITEBYTECODE`` is removed from the children's environment, and the sources are
byte-compiled first, so that "warm bytecode" holds.

Usage: python benchmarks/bench_startup.py [--presets appendix-a,kv-7.4.1,...] [--rounds 3]
       [--kernel exact|fast] [--baseline SRC] [--no-ahead]
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PRESETS = ("appendix-a", "kv-7.4.1", "hc-7.4.3", "dither-5.2.2")


FLOOR = """
import numpy
from numba import njit
{extra}
@njit(cache=True)
def one(x):
    return x + 1.0
{call}
"""


def _env(cache: str, src: str | None = None, ahead: bool = True) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if src:
        env["PYTHONPATH"] = src
    if not ahead:
        env["PALPATE_COMPILE_AHEAD"] = "0"
    return env


def run_once(name: str, out: Path, cache: str, kernel: str | None, src: str | None = None,
             ahead: bool = True) -> float:
    cmd = [sys.executable, "-m", "palpate", "simulate", name, "-o", str(out), "--no-progress"]
    if kernel:
        cmd += ["--set", f"simulation.kernel={kernel}"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=_env(cache, src, ahead))
    return time.perf_counter() - t0


def run_floor(path: Path, cache: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, str(path)], check=True, env=_env(cache))
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--kernel", default=None, help="simulation.kernel (default: the preset's)")
    ap.add_argument("--baseline", metavar="SRC", default=None,
                    help="also time this source tree (PYTHONPATH=SRC), interleaved")
    ap.add_argument("--no-ahead", action="store_true",
                    help="also time first runs with PALPATE_COMPILE_AHEAD=0")
    args = ap.parse_args()
    import palpate
    for _, src in [("this", None)] + ([("baseline", args.baseline)] if args.baseline else []):
        root = src or str(Path(palpate.__file__).parents[1])
        subprocess.run([sys.executable, "-m", "compileall", "-q", root], check=False,
                       stdout=subprocess.DEVNULL)
    work = Path(tempfile.mkdtemp(prefix="palpate-startup-"))
    out = work / "run.parquet"
    names = args.presets.split(",")
    trees = [("this", None)] + ([("baseline", args.baseline)] if args.baseline else [])
    for _, src in trees:  # bytecode (and a throw-away cache)
        for name in names:
            run_once(name, out, str(work / "cache-warmup"), args.kernel, src)
    first = {(t, n): [] for t, _ in trees for n in names}
    warm = {(t, n): [] for t, _ in trees for n in names}
    serial = {n: [] for n in names}
    floors = {"numba": [], "numba + pyarrow": [], "numba + palpate.core": []}  # (scope)
    floor_files = {}
    scope = ("from palpate.core.numba_fastpaths import compiling",
             "with compiling():\n    one(1.0)")
    for k, (extra, call) in (("numba", ("", "one(1.0)")),
                             ("numba + pyarrow", ("import pyarrow.parquet", "one(1.0)")),
                             ("numba + palpate.core", scope)):
        floor_files[k] = work / f"floor{len(floor_files)}.py"
        floor_files[k].write_text(FLOOR.format(extra=extra, call=call))
        run_floor(floor_files[k], str(work / "cache-floor"))
    loads = []
    for _ in range(args.rounds):
        for k, path in floor_files.items():
            floors[k].append(run_floor(path, str(work / "cache-floor")))
        for name in names:  # interleaved over presets and trees
            for tree, src in trees:
                cache = tempfile.mkdtemp(prefix="numba-", dir=work)
                loads.append(os.getloadavg()[0])
                first[tree, name].append(run_once(name, out, cache, args.kernel, src))
                warm[tree, name].append(run_once(name, out, cache, args.kernel, src))
                shutil.rmtree(cache, ignore_errors=True)
            if args.no_ahead:
                cache = tempfile.mkdtemp(prefix="numba-", dir=work)
                serial[name].append(run_once(name, out, cache, args.kernel, None, ahead=False))
                shutil.rmtree(cache, ignore_errors=True)
    print(f"palpate simulate NAME -o run.parquet ({args.rounds} rounds, kernel "
          f"{args.kernel or 'as preset'}; load average 1 min: median "
          f"{statistics.median(loads):.2f}, max {max(loads):.2f} on {os.cpu_count()} CPUs)")
    head = "".join(f"{'first ' + t + ' [s]':>20}{'warm ' + t + ' [s]':>19}" for t, _ in trees)
    if args.no_ahead:
        head += f"{'first, no ahead [s]':>22}"
    print(f"  {'preset':<16}{head}")
    for name in names:
        cells = "".join(f"{statistics.median(first[t, name]):>20.2f}"
                        f"{statistics.median(warm[t, name]):>19.2f}" for t, _ in trees)
        if args.no_ahead:
            cells += f"{statistics.median(serial[name]):>22.2f}"
        print(f"  {name:<16}{cells}")
    print("  floor of a warm run: " + ", ".join(
        f"{k} {statistics.median(v):.2f} s" for k, v in floors.items())
          + " (one cached njit function)")
    shutil.rmtree(work, ignore_errors=True)

if __name__ == "__main__":
    main()
