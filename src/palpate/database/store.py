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
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import sqlite3
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

from ..errors import PalpateInputError
from . import schema
from .entries import PARAMETERS, Entry, entry_from_identification, entry_from_run
from .._numbers import finite_or_none

__all__ = ["Database", "DatabaseError", "open_database", "SignalStore"]

#: Seconds a writer waits for another writer's transaction (SQLite busy timeout).
BUSY_TIMEOUT = 60.0
#: Advisory lock key of palpate's PostgreSQL write transactions.
_PG_LOCK = 0x70616C70  # "palp"
_EXPORT_FORMAT = "palpate-entries"
_EXPORT_VERSION = 1
_SQLITE_MAGIC = b"SQLite format 3\x00"


class DatabaseError(PalpateInputError):
    """The database cannot be used: not a database, corrupted, newer schema, unknown entry."""


def _redact(url: str) -> str:
    return re.sub(r"//([^:/@]+):[^@]*@", r"//\1:***@", url)


# -- content-addressed signal files ------------------------------------------------------------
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
    """Parquet files named by their sha256, in ``root/<sha[:2]>/<sha>.parquet``."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def path(self, sha: str) -> Path:
        return self.root / sha[:2] / f"{sha}.parquet"

    def exists(self, sha: str) -> bool:
        return self.path(sha).is_file()

    def stage(self, signals: dict) -> tuple[Path, str, int]:
        """Write ``signals`` (name -> 1-D array) to a temporary file: ``(tmp, sha256, rows)``."""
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
        """Write a file's bytes (already known to hash to ``sha``) to a temporary file."""
        self.root.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".parquet", dir=self.root)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        return Path(tmp)

    def commit(self, tmp: Path, sha: str) -> None:
        """Move a staged file into place (inside the write transaction)."""
        final = self.path(sha)
        if final.is_file():
            os.unlink(tmp)
            return
        final.parent.mkdir(exist_ok=True)
        os.replace(tmp, final)
        _fsync_dir(final.parent)

    def read(self, sha: str) -> dict:
        import pyarrow.parquet as pq
        path = self.path(sha)
        if not path.is_file():
            raise DatabaseError(f"{path}: signal file of sha256 {sha} is missing")
        table = pq.read_table(path)
        return {n: table.column(n).to_numpy() for n in table.column_names}

    def read_bytes(self, sha: str) -> bytes:
        path = self.path(sha)
        try:
            return path.read_bytes()
        except OSError:
            raise DatabaseError(f"{path}: signal file of sha256 {sha} is missing") from None

    def files(self) -> list[Path]:
        return sorted(self.root.glob("??/*.parquet")) if self.root.is_dir() else []


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


# -- backends --------------------------------------------------------------------------------
class _SQLite:
    dialect = "sqlite"
    errors = (sqlite3.DatabaseError,)

    def __init__(self, path: Path, create: bool, busy_timeout: float, check: bool):
        self.path = path
        self.name = str(path)
        exists = path.exists()
        if not exists and not create:
            raise DatabaseError(f"{path}: no such database")
        if not exists and not path.parent.is_dir():
            raise DatabaseError(f"{path}: directory {path.parent} does not exist")
        if exists:
            self._precheck(check)
        try:
            self.conn = sqlite3.connect(path, timeout=busy_timeout, isolation_level=None,
                                        check_same_thread=False)
            self.conn.execute(f"PRAGMA busy_timeout = {int(busy_timeout * 1000)}")
            mode = self.conn.execute("PRAGMA journal_mode").fetchone()[0]
            if mode.lower() != "wal":
                self.conn.execute("PRAGMA journal_mode = WAL")
            self.conn.execute("PRAGMA foreign_keys = ON")
        except sqlite3.DatabaseError as exc:
            raise DatabaseError(f"{path}: not a usable SQLite database ({exc})") from None

    def _precheck(self, check: bool) -> None:
        """Refuse, without writing a byte, what is not a sound palpate database."""
        path = self.path
        try:
            size = path.stat().st_size
            with open(path, "rb") as f:
                head = f.read(100)
        except OSError as exc:
            raise DatabaseError(f"{path}: cannot read: {exc.strerror}") from None
        if size == 0:
            return  # an empty file is an empty database
        if len(head) < 100 or head[:16] != _SQLITE_MAGIC:
            raise DatabaseError(f"{path}: not a SQLite database")
        page = int.from_bytes(head[16:18], "big")
        page = 65536 if page == 1 else page
        pages = int.from_bytes(head[28:32], "big")
        header_valid = head[24:28] == head[92:96]
        wal = Path(f"{path}-wal")
        if (page < 512 or size % page) or (header_valid and pages and not wal.exists()
                                           and size < pages * page):
            raise DatabaseError(f"{path}: truncated or corrupted SQLite database "
                                f"({size} bytes, header says {pages} pages of {page})")
        uri = f"file:{path.resolve()}?mode=ro"
        try:
            ro = sqlite3.connect(uri, uri=True, timeout=BUSY_TIMEOUT)
        except sqlite3.DatabaseError as exc:
            raise DatabaseError(f"{path}: cannot open: {exc}") from None
        try:
            tables = {r[0] for r in ro.execute("SELECT name FROM sqlite_master "
                                               "WHERE type = 'table'")}
            if check:
                res = ro.execute("PRAGMA quick_check").fetchall()
                if [r[0] for r in res] != ["ok"]:
                    raise DatabaseError(f"{path}: corrupted SQLite database ({res[0][0]})")
            if tables and "palpate_schema" not in tables:
                raise DatabaseError(f"{path}: a SQLite database, but not a palpate database "
                                    f"(tables: {', '.join(sorted(tables))})")
            if tables:
                _check_version(self.name, ro.execute(
                    "SELECT MAX(version) FROM palpate_schema").fetchone()[0])
        except sqlite3.DatabaseError as exc:
            raise DatabaseError(f"{path}: corrupted or not a SQLite database ({exc})") from None
        finally:
            ro.close()

    def sql(self, text: str) -> str:
        return text

    def begin_write(self, cur):
        cur.execute("BEGIN IMMEDIATE")

    def begin_read(self, cur):
        cur.execute("BEGIN")

    def commit(self):
        self.conn.execute("COMMIT")

    def rollback(self):
        with contextlib.suppress(sqlite3.Error):
            self.conn.execute("ROLLBACK")

    def has_table(self, cur, name) -> bool:
        return cur.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?",
                           (name,)).fetchone() is not None

    def close(self):
        self.conn.close()


class _PostgreSQL:
    dialect = "postgresql"

    def __init__(self, url: str, busy_timeout: float):
        try:
            import psycopg
        except ImportError:
            raise DatabaseError(f"{_redact(url)}: PostgreSQL needs psycopg "
                                "(pip install 'psycopg[binary]')") from None
        self.errors = (psycopg.Error,)
        self.name = _redact(url)
        try:
            self.conn = psycopg.connect(url, autocommit=True,
                                        connect_timeout=max(1, int(min(busy_timeout, 30))))
        except psycopg.Error as exc:
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise DatabaseError(f"{self.name}: cannot connect: {msg}") from None
        with self.conn.cursor() as cur:
            if self.has_table(cur, "palpate_schema"):
                cur.execute("SELECT MAX(version) FROM palpate_schema")
                _check_version(self.name, cur.fetchone()[0])

    def sql(self, text: str) -> str:
        return text.replace("?", "%s")

    def begin_write(self, cur):
        cur.execute("BEGIN")
        cur.execute("SELECT pg_advisory_xact_lock(%s)", (_PG_LOCK,))

    def begin_read(self, cur):
        cur.execute("BEGIN ISOLATION LEVEL REPEATABLE READ")

    def commit(self):
        self.conn.execute("COMMIT")

    def rollback(self):
        with contextlib.suppress(Exception):
            self.conn.execute("ROLLBACK")

    def has_table(self, cur, name) -> bool:
        cur.execute("SELECT to_regclass(%s)", (name,))
        return cur.fetchone()[0] is not None

    def close(self):
        self.conn.close()


def _check_version(name, version):
    if version is None:
        return
    if int(version) > schema.SCHEMA_VERSION:
        from .._version import __version__
        raise DatabaseError(f"{name}: written by a newer palpate (schema {int(version)}; "
                            f"palpate {__version__} reads up to {schema.SCHEMA_VERSION}): "
                            "upgrade palpate")


# -- the database ----------------------------------------------------------------------------
_ENTRY_COLUMNS = (
    "name", "model", "method", "stiffness", "damping", "exponent", "std_stiffness",
    "std_damping", "std_exponent", "covariance", "penetration_min", "penetration_max",
    "velocity_min", "velocity_max", "force_max", "contact_time", "contact_position", "rmse",
    "nrmse", "samples", "options", "offline", "identifiable", "warnings", "summary",
    "source_id", "signals_sha256", "signals_rows", "palpate_version", "created_at")
_SOURCE_COLUMNS = ("kind", "sha256", "path", "format", "columns", "scales", "sample_rate",
                   "duration", "units", "scenario", "signals_sha256")
_JSON_SOURCE = ("columns", "scales", "units", "scenario")


def _dumps(o) -> str | None:
    if o is None:
        return None
    from .entries import json_ready
    return json.dumps(json_ready(o), allow_nan=False, sort_keys=True)


def _loads(s):
    return None if s is None else json.loads(s)


def _f(x):
    return math.nan if x is None else float(x)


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
            self.backend = _PostgreSQL(url, busy_timeout)
            signals_dir = signals_dir or os.environ.get("PALPATE_SIGNALS_DIR")
            if not signals_dir:
                self.backend.close()
                raise DatabaseError(f"{self.backend.name}: a PostgreSQL database needs a "
                                    "signal folder: set PALPATE_SIGNALS_DIR (or pass "
                                    "signals_dir)")
        else:
            path = Path(url)
            self.backend = _SQLite(path, create, busy_timeout, check)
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
            yield _Cursor(cur, b)
            b.commit()
        except b.errors as exc:
            b.rollback()
            raise DatabaseError(f"{self.name}: {_first_line(exc)}") from None
        except BaseException:
            b.rollback()
            raise
        finally:
            cur.close()

    def _migrate(self):
        from .._version import __version__
        with self._transaction(write=False) as cur:
            version = self._version(cur)
        _check_version(self.name, version)
        if version == schema.SCHEMA_VERSION:
            return
        with self._transaction(write=True) as cur:
            version = self._version(cur)  # another process may have migrated meanwhile
            _check_version(self.name, version)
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
        self.backend.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- writing --------------------------------------------------------------------------------
    def store(self, obj, name: str | None = None, tags=()) -> Entry:
        """Store an identification (:func:`palpate.identify`) or a simulated
        :class:`~palpate.simulation.Run` as a new entry; returns it with its id."""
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

        ``source_signals``: the source run's own signals (a dict), or ``"same"`` when they are
        ``signals`` (a simulated run stored directly), or None.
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
                entry.id = self._insert_rows(cur, entry)
            return entry
        finally:
            for tmp, _, _ in staged:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)

    def _insert_rows(self, cur, e: Entry) -> int:
        s = e.source
        vals = [s.get(k) if k not in _JSON_SOURCE else _dumps(s.get(k))
                for k in _SOURCE_COLUMNS]
        vals[_SOURCE_COLUMNS.index("sample_rate")] = finite_or_none(s.get("sample_rate"))
        vals[_SOURCE_COLUMNS.index("duration")] = finite_or_none(s.get("duration"))
        source_id = cur.one(f"INSERT INTO sources ({', '.join(_SOURCE_COLUMNS)}) VALUES "
                            f"({', '.join('?' * len(_SOURCE_COLUMNS))}) RETURNING id",
                            vals)[0]
        p, sd = e.parameters, e.std
        row = (e.name, e.model, e.method, float(p["stiffness"]), float(p["damping"]),
               float(p["exponent"]), finite_or_none(sd.get("stiffness")),
               finite_or_none(sd.get("damping")), finite_or_none(sd.get("exponent")),
               _dumps(np.asarray(e.covariance).tolist()),
               float(e.penetration_range[0]), float(e.penetration_range[1]),
               float(e.velocity_range[0]), float(e.velocity_range[1]), finite_or_none(e.force_max),
               finite_or_none(e.contact.get("time")), finite_or_none(e.contact.get("position")),
               finite_or_none(e.fit.get("rmse")), finite_or_none(e.fit.get("nrmse")),
               None if e.samples is None else int(e.samples), _dumps(e.options),
               _dumps(e.offline), _dumps(e.identifiable), _dumps(list(e.warnings)),
               _dumps(e.summary), source_id, e.signals_sha256, int(e.signals_rows),
               e.palpate_version, e.created_at)
        entry_id = cur.one(f"INSERT INTO entries ({', '.join(_ENTRY_COLUMNS)}) VALUES "
                           f"({', '.join('?' * len(_ENTRY_COLUMNS))}) RETURNING id", row)[0]
        for tag in e.tags:
            cur.execute("INSERT INTO tags (entry_id, tag) VALUES (?, ?)", (entry_id, tag))
        return int(entry_id)

    def delete(self, ref) -> Entry:
        """Delete an entry (by id or name); removes signal files nothing references any more."""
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
        """All entries (oldest first), optionally those with ``tag`` or of ``model``."""
        with self._transaction(write=False) as cur:
            rows = cur.all(self._select() + " ORDER BY e.id")
            tags = self._tags(cur)
        out = [self._entry(r, tags) for r in rows]
        if tag is not None:
            out = [e for e in out if tag in e.tags]
        if model is not None:
            out = [e for e in out if e.model == model]
        return out

    def get(self, ref) -> Entry:
        """The entry with id ``ref`` (int or digits) or name ``ref``."""
        with self._transaction(write=False) as cur:
            return self._get(cur, ref)

    def _get(self, cur, ref) -> Entry:
        text = str(ref).strip()
        if isinstance(ref, (int, np.integer)) or text.isdigit():
            rows = cur.all(self._select() + " WHERE e.id = ?", (int(text),))
            if not rows:
                raise DatabaseError(f"{self.name}: no entry with id {text}")
        else:
            rows = cur.all(self._select() + " WHERE e.name = ? ORDER BY e.id", (text,))
            if not rows:
                raise DatabaseError(f"{self.name}: no entry named {text!r}")
            if len(rows) > 1:
                ids = ", ".join(str(r[0]) for r in rows)
                raise DatabaseError(f"{self.name}: {len(rows)} entries are named {text!r} "
                                    f"(ids {ids}); give an id")
        return self._entry(rows[0], self._tags(cur, rows[0][0]))

    def _select(self) -> str:
        cols = ", ".join(f"e.{c}" for c in _ENTRY_COLUMNS)
        scols = ", ".join(f"s.{c}" for c in _SOURCE_COLUMNS)
        return (f"SELECT e.id, {cols}, s.id, {scols} FROM entries e "
                "JOIN sources s ON s.id = e.source_id")

    def _tags(self, cur, entry_id=None) -> dict:
        if entry_id is None:
            rows = cur.all("SELECT entry_id, tag FROM tags ORDER BY tag")
        else:
            rows = cur.all("SELECT entry_id, tag FROM tags WHERE entry_id = ? ORDER BY tag",
                           (entry_id,))
        out: dict = {}
        for eid, tag in rows:
            out.setdefault(int(eid), []).append(tag)
        return out

    def _entry(self, row, tags) -> Entry:
        n = len(_ENTRY_COLUMNS)
        r = dict(zip(_ENTRY_COLUMNS, row[1:1 + n]))
        src = dict(zip(_SOURCE_COLUMNS, row[2 + n:]))
        for k in _JSON_SOURCE:
            src[k] = _loads(src[k])
        src["id"] = int(row[1 + n])
        eid = int(row[0])
        return Entry(
            id=eid, name=r["name"], model=r["model"], method=r["method"],
            parameters={k: float(r[k]) for k in PARAMETERS},
            std={k: _f(r[f"std_{k}"]) for k in PARAMETERS},
            covariance=np.asarray(_loads(r["covariance"]), dtype=float),
            penetration_range=(float(r["penetration_min"]), float(r["penetration_max"])),
            velocity_range=(float(r["velocity_min"]), float(r["velocity_max"])),
            force_max=None if r["force_max"] is None else float(r["force_max"]),
            contact={"time": r["contact_time"], "position": r["contact_position"]},
            fit={"rmse": r["rmse"], "nrmse": r["nrmse"]},
            samples=None if r["samples"] is None else int(r["samples"]),
            options=_loads(r["options"]) or {}, offline=_loads(r["offline"]),
            identifiable=_loads(r["identifiable"]) or {}, warnings=_loads(r["warnings"]) or [],
            summary=_loads(r["summary"]) or {}, source=src, tags=tuple(tags.get(eid, ())),
            signals_sha256=r["signals_sha256"], signals_rows=int(r["signals_rows"]),
            palpate_version=r["palpate_version"], created_at=r["created_at"])

    def signals(self, ref) -> dict:
        """The per-sample signals and estimates of an entry (name -> array)."""
        e = ref if isinstance(ref, Entry) else self.get(ref)
        return self.signals_store.read(e.signals_sha256)

    def source_signals(self, ref) -> dict | None:
        """The source run's own signals (simulated sources), or None."""
        e = ref if isinstance(ref, Entry) else self.get(ref)
        sha = e.source.get("signals_sha256")
        return None if not sha else self.signals_store.read(sha)

    def matcher(self, tag: str | None = None, **options):
        """A :class:`~palpate.database.matching.Matcher` over every entry (or those tagged).

        Reads only the columns the distance needs, straight into the packed arrays.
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
        """Write entries and their signal files as one portable zip file (atomically)."""
        from ..recordings.io import atomic_path
        entries = [self.get(r) for r in refs]
        path = Path(path)
        with atomic_path(path) as tmp:
            with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED) as z:
                doc = {"format": _EXPORT_FORMAT, "version": _EXPORT_VERSION,
                       "schema": schema.SCHEMA_VERSION,
                       "entries": [_exported(e) for e in entries]}
                z.writestr("entries.json", json.dumps(doc, indent=1, sort_keys=True))
                done = set()
                for e in entries:
                    for sha in (e.signals_sha256, e.source.get("signals_sha256")):
                        if sha and sha not in done:
                            z.writestr(f"signals/{sha}.parquet",
                                       self.signals_store.read_bytes(sha))
                            done.add(sha)
        return path

    def import_file(self, path: str | Path) -> list[Entry]:
        """Add the entries of an export file (new ids; names, tags, values and hashes kept).

        All or nothing: every entry is parsed and every signal file checked against its
        sha256 before one transaction adds them all.
        """
        path = Path(path)
        z, doc = read_export(path)
        entries = [_imported(d, path) for d in doc["entries"]]
        staged: dict[str, Path] = {}
        try:
            with z:
                for e in entries:
                    for sha in (e.signals_sha256, e.source.get("signals_sha256")):
                        if not sha or sha in staged:
                            continue
                        try:
                            data = z.read(f"signals/{sha}.parquet")
                        except KeyError:
                            raise DatabaseError(f"{path}: signal file {sha} is missing") \
                                from None
                        if hashlib.sha256(data).hexdigest() != sha:
                            raise DatabaseError(f"{path}: signal file {sha} does not match "
                                                "its sha256")
                        staged[sha] = self.signals_store.stage_bytes(data, sha)
            with self._transaction(write=True) as cur:
                for sha, tmp in staged.items():
                    self.signals_store.commit(tmp, sha)
                for e in entries:
                    e.id = self._insert_rows(cur, e)
        finally:
            for tmp in staged.values():
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)
        return entries


def read_export(path) -> tuple[zipfile.ZipFile, dict]:
    """Open an export file and read its index: ``(zipfile, document)``; refuses anything else."""
    path = Path(path)
    try:
        z = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise DatabaseError(f"{path}: not a palpate export file ({exc})") from None
    try:
        doc = json.loads(z.read("entries.json"))
        if doc.get("format") != _EXPORT_FORMAT or not isinstance(doc.get("entries"), list):
            raise ValueError("no palpate entries")
    except (KeyError, ValueError, AttributeError) as exc:
        z.close()
        raise DatabaseError(f"{path}: not a palpate export file ({exc})") from None
    if int(doc.get("version", 0)) > _EXPORT_VERSION:
        z.close()
        raise DatabaseError(f"{path}: written by a newer palpate (export version "
                            f"{doc['version']})")
    return z, doc


def _exported(e: Entry) -> dict:
    d = e.to_json()
    d.pop("id", None)
    d["source"] = {k: v for k, v in d["source"].items() if k != "id"}
    # floats exactly (JSON repr round-trips); NaN as null
    return d


def _imported(d: dict, path) -> Entry:
    try:
        return Entry(
            name=d["name"], model=d["model"], method=d["method"],
            parameters={k: float(d["parameters"][k]) for k in PARAMETERS},
            std={k: _f(d["std"].get(k)) for k in PARAMETERS},
            covariance=np.asarray(d["covariance"], dtype=float),
            penetration_range=tuple(d["penetration_range"]),
            velocity_range=tuple(d["velocity_range"]), force_max=d.get("force_max"),
            contact=d.get("contact") or {}, fit=d.get("fit") or {}, samples=d.get("samples"),
            options=d.get("options") or {}, offline=d.get("offline"),
            identifiable=d.get("identifiable") or {}, warnings=d.get("warnings") or [],
            summary=d.get("summary") or {}, source=d.get("source") or {},
            tags=tuple(d.get("tags") or ()), signals_sha256=d["signals_sha256"],
            signals_rows=int(d["signals_rows"]), palpate_version=d.get("palpate_version"),
            created_at=d.get("created_at"))
    except (KeyError, TypeError, ValueError) as exc:
        raise DatabaseError(f"{path}: malformed entry ({exc})") from None


class _Cursor:
    """A cursor that speaks the backend's placeholder style."""

    def __init__(self, cur, backend):
        self.cur = cur
        self.b = backend

    def execute(self, sql, params=()):
        self.cur.execute(self.b.sql(sql), params)
        return self.cur

    def one(self, sql, params=()):
        return self.execute(sql, params).fetchone()

    def all(self, sql, params=()):
        return self.execute(sql, params).fetchall()


def _first_line(exc) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def open_database(url, signals_dir=None, **options) -> Database:
    """Open (or create) a haptic database; see :class:`Database`."""
    return Database(url, signals_dir, **options)
