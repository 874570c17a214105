"""Readers and writers for runs and recordings.

Every writer is atomic: it writes a temporary file beside the target and renames it, so an
error never leaves a partial output file behind.
"""
from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import PalpateInputError, RecordingError

__all__ = ["write_signals", "read_signals", "read_force_profile", "atomic_path"]


@contextlib.contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success."""
    path = Path(path)
    if not path.parent.exists():
        raise PalpateInputError(f"{path}: directory {path.parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _format_of(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in (".parquet", ".pq"):
        return "parquet"
    if suffix in (".csv", ".tsv"):
        return suffix[1:]
    raise PalpateInputError(f"{path}: unknown output format '{suffix}' "
                            "(allowed: .parquet, .csv, .tsv)")


def write_signals(path: str | Path, signals: dict, metadata: dict | None = None) -> Path:
    """Write signals (name -> 1-D array) as Parquet, CSV or TSV, atomically.

    Parquet keeps float64 exactly and stores ``metadata`` (e.g. the scenario and summary) as
    JSON in the schema metadata under ``palpate``; CSV/TSV write ``%.17g`` so that values
    round-trip exactly.
    """
    path = Path(path)
    fmt = _format_of(path)
    with atomic_path(path) as tmp:
        if fmt == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq
            table = pa.table({k: np.asarray(v) for k, v in signals.items()})
            if metadata:
                table = table.replace_schema_metadata(
                    {"palpate": json.dumps(metadata, default=json_default)})
            pq.write_table(table, tmp)
        else:
            delim = "," if fmt == "csv" else "\t"
            names = list(signals)
            data = np.column_stack([np.asarray(signals[n], dtype=float) for n in names])
            np.savetxt(tmp, data, fmt="%.17g", delimiter=delim, header=delim.join(names),
                       comments="")
    return path


def read_signals(path: str | Path) -> tuple[dict, dict]:
    """Read a run written by :func:`write_signals`: ``(signals, metadata)``."""
    path = Path(path)
    fmt = _format_of(path)
    if fmt == "parquet":
        import pyarrow.parquet as pq
        table = pq.read_table(path)
        meta = table.schema.metadata or {}
        md = json.loads(meta[b"palpate"]) if b"palpate" in meta else {}
        return {n: table.column(n).to_numpy() for n in table.column_names}, md
    delim = "," if fmt == "csv" else "\t"
    data = np.genfromtxt(path, delimiter=delim, names=True)
    return {n: np.asarray(data[n], dtype=float) for n in data.dtype.names}, {}


def json_default(o):
    """``json.dump`` fallback for numpy scalars and arrays and paths."""
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def read_force_profile(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read an operator force profile: a CSV of time [s] and force [N].

    The first row may be a header.  Times must be finite and strictly increasing.

    Raises
    ------
    RecordingError
        Naming the file, row and column of the first bad value.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read force profile: {exc.strerror}") from None
    t, f = [], []
    for row_no, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) < 2:
            raise RecordingError(f"{path}: row {row_no}: expected 2 columns (time, force), "
                                 f"got {len(row)}")
        try:
            tv, fv = float(row[0]), float(row[1])
        except ValueError:
            if row_no == 1 and not t:
                continue  # header
            col = 1 if not _is_float(row[0]) else 2
            raise RecordingError(f"{path}: row {row_no}, column {col}: not a number: "
                                 f"{row[col - 1].strip()!r}") from None
        for col, v in ((1, tv), (2, fv)):
            if not math.isfinite(v):
                raise RecordingError(f"{path}: row {row_no}, column {col}: not finite")
        if t and tv <= t[-1]:
            raise RecordingError(f"{path}: row {row_no}, column 1: time {tv} is not "
                                 "strictly increasing")
        t.append(tv)
        f.append(fv)
    if len(t) < 2:
        raise RecordingError(f"{path}: a force profile needs at least 2 rows, got {len(t)}")
    return np.asarray(t), np.asarray(f)


def _is_float(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


# Recordings of real rigs (readers live in palpate.recording; re-exported here).
from .recording import (Recording, RecordingTable, inspect_file, open_table,  # noqa: E402
                        parse_unit, read_recording)

__all__ += ["Recording", "RecordingTable", "read_recording", "inspect_file", "open_table",
            "parse_unit"]
