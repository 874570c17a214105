"""numba options shared by the kernels of :mod:`palpate.core`.

``fastmath`` stays off everywhere so that results are reproducible bit for bit against the C
listing of Appendix A.  ``_nrt=False`` (estimators): these kernels never allocate, and without
the reference-counting runtime the calls between small functions cost nothing (with it,
about 100 ns per sample of atomic increfs).

Every kernel compiles through :class:`palpate.core.numba_fastpaths.Pipeline` (numba's own
compiler, run within palpate's compile scope: numba's fast paths are in place for palpate's
compilations only).
"""
from .numba_fastpaths import Pipeline

#: Entry points and functions called once per block.
JIT = dict(cache=True, fastmath=False, pipeline_class=Pipeline)
#: Small per-sample helpers: inlined at the numba-IR level into their callers.
INLINE = dict(JIT, inline="always")
#: Estimator kernels (no allocation: no reference-counting runtime).
JIT_NONRT = dict(JIT, _nrt=False)
#: Estimator helpers: compiled on their own and inlined by LLVM (inlining them at the numba-IR
#: level deep-copies and re-types their IR at every call site).
INLINE_NONRT = dict(JIT_NONRT)
#: Leaf helpers of the estimators (a few statements, no calls, one or two call sites): inlined
#: at the numba-IR level, which costs less than compiling each on its own (~0.1 s apiece on
#: a first run).
LEAF_NONRT = dict(JIT_NONRT, inline="always")

#: The listing's value of pi (``#define PI 3.14159265358979323846``).
PI = 3.14159265358979323846


_DIGEST = None


def source_digest() -> str:
    """A short digest of the sources' stamps (modification time, size) of :mod:`palpate.core`,
    part of the names of the kernels built by :func:`specialise` and ``simulator.kernel_for``.

    numba's cache checks only the file of the function it compiles, not the functions inlined
    into it; with the digest in the name, a change to any kernel source gets new cache entries
    instead of stale machine code.
    """
    global _DIGEST
    if _DIGEST is None:
        import hashlib
        import os
        root = os.path.dirname(os.path.abspath(__file__))
        h = hashlib.sha1()
        for base, dirs, files in os.walk(root):
            dirs[:] = sorted(d for d in dirs if not d.startswith("__"))  # not __pycache__
            for name in sorted(files):
                if name.endswith(".py"):
                    st = os.stat(os.path.join(base, name))  # like numba: stamps, not contents
                    h.update(f"{base[len(root):]}/{name}:{st.st_mtime_ns}:{st.st_size};".encode())
        _DIGEST = h.hexdigest()[:10]
    return _DIGEST


def specialise(disp, replace, tag, memo=None, fastmath=None, inline=frozenset()):
    """``disp`` (an njit function) compiled with the globals in ``replace`` substituted,
    recursively through the njit functions it calls; ``disp`` itself when nothing it reaches
    changes.  This is how a kernel is specialised at compile time (a constant frozen, a helper
    swapped) without a second copy of its source.

    Parameters
    ----------
    disp : numba dispatcher
    replace : dict
        Global name -> value (a constant, or an njit function of the same signature).
    tag : str
        Suffix of the rebuilt functions' names (their cache entries must not collide with the
        original's); :func:`source_digest` is appended.
    memo : dict, optional
        Shared between calls that build one kernel.
    fastmath : bool or set, optional
        fastmath of the rebuilt functions that are compiled on their own (the inlined ones
        take the caller's).
    inline : collection of str, optional
        Names of njit functions compiled on their own elsewhere that are rebuilt, wherever
        they are reached, as ``inline="always"`` copies (inlined at the numba-IR level into
        their caller, with the caller's fastmath): a loop that calls one per step keeps its
        registers instead of spilling them around a call.

    Returns
    -------
    numba dispatcher
    """
    from numba import njit
    from numba.core.registry import CPUDispatcher

    memo = {} if memo is None else memo
    key = id(disp)
    if key in memo:
        return memo[key]
    memo[key] = disp  # provisional: a function naming itself (``math.atan`` in ``atan``)
    py = disp.py_func
    g = py.__globals__
    new = {}
    for name in py.__code__.co_names:
        if name in replace:
            if g.get(name) is not replace[name]:
                new[name] = replace[name]
        elif isinstance(g.get(name), CPUDispatcher):
            sub = specialise(g[name], replace, tag, memo, fastmath, inline)
            if sub is not g[name]:
                new[name] = sub
    inlined = py.__name__ in inline
    if not new and not inlined:
        memo[key] = disp
        return disp
    opts = {k: v for k, v in disp.targetoptions.items() if k in ("inline", "boundscheck", "_nrt")}
    opts["pipeline_class"] = Pipeline
    if inlined:
        opts["inline"] = "always"
    if opts.get("inline", "never") != "always":
        opts["cache"] = True
        if fastmath is not None:
            opts["fastmath"] = fastmath
    import types
    suffix = f"{tag}{'_inl' if inlined else ''}_{source_digest()}"
    fn = types.FunctionType(py.__code__, dict(g, **new), f"{py.__name__}__{suffix}",
                            py.__defaults__, py.__closure__)
    fn.__qualname__ = f"{py.__qualname__}__{suffix}"
    fn.__doc__ = py.__doc__
    fn.__module__ = py.__module__
    memo[key] = out = njit(**opts)(fn)
    return out

