"""Command line (docs/cli.md): parse, build objects, call the API; no numerics here.

Each sub-command lives in its own module of :mod:`palpate.cli.commands`. Bad input exits with
code 2 and one line on stderr naming the file, key, row or column.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys

from ..errors import PalpateInputError

PROG = "palpate"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


class _Version(argparse._VersionAction):
    """``--version``: palpate's version, then whether numba's fast paths are on (one line)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from ..core.numba_fastpaths import status_line

        sys.stdout.write(f"{self.version}\n{status_line()}\n")
        parser.exit()


def _build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every sub-command, or only of ``argv[0]`` when it names one: a run
    imports just its own command module (and what that needs), not all of them."""
    from .._version import __version__
    from .commands import COMMANDS
    args = sys.argv[1:] if argv is None else argv
    names = (args[0],) if args and args[0] in COMMANDS else COMMANDS
    parser = _Parser(prog=PROG, description="Online recognition of environment properties "
                     "through bilateral control.")
    parser.add_argument("--version", action=_Version, version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in names:
        importlib.import_module(f".commands.{name}", __package__).register(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that every atomic writer removes its temporary
    file on the way out."""


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv`` and return its exit code (docs/cli.md).

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``palpate``; default ``sys.argv[1:]``.
    """
    parser = _build_parser(argv)
    args = parser.parse_args(argv)
    from ..simulation.compilation import compile_notice
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (e.g. called from a worker): leave it alone
        pass
    try:
        with compile_notice():
            rc = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, inside the handlers below
        return rc
    except PalpateInputError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    except Terminated:
        sys.stderr.write(f"{PROG}: terminated\n")
        return 143
    except KeyboardInterrupt:
        sys.stderr.write(f"{PROG}: interrupted\n")
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. ``palpate scenarios | head``): stop quietly
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 141
    finally:
        if previous is not None:
            with contextlib.suppress(ValueError):
                signal.signal(signal.SIGTERM, previous)


def run() -> None:
    """The ``palpate`` executable: :func:`main`, then a prompt exit.

    Once the command has returned and stdout and stderr are flushed, nothing is left to do
    but the interpreter's teardown of every imported module (numba, scipy, pyarrow: about
    0.2 s, longer than many commands). When no other thread or child process is alive and no
    profiler or tracer is installed (``python -m cProfile``, coverage: they write at exit), the
    process ends there with ``os._exit``; ``PALPATE_FAST_EXIT=0`` keeps the normal teardown.
    """
    rc = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe: let the normal exit report nothing more
        sys.exit(rc)
    if os.environ.get("PALPATE_FAST_EXIT", "1") != "0" and _alone():
        os._exit(rc if isinstance(rc, int) else 1)
    sys.exit(rc)


def _alone() -> bool:
    """True when this is the only thread, no child process was left running and nothing
    profiles or traces this process."""
    import threading
    if sys.getprofile() is not None or sys.gettrace() is not None:
        return False
    if any(t is not threading.main_thread() and t.is_alive() and not t.daemon
           for t in threading.enumerate()):
        return False
    mp = sys.modules.get("multiprocessing")
    return mp is None or not mp.active_children()


if __name__ == "__main__":  # pragma: no cover
    run()
