"""The squared envelope of band-passed signals (Randall & Antoni, MSSP 25 (2011) 485,
Sec. 3.4), of one channel or of several combined."""

from __future__ import annotations

import numpy as np
import scipy.signal

from .filters import bandpass


def squared_envelope(x: np.ndarray) -> np.ndarray:
    """``|hilbert(x)|^2`` along the last axis: the squared envelope of a band-passed
    signal (or of each row)."""
    return np.abs(scipy.signal.hilbert(x, axis=-1)) ** 2



def combined_envelope(channels, sample_rate_hz: float, band_hz: tuple[float, float], *,
                      periodic: bool = False):
    """Band-passed channels and the sum of their squared envelopes, each normalised by its
    mean, so that a weak channel counts as much as a strong one.

    With ``periodic``, each channel is one period of a periodic signal and the results are
    their periodic steady states (:func:`periodic_filtfilt`; the Hilbert transform of one
    period by the DFT is that of the periodic signal).

    Returns
    -------
    filtered : list of ndarray or None
        Each channel de-meaned and band-passed (:func:`bandpass`), None where absent.
    envelope : ndarray, shape (n,)
        Sum over the present channels of ``squared_envelope / mean``.
    """
    present = [i for i, x in enumerate(channels) if x is not None]
    # the channels as rows of one array, filtered and transformed together (each row as
    # it would be alone)
    rows = np.array([np.asarray(channels[i], dtype=float) - np.mean(channels[i])
                     for i in present])
    xf = bandpass(rows, sample_rate_hz, *band_hz, periodic=periodic)
    e = squared_envelope(xf)
    env = None
    for r in range(len(present)):
        er = e[r] / max(float(e[r].mean()), 1e-300)
        env = er if env is None else env + er
    filtered = [None] * len(channels)
    for r, i in enumerate(present):
        filtered[i] = xf[r]
    return filtered, env
