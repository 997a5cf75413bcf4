"""Fleets: estimate every recording of many machines on Dask, trend each spall, report.

:func:`load_manifest` reads and validates a manifest (CSV, or TOML with globs), every
row, before any work; :func:`run_fleet` estimates each recording as one Dask task, writes
every finished record to disk at once (``--resume`` computes only what is missing) and
then writes ``results``, ``machines`` (Parquet and CSV) and ``report.html``;
:func:`trend` turns the results into one row per machine (per machine and race where it
has a spall on each race): status, latest size, growth rate with its interval, change
points and the date a size limit is reached. Dask is imported only when records are
computed. The command line (``spallkit fleet``) is in :mod:`spallkit.cli`.

Modules: :mod:`~spallkit.fleet.manifest` (the manifest), :mod:`~spallkit.fleet.task`
(one record, on a worker), :mod:`~spallkit.fleet.store` (the output folder),
:mod:`~spallkit.fleet.runner` (scheduling and progress), :mod:`~spallkit.fleet.regression`
(robust weighted segmented regression), :mod:`~spallkit.fleet.trend` (per machine) and
:mod:`~spallkit.fleet.report` (the page).
"""

from .manifest import FleetError, FleetManifest, FleetRecord, ManifestError, load_manifest
from .runner import SYNCHRONOUS, FleetProgress, run_fleet
from .task import STATUSES, TIMING_COLUMNS
from .trend import MACHINE_COLUMNS, machine_trends, trend

__all__ = [
    "MACHINE_COLUMNS", "STATUSES", "SYNCHRONOUS", "TIMING_COLUMNS", "FleetError",
    "FleetManifest", "FleetProgress", "FleetRecord", "ManifestError", "load_manifest",
    "machine_trends", "run_fleet", "trend",
]
