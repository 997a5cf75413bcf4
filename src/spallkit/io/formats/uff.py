"""Universal File Format dataset 58 (``.uff``, ``.unv``: modal and vibration analysers),
read with pyuff.

Each dataset 58 of function type 1 (a time response) is one channel, named by its
function id (``id1``) where that is set and unique, else by its response node and
direction (``node 1 +Y``); its rate is ``1 / abscissa_inc`` and its unit the ordinate's
``ordinate_axis_units_lab``. Other datasets (units 164, header 151) are passed over; a
file with no dataset 58 of a time response is refused with what it holds.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...errors import SignalError
from ._base import Columns, library, numeric, reason, uniform_rate

_DIRECTIONS = {0: "", 1: " +X", 2: " +Y", 3: " +Z", -1: " -X", -2: " -Y", -3: " -Z",
               4: " +RX", 5: " +RY", 6: " +RZ", -4: " -RX", -5: " -RY", -6: " -RZ"}
#: function types of dataset 58 (the format's own list), for the message
_FUNCTIONS = {0: "general", 1: "time response", 2: "auto spectrum", 3: "cross spectrum",
              4: "frequency response function", 5: "transmissibility", 6: "coherence",
              7: "auto correlation", 8: "cross correlation", 9: "power spectral density",
              10: "energy spectral density", 11: "probability density function",
              12: "spectrum", 13: "cumulative frequency distribution"}


def sniff(head: bytes) -> bool:
    """Does the content start like a UFF file (a line ``    -1``, then a dataset number)?"""
    lines = [ln.strip() for ln in head.splitlines() if ln.strip()]
    if not lines or lines[0] != b"-1":
        return False
    after = next((ln for ln in lines if ln != b"-1"), b"")  # pyuff's binary sets: -1 twice
    return after.split()[0].rstrip(b"b").isdigit() if after else False


def read(path: Path) -> Columns:
    """Read a UFF file's datasets 58 (see the module docstring)."""
    pyuff = library(path, "pyuff", "pyuff", "UFF files")
    _check_complete(path)
    try:
        uff = pyuff.UFF(str(path))
        types = [int(t) for t in uff.get_set_types()]
        sets = [uff.read_sets(k) for k, t in enumerate(types) if t == 58]
    except Exception as exc:  # noqa: BLE001 - pyuff raises many kinds on damaged files
        raise SignalError(f"{path}: not a readable UFF file ({reason(exc)}); it may be cut "
                          "short: export it again") from None
    if not sets:
        held = ", ".join(sorted({str(t) for t in types})) or "none"
        raise SignalError(f"{path}: no dataset 58 (a measured function) in the UFF file; it "
                          f"holds dataset types {held}")
    records = [s for s in sets if int(s.get("func_type", 0)) == 1]
    if not records:
        kinds = sorted({_FUNCTIONS.get(int(s.get("func_type", 0)), "unknown") for s in sets})
        raise SignalError(f"{path}: no time response among its datasets 58 (they hold "
                          f"{', '.join(kinds)}); a recording is a time response (type 1)")
    ids = [str(s.get("id1", "")).strip() for s in records]
    cols = Columns({})
    for k, (rec, id1) in enumerate(zip(records, ids, strict=True), 1):
        name = id1 if id1 and id1.upper() != "NONE" and ids.count(id1) == 1 else (
            f"node {rec.get('rsp_node', k)}{_DIRECTIONS.get(int(rec.get('rsp_dir', 0)), '')}")
        if name in cols.data:
            name = f"{name} ({k})"
        data = np.asarray(rec.get("data", []))
        if data.size != int(rec.get("num_pts", data.size)):
            raise SignalError(f"{path}: record {k} holds {data.size} of its {rec['num_pts']} "
                              "points; the file is cut short: export it again")
        cols.data[name] = numeric(path, f"record {k} ({name})", data)
        cols.order.append(name)
        unit = str(rec.get("ordinate_axis_units_lab", "")).strip()
        cols.set_unit(name, unit if unit and unit.upper() != "NONE" else None)
        rate = _rate(rec)
        if rate is None:
            raise SignalError(f"{path}: record {k} ({name}) has no uniform abscissa "
                              f"increment; it is not a sampled time record")
        cols.rates[name] = rate
    cols.rate_source = "the records' abscissa increment"
    return cols


def _check_complete(path: Path) -> None:
    """Refuse a file cut short: pyuff reads the datasets before the cut and drops the
    rest without a word. Every dataset is enclosed in two ``-1`` lines, so a whole file
    ends with one and, where it is text (binary datasets may hold any bytes), has an even
    number of them."""
    raw = path.read_bytes()
    lines = raw.rstrip().splitlines()
    whole = bool(lines) and lines[-1].strip() == b"-1"
    if whole and b"58b" not in raw[:4096]:
        whole = sum(1 for ln in lines if ln.strip() == b"-1") % 2 == 0
    if not whole:
        raise SignalError(f"{path}: the UFF file is truncated (its last dataset has no "
                          "closing -1 line); it was cut short while copying: export it again")


def _rate(rec: dict) -> float | None:
    if int(rec.get("abscissa_spacing", 1)) == 1:
        inc = float(rec.get("abscissa_inc", 0.0))
        return 1.0 / inc if math.isfinite(inc) and inc > 0 else None
    x = rec.get("x")
    return None if x is None else uniform_rate(np.asarray(x, dtype=float))
