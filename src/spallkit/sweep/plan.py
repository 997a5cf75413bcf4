"""From a sweep file to a plan: every point, checked, in chunks, with the hashes of both files.

:func:`load_sweep` reads a sweep file, checks it against the format
(:func:`~spallkit.sweep.spec.validate_spec`) and plans it (:func:`plan_sweep`): the axes are
expanded into points and each point's case is built once with
:func:`spallkit.casefile.parse_case`, so that the case file's own range checks apply before
any work starts. The :class:`SweepPlan` keeps the sweep file's path and text, which go into
the results for provenance.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..casefile import case_hash, parse_case
from ..errors import CaseFileError, SpallkitError
from ..validation import one_line
from .compute import ChunkTask, point_dict
from .spec import RandomAxis, SweepError, SweepSpec, numeric_case_keys, validate_spec

#: Bump when the chunk layout or the variables change: it enters the sweep hash, so old
#: outputs are not resumed into new ones.
FORMAT_VERSION = 1
#: Default points per Dask task: large enough that scheduling overhead (~1 ms per task) and
#: the chunk's netCDF write stay small next to the work (modes ~5 ms, simulate ~25+ ms).
CHUNK_CAP = {"modes": 100, "simulate": 8}
#: Points per sweep: the point table and the combined dataset are held in memory.
MAX_POINTS = 10_000_000
#: Aim for at least this many chunks, so small sweeps still spread over the workers.
MIN_CHUNKS = 32


@dataclass(frozen=True)
class SweepPlan:
    """A sweep expanded into checked points, with its chunk layout and hashes.

    Made by :func:`load_sweep`, :func:`parse_sweep` or :func:`plan_sweep`; what
    :func:`~spallkit.sweep.run_sweep` runs.
    """

    spec: SweepSpec
    source: str  # names the sweep in messages: the sweep file's path, or "sweep"
    sweep_text: str | None  # the sweep file's text (None: not read from a file)
    base_data: dict[str, Any]
    base_text: str
    keys: tuple[str, ...]
    kinds: tuple[type, ...]  # int or float per axis, as the case key takes it
    axis_values: dict[str, np.ndarray]
    random: bool  # True: dims ("point",); False: dims are the axis keys
    points: np.ndarray  # (n_points, n_axes) float64
    chunk_size: int
    spec_sha256: str
    case_sha256: str
    n_samples: int  # samples per signal when store_signals, else 0

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_chunks(self) -> int:
        return -(-self.n_points // self.chunk_size)

    @property
    def shape(self) -> tuple[int, ...]:
        if self.random:
            return (self.n_points,)
        return tuple(v.size for v in self.axis_values.values())

    @property
    def dims(self) -> tuple[str, ...]:
        return ("point",) if self.random else self.keys

    def chunk_bounds(self, index: int) -> tuple[int, int]:
        """Points ``[start, stop)`` of chunk ``index``."""
        start = index * self.chunk_size
        return start, min(self.n_points, start + self.chunk_size)

    def chunk_task(self, index: int) -> ChunkTask:
        """What a worker needs to compute chunk ``index``."""
        lo, hi = self.chunk_bounds(index)
        spec = self.spec
        return ChunkTask(index=index, start=lo, base_data=self.base_data, keys=self.keys,
                         kinds=self.kinds, values=self.points[lo:hi], compute=spec.compute,
                         cage_steps=spec.modes_cage_steps, duration_s=spec.duration_s,
                         sample_rate_hz=spec.sample_rate_hz,
                         store_signals=spec.store_signals, n_samples=self.n_samples)


def load_sweep(path: str | os.PathLike) -> SweepPlan:
    """Read a sweep file, check it and every point, and plan it.

    Parameters
    ----------
    path : path-like
        The sweep file (TOML); its ``base`` is relative to the file's folder.

    Returns
    -------
    SweepPlan
        Ready for :func:`~spallkit.sweep.run_sweep`; holds the file's text for provenance.

    Raises
    ------
    SweepError
        One line starting with ``path``: the file, a key, an axis or a point is invalid.
    """
    from ..io.textfiles import parse_toml, read_text

    path = Path(path)
    text = read_text(path, what="sweep file", error=SweepError,
                     example="examples/sweep_extent_load.toml")
    data = parse_toml(text, path, error=SweepError)
    spec = validate_spec(data, source=str(path), base_dir=path.parent)
    return plan_sweep(spec, source=str(path), sweep_text=text)


def parse_sweep(data: dict[str, Any], *, source: str = "sweep",
                base_dir: Path | None = None) -> SweepPlan:
    """Check a sweep dictionary (as read from TOML) and every point, and plan it.

    ``base`` is taken relative to ``base_dir`` when given, else as it stands (relative to
    the working directory). Raises :class:`SweepError` as :func:`load_sweep` does.
    """
    spec = validate_spec(data, source=source, base_dir=base_dir)
    return plan_sweep(spec, source=source)


def plan_sweep(spec: SweepSpec | SweepPlan, *, source: str = "sweep",
               sweep_text: str | None = None) -> SweepPlan:
    """Expand a sweep's axes into points, check each point's case and lay out the chunks.

    Parameters
    ----------
    spec : SweepSpec or SweepPlan
        A plan is returned as it is (its points were checked when it was made).
    source : str
        Names the sweep at the start of error messages.
    sweep_text : str, optional
        The sweep file's text, kept in the results.

    Returns
    -------
    SweepPlan
        Grid axes are crossed (first axis slowest); random axes are drawn together and vary
        fastest. ``points`` has shape ``(n_points, n_axes)``, in the axes' order.

    Raises
    ------
    SweepError
        The base case file is unreadable, an axis does not fit its key, there are more than
        :data:`MAX_POINTS` points, or a point's case is invalid (naming the axis).
    """
    if isinstance(spec, SweepPlan):
        return spec
    base_text, base_data, raw = _read_base(spec, source)
    keys = tuple(spec.axes)
    known = numeric_case_keys()
    kinds = tuple(known[k] for k in keys)
    axis_values = {key: _axis_values(spec, key, kind, source)
                   for key, kind in zip(keys, kinds, strict=True)}
    points = _points(spec, keys, axis_values, source)
    for i, row in enumerate(points):
        _check_point(base_data, keys, kinds, row, i, source)
    chunk = spec.chunk_size or _default_chunk_size(spec.compute, points.shape[0])
    if spec.compute == "simulate":
        _check_records(spec, base_data, keys, kinds, points, source)
    n_samples = 0
    if spec.store_signals:
        case = parse_case(point_dict(base_data, keys, kinds, points[0]))
        duration = spec.duration_s or case.simulation.duration_s
        fs = spec.sample_rate_hz or case.simulation.sample_rate_hz
        n_samples = int(math.ceil(duration * fs - 1e-9))  # as spallkit.model.dynamics.simulate
    canonical = spec.canonical()
    canonical.update(chunk_size=chunk, format=FORMAT_VERSION)
    digest = hashlib.sha256(json.dumps(canonical, sort_keys=True).encode())
    digest.update(np.ascontiguousarray(points).tobytes())  # the points as drawn here
    return SweepPlan(spec=spec, source=source, sweep_text=sweep_text, base_data=base_data,
                     base_text=base_text, keys=keys, kinds=kinds, axis_values=axis_values,
                     random=any(isinstance(a, RandomAxis) for a in spec.axes.values()),
                     points=points, chunk_size=chunk, spec_sha256=digest.hexdigest(),
                     case_sha256=case_hash(raw), n_samples=n_samples)


def _read_base(spec: SweepSpec, src: str) -> tuple[str, dict[str, Any], bytes]:
    from ..casefile import read_case_text

    base = Path(spec.base)
    if not base.exists():
        raise SweepError(f"{src}: base = '{spec.base}': no such case file (the path is "
                         "relative to the sweep file)")
    try:
        from ..io.textfiles import parse_toml

        text = read_case_text(base)
        return text, parse_toml(text, base, error=CaseFileError), base.read_bytes()
    except CaseFileError as exc:
        raise SweepError(f"{src}: base = '{spec.base}': {str(exc).removeprefix(str(base) + ': ')}"
                         ) from None
    except OSError as exc:
        raise SweepError(f"{src}: base = '{spec.base}': cannot read it ({exc})") from None


def _check_records(spec: SweepSpec, base: dict[str, Any], keys: tuple[str, ...],
                   kinds: tuple[type, ...], points: np.ndarray, src: str) -> None:
    """Refuse simulated records that would be empty or aliased (as ``spallkit simulate``
    does), for the shortest record and the lowest rate of the sweep, against the first
    point's highest mode; before any work."""
    from ..casetools import check_record

    def setting(point: np.ndarray, key: str, given: float | None) -> float:
        if given is not None:
            return given
        case = parse_case(point_dict(base, keys, kinds, point))
        return getattr(case.simulation, key)

    durations = [setting(p, "duration_s", spec.duration_s) for p in points[:1]]
    rates = [setting(p, "sample_rate_hz", spec.sample_rate_hz) for p in points[:1]]
    for j, key in enumerate(keys):  # an axis over the record settings: its extremes
        if key == "simulation.duration_s" and spec.duration_s is None:
            durations.append(float(points[:, j].min()))
        if key == "simulation.sample_rate_hz" and spec.sample_rate_hz is None:
            rates.append(float(points[:, j].min()))
    case = parse_case(point_dict(base, keys, kinds, points[0]))
    try:
        check_record(case, min(durations), min(rates), duration_from="duration_s",
                     rate_from="sample_rate_hz")
    except SpallkitError as exc:
        raise SweepError(f"{src}: {exc}") from None


def _axis_values(spec: SweepSpec, key: str, kind: type, src: str) -> np.ndarray:
    axis = spec.axes[key]
    values = axis.values(key)
    if kind is int:
        if isinstance(axis, RandomAxis):
            raise SweepError(f"{src}: axis '{key}' takes whole numbers; give a list or "
                             "start, stop, num instead of a random draw")
        bad = values[values != np.round(values)]
        if bad.size:
            raise SweepError(f"{src}: axis '{key}' = {float(bad[0])!r}: '{key}' takes "
                             "whole numbers")
    if not isinstance(axis, RandomAxis) and np.unique(values).size != values.size:
        raise SweepError(f"{src}: axis '{key}' repeats a value; grid values must differ")
    return values


def _points(spec: SweepSpec, keys: tuple[str, ...], axis_values: dict[str, np.ndarray],
            src: str) -> np.ndarray:
    """Grid axes crossed (first axis slowest), random axes drawn together, varying fastest."""
    grid_keys = [k for k in keys if not isinstance(spec.axes[k], RandomAxis)]
    rand_keys = [k for k in keys if isinstance(spec.axes[k], RandomAxis)]
    n_rand = axis_values[rand_keys[0]].size if rand_keys else 1
    total = math.prod(axis_values[k].size for k in grid_keys) * n_rand
    if total > MAX_POINTS:
        raise SweepError(f"{src}: the axes make {total} points; allowed up to {MAX_POINTS} "
                         "per sweep (split it into several sweeps)")
    mesh = np.meshgrid(*(axis_values[k] for k in grid_keys), indexing="ij")
    n_grid = mesh[0].size if mesh else 1
    columns = {k: np.repeat(m.ravel(), n_rand) for k, m in zip(grid_keys, mesh, strict=True)}
    columns.update({k: np.tile(axis_values[k], n_grid) for k in rand_keys})
    return np.column_stack([columns[k] for k in keys]).astype(float)


def _default_chunk_size(compute: str, n_points: int) -> int:
    return max(1, min(CHUNK_CAP[compute], -(-n_points // MIN_CHUNKS)))


def _check_point(base: dict[str, Any], keys: tuple[str, ...], kinds: tuple[type, ...],
                 row: np.ndarray, index: int, src: str) -> None:
    """Build one point's case; on failure name the axis the case file complains about."""
    try:
        parse_case(point_dict(base, keys, kinds, row), source="\0")
    except CaseFileError as exc:
        reason = one_line(str(exc).removeprefix("\0: "))
        for key, kind, value in zip(keys, kinds, row, strict=True):
            table, name = key.split(".", 1)
            if f"[{table}] {name} " in reason + " ":
                raise SweepError(f"{src}: axis '{key}' = {_fmt(kind, value)}: {reason}"
                                 ) from None
        label = ", ".join(f"{k} = {_fmt(t, v)}" for k, t, v in zip(keys, kinds, row,
                                                                      strict=True))
        raise SweepError(f"{src}: point {index} ({label}): {reason}") from None


def _fmt(kind: type, value: float) -> str:
    return str(int(value)) if kind is int else repr(float(value))
