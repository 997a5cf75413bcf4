"""Analysis by synthesis for the estimator: features of a record, and of simulated ones.

:func:`measure` turns a record into the features the candidates are compared on (event
timing, mode-band spectra, ring-down spectra after the entry and the exit); a
:class:`Synthesizer` simulates candidate defects at the measured operating point with the
batch simulator and measures them the same way; :func:`compare` scores the difference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..dsp import welch_spectrum
from ..model.defect import SquareDefect
from ..model.dynamics import simulate_batch
from ..model.params import Case
from . import events as ev


@dataclass(frozen=True)
class Features:
    """Measured or synthesized features, on the common analysis grid."""

    timing: ev.EventTiming
    band_psd: list  # per channel: PSD in the band, or None
    entry_spec: list  # per channel: ring-down spectrum after the entry event
    exit_spec: list
    window_s: float  # ring-down window length (the synthetic records reuse the measured one)
    #: entry-to-exit gap (fraction of a pass) under this assignment of the events, or None
    #: where the timing is not to be trusted (merged or lost events)
    gap_target: float | None = None

    def mirrored(self) -> Features:
        """The same features with the other detected event taken as the entry."""
        return replace(self, entry_spec=self.exit_spec, exit_spec=self.entry_spec,
                       gap_target=None if self.gap_target is None else 1 - self.gap_target)


def measure(channels, fs, band, timing_ref_hz, *, window_s=None,
            align_to: Features | None = None,
            edges: tuple[float, float, float] | None = None) -> Features:
    """Features of a record; ``window_s`` (ring-down window) defaults from its timing.

    ``edges = (t_entry_s, extent_passes, reach_passes)`` gives a synthetic record's
    geometry: a ball at the entry edge at ``t_entry_s`` (mod a pass), the exit edge
    ``extent_passes`` later; each event is then sought within ``reach_passes`` inside its
    edge (:func:`~spallkit.estimator.events.time_events`).

    With ``align_to`` (the measured features), the ring-down spectra are taken where this
    record's synchronous average puts the measured events A and B, after the circular shift
    that best matches the two averages (:func:`tsa_shift`), instead of at this record's own
    detected events: detection can pick another beat of a ringing event as a candidate
    changes by a fraction of a degree, which made the scores jump."""
    filtered, env = ev.combined_envelope(channels, fs, band)
    cycles = ev.track_passes(env, fs, timing_ref_hz)
    edges_phase = None
    if edges is not None:
        t_entry, extent_passes, reach = edges
        t_mid = t_entry + np.floor(0.5 * env.size / fs * timing_ref_hz) / timing_ref_hz
        pe = float(np.interp(t_mid, np.arange(env.size) / fs, cycles)) % 1.0
        edges_phase = (pe, (pe + extent_passes) % 1.0, reach)
    tm = ev.time_events(env, fs, timing_ref_hz, cycles=cycles, edges_phase=edges_phase)
    gap = tm.gap_fraction
    if window_s is None:
        window_s = min(2.0e-3, 0.8 * min(gap, 1.0 - gap) * tm.pass_period_s)
    n_fft = 1 << int(math.ceil(math.log2(max(64, 4 * window_s * fs))))
    times_a, times_b = tm.times_a_s, tm.times_b_s
    if align_to is not None:
        _, shift = tsa_shift(align_to.timing.tsa, tm.tsa)
        t = np.arange(env.size) / fs
        passes = np.arange(np.ceil(cycles[0]), np.floor(cycles[-1]) - 1.0)
        times_a, times_b = (np.interp(passes + (ph - shift) % 1.0, cycles, t)
                            for ph in (align_to.timing.phase_a, align_to.timing.phase_b))
    freq, spec_a = ev.event_spectra(filtered, times_a, fs, window_s, n_fft)
    _, spec_b = ev.event_spectra(filtered, times_b, fs, window_s, n_fft)
    inband = (freq >= band[0]) & (freq <= band[1])
    spec_a = [None if s is None else s[inband] for s in spec_a]
    spec_b = [None if s is None else s[inband] for s in spec_b]
    psd = []
    for x in channels:
        if x is None:
            psd.append(None)
            continue
        sp = welch_spectrum(np.asarray(x) - np.mean(x), sample_rate_hz=fs,
                            resolution_hz=max(128.0, 8.0 * fs / max(len(x), 1)),
                            detrend=False)  # the band starts far above 128 Hz
        keep = (sp.frequency_hz >= band[0]) & (sp.frequency_hz <= band[1])
        psd.append((sp.frequency_hz[keep], sp.psd[keep]))
    # event A taken as the entry; Features.mirrored() gives the other assignment
    return Features(tm, psd, spec_a, spec_b, window_s, gap_target=gap)


def log_distance(measured: np.ndarray, model: np.ndarray) -> float:
    """Mean squared natural-log difference after the best fit ``a model + b`` (a, b >= 0):
    the scale absorbs the unknown level, ``b`` a white-noise floor."""
    from scipy.optimize import nnls

    m = np.maximum(measured, 1e-300)
    w = 1.0 / m  # relative residuals
    design = np.column_stack([model * w, w])
    coef, _ = nnls(design, np.ones_like(m))
    fit = np.maximum(design @ coef / w, 1e-300)
    return float(np.mean(np.log(m / fit) ** 2))


def compare(meas: Features, syn: Features) -> tuple[float, dict]:
    parts = {}
    for ch, name in ((0, "x"), (1, "y")):
        if meas.band_psd[ch] is None:
            continue
        fm, pm = meas.band_psd[ch]
        fs_, ps = syn.band_psd[ch]
        parts[f"psd_{name}"] = log_distance(pm, np.interp(fm, fs_, ps))
        if meas.entry_spec[ch] is None:  # events not timed reliably: spectra only
            continue
        both_m = np.concatenate([meas.entry_spec[ch], meas.exit_spec[ch]])
        both_s = np.concatenate([syn.entry_spec[ch], syn.exit_spec[ch]])
        if both_m.size == both_s.size:
            parts[f"events_{name}"] = log_distance(both_m, both_s)
    return float(np.mean(list(parts.values()))), parts


def band_peak(freq_psd) -> float:
    f, p = freq_psd
    return float(f[np.argmax(p)])


def _entry_is_a(tm: ev.EventTiming, phase_entry_s: float, pass_period_s: float) -> bool:
    """In a synthetic record (no slip, ball 1 at 0 at t = 0), is event family A the entry?
    The entry is the event that follows a ball's arrival at the entry edge most closely."""
    def lag(times):
        t = times[np.isfinite(times)]
        if t.size == 0:  # no event timed (they merged): no evidence either way
            return math.inf
        return float(np.median(np.mod(t - phase_entry_s, pass_period_s)))
    return lag(tm.times_a_s) <= lag(tm.times_b_s)


#: Settling time before a synthetic record's steady state is taken: the start-up transient
#: of the support modes (~0.03 s) has died out by then.
SETTLE_S = 0.04
#: Length of the tiled synthetic records (rounded to a power of two samples, for the FFTs).
TILE_S = 0.25
#: How far inside its geometric edge a synthetic event is sought, deg of cage travel:
#: balls de- and restress a few degrees inside the edges, up to ~7 deg where they sink
#: gradually into a large defect.
EVENT_REACH_DEG = 10.0
#: Tolerance of the synthetic integrations (scores agree with rtol 5e-7 to ~1 %).
SYNTH_RTOL = 1e-5


class Synthesizer:
    """Simulates candidate defects like the record: same sample rate, channels and band; no
    slip (its features are averages, which slip does not move).

    Without slip the steady response is periodic in the ball pass (ball ``j + 1`` takes the
    place of ball ``j``), so each candidate is integrated for ``SETTLE_S`` plus one pass at
    ``M`` samples per pass (``M = round(fs / f_bpo)``), and that pass is tiled into a
    ``TILE_S`` record. This costs a tenth of simulating the whole record and gives the same
    features. The tiled record is analysed as if sampled at ``fs``: a frequency scale error
    of at most ``1 / (2 M)`` (0.1 % at 32 kHz), well inside the spectral resolution.
    """

    def __init__(self, case: Case, *, sample_rate_hz: float, band, channels,
                 center_deg: float, f_bpo_hz: float, f_cage_hz: float,
                 window_s: float, reference: Features | None = None) -> None:
        self.base = replace(case, operating=replace(case.operating, slip_percent=0.0))
        self.fs, self.band = sample_rate_hz, band
        self.present = [x is not None for x in channels]
        self.center_deg, self.f_bpo, self.f_cage = center_deg, f_bpo_hz, f_cage_hz
        self.window_s = window_s
        #: the measured features: ring-down spectra are then read at its event phases
        #: (aligned mode, see :func:`measure`) and compared with it as they stand
        self.reference = reference
        self.samples_per_pass = max(8, int(round(sample_rate_hz / f_bpo_hz)))
        # the tiled records are read at fs: their pass rate is then fs / M, not f_bpo
        self.f_pass_read = sample_rate_hz / self.samples_per_pass
        self.settle_passes = int(math.ceil(SETTLE_S * f_bpo_hz))
        self.n_tile = 1 << int(round(math.log2(TILE_S * sample_rate_hz)))
        self.runs = 0

    def records(self, extents_deg, depths_m) -> list:
        """The record's channels of each candidate's tiled steady pass, or None where the
        simulation failed. Sample 0 is at a whole number of passes after t = 0."""
        cases = [self.base.with_defect(SquareDefect(math.radians(e), d,
                                                    math.radians(self.center_deg)))
                 for e, d in zip(extents_deg, depths_m, strict=True)]
        self.runs += len(cases)
        m, q = self.samples_per_pass, self.settle_passes
        fs_sim = m * self.f_bpo
        res = simulate_batch(cases, duration_s=(q + 1) / self.f_bpo + 0.5 / fs_sim,
                             sample_rate_hz=fs_sim, rtol=SYNTH_RTOL)
        out = []
        for r in res:
            if not r.success or r.sensor_acceleration.shape[0] < (q + 1) * m:
                out.append(None)
                continue
            one = r.sensor_acceleration[q * m:(q + 1) * m]
            a = np.tile(one, (self.n_tile // m + 1, 1))[:self.n_tile]
            out.append([a[:, i] if self.present[i] else None for i in range(2)])
        return out

    def tsa(self, extents_deg, depths_m) -> list:
        """Synchronous envelope averages of the candidates (``None`` on failure)."""
        out = []
        for chans in self.records(extents_deg, depths_m):
            if chans is None:
                out.append(None)
                continue
            _, env = ev.combined_envelope(chans, self.fs, self.band)
            out.append(ev.time_events(env, self.fs, self.f_pass_read).tsa)
        return out

    def run(self, extents_deg, depths_m) -> list:
        """``[(features, entry-exit gap fraction) or None]`` for each candidate: features
        with the entry first, or in aligned mode in the reference's order."""
        records = self.records(extents_deg, depths_m)
        out = []
        spacing = self.base.bearing.ball_spacing_rad
        for e, chans in zip(extents_deg, records, strict=True):
            if chans is None:
                out.append(None)
                continue
            # a ball reaches the entry edge when w_c t = phi_f - extent / 2 (mod s), here in
            # the read time scale
            edge = math.radians(self.center_deg - 0.5 * e) % spacing
            t_edge = edge / (2 * math.pi * self.f_cage) * self.f_bpo / self.f_pass_read
            s_deg = math.degrees(spacing)
            syn = measure(chans, self.fs, self.band, self.f_pass_read,
                          window_s=self.window_s, align_to=self.reference,
                          edges=(t_edge, e / s_deg, EVENT_REACH_DEG / s_deg))
            entry_first = _entry_is_a(syn.timing, t_edge, 1.0 / self.f_pass_read)
            if not entry_first and self.reference is None:
                syn = syn.mirrored()
            gap = syn.timing.gap_fraction if entry_first else 1 - syn.timing.gap_fraction
            out.append((syn, gap))
        return out


def tsa_shift(measured: np.ndarray, synthetic: np.ndarray, *, blur: float = 0.008
              ) -> tuple[float, float]:
    """``(1 - max circular correlation, shift)`` of two synchronous envelope averages (log
    scale); ``measured(phase + shift) ~ synthetic(phase)``, shift in passes, sub-bin.

    The synthetic one (no slip) is blurred by a Gaussian of ``blur`` of a pass, the smear
    that slip and tracking jitter give the measured one; the best circular shift absorbs the
    arbitrary phase reference of each track.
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
    y0, y1, y2 = corr[(i - 1) % n], corr[i], corr[(i + 1) % n]
    den = y0 - 2 * y1 + y2
    frac = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return float(1.0 - y1), float(((i + frac) / n) % 1.0)


def tsa_distance(measured: np.ndarray, synthetic: np.ndarray, *, blur: float = 0.008) -> float:
    """``1 - max`` circular correlation of two synchronous envelope averages
    (:func:`tsa_shift`)."""
    return tsa_shift(measured, synthetic, blur=blur)[0]
