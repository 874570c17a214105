"""palpate.database: storing, reading, export/import, bad databases and identifiers, CLI."""
import hashlib
import json
import sqlite3
import subprocess
import sys

import numpy as np
import pytest

from palpate import simulate
from palpate.database import SCHEMA_VERSION, DatabaseError, open_database
from palpate.estimation.fitting import fit_kelvin_voigt
from palpate.database.entries import rfob_regressors


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "palpate", *map(str, args)],
                          capture_output=True, text=True, timeout=300, **kw)


@pytest.fixture(scope="module")
def runs():
    return {p: simulate(p) for p in ("kv-7.4.1", "hc-7.4.2")}


@pytest.fixture()
def db_path(tmp_path, runs):
    path = tmp_path / "haptics.db"
    with open_database(path) as db:
        db.store(runs["kv-7.4.1"], tags=["sim", "kv"])
        db.store(runs["hc-7.4.2"], name="soft", tags=["sim"])
    return path


def _file_digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_store_reads_back_the_run_and_its_identification(db_path, runs):
    with open_database(db_path) as db:
        assert db.schema_version == SCHEMA_VERSION
        kv, hc = db.entries()
        assert (kv.name, hc.name) == ("kv-7.4.1", "soft")
        assert kv.tags == ("kv", "sim") and hc.tags == ("sim",)
        assert [e.id for e in db.entries(tag="kv")] == [kv.id]
        # the stored parameters are the offline fit of the run's own signals, and they are the
        # least-squares fit a user gets from the stored signals (independent refit)
        s = db.signals(kv)
        run = runs["kv-7.4.1"]
        for k in run.signals:
            np.testing.assert_array_equal(s[k], run.signals[k])
        c = s["penetration"] > 0
        first = np.argmax(c) - 5
        x, v, f, a, dt = rfob_regressors(run.scenario, s)
        assert a == pytest.approx(1 - (1 - 600 * 1e-4) ** 10) and dt == pytest.approx(1e-3)
        ref = fit_kelvin_voigt(x[first:], v[first:], f[first:], observer_cutoff=a / dt,
                               sample_time=dt)
        assert kv.parameters == pytest.approx(ref.parameters, rel=1e-12)
        # against the truth: the RFOB's timing between logged rows and its inertia residual
        # are modelled, so even the small damping of hc-7.4.2 comes out (it was 2600 without)
        assert kv.parameters["stiffness"] == pytest.approx(1000.0, rel=1e-3)
        assert kv.parameters["damping"] == pytest.approx(100.0, rel=1e-3)
        assert hc.parameters["stiffness"] == pytest.approx(1e4, rel=1e-3)
        assert hc.parameters["damping"] == pytest.approx(1e3, rel=2e-3)
        assert hc.parameters["exponent"] == pytest.approx(1.2, rel=1e-3)
        # the covariance is symmetric and its diagonal is the std
        cov = hc.covariance
        np.testing.assert_array_equal(cov, cov.T)
        assert np.sqrt(np.diag(cov)) == pytest.approx([hc.std[k] for k in
                                                       ("stiffness", "damping", "exponent")])
        assert kv.source["kind"] == "simulation"
        assert kv.source["scenario"]["environment"]["model"] == "kelvin-voigt"
        assert kv.source["signals_sha256"] == kv.signals_sha256
        # content addressed: the file's name is the sha256 of its bytes
        path = db.signals_store.path(kv.signals_sha256)
        assert hashlib.sha256(path.read_bytes()).hexdigest() == kv.signals_sha256
        assert db.get("soft").id == hc.id and db.get(str(hc.id)).name == "soft"


def test_sqlite_is_in_wal_mode_with_the_schema_tables(db_path):
    con = sqlite3.connect(db_path)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert {"palpate_schema", "entries", "sources", "tags"} <= tables
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()


def test_export_import_round_trip_is_identical(db_path, tmp_path):
    out = tmp_path / "two.palpate.zip"
    r = _cli("db", "export", db_path, "kv-7.4.1", "soft", "-o", out)
    assert r.returncode == 0, r.stderr
    other = tmp_path / "other.db"
    r = _cli("db", "import", other, out, "--json")
    assert r.returncode == 0, r.stderr
    imported = json.loads(r.stdout)
    with open_database(db_path) as a, open_database(other) as b:
        for ea, brief in zip(a.entries(), imported):
            eb = b.get(brief["id"])
            ja, jb = ea.to_json(), eb.to_json()
            ja.pop("id"), jb.pop("id"), ja["source"].pop("id"), jb["source"].pop("id")
            assert ja == jb
            assert ea.parameters == eb.parameters and ea.signals_sha256 == eb.signals_sha256
            sa, sb = a.signals(ea), b.signals(eb)
            assert sa.keys() == sb.keys()
            for k in sa:
                np.testing.assert_array_equal(sa[k], sb[k])
            assert _file_digest(b.signals_store.path(eb.signals_sha256)) == eb.signals_sha256


def test_list_show_delete_cli(db_path):
    r = _cli("db", "list", db_path, "--json")
    assert r.returncode == 0, r.stderr
    items = json.loads(r.stdout)
    assert [i["name"] for i in items] == ["kv-7.4.1", "soft"]
    for i in items:
        assert set(i) >= {"id", "name", "model", "parameters"}
        assert set(i["parameters"]) == {"stiffness", "damping", "exponent"}
    r = _cli("db", "show", db_path, "soft", "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["model"] == "hunt-crossley"
    with open_database(db_path) as db:
        sha = db.get("soft").signals_sha256
        path = db.signals_store.path(sha)
    r = _cli("db", "delete", db_path, "soft", "--json")
    assert r.returncode == 0, r.stderr
    assert not path.exists()  # its signal file went with it
    r = _cli("db", "list", db_path, "--json")
    assert [i["name"] for i in json.loads(r.stdout)] == ["kv-7.4.1"]


@pytest.mark.parametrize("args", [("db", "show", "{db}", "99"), ("db", "show", "{db}", "nope"),
                                  ("db", "delete", "{db}", "1", "nope"),
                                  ("db", "export", "{db}", "42", "-o", "{tmp}/x.zip"),
                                  ("reproduce", "{db}", "nope")])
def test_unknown_ids_and_names_exit_2(db_path, tmp_path, args):
    before = _file_digest(db_path)
    r = _cli(*(a.format(db=db_path, tmp=tmp_path) for a in args))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(db_path) in lines[0] and "no entry" in lines[0]
    assert _file_digest(db_path) == before
    assert not (tmp_path / "x.zip").exists()
    with open_database(db_path) as db:
        assert len(db.entries()) == 2  # 'delete 1 nope' deleted nothing


def _checkpointed(path):
    con = sqlite3.connect(path)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.execute("PRAGMA journal_mode = DELETE")
    con.close()


def _corrupt(path):
    data = bytearray(path.read_bytes())
    page = int.from_bytes(data[16:18], "big")
    rng = np.random.default_rng(3)
    for p in range(1, len(data) // page):  # garble the start of every page after the first
        data[p * page:p * page + 64] = rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))


def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])


def _not_a_database(path):
    path.write_text("time,force\n0,1\n")


def _newer_schema(path):
    con = sqlite3.connect(path)
    con.execute("UPDATE palpate_schema SET version = ?", (SCHEMA_VERSION + 1,))
    con.commit()
    con.close()


@pytest.mark.parametrize("damage,words", [(_corrupt, "corrupt"), (_truncate, "truncated"),
                                          (_not_a_database, "not a SQLite database"),
                                          (_newer_schema, "newer palpate")])
def test_bad_databases_exit_2_and_stay_unmodified(db_path, tmp_path, damage, words):
    _checkpointed(db_path)
    damage(db_path)
    before = _file_digest(db_path)
    listing = sorted(p.name for p in tmp_path.iterdir())
    for args in (("db", "list", db_path),
                 ("simulate", "kv-7.4.1", "--set", "simulation.steps=20000", "--store",
                  db_path), ("reproduce", db_path, "1")):
        r = _cli(*args)
        assert r.returncode == 2, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and str(db_path) in lines[0] and words in lines[0], lines
        assert _file_digest(db_path) == before
        assert sorted(p.name for p in tmp_path.iterdir()) == listing
    with pytest.raises(DatabaseError, match=words):
        open_database(db_path)
    assert _file_digest(db_path) == before


def test_a_missing_database_is_not_created_by_readers(tmp_path):
    r = _cli("db", "list", tmp_path / "none.db")
    assert r.returncode == 2 and "no such database" in r.stderr
    assert not (tmp_path / "none.db").exists()


def test_migration_from_an_empty_file_and_reopen(tmp_path):
    path = tmp_path / "empty.db"
    path.write_bytes(b"")
    with open_database(path) as db:
        assert db.schema_version == SCHEMA_VERSION and db.entries() == []
    with open_database(path) as db:  # reopening does not migrate twice
        assert db.schema_version == SCHEMA_VERSION


def test_simulate_store_cli(tmp_path):
    db = tmp_path / "h.db"
    r = _cli("simulate", "kv-7.4.1", "--set", "simulation.steps=30000", "--store", db,
             "--name", "short push", "--tag", "a", "--tag", "b", "--json")
    assert r.returncode == 0, r.stderr
    stored = json.loads(r.stdout)["stored"]
    with open_database(db) as d:
        e = d.get(stored["id"])
        assert e.name == "short push" and e.tags == ("a", "b")
        assert e.signals_rows == 3000


def test_forward_migration_keeps_the_entries(db_path, monkeypatch):
    """A palpate with a schema step more migrates an older database forward on open."""
    from palpate.database import schema
    monkeypatch.setattr(schema, "MIGRATIONS", {**schema.MIGRATIONS, SCHEMA_VERSION + 1: (
        "ALTER TABLE entries ADD COLUMN operator_note TEXT",)})
    monkeypatch.setattr(schema, "SCHEMA_VERSION", SCHEMA_VERSION + 1)
    with open_database(db_path) as db:
        assert db.schema_version == SCHEMA_VERSION + 1
        assert [e.name for e in db.entries()] == ["kv-7.4.1", "soft"]
    con = sqlite3.connect(db_path)
    cols = [r[1] for r in con.execute("PRAGMA table_info(entries)")]
    con.close()
    assert "operator_note" in cols
    monkeypatch.undo()  # this palpate (one version behind) now refuses the database
    with pytest.raises(DatabaseError, match="newer palpate"):
        open_database(db_path)


def test_a_bad_export_file_imports_nothing(db_path, tmp_path):
    import zipfile
    good = tmp_path / "good.zip"
    with open_database(db_path) as db:
        db.export([1, 2], good)
    # the second entry's signal file is damaged: nothing of the file is imported
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(bad, "w") as zout:
        names = zin.namelist()
        last = [n for n in names if n.startswith("signals/")][-1]
        for n in names:
            data = zin.read(n)
            zout.writestr(n, data[:-10] if n == last else data)
    target = tmp_path / "target.db"
    with open_database(target) as db:
        with pytest.raises(DatabaseError, match="does not match its sha256"):
            db.import_file(bad)
        assert db.entries() == [] and db.signals_store.files() == []
    # not an export file at all: one line, exit 2, and no database is created
    r = _cli("db", "import", tmp_path / "new.db", db_path)
    assert r.returncode == 2 and "not a palpate export file" in r.stderr
    assert not (tmp_path / "new.db").exists()
