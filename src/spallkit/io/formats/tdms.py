"""National Instruments TDMS files (LabVIEW, DAQmx), read with npTDMS.

Each channel is named ``GROUP/CHANNEL`` (or by its own name where that is unique); its rate
is ``1 / wf_increment`` and its unit ``unit_string``, where the file gives them. A channel
whose name is a time (``Time``) and that has no waveform properties is the time column. A
file cut short is refused: npTDMS would read what is left of its last segment.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...errors import SignalError
from ..units import TIME_UNITS
from ._base import TIME_NAMES, Columns, captured_logs, library, numeric, reason, simple


def read(path: Path) -> Columns:
    """Read a TDMS file (see the module docstring)."""
    nptdms = library(path, "nptdms", "npTDMS", "TDMS files")
    with captured_logs("nptdms") as logs:
        try:
            tdms = nptdms.TdmsFile.read(path)
            channels = [(g.name, c) for g in tdms.groups() for c in g.channels()]
            data = [c[:] for _, c in channels]
        except Exception as exc:  # noqa: BLE001 - npTDMS raises many kinds on damaged files
            raise SignalError(f"{path}: not a readable TDMS file ({reason(exc)})") from None
    cut = any(m for m in logs if "less data than expected" in m or "not a multiple" in m)
    if cut:
        raise SignalError(f"{path}: the TDMS file is truncated (its last segment holds less "
                          "data than its header says); it was cut short while copying or "
                          "recording: export it again")
    cols = Columns({}, group_sep="/")
    times = []
    for (group, ch), values in zip(channels, data, strict=True):
        name = f"{group}/{ch.name}"
        values = np.asarray(values)
        if values.dtype.kind not in "fiu" or values.size == 0:
            continue  # timestamps, text or empty channels are no signal
        props = ch.properties
        inc = props.get("wf_increment")
        unit = props.get("unit_string")
        if inc is None and simple(ch.name) in TIME_NAMES:
            times.append((name, values, unit))
            continue
        cols.data[name] = numeric(path, f"channel {name!r}", values)
        cols.order.append(name)
        cols.set_unit(name, unit if unit else None)
        if inc is not None:
            inc = float(inc)
            if not (math.isfinite(inc) and inc > 0):
                raise SignalError(f"{path}: channel {name!r} has wf_increment {inc!r} s; "
                                  "a sample interval must be > 0")
            cols.rates[name] = 1.0 / inc
    if not cols.data:
        raise SignalError(f"{path}: no numeric channel in the TDMS file (it holds "
                          f"{len(channels)} channels)")
    if len(times) == 1:
        name, values, unit = times[0]
        cols.time_s = values * TIME_UNITS.get(str(unit or "s").lower(), 1.0)
        cols.time_name = name
    if cols.rates:
        cols.rate_source = "the channels' wf_increment"
    else:
        cols.no_rate = "its channels have no waveform properties (wf_increment)"
    return cols
