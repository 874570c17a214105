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
from palpate.compilation import compile_ahead, is_cached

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
    run = simulate(sys.argv[2] if len(sys.argv) > 2 else "kv-7.4.1", progress=False,
                   simulation__steps=3000)
    np.save(sys.argv[1], np.column_stack([run.signals[k] for k in ("x_master", "f_slave_rfob",
                                                                   "k_hat", "lambda_hat")]))
    print(json.dumps(compiled))
""")


@pytest.mark.skipif((len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                     else os.cpu_count() or 1) < 2, reason="compiling ahead needs two CPUs")
@pytest.mark.parametrize("mode", ["1", "spawn"])  # a forked copy, or a new interpreter
def test_first_run_compiles_the_loop_in_a_child_and_gives_the_same_run(tmp_path, mode):
    cache = tmp_path / "numba-cache"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PALPATE_COMPILE_AHEAD=mode)
    out = tmp_path / "first.npy"
    res = subprocess.run([sys.executable, "-c", FIRST_RUN, str(out)], env=env,
                         capture_output=True, text=True, timeout=600, check=True)
    compiled = json.loads(res.stdout.strip().splitlines()[-1])
    # the estimator beside the loop was compiled here, the loop's kernel by the child
    assert any(name.startswith("_update_block") for name in compiled), compiled
    assert not any(name.startswith("run_block") for name in compiled), compiled
    assert any(cache.rglob("*run_block_listing*.nbi")), "the child left no cache entry"
    # the same run as this process's (its own cache, compiled here): bit for bit
    run = simulate("kv-7.4.1", progress=False, simulation__steps=3000)
    mine = np.column_stack([run.signals[k] for k in ("x_master", "f_slave_rfob", "k_hat",
                                                      "lambda_hat")])
    np.testing.assert_array_equal(np.load(out), mine)


@pytest.mark.skipif((len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                     else os.cpu_count() or 1) < 2, reason="compiling ahead needs two CPUs")
def test_first_dither_run_shares_the_detector_with_the_child(tmp_path):
    # the child compiles the dither detector's window analysis before the loop's kernel; this
    # process compiles the estimator and the shape fit meanwhile, then loads the window
    # analysis from the cache instead of compiling it
    cache = tmp_path / "numba-cache"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PALPATE_COMPILE_AHEAD="1")
    out = tmp_path / "first.npy"
    res = subprocess.run([sys.executable, "-c", FIRST_RUN, str(out), "dither-5.2.2"], env=env,
                         capture_output=True, text=True, timeout=900, check=True)
    compiled = json.loads(res.stdout.strip().splitlines()[-1])
    assert "dither_detector_process" in compiled and "rise_shape_residuals" in compiled
    assert any(name.startswith("_update_block") for name in compiled), compiled
    assert "_dither_window" not in compiled and "hinge_change_point" not in compiled, compiled
    assert not any(name.startswith("run_block") for name in compiled), compiled
    assert any(cache.rglob("*_dither_window*.nbi")), "the child left no cache entry"
    run = simulate("dither-5.2.2", progress=False, simulation__steps=3000)
    mine = np.column_stack([run.signals[k] for k in ("x_master", "f_slave_rfob", "k_hat",
                                                      "lambda_hat")])
    np.testing.assert_array_equal(np.load(out), mine)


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
