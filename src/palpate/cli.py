"""Command line (docs/cli.md): parse, build objects, call the API; no numerics here.

Each sub-command lives in its own module of :mod:`palpate.commands`. Bad input exits with
code 2 and one line on stderr naming the file, key, row or column.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from .errors import PalpateInputError

PROG = "palpate"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .commands import COMMANDS
    parser = _Parser(prog=PROG, description="Online recognition of environment properties "
                     "through bilateral control.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f".commands.{name}", __package__).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    from .compilation import compile_notice
    try:
        with compile_notice():
            return args.func(args)
    except PalpateInputError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"{PROG}: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
