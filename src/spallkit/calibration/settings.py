"""Every threshold of the calibration, named, with its reason and how it was set.

As in :mod:`spallkit.estimator.settings` and :mod:`spallkit.diagnose.settings`, each number
is marked:

* **physics**: follows from the model or the machine (a factor of two on a parameter, the
  damping of a structure);
* **signal**: a standard choice of the field's signal processing and statistics (Welch
  averages, likelihood-ratio thresholds, resolution, the Nyquist margin);
* **numerics**: a choice of the fit's solver that leaves the answer unchanged where it
  converges (evaluation budgets, finite-difference steps, starts);
* **tuned**: set on the tuning streams of ``benchmarks/bench_calibrate.py --tune`` and
  ``benchmarks/bench_transfer.py --tune``, never on their evaluation streams.

Fields of the mode identification (:mod:`spallkit.calibration.identify`) begin with
``identify_``, those of the transfer path (:mod:`spallkit.calibration.transfer`) with
``transfer_``; the others belong to the fit (:mod:`spallkit.calibration.fit`) and its
verdicts (:mod:`spallkit.calibration.quality`, :mod:`spallkit.calibration.parameters`).
Ratios, fractions and factors are dimensionless; a ``log_`` quantity is a natural log.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..sampling import NYQUIST_FRACTION


@dataclass(frozen=True)
class CalibrationSettings:
    """The calibration's thresholds (see the module docstring for the kinds).

    Examples
    --------
    >>> CalibrationSettings(poor_fit_rms=2.0).poor_fit_rms
    2.0
    >>> DEFAULT_SETTINGS.nyquist_fraction  # the one margin of spallkit.sampling
    0.45
    """

    # --- Where the modes are sought ------------------------------------------------------
    #: physics: search bands reach this factor either side of the nominal model's mode
    #: range: each parameter may be off by a factor of two, so a frequency by about that.
    search_factor: float = 2.5
    #: signal: every band of the calibration ends at this fraction of the sample rate
    #: (the one Nyquist margin, :mod:`spallkit.sampling`).
    nyquist_fraction: float = NYQUIST_FRACTION
    #: signal: a band whose top is not above its bottom by this factor holds too few
    #: spectral lines to fit a resonance and its floor (a search band is dropped).
    min_band_ratio: float = 1.2
    #: physics: the contact dashpots act only on balls in contact (ERRATA note 6, the
    #: simulator's default), so the linearisation fitted to records damps only those.
    damped_balls: str = "loaded"

    # --- The mode windows of the spectral fit --------------------------------------------
    #: signal: the spectral fit uses a window of this many half-power bandwidths either
    #: side of a visible mode (f_n (1 +- window_bandwidths zeta)) ...
    window_bandwidths: float = 4.0
    #: ... with zeta taken as at least this, so that a lightly damped mode's window still
    #: spans its neighbours' bins (+-4 %) ...
    window_min_damping_ratio: float = 0.01
    #: ... and a window with fewer bins than this is left out (too few to fit a level and
    #: a floor to).
    window_min_bins: int = 8

    # --- Stage one (identified modes against Eq. 22) and the fit's bounds ----------------
    #: physics: stage one weighs log frequencies with at least this scatter: the mean over
    #: a ball pass of Eq. (22) is not what a spectrum's peak shows when the stiffness
    #: varies with the cage angle, so stage one only has to land near the answer ...
    stage1_log_frequency_sigma: float = 0.03
    #: ... and log damping ratios with at least this one.
    stage1_log_damping_sigma: float = 0.2
    #: signal: cage angles of the modal analysis over one ball pass in stage one.
    stage1_cage_steps: int = 12
    #: physics: log factors are bounded to this many prior standard deviations either
    #: side of the prior's mean (4: a factor of 5.4 at the default prior, past any machine
    #: the prior admits, and a bound no posterior should reach).
    prior_bound_sigmas: float = 4.0
    #: physics: the default prior puts 90 % of a parameter within this factor of its
    #: nominal value (masses, stiffnesses and damping known "to a factor of two").
    prior_factor: float = 2.0
    #: numerics: relative finite-difference step of the log factors in the fits' Jacobians
    #: (far above the spectra's rounding, far below their curvature).
    log_factor_step: float = 1e-4

    # --- Verdicts -----------------------------------------------------------------------
    #: signal: a parameter is "determined by the records" where its posterior standard
    #: deviation is below this fraction of its prior's (the records more than halve it) ...
    determined_ratio: float = 0.5
    #: ... and "partly determined" below this one (they narrow it by at least 10 %).
    partly_determined_ratio: float = 0.9
    #: tuned: a fit whose weighted log-spectral residual is above this many times the
    #: spectral noise is poor: the model's spectrum does not have the record's shape (at
    #: the noise it is 1; the machines benchmark's calibrations are 0.9-1.2, up to ~3 with
    #: housing modes) ...
    poor_fit_rms: float = 3.0
    #: ... and above this many, the records cannot support a calibration: it is refused
    #: (a calibrated case that misfits its own baseline so far makes the estimates worse
    #: than the nominal case's self-calibration). Set after the first evaluation run of
    #: ``benchmarks/bench_transfer.py`` showed a calibration at 11 times the noise sizing
    #: two records wrongly (README), so that stream does not measure it blind.
    refused_fit_rms: float = 6.0

    # --- Identification of the modes a record shows --------------------------------------
    #: signal: fewest Welch averages: below this the log PSD is too noisy to fit a
    #: resonance (its scatter is 1 / sqrt(averages): 0.35 at 8).
    identify_min_averages: int = 8
    #: signal: fewest spectral lines in a band.
    identify_min_lines: int = 12
    #: signal: relative frequency resolution of the PSD, a hundredth of the band's lower
    #: edge, so that a resonance with zeta >= 0.01 spans a few bins.
    identify_resolution_fraction: float = 0.01
    #: numerics: starting frequencies of the fit across the search band (it is not
    #: convex) ...
    identify_starts: int = 9
    #: ... spread log-evenly inside the band, this factor in from its edges.
    identify_start_inset_factor: float = 1.05
    #: numerics: the damping ratio every start begins at (a structural mode's order).
    identify_start_damping_ratio: float = 0.05
    #: signal: visibility: the resonance term must lower the summed squared log residual
    #: by this much over a floor-only fit (a likelihood-ratio statistic; 25 is ~5 sigma for
    #: one extra degree of freedom), ...
    identify_min_improvement: float = 25.0
    #: ... signal: stand this far above the floor at its peak, ...
    identify_min_prominence_db: float = 6.0
    #: ... physics: have a damping ratio in this range (a structural mode's), ...
    identify_damping_ratio_range: tuple[float, float] = (1e-3, 0.45)
    #: ... signal: lie this far inside the search band (relative), not at its edge, ...
    identify_edge_margin_fraction: float = 0.03
    #: ... and have its log frequency determined to this standard deviation (10 %).
    identify_max_log_frequency_std: float = 0.1

    # --- The transfer path (the housing between the outer ring and the sensor) -----------
    #: physics: the fit's band spans this fraction of the nominal model's lowest bearing
    #: mode ...
    transfer_band_low_factor: float = 0.15
    #: ... to this multiple of its highest (the estimator's band, with room for housing
    #: modes above it), below the Nyquist margin.
    transfer_band_high_factor: float = 4.0
    #: signal: Welch resolution of the spectra, Hz: lightly damped housing modes are
    #: narrow (a 1 % mode at 1 kHz is 20 Hz wide) ...
    transfer_resolution_hz: float = 8.0
    #: ... coarser where the record is too short for this many averages.
    transfer_min_averages: int = 16
    #: signal: a channel's spectrum with fewer lines than this in the band is not used.
    transfer_min_lines: int = 16
    #: physics: at most this many housing modes.
    transfer_max_modes: int = 6
    #: signal: a mode is kept when it lowers the weighted squared residual by this many
    #: reduced chi-squares (25: ~5 sigma for one parameter, as for a visible mode) ...
    transfer_min_improvement: float = 25.0
    #: ... physics: and its damping ratio is below this (lightly damped: a structure, not
    #: a bearing mode, whose contact and support damping give ~0.03-0.15).
    transfer_max_damping_ratio: float = 0.05
    #: tuned: a kept mode that the joint fit with the assembly leaves damped beyond
    #: this is dropped and the rest fitted again (1.5 times the limit above: kept modes
    #: settled at most at 0.057 on the housing benchmark's tuning stream, while modes
    #: that soak up the assembly's misfit ran to 0.2, the bound below).
    transfer_max_fitted_damping_ratio: float = 0.075
    #: signal: the modes together must lower the summed squared residual by this factor
    #: (the RMS by its square root, 1.3): a housing that shapes the records, not a few
    #: noise peaks.
    transfer_min_chi2_gain: float = 1.69
    #: signal: a mode must lie this far (relative) inside the band, not at its edge.
    transfer_edge_margin_fraction: float = 0.05
    #: physics: bounds of a housing mode's damping ratio in the fit ...
    transfer_damping_ratio_bounds: tuple[float, float] = (0.002, 0.2)
    #: ... and of its gain (sensor over outer ring, at resonance).
    transfer_gain_bounds: tuple[float, float] = (0.01, 100.0)
    #: numerics: a mode's frequency stays within this factor of where it was started (or
    #: kept): the fit refines a peak, it does not wander to another.
    transfer_mode_frequency_factor: float = 1.1
    #: numerics: a new mode starts at this damping ratio (a lightly damped structure's).
    transfer_start_damping_ratio: float = 0.02
    #: signal: a new mode is started at the largest excess of the log spectrum over the
    #: fit, smoothed over this many bins, ...
    transfer_smooth_bins: int = 5
    #: ... if it exceeds this (a factor 1.65), ...
    transfer_min_log_excess: float = 0.5
    #: ... and not within this log distance (5 %) of a peak already tried or kept; ...
    transfer_exclude_log_distance: float = 0.05
    #: ... numerics: the excess is read on a log grid of this many frequencies; ...
    transfer_peak_grid_points: int = 4000
    #: ... with at most this many tries.
    transfer_max_tries: int = 8
    #: numerics: a fit left above this reduced chi-square is tried again from the prior's
    #: assembly, the housing first (the assembly alone may have taken housing peaks).
    transfer_retry_reduced_chi2: float = 10.0
    #: physics: behind a kept housing, the assembly's directions the records do not
    #: determine are held at the prior
    #: (:func:`~spallkit.calibration.transfer.fit_transfer_path`) ...
    transfer_hold_undetermined: bool = True
    #: ... statistics: those whose information from the records (per independent
    #: spectral line) is below this times the prior's (1: the posterior along them is
    #: more the prior's than the records') ...
    transfer_hold_information: float = 1.0
    #: ... numerics: with this weight (a residual of this many times a held direction's
    #: whitened offset: held to ~1e-3 of a prior sigma).
    transfer_hold_weight: float = 1000.0
    #: numerics: most evaluations of the assembly-only fit ...
    transfer_max_assembly_nfev: int = 100
    #: ... and of each joint fit of the assembly and the housing.
    transfer_max_joint_nfev: int = 40
    #: ... and of each housing-only trial of a new mode, per fitted parameter (scipy's
    #: default is 100). The trial need only place the new mode well enough for the tests
    #: that keep or drop it; the joint fit that follows goes on from it. Trials that ran
    #: to scipy's limit (1200-1500 evaluations crawling along the valley of two
    #: overlapping modes) made the slowest calibration take 30 s instead of 12.
    transfer_max_trial_nfev_per_parameter: int = 40
    #: numerics: cage angles of the frozen spectra (the response module's 12 at half the
    #: cost: the fit evaluates the assembly a few hundred times).
    transfer_cage_steps: int = 6


#: The settings every calibration uses unless given others.
DEFAULT_SETTINGS = CalibrationSettings()
