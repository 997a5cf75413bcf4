"""NumPy files: ``.npy`` (a 1-D array is one channel; a 2-D array's longer axis is time and
its columns are channels numbered from 1; a structured array's fields are named channels)
and ``.npz`` (each 1-D member is a named channel; ``sample_rate_hz``/``fs`` gives the
rate)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import SignalError
from ._base import RATE_KEYS, TIME_NAMES, Columns, numeric, reason, simple


def read_npy(path: Path) -> Columns:
    """Read a ``.npy`` array (see the module docstring)."""
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise SignalError(f"{path}: not a readable NumPy file ({reason(exc)})") from None
    if arr.dtype.names:  # a structured array: its fields are named columns
        cols = Columns({})
        for name in arr.dtype.names:
            values = numeric(path, f"field {name!r}", np.asarray(arr[name]).ravel())
            if simple(name) in TIME_NAMES:
                cols.time_s, cols.time_name = values, name
            else:
                cols.data[name] = values
        return cols
    arr = numeric(path, "the array", arr)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise SignalError(f"{path}: expected a 1-D or 2-D array, got {arr.ndim}-D with shape "
                          f"{arr.shape}")
    if arr.shape[0] < arr.shape[1]:  # the longer axis is time
        arr = arr.T
    return Columns({str(i + 1): arr[:, i] for i in range(arr.shape[1])}, named=False)


def read_npz(path: Path) -> Columns:
    """Read a ``.npz`` archive (see the module docstring)."""
    try:
        archive = np.load(path, allow_pickle=False)
        members = {k: archive[k] for k in archive.files}
    except Exception as exc:  # noqa: BLE001 - zip and format errors of many kinds
        raise SignalError(f"{path}: not a readable NumPy .npz archive ({reason(exc)})") \
            from None
    cols = Columns({})
    for key, value in members.items():
        if value.size == 1 and key.lower() in RATE_KEYS:
            cols.rate_hz = float(numeric(path, f"member {key!r}", value).ravel()[0])
            cols.rate_source = f"member {key!r}"
            continue
        if value.ndim == 2 and 1 in value.shape:
            value = value.ravel()
        if value.ndim != 1:
            continue  # not a channel; listed if nothing else fits
        values = numeric(path, f"member {key!r}", value)
        if simple(key) in TIME_NAMES:
            cols.time_s, cols.time_name = values, key
        else:
            cols.data[key] = values
    if not cols.data:
        shapes = ", ".join(f"{k} {v.shape}" for k, v in members.items()) or "nothing"
        raise SignalError(f"{path}: no 1-D member to read as a channel (it holds {shapes}); "
                          "store each channel as a 1-D array")
    return cols
