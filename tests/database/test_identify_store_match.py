"""palpate identify --store / --match: real Ecoflex specimens and synthetic KV and HC materials."""
import json
import subprocess
import sys

import numpy as np
import pytest

from palpate.database import gap, open_database
from palpate.identification.pipeline import identify
from palpate.models import HuntCrossley, KelvinVoigt

ECOFLEX = ("--time", "Time (s)", "--position", "Compression (mm)", "--force", "Load (N)",
           "--range", "0:0.01")


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "palpate", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_ecoflex_specimens_match_their_own_material(tmp_path, data_dir):
    db = tmp_path / "ecoflex.db"
    eco = data_dir / "ecoflex"
    for name in ("EF10_0T_A1", "EF30_0T_A1"):
        r = _cli("identify", eco / f"{name}.csv", *ECOFLEX, "--store", db, "--tag", "ecoflex",
                 "--json")
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["stored"]["name"] == name
    with open_database(db) as d:
        entries = d.entries(tag="ecoflex")
        assert [e.name for e in entries] == ["EF10_0T_A1", "EF30_0T_A1"]
        for e in entries:  # constant-speed compression: λ is not identifiable, and said so
            assert e.identifiable["damping"] is False and e.parameters["damping"] == 0.0
            assert e.penetration_range[1] <= 0.01 + 1e-12
            assert e.source["sha256"] and e.source["kind"] == "recording"
    for query, own in (("EF10_0T_A2", "EF10_0T_A1"), ("EF30_0T_A2", "EF30_0T_A1")):
        r = _cli("identify", eco / f"{query}.csv", *ECOFLEX, "--match", db, "--json")
        assert r.returncode == 0, r.stderr
        s = json.loads(r.stdout)
        ranking = s["match"]
        assert [m["name"] for m in ranking][0] == own, ranking
        assert set(ranking[0]) >= {"id", "name", "distance"}
        assert s["match_gap"] == pytest.approx(ranking[1]["distance"] - ranking[0]["distance"])
        # one material's specimens push back within ~5 % of the force scale; the other
        # material is many times farther
        assert ranking[0]["distance"] < 0.1 and s["match_gap"] > 0.3
    r = _cli("identify", eco / "EF10_0T_A2.csv", *ECOFLEX, "--match", db, "--top", "1",
             "--json")
    assert r.returncode == 0 and len(json.loads(r.stdout)["match"]) == 1


def test_match_against_a_missing_database_exits_2_before_work(tmp_path, data_dir):
    r = _cli("identify", data_dir / "ecoflex" / "EF10_0T_A2.csv", *ECOFLEX, "--match",
             tmp_path / "none.db")
    assert r.returncode == 2 and "no such database" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def _recording(path, law, rng, noise, depth, rate=1000.0, seconds=4.0):
    """A palpation: approach, then pushes of varying speed (so λ is excited), retract."""
    t = np.arange(int(seconds * rate)) / rate
    surface = 0.01
    push = depth * np.clip(np.sin(2 * np.pi * 0.6 * t) + 0.3 * np.sin(2 * np.pi * 2.3 * t),
                           0.0, None) / 1.3
    x = surface - 0.002 + 0.002 * np.minimum(t / 0.5, 1.0) + push
    delta = np.maximum(x - surface, 0.0)
    v = np.gradient(x, t)
    f = np.where(delta > 0, law.force(delta, v), 0.0) + noise * rng.standard_normal(t.size)
    np.savetxt(path, np.column_stack([t, x, f]), delimiter=",", header="t,x,f", comments="",
               fmt="%.17g")
    return path


MATERIALS = {
    "soft-kv": ("kv", KelvinVoigt(600.0, 15.0)),
    "firm-kv": ("kv", KelvinVoigt(900.0, 25.0)),
    "gel-hc": ("hc", HuntCrossley(4e4, 3e3, 1.5)),
    "tissue-hc": ("hc", HuntCrossley(2.5e4, 1.5e3, 1.35)),
}


@pytest.mark.parametrize("noise", [0.0, 0.05])
def test_synthetic_materials_rank_themselves_first(tmp_path, noise):
    rng = np.random.default_rng(5)
    db = open_database(tmp_path / "synthetic.db")
    kw = dict(time="t", position="x", force="f", env_position=0.01)
    for name, (model, law) in MATERIALS.items():
        rec = _recording(tmp_path / f"{name}.csv", law, rng, noise, depth=0.006)
        db.store(identify(rec, model=model, **kw), name=name, tags=[model])
    matcher = db.matcher()
    for name, (model, law) in MATERIALS.items():
        rec = _recording(tmp_path / f"{name}-2.csv", law, rng, noise, depth=0.005)
        ranking = matcher.rank(identify(rec, model=model, **kw))
        assert ranking[0]["name"] == name, ranking
        assert gap(ranking) > 0.1, ranking
    db.close()
