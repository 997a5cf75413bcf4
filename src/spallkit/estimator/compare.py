"""Features of a record, measured or synthetic, and the score of one against the other.

The features (Section 3.4 and Fig. 5 of the paper; the third feature of the estimator):

* the event timing of Stage 1 (:class:`~spallkit.estimator.stage1.EventTiming`);
* the averaged spectrum of each channel in the rigid-body mode band (Fig. 5);
* the spectrum of the ring-down after each event, entry and exit separately: an event rings
  at the modes of the configuration it leaves behind (Fig. 3b, d), so the entry rings lower
  in y than the exit, and both depend on the number of balls in the defect.

The score is a mean squared log-spectral residual after fitting the unknown level and a
white-noise floor (:func:`log_distance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from ..signal import circular_peak, combined_envelope, welch_spectrum
from ._nnls import log_distances_kernel
from .settings import DEFAULT_SETTINGS, EstimatorSettings
from .stage1 import (
    EventTiming,
    Stage1Result,
    tile_to,
    tiled_envelope,
    time_events,
    track_passes,
)


@dataclass(frozen=True)
class Features:
    """Measured or synthesized features, on the common analysis grid."""

    timing: EventTiming
    band_psd: list  # per channel: (frequency_hz, PSD) in the band, or None
    entry_spec: list  # per channel: ring-down spectrum after the entry event, or None
    exit_spec: list
    window_s: float  # ring-down window length (the synthetic records reuse the measured one)
    #: entry-to-exit gap (fraction of a pass) under this assignment of the events, or None
    #: where the timing is not to be trusted (merged or lost events)
    gap_target: float | None = None
    #: frequencies (Hz) of the ring-down spectra's bins
    event_freq_hz: np.ndarray | None = None
    #: a synthetic record seen through a transfer path: the same spectra of the outer ring
    #: before the path (at the same event times), which a frequency warp reads
    ring: Features | None = None

    def mirrored(self) -> Features:
        """The same features with the other detected event taken as the entry."""
        return replace(self, entry_spec=self.exit_spec, exit_spec=self.entry_spec,
                       gap_target=None if self.gap_target is None else 1 - self.gap_target,
                       ring=None if self.ring is None else self.ring.mirrored())

    def warped(self, scale: float) -> Features:
        """The spectral features of an assembly whose every frequency is ``scale`` times
        this one's: the spectra read at ``f / scale`` (the damping ratios, and so the
        shapes on a log-frequency axis, stay; the timing is kinematic and stays too).

        Scaling all masses by ``1 / scale^2`` at fixed stiffness does exactly this to the
        linearised modes (Eq. 22); it is the main effect of an assembly known only to a
        factor, which is why self-calibration fits it jointly with the defect.

        Features seen through a transfer path (``ring`` set) keep the path where it is:
        only the outer ring's part scales, so each spectrum is multiplied by the ring's own
        ``S_ring(f / scale) / S_ring(f)`` (:func:`warp_spectrum`). Both spectra come from one
        analysis window, whose blur (128 Hz bins, ms ring-down windows) is far wider than a
        lightly damped housing mode: dividing by the path's sharp ``|T(f / scale)|^2``
        instead would cut a notch and raise a spike at every housing mode."""
        ring = self.ring
        psd = [None if b is None else (b[0], warp_spectrum(
            b[0], b[1], None if ring is None else ring.band_psd[ch][1], scale))
               for ch, b in enumerate(self.band_psd)]
        f = self.event_freq_hz

        def events(own, rings):
            return [None if s is None or f is None else warp_spectrum(
                f, s, None if ring is None else rings[ch], scale)
                    for ch, s in enumerate(own)]

        return replace(self, band_psd=psd,
                       entry_spec=events(self.entry_spec, None if ring is None
                                         else ring.entry_spec),
                       exit_spec=events(self.exit_spec, None if ring is None
                                        else ring.exit_spec),
                       ring=None)

    def band_peaks(self) -> dict:
        """Frequency of the mode-band PSD maximum of each present channel, Hz."""
        return {f"peak_{n}_hz": band_peak(self.band_psd[i])
                for i, n in ((0, "ax"), (1, "ay")) if self.band_psd[i] is not None}


def warp_spectrum(frequency_hz: np.ndarray, power: np.ndarray, ring: np.ndarray | None,
                  scale) -> np.ndarray:
    """``power`` of an assembly warped to ``scale`` times its frequencies (``scale``
    scalar, or ``(B,)`` for rows ``(B, n)``): read at ``f / scale``, or, seen through a
    transfer path (``ring``: the outer ring's own spectrum), times
    ``S_ring(f / scale) / S_ring(f)``, 1 where the ring's spectrum is zero (nothing of
    it to move)."""
    f = np.asarray(frequency_hz, dtype=float)
    a = np.asarray(scale, dtype=float)
    q = np.asarray(power if ring is None else ring, dtype=float)
    shifted = (np.interp(f / a, f, q) if a.ndim == 0 else np.interp(
        (f[None, :] / a[:, None]).ravel(), f, q).reshape(a.size, f.size))
    if ring is None:
        return shifted
    factor = np.divide(shifted, q, out=np.ones_like(shifted), where=q > 0)
    return (power if a.ndim == 0 else power[None, :]) * factor


@lru_cache(maxsize=16)
def _hann(n: int) -> np.ndarray:
    """``np.hanning(n)`` (symmetric), computed once per length (read-only: shared)."""
    w = np.hanning(n)
    w.setflags(write=False)
    return w


def event_spectra(filtered, times_s: np.ndarray, sample_rate_hz: float, window_s: float,
                  n_fft: int):
    """Mean power spectrum of the band-passed signal in a window starting at each event,
    per channel: what each event rings at (the modes of the configuration the event
    leaves behind, Section 3.4). Returns ``(freq, [spectrum or None per channel])``."""
    n_win = max(16, int(round(window_s * sample_rate_hz)))
    w = _hann(n_win)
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


def _features(channels, filtered, env, cycles, tm: EventTiming, fs, band, window_s,
              align_to: Features | None, settings: EstimatorSettings,
              loaded_only: bool = False, ring=None) -> Features:
    gap = tm.gap_fraction
    if window_s is None:
        window_s = min(settings.ring_window_max_s,
                       settings.ring_window_fraction * min(gap, 1.0 - gap) * tm.pass_period_s)
    n_fft = 1 << int(math.ceil(math.log2(max(64, 4 * window_s * fs))))
    times_a, times_b = tm.times_a_s, tm.times_b_s
    if align_to is not None:
        _, shift = tsa_shift(align_to.timing.tsa, tm.tsa, blur=settings.tsa_blur)
        t = np.arange(env.size) / fs
        passes = np.arange(np.ceil(cycles[0]), np.floor(cycles[-1]) - 1.0)
        if loaded_only:  # the passes this record's timing kept (time_events' grid)
            timed = np.isfinite(tm.times_a_s) & np.isfinite(tm.times_b_s)
            n = min(passes.size, timed.size)
            passes = passes[:n][timed[:n]]
        times_a, times_b = (np.interp(passes + (ph - shift) % 1.0, cycles, t)
                            for ph in (align_to.timing.phase_a, align_to.timing.phase_b))

    def spectra(channels, filtered) -> Features:
        freq, spec_a = event_spectra(filtered, times_a, fs, window_s, n_fft)
        _, spec_b = event_spectra(filtered, times_b, fs, window_s, n_fft)
        inband = (freq >= band[0]) & (freq <= band[1])
        psd = []
        for x in channels:
            if x is None:
                psd.append(None)
                continue
            sp = welch_spectrum(np.asarray(x) - np.mean(x), sample_rate_hz=fs,
                                resolution_hz=max(settings.psd_resolution_hz,
                                                  8.0 * fs / max(len(x), 1)),
                                detrend=False)  # the band starts far above the segment rate
            keep = (sp.frequency_hz >= band[0]) & (sp.frequency_hz <= band[1])
            psd.append((sp.frequency_hz[keep], sp.psd[keep]))
        # event A taken as the entry; Features.mirrored() gives the other assignment
        return Features(tm, psd, [None if s is None else s[inband] for s in spec_a],
                        [None if s is None else s[inband] for s in spec_b], window_s,
                        gap_target=gap, event_freq_hz=freq[inband])

    out = spectra(channels, filtered)
    # the ring before its path, read at the same events (what a frequency warp moves)
    return out if ring is None else replace(out, ring=spectra(*ring))


def measure_record(stage1: Stage1Result, *,
                   settings: EstimatorSettings = DEFAULT_SETTINGS) -> Features:
    """Features of the measured record, from what Stage 1 already computed (its band-passed
    channels, envelope, pass tracking and timing)."""
    return _features(stage1.channels, stage1.filtered, stage1.envelope, stage1.cycles,
                     stage1.timing, stage1.sample_rate_hz, stage1.band_hz, None, None,
                     settings)


def measure(channels, fs, band, timing_ref_hz, *, window_s=None,
            align_to: Features | None = None,
            edges: tuple[float, float, float] | None = None,
            tile: int | None = None,
            tracking_width: float | None = None, loaded_only: bool = False,
            steady: bool = False, ring=None,
            settings: EstimatorSettings = DEFAULT_SETTINGS) -> Features:
    """Features of a record given as channels; ``window_s`` (ring-down window) defaults
    from its timing.

    With ``tile``, the channels are one pass of a periodic record (``timing_ref_hz`` is
    then ``fs`` over its length), and the features are those of ``tile`` samples of its
    endless repetition: filtered and tracked as a periodic steady state
    (:func:`~spallkit.estimator.stage1.tiled_envelope`), with no filter edges.

    ``edges = (t_entry_s, extent_passes, reach_passes)`` gives a synthetic record's
    geometry: a ball at the entry edge at ``t_entry_s`` (mod a pass), the exit edge
    ``extent_passes`` later; each event is then sought within ``reach_passes`` inside its
    edge (:func:`~spallkit.estimator.stage1.time_events`).

    With ``align_to`` (the measured features), the ring-down spectra are taken where this
    record's synchronous average puts the measured events A and B, after the circular
    shift that best matches the two averages (:func:`tsa_shift`), instead of at this
    record's own detected events: detection can pick another beat of a ringing event as a
    candidate changes by a fraction of a degree, which made the scores jump.

    ``tracking_width`` and ``loaded_only`` are those of
    :func:`~spallkit.estimator.stage1.track_passes` and
    :func:`~spallkit.estimator.stage1.time_events` (an inner-race record); the ring-downs
    are then read in the timed passes alone. ``steady``: the record's passes come exactly
    at ``timing_ref_hz`` (a synthetic record without slip), so they are counted, not
    tracked (tracking a short record's passes drifts at its ends).

    ``ring``: the same record's channels before a transfer path (a synthetic record seen
    through one); their spectra, at the same events, go to the features' ``ring``."""
    if tile is None:
        filtered, env = combined_envelope(channels, fs, band)
        cycles = (np.arange(env.size) * (timing_ref_hz / fs) if steady else
                  track_passes(env, fs, timing_ref_hz, width=tracking_width,
                               settings=settings))
    else:
        channels, filtered, env, cycles = tiled_envelope(channels, fs, band, tile,
                                                         settings=settings)
    if ring is not None:  # the ring's channels band-passed (and tiled) as these were
        ring_filtered, _ = combined_envelope(ring, fs, band, periodic=tile is not None)
        ring = ((ring, ring_filtered) if tile is None else
                ([tile_to(x, tile) for x in ring], [tile_to(x, tile) for x in ring_filtered]))
    edges_phase = None
    if edges is not None:
        t_entry, extent_passes, reach = edges
        t_mid = t_entry + np.floor(0.5 * env.size / fs * timing_ref_hz) / timing_ref_hz
        pe = float(np.interp(t_mid, np.arange(env.size) / fs, cycles)) % 1.0
        edges_phase = (pe, (pe + extent_passes) % 1.0, reach)
    tm = time_events(env, fs, timing_ref_hz, cycles=cycles, edges_phase=edges_phase,
                     loaded_only=loaded_only, settings=settings)
    return _features(channels, filtered, env, cycles, tm, fs, band, window_s, align_to,
                     settings, loaded_only, ring)


def log_distance(measured: np.ndarray, model: np.ndarray,
                 background: np.ndarray | None = None) -> float:
    """Mean squared natural-log difference after the best fit
    ``a model + b + c background`` (a, b, c >= 0): the scale absorbs the unknown level,
    ``b`` a white-noise floor and ``c`` a stationary background of known shape (the
    machine's response to roughness); non-negative least squares on relative residuals
    (Lawson and Hanson 1974; :func:`log_distances` does many at once).

    Examples
    --------
    >>> m = np.array([1.0, 4.0, 2.0])
    >>> log_distance(m, 3.0 * m) < 1e-12  # a scale is free
    True
    """
    bg = None if background is None else np.asarray(background)[None]
    return float(log_distances(measured, np.asarray(model)[None], bg)[0])


def log_distances(measured: np.ndarray, models: np.ndarray,
                  backgrounds: np.ndarray | None = None) -> np.ndarray:
    """:func:`log_distance` of one measured spectrum, shape ``(n,)``, against each row of
    ``models``, shape ``(B, n)``, each with its row of ``backgrounds`` (or none): the
    compiled kernel of :mod:`spallkit.estimator._nnls` (exact NNLS of two or three
    columns by their active sets)."""
    measured = np.ascontiguousarray(measured, dtype=float)
    models = np.ascontiguousarray(models, dtype=float)
    n = measured.size
    bgs = (np.zeros((0, n)) if backgrounds is None
           else np.ascontiguousarray(backgrounds, dtype=float))
    # the compiled kernel does not check bounds: shapes are checked here
    if measured.ndim != 1 or models.ndim != 2 or models.shape[1] != n or not (
            bgs.shape == models.shape or bgs.shape == (0, n)):
        raise ValueError(f"log_distances: measured {measured.shape}, models {models.shape} "
                         f"and backgrounds {bgs.shape} do not match: (n,), (B, n), (B, n)")
    out = log_distances_kernel(measured, models, bgs)
    # a broken spectrum explains nothing (the kernel would drop the column and fit the rest)
    bad = ~np.isfinite(models).all(axis=1)
    if bgs.shape[0]:
        bad |= ~np.isfinite(bgs).all(axis=1)
    out[bad] = np.inf
    return out


def compare(meas: Features, syn: Features, background: dict | None = None
            ) -> tuple[float, dict]:
    """``(score, parts)``: the mean of the log distances of the mode-band PSD and of the
    ring-down spectra (entry and exit together) of each channel the record has. Ring-downs
    are left out where the record's events were not timed reliably.

    ``background`` maps a channel to the shapes ``(band, events)`` of a stationary
    background on the measured grids (:meth:`ForwardModel.background`), fitted with a free
    non-negative level alongside each candidate."""
    return compare_many(meas, [syn], [background])[0]


def compare_many(meas: Features, syns: list[Features], backgrounds: list[dict | None]
                 ) -> list[tuple[float, dict]]:
    """:func:`compare` of the record against each of ``syns`` (with its background), the
    fits of each part done together (:func:`log_distances`)."""
    if len(backgrounds) != len(syns):
        raise ValueError(f"compare_many: {len(backgrounds)} backgrounds for {len(syns)} "
                         "candidates; give one (or None) per candidate")
    parts: list[dict] = [{} for _ in syns]
    for ch, name in ((0, "x"), (1, "y")):
        if meas.band_psd[ch] is None:
            continue
        fm, pm = meas.band_psd[ch]
        _score_part(parts, f"psd_{name}", pm, list(range(len(syns))),
                    [np.interp(fm, s.band_psd[ch][0], s.band_psd[ch][1]) for s in syns],
                    [None if b is None else b[ch][0] for b in backgrounds])
        if meas.entry_spec[ch] is None:
            continue
        both_m = np.concatenate([meas.entry_spec[ch], meas.exit_spec[ch]])
        rows, models, bgs = [], [], []
        for r, (s, b) in enumerate(zip(syns, backgrounds, strict=True)):
            both_s = np.concatenate([s.entry_spec[ch], s.exit_spec[ch]])
            if both_s.size == both_m.size:
                rows.append(r)
                models.append(both_s)
                bgs.append(None if b is None else np.tile(b[ch][1], 2))
        _score_part(parts, f"events_{name}", both_m, rows, models, bgs)
    return [(float(np.mean(list(p.values()))), p) for p in parts]


def compare_scaled(meas: Features, syn: Features, scales: np.ndarray,
                   backgrounds: list[dict | None]) -> list[tuple[float, dict]]:
    """``compare_many(meas, [syn.warped(a) for a in scales], backgrounds)``, the same
    numbers, with each spectrum warped to all the scales in one interpolation (the
    self-calibration grid of every candidate)."""
    scales = np.asarray(scales, dtype=float)
    if len(backgrounds) != scales.size:
        raise ValueError(f"compare_scaled: {len(backgrounds)} backgrounds for "
                         f"{scales.size} scales; give one (or None) per scale")
    ring = syn.ring  # row i of each warp: as Features.warped warps to scales[i]
    parts: list[dict] = [{} for _ in scales]
    for ch, name in ((0, "x"), (1, "y")):
        if meas.band_psd[ch] is None:
            continue
        fm, pm = meas.band_psd[ch]
        f_syn = syn.band_psd[ch][0]
        _score_part(parts, f"psd_{name}", pm, list(range(scales.size)),
                    [np.interp(fm, f_syn, row) for row in warp_spectrum(
                        f_syn, syn.band_psd[ch][1], None if ring is None
                        else ring.band_psd[ch][1], scales)],
                    [None if b is None else b[ch][0] for b in backgrounds])
        if meas.entry_spec[ch] is None:
            continue
        both_m = np.concatenate([meas.entry_spec[ch], meas.exit_spec[ch]])
        f = syn.event_freq_hz
        both_s = np.concatenate([
            warp_spectrum(f, syn.entry_spec[ch], None if ring is None
                          else ring.entry_spec[ch], scales),
            warp_spectrum(f, syn.exit_spec[ch], None if ring is None
                          else ring.exit_spec[ch], scales)], axis=1)
        if both_s.shape[1] == both_m.size:
            _score_part(parts, f"events_{name}", both_m, list(range(scales.size)), both_s,
                        [None if b is None else np.tile(b[ch][1], 2) for b in backgrounds])
    return [(float(np.mean(list(p.values()))), p) for p in parts]


def _score_part(parts: list[dict], name: str, measured, rows, models, bgs) -> None:
    """``parts[r][name]``: the log distance of ``measured`` from each model row (with its
    background: one for every row or none)."""
    if not len(rows):
        return
    if any(b is None for b in bgs) and not all(b is None for b in bgs):
        raise ValueError(f"{name}: give a background for every candidate or none")
    bg = None if bgs[0] is None else np.array(bgs)
    for r, v in zip(rows, log_distances(measured, np.asarray(models), bg), strict=True):
        parts[r][name] = float(v)


def band_peak(freq_psd) -> float:
    """Frequency of the maximum of a ``(frequency_hz, psd)`` pair."""
    f, p = freq_psd
    return float(f[np.argmax(p)])


def tsa_shift(measured: np.ndarray, synthetic: np.ndarray, *,
              blur: float = DEFAULT_SETTINGS.tsa_blur) -> tuple[float, float]:
    """``(1 - max circular correlation, shift)`` of two synchronous envelope averages (log
    scale); ``measured(phase + shift) ~ synthetic(phase)``, shift in passes, sub-bin.

    The synthetic one (no slip) is blurred by a Gaussian of ``blur`` of a pass, the smear
    that slip and tracking jitter give the measured one; the best circular shift absorbs
    the arbitrary phase reference of each track.
    """
    n = measured.size
    k = np.fft.rfftfreq(n, 1.0 / n)
    blurred = np.fft.irfft(np.fft.rfft(synthetic) * np.exp(-0.5 * (2 * np.pi * k * blur) ** 2),
                           n)

    def norm(x):
        y = np.log1p(np.maximum(x, 0.0) / max(float(np.mean(x)), 1e-300))
        y = y - y.mean()
        return y / max(float(np.linalg.norm(y)), 1e-300)

    a, b = norm(measured), norm(blurred)
    corr = np.fft.irfft(np.fft.rfft(a) * np.conj(np.fft.rfft(b)), n)
    i = int(np.argmax(corr))
    return float(1.0 - corr[i]), float((circular_peak(corr, i) / n) % 1.0)


def tsa_distance(measured: np.ndarray, synthetic: np.ndarray, *,
                 blur: float = DEFAULT_SETTINGS.tsa_blur) -> float:
    """``1 - max`` circular correlation of two synchronous envelope averages
    (:func:`tsa_shift`)."""
    return tsa_shift(measured, synthetic, blur=blur)[0]
