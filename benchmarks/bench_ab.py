"""A/B speed of two source trees of palpate: the closed-loop kernel and the estimators.

Two worker processes, one per tree (each with its own numba cache), are warmed up and then
asked in turn, ABAB... then BABA..., to time the same work in CPU time (``time.process_time``,
so that other load on the machine weighs little).  Prints the medians and the median of the
paired ratios new/base.  Use it to check that a change is no slower:

    git worktree add /tmp/base <rev>        # or: git archive <rev> src | tar -x -C /tmp/base
    python benchmarks/bench_ab.py --base /tmp/base/src [--new src] [--rounds 15]
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

# The module paths before the layout by capability: they import in both trees (in a tree
# after it through palpate._moved, whose DeprecationWarning is silenced here).
WORKER = r'''
import sys, time, warnings, numpy as np
warnings.simplefilter("ignore", DeprecationWarning)
from palpate.core import layout as L
from palpate.core.elastoplastic import EP_NPARAMS, EP_NSTATE
from palpate.core.simulator import run_block
from palpate.estimators import make_estimator
from palpate.scenario import load_scenario
from palpate.simulation import initial_state, kernel_parameters

STEPS, COUNT = 2_000_000, 1000
sc = load_scenario("appendix-a", {"simulation.steps": STEPS, "simulation.log_every": COUNT})
extra = (np.empty((0, 3)), np.zeros(1), np.zeros(1), np.empty((0, L.N_TRACE)),
         np.zeros(EP_NPARAMS), np.zeros(EP_NSTATE))
N = 200_000
t = np.arange(N) * 1e-4
w = 2 * np.pi * 2.0
x = 2e-3 + 1e-3 * np.sin(w * t)
v = 1e-3 * w * np.cos(w * t)
f = (1e5 + 1e4 * v) * x ** 1.2
ests = {m: make_estimator(m) for m in sys.argv[1].split(",")}


def kernel():
    p, s = kernel_parameters(sc), initial_state(sc)
    log = np.empty(((STEPS - 1) // COUNT + 1, L.N_LOG))
    t0 = time.process_time()
    run_block(p, s, 0, STEPS, log, 0, *extra)
    return (time.process_time() - t0) / STEPS


def many(e):
    e.reset()
    t0 = time.process_time()
    e.update_many(x, v, f)
    return (time.process_time() - t0) / N


def one(e, k=20_000):
    e.reset()
    u = e.update
    t0 = time.process_time()
    for i in range(k):
        u(x[i], v[i], f[i])
    return (time.process_time() - t0) / k


kernel()
for e in ests.values():
    many(e)
    one(e, 100)
print("ready", flush=True)
for line in sys.stdin:
    what, _, m = line.strip().partition(" ")
    dt = kernel() if what == "kernel" else (many if what == "many" else one)(ests.get(m))
    print(dt * 1e9, flush=True)
'''

METHODS = ("log", "double-stage", "kelvin-voigt", "gauss-newton", "kalman", "nlms",
           "sliding-window")


def start(src: Path, cache: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache))
    p = subprocess.Popen([sys.executable, "-c", WORKER, ",".join(METHODS)],
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    if p.stdout.readline().strip() != "ready":
        raise SystemExit(f"the worker for {src} failed")
    return p


def ask(p: subprocess.Popen, cmd: str) -> float:
    p.stdin.write(cmd + "\n")
    p.stdin.flush()
    return float(p.stdout.readline())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="src/ of the base tree")
    ap.add_argument("--new", type=Path, default=Path(__file__).resolve().parents[1] / "src")
    ap.add_argument("--rounds", type=int, default=15)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = start(a.base, Path(tmp) / "base")
        new = start(a.new, Path(tmp) / "new")
        cases = [("kernel", "closed loop (appendix-a)")] + \
            [("one log", "log update()")] + [(f"many {m}", f"{m} update_many") for m in METHODS]
        print(f"CPU time, {a.rounds} interleaved rounds, medians (ns per step / sample)")
        for cmd, label in cases:
            rb, rn, ratio = [], [], []
            for r in range(a.rounds):
                if r % 2 == 0:
                    b, n = ask(base, cmd), ask(new, cmd)
                else:
                    n, b = ask(new, cmd), ask(base, cmd)
                rb.append(b)
                rn.append(n)
                ratio.append(n / b)
            print(f"  {label:30s} base {statistics.median(rb):8.1f}  new {statistics.median(rn):8.1f}"
                  f"  median ratio new/base {statistics.median(ratio):.3f}")
        for p in (base, new):
            p.stdin.close()
            p.wait()


if __name__ == "__main__":
    main()
