"""palpate: online recognition of environment properties through bilateral control.

The public API is imported lazily so that ``import palpate`` stays fast (numba and scipy are
only loaded when a function that needs them is used).
"""
from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["simulate", "load_scenario", "Run", "identify", "Identification", "sweep",
           "estimators", "models"]

#: Submodules offered as attributes, imported on first use.
_LAZY_MODULES = ("simulation", "scenario", "reference", "estimators", "models", "detection",
                 "identification", "streaming", "recording", "io", "plots", "transfer",
                 "fitting", "options", "studies", "database", "client", "serve")


def __getattr__(name):  # PEP 562 lazy attributes
    if name in ("simulate", "Run"):
        from . import simulation as _sim
        return getattr(_sim, name)
    if name in ("identify", "Identification"):
        from . import identification as _ident
        return getattr(_ident, name)
    if name == "sweep":
        from .studies import sweep
        return sweep
    if name == "load_scenario":
        from .scenario import load_scenario
        return load_scenario
    if name in _LAZY_MODULES:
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
