"""The transfer path from the bearing's outer ring to the accelerometer.

The paper's model (Section 2, Eq. 10) ends at the outer ring: its acceleration is what the
simulator calls the sensor signal. On a real machine the accelerometer sits on a housing
whose own structural resonances (and its mounting's) filter that acceleration. The
transfer path is modelled as a linear, time-invariant filter made of lightly damped
second-order modes and a direct term (modal superposition of a proportionally damped
structure; e.g. D. J. Ewins, *Modal Testing*, 2nd ed., 2000, Sec. 2.7; A. Brandt, *Noise
and Vibration Analysis*, Wiley, 2011, Sec. 6.4):

    T(w) = d + sum_k g_k w_k^2 / (w_k^2 - w^2 + 2 i zeta_k w_k w),

with ``w_k = 2 pi f_k``. ``T -> d`` far above the modes and ``d + sum g_k`` at rest; the
common level is immaterial to the estimator (every comparison fits a free level), so
identified paths are normalised to ``d = 1``. Without modes, ``T = d``: the model's
outer-ring acceleration itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import CaseFileError


@dataclass(frozen=True)
class TransferPath:
    """A sensor's transfer path: modes (frequency, damping ratio, gain) and a direct gain.

    ``*_std`` are the standard uncertainties of the identification (empty where unknown);
    ``method`` and ``records`` say how and from what it was identified.

    Examples
    --------
    >>> tp = TransferPath(frequency_hz=(1000.0,), damping_ratio=(0.02,), gain=(1.0,))
    >>> h = tp.response(np.array([0.0, 1000.0, 1e6]))
    >>> [round(float(v), 1) for v in abs(h)]  # at rest, at the mode, far above
    [2.0, 25.0, 1.0]
    """

    frequency_hz: tuple[float, ...] = ()
    damping_ratio: tuple[float, ...] = ()
    gain: tuple[float, ...] = ()
    direct_gain: float = 1.0
    frequency_hz_std: tuple[float, ...] = ()
    damping_ratio_std: tuple[float, ...] = ()
    gain_std: tuple[float, ...] = ()
    method: str = ""
    records: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.frequency_hz)
        if len(self.damping_ratio) != n or len(self.gain) != n:
            raise CaseFileError("[transfer_path] frequency_hz, damping_ratio and gain must have "
                            f"one value per mode (got {n}, {len(self.damping_ratio)} and "
                            f"{len(self.gain)})")
        for name in ("frequency_hz_std", "damping_ratio_std", "gain_std"):
            if len(getattr(self, name)) not in (0, n):
                raise CaseFileError(f"[transfer_path] {name} must be empty or have one value "
                                f"per mode ({n})")
        if any(not (f > 0 and math.isfinite(f)) for f in self.frequency_hz):
            raise CaseFileError("[transfer_path] frequency_hz: give positive, finite values")
        if any(not 0 < z < 1 for z in self.damping_ratio):
            raise CaseFileError("[transfer_path] damping_ratio: give values in (0, 1)")
        if not (math.isfinite(self.direct_gain) and all(map(math.isfinite, self.gain))):
            raise CaseFileError("[transfer_path] gain and direct_gain must be finite")

    @classmethod
    def from_log_modes(cls, x, **fields) -> TransferPath:
        """The path of modes given as ``[log f_hz, log zeta, log gain]`` rows (a fit's
        parameter vector, ``(3 n,)``), sorted by frequency; ``fields`` are the others."""
        m = np.exp(np.asarray(x, dtype=float).reshape(-1, 3))
        m = m[np.argsort(m[:, 0])]
        return cls(tuple(map(float, m[:, 0])), tuple(map(float, m[:, 1])),
                   tuple(map(float, m[:, 2])), **fields)

    @property
    def n_modes(self) -> int:
        return len(self.frequency_hz)

    def response(self, frequency_hz: np.ndarray) -> np.ndarray:
        """Complex ``T`` at ``frequency_hz`` (shape ``(n,)``), dimensionless."""
        w = 2 * np.pi * np.asarray(frequency_hz, dtype=float)
        h = np.full(w.shape, complex(self.direct_gain))
        for f, z, g in zip(self.frequency_hz, self.damping_ratio, self.gain, strict=True):
            wk = 2 * math.pi * f
            h = h + g * wk * wk / (wk * wk - w * w + 2j * z * wk * w)
        return h

    def power(self, frequency_hz: np.ndarray) -> np.ndarray:
        """``|T|^2`` at ``frequency_hz``: what the path does to a power spectrum."""
        h = self.response(frequency_hz)
        return h.real ** 2 + h.imag ** 2

    def apply(self, x: np.ndarray, sample_rate_hz: float, *, periodic: bool = False,
              axis: int = 0) -> np.ndarray:
        """``x`` (m/s^2, along ``axis``) seen through the path.

        ``periodic``: ``x`` is one period of a periodic steady state, filtered exactly by
        circular convolution (the FFT bins are its harmonics). Otherwise the record is
        padded with zeros long enough for the slowest mode's impulse response to die out
        (to ``1e-6``), so that the frequency-domain product is a linear convolution.
        """
        x = np.asarray(x, dtype=float)
        if self.n_modes == 0:
            return self.direct_gain * x
        n = x.shape[axis]
        if not periodic:
            tau = max(1.0 / (2 * math.pi * f * z) for f, z in
                      zip(self.frequency_hz, self.damping_ratio, strict=True))
            n_pad = n + int(math.ceil(14.0 * tau * sample_rate_hz))
            n_fft = 1 << int(math.ceil(math.log2(max(n_pad, 2))))
        else:
            n_fft = n
        spec = np.fft.rfft(x, n_fft, axis=axis)
        t = self.response(np.fft.rfftfreq(n_fft, 1.0 / sample_rate_hz))
        shape = [1] * x.ndim
        shape[axis] = t.size
        y = np.fft.irfft(spec * t.reshape(shape), n_fft, axis=axis)
        return np.take(y, np.arange(n), axis=axis)

    def to_dict(self) -> dict:
        return {"frequency_hz": list(self.frequency_hz),
                "damping_ratio": list(self.damping_ratio), "gain": list(self.gain),
                "direct_gain": self.direct_gain,
                "frequency_hz_std": list(self.frequency_hz_std),
                "damping_ratio_std": list(self.damping_ratio_std),
                "gain_std": list(self.gain_std), "method": self.method,
                "records": list(self.records)}
