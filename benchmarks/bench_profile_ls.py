"""Speed of the profile least-squares Hunt-Crossley estimator (palpate.estimation.profile_ls).

Run:  PYTHONPATH=src python benchmarks/bench_profile_ls.py [--samples 100000] [--rounds 5]
      [--clock cpu|wall]

Times, on a Hunt-Crossley press signal at 10 kHz with the default grid (171 exponents), in
interleaved rounds (medians, ns per sample of process CPU time -- robust to other jobs on a
shared machine; ``--clock wall`` for wall time; JIT compilation excluded by a warm-up call):

* ``trace``: the per-sample path of ``palpate identify`` (one estimate after every sample,
  with the per-sample record);
* ``update_many``: per-sample estimates without the record;
* ``per-block``: :meth:`HuntCrossleyProfileLS.update_block` in blocks of ``--block`` samples
  (one estimate per block, the path of ``palpate serve``), when the estimator has it.

The per-block path is checked to end on the same estimate as the per-sample one, bit for bit.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from palpate.estimation.profile_ls import HuntCrossleyProfileLS


def data(n, T=1e-4):
    t = np.arange(n) * T
    w = 2 * np.pi * 2.0
    d = 1e-3 + 1e-3 * np.sin(w * t)            # penetration (m), always in contact
    v = 1e-3 * w * np.cos(w * t)
    f = (1e4 + 1e3 * v) * d ** 1.3
    return d, v, f


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=100000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--block", type=int, default=256)
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    args = ap.parse_args(argv)
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    d, v, f = data(args.samples)
    n = d.size
    B = args.block

    def run_trace():
        e = HuntCrossleyProfileLS()
        e.trace(d, v, f)
        return e

    def run_many():
        e = HuntCrossleyProfileLS()
        e.update_many(d, v, f)
        return e

    def run_block():
        e = HuntCrossleyProfileLS()
        for i in range(0, n, B):
            e.update_block(d[i:i + B], v[i:i + B], f[i:i + B])
        return e

    cases = {"trace": run_trace, "update_many": run_many}
    if hasattr(HuntCrossleyProfileLS, "update_block"):
        cases["per-block"] = run_block
    warm = HuntCrossleyProfileLS()
    warm.trace(d[:10], v[:10], f[:10])
    warm.update_many(d[:10], v[:10], f[:10])
    if "per-block" in cases:
        warm.update_block(d[:10], v[:10], f[:10])
    times = {k: [] for k in cases}
    last = {}
    for _ in range(args.rounds):
        for name, fn in cases.items():
            t0 = clock()
            last[name] = fn()
            times[name].append(clock() - t0)
    print(f"profile least squares, {n} samples, {HuntCrossleyProfileLS()._stats.shape[1]} "
          f"exponents, median of {args.rounds} interleaved rounds, {args.clock} time")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"{name:12s} {med / n * 1e9:9.1f} ns/sample  {n / med:10.3g} samples/s")
    if "per-block" in last:
        same = np.array_equal(last["per-block"].theta, last["trace"].theta)
        print(f"per-block (blocks of {B}) ends on the per-sample estimate bit for bit: {same}")


if __name__ == "__main__":
    main()
