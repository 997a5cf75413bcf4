"""Reading recordings, the same for every command.

- :mod:`.formats`: the one registry of recording formats (each with its suffixes, content
  signatures and reader), reading a file into named columns in file units;
- :mod:`.signals`: :class:`Signal` (named acceleration channels in m/s^2 and an optional
  tachometer channel) and :func:`read_signal`, which chooses the channels, converts their
  units and finds the rate;
- :mod:`.units`: the acceleration and time units files state, and their factors to SI.

This package sits low in the layers: it knows files and units, no bearing and no model.
"""

from ..errors import SignalError
from .formats import FORMATS, SUFFIXES, Format
from .signals import Signal, parse_channel_map, read_signal

__all__ = ["FORMATS", "SUFFIXES", "Format", "Signal", "SignalError", "parse_channel_map",
           "read_signal"]
