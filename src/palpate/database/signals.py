"""The content-addressed signal folder of the haptic database: Parquet files named by their
sha256 (:class:`SignalStore`), staged under a temporary name (hashed and fsync'ed while
written) and moved into place inside the write transaction that references them.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import DatabaseError

__all__ = ["SignalStore"]


class _HashingFile:
    """A write-only file object that hashes what passes through it."""

    def __init__(self, f):
        self.f = f
        self.sha = hashlib.sha256()
        self.closed = False

    def write(self, b):
        self.sha.update(b)
        return self.f.write(b)

    def flush(self):
        self.f.flush()

    def tell(self):
        return self.f.tell()


class SignalStore:
    """Parquet files named by their sha256, in ``root/<sha[:2]>/<sha>.parquet``.

    Parameters
    ----------
    root : str or Path
        The signal folder (created on the first write).
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def path(self, sha: str) -> Path:
        """Where the signal file of ``sha`` is (or would be).

        Parameters
        ----------
        sha : str
            sha256 of the file (hex digest).

        Returns
        -------
        Path
            ``root/<sha[:2]>/<sha>.parquet``; the file need not exist.
        """
        return self.root / sha[:2] / f"{sha}.parquet"

    def exists(self, sha: str) -> bool:
        """Whether the signal file of ``sha`` is in the folder.

        Parameters
        ----------
        sha : str
            sha256 of the file (hex digest).

        Returns
        -------
        bool
        """
        return self.path(sha).is_file()

    def stage(self, signals: dict) -> tuple[Path, str, int]:
        """Write ``signals`` to a temporary file in the folder, hashed and fsync'ed.

        Parameters
        ----------
        signals : dict
            Signal name -> 1-D array, all of one length (the columns of the Parquet file;
            the columns that are not floats are dictionary-encoded).

        Returns
        -------
        tmp : Path
            The temporary file (``.tmp-*.parquet`` in the folder), to :meth:`commit`.
        sha256 : str
            sha256 of its bytes (hex digest).
        rows : int
            Its number of rows (samples).
        """
        import pyarrow as pa
        import pyarrow.parquet as pq
        self.root.mkdir(exist_ok=True)
        cols = {k: np.asarray(v) for k, v in signals.items()}
        table = pa.table(cols)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".parquet", dir=self.root)
        try:
            with os.fdopen(fd, "wb") as f:
                h = _HashingFile(f)
                # dictionary encoding only for the columns that are not floats
                dict_cols = [k for k, v in cols.items() if v.dtype.kind not in "fc"]
                pq.write_table(table, pa.PythonFile(h, mode="w"), use_dictionary=dict_cols)
                f.flush()
                os.fsync(f.fileno())
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            raise
        return Path(tmp), h.sha.hexdigest(), table.num_rows

    def stage_bytes(self, data: bytes, sha: str) -> Path:
        """Write a file's bytes (already known to hash to ``sha``) to a temporary file.

        Parameters
        ----------
        data : bytes
            The whole Parquet file.
        sha : str
            Its sha256 (hex digest), checked by the caller; not checked here.

        Returns
        -------
        Path
            The temporary file (``.tmp-*.parquet`` in the folder), to :meth:`commit`.
        """
        self.root.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".parquet", dir=self.root)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        return Path(tmp)

    def commit(self, tmp: Path, sha: str) -> None:
        """Move a staged file into place (inside the write transaction).

        When a file of that sha256 is already in place, the staged one is removed instead.

        Parameters
        ----------
        tmp : Path
            The staged file (from :meth:`stage` or :meth:`stage_bytes`).
        sha : str
            Its sha256 (hex digest), which names the final file.
        """
        final = self.path(sha)
        if final.is_file():
            os.unlink(tmp)
            return
        final.parent.mkdir(exist_ok=True)
        os.replace(tmp, final)
        _fsync_dir(final.parent)

    def read(self, sha: str) -> dict:
        """The signals of a stored file.

        Parameters
        ----------
        sha : str
            sha256 of the file (hex digest).

        Returns
        -------
        dict
            Signal name -> 1-D array.

        Raises
        ------
        DatabaseError
            When the file is missing.
        """
        import pyarrow.parquet as pq
        path = self.path(sha)
        if not path.is_file():
            raise DatabaseError(f"{path}: signal file of sha256 {sha} is missing")
        table = pq.read_table(path)
        return {n: table.column(n).to_numpy() for n in table.column_names}

    def read_bytes(self, sha: str) -> bytes:
        """The bytes of a stored file (as written to an export file).

        Parameters
        ----------
        sha : str
            sha256 of the file (hex digest).

        Returns
        -------
        bytes

        Raises
        ------
        DatabaseError
            When the file is missing or cannot be read.
        """
        path = self.path(sha)
        try:
            return path.read_bytes()
        except OSError:
            raise DatabaseError(f"{path}: signal file of sha256 {sha} is missing") from None

    def files(self) -> list[Path]:
        """Every signal file in the folder, sorted (empty when the folder does not exist)."""
        return sorted(self.root.glob("??/*.parquet")) if self.root.is_dir() else []


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
