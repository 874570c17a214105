"""Benchmarks of the haptic database (issue 11).

1. Storing an entry with 10⁶ samples (the per-sample signals of an identification: 12 float64
   and 3 integer columns) with ``Database.add`` -- Parquet written, hashed while written,
   fsync'ed, renamed, and the rows inserted in one transaction -- against writing the same
   signals with ``pyarrow.parquet.write_table`` alone.  Interleaved, medians and the ratio
   (target <= 1.3).
2. Matching a query against 10⁵ stored entries (a SQLite database filled with synthetic KV and
   HC entries), ms per query: median over queries (target <= 50 ms), and the time to load the
   matcher from the database.

    python benchmarks/bench_database.py [--rows 1000000] [--entries 100000] [--repeat 7]
"""
from __future__ import annotations

import argparse
import json
import os
import sqlite3
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from palpate.database import Entry, open_database


def _signals(rows: int, rng) -> dict:
    t = np.arange(rows) * 1e-3
    out = {"time": t}
    for name in ("penetration", "velocity", "force", "stiffness", "damping", "exponent",
                 "std_stiffness", "std_damping", "std_exponent", "f_hat", "contact_position"):
        out[name] = np.cumsum(rng.standard_normal(rows)) * 1e-3
    out["in_contact"] = (rng.random(rows) > 0.2).astype(np.int8)
    out["episode"] = np.zeros(rows, dtype=np.int64)
    out["status"] = rng.integers(0, 2, rows).astype(np.int64)
    return out


def _entry(i: int) -> Entry:
    return Entry(name=f"bench-{i}", model="hunt-crossley", method="gauss-newton",
                 parameters={"stiffness": 1e4, "damping": 1e3, "exponent": 1.2},
                 std={"stiffness": 10.0, "damping": 5.0, "exponent": 1e-3},
                 covariance=np.diag([100.0, 25.0, 1e-6]), penetration_range=(0.0, 0.01),
                 velocity_range=(-0.02, 0.02), contact={"time": 1.0, "position": 0.02},
                 fit={"rmse": 0.01, "nrmse": 0.001},
                 source={"kind": "recording", "sha256": "0" * 64, "path": "bench.csv",
                         "format": "csv"})


def bench_store(rows: int, repeat: int, root: Path) -> dict:
    rng = np.random.default_rng(0)
    signals = _signals(rows, rng)
    db = open_database(root / "store.db")
    base, ours = [], []
    for i in range(repeat):
        # fresh content each round, so that the store cannot skip a file it already has
        signals["time"][0] = float(i)
        t0 = time.perf_counter()
        pq.write_table(pa.table(signals), root / "baseline.parquet")
        base.append(time.perf_counter() - t0)
        e = _entry(i)
        from palpate.database.entries import _finalise
        _finalise(e, signals)
        t0 = time.perf_counter()
        db.add(e, signals)
        ours.append(time.perf_counter() - t0)
    db.close()
    b, o = float(np.median(base)), float(np.median(ours))
    return {"rows": rows, "write_table_s": b, "store_s": o, "ratio": o / b,
            "ratios": [x / y for x, y in zip(ours, base)]}


def _fill(path: Path, n: int, rng) -> None:
    """n synthetic entries straight into the palpate schema (one transaction)."""
    db = open_database(path)
    db.close()
    con = sqlite3.connect(path)
    hc = rng.random(n) < 0.6
    k = np.where(hc, 10 ** rng.uniform(3, 5, n), 10 ** rng.uniform(2, 4, n))
    lam = np.where(hc, 10 ** rng.uniform(1, 3.5, n), 10 ** rng.uniform(0, 2.5, n))
    ex = np.where(hc, rng.uniform(1.0, 2.0, n), 1.0)
    dmax = rng.uniform(0.003, 0.02, n)
    rows_src, rows = [], []
    for i in range(n):
        s = np.array([0.02 * k[i], 0.1 * lam[i], 0.01 if hc[i] else 0.0])
        cov = np.diag(s ** 2).tolist()
        rows_src.append((i + 1, "recording", "0" * 64))
        rows.append((i + 1, f"m{i}", "hunt-crossley" if hc[i] else "kelvin-voigt", "bench",
                     k[i], lam[i], ex[i], json.dumps(cov), 0.0, dmax[i], -0.02, 0.02,
                     i + 1, "0" * 64, 0, "0.1.0", "2026-01-01T00:00:00Z"))
    con.execute("BEGIN")
    con.executemany("INSERT INTO sources (id, kind, sha256) VALUES (?, ?, ?)", rows_src)
    con.executemany("INSERT INTO entries (id, name, model, method, stiffness, damping, exponent,"
                    " covariance, penetration_min, penetration_max, velocity_min, velocity_max,"
                    " source_id, signals_sha256, signals_rows, palpate_version, created_at) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", rows)
    con.execute("COMMIT")
    con.close()


def bench_match(n: int, queries: int, root: Path) -> dict:
    rng = np.random.default_rng(1)
    path = root / "match.db"
    _fill(path, n, rng)
    with open_database(path) as db:
        t0 = time.perf_counter()
        m = db.matcher()
        load = time.perf_counter() - t0
    times = []
    for q in range(queries + 1):
        hc = q % 2 == 0
        par = {"stiffness": float(10 ** rng.uniform(3, 5)), "damping": float(10 ** rng.uniform(1, 3)),
               "exponent": float(rng.uniform(1, 2)) if hc else 1.0}
        cov = np.diag([(0.02 * par["stiffness"]) ** 2, (0.1 * par["damping"]) ** 2,
                       1e-4 if hc else 0.0])
        query = ("hunt-crossley" if hc else "kelvin-voigt", par, cov,
                 (0.0, float(rng.uniform(0.005, 0.015))), (-0.02, 0.02))
        t0 = time.perf_counter()
        ranking = m.rank(query, top=10)
        dt = time.perf_counter() - t0
        if q:  # the first call compiles/loads the kernel
            times.append(dt)
        assert len(ranking) == 10
    return {"entries": n, "ms_per_query": 1e3 * float(np.median(times)),
            "ms_min": 1e3 * float(np.min(times)), "load_matcher_s": load}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--entries", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--queries", type=int, default=21)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="palpate-bench-db-") as tmp:
        root = Path(tmp)
        st = bench_store(args.rows, args.repeat, root)
        print(f"store {st['rows']} samples: write_table {st['write_table_s']:.3f} s, "
              f"Database.add {st['store_s']:.3f} s, ratio {st['ratio']:.2f} (target <= 1.3)")
        mt = bench_match(args.entries, args.queries, root)
        print(f"match vs {mt['entries']} entries: {mt['ms_per_query']:.1f} ms/query median "
              f"(min {mt['ms_min']:.1f}; target <= 50), matcher loaded in "
              f"{mt['load_matcher_s']:.2f} s")
    print(json.dumps({"store": st, "match": mt}))


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    main()
