"""The package's shape, read from its sources: no import circle (imports inside functions
included), no private name imported from another module, no module over 600 lines but the
generated tables, and one alias per imported module."""
import ast
import collections
from pathlib import Path

import pytest

import palpate

ROOT = Path(palpate.__file__).parent
#: Modules allowed over the size limit: generated tables, which say so in their first lines.
MAX_LINES = 600


def _modules():
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        package = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if package else parts)
        out[name] = (path, package, ast.parse(path.read_text(encoding="utf-8")))
    return out


MODULES = _modules()


def _imports(name, package, tree):
    """(statement, target module, imported names) of every import of ``tree``, the relative
    ones resolved."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node, a.name, []
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if package else name.split(".")[:-1]
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield node, target, node.names


def _graph():
    graph = {}
    for name, (_, package, tree) in MODULES.items():
        deps = set()
        for _, target, names in _imports(name, package, tree):
            for dep in [f"{target}.{a.name}" for a in names] or [target]:
                while dep and dep not in MODULES:
                    dep = dep.rpartition(".")[0]
                # a submodule reached through its package does not depend on its ancestors
                if dep and dep != name and not name.startswith(dep + "."):
                    deps.add(dep)
        graph[name] = deps
    return graph


def _strongly_connected(graph):
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_checker_sees_a_circle():
    assert _strongly_connected({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [
        ["a", "b", "c"]]
    assert len(MODULES) > 90 and sum(len(d) for d in _graph().values()) > 300


def test_no_import_circles():
    assert _strongly_connected(_graph()) == []


def test_no_private_name_imported_from_another_module():
    bad = []
    for name, (_, package, tree) in MODULES.items():
        for node, target, names in _imports(name, package, tree):
            if target and target.startswith("palpate"):
                bad += [f"{name}:{node.lineno} imports {a.name} from {target}" for a in names
                        if a.name.startswith("_") and not a.name.startswith("__")
                        and f"{target}.{a.name}" not in MODULES]  # a private submodule
    assert bad == []


def test_no_module_over_600_lines_but_generated_tables():
    big = []
    for name, (path, _, tree) in MODULES.items():
        lines = path.read_text(encoding="utf-8").count("\n")
        head = " ".join((ast.get_docstring(tree) or "").lower().splitlines()[:3])
        if lines > MAX_LINES and "generated" not in head:
            big.append(f"{name}: {lines} lines")
    assert big == []


def test_one_alias_per_module():
    aliases = collections.defaultdict(set)
    for name, (_, package, tree) in MODULES.items():
        for node, target, names in _imports(name, package, tree):
            if isinstance(node, ast.ImportFrom):
                for a in names:
                    full = f"{target}.{a.name}"
                    if full in MODULES:  # a module imported by name
                        aliases[full].add(a.asname or a.name)
            else:
                for a in node.names:
                    if a.name in MODULES and a.asname:
                        aliases[a.name].add(a.asname)
    several = {m: sorted(a) for m, a in aliases.items() if len(a) > 1}
    assert several == {}


@pytest.mark.parametrize("tree", ["a = 1\n", "from .x import _y\n"])
def test_the_private_import_check_reads_relative_imports(tree):
    found = [a.name for _, _, names in _imports("palpate.p.m", False, ast.parse(tree))
             for a in names if a.name.startswith("_")]
    assert found == ([] if tree.startswith("a") else ["_y"])
