"""Parameter sweeps on dask.distributed with labelled, resumable netCDF results.

:func:`load_sweep` validates a sweep file (every point) before any work; :func:`run_sweep`
computes it in chunks, one Dask task each, writes every finished chunk to disk at once and
combines them into ``out_dir/sweep.nc``; :func:`sweep_command` is ``spallkit sweep``.
Dask itself is imported only when a sweep runs.
"""

from .command import sweep_command
from .compute import flatten, units_of
from .runner import SYNCHRONOUS, SweepProgress, combine, run_sweep
from .spec import (
    GridAxis,
    ListAxis,
    RandomAxis,
    SweepError,
    SweepPlan,
    SweepSpec,
    load_sweep,
    numeric_case_keys,
    parse_sweep,
    plan_sweep,
)

__all__ = [
    "SYNCHRONOUS", "GridAxis", "ListAxis", "RandomAxis", "SweepError", "SweepPlan",
    "SweepProgress", "SweepSpec", "combine", "flatten", "load_sweep", "numeric_case_keys",
    "parse_sweep", "plan_sweep", "run_sweep", "sweep_command", "units_of",
]
