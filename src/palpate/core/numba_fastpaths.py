"""numba's compiler made cheaper for palpate's own compilations, with the same results.

**Scope.**  Importing palpate changes nothing in numba.  :func:`compiling` puts the
replacements below in place while palpate compiles or loads its kernels, holding numba's
``global_compiler_lock`` (no other thread compiles meanwhile), and puts numba's functions back
when the outermost scope exits (re-entrant).  palpate's kernels compile through
:class:`Pipeline` (the ``pipeline_class`` of :mod:`palpate.core.jit`'s options), which enters
it; the call sites that load kernels (a run's first block, ``palpate compile``, the
compile-ahead child, the server's warm-up) enter it too (a cache load needs the BLAS probe and
the cache guard of :mod:`.numba_cache`).  A user's own numba code sees numba as installed.

**Version gate.**  The replacements are numba's code of :data:`TESTED_NUMBA` made cheaper
(``tests/core/test_numba_fastpaths.py`` compares each with numba's own).  On any other version,
or with ``PALPATE_NUMBA_FASTPATHS=0``, none is put in place (:func:`status_line`, printed by
``palpate --version`` and ``palpate compile``); the cache guard always is.  Each returns what
numba's function returns, none looks at its call site or skips a step of numba's.  Gain: CPU
seconds a first ``palpate simulate kv-7.4.1`` (compile-ahead off) takes more without it than
with all (``benchmarks/bench_compile.py --leave-out``: medians of 3, two series; all: 9.7 s).
"""
from __future__ import annotations

import contextlib
import os
import sys
from itertools import compress

__all__ = ["TESTED_NUMBA", "Pipeline", "compiling", "status", "status_line", "active"]

#: numba minor versions the replacements were checked on; on any other they are off.
TESTED_NUMBA = ("0.68",)

#: Names of replacements left out (``benchmarks/bench_compile.py --leave-out``).
LEFT_OUT: set = set()

_MISSING = object()
_undo: list = []  # (owner, name, what owner's own __dict__ held), in the order put in place
_scope = {"depth": 0, "active": []}
_built: dict = {}  # replacement name -> [(owner, attribute, value)], built once


def _numba_version() -> str:
    if "numba" in sys.modules:
        return sys.modules["numba"].__version__
    from importlib.metadata import version
    return version("numba")


def status() -> tuple[bool, str]:
    """(whether the fast paths are on, one line saying so or why not)."""
    v = _numba_version()
    if os.environ.get("PALPATE_NUMBA_FASTPATHS", "1") == "0":
        return False, f"numba {v}: numba's fast paths are off (PALPATE_NUMBA_FASTPATHS=0)"
    if ".".join(v.split(".")[:2]) not in TESTED_NUMBA:
        return False, (f"numba {v} is not a tested version ({', '.join(TESTED_NUMBA)}): "
                       "numba's fast paths are off")
    return True, f"numba {v}: numba's fast paths are on (within palpate's own compilations)"


def status_line() -> str:
    """One line: whether numba's fast paths are on, or off and why."""
    return status()[1]


def active() -> list[str]:
    """Names of the fast paths in place now (none outside :func:`compiling`)."""
    return list(_scope["active"])


def _put(owner, name, value) -> None:
    _undo.append((owner, name, vars(owner).get(name, _MISSING)))
    setattr(owner, name, value)


def _restore() -> None:
    while _undo:  # (what was inherited is deleted: the owner's own dict is as it was)
        owner, name, old = _undo.pop()
        delattr(owner, name) if old is _MISSING else setattr(owner, name, old)


@contextlib.contextmanager
def compiling():
    """Within this scope (numba's compiler lock held), the fast paths and the BLAS probe are
    in place if :func:`status` says they are on, and numba's cache guard always; numba's
    functions are back when the outermost scope exits.  Also a decorator (``@compiling()``)."""
    from numba.core.compiler_lock import global_compiler_lock

    from . import numba_cache
    with global_compiler_lock:
        _scope["depth"] += 1
        try:
            if _scope["depth"] == 1:
                for owner, name, value in numba_cache.replacements():
                    _put(owner, name, value)
                if status()[0]:
                    _blas_probe()
                    _fast_paths_on()
            yield
        finally:
            _scope["depth"] -= 1
            if _scope["depth"] == 0:
                _scope["active"] = []
                _restore()


def _fast_paths_on() -> None:
    for name, build in _BUILDERS:
        if name not in LEFT_OUT:
            if name not in _built:
                _built[name] = build()
            for owner, attr, value in _built[name]:
                _put(owner, attr, value)
            _scope["active"].append(name)


def __getattr__(name):
    if name != "Pipeline":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from numba.core.compiler import Compiler  # (only now: status_line() needs no numba)

    class Pipeline(Compiler):
        """numba's default compiler, run within :func:`compiling`."""

        def compile_extra(self, func):
            with compiling():
                return super().compile_extra(func)

        def compile_ir(self, func_ir, lifted=(), lifted_from=None):
            with compiling():
                return super().compile_ir(func_ir, lifted, lifted_from)

    Pipeline.__qualname__ = "Pipeline"  # (pickled by reference)
    globals()["Pipeline"] = Pipeline
    return Pipeline


def _flags():
    """``TargetConfig.values()``, ``__hash__`` and ``__eq__`` without a property call per
    option (numba hashes and compares the flags at each lookup of an ``@overload``
    implementation, ~75 000 times in a closed-loop first run, each reading 22 properties):
    ``values()`` reads ``self._values`` with the defaults, as the generated properties do (a
    class with an option overridden keeps numba's); ``__hash__`` is numba's hash of the sorted
    option names, once per class; ``__eq__`` is at once true for the same options set to the
    same values.  The same hashes and answers as numba's, inside or outside the scope.
    Gain: 1.4-1.6 s."""
    from numba.core import targetconfig

    cls = targetconfig.TargetConfig
    numbas_values = cls.values
    generated = "_MetaTargetConfig.__init__.<locals>.make_prop.<locals>.getter"
    plain, hashes = {}, {}

    def plain_options(klass):
        if klass not in plain:
            pairs = tuple(klass.options.items())
            ok = all(isinstance(p := getattr(klass, name, None), property) and p.fget is not None
                     and p.fget.__qualname__ == generated for name, _ in pairs)
            plain[klass] = pairs if ok else None
        return plain[klass]

    def values(self):
        pairs = plain_options(type(self))
        if pairs is None:
            return numbas_values(self)
        v = self._values
        return {k: (v[k] if k in v else o._default) for k, o in pairs}

    def __hash__(self):
        klass = type(self)
        if klass not in hashes:
            hashes[klass] = hash(tuple(sorted(klass.options)))
        return hashes[klass]

    def __eq__(self, other):
        if not isinstance(other, cls):
            return NotImplemented
        if (type(self) is type(other) and self._values == other._values
                and plain_options(type(self)) is not None):
            return True
        return values(self) == values(other)

    return [(cls, "values", values), (cls, "__hash__", __hash__), (cls, "__eq__", __eq__)]


def _scalar_operators():
    """``NumpyRulesArrayOperator.generic`` (tried first on every binary operator) declines at
    once when no operand (an optional one unwrapped) is an array, as numba's does after
    matching a ufunc loop for the scalar types.  Gain: 1.2-1.6 s."""
    from numba.core import types
    from numba.core.typing import npydecl

    cls = npydecl.NumpyRulesArrayOperator
    numbas = cls.generic

    def generic(self, args, kws):
        for a in args:
            if isinstance(a.type if isinstance(a, types.Optional) else a, types.ArrayCompatible):
                return numbas(self, args, kws)
        return None  # numba's answer too: "only accept at least one array argument"

    return [(cls, "generic", generic)]


def _ssa():
    """numba's SSA reconstruction rewrites every statement of every block twice for each
    variable it fixes; a block that does not mention the variable comes out as it went in, so
    it is copied without visiting its statements (each block's names gathered once per
    reconstruction).  The IR is numba's, statement for statement.  Gain: 1.7-1.8 s."""
    from numba.core import ir, ssa

    run_ssa, rewrite = ssa._run_ssa, ssa._run_block_rewrite
    mentioned: list = []  # per reconstruction in progress: block label -> names in it

    def _run_ssa(blocks):
        mentioned.append({label: {v.name for stmt in blk.body for v in stmt.list_vars()}
                          for label, blk in blocks.items()})
        try:
            return run_ssa(blocks)
        finally:
            mentioned.pop()

    def _run_block_rewrite(blocks, states, handler):
        varname = states.get("varname")
        if not mentioned or varname is None:
            return rewrite(blocks, states, handler)
        names, out = mentioned[-1], {}
        for label, blk in blocks.items():
            known = names.get(label)
            if known is not None and varname not in known:
                out[label] = new = ir.Block(scope=blk.scope, loc=blk.loc)
                new.body = list(blk.body)
            else:
                out[label] = rewrite({label: blk}, states, handler)[label]
        return out

    return [(ssa, "_run_ssa", _run_ssa), (ssa, "_run_block_rewrite", _run_block_rewrite)]


def _list_vars():
    """The variables of an IR statement collected in one walk appending to one list, instead
    of ``Inst._rec_list_vars`` building and concatenating a list per nested value (every
    dataflow analysis of numba's front end calls it): the same values visited in the same
    order; an instruction with a ``list_vars`` of its own is still asked.  Gain: 0.65-0.9 s."""
    from numba.core import ir

    own = (ir.Stmt.list_vars, ir.Expr.list_vars)
    kinds: dict = {}

    def kind(t):  # 1 variable, 2 statement, 3 expression, 4 other instruction, 5, 6 containers
        if issubclass(t, ir.Var):
            return 1
        if issubclass(t, ir.Inst):
            lv = getattr(t, "list_vars", None)
            return 2 if lv in (stmt_list_vars, own[0]) else 3 if lv in (
                expr_list_vars, own[1]) else 4
        return 5 if issubclass(t, (list, tuple)) else 6 if issubclass(t, dict) else 0

    def walk(values, out):
        for val in values:
            k = kinds.get(type(val))
            if k is None:
                k = kinds[type(val)] = kind(type(val))
            if k == 1:
                out.append(val)
            elif k == 4:
                out.extend(val.list_vars())
            elif k:
                walk(val.__dict__.values() if k == 2 else val._kws.values() if k == 3
                     else val if k == 5 else val.values(), out)
        return out

    def _rec_list_vars(self, val):
        return walk((val,), [])

    def stmt_list_vars(self):
        return walk(self.__dict__.values(), [])

    def expr_list_vars(self):
        return walk(self._kws.values(), [])

    return [(ir.Inst, "_rec_list_vars", _rec_list_vars), (ir.Stmt, "list_vars", stmt_list_vars),
            (ir.Expr, "list_vars", expr_list_vars)]


def _live_map():
    """``analysis.compute_live_map`` (after every pass that changes the IR) on integers as
    bit sets: the same two fixed points over the same blocks, edges and order, a union one
    integer operation instead of a set of names copied along every edge.  Gain: 0.5-1.3 s."""
    from numba.core import analysis

    def compute_live_map(cfg, blocks, var_use_map, var_def_map):
        topo = cfg.topo_order()
        index, names = {}, []

        def bits(vars_):
            b = 0
            for name in vars_:
                i = index.get(name)
                if i is None:
                    i = index[name] = len(names)
                    names.append(name)
                b |= 1 << i
            return b

        seen = {off: bits(var_def_map[off]) | bits(var_use_map[off]) for off in topo}
        succs = {off: [out for out, _ in cfg.successors(off)] for off in topo}
        reach, changed = {}, True
        while changed:
            changed = False
            for off in topo:
                r = reach.get(off, 0)
                r2 = r | seen[off]
                if r2 != r:
                    reach[off], changed = r2, True
                for out in succs[off]:
                    o = reach.get(out, 0)
                    if o | r2 != o:
                        reach[out], changed = o | r2, True
        live = {off: bits(var_use_map[off]) for off in blocks.keys()}
        preds = {off: [inc for inc, _ in cfg.predecessors(off)] for off in topo}
        defs = {inc: bits(var_def_map[inc]) for off in topo for inc in preds[off]}
        changed = True
        while changed:
            changed = False
            for off in reversed(topo):
                for inc in preds[off]:
                    have = live[inc]
                    now = have | (live[off] & reach.get(inc, 0) & ~defs[inc])
                    if now != have:
                        live[inc], changed = now, True
        # bit i of an integer is character i of its reversed binary digits
        return {off: set(compress(names, bin(b)[:1:-1].encode().translate(_DIGITS)))
                for off, b in live.items()}

    return [(analysis, "compute_live_map", compute_live_map)]


_DIGITS = bytes.maketrans(b"01", b"\x00\x01")


def _pass_dependencies():
    """``PassManager.dependency_analysis`` (each pass's transitive requirements, which only
    the pass classes declare) kept per tuple of pass classes, instead of walked again for each
    of a first run's hundreds of pipelines; each gets sets of its own.  Gain: 0.3-1.0 s."""
    from numba.core.compiler_machinery import PassManager

    numbas, memo = PassManager.dependency_analysis, {}

    def dependency_analysis(self):
        key = tuple(pss for pss, _ in self.passes)
        if key not in memo:
            memo[key] = {k: frozenset(v) for k, v in numbas(self).items()}
        return {k: set(v) for k, v in memo[key].items()}

    return [(PassManager, "dependency_analysis", dependency_analysis)]


_BUILDERS = (("flags", _flags), ("scalar_operators", _scalar_operators), ("ssa", _ssa),
             ("list_vars", _list_vars), ("live_map", _live_map),
             ("pass_dependencies", _pass_dependencies))


def _blas_probe() -> None:
    """When numba loads its CPU target's registries (a first compile, or the first load of a
    cached kernel: both within the scope), ``numba.np.arraymath`` asks once, at import,
    whether there is a BLAS (``_HAVE_BLAS``) through ``numba.np.linalg.ensure_blas()``, which
    imports ``scipy.linalg`` for kernels that never call BLAS.  That one call is answered by
    finding SciPy's ``cython_blas`` extension file (numba's own ImportError when there is
    none); any later call is numba's own, which imports SciPy and checks it before a BLAS
    routine is compiled.  ``numba.np.linalg`` is imported for it a little earlier than numba
    would (the refresh imports it anyway).  Gain: 0.33 s of every process that loads a
    kernel, warm runs too (one cached function loaded: 1.51 -> 1.18 s, 9 interleaved runs)."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    from numba.np import linalg

    numbas, asked = linalg.ensure_blas, []

    def ensure_blas():
        if asked or not _cython_blas_file_exists():
            return numbas()
        asked.append(True)

    _put(linalg, "ensure_blas", ensure_blas)


def _cython_blas_file_exists() -> bool:
    """Whether SciPy ships ``scipy.linalg.cython_blas``, found without importing SciPy."""
    import importlib.machinery
    import importlib.util
    try:
        roots = importlib.util.find_spec("scipy").submodule_search_locations or ()
    except (ImportError, ValueError, AttributeError):  # (no SciPy: find_spec gives None)
        return False
    return any(os.path.isfile(os.path.join(root, "linalg", "cython_blas" + suffix))
               for root in roots for suffix in importlib.machinery.EXTENSION_SUFFIXES)
