"""MATLAB ``.mat`` files: v4 to v7 with scipy.io.loadmat, v7.3 (HDF5) with h5py.

Both are read into the same layout: a numeric variable of more than 16 samples is a
channel (a 2-D one's longer axis is time, its columns ``name_1``, ``name_2``, ...); a
scalar named like a rate (``fs``, ``sample_rate_hz``) gives the rate; a struct's fields are
read the same way and named ``struct.field`` (``rec.ay``; ``--channel ay=ay`` picks a field
whose name is unique). A v7.3 file is HDF5 after a 512-byte text header; MATLAB stores its
arrays column-major, so HDF5 shows each one transposed (an N x 1 column as 1 x N).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import SignalError
from ._base import RATE_KEYS, Columns, library, reason

#: the fewest samples of a variable read as a channel (fewer: a setting, not a record)
MIN_SAMPLES = 16


def _take(cols: Columns, key: str, value: np.ndarray) -> None:
    """Add MATLAB variable ``key`` (in MATLAB's orientation, squeezed) to ``cols``."""
    if value.dtype.kind in "fiu" and value.size == 1 and key.rsplit(".", 1)[-1].lower() \
            in RATE_KEYS:
        cols.rate_hz, cols.rate_source = float(value), f"variable {key!r}"
    elif value.dtype.kind in "fiu" and value.size > MIN_SAMPLES:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 1:
            cols.data[key] = arr
        elif arr.ndim == 2:
            arr = arr.T if arr.shape[0] < arr.shape[1] else arr
            for i in range(arr.shape[1]):
                cols.data[key if arr.shape[1] == 1 else f"{key}_{i + 1}"] = arr[:, i]


def _finish(path: Path, cols: Columns) -> Columns:
    if not cols.data:
        raise SignalError(f"{path}: no numeric variable with more than {MIN_SAMPLES} samples")
    if any("." in k for k in cols.data):
        cols.group_sep = "."
    return cols


def read(path: Path) -> Columns:
    """Read a MATLAB v4 to v7 file (see the module docstring)."""
    from scipy.io import loadmat

    try:
        mat = loadmat(path, squeeze_me=True)
    except NotImplementedError:
        raise SignalError(f"{path}: a MATLAB v7.3 (HDF5) file without its HDF5 part; save "
                          "it again in MATLAB") from None
    except Exception as exc:  # noqa: BLE001 - scipy raises many kinds on damaged files
        raise SignalError(f"{path}: not a readable MATLAB file ({reason(exc)})") from None
    cols = Columns({})
    for key, value in mat.items():
        if isinstance(value, np.generic | float | int):  # a scalar, squeezed: a rate?
            value = np.asarray(value)
        if key.startswith("__") or not isinstance(value, np.ndarray):
            continue
        if value.dtype.names and value.shape == ():  # a struct: its fields, one level
            for name in value.dtype.names:
                field = value[name].item()
                if isinstance(field, np.ndarray | float | int):
                    _take(cols, f"{key}.{name}", np.asarray(field))
            continue
        _take(cols, key, value)
    return _finish(path, cols)


def read_v73(path: Path) -> Columns:
    """Read a MATLAB v7.3 file (HDF5; see the module docstring)."""
    h5py = library(path, "h5py", "h5py", "MATLAB v7.3 files")
    cols = Columns({})
    try:
        with h5py.File(path, "r") as f:
            for key, item in f.items():
                if key.startswith("#"):  # "#refs#", "#subsystem#": MATLAB's own
                    continue
                if isinstance(item, h5py.Group):  # a struct: its fields, one level
                    for name, sub in item.items():
                        if isinstance(sub, h5py.Dataset):
                            _dataset(cols, f"{key}.{name}", sub)
                elif isinstance(item, h5py.Dataset):
                    _dataset(cols, key, item)
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        raise SignalError(f"{path}: not a readable MATLAB v7.3 file ({reason(exc)}); it may "
                          "be cut short: save it again") from None
    return _finish(path, cols)


def _dataset(cols: Columns, key: str, ds) -> None:
    kind = ds.attrs.get("MATLAB_class", b"double")
    kind = kind.decode() if isinstance(kind, bytes) else str(kind)
    if kind in ("char", "logical", "cell", "function_handle") or "MATLAB_empty" in ds.attrs \
            or ds.dtype.kind not in "fiu":
        return  # text, true/false, references or complex (compound): no samples
    _take(cols, key, np.squeeze(ds[()].T))
