"""``spallkit sweep``: the command-line face of :func:`~spallkit.sweep.run_sweep`.

Registered by the CLI as ``app.command(name="sweep")(sweep_command)``; errors are
:class:`~spallkit.errors.SpallkitError` and follow the CLI's one-line policy.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.text import Text

if TYPE_CHECKING:
    from .runner import SweepProgress

_out = Console()
_err = Console(stderr=True)


class _RateColumn(ProgressColumn):
    """Points per second, from rich's own speed estimate."""

    def render(self, task) -> Text:
        speed = task.finished_speed or task.speed
        return Text("-- pt/s" if speed is None else f"{speed:.3g} pt/s")


class _Bar:
    """Progress callback for run_sweep: a rich bar on stderr if it is a terminal."""

    def __init__(self) -> None:
        self._progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                  MofNCompleteColumn(), _RateColumn(), TimeElapsedColumn(),
                                  TextColumn("eta"), TimeRemainingColumn(),
                                  console=_err, transient=True, disable=not _err.is_terminal)
        self._task = None
        self.last = None

    def __call__(self, state: SweepProgress) -> None:
        self.last = state
        if self._task is None:
            if state.dashboard:
                _err.print(f"dask dashboard: {state.dashboard}", markup=False,
                           highlight=False, soft_wrap=True)
            self._progress.start()
            # The bar counts this run's points; resumed ones start it ahead.
            self._task = self._progress.add_task("sweep", total=state.total_points,
                                                 completed=state.done_points)
            return
        self._progress.update(self._task, completed=state.done_points)

    def stop(self) -> None:
        self._progress.stop()


def sweep_command(
    sweep_file: Annotated[Path, typer.Argument(
        help="Sweep file (TOML), e.g. examples/sweep_extent_load.toml.", show_default=False)],
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Dask scheduler address (tcp://host:8786) or scheduler file "
        "(.json) [default: start a local cluster].", show_default=False)] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", min=1, max=100_000, help="Local worker processes [default: one per "
        "core]; with --scheduler, wait until this many workers are connected.",
        show_default=False)] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output folder: chunks/, sweep.json, sweep.nc [default: the sweep "
        "file's name, in the current folder].", show_default=False)] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Keep the chunks of this sweep already in --out; compute only the "
        "missing ones.")] = False,
) -> None:
    """Run a parameter sweep (modes or simulation) on Dask; write labelled netCDF."""
    from .plan import load_sweep
    from .runner import run_sweep

    plan = load_sweep(sweep_file)  # validates every point before a cluster starts
    out_dir = Path(sweep_file.stem) if out is None else out
    bar = _Bar()
    start = time.perf_counter()
    try:
        ds = run_sweep(plan, out_dir=out_dir, scheduler=scheduler, workers=workers,
                       resume=resume, progress=bar)
    finally:
        bar.stop()
    wall = time.perf_counter() - start
    state = bar.last
    computed = state.computed_chunks if state is not None else 0
    n, failed = int(ds.attrs["n_points"]), int(ds.attrs["n_failed"])
    _out.print(f"{n} points ({failed} failed), {computed} of {plan.n_chunks} chunks "
               f"computed in {wall:.3g} s; wrote {out_dir / 'sweep.nc'}",
               highlight=False, markup=False, soft_wrap=True)
