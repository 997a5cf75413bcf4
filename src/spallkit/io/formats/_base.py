"""What every format reader returns (:class:`Columns`), and the helpers they share.

A reader turns one file into :class:`Columns`: named arrays in file units, with what the
file says about time, rate and units. Choosing channels and converting them is
:mod:`spallkit.io.signals`' job, the same for every format.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import SignalError
from ..units import accel_factor

TIME_NAMES = {"t", "time", "times", "timestamp", "zeit", "tiempo", "temps", "ts"}
#: Names (lower case, letters and digits only) that mean the horizontal and vertical channel.
AX_NAMES = {"ax", "accx", "accelx", "accelerationx", "x", "horizontal", "h", "ahorizontal"}
AY_NAMES = {"ay", "accy", "accely", "accelerationy", "y", "vertical", "v", "avertical"}
RATE_KEYS = {"sample_rate_hz", "sample_rate", "samplerate", "fs", "sr", "sampling_rate",
             "sampling_frequency"}
#: the optional extra that installs the readers of the measurement systems' formats
EXTRA = "formats"


@dataclass
class Columns:
    """What a recording file holds, before any channel is chosen.

    ``data`` maps each column's name (as in the file; numbers from ``"1"`` where it has
    none) to its samples in file units; ``scale`` holds the factor to m/s^2 of columns
    whose unit the file states (NaN: a unit that is no acceleration) and ``unit`` that unit
    as written; ``full_scale`` the magnitude an integer format clips at.
    """

    data: dict[str, np.ndarray]
    time_s: np.ndarray | None = None
    time_name: str | None = None
    rate_hz: float | None = None
    rate_source: str = ""
    scale: dict[str, float] = field(default_factory=dict)
    unit: dict[str, str] = field(default_factory=dict)
    full_scale: float | None = None
    header: str | None = None  # the header line as found, for messages
    named: bool = True  # False: the columns have numbers, not names
    #: variables that hold many records (name -> why they cannot be read as one channel)
    records: dict[str, str] = field(default_factory=dict)
    #: the columns' names in file order, the time column included (for ``--channel 2``)
    order: list[str] = field(default_factory=list)
    #: rates of channels that carry their own (TDMS, UFF, MDF): name -> Hz
    rates: dict[str, float] = field(default_factory=dict)
    #: names the file gives to more than one column -> their numbers (from 1)
    duplicates: dict[str, list[int]] = field(default_factory=dict)
    #: the separator of group and channel in names (``"/"`` for TDMS), or None
    group_sep: str | None = None
    #: the format's key in the registry (set by :func:`~spallkit.io.formats.read_columns`)
    format: str = ""
    #: why the file gives no rate, where its format usually would (for the message)
    no_rate: str = ""

    def set_unit(self, name: str, unit: str | None) -> None:
        """Record the unit the file states for column ``name`` (nothing if it states
        none)."""
        if unit is not None:
            self.unit[name] = unit
            self.scale[name] = accel_factor(unit)


def split_unit(label: str) -> tuple[str, str | None]:
    """``"ax [m/s^2]"`` -> ``("ax", "m/s^2")``; ``"t"`` -> ``("t", None)``."""
    label = label.strip().strip('"\'').strip()
    m = _UNIT.match(label)
    if m and m["name"]:
        unit = next(u for u in (m["u1"], m["u2"], m["u3"]) if u is not None)
        return m["name"].strip(), unit.strip()
    return label, None


_UNIT = re.compile(r"^(?P<name>.*?)\s*(?:\[(?P<u1>[^\]]*)\]|\((?P<u2>[^)]*)\)|"
                   r"\{(?P<u3>[^}]*)\})\s*$")


def simple(name: str) -> str:
    """A name reduced to lower-case letters and digits, for matching (``"Acc_X"`` ->
    ``"accx"``)."""
    return re.sub(r"[^0-9a-zµμ]", "", name.lower())


def unique_names(names: list[str]) -> tuple[list[str], dict[str, list[int]]]:
    """Keys for columns whose names may repeat: a name given once is its own key, a name
    given to several columns becomes ``name#k`` (``k`` the column's number from 1), so
    that no column hides another and each can still be picked by number.

    Examples
    --------
    >>> unique_names(["t", "ax", "ax"])
    (['t', 'ax#2', 'ax#3'], {'ax': [2, 3]})
    """
    seen: dict[str, list[int]] = {}
    for k, n in enumerate(names, 1):
        seen.setdefault(n.lower(), []).append(k)
    dup = {names[ks[0] - 1]: ks for ks in seen.values() if len(ks) > 1}
    lowered = {n.lower() for n in dup}
    keys = [f"{n}#{k}" if n.lower() in lowered else n for k, n in enumerate(names, 1)]
    return keys, dup


def numeric(path: Path, what: str, arr: np.ndarray) -> np.ndarray:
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


def reason(exc: BaseException) -> str:
    """The first line of an exception's message (or its type), for a one-line error."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def library(path: Path, module: str, package: str, what: str):
    """Import the optional ``module`` that reads ``what``, or one line naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise SignalError(f"{path}: reading {what} needs {package}, which is not installed; "
                          f"pip install \"spallkit[{EXTRA}]\"") from None


def uniform_rate(t: np.ndarray) -> float | None:
    """The rate of uniformly spaced timestamps ``t`` (s), or None where they are not
    (steps differing by more than 0.1 % of a step: a gap or jitter)."""
    d = np.diff(np.asarray(t, dtype=float))
    if d.size == 0 or not np.all(d > 0) or not np.all(np.isfinite(d)):
        return None
    step = (t[-1] - t[0]) / d.size
    if np.ptp(d) > 1e-3 * step:
        return None
    return 1.0 / step if math.isfinite(1.0 / step) else None


@contextlib.contextmanager
def captured_logs(prefix: str) -> Iterator[list[str]]:
    """The messages the loggers ``prefix*`` emit inside the block, which are not printed:
    a library's warning (npTDMS: "less data than expected") tells what the reader must
    refuse, and the command line prints one line, not the library's."""
    messages: list[str] = []

    class _Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            messages.append(record.getMessage())

    keep = _Keep(logging.WARNING)
    names = [prefix, *(n for n in logging.Logger.manager.loggerDict if n.startswith(prefix))]
    saved = []
    for name in dict.fromkeys(names):
        log = logging.getLogger(name)
        saved.append((log, log.handlers[:], log.propagate))
        log.handlers[:] = [keep]
        log.propagate = False
    try:
        yield messages
    finally:
        for log, handlers, propagate in saved:
            log.handlers[:] = handlers
            log.propagate = propagate
