"""One module per ``palpate`` sub-command.

Each module in :data:`COMMANDS` defines ``register(subparsers)``, which adds its parser and
sets ``func`` (``args -> exit code``) as the parser's default. Adding a command means adding a
module here and its name to :data:`COMMANDS`; :mod:`palpate.cli` needs no change.
"""
from __future__ import annotations

COMMANDS = (
    "simulate",
    "scenarios",
    "identify",
    "inspect",
    "serve",
    "replay",
    "db",
    "reproduce",
    "sweep",
    "report",
    "thesis",
    "compile",
)
