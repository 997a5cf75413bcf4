"""Channels that run at their own rates (MDF channel groups, TDMS or UFF channels): one
rate for the record, or an explicit resampling to one.

Channels at different rates are never put on one rate silently: without ``resample_hz``
the record is refused; with it, each channel is resampled by the polyphase FIR method of
:func:`scipy.signal.resample_poly` (an anti-aliasing Kaiser-window filter, so a channel
resampled down loses its content above the new Nyquist frequency, as it must), and the
provenance says so.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..errors import SignalError

#: rates that agree to this fraction are one rate (1 / wf_increment rounds differently)
SAME_RATE = 1e-9


def mixed_rates(path: Path, names: dict[str, str], own: dict[str, float],
                resample_hz: float | None) -> bool:
    """Do the chosen channels (``names``: role -> column) run at different rates
    (``own``: role -> Hz, for those that carry one)? Refused without ``resample_hz``."""
    if not own:
        return False
    lo, hi = min(own, key=own.get), max(own, key=own.get)
    if own[hi] - own[lo] <= SAME_RATE * own[hi]:
        return False
    if resample_hz is None:
        raise SignalError(f"{path}: channels {names[lo]!r} ({own[lo]:.10g} Hz) and "
                          f"{names[hi]!r} ({own[hi]:.10g} Hz) run at different rates; give "
                          "--resample-hz HZ to resample them to one rate, or pick channels "
                          "of one rate with --channel")
    bare = [names[k] for k in names if k not in own]
    if bare:
        raise SignalError(f"{path}: channel {bare[0]!r} has no rate of its own, and the others "
                          "run at different rates; pick channels that state their rates")
    return True


def resample(path: Path, x: np.ndarray, from_hz: float, to_hz: float
             ) -> tuple[np.ndarray, str]:
    """``x`` sampled at ``from_hz`` resampled to ``to_hz`` (:func:`scipy.signal.resample_poly`
    by the smallest integer ratio, up to 1000/1000, that gives ``to_hz`` exactly), and the
    words for the provenance.

    Examples
    --------
    >>> y, note = resample(Path("r.mf4"), np.ones(100), 10000.0, 25000.0)
    >>> y.size, note
    (250, 'resampled 10000 -> 25000 Hz (scipy.signal.resample_poly, up 5, down 2)')
    """
    if not (math.isfinite(to_hz) and to_hz > 0):
        raise SignalError(f"--resample-hz {to_hz!r} must be a finite rate > 0")
    if abs(from_hz - to_hz) <= SAME_RATE * to_hz:
        return x, ""
    ratio = Fraction(to_hz / from_hz).limit_denominator(1000)
    if abs(from_hz * ratio.numerator / ratio.denominator - to_hz) > SAME_RATE * to_hz:
        raise SignalError(f"{path}: {from_hz:.10g} Hz and --resample-hz {to_hz:g} Hz are in "
                          "no ratio of integers up to 1000; choose a rate such as "
                          f"{from_hz:g} Hz times a simple fraction")
    from scipy.signal import resample_poly

    y = resample_poly(x, ratio.numerator, ratio.denominator)
    return y, (f"resampled {from_hz:.10g} -> {to_hz:.10g} Hz (scipy.signal.resample_poly, up "
               f"{ratio.numerator}, down {ratio.denominator})")
