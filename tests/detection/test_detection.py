"""Contact (threshold, dither + Goertzel) and deformation / rupture detectors on synthetic data."""
import numpy as np
import pytest

from palpate.detection.detectors import (DeformationDetector, DitherContactDetector,
    ThresholdContactDetector)

FS = 1e4
DT = 1.0 / FS
X_ENV = 0.02


def _blocks(n, rng, lo=1, hi=3000):
    cuts = [0]
    while cuts[-1] < n:
        cuts.append(min(n, cuts[-1] + int(rng.integers(lo, hi))))
    return list(zip(cuts[:-1], cuts[1:]))


# ----------------------------------------------------------------------------- threshold

def test_threshold_offset_on_ramp_and_arm_time():
    K, v = 1000.0, 0.01
    t = np.arange(0, 2.0, DT)
    x = 0.015 + v * np.maximum(t - 1.0, 0.0)                      # reaches X_ENV at 1.5 s
    f = K * np.maximum(x - X_ENV, 0.0)
    f[1000] = 5.0                                                 # spike before the arm time
    det = ThresholdContactDetector(threshold=0.1, arm_time=0.3)
    res = det.process(t, x, f)
    assert len(det.events) == 1 and det.contact
    offset = det.contact_position - X_ENV
    # the threshold costs threshold / K of penetration (fig. 5.2): 100 µm here
    assert offset == pytest.approx(0.1 / K, abs=v * DT + 1e-12)
    assert det.contact_time == pytest.approx(1.5 + 0.1 / K / v, abs=DT)
    assert not res.flag[: int(1.5 * FS)].any() and res.flag[-1]
    s = det.summary(true_position=X_ENV)
    assert s["method"] == "threshold" and s["position_error"] == pytest.approx(offset)


def test_threshold_release_and_rearm():
    t = np.arange(0, 1.0, DT)
    f = np.where((t > 0.4) & (t < 0.6), 1.0, 0.0) + np.where(t > 0.8, 1.0, 0.0)
    det = ThresholdContactDetector(threshold=0.1, arm_time=0.3, release=0.05, rearm=True)
    det.process(t, t, f)
    types = [e["type"] for e in det.events]
    assert types == ["contact", "release", "contact"]
    latched = ThresholdContactDetector()
    r = latched.process(t, t, f)
    assert len(latched.events) == 1 and r.flag[-1] and r.flag[int(0.7 * FS)]


# ----------------------------------------------------------------------------- dither

def dither_run(seed, contact_time=None, T=2.0, K=1000.0, v=0.01, attenuated=0.03, noise=0.05):
    """Synthetic slave signals: dither 0.1 m/s^2 at 10 Hz from 0.5 s, motion from 1 s at v."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, T, DT)
    x0 = X_ENV - v * ((contact_time or 1.25) - 1.0)
    x = x0 + v * np.maximum(t - 1.0, 0.0)
    x = np.round(x / 1e-7) * 1e-7                                  # 0.1 µm quantisation
    amp = np.where(t >= 0.5, 0.1, 0.0)
    if contact_time is not None:
        amp = np.where(t >= contact_time, 0.1 * attenuated, amp)
    motion = 0.02 * np.sin(2 * np.pi * 1.0 * (t - 1.0)) * (t >= 1.0)   # operator motion
    if contact_time is not None:                                  # the contact absorbs both
        motion = np.where(t >= contact_time, attenuated * motion, motion)
    a = amp * np.sin(2 * np.pi * 10.0 * (t - 0.5)) + motion
    a += 0.05 * np.sin(2 * np.pi * 50.0 * t + rng.uniform(0, 6.3))  # 50 Hz ripple
    a += noise * rng.standard_normal(t.size)                       # 0.05 N on 1 kg
    f = 0.05 * rng.standard_normal(t.size) + 0.02 * np.sin(2 * np.pi * 50.0 * t)
    if contact_time is not None:
        f += K * np.maximum(x - X_ENV, 0.0)
    return t, x, a, f


FORCE_LAWS = {
    "kv-spring": lambda d: 1000.0 * d,                              # weak: 0.1 N after 10 ms
    "kv-damped": lambda d: 1000.0 * d + 100.0 * 0.01 * (d > 0),     # step D v at contact
    "hc": lambda d: 1e5 * d ** 1.2,                                 # Appendix A defaults
}


@pytest.mark.parametrize("law", sorted(FORCE_LAWS))
@pytest.mark.parametrize("seed,tc", [(1, 1.2345), (2, 1.3012), (3, 1.1777)])
def test_dither_detects_onset_and_position(seed, tc, law):
    # acceleration noise 0.02 m/s^2 (10 kHz): its Goertzel floor (~0.01 raw) leaves the 97%
    # attenuation measurable as >= 95%; the false-contact test below uses 0.05
    t, x, a, f = dither_run(seed, tc, noise=0.02, K=0.0)
    f = f + FORCE_LAWS[law](np.maximum(x - X_ENV, 0.0))
    det = DitherContactDetector()                                 # dither-5.2.2 defaults
    rng = np.random.default_rng(seed)
    flags = []
    for lo, hi in _blocks(t.size, rng):
        flags.append(det.process(t[lo:hi], x[lo:hi], a[lo:hi], f[lo:hi]).flag)
    contacts = [e for e in det.events if e["type"] == "contact"]
    assert len(contacts) == 1
    ev = contacts[0]
    window = 20 / 200.0
    assert abs(ev["coarse_time"] - tc) <= window                 # back-dated to its window
    assert abs(ev["time"] - tc) <= 2e-3                           # refined by the change point
    assert abs(ev["position"] - X_ENV) <= 20e-6                   # issue target: 20 µm
    s = det.summary(true_position=X_ENV)
    assert s["reduction"] >= 0.95
    assert s["magnitude_free"] == pytest.approx(0.1 * 20 / 2, rel=0.05)  # ~1: Table 5.2 scale
    assert s["magnitude_free_amplitude"] == pytest.approx(0.1, rel=0.05)
    assert abs(s["position_error"]) <= 20e-6
    flag = np.concatenate(flags)
    assert not flag[t < tc].any() and flag[-1]
    # declared within M + 1 windows of the true onset
    t_decl = t[np.argmax(flag)]
    assert tc < t_decl <= tc + 3 * window


def test_dither_block_size_independence():
    t, x, a, f = dither_run(5, 1.25)
    outs = []
    for block in (1, 733, t.size):
        det = DitherContactDetector()
        res = [det.process(t[i:i + block], x[i:i + block], a[i:i + block], f[i:i + block])
               for i in range(0, t.size, block)]
        outs.append((np.concatenate([r.magnitude for r in res]), det.events))
    for mag, ev in outs[1:]:
        np.testing.assert_array_equal(mag, outs[0][0])
        assert ev == outs[0][1]


@pytest.mark.parametrize("law", ["kv-damped", "hc"])
def test_dither_refinement_on_demand_equals_the_eager_one(law):
    # refine=False keeps the first attenuated window as the events' onset; its
    # refined_onset() is, bit for bit, what refine=True puts in the event, whatever the blocks
    t, x, a, f = dither_run(7, 1.2222, noise=0.02, K=0.0)
    f = f + FORCE_LAWS[law](np.maximum(x - X_ENV, 0.0))
    eager = DitherContactDetector()
    assert eager.refined_onset() is None
    eager.process(t, x, a, f)
    rng = np.random.default_rng(7)
    lazy = DitherContactDetector(refine=False)
    for lo, hi in _blocks(t.size, rng, hi=900):
        lazy.process(t[lo:hi], x[lo:hi], a[lo:hi], f[lo:hi])
    (e,), (z,) = eager.events, lazy.events
    assert z["time"] == z["coarse_time"] == e["coarse_time"]
    assert abs(z["time"] - 1.2222) <= 20 / 200.0 and e["time"] != z["time"]
    assert lazy.refined_onset() == eager.refined_onset() == (e["time"], e["position"])
    assert abs(e["position"] - X_ENV) <= 20e-6


def test_dither_no_false_contacts_in_free_motion():
    for seed in range(20):
        t, x, a, f = dither_run(100 + seed, None, T=3.0)
        det = DitherContactDetector()
        res = det.process(t, x, a, f)
        assert det.events == [], f"seed {seed}"
        assert not res.flag.any()


def test_dither_release_hysteresis_and_phase_cue():
    t, x, a, f = dither_run(7, 1.25, T=2.5)
    back = t >= 1.8                                                # leaves contact at 1.8 s
    a = a + np.where(back, 0.1 * 0.97 * np.sin(2 * np.pi * 10.0 * (t - 0.5)), 0.0)
    det = DitherContactDetector()
    res = det.process(t, x, a, f)
    types = [e["type"] for e in det.events]
    assert types == ["contact", "release"]
    assert 1.8 < det.events[1]["time"] <= 1.8 + 3 * 0.1
    free = (t > 0.9) & (t < 1.2)
    assert np.all(np.abs(res.phase_difference[free]) < 0.3)      # free phase is learned
    with pytest.raises(ValueError, match="analysis_rate"):
        DitherContactDetector(analysis_rate=300.0)
    with pytest.raises(ValueError, match="release_fraction"):
        DitherContactDetector(contact_fraction=0.5, release_fraction=0.4)


# ----------------------------------------------------------------------------- deformation

def stiffness_trace(seed, t_yield=None, k0=11200.0, k1=380.0, T=3.0, gaps=False):
    rng = np.random.default_rng(seed)
    t = np.arange(0, T, DT)
    valid = (t >= 0.5).astype(float)
    k = np.full(t.size, np.nan)
    start = 0.5
    if gaps:      # contact lost and regained every second, estimator restarts low
        valid = ((t % 1.0) >= 0.3).astype(float)
    on = valid > 0
    since = np.zeros(t.size)
    for i in range(1, t.size):
        since[i] = since[i - 1] + DT if on[i] else 0.0
    k_true = k0 - (k0 * 0.7) * np.exp(-since / 0.03) if gaps else \
        k0 - (k0 - 1000.0) * np.exp(-np.maximum(t - start, 0) / 0.05)
    if t_yield is not None:
        k_true = np.where(t >= t_yield, k1 + (k0 - k1) * np.exp(-(t - t_yield) / 0.01), k_true)
    # slow AR(1) estimator wander (2%) + white noise (1%)
    ar = np.zeros(t.size)
    e = rng.standard_normal(t.size)
    for i in range(1, t.size):
        ar[i] = 0.999 * ar[i - 1] + 0.02 * np.sqrt(1 - 0.999 ** 2) * e[i]
    k = k_true * (1 + ar + 0.01 * rng.standard_normal(t.size))
    k[~on] = np.nan
    x = X_ENV + 0.002 * np.sin(2 * np.pi * 1.0 * t)
    f = np.where(on, k0 * np.maximum(x - X_ENV + 0.002, 0), 0.0)
    return t, x, f, k, valid


def test_deformation_detected_with_reduction():
    t_y = 2.0
    t, x, f, k, valid = stiffness_trace(11, t_yield=t_y)
    det = DeformationDetector()
    rng = np.random.default_rng(0)
    trig = []
    for lo, hi in _blocks(t.size, rng, 50, 4000):
        trig.append(det.process(t[lo:hi], x[lo:hi], f[lo:hi], k[lo:hi], valid[lo:hi]).trigger)
    trig = np.concatenate(trig)
    ev = [e for e in det.events if e["type"] == "plastic-deformation"]
    assert len(ev) == 1
    e = ev[0]
    assert e["stiffness_before"] == pytest.approx(11200.0, rel=0.05)
    assert e["reduction"] >= 0.90
    assert t_y <= e["time"] <= t_y + 0.1
    assert e["reported_time"] - t_y <= 0.1                         # within 100 ms of yield
    assert t[np.argmax(trig)] - t_y <= 0.05                        # countermeasure trigger
    assert e["position"] == pytest.approx(np.interp(e["time"], t, x), abs=1e-6)


def test_no_deformation_events_on_elastic_traces():
    for seed in range(20):
        for gaps in (False, True):
            t, x, f, k, valid = stiffness_trace(200 + seed, None, k0=1000.0, gaps=gaps)
            det = DeformationDetector()
            res = det.process(t, x, f, k, valid)
            assert det.events == [], f"seed {seed} gaps {gaps}"
            assert not res.flag.any()
            if not gaps:
                assert np.nanmax(res.reference) == pytest.approx(1000.0, rel=0.05)


def test_rupture_event():
    t = np.arange(0, 1.0, DT)
    x = X_ENV + 0.01 * t                                           # pressing at 10 mm/s
    f = np.where(t < 0.6, 10.0 * t / 0.6, 0.3)                     # collapses at 0.6 s
    det = DeformationDetector(rupture_min_force=1.0)
    det.process(t, x, f, np.full(t.size, 500.0), np.ones(t.size))
    rup = [e for e in det.events if e["type"] == "rupture"]
    assert len(rup) == 1
    assert rup[0]["time"] == pytest.approx(0.6, abs=2 * DT)
    assert rup[0]["force"] == pytest.approx(10.0, rel=1e-3)
    assert rup[0]["position"] == pytest.approx(X_ENV + 0.006, abs=1e-5)
    # unloading (force and position fall together) is not a rupture
    det2 = DeformationDetector(rupture_min_force=1.0)
    xu = X_ENV + 0.005 * np.sin(np.pi * t)
    det2.process(t, xu, 1000 * (xu - X_ENV), np.full(t.size, 1000.0), np.ones(t.size))
    assert det2.events == []


def _kv_rls(d, dd, f, beta=0.98):
    """Minimal 2-parameter KV RLS with constant forgetting (test helper, scalar maths)."""
    k, D = 1000.0, 10.0
    p11, p12, p22 = 1e3, 0.0, 1e3
    out = np.full(d.size, np.nan)
    for i in range(d.size):
        if d[i] <= 0:
            continue
        a, b = d[i], dd[i]
        pa, pb = p11 * a + p12 * b, p12 * a + p22 * b
        den = beta + a * pa + b * pb
        g1, g2 = pa / den, pb / den
        e = f[i] - (k * a + D * b)
        k += g1 * e
        D += g2 * e
        p11, p12, p22 = (p11 - g1 * pa) / beta, (p12 - g1 * pb) / beta, (p22 - g2 * pb) / beta
        out[i] = k
    return out


def test_clay_like_press_end_to_end():
    """Monotonic press through the yield point of an elasto-plastic environment (ch. 6)."""
    from palpate.models import ElastoPlastic
    t = np.arange(0, 2.2, DT)
    ep = ElastoPlastic(stiffness=11200.0, damping=20.0, yield_depth=2e-3, hardening=380.0)
    v = 2e-3
    d = np.where(t > 0.5, (t - 0.5) * v, -1e-3)
    dd = np.where(t > 0.5, v, 0.0)
    f = ep.force(d, dd) + 0.02 * np.random.default_rng(0).standard_normal(t.size)
    k = _kv_rls(d, dd, f)
    det = DeformationDetector()
    det.process(t, X_ENV + d, f, k, (d > 0).astype(float))
    t_yield = 0.5 + 2e-3 / v
    assert [e["type"] for e in det.events] == ["plastic-deformation"]
    e = det.events[0]
    assert e["stiffness_before"] == pytest.approx(11200.0, rel=0.02)
    assert e["reduction"] >= 0.90                         # Table 6.1: 96.6%
    assert 0 <= e["time"] - t_yield <= 0.1 and e["reported_time"] - t_yield <= 0.1


def test_threshold_and_dither_side_by_side(capsys):
    """Same synthetic runs through both detectors (reported side by side).

    With 0.05 N force noise the Appendix A threshold (0.1 N = 2 sigma) fires on noise right
    after the arm time (§5.1, fig. 5.4); a 0.3 N threshold avoids that but lags (fig. 5.2/5.5).
    """
    rows = []
    for law in sorted(FORCE_LAWS):
        for seed, tc in [(21, 1.2222), (22, 1.2677)]:
            t, x, a, f = dither_run(seed, tc, noise=0.02, K=0.0)
            f = f + FORCE_LAWS[law](np.maximum(x - X_ENV, 0.0))
            errs = []
            for thr in (0.1, 0.3):
                th = ThresholdContactDetector(threshold=thr, arm_time=0.3)
                th.process(t, x, f)
                errs.append(th.contact_position - X_ENV)
            di = DitherContactDetector()
            di.process(t, x, a, f)
            rows.append((law, seed, errs[0], errs[1], di.contact_position - X_ENV))
    with capsys.disabled():
        print("\nlaw        seed  threshold 0.1 N (um)  threshold 0.3 N (um)  dither (um)")
        for law, seed, e1, e3, ed in rows:
            print(f"{law:10s} {seed:4d}  {e1 * 1e6:20.1f}  {e3 * 1e6:20.1f}  {ed * 1e6:11.1f}")
    for law, seed, e1, e3, ed in rows:
        assert abs(ed) <= 20e-6
        assert e1 < -1e-3                      # false early trigger on noise
        assert abs(ed) <= abs(e3) + 1e-6        # equal only when the force steps (KV D v)
