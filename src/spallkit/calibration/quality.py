"""How well a calibration fits its records, in words: when it is poor, when it is refused.

The residual is the RMS of the weighted log-spectral residual, in units of the spectral
noise of a Welch estimate (1: the fit is at the noise; :mod:`spallkit.calibration.fit`).
"""

from __future__ import annotations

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
