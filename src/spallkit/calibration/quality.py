"""How well a calibration fits its records, in words: when it is poor, when it is refused.

The residual is the RMS of the weighted log-spectral residual, in units of the spectral
noise of a Welch estimate (1: the fit is at the noise; :mod:`spallkit.calibration.fit`).
"""

from __future__ import annotations

#: A fit whose weighted log-spectral residual is above this many times the spectral noise
#: is poor: the model's spectrum does not have the record's shape (at the noise it is 1;
#: the machines benchmark's calibrations are 0.9-1.2, up to ~3 with housing modes).
POOR_FIT_RMS = 3.0
#: ... and above this many, the records cannot support a calibration: it is refused
#: (a calibrated case that misfits its own baseline so far makes the estimates worse than
#: the nominal case's self-calibration).
REFUSED_FIT_RMS = 6.0


def poor_fit_words(rms: float, tp_note: str) -> str:
    """``"; the fit is poor: ..."`` where the residual is above ``POOR_FIT_RMS`` times the
    spectral noise, with the likely reasons; ``""`` otherwise (``tp_note``: why no
    transfer path was used, if one was sought).

    Examples
    --------
    >>> poor_fit_words(1.1, "")
    ''
    >>> poor_fit_words(40.0, "").split(":")[0]
    '; the fit is poor'
    """
    if not rms > POOR_FIT_RMS:
        return ""
    why = ["the record has no sensor noise (a simulated record?), so the fit weighs "
           "spectral valleys that only an exact model reproduces",
           "the sensor sees the machine through structural resonances that the model "
           "lacks" + (" and that were not identified" if tp_note else ""),
           "the case's operating point (speed, load) is not the record's"]
    return (f"; the fit is poor: its residual is {rms:.1f} times the spectral noise "
            f"(above {POOR_FIT_RMS:g}), so the model's spectrum does not have the record's "
            "shape and the calibrated values are less certain than stated; likely reasons: "
            + "; or ".join(why))
