"""Shaft angle from a tachometer, and signals resampled at uniform shaft angle.

Computed order tracking (K. R. Fyfe and E. D. S. Munck, "Analysis of computed order
tracking", MSSP 11 (1997) 187; R. B. Randall and J. Antoni, "Rolling element bearing
diagnostics - a tutorial", MSSP 25 (2011) 485, Sec. 2.1): the pulse times of a
tachometer give the shaft's revolution count against time (:func:`tacho_pulses`,
:class:`TachoResult`), or a tracked speed does (:class:`~.speed.SpeedProfile`); the
signal is then interpolated at equal increments of it (:func:`angular_resample`), so
that orders (multiples of the shaft speed) are lines even when the speed varies.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.interpolate
import scipy.ndimage
import scipy.signal

from ..sampling import NYQUIST_FRACTION
from ._checks import finite_samples
from .speed import SpeedProfile

#: An interval below this fraction of its neighbours' median holds a spurious pulse; above
#: the ``MISSING`` multiple, ``round(ratio) - 1`` pulses are missing. A true interval moves
#: far less than that from one pulse to the next at any speed change a shaft can make.
SPURIOUS, MISSING = 0.6, 1.5


@dataclass(frozen=True)
class TachoResult:
    """Tachometer pulses (rising edges, repaired) and the shaft angle they give.

    Attributes
    ----------
    pulse_times_s : ndarray, shape (m,)
        Times of the rising edges, s from the record's first sample, with missing pulses
        filled in and spurious ones removed.
    pulses_per_rev : int
    n_missing : int
        Pulses filled in (each by linear interpolation across its gap).
    n_spurious : int
        Edges dropped as spurious (a bounce, a spike, a second mark).
    """

    pulse_times_s: np.ndarray
    pulses_per_rev: int
    n_missing: int = 0
    n_spurious: int = 0
    _phase: scipy.interpolate.PchipInterpolator = field(init=False, repr=False,
                                                        compare=False)

    def __post_init__(self):
        t = np.asarray(self.pulse_times_s, dtype=float)
        if t.ndim != 1 or t.size < 3 or np.any(np.diff(t) <= 0):
            raise ValueError("a tachometer result needs at least 3 increasing pulse times")
        if int(self.pulses_per_rev) != self.pulses_per_rev or self.pulses_per_rev < 1:
            raise ValueError(f"pulses_per_rev must be a positive integer, got "
                             f"{self.pulses_per_rev}")
        object.__setattr__(self, "pulse_times_s", t)
        revs = np.arange(t.size) / self.pulses_per_rev
        object.__setattr__(self, "_phase", scipy.interpolate.PchipInterpolator(t, revs))

    def revolutions_at(self, times_s) -> np.ndarray:
        """Shaft revolutions since the first pulse at ``times_s`` (s): a monotone cubic
        (PCHIP) through the pulses' revolution counts, extended linearly with its end
        slopes before the first pulse and after the last.

        Examples
        --------
        >>> r = TachoResult(np.array([0.0, 0.1, 0.2, 0.3]), pulses_per_rev=1)
        >>> r.revolutions_at([0.05, 0.3, 0.4]).round(6).tolist()
        [0.5, 3.0, 4.0]
        """
        t = np.asarray(times_s, dtype=float)
        t0, t1 = self.pulse_times_s[0], self.pulse_times_s[-1]
        inside = self._phase(np.clip(t, t0, t1))
        slope = self._phase.derivative()
        r0, r1 = self._phase(t0), self._phase(t1)
        return np.where(t < t0, r0 + slope(t0) * (t - t0),
                        np.where(t > t1, r1 + slope(t1) * (t - t1), inside))

    def speed_profile(self) -> SpeedProfile:
        """Mean speed over each pulse interval, at the interval's middle (Hz)."""
        t = self.pulse_times_s
        d = np.diff(t)
        return SpeedProfile(time_s=0.5 * (t[1:] + t[:-1]),
                            speed_hz=1.0 / (self.pulses_per_rev * d), source="tacho")

    def to_dict(self) -> dict:
        return {"pulse_times_s": self.pulse_times_s.tolist(),
                "pulses_per_rev": int(self.pulses_per_rev), "n_missing": int(self.n_missing),
                "n_spurious": int(self.n_spurious)}


def tacho_pulses(tacho, sample_rate_hz: float, *, pulses_per_rev: int = 1,
                 threshold: float | None = None,
                 hysteresis: float | None = None) -> TachoResult:
    """Rising edges of a tachometer channel, timed to a fraction of a sample, checked and
    repaired.

    An edge is a Schmitt trigger's: the signal rises above ``threshold + hysteresis / 2``
    after having been below ``threshold - hysteresis / 2``, so noise on a slow edge makes
    one edge, not several. Its time is where the signal crosses ``threshold``, by linear
    interpolation between the two samples about it. Then each interval is compared with
    the median of its neighbours: one below 0.6 of it holds a spurious edge (the edge whose
    removal leaves an interval closest to the median goes), one above 1.5 times it is
    missing ``round(ratio) - 1`` pulses, filled in evenly. The pulses are taken as evenly
    spaced on the shaft (``pulses_per_rev`` marks a revolution).

    Parameters
    ----------
    tacho : array_like, shape (n,)
        The tachometer channel (any unit). For active-low pulses pass its negative.
    sample_rate_hz : float
    pulses_per_rev : int
    threshold : float, optional
        Default: halfway between the channel's 0.1 and 99.9 percentiles.
    hysteresis : float, optional
        Width of the dead band about ``threshold``; default a fifth of the span between
        those percentiles.

    Returns
    -------
    TachoResult

    Examples
    --------
    >>> fs = 10000.0
    >>> t = np.arange(10000) / fs
    >>> tacho = np.where(np.mod(25.0 * t, 1.0) < 0.2, 5.0, 0.0)  # 25 rev/s, a pulse a rev
    >>> res = tacho_pulses(tacho, fs)
    >>> res.pulse_times_s.size, round(res.speed_profile().mean_hz, 6)
    (24, 25.0)
    """
    x = np.asarray(tacho, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"the tachometer channel must be 1-D, got shape {x.shape}")
    if not sample_rate_hz > 0:
        raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz}")
    if int(pulses_per_rev) != pulses_per_rev or pulses_per_rev < 1:
        raise ValueError(f"pulses_per_rev must be a positive integer, got {pulses_per_rev}")
    if x.size < 3 or not np.all(np.isfinite(x)):
        raise ValueError("the tachometer channel must hold at least 3 finite samples")
    lo, hi = np.percentile(x, [0.1, 99.9])
    thr = 0.5 * (lo + hi) if threshold is None else float(threshold)
    hyst = 0.2 * (hi - lo) if hysteresis is None else float(hysteresis)
    if hyst < 0:
        raise ValueError(f"hysteresis must not be negative, got {hyst}")
    times = _rising_edges(x, thr, hyst) / sample_rate_hz
    if times.size < 3:
        raise ValueError(f"the tachometer channel holds no pulses ({times.size} rising "
                         f"edges through {thr:.4g} +- {hyst / 2:.4g}): check the channel, "
                         f"or pass threshold and hysteresis")
    times, n_spurious = _drop_spurious(times)
    times, n_missing = _fill_missing(times)
    if times.size < 3:
        raise ValueError(f"the tachometer channel holds no regular pulses ({times.size} "
                         f"left after dropping {n_spurious} spurious): check the channel")
    return TachoResult(pulse_times_s=times, pulses_per_rev=int(pulses_per_rev),
                       n_missing=n_missing, n_spurious=n_spurious)


def _rising_edges(x: np.ndarray, thr: float, hyst: float) -> np.ndarray:
    """Fractional sample indices of the Schmitt trigger's rising edges (vectorised)."""
    state = np.where(x > thr + 0.5 * hyst, 1, np.where(x < thr - 0.5 * hyst, -1, 0))
    idx = np.flatnonzero(state)
    if idx.size < 2:
        return np.empty(0)
    s = state[idx]
    # the first sample above the upper level after one below the lower level
    first_high = idx[1:][(s[1:] == 1) & (s[:-1] == -1)]
    # the last upward crossing of thr before it (there is one: the lower level is below)
    up = np.flatnonzero((x[:-1] < thr) & (x[1:] >= thr))
    k = up[np.searchsorted(up, first_high, side="left") - 1]
    return k + (thr - x[k]) / (x[k + 1] - x[k])


def _local_median(d: np.ndarray) -> np.ndarray:
    """Median of each interval's neighbourhood (nine intervals, fewer at the ends)."""
    if d.size < 9:
        return np.full_like(d, np.median(d))
    return scipy.ndimage.median_filter(d, size=9, mode="nearest")


def _drop_spurious(t: np.ndarray) -> tuple[np.ndarray, int]:
    """Remove edges that split an interval, the worst first; their count."""
    dropped = 0
    while t.size >= 3:
        d = np.diff(t)
        med = _local_median(d)
        i = int(np.argmin(d / med))
        if d[i] / med[i] >= SPURIOUS:
            break
        med = med[i]
        # drop edge i (merging intervals i-1 and i) or edge i+1 (merging i and i+1)
        left = abs((d[i - 1] + d[i]) / med - 1) if i > 0 else np.inf
        right = abs((d[i] + d[i + 1]) / med - 1) if i + 1 < d.size else np.inf
        t = np.delete(t, i if left <= right else i + 1)
        dropped += 1
    return t, dropped


def _fill_missing(t: np.ndarray) -> tuple[np.ndarray, int]:
    """Fill gaps of about k intervals with k - 1 evenly spaced pulses; their count."""
    d = np.diff(t)
    ratio = d / _local_median(d)
    k = np.where(ratio > MISSING, np.rint(ratio), 1.0).astype(int)
    if np.all(k == 1):
        return t, 0
    # each interval i becomes k[i] equal steps from t[i]
    starts = np.repeat(t[:-1], k)
    steps = np.repeat(d / k, k)
    within = np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)
    return np.append(starts + within * steps, t[-1]), int((k - 1).sum())


def angular_resample(x, sample_rate_hz: float, revolutions, *, samples_per_rev: int):
    """Resample a signal at uniform shaft angle (computed order tracking).

    The sample positions of the angles ``j / samples_per_rev`` come from inverting the
    revolution count (linear between samples, where it is smooth), and the signal is read
    there by cubic-spline interpolation (``scipy.ndimage.map_coordinates``, order 3), which
    Fyfe & Munck (1997, Sec. 4) found accurate where linear interpolation is not.

    Anti-aliasing: the angular sampling is at ``samples_per_rev * speed`` per second, so
    content above half of it at the slowest speed would alias. Before resampling, the
    signal is low-passed (zero-phase 8th-order Butterworth, ``scipy.signal.sosfiltfilt``) at 0.4 *
    ``samples_per_rev`` * the slowest speed (over 64-sample blocks), unless that lies
    above the Nyquist margin (:data:`spallkit.sampling.NYQUIST_FRACTION`, 0.45 of the time
    sample rate). Orders below ``0.4 * samples_per_rev * min / max``
    speed thus pass whole at every speed; the first and last few periods of the cut-off
    carry the filter's end effects.

    Parameters
    ----------
    x : array_like, shape (n,)
    sample_rate_hz : float
    revolutions : array_like, shape (n,)
        Shaft revolutions at each sample, strictly increasing (e.g.
        ``TachoResult.revolutions_at(t)`` or ``SpeedProfile.revolutions_at(t)``).
    samples_per_rev : int
        Angular samples per revolution (>= 4).

    Returns
    -------
    x_angle : ndarray, shape (m,)
        The signal at the angles ``revs_grid``.
    revs_grid : ndarray, shape (m,)
        ``j / samples_per_rev`` for the whole ``j`` within the record's revolutions.

    Examples
    --------
    >>> fs = 8000.0
    >>> t = np.arange(16000) / fs
    >>> revs = 10.0 * t + 2.5 * t ** 2  # 10 rev/s speeding up to 20 rev/s
    >>> xa, grid = angular_resample(np.cos(2 * np.pi * 3 * revs), fs, revs,
    ...                             samples_per_rev=32)
    >>> inner = slice(50, -50)  # the anti-aliasing filter's end effects aside
    >>> bool(np.allclose(xa[inner], np.cos(2 * np.pi * 3 * grid[inner]), atol=1e-4))
    True
    """
    x = np.asarray(x, dtype=float)
    revs = np.asarray(revolutions, dtype=float)
    if x.ndim != 1 or revs.shape != x.shape:
        raise ValueError(f"x and revolutions must be 1-D of one length, got shapes "
                         f"{x.shape} and {revs.shape}")
    if not sample_rate_hz > 0:
        raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz}")
    if int(samples_per_rev) != samples_per_rev or samples_per_rev < 4:
        raise ValueError(f"samples_per_rev must be an integer of at least 4, got "
                         f"{samples_per_rev}")
    finite_samples(x)
    if x.size < 4 or not (np.all(np.isfinite(revs)) and np.all(np.diff(revs) > 0)):
        raise ValueError("revolutions must be finite and strictly increasing (the shaft "
                         "turning one way), over at least 4 samples")
    spr = int(samples_per_rev)
    block = min(64, x.size - 1)
    slowest = np.min(np.diff(revs[::block])) * sample_rate_hz / block
    cutoff = 0.4 * spr * slowest
    # at or above the margin, the recorder's anti-alias filter has already done it
    if cutoff < NYQUIST_FRACTION * sample_rate_hz:
        sos = scipy.signal.butter(8, cutoff, fs=sample_rate_hz, output="sos")
        # padded by ten periods of the cut-off, so the filter's end transients (which
        # scipy's three filter lengths leave at a low cut-off) decay before the record
        pad = min(x.size - 1, int(10 * sample_rate_hz / cutoff))
        x = scipy.signal.sosfiltfilt(sos, x, padlen=pad)
    grid = np.arange(np.ceil(revs[0] * spr), np.floor(revs[-1] * spr) + 1) / spr
    positions = np.interp(grid, revs, np.arange(x.size, dtype=float))
    x_angle = scipy.ndimage.map_coordinates(x, positions[None, :], order=3, mode="mirror")
    return x_angle, grid
