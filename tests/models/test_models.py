"""Environment models, energy analysis and restitution (thesis ch. 3, ch. 6)."""
import numpy as np
import pytest

from palpate.models import (ElastoPlastic, HuntCrossley, KelvinVoigt, energy_analysis,
    hysteresis_loop, power_flow, restitution_coefficient, simulate_impact)


def test_forces_piecewise_and_clipping():
    kv = KelvinVoigt(1000.0, 100.0)
    d = np.array([-1e-3, 0.0, 1e-3, 1e-3])
    v = np.array([0.1, 0.1, 0.1, -0.5])
    np.testing.assert_allclose(kv.force(d, v, clip=False), [0, 10.0, 11.0, -49.0])
    np.testing.assert_allclose(kv.force(d, v), [0, 10.0, 11.0, 0.0])
    hc = HuntCrossley(1e5, 1e4, 1.2)
    f = hc.force(d, v, clip=False)
    dn = 1e-3 ** 1.2
    np.testing.assert_allclose(f, [0, 0, dn * (1e5 + 1e3), dn * (1e5 - 5e3)])
    assert np.all(hc.force(np.array([1e-3]), np.array([-20.0])) >= 0)   # v < -k/lambda: clipped


def test_hc_lambda0_n1_is_linear_spring():
    rng = np.random.default_rng(0)
    d = rng.uniform(-1e-3, 5e-3, 100)
    v = rng.normal(0, 0.1, 100)
    hc = HuntCrossley(2500.0, 0.0, 1.0)
    np.testing.assert_allclose(hc.force(d, v), np.where(d > 0, 2500.0 * d, 0.0), rtol=1e-15)
    np.testing.assert_allclose(hc.force(d, v), KelvinVoigt(2500.0, 0.0).force(d, v), rtol=1e-15)
    assert simulate_impact(hc, 0.5, 0.1).restitution == pytest.approx(1.0, abs=1e-7)


@pytest.mark.parametrize("m,K,D", [(0.5, 1000.0, 5.0), (1.0, 1e4, 50.0), (0.5, 1000.0, 30.0)])
def test_kv_restitution_closed_form_matches_impact(m, K, D):
    kv = KelvinVoigt(K, D)
    e_cf = restitution_coefficient(kv, mass=m)                       # (3.7)
    assert e_cf == pytest.approx(np.exp(-D * np.pi / np.sqrt(4 * m * K - D ** 2)), rel=1e-15)
    for vi in (0.01, 0.3):                                           # independent of v_i
        e_sim = restitution_coefficient(kv, m, vi, method="simulation")
        assert e_sim == pytest.approx(e_cf, rel=0.01)
    # without tension (separation at F = 0) the mass leaves earlier and faster
    assert simulate_impact(kv, m, 0.1, separation="force").restitution > e_cf


@pytest.mark.parametrize("vi", [0.01, 0.05, 0.1, 0.3])
def test_hc_restitution_low_speed(vi):
    # (3.11) is first order in alpha = lambda v_i / k; the neglected term is ~ (4/9) alpha^2,
    # so the simulated impact must agree within alpha^2 (here alpha <= 0.03).
    hc = HuntCrossley(1e4, 1e3, 1.3)
    alpha = hc.damping * vi / hc.stiffness
    e_cf = hc.restitution(impact_speed=vi)
    assert e_cf == pytest.approx(1 - 2 * alpha / 3, rel=1e-15)
    e_sim = simulate_impact(hc, 0.5, vi).restitution
    assert abs(e_sim - e_cf) <= alpha ** 2
    assert e_sim < 1.0
    # n does not matter (§3.5)
    e_n2 = simulate_impact(HuntCrossley(1e4, 1e3, 1.7), 0.5, vi).restitution
    assert abs(e_n2 - e_cf) <= alpha ** 2


@pytest.mark.parametrize("model", [KelvinVoigt(1000.0, 10.0), HuntCrossley(1e5, 5e3, 1.5)])
def test_dissipated_energy_loop_area_and_power(model):
    m, vi = 0.5, 0.2
    imp = simulate_impact(model, m, vi, points=20001)
    ea = energy_analysis(imp.time, imp.delta, imp.force, imp.delta_dot)
    loop = np.trapezoid(imp.force, imp.delta) if hasattr(np, "trapezoid") else np.trapz(imp.force, imp.delta)
    p = power_flow(imp.force, imp.delta_dot)
    circ = np.trapezoid(p, imp.time) if hasattr(np, "trapezoid") else np.trapz(p, imp.time)
    kinetic = 0.5 * m * vi ** 2 * (1 - imp.restitution ** 2)        # (3.3)
    assert ea.dissipated == pytest.approx(loop, rel=1e-6)
    assert ea.dissipated == pytest.approx(circ, rel=1e-6)
    assert ea.loop_area == pytest.approx(loop, rel=1e-12)
    assert ea.dissipated == pytest.approx(kinetic, rel=1e-4)
    assert ea.H1 == pytest.approx(0.5 * m * vi ** 2, rel=1e-4)
    if isinstance(model, KelvinVoigt):
        assert ea.H3 > 1e-4 * ea.H1                                  # tensile restitution (3.6)
    else:
        assert ea.H3 <= 1e-6 * ea.H1                                 # (3.10): H3 = 0


def test_kv_sinusoidal_loop_area_closed_form():
    kv = KelvinVoigt(2000.0, 40.0)
    X, w = 1e-3, 2 * np.pi * 3.0
    t = np.linspace(0, 2 * np.pi / w, 20001)
    d = X * (1 + np.sin(w * t))                     # stays in contact (delta >= 0)
    v = X * w * np.cos(w * t)
    dd, f = hysteresis_loop(kv, d, v, clip=False)
    ea = energy_analysis(t, dd, f, v)
    assert ea.dissipated == pytest.approx(np.pi * kv.damping * w * X ** 2, rel=1e-6)
    assert ea.loop_area == pytest.approx(np.pi * kv.damping * w * X ** 2, rel=1e-6)


@pytest.mark.parametrize("n", [1.0, 1.5])
def test_elastoplastic_permanent_set_closed_form(n):
    ep = ElastoPlastic(stiffness=11200.0 if n == 1 else 3e5, exponent=n, yield_depth=1e-3,
                       hardening=380.0, ultimate_depth=8e-3)
    dmax = 4e-3
    d = np.r_[np.linspace(0, dmax, 4001), np.linspace(dmax, 0, 4001)]
    state = ep.initial_state()
    f = ep.force(d, np.zeros_like(d), state)
    from palpate.core.models.elastoplastic import EP_S_SET, EP_S_DMAX, EP_S_FMAX
    fmax = ep.yield_force + 380.0 * (dmax - 1e-3)
    assert f[4000] == pytest.approx(fmax, rel=1e-12)
    p_cf = dmax - (fmax / ep.stiffness) ** (1 / n)                  # delta_max - F_max/K for KV
    assert state[EP_S_SET] == pytest.approx(p_cf, rel=1e-12)
    assert float(ep.permanent_set(dmax)) == pytest.approx(p_cf, rel=1e-12)
    assert state[EP_S_DMAX] == dmax and state[EP_S_FMAX] == pytest.approx(fmax, rel=1e-12)
    assert np.all(f >= 0)
    unload = d[4001:]
    assert np.all(f[4001:][unload <= p_cf] == 0.0)                   # set persists after release
    # reloading is elastic from the set and rejoins the backbone at delta_max
    f2 = ep.force(np.linspace(0, dmax, 2001), np.zeros(2001), state)
    assert f2[-1] == pytest.approx(fmax, rel=1e-9)
    np.testing.assert_allclose(f2, ep.stiffness * np.maximum(np.linspace(0, dmax, 2001) - p_cf, 0) ** n,
                               rtol=1e-9, atol=1e-12)


def test_elastoplastic_elastic_below_yield_and_rupture():
    ep = ElastoPlastic(stiffness=1e4, damping=5.0, yield_force=10.0, hardening=500.0,
                       ultimate_force=11.0, residual_force=0.5, softening_length=2e-4)
    assert ep.yield_depth == pytest.approx(1e-3) and ep.ultimate_depth == pytest.approx(3e-3)
    d = np.r_[np.linspace(0, 0.9e-3, 100), np.linspace(0.9e-3, 0, 100)]
    st = ep.initial_state()
    f = ep.force(d, np.zeros_like(d), st)
    np.testing.assert_allclose(f, 1e4 * d)                           # purely elastic
    assert st[0] == 0.0
    d = np.linspace(0, 6e-3, 6001)
    f = ep.force(d, np.zeros_like(d))
    i = np.searchsorted(d, 3e-3)
    assert f[i - 1] == pytest.approx(11.0, rel=1e-3)
    assert f[-1] == pytest.approx(0.5 + 10.5 * np.exp(-3e-3 / 2e-4), rel=1e-9)
    np.testing.assert_allclose(ep.backbone(d[1:]), f[1:], rtol=1e-12)
    assert np.all(f >= 0)


def test_validation_names_parameter():
    with pytest.raises(ValueError, match="stiffness"):
        KelvinVoigt(-1.0, 1.0)
    with pytest.raises(ValueError, match="damping"):
        HuntCrossley(1.0, float("nan"), 1.5)
    with pytest.raises(ValueError, match="exponent"):
        HuntCrossley(1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="yield"):
        ElastoPlastic(1e4)
    with pytest.raises(ValueError, match="hardening"):
        ElastoPlastic(1e4, yield_depth=1e-3, hardening=2e4)
    with pytest.raises(ValueError, match="ultimate_depth"):
        ElastoPlastic(1e4, yield_depth=1e-3, ultimate_depth=5e-4)
    with pytest.raises(ValueError, match="damping_model"):
        ElastoPlastic(1e4, yield_depth=1e-3, damping_model="maxwell")
    with pytest.raises(ValueError, match="mass"):
        KelvinVoigt(1.0, 0.1).restitution(0.0)
    with pytest.raises(ValueError, match="separation"):
        simulate_impact(KelvinVoigt(1.0, 0.1), 1.0, 1.0, separation="x")
