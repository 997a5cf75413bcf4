"""Spectral tools against scipy: the vectorised Welch twin gives scipy's numbers."""

import numpy as np
import pytest
import scipy.signal

from spallkit.signal import welch_spectrum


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
    from spallkit.signal import butter_band, filtfilt

    x = np.random.default_rng(n).normal(size=n)
    design = butter_band(4, 700.0, 6000.0, 32768.0)
    np.testing.assert_allclose(filtfilt(design, x),
                               scipy.signal.sosfiltfilt(design[0], x), rtol=1e-9, atol=1e-12)


def test_periodic_filtfilt_is_the_steady_state_of_a_long_repetition():
    # Far from the ends of a long repetition, filtfilt's start-up (padding) has decayed:
    # its slowest pole at 700 Hz decays by e^-1 in well under 100 samples at 32 kHz, so
    # 40 periods of 456 samples leave it below rounding in the middle ones.
    from spallkit.signal import bandpass, combined_envelope

    m = 456
    one = np.random.default_rng(4).normal(size=(2, m))
    mid = slice(20 * m, 21 * m)
    np.testing.assert_allclose(bandpass(one, 32768.0, 700.0, 6000.0, periodic=True),
                               bandpass(np.tile(one, 40), 32768.0, 700.0, 6000.0)[:, mid],
                               atol=1e-9)
    # The Hilbert transform is not local (its kernel decays as 1 / time), so the filter
    # edges of a finite record leak into the middle of its envelope: the periodic envelope
    # is the limit, which longer records approach as 1 / length.
    filt_p, env_p = combined_envelope(list(one), 32768.0, (700.0, 6000.0), periodic=True)
    errors = []
    for periods in (40, 160):
        filt_l, env_l = combined_envelope(list(np.tile(one, periods)), 32768.0,
                                          (700.0, 6000.0))
        mid = slice(periods // 2 * m, (periods // 2 + 1) * m)
        np.testing.assert_allclose(filt_p[1], filt_l[1][mid], atol=1e-9)
        errors.append(np.abs(env_p / env_p.mean() - env_l[mid] / env_l[mid].mean()).max())
    assert errors[0] < 2e-3 and errors[1] < 0.4 * errors[0], errors
