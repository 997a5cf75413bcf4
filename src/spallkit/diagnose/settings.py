"""Every threshold of the diagnosis, named, with its reason and how it was set.

As in :mod:`spallkit.estimator.settings`, each number is marked:

* **physics**: follows from bearing kinematics or from the record (slip, resolution);
* **signal**: a standard choice of the field's signal processing (false-alarm rate,
  harmonics counted, kurtogram depth);
* **tuned**: set on the tuning stream of ``benchmarks/bench_diagnose.py`` (and the three
  MFPT development records), never on the evaluation stream or the held-out records.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..sampling import NYQUIST_FRACTION


@dataclass(frozen=True)
class DiagnoseSettings:
    """The diagnosis's thresholds (see the module docstring for the three kinds).

    Examples
    --------
    >>> DiagnoseSettings(false_alarm=1e-4).false_alarm
    0.0001
    """

    #: signal: probability that a record with no fault line is called faulty (all four
    #: families, every band and comb tried, together: each test gets its Bonferroni share).
    false_alarm: float = 1e-3
    #: signal: harmonics of the fundamental counted in a family's comb (BPFO, BPFI, 2xBSF).
    harmonics: int = 5
    #: signal: harmonics of the cage frequency counted (its higher ones meet BPFO = N_b FTF).
    cage_harmonics: int = 3
    #: signal: sidebands on each side of a BPFI (shaft) or 2xBSF (cage) harmonic.
    sidebands: int = 1
    #: physics: a measured fault order may differ from the geometric one by this fraction
    #: (rolling elements slip: 1-2 % is usual, Randall & Antoni 2011, Sec. 2.2).
    slip_fraction: float = 0.02
    #: physics: where the speed comes only from the case file, the true mean speed may
    #: differ from it by this fraction too (an induction motor's slip under load).
    case_speed_tolerance: float = 0.025
    #: signal: the envelope-spectrum floor is the running median over this many orders ...
    floor_window_orders: float = 1.0
    #: ... or over this many independent bins, if that is wider (a short record's median
    #: of a few bins is too noisy a floor: the stated false-alarm rate would not hold).
    floor_window_bins: int = 60
    #: signal: lines within this many bins of a shaft harmonic are left out of a comb
    #: where the speed is measured (shaft lines are discrete components, not faults).
    shaft_mask_bins: float = 1.5
    #: tuned: the squared envelope is clipped at this many times its median (the squared
    #: envelope of Gaussian noise exceeds 25 medians, 17 means, with probability 3e-8).
    envelope_clip: float = 25.0
    #: signal: the squared envelope spectrum is zero-padded by this factor (scalloping).
    zero_padding: int = 4
    #: signal: depth of the fast kurtogram (levels of the 1/3-binary tree).
    kurtogram_levels: int = 7
    #: tuned: the kurtogram's best bands tried (they must not overlap), besides the whole
    #: band; transients can win the kurtogram, and each band tried costs its share of the
    #: false-alarm rate.
    kurtogram_bands: int = 3
    #: signal: the kurtogram is the median of this many parts' (robust to transients).
    kurtogram_segments: int = 8
    #: physics: a demodulation band must be this many times as wide as the highest line
    #: of the combs (the squared envelope holds the differences of the band's frequencies,
    #: so a line at f needs components f apart inside the band, and room for its sidebands).
    band_width_factor: float = 1.5
    #: tuned: the demodulation band starts no lower than this fraction of the highest comb
    #: line (below it lie the shaft's and the gear mesh's lowest lines).
    band_low_fraction: float = 0.5
    #: signal: the demodulation band stays below this fraction of the sample rate.
    nyquist_fraction: float = NYQUIST_FRACTION
    #: signal: a speed profile varying less than this (max/min - 1) is taken as constant
    #: (no angular resampling).
    constant_speed_fraction: float = 2e-3
    #: tuned: a measured speed is trusted when the order spectrum of the record at that
    #: speed has its 1x line and another harmonic this many dB above their neighbourhoods.
    speed_check_db: float = 10.0
    #: tuned: a tracked (varying) speed is preferred to a steady one only when it makes
    #: the shaft's lines stand this much higher.
    speed_choice_db: float = 1.0
    #: physics: a measured mean speed further from the nominal than ``case_speed_tolerance``
    #: must make the shaft's lines stand this much sharper than the nominal speed does:
    #: sidebands and intermodulation lines of a fault (BPFI - BPFO = N_b (f_s - 2 f_c),
    #: strong on machines without unbalance) can pose as the harmonics of a wrong speed.
    far_speed_db: float = 10.0
    #: tuned: ... and stand this high in all (on records without unbalance, a fault's
    #: intermodulation lines posed as the harmonics of a speed 5-9 % off at 11-12 dB; the
    #: tuning stream's shaft lines stand 20 dB or more).
    far_speed_check_db: float = 15.0
    #: signal: fewest revolutions for measuring the speed in the signal (its lines are a
    #: bin wide: 1 / revolutions of the speed); shorter records use the nominal.
    min_speed_revolutions: float = 15.0
    #: signal: fewest cycles of a family's fundamental a record must hold for the family to
    #: be tested (the cage's are the slowest).
    min_revolutions: float = 10.0


DEFAULT_SETTINGS = DiagnoseSettings()
