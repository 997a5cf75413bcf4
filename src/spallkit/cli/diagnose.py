"""``spallkit diagnose``: which part of a bearing is failing, at what speed."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from ..console import emit as _emit
from ..console import print_diagnosis as _print_diagnosis
from ._app import (
    CalibrationOpt,
    ResampleOpt,
    SampleRateOpt,
    TachoOpt,
    _number,
    app,
)


@app.command()
def diagnose(
    signal_file: Annotated[Path, typer.Argument(help="Recording, read like estimate's.",
                                                show_default=False)],
    case_file: Annotated[Path, typer.Option("--case", help="Case file: [bearing] geometry and "
                                            "[operating] shaft_speed_hz (nominal) suffice.",
                                            show_default=False)],
    tacho: TachoOpt = None,
    pulses_per_rev: Annotated[int, typer.Option(
        "--pulses-per-rev", min=1, max=100_000, metavar="N",
        help="Tachometer pulses per shaft revolution.")] = 1,
    shaft_hz: Annotated[float | None, typer.Option(
        "--shaft-hz", parser=_number(0.01, 2000.0, unit="Hz"), metavar="HZ",
        help="Nominal shaft speed [default: the case file's].")] = None,
    channel: Annotated[str | None, typer.Option(
        "--channel", help="The channel to analyse: a column name or number, or a mapping "
        "like estimate's ('ay=X097_DE_time').")] = None,
    sample_rate: SampleRateOpt = None,
    calibration: CalibrationOpt = None,
    resample_hz: ResampleOpt = None,
    false_alarm: Annotated[float, typer.Option(
        "--false-alarm", parser=_number(1e-9, 0.5), metavar="P",
        help="False-alarm rate of the whole diagnosis.")] = 1e-3,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    report_file: Annotated[Path | None, typer.Option(
        "--report", help="Write a self-contained HTML report.")] = None,
    plot_file: Annotated[Path | None, typer.Option(
        "--plot", help="Draw the spectrum, kurtogram, envelope spectrum and speed (.png, "
        ".svg or .pdf).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing --report or "
                                        "--plot.")] = False,
) -> None:
    """Name the failing part of a bearing, and the speed it ran at.

    Outer race, inner race, ball, cage or none, from the squared envelope spectrum with a
    stated false-alarm rate (Randall & Antoni 2011); the case file needs only the bearing's
    geometry and a nominal shaft speed.
    """
    from ..casefile import load_geometry
    from ..io import read_signal
    from ..io.outputs import check_output_file

    if report_file is not None:
        check_output_file(report_file, force=force, option="--report", suffixes=(".html",))
    if plot_file is not None:
        check_output_file(plot_file, force=force, option="--plot",
                          suffixes=(".png", ".svg", ".pdf"))
    geometry, nominal = load_geometry(case_file)
    if shaft_hz is not None:
        nominal = shaft_hz
    mapping = channel if channel is None or "=" in channel else f"ay={channel}"
    signal = read_signal(signal_file, sample_rate_hz=sample_rate, channel=mapping,
                         calibration=calibration, tacho=tacho, resample_hz=resample_hz)
    from ..diagnose import DiagnoseSettings
    from ..diagnose import diagnose as run_diagnosis

    result = run_diagnosis(signal, geometry, shaft_speed_hz=nominal,
                           pulses_per_rev=pulses_per_rev if tacho is not None else None,
                           settings=DiagnoseSettings(false_alarm=false_alarm))
    if report_file is not None:
        from ..diagnose.report import write_report

        write_report(report_file, result, source=str(signal_file))
    if plot_file is not None:
        from ..io.outputs import atomic_write

        fig = result.plot_report()
        with atomic_write(plot_file) as tmp:
            fig.savefig(tmp, format=plot_file.suffix.lstrip(".").lower(), dpi=110)
    if as_json:
        _emit(json.dumps(result.to_dict(), indent=2, default=float) + "\n")
        return
    _print_diagnosis(result)
