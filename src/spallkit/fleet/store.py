"""A fleet run's output folder: one file per finished record, resume, and the tables.

Layout of ``out_dir``::

    fleet.json            what wrote the folder (written first, before any record)
    records/<key>.json    one finished record (its computed columns), atomic
    results.parquet/.csv  one row per recording (written last, with the rest)
    machines.parquet/.csv one row per machine (per machine and race where it has two spalls)
    report.html           the fleet at a glance

A record's ``key`` is the SHA-256 of everything its estimate depends on: the recording
(absolute path, size, modification time), the case file's hash, channel, calibration and
sample rate, the spallkit version and the estimator settings. Machine names and
timestamps are labels joined in afterwards, so relabelling a recording costs nothing, an
edited recording or case file is recomputed, and rows appended to a manifest are the only
ones computed by ``--resume``. Each record is written through a temporary file and
``os.replace`` (:func:`spallkit.io.outputs.atomic_write`): a killed run leaves whole records only.
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pandas as pd

from ..io.outputs import atomic_write, check_free_space
from .manifest import FleetError, FleetManifest, FleetRecord
from .task import ESTIMATE_COLUMNS, RecordTask

log = logging.getLogger("spallkit.fleet")

#: 2: results carry each record's fault type (the diagnosis); 3: race-neutral names
#: (``fault_frequency_hz``, ``expected_fault_frequency_hz`` for ``bpfo_hz``,
#: ``bpfo_expected_hz``) and each record's ``race``, machines trended per race
FORMAT = 3
META = "fleet.json"
RECORDS = "records"
RESULTS = "results"
MACHINES = "machines"
REPORT = "report.html"
#: the label and provenance columns that come before the estimate's in results.parquet
LABEL_COLUMNS = ("machine", "timestamp", "time", "path", "case", "case_sha256", "channel",
                 "calibration", "sample_rate_hz", "row", "key", "file_size_bytes",
                 "spallkit_version")
_DTYPES = {"str": "string", "float": "float64", "int": "Int64", "bool": "boolean"}


class StoreFormatError(FleetError):
    """An output folder holds a fleet run of another format (an older or newer spallkit)."""


def _settings_hash() -> str:
    from ..estimator.settings import DEFAULT_SETTINGS

    text = json.dumps(asdict(DEFAULT_SETTINGS), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def record_key(rec: FleetRecord) -> str:
    """The SHA-256 that names ``rec``'s result file (see the module docstring)."""
    from .. import __version__

    identity = {"format": FORMAT, "spallkit": __version__, "settings": _settings_hash(),
                "path": str(rec.path), "size": rec.size_bytes, "mtime_ns": rec.mtime_ns,
                "case": rec.case.sha256, "channel": rec.channel,
                "calibration": rec.calibration.hex(),
                "sample_rate_hz": None if rec.sample_rate_hz is None else
                rec.sample_rate_hz.hex()}
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


def record_task(rec: FleetRecord, key: str) -> RecordTask:
    return RecordTask(key=key, path=str(rec.path), case_text=rec.case.text,
                      case_sha256=rec.case.sha256, channel=rec.channel,
                      calibration=rec.calibration, sample_rate_hz=rec.sample_rate_hz)


def open_out_dir(out_dir: Path, *, resume: bool, manifest: FleetManifest,
                 force: bool = False) -> None:
    """Check ``out_dir`` before any work and claim it (``fleet.json``).

    A folder that holds a fleet run is continued with ``resume`` (if this spallkit wrote
    it: same :data:`FORMAT`) or started over with ``force``, which removes its records and
    tables first, whatever the format; one that holds anything else is refused either way.

    Raises
    ------
    StoreFormatError
        ``out_dir`` holds a fleet run of another format and ``force`` is False.
    FleetError
        ``out_dir`` is a file, holds other files, holds a fleet run and neither ``resume``
        nor ``force`` is given, both are given, or it cannot be written.
    """
    from .. import __version__

    meta = out_dir / META
    records = out_dir / RECORDS
    if resume and force:
        raise FleetError("--resume continues the run in --out and --force starts it over; "
                         "pass one of them")
    if out_dir.exists() and not out_dir.is_dir():
        raise FleetError(f"--out {out_dir} is a file; give a folder")
    if meta.exists() and not force:
        _check_format(out_dir)
        has_records = records.is_dir() and any(records.glob("*.json"))
        if has_records and not resume:
            raise FleetError(f"--out {out_dir} already holds a fleet run; pass --resume to "
                             "continue it (only missing records are computed), --force to "
                             "start it over, or choose another --out")
    elif not meta.exists() and out_dir.is_dir() and any(out_dir.iterdir()):
        raise FleetError(f"--out {out_dir} is not empty and holds no {META}; choose a new or "
                         "empty folder")
    # a record's JSON is 2 to 4 kB, and it is a row of the tables and the report too
    check_free_space(out_dir, 2e6 + 16e3 * len(manifest.records), error=FleetError,
                     what=f"the fleet's results ({len(manifest.records)} records)")
    try:
        records.mkdir(parents=True, exist_ok=True)
        for stale in records.glob(".*.part"):  # left by a killed writer
            stale.unlink(missing_ok=True)
        if force:  # start over: no record or table of the run before is left to mix in
            for old in [*records.glob("*.json"), *(out_dir / f"{stem}.{ext}" for stem in (
                    RESULTS, MACHINES) for ext in ("parquet", "csv")), out_dir / REPORT]:
                old.unlink(missing_ok=True)
        with atomic_write(meta) as tmp:
            tmp.write_text(json.dumps({
                "format": FORMAT, "written_by": "spallkit fleet",
                "spallkit_version": __version__, "manifest": str(manifest.source),
                "records": len(manifest.records)}, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise FleetError(f"--out {out_dir}: cannot write there ({exc.strerror or exc})"
                         ) from None


def _check_format(out_dir: Path) -> None:
    """Refuse a fleet run of another format: its records and tables have other columns
    (format 2's ``bpfo_hz``, no ``race``), and their keys never match this one's."""
    meta = out_dir / META
    try:
        found = json.loads(meta.read_text(encoding="utf-8")).get("format")
    except (OSError, ValueError, AttributeError) as exc:
        raise StoreFormatError(f"{meta}: unreadable ({exc}); write to a new folder, or rerun "
                               "with --force to start it over") from None
    if found == FORMAT:
        return
    if isinstance(found, int) and not isinstance(found, bool) and found < FORMAT:
        raise StoreFormatError(
            f"results store {out_dir} was written by an older spallkit (format {found}, "
            f"this one writes {FORMAT}); write to a new folder, or rerun with --force to "
            "start it over")
    raise StoreFormatError(
        f"results store {out_dir} was written by a newer or another spallkit (format "
        f"{found!r}, this one reads {FORMAT}); write to a new folder, or rerun with --force "
        "to start it over")


def read_done(out_dir: Path, keys: list[str]) -> dict[str, dict[str, Any]]:
    """The records of ``keys`` already on disk: key -> computed columns."""
    done = {}
    folder = out_dir / RECORDS
    for key in keys:
        path = folder / f"{key}.json"
        if not path.exists():
            continue
        try:
            row = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            log.warning("recomputing %s: unreadable (%s)", path, exc)
            continue
        if row.get("key") == key:
            done[key] = row
    return done


def write_record(out_dir: Path, row: dict[str, Any]) -> None:
    """Write one finished record atomically (floats round-trip exactly through JSON)."""
    path = out_dir / RECORDS / f"{row['key']}.json"
    with atomic_write(path) as tmp:
        tmp.write_text(json.dumps(row, sort_keys=True), encoding="utf-8")


def results_table(manifest: FleetManifest, keys: list[str],
                  rows: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """One row per recording: labels and provenance, then the estimate's columns.

    Sorted by machine, then time, so the table does not depend on the order in which the
    records finished."""
    from .. import __version__

    labels = []
    for rec, key in zip(manifest.records, keys, strict=True):
        labels.append({
            "machine": rec.machine, "timestamp": rec.timestamp_iso, "time": rec.timestamp,
            "path": str(rec.path), "case": str(rec.case.path), "case_sha256": rec.case.sha256,
            "channel": rec.channel, "calibration": rec.calibration,
            "sample_rate_hz": rec.sample_rate_hz, "row": rec.row, "key": key,
            "file_size_bytes": rec.size_bytes, "spallkit_version": __version__,
            **{c: rows[key].get(c) for c in ESTIMATE_COLUMNS}})
    df = pd.DataFrame(labels, columns=[*LABEL_COLUMNS, *ESTIMATE_COLUMNS])
    for name, kind in ESTIMATE_COLUMNS.items():
        df[name] = df[name].astype(_DTYPES[kind])
    for name in ("machine", "timestamp", "path", "case", "case_sha256", "channel", "key",
                 "spallkit_version"):
        df[name] = df[name].astype("string")
    df["time"] = pd.to_datetime(df["time"])
    df["sample_rate_hz"] = df["sample_rate_hz"].astype("float64")
    df["row"] = df["row"].astype("Int64")
    df["file_size_bytes"] = df["file_size_bytes"].astype("Int64")
    df = df.sort_values(["machine", "time"], kind="stable").reset_index(drop=True)
    return df


def write_table(df: pd.DataFrame, out_dir: Path, stem: str) -> None:
    """``stem.parquet`` (pyarrow) and ``stem.csv``, each atomically."""
    with atomic_write(out_dir / f"{stem}.parquet") as tmp:
        df.to_parquet(tmp, engine="pyarrow", index=False)
    with atomic_write(out_dir / f"{stem}.csv") as tmp:
        df.to_csv(tmp, index=False)
