"""The fleet manifest: which recordings, of which machine, taken when, sized with which case.

Two formats, with the same column names.

**CSV**, one row per recording (optional columns may be left out or left empty)::

    path,machine,timestamp,case,channel,calibration,sample_rate_hz
    data/pump-01/2024-03-01.csv,pump-01,2024-03-01T08:00:00,cases/pump-01.toml,,9.81,
    data/pump-01/2024-03-08.wav,pump-01,2024-03-08T08:00:00,cases/pump-01.toml,ay=2,,

**TOML**, one ``[[recordings]]`` table per machine (or per single file), with ``glob``
instead of ``path``; each matched file's name carries its timestamp (ISO 8601, such as
``2024-03-01``, ``2024-03-01T08-00`` or ``20240301T0800``; ``timestamp_regex`` with a group
``timestamp`` picks it from other names). ``[defaults]`` applies to every entry::

    [defaults]
    case = "cases/paper.toml"

    [[recordings]]
    machine = "pump-01"
    glob = "data/pump-01/*.npz"
    calibration = 9.81

Relative paths, globs and case files are relative to the manifest's folder. The channel,
calibration and sample rate are read as ``spallkit estimate`` reads ``--channel``,
``--calibration`` and ``--sample-rate``. :func:`load_manifest` checks everything a row can
get wrong without reading the recordings (columns, files, timestamps, case files,
duplicates) and reports every bad row at once, one line each.
"""

from __future__ import annotations

import csv
import difflib
import glob as globlib
import math
import re
import tomllib
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ..casefile import case_hash, parse_case
from ..errors import SignalError, SpallkitError
from ..io import parse_channel_map
from ..io.formats import SUFFIXES
from ..io.source import check_recording_path

REQUIRED = ("path", "machine", "timestamp", "case")
OPTIONAL = ("channel", "calibration", "sample_rate_hz")
COLUMNS = REQUIRED + OPTIONAL
#: at most this many problems are listed; the rest are counted
MAX_PROBLEMS = 50

# An ISO 8601 date, optionally with a time, as it can appear in a file name: extended
# (2024-03-01T08:00) or basic (20240301T0800) form, with '-' or '_' allowed in the time
# because ':' is not allowed in Windows file names.
_NAME_TIMESTAMP = re.compile(
    r"(?P<date>\d{4}-\d{2}-\d{2}|\d{8})"
    r"(?:[T_ ](?P<time>\d{2}[:\-_]?\d{2}(?:[:\-_]?\d{2})?))?")


class FleetError(SpallkitError, ValueError):
    """A fleet run cannot start: its manifest, its output folder or an option (one line)."""


class ManifestError(FleetError):
    """Bad rows in a manifest; ``problems`` holds one line per bad row (or file problem)."""

    def __init__(self, problems: list[str], total: int | None = None) -> None:
        self.problems = list(problems)
        self.total = len(problems) if total is None else total
        more = self.total - len(self.problems)
        lines = self.problems + ([f"... and {more} more problems"] if more > 0 else [])
        super().__init__("\n".join(lines))


@dataclass(frozen=True)
class CaseText:
    """A case file as read: its path, text and SHA-256 (the worker parses the text)."""

    path: Path
    text: str
    sha256: str


@dataclass(frozen=True)
class FleetRecord:
    """One validated manifest row: absolute paths, a parsed timestamp, SI values."""

    row: int  # 1-based, in manifest order
    where: str  # "fleet.csv row 3 (line 4)", for messages
    path: Path
    machine: str
    timestamp: datetime
    case: CaseText
    channel: str | None = None
    calibration: float = 1.0
    sample_rate_hz: float | None = None
    size_bytes: int = 0
    mtime_ns: int = 0

    @property
    def timestamp_iso(self) -> str:
        return self.timestamp.isoformat()


@dataclass(frozen=True)
class FleetManifest:
    """A validated manifest: its file, its records in manifest order."""

    source: Path
    records: tuple[FleetRecord, ...]
    machines: tuple[str, ...] = field(default=())


class _Bad(Exception):
    """One problem with one column of one row (internal)."""

    def __init__(self, column: str, text: str) -> None:
        super().__init__(f"column {column}: {text}")


def parse_timestamp(text: str) -> datetime:
    """An ISO 8601 date or date-time; with a time zone it is converted to UTC.

    Examples
    --------
    >>> parse_timestamp("2024-03-01T08:00:00+02:00").isoformat()
    '2024-03-01T06:00:00+00:00'
    >>> parse_timestamp("20240301T0800").isoformat()
    '2024-03-01T08:00:00'
    """
    value = datetime.fromisoformat(text.strip())
    if value.tzinfo is not None:
        value = value.astimezone(UTC)
    return value


def timestamp_from_name(name: str, regex: re.Pattern | None = None) -> datetime:
    """The timestamp in a file name (see the module docstring); ValueError if none.

    Examples
    --------
    >>> timestamp_from_name("pump-01_2024-03-01T08-30.csv").isoformat()
    '2024-03-01T08:30:00'
    >>> timestamp_from_name("rec_20240301.npz").isoformat()
    '2024-03-01T00:00:00'
    """
    if regex is not None:
        m = regex.search(name)
        if m is None:
            raise ValueError(f"timestamp_regex {regex.pattern!r} does not match")
        name = m.group("timestamp")
    m = _NAME_TIMESTAMP.search(name)
    if m is None:
        raise ValueError("no ISO 8601 date in the file name")
    date = m.group("date").replace("-", "")
    clock = re.sub(r"[:\-_]", "", m.group("time") or "")
    return parse_timestamp(f"{date}T{clock}" if clock else date)


def load_manifest(path: str | Path) -> FleetManifest:
    """Read and validate a fleet manifest (CSV or TOML, see the module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        ``*.csv`` or ``*.toml``.

    Returns
    -------
    FleetManifest
        Every record with absolute paths, its case file read and validated.

    Raises
    ------
    ManifestError
        With one line per bad row (``problems``), each naming the row and the column, or
        one line for a manifest that cannot be read at all.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from spallkit.casefile import paper_case_text
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "paper.toml").write_text(paper_case_text())
    >>> _ = (d / "a.csv").write_text("t,ay\\n0,1\\n1,2\\n")
    >>> _ = (d / "fleet.csv").write_text(
    ...     "path,machine,timestamp,case\\n"
    ...     "a.csv,pump-1,2024-03-01,paper.toml\\n"
    ...     "b.csv,pump-1,2024-13-01,paper.toml\\n")
    >>> load_manifest(d / "fleet.csv")
    Traceback (most recent call last):
    ...
    spallkit.fleet.manifest.ManifestError: fleet.csv row 2 (line 3), column path: no such file b.csv
    fleet.csv row 2 (line 3), column timestamp: '2024-13-01' is not an ISO 8601 date or date-time (month must be in 1..12); write e.g. 2024-03-01T08:00:00
    """  # noqa: E501
    path = Path(path)
    if not path.is_file():
        raise ManifestError([f"{path}: no such manifest file"])
    suffix = path.suffix.lower()
    if suffix == ".csv":
        rows = _csv_rows(path)
    elif suffix == ".toml":
        rows = _toml_rows(path)
    else:
        raise ManifestError([f"{path}: a manifest is .csv or .toml, not {suffix or 'no suffix'}"])
    return _validate(path, rows)


# --- reading the two formats into (where, {column: text}) rows ------------------------------

def _unknown(name: str, known: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return f"unknown column '{name}'{hint}; known columns: {', '.join(known)}"


def _csv_rows(path: Path) -> list[tuple[str, dict[str, Any], list[str]]]:
    name = path.name
    try:
        text = path.read_text(encoding="utf-8-sig")  # -sig: spreadsheets write a BOM
    except (OSError, UnicodeDecodeError) as exc:
        raise ManifestError([f"{path}: cannot read it as a UTF-8 text file ({exc})"]) from None
    lines = text.splitlines()
    reader = csv.reader(lines)
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise ManifestError([f"{path}: the manifest is empty; its first line names the "
                             f"columns: {','.join(REQUIRED)}"]) from None
    problems = [f"{name} line 1: {_unknown(h, COLUMNS)}" for h in header if h not in COLUMNS]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        problems.append(f"{name} line 1: missing column{'s' if len(missing) > 1 else ''} "
                        f"{', '.join(missing)}; the required columns are {','.join(REQUIRED)}")
    if problems:
        raise ManifestError(problems)
    rows = []
    for values in reader:
        line = reader.line_num
        if not any(v.strip() for v in values):
            continue  # blank lines are not rows
        where = f"{name} row {len(rows) + 1} (line {line})"
        early = []
        if len(values) != len(header):
            early.append(f"{where}: {len(values)} fields, the header has {len(header)}; "
                         "quote fields that contain commas")
        rows.append((where, dict(zip(header, (v.strip() for v in values), strict=False)),
                     early))
    if not rows:
        raise ManifestError([f"{path}: the manifest has a header but no rows"])
    return rows


_TOML_KEYS = ("machine", "path", "glob", "timestamp", "timestamp_regex", "case", "channel",
              "calibration", "sample_rate_hz")


def _toml_rows(path: Path) -> list[tuple[str, dict[str, Any], list[str]]]:
    name = path.name
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ManifestError([f"{path}: not a readable TOML file ({exc})"]) from None
    except RecursionError:  # arrays or tables nested thousands deep
        raise ManifestError([f"{path}: not a readable TOML file (arrays or tables nested "
                             "too deeply)"]) from None
    problems = [f"{name}: unknown table [{k}]; a manifest has [defaults] and [[recordings]]"
                for k in data if k not in ("defaults", "recordings")]
    defaults = data.get("defaults", {})
    entries = data.get("recordings", [])
    if not isinstance(defaults, dict) or not isinstance(entries, list) or not all(
            isinstance(e, dict) for e in entries):
        problems.append(f"{name}: write [defaults] as a table and each [[recordings]] as an "
                        "array-of-tables entry")
        raise ManifestError(problems)
    for key in defaults:
        if key not in _TOML_KEYS:
            problems.append(f"{name} [defaults]: {_unknown(key, _TOML_KEYS)}")
    if not entries:
        problems.append(f"{name}: no [[recordings]] entries")
    rows = []
    for i, entry in enumerate(entries, start=1):
        where = f"{name} [[recordings]] {i}"
        spec = {**defaults, **entry}
        bad = [f"{where}: {_unknown(k, _TOML_KEYS)}" for k in entry if k not in _TOML_KEYS]
        if ("path" in spec) == ("glob" in spec):
            bad.append(f"{where}: give either path (one file, with timestamp) or glob "
                       "(files whose names carry their timestamps)")
        if bad:
            problems += bad
            continue
        if "path" in spec:
            rows.append((where, {k: _text(v) for k, v in spec.items()}, []))
            continue
        rows += _expand_glob(path, where, spec, problems)
    if problems:
        raise ManifestError(problems)
    return rows


def _text(value: Any) -> str:
    if isinstance(value, datetime):  # a TOML date-time literal
        return value.isoformat()
    return str(value)


def _expand_glob(manifest: Path, where: str, spec: dict[str, Any], problems: list[str]):
    pattern = str(spec["glob"])
    full = pattern if Path(pattern).is_absolute() else str(manifest.parent / pattern)
    matches = sorted(p for p in globlib.glob(full, recursive=True) if Path(p).is_file())
    if not matches:
        problems.append(f"{where}: column glob: {pattern!r} matches no file")
        return []
    regex = None
    if "timestamp_regex" in spec:
        try:
            regex = re.compile(str(spec["timestamp_regex"]))
            if "timestamp" not in regex.groupindex:
                raise re.error("it has no group named 'timestamp', e.g. (?P<timestamp>...)")
        except re.error as exc:
            problems.append(f"{where}: column timestamp_regex: {exc}")
            return []
    rows = []
    for match in matches:
        row = {k: _text(v) for k, v in spec.items() if k not in ("glob", "timestamp_regex")}
        # absolute: the row's path is otherwise joined to the manifest's folder again,
        # as a path written in the manifest is
        row["path"] = str(Path(match).resolve())
        try:
            row["timestamp"] = timestamp_from_name(Path(match).name, regex).isoformat()
        except ValueError as exc:
            problems.append(f"{where} ({Path(match).name}), column timestamp: {exc}; name "
                            "the files with their date-time (2024-03-01T08-00) or give "
                            "timestamp_regex")
            continue
        rows.append((f"{where} ({Path(match).name})", row, []))
    return rows


# --- checking the rows -----------------------------------------------------------------------

def _validate(path: Path, rows: list[tuple[str, dict[str, Any], list[str]]]) -> FleetManifest:
    folder = path.parent
    cases: dict[Path, CaseText | str] = {}  # path -> read case, or the problem with it
    problems: list[str] = []
    records: list[FleetRecord] = []
    seen_paths: dict[Path, str] = {}
    seen_times: dict[tuple[str, datetime], str] = {}
    aware: bool | None = None
    for i, (where, row, early) in enumerate(rows, start=1):
        mine: list[str] = list(early)
        values: dict[str, Any] = {}
        for column, check in _CHECKS.items():
            try:
                values[column] = check(row.get(column, "").strip(), folder, cases)
            except _Bad as exc:
                mine.append(f"{where}, {exc}")
        if mine:
            problems += mine
            continue
        rec_path, stamp = values["path"], values["timestamp"]
        if aware is None:
            aware = stamp.tzinfo is not None
        if (stamp.tzinfo is not None) != aware:
            problems.append(f"{where}, column timestamp: {row['timestamp']!r} "
                            f"{'has' if not aware else 'lacks'} a time zone and an earlier "
                            "row does not; give every timestamp a zone, or none")
            continue
        if rec_path in seen_paths:
            problems.append(f"{where}, column path: the same recording as {seen_paths[rec_path]}"
                            "; list each recording once")
            continue
        key = (values["machine"], stamp)
        if key in seen_times:
            problems.append(f"{where}, column timestamp: machine {values['machine']!r} has "
                            f"another recording at {stamp.isoformat()} ({seen_times[key]}); "
                            "a machine's timestamps must differ")
            continue
        seen_paths[rec_path] = seen_times[key] = where
        stat = rec_path.stat()
        records.append(FleetRecord(row=i, where=where, size_bytes=stat.st_size,
                                   mtime_ns=stat.st_mtime_ns, **values))
    if problems:
        raise ManifestError(problems[:MAX_PROBLEMS], total=len(problems))
    machines = tuple(dict.fromkeys(r.machine for r in records))
    return FleetManifest(source=path.resolve(), records=tuple(records), machines=machines)


def _resolve(text: str, folder: Path) -> Path:
    p = Path(text).expanduser()
    p = p if p.is_absolute() else folder / p
    try:
        return p.resolve()
    except (RuntimeError, OSError):  # a symbolic link loop: reading it says so
        return p.absolute()


def _check_path(text: str, folder: Path, _cases) -> Path:
    if not text:
        raise _Bad("path", "empty; give the recording's file")
    given = Path(text).expanduser()
    given = given if given.is_absolute() else folder / given
    try:
        check_recording_path(given)
    except SignalError as exc:
        why = str(exc)
        if why.endswith(": no such file"):
            why = f"no such file {text}"
        raise _Bad("path", why.replace(str(given), text, 1)) from None
    p = _resolve(text, folder)
    if p.suffix.lower() not in SUFFIXES:
        raise _Bad("path", f"{text}: unknown recording format {p.suffix or '(no suffix)'}; "
                   f"use one of {', '.join(SUFFIXES)}")
    return p


def _check_machine(text: str, _folder, _cases) -> str:
    if not text:
        raise _Bad("machine", "empty; name the machine the recording belongs to")
    return text


def _check_timestamp(text: str, _folder, _cases) -> datetime:
    if not text:
        raise _Bad("timestamp", "empty; give the recording's date-time, e.g. "
                   "2024-03-01T08:00:00")
    try:
        return parse_timestamp(text)
    except ValueError as exc:
        why = str(exc)
        why = "" if why.startswith("Invalid isoformat") else f" ({why})"
        raise _Bad("timestamp", f"{text!r} is not an ISO 8601 date or date-time{why}; "
                   "write e.g. 2024-03-01T08:00:00") from None


def _check_case(text: str, folder: Path, cases: dict) -> CaseText:
    if not text:
        raise _Bad("case", "empty; give the machine's case file (calibrated where one "
                   "exists)")
    p = _resolve(text, folder)
    if p not in cases:
        try:
            raw = p.read_text(encoding="utf-8")
            parse_case(tomllib.loads(raw), source=text)  # validated once per file
            cases[p] = CaseText(p, raw, case_hash(raw))
        except FileNotFoundError:
            cases[p] = f"no such case file {text}"
        except (OSError, UnicodeDecodeError) as exc:
            cases[p] = f"{text}: cannot read it ({exc})"
        except tomllib.TOMLDecodeError as exc:
            cases[p] = f"{text}: not valid TOML ({exc})"
        except SpallkitError as exc:
            cases[p] = str(exc)
    found = cases[p]
    if isinstance(found, str):
        raise _Bad("case", found)
    return found


def _check_channel(text: str, _folder, _cases) -> str | None:
    if not text:
        return None
    try:
        parse_channel_map(text)
    except SignalError as exc:
        raise _Bad("channel", str(exc).replace("--channel ", "")) from None
    return text


def _number(column: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise _Bad(column, f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise _Bad(column, f"{text!r} is not finite")
    return value


def _check_calibration(text: str, _folder, _cases) -> float:
    if not text:
        return 1.0
    value = _number("calibration", text)
    if value == 0.0:
        raise _Bad("calibration", "0 is no factor; give (m/s^2) per file unit, e.g. 9.81 "
                   "for g, or leave it empty for 1")
    return value


def _check_rate(text: str, _folder, _cases) -> float | None:
    if not text:
        return None
    value = _number("sample_rate_hz", text)
    if value <= 0.0:
        raise _Bad("sample_rate_hz", f"{text} must be > 0 Hz, or empty when the file has a "
                   "time column or a rate")
    return value


_CHECKS = {"path": _check_path, "machine": _check_machine, "timestamp": _check_timestamp,
           "case": _check_case, "channel": _check_channel,
           "calibration": _check_calibration, "sample_rate_hz": _check_rate}
