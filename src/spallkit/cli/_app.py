"""The ``spallkit`` application object, the options its commands share, and their
small helpers (every command module registers itself on :data:`app`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from ..console import _state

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


def _read_case(case_file: Path):
    """``(raw TOML table, validated case file)``: each command reads its case file once."""
    from ..casefile import load_toml, read_case_file

    raw = load_toml(case_file)
    return raw, read_case_file(raw, source=str(case_file))


def _provenance(case_file: Path) -> dict:
    """Attributes that say where a result came from: version, and the case file's path,
    hash and text (read once, before the work: the file may change while it runs)."""
    from .. import __version__
    from ..casefile import case_hash, read_case_text

    raw = Path(case_file).read_bytes()
    return {"spallkit_version": __version__, "case_sha256": case_hash(raw),
            "case_toml": read_case_text(case_file), "case_file": str(case_file)}
