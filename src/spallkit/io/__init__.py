"""Files in and out, the same for every command.

Reading recordings:

- :mod:`.formats`: the one registry of recording formats (each with its suffixes, content
  signatures and reader), reading a file into named columns in file units;
- :mod:`.signals`: :class:`Signal` (named acceleration channels in m/s^2 and an optional
  tachometer channel) and :func:`read_signal`, which chooses the channels, converts their
  units and finds the rate;
- :mod:`.units`: the acceleration and time units files state, and their factors to SI;
- :mod:`.textfiles`: the small text files a user writes (case and sweep files), decoded
  and parsed with one-line errors.

Writing outputs:

- :mod:`.outputs`: destinations checked before work, free space, atomic writes, interrupts
  held around C libraries; :mod:`.locks`: a lock on each destination and a final rename
  that never clobbers another run's output;
- :mod:`.writers`: CSV and netCDF writers; :mod:`.cf`: CF names and units from the units
  in spallkit's names; :mod:`.toml`: TOML out (case files written back); :mod:`.memory`:
  the memory available, and the length of a streamed output's pieces.

This package sits low in the layers: it knows files and units, no bearing and no model.
Its names are imported on first use, so that a writer does not load every reader.
"""

from ..errors import SignalError

__all__ = ["FORMATS", "SUFFIXES", "Format", "Signal", "SignalError", "parse_channel_map",
           "read_signal"]


def __getattr__(name: str):
    if name in ("FORMATS", "SUFFIXES", "Format"):
        from . import formats as module
    elif name in ("Signal", "parse_channel_map", "read_signal"):
        from . import signals as module
    else:
        raise AttributeError(f"module 'spallkit.io' has no attribute {name!r}")
    value = getattr(module, name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
