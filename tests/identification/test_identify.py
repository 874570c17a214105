"""palpate identify / palpate.identify on the real recordings and on synthetic recordings with
known truth; the offline reference is scipy.optimize.least_squares (palpate.estimation.fitting)
and, for the synthetic ones, the truth itself."""
import json
import subprocess
import sys

import numpy as np
import pytest

import palpate
from palpate.cli.entry import main

MAT = dict(time="scope.time", position="scope.signals[0]:1", force="scope.signals[1]:1",
           position_scale=0.075, force_scale=1 / 0.075)
ECO = dict(time="Time (s)", position="Compression (mm)", force="Load (N)")


def _tue(data_dir, name, **kw):
    return palpate.identify(data_dir / "tue-1dof" / f"{name}.mat", **MAT, **kw)


# ----------------------------------------------------------------------------- real data
def test_spring_online_kv_matches_offline(data_dir):
    r = _tue(data_dir, "question1a_spring", model="kv")
    s = r.summary
    assert s["sign_flipped"] is True
    assert s["contact"]["episodes"] == 1
    ep = s["episodes"][0]
    assert ep["online"]["stiffness"] == pytest.approx(ep["offline"]["parameters"]["stiffness"],
                                                      rel=0.03)
    assert s["parameters"]["stiffness"] == pytest.approx(
        s["offline"]["parameters"]["stiffness"], rel=0.03)


def test_m2_foam_default_hc_beats_kv(data_dir):
    hc = _tue(data_dir, "m2_question1a_foam").summary
    kv = _tue(data_dir, "m2_question1a_foam", model="kv").summary
    assert hc["method"] == "profile" and hc["sign_flipped"] is False
    assert hc["fit"]["nrmse"] < kv["fit"]["nrmse"]
    assert hc["offline"]["nrmse"] < kv["offline"]["nrmse"]
    assert hc["contact"]["episodes"] == 5
    # each press has its own contact position
    assert len({round(e["contact_position"], 6) for e in hc["episodes"]}) == 5


def test_question1a_foam_reports_both(data_dir):
    for model in ("kv", "hc"):
        s = _tue(data_dir, "question1a_foam", model=model).summary
        assert s["sign_flipped"] is True
        assert 0 < s["fit"]["nrmse"] < 1 and 0 < s["offline"]["nrmse"] < 1


def test_rigid_one_episode_per_impact(data_dir):
    from scipy.signal import find_peaks
    rec = palpate.recordings.read_recording(data_dir / "tue-1dof" / "question1a_rigid.mat", **MAT)
    peaks, _ = find_peaks(rec.f, height=2.0, distance=int(0.2 * rec.sample_rate))
    s = _tue(data_dir, "question1a_rigid", model="kv").summary
    assert peaks.size == 7
    assert s["contact"]["episodes"] == peaks.size
    onsets = np.array([e["onset_time"] for e in s["episodes"]])
    assert np.all(np.abs(onsets - rec.t[peaks]) < 0.05)  # each episode starts at its impact


@pytest.mark.parametrize("name", ["EF10_0T_A1", "EF30_0T_A1"])
def test_ecoflex_lambda_not_identifiable_and_exponent(data_dir, name):
    full = palpate.identify(data_dir / "ecoflex" / f"{name}.csv", **ECO).summary
    assert full["identifiable"]["damping"] is False and full["parameters"]["damping"] is None
    assert any("not identifiable" in w for w in full["warnings"])
    assert full["parameters"]["exponent"] > 3.0       # hyperelastic over 20 mm
    near = palpate.identify(data_dir / "ecoflex" / f"{name}.csv", **ECO, range="0:0.01").summary
    assert 1.0 <= near["parameters"]["exponent"] <= 1.45
    assert near["offline"]["parameters"]["exponent"] == pytest.approx(
        near["parameters"]["exponent"], rel=0.02)


def test_ecoflex_force_at_5mm_ordered(data_dir):
    f5 = {}
    for name in ("EF10_0T_A1", "EF30_0T_A1"):
        p = palpate.identify(data_dir / "ecoflex" / f"{name}.csv", **ECO,
                             range="0:0.01").summary["parameters"]
        f5[name] = p["stiffness"] * 0.005 ** p["exponent"]
    assert f5["EF10_0T_A1"] < f5["EF30_0T_A1"]


# ------------------------------------------------------------------------ synthetic data
K, D = 2500.0, 35.0
KH, LAM, NH = 2.0e4, 1.0e4, 1.4


def synthetic(model, fs=1000.0, seconds=20.0, noisy=False, seed=1):
    """Presses into an environment at x = 0 with free motion between them (truth known)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * fs)) / fs
    w1, w2 = 2 * np.pi * 1.1, 2 * np.pi * 0.23
    x = 0.005 * np.sin(w1 * t) - 0.0015 + 5e-4 * np.sin(w2 * t)
    v = 0.005 * w1 * np.cos(w1 * t) + 5e-4 * w2 * np.cos(w2 * t)
    d = np.maximum(x, 0.0)
    if model == "kv":
        f = K * d + D * v
    else:
        f = (KH + LAM * v) * d ** NH
    f = np.where(d > 0, np.maximum(f, 0.0), 0.0)
    if noisy:
        x = np.round(x / 1e-7) * 1e-7              # 0.1 µm encoder
        f = f + rng.normal(0.0, 0.05, f.size)      # 0.05 N sensor noise
    return t, x, v, f


def _check(p, model):
    if model == "kv":
        assert p["stiffness"] == pytest.approx(K, rel=0.01)
        assert p["damping"] == pytest.approx(D, rel=0.05)
    else:
        assert p["stiffness"] == pytest.approx(KH, rel=0.05)
        assert p["exponent"] == pytest.approx(NH, rel=0.02)
        assert p["damping"] == pytest.approx(LAM, rel=0.20)


@pytest.mark.parametrize("model", ["kv", "hc"])
@pytest.mark.parametrize("noisy", [False, True])
@pytest.mark.parametrize("velocity", ["column", "derived"])
def test_synthetic_truth(tmp_path, model, noisy, velocity):
    t, x, v, f = synthetic(model, noisy=noisy)
    path = tmp_path / "rec.csv"
    cols = {"time (s)": t, "position (mm)": x * 1e3, "force (N)": f}
    if velocity == "column":
        cols["velocity (m/s)"] = v
    palpate.recordings.io.write_signals(path, cols)
    r = palpate.identify(path, time="time", position="position", force="force",
                         velocity="velocity" if velocity == "column" else None, model=model)
    s = r.summary
    assert s["velocity_source"] == ("column" if velocity == "column" else "pseudo-derivative")
    assert s["identifiable"]["damping"] is True
    assert s["contact"]["episodes"] == 22
    _check(s["parameters"], model)
    _check(s["offline"]["parameters"], model)
    if noisy and velocity == "column":
        # the bounds are not loose for these data: least squares on the true penetration
        # meets them with a wide margin (a fifth of each tolerance)
        from palpate.estimation.fitting import fit_hunt_crossley, fit_kelvin_voigt
        d = np.maximum(np.asarray(cols["position (mm)"]) * 1e-3, 0.0)
        clean = synthetic(model)[3]
        m = clean > 0.2  # in contact (the environment does not pull: f = 0 is clipped)
        fit = (fit_kelvin_voigt if model == "kv" else fit_hunt_crossley)(d[m], v[m], f[m])
        p = fit.parameters
        if model == "kv":
            assert abs(p["stiffness"] / K - 1) < 0.002 and abs(p["damping"] / D - 1) < 0.01
        else:
            assert abs(p["stiffness"] / KH - 1) < 0.01 and abs(p["exponent"] / NH - 1) < 0.004
            assert abs(p["damping"] / LAM - 1) < 0.04


def test_synthetic_savitzky_golay_and_arrays():
    t, x, v, f = synthetic("kv", noisy=True)
    r = palpate.identify((t, x, f), model="kv", velocity_method="savitzky-golay")
    assert r.summary["velocity_source"] == "savitzky-golay"
    _check(r.summary["parameters"], "kv")
    assert set(r.signals) >= {"time", "penetration", "velocity", "force", "stiffness",
                              "damping", "exponent", "std_stiffness", "std_damping"}
    assert r.source["format"] == "arrays" and r.options["sample_time"] == pytest.approx(1e-3)
    k = r.signals["std_stiffness"]
    assert np.isfinite(k[-1]) and k[-1] > 0


def test_known_environment_position():
    t, x, v, f = synthetic("hc", noisy=True)
    s = palpate.identify({"t": t, "x": x, "f": f, "v": v}, env_position=0.0).summary
    assert s["contact"]["method"] == "known" and s["contact"]["position"] == 0.0
    _check(s["parameters"], "hc")


def test_no_contact_is_a_warning_with_null_parameters(tmp_path):
    t = np.arange(2000) * 1e-3
    out = tmp_path / "est.csv"
    path = tmp_path / "free.csv"
    palpate.recordings.io.write_signals(path, {"t": t, "x": 0.01 * np.sin(t), "f": np.zeros_like(t)})
    r = subprocess.run([sys.executable, "-m", "palpate", "identify", str(path), "--time", "t",
                        "--position", "x", "--force", "f", "--json", "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["parameters"] == {"stiffness": None, "damping": None, "exponent": None}
    assert any("no contact" in w for w in s["warnings"])
    assert out.exists()


def test_cli_outputs(tmp_path):
    t, x, v, f = synthetic("kv")
    path = tmp_path / "rec.csv"
    palpate.recordings.io.write_signals(path, {"t": t, "x": x, "f": f})
    out = tmp_path / "est.parquet"
    r = subprocess.run([sys.executable, "-m", "palpate", "identify", str(path), "--time", "t",
                        "--position", "x", "--force", "f", "--model", "kv", "--contact",
                        "threshold", "-o", str(out), "--json", "--figures",
                        str(tmp_path / "figs")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    for key in ("model", "method", "parameters", "std", "contact", "fit", "samples",
                "offline", "episodes", "warnings", "velocity_source", "sign_flipped"):
        assert key in s
    sig, md = palpate.recordings.io.read_signals(out)
    assert sig["stiffness"].size == t.size and "std_stiffness" in sig
    assert md["summary"]["parameters"] == s["parameters"]
    assert (tmp_path / "figs" / "force_penetration.png").exists()
    r = subprocess.run([sys.executable, "-m", "palpate", "inspect", str(path), "--json"],
                       capture_output=True, text=True, timeout=60)
    d = json.loads(r.stdout)
    assert [c["name"] for c in d["columns"]] == ["t", "x", "f"]
    assert d["time"]["sample_rate"] == pytest.approx(1000.0)


# ---------------------------------------------------------------------- bad-input corpus
GOOD = "t,x,f\n" + "\n".join(f"{i * 1e-3:.6g},{1e-5 * i:.6g},{max(0.0, 25 * (1e-5 * i - 1e-3)):.6g}"
                             for i in range(400)) + "\n"


def _corrupt(kind):
    lines = GOOD.splitlines()
    if kind == "empty":
        return ""
    if kind == "header-only":
        return lines[0] + "\n"
    if kind == "nan-row":
        lines[10] = "0.009,nan,0"
    elif kind == "all-nan-row":
        lines[10] = "nan,nan,nan"
    elif kind == "inf":
        lines[10] = "0.009,0.00009,inf"
    elif kind == "text":
        lines[10] = "0.009,abc,0"
    elif kind == "ragged":
        lines[10] = "0.009,0.00009,0,1"
    elif kind == "non-monotonic":
        lines[10] = "0.0001,0.00009,0"
    elif kind == "duplicate":
        lines[10] = lines[9]
    return "\n".join(lines) + "\n"


TEXT_CASES = {
    "empty": "empty file",
    "header-only": "no numeric data rows",
    "nan-row": r"line 11, column 'x'",
    "all-nan-row": r"line 11, column 't'",
    "inf": r"line 11, column 'f'",
    "text": r"line 11, column 'x': not a number",
    "ragged": r"line 11: expected 3 columns",
    "non-monotonic": r"line 11, column 't'.*backwards",
    "duplicate": r"line 11, column 't'.*duplicate",
}


def _cli(capsys, args):
    try:
        code = main(args)
    except SystemExit as exc:  # argparse errors (one line, exit 2)
        code = exc.code
    err = capsys.readouterr().err
    return code, err


@pytest.mark.parametrize("case", sorted(TEXT_CASES))
def test_bad_recordings(tmp_path, capsys, case):
    import re
    bad = tmp_path / "bad.csv"
    bad.write_text(_corrupt(case))
    out = tmp_path / "est.csv"
    args = ["identify", str(bad), "--time", "t", "--position", "x", "--force", "f",
            "--model", "kv", "-o", str(out)]
    code, err = _cli(capsys, args)
    assert code == 2
    assert err.count("\n") == 1 and str(bad) in err and re.search(TEXT_CASES[case], err), err
    assert not out.exists() and not list(tmp_path.glob(".est.csv.*"))
    good = tmp_path / "good.csv"
    good.write_text(GOOD)
    args[1] = str(good)
    code, err = _cli(capsys, args)
    assert code == 0 and out.exists(), err


def _mat(tmp_path):
    import scipy.io as sio
    t = np.arange(400) * 1e-3
    x = 1e-5 * np.arange(400)
    p = tmp_path / "rig.mat"
    sio.savemat(p, {"scope": {"time": t.reshape(-1, 1), "signals": np.array(
        [(np.column_stack([x, x]),), (np.column_stack([x, np.maximum(0, 25 * (x - 1e-3))]),)],
        dtype=[("values", "O")]).reshape(1, 2)}})
    return p


@pytest.mark.parametrize("case", ["missing-column", "mat-variable", "mat-index", "model",
                                  "method", "option", "conflict", "nonexistent", "directory",
                                  "binary", "range"])
def test_bad_arguments(tmp_path, capsys, case):
    good = tmp_path / "good.csv"
    good.write_text(GOOD)
    mat = _mat(tmp_path)
    out = tmp_path / "est.csv"
    base = ["--time", "t", "--position", "x", "--force", "f", "--model", "kv", "-o", str(out)]
    mat_base = ["--time", "scope.time", "--position", "scope.signals[0]:1", "--force",
                "scope.signals[1]:1", "--model", "kv", "-o", str(out)]
    bad_bin = tmp_path / "bin.csv"
    bad_bin.write_bytes(bytes(range(256)) * 8)
    cases = {
        "missing-column": ([str(good), *base[:4], "--force", "load", *base[6:]], "'load'", None),
        "mat-variable": ([str(mat), "--time", "logsout.time", *mat_base[2:]], "logsout", mat_base),
        "mat-index": ([str(mat), "--time", "scope.time", "--position", "scope.signals[2]:1",
                       *mat_base[4:]], r"signals\[2\] indexes past the end", mat_base),
        "model": ([str(good), *base[:6], "--model", "maxwell", *base[8:]], "maxwell", None),
        "method": ([str(good), *base, "--method", "rls"], "'rls'", None),
        "option": ([str(good), *base, "--option", "stage1=standard"], "'stage1'", None),
        "conflict": ([str(good), *base, "--env-position", "0.001", "--contact", "threshold"],
                     "--contact", None),
        "nonexistent": ([str(tmp_path / "nope.csv"), *base], "no such file", None),
        "directory": ([str(tmp_path), *base], "is a directory", None),
        "binary": ([str(bad_bin), *base], "not a text file", None),
        "range": ([str(good), *base, "--range", "0.01:0.001"], "--range", None),
    }
    args, msg, good_args = cases[case]
    import re
    code, err = _cli(capsys, ["identify", *args])
    assert code == 2 and err.count("\n") == 1 and re.search(msg, err), err
    assert not out.exists()
    if good_args is not None:
        code, err = _cli(capsys, ["identify", str(mat), *good_args])
    else:
        code, err = _cli(capsys, ["identify", str(good), *base])
    assert code == 0 and out.exists(), err


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_background_write_equals_a_plain_write_and_discard_leaves_nothing(tmp_path, suffix):
    t, x, v, f = synthetic("kv")
    kw = dict(model="kv", contact="threshold")
    plain = tmp_path / f"plain{suffix}"
    r = palpate.identify((t, x, f), **kw)
    r.write(plain)
    overlapped = tmp_path / f"overlapped{suffix}"
    r2 = palpate.identify((t, x, f), output=overlapped, **kw)
    r2.summary["note"] = "added after identify"  # the metadata is the summary at write()
    r2.write(overlapped)
    a, ma = palpate.recordings.io.read_signals(plain)
    b, mb = palpate.recordings.io.read_signals(overlapped)
    assert list(a) == list(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    if suffix == ".parquet":
        assert mb["summary"]["note"] == "added after identify"
        assert mb["summary"]["parameters"] == ma["summary"]["parameters"]
    gone = tmp_path / f"gone{suffix}"
    palpate.identify((t, x, f), output=gone, **kw).discard()
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([plain.name, overlapped.name])  # no file, no temporary


@pytest.mark.parametrize("fs", [1000.0, 10000.0])
def test_slow_noisy_kelvin_voigt_presses_with_threshold_contact(fs):
    """Slow presses (6 mm/s at impact): the damping step D v at impact is below the noise
    band, and the back-dated contact must still land on it (else K is biased low by the
    penetration offset); K within 1 %, D within 5 %, contact positions within 10 um."""
    rng = np.random.default_rng(7)
    t = np.arange(int(20 * fs)) / fs
    w = 2 * np.pi * 0.25
    x = 0.004 * np.sin(w * t) - 0.001
    v = 0.004 * w * np.cos(w * t)
    d = np.maximum(x, 0.0)
    f = np.where(d > 0, np.maximum(K * d + D * v, 0.0), 0.0) + rng.normal(0.0, 0.05, t.size)
    x = np.round(x / 1e-7) * 1e-7
    r = palpate.identify((t, x, f), model="kv", contact="threshold")
    p = r.summary["parameters"]
    assert p["stiffness"] == pytest.approx(K, rel=0.01)
    assert p["damping"] == pytest.approx(D, rel=0.05)
    positions = [e["contact_position"] for e in r.summary["episodes"]]
    assert len(positions) == 5
    assert max(abs(c) for c in positions) < 10e-6
