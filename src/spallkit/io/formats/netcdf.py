"""netCDF files: 1-D variables along a time coordinate; a file of many records, such as a
sweep result, is refused with how to pick one."""

from __future__ import annotations

import math
from pathlib import Path

from ...errors import SignalError
from ..units import TIME_UNITS
from ._base import Columns, reason


def read(path: Path) -> Columns:
    """Read a netCDF file (see the module docstring)."""
    import xarray as xr

    try:
        ds = xr.open_dataset(path, engine="netcdf4")
    except Exception as exc:  # noqa: BLE001 - the backends raise many kinds
        raise SignalError(f"{path}: not a readable netCDF file ({reason(exc)[:120]})") \
            from None
    with ds:
        tname = next((n for n in ("time_s", "time", "t") if n in ds.coords or n in ds), None)
        cols = Columns({})
        for name, var in ds.data_vars.items():
            if tname is None or tname not in var.dims or var.dtype.kind not in "fiu":
                continue
            if var.ndim > 1:
                other = [str(d) for d in var.dims if d != tname]
                pick = ", ".join(f"'{d}': 0" for d in other)
                cols.records[str(name)] = (
                    f"{path}: {name} holds {math.prod(var.sizes[d] for d in other)} records "
                    f"(dimensions {' x '.join(map(str, var.dims))}: a sweep or study "
                    f"result); estimate one at a time, e.g. xarray.open_dataset(...)"
                    f".isel({{{pick}}})[['{name}']].to_netcdf('one.nc')")
                continue
            cols.data[str(name)] = var.values.astype(float)
        if tname is not None:
            t = ds[tname]
            unit = str(t.attrs.get("units", "s")).split()[0].lower()
            cols.time_s = t.values.astype(float) * TIME_UNITS.get(unit, 1.0)
            cols.time_name = tname
        fs = ds.attrs.get("sample_rate_hz")
        if fs:
            cols.rate_hz, cols.rate_source = float(fs), "its sample_rate_hz attribute"
    if not cols.data and not cols.records:
        names = [str(n) for n in ds.data_vars]
        held = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
        raise SignalError(f"{path}: no signal over a time coordinate (time_s); it holds: "
                          + (held or "no variables"))
    return cols
