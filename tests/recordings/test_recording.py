"""Readers of recordings (palpate.recordings.read_recording / inspect_file) on files the tests
write and on the real recordings of ../shared/data."""
import numpy as np
import pytest

from palpate.errors import RecordingError
from palpate.recordings.io import inspect_file, read_recording

RNG = np.random.default_rng(7)
N = 500
T = np.arange(N) * 1e-3
X = 1e-3 * np.sin(2 * np.pi * T)          # m
F = 40.0 * np.maximum(X, 0) + RNG.normal(0, 0.01, N)  # N


def _csv(tmp_path, text, name="rec.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_metadata_comments_units(tmp_path):
    rows = "\n".join(f"{t:.17g},{x * 1e3:.17g},{f / 1e3:.17g}" for t, x, f in zip(T, X, F))
    text = ("Sample A1\nCompression test;\nSpeed (mm/min): 10;\n"
            "# a comment line\nTime (s),Position [mm],Load (kN)\n# another\n" + rows + "\n")
    p = _csv(tmp_path, text)
    r = read_recording(p, time="Time", position="Position [mm]", force=2)
    np.testing.assert_allclose(r.t, T, rtol=0, atol=0)
    np.testing.assert_allclose(r.x, X, rtol=1e-15, atol=0)
    np.testing.assert_allclose(r.f, F, rtol=1e-15, atol=0)
    assert r.source["units"]["position"] == {"unit": "mm", "factor": 1e-3}
    assert r.source["units"]["force"] == {"unit": "kN", "factor": 1e3}
    assert r.source["sample_rate"] == pytest.approx(1000.0)
    d = inspect_file(p)
    assert d["metadata"] == ["Sample A1", "Compression test;", "Speed (mm/min): 10;"]
    assert [c["unit"] for c in d["columns"]] == ["s", "mm", "kN"]
    assert d["time"]["samples"] == N and d["time"]["sample_rate"] == pytest.approx(1000.0)


@pytest.mark.parametrize("delim,name", [("\t", "rec.tsv"), (";", "rec.csv"), ("  ", "rec.dat")])
def test_delimiters_sniffed(tmp_path, delim, name):
    rows = "\n".join(delim.join(f"{v:.17g}" for v in r) for r in zip(T, X, F))
    p = _csv(tmp_path, rows + "\n", name)
    r = read_recording(p, time=0, position=1, force=2, position_scale=2.0)
    np.testing.assert_array_equal(r.t, T)
    np.testing.assert_array_equal(r.x, 2.0 * X)
    np.testing.assert_array_equal(r.f, F)


def test_listing_dat_output(tmp_path):
    """The C listing writes whitespace-separated columns with leading spaces."""
    rows = "\n".join("  " + " ".join(f"{v: .6e}" for v in r) for r in zip(T, X, F))
    p = _csv(tmp_path, rows + "\n", "sim.dat")
    r = read_recording(p, time="0", position="1", force="2")
    np.testing.assert_allclose(r.x, X, rtol=1e-6, atol=1e-12)
    assert r.source["format"] == "whitespace"


def test_parquet(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq
    p = tmp_path / "rec.parquet"
    pq.write_table(pa.table({"time": T, "pos (mm)": X * 1e3, "force": F, "vel": np.gradient(X, T)}), p)
    r = read_recording(p, time="time", position="pos", force="force", velocity="vel")
    np.testing.assert_allclose(r.x, X, rtol=1e-15)
    np.testing.assert_allclose(r.v, np.gradient(X, T), rtol=1e-15)
    d = inspect_file(p)
    assert [c["unit"] for c in d["columns"]] == [None, "mm", None, None]
    assert d["columns"][2]["nan"] == 0 and d["time"]["sample_rate"] == pytest.approx(1000.0)


def _simulink_scope():
    return {"time": T.reshape(-1, 1),
            "signals": np.array([(np.column_stack([X * 0, X / 0.075]), 2.0, "Lever positions (rad)"),
                                 (np.column_stack([-F, F * 0.075]), 2.0, "Forces (Nm at lever)")],
                                dtype=[("values", "O"), ("dimensions", "O"), ("label", "O")]
                                ).reshape(1, 2),
            "blockName": "model/Scope"}


def test_mat_v5_structure_with_time_and_array(tmp_path):
    import scipy.io as sio
    p = tmp_path / "rig.mat"
    sio.savemat(p, {"scope": _simulink_scope(), "data": np.column_stack([T, X, F])})
    r = read_recording(p, time="scope.time", position="scope.signals[0]:1",
                       force="scope.signals[1].values:1", position_scale=0.075,
                       force_scale=1 / 0.075)
    np.testing.assert_allclose(r.x, X, rtol=1e-15)
    np.testing.assert_allclose(r.f, F, rtol=1e-15)
    a = read_recording(p, time="data:0", position="data:1", force="data:2")
    np.testing.assert_array_equal(a.f, F)
    d = inspect_file(p)
    paths = {v["path"]: v for v in d["variables"]}
    assert paths["scope.signals[0].values"]["shape"] == [N, 2]
    assert paths["scope.signals[0].values"]["unit"] == "rad"
    assert d["time"]["sample_rate"] == pytest.approx(1000.0)
    with pytest.raises(RecordingError, match=r"scope.signals\[2\] indexes past the end"):
        read_recording(p, time="scope.time", position="scope.signals[2]:1", force="data:2")
    with pytest.raises(RecordingError, match="no variable 'logsout'"):
        read_recording(p, time="logsout.time", position="data:1", force="data:2")
    with pytest.raises(RecordingError, match="has 2 columns"):
        read_recording(p, time="scope.time", position="scope.signals[0]", force="data:2")


def _write_v73(path):
    """A MATLAB v7.3 file in MATLAB's own layout: 512-byte user block with the text header,
    column-major (transposed) datasets with MATLAB_class attributes, a struct as a group and a
    struct array as a group of object-reference datasets into #refs#."""
    import h5py
    with h5py.File(path, "w", userblock_size=512) as f:
        refs = f.create_group("#refs#")
        scope = f.create_group("scope")
        scope.attrs["MATLAB_class"] = np.bytes_("struct")
        d = scope.create_dataset("time", data=T.reshape(1, -1))  # MATLAB N x 1 -> HDF5 (1, N)
        d.attrs["MATLAB_class"] = np.bytes_("double")
        sig = [np.column_stack([X * 0, X / 0.075]), np.column_stack([-F, F * 0.075])]
        vref = np.empty((2, 1), dtype=h5py.ref_dtype)  # 1 x 2 struct array -> HDF5 (2, 1)
        for i, v in enumerate(sig):
            ds = refs.create_dataset(f"v{i}", data=v.T)
            ds.attrs["MATLAB_class"] = np.bytes_("double")
            vref[i, 0] = ds.ref
        s = scope.create_group("signals")
        s.attrs["MATLAB_class"] = np.bytes_("struct")
        vr = s.create_dataset("values", data=vref, dtype=h5py.ref_dtype)
        vr.attrs["MATLAB_class"] = np.bytes_("cell")
        dref = np.empty((2, 1), dtype=h5py.ref_dtype)
        for i in range(2):
            ds = refs.create_dataset(f"d{i}", data=np.array([[2.0]]))
            ds.attrs["MATLAB_class"] = np.bytes_("double")
            dref[i, 0] = ds.ref
        s.create_dataset("dimensions", data=dref, dtype=h5py.ref_dtype)
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Tue Dec 15 12:00:00 2026 HDF5 schema 1.00 ."
    with open(path, "r+b") as fh:
        fh.write(header.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02IM")


def test_mat_v73_matlab_layout(tmp_path):
    p = tmp_path / "rig73.mat"
    _write_v73(p)
    r = read_recording(p, time="scope.time", position="scope.signals[0]:1",
                       force="scope.signals[1]:1", position_scale=0.075, force_scale=1 / 0.075)
    assert r.source["format"] == "mat-v7.3"
    np.testing.assert_array_equal(r.t, T)
    np.testing.assert_allclose(r.x, X, rtol=1e-15)
    np.testing.assert_allclose(r.f, F, rtol=1e-15)
    with pytest.raises(RecordingError, match=r"signals\[5\] indexes past the end"):
        read_recording(p, time="scope.time", position="scope.signals[5]:1", force="scope.signals[1]:1")
    d = inspect_file(p)
    paths = {v["path"]: v for v in d["variables"]}
    assert d["format"] == "mat-v7.3" and paths["scope.signals[1].values"]["shape"] == [N, 2]
    assert d["time"]["samples"] == N and d["time"]["sample_rate"] == pytest.approx(1000.0)


def test_real_recordings(data_dir):
    r = read_recording(data_dir / "tue-1dof" / "question1a_spring.mat", time="scope.time",
                       position="scope.signals[0]:1", force="scope.signals[1]:1",
                       position_scale=0.075, force_scale=1 / 0.075)
    assert len(r) == 9015 and r.sample_rate == pytest.approx(2000.0, rel=1e-9)
    e = read_recording(data_dir / "ecoflex" / "EF30_0T_A1.csv", time="Time (s)",
                       position="Compression (mm)", force="Load (N)")
    assert e.x.max() == pytest.approx(0.020, rel=1e-3)  # 20 mm of compression, in m
    assert e.source["units"]["position"]["factor"] == 1e-3


BAD = {
    "empty": ("", "empty file"),
    "header-only": ("t,x,f\n", "no numeric data rows"),
    "nan": ("t,x,f\n0,0,0\n0.001,nan,0\n0.002,0,0\n", r"line 3, column 'x'.*not finite"),
    "empty-cell": ("t,x,f\n0,0,0\n0.001,,0\n0.002,0,0\n", r"line 3, column 'x'.*NaN"),
    "all-nan-row": ("t,x,f\n0,0,0\nnan,nan,nan\n0.002,0,0\n", r"line 3, column 't'"),
    "inf": ("t,x,f\n0,0,0\n0.001,0,inf\n0.002,0,0\n", r"line 3, column 'f'.*inf"),
    "text": ("t,x,f\n0,0,0\n0.001,0,abc\n0.002,0,0\n", r"line 3, column 'f': not a number: 'abc'"),
    "ragged": ("t,x,f\n0,0,0\n0.001,0,0,7\n0.002,0,0\n", r"line 3: expected 3 columns, got 4"),
    "backwards": ("t,x,f\n0,0,0\n0.002,0,0\n0.001,0,0\n", r"line 4, column 't'.*backwards"),
    "duplicate": ("t,x,f\n0,0,0\n0.001,0,0\n0.001,0,0\n", r"line 4, column 't'.*duplicate"),
    "missing": ("t,x,f\n0,0,0\n0.001,0,0\n", r"--force 'load': no such column"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_text_inputs(tmp_path, case):
    text, msg = BAD[case]
    p = _csv(tmp_path, text)
    force = "load" if case == "missing" else "f"
    with pytest.raises(RecordingError, match=msg) as ei:
        read_recording(p, time="t", position="x", force=force)
    assert str(p) in str(ei.value) and "\n" not in str(ei.value)
    good = _csv(tmp_path, "t,x,f\n0,0,0\n0.001,0,0\n0.002,0,1\n", "good.csv")
    assert len(read_recording(good, time="t", position="x", force="f")) == 3


def test_bad_files(tmp_path):
    with pytest.raises(RecordingError, match="no such file"):
        read_recording(tmp_path / "nope.csv", time=0, position=1, force=2)
    with pytest.raises(RecordingError, match="is a directory"):
        read_recording(tmp_path, time=0, position=1, force=2)
    b = tmp_path / "bin.csv"
    b.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(RecordingError, match="not a text file"):
        read_recording(b, time=0, position=1, force=2)
    with pytest.raises(RecordingError, match="position_scale"):
        read_recording(b, time=0, position=1, force=2, position_scale=0)
