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
from functools import lru_cache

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
from .synthesis import Synthesizer, band_peak, compare, measure, tsa_distance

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
#: Shallowest defect the depth search considers. Shallower floors let a large defect mimic
#: a smaller one (its balls rest on the floor), and spalls are rarely that shallow.
MIN_DEPTH_M = 30e-6
#: Largest move of one timing-refinement round, deg.
MAX_MOVE_DEG = 5.0
#: Weight (per deg^2) of the entry-exit timing residual added to a candidate's spectral
#: score where Stage 1's timing is trusted: the spectra alone are flat within ~2 deg for
#: some defects, while the timing pins the size to a fraction of a degree; 1 deg of
#: mismatch adds 0.05, the score of a 22 % RMS log-spectral misfit.
TIMING_WEIGHT = 0.05
#: Depth levels (geometric, from ``MIN_DEPTH_M`` to the floor depth) at which a proposal
#: whose balls can reach the defect floor is refined.
DEPTH_LEVELS = 4
#: Final search: how many candidates, half-width of the line scan in extent (deg), its
#: step and the compass search's first extent step (deg), the log-depth step that goes
#: with it, and most iterations.
POLISH_KEEP = 3
POLISH_SCAN_DEG = 2.0
POLISH_STEP_DEG = 0.25
POLISH_LOG_DEPTH = 0.15
POLISH_ITERATIONS = 14
#: Detected events closer than this (deg of cage travel, mod s): their envelope peaks
#: merge, so they are timed by matching whole synchronous averages instead.
CLOSE_DEG = 5.0
#: Second synchronous-average peak below this fraction of the first (above the floor):
#: the second event is lost (merged or in noise), so the timing is not trusted.
WEAK_SEPARATION = 0.1
#: ... and then the true ``mod(extent, s)`` is searched up to this far from 0 or s (the
#: events are seen inside the edges, by up to ~7 deg where balls over a large defect
#: destress gradually, so a 5 deg gap can hide ~12 deg).
CLOSE_WINDOW_DEG = 13.0
#: Half-width of the fine spectral scan around the coarse best of a close-event group, deg.
FINE_HALF_DEG = 3.5


@dataclass(frozen=True)
class Candidate:
    """One hypothesis: a square defect of ``extent_deg``; ``order`` is the branch
    ``k = floor(extent / s)``, ``family`` which detected event is taken as the entry."""

    extent_deg: float
    order: int
    family: str  # "direct": the earlier event is the entry; "mirror": the later one
    score: float = float("nan")
    probability: float = 0.0
    feasible: bool = True
    note: str = ""
    depth_um: float = float("nan")
    predicted: dict = field(default_factory=dict)
    measured: dict = field(default_factory=dict)
    #: the proposal this hypothesis grew from (branch and family before refinement)
    group: tuple = field(default=(), compare=False, repr=False)

    def to_dict(self) -> dict:
        return {"extent_deg": self.extent_deg, "order": self.order, "family": self.family,
                "depth_um": self.depth_um,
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
    f = modal_analysis(case.with_defect(None), cage_steps=36).natural_frequency_hz.sel(
        mode=["x2", "y2"]).values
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


def _deep_depth(case: Case) -> float:
    """A depth at which balls fully destress: ten Hertz deflections of the most loaded ball."""
    f = math.hypot(case.operating.load_x_N, case.operating.load_y_N)
    return 10.0 * float(hertz_deflection(5.0 * f / case.bearing.n_balls,
                                         case.bearing.load_deflection_factor))


@lru_cache(maxsize=4096)  # candidates are probed repeatedly (feasibility, floor depth)
def _static(case: Case, extent_rad: float, depth_m: float, center_rad: float):
    """Quasi-static solution (Eq. 15) for a candidate at 24 cage angles, or None when no
    equilibrium exists."""
    d = SquareDefect(extent_rad, depth_m, center_rad)
    phi = np.linspace(0.0, case.bearing.ball_spacing_rad, 24, endpoint=False)
    try:
        return load_distribution(case.bearing, load_x_N=case.operating.load_x_N,
                                 load_y_N=case.operating.load_y_N, cage_angle_rad=phi,
                                 defect=d)
    except NoEquilibriumError:
        return None


def _feasible(case: Case, extent_rad: float, depth_m: float, center_rad: float) -> str:
    if not 0.0 < extent_rad < 2 * math.pi:
        return "outside (0, 360) deg"
    if _static(case, extent_rad, depth_m, center_rad) is None:
        return "the balls outside such a defect cannot carry the load"
    return ""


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
                      window_s=meas.window_s)
    fixed_depth = None if depth_um is None else depth_um * 1e-6
    if close:  # peaks merge: time the events by matching the whole synchronous average
        proposals = _scan_close(syn, tm.tsa, g, s_deg, case, center, fixed_depth, max_order)
    else:
        proposals = _propose(case, families, s_deg, center, fixed_depth, max_order)
    live = [c for c in proposals if c.feasible]
    dropped = [c for c in proposals if not c.feasible]
    if close:
        live = _fine_scan(syn, live, meas, meas_mirror, case, center, s_deg)
        scored = _best_of_groups(_score_all(syn, live, meas, meas_mirror),
                                 key=lambda c: c.group[:2])
        if fixed_depth is None:  # where the defect floor can carry balls, depth matters
            scored = _search_depth(syn, scored, case, center, meas, meas_mirror)
    else:
        live, out = _refine(syn, live, families, s_deg, case, center, rounds=2)
        dropped += out
        scored = _best_of_groups(_score_all(syn, live, meas, meas_mirror))
    scored = _polish(syn, scored, meas, meas_mirror, case, center, s_deg,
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
    scored = [replace(c, predicted={**c.predicted, **_mode_bands(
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


def _floor_depth(case: Case, extent_deg: float, center_deg: float) -> float:
    """Depth below which balls over the defect touch its floor (quasi-static, Eq. 15):
    the largest deformation such a ball would have on an intact raceway."""
    s = _static(case, math.radians(extent_deg), 1e-3, math.radians(center_deg))
    if s is None:  # only the floor can carry such a defect: it always matters
        return 1e-3
    over = s.defect_depth_m >= 1e-3 * (1 - 1e-9)
    would = s.deformation_m + s.defect_depth_m
    return float(would[over].max()) if over.any() else 0.0


def _deep(case: Case, extent_deg: float, center_deg: float) -> float:
    """A depth at which balls fully destress (the default assumption)."""
    return max(_deep_depth(case), 1.3 * _floor_depth(case, extent_deg, center_deg))


def _propose(case, families, s_deg, center, fixed_depth, max_order) -> list[Candidate]:
    """Initial candidates ``g_f s + k s``, shifted by the de-/restressing offsets: a ball
    de-/restresses about ``u`` inside each edge, ``u`` from Eq. (5) at its Hertz
    deflection."""
    f_load = math.hypot(case.operating.load_x_N, case.operating.load_y_N)
    d_ref = float(hertz_deflection(4.37 * f_load / case.bearing.n_balls,
                                   case.bearing.load_deflection_factor))
    u_loss = math.degrees(2 * math.sqrt(2 * case.bearing.ball_radius_m * d_ref)
                          / case.bearing.outer_race_radius_m)
    k_max = max_order if max_order is not None else int(math.ceil(300.0 / s_deg))
    out = []
    for fam, gf in families.items():
        for k in range(k_max + 1):
            e0 = gf * s_deg + k * s_deg + 2 * u_loss
            if e0 >= 359.0:
                break
            depth = fixed_depth if fixed_depth is not None else 1e-3
            note = _feasible(case, math.radians(e0), depth, math.radians(center))
            if not note and fixed_depth is None:
                depth = _deep(case, e0, center)
            group = (fam, k)
            out.append(Candidate(extent_deg=e0, order=int(e0 // s_deg), family=fam,
                                 depth_um=depth * 1e6, feasible=not note, note=note,
                                 group=group))
            if note:
                break  # larger ones cannot be carried either
            floor = _floor_depth(case, e0, center) if fixed_depth is None else 0.0
            # balls over the defect can reach its floor: the depth shapes the events (and
            # the detected timing), so each depth level is refined on its own
            for d in np.geomspace(MIN_DEPTH_M, floor, DEPTH_LEVELS + 1)[:-1] \
                    if floor > MIN_DEPTH_M else ():
                if not _feasible(case, math.radians(e0), float(d), math.radians(center)):
                    out.append(Candidate(extent_deg=e0, order=int(e0 // s_deg), family=fam,
                                         depth_um=float(d) * 1e6, group=group))
    return out


def _refine(syn, cands, families, s_deg, case, center, *, rounds):
    """Move each candidate so that its synthetic entry-exit gap equals the measured one
    (branch and family stay): this also calibrates out the detector's offset."""
    dropped = []
    for _ in range(rounds):
        if not cands:
            break
        results = syn.run([c.extent_deg for c in cands], [c.depth_um * 1e-6 for c in cands])
        moved = []
        for c, r in zip(cands, results, strict=True):
            if r is None:
                dropped.append(replace(c, feasible=False, note="simulation failed"))
                continue
            # the offset between events and edges is a few degrees; a larger step means the
            # synthetic events were mistimed, so the move is clipped to stay in the branch
            step = float(np.clip((families[c.family] - r[1]) * s_deg, -MAX_MOVE_DEG,
                                 MAX_MOVE_DEG))
            e_new = c.extent_deg + step
            note = _feasible(case, math.radians(e_new), c.depth_um * 1e-6,
                             math.radians(center))
            c = replace(c, extent_deg=e_new, order=int(e_new // s_deg), feasible=not note,
                        note=note)
            (moved if c.feasible else dropped).append(c)
        cands = moved
    return cands, dropped


def _score_all(syn, cands, meas, meas_mirror) -> list[Candidate]:
    """Scored candidates; those whose simulation failed are left out."""
    return [c for c in _score_each(syn, cands, meas, meas_mirror) if c is not None]


def _score_each(syn, cands, meas, meas_mirror) -> list[Candidate | None]:
    """Each candidate scored against the record (None where its simulation failed)."""
    if not cands:
        return []
    def peaks(f) -> dict:
        return {f"peak_{n}_hz": band_peak(f.band_psd[i])
                for i, n in ((0, "ax"), (1, "ay")) if f.band_psd[i] is not None}

    results = syn.run([c.extent_deg for c in cands], [c.depth_um * 1e-6 for c in cands])
    measured = peaks(meas)
    s_deg = 360.0 / syn.base.bearing.n_balls
    out = []
    for c, r in zip(cands, results, strict=True):
        if r is None:
            out.append(None)
            continue
        features, gap = r
        target = meas if c.family == "direct" else meas_mirror
        score, parts = compare(target, features)
        if target.gap_target is not None:  # Stage 1's timing, where it can be trusted
            miss = (target.gap_target - gap) * s_deg
            parts["timing_deg"] = miss
            score += TIMING_WEIGHT * miss ** 2
        pred = peaks(features) | {k: round(v, 5) for k, v in parts.items()}
        out.append(replace(c, score=score, predicted=pred, measured=measured))
    return out


def _scan_close(syn, tsa, g, s_deg, case, center, fixed_depth, max_order) -> list[Candidate]:
    """Candidates when entry and exit lie within ``CLOSE_DEG`` of each other (mod s): scan
    ``mod(extent, s)`` on both sides of 0 in every branch, match each synthetic synchronous
    envelope average to the measured one (:func:`~spallkit.synthesis.tsa_distance`), and
    keep the best of each branch and side, refined by a parabola through its neighbours.
    Where balls can reach the defect floor, each depth level is a group of its own."""
    mods = np.arange(0.75, CLOSE_WINDOW_DEG + 1.0, 1.5)
    k_max = max_order if max_order is not None else int(math.ceil(300.0 / s_deg))
    grid: dict[tuple, list[tuple[float, float]]] = {}
    for k in range(k_max + 1):
        for side, ms in (("low", mods), ("high", s_deg - mods[::-1])):
            extents = [k * s_deg + m for m in ms if k * s_deg + m > 0.5]
            if not extents:
                continue
            mid = extents[len(extents) // 2]
            if fixed_depth is not None:
                levels = [fixed_depth]
            else:
                floor = _floor_depth(case, mid, center)
                levels = [_deep(case, mid, center)] + (list(np.geomspace(
                    MIN_DEPTH_M, floor, DEPTH_LEVELS + 1)[:-1]) if floor > MIN_DEPTH_M
                    else [])
            for d in levels:
                pts = [(e, float(d)) for e in extents
                       if not _feasible(case, math.radians(e), float(d), math.radians(center))]
                if pts:
                    grid[(k, side, float(d))] = pts
    flat = [(key, e, d) for key, pts in grid.items() for e, d in pts]
    tsas = syn.tsa([e for _, e, _ in flat], [d for _, _, d in flat])
    dist: dict[tuple, list[tuple[float, float]]] = {}
    for (key, e, _), t in zip(flat, tsas, strict=True):
        if t is not None:
            dist.setdefault(key, []).append((e, tsa_distance(tsa, t)))
    coarse = []
    for key, pts in dist.items():
        pts.sort()
        i = int(np.argmin([d for _, d in pts]))
        e_best = pts[i][0]
        if 0 < i < len(pts) - 1:  # parabolic vertex through the neighbours
            (x0, y0), (x1, y1), (x2, y2) = pts[i - 1], pts[i], pts[i + 1]
            den = (y0 - 2 * y1 + y2)
            if den > 0:
                e_best = float(np.clip(x1 + 0.5 * (x1 - x0) * (y0 - y2) / den, x0, x2))
        mod = e_best % s_deg
        family = "direct" if abs(mod - g * s_deg) <= abs(mod - (1 - g) * s_deg) else "mirror"
        d = key[2]
        note = _feasible(case, math.radians(e_best), d, math.radians(center))
        coarse.append(Candidate(extent_deg=e_best, order=int(e_best // s_deg), family=family,
                                depth_um=d * 1e6, feasible=not note, note=note, group=key,
                                predicted={"tsa_distance": round(pts[i][1], 5)}))
    return coarse


def _fine_scan(syn, cands, meas, meas_mirror, case, center, s_deg, *, keep: int = 8,
               step: float = 0.25) -> list[Candidate]:
    """Close events interfere: the ring-down of one overlaps the next, so the spectra change
    within a fraction of a degree. For the ``keep`` branches and sides that the coarse
    synchronous-average match ranks best, scan ``FINE_HALF_DEG`` around its best in ``step``
    degrees with the full spectral score; keep the best of each."""
    cands = sorted([c for c in cands if c.feasible],
                   key=lambda c: c.predicted.get("tsa_distance", 1.0))[:keep]
    mods = np.arange(0.5, CLOSE_WINDOW_DEG + 1e-9, step)
    trials, owner = [], []
    for n, c in enumerate(cands):
        m_c = c.extent_deg % s_deg
        low = m_c < 0.5 * s_deg
        near = mods[np.abs(mods - (m_c if low else s_deg - m_c)) <= FINE_HALF_DEG]
        for m in (near if low else s_deg - near):
            e = c.order * s_deg + m
            if not _feasible(case, math.radians(e), c.depth_um * 1e-6, math.radians(center)):
                trials.append(replace(c, extent_deg=float(e)))
                owner.append(n)
    if not trials:
        return cands
    best: dict[int, tuple[float, Candidate]] = {}

    def evaluate(items, owners):
        res = syn.run([t.extent_deg for t in items], [t.depth_um * 1e-6 for t in items])
        for n, t, r in zip(owners, items, res, strict=True):
            if r is None:
                continue
            score, _ = compare(meas if t.family == "direct" else meas_mirror, r[0])
            if n not in best or score < best[n][0]:
                best[n] = (score, t)

    evaluate(trials, owner)
    # the minimum is a fraction of a degree wide: look again at a quarter of the step
    fine, fine_owner = [], []
    for n, (_, t) in best.items():
        for o in (-0.75, -0.5, -0.25, 0.25, 0.5, 0.75):
            e = t.extent_deg + o * step
            if e > 0.5 and not _feasible(case, math.radians(e), t.depth_um * 1e-6,
                                         math.radians(center)):
                fine.append(replace(t, extent_deg=float(e), order=int(e // s_deg)))
                fine_owner.append(n)
    if fine:
        evaluate(fine, fine_owner)
    return [t for _, t in best.values()]


def _search_depth(syn, scored, case, center, meas, meas_mirror):
    """Depth as a nuisance parameter. Where balls over the defect can reach its floor at
    plausible depths, the floor carries load and the modes depend on the depth: try a
    geometric grid from ``MIN_DEPTH_M`` up to the floor depth, then two parabolic steps in log-depth
    around the best, and keep the best depth of each candidate."""
    tried: dict[int, list[Candidate]] = {}
    grid = []
    for i, c in enumerate(scored):
        floor = _floor_depth(case, c.extent_deg, center)
        if floor <= MIN_DEPTH_M:
            continue
        tried[i] = [c]
        grid += [(i, replace(c, depth_um=float(d * 1e6)))
                 for d in np.geomspace(MIN_DEPTH_M, floor, 6)[:-1]]

    def evaluate(items):
        ok = [(i, t) for i, t in items if not _feasible(
            case, math.radians(t.extent_deg), t.depth_um * 1e-6, math.radians(center))]
        res = _score_all(syn, [t for _, t in ok], meas, meas_mirror)
        by_key = {(t.extent_deg, t.depth_um): t for t in res}
        for i, t in ok:
            if (t.extent_deg, t.depth_um) in by_key:
                tried[i].append(by_key[(t.extent_deg, t.depth_um)])

    evaluate(grid)
    for _ in range(2):
        steps = []
        for i, pts in tried.items():
            pts.sort(key=lambda t: t.depth_um)
            k = int(np.argmin([t.score for t in pts]))
            if 0 < k < len(pts) - 1:
                x = np.log([pts[k - 1].depth_um, pts[k].depth_um, pts[k + 1].depth_um])
                y = np.array([pts[k - 1].score, pts[k].score, pts[k + 1].score])
                den = (x[0] - x[1]) * (x[0] - x[2]) * (x[1] - x[2])
                a = (x[2] * (y[1] - y[0]) + x[1] * (y[0] - y[2]) + x[0] * (y[2] - y[1])) / den
                b = (x[2] ** 2 * (y[0] - y[1]) + x[1] ** 2 * (y[2] - y[0])
                     + x[0] ** 2 * (y[1] - y[2])) / den
                if a > 0:
                    xv = float(np.clip(-b / (2 * a), x[0], x[2]))
                    if min(abs(xv - x[0]), abs(xv - x[1]), abs(xv - x[2])) > 1e-3:
                        steps.append((i, replace(pts[k], depth_um=float(np.exp(xv)))))
        if not steps:
            break
        evaluate(steps)
    best = list(scored)
    for i, pts in tried.items():
        best[i] = min(pts, key=lambda t: t.score)
    return best


def _best_of_groups(scored: list[Candidate], *, key=lambda c: c.group) -> list[Candidate]:
    """The best-scoring depth level of each proposal (``key`` names the proposal)."""
    best: dict[tuple, Candidate] = {}
    for c in scored:
        if key(c) not in best or c.score < best[key(c)].score:
            best[key(c)] = c
    return list(best.values())


def _polish(syn, cands, meas, meas_mirror, case, center, s_deg, *, free_depth: bool,
            keep: int = POLISH_KEEP) -> list[Candidate]:
    """Line scan (``POLISH_SCAN_DEG`` either side) then compass search of the score around
    the ``keep`` best candidates, in extent and, where balls can reach the defect floor, in
    log-depth. Timing matching leaves ~1 deg of detector bias where events are soft (balls
    on the floor), while the score's minimum is a few tenths of a degree wide; branch and
    family stay as they are."""
    order = sorted(range(len(cands)), key=lambda i: cands[i].score)[:keep]
    state = {i: cands[i] for i in order}
    free = {i: free_depth and _floor_depth(case, cands[i].extent_deg, center) > MIN_DEPTH_M
            for i in order}
    # the score has local minima a degree apart (event-timing flips): a line scan first
    scan = [(i, replace(state[i], extent_deg=float(state[i].extent_deg + o)))
            for i in order for o in np.arange(-POLISH_SCAN_DEG, POLISH_SCAN_DEG + 1e-9,
                                              POLISH_STEP_DEG) if abs(o) > 1e-9]
    scan = [(i, t) for i, t in scan if t.order * s_deg < t.extent_deg < (t.order + 1) * s_deg
            and not _feasible(case, math.radians(t.extent_deg), t.depth_um * 1e-6,
                              math.radians(center))]
    for (i, _), r in zip(scan, _score_each(syn, [t for _, t in scan], meas, meas_mirror),
                         strict=True):
        if r is not None and r.score < state[i].score:
            state[i] = r
    step = {i: POLISH_STEP_DEG for i in order}
    for _ in range(POLISH_ITERATIONS):
        trials = []
        for i, c in state.items():
            if step[i] < POLISH_STEP_DEG / 8:
                continue
            lo, hi = c.order * s_deg, (c.order + 1) * s_deg
            moves = [(step[i], 1.0), (-step[i], 1.0)]
            if free[i]:
                f = math.exp(POLISH_LOG_DEPTH * step[i] / POLISH_STEP_DEG)
                moves += [(0.0, f), (0.0, 1.0 / f)]
            for de, fd in moves:
                e, d = c.extent_deg + de, c.depth_um * 1e-6 * fd
                if lo < e < hi and d >= MIN_DEPTH_M and not _feasible(
                        case, math.radians(e), d, math.radians(center)):
                    trials.append((i, replace(c, extent_deg=float(e), depth_um=d * 1e6)))
        if not trials:
            break
        results = _score_each(syn, [t for _, t in trials], meas, meas_mirror)
        improved = set()
        for (i, _), r in zip(trials, results, strict=True):
            if r is not None and r.score < state[i].score:
                state[i] = r
                improved.add(i)
        for i in state:
            if i not in improved:
                step[i] *= 0.5
    return [state.get(i, c) for i, c in enumerate(cands)]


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
