"""``spallkit sweep`` and ``spallkit fleet``: parallel work on Dask."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from ..console import _state, err, out
from ..console import print_fleet as _print_fleet
from ..console import progress as _progress
from ._app import (
    SchedulerOpt,
    WorkersOpt,
    app,
)


@app.command()
def sweep(
    sweep_file: Annotated[Path, typer.Argument(
        help="Sweep file (TOML), e.g. examples/sweep_extent_load.toml.", show_default=False)],
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
    out_dir: Annotated[Path | None, typer.Option(
        "--out", help="Output folder: chunks/, sweep.json, sweep.nc [default: the sweep "
        "file's name, in the current folder].", show_default=False)] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Keep the chunks of this sweep already in --out; compute only the "
        "missing ones.")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Start the sweep over in --out, replacing its sweep.json, sweep.nc "
        "and chunks/ (this sweep's, another's, or files spallkit did not write).")] = False,
) -> None:
    """Run a parameter sweep on Dask; write labelled netCDF.

    Each point of the sweep file's axes is a modal analysis or a simulation.
    """
    import time

    from ..io.outputs import check_output_folder
    from ..sweep.plan import load_sweep
    from ..sweep.runner import run_sweep
    from ..sweep.store import check_out_dir

    plan = load_sweep(sweep_file)  # validates every point before a cluster starts
    out_dir = Path(sweep_file.stem) if out_dir is None else out_dir
    check_output_folder(out_dir)
    check_out_dir(plan, out_dir, resume=resume, force=force)
    last = {}
    resume_hint = f"spallkit sweep {sweep_file} --out {out_dir} --resume"
    _state["interrupted"] = f"resume with: {resume_hint}"
    start = time.perf_counter()
    with _progress("sweep", None, unit="pt") as advance:
        progress = _reporter(last, advance, lambda st: (
            f"{st.done_chunks} of {st.total_chunks} chunks are saved in {out_dir}; resume "
            f"with: {resume_hint}"), lambda st: (st.done_points, st.total_points))

        ds = run_sweep(plan, out_dir=out_dir, scheduler=scheduler, workers=workers,
                       resume=resume, progress=progress, force=force)
    wall = time.perf_counter() - start
    state = last.get("state")
    computed = state.computed_chunks if state is not None else 0
    n, failed = int(ds.attrs["n_points"]), int(ds.attrs["n_failed"])
    out.print(f"{n} points ({failed} failed), {computed} of {plan.n_chunks} chunks "
              f"computed in {wall:.3g} s; wrote {out_dir / 'sweep.nc'}",
              highlight=False, markup=False, soft_wrap=True)


@app.command()
def fleet(
    manifest: Annotated[Path, typer.Argument(
        help="Manifest: CSV with columns path,machine,timestamp,case (optional channel, "
        "calibration, sample_rate_hz), or TOML with a glob per machine.",
        show_default=False)],
    out_dir: Annotated[Path, typer.Option(
        "--out", help="Output folder: records/, results and machines (.parquet and .csv), "
        "report.html.", show_default=False)],
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Keep the records already in --out; compute only the missing "
        "ones (new rows of the manifest, changed files).")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Start over in an --out that holds a fleet run (this spallkit's or "
        "an older one's), replacing its records/, tables and report.")] = False,
    limit_mm: Annotated[float | None, typer.Option(
        "--limit-mm", help="Size at which a bearing is replaced "
        "(mm of arc on the spall's raceway): predict the date each spall reaches it.",
        show_default=False)] = None,
) -> None:
    """Estimate a fleet's recordings on Dask, trend each machine.

    Every recording of the manifest is estimated; each machine's spall is trended, and
    report.html shows the fleet.
    """
    import time

    import pandas as pd

    from ..fleet.manifest import ManifestError, load_manifest
    from ..fleet.runner import run_fleet

    try:
        plan = load_manifest(manifest)  # every row checked before a cluster starts
    except ManifestError as exc:
        for line in str(exc).splitlines():  # one line per bad row, all of them
            err.print(f"error: {line}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    last: dict = {}
    start = time.perf_counter()
    rerun = ("rerun the same command with --resume" + (" instead of --force" if force else "")
             + " to compute the rest")
    # what Ctrl-C or SIGTERM leaves, said by the exit policy of every command (console.run)
    _state["interrupted"] = f"no records are saved in {out_dir}; {rerun}"
    with _progress("fleet", None, unit="rec") as advance:
        progress = _reporter(last, advance, lambda st: (
            f"{st.done} of {st.total} records are saved in {out_dir}; {rerun}"),
            lambda st: (st.done, st.total))

        df = run_fleet(plan, out_dir=out_dir, workers=workers, scheduler=scheduler,
                       resume=resume, force=force, limit_mm=limit_mm, progress=progress)
    wall = time.perf_counter() - start
    machines = pd.read_parquet(out_dir / "machines.parquet")
    _print_fleet(machines, limit_mm)
    state = last.get("state")
    computed = state.computed if state is not None else 0
    failed = int((df["status"] != "ok").sum())
    counts = machines["status"].value_counts(sort=False)
    out.print(f"{len(df)} records ({failed} failed), {computed} computed in {wall:.3g} s; "
              f"{machines['machine'].nunique()} machines: "
              + ", ".join(f"{n} {s}" for s, n in counts.items())
              + f"; wrote {out_dir / 'report.html'}",
              highlight=False, markup=False, soft_wrap=True)


def _reporter(last: dict, advance, saved, counts):
    """The progress callback of a Dask run: the dashboard's address once, the latest state
    kept in ``last``, what an interrupt would leave (``saved(state)``, said by the exit
    policy) and the bar advanced to ``counts(state)`` = (done, total)."""

    def progress(state) -> None:
        if not last and state.dashboard:
            err.print(f"dask dashboard: {state.dashboard}", markup=False, highlight=False,
                      soft_wrap=True)
        last["state"] = state
        _state["interrupted"] = saved(state)
        done, total = counts(state)
        advance(done, total=total)

    return progress
