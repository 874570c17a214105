"""The same store on a real PostgreSQL server, started by the test (Debian's postgresql).

The server runs from a temporary folder with a unix socket only (no TCP), as the ``postgres``
user when the tests run as root (``initdb`` refuses root), and is stopped at teardown.
"""
import glob
import json
import os
import pwd
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest
from conftest import import_extra

from palpate import simulate
from palpate.database import DatabaseError, open_database


def _binaries():
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    if found:
        return os.path.dirname(found[-1])
    initdb = shutil.which("initdb")
    return os.path.dirname(initdb) if initdb else None


@pytest.fixture(scope="module")
def pg_url():
    psycopg = import_extra("psycopg")
    bindir = _binaries()
    if bindir is None:
        pytest.skip("PostgreSQL server binaries (initdb, postgres) not found: install the "
                    "Debian package 'postgresql'")
    root = os.geteuid() == 0
    prefix = []
    if root:
        try:
            pw = pwd.getpwnam("postgres")
        except KeyError:
            pytest.skip("running as root and there is no 'postgres' user to run the server")
        prefix = ["runuser", "-u", "postgres", "--"]
    base = tempfile.mkdtemp(prefix="palpate-pg-")
    if root:
        os.chown(base, pw.pw_uid, pw.pw_gid)
    data = os.path.join(base, "data")
    r = subprocess.run(prefix + [f"{bindir}/initdb", "-D", data, "-A", "trust", "-U",
                                 "postgres", "--no-sync"], capture_output=True, text=True,
                       timeout=120)
    if r.returncode != 0:
        shutil.rmtree(base, ignore_errors=True)
        pytest.skip(f"initdb failed: {r.stderr.strip().splitlines()[-1:]}")
    port = 5400 + os.getpid() % 500
    server = subprocess.Popen(prefix + [f"{bindir}/postgres", "-D", data, "-k", base,
                                        "-c", "listen_addresses=", "-p", str(port),
                                        "-c", "fsync=off"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    url = f"postgresql://postgres@/postgres?host={base}&port={port}"
    deadline = time.monotonic() + 30
    while True:
        try:
            psycopg.connect(url, connect_timeout=2).close()
            break
        except psycopg.OperationalError:
            if server.poll() is not None or time.monotonic() > deadline:
                err = server.stderr.read().decode(errors="replace") if server.poll() is not None \
                    else "timeout"
                server.kill()
                shutil.rmtree(base, ignore_errors=True)
                pytest.skip(f"the PostgreSQL server did not start: {err.strip()[-300:]}")
            time.sleep(0.2)
    yield url
    _stop(server, data)
    server.stderr.close()
    shutil.rmtree(base, ignore_errors=True)


def _stop(server, data):
    """Fast shutdown: SIGINT to the postmaster itself (runuser does not forward it)."""
    try:
        with open(os.path.join(data, "postmaster.pid")) as f:
            pid = int(f.readline())
    except (OSError, ValueError):
        pid = server.pid
    for sig in (signal.SIGINT, signal.SIGQUIT):
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            break
        try:
            server.wait(timeout=20)
            break
        except subprocess.TimeoutExpired:
            continue
    if server.poll() is None:
        os.kill(pid, signal.SIGKILL)
        server.wait(timeout=20)


@pytest.fixture()
def pg(pg_url, tmp_path):
    import psycopg
    with psycopg.connect(pg_url, autocommit=True) as con:
        for t in ("tags", "entries", "sources", "palpate_schema"):
            con.execute(f"DROP TABLE IF EXISTS {t} CASCADE")
    return pg_url, tmp_path / "signals"


@pytest.fixture(scope="module")
def runs():
    return [simulate("kv-7.4.1", simulation__steps=30000),
            simulate("hc-7.4.2", simulation__steps=30000)]


def test_postgresql_store_read_match_and_round_trip_with_sqlite(pg, runs, tmp_path):
    url, signals = pg
    with open_database(url, signals) as db:
        stored = [db.store(r, tags=["sim"]) for r in runs]
        entries = db.entries()
        assert [e.name for e in entries] == ["kv-7.4.1", "hc-7.4.2"]
        assert entries[1].parameters == stored[1].parameters
        np.testing.assert_array_equal(db.signals(entries[0])["f_contact"],
                                      runs[0].signals["f_contact"])
        ranking = db.matcher().rank(entries[1])
        assert ranking[0]["id"] == entries[1].id and ranking[0]["distance"] == 0.0
        db.export([e.id for e in entries], tmp_path / "x.zip")
    # PostgreSQL -> SQLite -> PostgreSQL keeps values and hashes
    with open_database(tmp_path / "lite.db") as lite:
        imported = lite.import_file(tmp_path / "x.zip")
        lite.export([e.id for e in imported], tmp_path / "y.zip")
    with open_database(url, signals) as db:
        again = db.import_file(tmp_path / "y.zip")
        for a, b in zip(entries, again):
            ja, jb = a.to_json(), db.get(b.id).to_json()
            ja.pop("id"), jb.pop("id"), ja["source"].pop("id"), jb["source"].pop("id")
            assert ja == jb
        assert db.delete(again[0].id).name == "kv-7.4.1"
        assert len(db.entries()) == 3


def test_postgresql_schema_is_the_portable_one(pg):
    import psycopg
    url, signals = pg
    open_database(url, signals).close()
    with psycopg.connect(url) as con:
        cols = con.execute("SELECT column_name, data_type FROM information_schema.columns "
                           "WHERE table_name = 'entries' ORDER BY ordinal_position").fetchall()
    import sqlite3
    lite = sqlite3.connect(":memory:")
    from palpate.database import schema
    for stmt in schema.statements(1, "sqlite"):
        lite.execute(stmt)
    lite_cols = [r[1] for r in lite.execute("PRAGMA table_info(entries)")]
    assert [c[0] for c in cols] == lite_cols
    assert dict(cols)["stiffness"] == "double precision"


def test_postgresql_newer_schema_and_unknown_entry(pg):
    import psycopg
    url, signals = pg
    open_database(url, signals).close()
    env = dict(os.environ, PALPATE_SIGNALS_DIR=str(signals))
    r = subprocess.run([sys.executable, "-m", "palpate", "db", "show", url, "7"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2 and "no entry with id 7" in r.stderr
    with psycopg.connect(url, autocommit=True) as con:
        con.execute("UPDATE palpate_schema SET version = version + 1")
    with pytest.raises(DatabaseError, match="newer palpate"):
        open_database(url, signals)
    r = subprocess.run([sys.executable, "-m", "palpate", "db", "list", url, "--json"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "newer palpate" in r.stderr


_WRITER = """
import sys
from palpate import simulate
from palpate.database import open_database
run = simulate("kv-7.4.1", simulation__steps=20000)
with open_database(sys.argv[1], sys.argv[2]) as db:
    for i in range(5):
        db.store(run, name=f"{sys.argv[3]}-{i}")
"""


def test_postgresql_two_concurrent_writers(pg):
    url, signals = pg
    open_database(url, signals).close()
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER, url, str(signals), n],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for n in ("a", "b")]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1] for o in outs]
    with open_database(url, signals) as db:
        names = sorted(e.name for e in db.entries())
        assert names == sorted(f"{n}-{i}" for n in "ab" for i in range(5))
        for e in db.entries():
            assert db.signals_store.path(e.signals_sha256).is_file()
    r = subprocess.run([sys.executable, "-m", "palpate", "db", "list", url, "--json"],
                       capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, PALPATE_SIGNALS_DIR=str(signals)))
    assert r.returncode == 0 and len(json.loads(r.stdout)) == 10
