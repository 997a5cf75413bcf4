"""Cepstral pre-whitening: a signal with a flat spectrum and its phase kept (P. Borghesani,
P. Pennacchi, R. B. Randall, N. Sawalhi and R. Ricci, "Application of cepstrum
pre-whitening for the diagnosis of bearing faults under variable speed conditions", MSSP 36
(2013) 370; R. B. Randall and J. Antoni, MSSP 25 (2011) 485, Sec. 2.2.3)."""

from __future__ import annotations

import numpy as np
import scipy.fft

from ._checks import finite_samples


def cepstral_prewhiten(x) -> np.ndarray:
    """``real(IFFT(X / |X|))``: the signal with every spectral magnitude set to one.

    Setting the whole real cepstrum but its zero quefrency to zero is dividing the
    spectrum by its magnitude (Borghesani et al. 2013, Eq. 3). Discrete harmonics (shaft,
    gear mesh) and resonances lose their weight; what stays is the phase, so the timing of
    impulses, which the squared envelope then shows (an envelope spectrum without a band
    choice). Bins of zero magnitude stay zero.

    Parameters
    ----------
    x : array_like, shape (n,) or (channels, n)
        Signals along the last axis.

    Returns
    -------
    ndarray, the shape of ``x``
        The pre-whitened signal: the DFT of each row has magnitude 1 (0 where ``x``'s was
        0), so its mean square is about 1 / n; the scale carries no meaning.

    Examples
    --------
    >>> x = np.cos(2 * np.pi * 5 * np.arange(64) / 64) + 0.1 * np.eye(64)[10]
    >>> y = cepstral_prewhiten(x)
    >>> bool(np.allclose(np.abs(np.fft.fft(y)), 1.0))
    True
    """
    x = np.asarray(x, dtype=float)
    if x.ndim not in (1, 2) or x.shape[-1] < 2:
        raise ValueError(f"cepstral_prewhiten takes a signal of at least 2 samples (or "
                         f"channels as rows), got shape {x.shape}")
    finite_samples(x)
    spec = scipy.fft.rfft(x, axis=-1)
    mag = np.abs(spec)
    # a magnitude at rounding level of the largest is a zero of the spectrum: dividing by
    # it would turn rounding noise into a unit line
    floor = np.finfo(float).eps * x.shape[-1] * np.max(mag, axis=-1, keepdims=True)
    whitened = np.where(mag > floor, spec / np.where(mag > floor, mag, 1.0), 0.0)
    return scipy.fft.irfft(whitened, x.shape[-1], axis=-1)
