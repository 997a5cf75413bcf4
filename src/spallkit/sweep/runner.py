"""Running a sweep: chunks as Dask tasks, each written to disk as it arrives, then combined.

Layout of ``out_dir``::

    sweep.json              manifest: spec hash, base case hash, layout (written first)
    chunks/chunk-00012.nc   one finished chunk (netCDF, dimension ``point``), atomic
    sweep.nc                the combined, labelled dataset (written last)

Chunks are written by the client as results arrive (``as_completed``), each through a
temporary file and ``os.replace``, so a killed sweep loses at most the chunks in flight and
``resume=True`` recomputes only the chunks that are missing.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..casefile import case_hash
from ..files import atomic_write
from .compute import STATUS_MEANINGS, ChunkTask, run_chunk, units_of
from .spec import FORMAT_VERSION, SweepError, SweepPlan, SweepSpec, load_sweep, plan_sweep

log = logging.getLogger("spallkit.sweep")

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
    sweep_file_or_spec: str | os.PathLike | SweepSpec | dict,
    *,
    out_dir: Path,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    progress: Callable[[SweepProgress], Any] | None = None,
) -> xr.Dataset:
    """Run a sweep and return its labelled dataset (also written to ``out_dir/sweep.nc``).

    Parameters
    ----------
    sweep_file_or_spec : path, SweepSpec or dict
        A sweep file (TOML), a spec from :func:`load_sweep`, or a sweep dictionary (``base``
        relative to the working directory). Everything is validated before any work.
    out_dir : Path
        Output folder (created); holds ``sweep.json``, ``chunks/`` and ``sweep.nc``.
    scheduler : str, optional
        None: start a ``LocalCluster`` of ``workers`` processes (default one per core).
        An address (``tcp://host:8786``) or a scheduler file (``*.json``): use that cluster;
        ``workers`` then waits until that many workers are connected.
        ``"synchronous"``: compute in this process without Dask.
    resume : bool
        Keep the chunks of the same sweep already in ``out_dir`` and compute only the rest.
        Without it, an ``out_dir`` that already holds a sweep is an error.
    progress : callable, optional
        Called with a :class:`SweepProgress`. An exception raised by it stops the sweep
        (the chunks saved so far are kept).

    Returns
    -------
    xarray.Dataset
        Grid axes: one dimension per axis, named as the axis key (``defect.extent_deg``).
        Any random axis: dimension ``point`` with the axis keys as coordinates. One variable
        per statistic (NaN where a point failed), ``status`` and ``message``.
    """
    spec = _as_spec(sweep_file_or_spec)
    plan = plan_sweep(spec)
    out_dir = Path(out_dir)
    chunks_dir = out_dir / "chunks"
    done = _prepare(plan, out_dir, chunks_dir, resume=resume)
    todo = [i for i in range(plan.n_chunks) if i not in done]
    if todo:
        _compute(plan, todo, chunks_dir, scheduler=scheduler, workers=workers,
                 progress=progress)
    elif progress is not None:
        progress(SweepProgress(plan.n_points, plan.n_points, plan.n_chunks, plan.n_chunks,
                               0, 0, None))
    ds = combine(plan, chunks_dir)
    _write_dataset(out_dir / "sweep.nc", ds)  # compressed: this one is kept
    return ds


def _as_spec(obj: str | os.PathLike | SweepSpec | dict) -> SweepSpec:
    if isinstance(obj, SweepSpec):
        return obj
    if isinstance(obj, dict):
        from .spec import parse_sweep

        return parse_sweep(obj)
    return load_sweep(obj)


# --- the output folder ------------------------------------------------------------------

def chunk_path(chunks_dir: Path, index: int) -> Path:
    return chunks_dir / f"chunk-{index:05d}.nc"


def _manifest(plan: SweepPlan) -> dict[str, Any]:
    from .. import __version__

    return {
        "format": FORMAT_VERSION,
        "spec_sha256": plan.spec_sha256,
        "case_sha256": plan.case_sha256,
        "spallkit_version": __version__,
        "n_points": plan.n_points,
        "chunk_size": plan.chunk_size,
        "n_chunks": plan.n_chunks,
        "dims": list(plan.dims),
        "base": str(plan.spec.base),
        "sweep": plan.spec.canonical(),
    }


def _prepare(plan: SweepPlan, out_dir: Path, chunks_dir: Path, *, resume: bool) -> set[int]:
    """Create or check ``out_dir``; return the chunk indices already done (on resume)."""
    manifest_path = out_dir / "sweep.json"
    has_chunks = chunks_dir.is_dir() and any(chunks_dir.glob("chunk-*.nc"))
    if manifest_path.exists():
        if not resume and has_chunks:
            raise SweepError(f"{out_dir} already holds a sweep ({manifest_path.name}); pass "
                             "--resume to continue it, or choose another --out")
        try:
            old = json.loads(manifest_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise SweepError(f"{manifest_path}: unreadable manifest ({exc})") from None
        _same_sweep(old, plan, str(manifest_path))
    elif has_chunks:
        raise SweepError(f"{chunks_dir} holds chunks but no sweep.json; refusing to mix them "
                         "with this sweep: choose another --out")
    chunks_dir.mkdir(parents=True, exist_ok=True)
    for stale in chunks_dir.glob(".chunk-*.part"):  # left by a killed writer
        stale.unlink(missing_ok=True)
    if not manifest_path.exists():
        with atomic_write(manifest_path) as tmp:
            tmp.write_text(json.dumps(_manifest(plan), indent=2) + "\n", encoding="utf-8")
    if not resume:
        return set()
    done = set()
    for i in range(plan.n_chunks):
        path = chunk_path(chunks_dir, i)
        if not path.exists():
            continue
        try:
            with _local_io(), xr.open_dataset(path, engine="netcdf4") as ds:
                attrs = dict(ds.attrs)
                n = ds.sizes.get("point", -1)
        except (OSError, ValueError) as exc:
            log.warning("recomputing %s: unreadable (%s)", path, exc)
            continue
        _same_sweep(attrs, plan, str(path))
        lo, hi = plan.chunk_bounds(i)
        if int(attrs.get("chunk_index", -1)) != i or n != hi - lo:
            raise SweepError(f"{path}: holds chunk {attrs.get('chunk_index')} with {n} "
                             f"points, expected chunk {i} with {hi - lo}")
        done.add(i)
    log.info("resuming: %d of %d chunks on disk", len(done), plan.n_chunks)
    return done


def _same_sweep(found: dict[str, Any], plan: SweepPlan, where: str) -> None:
    for key, mine in (("spec_sha256", plan.spec_sha256), ("case_sha256", plan.case_sha256)):
        theirs = found.get(key)
        if theirs != mine:
            what = "sweep spec" if key == "spec_sha256" else "base case file"
            raise SweepError(
                f"{where}: belongs to a different sweep ({what} sha256 {str(theirs)[:12]} "
                f"!= {mine[:12]}); refusing to resume it: use another --out or delete it")


# --- computing --------------------------------------------------------------------------

def _task(plan: SweepPlan, index: int) -> ChunkTask:
    lo, hi = plan.chunk_bounds(index)
    spec = plan.spec
    return ChunkTask(index=index, start=lo, base_data=plan.base_data, keys=plan.keys,
                     kinds=plan.kinds, values=plan.points[lo:hi], compute=spec.compute,
                     cage_steps=spec.cage_steps or 360, duration_s=spec.duration_s,
                     sample_rate_hz=spec.sample_rate_hz, store_signals=spec.store_signals,
                     n_samples=plan.n_samples)


def _compute(plan: SweepPlan, todo: list[int], chunks_dir: Path, *, scheduler: str | None,
             workers: int | None, progress: Callable | None) -> None:
    pending = set(todo)
    done_points = sum(hi - lo for lo, hi in map(plan.chunk_bounds, range(plan.n_chunks))
                      if lo // plan.chunk_size not in pending)
    counts = {"points": done_points, "chunks": plan.n_chunks - len(todo), "computed": 0,
              "failed": 0}

    def report(dashboard: str | None) -> None:
        if progress is not None:
            progress(SweepProgress(int(counts["points"]), plan.n_points, counts["chunks"],
                                   plan.n_chunks, counts["computed"], counts["failed"],
                                   dashboard))

    def save(result: dict[str, Any], dashboard: str | None) -> None:
        write_chunk(plan, chunks_dir, result)
        counts["points"] += result["status"].size
        counts["chunks"] += 1
        counts["computed"] += 1
        counts["failed"] += int(np.count_nonzero(result["status"]))
        report(dashboard)

    if scheduler == SYNCHRONOUS:
        report(None)
        for i in todo:
            save(run_chunk(_task(plan, i)), None)
        return
    client, cluster = _connect(scheduler, workers)
    try:
        # without bokeh a local dashboard page only says "install bokeh": do not advertise it
        dashboard = _dashboard(client) if cluster is None or _has_bokeh() else None
        report(dashboard)
        _run_on(client, plan, todo, lambda r: save(r, dashboard))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _connect(scheduler: str | None, workers: int | None):
    from dask.distributed import Client, LocalCluster

    if scheduler is None:
        n = workers or _cpu_count()
        # processes, one thread each: the work is numpy/numba and a chunk runs serially.
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=":0")
        return Client(cluster, set_as_default=False), cluster
    address = _address(scheduler)
    try:
        # Probe first: a Client that fails in its constructor hangs the interpreter's exit
        # for a minute trying to close itself.
        asyncio.run(_probe(address))
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    client = Client(address, timeout="30s", set_as_default=False)
    try:
        if workers:
            client.wait_for_workers(workers)
        _check_workers(client)
    except BaseException:
        client.close()
        raise
    return client, None


def _address(scheduler: str) -> str:
    if not scheduler.endswith(".json"):
        return scheduler
    try:  # a scheduler file, as written by `dask scheduler --scheduler-file`
        return json.loads(Path(scheduler).read_text(encoding="utf-8"))["address"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SweepError(f"--scheduler {scheduler}: not a readable scheduler file ({exc})"
                         ) from None


async def _probe(address: str) -> None:
    from distributed.comm import connect

    comm = await connect(address, timeout=10)
    await comm.close()


def _check_workers(client) -> None:
    """Workers of an external cluster must run the same spallkit (same numbers)."""
    from .. import __version__

    def version() -> str:
        import spallkit

        return spallkit.__version__

    try:
        found = client.run(version)
    except ModuleNotFoundError:
        raise SweepError("the Dask workers cannot import spallkit; install it on them") from None
    other = {w: v for w, v in found.items() if v != __version__}
    if other:
        worker, v = next(iter(other.items()))
        raise SweepError(f"worker {worker} runs spallkit {v}, this client {__version__}; "
                         "install the same version everywhere")


def _run_on(client, plan: SweepPlan, todo: list[int], save: Callable) -> None:
    from dask.distributed import as_completed

    token = uuid.uuid4().hex[:8]  # fresh keys: never collide with a cancelled earlier run
    futures = [client.submit(run_chunk, _task(plan, i), key=f"spallkit-sweep-{token}-{i:05d}",
                             retries=RETRIES, pure=False) for i in todo]
    errors: list[BaseException] = []
    try:
        # with_results: results are gathered on the client's event loop, which also copes
        # with a worker that dies after finishing a task (the task is rerun elsewhere).
        for future, result in as_completed(futures, loop=client.loop, with_results=True,
                                           raise_errors=False):
            if isinstance(result, BaseException):
                errors.append(_explain(result, future.key))
                continue
            future.release()  # free worker memory: the chunk is about to be on disk
            save(result)
    finally:
        client.cancel([f for f in futures if not f.done()])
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


def _cpu_count() -> int:
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def _has_bokeh() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _dashboard(client) -> str | None:
    try:
        services = client.scheduler_info().get("services", {})
    except Exception:  # noqa: BLE001 - informational only
        return None
    return client.dashboard_link if "dashboard" in services else None


# --- files ------------------------------------------------------------------------------

_STATUS_ATTRS = {"flag_values": np.array([0, 1, 2, 3], dtype=np.int8),
                 "flag_meanings": STATUS_MEANINGS,
                 "long_name": "point status (message says why a point failed)"}


def _provenance(plan: SweepPlan) -> dict[str, Any]:
    return {"spec_sha256": plan.spec_sha256, "case_sha256": plan.case_sha256,
            "format": FORMAT_VERSION}


def write_chunk(plan: SweepPlan, chunks_dir: Path, result: dict[str, Any]) -> Path:
    """Write one chunk's result atomically as ``chunks/chunk-NNNNN.nc``.

    Statistics go in one 2-D variable ``values(point, statistic)``: one HDF5 dataset per
    statistic would cost ~1 ms each to create, a real share of the client's time."""
    index, start = int(result["index"]), int(result["start"])
    n = result["status"].size
    point = ("point",)
    variables: dict[str, Any] = {
        "status": (point, result["status"], dict(_STATUS_ATTRS)),
        "message": (point, np.array(result["message"], dtype=object)),
    }
    coords: dict[str, Any] = {"point": (point, np.arange(start, start + n))}
    names = list(result["stats"])
    if names:  # an all-failed simulate chunk may have no statistics at all
        variables["values"] = (("point", "statistic"),
                               np.column_stack([result["stats"][k] for k in names]))
        coords["statistic"] = ("statistic", np.array(names, dtype=object))
    for j, key in enumerate(plan.keys):
        coords[key] = (point, plan.points[start:start + n, j])
    signals = result.get("signals")
    if signals is not None:
        coords["time_s"] = ("time_s", signals["time_s"])
        variables["ax"] = (("point", "time_s"), signals["ax"])
        variables["ay"] = (("point", "time_s"), signals["ay"])
    attrs = _provenance(plan)
    attrs.update(chunk_index=index, first_point=start)
    path = chunk_path(chunks_dir, index)
    _write_dataset(path, xr.Dataset(variables, coords=coords, attrs=attrs),
                   compress=signals is not None)
    return path


def _local_io():
    """Plain file locks for xarray: with a distributed client as dask's default, xarray
    takes a scheduler round trip (distributed.Lock) for every variable it writes."""
    import dask

    return dask.config.set(scheduler="synchronous")


def _write_dataset(path: Path, ds: xr.Dataset, *, compress: bool = True) -> None:
    # Not spallkit.files.write_netcdf: it refuses NaN, and failed points are NaN by design.
    encoding = {name: {"zlib": True, "complevel": 1} for name in ds.data_vars
                if compress and ds[name].dtype.kind in "fiu"}
    with atomic_write(path) as tmp, _local_io():
        ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)


def _read_chunks(plan: SweepPlan, chunks_dir: Path) -> Iterable[xr.Dataset]:
    for i in range(plan.n_chunks):
        path = chunk_path(chunks_dir, i)
        if not path.exists():
            raise SweepError(f"{path} is missing; rerun with --resume to compute it")
        with _local_io(), xr.open_dataset(path, engine="netcdf4") as ds:
            yield ds.load()


def combine(plan: SweepPlan, chunks_dir: Path) -> xr.Dataset:
    """Concatenate the chunk files into the labelled sweep dataset."""
    parts = list(_read_chunks(plan, chunks_dir))
    names: dict[str, None] = {}  # statistics in first-seen order; not every chunk has all
    for part in parts:
        if "statistic" in part.coords:
            names.update(dict.fromkeys(str(k) for k in part["statistic"].values))
    flat: dict[str, np.ndarray] = {}
    for name in names:
        flat[name] = np.concatenate([
            part["values"].sel(statistic=name).values
            if "statistic" in part.coords and name in part.indexes["statistic"]
            else np.full(part.sizes["point"], np.nan) for part in parts])
    status = np.concatenate([p["status"].values for p in parts]).astype(np.int8)
    message = np.concatenate([p["message"].values.astype(object) for p in parts])
    shape, dims = plan.shape, plan.dims
    variables: dict[str, Any] = {}
    for name, values in flat.items():
        attrs = {"units": u} if (u := units_of(name)) else {}
        variables[name] = (dims, values.reshape(shape), attrs)
    variables["status"] = (dims, status.reshape(shape), dict(_STATUS_ATTRS))
    variables["message"] = (dims, message.reshape(shape))
    coords: dict[str, Any] = {}
    for j, key in enumerate(plan.keys):
        values = plan.axis_values[key] if not plan.random else plan.points[:, j]
        if plan.kinds[j] is int:
            values = values.astype(np.int64)
        attrs = {"units": u} if (u := units_of(key)) else {}
        coords[key] = (key if not plan.random else "point", values, attrs)
    if plan.random:
        coords["point"] = ("point", np.arange(plan.n_points))
    if plan.spec.store_signals:
        coords["time_s"] = ("time_s", parts[0]["time_s"].values, {"units": "s"})
        for name in ("ax", "ay"):
            sig = np.concatenate([p[name].values for p in parts])
            variables[name] = (dims + ("time_s",), sig.reshape(shape + (plan.n_samples,)),
                               {"units": "m/s^2", "long_name": f"housing acceleration, "
                                f"{name[1]} (sensor)"})
    ds = xr.Dataset(variables, coords=coords, attrs=_dataset_attrs(plan))
    ds.attrs["n_failed"] = int(np.count_nonzero(status))
    return ds


def _dataset_attrs(plan: SweepPlan) -> dict[str, Any]:
    from .. import __version__

    spec = plan.spec
    attrs = {
        "title": f"spallkit sweep ({spec.compute})",
        "spallkit_version": __version__,
        "compute": spec.compute,
        "case_sha256": plan.case_sha256,
        "sweep_sha256": plan.spec_sha256,
        "base_case_file": str(spec.base),
        "base_case_toml": plan.base_text,
        "sweep_spec": json.dumps(spec.canonical()),
        "n_points": plan.n_points,
        "statistics": "modes: spallkit modes --json flattened with '_' over one cage period "
                      "(e.g. k_xx_N_per_m_mean, modes_x1_f_mean_hz); simulate: "
                      "spallkit.sweep.features.simulation_features",
    }
    if spec.compute == "modes":
        attrs["cage_steps"] = spec.cage_steps or 360
    else:
        if spec.duration_s is not None:
            attrs["duration_s"] = spec.duration_s
        if spec.sample_rate_hz is not None:
            attrs["sample_rate_hz"] = spec.sample_rate_hz
    if spec._text is not None:
        attrs["sweep_toml"] = spec._text
        attrs["sweep_toml_sha256"] = case_hash(spec._text)
    return attrs
