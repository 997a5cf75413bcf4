"""The extended-defect size estimator (goes beyond the paper: Sections 1, 4.5 and 5).

Stage 1 (previous techniques, refs. 1 and 2; :mod:`spallkit.events`) confirms an outer-race
fault and measures the entry-exit timing as a fraction ``g`` of a ball pass, which fixes the
size modulo the ball spacing ``s``. Timing alone also leaves the mirror ambiguity (which of
the two events is the entry), so the candidates are ``g s + k s`` and ``(1 - g) s + k s``.

Stage 2 (the third feature, Sections 3.4 and 4.5) resolves both ambiguities by analysis by
synthesis: every candidate the bearing can carry is simulated with the batch simulator at
the measured operating point, its timing is matched to the measured one (which also removes
the detector's bias: events are seen a little inside the geometric edges, where the ball
actually de- and restresses), and its spectra are compared with the measured ones:

* the averaged spectrum of each channel in the rigid-body mode band (Fig. 5), and
* the spectrum of the ring-down after each event, entry and exit separately: an event rings
  at the modes of the configuration it leaves behind (Fig. 3b, d), so the entry rings lower
  in y than the exit, and both depend on the number of balls in the defect.

Scores become a posterior over the candidates; its maximum is the confidence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from . import events as ev
from .bearing import characteristic_frequencies
from .contact import hertz_deflection
from .defect import SquareDefect
from .dynamics import simulate_batch
from .errors import NoEquilibriumError
from .modes import modal_analysis
from .params import Case
from .quasistatic import load_distribution
from .recording import Signal, check_signal
from .signal import welch_spectrum

#: Effective number of independent spectral values behind a score. A score ``S`` is a mean
#: squared log-spectral residual, i.e. a variance estimate, so the profile likelihood of a
#: candidate is ``S^(-n/2)``. Calibrated on a tuning stream of simulated cases
#: (``benchmarks/bench_estimate.py --tune``), never on the evaluation stream.
EFFECTIVE_POINTS = 8.0
#: A best score above this (RMS log residual ~0.7, a factor 2) means no candidate
#: reproduces the record: the model does not describe it well.
POOR_FIT = 0.5
#: Timing within this many degrees of 0 or of the ball spacing: entry and exit overlap.
DEGENERATE_DEG = 3.0


@dataclass(frozen=True)
class Candidate:
    """One hypothesis: a square defect of ``extent_deg`` (branch ``order``, timing family)."""

    extent_deg: float
    order: int
    family: str  # "direct": the earlier event is the entry; "mirror": the later one
    score: float = float("nan")
    probability: float = 0.0
    feasible: bool = True
    note: str = ""
    predicted: dict = field(default_factory=dict)
    measured: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"extent_deg": self.extent_deg, "order": self.order, "family": self.family,
                "score": None if math.isnan(self.score) else self.score,
                "probability": self.probability, "feasible": self.feasible, "note": self.note,
                "predicted": self.predicted, "measured": self.measured}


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
            "delta_t_s": self.delta_t_s, "delta_t_std_s": self.delta_t_std_s,
            "delta_t_events_s": self.delta_t_events_s,
            "confidence": self.confidence, "ambiguous": self.ambiguous, "fault": self.fault,
            "candidates": [c.to_dict() for c in self.candidates],
        }


@dataclass(frozen=True)
class _Features:
    """Measured or synthesized features, on the common analysis grid."""

    timing: ev.EventTiming
    band_psd: list  # per channel: PSD in the band, or None
    entry_spec: list  # per channel: ring-down spectrum after the entry event
    exit_spec: list


def mode_band(case: Case, sample_rate_hz: float) -> tuple[float, float]:
    """Analysis band around the bearing rigid-body modes ``x2, y2`` of the defect-free
    bearing (Section 3.4): a quarter of their lowest to twice their highest frequency, below
    Nyquist and above ten ball passes."""
    ds = modal_analysis(case.with_defect(None), cage_steps=36)
    f = ds.natural_frequency_hz.sel(mode=["x2", "y2"]).values
    f_bpo = characteristic_frequencies(case.bearing, case.operating.shaft_speed_hz).bpfo_hz
    lo = max(0.25 * float(f.min()), 10.0 * f_bpo)
    hi = min(2.0 * float(f.max()), 0.45 * sample_rate_hz)
    return lo, hi


def required_band_top(case: Case) -> float:
    """Highest frequency the record must resolve: the defect-free bearing modes ``x2, y2``
    with a 20 % margin (a defect only lowers the y modes; the x modes rise a little)."""
    ds = modal_analysis(case.with_defect(None), cage_steps=36)
    return 1.2 * float(ds.natural_frequency_hz.sel(mode=["x2", "y2"]).max())


def _deep_depth(case: Case) -> float:
    """A depth at which balls fully destress: ten Hertz deflections of the most loaded ball."""
    f = math.hypot(case.operating.load_x_N, case.operating.load_y_N)
    return 10.0 * float(hertz_deflection(5.0 * f / case.bearing.n_balls,
                                         case.bearing.load_deflection_factor))


def _features(channels, fs, band, timing_ref_hz, *, window_s=None, entry_first=True,
              timing=None) -> _Features:
    filtered, env = ev.combined_envelope(channels, fs, band)
    tm = timing if timing is not None else ev.time_events(env, fs, timing_ref_hz)
    gap = tm.gap_fraction
    if window_s is None:
        window_s = min(2.0e-3, 0.8 * min(gap, 1.0 - gap) * tm.pass_period_s)
    n_fft = 1 << int(math.ceil(math.log2(max(64, 4 * window_s * fs))))
    freq, spec_a = ev.event_spectra(filtered, tm.times_a_s, fs, window_s, n_fft)
    _, spec_b = ev.event_spectra(filtered, tm.times_b_s, fs, window_s, n_fft)
    inband = (freq >= band[0]) & (freq <= band[1])
    spec_a = [None if s is None else s[inband] for s in spec_a]
    spec_b = [None if s is None else s[inband] for s in spec_b]
    psd = []
    for x in channels:
        if x is None:
            psd.append(None)
            continue
        sp = welch_spectrum(np.asarray(x) - np.mean(x), sample_rate_hz=fs,
                            resolution_hz=max(128.0, 8.0 * fs / max(len(x), 1)))
        keep = (sp.frequency_hz >= band[0]) & (sp.frequency_hz <= band[1])
        psd.append((sp.frequency_hz[keep], sp.psd[keep]))
    entry, exit_ = (spec_a, spec_b) if entry_first else (spec_b, spec_a)
    return _Features(tm, psd, entry, exit_)


def _log_distance(measured: np.ndarray, model: np.ndarray) -> float:
    """Mean squared natural-log difference after the best fit ``a model + b`` (a, b >= 0):
    the scale absorbs the unknown level, ``b`` a white-noise floor."""
    from scipy.optimize import nnls

    m = np.maximum(measured, 1e-300)
    w = 1.0 / m  # relative residuals
    design = np.column_stack([model * w, w])
    coef, _ = nnls(design, np.ones_like(m))
    fit = np.maximum(design @ coef / w, 1e-300)
    return float(np.mean(np.log(m / fit) ** 2))


def _score(meas: _Features, syn: _Features) -> tuple[float, dict]:
    parts = {}
    for ch, name in ((0, "x"), (1, "y")):
        if meas.band_psd[ch] is None:
            continue
        fm, pm = meas.band_psd[ch]
        fs_, ps = syn.band_psd[ch]
        parts[f"psd_{name}"] = _log_distance(pm, np.interp(fm, fs_, ps))
        both_m = np.concatenate([meas.entry_spec[ch], meas.exit_spec[ch]])
        both_s = np.concatenate([syn.entry_spec[ch], syn.exit_spec[ch]])
        if both_m.size == both_s.size:
            parts[f"events_{name}"] = _log_distance(both_m, both_s)
    return float(np.mean(list(parts.values()))), parts


def _peak(freq_psd) -> float:
    f, p = freq_psd
    return float(f[np.argmax(p)])


def _feasible(case: Case, extent_rad: float, depth_m: float, center_rad: float) -> str:
    if not 0.0 < extent_rad < 2 * math.pi:
        return "outside (0, 360) deg"
    d = SquareDefect(extent_rad, depth_m, center_rad)
    phi = np.linspace(0.0, case.bearing.ball_spacing_rad, 24, endpoint=False)
    try:
        load_distribution(case.bearing, load_x_N=case.operating.load_x_N,
                          load_y_N=case.operating.load_y_N, cage_angle_rad=phi, defect=d)
    except NoEquilibriumError:
        return "the balls outside such a defect cannot carry the load"
    return ""


def estimate_defect(
    signal: Signal,
    case: Case,
    *,
    center_deg: float | None = None,
    depth_um: float | None = None,
    synth_duration_s: float = 0.6,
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
        Defect centre; default the centre of the load zone (opposite... i.e. in the direction
        of the load on the inner ring, 270 deg for a downward load).
    depth_um : float, optional
        Defect depth; default deep enough that balls fully destress.

    Returns
    -------
    EstimateResult
    """
    fs = signal.sample_rate_hz
    freqs = characteristic_frequencies(case.bearing, case.operating.shaft_speed_hz)
    s_deg = 360.0 / case.bearing.n_balls
    check_signal(signal, f_bpo_hz=freqs.bpfo_hz, band_top_hz=required_band_top(case))
    band = mode_band(case, fs)
    skip = int(min(0.05 * fs, 0.1 * signal.n_samples))  # start-up transient of simulators
    channels = [None if x is None else np.asarray(x, dtype=float)[skip:]
                for x in signal.channels]
    filtered, env = ev.combined_envelope(channels, fs, band)
    fc = ev.fault_check(env, fs, f_bpo_hz=freqs.bpfo_hz, f_bpi_hz=freqs.bpfi_hz)
    fault = {"detected": fc.detected, "frequency_hz": fc.frequency_hz,
             "expected_hz": freqs.bpfo_hz, "prominence_db": fc.prominence_db,
             "bpfi_prominence_db": fc.bpfi_prominence_db}
    healthy_level = _healthy_band_rms(case, fs, band)
    level = max(float(np.std(f)) for f in filtered if f is not None)
    fault["band_rms_m_per_s2"] = level
    fault["healthy_band_rms_m_per_s2"] = healthy_level
    if fc.detected and level < 10.0 * healthy_level:
        fc = replace(fc, detected=False, message=(
            f"no outer-race fault: the mode-band level {level:.3g} m/s^2 is within 20 dB of "
            f"what the defect-free model predicts ({healthy_level:.3g} m/s^2)"))
        fault["detected"] = False
    if not fc.detected:
        return EstimateResult(success=True, message=fc.message, fault=fault)

    meas = _features(channels, fs, band, fc.frequency_hz)
    tm = meas.timing
    g = tm.gap_fraction
    depth = _deep_depth(case) if depth_um is None else depth_um * 1e-6
    center = (math.degrees(case.operating.load_angle_rad) if center_deg is None
              else center_deg)
    # the ball de-/restresses ~u inside each edge: u from Eq. (5) at the Hertz deflection
    f_load = math.hypot(case.operating.load_x_N, case.operating.load_y_N)
    d_ref = float(hertz_deflection(4.37 * f_load / case.bearing.n_balls,
                                   case.bearing.load_deflection_factor))
    u_loss = math.degrees(2 * math.sqrt(2 * case.bearing.ball_radius_m * d_ref)
                          / case.bearing.outer_race_radius_m)
    families = {"direct": g, "mirror": 1.0 - g}
    if abs(g - 0.5) * s_deg < 0.5:  # the two families coincide
        families = {"direct": g}
    k_max = max_order if max_order is not None else int(math.ceil(300.0 / s_deg))
    proposals: list[Candidate] = []
    for fam, gf in families.items():
        for k in range(k_max + 1):
            e0 = gf * s_deg + k * s_deg + 2 * u_loss
            if e0 >= 359.0:
                break
            note = _feasible(case, math.radians(e0), depth, math.radians(center))
            proposals.append(Candidate(extent_deg=e0, order=k, family=fam,
                                       feasible=not note, note=note))
            if note:
                break  # larger ones cannot be carried either
    live = [c for c in proposals if c.feasible]
    base = replace(case, operating=replace(case.operating, slip_percent=0.0))

    def synth(cands):
        cases = [base.with_defect(SquareDefect(math.radians(c.extent_deg), depth,
                                               math.radians(center))) for c in cands]
        res = simulate_batch(cases, duration_s=synth_duration_s + skip / fs,
                             sample_rate_hz=fs)
        out = []
        for c, r in zip(cands, res, strict=True):
            if not r.success:
                out.append(None)
                continue
            a = r.sensor_acceleration[skip:]
            chans = [a[:, 0] if channels[0] is not None else None,
                     a[:, 1] if channels[1] is not None else None]
            syn = _features(chans, fs, band, freqs.bpfo_hz)
            # which synthetic event is the entry: the one a geometric entry precedes
            # a ball reaches the entry edge when w_c t = phi_f - extent / 2 (mod s)
            edge = math.radians(center - 0.5 * c.extent_deg) % case.bearing.ball_spacing_rad
            t_edge = edge / (2 * math.pi * freqs.cage_hz) - skip / fs
            entry_first = _entry_is_a(syn.timing, t_edge, 1.0 / freqs.bpfo_hz)
            if not entry_first:
                syn = _features(chans, fs, band, freqs.bpfo_hz, entry_first=False,
                                timing=syn.timing)
            gap_syn = syn.timing.gap_fraction if entry_first else 1 - syn.timing.gap_fraction
            out.append((syn, gap_syn))
        return out

    # Two rounds of timing refinement: move each candidate so that its synthetic
    # entry-exit gap equals the measured one (the branch and family stay fixed).
    for _ in range(2):
        results = synth(live)
        moved = []
        for c, r in zip(live, results, strict=True):
            if r is None:
                moved.append(replace(c, feasible=False, note="simulation failed"))
                continue
            target = families[c.family]
            e_new = float(c.extent_deg + (target - r[1]) * s_deg)
            note = _feasible(case, math.radians(e_new), depth, math.radians(center))
            moved.append(replace(c, extent_deg=e_new, feasible=not note, note=note))
        proposals += [c for c in moved if not c.feasible]
        live = [c for c in moved if c.feasible]
    results = synth(live)
    scored = []
    for c, r in zip(live, results, strict=True):
        if r is None:
            continue
        syn, _ = r
        meas_c = meas if c.family == "direct" else _features(
            channels, fs, band, fc.frequency_hz, entry_first=False, timing=tm)
        score, parts = _score(meas_c, syn)
        pred = {f"peak_{n}_hz": _peak(syn.band_psd[i]) for i, n in ((0, "ax"), (1, "ay"))
                if syn.band_psd[i] is not None}
        msd = {f"peak_{n}_hz": _peak(meas.band_psd[i]) for i, n in ((0, "ax"), (1, "ay"))
               if meas.band_psd[i] is not None}
        pred.update({k: round(v, 5) for k, v in parts.items()})
        pred.update(_mode_bands(base, c.extent_deg, depth, center))
        scored.append(replace(c, score=score, predicted=pred, measured=msd))
    if not scored:
        return EstimateResult(success=False, fault=fault, timing=tm, message=(
            "an outer-race fault is present but no defect size the bearing can carry "
            "reproduces it; check the load and speed in the case file"))
    prob = posterior(np.array([c.score for c in scored]))
    scored = [replace(c, probability=float(p)) for c, p in zip(scored, prob, strict=True)]
    best = scored[int(np.argmax(prob))]
    conf = float(prob.max())
    ambiguous = False
    notes = []

    def degenerate(c: Candidate) -> bool:
        m = c.extent_deg % s_deg
        return min(m, s_deg - m) < DEGENERATE_DEG

    if degenerate(best) or any(degenerate(c) and c.probability > 0.05 for c in scored) \
            or tm.separation < 0.05:
        ambiguous = True
        conf = min(conf, 0.5)
        notes.append("entry and exit events overlap (size near a multiple of the ball "
                     "spacing): the branch is uncertain")
    if best.score > POOR_FIT:
        ambiguous = True
        conf = min(conf, 0.5)
        notes.append(f"no candidate reproduces the record well (score {best.score:.2f}): "
                     "the model may not describe this machine")
    if tm.n_passes < 10:
        ambiguous = True
        conf = min(conf, 0.5)
        notes.append(f"only {tm.n_passes} ball passes: record longer signals")
    # Delta t of refs. 1, 2 and Section 4.4, mod(extent, s) / w_c: the measured event
    # interval corrected by the offset the synthesis found between the events and the edges.
    dt = (best.extent_deg % s_deg) / s_deg * tm.pass_period_s
    dt_events = families[best.family] * tm.pass_period_s
    dt_std = tm.gap_std_error * tm.pass_period_s
    others = sorted(scored + [c for c in proposals if not c.feasible],
                    key=lambda c: -c.probability)
    r_o = case.bearing.outer_race_radius_m
    extent_mm = math.radians(best.extent_deg) * r_o * 1e3
    msg = (f"outer-race defect of {best.extent_deg:.1f} deg ({extent_mm:.2f} mm), "
           f"branch k = {best.order}, confidence {conf:.2f}")
    if notes:
        msg += "; " + "; ".join(notes)
    return EstimateResult(
        success=True, message=msg, fault=fault, extent_deg=float(best.extent_deg),
        extent_mm=float(math.radians(best.extent_deg) * r_o * 1e3), order=best.order,
        family=best.family, delta_t_s=float(dt), delta_t_std_s=float(dt_std),
        delta_t_events_s=float(dt_events),
        confidence=conf, ambiguous=ambiguous, candidates=tuple(others), timing=tm,
        spectra=tuple(meas.band_psd), analysis_start_s=skip / fs)


def _mode_bands(case: Case, extent_deg: float, depth_m: float, center_deg: float) -> dict:
    """Range of the bearing modes x2 and y2 over a ball pass for a candidate (Fig. 3b, d)."""
    d = SquareDefect(math.radians(extent_deg), depth_m, math.radians(center_deg))
    f = modal_analysis(case.with_defect(d), cage_steps=72).natural_frequency_hz
    return {f"band_{m}_hz": [float(f.sel(mode=m).min()), float(f.sel(mode=m).max())]
            for m in ("x2", "y2")}


def posterior(scores: np.ndarray) -> np.ndarray:
    """Posterior over candidates from their scores (profile likelihood ``S^(-n/2)``)."""
    logl = -0.5 * EFFECTIVE_POINTS * np.log(np.maximum(scores, 1e-12))
    w = np.exp(logl - logl.max())
    return w / w.sum()


def _entry_is_a(tm: ev.EventTiming, phase_entry_s: float, pass_period_s: float) -> bool:
    """In a synthetic record (no slip, ball 1 at 0 at t = 0), is event family A the entry?
    The entry is the event that follows a ball's arrival at the entry edge most closely."""
    def lag(times):
        t = times[np.isfinite(times)]
        d = np.mod(t - phase_entry_s, pass_period_s)
        return float(np.median(d))
    return lag(tm.times_a_s) <= lag(tm.times_b_s)


_HEALTHY_CACHE: dict = {}


def _healthy_band_rms(case: Case, fs: float, band) -> float:
    """Mode-band RMS the defect-free model predicts (for the healthy/faulty decision)."""
    key = (case.bearing, case.assembly, case.operating, case.damping, fs, band)
    if key not in _HEALTHY_CACHE:
        res = simulate_batch([replace(case.with_defect(None), operating=replace(
            case.operating, slip_percent=0.0))], duration_s=0.35, sample_rate_hz=fs)[0]
        a = res.sensor_acceleration[int(0.05 * fs):]
        filt, _ = ev.combined_envelope([a[:, 0], a[:, 1]], fs, band)
        _HEALTHY_CACHE[key] = max(float(np.std(f)) for f in filt)
    return _HEALTHY_CACHE[key]
