"""Compiling the numba kernels: the notice shown while it happens, and precompilation.

numba compiles a kernel the first time it is called with a new configuration and keeps the
machine code in its cache (``NUMBA_CACHE_DIR``, by default ``__pycache__`` next to the
sources); later runs load it.  :func:`compile_notice` prints one line on stderr while a first
run compiles (only when stderr is a terminal); :func:`precompile` fills the cache ahead of
time (``palpate compile``), e.g. for a lab machine or a container image.
"""
from __future__ import annotations

import contextlib
import sys
import time

__all__ = ["compile_notice", "precompile", "NOTICE"]

#: The line printed (once per process) when kernels are being compiled.
NOTICE = "compiling kernels (first run only)\u2026"

_shown = False


def _listener_class():
    from numba.core import event

    class _Notice(event.Listener):
        def __init__(self, stream):
            self.stream = stream

        def on_start(self, event):
            global _shown
            if not _shown:
                _shown = True
                self.stream.write(NOTICE + "\n")
                self.stream.flush()

        def on_end(self, event):
            pass

    return _Notice


@contextlib.contextmanager
def compile_notice(stream=None, enabled: bool | None = None):
    """Within this context, print :data:`NOTICE` on ``stream`` (default stderr) the first time
    numba compiles a kernel (a cache miss), once per process.

    ``enabled`` defaults to "``stream`` is a terminal".
    """
    stream = sys.stderr if stream is None else stream
    if enabled is None:
        enabled = getattr(stream, "isatty", lambda: False)()
    if not enabled or _shown:
        yield
        return
    from numba.core import event
    with event.install_listener("numba:compile", _listener_class()(stream)):
        yield


def precompile(everything: bool = False, log=None) -> list[tuple[str, float]]:
    """Compile into numba's cache what the presets' runs use.

    Runs every preset once (so exactly the kernels its run calls get compiled, or loaded when
    already cached) with the exact kernel; with ``everything``, also with the fast kernel, and
    every estimator family's kernels.

    Parameters
    ----------
    everything : bool
        Also the fast kernel of every preset and every estimator family.
    log : callable, optional
        Called with a line of text per item done (e.g. ``print``).

    Returns
    -------
    list of (item, seconds)
    """
    import numpy as np

    from .core import codes
    from .core import rls
    from .scenario import presets
    from .simulation import simulate

    done = []

    def note(item, t0):
        dt = time.perf_counter() - t0
        done.append((item, dt))
        if log is not None:
            log(f"{item}: {dt:.1f} s")

    kernels = ("exact", "fast") if everything else ("exact",)
    for name in presets():
        for kernel in kernels:
            t0 = time.perf_counter()
            simulate(name, progress=False, simulation__kernel=kernel)
            note(f"{name} ({kernel} kernel)", t0)
    if everything:
        for code, family in enumerate(codes.ESTIMATOR_KERNELS):
            t0 = time.perf_counter()
            k = rls.kernels(code)
            state = np.zeros(rls.STATE_SIZE)
            prm = np.zeros(rls.PARAM_SIZE)
            buf = np.zeros((1, 4))
            row = np.zeros(rls.TRACE_COLS)
            x = np.zeros(1)
            # the signatures the estimators call them with (compiled, not run)
            k.update_one.compile(_signature_of((state, prm, buf, 0.0, 0.0, 0.0, row)))
            k.update_block.compile(_signature_of(
                (state, prm, buf, x, x, x, np.empty((1, 3)), np.empty((1, rls.TRACE_COLS)),
                 False, row)))
            note(f"estimator family {family}", t0)
    return done


def _signature_of(args):
    """The numba argument types of ``args``."""
    from numba import typeof
    return tuple(typeof(a) for a in args)
