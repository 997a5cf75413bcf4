"""Cepstral pre-whitening: a flat spectrum, harmonics lose their weight, impulses stay."""

import numpy as np
import pytest
import scipy.stats

from spallkit.signal import cepstral_prewhiten, envelope_spectrum, squared_envelope

FS = 20000.0


def harmonics_and_impacts(n=2 ** 15, seed=0):
    t = np.arange(n) / FS
    rng = np.random.default_rng(seed)
    # strong shaft and mesh harmonics (on DFT bins, so each is one line)
    lines = sum(a * np.sin(2 * np.pi * k * FS / n * 400 * t + rng.uniform(0, 6.3))
                for k, a in [(1, 10.0), (2, 6.0), (3, 8.0), (7, 5.0)])
    trains = np.zeros(n)
    trains[137::997] = 1.0
    ring = np.exp(-t[:300] * 1500) * np.sin(2 * np.pi * 4000 * t[:300])
    impacts = np.convolve(trains, ring)[:n]
    return lines, impacts, 0.01 * rng.normal(size=n)


def test_prewhitened_spectrum_is_flat():
    lines, impacts, noise = harmonics_and_impacts()
    y = cepstral_prewhiten(lines + impacts + noise)
    assert y.dtype == float and y.shape == lines.shape
    np.testing.assert_allclose(np.abs(np.fft.rfft(y)), 1.0, rtol=1e-9)


def test_prewhitening_takes_the_weight_off_harmonics_and_raises_the_impacts_kurtosis():
    lines, impacts, noise = harmonics_and_impacts()
    x = lines + impacts + noise
    n = x.size
    bins = [400 * k for k in (1, 2, 3, 7)]
    power = np.abs(np.fft.rfft(x)) ** 2
    assert power[bins].sum() / power.sum() > 0.95  # the harmonics dominate
    y = cepstral_prewhiten(x)
    power_y = np.abs(np.fft.rfft(y)) ** 2
    # now they hold what their four bins of n/2 + 1 hold of a flat spectrum
    assert power_y[bins].sum() / power_y.sum() == pytest.approx(4 / (n // 2 + 1), rel=1e-6)
    # the impacts, hidden under the lines, stand out: the kurtosis rises from that of
    # sines (negative) to impulsive values (a whitened train of m spikes in n samples has
    # n / m - 3, 994 here; the noise dilutes it) ...
    assert scipy.stats.kurtosis(x) < 0.0
    assert scipy.stats.kurtosis(y) > 10.0
    assert abs(scipy.stats.kurtosis(cepstral_prewhiten(lines + noise))) < 0.2
    # ... and the squared envelope of the whitened signal beats at the impact rate
    # (Borghesani et al. 2013, Sec. 3: no band to choose); the lines' differences (244 Hz
    # and up) stay out of the range looked at
    es = envelope_spectrum(squared_envelope(y), FS)
    f, power_env = es.frequency_hz, es.psd
    low = (f > 5.0) & (f < 200.0)
    assert f[low][np.argmax(power_env[low])] == pytest.approx(FS / 997, abs=FS / n)

def test_prewhitening_keeps_zero_bins_zero_and_takes_rows():
    x = np.vstack([np.cos(2 * np.pi * 3 * np.arange(32) / 32), np.eye(32)[4]])
    y = cepstral_prewhiten(x)
    spec = np.abs(np.fft.rfft(y, axis=-1))
    np.testing.assert_allclose(spec[0], np.eye(17)[3], atol=1e-12)  # one line stays one
    np.testing.assert_allclose(y[1], np.eye(32)[4], atol=1e-12)  # an impulse is white


@pytest.mark.parametrize("x, match", [(np.zeros(1), "2 samples"),
                                      (np.array([1.0, np.nan, 2.0]), "NaN")])
def test_prewhitening_refuses_bad_input(x, match):
    with pytest.raises(ValueError, match=match):
        cepstral_prewhiten(x)
