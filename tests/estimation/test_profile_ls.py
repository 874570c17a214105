"""The profile least-squares Hunt-Crossley estimator (palpate.estimation.profile_ls, kernel
palpate.core.estimation.profile_ls) against independent references: the statistics and the
per-exponent fits against numpy.linalg.lstsq on the weighted regression, the powers against
numpy.power, the a-priori prediction against the previous estimate, and the one-solve-per-block
path (``update_block``, used by ``palpate serve``) against the solve-per-sample path
(``update_many``/``trace``, used by ``palpate identify``), bit for bit."""
from __future__ import annotations

import math

import numpy as np
import pytest

from palpate.core.estimation import profile_ls as P
from palpate.estimation.profile_ls import HuntCrossleyProfileLS


def press(n=3000, seed=0, rate=1000.0, k=1e4, lam=800.0, nexp=1.35, noise=0.02):
    """Penetration, velocity and force of repeated presses, with some samples outside the
    gate (δ <= 0, a NaN velocity) and force noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    w = 2 * np.pi * 1.7
    d = -4e-4 + 3e-3 * np.sin(w * t) ** 2
    v = 3e-3 * w * np.sin(2 * w * t)
    f = (k + lam * v) * np.maximum(d, 0.0) ** nexp + noise * rng.standard_normal(n)
    v[rng.choice(n, 5, replace=False)] = np.nan
    return d, v, f


def gated(d, v, f, e):
    o = e.options
    return (d > o["min_penetration"]) & (f > o["min_force"]) & np.isfinite(v)


def grid(e):
    lo, h, m = e._prm[P.P_N0], e._prm[P.P_STEP], int(e._prm[P.P_M])
    return lo + h * np.arange(m)


def test_powers_match_numpy_power():
    e = HuntCrossleyProfileLS()
    n = grid(e)
    out = np.empty(n.size)
    for d in (1e-6, 3.7e-4, 2e-3, 0.5, 1.0, 2.0):
        P.powers(e._prm, d, out)
        np.testing.assert_allclose(out, np.power(d, n), rtol=1e-13, atol=0)


@pytest.mark.parametrize("beta", [1.0, 0.995])
def test_statistics_and_fits_equal_weighted_lstsq(beta):
    """S_j, b_j and c are the forgetting-weighted sums over the gated samples; each exponent's
    (k, λ, cost) is the weighted least-squares fit of F = (k + λ δ̇) δ^n_j (lstsq)."""
    d, v, f = press(n=1500, seed=1)
    e = HuntCrossleyProfileLS(forgetting_factor=beta)
    e.update_many(d, v, f)
    g = gated(d, v, f, e)
    dg, vg, fg = d[g], v[g], f[g]
    w = beta ** np.arange(dg.size - 1, -1, -1.0)
    nj = grid(e)
    assert e.samples == dg.size
    assert e._state[P.S_C] == pytest.approx(np.sum(w * fg * fg), rel=1e-12)
    costs = np.empty(nj.size)
    for j, n in enumerate(nj):
        p = dg ** n
        A = np.column_stack((p, p * vg))
        S = A.T @ (w[:, None] * A)
        b = A.T @ (w * fg)
        ref = np.array([S[0, 0], S[0, 1], S[1, 1], b[0], b[1]])
        # summation error bound: a few n·ε of the sum of |terms| (S12, b2 cancel)
        scale = np.abs(A).T @ (w[:, None] * np.abs(A))
        scale = np.array([scale[0, 0], scale[0, 1], scale[1, 1],
                          *(np.abs(A).T @ (w * np.abs(fg)))])
        assert np.all(np.abs(e._stats[:, j] - ref) <= 1e-12 * scale)
        sw = np.sqrt(w)
        sol, res, *_ = np.linalg.lstsq(A * sw[:, None], fg * sw, rcond=None)
        k, lam, cost = P._solve(e._stats, j, e._state[P.S_C])
        assert k == pytest.approx(sol[0], rel=1e-7)
        assert lam == pytest.approx(sol[1], rel=1e-6)
        costs[j] = np.sum(w * (fg - A @ sol) ** 2)
        assert cost == pytest.approx(costs[j], rel=1e-5)
    # the grid minimum is lstsq's, the refined exponent lies within half a step of it
    best = int(np.argmin(costs))
    assert int(e._state[P.S_BEST]) == best
    assert abs(e.parameters["exponent"] - nj[best]) <= 0.5 * e._prm[P.P_STEP]
    assert e.parameters["exponent"] == pytest.approx(1.35, abs=0.05)


def test_a_priori_prediction_uses_the_previous_estimate():
    d, v, f = press(n=800, seed=2)
    e = HuntCrossleyProfileLS()
    tr = e.trace(d, v, f)
    th = tr.theta
    idx = np.nonzero(tr.updated)[0]
    assert idx.size > 100
    for a, b in zip(idx[1:], idx[:-1]):
        k, lam, n = th[a - 1]           # the estimate after the sample before a
        fh = (k + lam * v[a]) * d[a] ** n
        assert tr.f_hat[a] == fh
        assert tr.error[a] == f[a] - fh
    assert tr.f_hat[idx[0]] == 0.0      # no estimate before the first sample


def _blocks(n, rng):
    """Random block boundaries: sizes 1..300, with some single samples."""
    cuts = [0]
    while cuts[-1] < n:
        cuts.append(min(n, cuts[-1] + int(rng.choice([1, 2, 3, 5, 10, 255, 256, 300]))))
    return cuts


@pytest.mark.parametrize("beta, seed", [(1.0, 3), (0.999, 4)])
def test_per_block_solve_is_bit_identical_to_per_sample(beta, seed):
    """update_block (one solve per block, palpate serve) ends every block on the same
    estimate, statistics, prediction and error as update_many (a solve per sample, palpate
    identify), bit for bit: also for blocks that end outside the gate, blocks with no gated
    sample and block sizes that are not multiples of the accumulation tile."""
    d, v, f = press(n=4000, seed=seed)
    rng = np.random.default_rng(seed)
    per_sample = HuntCrossleyProfileLS(forgetting_factor=beta)
    per_block = HuntCrossleyProfileLS(forgetting_factor=beta)
    cuts = _blocks(d.size, rng)
    assert len(cuts) > 20
    n_out = 0
    for a, b in zip(cuts[:-1], cuts[1:]):
        th = per_sample.update_many(d[a:b], v[a:b], f[a:b])
        tb = per_block.update_block(d[a:b], v[a:b], f[a:b])
        np.testing.assert_array_equal(tb, th[-1])
        np.testing.assert_array_equal(per_block._stats, per_sample._stats)
        np.testing.assert_array_equal(per_block._state, per_sample._state)
        n_out += not gated(d[b - 1:b], v[b - 1:b], f[b - 1:b], per_block)[0]
    assert n_out > 0
    assert per_block.samples == gated(d, v, f, per_block).sum()
    # covariance and std follow from the same state
    np.testing.assert_array_equal(per_block.P, per_sample.P)
    assert per_block.std == per_sample.std


def test_per_block_of_no_gated_sample_changes_nothing():
    e = HuntCrossleyProfileLS()
    before = e.theta
    e.update_block([0.0, -1e-3], [0.1, 0.2], [1.0, 2.0])
    np.testing.assert_array_equal(e.theta, before)
    assert e.samples == 0 and not np.any(e._stats)
    e.update_block([], [], [])
    assert e.samples == 0
    with pytest.raises(ValueError, match="same length"):
        e.update_block([1e-3, 2e-3], [0.0], [1.0, 2.0])


def test_noise_free_recovers_the_truth():
    d, v, f = press(n=3000, seed=5, noise=0.0)
    e = HuntCrossleyProfileLS()
    e.update_block(d, v, f)
    p = e.parameters
    assert p["exponent"] == pytest.approx(1.35, abs=1e-3)
    assert p["stiffness"] == pytest.approx(1e4, rel=0.01)
    assert p["damping"] == pytest.approx(800.0, rel=0.01)
    assert math.isfinite(e.std["exponent"])


def test_damping_not_excited_fits_the_elastic_part():
    """A zero velocity (S22 = 0): every exponent fits k alone (lstsq on δ^n), λ = 0; the
    per-block path agrees bit for bit."""
    d, _, f = press(n=1200, seed=6, noise=0.01)
    v = np.zeros_like(d)
    e = HuntCrossleyProfileLS()
    e.update_many(d, v, f)
    blk = HuntCrossleyProfileLS()
    for a in range(0, d.size, 100):
        blk.update_block(d[a:a + 100], v[a:a + 100], f[a:a + 100])
    np.testing.assert_array_equal(blk._state, e._state)
    g = gated(d, v, f, e)
    nj = grid(e)
    costs = []
    for j, n in enumerate(nj):
        p = d[g] ** n
        sol, *_ = np.linalg.lstsq(p[:, None], f[g], rcond=None)
        k, lam, cost = P._solve(e._stats, j, e._state[P.S_C])
        assert lam == 0.0 and k == pytest.approx(sol[0], rel=1e-9)
        costs.append(np.sum((f[g] - p * sol[0]) ** 2))
    assert int(e._state[P.S_BEST]) == int(np.argmin(costs))
    assert e.parameters["damping"] == 0.0
