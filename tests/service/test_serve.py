"""palpate serve: the UDP estimation service (design.md §10), its clients and its CLI.

All traffic stays on 127.0.0.1; servers bind port 0 and report their port; every test has a
bounded count and time and stops its server by itself.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import resource
import shutil
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lfilter

import palpate
from palpate.cli import entry as cli
from palpate.service.client import EstimatorClient, decode_reply, encode_request
from palpate.core.service import server as K
from palpate.estimation.recursive import make_estimator
from palpate.service.server import Server, StreamPipeline
from palpate.identification.streaming import StreamingIdentifier, methods

ROOT = Path(__file__).resolve().parents[2]
HOST = "127.0.0.1"


# ----------------------------------------------------------------------------- helpers
@contextlib.contextmanager
def running(pipeline, **kw):
    """A Server on 127.0.0.1:0 in a thread; yields (server, stats dict filled at exit)."""
    server = Server(pipeline, HOST, 0, **kw)
    out = {}
    th = threading.Thread(target=lambda: out.update(server.serve()), daemon=True)
    th.start()
    try:
        yield server, out
    finally:
        server.stop()
        th.join(10)
        assert not th.is_alive(), "server thread did not stop"


def kv_recording(n=3000, rate=1000.0, K_=2500.0, D=35.0, x_env=0.01, seed=0):
    """Repeated presses into a Kelvin-Voigt environment (true velocity)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    w = 2 * np.pi * np.array([0.9, 2.3])
    a = rng.uniform(0.5, 1.0, 2) * 2e-3
    x = x_env - 1e-3 + a[0] * (1 - np.cos(w[0] * t)) + a[1] * np.sin(w[1] * t) ** 2
    v = a[0] * w[0] * np.sin(w[0] * t) + a[1] * w[1] * np.sin(2 * w[1] * t)
    d = np.maximum(x - x_env, 0.0)
    f = np.where(d > 0, K_ * d + D * v, 0.0)
    f = np.maximum(f, 0.0)
    return t, x, v, f


def hc_recording(n=3000, rate=1000.0, k=1e4, lam=1e3, nexp=1.2, x_env=0.02):
    t = np.arange(n) / rate
    w = 2 * np.pi * 1.3
    x = x_env - 5e-4 + 4e-3 * np.sin(w * t) ** 2
    v = 4e-3 * w * np.sin(2 * w * t)
    d = np.maximum(x - x_env, 0.0)
    f = np.maximum((k + lam * v) * d ** nexp, 0.0)
    return t, x, v, f


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def offline(x, v, f, env, method="kelvin-voigt", **options):
    """The estimator run at once on the samples in contact (penetration > 0)."""
    d = np.maximum(x - env, 0.0)
    inside = d > 0
    e = make_estimator(method, **options)
    e.update_many(d[inside], v[inside], f[inside])
    return e


def stream_blocks(client, t, x, v, f, m):
    last = None
    for i in range(0, t.size, m):
        last = client.send(t[i:i + m], x[i:i + m], v[i:i + m], f[i:i + m])
    return last


# ----------------------------------------------------------------------------- pipeline
def test_pipeline_equals_update_many_known_contact():
    t, x, v, f = kv_recording()
    r = StreamPipeline("kv", env_position=0.01, min_updates=10).run(t, x, v, f)
    e = offline(x, v, f, 0.01)
    for name, val in e.parameters.items():
        assert rel(getattr(r, name), val) <= 1e-12
    for name, val in e.std.items():
        assert abs(getattr(r, "std_" + name) - val) <= 1e-12 * max(abs(val), 1.0)
    assert r.status == 0 and r.contact_position == 0.01 and r.t == t[-1]


def test_pipeline_threshold_contact_matches_detector():
    """Force-threshold contact (release at half the threshold, each press its own contact
    position) equals the ThresholdContactDetector and the estimator fed the pressed samples."""
    from palpate.detection.detectors import ThresholdContactDetector
    t, x, v, f = hc_recording()
    p = StreamPipeline("hc", "double-stage", force_threshold=0.5)
    r, log = p.run(t, x, v, f, log=True)
    det = ThresholdContactDetector(threshold=0.5, arm_time=t[0] - 1.0, release=0.25, rearm=True)
    flag = det.process(t, x, f).flag
    presses = [e for e in det.events if e["type"] == "contact"]
    assert len(presses) >= 2
    xc = np.full(t.size, np.nan)
    for e in presses:
        xc[t >= e["time"]] = e["position"]
    delta = np.where(flag, np.maximum(x - xc, 0.0), 0.0)
    np.testing.assert_array_equal(log["penetration"], delta)
    assert r.contact_position == presses[-1]["position"]
    e = make_estimator("double-stage")
    e.update_many(delta[flag], v[flag], f[flag])
    for name, val in e.parameters.items():
        assert rel(getattr(r, name), val) <= 1e-12


def test_derived_velocity_is_the_pseudo_derivative():
    """v = NaN: the listing's pseudo-derivative v_k = G (x_k - xi_{k-1}),
    xi_k = xi_{k-1} + T (v_{k-1} + v_k) / 2; at a constant step T it is the filter
    G (1 - z^-1) / (1 + (GT/2 - 1) z^-1 + (GT/2) z^-2), checked with scipy.signal.lfilter."""
    t, x, v, f = kv_recording(n=2000, rate=10000.0)
    G, T = 4000.0, 1e-4
    _, log = StreamPipeline("kv", env_position=0.01, derivative_cutoff=G).run(
        t, x, np.full_like(t, np.nan), f, log=True)
    ref = lfilter([G, -G], [1.0, G * T / 2 - 1, G * T / 2], x - x[0])
    np.testing.assert_allclose(log["velocity_used"], ref, rtol=1e-9, atol=1e-12)
    assert np.all(np.isnan(log["velocity"]))


@pytest.mark.parametrize("method", sorted(set(methods()) - {"unbiased"}))
def test_parameter_std_twin_of_estimator_std(method):
    t, x, v, f = hc_recording(n=1500)
    e = methods()[method]()
    d = np.maximum(x - 0.02, 0.0)
    e.update_many(d, v, f)
    out = np.zeros(3)
    if method == "profile":
        K.profile_std(e._state, e._stats, out)
    else:
        from palpate.service.server import std_mode
        state, prm, _, _ = e.kernel_arrays
        K.parameter_std(state, prm, std_mode(e), e.log_parameterised, out)
    for j, name in enumerate(("stiffness", "damping", "exponent")):
        ref = e.std[name]
        if math.isnan(ref):
            assert math.isnan(out[j])
        else:
            assert abs(out[j] - ref) <= 1e-12 * max(abs(ref), 1e-300)


# ----------------------------------------------------------------------------- acceptance
@pytest.mark.parametrize("m", [1, 10, 256])
def test_online_equals_offline(m):
    """Stream a recording m samples per datagram: the last reply equals the estimator run
    on the same samples at once."""
    t, x, v, f = kv_recording(n=2560)
    with running(StreamPipeline("kv", env_position=0.01)) as (server, stats):
        with EstimatorClient(*server.address) as c:
            last = stream_blocks(c, t, x, v, f, m)
    e = offline(x, v, f, 0.01)
    for name, val in e.parameters.items():
        assert rel(getattr(last, name), val) <= 1e-12
    # palpate identify with the same options on the same samples (its online estimate)
    ident = palpate.identify((t, x, f, v), model="kv", env_position=0.01, force_sign="keep",
                             tare="none").summary["parameters"]
    for name in ("stiffness", "damping", "exponent"):
        assert rel(getattr(last, name), ident[name]) <= 1e-12
    assert last.status == 0 and last.sequence == (t.size + m - 1) // m - 1
    assert stats["samples"] == t.size and stats["lost"] == 0 and stats["rejected"] == 0
    assert stats["datagrams"] == stats["replies"] == (t.size + m - 1) // m


@pytest.mark.parametrize("m", [1, 10, 256])
def test_online_equals_offline_hc_profile(m):
    """--model hc with its default method (profile least squares, solved once per datagram):
    the last reply equals palpate identify (a solve after every sample) with the same options
    on the same samples, and the estimator's per-sample trace: the parameters, the a-priori
    force estimate of the last sample in contact and the standard deviations."""
    t, x, v, f = hc_recording(n=2560)
    with running(StreamPipeline("hc", env_position=0.02)) as (server, stats):
        with EstimatorClient(*server.address) as c:
            last = stream_blocks(c, t, x, v, f, m)
    ident = palpate.identify((t, x, f, v), model="hc", env_position=0.02, force_sign="keep",
                             tare="none").summary
    assert ident["method"] == "profile"
    for name in ("stiffness", "damping", "exponent"):
        assert rel(getattr(last, name), ident["parameters"][name]) <= 1e-12
    from palpate.estimation.profile_ls import HuntCrossleyProfileLS
    inside = x > 0.02
    e = HuntCrossleyProfileLS()
    tr = e.trace(x[inside] - 0.02, v[inside], f[inside])
    assert (last.stiffness, last.damping, last.exponent) == tuple(e.theta)
    assert last.force_estimate == tr.f_hat[-1]
    for name, val in e.std.items():  # the compiled twin of .std (S⁻¹ in closed form)
        assert rel(getattr(last, "std_" + name), val) <= 1e-12
    assert last.status == 0 and last.sequence == (t.size + m - 1) // m - 1
    assert stats["samples"] == t.size and stats["lost"] == 0 and stats["rejected"] == 0


@pytest.mark.parametrize("m, method", [(1, "gauss-newton"), (10, "gauss-newton"),
                                       (256, "gauss-newton"), (10, None), (1, "double-stage")])
def test_online_equals_offline_derived_velocity(m, method):
    """v = NaN (server-derived velocity, x and f delayed by 1/G), Hunt-Crossley methods
    (None: the default, profile least squares): the replies equal palpate identify's online
    estimator (palpate.identification.streaming) on the same samples."""
    t, x, v, f = hc_recording(n=2560, rate=10000.0)
    nan = np.full_like(t, np.nan)
    with running(StreamPipeline("hc", method, env_position=0.02)) as (server, _):
        with EstimatorClient(*server.address) as c:
            last = stream_blocks(c, t, x, nan, f, m)
    ident = StreamingIdentifier("hc", method, env_position=0.02).process(t, x, nan, f)
    for name in ("stiffness", "damping", "exponent"):
        assert rel(getattr(last, name), ident[name][-1]) <= 1e-12
    assert last.status == 0
    if method is None:  # and palpate identify itself, deriving the velocity
        summary = palpate.identify((t, x, f), model="hc", env_position=0.02, force_sign="keep",
                                   tare="none").summary
        for name in ("stiffness", "exponent"):
            assert rel(getattr(last, name), summary["parameters"][name]) <= 1e-12


def _gcc(tmp_path, source, name):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed: cannot build the C client")
    exe = tmp_path / name
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Werror", "-o", str(exe), str(source),
                    "-lm"], check=True, capture_output=True, timeout=60)
    return exe


def test_c_client_replays_simulated_run_at_10khz(tmp_path):
    """examples/udp_client.c replays a simulated hc-7.4.2 run at 10 kHz; the final reply
    equals the in-process estimator on the samples the server received."""
    import palpate
    exe = _gcc(tmp_path, ROOT / "examples" / "udp_client.c", "udp_client")
    sc = palpate.load_scenario("hc-7.4.2", {"simulation.log_every": 1,
                                            "simulation.steps": 20000})
    s = palpate.simulate(sc, progress=False).signals
    t, x, v, f = s["time"], s["x_slave"], s["v_slave_pd"], s["f_slave_rfob"]
    samples = tmp_path / "run.bin"
    np.column_stack((t, x, v, f)).astype("<f8").tofile(samples)
    log = tmp_path / "serve.parquet"
    pipe = StreamPipeline("hc", "double-stage", env_position=sc.environment.position)
    with running(pipe, log=log, log_chunk_rows=4096) as (server, stats):
        res = subprocess.run([str(exe), "-p", str(server.address[1]), "-r", "10000", "-m", "1",
                              "-t", "100", "-o", str(tmp_path / "replies.bin"), str(samples)],
                             capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    # paced at 10 kHz (the loop may fall behind on a loaded machine, never run ahead)
    assert summary["datagrams"] == t.size and summary["elapsed_s"] >= (t.size - 1) * 1e-4
    replies = np.fromfile(tmp_path / "replies.bin", dtype="<f8").reshape(-1, 13)
    final = decode_reply(replies[np.argmax(replies[:, 1])].tobytes())
    import pyarrow.parquet as pq
    got = pq.read_table(log).to_pydict()
    seq = np.asarray(got["sequence"])
    assert stats["samples"] == seq.size == t.size - stats["lost"]
    np.testing.assert_array_equal(np.asarray(got["force"]), f[seq])
    ref = pipe.run(t[seq], x[seq], v[seq], f[seq])
    assert final.sequence == seq[-1]
    for name in ("stiffness", "damping", "exponent", "force_estimate", "std_stiffness"):
        assert rel(getattr(final, name), getattr(ref, name)) <= 1e-12
    e = offline(x[seq], v[seq], f[seq], sc.environment.position, "double-stage")
    assert rel(final.stiffness, e.parameters["stiffness"]) <= 1e-12
    assert final.status == 0 and final.in_contact


def test_c_client_never_blocks_its_loop_longer_than_a_period(tmp_path):
    """Against a server that never answers, the paced C client keeps its 10 kHz schedule
    (a 1 ms reply timeout never stalls it) and reports every reply missing."""
    exe = _gcc(tmp_path, ROOT / "examples" / "udp_client.c", "udp_client")
    n = 3000
    t = np.arange(n) * 1e-4
    np.column_stack((t, t, t, t)).astype("<f8").tofile(tmp_path / "s.bin")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as silent:
        silent.bind((HOST, 0))
        res = subprocess.run([str(exe), "-p", str(silent.getsockname()[1]), "-r", "10000",
                              "-t", "1000", str(tmp_path / "s.bin")], capture_output=True,
                             text=True, timeout=30)
    summary = json.loads(res.stdout)
    assert summary["replies"] == 0 and summary["missing"] == n
    # n periods of 100 us plus the final wait of max(timeout, 10 ms); n timeouts would be 3 s
    assert (n - 1) * 1e-4 <= summary["elapsed_s"] < n * 1e-4 + 0.25


def test_loss_is_counted_and_estimates_use_what_arrives():
    rng = np.random.default_rng(3)
    t, x, v, f = kv_recording(n=2000)
    m = 10
    nd = t.size // m
    skip = set(rng.choice(np.arange(1, nd), size=17, replace=False).tolist())
    keep = np.ones(t.size, bool)
    with running(StreamPipeline("kv", env_position=0.01)) as (server, stats):
        with EstimatorClient(*server.address) as c:
            for k in range(nd):
                sl = slice(k * m, (k + 1) * m)
                if k in skip:
                    keep[sl] = False
                    continue
                c.send_datagram(encode_request(k, t[sl], x[sl], v[sl], f[sl]))
                last = c.wait(k, 2.0)
    e = offline(x[keep], v[keep], f[keep], 0.01)
    for name, val in e.parameters.items():
        assert rel(getattr(last, name), val) <= 1e-12
    assert stats["lost"] == 17 and stats["samples"] == keep.sum()


def test_sequence_zero_resets_the_stream():
    t, x, v, f = kv_recording(n=1200)
    pipe = StreamPipeline("kv", env_position=0.01, min_updates=10)
    with running(pipe) as (server, stats):
        with EstimatorClient(*server.address) as c:
            stream_blocks(c, t[:600], x[:600], v[:600], f[:600], 50)
            c.reset()
            t2 = t[600:] - t[600]  # time may restart in a new episode
            last = stream_blocks(c, t2, x[600:], v[600:], f[600:], 50)
    ref = pipe.run(t2, x[600:], v[600:], f[600:])
    assert last == ref._replace(sequence=last.sequence)
    assert stats["lost"] == 0 and stats["rejected"] == 0


def _raise_nofile(n):
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < n:
        if hard != resource.RLIM_INFINITY and hard < n:
            pytest.skip(f"needs {n} open files, the hard limit is {hard}")
        resource.setrlimit(resource.RLIMIT_NOFILE, (n, hard))
    return soft, hard


def test_many_senders_evict_but_never_a_live_stream():
    old = _raise_nofile(2048)
    t, x, v, f = kv_recording(n=2000)
    pipe = StreamPipeline("kv", env_position=0.01)
    socks = []
    try:
        with running(pipe, max_streams=64) as (server, stats):
            with EstimatorClient(*server.address) as live:
                j = 0
                probe = encode_request(0, 0.0, 0.011, 0.0, 1.0)
                for i in range(1000):
                    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                    s.bind((HOST, 0))
                    s.settimeout(2.0)
                    socks.append(s)
                    s.sendto(probe, server.address)
                    assert len(s.recv(200)) == 104
                    if i % 5 == 0:
                        last = live.send(t[j:j + 10], x[j:j + 10], v[j:j + 10], f[j:j + 10])
                        j += 10
                live_addr = live._sock.getsockname()
                alive = server.streams
    finally:
        for s in socks:
            s.close()
        resource.setrlimit(resource.RLIMIT_NOFILE, old)
    assert len({s for s in alive}) == 64 and tuple(live_addr) in alive
    assert stats["streams"] == 1001 and stats["evicted"] == 1001 - 64
    assert stats["active_streams"] == 64
    e = offline(x[:j], v[:j], f[:j], 0.01)
    for name, val in e.parameters.items():  # one estimator saw every live sample
        assert rel(getattr(last, name), val) <= 1e-12


def test_idle_timeout_ends_a_stream():
    t, x, v, f = kv_recording(n=400)
    pipe = StreamPipeline("kv", env_position=0.01, min_updates=1)
    with running(pipe, idle_timeout=0.2) as (server, stats):
        with EstimatorClient(*server.address) as a, EstimatorClient(*server.address) as b:
            a.send(t[:200], x[:200], v[:200], f[:200])
            time.sleep(0.5)
            b.send(t[:10], x[:10], v[:10], f[:10])
            assert tuple(a._sock.getsockname()) not in server.streams
            last = a.send(t[200:], x[200:], v[200:], f[200:])  # sequence 1: a new stream
    assert stats["expired"] == 1 and stats["streams"] == 3
    ref = pipe.run(t[200:], x[200:], v[200:], f[200:])
    assert last.stiffness == ref.stiffness and last.damping == ref.damping


def test_rejected_requests_change_nothing():
    t, x, v, f = kv_recording(n=600)
    pipe = StreamPipeline("kv", env_position=0.01)
    with running(pipe) as (server, stats):
        with EstimatorClient(*server.address) as c:
            good = stream_blocks(c, t[:300], x[:300], v[:300], f[:300], 30)
            bad = [(np.nan, 0.011, 0.0, 1.0), (t[300], np.inf, 0.0, 1.0),
                   (t[300], 0.011, -np.inf, 1.0), (t[300], 0.011, 0.0, np.nan),
                   (t[10], 0.011, 0.0, 1.0)]
            for b in bad:
                r = c.send(*b)
                assert r.status == 2
                assert r._replace(sequence=0, status=0) == good._replace(sequence=0, status=0)
            last = stream_blocks(c, t[300:], x[300:], v[300:], f[300:], 30)
    ref = pipe.run(t, x, v, f)
    assert last._replace(sequence=0) == ref._replace(sequence=0)
    assert stats["rejected_categories"] == {"non_finite": 4, "time_order": 1}
    assert stats["lost"] == 0


def test_non_blocking_client_never_waits():
    t, x, v, f = kv_recording(n=500)
    with running(StreamPipeline("kv", env_position=0.01)) as (server, _):
        with EstimatorClient(*server.address, blocking=False) as c:
            worst = 0.0
            for i in range(0, 500, 5):
                t0 = time.perf_counter()
                c.send(t[i:i + 5], x[i:i + 5], v[i:i + 5], f[i:i + 5])
                worst = max(worst, time.perf_counter() - t0)
                time.sleep(2e-4)
            final = c.wait(99, 2.0)
            assert c.latest == final and final.sequence == 99
    assert worst < 0.05
    with EstimatorClient(HOST, server.address[1], blocking=False) as c:  # nobody listens
        t0 = time.perf_counter()
        assert c.send(0.0, 0.0, 0.0, 0.0) is None
        assert time.perf_counter() - t0 < 0.05


# ----------------------------------------------------------------------------- subprocess
def _start_serve(tmp_path, *extra):
    env = dict(os.environ)
    p = subprocess.Popen([sys.executable, "-m", "palpate", "serve", "--port", "0", *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 120
    line = ""
    while time.monotonic() < deadline:
        line = p.stderr.readline()
        if "listening on" in line or not line:
            break
    if "listening on" not in line:
        p.kill()
        raise AssertionError(f"server did not start: {line!r} {p.stderr.read()}")
    port = int(line.split("listening on ")[1].split()[0].rsplit(":", 1)[1])
    return p, port


def _rss_kb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def test_sigterm_stops_within_1s_with_complete_log(tmp_path):
    import pyarrow.parquet as pq
    log = tmp_path / "run.parquet"
    p, port = _start_serve(tmp_path, "--model", "kv", "--env-position", "0.01", "--log",
                           str(log), "--log-chunk-rows", "1000", "--json")
    try:
        t, x, v, f = kv_recording(n=5000)
        with EstimatorClient(HOST, port, timeout=5.0) as c:
            last = stream_blocks(c, t, x, v, f, 10)
            port_used = c._sock.getsockname()[1]
        t0 = time.monotonic()
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=10)
        elapsed = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    assert elapsed < 1.0
    stats = json.loads(out)
    for key in ("datagrams", "samples", "replies", "malformed", "rejected", "lost", "streams",
                "evicted", "processing_time_us"):
        assert key in stats
    assert stats["datagrams"] == stats["replies"] == 500 and stats["samples"] == 5000
    assert stats["malformed"] == stats["rejected"] == stats["lost"] == stats["evicted"] == 0
    assert stats["streams"] == 1
    assert stats["processing_time_us"]["count"] == 500 and stats["processing_time_us"]["p50"] > 0
    table = pq.read_table(log)
    assert table.num_rows == 5000 and stats["log"]["rows"] == 5000
    d = table.to_pydict()
    np.testing.assert_array_equal(d["time"], t)
    np.testing.assert_array_equal(d["force"], f)
    assert d["stiffness"][-1] == last.stiffness and d["status"][-1] == last.status
    assert set(d["port"]) == {port_used} and set(d["address"]) == {HOST}
    assert not [q for q in tmp_path.iterdir() if q.name.endswith(".tmp")]


def _bad_datagrams(rng, n):
    """n malformed datagrams with their expected category."""
    out = []
    for _ in range(n):
        kind = rng.integers(0, 6)
        if kind == 0:  # random length and bytes
            L = int(rng.integers(0, 2000))
            data = rng.bytes(L)
            if L < 16 or (L - 16) % 32:
                cat = "length"
            elif L == 16:
                cat = "count"
            else:
                assert struct.unpack_from("<d", data)[0] != 1.0
                cat = "version"
        elif kind == 1:  # wrong version
            m = int(rng.integers(1, 9))
            a = rng.standard_normal(2 + 4 * m)
            a[0] = rng.choice([0.0, 2.0, -1.0, np.nan, 1.0 + 2 ** -52])
            a[1] = 1.0
            data, cat = a.astype("<f8").tobytes(), "version"
        elif kind == 2:  # m = 0
            data, cat = np.array([1.0, 5.0]).astype("<f8").tobytes(), "count"
        elif kind == 3:  # m = 257
            a = np.zeros(2 + 4 * 257)
            a[0] = 1.0
            data, cat = a.astype("<f8").tobytes(), "count"
        elif kind == 4:  # truncated last sample
            m = int(rng.integers(1, 9))
            a = np.zeros(2 + 4 * m)
            a[0] = 1.0
            cut = int(rng.integers(1, 32))
            data, cat = a.astype("<f8").tobytes()[:-cut], "length"
        else:  # a sequence that is not a non-negative integer
            a = np.array([1.0, rng.choice([-1.0, 1.5, np.nan, np.inf]), 0.0, 0.0, 0.0, 0.0])
            data, cat = a.astype("<f8").tobytes(), "sequence"
        out.append((data, cat))
    return out


def test_malformed_flood_counted_no_crash_bounded_rss(tmp_path):
    """1e5 malformed datagrams mixed into a good stream (plus rejected requests from it):
    replies stay correct, each is counted in its category, RSS grows < 20 MB; SIGINT stops."""
    rng = np.random.default_rng(7)
    p, port = _start_serve(tmp_path, "--model", "kv", "--env-position", "0.01", "--json")
    n_bad, per = 100_000, 100
    expect = {"length": 0, "count": 0, "version": 0, "sequence": 0}
    rejected = {"non_finite": 0, "time_order": 0}
    t, x, v, f = kv_recording(n=n_bad // per * 2)
    try:
        with EstimatorClient(HOST, port, timeout=5.0) as good, \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as evil:
            evil.connect((HOST, port))
            rss0 = None
            j = 0
            for k in range(n_bad // per):
                for data, cat in _bad_datagrams(rng, per):
                    evil.send(data)
                    expect[cat] += 1
                if k % 10 == 5:  # a rejected request from the good stream itself
                    bt = (t[j - 1] - 1.0, 0.011, 0.0, 1.0) if k % 20 == 5 else \
                        (t[j], 0.011, 0.0, np.nan)
                    r = good.send(*bt)
                    assert r.status == 2
                    rejected["time_order" if k % 20 == 5 else "non_finite"] += 1
                r = good.send(t[j:j + 2], x[j:j + 2], v[j:j + 2], f[j:j + 2])
                j += 2
                if k == 20:
                    rss0 = _rss_kb(p.pid)
            rss1 = _rss_kb(p.pid)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    stats = json.loads(out)
    assert stats["malformed_categories"] == expect
    assert stats["rejected_categories"] == rejected
    assert stats["malformed"] == n_bad
    assert stats["samples"] == j and stats["lost"] == 0
    assert (rss1 - rss0) / 1024 < 20
    e = offline(x[:j], v[:j], f[:j], 0.01)
    for name, val in e.parameters.items():
        assert rel(getattr(r, name), val) <= 1e-12


# ----------------------------------------------------------------------------- CLI errors
def test_busy_port_one_line_exit_2(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((HOST, 0))
        port = s.getsockname()[1]
        rc = cli.main(["serve", "--port", str(port), "--model", "kv"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and str(port) in err and "in use" in err


@pytest.mark.parametrize("argv, word", [
    (["--max-streams", "0"], "--max-streams"),
    (["--set", "no_such_option=1"], "no_such_option"),
    (["--method", "nope"], "nope"),
    (["--model", "kv", "--method", "double-stage"], "double-stage"),
    (["--force-threshold", "-1"], "--force-threshold"),
    (["--idle-timeout", "0"], "--idle-timeout"),
    (["--log", "/nonexistent-dir/x.parquet"], "/nonexistent-dir"),
    (["--log", "x.csv"], "--log"),
])
def test_bad_option_one_line_exit_2(capsys, argv, word):
    rc = cli.main(["serve", "--port", "0", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and word in err


def test_conflicting_contact_options_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["serve", "--env-position", "0.01", "--contact", "threshold"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and "--contact" in err


# ----------------------------------------------------------------------------- replay
def test_replay_recording_into_server(tmp_path, capsys):
    """palpate replay reads a recording with identify's readers (units in the header), streams
    it in batches as fast as the server answers and writes the replies."""
    from palpate.recordings.io import read_signals
    t, x, v, f = kv_recording(n=1500)
    rec = tmp_path / "rec.csv"
    np.savetxt(rec, np.column_stack((t, x * 1e3, v, f)), delimiter=",", fmt="%.17g",
               header="time (s),position (mm),velocity (m/s),force (N)", comments="")
    out = tmp_path / "replies.csv"
    with running(StreamPipeline("kv", env_position=0.01)) as (server, stats):
        rc = cli.main(["replay", str(rec), "--time", "time (s)", "--position", "position (mm)",
                       "--force", "force (N)", "--velocity", "velocity (m/s)", "--to",
                       f"{HOST}:{server.address[1]}", "--rate", "0", "--batch", "64", "-o",
                       str(out), "--json"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    summary = json.loads(cap.out)
    assert summary["datagrams"] == summary["replies"] == 24 and summary["missing"] == 0
    sig, _ = read_signals(out)
    assert sig["sequence"].tolist() == list(range(24))
    e = offline(x, v, f, 0.01)
    for name, val in e.parameters.items():
        assert rel(sig[name][-1], val) <= 1e-12
        assert rel(summary["final"][name], val) <= 1e-12
    assert stats["samples"] == 1500


def test_replay_real_time_and_bad_address(tmp_path, capsys):
    t, x, v, f = kv_recording(n=300, rate=1000.0)
    rec = tmp_path / "rec.csv"
    np.savetxt(rec, np.column_stack((t, x, f)), delimiter=",", fmt="%.17g", header="t,x,f",
               comments="")
    with running(StreamPipeline("kv", env_position=0.01)) as (server, stats):
        t0 = time.monotonic()
        rc = cli.main(["replay", str(rec), "--time", "t", "--position", "x", "--force", "f",
                       "--to", f"{HOST}:{server.address[1]}", "--batch", "10", "--json"])
        elapsed = time.monotonic() - t0
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    summary = json.loads(cap.out)
    assert summary["velocity"] == "server" and summary["replies"] == 30
    assert elapsed >= t[-10] - t[0]  # real time: the last datagram leaves at t[290]
    rc = cli.main(["replay", str(rec), "--time", "t", "--position", "x", "--force", "f",
                   "--to", "localhost"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--to" in err
