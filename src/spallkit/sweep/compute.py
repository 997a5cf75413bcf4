"""What one Dask task does: compute the points of one chunk.

This module runs on the workers, so it imports only what the computation needs and returns
plain numpy arrays (cheap to ship back; the client writes the netCDF chunk).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..casefile import parse_case
from ..errors import NoEquilibriumError, SpallkitError

#: Values of the ``status`` variable (CF ``flag_values`` / ``flag_meanings``).
STATUS_OK, STATUS_NO_EQUILIBRIUM, STATUS_SIMULATION_FAILED, STATUS_ERROR = 0, 1, 2, 3
STATUS_MEANINGS = "ok no_equilibrium simulation_failed error"


@dataclass(frozen=True)
class ChunkTask:
    """Everything a worker needs for one chunk (small: the base case and the point values)."""

    index: int
    start: int
    base_data: dict[str, Any]
    keys: tuple[str, ...]
    kinds: tuple[type, ...]
    values: np.ndarray  # (m, n_axes)
    compute: str
    cage_steps: int
    duration_s: float | None
    sample_rate_hz: float | None
    store_signals: bool
    n_samples: int


def point_dict(base: dict[str, Any], keys: tuple[str, ...], kinds: tuple[type, ...],
               values: np.ndarray) -> dict[str, Any]:
    """The base case-file dictionary with the axis keys set (copies only what changes).

    ``keys`` are ``"table.key"`` names, ``kinds`` ``int`` or ``float`` for each, ``values``
    one point, shape ``(n_axes,)``.
    """
    data = dict(base)
    for key, kind, value in zip(keys, kinds, values, strict=True):
        table, name = key.split(".", 1)
        section = dict(data.get(table) or {})
        section[name] = int(value) if kind is int else float(value)
        data[table] = section
    return data


def flatten(summary: dict[str, Any], prefix: str = "") -> dict[str, float]:
    """Nested ``modes --json`` statistics to flat names: ``{"k_xx_N_per_m": {"mean": v}}``
    becomes ``k_xx_N_per_m_mean`` and ``modes.x1.f_mean_hz`` becomes ``modes_x1_f_mean_hz``."""
    flat: dict[str, float] = {}
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, prefix=name + "_"))
        else:
            flat[name] = float(value)
    return flat


def run_chunk(task: ChunkTask) -> dict[str, Any]:
    """Compute one chunk (this is the Dask task).

    A point that fails with a :class:`SpallkitError` becomes NaN with a status code and a
    message; any other exception is a bug and propagates.

    Returns
    -------
    dict
        ``index``, ``start`` (first point); ``stats``: statistic name -> array ``(m,)``
        (units in the name, see :func:`spallkit.io.cf.units_of`); ``status``: int8 ``(m,)``;
        ``message``: list of m str; ``signals``: None, or ``time_s`` ``(n_samples,)`` in s
        and ``ax``, ``ay`` ``(m, n_samples)`` in m/s^2 when the task stores signals.
    """
    rows = [point_dict(task.base_data, task.keys, task.kinds, v) for v in task.values]
    if task.compute == "modes":
        records = [_modes_point(row, task.cage_steps) for row in rows]
        signals = None
    else:
        records, signals = _simulate_points(rows, task)
    names: dict[str, None] = {}  # union of statistic names in first-seen order
    for stats, _, _ in records:
        names.update(dict.fromkeys(stats))
    stats = {n: np.array([r[0].get(n, math.nan) for r in records], dtype=float)
             for n in names}
    return {
        "index": task.index,
        "start": task.start,
        "stats": stats,
        "status": np.array([r[1] for r in records], dtype=np.int8),
        "message": [r[2] for r in records],
        "signals": signals,
    }


def _modes_point(row: dict[str, Any], cage_steps: int) -> tuple[dict[str, float], int, str]:
    from ..model.modes import modal_analysis

    try:
        case = parse_case(row, source="sweep point")
        summary = modal_analysis(case, cage_steps=cage_steps).summary()
    except NoEquilibriumError as exc:
        return {}, STATUS_NO_EQUILIBRIUM, str(exc)
    except SpallkitError as exc:
        return {}, STATUS_ERROR, str(exc)
    return flatten(summary), STATUS_OK, ""


def _simulate_points(rows: list[dict[str, Any]], task: ChunkTask):
    from ..model.dynamics import simulate_batch
    from .features import simulation_features

    cases = [parse_case(row, source="sweep point") for row in rows]
    kw = {"duration_s": task.duration_s, "sample_rate_hz": task.sample_rate_hz}
    try:
        results: list[Any] = simulate_batch(cases, workers=1, **kw)
    except SpallkitError:
        # e.g. no equilibrium for the initial state of one case: isolate it
        results = []
        for case in cases:
            try:
                results.append(simulate_batch([case], workers=1, **kw)[0])
            except SpallkitError as exc:
                results.append(exc)
    records = []
    for res in results:
        if isinstance(res, NoEquilibriumError):
            records.append(({}, STATUS_NO_EQUILIBRIUM, str(res)))
        elif isinstance(res, SpallkitError):
            records.append(({}, STATUS_ERROR, str(res)))
        elif not res.success:
            records.append(({"integration_steps": float(res.steps),
                             "rejected_steps": float(res.rejected_steps)},
                            STATUS_SIMULATION_FAILED, res.message))
        else:
            try:
                features = simulation_features(res)
            except SpallkitError as exc:
                records.append(({}, STATUS_ERROR, str(exc)))
                continue
            stats = {"integration_steps": float(res.steps),
                     "rejected_steps": float(res.rejected_steps)}
            stats.update({k: float(v) for k, v in features.items()})
            records.append((stats, STATUS_OK, ""))
    signals = None
    if task.store_signals:
        n = task.n_samples
        ax = np.full((len(rows), n), np.nan)
        ay = np.full((len(rows), n), np.nan)
        for i, res in enumerate(results):
            if isinstance(res, SpallkitError) or not res.success:
                continue  # a failed run's arrays are incomplete
            a = res.sensor_acceleration
            if a.shape[0] != n:
                raise RuntimeError(f"signal has {a.shape[0]} samples, expected {n}")
            ax[i], ay[i] = a[:, 0], a[:, 1]
        fs = task.sample_rate_hz or cases[0].simulation.sample_rate_hz
        signals = {"time_s": np.arange(n) / fs, "ax": ax, "ay": ay}
    return records, signals
