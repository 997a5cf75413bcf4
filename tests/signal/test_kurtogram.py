"""Spectral kurtosis and the fast kurtogram against direct formulas and known answers."""

import numpy as np
import pytest
import scipy.signal

from spallkit.signal import Kurtogram, fast_kurtogram, spectral_kurtosis

FS = 20000.0


def impacts(n, resonance_hz, *, snr_db, seed, period=1000, decay_per_s=800.0):
    """Impacts every ``period`` samples ringing a resonance (decaying sine bursts) in white
    noise at a signal-to-noise ratio of ``snr_db`` (mean powers)."""
    t = np.arange(n) / FS
    trains = np.zeros(n)
    trains[period // 3::period] = 1.0
    ring = np.exp(-t[:400] * decay_per_s) * np.sin(2 * np.pi * resonance_hz * t[:400])
    s = np.convolve(trains, ring)[:n]
    noise = np.random.default_rng(seed).normal(size=n)
    return s * np.sqrt(10 ** (snr_db / 10) / np.mean(s ** 2)), noise


# ---- spectral kurtosis -------------------------------------------------------------

def test_spectral_kurtosis_of_gaussian_noise_is_zero():
    n, nperseg = 2 ** 17, 256
    x = np.random.default_rng(3).normal(size=n)
    f, sk = spectral_kurtosis(x, FS, nperseg=nperseg)
    assert f.shape == sk.shape == (nperseg // 2 + 1,)
    # For circular Gaussian |X|^2 is exponential: the delta method on m4 / m2^2 with
    # E|X|^2k = k! gives var = (24 - 4 - 2*4*4 + 16) / n = 4 / n. The 3/4-overlapping frames
    # carry at least the information of the n / nperseg disjoint ones: a conservative n.
    sd = np.sqrt(4.0 / (n / nperseg))
    inner = sk[1:-1]
    assert np.max(np.abs(inner)) < 5 * sd
    # Hann-windowed neighbouring bins are correlated: count half the bins as independent
    assert abs(np.mean(inner)) < 5 * sd / np.sqrt(inner.size / 2)


def test_spectral_kurtosis_equals_the_direct_formula_on_the_filtered_signal():
    s, noise = impacts(2 ** 15, 3000.0, snr_db=0.0, seed=1)
    x = s + noise
    nperseg, hop = 128, 32
    f, sk = spectral_kurtosis(x, FS, nperseg=nperseg)
    w = scipy.signal.get_window("hann", nperseg)
    xd = x - x.mean()
    for k in (5, 19, 40):
        # bin k of the STFT is x filtered by the modulated window, taken every hop samples
        kernel = w * np.exp(-2j * np.pi * k * np.arange(nperseg) / nperseg)
        c = np.convolve(xd, kernel[::-1], mode="valid")[::hop]
        p = np.abs(c) ** 2
        direct = np.mean(p ** 2) / np.mean(p) ** 2 - 2.0
        assert sk[k] == pytest.approx(direct, rel=1e-9)
    # the impacts make the resonance's bins impulsive, and only those
    assert abs(f[np.argmax(sk[1:-1]) + 1] - 3000.0) < 3 * FS / nperseg


def test_spectral_kurtosis_of_a_steady_tone_is_minus_one():
    t = np.arange(2 ** 14) / FS
    f, sk = spectral_kurtosis(np.sin(2 * np.pi * 5000.0 * t), FS, nperseg=64)
    # a constant |X| over frames: <|X|^4> / <|X|^2>^2 = 1
    assert sk[np.argmin(np.abs(f - 5000.0))] == pytest.approx(-1.0, abs=1e-6)


@pytest.mark.parametrize("kwargs, match", [
    ({"nperseg": 4}, "nperseg"), ({"nperseg": 5000}, "nperseg")])
def test_spectral_kurtosis_refuses_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        spectral_kurtosis(np.zeros(10000), FS, **kwargs)
    with pytest.raises(ValueError, match="1-D"):
        spectral_kurtosis(np.zeros((2, 10000)), FS, nperseg=64)


# ---- fast kurtogram ----------------------------------------------------------------

def reference_band(x, level, band):
    """One band of Antoni's tree in the time domain, as his ``K_wpQ_filt``: causal FIR
    filtering (``scipy.signal.lfilter``), decimation, ``(-1)^n`` after each upper half."""
    n2, n3 = np.arange(17), np.arange(25)
    p2, p3 = scipy.signal.firwin(17, 0.4), scipy.signal.firwin(25, 0.4 * 2 / 3)
    halves = [p2 * np.exp(2j * np.pi * n2 * c) for c in (1 / 8, 3 / 8)]
    thirds = [p3 * np.exp(2j * np.pi * n3 * c) for c in (1 / 12, 3 / 12, 5 / 12)]
    binary = int(np.floor(level + 1e-9))
    third = not np.isclose(level, binary)
    if third:
        binary -= 1
        node, which = divmod(band, 3)
    else:
        node = band
    c = x.astype(complex)
    for bit in (int(b) for b in np.binary_repr(node, binary) if binary):
        c = scipy.signal.lfilter(halves[bit], 1.0, c)[::2]
        if bit:
            c = c * (-1.0) ** np.arange(c.size)
    if third:
        return scipy.signal.lfilter(thirds[which], 1.0, c)[::3][24:]
    return c[16:]


def test_kurtogram_bands_are_antonis_time_domain_filter_bank():
    s, noise = impacts(2 ** 14, 3000.0, snr_db=-5.0, seed=2)
    x = s + noise
    x = x - x.mean()
    kg = fast_kurtogram(x, FS, max_level=4)
    np.testing.assert_allclose(kg.levels, [0, 1, np.log2(3), 2, 1 + np.log2(3), 3,
                                           2 + np.log2(3), 4])
    assert kg.kurtosis.shape == (8, 16)  # the last level's 2**4 bands
    for row, lev in enumerate(kg.levels):
        nb = int(round(2 ** lev))
        assert np.all(np.isfinite(kg.kurtosis[row, :nb]))
        assert np.all(np.isnan(kg.kurtosis[row, nb:]))
    for lev, band in [(1, 0), (1, 1), (np.log2(3), 1), (2, 3), (1 + np.log2(3), 4),
                      (3, 2), (2 + np.log2(3), 7), (4, 9), (4, 15)]:
        c = reference_band(x, lev, band)
        c = c - c.mean()
        p = np.abs(c) ** 2
        direct = np.mean(p ** 2) / np.mean(p) ** 2 - 2.0
        row = int(np.flatnonzero(np.isclose(kg.levels, lev))[0])
        # the tree runs in single precision
        assert kg.kurtosis[row, band] == pytest.approx(direct, rel=1e-4, abs=1e-5)


@pytest.mark.parametrize("resonance_hz", [3000.0, 7300.0])
def test_kurtogram_finds_a_resonance_excited_by_impacts_in_noise(resonance_hz):
    s, noise = impacts(2 ** 16, resonance_hz, snr_db=-5.0, seed=int(resonance_hz))
    kg = fast_kurtogram(s + noise, FS)
    assert isinstance(kg, Kurtogram)
    assert kg.band_hz[0] <= resonance_hz <= kg.band_hz[1]
    assert kg.center_hz == pytest.approx(0.5 * sum(kg.band_hz))
    assert kg.bandwidth_hz == pytest.approx(FS / 2 ** (kg.level + 1))
    assert kg.max_kurtosis == pytest.approx(np.nanmax(kg.kurtosis))
    # noise alone stays far below (see the next test's bound, 1.1 here)
    assert kg.max_kurtosis > 3.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kurtogram_of_gaussian_noise_is_small(seed):
    n = 2 ** 16
    kg = fast_kurtogram(np.random.default_rng(seed).normal(size=n), FS)
    # the finest bands hold n / 2**8 samples at twice their bandwidth: about n / 2**9
    # independent ones, each estimate of sd sqrt(4 / m) (the circular-Gaussian value);
    # the largest of ~600 bands lies within 6 sd
    m = n / 2 ** 9
    assert kg.max_kurtosis < 6 * np.sqrt(4.0 / m)
    assert np.nanmin(kg.kurtosis) > -6 * np.sqrt(4.0 / m)


def test_kurtogram_search_range_excludes_bands_outside_it():
    s, noise = impacts(2 ** 16, 3000.0, snr_db=-5.0, seed=5)
    x = s + noise
    full = fast_kurtogram(x, FS)
    kg = fast_kurtogram(x, FS, min_frequency_hz=4000.0, max_frequency_hz=9000.0)
    assert 4000.0 <= kg.band_hz[0] and kg.band_hz[1] <= 9000.0
    np.testing.assert_array_equal(kg.kurtosis, full.kurtosis)  # the map is the same
    assert kg.max_kurtosis < full.max_kurtosis
    with pytest.raises(ValueError, match="no kurtogram band"):
        fast_kurtogram(x, FS, min_frequency_hz=4000.0, max_frequency_hz=4010.0)


def test_kurtogram_to_dict_and_plot():
    s, noise = impacts(2 ** 13, 3000.0, snr_db=0.0, seed=6)
    kg = fast_kurtogram(s + noise, FS)
    d = kg.to_dict()
    assert d["band_hz"] == list(kg.band_hz) and d["level"] == kg.level
    assert d["kurtosis"][0][1] is None  # level 0 has one band
    ax = kg.plot()
    assert ax.get_xlabel() == "frequency [Hz]"
    assert len(ax.patches) == 1


@pytest.mark.parametrize("kwargs, match", [
    ({"max_level": 0}, "max_level"), ({"max_level": 7}, "max_level"),
    ({"min_frequency_hz": 5000.0, "max_frequency_hz": 1000.0}, "search range")])
def test_kurtogram_refuses_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        fast_kurtogram(np.random.default_rng(0).normal(size=2 ** 13), FS, **kwargs)
    with pytest.raises(ValueError, match="256"):
        fast_kurtogram(np.zeros(100), FS)


def test_non_finite_samples_are_refused():
    x = np.random.default_rng(0).normal(size=2 ** 13)
    x[100] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fast_kurtogram(x, FS)
    with pytest.raises(ValueError, match="NaN"):
        spectral_kurtosis(x, FS, nperseg=64)
