"""docs/cli.md documents the whole command line: every sub-command that the parser knows has its
section, and every long option and positional argument of that sub-command is named there."""
import argparse
import re
from pathlib import Path

import pytest

from palpate.cli import entry

DOC = Path(__file__).resolve().parents[2] / "docs" / "cli.md"


def _subparsers(parser):
    return next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)


def _commands():
    """``(["simulate"], parser)``, ``(["db", "list"], parser)``, ... for every sub-command."""
    out = []

    def walk(path, parser):
        sub = _subparsers(parser)
        if path:
            out.append((path, parser))
        if sub is not None:
            for name, child in sub.choices.items():
                walk([*path, name], child)

    walk([], entry._build_parser([]))  # [] builds the parser of every command
    return out


def _sections():
    """``{"simulate": text, "db list": text, ...}``: the text under each ``palpate ...``
    heading of docs/cli.md, up to the next heading of the same or a higher level."""
    text = DOC.read_text(encoding="utf-8")
    heads = list(re.finditer(r"^(#{2,3}) `palpate ([a-z ]+)`\s*$", text, re.M))
    sections = {}
    for i, m in enumerate(heads):
        level = len(m.group(1))
        end = next((h.start() for h in heads[i + 1:] if len(h.group(1)) <= level), len(text))
        sections[m.group(2)] = text[m.end():end]
    return sections


COMMANDS = _commands()
SECTIONS = _sections()


def test_the_walk_finds_the_commands():
    names = {" ".join(path) for path, _ in COMMANDS}
    assert {"simulate", "identify", "serve", "db", "db list", "compile"} <= names
    assert len(names) >= 17


@pytest.mark.parametrize("path, parser", COMMANDS, ids=[" ".join(p) for p, _ in COMMANDS])
def test_every_command_and_option_is_documented(path, parser):
    name = " ".join(path)
    assert name in SECTIONS, f"docs/cli.md has no section '`palpate {name}`'"
    section = SECTIONS[name]
    missing = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.option_strings:
            names = [s for s in action.option_strings if s.startswith("--")]
        else:
            names = [action.metavar or action.dest]
        missing += [n for n in names if f"`{n}`" not in section]
    assert not missing, f"docs/cli.md, section palpate {name}, does not name {missing}"
    if _subparsers(parser) is not None:
        for child in _subparsers(parser).choices:
            assert f"`{child}`" in section, f"palpate {name}: action {child} not listed"


def test_global_options_and_exit_codes_are_documented():
    text = DOC.read_text(encoding="utf-8")
    top = entry._build_parser([])
    for action in top._actions:
        for opt in action.option_strings:
            if opt.startswith("--"):
                assert f"`{opt}`" in text or f"`palpate {opt}`" in text, opt
    table = text.split("## Exit codes", 1)[1].split("\n## ", 1)[0]
    for code in (0, 1, 2, 3, 130):
        assert re.search(rf"^\| {code} \|", table, re.M), f"exit code {code} not in docs/cli.md"


def test_no_section_documents_a_command_that_does_not_exist():
    names = {" ".join(path) for path, _ in COMMANDS}
    assert set(SECTIONS) <= names, sorted(set(SECTIONS) - names)
