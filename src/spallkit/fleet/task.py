"""What one Dask task does: estimate one recording, and flatten the answer into a row.

This module runs on the workers. A worker process lives for the whole batch, so the numba
kernels it compiles (or loads from numba's cache) on its first record stay warm for the
rest, and each case file is parsed once per worker (:func:`_case`). The row is a flat dict
of JSON scalars, cheap to ship back and written by the client as one file.
"""

from __future__ import annotations

import functools
import json
import math
import os
import socket
import time
import tomllib
from dataclasses import dataclass
from typing import Any

from ..errors import SpallkitError

#: ``status`` of a row: the estimate ran (whatever it found) ...
OK = "ok"
#: ... a fault on a race is present but the estimator could not size it ...
NOT_SIZED = "not_sized"
#: ... the recording (or its channel, rate, calibration) is unfit: ``message`` says why ...
BAD_INPUT = "bad_input"
#: ... an unexpected exception (a bug: please report it) ...
INTERNAL_ERROR = "internal_error"
#: ... or the record took down a worker each time it ran (set by the client).
WORKER_DIED = "worker_died"
STATUSES = (OK, NOT_SIZED, BAD_INPUT, INTERNAL_ERROR, WORKER_DIED)

#: columns measured, not computed: they differ from run to run (all others are
#: bit-identical whatever the number of workers)
TIMING_COLUMNS = ("cpu_s", "wall_s", "worker")

#: the computed columns of a row and their types (the schema of results.parquet)
ESTIMATE_COLUMNS: dict[str, str] = {
    "status": "str", "message": "str", "answer": "str", "size_class": "str",
    "fault_detected": "bool", "fault_type": "str", "race": "str",
    "fault_frequency_hz": "float", "expected_fault_frequency_hz": "float",
    "fault_prominence_db": "float", "other_race_prominence_db": "float",
    "band_rms_m_per_s2": "float", "healthy_band_rms_m_per_s2": "float",
    "extent_deg": "float", "extent_deg_low": "float", "extent_deg_high": "float",
    "extent_mm": "float", "extent_mm_low": "float", "extent_mm_high": "float",
    "upper_bound_mm": "float", "order": "int", "family": "str", "depth_um": "float",
    "confidence": "float", "ambiguous": "bool", "branch_probabilities": "str",
    "delta_t_s": "float", "delta_t_std_s": "float", "assembly": "str", "calibrated": "bool",
    "duration_s": "float", "signal_sample_rate_hz": "float", "channels": "str",
    "cpu_s": "float", "wall_s": "float", "worker": "str",
}


@dataclass(frozen=True)
class RecordTask:
    """Everything a worker needs for one recording (the case as text: a few kB)."""

    key: str
    path: str
    case_text: str
    case_sha256: str
    channel: str | None
    calibration: float
    sample_rate_hz: float | None


@functools.lru_cache(maxsize=64)
def _case(sha256: str, text: str):
    """The parsed case, once per worker and case file (keyed by its hash)."""
    from ..casefile import parse_case

    return parse_case(tomllib.loads(text), source=f"case {sha256[:12]}")


def warm_up() -> None:
    """Import the estimator and load the compiled kernels (run on each worker before the
    first record, so that no record's timing pays for it)."""
    from ..casefile import paper_case
    from ..estimator import estimate  # noqa: F401 - the import is the point
    from ..model.dynamics import simulate

    simulate(paper_case(), duration_s=0.002)


def empty_row(status: str, message: str) -> dict[str, Any]:
    """A row with every estimate column empty (None), for a record that gave no estimate."""
    row: dict[str, Any] = dict.fromkeys(ESTIMATE_COLUMNS)
    row.update(status=status, message=message)
    return row


def run_record(task: RecordTask) -> dict[str, Any]:
    """Estimate one recording (this is the Dask task); never raises for a bad record.

    Returns
    -------
    dict
        ``key`` and the :data:`ESTIMATE_COLUMNS`: a :class:`SpallkitError` (unreadable or
        unfit recording) gives status ``bad_input``, any other exception
        ``internal_error``, both with the reason in ``message``.
    """
    wall0, cpu0 = time.perf_counter(), time.process_time()
    try:
        row = _estimate(task)
    except SpallkitError as exc:
        row = empty_row(BAD_INPUT, str(exc))
    except Exception as exc:  # noqa: BLE001 - one bad record must not stop the batch
        row = empty_row(INTERNAL_ERROR, f"{type(exc).__name__}: {exc} (a bug in spallkit; "
                        "please report it with this recording)")
    row.update(key=task.key, cpu_s=time.process_time() - cpu0,
               wall_s=time.perf_counter() - wall0,
               worker=f"{socket.gethostname()}:{os.getpid()}")
    return row


def _estimate(task: RecordTask) -> dict[str, Any]:
    from ..estimator.estimate import estimate_defect
    from ..io import read_signal

    case = _case(task.case_sha256, task.case_text)
    signal = read_signal(task.path, sample_rate_hz=task.sample_rate_hz, channel=task.channel,
                         calibration=task.calibration)
    result = estimate_defect(signal, case)
    row = flatten_estimate(result.to_dict())
    row.update(duration_s=float(signal.duration_s),
               signal_sample_rate_hz=float(signal.sample_rate_hz),
               channels=",".join(n for n, x in (("ax", signal.ax), ("ay", signal.ay))
                                 if x is not None))
    return row


def flatten_estimate(d: dict[str, Any]) -> dict[str, Any]:
    """The estimate's JSON (``EstimateResult.to_dict()``) as one flat row; candidates are
    left out (``spallkit estimate --json`` lists them for one recording).

    Examples
    --------
    >>> row = flatten_estimate({"success": True, "message": "no fault", "answer": "",
    ...                         "fault": {"detected": False, "frequency_hz": 71.6}})
    >>> row["status"], row["fault_detected"], row["fault_frequency_hz"], row["extent_mm"]
    ('ok', False, 71.6, None)
    >>> flatten_estimate({"race": "inner", "fault": {"detected": True, "type": "inner race",
    ...                   "frequency_hz": 118.2, "expected_hz": 118.0}})["race"]
    'inner'
    """
    fault = d.get("fault") or {}

    def pair(key: str, i: int):
        v = d.get(key)
        return None if v is None else float(v[i])

    row = empty_row(OK if d.get("success", True) else NOT_SIZED, d.get("message", ""))
    row.update(
        answer=d.get("answer") or "", size_class=d.get("size_class"),
        fault_detected=bool(fault.get("detected", False)),
        fault_type=fault.get("type"), race=race_of(d),
        fault_frequency_hz=_float(fault.get("frequency_hz")),
        expected_fault_frequency_hz=_float(fault.get("expected_hz")),
        fault_prominence_db=_float(fault.get("prominence_db")),
        other_race_prominence_db=_float(fault.get("other_race_prominence_db")),
        band_rms_m_per_s2=_float(fault.get("band_rms_m_per_s2")),
        healthy_band_rms_m_per_s2=_float(fault.get("healthy_band_rms_m_per_s2")),
        extent_deg=_float(d.get("extent_deg")), extent_mm=_float(d.get("extent_mm")),
        extent_deg_low=pair("extent_interval_deg", 0),
        extent_deg_high=pair("extent_interval_deg", 1),
        extent_mm_low=pair("extent_interval_mm", 0),
        extent_mm_high=pair("extent_interval_mm", 1),
        upper_bound_mm=_float(d.get("upper_bound_mm")),
        order=d.get("order"), family=d.get("family"), depth_um=_float(d.get("depth_um")),
        confidence=_float(d.get("confidence")), ambiguous=d.get("ambiguous"),
        branch_probabilities=json.dumps(d["branch_probabilities"], sort_keys=True)
        if d.get("branch_probabilities") else None,
        delta_t_s=_float(d.get("delta_t_s")), delta_t_std_s=_float(d.get("delta_t_std_s")),
        assembly=d.get("assembly"), calibrated=d.get("calibrated"),
    )
    return row


#: the race of each fault the diagnosis names (ball and cage faults are on no race)
RACE_OF_FAULT = {"outer race": "outer", "inner race": "inner"}


def race_of(d: dict[str, Any]) -> str:
    """The race of an estimate's fault (``EstimateResult.to_dict()``): ``"outer"``,
    ``"inner"``, or ``""`` for none or a fault on no race (ball, cage).

    The result's own ``race`` (or its fault's) where it gives one; from an estimator
    that gives none, the race of the fault type, and a detected fault of no named type
    is an outer-race one (such an estimator sized nothing else).

    Examples
    --------
    >>> race_of({"race": "inner", "fault": {"type": "inner race"}})
    'inner'
    >>> race_of({"race": None, "fault": {"detected": False, "type": "ball"}})
    ''
    >>> race_of({"fault": {"detected": True, "type": None}})
    'outer'
    """
    fault = d.get("fault") or {}
    for source in (d, fault):
        if "race" in source:
            return str(source["race"] or "")
    kind = fault.get("type")
    if kind in RACE_OF_FAULT:
        return RACE_OF_FAULT[kind]
    return "outer" if fault.get("detected") and kind is None else ""


def _float(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None
