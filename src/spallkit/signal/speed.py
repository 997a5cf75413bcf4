"""Shaft speed against time: the :class:`SpeedProfile` a tachometer or the signal itself
gives, and tacholess tracking of it from the vibration (:func:`track_speed`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from ._checks import one_signal

SOURCES = ("tacho", "signal", "case")


@dataclass(frozen=True)
class SpeedProfile:
    """Shaft speed ``speed_hz`` (revolutions per second) at times ``time_s``, linear in
    between and constant beyond the ends.

    Attributes
    ----------
    time_s : ndarray, shape (m,)
        Strictly increasing, s (0 at the record's first sample).
    speed_hz : ndarray, shape (m,)
        Positive, Hz.
    source : str
        ``"tacho"`` (from tachometer pulses), ``"signal"`` (tracked in the vibration) or
        ``"case"`` (a nominal speed, not measured).
    """

    time_s: np.ndarray
    speed_hz: np.ndarray
    source: str

    def __post_init__(self):
        t = np.asarray(self.time_s, dtype=float)
        v = np.asarray(self.speed_hz, dtype=float)
        if t.ndim != 1 or t.shape != v.shape or t.size == 0:
            raise ValueError(f"a speed profile needs matching 1-D times and speeds, got "
                             f"shapes {t.shape} and {v.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v)) and np.all(v > 0)):
            raise ValueError("a speed profile needs finite times and positive finite speeds")
        if np.any(np.diff(t) <= 0):
            raise ValueError("a speed profile's times must be strictly increasing")
        if self.source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}, got {self.source!r}")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "speed_hz", v)

    @property
    def mean_hz(self) -> float:
        """Time-averaged speed over the profile (its mean value if it is one point)."""
        if self.time_s.size == 1:
            return float(self.speed_hz[0])
        span = self.time_s[-1] - self.time_s[0]
        return float((self.revolutions_at(self.time_s[-1]) - self.revolutions_at(
            self.time_s[0])) / span)

    @property
    def min_hz(self) -> float:
        return float(self.speed_hz.min())

    @property
    def max_hz(self) -> float:
        return float(self.speed_hz.max())

    def speed_at(self, times_s) -> np.ndarray:
        """Speed at ``times_s``, Hz: linear between the points, the end values beyond."""
        return np.interp(np.asarray(times_s, dtype=float), self.time_s, self.speed_hz)

    def revolutions_at(self, times_s) -> np.ndarray:
        """Revolutions turned since ``time_s[0]`` at ``times_s`` (negative before it): the
        exact integral of the piecewise-linear speed, so that it can drive
        :func:`spallkit.signal.order.angular_resample`.

        Examples
        --------
        >>> p = SpeedProfile(np.array([0.0, 1.0]), np.array([10.0, 20.0]), "signal")
        >>> p.revolutions_at([0.5, 1.0, 2.0]).tolist()
        [6.25, 15.0, 35.0]
        """
        t = np.asarray(times_s, dtype=float)
        tk, vk = self.time_s, self.speed_hz
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (vk[1:] + vk[:-1]) * np.diff(tk))])
        i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, tk.size - 1)
        tau = t - tk[i]
        nxt = np.minimum(i + 1, tk.size - 1)
        dt = np.where(nxt > i, tk[nxt] - tk[i], 1.0)
        slope = np.where((nxt > i) & (tau > 0), (vk[nxt] - vk[i]) / dt, 0.0)
        inside = (tau > 0) & (nxt > i)
        tau_in = np.where(inside, np.minimum(tau, dt), 0.0)
        rev = cum[i] + vk[i] * tau_in + 0.5 * slope * tau_in ** 2
        # beyond the last point (or before the first): the end speed held
        rev = rev + np.where(t > tk[-1], vk[-1] * (t - tk[-1]), 0.0)
        return rev + np.where(t < tk[0], vk[0] * (t - tk[0]), 0.0)

    def to_dict(self) -> dict:
        return {"time_s": self.time_s.tolist(), "speed_hz": self.speed_hz.tolist(),
                "source": self.source, "mean_hz": self.mean_hz, "min_hz": self.min_hz,
                "max_hz": self.max_hz}

    def plot(self, ax=None):
        """Speed against time, on ``ax`` or on a new Figure. Returns the Axes."""
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(7, 3)).add_subplot()
        ax.plot(self.time_s, self.speed_hz, label=f"{self.source}")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("shaft speed [Hz]")
        ax.set_title(f"shaft speed ({self.source}): mean {self.mean_hz:.3f} Hz, "
                     f"{self.min_hz:.3f} to {self.max_hz:.3f} Hz")
        return ax


def track_speed(x, sample_rate_hz: float, *, nominal_hz: float, orders=(1.0,),
                search_fraction: float = 0.1, frame_s: float | None = None,
                hop_s: float | None = None) -> SpeedProfile:
    """Shaft speed tracked in a vibration signal without a tachometer.

    The signal (raw, or a squared envelope when the tracked order is a fault's) is
    decimated to a few times the highest frequency searched, cut into Hann frames, and for
    every candidate speed ``f`` in ``nominal_hz * (1 +- search_fraction)`` the STFT
    magnitudes at ``k * f`` are summed over the given orders ``k`` (the multi-order
    combination of D. Leclere, H. Andre and J. Antoni, "A multi-order probabilistic
    approach for Instantaneous Angular Speed tracking", MSSP 81 (2016) 375, with equal
    weights). The most likely smooth path through frames is found by dynamic programming
    (Viterbi): the log of each frame's normalised score plus a Gaussian penalty on the
    frame-to-frame change, of standard deviation the whole search range per 0.25 s (so
    the penalty only decides between comparable peaks). Each frame's speed is then refined
    by a parabola through the log-scores about its peak, and the track smoothed by a
    quadratic Savitzky-Golay filter over five frames.

    Parameters
    ----------
    x : array_like, shape (n,)
    sample_rate_hz : float
    nominal_hz : float
        Expected shaft speed, Hz: the search is centred on it.
    orders : sequence of float
        Orders (multiples of the shaft speed) present in ``x``: shaft harmonics, a gear
        mesh, a fault order.
    search_fraction : float
        Half-width of the search, as a fraction of ``nominal_hz`` (0 < it < 0.5).
    frame_s, hop_s : float, optional
        Frame length and step, s; default 8 nominal revolutions (resolving orders an
        eighth apart) and a quarter of the frame.

    Returns
    -------
    SpeedProfile
        At the frame centres, ``source="signal"``.

    Examples
    --------
    >>> fs = 4096.0
    >>> t = np.arange(int(4 * fs)) / fs
    >>> revs = 20.0 * t + 0.5 * t ** 2  # 20 Hz rising to 24 Hz
    >>> x = np.sin(2 * np.pi * revs) + 0.5 * np.sin(2 * np.pi * 3 * revs)
    >>> p = track_speed(x, fs, nominal_hz=22.0, orders=(1, 3))
    >>> bool(np.max(np.abs(p.speed_hz / (20.0 + p.time_s) - 1)) < 0.005)
    True
    """
    x = one_signal(x, "track_speed")
    orders = np.atleast_1d(np.asarray(orders, dtype=float))
    if not (sample_rate_hz > 0 and nominal_hz > 0):
        raise ValueError(f"sample_rate_hz and nominal_hz must be positive, got "
                         f"{sample_rate_hz} and {nominal_hz}")
    if orders.size == 0 or np.any(~np.isfinite(orders)) or np.any(orders <= 0):
        raise ValueError(f"orders must be positive numbers, got {orders.tolist()}")
    if not 0 < search_fraction < 0.5:
        raise ValueError(f"search_fraction must be between 0 and 0.5, got {search_fraction}")
    f_top = orders.max() * nominal_hz * (1 + search_fraction)
    if f_top >= 0.5 * sample_rate_hz:
        raise ValueError(f"the highest order searched ({f_top:.1f} Hz) lies above Nyquist "
                         f"({0.5 * sample_rate_hz:.1f} Hz): lower the orders")
    frame_s = 8.0 / nominal_hz if frame_s is None else float(frame_s)
    hop_s = frame_s / 4 if hop_s is None else float(hop_s)
    if not (frame_s > 0 and hop_s > 0):
        raise ValueError(f"frame_s and hop_s must be positive, got {frame_s} and {hop_s}")

    # decimate to at least 4 * f_top (polyphase FIR, its cut-off at the new Nyquist): the
    # ridge search needs nothing above f_top
    q = max(1, int(sample_rate_hz // (4 * f_top)))
    y = scipy.signal.resample_poly(x - x.mean(), 1, q) if q > 1 else x - x.mean()
    fs = sample_rate_hz / q
    nper = int(round(frame_s * fs))
    hop = max(1, int(round(hop_s * fs)))
    if nper < 8 or nper > y.size:
        raise ValueError(f"the record ({x.size / sample_rate_hz:.3g} s) is shorter than one "
                         f"{frame_s:.3g} s frame: pass a shorter frame_s or a longer record")
    frames = np.lib.stride_tricks.sliding_window_view(y, nper)[::hop]
    times = (np.arange(frames.shape[0]) * hop + 0.5 * (nper - 1)) / fs

    # candidate speeds every 0.1 % of nominal; the score of each, the STFT magnitudes at
    # k * f summed over the orders k. The Fourier sums are evaluated at exactly those
    # frequencies, by a chirp z-transform per order (scipy.signal.ZoomFFT): interpolating
    # a zero-padded FFT would quantise the speed to its bins
    n_cand = int(np.ceil(2 * search_fraction / 1e-3)) + 1
    cand = nominal_hz * (1 + search_fraction * np.linspace(-1.0, 1.0, n_cand))
    windowed = frames * scipy.signal.get_window("hann", nper)
    score = np.zeros((frames.shape[0], n_cand))
    for k in orders:
        zoom = scipy.signal.ZoomFFT(nper, [k * cand[0], k * cand[-1]], n_cand, fs=fs,
                                    endpoint=True)
        score += np.abs(zoom(windowed, axis=-1))
    loglik = np.log(np.maximum(score, 1e-300) / np.max(score, axis=1, keepdims=True))

    sigma = 2 * search_fraction * nominal_hz * (hop / fs) / 0.25
    penalty = 0.5 * ((cand[:, None] - cand[None, :]) / sigma) ** 2  # (from, to)
    path = _viterbi(loglik, penalty)
    # the path picks the ridge; each frame's speed is its own peak on that ridge (the
    # penalty would otherwise flatten fast changes): climb to the nearest local maximum,
    # then a parabola through it and its neighbours
    rows = np.arange(path.size)
    for _ in range(n_cand):
        here = loglik[rows, path]
        up = loglik[rows, np.minimum(path + 1, n_cand - 1)]
        down = loglik[rows, np.maximum(path - 1, 0)]
        step = np.where((up > here) & (up >= down), 1, np.where(down > here, -1, 0))
        if not step.any():
            break
        path = path + step
    j = np.clip(path, 1, n_cand - 2)
    lm, l0, lp = (loglik[rows, j + d] for d in (-1, 0, 1))
    curv = lm - 2 * l0 + lp
    shift = np.where(curv < 0, 0.5 * (lm - lp) / np.where(curv < 0, curv, -1.0), 0.0)
    shift = np.where(path == j, np.clip(shift, -1.0, 1.0), 0.0)
    speed = np.interp(path + shift, np.arange(n_cand), cand)
    if speed.size >= 5:
        speed = scipy.signal.savgol_filter(speed, 5, 2)
    if speed.size >= 3:
        # the frames' centres leave half a frame uncovered at each end: the profile is
        # carried there along the line through its last three points (a constant would
        # bias the record's mean speed where it changes)
        end = x.shape[-1] / sample_rate_hz
        first = np.polyval(np.polyfit(times[:3], speed[:3], 1), 0.0)
        last = np.polyval(np.polyfit(times[-3:], speed[-3:], 1), end)
        if times[0] > 0 and end > times[-1] and min(first, last) > 0:
            times = np.concatenate([[0.0], times, [end]])
            speed = np.concatenate([[first], speed, [last]])
    return SpeedProfile(time_s=times, speed_hz=speed, source="signal")


def _viterbi(loglik: np.ndarray, penalty: np.ndarray) -> np.ndarray:
    """Most likely state path: maximises ``sum_t loglik[t, s_t] - penalty[s_{t-1}, s_t]``.
    A loop over frames only (tens to hundreds), vectorised over states."""
    n_t, n_s = loglik.shape
    back = np.empty((n_t, n_s), dtype=np.intp)
    acc = loglik[0].copy()
    for t in range(1, n_t):
        total = acc[:, None] - penalty
        back[t] = np.argmax(total, axis=0)
        acc = total[back[t], np.arange(n_s)] + loglik[t]
    path = np.empty(n_t, dtype=np.intp)
    path[-1] = int(np.argmax(acc))
    for t in range(n_t - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path
