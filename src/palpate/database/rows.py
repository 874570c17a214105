"""Entries as rows of the portable schema (:mod:`.schema`): the columns of an entry and of
its source, the JSON text of the documents among them, and the SQL that inserts an entry,
selects entries and reads a row back into an :class:`~palpate.database.entries.Entry`.
"""
from __future__ import annotations

import json
import math

import numpy as np

from .._numbers import finite_or_none
from .entries import PARAMETERS, Entry

__all__ = ["ENTRY_COLUMNS", "SOURCE_COLUMNS", "JSON_SOURCE_COLUMNS", "dumps", "loads",
           "float_or_nan", "insert_entry", "select_entries", "tags_by_entry", "entry_from_row"]

#: Columns of ``entries`` (after ``id``), in the order of the insert and the select.
ENTRY_COLUMNS = (
    "name", "model", "method", "stiffness", "damping", "exponent", "std_stiffness",
    "std_damping", "std_exponent", "covariance", "penetration_min", "penetration_max",
    "velocity_min", "velocity_max", "force_max", "contact_time", "contact_position", "rmse",
    "nrmse", "samples", "options", "offline", "identifiable", "warnings", "summary",
    "source_id", "signals_sha256", "signals_rows", "palpate_version", "created_at")
#: Columns of ``sources`` (after ``id``).
SOURCE_COLUMNS = ("kind", "sha256", "path", "format", "columns", "scales", "sample_rate",
                   "duration", "units", "scenario", "signals_sha256")
#: Columns of ``sources`` that hold JSON documents.
JSON_SOURCE_COLUMNS = ("columns", "scales", "units", "scenario")


def dumps(o) -> str | None:
    """The JSON text of a document column (keys sorted, no NaN), or None for None.

    Parameters
    ----------
    o : object
        A document (dict, list, numbers; numpy values are converted by
        :func:`palpate.database.entries.json_ready`).
    """
    if o is None:
        return None
    from .entries import json_ready
    return json.dumps(json_ready(o), allow_nan=False, sort_keys=True)


def loads(s):
    """The document of a JSON column (None for NULL)."""
    return None if s is None else json.loads(s)


def float_or_nan(x):
    """``float(x)``, NaN for None (a NULL of a nullable number column).

    Parameters
    ----------
    x : float or None
        The column's value (in its own unit).
    """
    return math.nan if x is None else float(x)


def insert_entry(cur, e: Entry) -> int:
    """Insert an entry's source, the entry and its tags (inside a write transaction).

    Parameters
    ----------
    cur : palpate.database.backends.Cursor
        The write transaction's cursor.
    e : Entry
        The entry (its ``signals_sha256`` set; its ``id`` is not used).

    Returns
    -------
    int
        The new entry's id.
    """
    s = e.source
    vals = [s.get(k) if k not in JSON_SOURCE_COLUMNS else dumps(s.get(k))
            for k in SOURCE_COLUMNS]
    vals[SOURCE_COLUMNS.index("sample_rate")] = finite_or_none(s.get("sample_rate"))
    vals[SOURCE_COLUMNS.index("duration")] = finite_or_none(s.get("duration"))
    source_id = cur.one(f"INSERT INTO sources ({', '.join(SOURCE_COLUMNS)}) VALUES "
                        f"({', '.join('?' * len(SOURCE_COLUMNS))}) RETURNING id",
                        vals)[0]
    p, sd = e.parameters, e.std
    row = (e.name, e.model, e.method, float(p["stiffness"]), float(p["damping"]),
           float(p["exponent"]), finite_or_none(sd.get("stiffness")),
           finite_or_none(sd.get("damping")), finite_or_none(sd.get("exponent")),
           dumps(np.asarray(e.covariance).tolist()),
           float(e.penetration_range[0]), float(e.penetration_range[1]),
           float(e.velocity_range[0]), float(e.velocity_range[1]), finite_or_none(e.force_max),
           finite_or_none(e.contact.get("time")), finite_or_none(e.contact.get("position")),
           finite_or_none(e.fit.get("rmse")), finite_or_none(e.fit.get("nrmse")),
           None if e.samples is None else int(e.samples), dumps(e.options),
           dumps(e.offline), dumps(e.identifiable), dumps(list(e.warnings)),
           dumps(e.summary), source_id, e.signals_sha256, int(e.signals_rows),
           e.palpate_version, e.created_at)
    entry_id = cur.one(f"INSERT INTO entries ({', '.join(ENTRY_COLUMNS)}) VALUES "
                       f"({', '.join('?' * len(ENTRY_COLUMNS))}) RETURNING id", row)[0]
    for tag in e.tags:
        cur.execute("INSERT INTO tags (entry_id, tag) VALUES (?, ?)", (entry_id, tag))
    return int(entry_id)

def select_entries() -> str:
    """``SELECT`` of every entry column and its source's (the row :func:`entry_from_row`
    reads): ``e.id``, the :data:`ENTRY_COLUMNS`, ``s.id``, the :data:`SOURCE_COLUMNS`."""
    cols = ", ".join(f"e.{c}" for c in ENTRY_COLUMNS)
    scols = ", ".join(f"s.{c}" for c in SOURCE_COLUMNS)
    return (f"SELECT e.id, {cols}, s.id, {scols} FROM entries e "
            "JOIN sources s ON s.id = e.source_id")

def tags_by_entry(cur, entry_id=None) -> dict:
    """The tags of one entry (or of all): entry id -> its tags, alphabetically.

    Parameters
    ----------
    cur : palpate.database.backends.Cursor
        A transaction's cursor.
    entry_id : int, optional
        The entry; all entries when None.

    Returns
    -------
    dict
    """
    if entry_id is None:
        rows = cur.all("SELECT entry_id, tag FROM tags ORDER BY tag")
    else:
        rows = cur.all("SELECT entry_id, tag FROM tags WHERE entry_id = ? ORDER BY tag",
                       (entry_id,))
    out: dict = {}
    for eid, tag in rows:
        out.setdefault(int(eid), []).append(tag)
    return out

def entry_from_row(row, tags) -> Entry:
    """The :class:`Entry` of a row of :func:`select_entries`.

    Parameters
    ----------
    row : tuple
        The row.
    tags : dict
        Entry id -> tags (:func:`tags_by_entry`).

    Returns
    -------
    Entry
    """
    n = len(ENTRY_COLUMNS)
    r = dict(zip(ENTRY_COLUMNS, row[1:1 + n]))
    src = dict(zip(SOURCE_COLUMNS, row[2 + n:]))
    for k in JSON_SOURCE_COLUMNS:
        src[k] = loads(src[k])
    src["id"] = int(row[1 + n])
    eid = int(row[0])
    return Entry(
        id=eid, name=r["name"], model=r["model"], method=r["method"],
        parameters={k: float(r[k]) for k in PARAMETERS},
        std={k: float_or_nan(r[f"std_{k}"]) for k in PARAMETERS},
        covariance=np.asarray(loads(r["covariance"]), dtype=float),
        penetration_range=(float(r["penetration_min"]), float(r["penetration_max"])),
        velocity_range=(float(r["velocity_min"]), float(r["velocity_max"])),
        force_max=None if r["force_max"] is None else float(r["force_max"]),
        contact={"time": r["contact_time"], "position": r["contact_position"]},
        fit={"rmse": r["rmse"], "nrmse": r["nrmse"]},
        samples=None if r["samples"] is None else int(r["samples"]),
        options=loads(r["options"]) or {}, offline=loads(r["offline"]),
        identifiable=loads(r["identifiable"]) or {}, warnings=loads(r["warnings"]) or [],
        summary=loads(r["summary"]) or {}, source=src, tags=tuple(tags.get(eid, ())),
        signals_sha256=r["signals_sha256"], signals_rows=int(r["signals_rows"]),
        palpate_version=r["palpate_version"], created_at=r["created_at"])
