"""Module paths of palpate before its layout by capability, kept importable for one release.

``import palpate.estimators`` still works: it gives the module at its new path
(``palpate.estimation.recursive``, the same object) and a :class:`DeprecationWarning` naming
that path.  The table :data:`MOVED` is the whole map; :func:`install` (run by
``import palpate``) puts its finder first on :data:`sys.meta_path`, where it answers for those
names only.
"""
from __future__ import annotations

import importlib
import importlib.machinery
import os
import sys
import warnings

#: Old module path -> new module path.  A package's submodules follow it (``PACKAGES``).
MOVED = {
    "palpate.options": "palpate.scenario.options",
    "palpate.online": "palpate.simulation.online",
    "palpate.compilation": "palpate.simulation.compilation",
    "palpate.reference": "palpate.simulation.reference",
    "palpate.estimators": "palpate.estimation.recursive",
    "palpate.profile_ls": "palpate.estimation.profile_ls",
    "palpate.fitting": "palpate.estimation.fitting",
    "palpate.conditions": "palpate.estimation.conditions",
    "palpate.transfer": "palpate.detection.transfer",
    "palpate.recording": "palpate.recordings.reader",
    "palpate.io": "palpate.recordings.io",
    "palpate.streaming": "palpate.identification.streaming",
    "palpate.serve": "palpate.service.server",
    "palpate.client": "palpate.service.client",
    "palpate.reproduction": "palpate.database.reproduction",
    "palpate.report": "palpate.plots.report",
    "palpate.commands": "palpate.cli.commands",
    "palpate.core.simulator": "palpate.core.simulation.closed_loop",
    "palpate.core.layout": "palpate.core.simulation.layout",
    "palpate.core.arithmetic_fast": "palpate.core.simulation.arithmetic_fast",
    "palpate.core.arithmetic_tables": "palpate.core.simulation.arithmetic_tables",
    "palpate.core.rls": "palpate.core.estimation.recursive",
    "palpate.core.profile": "palpate.core.estimation.profile_ls",
    "palpate.core.goertzel": "palpate.core.detection.goertzel",
    "palpate.core.environment": "palpate.core.models.environment",
    "palpate.core.laws": "palpate.core.models.laws",
    "palpate.core.elastoplastic": "palpate.core.models.elastoplastic",
    "palpate.core.matching": "palpate.core.database.matching",
    "palpate.core.virtual": "palpate.core.database.reproduction",
    "palpate.core.streaming": "palpate.core.identification.streaming",
    "palpate.core.serve": "palpate.core.service.server",
}
#: Old packages whose submodules moved with them.
PACKAGES = frozenset({"palpate.commands", "palpate.core.simulator", "palpate.core.rls"})


def new_path(old: str) -> str | None:
    """The current path of the old module path ``old``, or None when it did not move."""
    if old in MOVED:
        return MOVED[old]
    head = old
    while "." in head:
        head = head.rpartition(".")[0]
        if head in PACKAGES:
            return MOVED[head] + old[len(head):]
    return None


#: Files whose frames stand between the importer and the warning.
_OWN_FILES = (__file__, os.path.join(os.path.dirname(__file__), "__init__.py"))


def _internal(frame) -> bool:
    """A frame that :func:`warnings.warn` skips itself (importlib's bootstrap)."""
    name = frame.f_code.co_filename
    return "importlib" in name and "_bootstrap" in name


def _caller_level() -> int:
    """``stacklevel``, for a warning issued in :meth:`_Alias.create_module`, of the frame that
    asked for the import: past importlib, this module and ``palpate.__getattr__``."""
    frame, level = sys._getframe(2), 1  # the caller of create_module
    while frame is not None:
        name = frame.f_code.co_filename
        if not _internal(frame):
            level += 1
            if name not in _OWN_FILES and not name.endswith(os.path.join("importlib",
                                                                         "__init__.py")):
                break
        frame = frame.f_back
    return level


class _Alias:
    """Loads an old path as the module at its new path (the same object).  A loader by its
    protocol (``create_module``, ``exec_module``): subclassing ``importlib.abc.Loader`` would
    import ``importlib.resources`` into every process (~35 ms)."""

    def __init__(self, old: str, new: str):
        self.old, self.new = old, new

    def create_module(self, spec):
        warnings.warn(f"{self.old} is deprecated: it is now {self.new}", DeprecationWarning,
                      stacklevel=_caller_level())
        module = importlib.import_module(self.new)
        self._spec = module.__spec__
        return module

    def exec_module(self, module):
        module.__spec__ = self._spec  # importlib set the old path's spec on the module


class _Finder:
    """A meta-path finder (by its protocol, as :class:`_Alias`) for the old paths only."""

    def find_spec(self, fullname, path=None, target=None):
        if not fullname.startswith("palpate."):
            return None
        new = new_path(fullname)
        return None if new is None else importlib.machinery.ModuleSpec(fullname,
                                                                       _Alias(fullname, new))


_FINDER = _Finder()


def install() -> None:
    """Put the finder of the old paths first on :data:`sys.meta_path` (once)."""
    if _FINDER not in sys.meta_path:
        sys.meta_path.insert(0, _FINDER)
