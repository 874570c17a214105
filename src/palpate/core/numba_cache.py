"""A damaged numba cache file is reported once, removed and recompiled (never a traceback).

numba keeps each compiled kernel in an index file (``*.nbi``) and data files (``*.nbc``).  A
file truncated by a full disk or a killed process makes numba raise an unpickling error on
every later run until someone deletes it.  Within palpate's compile scope
(:func:`palpate.core.numba_fastpaths.compiling`), numba's two readers are wrapped
(:func:`replacements`) so that such a file is treated as a cache miss: one line on stderr names
it, it is deleted, and the kernel is compiled again (and cached afresh).
"""
from __future__ import annotations

import contextlib
import os
import sys

__all__ = ["replacements"]

_REPORTED: set[str] = set()
_BROKEN = (EOFError, ValueError, TypeError, AttributeError, ImportError, IndexError, KeyError,
           MemoryError)
_BUILT: list = []


def _report(path: str, exc: BaseException) -> None:
    if path not in _REPORTED:
        _REPORTED.add(path)
        sys.stderr.write(f"palpate: numba cache file {path} is damaged "
                         f"({type(exc).__name__}); removed, recompiling\n")
    with contextlib.suppress(OSError):
        os.unlink(path)


def replacements() -> list:
    """``[(owner, name, value)]``: the guarded ``_load_index`` and ``_load_data`` of
    ``numba.core.caching.IndexDataCacheFile`` (built once; put in place by the scope)."""
    if _BUILT:
        return _BUILT
    import pickle

    from numba.core import caching

    cls = caching.IndexDataCacheFile
    load_index, load_data = cls._load_index, cls._load_data
    broken = _BROKEN + (pickle.UnpicklingError,)

    def _load_index(self):
        try:
            return load_index(self)
        except broken as exc:
            _report(self._index_path, exc)
            return {}

    def _load_data(self, name):
        try:
            return load_data(self, name)
        except broken as exc:
            _report(self._data_path(name), exc)
            raise OSError("damaged numba cache data file") from None  # load() -> cache miss

    _BUILT[:] = [(cls, "_load_index", _load_index), (cls, "_load_data", _load_data)]
    return _BUILT
