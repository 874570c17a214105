"""palpate: online recognition of environment properties through bilateral control.

The public API is imported lazily so that ``import palpate`` stays fast (numba and scipy are
only loaded when a function that needs them is used).  One package per capability:
:mod:`.scenario`, :mod:`.simulation`, :mod:`.estimation`, :mod:`.detection`, :mod:`.models`,
:mod:`.recordings`, :mod:`.identification`, :mod:`.service`, :mod:`.database`, :mod:`.thesis`,
:mod:`.plots`, :mod:`.studies` and :mod:`.cli`; their numba kernels are in :mod:`.core`, under
the same names.
"""
from __future__ import annotations

from . import _moved

from ._version import __version__  # noqa: F401  (palpate.__version__)

__all__ = ["simulate", "load_scenario", "Run", "identify", "Identification", "sweep",
           "estimation", "models"]

#: Subpackages offered as attributes, imported on first use.
_LAZY_MODULES = ("scenario", "simulation", "estimation", "detection", "models", "recordings",
                 "identification", "service", "database", "thesis", "plots", "studies", "cli")
#: Former module names (:mod:`palpate._moved`), still attributes with a DeprecationWarning.
_MOVED_MODULES = tuple(old.split(".")[1] for old in _moved.MOVED if old.count(".") == 1)

_moved.install()


def __getattr__(name):  # PEP 562 lazy attributes
    if name in ("simulate", "Run"):
        from .simulation import closed_loop
        return getattr(closed_loop, name)
    if name in ("identify", "Identification"):
        from .identification import pipeline
        return getattr(pipeline, name)
    if name == "sweep":
        from .studies import sweep
        return sweep
    if name == "load_scenario":
        from .scenario.schema import load_scenario
        return load_scenario
    if name in _LAZY_MODULES or name in _MOVED_MODULES:
        import importlib
        try:
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise  # a dependency of the module is missing: say which
            raise AttributeError(f"module 'palpate' has no attribute {name!r} "
                                 f"(palpate.{name} is not part of this installation)") from None
    raise AttributeError(f"module 'palpate' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__) | set(_LAZY_MODULES))
