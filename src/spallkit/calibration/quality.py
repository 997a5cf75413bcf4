"""How well a calibration fits its records, in words: when it is poor, when it is refused.

The residual is the RMS of the weighted log-spectral residual, in units of the spectral
noise of a Welch estimate (1: the fit is at the noise; :mod:`spallkit.calibration.fit`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.signal import correlate

from .settings import DEFAULT_SETTINGS, CalibrationSettings


def poor_fit_words(rms: float, tp_note: str, *,
                   settings: CalibrationSettings = DEFAULT_SETTINGS) -> str:
    """``"; the fit is poor: ..."`` where the residual is above ``settings.poor_fit_rms``
    (:class:`~spallkit.calibration.settings.CalibrationSettings`) times the
    spectral noise, with the likely reasons; ``""`` otherwise (``tp_note``: why no
    transfer path was used, if one was sought).

    Examples
    --------
    >>> poor_fit_words(1.1, "")
    ''
    >>> poor_fit_words(40.0, "").split(":")[0]
    '; the fit is poor'
    """
    if not rms > settings.poor_fit_rms:
        return ""
    why = ["the record has no sensor noise (a simulated record?), so the fit weighs "
           "spectral valleys that only an exact model reproduces",
           "the sensor sees the machine through structural resonances that the model "
           "lacks" + (" and that were not identified" if tp_note else ""),
           "the case's operating point (speed, load) is not the record's"]
    return (f"; the fit is poor: its residual is {rms:.1f} times the spectral noise "
            f"(above {settings.poor_fit_rms:g}), so the model's spectrum does not have the "
            "record's shape and the calibrated values are less certain than stated; likely "
            "reasons: "
            + "; or ".join(why))


def correlation_time(residuals: Sequence[np.ndarray]) -> float:
    """The integrated autocorrelation time of a fit's residuals, in spectral lines: how
    many lines carry as much as one independent one.

    A model's error on a spectrum is smooth in frequency (a mode a little off leaves the
    same sign over its whole width), so neighbouring lines' residuals are not independent
    and a fit that weighs each as one over-counts the data (E. Simoen, C. Papadimitriou and
    G. Lombaert, "On prediction error correlation in Bayesian model updating", J. Sound
    Vib. 332, 2013). ``tau = 1 + 2 sum_k rho_k``, summed while the autocorrelation ``rho``
    stays positive in sums of adjacent lags (the initial positive sequence, C. J. Geyer,
    Stat. Sci. 7, 1992), per residual vector, averaged weighted by its length; at least 1.

    Parameters
    ----------
    residuals : sequence of ndarray
        The weighted residuals of each spectrum of the fit, each ``(n_lines,)``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> round(correlation_time([rng.standard_normal(4000)]), 0)  # white: independent
    1.0
    >>> smooth = np.convolve(rng.standard_normal(4000), np.ones(10), "same")  # tau = 10
    >>> 6 < correlation_time([smooth]) < 16
    True
    """
    total, lines = 0.0, 0
    for r in residuals:
        r = np.asarray(r, dtype=float)
        n = r.size
        if n < 16:  # fewer than two pairs of lags: no estimate
            continue
        d = r - r.mean()
        acf = correlate(d, d, mode="full", method="fft")[n - 1:]
        if not acf[0] > 0:
            continue
        rho = acf[:2 * (n // 8)] / acf[0]
        pairs = rho[0::2] + rho[1::2]  # Geyer's sums of adjacent lags, rho_0 = 1 first
        stop = np.flatnonzero(pairs <= 0.0)
        tau = -1.0 + 2.0 * float(pairs[:stop[0] if stop.size else pairs.size].sum())
        total += n * tau
        lines += n
    return max(1.0, total / lines) if lines else 1.0
