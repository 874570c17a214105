"""palpate.identification.streaming: chunking invariance, strict options, contact episodes on synthetic data."""
import numpy as np
import pytest

from palpate.errors import PalpateInputError
from palpate.identification.streaming import OUTPUTS, StreamingIdentifier, make_estimator

K, D = 2500.0, 35.0


def presses(fs=1000.0, n=12000, seed=0):
    """Repeated presses into a KV wall at x = 0 (free motion between them)."""
    t = np.arange(n) / fs
    w, w2 = 2 * np.pi * 0.9, 2 * np.pi * 0.13
    x = 0.004 * np.sin(w * t) - 0.001 + 2e-4 * np.sin(w2 * t)
    v = 0.004 * w * np.cos(w * t) + 2e-4 * w2 * np.cos(w2 * t)
    d = np.maximum(x, 0.0)
    f = np.where(d > 0, np.maximum(K * d + D * v, 0.0), 0.0)
    return t, x, v, f


def _chunked(ident, t, x, v, f, cuts):
    b = np.r_[0, cuts, t.size]
    outs = [ident.process(t[a:c], x[a:c], v[a:c], f[a:c]) for a, c in zip(b[:-1], b[1:])]
    return {k: np.concatenate([o[k] for o in outs]) for k in OUTPUTS}


@pytest.mark.parametrize("model", ["kv", "hc"])
@pytest.mark.parametrize("derived", [False, True])
@pytest.mark.parametrize("mode", ["threshold", "known"])
def test_chunking_invariance(model, derived, mode):
    t, x, v, f = presses(n=5000)
    if derived:
        v = np.where(np.arange(t.size) % 7 == 3, v, np.nan)  # mostly derived, some given
    kw = {"env_position": 0.0} if mode == "known" else {"force_threshold": 0.2}
    whole = StreamingIdentifier(model, **kw).process(t, x, v, f)
    rng = np.random.default_rng(3)
    for cuts in (np.arange(1, t.size), np.sort(rng.choice(np.arange(1, t.size), 400, replace=False)),
                 np.arange(256, t.size, 256)):
        got = _chunked(StreamingIdentifier(model, **kw), t, x, v, f, cuts)
        for k in OUTPUTS:
            np.testing.assert_allclose(got[k], whole[k], rtol=1e-12, atol=0, equal_nan=True,
                                       err_msg=k)
    assert (whole["status"] == 0).any() and np.isfinite(whole["std_stiffness"]).any()


def test_episodes_and_contact_positions():
    t, x, v, f = presses()
    s = StreamingIdentifier("kv", force_threshold=0.2)
    o = s.process(t, x, v, f)
    true_starts = np.flatnonzero((x[1:] > 0) & (x[:-1] <= 0)) + 1
    assert len(s.episodes) == true_starts.size
    for e, i in zip(s.episodes, true_starts):
        assert abs(e["onset_time"] - t[i]) < 5e-3
        assert abs(e["contact_position"]) < 2e-5      # within 20 µm of the wall
    assert s.parameters["stiffness"] == pytest.approx(K, rel=1e-2)
    assert s.parameters["damping"] == pytest.approx(D, rel=5e-2)
    assert set(np.unique(o["episode"])) == set(range(-1, len(s.episodes)))


def test_rise_while_retracting_is_not_a_contact():
    t = np.arange(4000) * 1e-3
    x = -0.01 * t          # moving away
    f = np.clip(np.minimum(t - 2.0, 2.2 - t) / 0.02, 0.0, 1.0)  # a 20 ms rise and fall
    s = StreamingIdentifier("kv", force_threshold=0.2)
    o = s.process(t, x, np.full_like(t, np.nan), f)
    assert len(s.episodes) == 0 and not o["in_contact"].any()
    assert any("moves away" in w for w in s.warnings)


def test_make_estimator_strict():
    assert make_estimator("kv").method == "kelvin-voigt"
    assert make_estimator("hc").method == "profile"
    assert make_estimator("hc", "unbiased").method == "gauss-newton"
    assert make_estimator("hc", "kalman").options["model"] == "log"
    with pytest.raises(PalpateInputError, match="'stage1' is not an option of method='log'"):
        make_estimator("hc", "log", {"stage1": "standard"})
    with pytest.raises(PalpateInputError, match="unknown method='rls'"):
        make_estimator("kv", "rls")
    with pytest.raises(PalpateInputError, match="unknown model='maxwell'"):
        make_estimator("maxwell")
    with pytest.raises(PalpateInputError, match="does not fit model=kv"):
        make_estimator("kv", "log")
    with pytest.raises(PalpateInputError, match="forgetting_factor"):
        make_estimator("kv", None, {"forgetting_factor": 2.0})


def test_bad_samples_rejected_without_change():
    t, x, v, f = presses(n=100)
    s = StreamingIdentifier("kv", force_threshold=0.2)
    s.process(t[:50], x[:50], v[:50], f[:50])
    with pytest.raises(PalpateInputError, match="not after the previous sample"):
        s.process(t[40:60], x[40:60], v[40:60], f[40:60])
    bad = f[50:].copy()
    bad[3] = np.nan
    with pytest.raises(PalpateInputError, match="f is not finite"):
        s.process(t[50:], x[50:], v[50:], bad)
    s.process(t[50:], x[50:], v[50:], f[50:])
    ref = StreamingIdentifier("kv", force_threshold=0.2)
    ref.process(t, x, v, f)
    assert s.parameters == ref.parameters
