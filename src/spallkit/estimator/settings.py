"""Every threshold of the estimator, named, with its reason and how it was set.

The estimator is an analysis-by-synthesis search (:mod:`spallkit.estimator.search`) on
features of classical envelope analysis (:mod:`spallkit.estimator.stage1`). Its numbers
are of three kinds, marked on each field:

* **physics**: follows from the model or the paper (a scale, a margin on a mode band);
* **signal**: a standard choice of the field's signal processing (filter orders, false-alarm
  rates, resolution);
* **tuned**: set on the tuning stream of ``benchmarks/bench_estimate.py --tune`` (seed 1)
  and never on the evaluation stream, which is kept apart to report accuracy.

Angles are in radians (cage travel), depths in metres, times in seconds; the comment gives
the value in the unit it was thought in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..sampling import NYQUIST_FRACTION

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class EstimatorSettings:
    """The estimator's thresholds (see the module docstring for the three kinds).

    Examples
    --------
    >>> import math
    >>> strict = EstimatorSettings(self_calibrate=False, interval_level=0.95)
    >>> strict.interval_level, round(math.degrees(strict.close_rad), 1)
    (0.95, 5.0)
    """

    # --- Stage 1: record preparation -----------------------------------------------------
    #: signal: records sampled faster than this multiple of the analysis band's top are
    #: decimated (zero-phase FIR) first, so that the cost does not grow with the rate.
    analysis_oversampling: float = 2.5
    #: physics: the analysis band spans this fraction of the lowest bearing mode ...
    band_low_factor: float = 0.25
    #: ... to this multiple of the highest (a defect lowers the y modes: Fig. 3b, d) ...
    band_high_factor: float = 2.0
    #: ... and starts above this many ball-pass harmonics (the defect's own low lines).
    band_min_pass_harmonics: float = 10.0
    #: signal: the band's top stays below this fraction of the sample rate (Nyquist margin).
    band_nyquist_fraction: float = NYQUIST_FRACTION
    #: physics: the record must resolve the highest bearing mode with this margin.
    required_band_margin: float = 1.2
    #: signal: cage-angle resolution of the defect-free modal analysis behind the band.
    band_cage_steps: int = 36
    #: signal: fewest ball passes a record must hold.
    min_passes: int = 20
    #: signal: the start-up skip drops at least this long ...
    min_skip_s: float = 0.05
    #: ... or this fraction of the record if it is shorter, ...
    min_skip_fraction: float = 0.1
    #: ... and more while the pass-averaged band level is above this multiple of its
    #: median, ...
    transient_level: float = 2.0
    #: ... searched over at most this fraction of the record.
    max_skip_fraction: float = 1.0 / 3.0

    # --- Stage 1: fault detection -------------------------------------------------------
    #: signal: envelope line prominence (dB over the median) a race fault needs.
    fault_threshold_db: float = 10.0
    #: signal: relative search width of the first two lines of the race's ball-pass
    #: frequency (covers slip of a few %).
    fault_line_width: float = 0.04
    #: signal: relative search width of the other harmonics, given the fault frequency.
    harmonic_line_width: float = 0.01
    #: signal: false alarms per record allowed for the main line and for its harmonic.
    fault_false_alarm: float = 1e-3
    harmonic_false_alarm: float = 1e-2
    #: signal: the harmonic may be this many dB weaker than the main line's threshold.
    harmonic_relief_db: float = 3.0
    #: physics: a fault record's band level is at least this multiple (20 dB) of what the
    #: defect-free model predicts in the same channels.
    healthy_margin: float = 10.0
    #: physics: the defect-free prediction is simulated this long after settling.
    healthy_duration_s: float = 0.41

    # --- Stage 1: event timing ----------------------------------------------------------
    #: signal: synchronous-average resolution, bins per ball pass.
    tsa_bins: int = 400
    #: signal: circular smoothing of the synchronous average, bins.
    tsa_smooth_bins: int = 5
    #: signal: two event peaks must be this far apart, in passes.
    min_event_separation: float = 0.03
    #: signal: each event is timed in a window of this fraction of the shorter gap.
    event_window_fraction: float = 0.8
    #: signal: an event's onset is its first crossing of this fraction of its height.
    onset_level: float = 0.5
    #: signal: ball-pass tracking band, relative half-width around the pass frequency
    #: (wide enough to follow the pass-to-pass speed fluctuation of slip).
    tracking_width: float = 0.25
    #: signal: an inner-race fault's envelope carries sidebands at the shaft speed (the
    #: defect turns through the load zone, Randall & Antoni 2011, Sec. 2.2): its tracking
    #: band's half-width is at most this fraction of the sideband spacing f_s / f_bpi.
    sideband_tracking_fraction: float = 0.5
    #: signal: a measured shaft speed replaces the case file's where they differ by more
    #: than this fraction (a smaller difference moves no fault line out of its bin).
    speed_update_fraction: float = 0.002
    #: physics: without a measured speed, a race fault's line further than this from its
    #: nominal frequency gives the speed (slip moves the line by about 1 %: Randall &
    #: Antoni 2011, Sec. 2.2).
    fault_line_speed_fraction: float = 0.012
    #: signal: an inner-race fault's passes are timed only where its events reach this
    #: fraction of the strong passes' level (the ``loaded_pass_quantile`` of the per-pass
    #: event maxima): outside the load zone the balls barely touch the defect.
    loaded_pass_level: float = 0.35
    loaded_pass_quantile: float = 0.9
    #: signal: an inner-race event's synchronous-average peak is sought up to this long
    #: after its edge (the rise of its ring-down; the outer race's 1 % of a pass).
    event_late_s: float = 0.5e-3

    # --- Features -----------------------------------------------------------------------
    #: signal: longest ring-down window after an event, ...
    ring_window_max_s: float = 2.0e-3
    #: ... and at most this fraction of the shorter gap between the events.
    ring_window_fraction: float = 0.8
    #: signal: Welch resolution of the mode-band spectra (the paper's 128 Hz, Section 4.5).
    psd_resolution_hz: float = 128.0
    #: signal: the synthetic synchronous average is blurred by a Gaussian of this fraction
    #: of a pass before matching: the smear of slip and tracking jitter in a record.
    tsa_blur: float = 0.008

    # --- Synthesis (forward model) ------------------------------------------------------
    #: physics: settling time of a simulation started at the static equilibrium: the
    #: support modes' start-up transient (~0.03 s) has died out by then.
    settle_s: float = 0.04
    #: tuned: length of the tiled synthetic records (rounded to a power of two samples).
    #: Their features are periodic steady states with no filter edges, so the length only
    #: sets how many passes the Welch segments and event spectra see: 0.0625, 0.125 and
    #: 0.25 s gave the same answers on the tuning stream; 0.125 s keeps >= 6 passes.
    tile_s: float = 0.125
    #: tuned: an inner-race candidate is synthesised over this many shaft revolutions
    #: (its load-zone passes, several per revolution, are what its features average).
    inner_revolutions: int = 4
    #: physics: a synthetic event is sought this far inside its geometric edge: balls de-
    #: and restress a few degrees inside the edges, up to ~7 deg where they sink gradually
    #: into a large defect (10 deg).
    event_reach_rad: float = 10.0 * _DEG
    #: tuned: tolerance of the synthetic integrations (scores agree with rtol 5e-7 to ~1 %).
    synth_rtol: float = 1e-5
    #: signal: cage angles of the quasi-static feasibility probe over one ball spacing.
    probe_cage_steps: int = 24
    #: signal: cage angles over one period of the mode bands shown for candidates.
    shown_cage_steps: int = 72

    # --- Search: proposals and refinement -----------------------------------------------
    #: physics: Stribeck's factor for the most loaded ball of the de-/restressing offset
    #: (zero clearance, Harris and Kotzalas Sec. 7.2).
    offset_stribeck: float = 4.37
    #: physics: a depth at which balls fully destress: this many Hertz deflections of the
    #: most loaded ball ...
    deep_deflections: float = 10.0
    #: ... or this multiple of the floor depth, whichever is larger.
    floor_margin: float = 1.3
    #: physics: the probe depth of the floor search (deeper than any ball sinks).
    probe_depth_m: float = 1e-3
    #: tuned: shallowest defect considered; shallower floors let a large defect mimic a
    #: smaller one (its balls rest on the floor), and spalls are rarely that shallow.
    min_depth_m: float = 30e-6
    #: tuned: depth levels (geometric, min_depth_m to the floor) at which a proposal whose
    #: balls can reach the floor is refined.
    depth_levels: int = 4
    #: physics: no proposal beyond this extent ...
    max_extent_rad: float = 359.0 * _DEG
    #: ... and branches up to this extent when no max_order is given (300 deg).
    branch_span_rad: float = 300.0 * _DEG
    #: tuned: rounds of timing refinement and the largest move of one round (5 deg); a
    #: step over twice that means the synthetic events were mistimed, and it is ignored.
    refine_rounds: int = 2
    max_move_rad: float = 5.0 * _DEG
    #: physics: refinement keeps this far inside its branch (0.25 deg).
    branch_margin_rad: float = 0.25 * _DEG
    #: tuned: weight of the entry-exit timing residual added to the spectral score where
    #: Stage 1's timing is trusted: 0.05 per deg^2, the score of a 22 % RMS log-spectral
    #: misfit for 1 deg; the spectra alone are flat within ~2 deg for some defects.
    timing_weight_per_rad2: float = 0.05 / _DEG**2

    # --- Search: close events -----------------------------------------------------------
    #: tuned: detected events closer than this (5 deg of cage travel, mod s) merge: they
    #: are timed by matching whole synchronous averages instead.
    close_rad: float = 5.0 * _DEG
    #: tuned: a second synchronous-average peak below this fraction of the first is lost.
    weak_separation: float = 0.1
    #: physics: ... and then the true mod(extent, s) is searched up to this far from 0 or s
    #: (events are seen up to ~7 deg inside the edges, so a 5 deg gap can hide ~12 deg).
    close_window_rad: float = 13.0 * _DEG
    #: tuned: the coarse synchronous-average scan of the close window: first point, step.
    close_coarse_start_rad: float = 0.75 * _DEG
    close_coarse_step_rad: float = 1.5 * _DEG
    #: tuned: smallest extent scanned (0.5 deg).
    min_extent_rad: float = 0.5 * _DEG
    #: tuned: the fine spectral scan keeps this many branches and sides, steps this far
    #: (0.5 deg), then looks again at quarter steps around each best.
    fine_keep: int = 8
    fine_step_rad: float = 0.5 * _DEG
    #: tuned: depth grid of the close path (levels below the floor) and parabolic steps.
    depth_grid_levels: int = 5
    depth_parabola_steps: int = 2

    # --- Search: polish -----------------------------------------------------------------
    #: tuned: candidates polished, half-width of the line scan (2 deg), its step and the
    #: compass search's first extent step (0.25 deg), the log-depth step that goes with
    #: it, and most iterations. The two best scores are kept: the gap between the best and
    #: the runner-up sets the confidence (on the tuning stream a third changed no answer
    #: and no confidence; polishing only the best raised four confidences).
    polish_keep: int = 2
    polish_scan_rad: float = 2.0 * _DEG
    polish_step_rad: float = 0.25 * _DEG
    polish_log_depth: float = 0.15
    polish_iterations: int = 14

    # --- Posterior and verdict ----------------------------------------------------------
    #: tuned: effective number of independent spectral values behind a score. A score S is
    #: a mean squared log-spectral residual, a variance estimate, so the profile
    #: likelihood of a candidate is S^(-n/2).
    effective_points: float = 8.0
    #: tuned: a best score above this (RMS log residual 1, a factor 2.7) means no
    #: candidate reproduces the record: the model does not describe it well. On the
    #: machines stream, right answers scored up to ~0.8 once the roughness background is
    #: fitted, and answers from an assembly off by a factor of two mostly above 1.
    poor_fit: float = 1.0
    #: physics: timing within this of 0 or of the ball spacing (3 deg): entry and exit
    #: overlap, the degenerate zone.
    degenerate_rad: float = 3.0 * _DEG
    #: tuned: a degenerate candidate this probable makes the branch uncertain ...
    degenerate_probability: float = 0.05
    #: ... as does a second event weaker than this fraction of the first.
    overlap_separation: float = 0.05
    #: signal: fewer timed passes than this make the timing weak.
    trusted_passes: int = 10
    #: tuned: confidence cap when the answer carries a caveat.
    caveat_confidence: float = 0.5
    #: signal: candidates shown with their predicted mode bands: the best few, and any
    #: more probable than this.
    shown_candidates: int = 3
    #: output: ball passes of the record a result keeps for its figure (``.plot()``).
    shown_passes: int = 3
    shown_probability: float = 1e-3

    #: physics: a real bearing's roughness adds the machine's stationary response to every
    #: record (its healthy modes); the spectral fits give it a free level beside each
    #: candidate (``compare``'s background), so that it is not mistaken for the defect's.
    roughness_background: bool = True

    # --- Self-calibration (no calibrated assembly) ---------------------------------------
    #: physics: where the case was not calibrated, fit a frequency scale of the assembly
    #: jointly with each candidate (its masses and stiffnesses are known to a factor of
    #: two, so its modes to about that); off: trust the nominal assembly.
    self_calibrate: bool = True
    #: physics: the scale's range (a factor of two either way); tuned: its grid (13
    #: log-spaced steps of 12 %, refined by a parabola, gave the answers of 25).
    frequency_scale_range: float = 2.0
    frequency_scale_steps: int = 13
    #: physics: without a transfer path, fit the housing's with the defect
    #: (:mod:`spallkit.estimator.housing`) where no candidate reproduces the record; off:
    #: the outer ring's spectra as they are.
    housing_from_record: bool = True
    #: signal: "reproduces poorly": a best score above 0.5, half the poor-fit note's 1.0
    #: (the self-calibrated scores of the machines benchmark, without a housing, lie
    #: mostly below it); chosen, not tuned.
    housing_trigger_score: float = 0.5
    #: tuned: the races it is used for. On the inner-race tuning stream behind a housing
    #: (benchmarks/bench_inner.py --tune --housing, 40 records) it gave 3 more right
    #: branches but one wrong "sized" answer and a lower coverage, so the inner race is
    #: sized without it.
    housing_races: tuple = ("outer",)
    #: signal: the path is fitted with each of this many best candidates of the first
    #: search, and the best fit searched through again.
    housing_candidates: int = 4
    #: physics: a housing's modes: 1 to 4, lightly damped (a structure: zeta 0.003 to
    #: 0.05; the bearing's own modes are damped more), gains 0.05 to 20 of the direct term.
    housing_max_modes: int = 4
    housing_min_damping: float = 0.003
    housing_max_damping: float = 0.05
    housing_min_gain_factor: float = 0.05
    housing_max_gain_factor: float = 20.0
    #: physics: modes may lie this factor outside the analysis band (their skirts reach in).
    housing_band_margin: float = 1.5
    #: signal: each new mode starts at the best of a log grid over the band, at this
    #: damping and these gains, then all are refined together (at most this many steps).
    housing_start_points: int = 48
    housing_start_damping: float = 0.02
    housing_start_gains: tuple = (0.5, 2.0)
    housing_start_scales: int = 5
    housing_refined_starts: int = 3
    housing_max_iterations: int = 40
    #: signal: a mode is kept where it lowers the candidate's score by this share of what
    #: is left of it (10 %: chosen, not tuned).
    housing_min_gain: float = 0.1
    #: tuned: the housing is used where it lowers the best score by this share (30 %; on
    #: the machines benchmark's tuning stream, without a housing, it then changes no
    #: answer).
    housing_min_total_gain: float = 0.3

    # --- A calibration the record contradicts --------------------------------------------
    #: physics: a calibrated case whose best candidate reproduces the record poorly (a
    #: score above ``housing_trigger_score``) is searched again with its frequencies
    #: scaled, as a case that was not calibrated (and, without a transfer path, with a
    #: housing fitted on the record where that search asks for one): a healthy baseline
    #: fixes the assembly's mode frequencies, not how they move with the load, nor a
    #: housing it does not show, so a calibration can fit its baseline and be wrong on
    #: the defect. The rescaled answer is kept where it lowers the best score by
    #: ``housing_min_total_gain``, and is then never "sized"; off: the calibration is
    #: trusted. Needs ``self_calibrate``.
    recalibrate_poor_fit: bool = True
    #: tuned: the races it is used for: measured on the outer race (the housing
    #: benchmark, benchmarks/bench_transfer.py --tune) only.
    recalibrate_races: tuple = ("outer",)

    # --- Intervals and size classes -----------------------------------------------------
    #: signal: coverage of the reported extent interval.
    interval_level: float = 0.9
    #: tuned: standard deviation of the estimator's own error within the right branch
    #: (model and search), added to the timing and calibration terms; set on the tuning
    #: stream of machines (benchmarks/bench_calibrate.py --tune) so that the intervals
    #: cover as stated (0.6 deg).
    extent_floor_std_rad: float = 0.6 * _DEG
    #: tuned: added where balls over the defect can reach its floor and the depth is
    #: searched: depth and extent then shape the events together (1.2 deg).
    floor_contact_std_rad: float = 1.2 * _DEG
    #: tuned: the inner race's own within-branch error, added to its intervals in
    #: quadrature: its synthesis averages four revolutions of a defect that turns through
    #: the load zone, and its events are timed in the loaded passes alone (set on the
    #: inner-race tuning stream, benchmarks/bench_inner.py --tune, so that its intervals
    #: cover as stated: 1.0 deg).
    inner_model_std_rad: float = 1.0 * _DEG
    #: physics: an inner-race defect seen through a transfer path is never "sized": the
    #: housing's ring-down moves the timed entry and exit (benchmarks/bench_inner.py
    #: --tune --housing --baseline: five of 19 "sized" answers 5.9 to 13.1 deg off, with
    #: intervals a few degrees wide); False sizes it as any other
    inner_through_path_unsized: bool = True
    #: tuned: the error of such an inner-race extent, added to its intervals in
    #: quadrature (the ring-down's shift of the timed events, which the synthesis through
    #: the same path does not undo; set on that tuning stream so that its intervals cover
    #: as stated).
    inner_path_model_std_rad: float = 4.0 * _DEG
    #: tuned: the error of an answer found behind a housing fitted on the record itself
    #: (:mod:`spallkit.estimator.housing`), added in quadrature: the path is a nuisance
    #: fitted with the defect, and its own error moves the extent (set on the housing
    #: benchmark's tuning stream, benchmarks/bench_transfer.py --tune, so that its
    #: intervals cover as stated).
    housing_model_std_rad: float = 1.5 * _DEG
    #: tuned: the same where the events merge and the timing is not used (1 deg).
    close_extent_std_rad: float = 1.0 * _DEG
    #: physics: relative uncertainty of the load-deflection factor in a case that was not
    #: calibrated: a factor of two at 90 % (the brief's "known to a factor of two").
    uncalibrated_log_std: float = math.log(2.0) / 1.6448536269514722
    #: signal: the best branch must hold this much probability for a "sized" answer.
    sized_probability: float = 0.9


#: The settings every estimate uses unless given others.
DEFAULT_SETTINGS = EstimatorSettings()
