"""``palpate identify`` on a 10⁶-sample CSV against what a user would write instead.

Run:  /work/venv/bin/python benchmarks/bench_identify.py [--samples 1000000] [--rounds 5]

The recording (t, x, f; no velocity column) is 100 s at 10 kHz of 20 presses into a
Kelvin-Voigt wall (K = 2500 N/m, D = 35 N s/m), 0.1 µm encoder, 0.02 N force noise.  Timed as
whole processes, interleaved, after one warm-up each (numba's cache and the OS file cache warm):

* palpate: ``python -m palpate identify REC --time t --position x --force f --model kv
  --contact threshold -o est.parquet --json`` -- reads, detects the sign and the tare, derives the
  velocity (pseudo-derivative), finds the episodes with back-dated onsets, runs the online
  estimator, fits offline (overall and per episode) and writes the per-sample estimates;
* script: ``pandas.read_csv``, ``numpy.gradient`` velocity, the first threshold crossing as the
  contact position and ``scipy.optimize.least_squares`` of F = K δ + D δ̇ (no output file).

Prints the medians, their ratio (target: palpate ≤ 1.5× the script) and, measured in-process,
how palpate's time splits between reading, preparation, estimation, fitting and writing (the
Parquet file is encoded in a worker thread during the offline fit; "write" is what remains).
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

SCRIPT = r'''
import json, sys
import numpy as np
import pandas as pd
from scipy.optimize import least_squares
df = pd.read_csv(sys.argv[1])
t, x, f = (df[c].to_numpy() for c in ("t", "x", "f"))
v = np.gradient(x, t)
c = f > 0.1
x0 = x[np.argmax(c)]
d = np.maximum(x - x0, 0.0)
m = c & (d > 0)
A = np.column_stack([d[m], v[m]])
sol = least_squares(lambda p: f[m] - A @ p, [1000.0, 10.0])
print(json.dumps({"stiffness": sol.x[0], "damping": sol.x[1]}))
'''


def make_recording(path, n, fs=1e4, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    w = 2 * np.pi * 20 * fs / n          # 20 presses over the recording
    x = 0.004 * np.sin(w * t) - 0.001
    v = 0.004 * w * np.cos(w * t)
    d = np.maximum(x, 0.0)
    f = np.where(d > 0, np.maximum(2500.0 * d + 35.0 * v, 0.0), 0.0) + rng.normal(0, 0.02, n)
    x = np.round(x / 1e-7) * 1e-7
    from palpate.recordings.io import write_signals
    write_signals(path, {"t": t, "x": x, "f": f})


def run(cmd, env):
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    el = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{cmd[:4]} failed ({r.returncode}): {r.stderr.strip()}")
    return el


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as tmp:
        rec = Path(tmp) / "rec.csv"
        make_recording(rec, args.samples)
        script = Path(tmp) / "user_script.py"
        script.write_text(SCRIPT)
        out = Path(tmp) / "est.parquet"
        pal = [sys.executable, "-m", "palpate", "identify", str(rec), "--time", "t",
               "--position", "x", "--force", "f", "--model", "kv", "--contact", "threshold",
               "-o", str(out), "--json"]
        usr = [sys.executable, str(script), str(rec)]
        run(pal, env)  # warm-up (numba cache, file cache)
        run(usr, env)
        res = {"palpate": [], "script": []}
        for _ in range(args.rounds):
            res["palpate"].append(run(pal, env))
            res["script"].append(run(usr, env))
        med = {k: statistics.median(v) for k, v in res.items()}
        print(f"{args.samples} samples, {args.rounds} interleaved rounds (whole processes), "
              "medians:")
        print(f"  palpate identify        {med['palpate']:8.3f} s")
        print(f"  pandas + least_squares  {med['script']:8.3f} s")
        ratio = med["palpate"] / med["script"]
        print(f"  ratio palpate / script  {ratio:8.2f}  (target <= 1.5: "
              f"{'met' if ratio <= 1.5 else 'NOT met'})")
        # in-process split (warm)
        import palpate
        t0 = time.perf_counter()
        import palpate.identification.pipeline  # noqa: F401  (imports: numpy, scipy, numba, pyarrow)
        r = palpate.identify(rec, time="t", position="x", force="f", model="kv",
                             contact="threshold")
        splits = []
        for _ in range(3):
            # as the command does: the estimates are encoded while the offline fit runs, and
            # "write" is what is left of it afterwards
            r = palpate.identify(rec, time="t", position="x", force="f", model="kv",
                                 contact="threshold", output=out)
            t1 = time.perf_counter()
            r.write(out)
            w = time.perf_counter() - t1
            splits.append({**r.timings, "write": w})
        split = {k: statistics.median(s[k] for s in splits) for k in splits[0]}
        total = sum(split.values())
        print("  palpate in-process split (median of 3, s): " + ", ".join(
            f"{k} {v:.3f} ({100 * v / total:.0f} %)" for k, v in split.items()))
        print(f"  estimates: {r.summary['parameters']}; episodes "
              f"{r.summary['contact']['episodes']}; offline {r.summary['offline']['parameters']}")
        del t0
    return med


if __name__ == "__main__":
    main()
