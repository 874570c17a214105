"""Speed of the online estimators against padasip's FilterRLS, in the same process.

Run:  /work/venv/bin/python benchmarks/bench_estimators.py [--samples 1000000] [--rounds 5]

Measures, on the logarithmic Hunt-Crossley regressors ψ = [1, δ̇, ln δ], y = ln f (4.31):

* ns per ``update()`` call from a Python loop (``loop_samples`` samples per round);
* ns per sample of ``update_many`` on ``--samples`` samples (one kernel call);
* ns per sample of ``padasip.filters.FilterRLS(3, mu=β, eps=1/P0, w="zeros").adapt``.

Rounds are interleaved (padasip, update loop, update_many, ...) and medians are printed, with
the ratios against the targets (padasip ≥ 10× slower than ``update()``, ≥ 200× slower than
``update_many``).  JIT compilation is excluded (warm-up call before timing).  The estimator
runs with the same algorithm as FilterRLS (constant forgetting, no anti-windup); the default
configurations (no-arg constructors: constant forgetting with beta = 1 and a bounded trace
for the log method) of every method are timed too, and the no-arg log method is held to the
same >= 200x target.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from palpate.estimation.recursive import make_estimator


def data(n, T=1e-4):
    t = np.arange(n) * T
    w = 2 * np.pi * 2.0
    x = 2e-3 + 1e-3 * np.sin(w * t)
    v = 1e-3 * w * np.cos(w * t)
    f = (1e5 + 1e4 * v) * x ** 1.2
    return x, v, f


def time_update_loop(est, xs, vs, fs):
    u = est.update
    t0 = time.perf_counter()
    for a, b, c in zip(xs, vs, fs):
        u(a, b, c)
    return (time.perf_counter() - t0) / len(xs) * 1e9


def time_update_many(est, x, v, f):
    est.reset()
    t0 = time.perf_counter()
    est.update_many(x, v, f)
    return (time.perf_counter() - t0) / x.size * 1e9


def time_padasip(flt, d, X):
    adapt = flt.adapt
    t0 = time.perf_counter()
    for i in range(d.size):
        adapt(d[i], X[i])
    return (time.perf_counter() - t0) / d.size * 1e9


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--loop-samples", type=int, default=20_000)
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args(argv)

    x, v, f = data(args.samples)
    m = args.loop_samples
    xs, vs, fs = x[:m].tolist(), v[:m].tolist(), f[:m].tolist()
    beta, P0 = 0.999, 100.0
    same = dict(forgetting="constant", forgetting_factor=beta, initial_covariance=P0,
                anti_windup="none")
    est = make_estimator("log", **same)
    others = {name: make_estimator(name) for name in
              ("log", "double-stage", "kelvin-voigt", "gauss-newton", "kalman", "nlms",
               "sliding-window")}
    # warm-up: JIT compile (or load from cache) outside the timings
    est.update(xs[0], vs[0], fs[0])
    est.update_many(x[:10], v[:10], f[:10])
    for e in others.values():
        e.update(xs[0], vs[0], fs[0])
        e.update_many(x[:10], v[:10], f[:10])

    try:
        import padasip as pa
    except ImportError:  # pragma: no cover
        pa = None
    if pa is not None:
        X = np.column_stack([np.ones(m), v[:m], np.log(x[:m])])
        d = np.log(f[:m])

    res = {"update": [], "update_many": [], "padasip": []}
    res.update({f"{k} update_many": [] for k in others})
    for _ in range(args.rounds):
        if pa is not None:
            flt = pa.filters.FilterRLS(3, mu=beta, eps=1.0 / P0, w="zeros")
            res["padasip"].append(time_padasip(flt, d, X))
        est.reset()
        res["update"].append(time_update_loop(est, xs, vs, fs))
        res["update_many"].append(time_update_many(est, x, v, f))
        for k, e in others.items():
            res[f"{k} update_many"].append(time_update_many(e, x, v, f))

    med = {k: statistics.median(t) for k, t in res.items() if t}
    print(f"samples: update_many {args.samples}, update()/padasip loops {m}; "
          f"{args.rounds} interleaved rounds, medians")
    print(f"  log RLS update()          {med['update']:10.1f} ns/call")
    print(f"  log RLS update_many       {med['update_many']:10.1f} ns/sample")
    if "padasip" in med:
        print(f"  padasip FilterRLS.adapt   {med['padasip']:10.1f} ns/sample")
    print("  default configurations, update_many:")
    for k in others:
        print(f"    {k:<16s}        {med[f'{k} update_many']:10.1f} ns/sample")
    if "padasip" in med:
        r1 = med["padasip"] / med["update"]
        r2 = med["padasip"] / med["update_many"]
        print(f"  ratio padasip / update()     {r1:8.1f}  (target >= 10: "
              f"{'met' if r1 >= 10 else 'NOT met'})")
        print(f"  ratio padasip / update_many  {r2:8.1f}  (target >= 200: "
              f"{'met' if r2 >= 200 else 'NOT met'})")
        r3 = med["padasip"] / med["log update_many"]
        print(f"  ratio padasip / update_many, no-arg HuntCrossleyLog()  {r3:8.1f}  (target >= "
              f"200: {'met' if r3 >= 200 else 'NOT met'})")
    # a sanity check that both ran the same algorithm
    if pa is not None:
        e2 = make_estimator("log", **same, initial_stiffness=1.0, initial_damping=0.0,
                            initial_exponent=0.0, min_exponent=-1e9, max_exponent=1e9,
                            max_damping_ratio=1e9)
        th = e2.update_many(x[:m], v[:m], f[:m])[-1]
        flt = pa.filters.FilterRLS(3, mu=beta, eps=1.0 / P0, w="zeros")
        for i in range(m):
            flt.adapt(d[i], X[i])
        dev = float(np.max(np.abs(th - flt.w) / np.maximum(np.abs(flt.w), 1e-300)))
        print(f"  max relative deviation from padasip after {m} samples: {dev:.2e}")
    return med


if __name__ == "__main__":
    main()
