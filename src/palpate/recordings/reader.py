"""Recordings from real rigs: CSV/TSV/whitespace text, Parquet and MATLAB (v5 and v7.3) files.

:func:`read_recording` picks the time, position, force (and optionally velocity) columns of a
file, converts them to SI units and validates them; :func:`inspect_file` lists what a file
holds.  Both are re-exported by :mod:`palpate.recordings.io`.

Column specifications (``time=``, ``position=`` ...):

* a column name, exactly as in the header (``"Load (N)"``), or its name without the unit
  (``"Load"``);
* a 0-based column index (``2`` or ``"2"``);
* for MATLAB files, a path into the variable: ``scope.time``, ``scope.signals[1].values:1``,
  or the short form ``scope.signals[1]:1`` (a Simulink "structure with time" signal means its
  ``values``); ``data:0`` is column 0 of a matrix (Simulink "array" format).  Indices are
  0-based.

Units written in a header name, ``Load (N)`` or ``Position [mm]``, are parsed.  A known length,
force, time or velocity unit is converted to SI (mm → m, kN → N, ms → s); the scale options
multiply the SI value afterwards (``position_scale=0.075`` turns a lever angle in rad into
metres at a 75 mm arm).

Reading is vectorised: text files are parsed by :func:`pyarrow.csv.read_csv` after the
delimiter, the metadata lines before the header and ``#`` comment lines are found on the
first lines of the file.  Errors raise :class:`~palpate.errors.RecordingError` naming the file
and the line, column, variable or option.
"""
from __future__ import annotations

import csv
import hashlib
import io
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RecordingError

__all__ = ["Recording", "read_recording", "inspect_file", "parse_unit", "UNITS",
           "RecordingTable", "open_table"]

#: Known units: name -> (quantity, factor to SI).
UNITS: dict[str, tuple[str, float]] = {
    "m": ("length", 1.0), "mm": ("length", 1e-3), "cm": ("length", 1e-2),
    "um": ("length", 1e-6), "µm": ("length", 1e-6), "μm": ("length", 1e-6),
    "nm": ("length", 1e-9), "in": ("length", 0.0254),
    "n": ("force", 1.0), "kn": ("force", 1e3), "mn": ("force", 1e-3), "lbf": ("force", 4.4482216152605),
    "s": ("time", 1.0), "sec": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6),
    "µs": ("time", 1e-6), "min": ("time", 60.0), "h": ("time", 3600.0),
    "m/s": ("velocity", 1.0), "mm/s": ("velocity", 1e-3), "mm/min": ("velocity", 1e-3 / 60.0),
    "cm/s": ("velocity", 1e-2), "um/s": ("velocity", 1e-6),
}
_ROLE_QUANTITY = {"time": "time", "position": "length", "force": "force", "velocity": "velocity"}
_UNIT_RE = re.compile(r"^(.*?)\s*[\(\[]\s*([^\(\)\[\]]+?)\s*[\)\]]\s*(.*)$")
_TEXT_SUFFIXES = (".csv", ".tsv", ".txt", ".dat", ".log")


def parse_unit(name: str) -> tuple[str, str | None]:
    """Split ``"Load (N)"`` or ``"Position [mm]"`` into ``("Load", "N")``; ``(name, None)``
    when the name carries no unit."""
    m = _UNIT_RE.match(name.strip())
    if not m:
        return name.strip(), None
    base = (m.group(1) + (" " + m.group(3) if m.group(3) else "")).strip()
    return base, m.group(2).strip()


def _si_factor(unit: str | None, role: str) -> tuple[float, str | None]:
    """(factor, note) converting ``unit`` to SI for a role; factor 1 for unknown units."""
    if unit is None:
        return 1.0, None
    known = UNITS.get(unit.strip().lower().replace(" ", ""))
    if known is None:
        return 1.0, None
    qty, factor = known
    if qty != _ROLE_QUANTITY[role]:
        return 1.0, None
    return factor, None


@dataclass
class Recording:
    """A recording in SI units (design.md §2).

    Attributes
    ----------
    t : ndarray (N,)
        Time (s), strictly increasing.
    x : ndarray (N,)
        Slave position (m), after unit conversion and ``position_scale``.
    f : ndarray (N,)
        Contact force (N), after unit conversion and ``force_scale``, sign as in the file
        (:func:`palpate.identify` detects and flips it).
    v : ndarray (N,) or None
        Slave velocity (m/s) when a velocity column was given.
    source : dict
        ``path``, ``sha256``, ``format``, ``columns`` (role -> spec), ``scales``,
        ``sample_rate`` (Hz, median), ``duration`` (s), ``units`` (role -> unit as read and
        the SI factor applied).
    """

    t: np.ndarray
    x: np.ndarray
    f: np.ndarray
    v: np.ndarray | None = None
    source: dict = field(default_factory=dict)

    def __len__(self):
        return int(self.t.shape[0])

    @property
    def sample_rate(self) -> float:
        """Median sampling rate (Hz)."""
        return float(self.source.get("sample_rate") or _rate(self.t)[0])

    @classmethod
    def from_arrays(cls, t, x, f, v=None, *, name="arrays") -> "Recording":
        """Build a validated recording from arrays (SI units)."""
        cols = {"time": np.asarray(t, dtype=np.float64).reshape(-1),
                "position": np.asarray(x, dtype=np.float64).reshape(-1),
                "force": np.asarray(f, dtype=np.float64).reshape(-1)}
        if v is not None:
            cols["velocity"] = np.asarray(v, dtype=np.float64).reshape(-1)
        n = cols["time"].shape[0]
        for role, a in cols.items():
            if a.shape[0] != n:
                raise RecordingError(f"{name}: {role} has {a.shape[0]} samples, time has {n}")
        _validate(name, cols, {r: (lambda i: f"sample {i}") for r in cols}, {r: r for r in cols})
        rate, _ = _rate(cols["time"])
        src = {"path": None, "sha256": None, "format": "arrays", "columns": {r: r for r in cols},
               "scales": {"position": 1.0, "force": 1.0}, "sample_rate": rate,
               "duration": float(cols["time"][-1] - cols["time"][0]),
               "units": {r: {"unit": None, "factor": 1.0} for r in cols}}
        return cls(cols["time"], cols["position"], cols["force"], cols.get("velocity"), src)


def _rate(t):
    if t.shape[0] < 2:
        return math.nan, math.nan
    dt = np.diff(t)
    med = float(np.median(dt))
    if not med > 0:
        return math.nan, math.nan
    return 1.0 / med, float(np.std(dt) / med)


# ============================================================================ tables
class RecordingTable:
    """Columns of a file, addressable by name, index or (MATLAB) path.

    Subclasses implement :meth:`column` returning ``(values, label, unit, locate)`` where
    ``locate(i)`` names the i-th sample in error messages (line number, element).
    """

    format = ""

    def __init__(self, path: Path):
        self.path = path

    def column(self, spec, role: str):  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> dict:  # pragma: no cover - abstract
        raise NotImplementedError


def _is_number(s: str) -> bool:
    s = s.strip()
    if not s:
        return False
    try:
        float(s)
        return True
    except ValueError:
        return False


class _TextTable(RecordingTable):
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
            if len(cand) == ncol and not all(_is_number(c) for c in cand):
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
                   if all(_is_number(c) or not c.strip() for c in r) and any(_is_number(c) for c in r)]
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

    def _resolve_name(self, spec, role) -> str:
        if isinstance(spec, (int, np.integer)) or (isinstance(spec, str) and spec.strip().isdigit()
                                                    and spec.strip() not in self.names):
            i = int(spec)
            if not 0 <= i < len(self.names):
                raise RecordingError(f"{self.path}: --{role} {spec}: column index out of range "
                                     f"(the file has {len(self.names)} columns, 0-{len(self.names) - 1})")
            return self.names[i]
        spec = str(spec).strip()
        if spec in self.names:
            return spec
        bases = [n for n in self.names if parse_unit(n)[0].lower() == spec.lower()
                 or n.lower() == spec.lower()]
        if len(bases) == 1:
            return bases[0]
        raise RecordingError(f"{self.path}: --{role} {spec!r}: no such column (columns: "
                             + ", ".join(repr(n) for n in self.names) + ")")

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
            self._cache[n] = _to_numpy(table.column(n))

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
                if c and not _is_number(c):
                    return RecordingError(f"{self.path}: line {lineno}, column {name!r}: "
                                          f"not a number: {c[:40]!r}")
        return RecordingError(f"{self.path}: cannot parse: {message.splitlines()[0]}")

    def column(self, spec, role):
        name = self._resolve_name(spec, role)
        self._read([name])
        return self._cache[name], name, self.units[name], \
            (lambda i: f"line {self._line_of(i)}")

    def read_many(self, specs: dict):
        """Resolve and read several columns in one pass of the parser."""
        names = {role: self._resolve_name(s, role) for role, s in specs.items()}
        self._read(list(dict.fromkeys(names.values())))
        return {role: self.column(n, role) for role, n in names.items()}

    def describe(self):
        self._read(self._numeric_names())
        cols = []
        for i, n in enumerate(self.names):
            entry = {"index": i, "name": n, "unit": self.units[n]}
            if n in self._cache:
                entry.update(_stats(self._cache[n]))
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


def _to_numpy(col) -> np.ndarray:
    """float64 copy of a pyarrow (chunked) column, nulls as NaN, without pandas."""
    if col.null_count:
        col = col.fill_null(math.nan)
    import pyarrow as pa
    chunks = []
    for c in col.chunks:
        if c.type == pa.float64() and c.null_count == 0:  # the data buffer itself
            # (Array.to_numpy imports pandas, which costs a quarter of a second)
            chunks.append(np.frombuffer(c.buffers()[1], dtype=np.float64, count=len(c),
                                        offset=c.offset * 8))
        else:
            chunks.append(c.to_numpy(zero_copy_only=False))
    if not chunks:
        return np.zeros(0)
    return np.concatenate(chunks).astype(np.float64, copy=False) if len(chunks) > 1 \
        else np.array(chunks[0], dtype=np.float64)


def _stats(a: np.ndarray) -> dict:
    a = np.asarray(a, dtype=float)
    fin = np.isfinite(a)
    return {"type": "float64", "shape": list(a.shape), "nan": int(np.isnan(a).sum()),
            "inf": int(np.isinf(a).sum()),
            "min": float(a[fin].min()) if fin.any() else None,
            "max": float(a[fin].max()) if fin.any() else None}


class _ParquetTable(RecordingTable):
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

    _resolve_name = _TextTable._resolve_name

    def column(self, spec, role):
        import pyarrow.types as pt
        name = self._resolve_name(spec, role)
        typ = self._file.schema_arrow.field(name).type
        if not (pt.is_floating(typ) or pt.is_integer(typ) or pt.is_boolean(typ)):
            raise RecordingError(f"{self.path}: column {name!r} ({role}) is not numeric ({typ})")
        a = _to_numpy(self._file.read(columns=[name]).column(name))
        return a, name, self.units[name], (lambda i: f"row {i + 1}")

    def describe(self):
        import pyarrow.types as pt
        cols = []
        table = self._file.read()
        for i, n in enumerate(self.names):
            typ = table.schema.field(n).type
            e = {"index": i, "name": n, "unit": self.units[n]}
            if pt.is_floating(typ) or pt.is_integer(typ):
                e.update(_stats(_to_numpy(table.column(n))))
            else:
                e["type"] = str(typ)
            cols.append(e)
        return {"format": "parquet", "rows": table.num_rows, "columns": cols}


# -------------------------------------------------------------------------- MATLAB
_PATH_TOKEN = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[\s*(-?\d+)\s*\]|\(\s*(-?\d+)\s*\)")


def _parse_path(spec: str):
    """``scope.signals[1].values:1`` -> (["scope", "signals", 1, "values"], 1)."""
    body, sep, col = spec.strip().rpartition(":") if ":" in spec else (spec.strip(), "", "")
    column = None
    if sep:
        if not col.strip().lstrip("-").isdigit():
            raise ValueError(f"column after ':' must be an integer, got {col!r}")
        column = int(col)
    tokens, pos = [], 0
    while pos < len(body):
        m = _PATH_TOKEN.match(body, pos)
        if not m or (pos == 0 and m.group(1) is None) or m.end() == pos:
            raise ValueError(f"cannot parse the variable path {spec!r} at {body[pos:]!r}")
        if m.group(1) is not None:
            if pos > 0 and body[pos] != ".":
                raise ValueError(f"cannot parse the variable path {spec!r} at {body[pos:]!r}")
            tokens.append(m.group(1))
        else:
            tokens.append(int(m.group(2) if m.group(2) is not None else m.group(3)))
        pos = m.end()
    return tokens, column


def _fmt_path(tokens):
    s = ""
    for t in tokens:
        s += f"[{t}]" if isinstance(t, int) else (("." if s else "") + t)
    return s


class _MatTable(RecordingTable):
    """MATLAB v5 (scipy.io.loadmat) and v7.3 (h5py) files, as nested dicts/lists/arrays."""

    def __init__(self, path: Path, v73: bool):
        super().__init__(path)
        self.v73 = v73
        self.format = "mat-v7.3" if v73 else "mat-v5"
        self._vars: dict = {}
        if v73:
            import h5py
            try:
                self._h5 = h5py.File(path, "r")
            except OSError as exc:
                raise RecordingError(f"{path}: not a readable MATLAB v7.3 (HDF5) file: {exc}") from None
            self.variables = [k for k in self._h5.keys() if not k.startswith("#")]
        else:
            import scipy.io as sio
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    self.variables = [w[0] for w in sio.whosmat(str(path))]
                except Exception:  # whosmat fails on some opaque objects: load everything
                    try:
                        self._vars = {k: v for k, v in sio.loadmat(
                            str(path), simplify_cells=True).items() if not k.startswith("__")}
                    except Exception as exc:  # scipy raises several types on a corrupt file
                        raise RecordingError(f"{path}: not a readable MATLAB .mat file: "
                                             f"{exc}") from None
                    self.variables = list(self._vars)

    def _var(self, name, role):
        if name not in self.variables:
            raise RecordingError(f"{self.path}: --{role}: no variable {name!r} (variables: "
                                 + ", ".join(sorted(set(self.variables))) + ")")
        if name not in self._vars:
            if self.v73:
                self._vars[name] = _h5_to_py(self._h5, self._h5[name])
            else:
                import scipy.io as sio
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self._vars[name] = sio.loadmat(str(self.path), simplify_cells=True,
                                                   variable_names=[name])[name]
        return self._vars[name]

    def column(self, spec, role):
        try:
            tokens, col = _parse_path(str(spec))
        except ValueError as exc:
            raise RecordingError(f"{self.path}: --{role} {spec!r}: {exc}") from None
        node = self._var(tokens[0], role)
        for k, tok in enumerate(tokens[1:], start=1):
            here = _fmt_path(tokens[:k])
            if isinstance(tok, int):
                if isinstance(node, dict):
                    raise RecordingError(f"{self.path}: --{role}: {here} is a structure, not an "
                                         f"array of structures; it has no element [{tok}]")
                seq = node if isinstance(node, list) else (
                    list(node) if isinstance(node, np.ndarray) and node.dtype == object else None)
                if seq is None:
                    raise RecordingError(f"{self.path}: --{role}: {here} is a numeric array; "
                                         f"select a column with ':{tok}' instead of [{tok}]")
                if not -len(seq) <= tok < len(seq):
                    raise RecordingError(f"{self.path}: --{role}: {here}[{tok}] indexes past "
                                         f"the end ({here} has {len(seq)} elements, 0-{len(seq) - 1})")
                node = seq[tok]
            else:
                if not isinstance(node, dict) or tok not in node:
                    fields = ", ".join(node) if isinstance(node, dict) else "none"
                    raise RecordingError(f"{self.path}: --{role}: {here} has no field {tok!r} "
                                         f"(fields: {fields})")
                node = node[tok]
        where = _fmt_path(tokens)
        if isinstance(node, dict) and "values" in node:
            node = node["values"]
            where += ".values"
        if not isinstance(node, np.ndarray) or node.dtype.kind not in "fiub":
            raise RecordingError(f"{self.path}: --{role}: {where} is not a numeric array "
                                 f"({type(node).__name__})")
        a = np.asarray(node, dtype=np.float64)
        if a.ndim == 2 and 1 in a.shape and col is None:
            a = a.reshape(-1)
        if a.ndim == 1:
            if col not in (None, 0):
                raise RecordingError(f"{self.path}: --{role}: {where}:{col} indexes past the end "
                                     f"({where} has 1 column)")
        elif a.ndim == 2:
            if col is None:
                raise RecordingError(f"{self.path}: --{role}: {where} has {a.shape[1]} columns; "
                                     f"choose one with {where}:COLUMN (0-{a.shape[1] - 1})")
            if not -a.shape[1] <= col < a.shape[1]:
                raise RecordingError(f"{self.path}: --{role}: {where}:{col} indexes past the end "
                                     f"({where} has {a.shape[1]} columns, 0-{a.shape[1] - 1})")
            a = a[:, col]
        else:
            raise RecordingError(f"{self.path}: --{role}: {where} has shape {a.shape}; expected "
                                 "a vector or a matrix")
        label = where + (f":{col}" if col is not None else "")
        unit = _mat_unit(self, tokens)
        return np.ascontiguousarray(a), label, unit, (lambda i: f"{label} element {i}")

    def describe(self):
        out = []
        for v in self.variables:
            if v in ("None",):
                continue
            try:
                node = self._var(v, "inspect")
            except Exception:  # opaque MATLAB objects cannot be read: list them as such
                out.append({"path": v, "type": "unreadable"})
                continue
            _walk(v, node, out)
        return {"format": self.format, "variables": out}


def _mat_unit(table, tokens):
    """Unit from a Simulink signal label, e.g. 'Lever positions (rad) master, slave'."""
    try:
        node = table._vars[tokens[0]]
        for tok in tokens[1:]:
            node = node[tok]
        if isinstance(node, dict):
            label = node.get("label")
            if isinstance(label, str):
                return parse_unit(label)[1]
    except (KeyError, IndexError, TypeError):
        pass
    return None


def _walk(path, node, out):
    if isinstance(node, dict):
        label = node.get("label") if isinstance(node.get("label"), str) else None
        for k, v in node.items():
            if k == "values" and label is not None:
                e = _leaf(f"{path}.{k}", v)
                if e:
                    e["label"] = label.strip()
                    e["unit"] = parse_unit(label)[1]
                    out.append(e)
            else:
                _walk(f"{path}.{k}", v, out)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _walk(f"{path}[{i}]", v, out)
    else:
        e = _leaf(path, node)
        if e:
            out.append(e)


def _leaf(path, node):
    if isinstance(node, str):
        return None
    if isinstance(node, (int, float)):
        node = np.asarray(node)
    if isinstance(node, np.ndarray) and node.dtype.kind in "fiub" and node.size:
        e = {"path": path, "shape": list(node.shape), "unit": None}
        if node.size > 1:
            e.update({k: v for k, v in _stats(node.astype(float)).items() if k != "shape"})
        elif node.size == 1:
            e["value"] = float(node.reshape(-1)[0])
        return e
    return None


def _h5_to_py(f, obj):
    """MATLAB v7.3 (HDF5 layout) -> nested dict/list/ndarray like loadmat(simplify_cells=True)."""
    import h5py
    cls = obj.attrs.get("MATLAB_class", b"")
    cls = cls.decode() if isinstance(cls, bytes) else str(cls)
    if isinstance(obj, h5py.Group):
        fields = {k: obj[k] for k in obj.keys() if not k.startswith("#")}
        refs = [isinstance(d, h5py.Dataset) and d.dtype == h5py.ref_dtype for d in fields.values()]
        if fields and all(refs):  # struct array: every field holds one reference per element
            sizes = {fields[k].size for k in fields}
            if len(sizes) == 1 and sizes.pop() > 1:
                n = next(iter(fields.values())).size
                flat = {k: d[()].reshape(-1, order="F") for k, d in fields.items()}
                return [{k: _h5_to_py(f, f[flat[k][i]]) for k in fields} for i in range(n)]
        return {k: _h5_to_py(f, d) for k, d in fields.items()}
    if obj.dtype == h5py.ref_dtype:
        arr = obj[()]
        items = [_h5_to_py(f, f[r]) for r in arr.reshape(-1, order="F")]
        return items[0] if len(items) == 1 else items
    if obj.attrs.get("MATLAB_empty", 0):
        return np.zeros((0,))
    data = obj[()]
    if cls == "char":
        return "".join(chr(c) for c in np.asarray(data).reshape(-1, order="F"))
    a = np.asarray(data).T  # MATLAB is column-major
    if a.ndim == 2 and 1 in a.shape:
        a = a.reshape(-1)
    if a.ndim == 0 or a.size == 1:
        return a.reshape(()) if a.size == 1 else a
    return a


# ============================================================================ entry points
def _detect(path: Path, head: bytes) -> str:
    suffix = path.suffix.lower()
    if head.startswith(b"PAR1") or suffix in (".parquet", ".pq"):
        return "parquet"
    if suffix == ".mat" or head.startswith(b"MATLAB") or head.startswith(b"\x89HDF"):
        if b"MATLAB 7.3" in head[:128] or head[512:520].startswith(b"\x89HDF") \
                or head.startswith(b"\x89HDF"):
            return "mat73"
        return "mat5"
    return "text"


def _open(path) -> tuple[RecordingTable, bytes | None]:
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    if path.is_dir():
        raise RecordingError(f"{path}: is a directory, not a recording file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(1024)
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror}") from None
    kind = _detect(path, head)
    if kind == "parquet":
        return _ParquetTable(path), None
    if kind in ("mat5", "mat73"):
        return _MatTable(path, kind == "mat73"), None
    data = path.read_bytes()
    return _TextTable(path, data), data


def open_table(path) -> RecordingTable:
    """Open a recording file as a :class:`RecordingTable` (columns by name, index or path)."""
    return _open(path)[0]


def _validate(name, cols: dict, locate: dict, labels: dict):
    n = cols["time"].shape[0]
    if n == 0:
        raise RecordingError(f"{name}: no data rows")
    if n < 2:
        raise RecordingError(f"{name}: only {n} data row; a recording needs at least 2")
    for role, a in cols.items():
        bad = ~np.isfinite(a)
        if bad.any():
            i = int(np.argmax(bad))
            what = "NaN (empty or missing value)" if np.isnan(a[i]) else f"{a[i]}"
            raise RecordingError(f"{name}: {locate[role](i)}, column {labels[role]!r} ({role}): "
                                 f"not finite: {what}")
    dt = np.diff(cols["time"])
    if not np.all(dt > 0):
        i = int(np.argmax(~(dt > 0))) + 1
        kind = "duplicate timestamp" if dt[i - 1] == 0 else "time goes backwards"
        raise RecordingError(f"{name}: {locate['time'](i)}, column {labels['time']!r} (time): "
                             f"{kind} ({cols['time'][i]!r} after {cols['time'][i - 1]!r}); time "
                             "must be strictly increasing")


def _check_scale(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise RecordingError(f"option {name}={value!r} must be a number") from None
    if not math.isfinite(v) or v == 0:
        raise RecordingError(f"option {name}={value!r} must be finite and non-zero")
    return v


def read_recording(path, *, time, position, force, velocity=None, position_scale=1.0,
                   force_scale=1.0, threads=True) -> Recording:
    """Read the time, position, force (and velocity) columns of a recording, in SI units.

    Parameters
    ----------
    path : str or Path
        CSV/TSV/whitespace text (``.csv``, ``.tsv``, ``.txt``, ``.dat``), Parquet, or MATLAB
        ``.mat`` (v5 or v7.3); the format is detected from the content and suffix.
    time, position, force, velocity : str or int
        Column specifications (module docstring): name, 0-based index or MATLAB path such as
        ``scope.signals[1]:1``.
    position_scale, force_scale : float
        Multiply the position (velocity too) and the force after unit conversion, e.g. a lever
        arm of 0.075 m for angles in rad and 1/0.075 for torques in N m.
    threads : bool, default True
        Parse text with pyarrow's thread pool; False parses in the calling thread (when the
        other cores are busy, e.g. :func:`palpate.identify` reading while numba starts).

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        One line naming the file and the line, column, variable or option at fault.
    """
    ps, fs = _check_scale("position_scale", position_scale), _check_scale("force_scale", force_scale)
    table, data = _open(path)
    hashing = None
    if data is not None and len(data) > 1 << 22:  # hash beside the parser (both free the GIL)
        from concurrent.futures import ThreadPoolExecutor
        pool = ThreadPoolExecutor(max_workers=1)
        hashing = pool.submit(lambda: hashlib.sha256(data).hexdigest())
        pool.shutdown(wait=False)
    specs = {"time": time, "position": position, "force": force}
    if velocity is not None:
        specs["velocity"] = velocity
    if isinstance(table, _TextTable):
        table.threads = bool(threads)
        got = table.read_many(specs)
    else:
        got = {role: table.column(s, role) for role, s in specs.items()}
    n = {role: g[0].shape[0] for role, g in got.items()}
    if len(set(n.values())) != 1:
        raise RecordingError(f"{path}: columns have different lengths: "
                             + ", ".join(f"{r} {got[r][1]} {k}" for r, k in n.items()))
    cols, units, labels, locate = {}, {}, {}, {}
    scale = {"time": 1.0, "position": ps, "force": fs, "velocity": ps}
    for role, (a, label, unit, loc) in got.items():
        factor, _ = _si_factor(unit, role)
        total = factor * scale[role]
        # the table's arrays are fresh float64 copies (MATLAB arrays: contiguous copies)
        cols[role] = a * total if total != 1.0 else np.asarray(a, dtype=np.float64)
        units[role] = {"unit": unit, "factor": factor}
        labels[role] = label
        locate[role] = loc
    _validate(str(path), cols, locate, labels)
    rate, _ = _rate(cols["time"])
    if data is None:
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        digest = h.hexdigest()
    else:
        digest = hashing.result() if hashing is not None else hashlib.sha256(data).hexdigest()
    source = {"path": str(Path(path).resolve()), "sha256": digest, "format": table.format,
              "columns": {r: labels[r] for r in cols}, "scales": {"position": ps, "force": fs},
              "sample_rate": rate, "duration": float(cols["time"][-1] - cols["time"][0]),
              "units": units, "samples": int(cols["time"].shape[0])}
    return Recording(cols["time"], cols["position"], cols["force"], cols.get("velocity"), source)


def inspect_file(path) -> dict:
    """What a recording file holds: columns or variables, shapes, units, NaN counts, and the
    sampling rate (median, Hz), its jitter (std of the step over its median) and the
    duration of the time column it finds (a column or variable named like ``time``/``t``).

    Returns
    -------
    dict
        JSON-ready description (``palpate inspect --json`` prints it).
    """
    table, data = _open(path)
    d = {"path": str(path), **table.describe()}
    tcol = None
    if "columns" in d:
        for c in d["columns"]:
            base = parse_unit(c["name"])[0].lower()
            if base in ("time", "t", "timestamp", "times") and c.get("type") == "float64":
                tcol = c["name"]
                break
        if tcol is None and d["columns"] and d["columns"][0].get("type") == "float64":
            tcol = d["columns"][0]["name"]
        if tcol is not None:
            t = table.column(tcol, "time")[0]
            factor = _si_factor(table.units.get(tcol), "time")[0]
            _time_stats(d, t * factor, tcol)
    else:
        for v in d["variables"]:
            p = v["path"]
            if (p.endswith(".time") or p in ("time", "t")) and v.get("shape") and max(v["shape"]) > 1:
                try:
                    t = table.column(p, "time")[0]
                except RecordingError:
                    continue
                _time_stats(d, t, p)
                break
    return d


def _time_stats(d, t, name):
    rate, jitter = _rate(t)
    dt = np.diff(t)
    d["time"] = {"column": name, "samples": int(t.shape[0]), "sample_rate": rate,
                 "jitter": jitter,
                 "max_step": float(dt.max()) if dt.size else None,
                 "min_step": float(dt.min()) if dt.size else None,
                 "duration": float(t[-1] - t[0]) if t.size else 0.0,
                 "monotonic": bool(np.all(dt > 0))}
