"""The extended-defect size estimator (goes beyond the paper: Sections 1, 4.5 and 5).

Stage 1 (previous techniques, refs. 1 and 2; :mod:`spallkit.estimator.events`) confirms an
outer-race fault and measures the entry-exit timing as a fraction ``g`` of a ball pass, which fixes
the size modulo the ball spacing ``s``. Timing alone also leaves the mirror ambiguity (which of
the two events is the entry), so the candidates are ``g s + k s`` and ``(1 - g) s + k s``.

Stage 2 (the third feature, Sections 3.4 and 4.5) resolves both ambiguities by analysis by
synthesis: every candidate the bearing can carry is simulated with the batch simulator at
the measured operating point (one steady ball pass, tiled: :class:`~spallkit.estimator.synthesis.
Synthesizer`), its timing is matched to the measured one (which also removes the
detector's bias: events are seen a little inside the geometric edges, where the ball
actually de- and restresses), and its spectra are compared with the measured ones:

* the averaged spectrum of each channel in the rigid-body mode band (Fig. 5), and
* the spectrum of the ring-down after each event, entry and exit separately: an event rings
  at the modes of the configuration it leaves behind (Fig. 3b, d), so the entry rings lower
  in y than the exit, and both depend on the number of balls in the defect. A candidate's
  ring-downs are read where its synchronous average, aligned to the measured one, puts
  the measured events.

Where balls over the defect can reach its floor, the depth shapes the events, so several
depths are tried, each timed on its own; the best candidates are then polished in extent
and depth. Where the two events merge (within ``CLOSE_DEG``) or the second is lost, the
timing is not trusted: every branch is scanned instead.

Scores become a posterior over the candidates; its maximum is the confidence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.signal as ss

from ..errors import NoEquilibriumError
from ..model.bearing import characteristic_frequencies
from ..model.dynamics import simulate_batch
from ..model.modes import modal_analysis
from ..model.params import Case
from . import events as ev
from .recording import Signal, check_signal
from .search import (
    CLOSE_DEG,
    WEAK_SEPARATION,
    Candidate,
    best_of_groups,
    fine_scan,
    mode_bands,
    polish,
    propose,
    refine,
    scan_close,
    score_all,
    search_depth,
)
from .synthesis import Synthesizer, measure

#: Effective number of independent spectral values behind a score. A score ``S`` is a mean
#: squared log-spectral residual, i.e. a variance estimate, so the profile likelihood of a
#: candidate is ``S^(-n/2)``. Calibrated on a tuning stream of simulated cases
#: (``benchmarks/bench_estimate.py --tune``), never on the evaluation stream.
EFFECTIVE_POINTS = 8.0
#: A best score above this (RMS log residual ~0.7, a factor 2) means no candidate
#: reproduces the record: the model does not describe it well.
POOR_FIT = 0.5
#: Records sampled faster than this multiple of the analysis band's top are decimated
#: (zero-phase FIR) before analysis, so that the cost does not grow with the sample rate.
ANALYSIS_OVERSAMPLING = 2.5
#: Timing within this many degrees of 0 or of the ball spacing: entry and exit overlap.
DEGENERATE_DEG = 3.0
@dataclass(frozen=True)
class EstimateResult:
    """What :func:`estimate_defect` found. ``extent_deg`` is None when no fault is seen."""

    success: bool
    message: str
    fault: dict
    extent_deg: float | None = None
    extent_mm: float | None = None
    order: int | None = None
    family: str | None = None
    depth_um: float | None = None  # depth of the best candidate (assumed or searched)
    delta_t_s: float | None = None
    delta_t_std_s: float | None = None
    delta_t_events_s: float | None = None  # raw interval between the detected events
    confidence: float | None = None
    ambiguous: bool = False
    candidates: tuple[Candidate, ...] = ()
    timing: ev.EventTiming | None = None
    #: measured mode-band PSD per channel ``(frequency_hz, psd)`` or None, for plots
    spectra: tuple = ()
    analysis_start_s: float = 0.0

    def to_dict(self) -> dict:
        return {
            "success": self.success, "message": self.message, "extent_deg": self.extent_deg,
            "extent_mm": self.extent_mm, "order": self.order, "family": self.family,
            "depth_um": self.depth_um,
            "delta_t_s": self.delta_t_s, "delta_t_std_s": self.delta_t_std_s,
            "delta_t_events_s": self.delta_t_events_s,
            "confidence": self.confidence, "ambiguous": self.ambiguous, "fault": self.fault,
            "candidates": [c.to_dict() for c in self.candidates],
        }


def bearing_mode_range(case: Case) -> tuple[float, float]:
    """Lowest and highest frequency (Hz) of the bearing rigid-body modes ``x2, y2`` of the
    defect-free bearing over a ball pass (Section 3.4)."""
    f = modal_analysis(case.with_defect(None), cage_steps=36).frequency_hz(["x2", "y2"])
    return float(f.min()), float(f.max())


def mode_band(case: Case, sample_rate_hz: float, modes: tuple[float, float] | None = None
              ) -> tuple[float, float]:
    """Analysis band around the bearing modes (:func:`bearing_mode_range`): a quarter of
    their lowest to twice their highest frequency, below Nyquist and above ten ball passes."""
    f_min, f_max = bearing_mode_range(case) if modes is None else modes
    f_bpo = characteristic_frequencies(case.bearing, case.operating.shaft_speed_hz).bpfo_hz
    return max(0.25 * f_min, 10.0 * f_bpo), min(2.0 * f_max, 0.45 * sample_rate_hz)


def required_band_top(case: Case, modes: tuple[float, float] | None = None) -> float:
    """Highest frequency the record must resolve: the highest bearing mode with a 20 %
    margin (a defect lowers the y modes; the x modes rise a little)."""
    return 1.2 * (bearing_mode_range(case) if modes is None else modes)[1]


def settled_start(channels, fs: float, band, f_bpo_hz: float) -> int:
    """First sample after any start-up transient (simulators that start from rest, a run-up).

    At least 0.05 s (or a tenth of the record) is dropped; more while the mode-band level,
    averaged over one ball pass, exceeds twice its median, up to a third of the record."""
    minimum = int(min(0.05 * fs, 0.1 * len(next(x for x in channels if x is not None))))
    _, env = ev.combined_envelope(channels, fs, band)
    w = max(1, int(fs / f_bpo_hz))
    n = env.size // w
    if n < 6:
        return minimum
    level = env[:n * w].reshape(n, w).mean(axis=1)
    high = np.flatnonzero(level[: n // 3] > 2.0 * np.median(level))
    return max(minimum, int((high[-1] + 1) * w) if high.size else 0)


def estimate_defect(
    signal: Signal,
    case: Case,
    *,
    center_deg: float | None = None,
    depth_um: float | None = None,
    max_order: int | None = None,
) -> EstimateResult:
    """Estimate the extent of an outer-race defect from a housing acceleration record.

    Parameters
    ----------
    signal : Signal
        One or both channels, any sample rate (the mode band must lie below Nyquist).
    case : Case
        Bearing, assembly, damping and operating point (shaft speed, load); its ``defect``,
        if any, is ignored.
    center_deg : float, optional
        Defect centre; default the centre of the load zone, which lies in the direction of
        the load on the inner ring (270 deg for a downward load).
    depth_um : float, optional
        Defect depth; default deep enough that balls fully destress, except where balls
        over a large defect reach its floor, where the depth is searched (>= 30 um).
    max_order : int, optional
        Largest branch ``k`` to consider; default as many as the bearing can carry.

    Returns
    -------
    EstimateResult
        ``extent_deg`` is None when no outer-race fault is seen (``fault["detected"]``
        False); ``candidates`` lists every hypothesis, scored or ruled out with a reason.

    Raises
    ------
    SignalError
        For records unfit for analysis (checked before any work).
    """
    fs = signal.sample_rate_hz
    freqs = characteristic_frequencies(case.bearing, case.operating.shaft_speed_hz)
    s_deg = 360.0 / case.bearing.n_balls
    modes = bearing_mode_range(case)
    check_signal(signal, f_bpo_hz=freqs.bpfo_hz, band_top_hz=required_band_top(case, modes))
    band = mode_band(case, fs, modes)
    raw = [None if x is None else np.asarray(x, dtype=float) for x in signal.channels]
    q = int(fs // (ANALYSIS_OVERSAMPLING * band[1]))
    if q >= 2:  # all analysis is in the mode band: a faster rate only costs time
        raw = [None if x is None else ss.decimate(x, q, ftype="fir", zero_phase=True)
               for x in raw]
        fs /= q
        band = mode_band(case, fs, modes)
    skip = settled_start(raw, fs, band, freqs.bpfo_hz)
    channels = [None if x is None else x[skip:] for x in raw]
    filtered, env = ev.combined_envelope(channels, fs, band)
    fc = ev.fault_check(env, fs, f_bpo_hz=freqs.bpfo_hz, f_bpi_hz=freqs.bpfi_hz)
    fault = {"detected": fc.detected, "frequency_hz": fc.frequency_hz,
             "expected_hz": freqs.bpfo_hz, "prominence_db": fc.prominence_db,
             "bpfi_prominence_db": fc.bpfi_prominence_db}
    healthy_level = _healthy_band_rms(case, fs, band, tuple(x is not None for x in channels))
    level = max(float(np.std(f)) for f in filtered if f is not None)
    fault["band_rms_m_per_s2"] = level
    fault["healthy_band_rms_m_per_s2"] = healthy_level
    if fc.detected and level < 10.0 * healthy_level:
        fc = replace(fc, detected=False, message=(
            f"no outer-race fault: the mode-band level {level:.3g} m/s^2 is not 20 dB above "
            f"what the defect-free model predicts ({healthy_level:.3g} m/s^2)"))
        fault["detected"] = False
    if not fc.detected:
        return EstimateResult(success=True, message=fc.message, fault=fault)

    center = (math.degrees(case.operating.load_angle_rad) if center_deg is None
              else center_deg)
    try:
        return _stage_two(case, channels, fs, band, fc, fault, s_deg, freqs, skip, center,
                          depth_um, max_order)
    except NoEquilibriumError as exc:  # a physics dead end must not crash an analysis
        return EstimateResult(success=False, fault=fault, message=(
            f"an outer-race fault is present, but sizing stopped: {exc}"))


def _stage_two(case, channels, fs, band, fc, fault, s_deg, freqs, skip, center, depth_um,
               max_order) -> EstimateResult:
    """Candidates, analysis by synthesis and the posterior (see the module docstring)."""
    meas = measure(channels, fs, band, fc.frequency_hz)
    tm = meas.timing
    weak = tm.separation < WEAK_SEPARATION
    if weak:  # the second event is not seen: its times, and spectra there, mean nothing
        meas = replace(meas, entry_spec=[None, None], exit_spec=[None, None])
    g = tm.gap_fraction
    close = min(g, 1.0 - g) * s_deg < CLOSE_DEG or weak
    if close:  # merged peaks: the detected gap is no measure of the true one
        meas = replace(meas, gap_target=None)
    meas_mirror = meas.mirrored()
    # near g = 1/2 the two families have one extent but still differ in which event is the
    # entry, so both are always kept
    families = {"direct": g, "mirror": 1.0 - g}
    syn = Synthesizer(case, sample_rate_hz=fs, band=band, channels=channels,
                      center_deg=center, f_bpo_hz=freqs.bpfo_hz, f_cage_hz=freqs.cage_hz,
                      window_s=meas.window_s, reference=meas)
    fixed_depth = None if depth_um is None else depth_um * 1e-6
    if close:  # peaks merge: time the events by matching the whole synchronous average
        proposals = scan_close(syn, tm.tsa, g, s_deg, case, center, fixed_depth, max_order)
    else:
        proposals = propose(case, families, s_deg, center, fixed_depth, max_order)
    live = [c for c in proposals if c.feasible]
    dropped = [c for c in proposals if not c.feasible]
    if close:
        scored = best_of_groups(fine_scan(syn, live, meas, meas_mirror, case, center, s_deg),
                                key=lambda c: c.group[:2])
        if fixed_depth is None:  # where the defect floor can carry balls, depth matters
            scored = search_depth(syn, scored, case, center, meas, meas_mirror)
    else:
        live, out = refine(syn, live, families, s_deg, case, center, rounds=2)
        dropped += out
        scored = best_of_groups(score_all(syn, live, meas, meas_mirror))
    scored = polish(syn, scored, meas, meas_mirror, case, center, s_deg,
                     free_depth=fixed_depth is None)
    if not scored:
        return EstimateResult(success=False, fault=fault, timing=tm, message=(
            "an outer-race fault is present but no defect size the bearing can carry "
            "reproduces it; check the load and speed in the case file"))
    prob = posterior(np.array([c.score for c in scored]))
    scored = [replace(c, probability=float(p)) for c, p in zip(scored, prob, strict=True)]
    best = scored[int(np.argmax(prob))]
    conf = float(prob.max())
    notes = []

    def degenerate(c: Candidate) -> bool:
        m = c.extent_deg % s_deg
        return min(m, s_deg - m) < DEGENERATE_DEG

    if degenerate(best) or any(degenerate(c) and c.probability > 0.05 for c in scored) \
            or tm.separation < 0.05:
        notes.append("entry and exit events overlap (size near a multiple of the ball "
                     "spacing): the branch is uncertain")
    if best.score > POOR_FIT:
        notes.append(f"no candidate reproduces the record well (score {best.score:.2f}): "
                     "the model may not describe this machine")
    if tm.n_passes < 10:
        notes.append(f"only {tm.n_passes} ball passes: record longer signals")
    if notes:
        conf = min(conf, 0.5)
    shown = {id(c) for c in sorted(scored, key=lambda c: c.score)[:3]}
    scored = [replace(c, predicted={**c.predicted, **mode_bands(
        syn.base, c.extent_deg, c.depth_um * 1e-6, center)})
        if c.probability > 1e-3 or id(c) in shown else c for c in scored]
    # Delta t of refs. 1, 2 and Section 4.4, mod(extent, s) / w_c: the measured event
    # interval corrected by the offset the synthesis found between the events and the edges.
    dt = (best.extent_deg % s_deg) / s_deg * tm.pass_period_s
    dt_events = families[best.family] * tm.pass_period_s
    dt_std = tm.gap_std_error * tm.pass_period_s
    others = sorted(scored, key=lambda c: -c.probability) + dropped
    extent_mm = math.radians(best.extent_deg) * case.bearing.outer_race_radius_m * 1e3
    msg = (f"outer-race defect of {best.extent_deg:.1f} deg ({extent_mm:.2f} mm), "
           f"branch k = {best.order}, confidence {conf:.2f}")
    if notes:
        msg += "; " + "; ".join(notes)
    return EstimateResult(
        success=True, message=msg, fault=fault, extent_deg=float(best.extent_deg),
        extent_mm=float(extent_mm), order=best.order, family=best.family,
        depth_um=best.depth_um, delta_t_s=float(dt), delta_t_std_s=float(dt_std),
        delta_t_events_s=float(dt_events), confidence=conf, ambiguous=bool(notes),
        candidates=tuple(others), timing=tm, spectra=tuple(meas.band_psd),
        analysis_start_s=skip / fs)


def posterior(scores: np.ndarray) -> np.ndarray:
    """Posterior over candidates from their scores (profile likelihood ``S^(-n/2)``)."""
    logl = -0.5 * EFFECTIVE_POINTS * np.log(np.maximum(scores, 1e-12))
    w = np.exp(logl - logl.max())
    return w / w.sum()


_HEALTHY_CACHE: dict = {}


def _healthy_band_rms(case: Case, fs: float, band, present: tuple[bool, bool]) -> float:
    """Mode-band RMS the defect-free model predicts in the channels the record has (for the
    healthy/faulty decision)."""
    key = (case.bearing, case.assembly, case.operating, case.damping, fs, band, present)
    if key not in _HEALTHY_CACHE:
        # 0.15 s lets the start-up transient of the support modes (~0.03 s) die out
        res = simulate_batch([replace(case.with_defect(None), operating=replace(
            case.operating, slip_percent=0.0))], duration_s=0.45, sample_rate_hz=fs)[0]
        a = res.sensor_acceleration[int(0.15 * fs):]
        filt, _ = ev.combined_envelope([a[:, i] if present[i] else None for i in range(2)],
                                       fs, band)
        _HEALTHY_CACHE[key] = max(float(np.std(f)) for f in filt if f is not None)
    return _HEALTHY_CACHE[key]
