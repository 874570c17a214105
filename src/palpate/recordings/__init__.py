"""Recordings from real rigs and the files palpate writes.

* :mod:`.reader` -- CSV/TSV/whitespace text, Parquet and MATLAB (v5, v7.3) recordings, their
  units and columns (``palpate inspect``);
* :mod:`.io` -- runs' signals written and read (Parquet, CSV) atomically, output paths
  checked before any work.
"""
from __future__ import annotations

from .._lazy import lazy_exports

_READER = ["Recording", "read_recording", "inspect_file", "parse_unit", "UNITS",
           "RecordingTable", "open_table"]
_IO = ["write_signals", "BackgroundWrite", "read_signals", "read_force_profile", "atomic_path",
       "SignalWriter", "check_output_path", "check_output_dir", "read_text"]
__all__ = [*_READER, *_IO]

__getattr__, __dir__ = lazy_exports(__name__, {**dict.fromkeys(_READER, "reader"),
                                               **dict.fromkeys(_IO, "io")})
