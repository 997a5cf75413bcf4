"""``spallkit modes`` and ``spallkit simulate``: the paper's model of a case."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from ..console import _state, out
from ..console import emit as _emit
from ..console import print_modes as _print_modes
from ..console import progress as _progress
from ._app import (
    CaseArg,
    _number,
    _provenance,
    app,
)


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
    from ..casefile import load_case
    from ..model.modes import modal_analysis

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

    from ..casefile import load_case
    from ..casetools import check_record, record_bytes, segment_samples
    from ..io.outputs import check_free_space, check_output_file
    from ..io.writers import write_csv_pieces, write_netcdf_pieces
    from ..model.dynamics import simulate_segments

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
