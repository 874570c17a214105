"""numba's typing paths made cheaper by palpate.core.numba_fastpaths give numba's own results."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from numba import njit
from numba.extending import overload
from numba.core import targetconfig, types
from numba.core.compiler import Flags
from numba.core.registry import cpu_target
from numba.core.typing import npydecl

import palpate.core.jit  # noqa: F401  (installs the replacement)
from palpate.core import numba_fastpaths


def _reference_values(flags):
    """numba's own definition: every option read through its property."""
    return {k: getattr(flags, k) for k in flags.options}


def _settings():
    """Flags with a few options set, some to their default value (still "set")."""
    yield Flags()
    for nrt, fm, bc in itertools.product((True, False), ({"nsz", "arcp"}, False), (None, False)):
        f = Flags()
        f.nrt = nrt
        f.fastmath = fm
        if bc is not None:
            f.boundscheck = bc
        f.no_cpython_wrapper = True
        yield f


def test_installed_on_this_numba():
    assert numba_fastpaths.install() is True
    assert targetconfig.TargetConfig._palpate_fast_values
    assert npydecl.NumpyRulesArrayOperator._palpate_scalar_decline


@pytest.mark.parametrize("i", range(9))
def test_values_and_hash_equal_numbas_definition(i):
    flags = list(_settings())[i]
    assert flags.values() == _reference_values(flags)
    assert list(flags.values()) == list(_reference_values(flags))  # same order of options
    assert hash(flags) == hash(tuple(sorted(_reference_values(flags))))


def test_equality_follows_the_values():
    a, b = Flags(), Flags()
    assert a == b
    b.boundscheck = False  # the default value, now set: values equal, so flags equal
    assert a == b
    b.nrt = True
    assert a != b and a.values() != b.values()
    c = b.copy()
    assert c == b and hash(c) == hash(b)
    c.nrt = False
    assert c != b


def test_a_subclass_overriding_an_option_keeps_numbas_values():
    class Odd(Flags):
        pass

    Odd.nrt = property(lambda self: "always")  # not numba's generated property
    odd = Odd()
    assert odd.values() == _reference_values(odd)
    assert odd.values()["nrt"] == "always"


def test_overload_typing_still_compiles_and_caches_implementations():
    # integer conversions, array subscripts and abs() all go through overload templates keyed
    # by the flags; fastmath on one function must not reuse the other's implementation wrongly
    def body(a, i):
        return abs(a[int(i)]) + a[0] * 0.5

    plain = njit(body)
    fast = njit(fastmath={"nsz", "arcp", "contract"})(body)
    a = np.array([-2.0, 3.0, -4.0])
    assert plain(a, 2.0) == fast(a, 2.0) == 4.0 + -1.0


def test_equality_against_numbas_definition_over_pairs():
    flags = list(_settings())
    for a, b in itertools.product(flags, flags):
        assert (a == b) == (_reference_values(a) == _reference_values(b))


def _operator_templates():
    for c in npydecl.NumpyRulesArrayOperator.__subclasses__():
        if getattr(c, "key", None) is not None:
            yield c


OPERANDS = [types.float64, types.int64, types.boolean, types.complex128,
            types.Optional(types.float64), types.Array(types.float64, 1, "C"),
            types.Array(types.int32, 2, "A"), types.Optional(types.Array(types.float64, 1, "C"))]


def test_operator_typing_equals_numbas_for_scalars_optionals_and_arrays():
    original = npydecl.NumpyRulesArrayOperator._palpate_original_generic
    ctx = cpu_target.typing_context
    checked = declined = 0
    for cls in _operator_templates():
        tmpl = cls(ctx)
        for a, b in itertools.product(OPERANDS, OPERANDS):
            try:
                want = repr(original(tmpl, (a, b), {}))
            except Exception as exc:  # numba's own typing error for this pair
                want = type(exc).__name__
            try:
                got = repr(tmpl.generic((a, b), {}))
            except Exception as exc:
                got = type(exc).__name__
            assert got == want, (cls.__name__, a, b)
            checked += 1
            declined += want == "None"
    assert checked > 300 and 0 < declined < checked


def test_scalar_and_array_arithmetic_still_compile():
    @njit
    def mixed(a, x):
        y = a * x + 1.0      # array * scalar: the ufunc path
        y += a               # in place
        return y, x * x - x / 2.0, -x  # scalars: numba's scalar templates

    a = np.arange(3.0)
    y, s, n = mixed(a, 3.0)
    np.testing.assert_array_equal(y, a * 3.0 + 1.0 + a)
    assert s == 7.5 and n == -3.0


def _ssa_text(blocks):
    return "\n".join(f"{label}:\n" + "\n".join(f"  {stmt}" for stmt in blk.body)
                     for label, blk in sorted(blocks.items()))


def _loops_and_branches(x, n):
    acc = 0.0
    k = 0
    for i in range(n):
        if x[i] > 0.0:
            acc += x[i]
            k += 1
        elif x[i] < -1.0:
            acc -= 1.0
        else:
            k -= 1
        while k > 3:
            k -= 2
            acc *= 0.5
    if k < 0:
        acc = -acc
    return acc, k


@pytest.mark.parametrize("name", ["local", "template", "deformation", "gauss_newton"])
def test_ssa_reconstruction_equals_numbas(name):
    import copy

    from numba.core import ssa
    from numba.core.compiler import run_frontend

    from palpate.core.detection.deformation import deformation_detector_process
    from palpate.core.estimation.recursive.gauss_newton import step_gauss_newton
    from palpate.core.simulation.closed_loop.template import run_block_template

    func = {"local": _loops_and_branches, "template": run_block_template,
            "deformation": deformation_detector_process.py_func,
            "gauss_newton": step_gauss_newton.py_func}[name]
    assert ssa._palpate_skip_blocks
    numbas_run_ssa = ssa._palpate_original[0]
    func_ir = run_frontend(func)
    a, b = copy.deepcopy(func_ir.blocks), copy.deepcopy(func_ir.blocks)
    want = numbas_run_ssa(a)  # numba's own: without the skip, every block visited
    got = ssa._run_ssa(b)
    assert _ssa_text(got) == _ssa_text(want)
    assert "phi" in _ssa_text(got)  # there were variables to fix



@pytest.mark.parametrize("name", ["local", "template", "deformation", "gauss_newton"])
def test_list_vars_equals_numbas(name, monkeypatch):
    """The same variables (the same objects, in the same order) as numba's own recursion, for
    every statement and expression of real kernels, before and after SSA."""
    from numba.core import ir, ssa
    from numba.core.compiler import run_frontend

    from palpate.core.detection.deformation import deformation_detector_process
    from palpate.core.estimation.recursive.gauss_newton import step_gauss_newton
    from palpate.core.simulation.closed_loop.template import run_block_template

    func = {"local": _loops_and_branches, "template": run_block_template,
            "deformation": deformation_detector_process.py_func,
            "gauss_newton": step_gauss_newton.py_func}[name]
    assert ir.Inst._palpate_list_vars
    func_ir = run_frontend(func)
    blocks = ssa._run_ssa(func_ir.blocks)
    insts = [stmt for blk in blocks.values() for stmt in blk.body]
    insts += [stmt.value for stmt in insts if isinstance(stmt, ir.Assign)
              and isinstance(stmt.value, ir.Expr)]
    got = [[id(v) for v in inst.list_vars()] for inst in insts]
    rec, stmt_lv, expr_lv = ir.Inst._palpate_original_list_vars
    with monkeypatch.context() as m:  # numba's own three methods, for the reference
        m.setattr(ir.Inst, "_rec_list_vars", rec)
        m.setattr(ir.Stmt, "list_vars", stmt_lv)
        m.setattr(ir.Expr, "list_vars", expr_lv)
        want = [[id(v) for v in inst.list_vars()] for inst in insts]
    assert ir.Stmt.list_vars is not stmt_lv  # reinstalled
    assert got == want
    assert sum(map(len, got)) > 2 * len(insts) // 3  # statements with variables were compared


BLAS_PROBE = """
import sys
import numpy as np
import palpate.core.jit  # installs the probe before numba loads its CPU target
from numba import njit

@njit
def plus(x):
    return x + 1.0

assert plus(1.0) == 2.0
import numba.np.arraymath as am
from numba.np import linalg as nl
print(int("scipy.linalg" in sys.modules), int(am._HAVE_BLAS), int(nl._palpate_probe))

@njit
def dot(a, b):
    return np.dot(a, b)

a = np.arange(5.0)
b = np.linspace(-1.0, 2.0, 5)
print(repr(float(dot(a, b))), repr(float(np.dot(a, b))), int("scipy.linalg" in sys.modules))
"""


def test_blas_probe_defers_scipy_and_keeps_numbas_blas(tmp_path):
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    out = subprocess.run([sys.executable, "-c", BLAS_PROBE], env=env, capture_output=True,
                         text=True, timeout=300, check=True).stdout.split("\n")
    loaded_at_start, have_blas, probe = out[0].split()
    assert (loaded_at_start, have_blas, probe) == ("0", "1", "1")  # no scipy.linalg import
    got, want, loaded_after = out[1].split()
    assert float(got) == pytest.approx(float(want), rel=1e-15)  # np.dot through BLAS
    assert loaded_after == "1"  # numba's own ensure_blas imported SciPy when BLAS was used
    import numba.np.arraymath as am
    assert am._HAVE_BLAS == numba_fastpaths._cython_blas_file_exists()


BARE = """
import sys
import numpy as np
from numba import njit
import palpate.core.jit  # noqa: F401  (installs the fast paths)
from palpate.core import numba_fastpaths as nf

nf.BARE_MODULES = ("palpate.", "__main__")

@njit(cache=True)
def helper(a, x):
    a[0] += x
    return a[0] * 2.0

@njit(cache=True)
def top(a, x):
    return helper(a, x) + 1.0

a = np.zeros(1)
print(top(a, 1.5), top(a, 0.5))  # 4.0 5.0
sig = next(iter(top.overloads))
hkey = next(iter(helper.overloads), None)
print(top._cache_hits.get(sig, 0), len(helper.overloads),
      int(hkey is not None and hkey in helper.__dict__.get("_palpate_bare", ())))
if sys.argv[1] == "python-call":
    print(helper(a, 1.0), len(nf.rewrapped), len(helper.__dict__.get("_palpate_bare", ())))
elif sys.argv[1] == "compile-result":
    from numba.core import types
    cres = helper.get_compile_result(types.float64(types.float64[::1], types.float64))
    print(int(cres.library.get_pointer_to_function(cres.fndesc.llvm_cfunc_wrapper_name) != 0),
          len(nf.rewrapped))
"""


def _bare(tmp_path, mode):
    import os
    import subprocess
    import sys

    script = tmp_path / "bare_probe.py"
    script.write_text(BARE)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    res = subprocess.run([sys.executable, str(script), mode], env=env, capture_output=True,
                         text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    return [line.split() for line in res.stdout.strip().split("\n")]


def test_a_helper_compiled_for_a_kernel_is_bare_and_not_cached(tmp_path):
    out = _bare(tmp_path, "plain")
    assert out[0] == ["4.0", "5.0"]
    assert out[1] == ["0", "1", "1"]  # top compiled; helper compiled once, bare
    index = {p.name for p in (tmp_path / "cache").rglob("*.nbi")}
    assert any(n.startswith("bare_probe.top") for n in index)
    helper_entries = list((tmp_path / "cache").rglob("bare_probe.helper*.nbc"))
    assert helper_entries == []  # a bare result is not saved
    out = _bare(tmp_path, "plain")  # a second process: top from the cache, helper not needed
    assert out[0] == ["4.0", "5.0"]
    assert out[1] == ["1", "0", "0"]


def test_python_calling_a_bare_helper_compiles_it_with_its_wrappers(tmp_path):
    out = _bare(tmp_path, "python-call")
    assert out[1] == ["0", "1", "1"]
    assert out[2] == ["6.0", "1", "0"]  # (a[0] = 2.0 + 1.0) * 2: the wrapped compile ran


def test_a_compile_result_of_a_bare_helper_has_its_cfunc_wrapper(tmp_path):
    out = _bare(tmp_path, "compile-result")
    assert out[2] == ["1", "1"]


def test_the_fast_paths_leave_a_runs_signals_bit_for_bit(tmp_path):
    """A clay-6.2 run (the loop, the estimator and the deformation detector, with bare helpers,
    memo-typed calls and cached inline IR) logs the same signals as with numba's own paths
    (PALPATE_NUMBA_FASTPATHS=0), bit for bit."""
    import os
    import subprocess
    import sys

    import pyarrow.parquet as pq

    tables = {}
    for flag in ("1", "0"):
        out = tmp_path / f"run{flag}.parquet"
        env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / f"cache{flag}"),
                   PALPATE_NUMBA_FASTPATHS=flag)
        subprocess.run([sys.executable, "-m", "palpate", "simulate", "clay-6.2", "-o", str(out),
                        "--no-progress", "--set", "simulation.steps=20000"], env=env,
                       check=True, timeout=600, capture_output=True)
        tables[flag] = pq.read_table(out)
    assert tables["1"].column_names == tables["0"].column_names
    for name in tables["1"].column_names:
        a = tables["1"].column(name).to_numpy()
        b = tables["0"].column(name).to_numpy()
        np.testing.assert_array_equal(a, b, err_msg=name)


def test_typing_memo_answers_as_numba_and_replays_the_implementation():
    """A repeated resolution gives numba's own signature and leaves the same implementation
    keys behind, for builtin templates and for an @overload one, under a compile's flags."""
    import math
    import operator

    from numba.core import targetconfig
    from numba.core.types import functions

    assert functions.BaseFunction._palpate_typing_memo
    original = functions.BaseFunction._palpate_original_get_call_type
    ctx = cpu_target.typing_context
    ctx.refresh()
    f8, arr = types.float64, types.Array(types.float64, 1, "C")
    cases = [(operator.mul, (f8, f8)), (operator.getitem, (arr, types.intp)),
             (operator.setitem, (arr, types.intp, f8)), (math.exp, (f8,)),
             (operator.add, (types.int64, f8))]
    for flags_fm in (False, {"nsz", "arcp"}):
        flags = Flags()
        flags.fastmath = flags_fm
        with targetconfig.ConfigStack().enter(flags):
            for fn, args in cases:
                fnty = ctx.resolve_value_type(fn)
                want = original(fnty, ctx, args, {})
                want_key = fnty._impl_keys[want.args]
                first = fnty.get_call_type(ctx, args, {})
                fnty._impl_keys.pop(first.args)  # forgotten: the hit must put it back
                again = fnty.get_call_type(ctx, args, {})
                assert want == first == again
                assert fnty._impl_keys[again.args] is want_key
    # an argument type no template accepts still fails the way numba fails
    fnty = ctx.resolve_value_type(math.exp)
    with pytest.raises(Exception):
        fnty.get_call_type(ctx, (types.unicode_type,), {})


def test_overloads_under_two_fastmath_settings_in_one_process():
    """An @overload implementation is compiled per flags (fastmath is inherited); the memo
    must hand each caller its own, so a kernel without fastmath keeps IEEE results."""
    @njit(fastmath=False)
    def plain(a):
        s = 0.0
        for i in range(a.shape[0]):
            s += a[i] * 1.0000001
        return s

    @njit(fastmath={"reassoc", "contract", "nsz", "arcp"})
    def fast(a):
        s = 0.0
        for i in range(a.shape[0]):
            s += a[i] * 1.0000001
        return s

    a = np.random.default_rng(3).standard_normal(10_001)
    fast(a)
    s = 0.0
    for x in a.tolist():  # the IEEE order of operations
        s += x * 1.0000001
    assert plain(a) == s


@njit(inline="always")
def _inl_clip(x, lo, hi):
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(inline="always")
def _inl_poly(x, a, b):
    y = a * x
    for _ in range(3):
        y = y * x + b
    return _inl_clip(y, -10.0, 10.0)


def _many_sites(x):
    s = 0.0
    for i in range(x.shape[0]):
        s += _inl_poly(x[i], 1.5, -0.25) - _inl_poly(-x[i], 0.5, 0.125)
        s = _inl_clip(s, -1e3, 1e3) + _inl_poly(s * 1e-3, 2.0, 1.0)
    return s


def test_inline_cache_builds_each_callee_once_and_keeps_the_results(tmp_path):
    """Six call sites of two inline="always" helpers (one calling the other): the untyped IR is
    built once per helper, and the compiled function returns what numba's own inlining gives
    (the same function compiled with the cache bypassed) and what Python gives."""
    from numba.core import inline_closurecall as icc

    worker = icc.InlineWorker
    assert worker._palpate_inline_cache
    runs = []
    real = worker.run_untyped_passes

    def counted(self, func, enable_ssa=False):
        runs.append(func.__name__)
        return real(self, func, enable_ssa)

    x = np.random.default_rng(5).standard_normal(257)
    worker.run_untyped_passes = counted
    try:
        cached = njit(_many_sites)(x)
    finally:
        worker.run_untyped_passes = real
    assert sorted(set(runs)) == ["_inl_clip", "_inl_poly"] and len(runs) <= 3
    patched = worker.__dict__["inline_function"]
    worker.inline_function = worker._palpate_original_inline_function  # numba's own
    try:
        plain = njit(_many_sites)(x)
    finally:
        worker.inline_function = patched
    assert cached == plain == _many_sites(x)


def _clip_and_square(x):
    return _inl_clip(x * x, 0.0, 2.0)


def _ramp(x):  # given an inline="always" @overload below (numba's typed inlining pass)
    raise NotImplementedError


@overload(_ramp, inline="always")
def _ramp_impl(x):
    def impl(x):
        if x < 0.0:
            return 0.0
        if x > 1.0:
            return 1.0
        return x
    return impl


def _ramps(x):
    s = 0.0
    for i in range(x.shape[0]):
        s += _ramp(x[i]) * _ramp(1.0 - x[i])
    return s


def _count_block_copies(monkeypatch):
    """Count the deep copies ``inline_ir``'s ``copy_ir`` makes (through the stand-in for its
    ``copy`` module)."""
    import copy
    from types import SimpleNamespace

    from numba.core import inline_closurecall as icc

    copies = []

    def deepcopy(x, memo=None):
        copies.append(type(x).__name__)
        return copy.deepcopy(x, memo)

    monkeypatch.setattr(icc.copy, "_module", SimpleNamespace(deepcopy=deepcopy))
    return copies


def test_inlining_copies_each_callee_block_once_per_site(monkeypatch):
    """numba's inliner deep-copies the callee's blocks twice per call site and its callers
    discard the second copy: with the fast path each block is copied once, and the function
    compiled returns what numba's two-copy inlining gives and what Python gives."""
    from numba.core import inline_closurecall as icc

    worker = icc.InlineWorker
    assert worker._palpate_inline_single_copy
    copies = _count_block_copies(monkeypatch)
    x = np.random.default_rng(11).standard_normal(129)
    patched = worker.__dict__["inline_ir"]
    for func in (_many_sites, _ramps):  # inline="always" njit helpers, an @overload
        copies.clear()
        single = njit(func)(x)
        n_single = len(copies)
        copies.clear()
        monkeypatch.setattr(worker, "inline_ir", worker._palpate_original_inline_ir)  # numba's
        double = njit(func)(x)
        monkeypatch.setattr(worker, "inline_ir", patched)
        assert set(copies) == {"Block"} and n_single > 0 and len(copies) == 2 * n_single
        expected = _many_sites(x) if func is _many_sites else sum(
            min(max(v, 0.0), 1.0) * min(max(1.0 - v, 0.0), 1.0) for v in x.tolist())
        assert single == double == expected


def test_inline_ir_called_from_elsewhere_keeps_numbas_unmutated_copy():
    """A caller other than numba's two inlining passes gets numba's ``inline_ir``: the first
    value returned is an unmutated copy of the callee (its own labels, its own blocks)."""
    from numba.core import ir
    from numba.core import inline_closurecall as icc
    from numba.core.compiler import run_frontend

    caller_ir = run_frontend(_clip_and_square)
    sites = [(block, i) for block in caller_ir.blocks.values()
             for i, stmt in enumerate(block.body)
             if isinstance(stmt, ir.Assign) and isinstance(stmt.value, ir.Expr)
             and stmt.value.op == "call"]
    assert len(sites) == 1
    callee_ir = run_frontend(_inl_clip.py_func)
    labels = sorted(callee_ir.blocks)
    original, callee_blocks, _, new_blocks = icc.InlineWorker().inline_ir(
        caller_ir, *sites[0], callee_ir, ())
    assert sorted(original.blocks) == labels  # not relabelled: the copy made before mutation
    assert not {id(b) for b in original.blocks.values()} & {id(b) for b in callee_blocks.values()}
    assert {id(b) for _, b in new_blocks} >= {id(b) for b in callee_blocks.values()}


def test_live_map_equals_numbas_on_every_call_of_a_kernels_compilation(monkeypatch):
    """Each live-variable map computed while compiling a real kernel (the deformation
    detector, with everything it inlines) and a local function equals numba's own (the same
    blocks, the same sets of names)."""
    from numba.core import analysis

    from palpate.core.detection.deformation import deformation_detector_process

    assert analysis._palpate_live_map
    numbas = analysis._palpate_original_compute_live_map
    ours = analysis.compute_live_map
    compared = []

    def both(cfg, blocks, var_use_map, var_def_map):
        got = ours(cfg, blocks, var_use_map, var_def_map)
        want = numbas(cfg, blocks, var_use_map, var_def_map)
        assert got == want
        compared.append(sum(map(len, got.values())))
        return got

    monkeypatch.setattr(analysis, "compute_live_map", both)
    x = np.random.default_rng(2).standard_normal(64)
    assert njit(_loops_and_branches)(x, 5) == _loops_and_branches(x, 5)
    vector, matrix = types.float64[::1], types.float64[:, ::1]
    njit(deformation_detector_process.py_func).compile((vector,) * 8 + (matrix,))
    assert len(compared) > 20 and sum(compared) > 1000


def test_abi_size_memo_answers_as_llvm_does():
    """The remembered ABI sizes and alignments of the value types of scalars, arrays, tuples,
    records and optionals are LLVM's; a named structure is asked again each time."""
    from llvmlite import ir as llvm_ir
    from numba.np import numpy_support

    ctx = cpu_target.target_context
    assert ctx._palpate_abi_size_memo
    size, alignment = type(ctx)._palpate_original_abi
    record = np.dtype([("a", np.float64), ("b", np.int8), ("c", np.complex128)])
    numba_types = [types.float64, types.int8, types.boolean, types.complex128,
                   types.float64[::1], types.float64[:, ::1], types.int32[:, :, :],
                   types.UniTuple(types.float64, 3), types.Tuple((types.int8, types.float64)),
                   types.optional(types.float64), numpy_support.from_dtype(record),
                   numpy_support.from_dtype(record)[::1]]
    for _ in range(2):  # the second round from the memo
        for ty in numba_types:
            lt = ctx.get_value_type(ty)
            assert ctx.get_abi_sizeof(lt) == size(ctx, lt) > 0
            assert ctx.get_abi_alignment(lt) == alignment(ctx, lt) > 0
    named = llvm_ir.global_context.get_identified_type("palpate_test_named")
    if named.is_opaque:
        named.set_body(llvm_ir.DoubleType(), llvm_ir.IntType(8))
    assert ctx.get_abi_sizeof(named) == 16 == size(ctx, named)
    memo = ctx.__dict__["_palpate_abi_memo"][1]
    assert not any("palpate_test_named" in key[2] for key in memo)


def test_pass_dependencies_memo_equals_numbas_for_the_default_pipelines():
    """The remembered dependencies of numba's nopython and object-mode pipelines equal numba's
    own analysis, and each pipeline gets sets of its own."""
    from numba.core import compiler, compiler_machinery
    from numba.core.compiler import DefaultPassBuilder

    cls = compiler_machinery.PassManager
    assert cls._palpate_pass_memo
    numbas = cls._palpate_original_dependency_analysis
    state = compiler.StateDict()
    state.flags = Flags()
    state.func_ir = None
    for build in (DefaultPassBuilder.define_nopython_pipeline,
                  DefaultPassBuilder.define_objectmode_pipeline):
        first, second = build(state), build(state)  # (finalized: the memo was used)
        want = numbas(first)
        assert first.dependency_analysis() == want == second.dependency_analysis()
        assert any(want.values())  # some pass requires another
        got = first.dependency_analysis()
        next(v for v in got.values() if v).clear()
        assert second.dependency_analysis() == want


LIGHT_LOAD = """
import math
import sys
import numpy as np
from numba import njit
import palpate.core.jit  # noqa: F401  (installs the fast paths, unless switched off)

@njit(cache=True)
def mixed(n):
    a = np.empty(n)  # the runtime (NRT)
    for i in range(n):
        a[i] = math.exp(-0.1 * i) + math.cos(i)
    names = {"stiffness": 1.0, "damping": 2.0, "exponent": 3.0}  # string hashing
    m = np.array([[4.0, 1.0], [1.0, 3.0]])
    x = np.linalg.solve(m, a[:2])  # LAPACK through SciPy
    np.random.seed(7)
    return a.sum() + names["damping"] * x[0] + x[1] + np.random.normal()

value = mixed(50)
# two of the modules numba's refresh imports that this function's code does not need
refreshed = {"numba.cpython.setobj", "numba.np.random.generator_methods"} <= set(sys.modules)
print(repr(value), len(mixed.stats.cache_hits), int(refreshed))
"""


def _light(tmp_path, fastpaths):
    import os
    import subprocess
    import sys

    script = tmp_path / "light_probe.py"
    script.write_text(LIGHT_LOAD)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PALPATE_NUMBA_FASTPATHS=fastpaths)
    res = subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                         text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout.split()


@pytest.mark.skipif(not numba_fastpaths.install_light_cache_load(),
                    reason="numba version not checked for the light cache load")
def test_a_cached_function_loads_without_the_registries_and_gives_numbas_result(tmp_path):
    """A function using the runtime, libm, string hashing, LAPACK and the random generator is
    compiled into the cache, then loaded by a second process without numba's registries
    (their modules are never imported) and gives the value it gave when compiled, and what
    numba's own loading gives."""
    compiled, hits, imported = _light(tmp_path, "1")
    assert (hits, imported) == ("0", "1")  # compiled: the compiler refreshed the registries
    light = _light(tmp_path, "1")
    assert light == [compiled, "1", "0"]  # loaded; the registries' modules not imported
    assert _light(tmp_path, "0") == [compiled, "1", "1"]  # numba's refresh imports them


def test_only_known_numba_modules_register_symbols_with_llvm():
    """What the light cache load relies on: in the numba installed, the modules that register
    symbols with LLVM are those that do it when numba or its CPU context starts, when the
    runtime is initialised (both done before a load) or when threads are launched, and
    ``numba.cpython.hashing``, which the light load imports."""
    import pathlib

    import numba

    if not numba_fastpaths.install_light_cache_load():
        pytest.skip("numba version not checked for the light cache load")
    root = pathlib.Path(numba.__file__).parent
    registering = {str(p.relative_to(root)) for p in root.rglob("*.py")
                   if "tests" not in p.parts
                   and ("add_symbol" in (text := p.read_text(errors="replace"))
                        or "load_library_permanently" in text)}
    assert registering == {"__init__.py", "core/base.py", "core/cpu.py", "core/externals.py",
                           "core/runtime/nrt.py", "cpython/hashing.py",
                           "misc/numba_sysinfo.py", "np/ufunc/parallel.py"}
