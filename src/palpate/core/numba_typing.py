"""Two of numba's typing paths made cheaper, with the same results (installed by
:mod:`palpate.core.jit`).

A first run spends most of its time in numba's Python code, not in LLVM.  Two costs there do
not depend on the code being compiled and have an equivalent, cheaper form:

**Compiler flags** (:func:`install_flags`).  While it types a call, numba looks up each
``@overload`` template's implementation in a cache keyed by the current compiler flags
(``numba.core.typing.templates._OverloadFunctionTemplate._get_impl``).  Every lookup hashes the
flags and compares them with the cached keys, and both go through ``TargetConfig.values()``,
which reads each of the 22 options of ``Flags`` through its property (getter, then
``Option.default``).  An array subscript alone tries seven such templates, so a first run of a
closed-loop preset calls ``values()`` about 75 000 times: about 12 % of the compiling CPU time
(measured on clay-6.2, compile-ahead off: 12.5 s -> 10.9 s of CPU).  The replacements:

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

Each installer checks its replacement against numba's code first and does nothing if they
differ (another numba version).
"""
from __future__ import annotations

__all__ = ["install", "install_flags", "install_scalar_operators"]


def _generated_getter_name() -> str:
    return "_MetaTargetConfig.__init__.<locals>.make_prop.<locals>.getter"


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
    getter = _generated_getter_name()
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
                    and prop.fget.__qualname__ == getter):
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
    cls.values = values
    cls.__hash__ = __hash__
    cls.__eq__ = __eq__
    cls._palpate_fast_values = True
    return True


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
    cls.generic = generic
    cls._palpate_original_generic = original
    cls._palpate_scalar_decline = True
    return True


def install() -> bool:
    """Both installers; True when both are installed."""
    a = install_flags()
    b = install_scalar_operators()
    return a and b
