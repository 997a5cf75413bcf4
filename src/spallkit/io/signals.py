"""Reading measured recordings into a :class:`Signal`.

The formats and how each is read are in :mod:`spallkit.io.formats` (one registry for every
command). Here the columns become a :class:`Signal`: they are mapped to ``ax``
(horizontal) and ``ay`` (vertical, the load direction) by name (``ax``, ``acc_x``, ``x``,
...), by a ``channel`` mapping such as ``"ay=X097_DE_time"``, ``"ax=2,ay=3"``,
``"t=Zeit,ay=Kanal 2"`` or ``"ay=Vibration/Accel Y"`` (a TDMS group and channel), or by
default (a single channel is ``ay``, two unnamed ones are ``ax, ay``); units the file
states are converted to m/s^2 and the conversion is kept in :attr:`Signal.units`; the rate
comes from the time column, the file or ``--sample-rate``, which must agree. Every problem
is a one-line :class:`SignalError` that says what was found and what to do.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SignalError
from .formats import Columns, read_columns, suffix_list
from .formats._base import AX_NAMES, AY_NAMES, simple, split_unit
from .rates import mixed_rates, resample
from .source import check_recording_path
from .units import conversion

__all__ = ["Signal", "SignalError", "parse_channel_map", "read_signal"]


@dataclass(frozen=True)
class Signal:
    """A housing acceleration record: horizontal ``ax`` and/or vertical ``ay`` in m/s^2.

    Attributes
    ----------
    sample_rate_hz : float
    ax, ay : ndarray, shape (n,), or None
        Accelerations (m/s^2); at least one is given.
    full_scale : float or None
        Magnitude (m/s^2) at which the recording's integer format clips, if it has one.
    tacho : ndarray, shape (n,), or None
        A tachometer channel (pulses, in file units) sampled with the accelerations.
    units : mapping of str to str
        Provenance of each channel: the unit the file stated and how it was converted,
        e.g. ``{"ay": "g -> m/s^2 x 9.80665"}``.
    source_format : str
        The key of the format it was read from (:data:`spallkit.io.formats.FORMATS`), or
        ``""`` for a signal made in memory.

    Examples
    --------
    >>> sig = Signal(32768.0, ay=np.zeros(32768) + np.random.default_rng(0).normal(size=32768))
    >>> sig.duration_s, sig.ax is None
    (1.0, True)
    """

    sample_rate_hz: float
    ax: np.ndarray | None = None
    ay: np.ndarray | None = None
    full_scale: float | None = None
    tacho: np.ndarray | None = None
    units: Mapping[str, str] = field(default_factory=dict)
    source_format: str = ""

    def __post_init__(self) -> None:
        if self.ax is None and self.ay is None:
            raise SignalError("the signal has no channel: give ax, ay or both")
        if not self.sample_rate_hz > 0:
            raise SignalError(f"sample rate {self.sample_rate_hz!r} Hz must be > 0")
        if self.tacho is not None and np.shape(self.tacho) != (self.n_samples,):
            raise SignalError(f"the tachometer channel has {np.size(self.tacho)} samples, the "
                              f"accelerations {self.n_samples}: record them together")

    @property
    def channels(self) -> list[np.ndarray | None]:
        return [self.ax, self.ay]

    @property
    def n_samples(self) -> int:
        return int((self.ax if self.ax is not None else self.ay).size)

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.sample_rate_hz


def parse_channel_map(spec: str | None) -> dict[str, str]:
    """``"ay=X097_DE_time"``, ``"ax=2,ay=3"``, ``"t=time,ay=Kanal 2"`` or just a name
    (-> ay). Keys are ``ax``, ``ay`` and ``t`` (the time column); a value is a column's name
    as in the file (any case; ``GROUP/CHANNEL`` in TDMS files) or its number counted from 1.
    """
    if not spec:
        return {}
    out = {}
    for part in spec.split(","):
        part = part.strip()
        if "=" in part:
            key, name = (p.strip() for p in part.split("=", 1))
            key = {"time": "t"}.get(key.lower(), key.lower())
            if key not in ("ax", "ay", "t"):
                raise SignalError(f"--channel {spec!r}: map to 'ax' or 'ay' (or 't' for the "
                                  "time column), e.g. ay=NAME")
            if not name:
                raise SignalError(f"--channel {spec!r}: {key}= needs a column name or number")
            out[key] = name
        elif part:
            out["ay"] = part
    return out


def _leaf(cols: Columns, name: str) -> str:
    """A channel's own name, without its group (``"Vibration/ay"`` -> ``"ay"``)."""
    return name.rsplit(cols.group_sep, 1)[-1] if cols.group_sep else name


def _pick(path: Path, cols: Columns, name: str, what: str) -> str:
    """The column ``name`` (any case, or its number from 1) names, or one line why not."""
    if name in cols.data:
        return name
    lowered = {k.lower(): k for k in cols.data}
    if name.lower() in lowered:
        return lowered[name.lower()]
    if name in cols.records:
        raise SignalError(cols.records[name])
    names = list(cols.data)
    order = cols.order or names  # columns in file order, the time column included
    if name.isdigit() and 1 <= int(name) <= len(order) and order[int(name) - 1] in cols.data:
        return order[int(name) - 1]
    dup = next((d for d in cols.duplicates if d.lower() == name.lower()), None)
    if dup is not None:
        raise _duplicated(path, cols, dup)
    if cols.group_sep and cols.group_sep not in name:  # a channel's name without its group
        leaves = [k for k in names if _leaf(cols, k).lower() == name.lower()]
        if len(leaves) == 1:
            return leaves[0]
    raise SignalError(f"{path}: no channel {name!r} for {what}; it has: "
                      + ", ".join(sorted(names)))


def _duplicated(path: Path, cols: Columns, name: str) -> SignalError:
    """The error for a name that several columns share: a name cannot pick one of them."""
    numbers = cols.duplicates[name]
    listed = ", ".join(map(str, numbers[:-1])) + f" and {numbers[-1]}"
    where = f"the header {cols.header!r}" if cols.header else "the file"
    free = [str(k) for k, n in enumerate(cols.order, 1) if n in cols.data][:2]
    hint = f"ax={free[0]},ay={free[1]}" if len(free) == 2 else f"ay={free[0]}"
    return SignalError(f"{path}: {where} names {len(numbers)} columns {name!r} (columns "
                       f"{listed}), so the name cannot tell them apart; rename them, or "
                       f"pick columns by number, e.g. --channel '{hint}'")


def _uniform_time(t: np.ndarray) -> bool:
    """Is ``t`` a time axis of a uniformly sampled record (first column, no header)?"""
    d = np.diff(t)
    return bool(d.size > 1 and np.all(d > 0) and np.ptp(d) <= 1e-3 * abs(d.mean()) + 1e-15)


def _choose(path: Path, cols: Columns, mapping: dict[str, str]) -> dict[str, str]:
    """Which column is ``ax`` and which ``ay``: by ``--channel``, by name, or by position."""
    if mapping:
        chosen = {k: _pick(path, cols, v, k) for k, v in mapping.items() if k != "t"}
        if len(set(chosen.values())) < len(chosen):
            raise SignalError(f"--channel: ax and ay are the same column "
                              f"{next(iter(chosen.values()))!r}; give two columns")
        return chosen
    if cols.duplicates:
        raise _duplicated(path, cols, next(iter(cols.duplicates)))
    by_name = {}
    for key, known, axis in (("ax", AX_NAMES, "x"), ("ay", AY_NAMES, "y")):
        hits = [n for n in cols.data if simple(split_unit(_leaf(cols, n))[0]) in known]
        if not hits:  # "Beschl. X", "Accel-Y", "Kanal x": a last word that names the axis
            hits = [n for n in cols.data if cols.named and
                    re.split(r"[^0-9a-z]+", split_unit(n)[0].lower().strip())[-1] == axis]
        if len(hits) == 1:
            by_name[key] = hits[0]
    if by_name:
        return by_name
    wanted = [n for n in cols.records if simple(n)[:2] in ("ax", "ay")] or list(cols.records)
    if wanted and len(cols.data) == 0:
        raise SignalError(cols.records[wanted[0]])
    names = list(cols.data)
    if not names:
        besides = f" besides the time column {cols.time_name!r}" if cols.time_name else ""
        raise SignalError(f"{path}: no signal column{besides}; a recording needs a column "
                          "of acceleration samples (e.g. a header t,ax,ay)")
    if len(names) == 1:
        return {"ay": names[0]}
    if len(names) == 2 and not cols.named:
        return {"ax": names[0], "ay": names[1]}
    found = (f"the header is {cols.header!r}" if cols.header
             else "its columns are: " + ", ".join(names[:12]))
    t = f"t={cols.time_name}," if cols.time_name else ""
    hint = f"{t}ax={names[0]},ay={names[1]}" if len(names) >= 2 else f"ay={names[0]}"
    raise SignalError(f"{path}: cannot tell which channel is which ({found}); pick them "
                      f"with --channel '{hint}'")


def read_signal(
    path: str | Path,
    *,
    sample_rate_hz: float | None = None,
    channel: str | None = None,
    calibration: float | None = None,
    tacho: str | None = None,
    resample_hz: float | None = None,
) -> Signal:
    """Read a recording in any registered format (:mod:`spallkit.io.formats`).

    Parameters
    ----------
    path : str or Path
    sample_rate_hz : float, optional
        For files with neither a time column nor a rate; where the file has one, the two
        must agree (to 0.01 %).
    channel : str, optional
        Which columns are ``ax``, ``ay`` and the time ``t`` (:func:`parse_channel_map`);
        default: by name (``ax``, ``acc_x``, ``x``, ...), or a single column as ``ay``, or
        two unnamed columns as ``ax, ay``.
    calibration : float, optional
        (m/s^2) per file unit, e.g. 9.81 for g; default 1, or the unit in the file
        (``ax [g]``), which must then not be given again.
    tacho : str, optional
        The tachometer column, by name, number (from 1) or ``GROUP/CHANNEL``; it is kept
        in file units (no acceleration unit applies to it).
    resample_hz : float, optional
        Resample every chosen channel to this rate (:func:`scipy.signal.resample_poly`),
        as channels that run at different rates (MDF channel groups) need; the
        provenance (:attr:`Signal.units`) says so. Without it such channels are refused.

    Returns
    -------
    Signal
        In m/s^2, at the file's rate: a rate recovered from a time column or a sample
        interval (``wf_increment``, ``abscissa_inc``, time stamps) is rounded to the
        nominal one (an integer number of hertz, or the file's or given rate) when it
        agrees with it to 1e-6, so that the same samples give the same result from any
        format.

    Examples
    --------
    >>> import tempfile
    >>> csv = Path(tempfile.mkdtemp()) / "rec.csv"
    >>> t = np.arange(4096) / 8192.0
    >>> np.savetxt(csv, np.column_stack([t, np.sin(900 * t), np.cos(900 * t)]),
    ...            delimiter=",", header="time_s,acc_x,acc_y", comments="")
    >>> sig = read_signal(csv)
    >>> sig.sample_rate_hz, sig.n_samples, sig.ax is not None, sig.source_format
    (8192.0, 4096, True, 'text')
    """
    path = check_recording_path(path, suffixes=suffix_list())
    if calibration is not None and not (math.isfinite(calibration) and calibration != 0.0):
        raise SignalError(f"--calibration {calibration!r} must be a finite non-zero factor")
    cols = read_columns(path)
    mapping = parse_channel_map(channel)
    wanted_t = mapping.get("t", "")
    if wanted_t.isdigit() and cols.order and 1 <= int(wanted_t) <= len(cols.order):
        wanted_t = cols.order[int(wanted_t) - 1]  # a column number: its name
    same = cols.time_name is not None and "t" in mapping and simple(split_unit(
        wanted_t)[0]) == simple(split_unit(cols.time_name)[0])
    if "t" in mapping and not same:
        name = _pick(path, cols, mapping["t"], "t")
        cols.time_s, cols.time_name = cols.data.pop(name), name
    elif cols.time_s is None and not cols.named and len(cols.data) >= 2 \
            and _uniform_time(cols.data["1"]):
        # an unnamed first column that increases uniformly is a time column
        cols.time_s, cols.time_name = cols.data.pop("1"), "1"
    tacho_name = None if tacho is None else _pick(path, cols, str(tacho), "the tachometer")
    tacho_values = None if tacho_name is None else cols.data.pop(tacho_name)
    chosen = _choose(path, cols, mapping)
    arrays, units = {}, {}
    for key, name in chosen.items():
        unit = cols.unit.get(name, cols.unit.get(split_unit(name)[0]))
        unit_factor = cols.scale.get(split_unit(name)[0], cols.scale.get(name))
        factor = _factor(path, name, unit_factor, calibration)
        arrays[key] = (cols.data[name], factor)
        calibrated = unit_factor is None and calibration is not None or (
            unit_factor is not None and math.isnan(unit_factor))
        units[key] = conversion(unit, factor, calibrated=calibrated)
    for key, (values, factor) in arrays.items():
        _check_values(path, key, values, factor, "m/s^2")
    picked, samples = dict(chosen), {k: v for k, (v, _) in arrays.items()}
    if tacho_values is not None:
        tacho_unit = cols.unit.get(tacho_name)
        units["tacho"] = f"{tacho_unit} (file units)" if tacho_unit else "file units"
        _check_values(path, "tacho", tacho_values, 1.0, "file units")
        picked["tacho"], samples["tacho"] = tacho_name, tacho_values
    own = {k: cols.rates[n] for k, n in picked.items() if n in cols.rates}
    fs = None
    if not mixed_rates(path, picked, own, resample_hz):
        _same_lengths(path, samples, picked)
        if own and cols.rate_hz is None:  # the chosen channels' own rate, one for all
            # 1 / wf_increment, or time stamps: rounded to the nominal rate like a time column
            cols.rate_hz = _nominal(next(iter(own.values())))
            cols.rate_source = cols.rate_source or "the channels' own rate"
        fs = _sample_rate(path, cols, sample_rate_hz)
    if resample_hz is not None:
        for key in samples:
            samples[key], note = resample(path, samples[key], own.get(key, fs), resample_hz)
            if note:
                units[key] = f"{units[key]}; {note}"
        fs = float(resample_hz)
        _same_lengths(path, samples, picked)
    full = None
    if cols.full_scale is not None:
        full = cols.full_scale * min(abs(f) for _, f in arrays.values())
    si = {k: samples[k] * factor for k, (_, factor) in arrays.items()}
    return Signal(sample_rate_hz=fs, ax=si.get("ax"), ay=si.get("ay"), full_scale=full,
                  tacho=samples.get("tacho"), units=units, source_format=cols.format)


def _same_lengths(path: Path, samples: dict[str, np.ndarray], names: dict[str, str]) -> None:
    """Refuse channels too short or of different lengths (the tachometer's included)."""
    accel = {k: v.size for k, v in samples.items() if k != "tacho"}
    n = set(accel.values())
    if min(n) < 2:
        raise SignalError(f"{path}: fewer than two samples")
    if len(n) != 1:
        raise SignalError(f"{path}: channels have different lengths {sorted(n)}")
    if "tacho" in samples and samples["tacho"].size not in n:
        raise SignalError(f"{path}: the tachometer channel {names['tacho']!r} has "
                          f"{samples['tacho'].size} samples, the accelerations {min(n)}")


#: The largest magnitude a sample may have (m/s^2): far above any accelerometer's range
#: (shock sensors reach 1e6 m/s^2), and low enough that the squares and spectra of records
#: of up to 1e9 samples stay finite in double precision (1e100 x 1e9, squared, is 1e218).
MAX_ABS = 1e100
#: The smallest peak magnitude a record that is not all zeros may have: below it the
#: squares of the samples underflow (1e-100 squared is 1e-200, still above 1e-308).
MIN_ABS = 1e-100


def _check_values(path: Path, key: str, x: np.ndarray, factor: float, unit: str) -> None:
    """Refuse a channel whose samples ``x`` (file units; ``factor`` converts them to
    ``unit``) cannot be computed with: NaN or infinite ones, or magnitudes whose powers
    overflow or underflow once converted."""
    finite = np.isfinite(x)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise SignalError(f"{path}: channel {key} has {bad.size} NaN or infinite samples "
                          f"(the first is sample {bad[0] + 1}); remove or interpolate them")
    peak = float(np.max(np.abs(x))) * abs(factor)  # a Python float overflows to inf quietly
    if peak > MAX_ABS:
        raise SignalError(f"{path}: channel {key} reaches {peak:.3g} {unit}, beyond "
                          f"{MAX_ABS:.0e}: its powers overflow; check the file's unit and "
                          "--calibration")
    if 0.0 < peak < MIN_ABS:
        raise SignalError(f"{path}: channel {key} peaks at {peak:.3g} {unit}, below "
                          f"{MIN_ABS:.0e}: its powers underflow; check the file's unit and "
                          "--calibration")


def _factor(path: Path, name: str, unit_factor: float | None, calibration: float | None
            ) -> float:
    if unit_factor is None:
        return 1.0 if calibration is None else calibration
    if math.isnan(unit_factor):  # the file states a unit that is not an acceleration
        if calibration is None:
            raise SignalError(f"{path}: column {name!r} is not in an acceleration unit; give "
                              "--calibration, its (m/s^2) per file unit")
        return calibration
    if calibration is not None and calibration != 1.0:
        raise SignalError(f"{path}: column {name!r} states its unit, which spallkit "
                          "converts; drop --calibration")
    return unit_factor


def _nominal(rate: float, *others: float | None) -> float:
    """``rate`` rounded to a nominal one it agrees with to 1e-6: another source's rate, or
    a whole number of hertz; else ``rate``."""
    for candidate in (*others, float(round(rate))):
        if candidate is not None and candidate > 0 and abs(rate - candidate) <= 1e-6 * rate:
            return float(candidate)
    return rate


def _sample_rate(path: Path, cols: Columns, fs_given: float | None) -> float:
    """The record's rate from the time column, the file and ``--sample-rate``, which must
    agree where more than one is given."""
    sources = []
    if cols.time_s is not None:
        t = cols.time_s
        if not np.all(np.isfinite(t)):
            raise SignalError(f"{path}: the time column has non-finite values")
        if np.max(np.abs(t)) > MAX_ABS:
            raise SignalError(f"{path}: the time column reaches {np.max(np.abs(t)):.3g} s; "
                              "is it a time? drop it and give --sample-rate")
        d = np.diff(t)
        if d.size == 0 or np.any(d <= 0):
            raise SignalError(f"{path}: the time column is not increasing; sort the samples "
                              "or drop the time column and give --sample-rate")
        k = np.arange(t.size, dtype=float)
        slope, intercept = np.polyfit(k, t, 1)  # timestamps printed with few digits jitter
        if np.max(np.abs(t - (intercept + slope * k))) > 0.1 * slope:
            raise SignalError(f"{path}: the time column is not uniform (steps from "
                              f"{d.min():.3g} to {d.max():.3g} s); resample it first")
        if 1.0 / slope < 100.0 and fs_given is None and cols.rate_hz is None:
            raise SignalError(f"{path}: the time column gives {1.0 / slope:.4g} Hz, far too "
                              "low for bearing vibration; if it is in milliseconds, name it "
                              "'t [ms]' in the header (or drop it and give --sample-rate)")
        sources.append((1.0 / slope, "the time column"))
    if cols.rate_hz is not None:
        if not (math.isfinite(cols.rate_hz) and 0.0 < cols.rate_hz <= 1e12):
            raise SignalError(f"{path}: {cols.rate_source} gives a sample rate of "
                              f"{cols.rate_hz!r} Hz; fix the file or give --sample-rate")
        sources.append((cols.rate_hz, cols.rate_source))
    if fs_given is not None:
        sources.append((float(fs_given), "--sample-rate"))
    if not sources:
        why = f" ({cols.no_rate})" if cols.no_rate else ""
        raise SignalError(f"{path}: no time column and no sample rate in the file{why}; give "
                          "--sample-rate HZ")
    for (a, wa), (b, wb) in zip(sources, sources[1:], strict=False):
        if abs(a - b) > 1e-4 * max(a, b):
            first, second = (wb, b), (wa, a)
            if wb == "--sample-rate":
                raise SignalError(f"{path}: --sample-rate {b:g} Hz disagrees with {wa} "
                                  f"({a:.6g} Hz); drop --sample-rate or fix the file")
            raise SignalError(f"{path}: {first[0]} gives {first[1]:.6g} Hz but {second[0]} "
                              f"{second[1]:.6g} Hz; fix the file")
    if cols.time_s is not None:
        return _nominal(sources[0][0], *(r for r, _ in sources[1:]))
    return sources[0][0]
