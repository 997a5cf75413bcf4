"""Zero-phase Butterworth band-pass filters with cached designs, and their exact periodic
steady state."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.signal

from ..sampling import NYQUIST_FRACTION

#: A band-pass's top edge is capped at this fraction of the sample rate: halfway from the
#: analysis bands' Nyquist margin to Nyquist itself (0.475, 95 % of Nyquist). Every band
#: analysed (up to the margin) passes unclipped, and the digital design stays off Nyquist,
#: where a Butterworth edge (``Wn`` -> 1) cannot be designed.
FILTER_EDGE_FRACTION = NYQUIST_FRACTION + (0.5 - NYQUIST_FRACTION) / 2


def bandpass(x: np.ndarray, sample_rate_hz: float, low_hz: float, high_hz: float, *,
             order: int = 4, periodic: bool = False) -> np.ndarray:
    """Zero-phase Butterworth band-pass of a 1-D signal (no delay, so event times stay put).

    Parameters
    ----------
    x : ndarray, shape (n,) or (channels, n)
    sample_rate_hz : float
    low_hz, high_hz : float
        Pass band; ``high_hz`` is capped at 95 % of Nyquist (:data:`FILTER_EDGE_FRACTION`).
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
    high = min(high_hz, FILTER_EDGE_FRACTION * sample_rate_hz)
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


def band_phase(x: np.ndarray, sample_rate_hz: float, low_hz: float, high_hz: float
               ) -> np.ndarray:
    """Unwrapped phase, in cycles, of the analytic signal of ``x`` in an ideal band.

    The band's positive-frequency FFT bins alone, inverse-transformed, are the analytic
    signal of ``x`` band-passed with no leakage from outside the band (phase demodulation
    of one harmonic, as order tracking from the vibration signal does it: Bonnardot,
    Randall & Guillet, MSSP 19 (2005) 766). A Butterworth band-pass lets strong lines just
    outside the band through, attenuated by only a few tens of dB, and they modulate the
    phase; an amplitude-modulated carrier (a line with sidebands) keeps its own phase here.

    Parameters
    ----------
    x : ndarray, shape (n,)
    sample_rate_hz, low_hz, high_hz : float
        ``0 <= low_hz < high_hz <= sample_rate_hz / 2``.

    Returns
    -------
    ndarray, shape (n,)
        The phase, cycles (turns), unwrapped.

    Examples
    --------
    >>> t = np.arange(4096) / 1024.0
    >>> am = (1 + np.cos(2 * np.pi * 3 * t)) * np.cos(2 * np.pi * 20 * t)  # 20 Hz, +-3 Hz
    >>> turns = band_phase(am, 1024.0, 18.5, 21.5)
    >>> round(float((turns[-1] - turns[0]) / (t[-1] - t[0])), 3)  # the carrier's 20 Hz
    20.0
    """
    x = np.asarray(x, dtype=float)
    if not 0.0 <= low_hz < high_hz <= 0.5 * sample_rate_hz:
        raise ValueError(f"band {low_hz}-{high_hz} Hz: need 0 <= low < high <= "
                         f"{0.5 * sample_rate_hz} Hz (half the sample rate)")
    n = x.size
    spec = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(n, 1.0 / sample_rate_hz)
    keep = (f >= low_hz) & (f <= high_hz)
    full = np.zeros(n, dtype=complex)
    full[:spec.size][keep] = 2.0 * spec[keep]
    return np.unwrap(np.angle(np.fft.ifft(full))) / (2 * np.pi)
