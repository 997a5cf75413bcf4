"""Apache Parquet tables (data platforms), read with pyarrow.

Numeric columns are channels, by name (a unit may be in the name, ``ay [g]``, or in the
field's metadata, ``unit``); a column named like a time (``t``, ``time_s``) or holding
time stamps is the time column; a rate in the file's key-value metadata
(``sample_rate_hz``, ``fs``) gives the rate, as ``--sample-rate`` does for CSV.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import SignalError
from ..units import TIME_UNITS
from ._base import (
    RATE_KEYS,
    TIME_NAMES,
    Columns,
    library,
    reason,
    simple,
    split_unit,
    unique_names,
)


def read(path: Path) -> Columns:
    """Read a Parquet table (see the module docstring)."""
    library(path, "pyarrow", "pyarrow", "Parquet files")
    import pyarrow.parquet as pq

    try:
        table = pq.ParquetFile(path).read()  # read_table refuses names given twice
    except Exception as exc:  # noqa: BLE001 - pyarrow raises many kinds on damaged files
        raise SignalError(f"{path}: not a readable Parquet file ({reason(exc)}); it may be "
                          "cut short: export it again") from None
    meta = {k.decode(errors="replace").lower(): v.decode(errors="replace")
            for k, v in (table.schema.metadata or {}).items()}
    cols = Columns({}, named=True)
    for key in RATE_KEYS:
        if key in meta:
            try:
                cols.rate_hz, cols.rate_source = float(meta[key]), f"its metadata {key!r}"
            except ValueError:
                raise SignalError(f"{path}: its metadata {key!r} = {meta[key][:40]!r} is not "
                                  "a rate in Hz") from None
            break
    where = [i for i, f in enumerate(table.schema) if not f.name.startswith("__index_level_")]
    fields = [table.schema.field(i) for i in where]  # without pandas' index
    split = [split_unit(f.name) for f in fields]
    bare = [n or f.name for f, (n, _) in zip(fields, split, strict=True)]
    keys, cols.duplicates = unique_names(bare)
    skipped = []
    for i, key, fld, (name, unit) in zip(where, keys, fields, split, strict=True):
        cols.order.append(key)
        column = table.column(i)
        meta_unit = (fld.metadata or {}).get(b"unit") or (fld.metadata or {}).get(b"units")
        unit = unit or (meta_unit.decode(errors="replace") if meta_unit else None)
        kind = str(fld.type)
        if kind.startswith("timestamp") and cols.time_s is None:
            ns = column.cast("timestamp[ns]").to_numpy().astype("datetime64[ns]")
            cols.time_s = (ns - ns[0]).astype(np.int64) * 1e-9
            cols.time_name = fld.name
            continue
        if not kind.startswith(("int", "uint", "float", "double", "halffloat")):
            skipped.append(f"{fld.name} ({kind})")
            continue
        values = column.to_numpy().astype(float)
        time_unit = unit is not None and unit.lower() in TIME_UNITS
        if key == bare[len(cols.order) - 1] and cols.time_s is None and (
                time_unit or unit is None and simple(name) in TIME_NAMES):
            cols.time_s = values * TIME_UNITS[(unit or "s").lower()]
            cols.time_name = fld.name
            continue
        cols.data[key] = values
        cols.set_unit(key, unit)
    if not cols.data:
        held = ", ".join(skipped[:8]) or "no columns"
        raise SignalError(f"{path}: no numeric column in the Parquet table (it holds {held})")
    return cols
