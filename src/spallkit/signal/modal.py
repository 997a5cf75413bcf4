"""Modal parameters of free decays: the matrix pencil method on many segments at once.

A free decay is a sum of damped complex exponentials,

    y(t) = sum_i c_i exp(lambda_i t),   lambda_i = -zeta_i w_i + i w_i sqrt(1 - zeta_i^2),

whose poles ``lambda_i`` are the structure's, whatever excited it. The matrix pencil
(Y. Hua and T. K. Sarkar, "Matrix pencil method for estimating parameters of exponentially
damped/undamped sinusoids in noise", IEEE Trans. ASSP 38 (1990) 814-824) finds them from
the shift invariance of the Hankel matrix of the samples: its dominant right singular
vectors ``V`` satisfy ``V_2 = V_1 Z`` (``V_1``, ``V_2``: ``V`` without its last and first
row), and the eigenvalues of ``pinv(V_1) V_2`` are ``z_i = exp(lambda_i / fs)``. Segments of
one structure (several ring-downs, several channels) share the poles but not the
amplitudes, so their Hankel rows are stacked into one matrix (the multi-record form used
in operational modal analysis; e.g. R. Brincker and C. Ventura, *Introduction to
Operational Modal Analysis*, Wiley, 2015, Sec. 10.2). The right singular vectors come from
the stacked Gram matrix ``Y^H Y``, which is small (``L + 1`` square) however many rows.

Amplitudes are then fitted per segment by linear least squares on the Vandermonde basis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._checks import finite_samples


@dataclass(frozen=True)
class ModalFit:
    """Poles of free decays and how much of the segments each explains.

    All arrays are ``(n_poles,)``, one entry per conjugate pair (positive frequencies),
    sorted by frequency.
    """

    frequency_hz: np.ndarray  # undamped natural frequency |lambda| / 2 pi
    damping_ratio: np.ndarray  # -Re(lambda) / |lambda|
    #: the pole's share of the segments' energy (its fitted part's energy over all
    #: segments' energy, each at the segment's start), 0..1
    energy_fraction: np.ndarray
    #: the fraction of the segments' energy that all poles together leave unexplained
    residual_fraction: float

    def to_dict(self) -> dict:
        return {"frequency_hz": self.frequency_hz.tolist(),
                "damping_ratio": self.damping_ratio.tolist(),
                "energy_fraction": self.energy_fraction.tolist(),
                "residual_fraction": self.residual_fraction}


def matrix_pencil(segments: Sequence[np.ndarray], sample_rate_hz: float, order: int, *,
                  pencil: int | None = None) -> ModalFit:
    """Poles of free-decay ``segments`` (Hua & Sarkar's matrix pencil, stacked).

    Parameters
    ----------
    segments : sequence of 1-D arrays
        Free decays of one structure (ring-downs after impacts, from one channel or
        several), each starting after its excitation has ended. Lengths may differ; each
        must be longer than ``pencil``.
    sample_rate_hz : float
        Sampling rate, Hz.
    order : int
        Number of complex exponentials to fit (a real mode is a conjugate pair: two).
        Choose it larger than twice the number of modes expected: the extra ones take the
        noise, and come out heavily damped or weak.
    pencil : int, optional
        Pencil parameter ``L``, the Hankel matrix's width minus one; default a third of
        the shortest segment (Hua and Sarkar's recommended range is N/3 to N/2).

    Returns
    -------
    ModalFit
        The poles with positive frequency (conjugates and real poles dropped).

    Examples
    --------
    Two decaying modes, seen in three segments with different amplitudes:

    >>> fs = 10_000.0
    >>> t = np.arange(400) / fs
    >>> def mode(f, z, a):
    ...     w = 2 * np.pi * f
    ...     return a * np.exp(-z * w * t) * np.cos(w * np.sqrt(1 - z * z) * t + a)
    >>> segs = [mode(800, 0.02, a) + mode(2100, 0.05, 2 - a) for a in (0.5, 1.0, 1.5)]
    >>> fit = matrix_pencil(segs, fs, order=4)
    >>> [round(float(f)) for f in fit.frequency_hz], [round(float(z), 3) for z in
    ...                                                fit.damping_ratio]
    ([800, 2100], [0.02, 0.05])
    """
    segs = [np.asarray(s, dtype=float) for s in segments]
    if not segs:
        raise ValueError("matrix_pencil takes at least one segment")
    for s in segs:
        if s.ndim != 1:
            raise ValueError(f"each segment must be 1-D, got shape {s.shape}")
        finite_samples(s)
    n_min = min(s.size for s in segs)
    L = pencil if pencil is not None else n_min // 3
    if order < 1 or L <= order or n_min <= L:
        raise ValueError(f"the segments ({n_min} samples at the shortest) are too short for "
                         f"order {order} and pencil {L}: need order < pencil < length")
    # stacked Gram matrix of the Hankel rows, (L + 1) square
    gram = np.zeros((L + 1, L + 1))
    for s in segs:
        rows = np.lib.stride_tricks.sliding_window_view(s, L + 1)
        gram += rows.T @ rows
    w, v = np.linalg.eigh(gram)
    vm = v[:, np.argsort(w)[::-1][:order]]  # dominant right singular vectors, (L + 1, M)
    z = np.linalg.eigvals(np.linalg.pinv(vm[:-1]) @ vm[1:])
    lam = np.log(z.astype(complex)) * sample_rate_hz
    # amplitudes per segment on the Vandermonde basis of every pole (conjugates included)
    energy = np.zeros(z.size)
    total = 0.0
    resid = 0.0
    for s in segs:
        basis = z[None, :] ** np.arange(s.size)[:, None]
        c, *_ = np.linalg.lstsq(basis, s.astype(complex), rcond=None)
        parts = basis * c[None, :]
        energy += np.sum(np.abs(parts) ** 2, axis=0)
        total += float(s @ s)
        resid += float(np.sum(np.abs(s - parts.sum(axis=1)) ** 2))
    keep = lam.imag > 0
    wn = np.abs(lam[keep])
    zeta = -lam[keep].real / wn
    # a real mode's energy is shared by the pole and its conjugate
    frac = 2 * energy[keep] / max(total, 1e-300)
    order_f = np.argsort(wn)
    return ModalFit(frequency_hz=wn[order_f] / (2 * np.pi), damping_ratio=zeta[order_f],
                    energy_fraction=frac[order_f],
                    residual_fraction=resid / max(total, 1e-300))
