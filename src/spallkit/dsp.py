"""Signal tools with no bearing knowledge, on scipy.signal.

Averaged spectra (Welch; ERRATA note 12), zero-phase band-pass filters with cached
designs, squared envelopes (Hilbert) and their spectrum, synchronous averaging against a
tracked cycle count, circular smoothing and the parabolic vertex of three samples.

Array convention: signals are 1-D float arrays (m/s^2) sampled uniformly at
``sample_rate_hz``; a list of ``channels`` may hold ``None`` for an absent channel.
"""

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
    (``tests/test_signal.py``)."""
    step = nperseg - nperseg // 2  # scipy: noverlap = nperseg // 2
    n_seg = (x.size - nperseg) // step + 1
    w = window_of(window, nperseg)
    frames = np.lib.stride_tricks.sliding_window_view(x, nperseg)[::step][:n_seg]
    p = np.mean(np.abs(np.fft.rfft(frames * w, axis=1)) ** 2, axis=0) / (fs * np.sum(w * w))
    p[1:-1 if nperseg % 2 == 0 else None] *= 2.0  # one-sided: all but DC (and Nyquist)
    return np.fft.rfftfreq(nperseg, 1.0 / fs), p


def bandpass(x: np.ndarray, sample_rate_hz: float, low_hz: float, high_hz: float, *,
             order: int = 4, periodic: bool = False) -> np.ndarray:
    """Zero-phase Butterworth band-pass of a 1-D signal (no delay, so event times stay put).

    Parameters
    ----------
    x : ndarray, shape (n,) or (channels, n)
    sample_rate_hz : float
    low_hz, high_hz : float
        Pass band; ``high_hz`` is capped at 95 % of Nyquist.
    order : int
        Order of the Butterworth prototype (the forward-backward pass doubles it).
    periodic : bool
        ``x`` is one period of a periodic signal: its steady state
        (:func:`periodic_filtfilt`).

    Returns
    -------
    ndarray, the shape of ``x``
        ``scipy.signal.sosfiltfilt`` of the design along the last axis, with its initial
        conditions cached.

    Examples
    --------
    >>> fs = 8192.0
    >>> t = np.arange(8192) / fs
    >>> y = bandpass(np.sin(2 * np.pi * 50 * t) + np.sin(2 * np.pi * 1000 * t), fs, 500, 2000)
    >>> bool(np.allclose(y[1000:-1000], np.sin(2 * np.pi * 1000 * t)[1000:-1000], atol=0.01))
    True
    """
    high = min(high_hz, 0.95 * 0.5 * sample_rate_hz)
    if periodic:
        return periodic_filtfilt(order, low_hz, high, sample_rate_hz, x)
    return filtfilt(butter_band(order, low_hz, high, sample_rate_hz), x)


@lru_cache(maxsize=64)  # an estimate filters hundreds of synthetic records alike
def butter_band(order: int, low_hz: float, high_hz: float, sample_rate_hz: float):
    """Butterworth band-pass ``(sos, zi)``: the design and its steady-state initial
    conditions (``scipy.signal.sosfilt_zi``), computed once per band and rate."""
    sos = scipy.signal.butter(order, [low_hz, high_hz], btype="band", fs=sample_rate_hz,
                              output="sos")
    return sos, scipy.signal.sosfilt_zi(sos)


def filtfilt(design, x: np.ndarray) -> np.ndarray:
    """``scipy.signal.sosfiltfilt(sos, x)`` (odd padding of three filter lengths) along the
    last axis of ``x`` (a signal, or channels as rows) for a :func:`butter_band` design.

    Why not scipy itself: it recomputes the initial conditions on every call, a tenth of
    an estimate's time. Tested equal to scipy."""
    sos, zi = design
    ntaps = 2 * sos.shape[0] + 1 - min(int((sos[:, 2] == 0).sum()),
                                       int((sos[:, 5] == 0).sum()))
    n = x.shape[-1]
    edge = min(3 * ntaps, n - 1)
    ext = np.concatenate([2 * x[..., :1] - x[..., edge:0:-1], x,
                          2 * x[..., -1:] - x[..., -2:-edge - 2:-1]], axis=-1)
    # rows (channels) at once: sosfilt filters each row as it would filter it alone
    lead = (slice(None),) + (None,) * (x.ndim - 1)
    y, _ = scipy.signal.sosfilt(sos, ext, axis=-1, zi=zi[lead] * ext[..., 0][None, ..., None])
    y = y[..., ::-1]
    y, _ = scipy.signal.sosfilt(sos, y, axis=-1, zi=zi[lead] * y[..., 0][None, ..., None])
    return y[..., ::-1][..., edge:ext.shape[-1] - edge]


@lru_cache(maxsize=64)
def _periodic_gain(order: int, low_hz: float, high_hz: float, sample_rate_hz: float,
                   n: int) -> np.ndarray:
    """``|H|^2`` of a :func:`butter_band` design at the DFT bins of an ``n``-sample period
    (read-only: cached)."""
    sos, _ = butter_band(order, low_hz, high_hz, sample_rate_hz)
    _, h = scipy.signal.freqz_sos(sos, worN=np.fft.rfftfreq(n, 1.0 / sample_rate_hz),
                                  fs=sample_rate_hz)
    gain = np.abs(h) ** 2
    gain.setflags(write=False)  # shared by every call with this design and length
    return gain


def periodic_filtfilt(order: int, low_hz: float, high_hz: float, sample_rate_hz: float,
                      x: np.ndarray) -> np.ndarray:
    """What :func:`filtfilt` with ``butter_band(order, low_hz, high_hz, sample_rate_hz)``
    gives far from the ends of an endless repetition of ``x`` (one period along the last
    axis): the periodic steady state, exactly.

    An LTI filter's steady response to a periodic input multiplies each harmonic by the
    filter's frequency response there, and the forward-backward pass by its squared
    magnitude; the DFT of one period holds the harmonics (the discrete Fourier series:
    A. V. Oppenheim and R. W. Schafer, *Discrete-Time Signal Processing*, 3rd ed.,
    Secs. 8.1 to 8.3). One period costs a few FFTs of its
    length instead of two recursive passes over a long tiled record, and has no filter
    edges.

    Examples
    --------
    >>> fs, m = 8192.0, 128
    >>> x = np.sin(2 * np.pi * 5 * np.arange(m) / m) + np.sin(2 * np.pi * 40 * np.arange(m) / m)
    >>> y = periodic_filtfilt(4, 2000.0, 3000.0, fs, x)  # harmonic 40 is 2560 Hz
    >>> bool(np.allclose(y, np.sin(2 * np.pi * 40 * np.arange(m) / m), atol=1e-3))
    True
    """
    n = x.shape[-1]
    gain = _periodic_gain(order, low_hz, high_hz, sample_rate_hz, n)
    return np.fft.irfft(np.fft.rfft(x, axis=-1) * gain, n, axis=-1)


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


def envelope_spectrum(env: np.ndarray, sample_rate_hz: float):
    """``(frequency_hz, power)``: magnitude-squared spectrum of the de-meaned envelope,
    Hann-windowed (the envelope analysis of rolling-element diagnostics)."""
    e = env - env.mean()
    spec = np.abs(np.fft.rfft(e * np.hanning(e.size))) ** 2
    return np.fft.rfftfreq(e.size, 1.0 / sample_rate_hz), spec


def synchronous_average(x: np.ndarray, cycles: np.ndarray, bins: int) -> np.ndarray:
    """Mean of ``x`` against cycle phase (angular resampling by binning).

    ``cycles`` is the tracked cycle count at each sample (fractional); the result has
    ``bins`` values over one cycle, phase 0 to 1."""
    frac = np.mod(cycles, 1.0)
    idx = np.minimum((frac * bins).astype(int), bins - 1)
    total = np.bincount(idx, weights=x, minlength=bins)
    count = np.bincount(idx, minlength=bins)
    return total / np.maximum(count, 1)


def circular_smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Hann-weighted moving average of a periodic sequence over ``width`` samples."""
    if width <= 1:
        return x
    k = np.hanning(width + 2)[1:-1]
    k /= k.sum()
    pad = np.concatenate([x[-width:], x, x[:width]])
    return np.convolve(pad, k, mode="same")[width:-width]


def parabolic_vertex(x, y) -> tuple[float, float]:
    """Vertex of the parabola through three points: ``(x_vertex, curvature)``.

    ``curvature`` is the second derivative: negative at a maximum, positive at a minimum;
    callers refuse the vertex when it has the wrong sign (or is zero, when ``x_vertex`` is
    NaN). The points need not be evenly spaced (Lagrange form).

    Examples
    --------
    >>> parabolic_vertex([0.0, 1.0, 2.0], [1.0, 0.0, 1.0])
    (1.0, 2.0)
    >>> xv, c = parabolic_vertex([-1.0, 0.0, 1.0], [0.0, 1.0, 0.5])  # a peak
    >>> round(xv, 4), c < 0
    (0.1667, True)
    """
    x0, x1, x2 = (float(v) for v in x)
    y0, y1, y2 = (float(v) for v in y)
    d01, d02, d12 = x0 - x1, x0 - x2, x1 - x2
    a = (y0 / (d01 * d02) - y1 / (d01 * d12) + y2 / (d02 * d12))
    b = (-y0 * (x1 + x2) / (d01 * d02) + y1 * (x0 + x2) / (d01 * d12)
         - y2 * (x0 + x1) / (d02 * d12))
    if a == 0.0:
        return float("nan"), 0.0
    return -b / (2.0 * a), 2.0 * a


def circular_peak(y: np.ndarray, i: int) -> float:
    """Sub-sample position of a maximum at index ``i`` of a periodic sequence, from the
    parabola through it and its neighbours (``i`` itself where they are not concave)."""
    n = y.size
    xv, curv = parabolic_vertex((-1.0, 0.0, 1.0), (y[(i - 1) % n], y[i], y[(i + 1) % n]))
    return i + xv if curv < 0 else float(i)
