"""Running a sweep: its chunks as Dask tasks, each saved as it arrives, then combined.

The chunks not yet in the output folder (:mod:`spallkit.sweep.store`) go to Dask
(:mod:`spallkit.parallel`) as one task each (:func:`spallkit.sweep.compute.run_chunk`).
The client writes each result to disk as soon as it arrives (``as_completed``), so a killed
sweep loses at most the chunks in flight. Progress is reported through one plain callback
that receives a :class:`SweepProgress`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..parallel import ParallelError, connect, run_tasks
from .compute import run_chunk
from .plan import SweepPlan, load_sweep, parse_sweep, plan_sweep
from .spec import SweepError, SweepSpec
from .store import CHUNKS, combine, open_out_dir, write_chunk, write_result

#: ``scheduler=SYNCHRONOUS`` runs the chunks in this process, without Dask (debugging).
SYNCHRONOUS = "synchronous"
#: Dask retries a task that raised this many times; a task whose worker died is
#: rescheduled by the scheduler (``distributed.scheduler.allowed-failures``, default 3).
RETRIES = 2


@dataclass(frozen=True)
class SweepProgress:
    """Passed to ``progress``: once when computing starts, then after each chunk is saved."""

    done_points: int
    total_points: int
    done_chunks: int
    total_chunks: int
    computed_chunks: int  # chunks computed by this run (not taken from disk)
    failed_points: int  # points of this run with a non-zero status so far
    dashboard: str | None  # Dask dashboard address, if the scheduler serves one


def run_sweep(
    sweep_file_or_spec: str | os.PathLike | SweepPlan | SweepSpec | dict,
    *,
    out_dir: Path,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    progress: Callable[[SweepProgress], Any] | None = None,
    force: bool = False,
) -> xr.Dataset:
    """Run a sweep and return its labelled dataset (also written to ``out_dir/sweep.nc``).

    Parameters
    ----------
    sweep_file_or_spec : path, SweepPlan, SweepSpec or dict
        A sweep file (TOML), a sweep from :func:`~spallkit.sweep.load_sweep`, a spec, or a
        sweep dictionary (``base`` relative to the working directory). Everything, every
        point included, is validated before any work.
    out_dir : Path
        Output folder (created); holds ``sweep.json``, ``chunks/`` and ``sweep.nc``.
    scheduler : str, optional
        None: start a ``LocalCluster`` of ``workers`` processes (default one per core).
        An address (``tcp://host:8786``) or a scheduler file (``*.json``): use that cluster;
        ``workers`` then waits until that many workers are connected.
        ``SYNCHRONOUS`` (``"synchronous"``): compute in this process without Dask.
    workers : int, optional
        Worker processes of the local cluster, or workers to wait for (see ``scheduler``).
    resume : bool
        Keep the chunks of the same sweep already in ``out_dir`` and compute only the rest.
        Without it, an ``out_dir`` that already holds a sweep is an error.
    progress : callable, optional
        Called with a :class:`SweepProgress`. An exception raised by it stops the sweep
        (the chunks saved so far are kept).
    force : bool
        Start over: replace the ``sweep.json``, ``sweep.nc`` and chunk files in
        ``out_dir``, whoever wrote them (refused otherwise, before any work). With
        ``resume``, only files that spallkit did not write are replaced.

    Returns
    -------
    xarray.Dataset
        Grid axes: one dimension per axis, named as the axis key (``defect.extent_deg``).
        Any random axis: dimension ``point`` with the axis keys as coordinates. One variable
        per statistic (NaN where a point failed), ``status`` and ``message``. The results do
        not depend on the number of workers (bit for bit).

    Raises
    ------
    SweepError
        The sweep or a point is invalid, ``out_dir`` holds another sweep, the cluster is
        unreachable, or a task took down its worker every time it ran.

    Examples
    --------
    Two points of the paper case, 16 cage angles each, computed in this process:

    >>> import tempfile
    >>> from pathlib import Path
    >>> from spallkit.casefile import paper_case_text
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = (folder / "paper.toml").write_text(paper_case_text())
    >>> sweep = {"base": str(folder / "paper.toml"), "cage_steps": 16,
    ...          "axes": {"operating.load_y_N": [-300.0, -600.0]}}
    >>> ds = run_sweep(sweep, out_dir=folder / "out", scheduler=SYNCHRONOUS)
    >>> dict(ds.sizes), int(ds.attrs["n_failed"])
    ({'operating.load_y_N': 2}, 0)
    >>> ds["k_yy_N_per_m_mean"].attrs["units"]
    'N/m'
    >>> sorted(p.name for p in (folder / "out").iterdir())
    ['chunks', 'sweep.json', 'sweep.nc']
    """
    plan = _as_plan(sweep_file_or_spec)
    out_dir = Path(out_dir)
    chunks_dir = out_dir / CHUNKS
    if scheduler != SYNCHRONOUS:
        from ..parallel import check_workers

        try:
            check_workers(scheduler, workers)  # before the folder is made
        except ParallelError as exc:
            raise SweepError(str(exc)) from None
    done = open_out_dir(plan, out_dir, resume=resume, force=force)
    todo = [i for i in range(plan.n_chunks) if i not in done]
    if todo:
        _compute(plan, todo, chunks_dir, scheduler=scheduler, workers=workers,
                 progress=progress)
    elif progress is not None:
        progress(SweepProgress(plan.n_points, plan.n_points, plan.n_chunks, plan.n_chunks,
                               0, 0, None))
    ds = combine(plan, chunks_dir)
    write_result(out_dir, ds)
    return ds


def _as_plan(obj: str | os.PathLike | SweepPlan | SweepSpec | dict) -> SweepPlan:
    if isinstance(obj, SweepPlan | SweepSpec):
        return plan_sweep(obj)
    if isinstance(obj, dict):
        return parse_sweep(obj)
    return load_sweep(obj)


@dataclass
class _Tally:
    """This run's counts, for ``progress``."""

    plan: SweepPlan
    progress: Callable[[SweepProgress], Any] | None
    points: int  # done, from disk or computed
    chunks: int
    computed: int = 0
    failed: int = 0

    def add(self, status: np.ndarray) -> None:
        self.points += status.size
        self.chunks += 1
        self.computed += 1
        self.failed += int(np.count_nonzero(status))

    def report(self, dashboard: str | None) -> None:
        if self.progress is not None:
            self.progress(SweepProgress(self.points, self.plan.n_points, self.chunks,
                                        self.plan.n_chunks, self.computed, self.failed,
                                        dashboard))


def _compute(plan: SweepPlan, todo: list[int], chunks_dir: Path, *, scheduler: str | None,
             workers: int | None, progress: Callable | None) -> None:
    pending = set(todo)
    done_points = sum(hi - lo for lo, hi in map(plan.chunk_bounds, range(plan.n_chunks))
                      if lo // plan.chunk_size not in pending)
    tally = _Tally(plan, progress, points=done_points, chunks=plan.n_chunks - len(todo))

    def save(result: dict[str, Any], dashboard: str | None) -> None:
        write_chunk(plan, chunks_dir, result)
        tally.add(result["status"])
        tally.report(dashboard)

    if scheduler == SYNCHRONOUS:
        tally.report(None)
        for i in todo:
            save(run_chunk(plan.chunk_task(i)), None)
        return
    try:
        with connect(scheduler, workers) as conn:
            tally.report(conn.dashboard)
            _run_on(conn.client, plan, todo, lambda r: save(r, conn.dashboard))
    except ParallelError as exc:  # the cluster's messages, as this command's error
        raise SweepError(str(exc)) from None


def _run_on(client, plan: SweepPlan, todo: list[int], save: Callable) -> None:
    """Run the chunks ``todo`` on the cluster (:func:`spallkit.parallel.run_tasks`), saving
    each as it finishes; the first failure is raised once every chunk has run."""
    errors: list[BaseException] = []
    run_tasks(client, run_chunk, ((f"{i:05d}", plan.chunk_task(i)) for i in todo),
              on_result=lambda _, result: save(result),
              on_error=lambda name, exc: errors.append(_explain(exc, f"chunk {name}")),
              prefix="spallkit-sweep", retries=RETRIES)
    if errors:
        raise errors[0]


def _explain(exc: BaseException, key: str) -> BaseException:
    from dask.distributed import KilledWorker

    if isinstance(exc, KilledWorker):
        return SweepError(f"sweep task {key} took down a worker each time it ran (out of "
                          "memory? a crash in compiled code?); the finished chunks are kept, "
                          "rerun with --resume")
    exc.add_note(f"in sweep task {key}")
    return exc
