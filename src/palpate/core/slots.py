"""Generated slot layouts: integer constants written out from a tuple of names.

Kernels take packed ``float64`` arrays whose slots are named by module-level integer constants
(numba folds them into the compiled code).  Each layout is declared once, as a tuple of names
(``"name"`` for one slot, ``"name:3"`` for three consecutive slots, ``"name=CONST"`` where
``NAME.upper()`` would collide), and the constants are
*written into the source* between marker comments, so that linters, IDEs and readers see plain
assignments.  Regenerate after editing a tuple::

    python -m palpate.core.slots          # rewrites every generated block in palpate.core
    python -m palpate.core.slots --check  # exit 1 if a block is stale (run by the tests)

Block kinds (the marker line names the tuple, resolved in the module's namespace):

``# --- generated: slots NAMES PREFIX SIZE ---``
    ``PREFIX + NAME.upper() = offset`` for every name, then ``SIZE = total``; two names
    making the same constant are an error.
``# --- generated: load NAMES ARRAY PREFIX [KINDS] ---`` / ``store``
    Local variables named like the slots, loaded from / stored into ``ARRAY[PREFIX + NAME]``
    (e.g. PREFIX ``L.S_``); ``KINDS`` maps names to "bool" or "int" (default float).
"""
from __future__ import annotations

import importlib
import re
import sys
from pathlib import Path

_MARK = re.compile(r"^(?P<indent>[ \t]*)# --- generated: (?P<kind>slots|load|store) "
                   r"(?P<args>[^-]+?) ---$")
_END = "# --- end generated ---"


def offsets(names) -> list[tuple[str, int, int]]:
    """``(name, offset, width)`` of each entry of a names tuple.

    An entry is ``"name"`` (one slot), ``"name:width"`` (consecutive slots) or
    ``"name=CONST"`` / ``"name=CONST:width"`` where the constant cannot be ``NAME.upper()``.
    """
    out, pos = [], 0
    for entry in names:
        name, _, width = entry.partition(":")
        name = name.partition("=")[0]
        w = int(width) if width else 1
        out.append((name, pos, w))
        pos += w
    return out


def constant(entry: str) -> str:
    """Constant name (without prefix) of a names-tuple entry."""
    name, _, const = entry.partition(":")[0].partition("=")
    return const or name.upper()


def constants(names, prefix) -> dict[str, int]:
    """``{PREFIX + CONST: offset}`` of a names tuple; ValueError when two names collide."""
    out = {}
    for entry, (name, offset, _) in zip(names, offsets(names)):
        c = prefix + constant(entry)
        if c in out:
            raise ValueError(f"{name!r} and another name both make the constant {c}")
        out[c] = offset
    return out


def size(names) -> int:
    """Number of slots of a names tuple."""
    return sum(w for _, _, w in offsets(names))


def _resolve(ns, dotted):
    obj = ns
    for part in dotted.split("."):
        obj = obj[part] if isinstance(obj, dict) else getattr(obj, part)
    return obj


def render(kind: str, args: list[str], ns: dict, indent: str) -> list[str]:
    """Lines of one generated block (without the markers)."""
    names = _resolve(ns, args[0])
    if kind == "slots":
        prefix, total = args[1], args[2]
        lines = [f"{c} = {o}" for c, o in constants(names, prefix).items()]
        lines.append(f"{total} = {size(names)}")
    else:
        array, prefix = args[1], args[2]
        kinds = _resolve(ns, args[3]) if len(args) > 3 else {}
        lines = []
        for entry, (n, _, w) in zip(names, offsets(names)):
            if w != 1:
                raise ValueError(f"{args[0]}: {kind} needs single slots, {n!r} has {w}")
            slot = f"{array}[{prefix}{constant(entry)}]"
            k = kinds.get(n, "float")
            if kind == "load":
                value = {"bool": f"{slot} != 0.0", "int": f"int({slot})"}.get(k, slot)
                lines.append(f"{n} = {value}")
            else:
                value = f"1.0 if {n} else 0.0" if k == "bool" else n
                lines.append(f"{slot} = {value}")
    return [indent + line for line in lines]


def regenerate(path: Path, module: str) -> tuple[str, str]:
    """(old text, new text) of a module with every generated block rewritten."""
    old = path.read_text()
    ns = vars(importlib.import_module(module))
    out, lines, i = [], old.splitlines(), 0
    while i < len(lines):
        line = lines[i]
        out.append(line)
        m = _MARK.match(line)
        i += 1
        if not m:
            continue
        j = i
        while j < len(lines) and lines[j].strip() != _END:
            j += 1
        if j == len(lines):
            raise ValueError(f"{path}:{i}: generated block without '{_END}'")
        out += render(m["kind"], m["args"].split(), ns, m["indent"])
        out.append(lines[j])
        i = j + 1
    return old, "\n".join(out) + "\n"


def generated_modules() -> list[tuple[Path, str]]:
    """``(path, module name)`` of every module of palpate.core holding a generated block."""
    root = Path(__file__).resolve().parent
    found = []
    for p in sorted(root.rglob("*.py")):
        if "# --- generated: " in p.read_text() and p.name != "slots.py":
            rel = p.relative_to(root.parent).with_suffix("")
            parts = ["palpate", *rel.parts]
            if parts[-1] == "__init__":
                parts.pop()
            found.append((p, ".".join(parts)))
    return found


def stale_modules() -> list[str]:
    """Modules whose generated blocks differ from their names tuples."""
    return [mod for path, mod in generated_modules() if len(set(regenerate(path, mod))) > 1]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--check" in argv:
        stale = stale_modules()
        for mod in stale:
            print(f"stale generated block in {mod}: run python -m palpate.core.slots",
                  file=sys.stderr)
        return 1 if stale else 0
    for path, mod in generated_modules():
        old, new = regenerate(path, mod)
        if new != old:
            path.write_text(new)
            print(f"rewrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
