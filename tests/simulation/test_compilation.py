"""Compiling ahead: the closed-loop kernel compiled in a child process on a first run."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from numba import njit, typeof

from palpate import simulate
from palpate.simulation.compilation import compile_ahead, is_cached

# a first run in a fresh numba cache: which kernels this process compiled, and the signals
FIRST_RUN = textwrap.dedent("""
    import json, sys
    import numpy as np
    from numba.core import event
    compiled = []
    class Rec(event.Listener):
        def on_start(self, ev):
            pass
        def on_end(self, ev):
            compiled.append(ev.data["dispatcher"].py_func.__name__)
    event.register("numba:compile", Rec())
    from palpate import simulate
    run = simulate(sys.argv[2], progress=False, simulation__steps=3000)
    np.save(sys.argv[1], np.column_stack([run.signals[k] for k in ("x_master", "f_slave_rfob",
                                                                   "k_hat", "lambda_hat")]))
    print(json.dumps(compiled))
""")


TWO_CPUS = pytest.mark.skipif((len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                               else os.cpu_count() or 1) < 2,
                              reason="compiling ahead needs two CPUs")
SIGNALS = ("x_master", "f_slave_rfob", "k_hat", "lambda_hat")


def _first_run(tmp_path, preset, mode="1"):
    """A first run of ``preset`` in a fresh cache, in a new process: the names of the
    kernels that process compiled, the cache, and its signals."""
    cache = tmp_path / "numba-cache"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PALPATE_COMPILE_AHEAD=mode)
    out = tmp_path / "first.npy"
    res = subprocess.run([sys.executable, "-c", FIRST_RUN, str(out), preset], env=env,
                         capture_output=True, text=True, timeout=900, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1]), cache, np.load(out)


def _signals_here(preset):
    """The same run in this process (its own cache, compiled here)."""
    run = simulate(preset, progress=False, simulation__steps=3000)
    return np.column_stack([run.signals[k] for k in SIGNALS])


@TWO_CPUS
@pytest.mark.parametrize("mode", ["1", "spawn"])  # a forked copy, or a new interpreter
def test_first_run_compiles_the_loop_in_a_child_and_gives_the_same_run(tmp_path, mode):
    compiled, cache, first = _first_run(tmp_path, "kv-7.4.1", mode)
    # the estimator beside the loop was compiled here, the loop's kernel by the child
    assert any(name.startswith("_update_block") for name in compiled), compiled
    assert not any(name.startswith("run_block") for name in compiled), compiled
    assert any(cache.rglob("*run_block_listing*.nbi")), "the child left no cache entry"
    np.testing.assert_array_equal(first, _signals_here("kv-7.4.1"))  # bit for bit


@TWO_CPUS
def test_first_dither_run_shares_the_detector_with_the_child(tmp_path):
    # the child compiles the dither detector before the loop's kernel; this process compiles
    # the estimator and the shape fit meanwhile, then loads the detector from the cache
    # instead of compiling it.  The detector's change point is not compiled at all: the
    # pipeline refines the onset with force_onset, which finds it in this clean run
    compiled, cache, first = _first_run(tmp_path, "dither-5.2.2")
    assert "rise_shape_residuals" in compiled, compiled
    assert any(name.startswith("_update_block") for name in compiled), compiled
    for name in ("dither_detector_process", "_dither_window", "hinge_change_point"):
        assert name not in compiled, compiled
    assert not any(name.startswith("run_block") for name in compiled), compiled
    assert any(cache.rglob("*dither_detector_process*.nbi")), "the child left no cache entry"
    assert not any(cache.rglob("*hinge_change_point*.nbi"))
    np.testing.assert_array_equal(first, _signals_here("dither-5.2.2"))


def test_is_cached_and_compile_ahead_skip_what_is_compiled(tmp_path, monkeypatch):
    monkeypatch.setenv("PALPATE_COMPILE_AHEAD", "1")

    @njit(cache=False)
    def no_cache(x):
        return x + 1.0

    sig = (typeof(1.0),)
    assert not is_cached(no_cache, sig)  # no disk cache at all: "not cached", no error
    no_cache(1.0)
    # compiled in this process already: nothing to do ahead
    assert compile_ahead(("simulator", (0,), "exact"), no_cache, sig) is None
    monkeypatch.setenv("PALPATE_COMPILE_AHEAD", "0")

    @njit(cache=False)
    def other(x):
        return x - 1.0

    assert compile_ahead(("simulator", (0,), "exact"), other, sig) is None  # turned off


@pytest.mark.skipif(not hasattr(os, "fork"), reason="a forked child")
@pytest.mark.parametrize("code", [0, 3])
def test_compile_ahead_child_status_survives_a_poll(code):
    # running() reaps a finished child without losing its exit code for wait()
    import time
    from palpate.simulation.compilation import CompileAhead
    pid = os.fork()
    if pid == 0:
        time.sleep(0.3)
        os._exit(code)
    child = CompileAhead(pid=pid)
    assert child.running()
    time.sleep(0.6)
    assert not child.running() and not child.running()
    assert child.wait() is (code == 0)
    assert child.wait() is (code == 0)  # again: nothing left to reap, the same answer
