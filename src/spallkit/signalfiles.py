"""Recordings as files: every format read into one shape, :class:`Columns`.

A file is recognised by its content (its first bytes), not only by its name, and a name
that promises another format than the content is refused: a renamed file is the commonest
way for a recording not to be what it seems. What each format gives:

* **CSV/text** (``.csv``, ``.txt``, ``.dat``, ``.tsv``): comma, semicolon, tab or white
  space between the numbers; a decimal comma with semicolons, tabs or white space (European
  exports); an optional byte-order mark; ``#``/``%`` comment lines and metadata lines
  above the header (a ``sample rate: 25600 Hz`` line there is read); one header line whose
  names may carry units, ``t [s]``, ``ax (m/s^2)``, ``acc_y [g]``.
* **WAV**: integer (8-bit offset removed, so silence is 0) or float samples, the header's
  rate; a file cut short is refused, not half-read.
* **MATLAB** ``.mat`` (v4 to v7; v7.3 is HDF5, refused with how to save it), **NumPy**
  ``.npy`` (a 1-D array is one channel; a 2-D array's longer axis is time and its columns
  are channels numbered from 1; a structured array's fields are named channels) and
  ``.npz`` (each 1-D member is a named channel; ``sample_rate_hz``/``fs`` gives the rate),
  and **netCDF** (1-D variables along a time coordinate; a file of many records, such as a
  sweep result, is refused with how to pick one).

Each problem is one :class:`~spallkit.errors.SignalError` line that says what was found.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import SignalError

G = 9.80665  # m/s^2 per g (standard gravity)

#: Acceleration units of header names -> factor to m/s^2.
ACCEL_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "m/s²": 1.0, "ms^-2": 1.0, "ms-2": 1.0,
               "m s^-2": 1.0, "m s-2": 1.0, "m/s/s": 1.0, "mm/s^2": 1e-3, "mm/s2": 1e-3,
               "mm/s²": 1e-3, "g": G, "mg": 1e-3 * G, "in/s^2": 0.0254, "in/s2": 0.0254}
#: Time units -> factor to s.
TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6}
TIME_NAMES = {"t", "time", "times", "timestamp", "zeit", "tiempo", "temps", "ts"}
#: Names (lower case, letters and digits only) that mean the horizontal and vertical channel.
AX_NAMES = {"ax", "accx", "accelx", "accelerationx", "x", "horizontal", "h", "ahorizontal"}
AY_NAMES = {"ay", "accy", "accely", "accelerationy", "y", "vertical", "v", "avertical"}
RATE_KEYS = {"sample_rate_hz", "sample_rate", "samplerate", "fs", "sr", "sampling_rate",
             "sampling_frequency"}

_MAGIC = ((b"RIFF", "wav"), (b"RF64", "wav"), (b"\x93NUMPY", "npy"), (b"PK\x03\x04", "npz"),
          (b"MATLAB 5.0", "mat"), (b"\x89HDF\r\n\x1a\n", "hdf5"), (b"CDF\x01", "nc"),
          (b"CDF\x02", "nc"), (b"CDF\x05", "nc"))
_SUFFIX = {".csv": "text", ".txt": "text", ".dat": "text", ".tsv": "text", ".wav": "wav",
           ".mat": "mat", ".npy": "npy", ".npz": "npz", ".nc": "nc", ".netcdf": "nc",
           ".nc4": "nc", ".cdf": "nc"}
_NAMES = {"text": "a text table", "wav": "a WAV file", "npy": "a NumPy .npy file",
          "npz": "a NumPy .npz archive", "mat": "a MATLAB file", "nc": "a netCDF file",
          "hdf5": "an HDF5 file (netCDF-4 or MATLAB v7.3)", "binary": "a binary file"}


@dataclass
class Columns:
    """What a recording file holds, before any channel is chosen.

    ``data`` maps each column's name (as in the file; numbers from ``"1"`` where it has
    none) to its samples in file units; ``scale`` holds the factor to m/s^2 of columns
    whose unit the file states; ``full_scale`` the magnitude an integer format clips at.
    """

    data: dict[str, np.ndarray]
    time_s: np.ndarray | None = None
    time_name: str | None = None
    rate_hz: float | None = None
    rate_source: str = ""
    scale: dict[str, float] = field(default_factory=dict)
    full_scale: float | None = None
    header: str | None = None  # the header line as found, for messages
    named: bool = True  # False: the columns have numbers, not names
    #: variables that hold many records (name -> why they cannot be read as one channel)
    records: dict[str, str] = field(default_factory=dict)
    #: the columns' names in file order, the time column included (for ``--channel 2``)
    order: list[str] = field(default_factory=list)


def kind_of(path: Path) -> str:
    """The format of ``path`` by its content, checked against its suffix."""
    with open(path, "rb") as fh:
        head = fh.read(512)
    by_content = next((k for magic, k in _MAGIC if head.startswith(magic)), None)
    if by_content is None:
        utf16 = head.startswith((b"\xff\xfe", b"\xfe\xff"))
        # text has no control bytes but tab, line breaks and form feed (any encoding)
        control = any(b < 32 and b not in (9, 10, 12, 13) for b in head)
        by_content = "binary" if control and not utf16 else "text"
    by_name = _SUFFIX.get(path.suffix.lower())
    if by_name == "mat" and by_content == "binary":  # MATLAB v4 files have no text header
        return "mat"
    if by_name is None:
        hint = f" (it looks like {_NAMES[by_content]})" if by_content != "binary" else ""
        raise SignalError(f"{path}: unknown format {path.suffix!r}{hint}; use .csv, .wav, "
                          ".mat, .npy, .npz or .nc")
    if by_content == "hdf5" and by_name in ("nc", "mat"):
        return by_name
    if by_content != by_name:
        if not head:
            raise SignalError(f"{path}: the file is empty")
        raise SignalError(f"{path}: named like {_NAMES[by_name]} but its content is "
                          f"{_NAMES[by_content]}; rename it or export it again")
    return by_name


def read_columns(path: Path) -> Columns:
    """Read any supported recording into :class:`Columns` (see the module docstring)."""
    kind = kind_of(path)
    return {"text": _text, "wav": _wav, "mat": _mat, "npy": _npy, "npz": _npz,
            "nc": _netcdf}[kind](path)


# --- text tables --------------------------------------------------------------------------

_UNIT = re.compile(r"^(?P<name>.*?)\s*(?:\[(?P<u1>[^\]]*)\]|\((?P<u2>[^)]*)\)|"
                   r"\{(?P<u3>[^}]*)\})\s*$")
_RATE_LINE = re.compile(r"(?:sample|sampling)[ _-]?(?:rate|frequency|freq)|\bfs\b", re.I)
_NUMBER = r"[-+]?(?:\d+[.,]?\d*|[.,]\d+)(?:[eE][-+]?\d+)?"


def split_unit(label: str) -> tuple[str, str | None]:
    """``"ax [m/s^2]"`` -> ``("ax", "m/s^2")``; ``"t"`` -> ``("t", None)``."""
    label = label.strip().strip('"\'').strip()
    m = _UNIT.match(label)
    if m and m["name"]:
        unit = next(u for u in (m["u1"], m["u2"], m["u3"]) if u is not None)
        return m["name"].strip(), unit.strip()
    return label, None


def simple(name: str) -> str:
    """A name reduced to lower-case letters and digits, for matching (``"Acc_X"`` ->
    ``"accx"``)."""
    return re.sub(r"[^0-9a-zµμ]", "", name.lower())


def _decode(raw: bytes) -> str:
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


def _is_numeric_row(line: str, sep: str | None, comma: bool) -> bool:
    parts = line.split(sep) if sep else line.split()
    try:
        [float(p.strip().replace(",", ".") if comma else p.strip()) for p in parts]
    except ValueError:
        return False
    return bool(parts)


def _text(path: Path) -> Columns:
    raw = path.read_bytes()
    if b"\0" in raw[:4096] and not raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise SignalError(f"{path}: a binary file, not a text table")
    lines = [ln.strip() for ln in _decode(raw).splitlines()]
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
        names = [f.strip() for f in (header_line.split(sep) if sep else header_line.split())]
        if len(names) != data.shape[1]:
            raise SignalError(f"{path}: the header {header_line!r} names {len(names)} "
                              f"columns but the rows have {data.shape[1]}")
    cols = Columns({}, header=header_line, named=names is not None)
    if rate is not None:
        cols.rate_hz, cols.rate_source = rate, "the file's metadata"
    for i in range(data.shape[1]):
        label = names[i] if names else str(i + 1)
        name, unit = split_unit(label)
        name = name or str(i + 1)
        cols.order.append(name)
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
        if unit is not None:  # NaN: not an acceleration (V, counts): --calibration converts
            u = unit.lower()
            cols.scale[name] = ACCEL_UNITS.get(u, ACCEL_UNITS.get(u.replace(" ", ""), math.nan))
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


# --- binary formats ------------------------------------------------------------------------

def _numeric(path: Path, what: str, arr: np.ndarray) -> np.ndarray:
    """``arr`` as float samples, or one line saying what it holds instead."""
    kind = arr.dtype.kind
    if kind == "b":
        raise SignalError(f"{path}: {what} holds true/false values, not samples")
    if kind in "USO":
        raise SignalError(f"{path}: {what} holds text or objects, not samples")
    if kind == "c":
        raise SignalError(f"{path}: {what} holds complex numbers; save the real acceleration "
                          "(a spectrum is no recording)")
    if kind in "mM":
        raise SignalError(f"{path}: {what} holds dates or durations, not samples")
    if kind == "V":
        raise SignalError(f"{path}: {what} holds raw bytes, not samples")
    if arr.size == 0:
        raise SignalError(f"{path}: {what} holds no samples")
    return np.asarray(arr, dtype=float)


def _wav(path: Path) -> Columns:
    import struct

    from scipy.io import wavfile

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            rate, data = wavfile.read(path)
    except (ValueError, struct.error, EOFError, OSError, TypeError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SignalError(f"{path}: not a readable WAV file (its header is damaged or cut "
                          f"short: {reason}); export it again") from None
    for w in caught:
        if "prematurely" in str(w.message) or "EOF" in str(w.message):
            raise SignalError(f"{path}: the WAV file is truncated ({w.message}); it was cut "
                              "short while copying or recording: export it again")
    full_scale = None
    if data.dtype == np.uint8:  # 8-bit PCM is unsigned around 128
        data = data.astype(float) - 128.0
        full_scale = 127.0
    elif data.dtype.kind == "i":
        full_scale = float(np.iinfo(data.dtype).max)
    data = _numeric(path, "the WAV file", np.asarray(data))
    if data.ndim == 1:
        data = data[:, None]
    return Columns({str(i + 1): data[:, i] for i in range(data.shape[1])}, rate_hz=float(rate),
                   rate_source="the WAV header", full_scale=full_scale, named=False)


def _mat(path: Path) -> Columns:
    from scipy.io import loadmat

    try:
        mat = loadmat(path, squeeze_me=True)
    except NotImplementedError:
        raise SignalError(f"{path}: a MATLAB v7.3 (HDF5) file; save it in MATLAB with "
                          "save(name, '-v7') and read that") from None
    except Exception as exc:  # noqa: BLE001 - scipy raises many kinds on damaged files
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SignalError(f"{path}: not a readable MATLAB file ({reason})") from None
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


def _npy(path: Path) -> Columns:
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SignalError(f"{path}: not a readable NumPy file ({reason})") from None
    if arr.dtype.names:  # a structured array: its fields are named columns
        cols = Columns({})
        for name in arr.dtype.names:
            values = _numeric(path, f"field {name!r}", np.asarray(arr[name]).ravel())
            if simple(name) in TIME_NAMES:
                cols.time_s, cols.time_name = values, name
            else:
                cols.data[name] = values
        return cols
    arr = _numeric(path, "the array", arr)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise SignalError(f"{path}: expected a 1-D or 2-D array, got {arr.ndim}-D with shape "
                          f"{arr.shape}")
    if arr.shape[0] < arr.shape[1]:  # the longer axis is time
        arr = arr.T
    return Columns({str(i + 1): arr[:, i] for i in range(arr.shape[1])}, named=False)


def _npz(path: Path) -> Columns:
    try:
        archive = np.load(path, allow_pickle=False)
        members = {k: archive[k] for k in archive.files}
    except Exception as exc:  # noqa: BLE001 - zip and format errors of many kinds
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SignalError(f"{path}: not a readable NumPy .npz archive ({reason})") from None
    cols = Columns({})
    for key, value in members.items():
        if value.size == 1 and key.lower() in RATE_KEYS:
            cols.rate_hz = float(_numeric(path, f"member {key!r}", value).ravel()[0])
            cols.rate_source = f"member {key!r}"
            continue
        if value.ndim == 2 and 1 in value.shape:
            value = value.ravel()
        if value.ndim != 1:
            continue  # not a channel; listed if nothing else fits
        values = _numeric(path, f"member {key!r}", value)
        if simple(key) in TIME_NAMES:
            cols.time_s, cols.time_name = values, key
        else:
            cols.data[key] = values
    if not cols.data:
        shapes = ", ".join(f"{k} {v.shape}" for k, v in members.items()) or "nothing"
        raise SignalError(f"{path}: no 1-D member to read as a channel (it holds {shapes}); "
                          "store each channel as a 1-D array")
    return cols


def _netcdf(path: Path) -> Columns:
    import xarray as xr

    try:
        ds = xr.open_dataset(path, engine="netcdf4")
    except Exception as exc:  # noqa: BLE001 - the backends raise many kinds
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SignalError(f"{path}: not a readable netCDF file ({reason[:120]})") from None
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
