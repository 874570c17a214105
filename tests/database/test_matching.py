"""Force-space matching: the distance against dense numerical integration, the k-n trade-off
of a power law, synthetic KV and HC materials (clean and noisy), and the online Matcher."""
import numpy as np
import pytest

from palpate.database import Entry, Matcher, gap
from palpate.database.matching import EPS
from palpate.estimation.recursive import KelvinVoigtRLS
from palpate.estimation.fitting import fit_hunt_crossley, fit_kelvin_voigt
from palpate.models import HuntCrossley, KelvinVoigt

P = ("stiffness", "damping", "exponent")


def _entry(name, model, par, cov=None, prange=(0.0, 0.01), vrange=(-0.02, 0.02), id_=None):
    cov = np.zeros((3, 3)) if cov is None else np.asarray(cov, dtype=float)
    return Entry(name=name, model=model, method="test", parameters=dict(par),
                 std={k: float(np.sqrt(cov[i, i])) for i, k in enumerate(P)}, covariance=cov,
                 penetration_range=prange, velocity_range=vrange, id=id_)


def _law(e):
    p = e.parameters
    if e.model == "kelvin-voigt":
        return KelvinVoigt(p["stiffness"], p["damping"])
    return HuntCrossley(p["stiffness"], p["damping"], p["exponent"])


def _dense_distance(q, e, n=4000, m=201):
    """Reference: dense trapezoid rules in δ and v, finite-difference force Jacobians."""
    d0, d1 = q.penetration_range
    lo, hi = max(d0, e.penetration_range[0]), min(d1, e.penetration_range[1])
    a, b = max(q.velocity_range[0], e.velocity_range[0]), min(q.velocity_range[1],
                                                               e.velocity_range[1])

    def vmean(y, V):
        return np.trapezoid(y, V[:, 0], axis=0) / np.ptp(V[:, 0])

    D, V = np.meshgrid(np.linspace(d0 + 1e-12, d1, n), np.linspace(*q.velocity_range, m))
    S = np.sqrt(np.trapezoid(vmean(_law(q).force(D, V, clip=False) ** 2, V), D[0])
                / (d1 - d0))
    D, V = np.meshgrid(np.linspace(lo + 1e-12, hi, n), np.linspace(a, b, m))

    def var(x):
        J = []
        for i, k in enumerate(P):
            if x.model == "kelvin-voigt" and i == 2:
                J.append(0 * D)
                continue
            h = 1e-6 * max(abs(x.parameters[k]), 1.0)
            up, dn = dict(x.parameters), dict(x.parameters)
            up[k] += h
            dn[k] -= h
            fu = _law(_entry("u", x.model, up)).force(D, V, clip=False)
            fd = _law(_entry("d", x.model, dn)).force(D, V, clip=False)
            J.append((fu - fd) / (2 * h))
        J = np.stack(J, -1)
        return vmean(np.einsum("...i,ij,...j->...", J, x.covariance, J), V)

    w = 1.0 / (var(q) + var(e) + (EPS * S) ** 2)
    df2 = vmean((_law(q).force(D, V, clip=False) - _law(e).force(D, V, clip=False)) ** 2, V)
    return np.sqrt(np.trapezoid(w * df2, D[0]) / np.trapezoid(w, D[0])) / S


@pytest.mark.parametrize("with_cov", [False, True])
def test_distance_equals_dense_integration(with_cov):
    rng = np.random.default_rng(1)
    q = _entry("q", "hunt-crossley", {"stiffness": 2e4, "damping": 800, "exponent": 1.4},
               prange=(0.0, 0.008), vrange=(-0.01, 0.03))
    others = [
        _entry("kv", "kelvin-voigt", {"stiffness": 900, "damping": 50, "exponent": 1.0},
               prange=(0.0, 0.006), vrange=(-0.02, 0.02)),
        _entry("hc", "hunt-crossley", {"stiffness": 1.5e4, "damping": 2e3, "exponent": 1.3},
               prange=(0.001, 0.012), vrange=(0.0, 0.05)),
    ]
    if with_cov:
        for x in [q] + others:
            s = np.array([0.05 * x.parameters["stiffness"], 0.2 * x.parameters["damping"],
                          0.02 if x.model == "hunt-crossley" else 0.0])
            C = rng.uniform(-0.5, 0.5, (3, 3))
            R = np.eye(3) + 0.3 * (C + C.T) / 2
            x.covariance = np.diag(s) @ R @ np.diag(s)
    fine = Matcher(others, grid=256).distances(q.model, q.parameters, q.covariance,
                                               q.penetration_range, q.velocity_range)[:, 0]
    fine = fine.copy()
    default = Matcher(others).distances(q.model, q.parameters, q.covariance,
                                        q.penetration_range, q.velocity_range)[:, 0]
    for i, e in enumerate(others):
        ref = _dense_distance(q, e)
        assert fine[i] == pytest.approx(ref, rel=1e-3)  # converges to the integral
        assert default[i] == pytest.approx(ref, rel=2e-2)  # the default grid is close


def test_power_law_specimens_of_one_material_are_near_despite_k():
    """k +20 % with the exponent that keeps the force alike beats a material 20 % stiffer."""
    a = _entry("A", "hunt-crossley", {"stiffness": 1e4, "damping": 0.0, "exponent": 1.5}, id_=1)
    # same force at mid range: k' δm^n' = k δm^n with k' = 1.2 k
    dm = 0.005
    n2 = 1.5 - np.log(1.2) / np.log(dm)
    a2 = _entry("A'", "hunt-crossley", {"stiffness": 1.2e4, "damping": 0.0, "exponent": n2},
                id_=2)
    b = _entry("B", "hunt-crossley", {"stiffness": 1.2e4, "damping": 0.0, "exponent": 1.5},
               id_=3)
    ranking = Matcher([b, a2]).rank(a)
    assert [r["name"] for r in ranking] == ["A'", "B"]
    # raw parameters would say the opposite: A' differs from A in k *and* n
    assert abs(n2 - 1.5) > 0.03


def _push(rng, depth, speed, n=4000, rate=1000.0):
    """A loading-unloading push: penetration [m], its rate [m/s]."""
    t = np.arange(n) / rate
    delta = depth * np.sin(np.pi * t / t[-1]) ** 2 * (1 + 0.05 * rng.standard_normal())
    return delta, np.gradient(delta, t)


def _identified(name, model, truth, rng, noise, id_):
    delta, v = _push(rng, depth=0.01, speed=0.02)
    f = truth.force(delta, v, clip=False) + noise * rng.standard_normal(delta.size)
    fit = (fit_kelvin_voigt if model == "kelvin-voigt" else fit_hunt_crossley)(delta, v, f)
    m = delta > 0
    return _entry(name, model, fit.parameters, fit.covariance if model == "hunt-crossley"
                  else np.pad(fit.covariance, ((0, 1), (0, 1))),
                  prange=(0.0, float(delta.max())),
                  vrange=(float(np.percentile(v[m], 1)), float(np.percentile(v[m], 99))),
                  id_=id_)


@pytest.mark.parametrize("noise", [0.0, 0.2])
def test_synthetic_materials_are_recognised(noise):
    rng = np.random.default_rng(7)
    materials = {
        "soft-kv": ("kelvin-voigt", KelvinVoigt(800.0, 40.0)),
        "firm-kv": ("kelvin-voigt", KelvinVoigt(1000.0, 60.0)),
        "gel-hc": ("hunt-crossley", HuntCrossley(3e4, 2e3, 1.45)),
        "tissue-hc": ("hunt-crossley", HuntCrossley(2.4e4, 1e3, 1.35)),
    }
    stored = [_identified(n, m, law, rng, noise, i + 1)
              for i, (n, (m, law)) in enumerate(materials.items())]
    matcher = Matcher(stored)
    for name, (model, law) in materials.items():
        query = _identified("query", model, law, rng, noise, None)  # another specimen/push
        ranking = matcher.rank(query)
        assert ranking[0]["name"] == name, ranking
        assert gap(ranking) > 0.05, ranking


def test_online_matcher_converges_to_the_touched_material():
    rng = np.random.default_rng(11)
    a = _entry("A", "kelvin-voigt", {"stiffness": 1000.0, "damping": 50.0, "exponent": 1.0},
               id_=1)
    b = _entry("B", "kelvin-voigt", {"stiffness": 1400.0, "damping": 50.0, "exponent": 1.0},
               id_=2)
    c = _entry("C", "kelvin-voigt", {"stiffness": 700.0, "damping": 80.0, "exponent": 1.0},
               id_=3)
    matcher = Matcher([a, b, c])
    delta, v = _push(rng, 0.01, 0.02)
    f = KelvinVoigt(1400.0, 50.0).force(delta, v, clip=False) + 0.05 * rng.standard_normal(
        delta.size)
    est = KelvinVoigtRLS()
    firsts = []
    for i in range(0, delta.size, 200):
        est.update_many(delta[i:i + 200], v[i:i + 200], f[i:i + 200])
        P3 = np.zeros((3, 3))
        P3[:2, :2] = est.P * max(est.residual_variance, 1e-12)
        r = matcher.update(est.parameters, P3, (0.0, 0.01), (-0.03, 0.03),
                           model="kelvin-voigt")
        firsts.append(r[0]["name"])
    assert matcher.ranking[0]["name"] == "B"
    assert set(firsts[len(firsts) // 2:]) == {"B"}
