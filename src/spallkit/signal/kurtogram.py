"""Spectral kurtosis and the fast kurtogram: where in frequency a signal is most impulsive.

- :func:`spectral_kurtosis`: the STFT-based spectral kurtosis (J. Antoni, "The spectral
  kurtosis: a useful tool for characterising non-stationary signals", MSSP 20 (2006) 282);
- :func:`fast_kurtogram`: the kurtosis of the complex envelope over a 1/3-binary tree of
  bands (J. Antoni, "Fast computation of the kurtogram for the detection of transient
  faults", MSSP 21 (2007) 108), as a :class:`Kurtogram`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.fft
import scipy.signal

from ._checks import one_signal
from .spectra import window_of

#: Default deepest level: a band of ``fs / 2**9`` (100 Hz at 51.2 kHz) is narrower than the
#: structural resonances impacts excite; Antoni's own limit ``log2(n) - 7`` caps it further.
DEFAULT_MAX_LEVEL = 8


def _complex_kurtosis(c: np.ndarray) -> np.ndarray:
    """``<|c|^4> / <|c|^2>^2 - 2`` of each row, de-meaned: 0 for circular complex Gaussian
    samples (Antoni 2007, Sec. 2; his ``kurt(x, 'kurt2')`` for complex signals). Rows with
    no energy give 0, as his code does."""
    c = np.atleast_2d(c)
    d = c - c.mean(axis=-1, keepdims=True, dtype=np.complex128).astype(c.dtype)
    p = d.real ** 2
    p += d.imag ** 2
    # float64 sums: the band signals may be single precision
    m2 = p.mean(axis=-1, dtype=np.float64)
    m4 = np.einsum("ij,ij->i", p, p, dtype=np.float64) / p.shape[-1]
    ok = m2 > np.finfo(float).tiny
    return np.where(ok, m4 / np.where(ok, m2, 1.0) ** 2 - 2.0, 0.0)


def spectral_kurtosis(x, sample_rate_hz: float, *, nperseg: int):
    """Spectral kurtosis from the short-time Fourier transform (Antoni, MSSP 20 (2006) 282).

    ``SK(f) = <|X(t, f)|^4>_t / <|X(t, f)|^2>_t^2 - 2`` over the STFT frames ``X(t, f)``
    (Hann windows of ``nperseg`` samples overlapping by 3/4, as in Antoni's ``SK_W``): 0 where
    the signal is stationary Gaussian, large where it is impulsive, -1 for a pure tone.

    Parameters
    ----------
    x : array_like, shape (n,)
        The signal (de-meaned here).
    sample_rate_hz : float
    nperseg : int
        Frame length in samples (>= 8, at most ``n / 4`` so there are enough frames).

    Returns
    -------
    frequency_hz : ndarray, shape (nperseg // 2 + 1,)
    sk : ndarray, shape (nperseg // 2 + 1,)
        The spectral kurtosis, dimensionless. At 0 Hz and Nyquist the STFT is real, so
        Gaussian noise gives 1 there rather than 0.

    Examples
    --------
    >>> x = np.random.default_rng(0).normal(size=65536)
    >>> f, sk = spectral_kurtosis(x, 1000.0, nperseg=128)
    >>> bool(abs(np.mean(sk[1:-1])) < 0.05)
    True
    """
    x = one_signal(x, "spectral_kurtosis")
    if not sample_rate_hz > 0:
        raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz}")
    nperseg = int(nperseg)
    if nperseg < 8 or 4 * nperseg > x.size:
        raise ValueError(f"nperseg must be between 8 and a quarter of the signal's {x.size} "
                         f"samples, got {nperseg}")
    step = max(1, nperseg // 4)
    frames = np.lib.stride_tricks.sliding_window_view(x - x.mean(), nperseg)[::step]
    spec = np.fft.rfft(frames * window_of("hann", nperseg), axis=1)
    sk = _complex_kurtosis_no_mean(spec.T)
    return np.fft.rfftfreq(nperseg, 1.0 / sample_rate_hz), sk


def _complex_kurtosis_no_mean(c: np.ndarray) -> np.ndarray:
    """:func:`_complex_kurtosis` without removing the mean (an STFT bin of a zero-mean
    signal has zero mean; Antoni's ``SK_W`` does not subtract it)."""
    p = c.real ** 2 + c.imag ** 2
    m2 = p.mean(axis=-1)
    ok = m2 > np.finfo(float).tiny
    return np.where(ok, (p * p).mean(axis=-1) / np.where(ok, m2, 1.0) ** 2 - 2.0, 0.0)


@lru_cache(maxsize=1)
def _filter_bank():
    """The quasi-analytic generating filters of Antoni (2007), Sec. 3 and his
    ``Fast_Kurtogram.m``: a 17-tap Hamming low-pass prototype with cut-off 0.4 of Nyquist,
    shifted to 1/8 and 3/8 of the sample rate (the halves [0, 1/4] and [1/4, 1/2]), and a
    25-tap one with cut-off 0.4 * 2/3, shifted to 1/12, 3/12 and 5/12 (the thirds). Each is
    flat over its nominal band and leaks only into negative frequencies after decimation,
    where the next analytic split ignores it. Built here as shifted copies of one prototype
    (his high-pass is the time-reversed, modulated low-pass: the same response)."""
    n2 = np.arange(17)
    p2 = scipy.signal.firwin(17, 0.4)
    halves = np.stack([p2 * np.exp(2j * np.pi * n2 * c) for c in (1 / 8, 3 / 8)])
    n3 = np.arange(25)
    p3 = scipy.signal.firwin(25, 0.4 * 2 / 3)
    thirds = np.stack([p3 * np.exp(2j * np.pi * n3 * c) for c in (1 / 12, 3 / 12, 5 / 12)])
    return halves, thirds


@lru_cache(maxsize=64)
def _responses(kind: int, n: int) -> np.ndarray:
    """The ``n``-point DFTs of the halves (``kind`` 2) or thirds (``kind`` 3) filters,
    shape (2 or 3, n): circular convolution with them is the FIR filter after its first
    taps - 1 samples (read-only: cached)."""
    halves, thirds = _filter_bank()
    resp = scipy.fft.fft(halves if kind == 2 else thirds, n, axis=-1).astype(np.complex64)
    resp.setflags(write=False)
    return resp


def _split(spectra: np.ndarray, factor: int, *, turn: bool = False) -> np.ndarray:
    """Split every node into ``factor`` bands and decimate each by ``factor``, all in the
    frequency domain: ``spectra`` (nodes, n) are the nodes' DFTs; returns the children's
    DFTs (nodes * factor, n // factor), node 0's bands first, each in rising frequency.

    Filtering is a product with the filter's DFT (circular convolution, equal to Antoni's
    causal FIR filtering after the start-up samples the kurtosis skips) and keeping every
    ``factor``-th sample sums the ``factor`` aliases of the spectrum. One product per level
    replaces a convolution per band: the tree costs two FFTs of the record's length per
    level, about half the time of polyphase time-domain filtering (``scipy.signal.upfirdn``,
    measured on 204,800 samples).

    With ``turn``, the upper half of a binary split is multiplied by ``(-1)^n`` (a half
    turn of its DFT): decimation leaves it at negative frequencies, and this brings it back
    to ``[0, fs'/2]`` for the next split (Antoni's ``K_wpQ_local``)."""
    nodes, n = spectra.shape
    m = n // factor
    resp = _responses(factor, n)
    out = np.empty((nodes, factor, m), dtype=spectra.dtype)
    tmp = np.empty((nodes, m), dtype=spectra.dtype)
    for j in range(factor):
        o = out[:, j]
        np.multiply(spectra[:, :m], resp[j, :m], out=o)
        for a in range(1, factor):
            np.multiply(spectra[:, a * m:(a + 1) * m], resp[j, a * m:(a + 1) * m], out=tmp)
            o += tmp
    out *= np.float32(1.0 / factor)
    if turn:
        out[:, 1] = np.roll(out[:, 1], m // 2, axis=-1)
    return out.reshape(nodes * factor, m)


@dataclass(frozen=True)
class Kurtogram:
    """The fast kurtogram and the band where it peaks.

    Attributes
    ----------
    levels : ndarray, shape (n_levels,)
        Level numbers ``0, 1, log2(3), 2, 1 + log2(3), ...``: level ``k`` splits
        ``[0, fs/2]`` into ``2**k`` bands of ``fs / 2**(k + 1)`` Hz.
    kurtosis : ndarray, shape (n_levels, n_bands_max)
        Kurtosis of the complex envelope of each band, row by level, bands in rising
        frequency; NaN beyond a level's bands.
    sample_rate_hz : float
    band_hz : tuple of float
        ``(low, high)`` edges of the chosen band, Hz.
    center_hz, bandwidth_hz : float
    level : float
        Level of the chosen band.
    max_kurtosis : float
        Its kurtosis.
    min_frequency_hz, max_frequency_hz : float
        The search range the chosen band had to lie in.
    """

    levels: np.ndarray
    kurtosis: np.ndarray
    sample_rate_hz: float
    band_hz: tuple[float, float]
    center_hz: float
    bandwidth_hz: float
    level: float
    max_kurtosis: float
    min_frequency_hz: float
    max_frequency_hz: float

    def to_dict(self) -> dict:
        """Plain-Python form (lists, floats; NaN padding as None)."""
        k = [[None if np.isnan(v) else float(v) for v in row] for row in self.kurtosis]
        return {
            "levels": [float(v) for v in self.levels], "kurtosis": k,
            "sample_rate_hz": float(self.sample_rate_hz),
            "band_hz": [float(v) for v in self.band_hz], "center_hz": float(self.center_hz),
            "bandwidth_hz": float(self.bandwidth_hz), "level": float(self.level),
            "max_kurtosis": float(self.max_kurtosis),
            "min_frequency_hz": float(self.min_frequency_hz),
            "max_frequency_hz": float(self.max_frequency_hz),
        }

    def plot(self, ax=None):
        """Draw the kurtogram (frequency against level, colour the kurtosis) with the chosen
        band outlined; on ``ax`` or on a new Figure. Returns the Axes."""
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(7, 4)).add_subplot()
        from matplotlib.patches import Rectangle

        nyq = 0.5 * self.sample_rate_hz
        img = np.full((len(self.levels), 3 * 2 ** max(int(self.levels[-1]), 1)), np.nan)
        for r, lev in enumerate(self.levels):
            nb = int(round(2 ** lev))
            img[r] = np.repeat(self.kurtosis[r, :nb], img.shape[1] // nb)
        mesh = ax.imshow(img, aspect="auto", origin="upper", interpolation="nearest",
                         extent=(0.0, nyq, len(self.levels) - 0.5, -0.5), cmap="viridis")
        ax.figure.colorbar(mesh, ax=ax, label="kurtosis")
        r = int(np.flatnonzero(np.isclose(self.levels, self.level))[0])
        ax.add_patch(Rectangle((self.band_hz[0], r - 0.5), self.bandwidth_hz, 1.0,
                               fill=False, edgecolor="red", linewidth=1.5))
        ax.set_yticks(range(len(self.levels)), [f"{v:.1f}" for v in self.levels])
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("level")
        ax.set_title(f"K max {self.max_kurtosis:.2f} at level {self.level:.1f}: "
                     f"{self.center_hz:.0f} Hz, bandwidth {self.bandwidth_hz:.0f} Hz")
        return ax


def fast_kurtogram(x, sample_rate_hz: float, *, max_level: int | None = None,
                   min_frequency_hz: float = 0.0,
                   max_frequency_hz: float | None = None) -> Kurtogram:
    """Antoni's fast kurtogram (MSSP 21 (2007) 108): the kurtosis of the complex envelope
    in each band of a 1/3-binary tree, and the band where it is largest.

    Each binary level halves every band of the one before with two quasi-analytic FIR
    filters and decimates by 2; each band of binary level ``k`` is also split in three
    (decimated by 3), giving level ``k + log2(3)`` (Antoni 2007, Sec. 3, Fig. 4). Level 0
    is the analytic signal of ``x`` itself. The kurtosis of each band's complex envelope
    ``c`` is ``<|c|^4> / <|c|^2>^2 - 2`` after the filters' start-up samples.

    Parameters
    ----------
    x : array_like, shape (n,)
        The signal, ``n >= 2**8``.
    sample_rate_hz : float
    max_level : int, optional
        Deepest binary level (``2 * max_level`` levels in all, the last binary). Default
        the smaller of 8 and Antoni's limit ``floor(log2(n)) - 7``, which keeps at least
        128 samples in the narrowest band.
    min_frequency_hz, max_frequency_hz : float
        Only bands lying wholly inside this range may be chosen (default: all up to
        Nyquist); the map holds every band.

    Returns
    -------
    Kurtogram

    Examples
    --------
    >>> fs = 20000.0
    >>> rng = np.random.default_rng(1)
    >>> t = np.arange(2 ** 15) / fs
    >>> bursts = np.zeros_like(t)
    >>> bursts[::1000] = 1.0  # 20 impacts a second, each ringing a 3 kHz resonance
    >>> ring = np.exp(-t[:200] * 800) * np.sin(2 * np.pi * 3000 * t[:200])
    >>> x = np.convolve(bursts, ring)[:t.size] * 5 + rng.normal(size=t.size)
    >>> kg = fast_kurtogram(x, fs)
    >>> bool(kg.band_hz[0] <= 3000 <= kg.band_hz[1])
    True
    """
    x = one_signal(x, "fast_kurtogram")
    if not sample_rate_hz > 0:
        raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz}")
    limit = int(np.floor(np.log2(max(x.size, 1)))) - 7
    if limit < 1:
        raise ValueError(f"the signal has {x.size} samples; the kurtogram needs at least 256")
    if max_level is None:
        max_level = min(DEFAULT_MAX_LEVEL, limit)
    elif not 1 <= int(max_level) <= limit:
        raise ValueError(f"max_level must be between 1 and {limit} for {x.size} samples "
                         f"(floor(log2(n)) - 7), got {max_level}")
    max_level = int(max_level)
    nyq = 0.5 * sample_rate_hz
    hi = nyq if max_frequency_hz is None else float(max_frequency_hz)
    lo = float(min_frequency_hz)
    if not 0.0 <= lo < hi:
        raise ValueError(f"the search range must satisfy 0 <= min_frequency_hz < "
                         f"max_frequency_hz, got {lo} and {hi} Hz")

    skip2, skip3 = 16, 24  # the filters' start-up (taps - 1), dropped from each band
    # zero-padded to a length every level divides and the FFT likes; a band's statistics
    # use only its samples before the padding, where circular and causal filtering agree
    block = 3 * 2 ** (max_level + 1)  # the last level too has an even length
    n = block * scipy.fft.next_fast_len(-(-x.size // block))
    spec = scipy.fft.fft(x - x.mean(), n)
    analytic = spec.copy()
    analytic[1:n // 2] *= 2.0
    analytic[n // 2 + 1:] = 0.0
    level0 = scipy.fft.ifft(analytic)[:x.size]
    rows: list[tuple[float, np.ndarray]] = [(0.0, _complex_kurtosis(level0))]
    # the tree in single precision: half the memory traffic, and its rounding (1e-7 of the
    # record's RMS) far below any band that matters
    nodes = spec[None, :].astype(np.complex64)
    for k in range(max_level):
        # the thirds of binary level k: level k + log2(3), leaves of the tree
        if k < max_level - 1:
            tri = scipy.fft.ifft(_split(nodes, 3), axis=-1)
            end = -(-x.size // (3 * 2 ** k))
            rows.append((k + np.log2(3), _complex_kurtosis(tri[:, skip3:end])))
        nodes = _split(nodes, 2, turn=True)
        band = scipy.fft.ifft(nodes, axis=-1)
        end = -(-x.size // 2 ** (k + 1))
        rows.append((k + 1.0, _complex_kurtosis(band[:, skip2:end])))
    rows.sort(key=lambda r: r[0])
    levels = np.array([r[0] for r in rows])
    width = max(r[1].size for r in rows)
    kurt = np.full((len(rows), width), np.nan)
    for i, (_, kv) in enumerate(rows):
        kurt[i, :kv.size] = kv

    allowed = np.zeros_like(kurt, dtype=bool)
    for i, lev in enumerate(levels):
        nb = int(round(2 ** lev))
        bw = nyq / nb
        edges = np.arange(nb) * bw
        # a relative tolerance so a band edge on a range limit counts as inside it
        allowed[i, :nb] = (edges >= lo - 1e-9 * nyq) & (edges + bw <= hi + 1e-9 * nyq)
    if not allowed.any():
        raise ValueError(f"no kurtogram band lies within {lo} to {hi} Hz down to level "
                         f"{max_level}: widen the range or raise max_level")
    masked = np.where(allowed, kurt, -np.inf)
    i, j = np.unravel_index(int(np.argmax(masked)), masked.shape)
    bw = nyq / round(2 ** levels[i])
    return Kurtogram(levels=levels, kurtosis=kurt, sample_rate_hz=float(sample_rate_hz),
                     band_hz=(float(j * bw), float((j + 1) * bw)),
                     center_hz=float((j + 0.5) * bw), bandwidth_hz=float(bw),
                     level=float(levels[i]),
                     max_kurtosis=float(kurt[i, j]), min_frequency_hz=lo,
                     max_frequency_hz=hi)
