"""Crash safety and concurrent writers of the SQLite store (real processes, SIGKILL)."""
import hashlib
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import pytest

from palpate import simulate
from palpate.database import open_database

TAGS = ("one", "two", "three")

# What the children store: an entry with 10^5 samples (no simulator: the children start fast).
_ENTRY = """
import numpy as np
from palpate.database import Entry
from palpate.database.entries import _finalise

def make_entry(name, tags, seed=0):
    rng = np.random.default_rng(seed)
    signals = {k: rng.standard_normal(100_000) for k in ("time", "penetration", "velocity",
                                                          "force", "stiffness")}
    e = Entry(name=name, model="kelvin-voigt", method="kelvin-voigt",
              parameters={"stiffness": 1000.0, "damping": 100.0, "exponent": 1.0},
              std={"stiffness": 1.0, "damping": 0.5, "exponent": 0.0},
              covariance=np.diag([1.0, 0.25, 0.0]), penetration_range=(0.0, 0.01),
              velocity_range=(-0.02, 0.02), contact={"time": 1.0, "position": 0.02},
              source={"kind": "recording", "sha256": "ab" * 32, "path": "push.csv"},
              tags=tuple(tags))
    return _finalise(e, signals), signals
"""

# A child that stores one entry and SIGKILLs itself at a chosen point of the store.
_CHILD = _ENTRY + textwrap.dedent("""
    import os, signal, sys
    from palpate.database import backends, store as S, open_database

    db_path, point = sys.argv[1], sys.argv[2]
    entry, signals = make_entry("victim", %r, seed=1)
""" % (TAGS,)) + textwrap.dedent("""

    def die():
        os.kill(os.getpid(), signal.SIGKILL)

    def after(cls, name, when):
        orig = getattr(cls, name)
        def wrapper(self, *a, **k):
            out = orig(self, *a, **k)
            if when(a):
                die()
            return out
        setattr(cls, name, wrapper)

    def before(cls, name):
        orig = getattr(cls, name)
        def wrapper(self, *a, **k):
            die()
        setattr(cls, name, wrapper)

    db = open_database(db_path)  # patched only once open: the store alone is interrupted
    if point == "staged":
        after(S.SignalStore, "stage", lambda a: True)
    elif point == "renamed":
        after(S.SignalStore, "commit", lambda a: True)
    elif point == "source-row":
        after(backends.Cursor, "one", lambda a: a[0].startswith("INSERT INTO sources"))
    elif point == "entry-row":
        after(backends.Cursor, "one", lambda a: a[0].startswith("INSERT INTO entries"))
    elif point == "tag-row":
        after(backends.Cursor, "execute", lambda a: a[0].startswith("INSERT INTO tags"))
    elif point == "before-commit":
        before(backends.SQLiteBackend, "commit")
    elif point == "after-commit":
        after(backends.SQLiteBackend, "commit", lambda a: True)
    db.add(entry, signals, source_signals=signals)
    sys.exit(0)
""")

# A child that stores entries in a loop until it is killed (or has stored `count`).
_LOOP = _ENTRY + textwrap.dedent("""
    import os, sys, time
    from palpate.database import open_database
    db_path, count, name = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    print("ready", flush=True)
    if len(sys.argv) > 4:  # start together
        while not os.path.exists(sys.argv[4]):
            time.sleep(0.005)
    with open_database(db_path) as db:
        for i in range(count):
            entry, signals = make_entry(f"{name}-{i}", %r, seed=i)
            db.add(entry, signals, source_signals=signals)
""" % (TAGS,))


def _check_whole(path, expect_names=None):
    """integrity_check ok; every entry whole (source, all tags, signal file with its hash)."""
    con = sqlite3.connect(path)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert con.execute("PRAGMA foreign_key_check").fetchall() == []
    con.close()
    with open_database(path) as db:
        entries = db.entries()
        for e in entries:
            assert e.source["id"] is not None
            assert set(e.tags) == set(TAGS)
            for sha in (e.signals_sha256, e.source["signals_sha256"]):
                p = db.signals_store.path(sha)
                assert p.is_file(), f"entry {e.id} references a missing file {p}"
                assert hashlib.sha256(p.read_bytes()).hexdigest() == sha
        if expect_names is not None:
            assert [e.name for e in entries] == expect_names
        return entries


@pytest.fixture()
def base_db(tmp_path):
    path = tmp_path / "crash.db"
    with open_database(path) as db:
        db.store(simulate("kv-7.4.1", simulation__steps=20000), name="first", tags=TAGS)
    return path


@pytest.fixture(scope="module")
def make_entry():
    ns = {}
    exec(_ENTRY, ns)
    return ns["make_entry"]


@pytest.mark.parametrize("point,survives", [
    ("staged", False), ("renamed", False), ("source-row", False), ("entry-row", False),
    ("tag-row", False), ("before-commit", False), ("after-commit", True)])
def test_sigkill_at_each_point_of_a_store(base_db, make_entry, point, survives):
    r = subprocess.run([sys.executable, "-c", _CHILD, str(base_db), point],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == -signal.SIGKILL, r.stderr
    names = ["first", "victim"] if survives else ["first"]
    _check_whole(base_db, names)
    with open_database(base_db) as db:
        db.collect_garbage()  # what a kill between rename and commit leaves, goes
        used = {e.signals_sha256 for e in db.entries()}
        assert {p.stem for p in db.signals_store.files()} == used
        entry, signals = make_entry("after", TAGS, seed=2)
        db.add(entry, signals, source_signals=signals)
    _check_whole(base_db, names + ["after"])


def test_sigkill_at_random_moments_of_a_storing_loop(base_db):
    delays = (0.05, 0.2, 0.45)
    for i, delay in enumerate(delays):
        p = subprocess.Popen([sys.executable, "-c", _LOOP, str(base_db), "1000", f"loop{i}"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert p.stdout.readline().strip() == "ready"
        time.sleep(delay)
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=60)
        p.stdout.close()
        p.stderr.close()
        entries = _check_whole(base_db)
        assert entries[0].name == "first"


def test_two_concurrent_writers_both_succeed(tmp_path):
    path = tmp_path / "shared.db"
    go = tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, "-c", _LOOP, str(path), "6", name, str(go)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name in ("a", "b")]
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    go.touch()
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1] for o in outs]
    entries = _check_whole(path)
    assert sorted(e.name for e in entries) == sorted(f"{n}-{i}" for n in "ab" for i in range(6))
