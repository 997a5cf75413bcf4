"""Spectra on plain arrays: the averaged (Welch) PSD and the envelope spectrum, and cached
windows."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.signal


@dataclass(frozen=True)
class Spectrum:
    """One-sided power spectral density, ``psd`` in (m/s^2)^2/Hz at ``frequency_hz``."""

    frequency_hz: np.ndarray
    psd: np.ndarray

    def band_peak_hz(self, low_hz: float, high_hz: float) -> float:
        """Frequency of the largest PSD value in ``[low_hz, high_hz]``."""
        band = (self.frequency_hz >= low_hz) & (self.frequency_hz <= high_hz)
        if not band.any():
            raise ValueError(f"no spectral line between {low_hz} and {high_hz} Hz")
        return float(self.frequency_hz[band][np.argmax(self.psd[band])])

    def band_centroid_hz(self, low_hz: float, high_hz: float) -> float:
        """Power-weighted mean frequency in ``[low_hz, high_hz]``."""
        band = (self.frequency_hz >= low_hz) & (self.frequency_hz <= high_hz)
        p = self.psd[band]
        return float(np.sum(self.frequency_hz[band] * p) / np.sum(p))



def welch_spectrum(
    signal: np.ndarray,
    *,
    sample_rate_hz: float,
    resolution_hz: float = 128.0,
    window: str = "hann",
    detrend: str | bool = "constant",
) -> Spectrum:
    """Averaged (Welch) PSD with segments of ``sample_rate_hz / resolution_hz`` samples.

    The paper's "Hanning window and a frequency resolution of 128 Hz" at 32,768 Hz means
    256-sample Hann segments (ERRATA note 12); segments overlap by half (scipy's default).
    ``detrend`` is scipy's; ``False`` skips the per-segment mean removal (several times
    faster) for de-meaned signals whose band of interest is far above the segment rate.
    """
    x = np.asarray(signal, dtype=float)
    nperseg = max(8, int(round(sample_rate_hz / resolution_hz)))
    if x.size < nperseg:
        raise ValueError(f"the signal has {x.size} samples, fewer than one {nperseg}-sample "
                         f"segment at {resolution_hz} Hz resolution")
    if detrend is False:
        return Spectrum(*_welch_frames(x, sample_rate_hz, window, nperseg))
    f, p = scipy.signal.welch(x, fs=sample_rate_hz, window=window, nperseg=nperseg,
                              detrend=detrend, scaling="density")
    return Spectrum(frequency_hz=f, psd=p)



@lru_cache(maxsize=32)
def window_of(window: str, n: int) -> np.ndarray:
    """``scipy.signal.get_window(window, n)`` (periodic, as Welch uses it), computed once
    per name and length (read-only: it is shared)."""
    w = scipy.signal.get_window(window, n)
    w.setflags(write=False)
    return w



def _welch_frames(x: np.ndarray, fs: float, window: str, nperseg: int):
    """``scipy.signal.welch(..., detrend=False)`` with all segments in one FFT call.

    Why not scipy itself: scipy 1.17 transforms segment by segment, which is most of the cost
    of the estimator's hundreds of synthetic spectra. Tested equal to scipy
    (``tests/signal/test_filters_spectra.py``)."""
    step = nperseg - nperseg // 2  # scipy: noverlap = nperseg // 2
    n_seg = (x.size - nperseg) // step + 1
    w = window_of(window, nperseg)
    frames = np.lib.stride_tricks.sliding_window_view(x, nperseg)[::step][:n_seg]
    p = np.mean(np.abs(np.fft.rfft(frames * w, axis=1)) ** 2, axis=0) / (fs * np.sum(w * w))
    p[1:-1 if nperseg % 2 == 0 else None] *= 2.0  # one-sided: all but DC (and Nyquist)
    return np.fft.rfftfreq(nperseg, 1.0 / fs), p



def envelope_spectrum(env: np.ndarray, sample_rate_hz: float, *, padding: int = 1
                      ) -> Spectrum:
    """Magnitude-squared spectrum of the de-meaned envelope, Hann-windowed (the envelope
    analysis of rolling-element diagnostics; Randall & Antoni, MSSP 25 (2011) 485, Sec. 3.4).

    ``psd`` holds ``|FFT(window x (env - mean))|^2`` (not scaled to a density: the envelope
    analysis compares lines with their neighbours). ``padding`` zero-pads the windowed
    envelope to that many times its length (finer bins, less scalloping). For an envelope
    sampled at equal steps of shaft angle (``sample_rate_hz`` in samples per revolution)
    the axis is in orders.

    Examples
    --------
    >>> fs = 1000.0
    >>> env = 1 + np.cos(2 * np.pi * 50 * np.arange(2000) / fs)
    >>> float(envelope_spectrum(env, fs).band_peak_hz(10, 200))
    50.0
    """
    e = env - env.mean()
    spec = np.abs(np.fft.rfft(e * np.hanning(e.size), n=padding * e.size)) ** 2
    return Spectrum(np.fft.rfftfreq(padding * e.size, 1.0 / sample_rate_hz), spec)
