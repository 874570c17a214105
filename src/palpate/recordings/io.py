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

from ..errors import PalpateInputError, RecordingError

__all__ = ["write_signals", "BackgroundWrite", "read_signals", "read_force_profile", "atomic_path",
           "SignalWriter", "check_output_path", "check_output_dir", "read_text"]


#: Largest text input read (scenario TOML, force profile CSV), bytes.
MAX_TEXT_BYTES = 64 * 2**20
#: Rows buffered by :class:`SignalWriter` before a Parquet row group / CSV append.
CHUNK_ROWS = 16384


def read_text(path: str | Path, what: str, error=PalpateInputError,
              limit: int = MAX_TEXT_BYTES) -> str:
    """Read a UTF-8 text file of at most ``limit`` bytes (``/dev/zero`` and other endless or
    huge files are refused after ``limit + 1`` bytes); ``error`` names the file otherwise.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file is, for the error message.
    error : type
        Exception class raised on failure.
    limit : int
        Largest size read (bytes).
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except IsADirectoryError:
        raise error(f"{path}: cannot read {what}: it is a directory") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise error(f"{path}: {what} is larger than {limit // 2**20} MiB")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise error(f"{path}: {what} is not UTF-8 text (byte {exc.start}, line {line})") \
            from None


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _real_target(path: Path) -> Path:
    """The file a write to ``path`` must replace: a symlink is written through."""
    try:
        return Path(os.path.realpath(path)) if path.is_symlink() else path
    except OSError as exc:
        raise PalpateInputError(f"{path}: cannot write: {exc.strerror or exc}") from None


def check_output_path(path: str | Path, option: str = "-o") -> Path:
    """Check before any work that ``path`` can be written (PalpateInputError otherwise):
    known format, not empty, not a directory, its directory exists and is writable, and the
    name is acceptable to the file system (a temporary file is created and removed).

    Parameters
    ----------
    path : str or Path
        The output file.
    option : str
        The option named in the error.
    """
    if str(path) == "":
        raise PalpateInputError(f"{option}: empty path (give a file name, e.g. run.parquet)")
    path = Path(path)
    format_of(path)
    target = _real_target(path)
    if target.is_dir():
        raise PalpateInputError(f"{path}: is a directory ({option} needs a file name)")
    parent = target.parent
    if not parent.exists():
        raise PalpateInputError(f"{path}: directory {parent} does not exist")
    if not parent.is_dir():
        raise PalpateInputError(f"{path}: {parent} is not a directory")
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    if len(os.fsencode(target.name)) > name_max:
        raise PalpateInputError(f"{path}: file name longer than {name_max} bytes")
    try:
        fd, tmp = tempfile.mkstemp(prefix=_tmp_prefix(target), suffix=".tmp", dir=parent)
    except OSError as exc:
        raise PalpateInputError(f"{path}: cannot write: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(tmp)
    return path


def check_output_dir(path: str | Path, option: str = "--figures") -> Path:
    """Check before any work that ``path`` is (or can be made) a writable directory; nothing
    is created.

    Parameters
    ----------
    path : str or Path
        The folder.
    option : str
        The option named in the error.
    """
    if str(path) == "":
        raise PalpateInputError(f"{option}: empty path (give a directory)")
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise PalpateInputError(f"{path}: is not a directory ({option} needs a directory)")
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise PalpateInputError(f"{path}: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise PalpateInputError(f"{path}: directory {probe} is not writable")
    return path


def _tmp_prefix(target: Path) -> str:
    return f".{target.name[:64]}."


@contextlib.contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The temporary file is removed on any error, including KeyboardInterrupt and SystemExit
    (the command line turns SIGTERM into one).  The result gets the mode a plain ``open``
    would give (0666 minus the umask), and a symlink at ``path`` is written through (its
    target is replaced, the link kept).

    Parameters
    ----------
    path : str or Path
        The file to write.
    """
    path = Path(path)
    target = _real_target(path)
    if not target.parent.exists():
        raise PalpateInputError(f"{path}: directory {target.parent} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=_tmp_prefix(target), suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise PalpateInputError(f"{path}: cannot write: {exc.strerror or exc}") from None
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def format_of(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in (".parquet", ".pq"):
        return "parquet"
    if suffix in (".csv", ".tsv"):
        return suffix[1:]
    raise PalpateInputError(f"{path}: unknown output format '{suffix}' "
                            "(allowed: .parquet, .csv, .tsv)")


class _AtomicOutput:
    """The temporary-file life of a writer (:func:`atomic_path`): ``_tmp`` beside ``path``,
    moved into place by :meth:`_commit`, or removed with its open handles by :meth:`_discard`
    (nothing is left behind)."""

    def _open(self, path: str | Path) -> None:
        self.path = Path(path)
        self._ctx = atomic_path(self.path)
        self._tmp = self._ctx.__enter__()

    def _commit(self) -> Path:
        ctx, self._ctx = self._ctx, None
        ctx.__exit__(None, None, None)
        return self.path

    def _discard(self, handles, kind=None, exc=None, tb=None) -> None:
        for h in handles:
            with contextlib.suppress(Exception):
                if h is not None:
                    h.close()
        if self._ctx is not None:
            ctx, self._ctx = self._ctx, None
            with contextlib.suppress(BaseException):
                ctx.__exit__(kind or RuntimeError, exc or RuntimeError("aborted"), tb)


class SignalWriter(_AtomicOutput):
    """Write signals to Parquet, CSV or TSV in chunks, atomically, in bounded memory.

    ``write(chunk)`` takes ``{name: 1-D array}`` with the same names every time; rows are
    buffered up to :data:`CHUNK_ROWS` and written as one Parquet row group or one CSV append.
    ``close(metadata)`` writes the rest and ``metadata`` (Parquet: JSON under the schema key
    ``palpate``), then renames the temporary file onto the target.  Used as a context
    manager, an exception removes the temporary file and leaves no output behind.

    Parameters
    ----------
    path : str or Path
        Output file (.parquet, .csv or .tsv).
    names : sequence of str
        Signal names, in column order.
    """

    def __init__(self, path: str | Path, names):
        self._open(path)
        self.fmt = format_of(self.path)
        self.names = list(names)
        self._buf: list[dict] = []
        self._rows = 0
        self._writer = None
        self._fh = None
        self.rows_written = 0

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None:
            self.abort(kind, exc, tb)
        elif self._ctx is not None:
            self.close()
        return False

    def write(self, chunk: dict) -> None:
        """Append a chunk of rows.

        Parameters
        ----------
        chunk : dict
            ``{name: 1-D array}`` with the writer's names and equal lengths.
        """
        n = len(chunk[self.names[0]]) if self.names else 0
        if n == 0:
            return
        if not self._buf and n >= CHUNK_ROWS:  # big enough: written as it is, no copy
            self._write_rows({k: np.asarray(chunk[k], dtype=np.float64) for k in self.names})
            return
        self._buf.append({k: np.array(chunk[k], dtype=np.float64) for k in self.names})
        self._rows += n
        if self._rows >= CHUNK_ROWS:
            self._flush()

    def _flush(self) -> None:
        if not self._buf:
            return
        if len(self._buf) == 1:
            cols = self._buf[0]
        else:
            cols = {k: np.concatenate([b[k] for b in self._buf]) for k in self.names}
        self._buf, self._rows = [], 0
        self._write_rows(cols)

    def _write_rows(self, cols: dict) -> None:
        if self.fmt == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq
            table = pa.Table.from_arrays([_arrow_array(cols[k]) for k in self.names],
                                         names=self.names)
            if self._writer is None:  # float columns: dictionary encoding only costs time
                self._writer = pq.ParquetWriter(self._tmp, table.schema, use_dictionary=False)
            self._writer.write_table(table)
        else:
            delim = "," if self.fmt == "csv" else "\t"
            if self._fh is None:
                self._fh = open(self._tmp, "w", encoding="utf-8")
                self._fh.write(delim.join(self.names) + "\n")
            data = np.column_stack([cols[k] for k in self.names])
            np.savetxt(self._fh, data, fmt="%.17g", delimiter=delim)
        self.rows_written += len(cols[self.names[0]]) if self.names else 0

    def close(self, metadata: dict | None = None) -> Path:
        """Write what is buffered, complete the file with ``metadata`` and move it into place; return its path.

        Parameters
        ----------
        metadata : dict, optional
            Stored as JSON under ``palpate`` (Parquet).
        """
        try:
            self._flush()
            if self.fmt == "parquet":
                import pyarrow as pa
                import pyarrow.parquet as pq
                if self._writer is None:  # no rows: an empty table with the columns
                    schema = pa.schema([(k, pa.float64()) for k in self.names])
                    self._writer = pq.ParquetWriter(self._tmp, schema)
                if metadata:
                    self._writer.add_key_value_metadata(
                        {"palpate": json.dumps(metadata, default=json_default)})
                self._writer.close()
            else:
                if self._fh is None:
                    self._fh = open(self._tmp, "w", encoding="utf-8")
                    self._fh.write(("," if self.fmt == "csv" else "\t").join(self.names) + "\n")
                self._fh.close()
        except BaseException as exc:
            self.abort(type(exc), exc, exc.__traceback__)
            raise
        return self._commit()

    def abort(self, kind=None, exc=None, tb=None) -> None:
        """Drop the temporary file (nothing is left behind).

        Parameters
        ----------
        kind : type, optional
            Exception type, as ``__exit__`` receives it (unused).
        exc : BaseException, optional
            The exception (unused).
        tb : traceback, optional
            Its traceback (unused).
        """
        self._discard((self._writer, self._fh), kind, exc, tb)
        self._writer = self._fh = None


def write_signals(path: str | Path, signals: dict, metadata: dict | None = None) -> Path:
    """Write signals (name -> 1-D array) as Parquet, CSV or TSV, atomically.

    Parquet keeps float64 exactly and stores ``metadata`` (e.g. the scenario and summary) as
    JSON in the schema metadata under ``palpate``; CSV/TSV write ``%.17g`` so that values
    round-trip exactly.

    Parameters
    ----------
    path : str or Path
        Output file (.parquet, .csv or .tsv).
    signals : dict
        Signal name -> 1-D array.
    metadata : dict, optional
        Stored as JSON under ``palpate`` (Parquet).
    """
    path = Path(path)
    fmt = format_of(path)
    with atomic_path(path) as tmp:
        if fmt == "parquet":
            import pyarrow.parquet as pq
            table, dict_cols = _parquet_table(signals)
            if metadata:
                table = table.replace_schema_metadata({"palpate": _metadata_json(metadata)})
            pq.write_table(table, tmp, use_dictionary=dict_cols, row_group_size=PARQUET_ROW_GROUP)
        else:
            _write_text(tmp, signals, "," if fmt == "csv" else "\t")
    return path


#: Rows per Parquet row group of :func:`write_signals`.
PARQUET_ROW_GROUP = 1 << 18


def _metadata_json(metadata: dict) -> str:
    return json.dumps(metadata, default=json_default)


def _parquet_table(signals: dict):
    """The Arrow table of ``signals`` and the columns to dictionary-encode: only the
    integer/flag ones (on 10^6 distinct floats it is tried and abandoned, which triples the
    writing time)."""
    import pyarrow as pa
    table = pa.Table.from_arrays([_arrow_array(v) for v in signals.values()],
                                 names=list(signals))
    return table, [n for n, v in signals.items() if np.asarray(v).dtype.kind != "f"]


def _write_text(tmp, signals: dict, delim: str) -> None:
    names = list(signals)
    data = np.column_stack([np.asarray(signals[n], dtype=float) for n in names])
    np.savetxt(tmp, data, fmt="%.17g", delimiter=delim, header=delim.join(names), comments="")


class BackgroundWrite(_AtomicOutput):
    """:func:`write_signals` split in two, so that the bulk of a Parquet file is encoded in a
    worker thread (pyarrow releases the GIL) while the caller computes what goes into its
    metadata; :meth:`finish` adds the metadata, closes the file and renames it into place,
    :meth:`abort` leaves nothing behind.  CSV and TSV are written by :meth:`finish`.

    Parameters
    ----------
    path : str or Path
        The output file (format from the suffix, as :func:`write_signals`).
    signals : dict
        Name -> 1-D array; not modified while the write runs.
    """

    def __init__(self, path: str | Path, signals: dict):
        self._open(path)
        self._signals = signals
        self._writer = None
        self._error = None
        self._thread = None
        if format_of(self.path) == "parquet":
            import threading
            self._thread = threading.Thread(target=self._encode, name="palpate-write",
                                            daemon=True)
            self._thread.start()

    def _encode(self):
        try:
            import pyarrow.parquet as pq
            table, dict_cols = _parquet_table(self._signals)
            self._writer = pq.ParquetWriter(self._tmp, table.schema, use_dictionary=dict_cols)
            self._writer.write_table(table, row_group_size=PARQUET_ROW_GROUP)
        except BaseException as exc:  # re-raised by finish() in the caller's thread
            self._error = exc

    def finish(self, metadata: dict | None = None) -> Path:
        """Complete the file with ``metadata`` (JSON under ``palpate``) and move it into
        place.

        Parameters
        ----------
        metadata : dict, optional
            Stored as JSON under ``palpate``.
        """
        try:
            if self._thread is None:
                fmt = format_of(self.path)
                _write_text(self._tmp, self._signals, "," if fmt == "csv" else "\t")
            else:
                self._thread.join()
                if self._error is not None:
                    raise self._error
                if metadata:
                    self._writer.add_key_value_metadata({"palpate": _metadata_json(metadata)})
                self._writer.close()
        except BaseException as exc:
            self.abort(type(exc), exc, exc.__traceback__)
            raise
        return self._commit()

    def abort(self, kind=None, exc=None, tb=None) -> None:
        """Stop and remove the temporary file.

        Parameters
        ----------
        kind : type, optional
            Exception type, as ``__exit__`` receives it (unused).
        exc : BaseException, optional
            The exception (unused).
        tb : traceback, optional
            Its traceback (unused).
        """
        if self._thread is not None:
            self._thread.join()
        self._discard((self._writer,), kind, exc, tb)
        self._writer = None


_ARROW_TYPES = {"f8": "float64", "f4": "float32", "i8": "int64", "i4": "int32", "i2": "int16",
                "i1": "int8", "u1": "uint8"}


def _arrow_array(v):
    """A pyarrow array over a numpy array's memory (pyarrow.array() imports pandas, which
    costs a quarter of a second per process)."""
    import pyarrow as pa
    a = np.ascontiguousarray(v)
    key = a.dtype.str.lstrip("<=|")
    if a.ndim == 1 and key in _ARROW_TYPES and a.dtype.byteorder in "=<|":
        return pa.Array.from_buffers(getattr(pa, _ARROW_TYPES[key])(), a.shape[0],
                                     [None, pa.py_buffer(a)])
    return pa.array(a)


def read_signals(path: str | Path) -> tuple[dict, dict]:
    """Read a run written by :func:`write_signals`: ``(signals, metadata)``.

    Parameters
    ----------
    path : str or Path
        A .parquet, .csv or .tsv file.
    """
    path = Path(path)
    fmt = format_of(path)
    if fmt == "parquet":
        import pyarrow.parquet as pq
        table = pq.read_table(path)
        meta = dict(table.schema.metadata or {})
        meta.update(pq.read_metadata(path).metadata or {})  # key-value pairs of the footer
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

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Raises
    ------
    RecordingError
        Naming the file, row and column of the first bad value.
    """
    path = Path(path)
    text = read_text(path, "force profile", RecordingError)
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


# Recordings of real rigs (readers live in palpate.recordings.reader; re-exported here).
from .reader import Recording, inspect_file, open_table, read_recording
from .table import RecordingTable
from .units import parse_unit

__all__ += ["Recording", "RecordingTable", "read_recording", "inspect_file", "open_table",
            "parse_unit"]
