"""Dither-to-acceleration transfer functions (5.2) against their closed forms."""
import numpy as np
import pytest

from palpate.detection.transfer import (attenuation, choose_dither_frequency, dither_transfer,
    frequency_response)

M, K, D = 1.0, 1e4, 50.0


@pytest.mark.parametrize("f", [1.0, 10.0, 15.9, 100.0])
def test_contact_and_free_match_closed_form(f):
    s = 2j * np.pi * f
    gc = s ** 2 / (M * s ** 2 + D * s + K)
    mag, ph = frequency_response(M, f, K, D, contact=True)
    assert mag == pytest.approx(abs(gc), rel=1e-12)
    assert ph == pytest.approx(np.angle(gc), abs=1e-12)
    mag0, ph0 = frequency_response(M, f, contact=False)
    assert mag0 == pytest.approx(1 / M, rel=1e-12) and ph0 == pytest.approx(0.0, abs=1e-15)
    assert attenuation(M, f, K, D) == pytest.approx(abs(gc) * M, rel=1e-12)


def test_scipy_backend_agrees():
    from scipy import signal
    w = 2 * np.pi * np.array([2.0, 10.0, 40.0])
    _, h = signal.freqresp(dither_transfer(M, K, D, backend="scipy"), w)
    mag, ph = frequency_response(M, w / (2 * np.pi), K, D)
    np.testing.assert_allclose(np.abs(h), mag, rtol=1e-10)
    np.testing.assert_allclose(np.angle(h), ph, atol=1e-10)


def test_choose_dither_frequency_table_5_1():
    # Appendix A Hunt-Crossley-like stiff contact, coupled master + slave mass 1 kg
    c = choose_dither_frequency(1.0, 1e5, 100.0, analysis_rate=200.0, window=20)
    assert c["frequency"] == 10.0 and c["bin"] == 1
    assert c["feasible"] and c["reduction"] >= 0.95
    c2 = choose_dither_frequency(1.0, 1e5, 100.0, min_frequency=25.0)
    assert c2["frequency"] == 30.0
    below = [a for f, a in c["candidates"] if f < np.sqrt(1e5) / (2 * np.pi)]   # < 50.3 Hz
    assert len(below) == 5 and np.all(np.diff(below) > 0)   # weakens towards resonance


def test_validation():
    with pytest.raises(ValueError, match="mass"):
        frequency_response(0.0, 10.0, K, D)
    with pytest.raises(ValueError, match="stiffness"):
        dither_transfer(1.0, None)
    with pytest.raises(ValueError, match="backend"):
        dither_transfer(1.0, K, D, backend="x")
