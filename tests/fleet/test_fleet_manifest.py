"""Fleet manifests: CSV and TOML-with-globs, every bad row reported at once, one line each."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from spallkit.casefile import paper_case_text
from spallkit.fleet.manifest import ManifestError, load_manifest, timestamp_from_name

HEADER = "path,machine,timestamp,case,channel,calibration,sample_rate_hz\n"


@pytest.fixture
def folder(tmp_path) -> Path:
    (tmp_path / "cases").mkdir()
    (tmp_path / "cases" / "pump.toml").write_text(paper_case_text(), encoding="utf-8")
    (tmp_path / "data").mkdir()
    for name in ("a.csv", "b.csv", "c.csv"):
        (tmp_path / "data" / name).write_text("t,ay\n0,1\n1,2\n", encoding="utf-8")
    return tmp_path


def problems(path: Path) -> list[str]:
    with pytest.raises(ManifestError) as info:
        load_manifest(path)
    lines = str(info.value).splitlines()  # the message is the lines, nothing else
    assert lines[:len(info.value.problems)] == info.value.problems
    return lines


def test_good_csv_resolves_paths_relative_to_the_manifest(folder, monkeypatch):
    path = folder / "fleet.csv"
    path.write_text(HEADER
                    + "data/a.csv,pump-1,2024-03-01T08:00:00,cases/pump.toml,ay=ay,9.81,\n"
                    + "\n"  # a blank line is no row
                    + "data/b.csv,pump-1,2024-03-08,cases/pump.toml,,,1000\n", encoding="utf-8")
    monkeypatch.chdir(folder / "data")  # relative to the manifest, not to the working dir
    m = load_manifest(Path("..") / "fleet.csv")
    a, b = m.records
    assert a.path == (folder / "data" / "a.csv").resolve() and a.row == 1 and b.row == 2
    assert (a.channel, a.calibration, a.sample_rate_hz) == ("ay=ay", 9.81, None)
    assert (b.channel, b.calibration, b.sample_rate_hz) == (None, 1.0, 1000.0)
    assert b.timestamp_iso == "2024-03-08T00:00:00"
    assert a.case is b.case and a.case.text == paper_case_text()  # read once
    assert m.machines == ("pump-1",)


def test_every_bad_row_is_one_line_naming_row_and_column(folder):
    path = folder / "fleet.csv"
    path.write_text(HEADER
                    + "data/a.csv,pump-1,2024-03-01,cases/pump.toml,,,\n"  # good
                    + "data/nope.csv,pump-1,2024-13-01,cases/pump.toml,,,\n"  # two problems
                    + "data/b.csv,,2024-03-02,cases/missing.toml,bx=1,0,\n"  # four
                    + "data/c.csv,pump-1,2024-03-03,cases/pump.toml,,g,-5\n"  # two
                    + "data/a.csv,pump-2,2024-03-04,cases/pump.toml,,,\n", encoding="utf-8")
    lines = problems(path)
    assert lines == [
        "fleet.csv row 2 (line 3), column path: no such file data/nope.csv",
        "fleet.csv row 2 (line 3), column timestamp: '2024-13-01' is not an ISO 8601 date or "
        "date-time (month must be in 1..12); write e.g. 2024-03-01T08:00:00",
        "fleet.csv row 3 (line 4), column machine: empty; name the machine the recording "
        "belongs to",
        "fleet.csv row 3 (line 4), column case: no such case file cases/missing.toml",
        "fleet.csv row 3 (line 4), column channel: 'bx=1': map to 'ax' or 'ay' (or 't' for "
        "the time column), e.g. ay=NAME",
        "fleet.csv row 3 (line 4), column calibration: 0 is no factor; give (m/s^2) per file "
        "unit, e.g. 9.81 for g, or leave it empty for 1",
        "fleet.csv row 4 (line 5), column calibration: 'g' is not a number",
        "fleet.csv row 4 (line 5), column sample_rate_hz: -5 must be > 0 Hz, or empty when "
        "the file has a time column or a rate",
        "fleet.csv row 5 (line 6), column path: the same recording as fleet.csv row 1 (line 2)"
        "; list each recording once",
    ]


@pytest.mark.parametrize("text,needle", [
    ("path,machine,timestamp,case,calibraton\n", "fleet.csv line 1: unknown column "
     "'calibraton'; did you mean 'calibration'?; known columns: path, machine, timestamp, "
     "case, channel, calibration, sample_rate_hz"),
    ("path,machine,case\n", "fleet.csv line 1: missing column timestamp; the required "
     "columns are path,machine,timestamp,case"),
    ("", "the manifest is empty; its first line names the columns"),
    ("path,machine,timestamp,case\n", "the manifest has a header but no rows"),
])
def test_header_problems(folder, text, needle):
    path = folder / "fleet.csv"
    path.write_text(text, encoding="utf-8")
    assert any(needle in line for line in problems(path))


def test_a_bad_case_file_names_its_own_problem(folder):
    bad = paper_case_text().replace("n_balls = 9", "n_balls = 2")
    (folder / "cases" / "bad.toml").write_text(bad, encoding="utf-8")
    path = folder / "fleet.csv"
    path.write_text(HEADER + "data/a.csv,m,2024-03-01,cases/bad.toml,,,\n"
                    + "data/b.csv,m,2024-03-02,cases/bad.toml,,,\n", encoding="utf-8")
    lines = problems(path)
    assert len(lines) == 2 and all("column case: cases/bad.toml: [bearing] n_balls = 2" in ln
                                   for ln in lines)


def test_duplicate_times_and_mixed_time_zones(folder):
    path = folder / "fleet.csv"
    path.write_text(HEADER + "data/a.csv,m,2024-03-01T08:00:00,cases/pump.toml,,,\n"
                    + "data/b.csv,m,2024-03-01T08:00:00,cases/pump.toml,,,\n"
                    + "data/c.csv,n,2024-03-01T08:00:00+01:00,cases/pump.toml,,,\n",
                    encoding="utf-8")
    a, b = problems(path)
    assert "row 2 (line 3), column timestamp: machine 'm' has another recording at " \
           "2024-03-01T08:00:00 (fleet.csv row 1 (line 2))" in a
    assert "row 3 (line 4), column timestamp: '2024-03-01T08:00:00+01:00' has a time zone" in b


def _npz(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, ay=np.zeros(4), sample_rate_hz=[1000.0])


def test_toml_globs_take_timestamps_from_file_names(folder):
    for name in ("fan-1_2024-03-01T08-30.npz", "fan-1_2024-03-08T08-30-15.npz",
                 "fan-1_20240315T0830.npz"):
        _npz(folder / "data" / "fan-1" / name)
    _npz(folder / "data" / "fan-2" / "rec-0001-day-12.npz")
    path = folder / "fleet.toml"
    path.write_text('[defaults]\ncase = "cases/pump.toml"\ncalibration = 9.81\n\n'
                    '[[recordings]]\nmachine = "fan-1"\nglob = "data/fan-1/*.npz"\n\n'
                    '[[recordings]]\nmachine = "fan-2"\nglob = "data/fan-2/*.npz"\n'
                    'calibration = 1.0\n'
                    'timestamp_regex = "day-(?P<timestamp>\\\\d+)"\n\n'
                    '[[recordings]]\nmachine = "pump-3"\npath = "data/a.csv"\n'
                    'timestamp = 2024-03-01T08:00:00\n', encoding="utf-8")
    with pytest.raises(ManifestError, match=r"fleet.toml \[\[recordings\]\] 2 "
                       r"\(rec-0001-day-12.npz\), column timestamp: no ISO 8601 date"):
        load_manifest(path)
    os.rename(folder / "data" / "fan-2" / "rec-0001-day-12.npz",
              folder / "data" / "fan-2" / "rec-0001-day-20240312.npz")
    m = load_manifest(path)
    stamps = [(r.machine, r.timestamp_iso, r.calibration) for r in m.records]
    assert stamps == [("fan-1", "2024-03-01T08:30:00", 9.81),
                      ("fan-1", "2024-03-08T08:30:15", 9.81),
                      ("fan-1", "2024-03-15T08:30:00", 9.81),
                      ("fan-2", "2024-03-12T00:00:00", 1.0),
                      ("pump-3", "2024-03-01T08:00:00", 9.81)]


def test_relative_toml_globs_from_another_folder(folder, monkeypatch):
    """Issue 22, cause 2: a manifest named by a relative path from another folder (as
    `spallkit fleet examples/fleet.toml` from the repository root) finds its globbed files,
    and the globs' paths are not joined to the manifest's folder twice."""
    _npz(folder / "sub" / "data" / "fan-1" / "fan-1_2024-03-01T08-30.npz")
    _npz(folder / "sub" / "data" / "fan-1" / "fan-1_2024-03-08T08-30.npz")
    for name, day in (("a.csv", "2024-03-01"), ("b.csv", "2024-03-02"), ("c.csv", "2024-03-03")):
        os.rename(folder / "data" / name, folder / "data" / f"{day}.csv")
    (folder / "sub" / "fleet.toml").write_text(
        '[[recordings]]\nmachine = "fan-1"\nglob = "data/fan-1/*.npz"\n'
        'case = "../cases/pump.toml"\n\n'
        '[[recordings]]\nmachine = "fan-2"\nglob = "../data/*.csv"\n'
        'case = "../cases/pump.toml"\n', encoding="utf-8")
    monkeypatch.chdir(folder)
    m = load_manifest(Path("sub") / "fleet.toml")
    assert [r.path for r in m.records] == [
        (folder / "sub" / "data" / "fan-1" / "fan-1_2024-03-01T08-30.npz").resolve(),
        (folder / "sub" / "data" / "fan-1" / "fan-1_2024-03-08T08-30.npz").resolve(),
        *((folder / "data" / f"2024-03-0{d}.csv").resolve() for d in (1, 2, 3))]
    monkeypatch.chdir(folder / "data")
    assert [r.path for r in load_manifest(Path("..") / "sub" / "fleet.toml").records] == [
        r.path for r in m.records]


def test_toml_entry_problems_are_all_listed(folder):
    path = folder / "fleet.toml"
    path.write_text('[[recordings]]\nmachine = "a"\nglob = "data/none/*.npz"\n'
                    'case = "cases/pump.toml"\n\n'
                    '[[recordings]]\nmachine = "b"\npath = "data/a.csv"\nglob = "x"\n\n'
                    '[[recordings]]\nmachine = "c"\nglobb = "data/*.csv"\n', encoding="utf-8")
    lines = problems(path)
    assert lines == [
        "fleet.toml [[recordings]] 1: column glob: 'data/none/*.npz' matches no file",
        "fleet.toml [[recordings]] 2: give either path (one file, with timestamp) or glob "
        "(files whose names carry their timestamps)",
        "fleet.toml [[recordings]] 3: unknown column 'globb'; did you mean 'glob'?; known "
        "columns: machine, path, glob, timestamp, timestamp_regex, case, channel, "
        "calibration, sample_rate_hz",
        "fleet.toml [[recordings]] 3: give either path (one file, with timestamp) or glob "
        "(files whose names carry their timestamps)",
    ]


def test_not_a_manifest(folder):
    assert problems(folder / "nope.csv") == [f"{folder / 'nope.csv'}: no such manifest file"]
    (folder / "m.json").write_text("{}")
    assert "a manifest is .csv or .toml" in problems(folder / "m.json")[0]


def test_many_bad_rows_are_capped(folder):
    path = folder / "fleet.csv"
    path.write_text(HEADER + "".join(f"x{i}.csv,m,2024-03-01,cases/pump.toml,,,\n"
                                     for i in range(80)), encoding="utf-8")
    lines = problems(path)
    assert len(lines) == 51 and lines[-1] == "... and 30 more problems"


def test_timestamp_forms_in_names():
    assert timestamp_from_name("x_2024-03-01_08-30.wav").isoformat() == "2024-03-01T08:30:00"
    assert timestamp_from_name("20240301.npz").isoformat() == "2024-03-01T00:00:00"
    with pytest.raises(ValueError, match="no ISO 8601 date"):
        timestamp_from_name("rec-12.npz")


def test_the_example_manifest_reads_the_benchmark_fleet(tmp_path):
    from spallkit.testing.fleet_records import MachineSpec, write_fleet

    example = Path(__file__).resolve().parents[2] / "examples" / "fleet.toml"
    (tmp_path / "examples").mkdir()
    (tmp_path / "examples" / "fleet.toml").write_text(example.read_text(encoding="utf-8"))
    names = ["pump-01", "pump-02", "fan-03", "fan-04", "motor-05", "motor-06"]
    write_fleet(tmp_path / "bench-fleet" / "fleet", [MachineSpec(n, None) for n in names],
                days=[0.0, 8.0], duration_s=0.05)
    m = load_manifest(tmp_path / "examples" / "fleet.toml")
    assert m.machines == tuple(names) and len(m.records) == 12
    csv = load_manifest(tmp_path / "bench-fleet" / "fleet" / "fleet.csv")
    assert [r.path for r in csv.records] == [r.path for r in m.records]
    assert [r.timestamp for r in csv.records] == [r.timestamp for r in m.records]


def test_public_api_and_light_imports():
    import subprocess
    import sys

    import spallkit
    from spallkit.fleet import run_fleet, trend

    assert spallkit.run_fleet is run_fleet and spallkit.trend is trend
    # validating a manifest or reading results must not pay for Dask or the terminal UI
    code = ("import sys, spallkit.fleet; print(sorted(m for m in "
            "('dask', 'distributed', 'rich', 'typer', 'statsmodels') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert out.stdout.strip() == "[]"
