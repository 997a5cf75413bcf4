"""Spectral features of simulated records for sweeps.

The rigid-body bearing modes of Section 3.4 (``x2``, ``y2``) are what the low-frequency
entry and exit events ring at (Section 4.5). The features here describe where the signal's
energy sits in their band, for the horizontal and vertical channels. The band is the
estimator's analysis band of the simulated machine
(:meth:`spallkit.estimator.forward.ForwardModel.analysis_band`): one definition of the
mode band, which follows the bearing instead of a fixed 1-5 kHz.
"""

from __future__ import annotations

import numpy as np

from ..signal import welch_spectrum


def spectral_features(
    ax: np.ndarray | None,
    ay: np.ndarray | None,
    *,
    sample_rate_hz: float,
    band_hz: tuple[float, float],
    resolution_hz: float = 128.0,
) -> dict[str, float]:
    """Band peak and centroid frequencies (Hz) and RMS (m/s^2) of each channel given.

    Keys: ``rms_ax_m_per_s2``, ``peak_ax_hz``, ``centroid_ax_hz`` and the same for ``ay``;
    a missing channel gives NaN values, so that tables stay rectangular.
    """
    out: dict[str, float] = {}
    lo, hi = band_hz
    for name, x in (("ax", ax), ("ay", ay)):
        if x is None:
            out.update({f"rms_{name}_m_per_s2": float("nan"), f"peak_{name}_hz": float("nan"),
                        f"centroid_{name}_hz": float("nan")})
            continue
        x = np.asarray(x, dtype=float)
        spec = welch_spectrum(x, sample_rate_hz=sample_rate_hz, resolution_hz=resolution_hz)
        out[f"rms_{name}_m_per_s2"] = float(np.sqrt(np.mean((x - x.mean()) ** 2)))
        out[f"peak_{name}_hz"] = spec.band_peak_hz(lo, hi)
        out[f"centroid_{name}_hz"] = spec.band_centroid_hz(lo, hi)
    return out


def simulation_features(result, *, resolution_hz: float = 128.0) -> dict[str, float]:
    """:func:`spectral_features` of a :class:`~spallkit.model.dynamics.SimulationResult`,
    in the mode band of its machine."""
    from ..estimator.forward import ForwardModel

    a = result.sensor_acceleration
    fs = 1.0 / float(result.time_s[1] - result.time_s[0])
    band = ForwardModel(result.system.case).analysis_band(fs)
    return spectral_features(a[:, 0], a[:, 1], sample_rate_hz=fs, band_hz=band,
                             resolution_hz=resolution_hz)
