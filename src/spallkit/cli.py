"""The ``spallkit`` command line.

One error path: a :class:`~spallkit.errors.SpallkitError` (the user's mistake) prints one
line ``error: ...`` and exits with code 2; anything else is a bug, exits with code 1 and
asks for a report, with the traceback under ``--debug``.
"""

from __future__ import annotations

import json
import math
import sys
import traceback
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from .errors import SpallkitError

app = typer.Typer(
    name="spallkit",
    help="Bearing diagnostics: the extended-defect model of the seed paper, simulation, "
    "and defect-size estimation.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
_state = {"debug": False}
out = Console()
err = Console(stderr=True)


@app.callback()
def _root(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks of internal errors.")]
    = False,
) -> None:
    _state["debug"] = debug


CaseArg = Annotated[Path, typer.Argument(help="Case file (TOML), e.g. paper.toml.",
                                         show_default=False)]


@app.command()
def modes(
    case_file: CaseArg,
    cage_steps: Annotated[int, typer.Option(min=8, max=100_000,
                                            help="Cage angles over one period.")] = 360,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Load distribution, stiffness and rigid-body modes (Eqs. 15 to 22) of a case."""
    from .casefile import load_case
    from .modes import modal_analysis, modes_summary

    case = load_case(case_file)
    summary = modes_summary(case, modal_analysis(case, cage_steps=cage_steps))
    if as_json:
        sys.stdout.write(json.dumps(summary, indent=2) + "\n")
        return
    _print_modes(case, summary)


def _print_modes(case, summary: dict) -> None:
    d = case.defect
    what = "defect-free bearing" if d is None else (
        f"{d.race}-race defect, extent {math.degrees(d.extent_rad):.4g} deg, "
        f"depth {d.max_depth_m * 1e6:.4g} um")
    out.print(f"[bold]{what}[/bold]: f_c = {summary['f_cage_hz']:.4g} Hz, "
              f"f_bpo = {summary['f_bpo_hz']:.4g} Hz, balls in defect "
              f"{summary['balls_in_defect']['min']} to {summary['balls_in_defect']['max']}")
    stiff = Table("stiffness (Eq. 17)", "min [MN/m]", "max [MN/m]", "mean [MN/m]")
    for key in ("k_xx_N_per_m", "k_yy_N_per_m", "k_xy_N_per_m"):
        s = summary[key]
        stiff.add_row(key.split("_N")[0], *(f"{s[k] / 1e6:.4g}" for k in ("min", "max", "mean")))
    out.print(stiff)
    table = Table("mode (Eq. 22)", "f min [Hz]", "f max [Hz]", "f mean [Hz]", "zeta mean")
    for label, m in summary["modes"].items():
        table.add_row(label, f"{m['f_min_hz']:.1f}", f"{m['f_max_hz']:.1f}",
                      f"{m['f_mean_hz']:.1f}", f"{m['zeta_mean']:.4f}")
    out.print(table)


def main() -> None:
    """Console entry point with spallkit's error policy."""
    try:
        app(standalone_mode=False)
    except SpallkitError as exc:
        err.print(f"error: {exc}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    except typer.Abort:
        err.print("aborted", markup=False)
        sys.exit(130)
    except KeyboardInterrupt:
        err.print("interrupted; completed outputs are kept", markup=False)
        sys.exit(130)
    except SystemExit:
        raise
    except Exception as exc:
        # Usage errors of the (vendored) click layer carry format_message and exit_code.
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            message = exc.format_message()
            if message:
                err.print(f"error: {message}", markup=False, highlight=False, soft_wrap=True)
            sys.exit(exc.exit_code if exc.exit_code else 0)
        if type(exc).__name__ == "Exit":
            sys.exit(getattr(exc, "exit_code", 0))
        if _state["debug"]:
            traceback.print_exc()
        err.print(f"internal error: {type(exc).__name__}: {exc}. This is a bug in spallkit; "
                  "please report it with the command and the case file "
                  "(rerun with --debug for the traceback).", markup=False, soft_wrap=True)
        sys.exit(1)
