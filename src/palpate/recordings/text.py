"""Delimited text recordings: CSV, TSV, semicolons, pipes or whitespace (the listing's .dat).

:class:`TextTable` finds the delimiter, the metadata lines before the header and ``#`` comment
lines on the first lines of the file, then parses the columns it is asked for with
:func:`pyarrow.csv.read_csv` (vectorised); a row that does not parse is located and named by
its line number only on the error path.
"""
from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np

from ..errors import RecordingError
from .table import RecordingTable, column_stats, is_number, resolve_column, to_numpy
from .units import parse_unit

__all__ = ["TextTable"]


class TextTable(RecordingTable):
    """Delimited text: CSV, TSV, semicolons or whitespace (the listing's .dat)."""

    format = "csv"

    def __init__(self, path: Path, data: bytes):
        super().__init__(path)
        if not data or data.isspace():
            raise RecordingError(f"{path}: empty file")
        if b"\x00" in data[:65536]:
            raise RecordingError(f"{path}: not a text file (binary content); give a CSV, TSV, "
                                 ".dat, Parquet or MATLAB .mat file")
        if b"\r" in data:
            data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
        try:
            head = data[:262144].decode("utf-8")
        except UnicodeDecodeError:
            head = data[:262144].decode("latin-1")
        # keep = non-blank, non-comment lines with their 1-based line numbers (first lines only)
        raw = head.split("\n")
        if len(data) > 262144:
            raw = raw[:-1]  # possibly cut line
        kept = [(i + 1, ln) for i, ln in enumerate(raw[:4000])
                if ln.strip() and not ln.lstrip().startswith("#")]
        if not kept:
            raise RecordingError(f"{path}: no data (only comments or blank lines)")
        self.delimiter, self.data_start, ncol = self._sniff(kept)
        if self.delimiter is None:
            raise RecordingError(f"{path}: no numeric data rows found (a header only, or not a "
                                 "delimited text file of numbers)")
        lines = [ln for _, ln in kept]
        header = None
        if self.data_start > 0:
            cand = self._split(lines[self.data_start - 1])
            if len(cand) == ncol and not all(is_number(c) for c in cand):
                header = [c.strip() for c in cand]
        self.header_line = kept[self.data_start - 1][0] if header else None
        self.metadata = [ln.strip() for ln in lines[:self.data_start - (1 if header else 0)]]
        if header is None:
            header = [str(i) for i in range(ncol)]
        else:  # unique, non-empty names
            seen: dict[str, int] = {}
            for i, h in enumerate(header):
                h = h or str(i)
                if h in seen:
                    seen[h] += 1
                    h = f"{h}.{seen[h]}"
                seen.setdefault(h, 0)
                header[i] = h
        self.names = header
        self.units = {n: parse_unit(n)[1] for n in header}
        self.first_data_line = kept[self.data_start][0]
        # the body starts at the first data row; comment lines in it are dropped (one regex
        # pass, only when there is a '#'); blank lines are skipped by the parser itself
        pos = 0
        for _ in range(self.first_data_line - 1):  # byte offset of the first data row
            pos = data.index(b"\n", pos) + 1
        body = memoryview(data)[pos:]  # no copy unless a regex has to clean it
        if data.find(b"#", pos) >= 0:
            body = re.sub(rb"(?m)^[ \t]*#[^\n]*(?:\n|$)", b"", body)
        if self.delimiter == " ":
            body = re.sub(rb"(?m)^[ \t]+", b"", body)
            body = re.sub(rb"[ \t]+(?=\n|$)", b"", body)
            body = re.sub(rb"[ \t]+", b",", body)
        self._skip = self.data_start
        self._clean = body
        self._data = data
        self._cache: dict[str, np.ndarray] = {}
        self.format = {"\t": "tsv", " ": "whitespace"}.get(self.delimiter, "csv")
        #: Parse with pyarrow's thread pool (else one thread, e.g. beside other CPU work).
        self.threads = True

    def _split(self, line: str) -> list[str]:
        if self.delimiter == " ":
            return line.split()
        return next(csv.reader([line], delimiter=self.delimiter))

    @staticmethod
    def _sniff(kept):
        """(delimiter, index of the first data row in ``kept``, columns) from the first lines:
        the delimiter whose numeric rows agree best on one column count (a ragged row or
        numeric metadata lines do not change it)."""
        from collections import Counter
        best = None
        lines = [ln for _, ln in kept[:400]]
        for delim in (",", "\t", ";", "|", " "):
            rows = [ln.split() if delim == " " else next(csv.reader([ln], delimiter=delim))
                    for ln in lines]
            num = [i for i, r in enumerate(rows)
                   if all(is_number(c) or not c.strip() for c in r)
                   and any(is_number(c) for c in r)]
            if not num:
                continue
            m, agree = Counter(len(rows[i]) for i in num).most_common(1)[0]
            d = next(i for i in num if len(rows[i]) == m)
            key = (m >= 2, agree, m)
            if best is None or key > best[0]:
                best = (key, delim, d, m)
        if best is None:
            return None, None, None
        return best[1], best[2], best[3]

    def _line_of(self, i: int) -> int:
        """File line number (1-based) of data row i (error path only: a Python pass)."""
        n = -1
        for lineno, ln in enumerate(self._data.decode("utf-8", "replace").split("\n"), 1):
            if ln.strip() and not ln.lstrip().startswith("#"):
                n += 1
                if n == self._skip + i:
                    return lineno
        return -1

    def _read(self, names: list[str]):
        import pyarrow as pa
        import pyarrow.csv as pacsv

        want = [n for n in names if n not in self._cache]
        if not want:
            return
        ro = pacsv.ReadOptions(column_names=self.names, block_size=1 << 20,
                               use_threads=self.threads)
        po = pacsv.ParseOptions(delimiter="," if self.delimiter == " " else self.delimiter,
                                invalid_row_handler=None)
        co = pacsv.ConvertOptions(include_columns=want,
                                  column_types={n: pa.float64() for n in want},
                                  null_values=["", "NaN", "nan", "NA", "N/A", "null"],
                                  strings_can_be_null=False)
        try:
            table = pacsv.read_csv(pa.BufferReader(pa.py_buffer(self._clean)),
                                   read_options=ro, parse_options=po, convert_options=co)
        except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
            if not re.search(rb"(?m)^[ \t]+$", self._clean):
                raise self._diagnose(want, str(exc)) from None
            # whitespace-only lines: blank them (the parser skips empty lines) and retry
            self._clean = re.sub(rb"(?m)^[ \t]+$", b"", self._clean)
            try:
                table = pacsv.read_csv(pa.BufferReader(pa.py_buffer(self._clean)),
                                       read_options=ro, parse_options=po, convert_options=co)
            except (pa.ArrowInvalid, pa.ArrowTypeError) as exc2:
                raise self._diagnose(want, str(exc2)) from None
        for n in want:
            self._cache[n] = to_numpy(table.column(n))

    def _diagnose(self, want, message) -> RecordingError:
        """Locate the first bad row (error path only): ragged row or non-numeric value."""
        idx = {n: self.names.index(n) for n in want}
        n = -1
        for lineno, ln in enumerate(self._data.decode("utf-8", "replace").split("\n"), 1):
            if not ln.strip() or ln.lstrip().startswith("#"):
                continue
            n += 1
            if n < self._skip:
                continue
            cells = self._split(ln)
            if len(cells) != len(self.names):
                return RecordingError(f"{self.path}: line {lineno}: expected {len(self.names)} "
                                      f"columns, got {len(cells)} (ragged row)")
            for name, j in idx.items():
                c = cells[j].strip()
                if c and not is_number(c):
                    return RecordingError(f"{self.path}: line {lineno}, column {name!r}: "
                                          f"not a number: {c[:40]!r}")
        return RecordingError(f"{self.path}: cannot parse: {message.splitlines()[0]}")

    def column(self, spec, role):
        name = resolve_column(self.path, self.names, spec, role)
        self._read([name])
        return self._cache[name], name, self.units[name], \
            (lambda i: f"line {self._line_of(i)}")

    def read_many(self, specs: dict):
        """Resolve and read several columns in one pass of the parser."""
        names = {role: resolve_column(self.path, self.names, s, role)
                 for role, s in specs.items()}
        self._read(list(dict.fromkeys(names.values())))
        return {role: self.column(n, role) for role, n in names.items()}

    def describe(self):
        self._read(self._numeric_names())
        cols = []
        for i, n in enumerate(self.names):
            entry = {"index": i, "name": n, "unit": self.units[n]}
            if n in self._cache:
                entry.update(column_stats(self._cache[n]))
            else:
                entry["type"] = "text"
            cols.append(entry)
        return {"format": self.format, "delimiter": self.delimiter,
                "header_line": self.header_line, "first_data_line": self.first_data_line,
                "metadata": self.metadata, "columns": cols}

    def _numeric_names(self):
        """Columns that parse as numbers on the first data rows."""
        import pyarrow.csv as pacsv

        ro = pacsv.ReadOptions(column_names=self.names)
        po = pacsv.ParseOptions(delimiter="," if self.delimiter == " " else self.delimiter)
        t = pacsv.read_csv(io.BytesIO(bytes(self._clean[:1 << 16]).rsplit(b"\n", 1)[0]),
                           read_options=ro, parse_options=po)
        import pyarrow.types as pt
        return [n for n in self.names if pt.is_integer(t.schema.field(n).type)
                or pt.is_floating(t.schema.field(n).type) or pt.is_null(t.schema.field(n).type)]
