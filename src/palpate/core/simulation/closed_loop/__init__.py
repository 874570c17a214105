"""Closed-loop kernel of the acceleration-based bilateral teleoperation system (chapter 2).

One call advances the whole loop by a block of steps: two linear motors with trapezoidal
integration, pseudo-derivatives (cutoff Gpd), a DOB and an RFOB per motor (figure 2.6), the
bilateral controller in common and differential modes (2.4-2.8), the operator force profile,
the environment (3.5, 3.8), the force-threshold contact trigger (5.1) and the listing's
double-stage estimator with the error-dependent forgetting factor (4.23, 4.27).

The order of floating-point operations is exactly that of the thesis' Appendix A, so that the
defaults reproduce ``thesis_appendix_a.c`` bit for bit (fastmath is off).  Options beyond the
listing (nominal vs actual plant, friction, ripple, quantization, noise, the slave dither,
alternative operator profiles) are only evaluated when switched on, so they cannot perturb the
listing's arithmetic.

Modules: :mod:`.template` (the block loop), :mod:`.sections` (its named sections); this module
compiles the template per combination of compile-time switches (:func:`kernel_for`).
"""
import hashlib
import types

from numba import njit
from numba.core.registry import CPUDispatcher

from .. import arithmetic_fast
from .. import layout as L
from ...codes import KERNELS
from ...jit import JIT, source_digest, specialise
from . import template as _template

__all__ = ["run_block", "kernel_for", "respecialise", "switches_of", "SWITCHES", "EXTRA_SLOTS",
           "ARITHMETIC"]

#: Switches frozen into each compiled kernel, as (template global, parameter slot).
SWITCHES = (("SW_ENVIRONMENT", L.P_ENVIRONMENT_MODEL), ("SW_STAGE1", L.P_STAGE1),
            ("SW_STAGE2", L.P_STAGE2), ("SW_FORGETTING", L.P_FORGETTING_LAW),
            ("SW_PD", L.P_PSEUDO_DERIVATIVE), ("SW_PROFILE", L.P_OPERATOR_PROFILE))

#: Parameter slots of the options beyond the listing; all zero means SW_EXTRAS can be off.
EXTRA_SLOTS = (L.P_ENCODER_RESOLUTION, L.P_NOISE_ENABLED, L.P_NONIDEAL_PLANT,
               L.P_SLAVE_DITHER_AMPLITUDE, L.P_EXTERNAL_CONTACT, L.P_PENETRATION_REFERENCE,
               L.P_COUNTERMEASURE, L.P_HAND_DAMPING, L.P_FORCE_SIGNAL,
               L.P_IDENTIFICATION_HOLD, L.P_LIBRARY_ESTIMATOR)
#: Those of an imperfect plant or sensors (noise, friction and ripple, encoder): their code is
#: compiled only into the kernels of runs that use them.
PLANT_SLOTS = (L.P_ENCODER_RESOLUTION, L.P_NOISE_ENABLED, L.P_NONIDEAL_PLANT)
#: Bits of the extras switch.
EXTRAS_ON, EXTRAS_PLANT = 1, 2

#: ``simulation.kernel`` -> (arithmetic helpers replaced at compile time, numba fastmath,
#: other numba options).  "exact" is the listing's arithmetic (:mod:`palpate.core.arithmetic`),
#: bit-exact; both kernels divide as IEEE does, as C does (``error_model="numpy"``: no zero
#: test and branch to ``ZeroDivisionError`` before each division; a division by zero gives
#: inf or NaN, which the per-block check reports as a divergence).
ARITHMETIC = {"exact": ({}, False, {"error_model": "numpy"}),
              "fast": (arithmetic_fast.REPLACE, set(arithmetic_fast.FASTMATH),
                       arithmetic_fast.OPTIONS)}
assert tuple(ARITHMETIC) == KERNELS

#: Functions the template calls once per step that are compiled on their own elsewhere (the
#: estimators' kernels share them): each kernel inlines a copy at the numba-IR level, so the
#: loop keeps its state in registers across them instead of spilling it around a call (and
#: the fast kernel's fastmath reaches their arithmetic).  Inlining does not change the
#: arithmetic: the exact kernel stays bit-exact.
INLINED = frozenset({"listing_double_stage", "listing_stage1", "listing_stage2"})

_KERNELS = {}


def switches_of(p, tracing=False):
    """Compile-time switches: (model, stage1, stage2, forgetting law, PD, operator profile,
    extras); extras is 0 (the listing), :data:`EXTRAS_ON` (options beyond it) or also
    :data:`EXTRAS_PLANT` (an imperfect plant or sensors)."""
    extras = tracing or any(p[slot] != 0.0 for slot in EXTRA_SLOTS)
    plant = any(p[slot] != 0.0 for slot in PLANT_SLOTS)
    return tuple(int(p[slot]) for _, slot in SWITCHES) + (  # (PLANT_SLOTS are extras too)
        (EXTRAS_ON if extras else 0) | (EXTRAS_PLANT if plant else 0),)


def kernel_for(switches, variant="listing", replace=None, kernel="exact"):
    """The closed-loop kernel compiled for one combination of the listing's switches.

    Like the listing's ``#if`` blocks, the environment model, the estimator stages, the
    forgetting law, the pseudo-derivative, the operator profile and the "options beyond the
    listing" flag are compile-time constants: each combination is its own numba function (own
    cache file), so the loop carries no dead branches.

    Parameters
    ----------
    switches : tuple of int
        As returned by :func:`switches_of`.
    variant : str
        Name of the variant kernel (part of the compiled function's name, hence of its cache
        entry); "listing" is the kernel without replaced sections.
    replace : dict, optional
        Globals of the template replaced at compile time for a variant: a section of
        :mod:`.sections`, a shared kernel (``contact_force``, ``listing_double_stage``, ...),
        or ``block_check`` (the per-block state check), each an ``inline="always"`` njit
        function with the same signature.
    kernel : {"exact", "fast"}
        The arithmetic (``simulation.kernel``, :data:`ARITHMETIC`): the listing's (bit-exact
        with the "listing" variant) or the fast helpers of
        :mod:`palpate.core.simulation.arithmetic_fast`, substituted wherever the template and the
        helpers it calls use them, and compiled with fastmath flags that keep NaN and inf.

    Returns
    -------
    numba dispatcher with the signature of :func:`.template.run_block_template`.
    """
    if variant == "listing" and replace:
        raise ValueError("the 'listing' kernel is the bit-exact one: name the variant")
    key = (switches, variant, kernel)
    kern = _KERNELS.get(key)
    if kern is None:
        try:
            helpers, fastmath, options = ARITHMETIC[kernel]
        except KeyError:
            raise ValueError(f"kernel {kernel!r} is not one of {', '.join(ARITHMETIC)}") \
                from None
        env, st1, st2, law, pd, prof, extras = switches
        g = dict(_template.run_block_template.__globals__)
        subs = dict(helpers, **(replace or {}))
        memo = {}
        for name, value in list(g.items()):
            if name in subs:
                g[name] = subs[name]
            elif isinstance(value, CPUDispatcher):
                g[name] = specialise(value, subs, f"{kernel}_{variant}", memo, fastmath,
                                     INLINED)
        g.update(SW_ENVIRONMENT=env, SW_STAGE1=st1, SW_STAGE2=st2, SW_FORGETTING=law,
                 SW_PD=bool(pd), SW_PROFILE=prof, SW_EXTRAS=bool(extras),
                 SW_PLANT=bool(extras & EXTRAS_PLANT))
        fn = types.FunctionType(_template.run_block_template.__code__, g, "run_block")
        prefix = "run_block" if kernel == "exact" else f"run_block_{kernel}"
        # the source digest: a change to any inlined section gives a new cache entry
        name = (f"{prefix}_{variant}_e{env}_k{st1}_n{st2}_u{law}_p{pd}_o{prof}_x{extras}_"
                f"{source_digest()}" + (_replacement_tag(replace) if replace else ""))
        fn.__qualname__ = fn.__name__ = name
        fn.__doc__ = _template.run_block_template.__doc__
        fn.__module__ = _template.__name__
        kern = _KERNELS[key] = njit(**dict(JIT, fastmath=fastmath, **options))(fn)
    return kern


def _replacement_tag(replace: dict) -> str:
    """A digest of the replaced globals' code, part of a variant kernel's name: numba's disk
    cache knows only the template's file, so another replacement must make another entry."""
    h = hashlib.sha1()
    for key in sorted(replace):
        fn = getattr(replace[key], "py_func", replace[key])
        code = getattr(fn, "__code__", None)
        h.update(key.encode())
        h.update(repr((getattr(fn, "__qualname__", repr(fn)),
                       code.co_code if code else b"", code.co_consts if code else (),
                       sorted((k, getattr(v, "__name__", repr(v)))
                              for k, v in getattr(fn, "__globals__", {}).items()
                              if k in (code.co_names if code else ())))).encode())
    return "_" + h.hexdigest()[:10]


def respecialise(kernel, **globals_):
    """An ``inline="always"`` copy of the njit function ``kernel`` whose module globals are
    replaced by ``globals_`` (e.g. ``math=`` a module of other arithmetic helpers), for the
    ``replace`` argument of :func:`kernel_for`.  Functions ``kernel`` calls keep theirs:
    respecialise those too and pass them in ``globals_``."""
    py = kernel.py_func
    g = dict(py.__globals__)
    g.update(globals_)
    fn = types.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)
    fn.__qualname__ = py.__qualname__
    fn.__module__ = py.__module__
    return njit(**dict(JIT, cache=False, inline="always"))(fn)


def run_block(p, s, i0, n, log, row0, noise, table_t, table_f, trace, env_p, env_s,
              kernel="exact"):
    """Dispatch to the specialised kernel for ``p`` (see :func:`.template.run_block_template`)
    with the arithmetic ``kernel`` ("exact" or "fast")."""
    return kernel_for(switches_of(p, trace.shape[0] > 0), kernel=kernel)(
        p, s, i0, n, log, row0, noise, table_t, table_f, trace, env_p, env_s)
