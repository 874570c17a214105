"""Lazy package attributes (PEP 562): a package names what its modules define, and a module is
imported only when one of its names is first used (so ``import palpate.simulation`` stays
cheap and loads numba only when a kernel is needed)."""
from __future__ import annotations

import importlib
import os


def lazy_exports(package: str, exports: dict[str, str], rest: str | None = None):
    """``(__getattr__, __dir__)`` for the package ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : dict
        Public name -> submodule (relative to ``package``) that defines it.
    rest : str, optional
        Submodule that answers for any other public name: the module the package replaced
        at the same import path (e.g. ``palpate.simulation`` was ``simulation.py``), so that
        every public name of the former module keeps working.
    """
    pkg = importlib.import_module(package)
    folder = os.path.dirname(pkg.__file__)
    submodules = {n[:-3] if n.endswith(".py") else n for n in os.listdir(folder)
                  if (n.endswith(".py") and n != "__init__.py")
                  or os.path.isfile(os.path.join(folder, n, "__init__.py"))}

    def __getattr__(name: str):
        if name in submodules:
            return importlib.import_module(f"{package}.{name}")
        module = exports.get(name)
        if module is None and rest is not None and not name.startswith("_"):
            value = getattr(importlib.import_module(f"{package}.{rest}"), name, _MISSING)
            if value is not _MISSING:
                return value
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{module}"), name)

    def __dir__():
        return sorted(set(vars(pkg)) | set(exports) | submodules)

    return __getattr__, __dir__


_MISSING = object()
