"""Parameter sweeps on dask.distributed with labelled, resumable netCDF results.

:func:`load_sweep` reads a sweep file and validates it, every point included, before any
work; :func:`run_sweep` computes it in chunks, one Dask task each, writes every finished
chunk to disk at once and combines them into ``out_dir/sweep.nc``. Dask itself is imported
only when a sweep runs. The command line (``spallkit sweep``) is in :mod:`spallkit.cli`.

Modules: :mod:`~spallkit.sweep.spec` (the sweep file format), :mod:`~spallkit.sweep.plan`
(points, checks, chunk layout), :mod:`~spallkit.sweep.compute` (one chunk, on a worker),
:mod:`~spallkit.sweep.store` (the output folder), :mod:`~spallkit.sweep.runner`
(scheduling and progress, on the Dask of :mod:`spallkit.parallel`).
"""

from ..io.cf import units_of
from .compute import flatten
from .plan import SweepPlan, load_sweep, parse_sweep, plan_sweep
from .runner import SYNCHRONOUS, SweepProgress, run_sweep
from .spec import (
    GridAxis,
    ListAxis,
    RandomAxis,
    SweepError,
    SweepSpec,
    numeric_case_keys,
    validate_spec,
)
from .store import combine

__all__ = [
    "SYNCHRONOUS", "GridAxis", "ListAxis", "RandomAxis", "SweepError", "SweepPlan",
    "SweepProgress", "SweepSpec", "combine", "flatten", "load_sweep", "numeric_case_keys",
    "parse_sweep", "plan_sweep", "run_sweep", "units_of", "validate_spec",
]
