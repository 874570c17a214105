"""Thirteen of numba's paths made cheaper, with the same results (installed by
:mod:`palpate.core.jit`; ``PALPATE_NUMBA_FASTPATHS=0`` leaves numba as it is).

A first run spends most of its time in numba's Python code, not in LLVM.  Three costs there do
not depend on the code being compiled and have an equivalent, cheaper form; a fourth, numba's
BLAS probe, is paid by every process, warm runs too (:func:`install_blas_probe`).  Together they
take 13-21 % off a first run's compiling CPU time (dither-hc-7.4.3: 14.5 -> 12.6 s, clay-6.2:
14.5 -> 11.4 s for the first two, compile-ahead off, medians of 6 runs; SSA below measured on
its own).

**Compiler flags** (:func:`install_flags`).  While it types a call, numba looks up each
``@overload`` template's implementation in a cache keyed by the current compiler flags
(``numba.core.typing.templates._OverloadFunctionTemplate._get_impl``).  Every lookup hashes the
flags and compares them with the cached keys, and both go through ``TargetConfig.values()``,
which reads each of the 22 options of ``Flags`` through its property (getter, then
``Option.default``).  An array subscript alone tries seven such templates, so a first run of a
closed-loop preset calls ``values()`` about 75 000 times: about 12 % of the compiling CPU
time.  The replacements:

- ``values()`` reads ``self._values`` with the option's default, exactly what the properties
  that numba's metaclass generates do.  A class whose options are not all such generated
  properties (one overridden after the class was made) keeps numba's own ``values()``.
- ``__hash__`` is numba's ``hash(tuple(sorted(self.values())))``, which sorts the dict's keys:
  the sorted option names, a constant of the class, computed once.
- ``__eq__`` is numba's ``self.values() == other.values()``, answered at once when both are of
  the same such class and have the same options set to the same values (the cache hits).

**Scalar arithmetic** (:func:`install_scalar_operators`).  numba types every binary operator
(``a * b`` on two floats too) first with ``NumpyRulesArrayOperator``, which finds the NumPy
ufunc loop for the operand types and only then declines, because no operand is an array.  The
replacement declines at once when no operand (an optional one unwrapped) is an array, and
otherwise runs numba's code: the result is the same.  ~6 % of the compiling time of
``rls_update``.

**SSA reconstruction** (:func:`install_ssa`).  ``numba.core.ssa._run_ssa`` fixes one
SSA-violating variable at a time (a variable assigned more than once: loop-carried state,
branches), and for each one rewrites every statement of every block twice (fresh names for its
definitions, then the reaching definition for its uses).  For the closed-loop kernel (~4000
statements, ~150 such variables) that is the most expensive pass of the front end.  A
statement that neither defines nor uses the variable is left as it is by both rewrites, so the
replacement copies a block that does not mention the variable without visiting its
statements; the names each block mentions are gathered once, when the reconstruction starts
(the fresh names it creates are new, so they are never a later variable to fix).  Blocks
that do mention it go through numba's own handlers.  The IR it produces is identical to
numba's (compared statement for statement on the appendix-a, clay-6.2 and dither-hc-7.4.3
kernels, with a fixed ``PYTHONHASHSEED``; ``tests/core/test_numba_fastpaths.py`` does the same on
four functions); on those kernels the reconstruction takes 0.14-0.18 s instead of
0.38-0.48 s.

Five more, each described by its installer: the variables of an IR statement collected in one
walk (:func:`install_list_vars`), helpers compiled for numba callers without the wrappers only
Python needs (:func:`install_bare_helpers`), a memo of call typing
(:func:`install_typing_memo`), the untyped IR of an ``inline="always"`` function built once
(:func:`install_inline_cache`) and copied once per call site, not twice
(:func:`install_inline_single_copy`), the live-variable map computed on integers as bit sets
(:func:`install_live_map`), the ABI sizes of LLVM types remembered
(:func:`install_abi_size_memo`), a pipeline's pass dependencies analysed once
(:func:`install_pass_dependencies_memo`) and a cached function loaded without importing the
compiler's registries (:func:`install_light_cache_load`, warm runs too).  With them, a first
run makes about 30 % fewer Python calls (``benchmarks/bench_compile.py``).

Each installer checks its replacement against numba's code first (or that numba's functions
have the shape it relies on) and does nothing if they differ (another numba version).
"""
from __future__ import annotations

import inspect
import operator
import re
from itertools import compress

__all__ = ["install", "install_abi_size_memo", "install_bare_helpers", "install_blas_probe",
           "install_flags", "install_inline_cache", "install_inline_single_copy",
           "install_light_cache_load", "install_list_vars", "install_live_map",
           "install_pass_dependencies_memo", "install_scalar_operators", "install_ssa",
           "install_typing_memo", "python_entry", "rewrapped", "BARE_MODULES",
           "LIGHT_CACHE_LOAD_VERSIONS"]


#: Qualified name of the option getters that numba's ``_MetaTargetConfig`` generates.
_GENERATED_GETTER = "_MetaTargetConfig.__init__.<locals>.make_prop.<locals>.getter"


def _replace(owner, marker: str, **attrs) -> bool:
    """Set ``attrs`` on ``owner`` and mark it with ``marker`` (what makes an installer
    idempotent); True."""
    for name, value in attrs.items():
        setattr(owner, name, value)
    setattr(owner, marker, True)
    return True


def install_flags() -> bool:
    """Install the equivalent ``values()``, ``__hash__`` and ``__eq__`` on numba's ``TargetConfig``
    (idempotent).  Returns True when installed, False when numba's classes are not the ones this
    module knows (nothing is changed then)."""
    try:
        from numba.core import targetconfig
        from numba.core.compiler import Flags
    except ImportError:  # pragma: no cover - numba without these modules
        return False
    cls = targetconfig.TargetConfig
    if getattr(cls, "_palpate_fast_values", False):
        return True
    original_values, original_hash, original_eq = cls.values, cls.__hash__, cls.__eq__
    plain: dict[type, tuple | None] = {}

    def _plain_options(klass):
        """The (name, Option) pairs of ``klass`` when every option is read through numba's
        generated property; None otherwise."""
        try:
            return plain[klass]
        except KeyError:
            pass
        pairs = tuple(klass.options.items())
        for name, _ in pairs:
            prop = getattr(klass, name, None)
            if not (isinstance(prop, property) and prop.fget is not None
                    and prop.fget.__qualname__ == _GENERATED_GETTER):
                pairs = None
                break
        plain[klass] = pairs
        return pairs

    hashes: dict[type, int] = {}

    def values(self):
        pairs = _plain_options(type(self))
        if pairs is None:
            return original_values(self)
        v = self._values
        return {k: (v[k] if k in v else o._default) for k, o in pairs}

    def __hash__(self):
        klass = type(self)
        h = hashes.get(klass)
        if h is None:
            h = hashes[klass] = hash(tuple(sorted(klass.options)))
        return h

    def __eq__(self, other):
        if not isinstance(other, cls):
            return NotImplemented
        klass = type(self)
        if (klass is type(other) and self._values == other._values
                and _plain_options(klass) is not None):
            return True  # same options set to the same values: the same values()
        return values(self) == values(other)

    probe = Flags()
    probe.nrt = True
    probe.fastmath = {"nsz"}
    probe.boundscheck = False  # set to its default value: still "set"
    try:
        same = (values(probe) == original_values(probe) and list(values(probe))
                == list(original_values(probe)) and __hash__(probe) == original_hash(probe)
                and values(Flags()) == original_values(Flags())
                and __eq__(probe, probe.copy()) and original_eq(probe, probe.copy())
                and not __eq__(probe, Flags()) and not original_eq(probe, Flags()))
    except AttributeError:  # pragma: no cover - another layout of TargetConfig / Option
        same = False
    if not same:  # pragma: no cover - another numba version
        return False
    return _replace(cls, "_palpate_fast_values", values=values, __hash__=__hash__,
                    __eq__=__eq__)


def install_scalar_operators() -> bool:
    """Let numba's array-operator typing decline scalar operands before it matches a ufunc
    loop (idempotent).  Returns True when installed."""
    try:
        from numba.core import types
        from numba.core.typing import npydecl
    except ImportError:  # pragma: no cover
        return False
    cls = npydecl.NumpyRulesArrayOperator
    if getattr(cls, "_palpate_scalar_decline", False):
        return True
    original = cls.generic

    def generic(self, args, kws):
        for a in args:
            if isinstance(a, types.Optional):
                a = a.type
            if isinstance(a, types.ArrayCompatible):
                return original(self, args, kws)
        return None  # numba's code returns None too: "only accept at least one array argument"

    try:  # the same answers as numba's on a scalar, an optional and an array product
        import operator

        from numba.core.registry import cpu_target
        mul = next(c for c in cls.__subclasses__() if getattr(c, "key", None) is operator.mul)
        probe = mul(cpu_target.typing_context)
        f8, arr = types.float64, types.Array(types.float64, 1, "C")
        cases = [(f8, f8), (types.int64, f8), (types.Optional(f8), f8), (arr, f8), (f8, arr)]
        same = all(str(original(probe, c, {})) == str(generic(probe, c, {})) for c in cases)
        same = same and original(probe, (f8, f8), {}) is None and generic(probe, (arr, f8), {})
    except Exception:  # pragma: no cover - another numba
        same = False
    if not same:  # pragma: no cover
        return False
    return _replace(cls, "_palpate_scalar_decline", generic=generic,
                    _palpate_original_generic=original)


def install_ssa() -> bool:
    """Let numba's SSA reconstruction skip the blocks that do not mention the variable it
    fixes (idempotent).  Returns True when installed."""
    try:
        from numba.core import ir, ssa
    except ImportError:  # pragma: no cover
        return False
    if getattr(ssa, "_palpate_skip_blocks", False):
        return True
    try:  # the shape relied on: one rewrite helper, called with the variable in the states
        run_src = inspect.getsource(ssa._run_ssa)
        rewrite_src = inspect.getsource(ssa._run_block_rewrite)
        fresh_src = inspect.getsource(ssa._fresh_vars)
        fix_src = inspect.getsource(ssa._fix_ssa_vars)
    except (AttributeError, OSError, TypeError):  # pragma: no cover
        return False
    if not ("for varname in violators" in run_src and "states['label'] = label" in rewrite_src
            and "states['varname'] = varname" in fresh_src
            and "states['varname'] = varname" in fix_src
            and "_run_block_rewrite" in fresh_src
            and "_run_block_rewrite" in fix_src):  # pragma: no cover - another numba
        return False
    run_ssa, rewrite = ssa._run_ssa, ssa._run_block_rewrite
    mentioned: list[dict] = []  # per reconstruction in progress: block label -> names in it

    def _run_ssa(blocks):
        names = {}
        for label, blk in blocks.items():
            found = set()
            for stmt in blk.body:
                for var in stmt.list_vars():
                    found.add(var.name)
            names[label] = found
        mentioned.append(names)
        try:
            return run_ssa(blocks)
        finally:
            mentioned.pop()

    def _run_block_rewrite(blocks, states, handler):
        varname = states.get("varname")
        if not mentioned or varname is None:
            return rewrite(blocks, states, handler)
        names = mentioned[-1]
        newblocks = {}
        for label, blk in blocks.items():
            known = names.get(label)
            if known is not None and varname not in known:
                newblk = ir.Block(scope=blk.scope, loc=blk.loc)
                newblk.body = list(blk.body)  # nothing here defines or uses the variable
            else:  # numba's own rewrite of this one block
                newblk = rewrite({label: blk}, states, handler)[label]
            newblocks[label] = newblk
        return newblocks

    return _replace(ssa, "_palpate_skip_blocks", _run_ssa=_run_ssa,
                    _run_block_rewrite=_run_block_rewrite,
                    _palpate_original=(run_ssa, rewrite))


def install_list_vars() -> bool:
    """Collect the variables of numba's IR statements with one walk per statement instead of
    one call per nested value (idempotent).  Returns True when installed.

    ``Inst.list_vars()`` (every dataflow analysis of numba's front end: use-defs, liveness,
    SSA, dead-code removal...) recurses through a statement's attributes with
    ``Inst._rec_list_vars``, which builds and concatenates a list for every nested value (its
    ``Loc``, constants, argument lists): about 800 000 calls on a clay-6.2 first run, ~8 % of
    its compiling time.  The replacement walks the same values in the same order and appends to
    one list; what each value is (a variable, a statement with numba's default
    ``list_vars``, an expression, another instruction, a sequence, a mapping) is decided once
    per type.  An instruction class that defines its own ``list_vars`` (``Yield``,
    ``EnterWith``, parfors) is still asked for it.
    """
    try:
        from numba.core import ir
    except ImportError:  # pragma: no cover
        return False
    if getattr(ir.Inst, "_palpate_list_vars", False):
        return True
    try:
        rec_src = inspect.getsource(ir.Inst._rec_list_vars)
        stmt_src = inspect.getsource(ir.Stmt.list_vars)
        expr_src = inspect.getsource(ir.Expr.list_vars)
    except (AttributeError, OSError, TypeError):  # pragma: no cover
        return False
    if not ("isinstance(val, Var)" in rec_src and "isinstance(val, Inst)" in rec_src
            and "isinstance(val, (list, tuple))" in rec_src and "isinstance(val, dict)" in rec_src
            and "self._rec_list_vars(self.__dict__)" in stmt_src
            and "self._rec_list_vars(self._kws)" in expr_src):  # pragma: no cover
        return False
    original = (ir.Inst._rec_list_vars, ir.Stmt.list_vars, ir.Expr.list_vars)
    kinds: dict[type, int] = {}
    VAR, STMT, EXPR, INST, SEQ, MAP, OTHER = range(7)

    def kind_of(t):
        if issubclass(t, ir.Var):
            k = VAR
        elif issubclass(t, ir.Inst):
            lv = getattr(t, "list_vars", None)
            k = STMT if lv is stmt_list_vars else EXPR if lv is expr_list_vars else INST
        elif issubclass(t, (list, tuple)):
            k = SEQ
        elif issubclass(t, dict):
            k = MAP
        else:
            k = OTHER
        kinds[t] = k
        return k

    def walk(values, out):
        for val in values:
            t = type(val)
            k = kinds.get(t)
            if k is None:
                k = kind_of(t)
            if k == OTHER:
                continue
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
            else:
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

    try:  # the same variables, in the same order, as numba's on statements of every shape
        loc = ir.Loc("<probe>", 1)
        scope = ir.Scope(None, loc)
        a, b, c = (scope.redefine(n, loc) for n in "abc")
        binop = ir.Expr.binop(operator.add, a, b, loc)
        call = ir.Expr.call(a, (b, c), (("k", a),), loc)
        probes = [ir.Assign(binop, c, loc), ir.Assign(call, c, loc),
                  ir.SetItem(a, b, c, loc), ir.Assign(ir.Const(1.0, loc), a, loc),
                  ir.Branch(a, 1, 2, loc), ir.Return(b, loc), ir.Del("a", loc),
                  ir.Assign(ir.Expr.build_tuple([a, b, a], loc), c, loc)]
        same = all([id(v) for v in original[1](p)] == [id(v) for v in stmt_list_vars(p)]
                   for p in probes)
        same = same and [id(v) for v in original[2](call)] == [id(v) for v in
                                                               expr_list_vars(call)]
    except Exception:  # pragma: no cover - another layout of numba's IR
        same = False
    if not same:  # pragma: no cover
        return False
    return _replace(ir.Inst, "_palpate_list_vars", _rec_list_vars=_rec_list_vars,
                    _palpate_original_list_vars=original) and _replace(
        ir.Stmt, "_palpate_list_vars", list_vars=stmt_list_vars) and _replace(
        ir.Expr, "_palpate_list_vars", list_vars=expr_list_vars)


#: Modules whose njit functions are compiled without Python wrappers when numba compiles them
#: for a call from other numba code (:func:`install_bare_helpers`).
BARE_MODULES = ("palpate.",)

#: (dispatcher, argument types) of the bare helpers compiled again with their wrappers because
#: Python called them (or asked for their compile result): each is a compile paid twice.
rewrapped: list = []


def python_entry(dispatcher):
    """Mark an njit function as called from Python as well as from numba code (e.g. an
    estimator family's ``physical``), so that :func:`install_bare_helpers` always compiles it
    with its wrappers instead of compiling it twice; returns it."""
    dispatcher._palpate_python_entry = True
    return dispatcher


def install_bare_helpers() -> bool:
    """Compile palpate's njit helpers without the wrappers only Python needs, when numba compiles
    them for a call from other numba code (idempotent).  Returns True when installed.

    Every njit function numba compiles gets two wrappers besides its code: the CPython one
    (unboxing its arguments, boxing its result) and a C-callable one, each lowered to LLVM IR,
    optimised and turned into machine code.  A helper that numba compiles because a kernel
    calls it (``rls_update``, ``step_linear``, the elasto-plastic force...) is called only
    through its LLVM symbol, which the caller links in: neither wrapper is ever used.  On a
    clay-6.2 first run they are ~9 % of the compiling time.

    While numba types a call (``Dispatcher.get_call_template``), a function of
    :data:`BARE_MODULES` that is not marked by :func:`python_entry` is lowered without them
    (what numba's ``no_cpython_wrapper`` and ``no_cfunc_wrapper`` flags do; the flags
    themselves are left alone, since numba keys its cache of ``@overload`` implementations on
    them).  Its compile result serves numba's typing and lowering of the caller as before, but
    it is kept out of the table that Python calls
    dispatch through, and out of numba's disk cache (which would hand it to a Python call of a
    later process; its callers' cache entries hold its code).  If Python does call it (or asks
    for its compile result, as a first-class function value needs) with those types, it is
    compiled again, with its wrappers, and recorded in :data:`rewrapped`: nothing can reach a
    missing wrapper.
    """
    import threading

    try:
        from numba.core import dispatcher, lowering, sigutils, typed_passes
        from numba.core.compiler_lock import global_compiler_lock
    except ImportError:  # pragma: no cover
        return False
    disp_cls, base = dispatcher.Dispatcher, dispatcher._DispatcherBase
    if getattr(disp_cls, "_palpate_bare_helpers", False):
        return True
    try:
        compile_src = inspect.getsource(disp_cls.compile)
        template_src = inspect.getsource(base.get_call_template)
        add_src = inspect.getsource(base.add_overload)
        result_src = inspect.getsource(disp_cls.get_compile_result)
        lower_src = inspect.getsource(typed_passes.NativeLowering.run_pass)
    except (AttributeError, OSError, TypeError, ValueError):  # pragma: no cover
        return False
    if not ("existing = self.overloads.get(tuple(args))" in compile_src
            and "self._cache.load_overload(sig, self.targetctx)" in compile_src
            and "self._cache.save_overload(sig, cres)" in compile_src
            and "self.add_overload(cres)" in compile_src
            and "self.compile(tuple(args))" in template_src
            and "self._insert(sig, cres.entry_point, cres.objectmode)" in add_src
            and "self.overloads[args] = cres" in add_src
            and "if atypes not in self.overloads:" in result_src
            and "lower.create_cpython_wrapper(" in lower_src
            and "lower.create_cfunc_wrapper()" in lower_src
            and "lower.lower()" in lower_src):  # pragma: no cover
        return False
    original = (disp_cls.compile, base.get_call_template, base.add_overload,
                disp_cls.get_compile_result, lowering.BaseLower.create_cpython_wrapper,
                lowering.BaseLower.create_cfunc_wrapper)
    (compile_, get_call_template_, add_overload_, get_compile_result_, create_cpython_wrapper_,
     create_cfunc_wrapper_) = original
    local = threading.local()  # per thread: typing depth, frames of bare compiles

    def frames():
        f = local.__dict__.get("frames")
        if f is None:
            f = local.frames = []
        return f

    def eligible(disp):
        fn = disp.py_func
        return (not getattr(disp, "_palpate_python_entry", False)
                and (getattr(fn, "__module__", None) or "").startswith(BARE_MODULES))

    def evict(disp, key):
        """Forget a bare compile result (Python wants this signature)."""
        bare = disp.__dict__.get("_palpate_bare")
        if bare and key in bare:
            bare.discard(key)
            disp.overloads.pop(key, None)
            rewrapped.append((disp, key))

    class _LoadOnly:
        """numba's cache of one dispatcher, which does not save a bare compile result."""

        def __init__(self, cache, frame):
            self._cache, self._frame = cache, frame

        def load_overload(self, sig, target_context):
            return self._cache.load_overload(sig, target_context)

        def save_overload(self, sig, cres):
            if not self._frame[1]:
                self._cache.save_overload(sig, cres)

        def __getattr__(self, name):
            return getattr(self._cache, name)

    def compile(self, sig):
        with global_compiler_lock:
            args, _ = sigutils.normalize_signature(sig)
            key = tuple(args)
            typing = local.__dict__.get("typing", 0) > 0
            if not typing:
                evict(self, key)
            if not typing or key in self.overloads or not eligible(self):
                return compile_(self, sig)
            frame = [self, False]  # the dispatcher, whether its wrappers were left out
            stack = frames()
            stack.append(frame)
            cache = self._cache
            self._cache = _LoadOnly(cache, frame)
            try:
                return compile_(self, sig)
            finally:
                self._cache = cache
                stack.pop()

    def get_call_template(self, args, kws):
        local.typing = local.__dict__.get("typing", 0) + 1
        try:
            return get_call_template_(self, args, kws)
        finally:
            local.typing -= 1

    def get_compile_result(self, sig):
        with global_compiler_lock:
            evict(self, tuple(sig.args))
            depth = local.__dict__.get("typing", 0)
            local.typing = 0  # a compile result for its address: with the wrappers
            try:
                return get_compile_result_(self, sig)
            finally:
                local.typing = depth

    def add_overload(self, cres):
        stack = frames()
        if stack and stack[-1][0] is self and stack[-1][1]:
            key = tuple(cres.signature.args)
            self.overloads[key] = cres  # for numba's typing and lowering, not for Python
            self.__dict__.setdefault("_palpate_bare", set()).add(key)
            return
        add_overload_(self, cres)

    def lowering_this(lower):
        """Whether ``lower`` lowers the bare compile in progress (its wrappers are left out)."""
        stack = frames()
        if not stack:
            return False
        frame = stack[-1]
        if lower.func_ir.func_id.func is not frame[0].py_func:
            return False
        frame[1] = True
        return True

    def create_cpython_wrapper(self, release_gil=False):
        if not lowering_this(self):
            create_cpython_wrapper_(self, release_gil)

    def create_cfunc_wrapper(self):
        if not lowering_this(self):
            create_cfunc_wrapper_(self)

    _replace(lowering.BaseLower, "_palpate_bare_helpers",
             create_cpython_wrapper=create_cpython_wrapper,
             create_cfunc_wrapper=create_cfunc_wrapper)
    _replace(base, "_palpate_bare_helpers", get_call_template=get_call_template,
             add_overload=add_overload)
    return _replace(disp_cls, "_palpate_bare_helpers", compile=compile,
                    get_compile_result=get_compile_result,
                    _palpate_original_bare=original)


def install_typing_memo() -> bool:
    """Remember how numba typed a call of a function type for given argument types, under given
    compiler flags (idempotent).  Returns True when installed.

    numba types every call of a global function or operator (``a[i]``, ``a * b``, ``bool(x)``,
    ``math.exp``) through ``BaseFunction.get_call_type``, which tries the function's typing
    templates one by one (an array subscript has seven, mostly ``@overload`` ones, each looked
    up under the current flags) until one matches.  A clay-6.2 first run makes 4300 such calls
    for 234 distinct (function, argument types, flags): 95 % of them repeat one already
    answered, and they take ~12 % of its compiling time.

    The replacement answers a repeat from a memo held by the function type, keyed by the typing
    context, the target, the argument types and a copy of the flags, and replays what numba's
    resolution leaves behind for lowering: the implementation key of the signature (
    ``_impl_keys``) and, when an ``@overload`` template matched, its compiled implementation
    (``_compiled_overloads``: the flags choose it, e.g. a fastmath one).  Only successful
    resolutions are remembered, and never one by an ``@overload`` that is inlined (those build
    fresh IR for each call site); a failure, or anything unhashable, goes to numba each time.
    """
    try:
        from numba.core import targetconfig
        from numba.core.target_extension import get_local_target
        from numba.core.types import functions
        from numba.core.typing import templates
    except ImportError:  # pragma: no cover
        return False
    cls = functions.BaseFunction
    if getattr(cls, "_palpate_typing_memo", False):
        return True
    overload_base = getattr(templates, "_OverloadFunctionTemplate", None)
    inlined = getattr(templates, "_EmptyImplementationEntry", None)
    if (overload_base is None or inlined is None or not hasattr(cls, "get_call_type")
            or not hasattr(targetconfig.ConfigStack, "top_or_none")):  # pragma: no cover
        return False
    original = cls.get_call_type
    top_flags = targetconfig.ConfigStack.top_or_none

    def winner(fnty, impl_key):
        """The ``@overload`` template class whose compiled implementation is ``impl_key``;
        None when another kind of template matched; False when the match cannot be replayed."""
        if isinstance(impl_key, inlined):
            return False
        for t in fnty.templates:
            # (the MRO, not issubclass: the base is an ABC, and a negative issubclass walks
            # its thousands of generated subclasses)
            if isinstance(t, type) and overload_base in t.__mro__:
                for value in t._compiled_overloads.values():
                    if value is impl_key:
                        return False if not t._inline.is_never_inline else t
        return None

    def get_call_type(self, context, args, kws):
        flags = top_flags()
        try:
            key = (context, get_local_target(context), tuple(args), tuple(kws.items()), flags)
            memo = self.__dict__.get("_palpate_memo")
            hit = memo.get(key) if memo is not None else None
        except (TypeError, ValueError):  # unhashable argument types, no target
            return original(self, context, args, kws)
        if hit is not None:
            sig, impl_key, owner = hit
            if owner is not None:
                owner._compiled_overloads[sig.args] = impl_key
            self._impl_keys[sig.args] = impl_key
            return sig
        sig = original(self, context, args, kws)
        if sig is not None:
            impl_key = self._impl_keys.get(sig.args)
            owner = winner(self, impl_key)
            if owner is not False and impl_key is not None:
                if memo is None:
                    memo = self.__dict__.setdefault("_palpate_memo", {})
                frozen = key[:4] + (flags.copy() if flags is not None else None,)
                memo[frozen] = (sig, impl_key, owner)
        return sig

    try:  # the side effects replayed are the only ones numba's resolution has
        src = inspect.getsource(original)
        generic_src = inspect.getsource(overload_base.generic)
    except (OSError, TypeError):  # pragma: no cover
        return False
    if not ("self._impl_keys[sig.args] = temp.get_impl_key(sig)" in src
            and "failures.raise_error()" in src
            and "self._compiled_overloads[sig.args] = disp_type.get_overload(sig)"
            in generic_src
            and "return self._compiled_overloads[sig.args]"
            in inspect.getsource(overload_base.get_impl_key)):  # pragma: no cover
        return False
    return _replace(cls, "_palpate_typing_memo", get_call_type=get_call_type,
                    _palpate_original_get_call_type=original)


def install_inline_cache() -> bool:
    """Run numba's untyped pipeline once per ``inline="always"`` function instead of once per
    call site (idempotent).  Returns True when installed.

    To inline an ``inline="always"`` njit function, numba's ``InlineInlinables`` pass calls
    ``InlineWorker.inline_function``, which runs the whole untyped pipeline on the callee's
    bytecode (interpretation, rewrites, branch pruning, its own inlining) and hands the IR to
    ``inline_ir``.  For a helper called at 20 sites of a kernel that is 20 identical runs: on
    the closed-loop kernel, about a sixth of its compiling time.  The replacement keeps the
    IR of the first run (per function, typing and target context, compiler flags and locals)
    and hands that to ``inline_ir``, which deep-copies the IR it is given before it changes
    anything (numba's own rule: "always copy the callee IR, it gets mutated"), so every call
    site still gets a fresh copy.  The inlined variables are then named from one function
    identity, with the scope's version suffixes keeping them distinct, as numba already does
    for the ``@overload`` implementations it inlines; the code is the same.  What numba's run
    leaves behind is kept too: the caller's flags end with ``enable_ssa`` off.
    """
    try:
        from numba.core import inline_closurecall as icc
    except ImportError:  # pragma: no cover
        return False
    worker = getattr(icc, "InlineWorker", None)
    if worker is None or getattr(worker, "_palpate_inline_cache", False):
        return worker is not None
    try:
        inline_src = inspect.getsource(worker.inline_function)
        ir_src = inspect.getsource(worker.inline_ir)
        untyped_src = inspect.getsource(worker.run_untyped_passes)
    except (OSError, TypeError):  # pragma: no cover
        return False
    if not ("callee_ir = self.run_untyped_passes(function)" in inline_src
            and "return self.inline_ir(caller_ir, block, i, callee_ir, freevars," in inline_src
            and "callee_ir = copy_ir(callee_ir)" in ir_src
            and ir_src.index("callee_ir = copy_ir(callee_ir)") < ir_src.index("callee_blocks =")
            and "state.flags.enable_ssa = enable_ssa" in untyped_src):  # pragma: no cover
        return False
    original = worker.inline_function
    cache: dict = {}

    def inline_function(self, caller_ir, block, i, function, arg_typs=None):
        try:
            flags = self.flags.copy()
            flags.enable_ssa = False  # (what run_untyped_passes sets before it runs)
            key = (function, self.typingctx, self.targetctx, flags,
                   tuple(sorted(self.locals.items())))
            callee_ir = cache.get(key)
        except (AttributeError, TypeError):  # no flags or locals, unhashable locals
            return original(self, caller_ir, block, i, function, arg_typs)
        if callee_ir is None:
            callee_ir = cache[key] = self.run_untyped_passes(function)
        else:
            self.flags.enable_ssa = False  # as numba's run leaves the caller's flags
        return self.inline_ir(caller_ir, block, i, callee_ir, function.__code__.co_freevars,
                              arg_typs=arg_typs)

    return _replace(worker, "_palpate_inline_cache", inline_function=inline_function,
                    _palpate_original_inline_function=original,
                    _palpate_inline_ir_cache=cache)


class _SecondCopySkipped:
    """Stand-in for the ``copy`` module in ``numba.core.inline_closurecall`` (the module's only
    use of it is ``copy.deepcopy`` in ``inline_ir``'s ``copy_ir``): while ``fresh`` is a dict,
    it records the blocks it copies and returns such a block itself when asked to copy it
    again (see :func:`install_inline_single_copy`)."""

    def __init__(self, module):
        self._module = module
        self.fresh = None

    def __getattr__(self, name):
        return getattr(self._module, name)

    def deepcopy(self, x, memo=None):
        fresh = self.fresh
        if fresh is not None and fresh.get(id(x)) is x:
            return x
        y = self._module.deepcopy(x, memo)
        if fresh is not None:
            fresh[id(y)] = y
        return y


def install_inline_single_copy() -> bool:
    """Copy an inlined function's IR once per call site instead of twice (idempotent).
    Returns True when installed.

    ``InlineWorker.inline_ir`` deep-copies the callee's blocks to mutate them, then deep-copies
    that copy again ("save an unmutated copy of the callee_ir to return") and returns it first
    of four values.  numba's two callers, ``InlineInlinables`` (through ``inline_function``)
    and ``InlineOverloads``, both discard that value (``_, _, _, new_blocks = ...``), so the
    second copy, ~6 % of a first run's Python time, is work thrown away.  When ``inline_ir`` is
    called from one of those two places, the replacement skips it: ``copy_ir`` asked to copy a
    block it has just copied returns that block.  The inlined blocks and everything else
    ``inline_ir`` does are numba's; only the discarded first value then shares the mutated
    blocks.  Any other caller gets numba's two copies.
    """
    import sys

    try:
        import copy as copy_module

        from numba.core import inline_closurecall as icc
        from numba.core import typed_passes, untyped_passes
    except ImportError:  # pragma: no cover
        return False
    worker = getattr(icc, "InlineWorker", None)
    if worker is None or getattr(worker, "_palpate_inline_single_copy", False):
        return worker is not None
    try:
        ir_src = inspect.getsource(worker.inline_ir)
        module_src = inspect.getsource(icc)
        untyped_caller = untyped_passes.InlineInlinables._do_work
        typed_caller = typed_passes.InlineOverloads._run_inliner
        untyped_src = inspect.getsource(untyped_caller)
        typed_src = inspect.getsource(typed_caller)
        numba_inline_function = getattr(worker, "_palpate_original_inline_function",
                                        worker.inline_function)
        inline_function_src = inspect.getsource(numba_inline_function)
    except (AttributeError, OSError, TypeError):  # pragma: no cover
        return False
    discarded = re.compile(r"_, _, _, new_blocks = \\?\s*inline_worker\.inline_(ir|function)\(")
    if not (icc.copy is copy_module
            and module_src.count("copy.deepcopy(") == 1
            and "new_block = copy.deepcopy(the_ir.blocks[block_label])" in ir_src
            and "callee_ir_original = copy_ir(callee_ir)" in ir_src
            and "return callee_ir_original, callee_blocks, var_dict, new_blocks" in ir_src
            and "return self.inline_ir(caller_ir, block, i, callee_ir, freevars," in
            inline_function_src
            and discarded.search(untyped_src) and discarded.search(typed_src)):
        return False  # pragma: no cover - another numba
    callers = {untyped_caller.__code__, typed_caller.__code__}
    # inline_function (numba's, or the inline cache's) passes its caller's call through
    forwarders = {numba_inline_function.__code__}
    original = worker.inline_ir
    stand_in = _SecondCopySkipped(copy_module)
    icc.copy = stand_in

    def inline_ir(self, caller_ir, block, i, callee_ir, callee_freevars, arg_typs=None):
        frame = sys._getframe(1)
        if frame.f_code in forwarders or frame.f_code is worker.inline_function.__code__:
            frame = frame.f_back
        if frame is None or frame.f_code not in callers:
            return original(self, caller_ir, block, i, callee_ir, callee_freevars, arg_typs)
        outer, stand_in.fresh = stand_in.fresh, {}
        try:
            return original(self, caller_ir, block, i, callee_ir, callee_freevars, arg_typs)
        finally:
            stand_in.fresh = outer

    return _replace(worker, "_palpate_inline_single_copy", inline_ir=inline_ir,
                    _palpate_original_inline_ir=original)


def _live_map_bitsets(cfg, blocks, var_use_map, var_def_map):
    """numba's ``analysis.compute_live_map`` with each set of variable names held as the bits
    of an integer (see :func:`install_live_map`): the same two fixed points, over the same
    blocks and edges, and the same result (a new set of names per block)."""
    topo_order = cfg.topo_order()
    index: dict = {}
    names: list = []

    def bits(vars_):
        b = 0
        for name in vars_:
            i = index.get(name)
            if i is None:
                i = index[name] = len(names)
                names.append(name)
            b |= 1 << i
        return b

    # variable definitions reachable at the entry of each block (numba's def_reach)
    seen = {off: bits(var_def_map[off]) | bits(var_use_map[off]) for off in topo_order}
    succs = {off: [out for out, _ in cfg.successors(off)] for off in topo_order}
    reach: dict = {}
    changed = True
    while changed:
        changed = False
        for off in topo_order:
            r = reach.get(off, 0)
            r2 = r | seen[off]
            if r2 != r:
                reach[off] = r2
                changed = True
            for out in succs[off]:
                o = reach.get(out, 0)
                if o | r2 != o:
                    reach[out] = o | r2
                    changed = True
    # variables live at the entry of each block: uses pushed backwards to where they are
    # reachable and not defined (numba's liveness)
    live = {off: bits(var_use_map[off]) for off in blocks.keys()}
    preds = {off: [inc for inc, _ in cfg.predecessors(off)] for off in topo_order}
    defs = {}
    for off in topo_order:
        for inc in preds[off]:
            if inc not in defs:
                defs[inc] = bits(var_def_map[inc])
    changed = True
    while changed:
        changed = False
        for off in reversed(topo_order):
            for inc in preds[off]:
                have = live[inc]
                now = have | (live[off] & reach.get(inc, 0) & ~defs[inc])
                if now != have:
                    live[inc] = now
                    changed = True
    # bit i of an integer is byte i of its reversed binary digits, 0 or 1 after the table
    return {off: set(compress(names, bin(b)[:1:-1].encode().translate(_DIGIT_VALUES)))
            for off, b in live.items()}


_DIGIT_VALUES = bytes.maketrans(b"01", b"\x00\x01")


def install_live_map() -> bool:
    """Compute numba's live-variable map with integers as bit sets (idempotent).  Returns True
    when installed.

    ``numba.core.analysis.compute_live_map`` (called by the post-processor that places
    variable deletions, after every pass that changes the IR) finds the variables live at each
    block's entry with two fixed points over sets of names.  Its first one, the definitions
    reachable at each block, grows towards every variable of the function and is copied along
    every edge: for the closed-loop kernel (~4000 variables, ~100 blocks) about a tenth of its
    compiling time.  The replacement runs the same two fixed points over the same blocks, edges
    and visiting order, with each set as the bits of a Python integer (variable i is bit i), so
    a union is one integer operation, and returns the same sets of names (least fixed points of
    the same equations: ``tests/core/test_numba_fastpaths.py`` compares every call of a real
    kernel's compilation with numba's own result).
    """
    try:
        from numba.core import analysis
    except ImportError:  # pragma: no cover
        return False
    if getattr(analysis, "_palpate_live_map", False):
        return True
    original = getattr(analysis, "compute_live_map", None)
    try:
        src = inspect.getsource(original)
    except (OSError, TypeError):  # pragma: no cover
        return False
    compact = "".join(src.split())
    if not all("".join(line.split()) in compact for line in (
            "used_or_defined = var_def_map[offset] | var_use_map[offset]",
            "dct[offset] |= used_or_defined",
            "for out_blk, _ in cfg.successors(offset):",
            "dct[out_blk] |= dct[offset]",
            "for inc_blk, _data in cfg.predecessors(offset):",
            "reachable = live_vars & def_reach_map[inc_blk]",
            "dct[inc_blk] |= reachable - var_def_map[inc_blk]",
            "live_map[offset] = set(var_use_map[offset])",
            "fix_point(def_reach, def_reach_map)",
            "fix_point(liveness, live_map)",
            "return live_map")):
        return False  # pragma: no cover - another numba
    return _replace(analysis, "_palpate_live_map", compute_live_map=_live_map_bitsets,
                    _palpate_original_compute_live_map=original)


def install_abi_size_memo() -> bool:
    """Remember the ABI size and alignment of an LLVM type for numba's target context
    (idempotent).  Returns True when installed.

    ``BaseContext.get_abi_sizeof`` asks llvmlite, which builds a module declaring a global of
    the type, prints it and parses it with LLVM for every question (~0.18 ms each).  The
    lowering of one kernel asks ~320 times, mostly for the same few array structures (to
    size the debug information of each local variable, even when there is none).  The memo
    keeps the answer per target data layout and type text.  A type that names another
    (``%"..."``: an identified structure, whose body the text does not show) is always
    asked again.
    """
    try:
        from numba.core import base
    except ImportError:  # pragma: no cover
        return False
    cls = base.BaseContext
    if getattr(cls, "_palpate_abi_size_memo", False):
        return True
    try:
        size_src = inspect.getsource(cls.get_abi_sizeof)
        align_src = inspect.getsource(cls.get_abi_alignment)
    except (AttributeError, OSError, TypeError):  # pragma: no cover
        return False
    if not ("return ty.get_abi_size(self.target_data)" in size_src
            and "return ty.get_abi_alignment(self.target_data)" in align_src):
        return False  # pragma: no cover - another numba
    original_size, original_alignment = cls.get_abi_sizeof, cls.get_abi_alignment

    def memoised(original, what):
        def query(self, ty):
            text = str(ty)
            if "%" in text:
                return original(self, ty)
            target_data = self.target_data
            memo = self.__dict__.get("_palpate_abi_memo")
            if memo is None or memo[0] is not target_data:
                memo = self.__dict__["_palpate_abi_memo"] = (target_data, {})
            key = (what, type(ty), text)
            value = memo[1].get(key)
            if value is None:
                value = memo[1][key] = original(self, ty)
            return value
        query.__doc__ = original.__doc__
        return query

    return _replace(cls, "_palpate_abi_size_memo",
                    get_abi_sizeof=memoised(original_size, "size"),
                    get_abi_alignment=memoised(original_alignment, "alignment"),
                    _palpate_original_abi=(original_size, original_alignment))


def install_pass_dependencies_memo() -> bool:
    """Compute the dependencies of a numba pass pipeline once per sequence of passes
    (idempotent).  Returns True when installed.

    numba builds a new ``PassManager`` for each function it compiles (and for each
    ``inline="always"`` function it inlines), and ``finalize()`` runs ``dependency_analysis``:
    for each pass, the transitive closure of the passes it requires, walked recursively
    without a memo (~0.1 s of a first run).  The result depends only on the pass classes,
    whose ``get_analysis_usage`` declares the requirements, so it is kept per tuple of pass
    classes; each pipeline receives its own copy of the sets.
    """
    try:
        from numba.core import compiler_machinery
    except ImportError:  # pragma: no cover
        return False
    cls = getattr(compiler_machinery, "PassManager", None)
    if cls is None or getattr(cls, "_palpate_pass_memo", False):
        return cls is not None
    try:
        src = inspect.getsource(cls.dependency_analysis)
    except (AttributeError, OSError, TypeError):  # pragma: no cover
        return False
    if not ("for (pss, _) in self.passes:" in src
            and "x.get_analysis_usage(au)" in src and "return dep_chain" in src):
        return False  # pragma: no cover - another numba
    original = cls.dependency_analysis
    memo: dict = {}

    def dependency_analysis(self):
        try:
            key = tuple(pss for pss, _ in self.passes)
            chain = memo.get(key)
        except TypeError:  # an unhashable pass
            return original(self)
        if chain is None:
            chain = memo[key] = {k: frozenset(v) for k, v in original(self).items()}
        return {k: set(v) for k, v in chain.items()}

    return _replace(cls, "_palpate_pass_memo", dependency_analysis=dependency_analysis,
                    _palpate_original_dependency_analysis=original)


#: numba versions (major, minor) whose modules were checked for what
#: :func:`install_light_cache_load` relies on (``tests/core/test_numba_fastpaths.py`` checks it
#: again on the numba installed).
LIGHT_CACHE_LOAD_VERSIONS = ((0, 68),)


def install_light_cache_load() -> bool:
    """Load a cached function without first refreshing numba's compiler registries
    (idempotent).  Returns True when installed.

    ``numba.core.caching.Cache.load_overload`` refreshes the target context before it loads a
    function from numba's cache.  The first refresh of a process imports the ~25 modules that
    implement numba's lowering (``numba.np.arraymath``, the random generators, sets, typed
    containers...) and installs their registries in the target and typing contexts: ~0.3 s,
    about a third of a warm ``palpate simulate``.  Loading machine code needs two things of
    it: the runtime (NRT) initialised, and the symbols that a module registers with LLVM when
    it is imported, which in numba is only ``numba.cpython.hashing`` (the hash secret of
    string hashing; the C helpers and math functions are registered when the context is
    created).  The replacement does those two and loads; nothing is compiled, so the registries
    are not needed.  When a function is compiled later in the process, numba's compiler
    refreshes the contexts itself before typing (``compiler.compile_extra``).

    Installed for the numba versions of :data:`LIGHT_CACHE_LOAD_VERSIONS` only (the test
    scans the whole numba package for modules that register symbols when imported), and only
    for numba's CPU context class.
    """
    try:
        import numba
        from numba.core import caching, cpu
    except ImportError:  # pragma: no cover
        return False
    cls = caching.Cache
    if getattr(cls, "_palpate_light_load", False):
        return True
    try:
        version = tuple(int(x) for x in numba.__version__.split(".")[:2])
        load_src = inspect.getsource(cls.load_overload)
        registries_src = inspect.getsource(cpu.CPUContext.load_additional_registries)
    except (AttributeError, OSError, TypeError, ValueError):  # pragma: no cover
        return False
    if not (version in LIGHT_CACHE_LOAD_VERSIONS
            and "target_context.refresh()" in load_src
            and "return self._load_overload(sig, target_context)" in load_src
            and registries_src.lstrip().startswith("def load_additional_registries(self):")
            and "rtsys.initialize(self)" in registries_src):
        return False  # pragma: no cover - another numba
    original = cls.load_overload
    cpu_context = cpu.CPUContext
    # numba's own code of this method, not a subclass's or a target's
    registries = cpu_context.load_additional_registries

    def load_overload(self, sig, target_context):
        if not (isinstance(target_context, cpu_context)
                and type(target_context).load_additional_registries is registries):
            return original(self, sig, target_context)
        from numba.core.runtime import rtsys
        rtsys.initialize(target_context)
        import numba.cpython.hashing  # noqa: F401  (registers the hash secret's symbols)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    return _replace(cls, "_palpate_light_load", load_overload=load_overload,
                    _palpate_original_load_overload=original)


def _cython_blas_file_exists() -> bool:
    """Whether SciPy ships ``scipy.linalg.cython_blas`` (its extension module file), found
    without importing SciPy."""
    import importlib.machinery
    import importlib.util
    import os

    try:
        spec = importlib.util.find_spec("scipy")
    except (ImportError, ValueError):
        return False
    if spec is None or not spec.submodule_search_locations:
        return False
    for root in spec.submodule_search_locations:
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            if os.path.isfile(os.path.join(root, "linalg", "cython_blas" + suffix)):
                return True
    return False


class _AfterImport:
    """A one-shot ``sys.meta_path`` finder: when ``name`` is first imported, each of ``then``
    is called with the module right after the module's own code, before the import returns
    to its importer."""

    def __init__(self, name: str):
        self.name, self.then = name, []

    def find_spec(self, fullname, path=None, target=None):
        import importlib.util
        import sys

        if fullname != self.name:
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not self]
        spec = importlib.util.find_spec(fullname)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):  # pragma: no cover
            return spec
        exec_module = loader.exec_module

        def exec_then(module):
            exec_module(module)
            for then in self.then:
                then(module)

        loader.exec_module = exec_then  # (the loader of this one spec)
        return spec


def _when_imported(name: str, then) -> bool:
    """Call ``then(module)`` now if module ``name`` is imported (returning what it returns),
    else right after its first import (numba imports most of its compiler's modules only when
    it first compiles; True then)."""
    import sys

    module = sys.modules.get(name)
    if module is not None:
        return bool(then(module))
    hook = next((f for f in sys.meta_path if isinstance(f, _AfterImport) and f.name == name),
                None)
    if hook is None:
        hook = _AfterImport(name)
        sys.meta_path.insert(0, hook)
    hook.then.append(then)
    return True


def install_blas_probe() -> bool:
    """Let numba's import-time BLAS probe look for SciPy's BLAS module file instead of
    importing ``scipy.linalg`` (idempotent; only before numba has loaded ``numba.np.arraymath``).

    Loading numba's CPU target imports ``numba.np.arraymath``, which asks once, at import,
    whether a BLAS is there (``_HAVE_BLAS = _check_blas()``, used by ``np.dot``/``np.vdot``
    to choose between BLAS and a plain loop): ``ensure_blas()`` imports
    ``scipy.linalg.cython_blas``, i.e. all of ``scipy.linalg``, ~0.18 s of every palpate
    process, first or warm run, for kernels that never call BLAS.  The replacement answers that
    one question by finding the module's file, and hands every later call back to numba's own
    ``ensure_blas`` (which imports SciPy and checks its integer width) before any BLAS routine is
    compiled.  ``numba.np.linalg`` itself (~40 ms of imports) is not imported for it: the
    replacement is put in when something first imports that module (``numba.np.arraymath``
    does, while numba loads its registries to compile), so a warm run, which loads its kernels
    without those registries (:func:`install_light_cache_load`), never imports it.  Returns True
    when installed (or waiting for that import).
    """
    import sys

    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return False  # too late, or the import is already paid

    def patch(np_linalg) -> bool:
        original = getattr(np_linalg, "ensure_blas", None)
        if original is None or getattr(np_linalg, "_palpate_probe", False):  # pragma: no cover
            return False
        asked = []

        def ensure_blas():
            if asked:  # any later call (there is none in numba.np.arraymath today): numba's own
                return original()
            asked.append(True)
            np_linalg.ensure_blas = original  # later importers get numba's function
            if not _cython_blas_file_exists():
                return original()  # numba's own ImportError (or success, if the probe is wrong)
            return None

        return _replace(np_linalg, "_palpate_probe", ensure_blas=ensure_blas)

    return _when_imported("numba.np.linalg", patch)


def install() -> bool:
    """All thirteen installers; True when the other twelve are installed (the BLAS probe can
    only be installed before numba loads its CPU target, see :func:`install_blas_probe`).
    The two that change numba's inliner, and the BLAS probe, are installed when numba first
    imports the module concerned (as it starts compiling), so that a warm run, which compiles
    nothing, does not pay those imports (~40 ms each).

    ``PALPATE_NUMBA_FASTPATHS=0`` in the environment installs none (numba exactly as it is:
    for a before/after measurement, or to rule these paths out when chasing a numba problem).
    """
    import os

    if os.environ.get("PALPATE_NUMBA_FASTPATHS", "1") == "0":
        return False
    install_blas_probe()
    a = install_flags()
    b = install_scalar_operators()
    c = install_ssa()
    d = install_list_vars()
    e = install_bare_helpers()
    f = install_typing_memo()
    # (numba imports its inliner when it first compiles: a warm run never does)
    g = _when_imported("numba.core.inline_closurecall", lambda _: install_inline_cache())
    h = _when_imported("numba.core.inline_closurecall", lambda _: install_inline_single_copy())
    i = install_live_map()
    j = install_abi_size_memo()
    k = install_pass_dependencies_memo()
    m = install_light_cache_load()
    return a and b and c and d and e and f and g and h and i and j and k and m
