"""A sweep's output folder: manifest, chunk files, resume bookkeeping and the combined dataset.

Layout of ``out_dir``::

    sweep.json              manifest: spec hash, base case hash, layout (written first)
    chunks/chunk-00012.nc   one finished chunk (netCDF, dimension ``point``), atomic
    sweep.nc                the combined, labelled dataset (written last)

Every file is written through a temporary file and ``os.replace``
(:func:`spallkit.io.outputs.atomic_write`), so a killed sweep leaves only whole chunks behind and
a resumed one recomputes exactly the chunks that are missing.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..casefile import case_hash
from ..io.cf import cf_attributes, units_of
from ..io.outputs import atomic_write, check_free_space, held_interrupts
from .compute import STATUS_MEANINGS
from .plan import FORMAT_VERSION, SweepPlan
from .spec import SweepError

log = logging.getLogger("spallkit.sweep")

MANIFEST = "sweep.json"
CHUNKS = "chunks"
RESULT = "sweep.nc"

_STATUS_ATTRS = {"flag_values": np.array([0, 1, 2, 3], dtype=np.int8),
                 "flag_meanings": STATUS_MEANINGS,
                 "long_name": "point status (message says why a point failed)"}


def chunk_path(chunks_dir: Path, index: int) -> Path:
    """``chunks_dir/chunk-NNNNN.nc``, the file of chunk ``index``."""
    return chunks_dir / f"chunk-{index:05d}.nc"


# --- opening the folder, resuming ----------------------------------------------------------

def _read_manifest(path: Path) -> dict[str, Any] | None:
    """The manifest at ``path`` if spallkit wrote it (JSON with the sweep's hashes), else
    None (a file of the same name that is someone else's)."""
    try:
        found = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if isinstance(found, dict) and {"spec_sha256", "case_sha256", "format"} <= set(found):
        return found
    return None


def check_out_dir(plan: SweepPlan, out_dir: Path, *, resume: bool, force: bool = False
                  ) -> None:
    """Refuse, before any work, an output folder this sweep must not write into.

    Refused: a ``sweep.json``, ``sweep.nc`` or chunk files that spallkit did not write,
    another sweep's folder, and this sweep's folder with chunks but without ``resume``.
    With ``force`` (and without ``resume``) none is refused: the sweep starts over, and
    what was there is replaced.

    Raises
    ------
    SweepError
    """
    manifest_path, result_path = out_dir / MANIFEST, out_dir / RESULT
    chunks_dir = out_dir / CHUNKS
    if not out_dir.is_dir():
        return
    has_chunks = chunks_dir.is_dir() and any(chunks_dir.glob("chunk-*.nc"))
    if chunks_dir.exists() and not chunks_dir.is_dir():
        raise SweepError(f"{chunks_dir} is a file; this sweep writes its chunks there: "
                         "choose another --out")
    manifest = _read_manifest(manifest_path) if manifest_path.exists() else None
    if manifest is None:
        foreign = [p.name + ("/" if p.is_dir() else "") for p in
                   (manifest_path, result_path) if p.exists()]
        if has_chunks:
            foreign.append(f"{CHUNKS}/chunk-*.nc")
        if foreign and not force:
            raise SweepError(f"{out_dir} holds {', '.join(foreign)} that spallkit sweep did "
                             "not write; choose another --out, or pass --force to replace "
                             "them")
        return
    if force and not resume:  # start over, whoever wrote what is here
        return
    _same_sweep(manifest, plan, str(manifest_path))
    if has_chunks and not resume:
        raise SweepError(f"{out_dir} already holds a sweep ({manifest_path.name}); pass "
                         "--resume to continue it, or choose another --out")


def open_out_dir(plan: SweepPlan, out_dir: Path, *, resume: bool, force: bool = False
                 ) -> set[int]:
    """Create or check ``out_dir`` for ``plan``; return the indices of the chunks on disk.

    Parameters
    ----------
    plan : SweepPlan
    out_dir : Path
        Created if missing; the manifest is written before any chunk.
    resume : bool
        Keep this sweep's chunks already in ``out_dir``. Without it, a folder that already
        holds chunks is an error (and the returned set is empty).
    force : bool
        Without ``resume``: start over, replacing the ``sweep.json``, ``sweep.nc`` and
        chunk files in ``out_dir``, this sweep's, another's or not spallkit's. With
        ``resume``: replace only files that spallkit did not write.

    Raises
    ------
    SweepError
        As :func:`check_out_dir`, or a chunk that does not fit the plan.
    """
    check_out_dir(plan, out_dir, resume=resume, force=force)
    check_free_space(out_dir, bytes_needed(plan), error=SweepError,
                     what=f"the sweep ({plan.n_points} points)")
    chunks_dir = out_dir / CHUNKS
    manifest_path = out_dir / MANIFEST
    ours = manifest_path.exists() and _read_manifest(manifest_path) is not None
    fresh = not ours or (force and not resume)  # nothing here is kept
    try:
        chunks_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SweepError(f"cannot create {chunks_dir}: {exc.strerror or exc}") from None
    if fresh:  # what was here (with force: a sweep's too) is replaced
        for stale in chunks_dir.glob("chunk-*.nc"):
            stale.unlink(missing_ok=True)
        (out_dir / RESULT).unlink(missing_ok=True)
    for stale in chunks_dir.glob(".chunk-*.part"):  # left by a killed writer
        stale.unlink(missing_ok=True)
    if fresh:
        with atomic_write(manifest_path) as tmp:
            tmp.write_text(json.dumps(_manifest(plan), indent=2) + "\n", encoding="utf-8")
    if not resume:
        return set()
    done = {i for i in range(plan.n_chunks) if _chunk_on_disk(plan, chunks_dir, i)}
    log.info("resuming: %d of %d chunks on disk", len(done), plan.n_chunks)
    return done


def bytes_needed(plan: SweepPlan) -> float:
    """About the disk space a sweep's folder takes, in bytes: the chunks and ``sweep.nc``
    each hold every point (measured: 0.5 to 2 kB a point, 10 to 25 kB of netCDF header a
    chunk), with room to spare."""
    return 2.0 * (plan.n_points * 2e3 + plan.n_chunks * 32e3) + 1e6


def _chunk_on_disk(plan: SweepPlan, chunks_dir: Path, index: int) -> bool:
    path = chunk_path(chunks_dir, index)
    if not path.exists():
        return False
    try:
        with _local_io(), xr.open_dataset(path, engine="netcdf4") as ds:
            attrs = dict(ds.attrs)
            n = ds.sizes.get("point", -1)
    except (OSError, ValueError) as exc:
        log.warning("recomputing %s: unreadable (%s)", path, exc)
        return False
    _same_sweep(attrs, plan, str(path))
    lo, hi = plan.chunk_bounds(index)
    if int(attrs.get("chunk_index", -1)) != index or n != hi - lo:
        raise SweepError(f"{path}: holds chunk {attrs.get('chunk_index')} with {n} "
                         f"points, expected chunk {index} with {hi - lo}")
    return True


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


def _same_sweep(found: dict[str, Any], plan: SweepPlan, where: str) -> None:
    for key, mine in (("spec_sha256", plan.spec_sha256), ("case_sha256", plan.case_sha256)):
        theirs = found.get(key)
        if theirs != mine:
            what = "sweep spec" if key == "spec_sha256" else "base case file"
            raise SweepError(
                f"{where}: belongs to a different sweep ({what} sha256 {str(theirs)[:12]} "
                f"!= {mine[:12]}); refusing to resume it: use another --out or delete it")


# --- writing ---------------------------------------------------------------------------------

def _provenance(plan: SweepPlan) -> dict[str, Any]:
    return {"spec_sha256": plan.spec_sha256, "case_sha256": plan.case_sha256,
            "format": FORMAT_VERSION}


def write_chunk(plan: SweepPlan, chunks_dir: Path, result: dict[str, Any]) -> Path:
    """Write one chunk's result (from :func:`~spallkit.sweep.compute.run_chunk`) atomically
    as ``chunks_dir/chunk-NNNNN.nc``; return its path.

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


def write_result(out_dir: Path, ds: xr.Dataset) -> Path:
    """Write the combined dataset as ``out_dir/sweep.nc`` (compressed: this one is kept)."""
    path = out_dir / RESULT
    _write_dataset(path, ds)
    return path


def _local_io():
    """Plain file locks for xarray: with a distributed client as dask's default, xarray
    takes a scheduler round trip (distributed.Lock) for every variable it writes."""
    import dask

    return dask.config.set(scheduler="synchronous")


def _write_dataset(path: Path, ds: xr.Dataset, *, compress: bool = True) -> None:
    # Not spallkit.io.writers.write_netcdf: failed points are NaN by design, values are kept
    # bit for bit (resumed and uninterrupted sweeps agree exactly), and chunks are small
    # enough to write with Ctrl-C held throughout (HDF5 must not be interrupted).
    encoding = {name: {"zlib": True, "complevel": 1} for name in ds.data_vars
                if compress and ds[name].dtype.kind in "fiu"}
    ds = cf_attributes(ds)
    with atomic_write(path) as tmp, _local_io(), held_interrupts():
        ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)


# --- combining -------------------------------------------------------------------------------

def _read_chunks(plan: SweepPlan, chunks_dir: Path) -> Iterable[xr.Dataset]:
    for i in range(plan.n_chunks):
        path = chunk_path(chunks_dir, i)
        if not path.exists():
            raise SweepError(f"{path} is missing; rerun with --resume to compute it")
        with _local_io(), xr.open_dataset(path, engine="netcdf4") as ds:
            yield ds.load()


def combine(plan: SweepPlan, chunks_dir: Path) -> xr.Dataset:
    """Concatenate the chunk files into the labelled sweep dataset.

    Parameters
    ----------
    plan : SweepPlan
    chunks_dir : Path
        Holds every chunk of ``plan`` (``chunk-NNNNN.nc``).

    Returns
    -------
    xarray.Dataset
        Grid axes: one dimension per axis, named as the axis key. Any random axis: dimension
        ``point`` with the axis keys as coordinates. One variable per statistic (NaN where a
        point failed, ``units`` from its name), ``status`` and ``message``; with
        ``store_signals`` also ``ax`` and ``ay`` in m/s^2 over ``time_s``.
    """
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
    return cf_attributes(ds)  # long_name on every variable: xarray's plots label themselves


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
        attrs["cage_steps"] = spec.modes_cage_steps
    else:
        if spec.duration_s is not None:
            attrs["duration_s"] = spec.duration_s
        if spec.sample_rate_hz is not None:
            attrs["sample_rate_hz"] = spec.sample_rate_hz
    if plan.sweep_text is not None:
        attrs["sweep_toml"] = plan.sweep_text
        attrs["sweep_toml_sha256"] = case_hash(plan.sweep_text)
    return attrs
