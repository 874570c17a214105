"""Goertzel kernels against numpy.fft and the direct DTFT sum (thesis 5.3)."""
import numpy as np
import pytest

from palpate.core.detection.goertzel import (goertzel_blocks, goertzel_stream, sliding_goertzel,
    decimate_mean, decimate_pick, GS_SIZE, SG_HEADER, DM_SIZE)
from palpate.detection.detectors import goertzel, sliding_goertzel as sliding_public


@pytest.mark.parametrize("N", [8, 20, 64])
def test_block_equals_fft_bin_integer_k(N):
    rng = np.random.default_rng(N)
    for _ in range(5):
        x = rng.standard_normal(N * 7)
        F = np.fft.fft(x.reshape(-1, N), axis=1)
        for k in range(N):
            X = goertzel_blocks(x, 2 * np.pi * k / N, N)
            np.testing.assert_allclose(X, F[:, k], rtol=0, atol=1e-9)


def test_non_integer_bin_equals_dtft():
    rng = np.random.default_rng(1)
    N = 20
    x = rng.standard_normal(N * 5)
    for k in (0.37, 1.5, 3.21):
        w = 2 * np.pi * k / N
        n = np.arange(N)
        ref = (x.reshape(-1, N) * np.exp(-1j * w * n)).sum(axis=1)
        np.testing.assert_allclose(goertzel_blocks(x, w, N), ref, rtol=0, atol=1e-9)


def test_public_goertzel_table_5_1_and_normalisation():
    fs, f, N, A = 200.0, 10.0, 20, 0.1
    t = np.arange(200) / fs
    x = A * np.cos(2 * np.pi * f * t + 0.3)
    X = goertzel(x, fs, f, N)
    np.testing.assert_allclose(np.abs(X), A * N / 2, rtol=1e-12)       # raw |X| = A N / 2
    np.testing.assert_allclose(np.abs(goertzel(x, fs, f, N, normalise=True)), A, rtol=1e-12)
    np.testing.assert_allclose(np.angle(X), 0.3, atol=1e-12)
    np.testing.assert_allclose(X, np.fft.fft(x.reshape(-1, N), axis=1)[:, 1], atol=1e-9)


@pytest.mark.parametrize("k", [1.0, 2.0, 0.73, 4.4])
def test_sliding_equals_block_at_every_window_end(k):
    rng = np.random.default_rng(7)
    N = 20
    x = rng.standard_normal(N * 300)
    w = 2 * np.pi * k / N
    ref = goertzel_blocks(x, w, N)
    state = np.zeros(SG_HEADER + N)
    out = np.empty(x.size, dtype=complex)
    cuts = np.r_[0, np.sort(rng.choice(np.arange(1, x.size), 40, replace=False)), x.size]
    for a, b in zip(cuts[:-1], cuts[1:]):
        sliding_goertzel(x[a:b], w, N, state, out[a:b])
    np.testing.assert_allclose(out[N - 1::N], ref, rtol=0, atol=1e-9)
    # and every sample is the DTFT of the trailing window
    i = 1234
    n = np.arange(N)
    np.testing.assert_allclose(out[i], np.sum(x[i - N + 1:i + 1] * np.exp(-1j * w * n)), atol=1e-9)
    np.testing.assert_allclose(sliding_public(x, 1.0, k / N, N)[N - 1::N], ref, atol=1e-9)


def test_stream_equals_block_across_calls():
    rng = np.random.default_rng(3)
    N, w = 16, 2 * np.pi * 3 / 16
    x = rng.standard_normal(16 * 40 + 5)
    state = np.zeros(GS_SIZE)
    out = np.zeros(x.size, dtype=complex)
    done = np.zeros(x.size, dtype=np.uint8)
    for a in range(0, x.size, 37):
        goertzel_stream(x[a:a + 37], w, N, state, out[a:a + 37], done[a:a + 37])
    np.testing.assert_allclose(out[done == 1], goertzel_blocks(x, w, N), atol=1e-12)
    assert done.sum() == 40


def test_decimation():
    rng = np.random.default_rng(4)
    x = rng.standard_normal(50 * 33 + 7)
    state = np.zeros(DM_SIZE)
    out = np.empty(x.size // 50 + 2)
    k = 0
    for a in range(0, x.size, 71):
        k += decimate_mean(x[a:a + 71], 50, state, out[k:])
    np.testing.assert_allclose(out[:k], x[:50 * 33].reshape(-1, 50).mean(axis=1), atol=1e-14)
    np.testing.assert_array_equal(decimate_pick(x, 50, 3), x[3::50])


def test_validation_names_argument():
    with pytest.raises(ValueError, match="fs"):
        goertzel(np.zeros(20), 0.0, 10.0, 20)
    with pytest.raises(ValueError, match="N"):
        goertzel(np.zeros(20), 200.0, 10.0, 2.5)
