"""palpate: online recognition of environment properties through bilateral control.

The public API is imported lazily so that ``import palpate`` stays fast (numba and scipy are
only loaded when a function that needs them is used).
"""
from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["simulate", "load_scenario", "Run", "identify", "Identification", "sweep",
           "estimators", "models"]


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
    if name in ("simulation", "scenario", "reference", "estimators", "models", "detection",
                "identification", "streaming", "recording", "io", "plots", "transfer",
                "fitting", "studies", "database", "client", "serve"):
        import importlib
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'palpate' has no attribute {name!r}")
