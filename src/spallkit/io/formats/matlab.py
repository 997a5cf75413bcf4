"""MATLAB ``.mat`` files, v4 to v7 (scipy.io.loadmat); v7.3 is HDF5 (:mod:`.matlab73`).

A numeric variable of more than 16 samples is a channel (a 2-D one's longer axis is time,
its columns ``name_1``, ``name_2``, ...); a scalar named like a rate (``fs``,
``sample_rate_hz``) gives the rate.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import SignalError
from ._base import RATE_KEYS, Columns, reason


def read(path: Path) -> Columns:
    """Read a MATLAB v4 to v7 file (see the module docstring)."""
    from scipy.io import loadmat

    try:
        mat = loadmat(path, squeeze_me=True)
    except NotImplementedError:
        raise SignalError(f"{path}: a MATLAB v7.3 (HDF5) file; save it in MATLAB with "
                          "save(name, '-v7') and read that") from None
    except Exception as exc:  # noqa: BLE001 - scipy raises many kinds on damaged files
        raise SignalError(f"{path}: not a readable MATLAB file ({reason(exc)})") from None
    cols = Columns({})
    for key, value in mat.items():
        if key.startswith("__") or not isinstance(value, np.ndarray):
            continue
        if value.dtype.kind in "fiu" and value.size == 1 and key.lower() in RATE_KEYS:
            cols.rate_hz, cols.rate_source = float(value), f"variable {key!r}"
        elif value.dtype.kind in "fiu" and value.size > 16:
            arr = np.asarray(value, dtype=float)
            if arr.ndim == 1:
                cols.data[key] = arr
            elif arr.ndim == 2:
                arr = arr.T if arr.shape[0] < arr.shape[1] else arr
                for i in range(arr.shape[1]):
                    cols.data[key if arr.shape[1] == 1 else f"{key}_{i + 1}"] = arr[:, i]
    if not cols.data:
        raise SignalError(f"{path}: no numeric variable with more than 16 samples")
    return cols
