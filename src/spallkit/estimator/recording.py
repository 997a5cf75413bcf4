"""Is a recording fit for sizing? :func:`check_signal` refuses, before any work, the records
the estimator cannot size (reading them is :mod:`spallkit.io`)."""

from __future__ import annotations

import numpy as np

from ..errors import SignalError
from ..io.signals import Signal

__all__ = ["check_signal"]


def check_signal(signal: Signal, *, f_pass_hz: float, band_top_hz: float,
                 min_passes: int = 20) -> None:
    """Refuse records that cannot give an estimate, before any work is done.

    Parameters
    ----------
    signal : Signal
    f_pass_hz : float
        Ball-pass frequency of the race to be sized (Hz): the record must hold
        ``min_passes``.
    band_top_hz : float
        Top of the rigid-body mode band (Hz), which the Nyquist frequency must reach.
    min_passes : int

    Examples
    --------
    >>> sig = Signal(20000.0, ay=np.random.default_rng(0).normal(size=20000))
    >>> check_signal(sig, f_pass_hz=100.0, band_top_hz=5000.0)  # fit: no error
    """
    fs = signal.sample_rate_hz
    for name, x in (("ax", signal.ax), ("ay", signal.ay)):
        if x is None:
            continue
        if not np.all(np.isfinite(x)):
            bad = int(np.count_nonzero(~np.isfinite(x)))
            raise SignalError(f"channel {name} has {bad} NaN or infinite samples; remove or "
                              "interpolate them")
        if np.ptp(x) == 0.0:
            raise SignalError(f"channel {name} is constant; check the sensor and the channel")
        peak = np.max(np.abs(x))
        if signal.full_scale is not None:  # an integer format clips at its full scale
            rail = signal.full_scale
            at_rail = np.abs(x) >= rail * (1.0 - 1e-9)
        else:  # floats clip wherever the recorder did: many samples at one magnitude
            at_rail = np.abs(np.abs(x) - peak) <= 1e-9 * peak
        if np.count_nonzero(at_rail) > max(3, 1e-3 * x.size):
            raise SignalError(f"channel {name} is clipped ({int(at_rail.sum())} samples at "
                              f"+-{peak:.4g}); record with a larger input range")
    passes = signal.duration_s * f_pass_hz
    if passes < min_passes:
        raise SignalError(f"the record holds {passes:.1f} ball passes (ball-pass "
                          f"frequency {f_pass_hz:.1f} Hz); at least {min_passes} are "
                          f"needed, record {min_passes / f_pass_hz:.2f} s or more")
    if 0.5 * fs < band_top_hz:
        raise SignalError(f"sample rate {fs:g} Hz is too low: the rigid-body mode band reaches "
                          f"{band_top_hz:.0f} Hz, so at least {2 * band_top_hz:.0f} Hz is "
                          "needed")
