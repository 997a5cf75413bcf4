"""Synthetic test data for spallkit's own tests and benchmarks (not used by the library).

- :mod:`.bearing_signals`: textbook bearing vibration records (impulse trains at a fault's
  characteristic order through structural resonances, with load-zone modulation, machine
  tones, transients, noise, speed variation and a tachometer), and reproducible streams of
  them.
- :mod:`.fleet_records`: fleets of machines whose spalls grow by a known law, simulated
  with spallkit's own model and written as recordings, case files and a manifest for
  :func:`spallkit.run_fleet` (imported on its own: it needs the case files' layer).
"""

from .bearing_signals import (
    EVALUATION_SEED,
    FAULTS,
    GEOMETRIES,
    SPEED_PROFILES,
    TUNING_SEED,
    BearingGeometry,
    RecordSpecError,
    RecordStream,
    RecordTruth,
    Resonance,
    StreamRanges,
    TextbookRecord,
    stream,
    textbook_record,
)

__all__ = [
    "EVALUATION_SEED", "FAULTS", "GEOMETRIES", "SPEED_PROFILES", "TUNING_SEED",
    "BearingGeometry", "RecordSpecError", "RecordStream", "RecordTruth", "Resonance",
    "StreamRanges", "TextbookRecord", "stream", "textbook_record",
]
