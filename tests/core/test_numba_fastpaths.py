"""numba's paths made cheaper by palpate.core.numba_fastpaths give numba's own results, and only
within palpate's own compilations: numba outside them is numba as installed."""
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

import palpate.core.jit  # noqa: F401
from palpate.core import numba_fastpaths

pytestmark = pytest.mark.skipif(not numba_fastpaths.status()[0],
                                reason=numba_fastpaths.status_line())


@pytest.fixture(autouse=True)
def fast(request):
    """Each test within palpate's compile scope, the fast paths in place (except those marked
    ``outside``)."""
    if getattr(request.function, "outside", False):
        yield
        return
    with numba_fastpaths.compiling():
        yield


def outside(test):
    """A test run outside the scope (it enters it itself)."""
    test.outside = True
    return test


def numbas(owner, name):
    """numba's own ``owner.name``, as it was before the scope put a replacement in place."""
    return next(old for o, n, old in numba_fastpaths._undo if o is owner and n == name)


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
    assert numba_fastpaths.active() == [name for name, _ in numba_fastpaths._BUILDERS]
    assert targetconfig.TargetConfig.values is not numbas(targetconfig.TargetConfig, "values")
    assert (npydecl.NumpyRulesArrayOperator.generic
            is not numbas(npydecl.NumpyRulesArrayOperator, "generic"))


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
    original = numbas(npydecl.NumpyRulesArrayOperator, "generic")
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
    numbas_run_ssa = numbas(ssa, "_run_ssa")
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
    func_ir = run_frontend(func)
    blocks = ssa._run_ssa(func_ir.blocks)
    insts = [stmt for blk in blocks.values() for stmt in blk.body]
    insts += [stmt.value for stmt in insts if isinstance(stmt, ir.Assign)
              and isinstance(stmt.value, ir.Expr)]
    got = [[id(v) for v in inst.list_vars()] for inst in insts]
    rec, stmt_lv, expr_lv = (numbas(ir.Inst, "_rec_list_vars"), numbas(ir.Stmt, "list_vars"),
                             numbas(ir.Expr, "list_vars"))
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
from numba import njit
import palpate.core.jit  # noqa: F401
from palpate.core.numba_fastpaths import compiling

@njit
def plus(x):
    return x + 1.0

assert "numba.np.linalg" not in sys.modules
with compiling():  # palpate's scope: numba loads its CPU target's registries within it
    assert plus(1.0) == 2.0
import numba.np.arraymath as am
from numba.np import linalg as nl
print(int("scipy.linalg" in sys.modules), int(am._HAVE_BLAS),
      int(nl.ensure_blas.__qualname__ == "ensure_blas"))  # numba's own again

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
    loaded_at_start, have_blas, own = out[0].split()
    assert (loaded_at_start, have_blas, own) == ("0", "1", "1")  # no scipy.linalg import
    got, want, loaded_after = out[1].split()
    assert float(got) == pytest.approx(float(want), rel=1e-15)  # np.dot through BLAS
    assert loaded_after == "1"  # numba's own ensure_blas imported SciPy when BLAS was used
    import numba.np.arraymath as am
    assert am._HAVE_BLAS == numba_fastpaths._cython_blas_file_exists()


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


def test_inline_always_helpers_and_overloads_compile_to_pythons_results():
    x = np.random.default_rng(5).standard_normal(257)
    assert njit(_many_sites)(x) == _many_sites(x)
    assert njit(_ramps)(x) == sum(min(max(v, 0.0), 1.0) * min(max(1.0 - v, 0.0), 1.0)
                                  for v in x.tolist())


def test_live_map_equals_numbas_on_every_call_of_a_kernels_compilation(monkeypatch):
    """Each live-variable map computed while compiling a real kernel (the deformation
    detector, with everything it inlines) and a local function equals numba's own (the same
    blocks, the same sets of names)."""
    from numba.core import analysis

    from palpate.core.detection.deformation import deformation_detector_process

    numba_own = numbas(analysis, "compute_live_map")
    ours = analysis.compute_live_map
    compared = []

    def both(cfg, blocks, var_use_map, var_def_map):
        got = ours(cfg, blocks, var_use_map, var_def_map)
        want = numba_own(cfg, blocks, var_use_map, var_def_map)
        assert got == want
        compared.append(sum(map(len, got.values())))
        return got

    monkeypatch.setattr(analysis, "compute_live_map", both)
    x = np.random.default_rng(2).standard_normal(64)
    assert njit(_loops_and_branches)(x, 5) == _loops_and_branches(x, 5)
    vector, matrix = types.float64[::1], types.float64[:, ::1]
    njit(deformation_detector_process.py_func).compile((vector,) * 8 + (matrix,))
    assert len(compared) > 20 and sum(compared) > 1000


def test_pass_dependencies_memo_equals_numbas_for_the_default_pipelines():
    """The remembered dependencies of numba's nopython and object-mode pipelines equal numba's
    own analysis, and each pipeline gets sets of its own."""
    from numba.core import compiler, compiler_machinery
    from numba.core.compiler import DefaultPassBuilder

    cls = compiler_machinery.PassManager
    numba_own = numbas(cls, "dependency_analysis")
    state = compiler.StateDict()
    state.flags = Flags()
    state.func_ir = None
    for build in (DefaultPassBuilder.define_nopython_pipeline,
                  DefaultPassBuilder.define_objectmode_pipeline):
        first, second = build(state), build(state)  # (finalized: the memo was used)
        want = numba_own(first)
        assert first.dependency_analysis() == want == second.dependency_analysis()
        assert any(want.values())  # some pass requires another
        got = first.dependency_analysis()
        next(v for v in got.values() if v).clear()
        assert second.dependency_analysis() == want




PLAIN_NUMBA = r'''
import sys
import warnings

import numba
from numba.core import analysis, caching, compiler_machinery, event, ir, ssa, targetconfig
from numba.core import inline_closurecall as icc
from numba.core.typing import npydecl
from numba.extending import overload
from numba.np import linalg

# every function palpate may replace (numba's cache readers and BLAS probe too)
OWNED = [(targetconfig.TargetConfig, n) for n in ("values", "__hash__", "__eq__")] + [
    (npydecl.NumpyRulesArrayOperator, "generic"), (ssa, "_run_ssa"),
    (ssa, "_run_block_rewrite"), (ir.Inst, "_rec_list_vars"), (ir.Stmt, "list_vars"),
    (ir.Expr, "list_vars"), (analysis, "compute_live_map"),
    (compiler_machinery.PassManager, "dependency_analysis"),
    (icc.InlineWorker, "inline_function"), (linalg, "ensure_blas"),
    (caching.IndexDataCacheFile, "_load_index"),
    (caching.IndexDataCacheFile, "_load_data")]
MISSING = object()


def snapshot():
    return [vars(o).get(n, MISSING) for o, n in OWNED]


def numbas_own():
    """numba's functions are those captured before palpate was imported, and no import hook
    of palpate's waits for numba's BLAS module."""
    return (all(a is b for a, b in zip(snapshot(), BEFORE))
            and not any(type(f).__module__.startswith("palpate.core") for f in sys.meta_path))


BEFORE = snapshot()
with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    import palpate.estimators  # noqa: F401  (the old path)
import palpate
from palpate.core.jit import JIT
assert numbas_own(), "importing palpate changed numba"

seen = {}


def prober(name):
    def probe(x):
        raise NotImplementedError

    @overload(probe)
    def probe_impl(x):  # runs while numba types a call of probe(): in the middle of a compile
        seen.setdefault(name, []).append(numbas_own())
        return lambda x: x + 1.0

    return probe


probe_palpate, probe_plain = prober("palpate"), prober("plain")


class Listener(event.Listener):
    def on_start(self, ev):
        seen.setdefault("start", []).append(numbas_own())

    def on_end(self, ev):
        seen.setdefault("end", []).append(numbas_own())


# a palpate compilation:
kernel = numba.njit(**dict(JIT, cache=False))(lambda x: probe_palpate(x) * 2.0)
assert kernel(1.0) == 4.0
run = palpate.simulate("kv-7.4.1", simulation__steps=3000, progress=False)
assert run.diverged is None
assert numbas_own(), "a palpate compilation left numba changed"

seen.pop("start", None)
with event.install_listener("numba:compile", Listener()):
    @numba.njit
    def plain(x):
        return probe_plain(x) + x * 2.0

    assert plain(3.0) == 10.0
assert numbas_own(), "after a plain compile"
print(seen["palpate"], seen["plain"], all(seen["start"]), all(seen["end"]), len(seen["end"]))
'''


def test_numba_is_numba_outside_palpates_compilations(tmp_path):
    """After ``import palpate.estimators`` (the old path) and palpate compilations (a kernel
    with palpate's options, a short kv-7.4.1 run), numba's own functions are in place, by
    identity, and a plain ``@numba.njit`` function compiles with them in place throughout
    (checked when numba starts and ends compiling it and while it types a call), while a
    palpate compilation did see the replacements."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=os.environ.get("NUMBA_CACHE_DIR",
                                                          str(tmp_path / "cache")))
    res = subprocess.run([sys.executable, "-c", PLAIN_NUMBA], env=env, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    palpates, plain, start, end, compiles = res.stdout.split()
    assert palpates == "[False]"  # palpate's compilation typed with the replacements in place
    assert (plain, start, end) == ("[True]", "True", "True") and int(compiles) >= 1


def test_status_line_names_the_version_and_the_gate(monkeypatch):
    on, line = numba_fastpaths.status()
    assert on and line.startswith("numba 0.68.") and "are on" in line
    monkeypatch.setattr(numba_fastpaths, "_numba_version", lambda: "0.69.0")
    assert numba_fastpaths.status() == (False, "numba 0.69.0 is not a tested version (0.68): "
                                               "numba's fast paths are off")
    monkeypatch.setattr(numba_fastpaths, "_numba_version", lambda: "0.68.1")
    monkeypatch.setenv("PALPATE_NUMBA_FASTPATHS", "0")
    assert numba_fastpaths.status_line() == ("numba 0.68.1: numba's fast paths are off "
                                             "(PALPATE_NUMBA_FASTPATHS=0)")


@outside
def test_another_numba_version_gets_no_replacement(monkeypatch):
    """On an untested numba the scope puts none of the fast paths in place (the cache guard
    only), palpate's kernels still compile, and numba's functions are back afterwards."""
    from numba.core import caching, ssa

    own, load = ssa._run_ssa, vars(caching.IndexDataCacheFile)["_load_index"]
    monkeypatch.setattr(numba_fastpaths, "_numba_version", lambda: "0.69.0")
    with numba_fastpaths.compiling():
        assert ssa._run_ssa is own and numba_fastpaths.active() == []
        assert vars(caching.IndexDataCacheFile)["_load_index"] is not load  # the guard
        f = njit(**dict(palpate.core.jit.JIT, cache=False))(lambda x: x * 3.0)
        assert f(2.0) == 6.0 and ssa._run_ssa is own
    assert vars(caching.IndexDataCacheFile)["_load_index"] is load
    assert numba_fastpaths._undo == []


@outside
def test_the_scope_is_reentrant_and_restores_numba_on_an_error():
    from numba.core import ssa, targetconfig

    own = vars(targetconfig.TargetConfig)["__hash__"], ssa._run_ssa
    with pytest.raises(RuntimeError):
        with numba_fastpaths.compiling():
            with numba_fastpaths.compiling():
                with numba_fastpaths.compiling():
                    assert ssa._run_ssa is not own[1]
                assert ssa._run_ssa is not own[1]  # an inner scope's exit keeps them
            raise RuntimeError
    assert (vars(targetconfig.TargetConfig)["__hash__"], ssa._run_ssa) == own
    assert numba_fastpaths.active() == [] and numba_fastpaths._undo == []


def test_palpate_version_and_compile_print_the_status_line():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "palpate", "--version"], capture_output=True,
                         text=True, timeout=120, check=True).stdout.splitlines()
    assert out[0].startswith("palpate ") and out[1] == numba_fastpaths.status_line()
    assert len(out) == 2


@outside
def test_palpate_compile_prints_the_status_line_and_compiles_in_the_scope(monkeypatch, capsys):
    import argparse

    from palpate.cli.commands import compile as command
    from palpate.simulation import deployment

    depth = []

    def precompile(everything, log):
        depth.append((numba_fastpaths._scope["depth"], bool(numba_fastpaths.active())))
        return [("item", 0.5)]

    monkeypatch.setattr(deployment, "precompile", precompile)
    assert command.run(argparse.Namespace(all=False, quiet=False)) == 0
    assert capsys.readouterr().err.splitlines() == [numba_fastpaths.status_line()]
    assert depth == [(1, True)] and numba_fastpaths._undo == []
