"""Recordings from real rigs and the files palpate writes.

* :mod:`.reader` -- :class:`Recording`, :func:`read_recording` and :func:`inspect_file`
  (``palpate inspect``): a recording's columns found, converted to SI and checked;
* :mod:`.units` -- the known units and a unit read from a column's name;
* :mod:`.table` -- :class:`RecordingTable`, the columns of a file, and what its formats share;
* :mod:`.text`, :mod:`.parquet`, :mod:`.matlab` -- the formats: CSV/TSV/whitespace text,
  Parquet, MATLAB v5 and v7.3;
* :mod:`.io` -- runs' signals written and read (Parquet, CSV) atomically, output paths
  checked before any work.
"""
from __future__ import annotations

from .._lazy import lazy_exports

_READER = ["Recording", "read_recording", "inspect_file", "open_table"]
_UNITS = ["parse_unit", "UNITS"]
_TABLE = ["RecordingTable"]
_IO = ["write_signals", "BackgroundWrite", "read_signals", "read_force_profile", "atomic_path",
       "SignalWriter", "check_output_path", "check_output_dir", "read_text"]
__all__ = ["Recording", "read_recording", "inspect_file", "parse_unit", "UNITS", "RecordingTable",
           "open_table", *_IO]

__getattr__, __dir__ = lazy_exports(__name__, {**dict.fromkeys(_READER, "reader"),
                                               **dict.fromkeys(_UNITS, "units"),
                                               **dict.fromkeys(_TABLE, "table"),
                                               **dict.fromkeys(_IO, "io")})
