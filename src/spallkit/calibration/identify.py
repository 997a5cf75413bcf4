"""Identification of the rigid-body modes that a record shows (output-only).

The modes are found by a parametric fit of the measured spectrum: in a search band around
each mode the model expects, the Welch PSD of a channel is fitted, in the log domain, by
the acceleration response of a single-degree-of-freedom resonator to broadband excitation
plus a white floor,

    S(f) = a f^4 / ((f_n^2 - f^2)^2 + (2 zeta f_n f)^2) + b,

which is the frequency-domain counterpart of fitting damped exponentials to ring-downs
(matrix pencil, Hua and Sarkar 1990; ESPRIT, Roy and Kailath 1989): both give ``f_n`` and
``zeta`` of each pole. A fit of the spectrum was preferred because the records of interest
are stationary (roughness) or nearly so, and because a log-spectral fit weighs every
frequency bin with the known statistics of an averaged periodogram. References: R.
Pintelon and J. Schoukens, *System Identification: A Frequency Domain Approach*, 2nd ed.
(Wiley-IEEE, 2012), ch. 7 and 15 (frequency-domain estimators; noise-only inputs); J. S.
Bendat and A. G. Piersol, *Random Data*, 4th ed. (Wiley, 2010), Sec. 8.5 (the normalised
random error of a Welch PSD, ``1 / sqrt(n_d)`` for ``n_d`` averages, so that the log PSD
has a standard deviation of about ``1 / sqrt(n_d)``); for the half-power check, D. J.
Ewins, *Modal Testing*, 2nd ed. (Research Studies Press, 2000), Sec. 4.3.

Each fit starts from several frequencies across the band (the fit is not convex) and keeps
the best. A mode counts as *visible* only when the resonance explains the band far better
than a floor alone, stands clear of the floor, has a physical damping ratio and is not
pinned to the band's edge; otherwise the result says why it is not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ..signal import welch_spectrum
from .settings import DEFAULT_SETTINGS, CalibrationSettings


def sdof_psd(frequency_hz: np.ndarray, f_n: float, zeta: float, a: float, b: float
             ) -> np.ndarray:
    """Acceleration PSD of a single resonator under broadband force, plus a white floor.

    Examples
    --------
    >>> f = np.array([10.0, 100.0, 1000.0])
    >>> p = sdof_psd(f, 100.0, 0.05, 1.0, 0.0)
    >>> bool(p[1] > p[0] and p[1] > p[2])  # the peak is at the natural frequency
    True
    """
    f2 = frequency_hz ** 2
    return a * f2 ** 2 / ((f_n ** 2 - f2) ** 2 + (2 * zeta * f_n) ** 2 * f2) + b


@dataclass(frozen=True)
class IdentifiedMode:
    """One resonance fitted in one channel's spectrum."""

    label: str  # the model's mode it is matched to: x1, x2, y1, y2
    channel: str  # ax or ay
    visible: bool
    frequency_hz: float
    frequency_std_hz: float
    damping_ratio: float
    damping_ratio_std: float
    prominence_db: float
    improvement: float  # drop of the summed squared, weighted log residual over a floor
    band_hz: tuple[float, float]
    note: str = ""

    def to_dict(self) -> dict:
        return {"label": self.label, "channel": self.channel, "visible": self.visible,
                "frequency_hz": self.frequency_hz, "frequency_std_hz": self.frequency_std_hz,
                "damping_ratio": self.damping_ratio,
                "damping_ratio_std": self.damping_ratio_std,
                "prominence_db": self.prominence_db, "band_hz": list(self.band_hz),
                "note": self.note}


@dataclass(frozen=True)
class ModeIdentification:
    """The modes a record shows, with the spectra they were fitted on."""

    modes: tuple[IdentifiedMode, ...]
    #: per (label, channel): (frequency_hz, psd, averages) of the fitted band
    spectra: dict = field(default_factory=dict)

    @property
    def visible(self) -> tuple[IdentifiedMode, ...]:
        return tuple(m for m in self.modes if m.visible)

    def to_dict(self) -> dict:
        return {"modes": [m.to_dict() for m in self.modes]}


def band_spectrum(x: np.ndarray, sample_rate_hz: float, band_hz: tuple[float, float], *,
                  settings: CalibrationSettings = DEFAULT_SETTINGS):
    """Welch PSD of ``x`` in ``band_hz`` at a resolution set by the band (a hundredth of
    its lower edge), coarser where the record is too short for
    ``settings.identify_min_averages`` averages.

    Returns ``(frequency_hz, psd, averages)``."""
    x = np.asarray(x, dtype=float)
    # half-overlapping segments: n samples give 2 n / nperseg - 1 averages
    # (0.1 % coarser than the fewest averages need: the rounding of the segment length
    # must not cost the last one)
    res = max(settings.identify_resolution_fraction * band_hz[0],
              sample_rate_hz * (settings.identify_min_averages + 1) / (2 * x.size) * 1.001)
    sp = welch_spectrum(x - x.mean(), sample_rate_hz=sample_rate_hz, resolution_hz=res,
                        detrend=False)
    nperseg = max(8, int(round(sample_rate_hz / res)))
    averages = max(1, 2 * x.size // nperseg - 1)  # half-overlapping segments
    keep = (sp.frequency_hz >= band_hz[0]) & (sp.frequency_hz <= band_hz[1])
    return sp.frequency_hz[keep], sp.psd[keep], averages


def _fit(f, logp, sigma, f0, band, settings: CalibrationSettings):
    """Best SDOF + floor fit from one start; parameters are logs, bounded to the band.

    The level starts a twentieth of the floor, the floor at the spectrum's 20th
    percentile, both with bounds wide enough never to hold a fit that means anything."""
    lo, hi = math.log(band[0]), math.log(band[1])
    p_floor = float(np.exp(np.percentile(logp, 20)))
    x0 = [math.log(f0), math.log(settings.identify_start_damping_ratio),
          math.log(max(p_floor, 1e-300) * 0.05),
          math.log(max(p_floor, 1e-300))]

    def residual(x):
        model = sdof_psd(f, math.exp(x[0]), math.exp(x[1]), math.exp(x[2]), math.exp(x[3]))
        return (np.log(np.maximum(model, 1e-300)) - logp) / sigma

    bounds = ([lo, math.log(settings.identify_damping_ratio_range[0] / 3), x0[2] - 60,
               x0[3] - 40],
              [hi, math.log(0.9), x0[2] + 60, x0[3] + 20])
    return least_squares(residual, x0, bounds=bounds, x_scale=[0.05, 0.5, 2.0, 2.0])


def identify_mode(x: np.ndarray, sample_rate_hz: float, band_hz: tuple[float, float], *,
                  label: str, channel: str, settings: CalibrationSettings = DEFAULT_SETTINGS
                  ) -> tuple[IdentifiedMode, tuple]:
    """Fit the strongest resonance of one channel in ``band_hz``.

    Returns the mode (``visible`` False, with a ``note``, where the band shows none) and
    the fitted spectrum ``(frequency_hz, psd, averages)``. The band ends at the Nyquist
    margin (``settings.nyquist_fraction``), and its lower edge is kept positive (the fit
    works in logs).
    """
    st = settings
    band = (max(band_hz[0], 1e-6), min(band_hz[1], st.nyquist_fraction * sample_rate_hz))
    nan = float("nan")
    f, p, n_avg = band_spectrum(x, sample_rate_hz, band, settings=st)
    spectrum = (f, p, n_avg)

    def refused(note):
        return IdentifiedMode(label, channel, False, nan, nan, nan, nan, nan, 0.0, band,
                              note), spectrum

    if f.size < st.identify_min_lines or band[1] <= st.min_band_ratio * band[0]:
        return refused(f"the band {band[0]:.0f}-{band[1]:.0f} Hz holds too few spectral "
                       "lines (record too short or sample rate too low)")
    if n_avg < st.identify_min_averages:
        return refused(f"only {n_avg} spectral averages; record a longer signal")
    ok = p > 0
    f, logp = f[ok], np.log(p[ok])
    sigma = 1.0 / math.sqrt(n_avg)  # Bendat and Piersol: log-PSD scatter of n averages
    floor_only = float(np.sum(((logp - np.mean(logp)) / sigma) ** 2))
    inset = st.identify_start_inset_factor
    starts = np.geomspace(band[0] * inset, band[1] / inset, st.identify_starts)
    best = min((_fit(f, logp, sigma, f0, band, st) for f0 in starts), key=lambda r: r.cost)
    f_n, zeta, a, b = (math.exp(v) for v in best.x)
    chi2 = 2.0 * best.cost
    improvement = floor_only - chi2
    peak = sdof_psd(np.array([f_n]), f_n, zeta, a, 0.0)[0]
    prominence = 10 * math.log10(1.0 + peak / max(b, 1e-300))
    dof = max(1, f.size - 4)
    scale = max(1.0, chi2 / dof)  # model error widens the uncertainty (Birge ratio)
    # pseudo-inverse: a floor far below the resonance leaves its own parameter undetermined
    # (a zero column), which must not make the frequency look undetermined
    cov = np.linalg.pinv(best.jac.T @ best.jac) * scale
    s_logf, s_logz = math.sqrt(max(cov[0, 0], 0.0)), math.sqrt(max(cov[1, 1], 0.0))
    notes = []
    if improvement < st.identify_min_improvement:
        notes.append("no resonance stands out of the floor")
    elif prominence < st.identify_min_prominence_db:
        notes.append(f"the resonance is only {prominence:.1f} dB above the floor")
    if not st.identify_damping_ratio_range[0] <= zeta <= st.identify_damping_ratio_range[1]:
        notes.append(f"damping ratio {zeta:.3g} is not that of a structural mode")
    margin = st.identify_edge_margin_fraction
    if not band[0] * (1 + margin) < f_n < band[1] * (1 - margin):
        notes.append("the fit runs into the edge of the search band")
    if not s_logf < st.identify_max_log_frequency_std:
        notes.append(f"the frequency is not determined to "
                     f"{100 * st.identify_max_log_frequency_std:g} %")
    mode = IdentifiedMode(label, channel, not notes, f_n, f_n * s_logf, zeta, zeta * s_logz,
                          prominence, improvement, band, "; ".join(notes))
    return mode, spectrum


def identify_modes(channels, sample_rate_hz: float, search_bands: dict[str, tuple[float, float]],
                   *, settings: CalibrationSettings = DEFAULT_SETTINGS) -> ModeIdentification:
    """Identify the modes of ``search_bands`` (label -> band in Hz) in the channels.

    Parameters
    ----------
    channels : (ax, ay)
        The record's channels in m/s^2, either may be None. The x modes are sought in
        ``ax``, the y modes in ``ay``: the paper's modes are dominated by one direction
        (its ``k_xy`` is much smaller than ``k_xx`` and ``k_yy``, Section 4.3).
    sample_rate_hz : float
    search_bands : dict
        E.g. ``{"x2": (1500.0, 6000.0)}``.
    settings : CalibrationSettings, optional
        The thresholds (``identify_*``, the Nyquist margin).

    Examples
    --------
    >>> import scipy.signal as ss
    >>> fs, rng = 8192.0, np.random.default_rng(0)
    >>> w = 2 * np.pi * 600.0  # a 600 Hz mode, zeta 0.02, under white force
    >>> sys = ss.lti([-w * w, 0, 0], [1, 2 * 0.02 * w, w * w])  # acceleration response
    >>> _, y, _ = ss.lsim(sys, rng.normal(size=32768), np.arange(32768) / fs)
    >>> ident = identify_modes([y, None], fs, {"x2": (300.0, 1500.0)})
    >>> m = ident.modes[0]
    >>> m.visible, round(m.frequency_hz / 600.0, 2), round(m.damping_ratio, 2)
    (True, 1.0, 0.02)
    """
    modes, spectra = [], {}
    for label, band in search_bands.items():
        ch = 0 if label.startswith("x") else 1
        x = channels[ch]
        name = ("ax", "ay")[ch]
        if x is None:
            nan = float("nan")
            modes.append(IdentifiedMode(label, name, False, nan, nan, nan, nan, nan, 0.0,
                                        tuple(band), f"the record has no {name} channel"))
            continue
        mode, spectrum = identify_mode(x, sample_rate_hz, band, label=label, channel=name,
                                       settings=settings)
        modes.append(mode)
        spectra[(label, name)] = spectrum
    return ModeIdentification(tuple(modes), spectra)
