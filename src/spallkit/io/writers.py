"""CSV and netCDF writers: signals and labelled results, atomic and interruptible.

Every writer goes through :func:`~spallkit.io.outputs.atomic_write` (nothing half-written
is ever left) and refuses non-finite values unless told otherwise. netCDF outputs follow
the CF conventions (:func:`~spallkit.io.cf.cf_attributes`): every variable has
``long_name`` and ``units``, ``time_s`` has ``standard_name = "time"``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SpallkitError
from .cf import cf_attributes
from .outputs import atomic_write, held_interrupts

if TYPE_CHECKING:  # xarray costs ~0.25 s to import; only netCDF writers need it
    import xarray as xr

#: Significant digits kept in netCDF floats: those of the CSV writer (``%.9e``), far below
#: the integration tolerance (rtol ~5e-7), and a third smaller files than lossless.
NETCDF_DIGITS = 10


def write_csv(path: str | Path, columns: dict[str, np.ndarray], *, overwrite: bool = True,
              fmt: str = "%.9e") -> None:
    """Write equal-length columns with a header line (e.g. ``t,ax,ay``)."""
    write_csv_pieces(path, list(columns), [columns], overwrite=overwrite, fmt=fmt)


def write_csv_pieces(path: str | Path, names: list[str], pieces, *, overwrite: bool = True,
                     fmt: str = "%.9e") -> None:
    """Write a CSV of the columns ``names`` from consecutive pieces (each a dict of
    equal-length columns), each piece as it comes: a record longer than memory streams to
    disk. Atomic: on an error or interrupt nothing is left but what was there before."""
    with atomic_write(path, overwrite=overwrite) as tmp, open(tmp, "w", encoding="ascii") as fh:
        fh.write(",".join(names) + "\n")
        for columns in pieces:
            data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
            if not np.all(np.isfinite(data)):
                raise SpallkitError(f"refusing to write non-finite values to {path}")
            np.savetxt(fh, data, delimiter=",", fmt=fmt)


def _netcdf_encoding(var) -> dict:
    """Compression of a variable: zlib level 1, floats kept to :data:`NETCDF_DIGITS`
    significant digits (granular bit rounding, which compresses)."""
    if var.dtype.kind not in "fiu":
        return {}
    enc = {"zlib": True, "complevel": 1}
    if var.dtype.kind == "f":
        enc.update(significant_digits=NETCDF_DIGITS, quantize_mode="GranularBitRound")
    return enc


def _check_finite(ds: xr.Dataset, path) -> None:
    for name, var in ds.data_vars.items():
        if var.dtype.kind == "f" and not np.all(np.isfinite(var.values)):
            raise SpallkitError(f"refusing to write non-finite values of {name} to {path}")


def write_netcdf(path: str | Path, ds: xr.Dataset, *, overwrite: bool = True,
                 allow_nan: bool = False) -> None:
    """Write a dataset as netCDF4, compressed, with CF attributes, atomically.

    Floats are kept to :data:`NETCDF_DIGITS` significant digits and compressed (zlib level
    1). The variables are written one at a time with interrupts held in between
    (:func:`held_interrupts`), so Ctrl-C ends the write promptly and leaves nothing.
    """
    if not allow_nan:
        _check_finite(ds, path)
    ds = cf_attributes(ds)
    with atomic_write(path, overwrite=overwrite) as tmp, held_interrupts() as check:
        ds.drop_vars(list(ds.data_vars)).to_netcdf(tmp, engine="netcdf4")
        for name in ds.data_vars:
            check()
            one = ds[[name]]
            one = one.drop_vars(list(one.coords))
            one.to_netcdf(tmp, mode="a", engine="netcdf4",
                          encoding={name: _netcdf_encoding(one[name])})
        check()


#: chunk length along the streamed dimension of :func:`write_netcdf_pieces`
CHUNK_SAMPLES = 1 << 17


def write_netcdf_pieces(path: str | Path, pieces, *, n: int, dim: str,
                        overwrite: bool = True) -> None:
    """Write consecutive pieces along ``dim`` of one dataset of ``n`` samples into one
    netCDF4 file, each piece as it comes (a record longer than memory streams to disk).

    Values, attributes and encodings are those :func:`write_netcdf` gives the joined
    dataset, with the global attributes of the last piece; the layout differs (chunks of
    :data:`CHUNK_SAMPLES` along ``dim``). Every piece must have the first one's variables
    and sizes. The file is laid out from the first piece with the netCDF4 library, which
    xarray's writer cannot append to along a dimension. Interrupts are held while a piece
    is written, not while the next one is computed.
    """
    if n < 1:
        raise SpallkitError(f"{path}: nothing to write (0 samples)")
    with atomic_write(path, overwrite=overwrite) as tmp:
        nc = None
        layout = None
        offset = 0
        try:
            for ds in pieces:
                _check_finite(ds, path)
                ds = cf_attributes(ds)
                shape = ({k: v.dims for k, v in ds.variables.items()},
                         {d: z for d, z in ds.sizes.items() if d != dim})
                size = ds.sizes.get(dim, 0)
                if layout is not None and shape != layout or offset + size > n:
                    raise SpallkitError(
                        f"{path}: piece at sample {offset} does not continue the record "
                        "(other variables or sizes, or past its end); nothing was written")
                with held_interrupts() as check:
                    if nc is None:
                        layout = shape
                        nc = _netcdf_layout(tmp, ds, n=n, dim=dim)
                    for name, var in ds.variables.items():
                        if dim in var.dims:
                            where = tuple(slice(offset, offset + size) if d == dim
                                          else slice(None) for d in var.dims)
                            nc[name][where] = var.values
                    nc.setncatts(ds.attrs)
                    check()
                offset += size
                del ds
            if offset != n:
                raise SpallkitError(f"{path}: {offset} of {n} samples were written")
        finally:
            if nc is not None:
                nc.close()


def _netcdf_layout(tmp: Path, ds: xr.Dataset, *, n: int, dim: str):
    """An open netCDF4 file with the dimensions and variables of ``ds`` (``dim`` of size
    ``n``), their encodings (:func:`_netcdf_encoding`, ``_FillValue`` NaN for floats as
    xarray writes) and attributes, and the variables without ``dim`` written."""
    import netCDF4

    nc = netCDF4.Dataset(tmp, "w", format="NETCDF4")
    for d, size in ds.sizes.items():
        nc.createDimension(d, n if d == dim else size)
    for name, var in ds.variables.items():
        enc = _netcdf_encoding(var) if name in ds.data_vars else {}
        chunk = tuple(min(n, CHUNK_SAMPLES) if d == dim else ds.sizes[d] for d in var.dims)
        if var.dims:
            enc["chunksizes"] = chunk
        fill = np.nan if var.dtype.kind == "f" else None
        v = nc.createVariable(name, var.dtype, var.dims, fill_value=fill, **enc)
        if var.dims:
            # HDF5 caches chunks per variable (16 MiB each by default, and the memory grew
            # by that much for every variable as a long record was written): one chunk,
            # the one being filled, is enough
            v.set_var_chunk_cache(size=int(np.prod(chunk)) * var.dtype.itemsize + 4096,
                                  nelems=7, preemption=1.0)
        v.setncatts(var.attrs)
        if dim not in var.dims:
            v[...] = var.values
    return nc
