"""numba's compiler flags: palpate's faster ``values()`` / ``__hash__`` give numba's results."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from numba import njit
from numba.core import targetconfig
from numba.core.compiler import Flags

import palpate.core.jit  # noqa: F401  (installs the replacement)
from palpate.core import numba_flags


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
    assert numba_flags.install() is True
    assert targetconfig.TargetConfig._palpate_fast_values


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
