"""The haptic database: SQLite (default) or PostgreSQL, and its content-addressed signal folder.

Crash safety.  An entry is stored in this order:

1. its signals are written as a Parquet file to a temporary name in the signal folder, hashed
   (sha256) while written and fsync'ed;
2. one write transaction (SQLite ``BEGIN IMMEDIATE``; PostgreSQL an advisory transaction lock)
   renames the file to ``<sha256[:2]>/<sha256>.parquet`` and inserts the source, the entry and
   its tags; then it commits.

A process killed anywhere leaves either the whole entry or no entry, and an entry never
references a missing file: the file is in place before the row that names it commits, and
deleting unlinks a file only inside the write transaction that removed its last reference.
A kill between the rename and the commit can leave an unreferenced file, which
:meth:`Database.collect_garbage` (and every delete) removes.

The database is in five parts besides its schema (:mod:`.schema`) and entries
(:mod:`.entries`): this module (:class:`Database`: transactions, migrations, writing, reading,
matching), :mod:`.backends` (the SQLite and PostgreSQL connections), :mod:`.signals` (the
signal folder, :class:`SignalStore`), :mod:`.rows` (an entry as rows) and :mod:`.exchange`
(the export file); it answers for the names it had before they moved there.
"""
from __future__ import annotations

# names of this module before the split that it keeps (hence F401 is silenced)
import contextlib
import hashlib  # noqa: F401
import json
import math  # noqa: F401
import os
import re  # noqa: F401
import sqlite3  # noqa: F401
import tempfile  # noqa: F401
import time
import zipfile  # noqa: F401
from pathlib import Path

import numpy as np

from ..errors import PalpateInputError  # noqa: F401
from .._numbers import finite_or_none  # noqa: F401
from . import schema
from .backends import (BUSY_TIMEOUT, Cursor, PostgreSQLBackend, SQLiteBackend, check_version,
                       first_line)
from .entries import PARAMETERS, Entry, entry_from_identification, entry_from_run  # noqa: F401
from .errors import DatabaseError
from .exchange import imported_entry, read_export, stage_signals, write_export
from .rows import entry_from_row, insert_entry, select_entries, tags_by_entry
from .signals import SignalStore

__all__ = ["Database", "DatabaseError", "open_database", "SignalStore"]


class Database:
    """A haptic database: entries, their sources and their signal files.

    Parameters
    ----------
    url : str or Path
        A SQLite file (created when missing and ``create``) or ``postgresql://...``.
    signals_dir : str or Path, optional
        The content-addressed signal folder.  Default for SQLite: ``<file>-signals`` beside the
        database; for PostgreSQL it must be given (or ``$PALPATE_SIGNALS_DIR``), a folder every
        client of the lab can reach.
    create : bool
        Create (and initialise) a database that does not exist.
    busy_timeout : float
        Seconds to wait for another writer.
    check : bool
        Run SQLite's ``quick_check`` on open (refuses a corrupted file before touching it).
    """

    def __init__(self, url, signals_dir=None, *, create: bool = True,
                 busy_timeout: float = BUSY_TIMEOUT, check: bool = True):
        url = str(url)
        if url.startswith(("postgresql://", "postgres://")):
            self.backend = PostgreSQLBackend(url, busy_timeout)
            signals_dir = signals_dir or os.environ.get("PALPATE_SIGNALS_DIR")
            if not signals_dir:
                self.backend.close()
                raise DatabaseError(f"{self.backend.name}: a PostgreSQL database needs a "
                                    "signal folder: set PALPATE_SIGNALS_DIR (or pass "
                                    "signals_dir)")
        else:
            path = Path(url)
            self.backend = SQLiteBackend(path, create, busy_timeout, check)
            signals_dir = signals_dir or path.with_name(path.name + "-signals")
        self.name = self.backend.name
        self.signals_store = SignalStore(signals_dir)
        try:
            self._migrate()
        except BaseException:
            self.backend.close()
            raise

    # -- plumbing ------------------------------------------------------------------------------
    @contextlib.contextmanager
    def _transaction(self, write: bool):
        b = self.backend
        cur = b.conn.cursor()
        try:
            (b.begin_write if write else b.begin_read)(cur)
            yield Cursor(cur, b)
            b.commit()
        except b.errors as exc:
            b.rollback()
            raise DatabaseError(f"{self.name}: {first_line(exc)}") from None
        except BaseException:
            b.rollback()
            raise
        finally:
            cur.close()

    def _migrate(self):
        from .._version import __version__
        with self._transaction(write=False) as cur:
            version = self._version(cur)
        check_version(self.name, version)
        if version == schema.SCHEMA_VERSION:
            return
        with self._transaction(write=True) as cur:
            version = self._version(cur)  # another process may have migrated meanwhile
            check_version(self.name, version)
            for v in range(version + 1, schema.SCHEMA_VERSION + 1):
                for stmt in schema.statements(v, self.backend.dialect):
                    cur.execute(stmt)
                cur.execute("DELETE FROM palpate_schema")
                cur.execute("INSERT INTO palpate_schema (version, palpate_version, "
                            "migrated_at) VALUES (?, ?, ?)",
                            (v, __version__, time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                           time.gmtime())))

    def _version(self, cur) -> int:
        if not self.backend.has_table(cur.cur, "palpate_schema"):
            return 0
        return int(cur.one("SELECT MAX(version) FROM palpate_schema")[0] or 0)

    @property
    def schema_version(self) -> int:
        with self._transaction(write=False) as cur:
            return int(cur.one("SELECT MAX(version) FROM palpate_schema")[0])

    def close(self):
        """Close the connection to the database (the object is not usable after)."""
        self.backend.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- writing --------------------------------------------------------------------------------
    def store(self, obj, name: str | None = None, tags=()) -> Entry:
        """Store an identification (:func:`palpate.identify`) or a simulated
        :class:`~palpate.simulation.Run` as a new entry; returns it with its id.

        A simulated run is identified from its own signals, which are stored once as both the
        entry's and the source's; for an identification of a simulated run's file, that
        file's signals are stored as the source's.

        Parameters
        ----------
        obj : palpate.identification.Identification or palpate.simulation.Run
            What to store.
        name : str, optional
            Entry name; default: the recording's or scenario's.
        tags : sequence of str
            Tags of the entry (default none).

        Returns
        -------
        Entry
            The stored entry, with its ``id`` and signal hash.
        """
        from ..simulation.closed_loop import Run
        if isinstance(obj, Run):
            entry, signals = entry_from_run(obj, name=name, tags=tags)
            return self.add(entry, signals, source_signals="same")
        entry, signals = entry_from_identification(obj, name=name, tags=tags)
        source_signals = None
        if entry.source.get("kind") == "simulation" and entry.source.get("path"):
            from ..recordings.io import read_signals
            source_signals, _ = read_signals(entry.source["path"])
        return self.add(entry, signals, source_signals=source_signals)

    def add(self, entry: Entry, signals: dict, source_signals=None) -> Entry:
        """Insert ``entry`` with its per-sample ``signals`` (one transaction).

        Parameters
        ----------
        entry : Entry
            The entry to insert (its ``id``, ``signals_sha256`` and ``signals_rows`` are set).
        signals : dict
            Its per-sample signals and estimates (name -> 1-D array).
        source_signals : dict or "same" or None
            The source run's own signals (a dict), or ``"same"`` when they are ``signals`` (a
            simulated run stored directly), or None (default: no source signals).

        Returns
        -------
        Entry
            ``entry``, with its id.
        """
        staged = [self.signals_store.stage(signals)]
        if isinstance(source_signals, dict):
            staged.append(self.signals_store.stage(source_signals))
        return self._insert(entry, staged, same=source_signals == "same")

    def _insert(self, entry: Entry, staged, same=False) -> Entry:
        store = self.signals_store
        try:
            entry.signals_sha256, entry.signals_rows = staged[0][1], staged[0][2]
            src = dict(entry.source)
            if same:
                src["signals_sha256"] = entry.signals_sha256
                src["sha256"] = src.get("sha256") or entry.signals_sha256
            elif len(staged) > 1:
                src["signals_sha256"] = staged[1][1]
            entry.source = src
            with self._transaction(write=True) as cur:
                for tmp, sha, _ in staged:
                    store.commit(tmp, sha)
                entry.id = insert_entry(cur, entry)
            return entry
        finally:
            for tmp, _, _ in staged:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)


    def delete(self, ref) -> Entry:
        """Delete an entry (by id or name); removes signal files nothing references any more.

        Parameters
        ----------
        ref : int or str
            The entry's id (an int or its digits) or its name (which must be unique).

        Returns
        -------
        Entry
            The deleted entry.
        """
        with self._transaction(write=True) as cur:
            e = self._get(cur, ref)
            cur.execute("DELETE FROM tags WHERE entry_id = ?", (e.id,))
            cur.execute("DELETE FROM entries WHERE id = ?", (e.id,))
            cur.execute("DELETE FROM sources WHERE id = ?", (e.source["id"],))
            self._collect(cur)
        return e

    def collect_garbage(self) -> list[str]:
        """Remove signal files that no entry references (left by a kill before a commit)."""
        with self._transaction(write=True) as cur:
            return self._collect(cur)

    def _collect(self, cur) -> list[str]:
        used = {r[0] for r in cur.all("SELECT signals_sha256 FROM entries")}
        used |= {r[0] for r in cur.all("SELECT signals_sha256 FROM sources "
                                       "WHERE signals_sha256 IS NOT NULL")}
        removed = []
        for path in self.signals_store.files():
            if path.stem not in used:
                path.unlink()
                removed.append(path.stem)
        return removed

    # -- reading --------------------------------------------------------------------------------
    def entries(self, tag: str | None = None, model: str | None = None) -> list[Entry]:
        """All entries (oldest first), optionally those with ``tag`` or of ``model``.

        Parameters
        ----------
        tag : str, optional
            Only the entries with this tag (default: all).
        model : str, optional
            Only the entries of this model, ``"kelvin-voigt"`` or ``"hunt-crossley"``
            (default: all).

        Returns
        -------
        list of Entry
        """
        with self._transaction(write=False) as cur:
            rows = cur.all(select_entries() + " ORDER BY e.id")
            tags = tags_by_entry(cur)
        out = [entry_from_row(r, tags) for r in rows]
        if tag is not None:
            out = [e for e in out if tag in e.tags]
        if model is not None:
            out = [e for e in out if e.model == model]
        return out

    def get(self, ref) -> Entry:
        """The entry with id ``ref`` (int or digits) or name ``ref``.

        Parameters
        ----------
        ref : int or str
            The entry's id (an int or its digits) or its name.

        Returns
        -------
        Entry

        Raises
        ------
        DatabaseError
            When no entry has that id or name, or several entries have that name.
        """
        with self._transaction(write=False) as cur:
            return self._get(cur, ref)

    def _get(self, cur, ref) -> Entry:
        text = str(ref).strip()
        if isinstance(ref, (int, np.integer)) or text.isdigit():
            rows = cur.all(select_entries() + " WHERE e.id = ?", (int(text),))
            if not rows:
                raise DatabaseError(f"{self.name}: no entry with id {text}")
        else:
            rows = cur.all(select_entries() + " WHERE e.name = ? ORDER BY e.id", (text,))
            if not rows:
                raise DatabaseError(f"{self.name}: no entry named {text!r}")
            if len(rows) > 1:
                ids = ", ".join(str(r[0]) for r in rows)
                raise DatabaseError(f"{self.name}: {len(rows)} entries are named {text!r} "
                                    f"(ids {ids}); give an id")
        return entry_from_row(rows[0], tags_by_entry(cur, rows[0][0]))


    def signals(self, ref) -> dict:
        """The per-sample signals and estimates of an entry (name -> array).

        Parameters
        ----------
        ref : Entry or int or str
            The entry, or its id or name (as for :meth:`get`).

        Returns
        -------
        dict
            Signal name -> 1-D array.
        """
        e = ref if isinstance(ref, Entry) else self.get(ref)
        return self.signals_store.read(e.signals_sha256)

    def source_signals(self, ref) -> dict | None:
        """The source run's own signals (simulated sources), or None.

        Parameters
        ----------
        ref : Entry or int or str
            The entry, or its id or name (as for :meth:`get`).

        Returns
        -------
        dict or None
            Signal name -> 1-D array; None when the source has no stored signals.
        """
        e = ref if isinstance(ref, Entry) else self.get(ref)
        sha = e.source.get("signals_sha256")
        return None if not sha else self.signals_store.read(sha)

    def matcher(self, tag: str | None = None, **options):
        """A :class:`~palpate.database.matching.Matcher` over every entry (or those tagged).

        Reads only the columns the distance needs, straight into the packed arrays.

        Parameters
        ----------
        tag : str, optional
            Only the entries with this tag (default: every entry).
        **options
            Passed to :meth:`~palpate.database.matching.Matcher.from_arrays`: ``grid``
            (penetration cells of the quadrature) and ``eps`` (relative force floor of the
            weights).

        Returns
        -------
        palpate.database.matching.Matcher
        """
        from ..core.database import matching as K
        from .matching import Matcher, CODES, pack_cov
        sql = ("SELECT e.id, e.name, e.model, e.stiffness, e.damping, e.exponent, "
               "e.covariance, e.penetration_min, e.penetration_max, e.velocity_min, "
               "e.velocity_max FROM entries e")
        params = ()
        if tag is not None:
            sql += " JOIN tags t ON t.entry_id = e.id WHERE t.tag = ?"
            params = (tag,)
        with self._transaction(write=False) as cur:
            rows = cur.all(sql + " ORDER BY e.id", params)
        models = np.empty((len(rows), K.N_MATCH))
        cov = np.empty((len(rows), 6))
        for i, r in enumerate(rows):
            models[i] = (CODES[r[2]], r[3], r[4], 1.0 if r[2] == "kelvin-voigt" else r[5],
                         r[7], r[8], min(r[9], r[10]), max(r[9], r[10]))
            cov[i] = pack_cov(json.loads(r[6]))
        return Matcher.from_arrays(models, cov, [int(r[0]) for r in rows],
                                   [r[1] for r in rows], **options)

    # -- exchange -------------------------------------------------------------------------------
    def export(self, refs, path: str | Path) -> Path:
        """Write entries and their signal files as one portable zip file (atomically).

        Parameters
        ----------
        refs : iterable of int or str
            The entries, by id or name (as for :meth:`get`).
        path : str or Path
            The export file.

        Returns
        -------
        Path
            The export file written.
        """
        entries = [self.get(r) for r in refs]
        return write_export(entries, self.signals_store, path)

    def import_file(self, path: str | Path) -> list[Entry]:
        """Add the entries of an export file (new ids; names, tags, values and hashes kept).

        All or nothing: every entry is parsed and every signal file checked against its
        sha256 before one transaction adds them all.

        Parameters
        ----------
        path : str or Path
            An export file (written by :meth:`export`).

        Returns
        -------
        list of Entry
            The added entries, with their new ids.
        """
        path = Path(path)
        z, doc = read_export(path)
        entries = [imported_entry(d, path) for d in doc["entries"]]
        staged: dict[str, Path] = {}
        try:
            with z:
                stage_signals(z, entries, path, self.signals_store, staged)
            with self._transaction(write=True) as cur:
                for sha, tmp in staged.items():
                    self.signals_store.commit(tmp, sha)
                for e in entries:
                    e.id = insert_entry(cur, e)
        finally:
            for tmp in staged.values():
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)
        return entries


def open_database(url, signals_dir=None, **options) -> Database:
    """Open (or create) a haptic database; see :class:`Database`.

    Parameters
    ----------
    url : str or Path
        A SQLite file (created when missing, unless ``create=False``) or
        ``postgresql://...``.
    signals_dir : str or Path, optional
        The content-addressed signal folder (default for SQLite: ``<file>-signals`` beside
        the database; for PostgreSQL, ``$PALPATE_SIGNALS_DIR`` when not given).
    **options
        Keyword arguments of :class:`Database`: ``create``, ``busy_timeout`` (s), ``check``.

    Returns
    -------
    Database
    """
    return Database(url, signals_dir, **options)
