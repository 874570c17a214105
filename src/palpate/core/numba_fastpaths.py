"""numba's compiler made cheaper for palpate's own compilations, with the same results.

**Scope.**  Importing palpate changes nothing in numba.  :func:`compiling` puts the
replacements below in place while palpate compiles or loads its kernels, holding numba's
``global_compiler_lock`` (so no other thread compiles meanwhile), and puts numba's own
functions back when the outermost scope exits (it is re-entrant).  Every palpate kernel is
compiled through :class:`Pipeline` (the ``pipeline_class`` of the options of
:mod:`palpate.core.jit`), which enters it; the palpate call sites that load kernels (the first
block of a run, ``palpate compile``, the compile-ahead child, the server's warm-up) enter it
too, for the cache guard of :mod:`.numba_cache` and the BLAS probe.  A user's own numba code
in the same process compiles with numba as installed.

**Version gate.**  The replacements are written against numba's code of the versions in
:data:`TESTED_NUMBA` (``tests/core/test_numba_fastpaths.py`` compares each with numba's own
results there).  On any other version, or with ``PALPATE_NUMBA_FASTPATHS=0``, none is put in
place (:func:`status_line`, printed by ``palpate --version`` and ``palpate compile``); the
cache guard is not a fast path and is always in place within the scope.

Each replacement computes what numba's function computes (same values, same IR), and none
looks at its call site or skips one of numba's steps.  Gains: CPU seconds of one first run of
``palpate simulate kv-7.4.1`` (compile-ahead off) with every replacement but that one, minus
with all of them (``benchmarks/bench_compile.py --leave-out``, interleaved, medians), given in
each docstring.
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
_scope = {"depth": 0, "fast": False}
_built: dict = {}  # replacement name -> [(owner, attribute, value)], built once


def _numba_version() -> str:
    numba = sys.modules.get("numba")
    if numba is not None:
        return numba.__version__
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
    """Names of the replacements in place now (none outside :func:`compiling`)."""
    return [name for name in _built if _scope["fast"] and name not in LEFT_OUT]


def _put(owner, name, value) -> None:
    _undo.append((owner, name, vars(owner).get(name, _MISSING)))
    setattr(owner, name, value)


def _restore() -> None:
    while _undo:
        owner, name, old = _undo.pop()
        if old is _MISSING:
            delattr(owner, name)
        else:
            setattr(owner, name, old)


@contextlib.contextmanager
def compiling(fast: bool = False):
    """Within this scope (numba's compiler lock held), numba's cache guard and BLAS probe are
    in place, and with ``fast`` (from the first compile on) the fast paths too, if
    :func:`status` says they are on; numba's functions are back when the outermost scope
    exits.  Also a decorator (``@compiling()``)."""
    from numba.core.compiler_lock import global_compiler_lock

    from . import numba_cache
    with global_compiler_lock:
        outer = _scope["depth"] == 0
        if outer:
            for owner, name, value in numba_cache.replacements():
                _put(owner, name, value)
            _blas_probe()
        _scope["depth"] += 1
        try:
            if fast and not _scope["fast"]:
                _scope["fast"] = True
                if status()[0]:
                    for name, build in _BUILDERS:
                        if name not in LEFT_OUT:
                            if name not in _built:
                                try:
                                    _built[name] = build()
                                except (ImportError, AttributeError):  # pragma: no cover
                                    _built[name] = []
                            for owner, attr, value in _built[name]:
                                _put(owner, attr, value)
            yield
        finally:
            _scope["depth"] -= 1
            if outer:
                _scope["fast"] = False
                _restore()
                sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _AfterImport)]


def __getattr__(name):
    if name != "Pipeline":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from numba.core.compiler import Compiler  # (only now: status_line() needs no numba)

    class Pipeline(Compiler):
        """numba's default compiler, run within :func:`compiling` (with the fast paths)."""

        def compile_extra(self, func):
            with compiling(fast=True):
                return super().compile_extra(func)

        def compile_ir(self, func_ir, lifted=(), lifted_from=None):
            with compiling(fast=True):
                return super().compile_ir(func_ir, lifted, lifted_from)

    Pipeline.__module__ = __name__
    globals()["Pipeline"] = Pipeline
    return Pipeline


def _flags():
    """``TargetConfig.values()``, ``__hash__`` and ``__eq__`` without a property call per
    option.  numba looks up each ``@overload`` template's implementation in a cache keyed by
    the compiler flags; every lookup hashes and compares flags through ``values()``, which reads
    each of the 22 options of ``Flags`` through its generated property (about 75 000 calls on a
    closed-loop first run).  ``values()`` reads ``self._values`` with each option's default
    (what those properties do; a class with an option overridden keeps numba's), ``__hash__``
    is numba's ``hash(tuple(sorted(names)))`` computed once per class, and ``__eq__`` answers
    at once when both have the same options set to the same values.  Gain: 0.9 s."""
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
    """``NumpyRulesArrayOperator.generic`` declines at once when no operand (an optional one
    unwrapped) is an array, as numba's does after matching a ufunc loop for the scalar types
    (it types every binary operator this way first).  Gain: 0.3 s."""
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
    """numba's SSA reconstruction fixes one variable at a time and rewrites every statement of
    every block twice for each; a block that does not mention the variable comes out as it
    went in, so it is copied without visiting its statements (the names each block mentions
    are gathered once per reconstruction).  The IR is numba's, statement for statement
    (``tests/core/test_numba_fastpaths.py``).  Gain: 0.5 s."""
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
    order; an instruction with a ``list_vars`` of its own is still asked for it.  Gain: 0.4 s."""
    from numba.core import ir

    stmt_numbas, expr_numbas = ir.Stmt.list_vars, ir.Expr.list_vars
    kinds: dict = {}
    VAR, STMT, EXPR, INST, SEQ, MAP, OTHER = range(7)

    def kind_of(t):
        if issubclass(t, ir.Var):
            k = VAR
        elif issubclass(t, ir.Inst):
            lv = getattr(t, "list_vars", None)
            k = STMT if lv in (stmt_list_vars, stmt_numbas) else \
                EXPR if lv in (expr_list_vars, expr_numbas) else INST
        else:
            k = SEQ if issubclass(t, (list, tuple)) else MAP if issubclass(t, dict) else OTHER
        kinds[t] = k
        return k

    def walk(values, out):
        for val in values:
            t = type(val)
            k = kinds.get(t)
            if k is None:
                k = kind_of(t)
            if k == VAR:
                out.append(val)
            elif k == STMT:
                walk(val.__dict__.values(), out)
            elif k == EXPR:
                walk(val._kws.values(), out)
            elif k == SEQ:
                walk(val, out)
            elif k == MAP:
                walk(val.values(), out)
            elif k == INST:
                out.extend(val.list_vars())

    def _rec_list_vars(self, val):
        out = []
        walk((val,), out)
        return out

    def stmt_list_vars(self):
        out = []
        walk(self.__dict__.values(), out)
        return out

    def expr_list_vars(self):
        out = []
        walk(self._kws.values(), out)
        return out

    return [(ir.Inst, "_rec_list_vars", _rec_list_vars), (ir.Stmt, "list_vars", stmt_list_vars),
            (ir.Expr, "list_vars", expr_list_vars)]


def _live_map():
    """``analysis.compute_live_map`` on integers as bit sets: the same two fixed points
    (definitions reachable at each block, then liveness), over the same blocks, edges and
    order, with a union one integer operation instead of a set copied along every edge; the
    same sets of names come out.  Gain: 0.5 s."""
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


def _abi_sizes():
    """``BaseContext.get_abi_sizeof`` / ``get_abi_alignment`` remembered per target data and
    type text (llvmlite builds, prints and parses a module for every question, ~0.2 ms; a
    kernel's lowering asks a few hundred times for the same array structures).  A type naming
    another (``%"..."``, whose body the text does not show) is asked again.  Gain: 0.1 s."""
    from numba.core import base

    cls = base.BaseContext
    memo: dict = {}

    def memoised(numbas, what):
        def query(self, ty):
            text = str(ty)
            if "%" in text:
                return numbas(self, ty)
            key = (id(self.target_data), what, type(ty), text)
            hit = memo.get(key)
            if hit is None or hit[0] is not self.target_data:
                hit = memo[key] = (self.target_data, numbas(self, ty))
            return hit[1]
        return query

    return [(cls, "get_abi_sizeof", memoised(cls.get_abi_sizeof, "size")),
            (cls, "get_abi_alignment", memoised(cls.get_abi_alignment, "alignment"))]


def _pass_dependencies():
    """``PassManager.dependency_analysis`` (the transitive requirements of each pass, walked
    without a memo for each of the hundreds of pipelines a first run builds) kept per tuple of
    pass classes, which alone declare them; each pipeline gets its own sets.  Gain: 0.1 s."""
    from numba.core.compiler_machinery import PassManager

    numbas, memo = PassManager.dependency_analysis, {}

    def dependency_analysis(self):
        key = tuple(pss for pss, _ in self.passes)
        if key not in memo:
            memo[key] = {k: frozenset(v) for k, v in numbas(self).items()}
        return {k: set(v) for k, v in memo[key].items()}

    return [(PassManager, "dependency_analysis", dependency_analysis)]


def _inline_ir():
    """``InlineWorker.inline_function`` builds an ``inline="always"`` function's untyped IR
    once per (function, contexts, flags, locals) instead of once per call site: the same
    pipeline run, whose result ``inline_ir`` deep-copies before it changes anything (numba's
    rule: "always copy the callee IR, it gets mutated"), so each site still gets its own copy;
    what numba's run leaves behind is replayed (the caller's flags end with ``enable_ssa``
    off).  Gain: 1.2 s."""
    from numba.core.inline_closurecall import InlineWorker

    numbas, cache = InlineWorker.inline_function, {}

    def inline_function(self, caller_ir, block, i, function, arg_typs=None):
        try:
            flags = self.flags.copy()
            flags.enable_ssa = False  # (what run_untyped_passes sets before it runs)
            key = (function, self.typingctx, self.targetctx, flags,
                   tuple(sorted(self.locals.items())))
            callee_ir = cache.get(key)
        except (AttributeError, TypeError):  # no flags or locals, unhashable locals
            return numbas(self, caller_ir, block, i, function, arg_typs)
        if callee_ir is None:
            callee_ir = cache[key] = self.run_untyped_passes(function)
        else:
            self.flags.enable_ssa = False
        return self.inline_ir(caller_ir, block, i, callee_ir, function.__code__.co_freevars,
                              arg_typs=arg_typs)

    return [(InlineWorker, "inline_function", inline_function)]


_BUILDERS = (("flags", _flags), ("scalar_operators", _scalar_operators), ("ssa", _ssa),
             ("list_vars", _list_vars), ("live_map", _live_map), ("abi_sizes", _abi_sizes),
             ("pass_dependencies", _pass_dependencies), ("inline_ir", _inline_ir))


class _AfterImport:
    """A ``sys.meta_path`` finder calling ``then(module)`` right after the first import of
    module ``name`` has run the module's code."""

    def __init__(self, name, then):
        self.name, self.then = name, then

    def find_spec(self, fullname, path=None, target=None):
        import importlib.util
        if fullname != self.name:
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not self]
        spec = importlib.util.find_spec(fullname)
        exec_module = getattr(getattr(spec, "loader", None), "exec_module", None)
        if exec_module is not None:
            def exec_then(module):
                exec_module(module)
                self.then(module)
            spec.loader.exec_module = exec_then  # (the loader of this one spec)
        return spec


def _blas_probe() -> None:
    """When numba loads its CPU target's registries within the scope (a first compile, or the
    load of a cached kernel), ``numba.np.arraymath`` asks once, at import, whether there is a
    BLAS (``_HAVE_BLAS``) through ``numba.np.linalg.ensure_blas()``, which imports
    ``scipy.linalg`` (~0.18 s of every run) for kernels that never call BLAS.  That first call
    is answered by finding SciPy's ``cython_blas`` extension file (its ImportError kept when
    there is none), and ``ensure_blas`` is numba's own again for any later call (before a BLAS
    routine is compiled, numba's own imports SciPy and checks it).  Gain: 0.18 s of every
    process that loads a kernel, warm runs too."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return

    def patch(np_linalg):
        numbas = np_linalg.ensure_blas

        def ensure_blas():
            np_linalg.ensure_blas = numbas
            if not _cython_blas_file_exists():
                return numbas()
            return None

        _undo.append((np_linalg, "ensure_blas", numbas))
        np_linalg.ensure_blas = ensure_blas

    sys.meta_path.insert(0, _AfterImport("numba.np.linalg", patch))


def _cython_blas_file_exists() -> bool:
    """Whether SciPy ships ``scipy.linalg.cython_blas``, found without importing SciPy."""
    import importlib.machinery
    import importlib.util
    try:
        spec = importlib.util.find_spec("scipy")
    except (ImportError, ValueError):
        return False
    for root in (spec.submodule_search_locations or ()) if spec is not None else ():
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            if os.path.isfile(os.path.join(root, "linalg", "cython_blas" + suffix)):
                return True
    return False
