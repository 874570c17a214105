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

This module holds the :class:`Recording`, the format detection and the two entry points; the
formats are read by :mod:`.text`, :mod:`.parquet` and :mod:`.matlab` (tables of
:mod:`.table`), and the units are those of :mod:`.units`.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RecordingError
from .matlab import MatTable
from .parquet import ParquetTable
from .table import RecordingTable
from .text import TextTable
from .units import UNITS, parse_unit, si_factor

__all__ = ["Recording", "read_recording", "inspect_file", "parse_unit", "UNITS",
           "RecordingTable", "open_table"]


@dataclass
class Recording:
    """A recording in SI units (docs/contracts.md, "Units and signs").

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
        """Build a validated recording from arrays (SI units).

        Parameters
        ----------
        t : array_like, shape (N,)
            Time [s], finite and strictly increasing (at least 2 samples).
        x : array_like, shape (N,)
            Slave position [m].
        f : array_like, shape (N,)
            Contact force [N].
        v : array_like, shape (N,), optional
            Slave velocity [m/s]; default None (derived later).
        name : str, default "arrays"
            Names the recording in error messages.

        Returns
        -------
        Recording
            With ``source`` format ``"arrays"`` (no path), unit scales 1 and the median
            sample rate [Hz].

        Raises
        ------
        RecordingError
            For arrays of different lengths, a non-finite value or a time that does not
            increase.
        """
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
        return ParquetTable(path), None
    if kind in ("mat5", "mat73"):
        return MatTable(path, kind == "mat73"), None
    data = path.read_bytes()
    return TextTable(path, data), data


def open_table(path) -> RecordingTable:
    """Open a recording file as a :class:`RecordingTable` (columns by name, index or path).

    Parameters
    ----------
    path : str or Path
        CSV/TSV/whitespace text, Parquet or MATLAB ``.mat`` (v5 or v7.3); the format is
        detected from the content and suffix.

    Returns
    -------
    RecordingTable
        A :class:`~palpate.recordings.text.TextTable`,
        :class:`~palpate.recordings.parquet.ParquetTable` or
        :class:`~palpate.recordings.matlab.MatTable`.

    Raises
    ------
    RecordingError
        When the file does not exist, is a directory or cannot be read.
    """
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
    ps = _check_scale("position_scale", position_scale)
    fs = _check_scale("force_scale", force_scale)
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
    if isinstance(table, TextTable):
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
        factor, _ = si_factor(unit, role)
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

    Parameters
    ----------
    path : str or Path
        A recording file (any format :func:`read_recording` reads).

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
            factor = si_factor(table.units.get(tcol), "time")[0]
            _time_stats(d, t * factor, tcol)
    else:
        for v in d["variables"]:
            p = v["path"]
            if (p.endswith(".time") or p in ("time", "t")) and v.get("shape") \
                    and max(v["shape"]) > 1:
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
