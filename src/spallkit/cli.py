"""The ``spallkit`` command line.

One error path: a :class:`~spallkit.errors.SpallkitError` (the user's mistake) prints one
line ``error: ...`` and exits with code 2; anything else is a bug, exits with code 1 and
asks for a report, with the traceback under ``--debug``. Ctrl-C prints one line saying
what was kept and exits with 130 (SIGTERM: 143); outputs are only ever renamed into place
when complete (:mod:`spallkit.files`). A reader that closes the pipe early (``| head``)
ends the command quietly, as Unix tools do. Destinations are checked before any work.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated

import typer

from .console import Table, _state, err, out, run
from .console import emit as _emit
from .console import print_calibration as _print_calibration
from .console import print_case as _print_case
from .console import print_combined as _print_combined
from .console import print_diagnosis as _print_diagnosis
from .console import print_estimate as _print_estimate
from .console import print_fleet as _print_fleet
from .console import print_modes as _print_modes
from .console import progress as _progress
from .errors import SpallkitError  # noqa: F401 - what commands raise for a user error

app = typer.Typer(
    name="spallkit",
    help="Bearing diagnostics: the extended-defect model of the seed paper, simulation, "
    "and defect-size estimation.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # plain help: rich markup would eat "[defect]" and "[default: ...]" in help texts
    rich_markup_mode=None,
)
case_app = typer.Typer(help="Case files: an annotated template, and a check of a case.",
                       no_args_is_help=True, rich_markup_mode=None)
app.add_typer(case_app, name="case")


@app.callback()
def _root(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks of internal errors.")]
    = False,
) -> None:
    _state["debug"] = debug


def _number(lo: float | None = None, hi: float | None = None, *, unit: str = ""):
    """A parser for a float option: finite (NaN and infinity are never seconds or hertz)
    and within ``[lo, hi]``, with one message that names the allowed range."""
    where = (f" in [{lo:g}, {hi:g}]" if lo is not None and hi is not None
             else f" >= {lo:g}" if lo is not None else f" <= {hi:g}" if hi is not None else "")
    unit = f" {unit}" if unit else ""

    def parse(text) -> float:
        if isinstance(text, float | int):
            value = float(text)
        else:
            try:
                value = float(str(text).strip())
            except ValueError:
                raise typer.BadParameter(f"{text!r} is not a number; give a number"
                                         f"{where}{unit}") from None
        if not math.isfinite(value) or (lo is not None and value < lo) or (
                hi is not None and value > hi):
            raise typer.BadParameter(f"{text}: give a finite number{where}{unit}")
        return value

    return parse


CaseArg = Annotated[Path, typer.Argument(help="Case file (TOML), e.g. paper.toml.",
                                         show_default=False)]
# how recordings are read, shared by every command that reads one
SampleRateOpt = Annotated[float | None, typer.Option(
    "--sample-rate", parser=_number(1.0, 1e8), metavar="HZ",
    help="Hz, when the file has no time column or rate.")]
ChannelOpt = Annotated[str | None, typer.Option(
    "--channel", help="Channel mapping by name or column number, e.g. 'ay=X097_DE_time', "
    "'ax=2,ay=3', 't=Zeit,ay=Kanal 2' or 'ay=GROUP/CHANNEL' (TDMS).")]
TachoOpt = Annotated[str | None, typer.Option(
    "--tacho", metavar="COLUMN", help="The tachometer channel, by name, number or "
    "GROUP/CHANNEL (kept in file units).", show_default=False)]
ResampleOpt = Annotated[float | None, typer.Option(
    "--resample-hz", parser=_number(1.0, 1e8), metavar="HZ",
    help="Resample every channel to this rate (scipy.signal.resample_poly), as channels "
    "recorded at different rates (MDF groups) need.", show_default=False)]
# the formats, for help texts (the registry itself, spallkit.io.formats, imports numpy)
FORMATS_HELP = ".csv, .wav, .mat, .npy, .npz, .nc, .tdms, .uff, .mf4 or .parquet"
# where parallel work runs, shared by sweep and fleet
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="Dask scheduler address (tcp://host:8786) or scheduler file (.json) "
    "[default: start a local cluster].", show_default=False)]
WorkersOpt = Annotated[int | None, typer.Option(
    "--workers", min=1, max=100_000, help="Local worker processes, at most 4 per core "
    "[default: one per core]; "
    "with --scheduler, wait until this many workers are connected.", show_default=False)]
CalibrationOpt = Annotated[float | None, typer.Option(
    "--calibration", parser=_number(), metavar="FACTOR",
    help="(m/s^2) per file unit, e.g. 9.81 for g [default: 1, or the unit in the header].")]


@app.command()
def modes(
    case_file: CaseArg,
    cage_steps: Annotated[int, typer.Option(min=8, max=100_000,
                                            help="Cage angles over one period.")] = 360,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Load distribution, stiffness and rigid-body modes of a case.

    The quasi-static load distribution, the bearing stiffness and the rigid-body modes over
    one cage period (Eqs. 15 to 22 of the seed paper).
    """
    from .casefile import load_case
    from .model.modes import modal_analysis

    case = load_case(case_file)
    summary = modal_analysis(case, cage_steps=cage_steps).summary()
    if as_json:
        _emit(json.dumps(summary, indent=2) + "\n")
        return
    _print_modes(case, summary)


@app.command()
def simulate(
    case_file: CaseArg,
    duration: Annotated[float | None, typer.Option("--duration", parser=_number(1e-6, 3600.0,
                                                                                unit="s"),
                                                   metavar="SECONDS", help="Seconds to simulate "
                                                   "(default: from the case file).")] = None,
    sample_rate: Annotated[float | None, typer.Option("--sample-rate",
                                                      parser=_number(1.0, 1e7, unit="Hz"),
                                                      metavar="HZ", help="Output rate in Hz "
                                                      "(default: from the case file).")] = None,
    out_file: Annotated[Path | None, typer.Option("--out", help="Write the signal: .csv "
                                                  "(t,ax,ay in m/s^2) or .nc (everything).")]
    = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON summary.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing --out.")] = False,
) -> None:
    """Simulate the housing vibration of a case; write it to a file.

    The nonlinear equations of motion (Eq. 9 of the seed paper), integrated in pieces, so
    a record longer than memory streams to disk.
    """
    import time

    import numpy as np

    from .casefile import load_case
    from .casetools import check_record, record_bytes, segment_samples
    from .files import check_free_space, check_output_file, write_csv_pieces, write_netcdf_pieces
    from .model.dynamics import simulate_segments

    if out_file is not None:
        check_output_file(out_file, force=force, suffixes=(".csv", ".nc"))
    case = load_case(case_file)
    total = case.simulation.duration_s if duration is None else duration
    fs = case.simulation.sample_rate_hz if sample_rate is None else sample_rate
    netcdf = out_file is not None and out_file.suffix.lower() == ".nc"
    origin = _provenance(case_file) if netcdf else {}
    n = check_record(case, total, fs, netcdf=netcdf, streamed=True,
                     duration_from="--duration" if duration is not None
                     else "[simulation] duration_s",
                     rate_from="--sample-rate" if sample_rate is not None
                     else "[simulation] sample_rate_hz")
    if out_file is not None:  # CSV: ~17 characters a number; netCDF: compressed to ~1/3
        check_free_space(out_file, n * 52.0 if not netcdf
                         else record_bytes(case, n, netcdf=True) / 3.0, what=str(out_file))
    _state["interrupted"] = "nothing was written"
    start = time.perf_counter()
    # the record is computed and written in pieces, so its length is bounded by the disk,
    # not by memory
    sum_sq = np.zeros(2)
    last: dict = {}  # the counts and message of the newest piece (not the piece itself)

    def pieces():
        for piece in simulate_segments(case, duration_s=duration, sample_rate_hz=sample_rate,
                                       segment_samples=segment_samples(case, n, netcdf=netcdf),
                                       progress=advance):
            sum_sq[:] += np.sum(piece.sensor_acceleration ** 2, axis=0)
            last.update(steps=piece.steps, rejected_steps=piece.rejected_steps,
                        rhs_evaluations=piece.rhs_evaluations, success=piece.success,
                        message=piece.message)
            yield piece
            del piece

    with _progress(f"simulating {total:g} s", total) as advance:
        if out_file is None:
            for _ in pieces():
                pass
        elif netcdf:
            write_netcdf_pieces(out_file, (p.to_xarray().assign_attrs(origin)
                                           for p in pieces()), n=n, dim="time_s")
        else:
            write_csv_pieces(out_file, ["t", "ax", "ay"],
                             ({"t": p.time_s, "ax": p.sensor_acceleration[:, 0],
                               "ay": p.sensor_acceleration[:, 1]} for p in pieces()))
    wall = time.perf_counter() - start
    rms = np.sqrt(sum_sq / n)
    summary = {
        "samples": n,
        "duration_s": float(n / fs),
        "steps": last["steps"],
        "rejected_steps": last["rejected_steps"],
        "rhs_evaluations": last["rhs_evaluations"],
        "wall_time_s": wall,
        "rms_ax_m_per_s2": float(rms[0]),
        "rms_ay_m_per_s2": float(rms[1]),
        "success": last["success"],
        "message": last["message"],
        "out": None if out_file is None else str(out_file),
    }
    if as_json:
        _emit(json.dumps(summary, indent=2) + "\n")
    else:
        out.print(f"{summary['samples']} samples, {summary['steps']} steps "
                  f"({summary['rejected_steps']} rejected) in {wall:.3g} s; RMS ax = "
                  f"{summary['rms_ax_m_per_s2']:.4g} m/s^2, ay = "
                  f"{summary['rms_ay_m_per_s2']:.4g} m/s^2"
                  + ("" if out_file is None else f"; wrote {out_file}"), highlight=False,
                  soft_wrap=True)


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
) -> None:
    """Estimate the size of an outer-race defect from a record.

    The record is a housing vibration signal; the case file gives the bearing, assembly,
    damping and operating point.
    """
    from .errors import SignalError
    from .io import read_signal

    if len(signal_files) > 1 and not same_defect:
        raise SignalError(f"{len(signal_files)} records given: add --same-defect to combine "
                          "records of one defect, or give one record")

    if plot_file is not None:
        from .files import check_output_file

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
    from .estimator.estimate import estimate_defect  # after the cheap checks of the inputs

    center = None if center_deg is None else math.radians(center_deg)
    depth = None if depth_um is None else depth_um * 1e-6
    results = [estimate_defect(sig, case, center_rad=center, depth_m=depth,
                               keep_views=plot_file is not None and i == 0)
               for i, sig in enumerate(signals)]
    result, signal = results[0], signals[0]
    if plot_file is not None and result.extent_deg is not None:
        from .estimator.plot import estimate_plot
        from .files import atomic_write

        fig = estimate_plot(result, signal)
        with atomic_write(plot_file) as tmp:
            fig.savefig(tmp, format=plot_file.suffix.lstrip(".").lower(), dpi=110)
    if same_defect:
        from .estimator.combine import combine_estimates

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
    from .casefile import load_geometry
    from .files import check_output_file
    from .io import read_signal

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
    from .diagnose import DiagnoseSettings
    from .diagnose import diagnose as run_diagnosis

    result = run_diagnosis(signal, geometry, shaft_speed_hz=nominal,
                           pulses_per_rev=pulses_per_rev if tacho is not None else None,
                           settings=DiagnoseSettings(false_alarm=false_alarm))
    if report_file is not None:
        from .diagnose.report import write_report

        write_report(report_file, result, source=str(signal_file))
    if plot_file is not None:
        from .files import atomic_write

        fig = result.plot_report()
        with atomic_write(plot_file) as tmp:
            fig.savefig(tmp, format=plot_file.suffix.lstrip(".").lower(), dpi=110)
    if as_json:
        _emit(json.dumps(result.to_dict(), indent=2, default=float) + "\n")
        return
    _print_diagnosis(result)


def _read_case(case_file: Path):
    """``(raw TOML table, validated case file)``: each command reads its case file once."""
    from .casefile import load_toml, read_case_file

    raw = load_toml(case_file)
    return raw, read_case_file(raw, source=str(case_file))


def _calibrate_on(paths, case_file, *, sample_rate, channel, calibration, resample_hz=None):
    """Read the records at ``paths`` as ``estimate`` reads a signal, size any fault they
    show, and calibrate the case of ``case_file`` (a validated case file) on them with its
    ``[calibration]`` options (``fixed``, ``priors``)."""
    from .calibration.fit import calibrate, size_faults
    from .io import read_signal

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
    from . import __version__
    from .calibrated_case import calibrated_case_text
    from .files import atomic_write, check_output_file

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
        from .calibration.plot import calibration_plot

        fig = calibration_plot(result)
        with atomic_write(plot_file) as tmp:
            fig.savefig(tmp, format=plot_file.suffix.lstrip(".").lower(), dpi=110)
    if as_json:
        _emit(json.dumps({**result.to_dict(), "out": str(out_file)}, indent=2,
                         default=float) + "\n")
        return
    _print_calibration(result, out_file)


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

    from .files import check_output_folder, held_interrupts

    # matplotlib (with its pyparsing) and xarray, ~1-2 s of imports: an interrupt in the
    # middle of one could leave half-made modules behind (AttributeError tracebacks), so it
    # is held until they are done, and then acted on
    with held_interrupts():
        from .paper import figures  # noqa: F401
    from .paper.run import paper_estimator, run_paper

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

    from .files import check_output_folder
    from .sweep.plan import load_sweep
    from .sweep.runner import run_sweep
    from .sweep.store import check_out_dir

    plan = load_sweep(sweep_file)  # validates every point before a cluster starts
    out_dir = Path(sweep_file.stem) if out_dir is None else out_dir
    check_output_folder(out_dir)
    check_out_dir(plan, out_dir, resume=resume, force=force)
    last = {}
    resume_hint = f"spallkit sweep {sweep_file} --out {out_dir} --resume"
    _state["interrupted"] = f"resume with: {resume_hint}"
    start = time.perf_counter()
    with _progress("sweep", None, unit="pt") as advance:
        def progress(state) -> None:
            if not last and state.dashboard:
                err.print(f"dask dashboard: {state.dashboard}", markup=False,
                          highlight=False, soft_wrap=True)
            last["state"] = state
            _state["interrupted"] = (f"{state.done_chunks} of {state.total_chunks} chunks "
                                     f"are saved in {out_dir}; resume with: {resume_hint}")
            advance(state.done_points, total=state.total_points)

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
    limit_mm: Annotated[float | None, typer.Option(
        "--limit-mm", help="Size at which a bearing is replaced "
        "(mm of outer-raceway arc): predict the date each spall reaches it.",
        show_default=False)] = None,
) -> None:
    """Estimate a fleet's recordings on Dask, trend each machine.

    Every recording of the manifest is estimated; each machine's spall is trended, and
    report.html shows the fleet.
    """
    import time

    import pandas as pd

    from .fleet.manifest import ManifestError, load_manifest
    from .fleet.runner import run_fleet

    try:
        plan = load_manifest(manifest)  # every row checked before a cluster starts
    except ManifestError as exc:
        for line in str(exc).splitlines():  # one line per bad row, all of them
            err.print(f"error: {line}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    last: dict = {}
    start = time.perf_counter()
    rerun = "rerun the same command with --resume to compute the rest"
    # what Ctrl-C or SIGTERM leaves, said by the exit policy of every command (console.run)
    _state["interrupted"] = f"no records are saved in {out_dir}; {rerun}"
    with _progress("fleet", None, unit="rec") as advance:
        def progress(state) -> None:
            if not last and state.dashboard:
                err.print(f"dask dashboard: {state.dashboard}", markup=False,
                          highlight=False, soft_wrap=True)
            last["state"] = state
            _state["interrupted"] = (f"{state.done} of {state.total} records are saved in "
                                     f"{out_dir}; {rerun}")
            advance(state.done, total=state.total)

        df = run_fleet(plan, out_dir=out_dir, workers=workers, scheduler=scheduler,
                       resume=resume, limit_mm=limit_mm, progress=progress)
    wall = time.perf_counter() - start
    machines = pd.read_parquet(out_dir / "machines.parquet")
    _print_fleet(machines, limit_mm)
    state = last.get("state")
    computed = state.computed if state is not None else 0
    failed = int((df["status"] != "ok").sum())
    counts = machines["status"].value_counts(sort=False)
    out.print(f"{len(df)} records ({failed} failed), {computed} computed in {wall:.3g} s; "
              f"{len(machines)} machines: "
              + ", ".join(f"{n} {s}" for s, n in counts.items())
              + f"; wrote {out_dir / 'report.html'}",
              highlight=False, markup=False, soft_wrap=True)


@case_app.command("template")
def case_template_command() -> None:
    """Print an annotated case file of the paper's case.

    Every key is explained.

    Save it with `spallkit case template > mine.toml`, edit it, then check it with
    `spallkit case check mine.toml`.
    """
    from .casetools import case_template

    _emit(case_template())


@case_app.command("check")
def case_check(
    case_file: CaseArg,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Validate a case file and print what it implies.

    f_c, BPFO, BPFI, BSF, the static load distribution, the defect and the rigid-body modes.
    """
    from .casefile import load_case
    from .casetools import case_report

    report = case_report(load_case(case_file))
    if as_json:
        _emit(json.dumps(report, indent=2) + "\n")
        return
    _print_case(case_file, report)


def _provenance(case_file: Path) -> dict:
    """Attributes that say where a result came from: version, and the case file's path,
    hash and text (read once, before the work: the file may change while it runs)."""
    from . import __version__
    from .casefile import case_hash, read_case_text

    raw = Path(case_file).read_bytes()
    return {"spallkit_version": __version__, "case_sha256": case_hash(raw),
            "case_toml": read_case_text(case_file), "case_file": str(case_file)}


def spread_option_values(argv: list[str], command: str = "estimate",
                         option: str = "--baseline") -> list[str]:
    """``--baseline A B`` as ``--baseline A --baseline B``: the values after ``option`` of
    ``command`` up to the next option (click gives an option one value per flag).

    Examples
    --------
    >>> spread_option_values(["estimate", "r.csv", "--baseline", "a", "b", "--case", "m"])
    ['estimate', 'r.csv', '--baseline', 'a', '--baseline', 'b', '--case', 'm']
    """
    if command not in argv:
        return list(argv)
    out, i, after = [], 0, argv.index(command)
    while i < len(argv):
        out.append(argv[i])
        if i > after and argv[i] == option:
            j = i + 1
            while j < len(argv) and not argv[j].startswith("-"):
                if j > i + 1:
                    out.append(option)
                out.append(argv[j])
                j += 1
            i = j
            continue
        i += 1
    return out


def main(held: list[int] | None = None) -> None:
    """Console entry point with spallkit's error policy (:func:`spallkit.console.run`);
    ``held``: signals that came while the command line loaded (:mod:`spallkit.__main__`)."""
    sys.argv[1:] = spread_option_values(sys.argv[1:])
    run(app, held=held)
