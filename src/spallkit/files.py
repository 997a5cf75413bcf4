"""Writing results: atomic files, CSV signals and labelled netCDF.

Every writer goes through :func:`atomic_write`: data goes to a temporary file in the target
folder and is renamed over the target only when complete, so an interrupted run never
leaves a half-written output behind.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import xarray as xr

from .errors import SpallkitError


@contextlib.contextmanager
def atomic_write(path: str | Path, *, overwrite: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise SpallkitError(f"{path} exists; pass --force to overwrite it")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise SpallkitError(f"cannot write {path}: folder {folder} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=folder)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp makes the file private (0600); give it the permissions of a normal file
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_csv(path: str | Path, columns: dict[str, np.ndarray], *, overwrite: bool = True,
              fmt: str = "%.9e") -> None:
    """Write equal-length columns with a header line (e.g. ``t,ax,ay``)."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    if not np.all(np.isfinite(data)):
        raise SpallkitError(f"refusing to write non-finite values to {path}")
    with atomic_write(path, overwrite=overwrite) as tmp:
        np.savetxt(tmp, data, delimiter=",", header=",".join(names), comments="", fmt=fmt)


def write_netcdf(path: str | Path, ds: xr.Dataset, *, overwrite: bool = True) -> None:
    """Write a dataset as netCDF4, compressed, atomically."""
    for name, var in ds.data_vars.items():
        if var.dtype.kind == "f" and not np.all(np.isfinite(var.values)):
            raise SpallkitError(f"refusing to write non-finite values of {name} to {path}")
    encoding = {name: {"zlib": True, "complevel": 1} for name in ds.data_vars
                if ds[name].dtype.kind in "fiu"}
    with atomic_write(path, overwrite=overwrite) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
