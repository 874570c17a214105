"""Connections of the haptic database: the SQLite (WAL, one file) and PostgreSQL (psycopg)
backends with one interface (placeholders, write and read transactions, the schema table), the
checks on open that refuse what is not a sound palpate database, and the :class:`Cursor` that
speaks the backend's placeholder style.
"""
from __future__ import annotations

import contextlib
import re
import sqlite3
from pathlib import Path

from . import schema
from .errors import DatabaseError

__all__ = ["BUSY_TIMEOUT", "SQLiteBackend", "PostgreSQLBackend", "Cursor", "check_version",
           "first_line"]

#: Seconds a writer waits for another writer's transaction (SQLite busy timeout).
BUSY_TIMEOUT = 60.0
#: Advisory lock key of palpate's PostgreSQL write transactions.
_PG_LOCK = 0x70616C70  # "palp"
_SQLITE_MAGIC = b"SQLite format 3\x00"


def _redact(url: str) -> str:
    return re.sub(r"//([^:/@]+):[^@]*@", r"//\1:***@", url)


class SQLiteBackend:
    """A SQLite database file in WAL mode (autocommit; ``BEGIN IMMEDIATE`` write transactions).

    Parameters
    ----------
    path : Path
        The database file.
    create : bool
        Create the file when it does not exist.
    busy_timeout : float
        Seconds to wait for another writer.
    check : bool
        Run SQLite's ``quick_check`` on an existing file before opening it for writing.
    """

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
                check_version(self.name, ro.execute(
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


class PostgreSQLBackend:
    """A PostgreSQL database through psycopg (autocommit; write transactions serialised by an
    advisory transaction lock, read transactions ``REPEATABLE READ``).

    Parameters
    ----------
    url : str
        ``postgresql://...``.
    busy_timeout : float
        Seconds; the connect timeout is this, within 1 to 30 s.
    """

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
                check_version(self.name, cur.fetchone()[0])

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


def check_version(name, version):
    """Refuse a database written by a newer palpate.

    Parameters
    ----------
    name : str
        The database's name (file path, or the URL without its password), for the message.
    version : int or None
        The schema version the database records (None: no schema yet).

    Raises
    ------
    DatabaseError
        When ``version`` is above :data:`palpate.database.schema.SCHEMA_VERSION`.
    """
    if version is None:
        return
    if int(version) > schema.SCHEMA_VERSION:
        from .._version import __version__
        raise DatabaseError(f"{name}: written by a newer palpate (schema {int(version)}; "
                            f"palpate {__version__} reads up to {schema.SCHEMA_VERSION}): "
                            "upgrade palpate")

class Cursor:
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

def first_line(exc) -> str:
    """The first line of an exception's message (its type's name when it has none).

    Parameters
    ----------
    exc : BaseException
        A backend's error.

    Returns
    -------
    str
    """
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
