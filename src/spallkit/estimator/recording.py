"""Reading measured recordings into a :class:`Signal`, and checking them.

Formats: CSV (with or without a header or a time column, comma or whitespace separated),
WAV, MATLAB ``.mat``, NumPy ``.npy``/``.npz`` and spallkit's own netCDF. Channels are
mapped to ``ax`` (horizontal) and ``ay`` (vertical, the load direction) by name, by a
``channel`` mapping such as ``"ay=X097_DE_time"`` or ``"ax=2,ay=3"``, or by default (a single
unnamed channel is taken as ``ay``). Every problem is a one-line
:class:`SignalError` that says what was found and what to do.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SignalError

__all__ = ["Signal", "SignalError", "check_signal", "parse_channel_map", "read_signal"]


@dataclass(frozen=True)
class Signal:
    """A housing acceleration record: horizontal ``ax`` and/or vertical ``ay`` in m/s^2."""

    sample_rate_hz: float
    ax: np.ndarray | None = None
    ay: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.ax is None and self.ay is None:
            raise SignalError("the signal has no channel: give ax, ay or both")
        if not self.sample_rate_hz > 0:
            raise SignalError(f"sample rate {self.sample_rate_hz!r} Hz must be > 0")

    @property
    def channels(self) -> list[np.ndarray | None]:
        return [self.ax, self.ay]

    @property
    def n_samples(self) -> int:
        return int((self.ax if self.ax is not None else self.ay).size)

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.sample_rate_hz


TIME_NAMES = ("t", "time", "time_s", "t_s")


def parse_channel_map(spec: str | None) -> dict[str, str]:
    """``"ay=X097_DE_time"`` or ``"ax=2,ay=3"`` or just ``"X097_DE_time"`` (-> ay)."""
    if not spec:
        return {}
    out = {}
    for part in spec.split(","):
        part = part.strip()
        if "=" in part:
            key, name = (p.strip() for p in part.split("=", 1))
            if key not in ("ax", "ay"):
                raise SignalError(f"--channel {spec!r}: map to 'ax' or 'ay', e.g. ay=NAME")
            out[key] = name
        elif part:
            out["ay"] = part
    return out


def _columns_from_csv(path: Path) -> tuple[list[str] | None, np.ndarray]:
    text = path.read_text(encoding="utf-8", errors="replace")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise SignalError(f"{path}: the file is empty")
    sep = "," if "," in lines[0] or (len(lines) > 1 and "," in lines[1]) else None
    first = [f.strip() for f in (lines[0].split(sep) if sep else lines[0].split())]
    try:
        [float(f) for f in first]
        header = None
        body = lines
    except ValueError:
        header = [f.strip().strip('"').lower() for f in first]
        body = lines[1:]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
            data = np.loadtxt(body, delimiter=sep, ndmin=2, dtype=float)
    except ValueError as exc:
        reason = str(exc).splitlines()[0] if str(exc) else "unparsable"
        raise SignalError(f"{path}: not a numeric table ({reason}); use comma or white space "
                          "between numbers and at most one header line") from None
    if data.size == 0:
        raise SignalError(f"{path}: the table has no samples")
    if header is not None and len(header) != data.shape[1]:
        raise SignalError(f"{path}: the header names {len(header)} columns but the rows have "
                          f"{data.shape[1]}")
    return header, data


def _named_arrays(path: Path, sample_rate_hz: float | None):
    """Return ``(names -> 1-D arrays, sample_rate_hz or None, time array or None)``."""
    suffix = path.suffix.lower()
    if suffix in (".csv", ".txt", ".dat"):
        header, data = _columns_from_csv(path)
        names = header or [str(i + 1) for i in range(data.shape[1])]
        cols = {n: data[:, i] for i, n in enumerate(names)}
        t = None
        for tn in TIME_NAMES:
            if tn in cols:
                t = cols.pop(tn)
                break
        if t is None and header is None and data.shape[1] >= 2 and sample_rate_hz is None:
            # an unnamed first column that increases uniformly is a time column
            c0 = data[:, 0]
            d = np.diff(c0)
            if d.size and np.all(d > 0) and np.ptp(d) <= 1e-6 * abs(d.mean()) + 1e-15:
                t = cols.pop("1")
        return cols, None, t
    if suffix == ".wav":
        from scipy.io import wavfile

        try:
            rate, data = wavfile.read(path)
        except ValueError as exc:
            raise SignalError(f"{path}: not a readable WAV file ({exc})") from None
        data = np.asarray(data, dtype=float)
        if data.ndim == 1:
            data = data[:, None]
        return {str(i + 1): data[:, i] for i in range(data.shape[1])}, float(rate), None
    if suffix == ".mat":
        from scipy.io import loadmat

        try:
            mat = loadmat(path, squeeze_me=True)
        except (ValueError, NotImplementedError, OSError) as exc:
            raise SignalError(f"{path}: not a readable MATLAB file ({exc})") from None
        cols = {k: np.atleast_1d(np.asarray(v, dtype=float)).ravel() for k, v in mat.items()
                if not k.startswith("__") and isinstance(v, np.ndarray) and v.size > 16
                and v.dtype.kind in "fiu"}
        return cols, None, None
    if suffix in (".npy", ".npz"):
        try:
            obj = np.load(path, allow_pickle=False)
        except ValueError as exc:
            raise SignalError(f"{path}: not a readable NumPy file ({exc})") from None
        if suffix == ".npy":
            arr = np.asarray(obj, dtype=float)
            arr = arr[:, None] if arr.ndim == 1 else arr
            if arr.ndim != 2:
                raise SignalError(f"{path}: expected a 1-D or 2-D array, got {arr.ndim}-D")
            if arr.shape[0] < arr.shape[1]:
                arr = arr.T
            return {str(i + 1): arr[:, i] for i in range(arr.shape[1])}, None, None
        cols = {k: np.asarray(obj[k], dtype=float).ravel() for k in obj.files}
        fs = cols.pop("sample_rate_hz", None)
        t = next((cols.pop(n) for n in TIME_NAMES if n in cols), None)
        return cols, None if fs is None else float(fs[0]), t
    if suffix in (".nc", ".netcdf"):
        import xarray as xr

        try:
            with xr.open_dataset(path) as ds:
                cols = {n: ds[n].values.astype(float) for n in ("ax", "ay") if n in ds}
                t = ds["time_s"].values.astype(float) if "time_s" in ds.coords else None
                fs = ds.attrs.get("sample_rate_hz")
        except (OSError, ValueError) as exc:
            raise SignalError(f"{path}: not a readable netCDF file ({exc})") from None
        return cols, None if not fs else float(fs), t
    raise SignalError(f"{path}: unknown format {suffix!r}; use .csv, .wav, .mat, .npy, .npz "
                      "or .nc")


def read_signal(
    path: str | Path,
    *,
    sample_rate_hz: float | None = None,
    channel: str | None = None,
    calibration: float = 1.0,
) -> Signal:
    """Read a recording. ``calibration`` converts file units to m/s^2 (e.g. 9.81 for g)."""
    path = Path(path)
    if not path.is_file():
        raise SignalError(f"{path}: no such file")
    if not (math.isfinite(calibration) and calibration != 0.0):
        raise SignalError(f"--calibration {calibration!r} must be a finite non-zero factor")
    cols, fs_file, t = _named_arrays(path, sample_rate_hz)
    mapping = parse_channel_map(channel)
    chosen: dict[str, np.ndarray] = {}
    lowered = {k.lower(): v for k, v in cols.items()}
    if mapping:
        for key, name in mapping.items():
            if name not in cols and name.lower() not in lowered:
                raise SignalError(f"{path}: no channel {name!r}; it has: "
                                  + ", ".join(sorted(cols)))
            chosen[key] = cols.get(name, lowered.get(name.lower()))
    else:
        for key in ("ax", "ay"):
            if key in lowered:
                chosen[key] = lowered[key]
        if not chosen:
            if len(cols) == 1:
                chosen["ay"] = next(iter(cols.values()))
            elif len(cols) == 2 and all(k.isdigit() for k in cols):
                a, b = cols.values()
                chosen = {"ax": a, "ay": b}
            else:
                raise SignalError(f"{path}: cannot tell which channel is which ("
                                  + ", ".join(sorted(cols)) + "); pick with --channel, "
                                  "e.g. --channel ay=NAME")
    if any(v.size < 2 for v in chosen.values()):
        raise SignalError(f"{path}: fewer than two samples")
    fs = _sample_rate(path, t, fs_file, sample_rate_hz)
    n = {v.size for v in chosen.values()}
    if len(n) != 1:
        raise SignalError(f"{path}: channels have different lengths {sorted(n)}")
    return Signal(sample_rate_hz=fs,
                  ax=None if "ax" not in chosen else chosen["ax"] * calibration,
                  ay=None if "ay" not in chosen else chosen["ay"] * calibration)


def _sample_rate(path: Path, t, fs_file, fs_given) -> float:
    if t is not None:
        if not np.all(np.isfinite(t)):
            raise SignalError(f"{path}: the time column has non-finite values")
        d = np.diff(t)
        if d.size == 0 or np.any(d <= 0):
            raise SignalError(f"{path}: the time column is not increasing; sort the samples "
                              "or drop the time column and give --sample-rate")
        mean = float(d.mean())
        if np.max(np.abs(d - mean)) > 1e-3 * mean + 1e-9:
            raise SignalError(f"{path}: the time column is not uniform (steps from "
                              f"{d.min():.3g} to {d.max():.3g} s); resample it first")
        fs_t = 1.0 / mean
        if fs_given is not None and abs(fs_given - fs_t) > 1e-3 * fs_t:
            raise SignalError(f"{path}: --sample-rate {fs_given:g} Hz disagrees with the time "
                              f"column ({fs_t:.6g} Hz); drop one of them")
        return fs_t
    if fs_given is not None:
        return float(fs_given)
    if fs_file is not None:
        return float(fs_file)
    raise SignalError(f"{path}: no time column and no sample rate in the file; give "
                      "--sample-rate HZ")


def check_signal(signal: Signal, *, f_bpo_hz: float, band_top_hz: float,
                 min_passes: int = 20) -> None:
    """Refuse records that cannot give an estimate, before any work is done."""
    fs = signal.sample_rate_hz
    for name, x in (("ax", signal.ax), ("ay", signal.ay)):
        if x is None:
            continue
        if not np.all(np.isfinite(x)):
            bad = int(np.count_nonzero(~np.isfinite(x)))
            raise SignalError(f"channel {name} has {bad} NaN or infinite samples; remove or "
                              "interpolate them")
        if np.ptp(x) == 0.0:
            raise SignalError(f"channel {name} is constant; check the sensor and the channel")
        peak = np.max(np.abs(x))
        at_rail = np.abs(np.abs(x) - peak) <= 1e-9 * peak
        if np.count_nonzero(at_rail) > max(3, 1e-3 * x.size):
            raise SignalError(f"channel {name} is clipped ({int(at_rail.sum())} samples at "
                              f"+-{peak:.4g}); record with a larger input range")
    passes = signal.duration_s * f_bpo_hz
    if passes < min_passes:
        raise SignalError(f"the record holds {passes:.1f} ball passes (f_bpo = "
                          f"{f_bpo_hz:.1f} Hz); at least {min_passes} are needed, record "
                          f"{min_passes / f_bpo_hz:.2f} s or more")
    if 0.5 * fs < band_top_hz:
        raise SignalError(f"sample rate {fs:g} Hz is too low: the rigid-body mode band reaches "
                          f"{band_top_hz:.0f} Hz, so at least {2 * band_top_hz:.0f} Hz is "
                          "needed")
