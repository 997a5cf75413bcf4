"""Stage 1 of the estimator: fault detection and entry/exit event timing (refs. 1, 2).

The tools of the field, on scipy.signal: band-pass filtering to the rigid-body mode band,
the squared envelope (Hilbert), the envelope spectrum to confirm an outer-race fault at
``f_bpo``, order tracking of the ball passes from the envelope's ``f_bpo`` component
(robust to slip), synchronous averaging of the envelope over ball passes, and event
onset detection pass by pass (the first crossing of half an event's height: a ringing
event's highest beat can be any of its first few, its onset is where it starts).

Array convention: ``channels`` is a list of 1-D float arrays (m/s^2) of equal length,
sampled at ``sample_rate_hz``; ``None`` entries are absent channels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.signal as ss

#: Synchronous-average resolution: bins per ball pass.
TSA_BINS = 400


@dataclass(frozen=True)
class FaultCheck:
    """Envelope-spectrum evidence for an outer-race fault (line at ``f_bpo``)."""

    detected: bool
    frequency_hz: float  # measured envelope line nearest f_bpo
    prominence_db: float  # line power over the median envelope-spectrum level
    bpfi_prominence_db: float
    message: str


@dataclass(frozen=True)
class EventTiming:
    """Two event families per ball pass, ``A`` then ``B`` after ``gap`` of a pass."""

    gap_fraction: float  # (t_B - t_A) / T_pass, median over passes, in (0, 1)
    gap_std_error: float  # its standard error
    pass_period_s: float  # mean measured ball-pass period
    n_passes: int
    times_a_s: np.ndarray  # event A time in each pass
    times_b_s: np.ndarray
    tsa: np.ndarray  # (TSA_BINS,) synchronous envelope average, pass phase 0..1
    peak_a: float  # TSA phase of A and B
    peak_b: float
    phase_a: float  # mean pass phase of the timed events A and B (onsets), TSA reference
    phase_b: float
    separation: float  # how clearly two events stand out (second peak / first), 0..1


def bandpass(x: np.ndarray, sample_rate_hz: float, low_hz: float, high_hz: float) -> np.ndarray:
    """Zero-phase 4th-order Butterworth band-pass (no delay, so event times stay put)."""
    nyq = 0.5 * sample_rate_hz
    high = min(high_hz, 0.95 * nyq)
    return _filtfilt(_butter_band(4, low_hz, high, sample_rate_hz), x)


@lru_cache(maxsize=64)  # the estimator filters hundreds of synthetic records alike
def _butter_band(order: int, low_hz: float, high_hz: float, sample_rate_hz: float):
    """Band-pass design and its steady-state initial conditions, computed once."""
    sos = ss.butter(order, [low_hz, high_hz], btype="band", fs=sample_rate_hz, output="sos")
    return sos, ss.sosfilt_zi(sos)


def _filtfilt(design, x: np.ndarray) -> np.ndarray:
    """``scipy.signal.sosfiltfilt(sos, x)`` (odd padding of three filter lengths) for 1-D
    ``x``, with the initial conditions of the cached design: scipy recomputes them on
    every call, a tenth of the estimator's time. Tested equal to scipy."""
    sos, zi = design
    ntaps = 2 * sos.shape[0] + 1 - min(int((sos[:, 2] == 0).sum()),
                                       int((sos[:, 5] == 0).sum()))
    edge = min(3 * ntaps, x.size - 1)
    ext = np.concatenate([2 * x[0] - x[edge:0:-1], x, 2 * x[-1] - x[-2:-edge - 2:-1]])
    y, _ = ss.sosfilt(sos, ext, zi=zi * ext[0])
    y, _ = ss.sosfilt(sos, y[::-1], zi=zi * y[-1])
    return y[::-1][edge:ext.size - edge]


def squared_envelope(x: np.ndarray) -> np.ndarray:
    return np.abs(ss.hilbert(x)) ** 2


def combined_envelope(channels, sample_rate_hz: float, band_hz: tuple[float, float]):
    """Band-passed channels and the sum of their squared envelopes, each normalised by its
    mean, so that a weak horizontal channel counts as much as the vertical one."""
    filtered = []
    env = None
    for x in channels:
        if x is None:
            filtered.append(None)
            continue
        xf = bandpass(np.asarray(x, dtype=float) - np.mean(x), sample_rate_hz, *band_hz)
        e = squared_envelope(xf)
        e = e / max(float(e.mean()), 1e-300)
        env = e if env is None else env + e
        filtered.append(xf)
    return filtered, env


def envelope_spectrum(env: np.ndarray, sample_rate_hz: float):
    """Magnitude-squared spectrum of the (de-meaned) envelope, Hann-windowed."""
    e = env - env.mean()
    n = e.size
    spec = np.abs(np.fft.rfft(e * np.hanning(n))) ** 2
    return np.fft.rfftfreq(n, 1.0 / sample_rate_hz), spec


def _line(freq, spec, f0, rel_width):
    """Strongest bin within ``f0 (1 +- rel_width)``: ``(frequency, power, bins searched)``."""
    band = (freq >= f0 * (1 - rel_width)) & (freq <= f0 * (1 + rel_width))
    if not band.any():
        return f0, 0.0, 1
    i = np.argmax(spec[band])
    return float(freq[band][i]), float(spec[band][i]), int(band.sum())


def _chance_db(bins: int, false_alarm: float) -> float:
    """Level (dB over the median) that the largest of ``bins`` noise-only envelope-spectrum
    bins exceeds with probability ``false_alarm``: the bins of a noise periodogram are
    exponential, so ``P(max > T mean) = 1 - (1 - exp(-T))^bins``; the median is ``ln 2``
    times the mean. A longer record has more bins in a window, so a higher bar."""
    t = -math.log(1.0 - (1.0 - false_alarm) ** (1.0 / max(bins, 1)))
    return 10.0 * math.log10(t / math.log(2.0))


def fault_check(env: np.ndarray, sample_rate_hz: float, *, f_bpo_hz: float, f_bpi_hz: float,
                threshold_db: float = 10.0) -> FaultCheck:
    """Is there an outer-race fault? The envelope shows the harmonic series of ``f_bpo``:
    its strongest line among the first two harmonics (+-4 % for slip) stands above the
    median envelope-spectrum level by ``threshold_db`` and by what noise reaches there once
    in a thousand records; another of the first four (+-1 %) stands above chance at 1 %;
    and the series is stronger than any line at the inner-race frequency ``f_bpi``.

    Two events per pass can cancel a harmonic (the fundamental when they are equal and half
    a pass apart, the 2nd at a quarter, the 3rd at a sixth), never all of them."""
    freq, spec = envelope_spectrum(env, sample_rate_hz)
    ref_band = (freq > 0.3 * f_bpo_hz) & (freq < 6.0 * max(f_bpo_hz, f_bpi_hz))
    floor = float(np.median(spec[ref_band])) if ref_band.any() else float(np.median(spec))
    floor = max(floor, 1e-300)
    first = _line(freq, spec, f_bpo_hz, 0.04)
    second = _line(freq, spec, 2 * f_bpo_hz, 0.04)
    main_n, (fm, p1, k1) = (1, first) if first[1] >= second[1] else (2, second)
    f1 = fm / main_n  # the fault frequency, from the stronger of the two
    harmonics = [_line(freq, spec, n * f1, 0.01) for n in (1, 2, 3, 4) if n != main_n]
    p_harm = max(h[1] for h in harmonics)
    _, pi, _ = _line(freq, spec, f_bpi_hz, 0.04)
    need = max(threshold_db, _chance_db(k1, 1e-3))
    need_h = max(threshold_db - 3.0, _chance_db(sum(h[2] for h in harmonics), 1e-2))
    prom = 10 * np.log10(max(p1, 1e-300) / floor)
    prom_h = 10 * np.log10(max(p_harm, 1e-300) / floor)
    prom_i = 10 * np.log10(max(pi, 1e-300) / floor)
    detected = bool(prom >= need and prom_h >= need_h and prom > prom_i)
    if detected:
        msg = (f"outer-race fault: envelope line at {fm:.2f} Hz ({main_n} f_bpo), {prom:.1f} dB "
               "above the floor")
    elif prom_i > prom and prom_i >= need:
        msg = (f"no outer-race fault: the envelope line at f_bpi ({f_bpi_hz:.1f} Hz, "
               f"{prom_i:.1f} dB) is stronger than at f_bpo ({prom:.1f} dB); an inner-race "
               "fault?")
    elif prom >= need:
        msg = (f"no outer-race fault detected: the envelope line at {main_n} f_bpo "
               f"({fm:.1f} Hz, {prom:.1f} dB) has no other harmonic above {need_h:.1f} dB: "
               "a single line is not a fault signature")
    else:
        msg = (f"no outer-race fault detected: the envelope line at {main_n} f_bpo "
               f"({fm:.1f} Hz) is {prom:.1f} dB above the floor, below the {need:.1f} dB "
               "threshold")
    return FaultCheck(detected, f1, float(prom), float(prom_i), msg)


def track_passes(env: np.ndarray, sample_rate_hz: float, f_pass_hz: float) -> np.ndarray:
    """Ball-pass count against time (order tracking): the unwrapped phase of the envelope's
    fundamental at the measured pass frequency, in cycles. It follows slip because the
    band-pass (+-25 %) is wide enough to pass the pass-to-pass speed fluctuation."""
    lo, hi = 0.75 * f_pass_hz, 1.25 * f_pass_hz
    fund = _filtfilt(_butter_band(2, lo, hi, sample_rate_hz), env - env.mean())
    return np.unwrap(np.angle(ss.hilbert(fund))) / (2 * np.pi)


def synchronous_average(env: np.ndarray, cycles: np.ndarray, bins: int = TSA_BINS):
    """Mean envelope against ball-pass phase (angular resampling by binning)."""
    frac = np.mod(cycles, 1.0)
    idx = np.minimum((frac * bins).astype(int), bins - 1)
    total = np.bincount(idx, weights=env, minlength=bins)
    count = np.bincount(idx, minlength=bins)
    return total / np.maximum(count, 1)


def _circular_smooth(x: np.ndarray, width: int) -> np.ndarray:
    if width <= 1:
        return x
    k = np.hanning(width + 2)[1:-1]
    k /= k.sum()
    pad = np.concatenate([x[-width:], x, x[:width]])
    return np.convolve(pad, k, mode="same")[width:-width]


def _refine(y: np.ndarray, i: int) -> float:
    """Parabolic sub-bin position of a peak at ``i`` (circular)."""
    n = y.size
    a, b, c = y[(i - 1) % n], y[i], y[(i + 1) % n]
    den = a - 2 * b + c
    return i + (0.5 * (a - c) / den if den < 0 else 0.0)


def _peak_in(tsa: np.ndarray, lo: float, hi: float) -> int:
    """Bin of the synchronous-average maximum between phases ``lo`` and ``hi`` (circular)."""
    idx = np.arange(int(np.floor(lo * TSA_BINS)), int(np.ceil(hi * TSA_BINS)) + 1) % TSA_BINS
    return int(idx[np.argmax(tsa[idx])])


def time_events(env: np.ndarray, sample_rate_hz: float, f_pass_hz: float, *,
                cycles: np.ndarray | None = None,
                edges_phase: tuple[float, float, float] | None = None) -> EventTiming:
    """Locate the two event families in the synchronous average, then time them pass by
    pass: each event is the onset of the envelope maximum within a window around its
    expected phase (the first crossing of half its height).
    ``cycles`` (:func:`track_passes`) is computed unless given.

    ``edges_phase = (entry, exit, reach)``, for a record whose geometry is known (a
    synthetic one): the entry event is sought from just before the entry edge's pass phase
    to ``reach`` passes after it, the exit event from ``reach`` before the exit edge's to
    just after it (events are seen inside the edges); otherwise the two most prominent
    peaks are taken, which can be another sub-peak of a ringing event."""
    if cycles is None:
        cycles = track_passes(env, sample_rate_hz, f_pass_hz)
    tsa = _circular_smooth(synchronous_average(env, cycles), 5)
    if edges_phase is not None:
        pe, px, reach = edges_phase
        inside = min(reach, 0.5 * ((px - pe) % 1.0))
        first = _peak_in(tsa, pe - 0.01, pe + inside)
        second = _peak_in(tsa, px - inside, px + 0.01)
        if first == second:
            second = None
    else:
        peaks, props = ss.find_peaks(np.concatenate([tsa, tsa]), prominence=0.0)
        peaks = peaks % TSA_BINS
        order = np.argsort(-props["prominences"])
        first = peaks[order[0]]
        second = None
        min_sep = int(0.03 * TSA_BINS)
        for k in order[1:]:
            d = abs(int(peaks[k]) - int(first)) % TSA_BINS
            if min(d, TSA_BINS - d) >= min_sep:
                second = peaks[k]
                break
    p1 = _refine(tsa, int(first)) / TSA_BINS
    if second is None:
        p2 = (p1 + 0.5) % 1.0
        separation = 0.0
    else:
        p2 = _refine(tsa, int(second)) / TSA_BINS
        base = float(np.min(tsa))
        separation = min(1.0, float((tsa[second] - base) / max(tsa[first] - base, 1e-300)))
    # A is the event that B follows by less than... no such rule: A is simply the earlier
    # of the two in phase; the estimator considers both assignments (mirror families).
    pa, pb = sorted((p1 % 1.0, p2 % 1.0))
    t = np.arange(env.size) / sample_rate_hz
    n_full = int(np.floor(cycles[-1] - cycles[0]))
    start = np.ceil(cycles[0])
    half_win = 0.5 * min(pb - pa, 1.0 - (pb - pa)) * 0.8
    ta, tb, periods = [], [], []
    for n in range(n_full - 1):
        base_c = start + n
        out = []
        for p in (pa, pb):
            lo, hi = base_c + p - half_win, base_c + p + half_win
            i0, i1 = np.searchsorted(cycles, [lo, hi])
            if i1 - i0 < 3:
                out.append(np.nan)
                continue
            seg = env[i0:i1]
            j = int(np.argmax(seg))
            # onset: first crossing of half the event's height above the window's floor
            thr = 0.5 * (seg[j] + float(np.min(seg[:j + 1])))
            k = int(np.argmax(seg[:j + 1] >= thr))
            if k == 0:
                out.append(t[i0])
                continue
            frac = (thr - seg[k - 1]) / max(seg[k] - seg[k - 1], 1e-300)
            out.append(t[i0 + k] - (1.0 - frac) / sample_rate_hz)
        ta.append(out[0])
        tb.append(out[1])
    ta, tb = np.array(ta), np.array(tb)
    ok = np.isfinite(ta) & np.isfinite(tb)
    period = np.median(np.diff(ta[np.isfinite(ta)])) if np.isfinite(ta).sum() > 2 else (
        1.0 / f_pass_hz)
    for i in range(ta.size - 1):
        if np.isfinite(ta[i]) and np.isfinite(ta[i + 1]):
            periods.append(ta[i + 1] - ta[i])
    if ok.sum() >= 3 and len(periods) >= 2:
        local = np.interp(np.flatnonzero(ok), np.arange(len(periods)), periods)
        g = (tb[ok] - ta[ok]) / local
        gap = float(np.median(g))
        mad = float(np.median(np.abs(g - gap))) * 1.4826
        err = mad / np.sqrt(g.size) * 1.2533  # standard error of a median
    else:
        gap = pb - pa
        err = float("inf")
    return EventTiming(gap_fraction=gap, gap_std_error=err, pass_period_s=float(period),
                       n_passes=int(ok.sum()), times_a_s=ta, times_b_s=tb, tsa=tsa,
                       peak_a=pa, peak_b=pb, phase_a=_mean_phase(ta, t, cycles, pa),
                       phase_b=_mean_phase(tb, t, cycles, pb), separation=separation)


def _mean_phase(times, t, cycles, default: float) -> float:
    """Circular mean pass phase of event times (``default`` when none was timed)."""
    ok = np.isfinite(times)
    if not ok.any():
        return default
    z = np.mean(np.exp(2j * np.pi * np.interp(times[ok], t, cycles)))
    return float(np.angle(z) / (2 * np.pi)) % 1.0


def event_spectra(filtered, times_s: np.ndarray, sample_rate_hz: float, window_s: float,
                  n_fft: int):
    """Mean power spectrum of the band-passed signal in a window starting at each event,
    per channel: what each event rings at (the mode frequencies of the configuration the
    event leaves behind, Section 3.4). Returns ``(freq, [spectrum or None per channel])``."""
    n_win = max(16, int(round(window_s * sample_rate_hz)))
    w = np.hanning(n_win)
    freq = np.fft.rfftfreq(n_fft, 1.0 / sample_rate_hz)
    out = []
    starts = np.round(np.asarray(times_s)[np.isfinite(times_s)] * sample_rate_hz).astype(int)
    for xf in filtered:
        if xf is None:
            out.append(None)
            continue
        ok = starts[(starts >= 0) & (starts + n_win <= xf.size)]
        if ok.size == 0:
            out.append(np.zeros(freq.size))
            continue
        segments = xf[ok[:, None] + np.arange(n_win)] * w  # (events, n_win)
        out.append(np.mean(np.abs(np.fft.rfft(segments, n_fft, axis=1)) ** 2, axis=0))
    return freq, out
