"""``spallkit paper``: the command-line face of :func:`~spallkit.paper.run_paper`.

Registered by the CLI as ``app.command(name="paper")(paper_command)``; errors are
:class:`~spallkit.errors.SpallkitError` and follow the CLI's one-line policy. The progress
bar and the summary table are the only terminal output of the paper package.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .run import paper_estimator, run_paper


def paper_command(
    out: Annotated[Path, typer.Option(
        "--out", help="Folder for report.html, figures, results.nc and summary.json.")]
    = Path("spallkit-paper"),
    case_file: Annotated[Path | None, typer.Option(
        "--case", help="Case file (TOML); default: the packaged paper.toml.",
        show_default=False)] = None,
    quick: Annotated[bool, typer.Option(
        "--quick", help="Short run (0.3 s signals) that still writes every file.")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Write into a non-empty folder that spallkit paper did not write.")]
    = False,
) -> None:
    """Reproduce the paper's case study (Figures 2 to 5) as a self-contained HTML report."""
    from rich.console import Console
    from rich.markup import escape
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    err, stdout = Console(stderr=True), Console()
    bar = Progress(TextColumn("{task.description:<32}"), BarColumn(),
                   TextColumn("{task.percentage:>5.1f}%"), TimeElapsedColumn(),
                   console=err, transient=True, disable=not err.is_terminal)
    with bar:
        task = bar.add_task("spallkit paper", total=1.0)
        summary = run_paper(out, case_file=case_file, quick=quick, force=force,
                            estimator=paper_estimator,
                            progress=lambda f, text: bar.update(task, completed=f,
                                                                description=text))
    table = Table(title=escape(f"spallkit paper -> {out}"), title_justify="left")
    table.add_column("quantity")
    for name in summary["defects"]:
        table.add_column(name, justify="right")
    d = summary["defects"].values()
    table.add_row(escape("Delta t [ms] (paper 7)"),
                  *(f"{x['delta_t_s']['dynamic']['median'] * 1e3:.2f}" for x in d))
    table.add_row("balls in defect", *(
        "{min} to {max}".format(**summary["bearings"][n]["balls_in_defect"])
        for n in summary["defects"]))
    table.add_row(escape("PSD peak x [Hz]"), *(f"{x['spectrum']['peak_ax_hz']:.0f}" for x in d))
    table.add_row(escape("PSD peak y [Hz]"), *(f"{x['spectrum']['peak_ay_hz']:.0f}" for x in d))
    for m in ("x2", "y2"):
        table.add_row(escape(f"mean f_{m} [Hz]"), *(
            f"{summary['bearings'][n]['modes'][m]['f_mean_hz']:.0f}"
            for n in summary["defects"]))
    stdout.print(table)
    claims = summary["claims"]
    ok = sum(c["reproduced"] for c in claims)
    stdout.print(f"f_c = {summary['f_cage_hz']:.3f} Hz, f_bpo = {summary['f_bpo_hz']:.2f} Hz; "
                 f"claims reproduced: {ok} of {len(claims)}"
                 + "".join(f"\n  not reproduced: {c['claim']}" for c in claims
                           if not c["reproduced"])
                 + f"\nwrote {out / 'report.html'} in {summary['timing_s']['total']:.1f} s",
                 highlight=False, markup=False)


__all__ = ["paper_command"]
