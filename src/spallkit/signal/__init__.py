"""The signal layer: general signal processing on plain numbers, with no bearing inside.

Arrays are 1-D float signals (or channels as rows) sampled uniformly at
``sample_rate_hz``; results are arrays or small frozen result types. Everything that knows
a bearing (fault frequencies, the model) lives above this layer.

- :mod:`.filters`: zero-phase Butterworth band-pass filters and their periodic steady state;
- :mod:`.envelope`: the squared envelope of one channel or several;
- :mod:`.spectra`: the Welch PSD and the envelope spectrum (:class:`Spectrum`);
- :mod:`.averaging`: synchronous averaging, circular smoothing, sub-sample peaks.
"""

from .averaging import circular_peak, circular_smooth, parabolic_vertex, synchronous_average
from .envelope import combined_envelope, squared_envelope
from .filters import band_phase, bandpass, butter_band, filtfilt, periodic_filtfilt
from .spectra import Spectrum, envelope_spectrum, welch_spectrum, window_of

__all__ = [
    "Spectrum", "band_phase", "bandpass", "butter_band", "circular_peak", "circular_smooth",
    "combined_envelope", "envelope_spectrum", "filtfilt", "parabolic_vertex",
    "periodic_filtfilt", "squared_envelope", "synchronous_average", "welch_spectrum",
    "window_of",
]

# the analyses: spectral kurtosis and the fast kurtogram, cepstral pre-whitening,
# tachometer pulses and angular resampling, speed profiles and tacholess speed tracking
from .cepstrum import cepstral_prewhiten  # noqa: E402
from .kurtogram import Kurtogram, fast_kurtogram, spectral_kurtosis  # noqa: E402
from .order import TachoResult, angular_resample, tacho_pulses  # noqa: E402
from .speed import SpeedProfile, track_speed  # noqa: E402

__all__ += [
    "Kurtogram", "SpeedProfile", "TachoResult", "angular_resample", "cepstral_prewhiten",
    "fast_kurtogram", "spectral_kurtosis", "tacho_pulses", "track_speed",
]
