"""ASAM MDF files, versions 3 and 4 (``.mf4``, ``.mdf``, ``.dat``: automotive and test-bench
loggers), read with asammdf.

Every channel of every channel group is a column, by its name (``GROUP/NAME``, with the
group's number from 0, where a name is in several groups), with its unit and the rate of
its group's master (time) channel. Channels of different groups may run at different
rates: :func:`spallkit.io.signals.read_signal` refuses to mix them unless it is asked to
resample (``resample_hz``).
"""

from __future__ import annotations

import gc
import sys
from pathlib import Path

import numpy as np

from ...errors import SignalError
from ._base import Columns, captured_logs, library, numeric, reason, uniform_rate


def read(path: Path) -> Columns:
    """Read an MDF file (see the module docstring)."""
    asammdf = library(path, "asammdf", "asammdf", "MDF files")
    failure = None
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _: None  # a half-opened file's __del__ complains in asammdf
    try:
        with captured_logs("asammdf"):
            try:
                with asammdf.MDF(str(path)) as mdf:
                    found = _channels(mdf)
            except Exception as exc:  # noqa: BLE001 - asammdf raises many kinds
                failure = reason(exc)
        if failure is not None:  # the half-opened file goes while its complaint is muted
            gc.collect()
    finally:
        sys.unraisablehook = hook
    if failure is not None:
        raise SignalError(f"{path}: not a readable MDF file ({failure}); it may be cut "
                          "short: export it again")
    names = [n for _, n, *_ in found]
    cols = Columns({}, group_sep="/")
    for group, name, samples, t, unit in found:
        key = name if names.count(name) == 1 else f"{group}/{name}"
        cols.data[key] = numeric(path, f"channel {key!r}", samples)
        cols.order.append(key)
        cols.set_unit(key, unit or None)
        rate = uniform_rate(t)
        if rate is None:
            raise SignalError(f"{path}: channel {key!r} is not sampled uniformly (its "
                              "group's time stamps have gaps or jitter); resample it first")
        cols.rates[key] = rate
    if not cols.data:
        raise SignalError(f"{path}: no numeric channel in the MDF file")
    cols.rate_source = "the channel group's time stamps"
    return cols


def _channels(mdf) -> list[tuple[int, str, np.ndarray, np.ndarray, str]]:
    """``(group, name, samples, time stamps, unit)`` of every numeric channel but the
    masters."""
    out = []
    for g, group in enumerate(mdf.groups):
        master = mdf.masters_db.get(g)
        for c, channel in enumerate(group.channels):
            if c == master:
                continue
            sig = mdf.get(group=g, index=c)
            samples = np.asarray(sig.samples)
            if samples.dtype.kind not in "fiu" or samples.ndim != 1 or samples.size < 2:
                continue  # bytes, structures, arrays: no signal
            out.append((g, channel.name, samples, np.asarray(sig.timestamps), sig.unit))
    return out
