"""``spallkit estimate`` and ``spallkit calibrate``: sizing a defect, and the machine's
assembly calibrated on its own records."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from ..console import emit as _emit
from ..console import err
from ..console import print_calibration as _print_calibration
from ..console import print_combined as _print_combined
from ..console import print_estimate as _print_estimate
from ._app import (
    FORMATS_HELP,
    CalibrationOpt,
    ChannelOpt,
    ResampleOpt,
    SampleRateOpt,
    _number,
    _read_case,
    app,
)


@app.command()
def estimate(
    signal_files: Annotated[list[Path], typer.Argument(
        help=f"Recording(s): .csv (t,ax,ay), {FORMATS_HELP[6:]}; several with "
        "--same-defect.", show_default=False, metavar="SIGNAL")],
    case_file: Annotated[Path, typer.Option("--case", help="Case file without [defect]: "
                                            "bearing, assembly, damping, operating point.",
                                            show_default=False)],
    sample_rate: SampleRateOpt = None,
    channel: ChannelOpt = None,
    calibration: CalibrationOpt = None,
    resample_hz: ResampleOpt = None,
    center_deg: Annotated[float | None, typer.Option("--center-deg",
                                                     parser=_number(-360.0, 360.0), metavar="DEG",
                                                     help="Defect centre (default: the load "
                                                     "direction).")] = None,
    depth_um: Annotated[float | None, typer.Option("--depth-um", parser=_number(0.1, 10000.0),
                                                   metavar="UM",
                                                   help="Defect depth (default: deep enough "
                                                   "to destress the balls).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    plot_file: Annotated[Path | None, typer.Option("--plot", help="Draw spectra against the "
                                                   "candidates and the detected events "
                                                   "(.png, .svg or .pdf).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing --plot.")]
    = False,
    baseline: Annotated[list[Path] | None, typer.Option(
        "--baseline", help="Healthy record(s) of the same machine: calibrate the assembly "
        "on them first (read like SIGNAL; several after one flag, before the next "
        "option).", show_default=False, metavar="HEALTHY...")]
    = None,
    same_defect: Annotated[bool, typer.Option(
        "--same-defect", help="The records show one defect: combine their likelihoods "
        "into one answer (tempered for the model's common error).")] = False,
    no_housing_fit: Annotated[bool, typer.Option(
        "--no-housing-fit", help="Do not fit a housing on the record itself (tried where "
        "the case has no transfer path and the search reproduces the record poorly).")]
    = False,
    trust_calibration: Annotated[bool, typer.Option(
        "--trust-calibration", help="Keep a calibrated assembly even where it does not "
        "reproduce the record (by default its frequencies are then fitted again).")]
    = False,
) -> None:
    """Size an outer- or inner-race defect from a record.

    The record is a housing vibration signal; the case file gives the bearing, assembly,
    damping and operating point. The race is the one the record shows (a case file's
    [defect] race is a hint); ball and cage faults are reported, not sized.
    """
    from ..errors import SignalError
    from ..io import read_signal

    if len(signal_files) > 1 and not same_defect:
        raise SignalError(f"{len(signal_files)} records given: add --same-defect to combine "
                          "records of one defect, or give one record")

    if plot_file is not None:
        from ..io.outputs import check_output_file

        check_output_file(plot_file, force=force, option="--plot",
                          suffixes=(".png", ".svg", ".pdf"))
    _, validated = _read_case(case_file)
    case = validated.to_case()
    signals = [read_signal(f, sample_rate_hz=sample_rate, channel=channel,
                           calibration=calibration, resample_hz=resample_hz)
               for f in signal_files]
    if baseline:
        cal = _calibrate_on(baseline, validated, sample_rate=sample_rate,
                            channel=channel, calibration=calibration, resample_hz=resample_hz)
        case = cal.case
        err.print(f"calibrated: {cal.message}; {cal.verdict}", markup=False,
                  highlight=False, soft_wrap=True)
    from ..estimator.estimate import estimate_defect  # after the cheap checks of the inputs

    center = None if center_deg is None else math.radians(center_deg)
    depth = None if depth_um is None else depth_um * 1e-6
    from ..estimator.settings import DEFAULT_SETTINGS

    settings = replace(DEFAULT_SETTINGS, housing_from_record=not no_housing_fit,
                       recalibrate_poor_fit=not trust_calibration)
    results = [estimate_defect(sig, case, center_rad=center, depth_m=depth,
                               keep_views=plot_file is not None and i == 0,
                               settings=settings)
               for i, sig in enumerate(signals)]
    result = results[0]
    if plot_file is not None and result.extent_deg is not None:
        from ..io.outputs import atomic_write

        fig = result.plot()
        with atomic_write(plot_file) as tmp:
            fig.savefig(tmp, format=plot_file.suffix.lstrip(".").lower(), dpi=110)
    if same_defect:
        from ..estimator.combine import combine_estimates

        combined = combine_estimates(results, spacing_rad=case.bearing.ball_spacing_rad,
                                     names=[str(f) for f in signal_files])
        if as_json:
            _emit(json.dumps(combined.to_dict(), indent=2, default=float) + "\n")
            return
        _print_combined(combined)
        return
    if as_json:
        _emit(json.dumps(result.to_dict(), indent=2, default=float) + "\n")
        return
    _print_estimate(result)


def _calibrate_on(paths, case_file, *, sample_rate, channel, calibration, resample_hz=None):
    """Read the records at ``paths`` as ``estimate`` reads a signal, size any fault they
    show, and calibrate the case of ``case_file`` (a validated case file) on them with its
    ``[calibration]`` options (``fixed``, ``priors``)."""
    from ..calibration.fit import calibrate, size_faults
    from ..io import read_signal

    case = case_file.to_case()
    records = [read_signal(r, sample_rate_hz=sample_rate, channel=channel,
                           calibration=calibration, resample_hz=resample_hz) for r in paths]
    defects, _ = size_faults(records, case)
    table = case_file.calibration
    return calibrate(records, case, fixed=list(table.fixed), priors=dict(table.priors),
                     names=[str(r) for r in paths], defects=defects)


@app.command()
def calibrate(
    records: Annotated[list[Path], typer.Argument(
        help=f"Records of the machine (a healthy baseline is best): {FORMATS_HELP}.",
        show_default=False)],
    case_file: Annotated[Path, typer.Option("--case", help="Nominal case file of the "
                                            "machine; its [calibration] table may fix "
                                            "parameters or give priors.",
                                            show_default=False)],
    out_file: Annotated[Path, typer.Option("--out", help="Calibrated case file to write "
                                           "(.toml).", show_default=False)],
    sample_rate: SampleRateOpt = None,
    channel: ChannelOpt = None,
    calibration: CalibrationOpt = None,
    resample_hz: ResampleOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    plot_file: Annotated[Path | None, typer.Option("--plot", help="Draw measured and model "
                                                   "spectra before and after the fit "
                                                   "(.png, .svg or .pdf).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.")]
    = False,
) -> None:
    """Calibrate the model's assembly on records; write a case file.

    The records are of the machine itself, a healthy baseline at best.
    """
    from .. import __version__
    from ..calibrated_case import calibrated_case_text
    from ..io.outputs import atomic_write, check_output_file

    check_output_file(out_file, force=force, option="--out", suffixes=(".toml",))
    if plot_file is not None:
        check_output_file(plot_file, force=force, option="--plot",
                          suffixes=(".png", ".svg", ".pdf"))
    raw, validated = _read_case(case_file)
    result = _calibrate_on(records, validated, sample_rate=sample_rate,
                           channel=channel, calibration=calibration, resample_hz=resample_hz)
    text = calibrated_case_text(raw, result, source_name=str(case_file),
                                version=__version__)
    with atomic_write(out_file) as tmp:
        tmp.write_text(text, encoding="utf-8")
    if plot_file is not None:
        from ..calibration.plot import calibration_plot

        fig = calibration_plot(result)
        with atomic_write(plot_file) as tmp:
            fig.savefig(tmp, format=plot_file.suffix.lstrip(".").lower(), dpi=110)
    if as_json:
        _emit(json.dumps({**result.to_dict(), "out": str(out_file)}, indent=2,
                         default=float) + "\n")
        return
    _print_calibration(result, out_file)
