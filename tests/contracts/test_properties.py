"""Property tests (hypothesis): whatever a user throws at palpate, it answers with exit code
0, 2 or 3, one line on stderr at most, and no partial output file; and no stream of samples
leaves an estimator non-finite or frozen.

Example counts are bounded so that the whole module runs in about a minute; the random
scenarios draw only keys that do not switch the compiled kernel (so no test compiles a new
kernel variant).
"""
import contextlib
import io
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

from conftest import import_extra

hypothesis = import_extra("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

from palpate.estimation import recursive as E  # noqa: E402
from palpate.cli.entry import main  # noqa: E402
from palpate.scenario.schema import SCHEMA  # noqa: E402

#: PALPATE_HYPOTHESIS_SCALE=10 runs ten times the examples, randomised (a bug hunt); the CI
#: default runs the bounded, derandomised set.
_SCALE = int(os.environ.get("PALPATE_HYPOTHESIS_SCALE", "1"))
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow],
                derandomize=_SCALE == 1)

#: Keys that select a compiled kernel variant, or a file, or the run length: not drawn.
_NOT_DRAWN = {"simulation.steps", "simulation.log_every", "controller.pseudo_derivative",
              "operator.file", "plant.encoder_resolution", "plant.current_noise",
              "plant.force_noise", "plant.coulomb_friction", "plant.viscous_friction",
              "plant.ripple_amplitude", "operator.hand_damping", "deformation.enabled"}
_NUMERIC = [f"{s}.{k}" for s, keys in SCHEMA.items() for k, spec in keys.items()
            if spec.kind in ("float", "float-or-none", "int") and f"{s}.{k}" not in _NOT_DRAWN]


def _magnitudes():
    """Numbers over many decades, both signs, zero and the integers a user types."""
    mag = st.floats(min_value=-9, max_value=9).map(lambda e: 10.0 ** e)
    signed = st.tuples(st.sampled_from([1.0, 1.0, 1.0, -1.0]), mag).map(lambda sv: sv[0] * sv[1])
    return st.one_of(st.just(0.0), signed, st.integers(min_value=-5, max_value=100_000).map(float))


def _run_cli(argv, workdir: Path):
    """main(argv) with stdout/stderr captured; returns (rc, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse
            rc = exc.code
    return rc, err.getvalue()


def _check_outcome(rc, err, workdir: Path, output: Path, before):
    assert rc in (0, 2, 3), (rc, err)
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) <= 1, err
    files = sorted(p.name for p in workdir.iterdir())
    if rc == 2:
        assert files == before, files  # nothing written
    else:
        assert files == sorted(before + [output.name]), files  # the output and nothing else


def _in_range(key):
    """Values of ``key`` within its declared range (the schema's check passes)."""
    section, name = key.split(".")
    spec = SCHEMA[section][name]

    def ok(v):
        if spec.kind == "int" and not float(v).is_integer():
            return False
        return spec.check is None or spec.check(int(v) if spec.kind == "int" else v) is None
    return _magnitudes().filter(ok).map(lambda v: (key, v))


#: Keys every method takes (the method-specific ones are tested by
#: tests/contracts/test_robustness.py).
_COMMON = [k for k in _NUMERIC if k.split(".")[0] in
           ("simulation", "plant", "controller", "operator", "environment")]


@settings(max_examples=100 * _SCALE, **SETTINGS)
@given(preset=st.sampled_from(["appendix-a", "kv-7.4.1", "hc-7.4.3", "clay-6.2", "dither-5.2.2"]),
       overrides=st.lists(st.sampled_from(_COMMON).flatmap(_in_range), max_size=4).map(dict))
def test_random_overrides_exit_0_2_3_without_partial_files(preset, overrides):
    with tempfile.TemporaryDirectory() as d:
        workdir = Path(d)
        output = workdir / "run.parquet"
        argv = ["simulate", preset, "--set", "simulation.steps=1500", "--no-progress",
                "-o", str(output), "--json"]
        for key, value in overrides.items():
            if SCHEMA[key.split(".")[0]][key.split(".")[1]].kind == "int":
                value = int(value) if abs(value) < 1e15 else value
            argv += ["--set", f"{key}={value!r}"]
        rc, err = _run_cli(argv, workdir)
        _check_outcome(rc, err, workdir, output, [])


_TOMLISH = st.recursive(
    st.one_of(st.integers(), st.floats(allow_nan=True), st.booleans(), st.text(max_size=8)),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8)


def _toml_text(doc: dict) -> str:
    """A TOML-like rendering of random tables (not always valid TOML, on purpose)."""
    lines = []
    for section, body in doc.items():
        lines.append(f"[{section}]")
        if isinstance(body, dict):
            for k, v in body.items():
                lines.append(f"{k} = {v!r}".replace("'", '"'))
        else:
            lines.append(f"x = {body!r}")
    return "\n".join(lines) + "\n"


@settings(max_examples=100 * _SCALE, **SETTINGS)
@given(content=st.one_of(
    st.binary(max_size=300),
    st.dictionaries(st.sampled_from(list(SCHEMA) + ["bogus", "x.y"]),
                    st.dictionaries(st.sampled_from(
                        [k for keys in SCHEMA.values() for k in keys][:40] + ["zz"]),
                        _TOMLISH, max_size=3), max_size=3).map(_toml_text).map(str.encode)))
def test_random_bytes_as_scenario(content):
    with tempfile.TemporaryDirectory() as d:
        workdir = Path(d)
        scen = workdir / "s.toml"
        scen.write_bytes(content)
        output = workdir / "run.csv"
        rc, err = _run_cli(["simulate", str(scen), "--set", "simulation.steps=300",
                            "--set", "controller.pseudo_derivative=true",
                            "--no-progress", "-o", str(output)], workdir)
        _check_outcome(rc, err, workdir, output, ["s.toml"])


@settings(max_examples=100 * _SCALE, **SETTINGS)
@given(content=st.one_of(
    st.binary(max_size=200),
    st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True), _magnitudes()),
             max_size=6).map(lambda rows: "\n".join(f"{a!r},{b!r}" for a, b in rows)
                             .encode())))
def test_random_bytes_as_force_profile(content):
    with tempfile.TemporaryDirectory() as d:
        workdir = Path(d)
        prof = workdir / "f.csv"
        prof.write_bytes(content)
        output = workdir / "run.parquet"
        rc, err = _run_cli(["simulate", "appendix-a", "--set", "simulation.steps=500",
                            "--set", 'operator.profile="from-file"',
                            "--set", f'operator.file="{prof}"', "--no-progress",
                            "-o", str(output)], workdir)
        _check_outcome(rc, err, workdir, output, ["f.csv"])


_CLASSES = [E.KelvinVoigtRLS, E.HuntCrossleyDoubleStage, E.HuntCrossleyLog, E.KalmanRLS,
            E.NormalizedGradient, E.SlidingWindowLS, E.HuntCrossleyGaussNewton]
_BAD = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e13])


@settings(max_examples=150 * _SCALE, **SETTINGS)
@given(cls=st.sampled_from(_CLASSES), observer=st.sampled_from([None, 600.0]),
       seed=st.integers(0, 2**32 - 1), n=st.integers(50, 1500),
       bad=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 2), _BAD), max_size=8))
def test_streams_with_injected_bad_samples_never_poison_an_estimator(cls, observer, seed, n,
                                                                     bad):
    rng = np.random.default_rng(seed)
    i = np.arange(n)
    x = np.abs(1e-3 + 1e-3 * np.sin(i * rng.uniform(0.001, 0.05)) ** 2
               + rng.normal(0, 1e-6, n))
    v = np.gradient(x, 1e-4)
    f = np.maximum((rng.uniform(1e3, 1e5) + rng.uniform(0, 500) * v) * x ** 1.3
                   + rng.normal(0, 1e-3, n), 0.0)
    opts = {"window": 200} if cls is E.SlidingWindowLS else {}
    dirty = [x.copy(), v.copy(), f.copy()]
    inserted = 0
    for pos, col, value in sorted(bad):
        p = pos % (n + inserted)
        for j in range(3):
            dirty[j] = np.insert(dirty[j], p, value if j == col else 0.5 * x[0])
        inserted += 1
    est, ref = cls(observer_cutoff=observer, **opts), cls(observer_cutoff=observer, **opts)
    th = est.update_many(*dirty)
    tr_ref = ref.trace(x, v, f)
    assert np.all(np.isfinite(th)) and np.all(np.isfinite(est.theta))
    assert est.rejected == inserted
    # not frozen: the clean samples update it exactly as they update a clean estimator
    np.testing.assert_array_equal(est.theta, ref.theta)
    assert tr_ref.updated.any()
    assert np.all(np.isfinite(est.P)) and np.allclose(est.P, est.P.T)
