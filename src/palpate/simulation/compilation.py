"""Compiling the numba kernels: the notice shown while it happens, and compile-ahead.

numba compiles a kernel the first time it is called with a new configuration and keeps the
machine code in its cache (``NUMBA_CACHE_DIR``, by default ``__pycache__`` next to the
sources); later runs load it.  :func:`compile_notice` prints one line on stderr while a first
run compiles (only when stderr is a terminal); :func:`palpate.simulation.deployment.precompile`
fills the cache ahead of time (``palpate compile``), e.g. for a lab machine or a container
image.

A first run has several independent kernels to compile (the closed loop, the estimator and
the detectors beside it), and numba compiles one at a time under a global lock.
:func:`compile_ahead` compiles one of them in a child process, into the same cache, while this
process compiles the others; the caller then :meth:`CompileAhead.wait` s and loads the child's
result from the cache.  On Linux, with no other thread running, the child is a forked copy of
this process (numba and the kernels' modules loaded already: about 0.9 s earlier at work than
a new interpreter, which is the fallback and ``PALPATE_COMPILE_AHEAD=spawn``).  It is used
only where it pays (several CPUs, a cache miss) and is best-effort: if the child fails, the
kernel is compiled here as usual.  Set ``PALPATE_COMPILE_AHEAD=0`` to turn it off.
"""
from __future__ import annotations

import contextlib
import os
import pickle
import subprocess
import sys
import tempfile
import time

__all__ = ["compile_notice", "NOTICE", "is_cached", "compile_ahead", "CompileAhead",
           "signature_of"]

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

    Parameters
    ----------
    stream : file, optional
        Where to print; default stderr.
    enabled : bool, optional
        Print at all; default: ``stream`` is a terminal.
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


def signature_of(args):
    """The numba argument types of ``args`` (a tuple of values), for ``dispatcher.compile``."""
    from numba import typeof
    return tuple(typeof(a) for a in args)


# -- compiling ahead in a child process ---------------------------------------------------------

def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def is_cached(dispatcher, sig) -> bool:
    """Whether numba's disk cache holds machine code of ``dispatcher`` for the argument types
    ``sig`` (a tuple of numba types), without loading it.  False when in doubt."""
    try:
        cache = dispatcher._cache
        index = cache._cache_file._load_index()
    except Exception:  # no cache (cache=False), unreadable index, another numba layout
        return False
    return any(key[0] == tuple(sig) for key in index)


class CompileAhead:
    """A child process compiling one kernel into numba's cache (see :func:`compile_ahead`):
    a forked copy of this process (``pid``) or a new interpreter (``proc``)."""

    def __init__(self, proc: subprocess.Popen | None = None, job_path: str | None = None,
                 pid: int | None = None):
        self._proc = proc
        self._job_path = job_path
        self._pid = pid
        self._status = None  # the forked child's exit code, once reaped

    def running(self) -> bool:
        """Whether the child is still compiling (does not wait)."""
        if self._pid is None:
            return self._proc.poll() is None
        if self._status is None:
            try:
                pid, status = os.waitpid(self._pid, os.WNOHANG)
            except ChildProcessError:  # reaped elsewhere: the parent compiles what is missing
                self._status = 1
                return False
            if pid:
                self._status = os.waitstatus_to_exitcode(status)
        return self._status is None

    def wait(self, timeout: float | None = 900.0) -> bool:
        """Wait for the child; True when it compiled the kernel (the cache now holds it)."""
        if self._pid is not None:
            return self._wait_forked(timeout)
        try:
            rc = self._proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            rc = self._proc.wait()
        finally:
            with contextlib.suppress(OSError):
                os.unlink(self._job_path)
        return rc == 0

    def _wait_forked(self, timeout):
        import signal
        end = None if timeout is None else time.monotonic() + timeout
        pause = 0.001
        try:
            while True:
                if not self.running():
                    return self._status == 0
                if end is not None and time.monotonic() > end:
                    os.kill(self._pid, signal.SIGKILL)
                    os.waitpid(self._pid, 0)
                    self._status = -signal.SIGKILL
                    return False
                time.sleep(pause)
                pause = min(2 * pause, 0.01)
        except ChildProcessError:
            return False
        except BaseException:  # interrupted: the child must not outlive this process
            if self._status is None:
                with contextlib.suppress(OSError):
                    os.kill(self._pid, signal.SIGKILL)
                    os.waitpid(self._pid, 0)
            raise


def _can_fork() -> bool:
    """Whether :func:`compile_ahead` may fork this process: Linux, and no other thread (a
    thread holding a lock at the fork would leave it held in the child)."""
    import threading
    return sys.platform.startswith("linux") and hasattr(os, "fork") \
        and threading.active_count() == 1 \
        and os.environ.get("PALPATE_COMPILE_AHEAD", "1") != "spawn"


def _compile_jobs(job, sig, first) -> int:
    """Compile the ``first`` module-level functions, then the job's kernel; 0 when done."""
    import importlib

    from ..core.numba_fastpaths import compiling
    with compiling():  # palpate's compile scope (numba's fast paths)
        for module, name, fsig in first:
            getattr(importlib.import_module(module), name).compile(fsig)
        if job[0] == "simulator":
            from ..core.simulation.closed_loop import kernel_for
            _, switches, kernel = job
            kernel_for(tuple(switches), kernel=kernel).compile(sig)
            return 0
    return 2


def compile_ahead(job: tuple, dispatcher, sig, before=()) -> CompileAhead | None:
    """Start a child process that compiles ``dispatcher`` for ``sig`` into numba's cache.

    Parameters
    ----------
    job : tuple
        How the child rebuilds the dispatcher: ``("simulator", switches, kernel)`` (the
        closed-loop kernel of :func:`palpate.core.simulation.closed_loop.kernel_for`).
    dispatcher : numba dispatcher
        The same kernel in this process (to check the cache).
    sig : tuple of numba types
        The argument types of the call to come.
    before : sequence of (dispatcher, sig)
        njit functions held by a module attribute that the child compiles first (those not
        cached yet): callees of what this process is about to compile, which its compiler
        then loads from the cache instead of compiling them too (e.g. the dither detector
        while this process compiles the estimator).  Their work moves to the child, which
        balances the two when the loop's kernel is the smaller part.

    Returns
    -------
    CompileAhead or None
        None when it would not pay: one CPU, ``PALPATE_COMPILE_AHEAD=0``, the kernel already
        cached (or already compiled in this process), or the child could not be started.
    """
    if os.environ.get("PALPATE_COMPILE_AHEAD", "1") == "0" or _cpus() < 2 \
            or not hasattr(dispatcher, "overloads"):  # (NUMBA_DISABLE_JIT: plain functions)
        return None
    if tuple(sig) in dispatcher.overloads or is_cached(dispatcher, sig):
        return None
    first = []
    for disp, fsig in before:
        fn = getattr(disp, "py_func", None)
        if fn is None or tuple(fsig) in disp.overloads or is_cached(disp, fsig):
            continue
        # the child finds it by its module attribute (a specialised copy is named otherwise)
        name = next((k for k, v in vars(sys.modules[fn.__module__]).items() if v is disp),
                    None)
        if name is not None:
            first.append((fn.__module__, name, tuple(fsig)))
    if _can_fork():
        # a copy of this process: numba, the kernels' modules and the registries are loaded
        # already (a new interpreter spends about 0.9 s getting there)
        try:
            pid = os.fork()
        except OSError:
            pid = -1
        if pid == 0:
            code = 1
            try:
                devnull = os.open(os.devnull, os.O_RDWR)
                for fd in (0, 1, 2):
                    os.dup2(devnull, fd)
                code = _compile_jobs(job, tuple(sig), first)
            except BaseException:  # noqa: BLE001  (the parent compiles what is missing)
                code = 1
            finally:
                os._exit(code)
        if pid > 0:
            return CompileAhead(pid=pid)
    fd, path = tempfile.mkstemp(prefix="palpate-compile-", suffix=".pickle")
    try:
        with os.fdopen(fd, "wb") as fh:
            pickle.dump((job, tuple(sig), first), fh)
        proc = subprocess.Popen([sys.executable, "-m", "palpate.simulation.compilation", path],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, close_fds=True)
    except (OSError, pickle.PicklingError, TypeError):
        with contextlib.suppress(OSError):
            os.unlink(path)
        return None
    return CompileAhead(proc, path)


def _child(path: str) -> int:
    """The child of :func:`compile_ahead`: rebuild the dispatcher and compile it."""
    with open(path, "rb") as fh:
        job, sig, first = pickle.load(fh)
    return _compile_jobs(job, sig, first)


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1]))
