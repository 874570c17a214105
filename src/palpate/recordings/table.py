"""What every recording format shares: :class:`RecordingTable` (columns addressable by name,
index or path) and the helpers of its subclasses -- a column found by its name or index, a
pyarrow column as a float64 array, a number test and a column's statistics."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import RecordingError
from .units import parse_unit

__all__ = ["RecordingTable", "resolve_column", "to_numpy", "is_number", "column_stats"]


class RecordingTable:
    """Columns of a file, addressable by name, index or (MATLAB) path.

    Subclasses implement :meth:`column` returning ``(values, label, unit, locate)`` where
    ``locate(i)`` names the i-th sample in error messages (line number, element).

    Parameters
    ----------
    path : Path
        The file (named in the error messages).
    """

    format = ""

    def __init__(self, path: Path):
        self.path = path

    def column(self, spec, role: str):  # pragma: no cover - abstract
        """One column of the file, as read (not yet converted to SI).

        Parameters
        ----------
        spec : str or int
            Column specification: a name (with or without its unit), a 0-based index, or a
            MATLAB path such as ``scope.signals[1]:1``.
        role : str
            The column's role (``"time"``, ``"position"``, ``"force"``, ``"velocity"``),
            named in the error messages.

        Returns
        -------
        values : ndarray of float64
            The column's values.
        label : str
            The column's name or path.
        unit : str or None
            Its unit as read (e.g. from a header ``Load (N)``), or None.
        locate : callable
            ``locate(i)`` names the i-th sample in error messages (line number, row,
            element).

        Raises
        ------
        RecordingError
            For a specification that matches no column, or a column that is not numeric.
        """
        raise NotImplementedError

    def describe(self) -> dict:  # pragma: no cover - abstract
        """What the file holds, JSON-ready (``palpate inspect``): its ``format`` and its
        ``columns`` (index, name, unit and statistics) or MATLAB ``variables``."""
        raise NotImplementedError


def is_number(s: str) -> bool:
    """Whether the text cell ``s`` (surrounding blanks ignored) parses as a float."""
    s = s.strip()
    if not s:
        return False
    try:
        float(s)
        return True
    except ValueError:
        return False


def resolve_column(path, names: list[str], spec, role: str) -> str:
    """The column name that a column specification means in a table of named columns.

    Parameters
    ----------
    path : Path
        The file, named in the error.
    names : list of str
        The table's column names, in order.
    spec : str or int
        A 0-based index (``2`` or ``"2"``, unless a column is named so), an exact name, or a
        name without its unit (``"Load"`` for ``"Load (N)"``), case-insensitive.
    role : str
        The column's role (``"time"``, ``"position"`` ...), named in the error.

    Raises
    ------
    RecordingError
        For an index out of range or a name that matches no column or several.
    """
    if isinstance(spec, (int, np.integer)) or (isinstance(spec, str) and spec.strip().isdigit()
                                                and spec.strip() not in names):
        i = int(spec)
        if not 0 <= i < len(names):
            raise RecordingError(f"{path}: --{role} {spec}: column index out of range "
                                 f"(the file has {len(names)} columns, 0-{len(names) - 1})")
        return names[i]
    spec = str(spec).strip()
    if spec in names:
        return spec
    bases = [n for n in names if parse_unit(n)[0].lower() == spec.lower()
             or n.lower() == spec.lower()]
    if len(bases) == 1:
        return bases[0]
    raise RecordingError(f"{path}: --{role} {spec!r}: no such column (columns: "
                         + ", ".join(repr(n) for n in names) + ")")


def to_numpy(col) -> np.ndarray:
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


def column_stats(a: np.ndarray) -> dict:
    """``type``, ``shape``, ``nan`` and ``inf`` counts, finite ``min`` and ``max`` (None when
    no value is finite) of a column, JSON-ready (``palpate inspect``)."""
    a = np.asarray(a, dtype=float)
    fin = np.isfinite(a)
    return {"type": "float64", "shape": list(a.shape), "nan": int(np.isnan(a).sum()),
            "inf": int(np.isinf(a).sum()),
            "min": float(a[fin].min()) if fin.any() else None,
            "max": float(a[fin].max()) if fin.any() else None}
