"""The extended-defect size estimator (goes beyond the paper: Sections 1, 4.5 and 5).

Stage 1 (previous techniques, refs. 1 and 2; :mod:`spallkit.estimator.stage1`) confirms the
fault of the race the diagnosis names (outer, or inner: the defect turns with the shaft,
Section 2.3) and measures the entry-exit timing as a fraction ``g`` of a ball pass, which
fixes the size modulo the ball spacing ``s``. Timing alone also leaves the mirror ambiguity
(which of the two events is the entry), so the candidates are ``g s + k s`` and
``(1 - g) s + k s``.

Stage 2 (the third feature, Sections 3.4 and 4.5) resolves both ambiguities by analysis by
synthesis: every candidate the bearing can carry is simulated with the batch simulator at
the measured operating point (one steady ball pass, tiled:
:class:`~spallkit.estimator.forward.Synthesizer`), its timing is matched to the measured
one (which also removes the detector's bias: events are seen a little inside the
geometric edges, where the ball actually de- and restresses), and its spectra are
compared with the measured ones:

* the averaged spectrum of each channel in the rigid-body mode band (Fig. 5), and
* the spectrum of the ring-down after each event, entry and exit separately: an event rings
  at the modes of the configuration it leaves behind (Fig. 3b, d), so the entry rings lower
  in y than the exit, and both depend on the number of balls in the defect. A candidate's
  ring-downs are read where its synchronous average, aligned to the measured one, puts
  the measured events.

Where balls over the defect can reach its floor, the depth shapes the events, so several
depths are tried, each timed on its own; the best candidates are then polished in extent
and depth. Where the two events merge (within ``close_rad``) or the second is lost, the
timing is not trusted: every branch is scanned instead.

Scores become a posterior over the candidates; its maximum is the confidence.

Modules: :mod:`~spallkit.estimator.stage1` (envelope analysis), :mod:`~spallkit.estimator.
compare` (features and scores), :mod:`~spallkit.estimator.forward` (the only door to the
model), :mod:`~spallkit.estimator.search` (the strategies), :mod:`~spallkit.estimator.result`
(the answer) and :mod:`~spallkit.estimator.settings` (every threshold, named).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import NoEquilibriumError
from ..io import Signal
from ..model.params import Case
from .compare import measure_record
from .forward import ForwardModel
from .housing import housing_for
from .prepare import check_record, diagnose_record, race_to_size, run_stage1, sizing_speed
from .result import EstimateResult
from .search import (
    FREE_SEARCH,
    Candidate,
    SearchContext,
    best_of_groups,
    fine_scan,
    polish,
    propose,
    refine,
    scan_close,
    search_depth,
)
from .settings import DEFAULT_SETTINGS, EstimatorSettings
from .stage1 import FaultEvidence, Stage1Result
from .verdict import NOT_SIZED, judge, near_a_multiple, posterior


def estimate_defect(
    signal: Signal,
    case: Case,
    *,
    center_rad: float | None = None,
    depth_m: float | None = None,
    max_order: int | None = None,
    settings: EstimatorSettings = DEFAULT_SETTINGS,
    keep_views: bool = False,
) -> EstimateResult:
    """Estimate the extent of an outer- or inner-race defect from a housing acceleration
    record.

    The race is the one the diagnosis names (:func:`spallkit.diagnose.diagnose`); the
    case file's ``[defect] race``, if any, is a hint, and a record that contradicts it is
    refused with the evidence quoted. A ball or cage fault is reported, never sized. The
    shaft speed is the one measured in the record (tachometer or shaft lines) where it
    differs from the case's.

    Parameters
    ----------
    signal : Signal
        One or both channels (m/s^2), any sample rate (the mode band must lie below
        Nyquist), at least 20 ball passes.
    case : Case
        Bearing, assembly, damping and operating point (shaft speed, load); its
        ``defect``, if any, gives the race hint and is otherwise ignored.
    center_rad : float, optional
        Outer-race defect centre; default the centre of the load zone, which lies in the
        direction of the load on the inner ring (270 deg for a downward load).
    depth_m : float, optional
        Defect depth; default deep enough that balls fully destress, except where balls
        over a large defect reach its floor, where the depth is searched (>= 30 um).
    max_order : int, optional
        Largest branch ``k`` to consider; default as many as the bearing can carry.
    settings : EstimatorSettings, optional
        The thresholds (:mod:`spallkit.estimator.settings`).
    keep_views : bool, optional
        Keep the synthesized features of the chosen candidate and the runner-up
        (``views``, for the record-versus-model view of the plot): two more syntheses,
        the answer unchanged.

    Returns
    -------
    EstimateResult
        ``extent_rad`` is None when no race fault is seen (``fault["detected"]`` False)
        or the fault is not sized (a ball or cage fault, ``size_class`` "not sized");
        ``race`` names the race sized; ``candidates`` lists every hypothesis, scored or
        ruled out with a reason.

    Raises
    ------
    SignalError
        For records unfit for analysis (checked before any work).

    Examples
    --------
    >>> from spallkit import paper_case, Signal
    >>> import numpy as np
    >>> rec = Signal(32768.0, None, np.random.default_rng(0).normal(size=32768))
    >>> res = estimate_defect(rec, paper_case())  # noise only: no fault, no size
    >>> res.success, res.extent_rad, res.fault["detected"]
    (True, None, False)
    """
    hint = None if case.defect is None else case.defect.race
    first = ForwardModel(case, race=hint or "outer", center_rad=center_rad, settings=settings)
    check_record(signal, first, settings=settings)
    diagnosis = diagnose_record(signal, first.case)
    race, why = race_to_size(diagnosis, hint)
    speed_hz, source = sizing_speed(diagnosis, case.operating.shaft_speed_hz,
                                    settings=settings)
    if race is None:  # a fault that is not sized here, or one the case file contradicts
        unsized = diagnosis.fault in ("ball", "cage")
        info = FaultEvidence(detected=unsized, type=diagnosis.fault, race=None,
                             frequency_hz=diagnosis.fault_frequency_hz, expected_hz=None,
                             shaft_speed_hz=speed_hz, speed_source=source,
                             diagnosis=diagnosis.message)
        return EstimateResult(success=unsized, message=why, fault=info, answer=why,
                              size_class=NOT_SIZED if unsized else None,
                              assembly=first.assembly_description(),
                              mm_per_rad=first.arc_length_m(1.0) * 1e3)
    model = first
    if race != first.race or speed_hz != case.operating.shaft_speed_hz:
        at = replace(case, operating=replace(case.operating, shaft_speed_hz=speed_hz))
        model = ForwardModel(at, race=race, center_rad=center_rad, settings=settings)
    s1 = run_stage1(signal, model, diagnosis=diagnosis, speed_source=source,
                    settings=settings)
    cal = model.case.calibration
    which = {"assembly": model.assembly_description(),
             "calibrated": cal is not None and cal.calibrated,
             "mm_per_rad": model.arc_length_m(1.0) * 1e3}
    if not s1.detected:
        return EstimateResult(success=True, message=s1.fault.message, fault=s1.fault_info,
                              **which)
    try:
        return _stage_two(model, s1, signal, depth_m, max_order, keep_views)
    except NoEquilibriumError as exc:  # a physics dead end must not crash an analysis
        return EstimateResult(success=False, fault=s1.fault_info, race=race, message=(
            f"an {race}-race fault is present, but sizing stopped: {exc}"), **which)


def _stage_two(model: ForwardModel, s1: Stage1Result, signal: Signal, depth_m: float | None,
               max_order: int | None, keep_views: bool = False, *,
               fitted_housing: bool = False, rescaled_from: tuple[str, float] | None = None,
               memo: dict | None = None) -> EstimateResult:
    """Candidates, analysis by synthesis and the posterior (see the module docstring).
    ``fitted_housing``: the model's transfer path was fitted on this record (its own
    error widens the interval). ``rescaled_from``: the calibrated assembly's description
    and best score, where it did not reproduce the record and the model is its assembly
    treated as not calibrated (:func:`_rescaled`). ``memo``: syntheses of this physics."""
    st = model.settings
    s = model.spacing_rad
    other = None  # a search of the same record with the assembly's frequencies free
    meas = measure_record(s1, settings=st)
    tm = meas.timing
    weak = tm.separation < st.weak_separation
    if weak:  # the second event is not seen: its times, and spectra there, mean nothing
        meas = replace(meas, entry_spec=[None, None], exit_spec=[None, None])
    g = tm.gap_fraction
    close = min(g, 1.0 - g) * s < st.close_rad or weak
    if close:  # merged peaks: the detected gap is no measure of the true one
        meas = replace(meas, gap_target=None)
    # near g = 1/2 the two families have one extent but still differ in which event is the
    # entry, so both are always kept
    families = {"direct": g, "mirror": 1.0 - g}
    syn = model.synthesizer(sample_rate_hz=s1.sample_rate_hz, band=s1.band_hz,
                            channels=s1.channels, window_s=meas.window_s, reference=meas,
                            memo=memo)
    cal = model.case.calibration
    self_calibrate = st.self_calibrate and (cal is None or not cal.calibrated)
    scales = np.geomspace(1 / st.frequency_scale_range, st.frequency_scale_range,
                          st.frequency_scale_steps) if self_calibrate else None
    ctx = SearchContext(model=model, syn=syn, meas=meas, meas_mirror=meas.mirrored(),
                        fixed_depth_m=depth_m, max_order=max_order, frequency_scales=scales)
    proposals = scan_close(ctx, tm.tsa, g) if close else propose(ctx, families)
    live = [c for c in proposals if c.feasible]
    dropped = [c for c in proposals if not c.feasible]
    if close:
        scored = best_of_groups(fine_scan(ctx, live), key=lambda c: c.group[:2])
        if depth_m is None:  # where the defect floor can carry balls, depth matters
            scored = search_depth(ctx, scored)
    else:
        live, out = refine(ctx, live, families)
        dropped += out
        scored = best_of_groups(ctx.score_all(live))
    scored = polish(ctx, scored, free_depth=depth_m is None)
    # no candidate reproduces the record well: the case may lack what colours it
    lowest = min((c.score for c in scored), default=math.inf)
    poorly = bool(scored) and lowest > st.housing_trigger_score
    if (poorly and st.recalibrate_poor_fit and st.self_calibrate and not self_calibrate
            and rescaled_from is None and model.race in st.recalibrate_races):
        # a calibrated case (self-calibration on, yet not used) the record contradicts
        other = _rescaled(model, s1, signal, depth_m, max_order, keep_views, lowest,
                          syn.memo)
        if other is not None and min(c.score for c in _scored(other)) <= lowest * (
                1.0 - st.housing_min_total_gain):
            return other  # else, not better enough to replace it: weighed beside it
    if (poorly and self_calibrate and st.housing_from_record
            and model.race in st.housing_races and model.case.transfer_path is None):
        # no candidate reproduces the record: an unknown housing may colour it
        path = housing_for(ctx, scored)
        if path is not None:
            again = _stage_two(model.through(path), s1, signal, depth_m, max_order, keep_views,
                               fitted_housing=True, rescaled_from=rescaled_from)
            if again.success and again.extent_rad is not None:
                said = (f"a housing fitted with the defect, {path.n_modes} mode(s) at "
                        + ", ".join(f"{f:.0f} Hz (zeta {z:.3f})" for f, z in
                                    zip(path.frequency_hz, path.damping_ratio, strict=True)))
                return replace(again, housing=path, message=f"{again.message}; {said}",
                               assembly=f"{again.assembly}; {said}")
    if not scored:
        return EstimateResult(success=False, fault=s1.fault_info, timing=tm, race=model.race,
                              message=(
            f"an {model.race}-race fault is present but no defect size the bearing can "
            "carry reproduces it; check the load and speed in the case file"),
            assembly=model.assembly_description(), mm_per_rad=model.arc_length_m(1.0) * 1e3)
    prob = posterior(np.array([c.score for c in scored]), settings=st)
    scored = [replace(c, probability=float(p)) for c, p in zip(scored, prob, strict=True)]
    best = scored[int(np.argmax(prob))]
    conf = float(prob.max())
    notes = []
    # a free search that fitted a housing on the record saw its candidates through a path
    # this model lacks: not weighed here (above, it replaces the answer if better enough)
    alt = _scored(other) if other is not None and other.housing is None else []
    same = alt and int(other.extent_rad // s) == int(best.extent_rad // s)
    if same and abs(other.extent_rad - best.extent_rad) <= 2.0 * other.extent_std_rad:
        alt = []  # they agree (within two of the free one's spreads): it stands as it is
    if alt:  # a calibration the record does not confirm, and another answer without it:
        # one posterior over both models' candidates (the same likelihood of their scores)
        both = posterior(np.array([c.score for c in scored + alt]), settings=st)
        scored = [replace(c, probability=float(q))
                  for c, q in zip(scored, both[:len(scored)], strict=True)]
        alt = [replace(c, probability=float(q), note=FREE_SEARCH) for c, q in
               zip(alt, both[len(scored):], strict=True)]
        notes.append(f"the calibrated case reproduces this record poorly (best score "
                     f"{best.score:.2f}); with its assembly's frequencies free the record "
                     f"points to {math.degrees(other.extent_rad):.1f} deg (score "
                     f"{min(c.score for c in alt):.2f}, the frequencies scaled by "
                     f"{alt[0].predicted.scale:.3f}), and the answer weighs both")
        best = (scored + alt)[int(np.argmax(both))]
        conf = float(both.max())

    def degenerate(c: Candidate) -> bool:
        return near_a_multiple(c.extent_rad, s, settings=st)

    overlap = (degenerate(best) or any(degenerate(c) and c.probability
                                       > st.degenerate_probability for c in scored + alt)
               or tm.separation < st.overlap_separation)
    if overlap:
        notes.append("entry and exit events overlap (size near a multiple of the ball "
                     "spacing): the branch is uncertain")
    if best.score > st.poor_fit:
        notes.append(f"no candidate reproduces the record well (score {best.score:.2f}): "
                     "the model may not describe this machine")
    if rescaled_from is not None:  # a calibration the record contradicts is a caveat
        notes.append(f"the calibrated case did not reproduce this record (best score "
                     f"{rescaled_from[1]:.2f}): its assembly's frequencies were fitted again "
                     "with the defect (and, where the case has no transfer path, a housing "
                     "with them); the interval is that of a case not calibrated, and no "
                     "size is given")
    few_passes = tm.n_passes < st.trusted_passes
    if few_passes:
        notes.append(f"only {tm.n_passes} ball passes: record longer signals")
    if notes:
        conf = min(conf, st.caveat_confidence)
    shown = {id(c) for c in sorted(scored, key=lambda c: c.score)[:st.shown_candidates]}
    scored = [replace(c, predicted=replace(c.predicted, **model.mode_bands(c.extent_rad,
                                                                          c.depth_m)))
              if c.probability > st.shown_probability or id(c) in shown else c
              for c in scored]
    # Delta t of refs. 1, 2 and Section 4.4, mod(extent, s) / w_c: the measured event
    # interval corrected by the offset the synthesis found between the events and the edges.
    dt = (best.extent_rad % s) / s * tm.pass_period_s
    dt_events = families[best.family] * tm.pass_period_s
    dt_std = tm.gap_std_error * tm.pass_period_s
    others = sorted(scored + alt, key=lambda c: -c.probability) + dropped
    extent_m = model.arc_length_m(best.extent_rad)
    doubt = ("the calibrated case does not describe this record" if rescaled_from is not None
             else f"the calibrated case and the record disagree on the "
             f"{'size' if same else 'branch'}" if alt else model.timing_caveat())
    verdict = judge(np.array([c.extent_rad for c in scored + alt]),
                    np.array([c.probability for c in scored + alt]), spacing_rad=s,
                    timing_std_rad=None if close else tm.gap_std_error * s,
                    calibration_std_rad=model.offset_std_rad(), events_merged=close,
                    arc_m_per_rad=model.arc_length_m(1.0), best_extent_rad=best.extent_rad,
                    poor_fit=best.score > st.poor_fit,
                    depth_coupled=depth_m is None and (
                        model.floor_depth(best.extent_rad) > st.min_depth_m),
                    overlap=overlap, caveat=(
                        "the record is too short to trust the branch" if few_passes
                        else doubt),
                    model_std_rad=math.hypot(model.model_std_rad(), st.housing_model_std_rad
                                             if fitted_housing else 0.0),
                    other_std_rad=np.array([math.nan] * len(scored)
                                           + [other.extent_std_rad] * len(alt))
                    if alt else None,
                    settings=st)
    views = ()
    if keep_views:  # the chosen candidate and the runner-up, synthesized again to be shown
        top = sorted(scored + alt, key=lambda c: -c.probability)[:2]
        runs = syn.run([c.extent_rad for c in top], [c.depth_m for c in top])
        views = tuple((c, r[0].warped(c.predicted.scale))
                      for c, r in zip(top, runs, strict=True) if r is not None)
    # the record's start through the passes a figure shows, at the record's own rate
    raw = next(x for x in (signal.ay, signal.ax) if x is not None)
    fs0 = signal.sample_rate_hz
    n_shown = int((s1.skip_s + st.shown_passes * tm.pass_period_s) * fs0) + 2
    excerpt = (fs0, np.array(raw[:n_shown], dtype=float))
    assembly = model.assembly_description() if rescaled_from is None else rescaled_from[0]
    if self_calibrate:
        assembly += ("; self-calibrated on this record: the assembly's frequencies scaled "
                     f"by {best.predicted.scale:.3f}, fitted with the "
                     "defect")
    msg = f"{model.race}-race defect: {verdict.words}; confidence {conf:.2f}; {assembly}"
    if notes:
        msg += "; " + "; ".join(notes)
    return EstimateResult(
        success=True, message=msg, fault=s1.fault_info, race=model.race,
        extent_rad=float(best.extent_rad),
        extent_m=float(extent_m), order=best.order, family=best.family,
        depth_m=best.depth_m, delta_t_s=float(dt), delta_t_std_s=float(dt_std),
        delta_t_events_s=float(dt_events), confidence=conf, ambiguous=bool(notes),
        model_caveat=doubt,
        candidates=tuple(others), timing=tm, spectra=tuple(meas.band_psd),
        analysis_start_s=s1.skip_s, extent_interval_rad=verdict.interval_rad,
        branch_probabilities=verdict.branch_probabilities, size_class=verdict.size_class,
        bound_rad=verdict.bound_rad, answer=verdict.words, assembly=assembly,
        calibrated=cal is not None and cal.calibrated and not any(c is best for c in alt),
        mm_per_rad=model.arc_length_m(1.0) * 1e3,
        # one spread for all candidates (what a combination of records reads): the wider
        extent_std_rad=max(verdict.std_rad, other.extent_std_rad) if alt else verdict.std_rad,
        model_std_rad=model.model_std_rad(),
        views=views, excerpt=excerpt)


def _rescaled(model: ForwardModel, s1: Stage1Result, signal: Signal, depth_m: float | None,
              max_order: int | None, keep_views: bool, best_score: float, memo: dict
              ) -> EstimateResult | None:
    """The record searched again with the calibrated assembly's frequencies scaled, as a
    case that was not calibrated (``recalibrate_poor_fit``); None where it finds no size.
    Its interval carries the uncertainty of an uncalibrated case; ``memo`` holds the
    calibrated search's syntheses, which the free one reuses. The caller takes it
    where it lowers the best score by ``housing_min_total_gain`` (the calibration did not
    describe this record), and else weighs it beside the calibrated search."""
    st = model.settings
    free = ForwardModel(replace(model.case, calibration=replace(model.case.calibration,
                                                                calibrated=False)),
                        race=model.race, center_rad=model.center_rad, settings=st)
    try:
        again = _stage_two(free, s1, signal, depth_m, max_order, keep_views,
                           rescaled_from=(model.assembly_description(), best_score), memo=memo)
    except NoEquilibriumError:  # no better answer: the calibrated one stands
        return None
    if not again.success or again.extent_rad is None or not _scored(again):
        return None
    return again


def _scored(result: EstimateResult) -> list[Candidate]:
    """The candidates of an answer that were scored against the record."""
    return [c for c in result.candidates if c.feasible and math.isfinite(c.score)]
