"""The haptic database (thesis chapter 1, figure 1.2): keep what was recognised, recognise a
material by matching it against what was kept, and reproduce it
(:mod:`palpate.database.reproduction`).

* :func:`open_database` / :class:`Database` -- SQLite (WAL, one file, the default) or
  PostgreSQL (``postgresql://...``, psycopg) with the same portable schema
  (:mod:`palpate.database.schema`); per-sample signals as Parquet files in a content-addressed
  folder beside the database, referenced by sha256.
* :class:`Entry` -- an identified environment and its source.
* :class:`Matcher` -- ranks entries by their force-space distance to an estimate
  (:mod:`palpate.database.matching`).

docs/database.md describes the schema, the crash-safety ordering and the distance.
"""
from __future__ import annotations

from .entries import Entry, entry_from_identification, entry_from_run
from .errors import DatabaseError
from .matching import Matcher, distance, gap
from .schema import SCHEMA_VERSION
from .signals import SignalStore
from .store import Database, open_database

__all__ = ["open_database", "Database", "DatabaseError", "Entry", "Matcher", "distance", "gap",
           "SCHEMA_VERSION", "SignalStore", "entry_from_identification", "entry_from_run"]
