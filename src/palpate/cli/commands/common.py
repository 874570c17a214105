"""Helpers shared by the sub-commands: ``--set`` parsing and JSON output."""
from __future__ import annotations

import json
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
