"""Running a fleet: every recording an estimate, each a Dask task, saved as it arrives.

The records not yet in the output folder (:mod:`spallkit.fleet.store`) go to Dask as one
task each (:func:`spallkit.fleet.task.run_record`) through the sweep's cluster helpers
(:func:`spallkit.parallel.connect` and :func:`~spallkit.parallel.run_tasks`).
The worker processes live for the whole batch, so their compiled kernels stay warm; there
is no process per record. The client writes each row to disk as soon as it arrives, so a
killed run loses at most the records in flight, and the tables, trends and report are
built from the files at the end.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from ..io.locks import claim, release
from .manifest import FleetError, FleetManifest, load_manifest
from .store import (
    MACHINES,
    META,
    RECORDS,
    REPORT,
    RESULTS,
    open_out_dir,
    read_done,
    record_key,
    record_task,
    results_table,
    write_record,
    write_table,
)
from .task import WORKER_DIED, empty_row, run_record, warm_up

#: ``scheduler=SYNCHRONOUS`` runs the records in this process, without Dask (debugging)
SYNCHRONOUS = "synchronous"


@dataclass(frozen=True)
class FleetProgress:
    """Passed to ``progress``: once when computing starts, then after each saved record."""

    done: int  # records finished, on disk before this run or computed by it
    total: int
    computed: int  # records computed by this run
    failed: int  # records of this run whose status is not "ok"
    dashboard: str | None  # Dask dashboard address, if the scheduler serves one


def run_fleet(
    manifest: str | os.PathLike | FleetManifest,
    *,
    out_dir: str | os.PathLike,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    limit_mm: float | None = None,
    progress: Callable[[FleetProgress], Any] | None = None,
) -> pd.DataFrame:
    """Estimate every recording of a fleet, then trend each machine and write the report.

    Parameters
    ----------
    manifest : path or FleetManifest
        A manifest file (CSV or TOML, :mod:`spallkit.fleet.manifest`), validated whole
        before any work, or one already loaded with :func:`load_manifest`.
    out_dir : path
        Output folder (created): ``records/``, ``results.parquet``/``.csv``,
        ``machines.parquet``/``.csv`` and ``report.html``. It must be new or empty, or,
        with ``resume``, hold an earlier run.
    workers : int, optional
        Worker processes of the local cluster (default one per core), or, with
        ``scheduler``, the number of workers to wait for.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:8786``) or scheduler file (``*.json``);
        default a local cluster; ``"synchronous"``: in this process, without Dask.
    resume : bool
        Keep the records already in ``out_dir`` and compute only the missing ones.
    force : bool
        Start over in an ``out_dir`` that holds a fleet run (of any spallkit format),
        removing its records and tables first.
    limit_mm : float, optional
        Size at which a bearing is replaced: adds the predicted dates to the machines.
    progress : callable, optional
        Called with a :class:`FleetProgress`; an exception raised by it stops the run (the
        records saved so far are kept).

    Returns
    -------
    pandas.DataFrame
        One row per recording, sorted by machine and time (``results.parquet``): labels
        and provenance, ``status`` and ``message``, the estimate's fields flattened, and
        the timing columns ``cpu_s``, ``wall_s``, ``worker``. All columns but the timing
        ones are the same, bit for bit, whatever the number of workers.
        :func:`~spallkit.fleet.trend` turns it into one row per machine.

    Raises
    ------
    ManifestError
        Bad manifest rows, all of them listed, before any work.
    FleetError
        ``out_dir`` cannot be used, or the cluster cannot be reached;
        :class:`~spallkit.fleet.store.StoreFormatError` where it holds the run of an
        older (or newer) spallkit and ``force`` is not given.

    Examples
    --------
    Two noise-only recordings of one machine, in this process:

    >>> import tempfile, pathlib, numpy as np
    >>> from spallkit.casefile import paper_case_text
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "case.toml").write_text(paper_case_text())
    >>> rng = np.random.default_rng(0)
    >>> for day in ("2024-03-01", "2024-03-08"):
    ...     np.savez(d / f"{day}.npz", ay=rng.normal(size=16384), sample_rate_hz=[32768.0])
    >>> _ = (d / "fleet.csv").write_text("path,machine,timestamp,case\\n"
    ...     "2024-03-01.npz,fan-1,2024-03-01,case.toml\\n"
    ...     "2024-03-08.npz,fan-1,2024-03-08,case.toml\\n")
    >>> df = run_fleet(d / "fleet.csv", out_dir=d / "out", scheduler="synchronous")
    >>> df[["machine", "timestamp", "status", "fault_detected"]].to_string(index=False)
    'machine           timestamp status  fault_detected\\n  fan-1 2024-03-01T00:00:00     ok           False\\n  fan-1 2024-03-08T00:00:00     ok           False'
    >>> sorted(p.name for p in (d / "out").iterdir())  # doctest: +NORMALIZE_WHITESPACE
    ['fleet.json', 'machines.csv', 'machines.parquet', 'records', 'report.html',
     'results.csv', 'results.parquet']
    """  # noqa: E501
    if limit_mm is not None and not (math.isfinite(limit_mm) and limit_mm > 0):
        raise FleetError(f"--limit-mm {limit_mm:g}: give a positive size in mm")
    m = manifest if isinstance(manifest, FleetManifest) else load_manifest(manifest)
    out = Path(out_dir)
    if scheduler != SYNCHRONOUS:
        from ..parallel import ParallelError, check_workers

        try:
            check_workers(scheduler, workers)  # before the folder is made
        except ParallelError as exc:
            raise FleetError(str(exc)) from None
    claim(out)  # a second fleet run into the same folder is refused while this one runs
    made = [p for p in (out, out / RECORDS, out / META) if not p.exists()]
    try:
        open_out_dir(out, resume=resume, manifest=m, force=force)
        keys = [record_key(r) for r in m.records]
        rows = read_done(out, keys) if resume else {}
        todo = [(k, record_task(r, k)) for r, k in zip(m.records, keys, strict=True)
                if k not in rows]
        if todo:
            _compute(todo, out, rows, total=len(keys), scheduler=scheduler, workers=workers,
                     progress=progress)
        elif progress is not None:
            progress(FleetProgress(len(keys), len(keys), 0, 0, None))
    except BaseException:
        _unmake(made, out / RECORDS)
        release(out)
        raise
    try:
        return finish(m, keys, rows, out, limit_mm=limit_mm)
    finally:
        release(out)


def _unmake(made: list[Path], records: Path) -> None:
    """After a failure before any record was saved, remove what this run made (the folder,
    ``records/``, ``fleet.json``): no empty ``records/`` is left behind. Saved records are
    kept for ``--resume``."""
    if records.is_dir() and any(records.glob("*.json")):
        return
    for path in reversed(made):  # the file, then records/, then the folder
        with contextlib.suppress(OSError):
            path.rmdir() if path.is_dir() else path.unlink()


def finish(m: FleetManifest, keys: list[str], rows: dict[str, dict], out: Path, *,
           limit_mm: float | None) -> pd.DataFrame:
    """Tables, trends and report from the finished rows."""
    from .report import write_report
    from .trend import machine_trends, machines_table

    df = results_table(m, keys, rows)
    write_table(df, out, RESULTS)
    trends = machine_trends(df, limit_mm=limit_mm)
    write_table(machines_table(trends), out, MACHINES)
    write_report(out / REPORT, trends, results=df, limit_mm=limit_mm, source=m.source)
    return df


@dataclass
class _Tally:
    total: int
    done: int
    progress: Callable[[FleetProgress], Any] | None
    computed: int = 0
    failed: int = 0

    def add(self, row: dict[str, Any], dashboard: str | None) -> None:
        self.done += 1
        self.computed += 1
        self.failed += row["status"] != "ok"
        self.report(dashboard)

    def report(self, dashboard: str | None) -> None:
        if self.progress is not None:
            self.progress(FleetProgress(self.done, self.total, self.computed, self.failed,
                                        dashboard))


def _compute(todo: list, out: Path, rows: dict[str, dict], *, total: int,
             scheduler: str | None, workers: int | None, progress: Callable | None) -> None:
    tally = _Tally(total, total - len(todo), progress)

    def save(key: str, row: dict[str, Any], dashboard: str | None) -> None:
        if row["status"] != WORKER_DIED:  # may be transient (memory): retried on resume
            write_record(out, row)
        rows[key] = row
        tally.add(row, dashboard)

    if scheduler == SYNCHRONOUS:
        tally.report(None)
        for key, task in todo:
            save(key, run_record(task), None)
        return
    from ..parallel import ParallelError, connect, run_tasks

    try:
        with connect(scheduler, workers) as conn:
            conn.client.run(warm_up)  # every worker at once, before the first record
            tally.report(conn.dashboard)
            run_tasks(conn.client, run_record, todo, prefix="spallkit-fleet",
                      on_result=lambda k, r: save(k, r, conn.dashboard),
                      on_error=lambda k, e: save(k, _lost(k, e), conn.dashboard))
    except ParallelError as exc:  # the cluster's messages, as this command's error
        raise FleetError(str(exc)) from None


def _lost(key: str, exc: BaseException) -> dict[str, Any]:
    from dask.distributed import KilledWorker

    if isinstance(exc, KilledWorker):
        why = ("this record took down a worker each time it ran (out of memory? a crash in "
               "compiled code?)")
    else:
        why = f"{type(exc).__name__}: {exc}"
    row = empty_row(WORKER_DIED, f"{why}; rerun with --resume to retry it")
    row.update(key=key, cpu_s=None, wall_s=None, worker=None)
    return row
