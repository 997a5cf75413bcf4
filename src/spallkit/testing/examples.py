"""The synthetic records shipped in ``examples/``, made again from their seeds.

``python -m spallkit.testing.examples DIR`` writes them; the tests check that the shipped
files are these, bit for bit.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from .bearing_signals import GEOMETRIES, textbook_record

#: file name -> (seed, fault, settings): an MFPT-like rig (examples/mfpt_nice.toml's
#: bearing) running 1 % below its nominal 25 Hz
EXAMPLES = {
    "outer_race_fault.wav": (11, "outer race"),
    "inner_race_fault.wav": (12, "inner race"),
}


def example_record(name: str):
    """The :class:`~spallkit.testing.bearing_signals.TextbookRecord` behind an example."""
    seed, fault = EXAMPLES[name]
    return textbook_record(np.random.default_rng(seed), fault=fault, sample_rate_hz=20000.0,
                           duration_s=2.0, shaft_speed_hz=24.75,
                           geometry=GEOMETRIES["mfpt_nice"], snr_db=0.0,
                           nominal_error_percent=25.0 / 24.75 * 100 - 100, n_transients=1)


def write_examples(folder: str | Path) -> list[Path]:
    """Write every example as a 32-bit float WAV (samples in m/s^2)."""
    import scipy.io.wavfile

    out = []
    for name in EXAMPLES:
        rec = example_record(name)
        path = Path(folder) / name
        scipy.io.wavfile.write(path, int(rec.sample_rate_hz),
                               rec.accel_m_per_s2.astype(np.float32))
        out.append(path)
    return out


if __name__ == "__main__":  # pragma: no cover - a maintenance command
    for p in write_examples(sys.argv[1] if len(sys.argv) > 1 else "examples"):
        print(p)
