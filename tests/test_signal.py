"""Spectral tools against scipy: the vectorised Welch twin gives scipy's numbers."""

import numpy as np
import pytest
import scipy.signal

from spallkit.dsp import welch_spectrum


@pytest.mark.parametrize("n, nperseg", [(8192, 256), (5000, 256), (3001, 101)])
def test_fast_welch_equals_scipy(n, nperseg):
    x = np.random.default_rng(n).normal(size=n)
    fs = 32768.0
    f, p = scipy.signal.welch(x, fs=fs, window="hann", nperseg=nperseg, detrend=False)
    sp = welch_spectrum(x, sample_rate_hz=fs, resolution_hz=fs / nperseg, detrend=False)
    np.testing.assert_allclose(sp.frequency_hz, f, rtol=1e-12)
    np.testing.assert_allclose(sp.psd, p, rtol=1e-10)


def test_welch_of_a_sine_integrates_to_its_power():
    fs = 32768.0
    t = np.arange(32768) / fs
    x = 3.0 * np.sin(2 * np.pi * 2048.0 * t)  # power 4.5 (m/s^2)^2
    sp = welch_spectrum(x, sample_rate_hz=fs, detrend=False)
    df = sp.frequency_hz[1] - sp.frequency_hz[0]
    # Hann window: the density integrates to the signal's power
    assert np.sum(sp.psd) * df == pytest.approx(4.5, rel=1e-3)


@pytest.mark.parametrize("n", [9000, 40])
def test_cached_filtfilt_equals_scipy(n):
    from spallkit.dsp import butter_band, filtfilt

    x = np.random.default_rng(n).normal(size=n)
    design = butter_band(4, 700.0, 6000.0, 32768.0)
    np.testing.assert_allclose(filtfilt(design, x),
                               scipy.signal.sosfiltfilt(design[0], x), rtol=1e-9, atol=1e-12)
