"""The command line, ``palpate`` (docs/cli.md).

* :mod:`.entry` -- parse, dispatch to a command, exit codes (:func:`run` is the console
  script);
* :mod:`.commands` -- one module per sub-command.
"""
from __future__ import annotations

from .._lazy import lazy_exports

__all__ = ["main", "run"]

__getattr__, __dir__ = lazy_exports(__name__, dict.fromkeys(__all__, "entry"), rest="entry")
