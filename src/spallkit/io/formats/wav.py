"""WAV files: integer (8-bit offset removed, so silence is 0) or float samples at the
header's rate; a file cut short is refused, not half-read."""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np

from ...errors import SignalError
from ._base import Columns, numeric, reason


def read(path: Path) -> Columns:
    """Read a WAV file (see the module docstring)."""
    from scipy.io import wavfile

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            rate, data = wavfile.read(path)
    except (ValueError, struct.error, EOFError, OSError, TypeError) as exc:
        raise SignalError(f"{path}: not a readable WAV file (its header is damaged or cut "
                          f"short: {reason(exc)}); export it again") from None
    for w in caught:
        if "prematurely" in str(w.message) or "EOF" in str(w.message):
            raise SignalError(f"{path}: the WAV file is truncated ({w.message}); it was cut "
                              "short while copying or recording: export it again")
    full_scale = None
    if data.dtype == np.uint8:  # 8-bit PCM is unsigned around 128
        data = data.astype(float) - 128.0
        full_scale = 127.0
    elif data.dtype.kind == "i":
        full_scale = float(np.iinfo(data.dtype).max)
    data = numeric(path, "the WAV file", np.asarray(data))
    if data.ndim == 1:
        data = data[:, None]
    return Columns({str(i + 1): data[:, i] for i in range(data.shape[1])}, rate_hz=float(rate),
                   rate_source="the WAV header", full_scale=full_scale, named=False)
