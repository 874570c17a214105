"""The portable export file of the haptic database: a zip of ``entries.json`` (the entries,
floats exactly, NaN as null) and ``signals/<sha256>.parquet`` (their signal files), written
atomically (:func:`write_export`), read and checked (:func:`read_export`,
:func:`imported_entry`, :func:`stage_signals`) before an import adds anything.
"""
from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from . import schema
from .entries import PARAMETERS, Entry
from .errors import DatabaseError
from .rows import float_or_nan

__all__ = ["EXPORT_FORMAT", "EXPORT_VERSION", "read_export", "write_export", "stage_signals",
           "exported_entry", "imported_entry"]

#: ``format`` of ``entries.json``.
EXPORT_FORMAT = "palpate-entries"
#: ``version`` of ``entries.json`` written by this palpate (a newer one is refused).
EXPORT_VERSION = 1


def write_export(entries, signals_store, path) -> Path:
    """Write entries and their signal files as one portable zip file (atomically).

    Parameters
    ----------
    entries : list of Entry
        The entries (read from the database).
    signals_store : palpate.database.signals.SignalStore
        Where their signal files are.
    path : str or Path
        The export file.

    Returns
    -------
    Path
    """
    from ..recordings.io import atomic_path
    path = Path(path)
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED) as z:
            doc = {"format": EXPORT_FORMAT, "version": EXPORT_VERSION,
                   "schema": schema.SCHEMA_VERSION,
                   "entries": [exported_entry(e) for e in entries]}
            z.writestr("entries.json", json.dumps(doc, indent=1, sort_keys=True))
            done = set()
            for e in entries:
                for sha in (e.signals_sha256, e.source.get("signals_sha256")):
                    if sha and sha not in done:
                        z.writestr(f"signals/{sha}.parquet",
                                   signals_store.read_bytes(sha))
                        done.add(sha)
    return path


def stage_signals(z, entries, path, signals_store, staged) -> None:
    """Stage the signal files of imported entries, each checked against its sha256.

    Parameters
    ----------
    z : zipfile.ZipFile
        The open export file.
    entries : list of Entry
        Its entries (:func:`imported_entry`).
    path : Path
        The export file's path, for the messages.
    signals_store : palpate.database.signals.SignalStore
        The database's signal folder (the files are staged there, under temporary names).
    staged : dict
        sha256 -> staged temporary file, filled in place (so that the caller can remove what
        was staged when a later file fails).

    Raises
    ------
    DatabaseError
        For a missing signal file, or one that does not match its sha256.
    """
    for e in entries:
        for sha in (e.signals_sha256, e.source.get("signals_sha256")):
            if not sha or sha in staged:
                continue
            try:
                data = z.read(f"signals/{sha}.parquet")
            except KeyError:
                raise DatabaseError(f"{path}: signal file {sha} is missing") from None
            if hashlib.sha256(data).hexdigest() != sha:
                raise DatabaseError(f"{path}: signal file {sha} does not match "
                                    "its sha256")
            staged[sha] = signals_store.stage_bytes(data, sha)


def read_export(path) -> tuple[zipfile.ZipFile, dict]:
    """Open an export file and read its index: ``(zipfile, document)``; refuses anything else."""
    path = Path(path)
    try:
        z = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise DatabaseError(f"{path}: not a palpate export file ({exc})") from None
    try:
        doc = json.loads(z.read("entries.json"))
        if doc.get("format") != EXPORT_FORMAT or not isinstance(doc.get("entries"), list):
            raise ValueError("no palpate entries")
    except (KeyError, ValueError, AttributeError) as exc:
        z.close()
        raise DatabaseError(f"{path}: not a palpate export file ({exc})") from None
    if int(doc.get("version", 0)) > EXPORT_VERSION:
        z.close()
        raise DatabaseError(f"{path}: written by a newer palpate (export version "
                            f"{doc['version']})")
    return z, doc


def exported_entry(e: Entry) -> dict:
    """The document of an entry in ``entries.json``: its JSON without the database's ids."""
    d = e.to_json()
    d.pop("id", None)
    d["source"] = {k: v for k, v in d["source"].items() if k != "id"}
    # floats exactly (JSON repr round-trips); NaN as null
    return d


def imported_entry(d: dict, path) -> Entry:
    """The :class:`Entry` of a document of ``entries.json`` (no id yet).

    Parameters
    ----------
    d : dict
        The document.
    path : Path
        The export file's path, for the message.

    Raises
    ------
    DatabaseError
        For a malformed document.
    """
    try:
        return Entry(
            name=d["name"], model=d["model"], method=d["method"],
            parameters={k: float(d["parameters"][k]) for k in PARAMETERS},
            std={k: float_or_nan(d["std"].get(k)) for k in PARAMETERS},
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
