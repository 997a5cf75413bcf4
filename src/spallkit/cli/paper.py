"""``spallkit paper``: the paper's case study as one HTML report."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..console import Table, _state, out
from ..console import progress as _progress
from ._app import (
    app,
)


@app.command()
def paper(
    out_dir: Annotated[Path, typer.Option(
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
    """Reproduce the paper's case study as an HTML report.

    Figures 2 to 5 of the seed paper and its claims, in one self-contained report.html.
    """
    from rich.markup import escape

    from ..io.outputs import check_output_folder, held_interrupts

    # matplotlib (with its pyparsing) and xarray, ~1-2 s of imports: an interrupt in the
    # middle of one could leave half-made modules behind (AttributeError tracebacks), so it
    # is held until they are done, and then acted on
    with held_interrupts():
        from ..paper import figures  # noqa: F401
    from ..paper.run import paper_estimator, run_paper

    check_output_folder(out_dir)
    _state["interrupted"] = (f"the files already in {out_dir} are complete; run the same "
                             "command again to finish the report")
    with _progress("spallkit paper", 1.0, elapsed=True) as advance:
        summary = run_paper(out_dir, case_file=case_file, quick=quick, force=force,
                            estimator=paper_estimator,
                            progress=lambda f, label: advance(f, label))
    table = Table(title=escape(f"spallkit paper -> {out_dir}"), title_justify="left")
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
    out.print(table)
    claims = summary["claims"]
    ok = sum(c["reproduced"] for c in claims)
    out.print(f"f_c = {summary['f_cage_hz']:.3f} Hz, f_bpo = {summary['f_bpo_hz']:.2f} Hz; "
              f"claims reproduced: {ok} of {len(claims)}"
              + "".join(f"\n  not reproduced: {c['claim']}" for c in claims
                        if not c["reproduced"])
              + f"\nwrote {out_dir / 'report.html'} in {summary['timing_s']['total']:.1f} s",
              highlight=False, markup=False)
