"""CSV and other text tables (``.csv``, ``.txt``, ``.dat``, ``.tsv``).

Comma, semicolon, tab or white space between the numbers; a decimal comma with semicolons,
tabs or white space (European exports); an optional byte-order mark; ``#``/``%`` comment
lines and metadata lines above the header (a ``sample rate: 25600 Hz`` line there is read);
one header line whose names may carry units, ``t [s]``, ``ax (m/s^2)``, ``acc_y [g]``.
"""

from __future__ import annotations

import csv
import re
import warnings
from pathlib import Path

import numpy as np

from ...errors import SignalError
from ..units import TIME_UNITS
from ._base import TIME_NAMES, Columns, simple, split_unit, unique_names

_RATE_LINE = re.compile(r"(?:sample|sampling)[ _-]?(?:rate|frequency|freq)|\bfs\b", re.I)
_NUMBER = r"[-+]?(?:\d+[.,]?\d*|[.,]\d+)(?:[eE][-+]?\d+)?"


def decode(raw: bytes) -> str:
    """Text of a table in UTF-8 or UTF-16 (by its byte-order mark), else Windows-1252."""
    for bom, codec in ((b"\xef\xbb\xbf", "utf-8-sig"), (b"\xff\xfe", "utf-16"),
                       (b"\xfe\xff", "utf-16")):
        if raw.startswith(bom):
            return raw.decode(codec, errors="replace")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:  # names only: a Windows export's degree sign or umlaut
        return raw.decode("cp1252", errors="replace")


def _separator(lines: list[str]) -> tuple[str | None, bool]:
    """``(separator or None for white space, decimal comma)`` from the first data lines."""
    sample = lines[:20]
    if all(";" in ln for ln in sample):
        return ";", any("," in ln for ln in sample)
    if all("\t" in ln for ln in sample):
        return "\t", any("," in ln and "." not in ln for ln in sample)
    if all("," in ln for ln in sample):
        fields = sample[0].split()
        if len(fields) > 1 and all(re.fullmatch(r"[-+]?\d+,\d+(?:[eE][-+]?\d+)?", f)
                                   for f in fields):
            return None, True  # "1,5 2,25": white space with decimal commas
        return ",", False
    return None, False


def _clean(line: str, sep: str | None) -> str:
    """A line as the numbers' parser needs it: without double quotes (``"0.1","2.3"``) and
    without one separator at its end (``0.1,2.3,``), both common in spreadsheet exports
    and read the same way by pandas.read_csv (the trailing field, empty, is dropped)."""
    if '"' in line:
        line = line.replace('"', "")
    if sep in (",", ";") and line.endswith(sep):
        line = line[:-1].rstrip()
    return line


def _header_names(line: str, sep: str | None) -> list[str]:
    """The names of a header line; quoted names may hold the separator (``"Accel, X"``)."""
    if sep is None:
        return line.split()
    names = [f.strip() for f in next(csv.reader([line], delimiter=sep))]
    if len(names) > 1 and not names[-1] and line.endswith(sep):  # "t,ax,ay,"
        names.pop()
    return names


def _is_numeric_row(line: str, sep: str | None, comma: bool) -> bool:
    parts = _clean(line, sep).split(sep) if sep else _clean(line, sep).split()
    try:
        [float(p.strip().replace(",", ".") if comma else p.strip()) for p in parts]
    except ValueError:
        return False
    return bool(parts)


def read(path: Path) -> Columns:
    """Read a text table (see the module docstring)."""
    raw = path.read_bytes()
    if b"\0" in raw[:4096] and not raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise SignalError(f"{path}: a binary file, not a text table")
    lines = [ln.strip() for ln in decode(raw).splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith(("#", "%", "//"))]
    if not lines:
        raise SignalError(f"{path}: the file is empty")
    # the first numeric line starts the data; the line above it is the header
    first = None
    for i, ln in enumerate(lines[:200]):
        sep, comma = _separator(lines[i:i + 20])
        if _is_numeric_row(ln, sep, comma):
            first = i
            break
    if first is None:
        raise SignalError(f"{path}: no numeric rows in the first 200 lines; is it a "
                          "table of samples?")
    sep, comma = _separator(lines[first:first + 20])
    body = lines[first:]
    # spreadsheet exports: quoted numbers, a separator ending each line (as the first do)
    if b'"' in raw or (sep in (",", ";") and any(ln.endswith(sep) for ln in body[:20])):
        body = [_clean(ln, sep) for ln in body]
    if comma:
        body = [ln.replace(",", ".") for ln in body]
    header_line = lines[first - 1] if first > 0 else None
    rate = _rate_from_metadata(lines[:max(first - 1, 0)])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
            data = np.loadtxt(body, delimiter=sep, ndmin=2, dtype=float)
    except ValueError:
        raise SignalError(f"{path}: not a numeric table ({_first_bad(body, sep)}); "
                          "every row needs the same numbers, separated alike") from None
    if data.size == 0:
        raise SignalError(f"{path}: the table has no samples")
    names = None
    if header_line is not None:
        names = _header_names(header_line, sep)
        if len(names) != data.shape[1]:
            raise SignalError(f"{path}: the header {header_line!r} names {len(names)} "
                              f"columns but the rows have {data.shape[1]}")
    cols = Columns({}, header=header_line, named=names is not None)
    if rate is not None:
        cols.rate_hz, cols.rate_source = rate, "the file's metadata"
    labels = names if names else [str(i + 1) for i in range(data.shape[1])]
    split = [split_unit(label) for label in labels]
    bare = [n or str(i + 1) for i, (n, _) in enumerate(split)]
    keys, cols.duplicates = unique_names(bare)
    for i, (label, (_, unit)) in enumerate(zip(labels, split, strict=True)):
        name = keys[i]
        cols.order.append(name)
        if name != bare[i]:  # a name given to several columns: each is read by number only
            cols.data[name] = data[:, i]
            cols.set_unit(name, unit)
            continue
        if unit is not None and unit.lower() in TIME_UNITS and cols.time_s is None:
            cols.time_s, cols.time_name = data[:, i] * TIME_UNITS[unit.lower()], label
            continue
        if names and simple(name) in TIME_NAMES and cols.time_s is None:
            cols.time_s, cols.time_name = data[:, i] * TIME_UNITS.get(
                (unit or "s").lower(), 1.0), label
            if unit is not None and unit.lower() not in TIME_UNITS:
                raise SignalError(f"{path}: time column {label!r}: unit {unit!r} unknown; "
                                  "use s or ms")
            continue
        cols.data[name] = data[:, i]
        # a unit that is no acceleration (V, counts): --calibration converts it
        cols.set_unit(name, unit)
    return cols


def _rate_from_metadata(lines: list[str]) -> float | None:
    for ln in lines:
        if _RATE_LINE.search(ln):
            m = re.search(rf"({_NUMBER})\s*(k?hz)?", ln[_RATE_LINE.search(ln).end():], re.I)
            if m:
                value = float(m[1].replace(",", "."))
                return value * (1e3 if (m[2] or "").lower() == "khz" else 1.0)
    return None


def _first_bad(body: list[str], sep: str | None) -> str:
    """Where a table stops being a table, in words."""
    width = None
    for k, ln in enumerate(body):
        parts = [p.strip() for p in (ln.split(sep) if sep else ln.split())]
        if width is None:
            width = len(parts)
        if len(parts) != width:
            return (f"data row {k + 1} has {len(parts)} values, the first has {width}: "
                    f"{ln[:60]!r}")
        for p in parts:
            try:
                float(p)
            except ValueError:
                what = "an empty field" if not p else f"{p[:20]!r} is not a number"
                return f"data row {k + 1}: {what}"
    return "unparsable"
