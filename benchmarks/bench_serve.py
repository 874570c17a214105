"""Benchmark of ``palpate serve`` against the physical limit of its path.

The anchor is a minimal C UDP server on the same machine (``benchmarks/udp_echo.c``: it answers
every request with a 13-double reply and does nothing else), measured with the same C client
(``examples/udp_client.c``) in the same run, interleaved with palpate.

* Latency: single-sample datagrams paced at 10 kHz for ``--duration`` s (default 10 s, 1e5
  datagrams) against each server, in ``--segments`` interleaved segments (echo, palpate,
  palpate, echo, ...) so that a burst of load on the machine hits both alike; round-trip
  p50/p99/p99.9 as the median over the segments (robust to a load burst in one segment) and
  pooled over all datagrams, and the ratios of the medians (targets: p50 <= 3x, p99 <= 5x
  the echo server's).
* Loss: replies missing at 10 kHz (target 0).
* Throughput: unpaced, 256 samples per datagram, at most ``--window`` datagrams in flight;
  samples per second (target >= 5e6).

The signal is a 1 Hz press: half of the samples are in contact and update the estimator
(``--full-contact``: all of them).

Run:  PYTHONPATH=src python benchmarks/bench_serve.py [--model kv|hc] [--method NAME]
      [--full-contact] [--duration 10] [--segments 10] [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def build(tmp: Path) -> tuple[Path, Path]:
    client, echo = tmp / "udp_client", tmp / "udp_echo"
    for src, exe in ((ROOT / "examples" / "udp_client.c", client),
                     (ROOT / "benchmarks" / "udp_echo.c", echo)):
        subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-o", str(exe), str(src), "-lm"],
                       check=True)
    return client, echo


def samples_file(path: Path, n: int, rate: float, full_contact: bool = False) -> Path:
    """A Kelvin-Voigt press-and-release signal (t, x, v, f) at ``rate`` Hz (environment at
    0.01 m; in contact half of the time, or always with ``full_contact``)."""
    t = np.arange(n) / rate
    x0, a = (0.0115, 1e-3) if full_contact else (0.01, 2e-3)
    x = x0 + a * np.sin(2 * np.pi * 1.0 * t)
    v = a * 2 * np.pi * np.cos(2 * np.pi * 1.0 * t)
    d = np.maximum(x - 0.01, 0.0)
    f = np.where(d > 0, np.maximum(2500.0 * d + 35.0 * v, 0.0), 0.0)
    np.column_stack((t, x, v, f)).astype("<f8").tofile(path)
    return path


def start_echo(exe: Path):
    p = subprocess.Popen([str(exe), "0"], stdout=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    return p, int(line.split()[1])


def start_palpate(extra):
    env = dict(os.environ)
    env.setdefault("PYTHONPATH", str(ROOT / "src"))
    p = subprocess.Popen([sys.executable, "-m", "palpate", "serve", "--port", "0", "--json",
                          *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=env)
    while True:
        line = p.stderr.readline()
        if not line:
            raise RuntimeError("palpate serve did not start: " + p.stderr.read())
        if "listening on" in line:
            return p, int(line.split("listening on ")[1].split()[0].rsplit(":", 1)[1])


def run_client(exe, port, path, rate, m, timeout_us, window=4, rtt=None):
    extra = ["-R", str(rtt)] if rtt is not None else []
    out = subprocess.run([str(exe), "-p", str(port), "-r", str(rate), "-m", str(m),
                          "-t", str(timeout_us), "-w", str(window), *extra, str(path)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="s per latency run")
    ap.add_argument("--rate", type=float, default=10000.0, help="datagrams per second")
    ap.add_argument("--segments", type=int, default=10,
                    help="interleaved latency segments per server (default 10)")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved throughput rounds")
    ap.add_argument("--throughput-datagrams", type=int, default=20000)
    ap.add_argument("--window", type=int, default=4)
    ap.add_argument("--model", choices=("kv", "hc"), default="kv",
                    help="palpate serve --model (default kv; hc: profile least squares)")
    ap.add_argument("--method", default=None,
                    help="palpate serve --method (default: the model's own)")
    ap.add_argument("--full-contact", action="store_true",
                    help="a signal always in contact (every sample updates the estimator)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="bench_serve."))
    client, echo_exe = build(tmp)
    n_lat = int(args.duration * args.rate)
    n_seg = n_lat // args.segments
    lat_file = samples_file(tmp / "latency.bin", n_seg, args.rate, args.full_contact)
    thr_file = samples_file(tmp / "throughput.bin", 256 * args.throughput_datagrams, 10000.0,
                            args.full_contact)
    extra = ["--model", args.model, "--env-position", "0.01"]
    if args.method:
        extra += ["--method", args.method]
    echo, echo_port = start_echo(echo_exe)
    pal, pal_port = start_palpate(extra)
    timeout_us = 1e6 / args.rate  # one period: the client loop never waits longer
    res = {"echo": [], "palpate": [], "thr_echo": [], "thr_palpate": []}
    rtts = {"echo": [], "palpate": []}
    order = (("echo", echo_port), ("palpate", pal_port))
    try:
        for k in range(args.segments):
            for name, port in (order if k % 2 == 0 else order[::-1]):
                res[name].append(run_client(client, port, lat_file, args.rate, 1, timeout_us,
                                            rtt=tmp / "rtt.bin"))
                rtts[name].append(np.fromfile(tmp / "rtt.bin", dtype=np.float64))
        for r in range(args.rounds):
            for name, port in (order if r % 2 == 0 else order[::-1]):
                res["thr_" + name].append(run_client(client, port, thr_file, 0, 256, 100000,
                                                     args.window))
    finally:
        echo.terminate()
        echo.wait(5)
        pal.terminate()
        out, _ = pal.communicate(timeout=10)
    server_stats = json.loads(out)

    report = {"rate_hz": args.rate, "duration_s": args.duration, "segments": args.segments,
              "full_contact": args.full_contact,
              "model": server_stats["server"]["model"],
              "method": server_stats["server"]["method"], "latency_us": {}, "ratio": {},
              "missing": {}, "throughput_samples_per_s": {},
              "server_processing_time_us": server_stats["processing_time_us"]}
    qs = (("p50", 50), ("p99", 99), ("p99.9", 99.9))
    report["pooled_latency_us"] = {}
    for name in ("echo", "palpate"):
        segs = [a[~np.isnan(a)] for a in rtts[name]]
        report["latency_us"][name] = {k: float(np.median([np.percentile(g, q) for g in segs]))
                                      for k, q in qs}
        pooled = np.concatenate(segs)
        report["pooled_latency_us"][name] = {k: float(np.percentile(pooled, q)) for k, q in qs}
        report["latency_us"][name]["datagrams"] = int(sum(a.size for a in rtts[name]))
        report["missing"][name] = int(sum(np.isnan(a).sum() for a in rtts[name]))
        report["throughput_samples_per_s"][name] = statistics.median(
            x["samples_per_s"] for x in res["thr_" + name])
    for k in ("p50", "p99", "p99.9"):
        report["ratio"][k] = report["latency_us"]["palpate"][k] / report["latency_us"]["echo"][k]
    report["targets_met"] = {"p50<=3x": report["ratio"]["p50"] <= 3.0,
                             "p99<=5x": report["ratio"]["p99"] <= 5.0,
                             "zero_loss": report["missing"]["palpate"] == 0,
                             "throughput>=5e6": report["throughput_samples_per_s"]["palpate"]
                             >= 5e6}
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        lat = report["latency_us"]
        print(f"round trip at {args.rate:.0f} Hz, {n_seg * args.segments} datagrams per server "
              f"in {args.segments} interleaved segments, model {report['model']}, "
              f"method {report['method']}")
        print(f"{'':10s}{'p50 us':>10s}{'p99 us':>10s}{'p99.9 us':>10s}{'missing':>9s}")
        for name in ("echo", "palpate"):
            print(f"{name:10s}{lat[name]['p50']:10.1f}{lat[name]['p99']:10.1f}"
                  f"{lat[name]['p99.9']:10.1f}{report['missing'][name]:9d}")
        r = report["ratio"]
        print(f"{'ratio':10s}{r['p50']:10.2f}{r['p99']:10.2f}{r['p99.9']:10.2f}"
              "   (medians over the segments)")
        pl = report["pooled_latency_us"]
        print("pooled over all datagrams:")
        for name in ("echo", "palpate"):
            print(f"{name:10s}{pl[name]['p50']:10.1f}{pl[name]['p99']:10.1f}"
                  f"{pl[name]['p99.9']:10.1f}")
        tp = report["throughput_samples_per_s"]
        print(f"throughput m=256 unpaced (median of {args.rounds}): palpate "
              f"{tp['palpate']:.3g} samples/s, echo {tp['echo']:.3g} samples/s")
        print("targets:", ", ".join(f"{k} {'yes' if v else 'NO'}"
                                    for k, v in report["targets_met"].items()))
    return report


if __name__ == "__main__":
    main()
