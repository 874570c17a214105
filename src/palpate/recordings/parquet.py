"""Parquet recordings (:mod:`pyarrow.parquet`): columns by name or index, a ``unit`` entry
of a field's metadata before a unit written in its name."""
from __future__ import annotations

from pathlib import Path

from ..errors import RecordingError
from .table import RecordingTable, column_stats, resolve_column, to_numpy
from .units import parse_unit

__all__ = ["ParquetTable"]


class ParquetTable(RecordingTable):
    """A Parquet file's columns, read one at a time (numeric columns only)."""

    format = "parquet"

    def __init__(self, path: Path):
        super().__init__(path)
        import pyarrow as pa
        import pyarrow.parquet as pq
        try:
            self._file = pq.ParquetFile(path)
        except (pa.ArrowInvalid, OSError) as exc:
            raise RecordingError(f"{path}: not a readable Parquet file: {exc}") from None
        self.names = list(self._file.schema_arrow.names)
        self.units = {n: parse_unit(n)[1] for n in self.names}
        for n in self.names:  # a "unit" field metadata entry wins
            md = self._file.schema_arrow.field(n).metadata or {}
            if b"unit" in md:
                self.units[n] = md[b"unit"].decode()

    def column(self, spec, role):
        import pyarrow.types as pt
        name = resolve_column(self.path, self.names, spec, role)
        typ = self._file.schema_arrow.field(name).type
        if not (pt.is_floating(typ) or pt.is_integer(typ) or pt.is_boolean(typ)):
            raise RecordingError(f"{self.path}: column {name!r} ({role}) is not numeric ({typ})")
        a = to_numpy(self._file.read(columns=[name]).column(name))
        return a, name, self.units[name], (lambda i: f"row {i + 1}")

    def describe(self):
        import pyarrow.types as pt
        cols = []
        table = self._file.read()
        for i, n in enumerate(self.names):
            typ = table.schema.field(n).type
            e = {"index": i, "name": n, "unit": self.units[n]}
            if pt.is_floating(typ) or pt.is_integer(typ):
                e.update(column_stats(to_numpy(table.column(n))))
            else:
                e["type"] = str(typ)
            cols.append(e)
        return {"format": "parquet", "rows": table.num_rows, "columns": cols}
