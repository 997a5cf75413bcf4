"""Stage 1 of the estimator: the previous techniques (refs. 1, 2 of the paper).

From a record to what classical envelope analysis can say: decimate to the mode band,
skip any start-up transient, band-pass to the rigid-body mode band and take the squared
envelope, confirm a race fault in the envelope spectrum (the harmonic series of its
ball-pass frequency, ``f_bpo`` or ``f_bpi``, against chance and against the other race's),
check the band level against the defect-free model, and time the two event families
(entry and exit of a ball into the defect) pass by pass: order tracking of the ball passes
from the envelope's component at the fault frequency (robust to slip; for the inner race
inside the shaft sidebands of its load-zone modulation), the synchronous average of the
envelope over ball passes, and each event's onset (the first crossing of half its height:
a ringing event's highest beat can be any of its first few, its onset is where it
starts), for the inner race in the passes through the load zone alone.

The timing fixes the size modulo the ball spacing; :mod:`spallkit.estimator.search`
resolves the rest. These tools know no machine: :mod:`spallkit.estimator.prepare` applies
them to a measured record with what :mod:`spallkit.estimator.forward` says of it (mode
band, healthy level), and the forward model applies them to synthetic records.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
import scipy.signal as ss

from ..signal import (
    band_phase,
    butter_band,
    circular_peak,
    circular_smooth,
    combined_envelope,
    envelope_spectrum,
    filtfilt,
    periodic_filtfilt,
    synchronous_average,
)
from .settings import DEFAULT_SETTINGS, EstimatorSettings

#: per race: its name in words, its fault frequency's symbol, and the other race's
RACE_WORDS = {"outer": ("outer-race", "f_bpo", "f_bpi", "an inner-race fault?"),
              "inner": ("inner-race", "f_bpi", "f_bpo", "an outer-race fault?")}


@dataclass(frozen=True)
class FaultCheck:
    """Envelope-spectrum evidence for a race fault (the line at its ball-pass frequency,
    ``f_bpo`` for the outer race and ``f_bpi`` for the inner)."""

    detected: bool
    frequency_hz: float  # measured fault frequency (from the stronger of the 1st/2nd line)
    prominence_db: float  # line power over the median envelope-spectrum level
    other_prominence_db: float  # the same at the other race's ball-pass frequency
    message: str


@dataclass(frozen=True)
class FaultEvidence(Mapping):
    """What the estimator found of the fault before sizing it, in SI units.

    Typed inside the package; ``to_dict()`` (and, for reading at an output boundary, the
    mapping interface: ``evidence["detected"]``) gives the JSON's ``fault`` object.
    """

    detected: bool  # a fault is present (a race fault of the sized race, or a ball/cage)
    type: str | None  # the diagnosis' fault: "outer race", "inner race", "ball", "cage", "none"
    race: str | None  # the race whose fault is sized, None where none is
    frequency_hz: float | None  # the measured fault frequency
    expected_hz: float | None  # the race's ball-pass frequency at the speed sized at
    shaft_speed_hz: float  # the speed sized at
    speed_source: str  # "tacho", "signal" or "case"
    diagnosis: str | None  # the diagnosis in words
    prominence_db: float | None = None  # the fault line over the envelope floor
    other_race_prominence_db: float | None = None  # the other race's line
    band_rms_m_per_s2: float | None = None  # the record's mode-band level
    healthy_band_rms_m_per_s2: float | None = None  # the defect-free model's

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __getitem__(self, key: str):
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self):
        return iter(self.__dataclass_fields__)

    def __len__(self) -> int:
        return len(self.__dataclass_fields__)


@dataclass(frozen=True)
class EventTiming:
    """Two event families per ball pass, ``A`` then ``B`` after ``gap`` of a pass."""

    gap_fraction: float  # (t_B - t_A) / T_pass, median over passes, in (0, 1)
    gap_std_error: float  # its standard error
    pass_period_s: float  # mean measured ball-pass period
    n_passes: int
    times_a_s: np.ndarray  # event A time in each pass
    times_b_s: np.ndarray
    tsa: np.ndarray  # (tsa_bins,) synchronous envelope average, pass phase 0..1
    peak_a: float  # TSA phase of A and B
    peak_b: float
    phase_a: float  # mean pass phase of the timed events A and B (onsets), TSA reference
    phase_b: float
    separation: float  # how clearly two events stand out (second peak / first), 0..1


@dataclass(frozen=True)
class Stage1Result:
    """A record prepared for analysis and what envelope analysis found in it.

    ``channels`` are the settled (and possibly decimated) channels at ``sample_rate_hz``;
    ``filtered`` and ``envelope`` are their band-passed versions and combined squared
    envelope (:func:`spallkit.signal.combined_envelope`), ``cycles`` the tracked ball-pass
    count (only where a fault was detected, else None, as is ``timing``).
    """

    sample_rate_hz: float
    band_hz: tuple[float, float]
    skip_s: float  # start of the analysed part in the original record
    channels: list
    filtered: list
    envelope: np.ndarray
    fault: FaultCheck
    fault_info: FaultEvidence  # the fault evidence the result carries
    cycles: np.ndarray | None = None
    timing: EventTiming | None = None

    @property
    def detected(self) -> bool:
        return self.fault.detected


def _line(freq, spec, f0, rel_width):
    """Strongest bin within ``f0 (1 +- rel_width)``: ``(frequency, power, bins searched)``."""
    band = (freq >= f0 * (1 - rel_width)) & (freq <= f0 * (1 + rel_width))
    if not band.any():
        return f0, 0.0, 1
    i = np.argmax(spec[band])
    return float(freq[band][i]), float(spec[band][i]), int(band.sum())


def chance_db(bins: int, false_alarm: float) -> float:
    """Level (dB over the median) that the largest of ``bins`` noise-only envelope-spectrum
    bins exceeds with probability ``false_alarm``.

    The bins of a noise periodogram are exponential, so
    ``P(max > T mean) = 1 - (1 - exp(-T))^bins``; the median is ``ln 2`` times the mean. A
    longer record has more bins in a window, so a higher bar.

    Examples
    --------
    >>> round(chance_db(1, 0.5), 2)  # one bin exceeds its median half the time
    0.0
    """
    t = -math.log(1.0 - (1.0 - false_alarm) ** (1.0 / max(bins, 1)))
    return 10.0 * math.log10(t / math.log(2.0))


def fault_check(env: np.ndarray, sample_rate_hz: float, *, fault_hz: float, other_hz: float,
                race: str = "outer", settings: EstimatorSettings = DEFAULT_SETTINGS
                ) -> FaultCheck:
    """Is there a fault of this race (``"outer"`` or ``"inner"``)?

    The envelope shows the harmonic series of its ball-pass frequency ``fault_hz``: its
    strongest line among the first two harmonics (within ``fault_line_width`` for slip)
    stands above the median envelope-spectrum level by ``fault_threshold_db`` and by what
    noise reaches there once in ``1 / fault_false_alarm`` records; another of the first
    four stands above chance; and the series is stronger than any line at the other race's
    frequency ``other_hz``.

    Two events per pass can cancel a harmonic (the fundamental when they are equal and
    half a pass apart, the 2nd at a quarter, the 3rd at a sixth), never all of them.
    """
    st = settings
    es = envelope_spectrum(env, sample_rate_hz)
    freq, spec = es.frequency_hz, es.psd
    ref_band = (freq > 0.3 * fault_hz) & (freq < 6.0 * max(fault_hz, other_hz))
    floor = float(np.median(spec[ref_band])) if ref_band.any() else float(np.median(spec))
    floor = max(floor, 1e-300)
    first = _line(freq, spec, fault_hz, st.fault_line_width)
    second = _line(freq, spec, 2 * fault_hz, st.fault_line_width)
    main_n, (fm, p1, k1) = (1, first) if first[1] >= second[1] else (2, second)
    f1 = fm / main_n
    harmonics = [_line(freq, spec, n * f1, st.harmonic_line_width) for n in (1, 2, 3, 4)
                 if n != main_n]
    p_harm = max(h[1] for h in harmonics)
    _, pi, _ = _line(freq, spec, other_hz, st.fault_line_width)
    need = max(st.fault_threshold_db, chance_db(k1, st.fault_false_alarm))
    need_h = max(st.fault_threshold_db - st.harmonic_relief_db,
                 chance_db(sum(h[2] for h in harmonics), st.harmonic_false_alarm))
    prom = 10 * np.log10(max(p1, 1e-300) / floor)
    prom_h = 10 * np.log10(max(p_harm, 1e-300) / floor)
    prom_i = 10 * np.log10(max(pi, 1e-300) / floor)
    detected = bool(prom >= need and prom_h >= need_h and prom > prom_i)
    name, sym, other, guess = RACE_WORDS[race]
    if detected:
        msg = (f"{name} fault: envelope line at {fm:.2f} Hz ({main_n} {sym}), {prom:.1f} dB "
               "above the floor")
    elif prom_i > prom and prom_i >= need:
        msg = (f"no {name} fault: the envelope line at {other} ({other_hz:.1f} Hz, "
               f"{prom_i:.1f} dB) is stronger than at {sym} ({prom:.1f} dB); {guess}")
    elif prom >= need:
        msg = (f"no {name} fault detected: the envelope line at {main_n} {sym} "
               f"({fm:.1f} Hz, {prom:.1f} dB) has no other harmonic above {need_h:.1f} dB: "
               "a single line is not a fault signature")
    else:
        msg = (f"no {name} fault detected: the envelope line at {main_n} {sym} "
               f"({fm:.1f} Hz) is {prom:.1f} dB above the floor, below the {need:.1f} dB "
               "threshold")
    return FaultCheck(detected, f1, float(prom), float(prom_i), msg)


def track_passes(env: np.ndarray, sample_rate_hz: float, f_pass_hz: float, *,
                 settings: EstimatorSettings = DEFAULT_SETTINGS,
                 periodic: bool = False, width: float | None = None) -> np.ndarray:
    """Ball-pass count against time (order tracking): the unwrapped phase of the envelope's
    fundamental at the measured pass frequency, in cycles.

    With ``periodic``, ``env`` is one pass of a periodic envelope (``f_pass_hz`` its
    repetition rate) and the result that of the endless repetition over that pass
    (:func:`~spallkit.signal.periodic_filtfilt`); :func:`tile_cycles` extends it.

    ``width``, the tracking band's half-width as a fraction of ``f_pass_hz``, is for an
    inner-race fault, whose envelope's load-zone modulation puts strong sidebands at the
    shaft rate beside the line: the band then lies inside them and is ideal
    (:func:`~spallkit.signal.band_phase`), so that they do not modulate the phase."""
    if width is not None and not periodic:
        return band_phase(env, sample_rate_hz, (1 - width) * f_pass_hz,
                          min((1 + width) * f_pass_hz, 0.5 * sample_rate_hz))
    w = settings.tracking_width if width is None else width
    band = (2, (1 - w) * f_pass_hz, (1 + w) * f_pass_hz, sample_rate_hz)
    if periodic:
        fund = periodic_filtfilt(*band, env - env.mean())
    else:
        fund = filtfilt(butter_band(*band), env - env.mean())
    return np.unwrap(np.angle(ss.hilbert(fund))) / (2 * np.pi)


def tile_cycles(cycles: np.ndarray, n: int) -> np.ndarray:
    """The pass count of ``n`` samples of an endless repetition of one tracked pass
    (:func:`track_passes` with ``periodic``): each repetition adds the pass's winding
    number (1 where the fundamental dominates the tracking band)."""
    m = cycles.size
    # from a pass's start to the next's the phase turns by a whole number of cycles, and
    # the last sample of the pass lies one sample short of it
    winding = round(float(cycles[-1] - cycles[0]))
    i = np.arange(n)
    return cycles[i % m] + winding * (i // m)


def tiled_envelope(period, sample_rate_hz: float, band_hz, n: int, *,
                   settings: EstimatorSettings = DEFAULT_SETTINGS):
    """``(channels, filtered, envelope, cycles)`` of ``n`` samples of an endless repetition
    of one pass (``period``: channels of ``m`` samples, or None; the pass rate is
    ``sample_rate_hz / m``), computed on the pass alone: the steady states of
    :func:`~spallkit.signal.combined_envelope` and :func:`track_passes`, tiled."""
    m = len(next(x for x in period if x is not None))
    filtered, env = combined_envelope(period, sample_rate_hz, band_hz, periodic=True)
    cycles = track_passes(env, sample_rate_hz, sample_rate_hz / m, settings=settings,
                          periodic=True)
    return ([tile_to(x, n) for x in period], [tile_to(x, n) for x in filtered],
            tile_to(env, n), tile_cycles(cycles, n))


def tile_to(x: np.ndarray | None, n: int) -> np.ndarray | None:
    """The first ``n`` samples of an endless repetition of ``x`` (None stays None)."""
    return None if x is None else np.tile(x, n // len(x) + 1)[:n]


def _peak_in(tsa: np.ndarray, lo: float, hi: float) -> int:
    """Bin of the synchronous-average maximum between phases ``lo`` and ``hi`` (circular)."""
    n = tsa.size
    idx = np.arange(int(np.floor(lo * n)), int(np.ceil(hi * n)) + 1) % n
    return int(idx[np.argmax(tsa[idx])])


def time_events(env: np.ndarray, sample_rate_hz: float, f_pass_hz: float, *,
                cycles: np.ndarray | None = None,
                edges_phase: tuple[float, float, float] | None = None,
                loaded_only: bool = False,
                settings: EstimatorSettings = DEFAULT_SETTINGS) -> EventTiming:
    """Locate the two event families in the synchronous average, then time them pass by
    pass: each event is the onset of the envelope maximum within a window around its
    expected phase (the first crossing of ``onset_level`` of its height).

    Parameters
    ----------
    env : ndarray, shape (n,)
        Squared envelope in the mode band.
    sample_rate_hz, f_pass_hz : float
        Sample rate and ball-pass frequency (the measured fault frequency).
    cycles : ndarray, shape (n,), optional
        Tracked ball-pass count (:func:`track_passes`); computed unless given.
    edges_phase : (entry, exit, reach), optional
        For a record whose geometry is known (a synthetic one), in passes: the entry event
        is sought from just before the entry edge's pass phase to ``reach`` after it, the
        exit event from ``reach`` before the exit edge's to just after it (events are seen
        inside the edges); otherwise the two most prominent peaks are taken.
    loaded_only : bool
        Time only the passes whose events stand out (``loaded_pass_level`` of the strong
        ones): an inner-race defect turns with the shaft and is struck hard only while it
        is in the load zone; its other passes hold noise, not events.
    """
    st = settings
    bins = st.tsa_bins
    if cycles is None:
        cycles = track_passes(env, sample_rate_hz, f_pass_hz, settings=st)
    tsa = circular_smooth(synchronous_average(env, cycles, bins), st.tsa_smooth_bins)
    if edges_phase is not None:
        pe, px, reach = edges_phase
        inside = min(reach, 0.5 * ((px - pe) % 1.0))
        # an event's average peaks just after its edge (a ring-down's rise); an inner-race
        # pass is short (f_bpi is 1.5 f_bpo), so there that delay is a larger share of it
        late = 0.01 if not loaded_only else max(0.01, st.event_late_s * f_pass_hz)
        first = _peak_in(tsa, pe - late, pe + inside)
        second = _peak_in(tsa, px - inside, px + late)
        if first == second:
            second = None
    else:
        peaks, props = ss.find_peaks(np.concatenate([tsa, tsa]), prominence=0.0)
        peaks = peaks % bins
        order = np.argsort(-props["prominences"])
        first = peaks[order[0]]
        second = None
        min_sep = int(st.min_event_separation * bins)
        for k in order[1:]:
            d = abs(int(peaks[k]) - int(first)) % bins
            if min(d, bins - d) >= min_sep:
                second = peaks[k]
                break
    p1 = circular_peak(tsa, int(first)) / bins
    if second is None:
        p2 = (p1 + 0.5) % 1.0
        separation = 0.0
    else:
        p2 = circular_peak(tsa, int(second)) / bins
        base = float(np.min(tsa))
        separation = min(1.0, float((tsa[second] - base) / max(tsa[first] - base, 1e-300)))
    # A is the earlier of the two in phase; the search considers both assignments
    pa, pb = sorted((p1 % 1.0, p2 % 1.0))
    t = np.arange(env.size) / sample_rate_hz
    n_full = int(np.floor(cycles[-1] - cycles[0]))
    half_win = 0.5 * min(pb - pa, 1.0 - (pb - pa)) * st.event_window_fraction
    bases = np.ceil(cycles[0]) + np.arange(max(n_full - 1, 0))
    onsets, peaks = _onsets(env, cycles, t, bases[:, None] + np.array([pa, pb]), half_win,
                            st.onset_level, sample_rate_hz)
    ta, tb = onsets[:, 0], onsets[:, 1]
    if loaded_only and bases.size:
        strong = np.max(np.where(np.isfinite(peaks), peaks, -np.inf), axis=1)
        seen = strong[np.isfinite(strong)]
        ref = (float(np.percentile(seen, 100.0 * st.loaded_pass_quantile)) if seen.size
               else np.inf)
        quiet = ~(strong >= st.loaded_pass_level * ref)
        ta, tb = np.where(quiet, np.nan, ta), np.where(quiet, np.nan, tb)
    periods = []
    ok = np.isfinite(ta) & np.isfinite(tb)
    period = np.median(np.diff(ta[np.isfinite(ta)])) if np.isfinite(ta).sum() > 2 else (
        1.0 / f_pass_hz)
    for i in range(ta.size - 1):
        if np.isfinite(ta[i]) and np.isfinite(ta[i + 1]):
            periods.append(ta[i + 1] - ta[i])
    if loaded_only and bases.size:
        # timed passes come in runs, one per shaft revolution: each pass's own period is
        # read from the track, not from its neighbours (which may not be timed)
        per_pass = np.interp(bases + 1.0, cycles, t) - np.interp(bases, cycles, t)
        period = float(np.median(per_pass))
        periods = list(per_pass[ok])
    if ok.sum() >= 3 and len(periods) >= 2:
        local = (np.asarray(periods) if loaded_only else
                 np.interp(np.flatnonzero(ok), np.arange(len(periods)), periods))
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


def _onsets(env, cycles, t, centers, half_win, onset_level, fs):
    """Onset time of the envelope maximum in the window of ``half_win`` passes either side
    of each center (pass count), shape of ``centers``: the first crossing of
    ``onset_level`` of the way from the minimum before the maximum to the maximum,
    interpolated between samples; NaN where a window holds fewer than 3 samples. Returns
    ``(onsets, maxima)``, the envelope maximum of each window beside its onset.

    All windows at once: each is a row of a padded matrix of envelope samples."""
    flat = centers.ravel()
    # one search per window, of its two ends together: where tracking glitches make the
    # pass count step back, numpy's search of several keys depends on how they are
    # grouped, and this is the grouping that defines the windows
    ends = np.array([np.searchsorted(cycles, (c - half_win, c + half_win)) for c in flat],
                    dtype=np.int64).reshape(-1, 2)
    i0, i1 = ends[:, 0], ends[:, 1]
    width = i1 - i0
    out = np.full(flat.size, np.nan)
    top = np.full(flat.size, np.nan)
    rows = np.flatnonzero(width >= 3)
    if rows.size:
        col = np.arange(int(width[rows].max()))
        inside = col < width[rows, None]
        seg = env[np.minimum(i0[rows, None] + col, env.size - 1)]
        j = np.argmax(np.where(inside, seg, -np.inf), axis=1)
        r = np.arange(rows.size)
        before = col <= j[:, None]
        thr = onset_level * (seg[r, j] + np.min(np.where(before, seg, np.inf), axis=1))
        k = np.argmax((seg >= thr[:, None]) & before, axis=1)
        first = i0[rows]
        prev = seg[r, np.maximum(k - 1, 0)]
        frac = (thr - prev) / np.maximum(seg[r, k] - prev, 1e-300)
        out[rows] = np.where(k == 0, t[first], t[first + k] - (1.0 - frac) / fs)
        top[rows] = seg[r, j]
    return out.reshape(centers.shape), top.reshape(centers.shape)


def _mean_phase(times, t, cycles, default: float) -> float:
    """Circular mean pass phase of event times (``default`` when none was timed)."""
    ok = np.isfinite(times)
    if not ok.any():
        return default
    z = np.mean(np.exp(2j * np.pi * np.interp(times[ok], t, cycles)))
    return float(np.angle(z) / (2 * np.pi)) % 1.0


def settled_start(channels, fs: float, band, f_pass_hz: float, *,
                  settings: EstimatorSettings = DEFAULT_SETTINGS) -> int:
    """First sample after any start-up transient (a simulator that starts from rest, a
    run-up).

    At least ``min_skip_s`` (or ``min_skip_fraction`` of a short record) is dropped; more
    while the mode-band level, averaged over one period ``1 / f_pass_hz`` (a ball pass; a
    shaft revolution for an inner-race fault, whose level the load zone modulates),
    exceeds ``transient_level`` times its median, within ``max_skip_fraction`` of the
    record. The envelope here is of the whole record, transient included; the analysis
    filters the settled part afresh, so that no filter edge of the cut reaches into it."""
    st = settings
    n_total = len(next(x for x in channels if x is not None))
    minimum = int(min(st.min_skip_s * fs, st.min_skip_fraction * n_total))
    _, env = combined_envelope(channels, fs, band)
    w = max(1, int(fs / f_pass_hz))
    n = env.size // w
    if n < 6:
        return minimum
    level = env[:n * w].reshape(n, w).mean(axis=1)
    searched = math.floor(n * st.max_skip_fraction + 1e-9)  # n // 3 for the default
    high = np.flatnonzero(level[:searched]
                          > st.transient_level * np.median(level))
    return max(minimum, int((high[-1] + 1) * w) if high.size else 0)
