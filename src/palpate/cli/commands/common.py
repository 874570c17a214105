"""Helpers shared by the sub-commands: ``--set`` parsing, JSON output, and the library's
errors about a Python parameter written with the command line's flags."""
from __future__ import annotations

import contextlib
import json
import re
import sys

from ...errors import PalpateInputError


def parse_overrides(items: list[str], option: str = "--set",
                    example: str = "environment.stiffness=2e3") -> dict:
    """Turn repeated ``OPTION KEY=VALUE`` arguments into a ``{key: value}`` dict (values parsed
    like scenario values)."""
    from ...scenario.schema import parse_value
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise PalpateInputError(f"{option} {item!r}: expected KEY=VALUE, e.g. {example}")
        out[key.strip()] = parse_value(value.strip())
    return out


def add_set_option(parser) -> None:
    """Add the repeatable ``--set KEY=VALUE`` option."""
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="override a scenario key, e.g. "
                        "--set environment.stiffness=2e3 (repeatable)")


def print_json(obj) -> None:
    """Print one JSON object on stdout (numpy scalars and non-finite floats handled)."""
    from ...recordings.io import json_default
    json.dump(obj, sys.stdout, default=json_default)
    sys.stdout.write("\n")


def to_flags(message: str, parameters, flags: dict[str, str]) -> str:
    """``message`` with each Python parameter of ``parameters`` written as its flag.

    The library names a parameter ``name=`` (:class:`~palpate.errors.PalpateInputError`):
    ``name=`` before a value becomes ``--flag VALUE`` (``"unknown model='maxwell'"`` ->
    ``"unknown --model 'maxwell'"``), a bare ``name=`` (before a blank, ``,``, ``;``, ``:``,
    ``)`` or the end) becomes ``--flag`` (``"env_position= and contact= exclude each other"``
    -> ``"--env-position and --contact exclude each other"``).

    Parameters
    ----------
    message : str
        The library's message.
    parameters : sequence of str
        The parameters it names (``err.parameters``); only these are rewritten, and only
        where ``name=`` is not part of a longer name or a path.
    flags : dict
        Python parameter -> flag; a parameter missing from it is written ``--name`` with
        ``-`` for ``_``.
    """
    for name in parameters:
        flag = flags.get(name, "--" + name.replace("_", "-"))
        pattern = rf"(?<![\w./-]){re.escape(name)}=(?P<bare>(?=[\s,;:)]|$))?"
        message = re.sub(pattern, lambda m: flag if m.group("bare") is not None
                         else flag + " ", message)
    return message


@contextlib.contextmanager
def flag_wording(flags: dict[str, str]):
    """Inside this block, a :class:`~palpate.errors.PalpateInputError` that names Python
    parameters (``err.parameters``) is re-raised with its message in the command line's words
    (:func:`to_flags`), so that ``palpate identify --model maxwell`` says ``--model`` where
    ``palpate.identify(model="maxwell")`` says ``model=``.  The exception keeps its type, its
    ``parameters`` and its traceback; other exceptions pass unchanged."""
    try:
        yield
    except PalpateInputError as exc:
        if exc.parameters and len(exc.args) == 1 and isinstance(exc.args[0], str):
            exc.args = (to_flags(exc.args[0], exc.parameters, flags),)
        raise
