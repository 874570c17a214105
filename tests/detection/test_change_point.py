"""Contact-onset estimators on force series: palpate.detection.force_onset and the kernel's
least-squares hinge change point, against known onsets and a brute-force lstsq search."""
import numpy as np
import pytest

from palpate.core.detection import hinge_change_point
from palpate.detection.detectors import force_onset

T = 1e-4
TAU = 0.3  # true onset [s]


def _push(m, noise, seed=1, rate=40.0 / 0.05):
    """Free motion at 0.2 N, then a power-law rise b (t - tau)^m; x moves at 2 mm/s."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 0.5, T)
    rise = 40.0 * (np.clip(t - TAU, 0.0, None) * (rate / 40.0)) ** m
    f = 0.2 + rise + noise * rng.standard_normal(t.size)
    x = 0.01 + 0.002 * t
    return t, f, x


@pytest.mark.parametrize("m", [1.0, 1.2, 1.5, 2.0])
@pytest.mark.parametrize("noise", [0.0, 0.005])
def test_force_onset_finds_the_onset_of_kv_and_hc_rises(m, noise):
    t, f, x = _push(m, noise)
    onset, position = force_onset(t, f, x, 0.25, 0.4, 0.25)
    assert abs(onset - TAU) <= 2 * T
    assert position == pytest.approx(0.01 + 0.002 * onset, rel=1e-12)


@pytest.mark.parametrize("noise", [0.0, 0.05])
@pytest.mark.parametrize("fs", [1e3, 1e4])
def test_force_onset_places_a_kelvin_voigt_impact_at_the_step(noise, fs):
    """F = K d + D v from the impact on: a step D v (0.21 N, below a 6-sigma band of 0.3 N
    when noisy) and a ramp; a ramp-only shape fit would back-date the onset by D/K = 14 ms
    (86 um at 6.1 mm/s)."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 1.0, 1.0 / fs)
    v, K, D, tau = 0.0061, 2500.0, 35.0, 0.6
    d = np.clip(t - tau, 0.0, None) * v
    f = np.where(t >= tau, K * d + D * v, 0.0) + noise * rng.standard_normal(t.size)
    x = -0.002 + v * t
    onset, _ = force_onset(t, f, x, 0.3, 0.8, 0.3)
    assert abs(onset - tau) <= 1.5 / fs + (2e-3 if noise else 0.0)  # a few samples, not 14 ms


def test_force_onset_removes_the_measurement_lag():
    t, f, x = _push(1.2, 0.005)
    onset = force_onset(t, f, x, 0.25, 0.4, 0.25)[0]
    lagged = force_onset(t, f, x, 0.25, 0.4, 0.25, lag=1.7e-3)[0]
    assert lagged == pytest.approx(onset - 1.7e-3, abs=1e-15)


def test_force_onset_band_follows_the_noise():
    # a rise of 0.03 N is inside the band of a noisy free motion (6 sigma = 0.3 N), but found
    # when the free motion is quiet
    t, f, x = _push(1.0, 0.0, rate=0.03 / 0.2)
    assert force_onset(t, f, x, 0.25, 0.45, 0.25) is not None
    noisy = f + 0.05 * np.random.default_rng(5).standard_normal(t.size)
    assert force_onset(t, noisy, x, 0.25, 0.45, 0.25) is None


def test_force_onset_none_without_baseline_rise_or_window():
    t, f, x = _push(1.0, 0.0)
    assert force_onset(t, f, x, 0.25, 0.4, t[5]) is None      # fewer than 10 free samples
    assert force_onset(t, f, x, 0.1, 0.29, 0.25) is None      # force not above band at the end
    assert force_onset(t, f, x, 0.6, 0.7, 0.25) is None       # empty search window
    assert force_onset(t, f, x, 0.0, 0.4, 0.25)[0] >= t[0]    # never before the data


def _lstsq_onset(f, lo, hi, n):
    """Brute force: for every onset j, lstsq of f = c + b ((i - j)+ / L)^n, keep b > 0."""
    L = f.size
    i = np.arange(L)
    best, bj = np.inf, -1
    for j in range(lo, hi + 1):
        g = (np.clip(i - j, 0, None) / L) ** n
        A = np.column_stack([np.ones(L), g])
        coef, *_ = np.linalg.lstsq(A, f, rcond=None)
        r = float(np.sum((A @ coef - f) ** 2))
        if coef[1] > 0 and r < best:
            best, bj = r, j
    return bj


@pytest.mark.parametrize("n", [1.0, 1.3, 2.0])
def test_hinge_change_point_equals_brute_force_lstsq(n):
    rng = np.random.default_rng(int(10 * n))
    L, j0 = 180, 97
    i = np.arange(L)
    f = 0.3 + 5.0 * (np.clip(i - j0, 0, None) / L) ** n + 0.01 * rng.standard_normal(L)
    j = hinge_change_point(f, 20, 150, n, False)
    assert j == _lstsq_onset(f, 20, 150, n)
    assert abs(j - j0) <= 3


def test_hinge_change_point_exact_without_noise_and_searched_exponent():
    L, j0 = 400, 233
    i = np.arange(L)
    f = 1.0 + 2.0 * (np.clip(i - j0, 0, None) / L) ** 1.5
    assert hinge_change_point(f, 0, 380, 1.5, False) == j0
    # n <= 0 searches n in {1, 1.1, ..., 2}; 1.5 is on that grid
    assert hinge_change_point(f, 0, 380, 0.0, False) == j0


def test_hinge_change_point_step_model_for_an_impact():
    # a KV impact: a step D v at the onset, then the ramp K delta
    rng = np.random.default_rng(3)
    L, j0 = 300, 140
    i = np.arange(L)
    f = 0.1 + np.where(i >= j0, 0.8, 0.0) + 3.0 * np.clip(i - j0, 0, None) / L
    f += 0.005 * rng.standard_normal(L)
    assert hinge_change_point(f, 50, 250, 1.0, True) == j0
    # without the step model the ramp alone is fitted and lands earlier
    assert hinge_change_point(f, 50, 250, 1.0, False) < j0


def test_hinge_change_point_refuses_what_it_cannot_fit():
    f = np.linspace(2.0, 1.0, 100)        # falling force: no b > 0 fit
    assert hinge_change_point(f, 0, 90, 1.0, False) == -1
    assert hinge_change_point(np.ones(3), 0, 2, 1.0, False) == -1      # too short
    assert hinge_change_point(np.ones(50), 30, 10, 1.0, False) == -1   # empty interval


def _lstsq_shape(tt, ff, tau, m, post, kind):
    """Residual of one rise shape by numpy.linalg.lstsq (inf where the constraints fail)."""
    g = np.clip(tt - tau, 0.0, None) ** m
    if kind == "ramp":
        A, y = g[post:, None], ff[post:]
    elif kind == "both":
        A, y = np.column_stack([np.ones_like(g), g]), ff
    else:
        A, y = np.column_stack([np.ones_like(g), (tt >= tau).astype(float), g]), ff
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    if coef[-1] <= 0 or (kind == "step" and coef[1] < 0):
        return np.inf
    return float(np.sum((A @ coef - y) ** 2))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rise_shape_residuals_equal_lstsq(seed):
    # the force_onset kernel's three shape fits, onset by onset and exponent by exponent,
    # against numpy.linalg.lstsq on the same samples
    from palpate.core.detection.change_point import RISE_EXPONENTS, rise_shape_residuals
    rng = np.random.default_rng(seed)
    N, post = 400, 260
    tt = 0.2 + T * np.arange(N) + T * 0.3 * rng.random(N).cumsum() / N  # slightly uneven
    tau0 = tt[180] + 0.4 * T
    m0 = 1.0 + 0.25 * seed
    ff = (0.3 * (seed % 2) * (tt >= tau0) + 2e3 * np.clip(tt - tau0, 0, None) ** m0
          + 0.02 * rng.standard_normal(N))
    taus = np.linspace(tt[0] - 3 * T, tt[post], 61)
    out = [np.empty((taus.size, RISE_EXPONENTS)) for _ in range(3)]
    rise_shape_residuals(tt, ff, taus, post, *out)
    for kind, R in zip(("ramp", "both", "step"), out):
        for i in range(0, taus.size, 4):
            for jm in range(RISE_EXPONENTS):
                ref = _lstsq_shape(tt, ff, taus[i], 1.0 + 0.25 * jm, post, kind)
                if np.isfinite(ref):
                    assert R[i, jm] == pytest.approx(ref, rel=1e-7, abs=1e-12), (kind, i, jm)
                else:
                    assert R[i, jm] == np.inf, (kind, i, jm)
    # the truth is among the best: the least residual onset lies next to tau0
    i, jm = np.unravel_index(np.argmin(out[2]), out[2].shape)
    assert abs(taus[i] - tau0) < 3 * T and jm == seed
