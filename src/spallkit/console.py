"""What the command line shows and how it ends: the consoles, the one progress bar, the
tables of ``modes`` and ``case check``, and the exit policy of :func:`run` (one line
``error: ...`` and exit 2 for a user's mistake, 1 for a bug, 130 for Ctrl-C and 143 for
SIGTERM with a line saying what was kept, 0 when the reader of a pipe goes away).

Kept apart from :mod:`spallkit.cli` (the commands and their options) so that each stays
short; nothing here imports more than typer and rich.
"""

from __future__ import annotations

import errno
import math
import os
import signal
import sys
import threading
import traceback
from pathlib import Path

from rich.console import Console

from .errors import SpallkitError

#: debug: show tracebacks; interrupted: what an interrupt leaves behind (one line)
_state: dict = {"debug": False, "interrupted": None, "signal": "interrupted"}


class _Console(Console):
    def on_broken_pipe(self) -> None:
        # rich would exit with 1; a reader that stopped reading is no failure
        _pipe_closed()


out = _Console()
err = _Console(stderr=True)



def Table(*columns, **options):  # noqa: N802 - stands in for the class it builds
    """A ``rich.table.Table``, imported on first use (rich.table costs ~15 ms of start-up,
    and most commands print no table)."""
    from rich.table import Table as _Table

    return _Table(*columns, **options)


def emit(text: str) -> None:
    """Write plain text to stdout (JSON, templates): no markup, no wrapping."""
    sys.stdout.write(text)
    sys.stdout.flush()


class progress:
    """The one progress bar of the command line: rich, on stderr, on a terminal only.

    ``with _progress(label, total) as advance:`` yields ``advance(done, label=None,
    total=None)``, which moves the bar to ``done`` (and optionally renames the stage or
    resets the total). With ``unit`` (e.g. ``"pt"``) it counts items: done of total, the
    rate per second and the time left.
    """

    def __init__(self, label: str, total: float, *, elapsed: bool = False,
                 unit: str | None = None) -> None:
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

        class Rate(ProgressColumn):
            def render(self, task) -> Text:
                speed = task.finished_speed or task.speed
                return Text(f"-- {unit}/s" if speed is None else f"{speed:.3g} {unit}/s")

        if unit is None:
            columns = [TextColumn("{task.description:<32}"), BarColumn(),
                       TextColumn("{task.percentage:>5.1f}%"),
                       TimeElapsedColumn() if elapsed else TimeRemainingColumn()]
        else:
            columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                       Rate(), TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn()]
        self._bar = Progress(*columns, console=err, transient=True,
                             disable=not err.is_terminal)
        self._label, self._total = label, total

    def __enter__(self):
        self._bar.start()
        task = self._bar.add_task(self._label, total=self._total)

        def advance(done: float, label: str | None = None, total: float | None = None
                    ) -> None:
            extra = {} if label is None else {"description": label}
            if total is not None:
                extra["total"] = total
            self._bar.update(task, completed=done, **extra)

        return advance

    def __exit__(self, *exc) -> None:
        self._bar.stop()


def print_modes(case, summary: dict) -> None:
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


def print_case(case_file: Path, r: dict) -> None:
    st = r["static_load"]
    lines = [f"{case_file}: valid case file",
             f"bearing: {r['n_balls']} balls of {r['ball_diameter_m'] * 1e3:.4g} mm diameter "
             f"on a {r['pitch_diameter_m'] * 1e3:.4g} mm pitch diameter; load "
             f"{r['load_N']:.4g} N towards {r['load_direction_deg']:.4g} deg",
             "frequencies: " + ", ".join(f"{k} {v:.4g} Hz"
                                         for k, v in r["frequencies_hz"].items()),
             f"static load distribution (defect-free, cage angle 0): {st['loaded_balls']} of "
             f"{r['n_balls']} balls loaded, Q_max = {st['max_load_N']:.4g} N (Stribeck "
             f"4.37 F/N_b: {st['stribeck_max_load_N']:.4g} N), deflection "
             f"{st['max_deflection_m'] * 1e6:.3g} um "
             f"({100 * st['max_deflection_of_ball_radius']:.2g} % of the ball radius)"]
    if "defect" in r:
        d = r["defect"]
        lines.append(f"defect: {d['race']} race, {d['extent_deg']:.4g} deg "
                     f"({d['extent_mm']:.3g} mm) x {d['depth_um']:.4g} um at "
                     f"{d['center_deg']:.4g} deg; balls in it "
                     f"{r['balls_in_defect']['min']} to {r['balls_in_defect']['max']}")
    lines.append("rigid-body modes: " + ", ".join(f"{k} {lo:.0f} to {hi:.0f} Hz"
                                                  for k, (lo, hi) in r["modes_hz"].items()))
    sim = r["simulation"]
    lines.append(f"simulation: {sim['duration_s']:g} s at {sim['sample_rate_hz']:g} Hz, "
                 f"{sim['samples']} samples"
                 + ("" if sim["nyquist_ok"] else "; the rate is below twice the highest "
                    "mode: raise [simulation] sample_rate_hz"))
    out.print("\n".join(lines), markup=False, highlight=False, soft_wrap=True)
    table = Table("ball j", "angle (deg)", "Q (N)", "deflection (um)",
                  title="static load distribution at cage angle 0")
    for j, (a, q, dd) in enumerate(zip(st["ball_angle_deg"], st["load_N"], st["deflection_m"],
                                       strict=True), start=1):
        table.add_row(str(j), f"{a:.1f}", f"{q:.2f}", f"{dd * 1e6:.3f}")
    out.print(table)


def _terminated(signum, frame) -> None:
    """SIGTERM: unwind like Ctrl-C, so that temporary files are removed."""
    _state["signal"] = "terminated"
    raise KeyboardInterrupt


def _stop(code: int, line: str | None) -> None:
    if line:
        try:
            err.print(line, markup=False, highlight=False, soft_wrap=True)
        except OSError:  # stderr gone too
            pass
    sys.exit(code)


def _interrupted() -> None:
    files = sys.modules.get("spallkit.io.outputs")
    if files is not None:
        del files.removed_stale[:]
    what = _state["interrupted"] or "no file was left half-written"
    sig = _state["signal"]
    _stop(143 if sig == "terminated" else 130, f"{sig}; {what}")


def _pipe_closed() -> None:
    """The reader of stdout went away (``| head``): stop quietly, as Unix tools do."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so that the exit's flush cannot fail
    except (OSError, ValueError):
        pass
    sys.exit(0)


def run(app, *, held: list[int] | None = None) -> None:
    """Run the typer ``app`` with spallkit's exit policy (see the module docstring).

    ``held``: the signals that a caller held until now (:mod:`spallkit.__main__` holds
    SIGINT and SIGTERM while the command line loads); the first is acted on at once, by
    this policy, and later ones reach its handlers as usual.
    """
    _state.update(interrupted=None, signal="interrupted")
    main_thread = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, _terminated) if main_thread else None
    if held is not None and main_thread:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    old_hook = sys.unraisablehook
    sys.unraisablehook = _redelivering(old_hook)
    try:
        _run(app, held or [])
    except SystemExit as exc:
        _release_outputs()
        _hard_exit(exc.code)
        raise
    else:
        _release_outputs()
        _hard_exit(0)
    finally:
        sys.unraisablehook = old_hook
        if old is not None:  # e.g. when run in-process by tests
            signal.signal(signal.SIGTERM, old)


def _redelivering(hook):
    """An unraisable hook that delivers an interrupt again: a Ctrl-C (or SIGTERM) whose
    handler happens to run inside a finalizer or a weakref callback is discarded by
    Python ("Exception ignored in ..."), and the command would run on to its end; the
    signal is sent again a moment later, from a timer thread (``signal.raise_signal``
    here would run the handler inside the callback once more), to be acted on once the
    callback has returned."""
    def handle(unraisable) -> None:
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            sig = signal.SIGTERM if _state["signal"] == "terminated" else signal.SIGINT
            again = threading.Timer(0.02, os.kill, (os.getpid(), sig))
            again.daemon = True
            again.start()
            return
        hook(unraisable)

    return handle


def _release_outputs() -> None:
    """Unlock the outputs this command claimed (:mod:`spallkit.io.locks`), removing their
    lock files: the process may end without its interpreter's teardown."""
    locks = sys.modules.get("spallkit.io.locks")
    if locks is not None:
        locks.release_all()


def _hard_exit(code) -> None:
    """End the process at once, as mypy does: the interpreter's teardown (freeing numba's,
    xarray's and the record's objects) costs ~0.25 s and writes nothing. Only when spallkit
    is the program (not when a test or a notebook calls it) and no Dask cluster was used
    (its exit handlers clean up)."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    ours = (spec is not None and spec.name == "spallkit.__main__") or \
        Path(getattr(main, "__file__", "") or "").name == "spallkit"
    if not ours or "distributed" in sys.modules or threading.active_count() > 1:
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    status = 0 if code is None else code if isinstance(code, int) else 1
    os._exit(status)


def one_line(text: str) -> str:
    """``text`` with its line breaks escaped (as :func:`spallkit.validation.one_line`, which
    imports pydantic: too slow for ``--help``)."""
    return text.translate(_LINE_BREAKS)


_LINE_BREAKS = str.maketrans({c: repr(c)[1:-1] for c in
                              "\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029"})


def _caused_by_interrupt(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt lies behind ``exc``: Ctrl-C inside compiled code (a
    numba kernel) surfaces as "SystemError: ... returned a result with an exception set",
    whose cause is the interrupt."""
    seen = 0
    while exc is not None and seen < 8:
        if isinstance(exc, KeyboardInterrupt):
            return True
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return False


def _run(app, held: list[int]) -> None:
    try:
        if held:  # e.g. Ctrl-C while the modules loaded: a KeyboardInterrupt here
            signal.raise_signal(held[0])
        code = app(standalone_mode=False, prog_name="spallkit")
    except SpallkitError as exc:
        _stop(2, f"error: {one_line(str(exc))}")
    except KeyboardInterrupt:
        _interrupted()
    except BrokenPipeError:
        _pipe_closed()
    except SystemExit as exc:
        # the click layer turns a closed stdout (EPIPE) into exit 1 after pacifying stdout
        if exc.code == 1 and type(sys.stdout).__name__ == "PacifyFlushWrapper":
            _pipe_closed()
        raise
    except Exception as exc:
        # Usage errors of the (vendored) click layer carry format_message and exit_code.
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            message = exc.format_message()
            if type(exc).__name__ == "NoArgsIsHelpError":  # `spallkit`, `spallkit case`
                _stop(exc.exit_code, message.rstrip("\n"))  # the usage, as usage
            _stop(exc.exit_code if exc.exit_code else 0,
                  f"error: {one_line(message)}" if message else None)
        if type(exc).__name__ == "Exit":
            sys.exit(getattr(exc, "exit_code", 0))
        if _caused_by_interrupt(exc):
            _interrupted()
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
            where = f" ({exc.filename})" if exc.filename else ""
            _stop(2, f"error: disk full{where}: {exc.strerror}; free some space or write "
                  "elsewhere")
        if _state["debug"]:
            traceback.print_exc()
        _stop(1, one_line(f"internal error: {type(exc).__name__}: {exc}. This is a bug in "
                          "spallkit; please report it with the command and the case file "
                          "(rerun with --debug for the traceback)."))
    # the click layer returns 130 for an interrupt it caught, and Exit codes
    if code == 130:
        _interrupted()
    _note_stale()
    if isinstance(code, int) and code:
        sys.exit(code)


def _note_stale() -> None:
    files = sys.modules.get("spallkit.io.outputs")  # nothing to say if nothing was written
    if files is None:
        return
    removed_stale = files.removed_stale
    for path in removed_stale:
        err.print(f"note: removed {path}, left by an interrupted run", markup=False,
                  highlight=False, soft_wrap=True)
    del removed_stale[:]


def wide() -> Console:
    """The output console; a pipe or file gets whole tables, not ones wrapped to 80."""
    # a _Console: a closed pipe must end it as it ends `out` (rich's own would exit with 1)
    return out if out.is_terminal else _Console(width=160)


def print_estimate(result) -> None:
    if result.extent_deg is None:
        out.print(result.message, highlight=False)
        return
    race = getattr(result, "race", None) or "outer"
    out.print(f"[bold]{result.extent_deg:.2f} deg[/bold] ({result.extent_mm:.2f} mm on the "
              f"{race} raceway), branch k = {result.order}, Delta t = "
              f"{result.delta_t_s * 1e3:.3f} +- {result.delta_t_std_s * 1e3:.3f} ms, "
              f"confidence {result.confidence:.2f}", highlight=False)
    out.print(result.message, highlight=False)
    table = Table("extent deg", "k", "entry", "depth um", "score", "p", "peaks Hz",
                  "measured", "note",
                  title="candidates (peaks: x/y mode-band PSD maxima, predicted)")
    for c in result.candidates:
        p, m = c.predicted.to_dict(), c.measured.to_dict()
        pk = "/".join(f"{p[k]:.0f}" for k in ("peak_ax_hz", "peak_ay_hz") if k in p)
        mk = "/".join(f"{m[k]:.0f}" for k in ("peak_ax_hz", "peak_ay_hz") if k in m)
        table.add_row(f"{c.extent_deg:.2f}", str(c.order), c.family, f"{c.depth_um:.0f}",
                      "-" if not c.feasible else f"{c.score:.4f}", f"{c.probability:.3f}",
                      pk, mk, "; ".join(t for t in (c.note, "ruled out" if c.feasible
                                                    and c.probability < 0.01 else "") if t))
    # a pipe or file gets the whole table, not one wrapped to 80 columns
    wide().print(table)


def print_diagnosis(result) -> None:
    """The text answer of ``spallkit diagnose``: the verdict, then the evidence."""
    from .diagnose.result import format_p

    out.print(result.message, highlight=False, markup=False)
    d = result.to_dict()
    table = Table("family", "part", "expected Hz", "measured Hz", "lines", "mean dB",
                  "p-value", "detectable dB", "significant",
                  title=f"evidence (false-alarm rate {result.false_alarm:g}, "
                  f"{result.tests} tests; band {d['band_hz']['low']:.0f}-"
                  f"{d['band_hz']['high']:.0f} Hz)")
    for fam, c in d["components"].items():
        table.add_row(fam, c["part"], f"{c['expected_hz']:.2f}", f"{c['measured_hz']:.2f}",
                      str(c["lines_counted"]), f"{c['mean_line_level_db']:.1f}",
                      format_p(c["p_value"]), f"{c['detectable_line_db']:.1f}",
                      "yes" if c["significant"] else "no")
    wide().print(table)


def print_combined(combined) -> None:
    """The text answer of ``spallkit estimate ... --same-defect``: the combined answer,
    then each record's own."""
    out.print(f"[bold]one defect, {len(combined.used)} records:[/bold] {combined.answer}",
              highlight=False)
    table = Table("record", "used", "size class", "extent deg", "90 % interval deg",
                  title="each record alone")
    for i, (name, r) in enumerate(zip(combined.names, combined.records, strict=True)):
        iv = r.extent_interval_rad
        table.add_row(name, "yes" if i in combined.used else "no", r.size_class or "no fault",
                      "-" if r.extent_deg is None else f"{r.extent_deg:.2f}",
                      "-" if iv is None else
                      f"{math.degrees(iv[0]):.1f} to {math.degrees(iv[1]):.1f}")
    wide().print(table)


def print_calibration(result, out_file) -> None:
    """The text answer of ``spallkit calibrate``: parameters, modes, verdict."""
    out.print(result.message + f"; wrote {out_file}", highlight=False, markup=False)
    table = Table("parameter", "unit", "nominal", "calibrated", "std", "verdict",
                  title="assembly")
    for p in result.parameters:
        table.add_row(p.key, p.unit, f"{p.nominal:.4g}", f"{p.value:.4g}",
                      "-" if not p.fitted else f"{p.std:.2g}", p.verdict)
    wide().print(table)
    modes = Table("mode", "channel", "measured Hz", "zeta", "model Hz", "model zeta", "note",
                  title="rigid-body modes (measured: fitted spectrum; model: Eq. 22 mean)")
    for m in result.measured:
        mm = result.model_modes.get(m.label, {})
        modes.add_row(m.label, m.channel,
                      f"{m.frequency_hz:.1f} +- {m.frequency_std_hz:.1f}" if m.visible
                      else "-", f"{m.damping_ratio:.4f}" if m.visible else "-",
                      f"{mm.get('frequency_hz', float('nan')):.1f}",
                      f"{mm.get('damping_ratio', float('nan')):.4f}",
                      "" if m.visible else m.note)
    wide().print(modes)
    path = result.case.transfer_path
    if path is not None:
        housing = Table("housing mode", "frequency Hz", "zeta", "gain",
                        title="transfer path (the housing between the bearing and the sensor)")
        for k, (f, z, g) in enumerate(zip(path.frequency_hz, path.damping_ratio, path.gain,
                                          strict=True)):
            sf = path.frequency_hz_std[k] if path.frequency_hz_std else float("nan")
            sz = path.damping_ratio_std[k] if path.damping_ratio_std else float("nan")
            sg = path.gain_std[k] if path.gain_std else float("nan")
            housing.add_row(str(k + 1), f"{f:.1f} +- {sf:.1f}", f"{z:.4f} +- {sz:.4f}",
                            f"{g:.3g} +- {sg:.2g}")
        wide().print(housing)
    out.print("identifiability: " + result.verdict, highlight=False, markup=False)


def print_fleet(machines, limit_mm: float | None, rows: int = 15) -> None:
    import pandas as pd

    def num(v, fmt: str) -> str:
        return "" if pd.isna(v) else fmt.format(v)

    def day(v) -> str:
        return "" if pd.isna(v) else str(v)[:10]

    table = Table("#", "machine", "race", "status", "latest mm", "growth mm/day", "90 %",
                  *(("limit date", "90 %") if limit_mm is not None else ()),
                  title=f"most urgent machines (of {len(machines)})", title_justify="left")
    for r in machines.head(rows).itertuples(index=False):
        cells = [str(r.urgency), r.machine, getattr(r, "race", "") or "", r.status,
                 num(r.latest_extent_mm, "{:.2f}"),
                 num(r.growth_mm_per_day, "{:.3f}"),
                 "" if pd.isna(r.growth_mm_per_day_low) else
                 f"{num(r.growth_mm_per_day_low, '{:.3f}')} to "
                 f"{num(r.growth_mm_per_day_high, '{:.3f}')}"]
        if limit_mm is not None:
            lo, hi = day(r.limit_date_low), day(r.limit_date_high)
            cells += [day(r.limit_date),
                      f"{lo or '?'} to {hi or 'later'}" if lo or day(r.limit_date) else ""]
        table.add_row(*cells)
    wide().print(table)
