"""The squared envelope of band-passed signals (Randall & Antoni, MSSP 25 (2011) 485,
Sec. 3.4), of one channel or of several combined."""

from __future__ import annotations

import math

import numpy as np
import scipy.fft
import scipy.signal

from .filters import bandpass


def squared_envelope(x: np.ndarray) -> np.ndarray:
    """``|hilbert(x)|^2`` along the last axis: the squared envelope of a band-passed
    signal (or of each row)."""
    return np.abs(scipy.signal.hilbert(x, axis=-1)) ** 2



def combined_envelope(channels, sample_rate_hz: float, band_hz: tuple[float, float], *,
                      periodic: bool = False):
    """Band-passed channels and the sum of their squared envelopes, each normalised by its
    mean, so that a weak channel counts as much as a strong one.

    With ``periodic``, each channel is one period of a periodic signal and the results are
    their periodic steady states (:func:`periodic_filtfilt`; the Hilbert transform of one
    period by the DFT is that of the periodic signal).

    Returns
    -------
    filtered : list of ndarray or None
        Each channel de-meaned and band-passed (:func:`bandpass`), None where absent.
    envelope : ndarray, shape (n,)
        Sum over the present channels of ``squared_envelope / mean``.
    """
    present = [i for i, x in enumerate(channels) if x is not None]
    # the channels as rows of one array, filtered and transformed together (each row as
    # it would be alone)
    rows = np.array([np.asarray(channels[i], dtype=float) - np.mean(channels[i])
                     for i in present])
    xf = bandpass(rows, sample_rate_hz, *band_hz, periodic=periodic)
    e = squared_envelope(xf)
    env = None
    for r in range(len(present)):
        er = e[r] / max(float(e[r].mean()), 1e-300)
        env = er if env is None else env + er
    filtered = [None] * len(channels)
    for r, i in enumerate(present):
        filtered[i] = xf[r]
    return filtered, env


def band_squared_envelope(spectrum: np.ndarray, n: int, sample_rate_hz: float,
                          band_hz: tuple[float, float], *, max_frequency_hz: float
                          ) -> tuple[np.ndarray, float]:
    """The squared envelope of one band of a signal, by the frequency-domain method.

    The analytic signal of the band is its positive-frequency bins alone, shifted to zero
    frequency (complex demodulation; Randall & Antoni, MSSP 25 (2011) 485, Sec. 3.4, and
    Randall, *Vibration-based Condition Monitoring* (2011), Sec. 3.3.2): an inverse FFT of
    just those bins gives the complex envelope at a rate of twice the band's width, which
    holds the whole spectrum of its squared magnitude unaliased. That spectrum is then cut
    at ``max_frequency_hz`` (an ideal low-pass by the FFT), so that what is returned is
    sampled no faster than the envelope analysis needs.

    Parameters
    ----------
    spectrum : ndarray, shape (n // 2 + 1,)
        ``numpy.fft.rfft`` of the signal (``n`` samples at ``sample_rate_hz``).
    n : int
    sample_rate_hz : float
    band_hz : (float, float)
        The demodulation band.
    max_frequency_hz : float
        The highest envelope frequency wanted.

    Returns
    -------
    envelope : ndarray, shape (m,)
        ``|analytic band signal|^2``, band-limited to ``max_frequency_hz`` (m^2/s^4 for a
        signal in m/s^2), over the record's duration.
    rate_hz : float
        Its sample rate, ``m`` samples over the record.

    Examples
    --------
    >>> fs, n = 8192.0, 8192
    >>> t = np.arange(n) / fs
    >>> x = (1 + 0.5 * np.cos(2 * np.pi * 30 * t)) * np.sin(2 * np.pi * 2000 * t)
    >>> env, rate = band_squared_envelope(np.fft.rfft(x), n, fs, (1500, 2500),
    ...                                   max_frequency_hz=200)
    >>> rate >= 400, bool(np.allclose(env, (1 + 0.5 * np.cos(2 * np.pi * 30 *
    ...     np.arange(env.size) / rate)) ** 2, atol=1e-6))
    (True, True)
    """
    df = sample_rate_hz / n
    lo = max(int(math.ceil(band_hz[0] / df)), 1)
    hi = min(int(math.floor(band_hz[1] / df)), spectrum.size - 1)
    if hi <= lo:
        raise ValueError(f"the band {band_hz[0]:.4g}-{band_hz[1]:.4g} Hz holds no frequency "
                         f"bin of a {n}-sample record at {sample_rate_hz:.6g} Hz")
    width = hi - lo + 1
    m = scipy.fft.next_fast_len(2 * width)
    c = np.zeros(m, complex)
    c[:width] = spectrum[lo:hi + 1]
    # ifft scales by 1/m; the analytic signal of x is 2 x positive bins / n
    z = scipy.fft.ifft(c) * (2.0 * m / n)
    e = z.real ** 2 + z.imag ** 2
    keep = min(int(math.ceil(max_frequency_hz / df)) + 1, m // 2)
    k = scipy.fft.next_fast_len(2 * keep)
    if k >= m:
        return e, m * df
    spec_e = scipy.fft.rfft(e)[:k // 2 + 1]
    return scipy.fft.irfft(spec_e, n=k) * (k / m), k * df
