"""Fleets on dask.distributed: tables, a failing record, a killed worker, resume after an
interruption, 1 and 2 workers bit-identical, the command line (errors, Ctrl-C)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spallkit.fleet import TIMING_COLUMNS, FleetError, ManifestError, run_fleet
from spallkit.fleet.store import FORMAT, StoreFormatError
from spallkit.testing.fleet_records import MachineSpec, linear, write_fleet

pytestmark = pytest.mark.timeout(600)

SRC = str(Path(__file__).resolve().parents[2] / "src")
#: 12 deg + 0.5 deg/day, 0.5 s records; mm per degree of the paper's outer raceway
RATE_DEG_PER_DAY, MM_PER_DEG = 0.5, (19.66 + 3.97) * np.pi / 180.0
DAYS = [0.0, 7.0, 14.0, 21.0]


@pytest.fixture(scope="module")
def fleet(tmp_path_factory) -> Path:
    """Two machines (a growing spall, a healthy one) and an unreadable recording."""
    folder = tmp_path_factory.mktemp("fleet")
    write_fleet(folder, [MachineSpec("pump-1", linear(12.0, RATE_DEG_PER_DAY)),
                         MachineSpec("fan-2", None, noise="pink", shaft_speed_hz=25.0)],
                days=DAYS, duration_s=0.5)
    (folder / "data" / "broken.csv").write_text("t,ay\n0,1\n", encoding="utf-8")
    with (folder / "fleet.csv").open("a", encoding="utf-8") as f:
        f.write("data/broken.csv,fan-2,2025-02-01T08:00:00,cases/fan-2.toml\n")
    return folder


@pytest.fixture(scope="module")
def serial(fleet, tmp_path_factory) -> tuple[Path, pd.DataFrame]:
    """The reference: every record in this process, without Dask."""
    out = tmp_path_factory.mktemp("serial") / "out"
    return out, run_fleet(fleet / "fleet.csv", out_dir=out, scheduler="synchronous",
                          limit_mm=9.0)


@pytest.fixture(scope="module")
def cluster():
    """One real two-process cluster shared by the tests that pass its address."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as c:
        yield c


def assert_bit_identical(a: pd.DataFrame, b: pd.DataFrame) -> None:
    """Every column but the timing ones, bit for bit."""
    a, b = a.drop(columns=list(TIMING_COLUMNS)), b.drop(columns=list(TIMING_COLUMNS))
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    for name in a.columns:
        if a[name].dtype.kind == "f":
            assert a[name].to_numpy().tobytes() == b[name].to_numpy().tobytes(), name


def test_tables_trend_and_a_failing_record(serial):
    out, df = serial
    assert len(df) == 9 and list(df["machine"].unique()) == ["fan-2", "pump-1"]
    broken = df[df["path"].str.endswith("broken.csv")].iloc[0]
    assert broken["status"] == "bad_input" and "fewer than two samples" in broken["message"]
    assert pd.isna(broken["extent_mm"])
    pump = df[df["machine"] == "pump-1"]
    assert (pump["status"] == "ok").all() and pump["fault_detected"].all()
    truth_mm = (12.0 + RATE_DEG_PER_DAY * np.array(DAYS)) * MM_PER_DEG
    assert np.abs(pump["extent_mm"].to_numpy() - truth_mm).max() < 1.0
    assert ((pump["extent_mm_low"] < pump["extent_mm"])
            & (pump["extent_mm"] < pump["extent_mm_high"])).all()
    assert (pump["fault_frequency_hz"] > 60).all() and (pump["cpu_s"] > 0).all()
    # race-neutral names (issue 21): the measured fault line near the expected one, the race
    assert not [c for c in df.columns if "bpfo" in c]
    assert np.allclose(pump["fault_frequency_hz"], pump["expected_fault_frequency_hz"],
                       rtol=0.02)
    assert (pump["race"] == "outer").all() and (df.loc[df["machine"] == "fan-2", "race"]
                                                == "").all()
    fan = df[(df["machine"] == "fan-2") & (df["status"] == "ok")]
    assert len(fan) == 4 and not fan["fault_detected"].any() and fan["extent_mm"].isna().all()
    machines = pd.read_parquet(out / "machines.parquet")
    assert list(machines["machine"]) == ["pump-1", "fan-2"]  # the urgent one first
    assert list(machines["race"]) == ["outer", ""]
    m = machines.set_index("machine")
    assert m.loc["fan-2", "status"] == "healthy" and m.loc["fan-2", "n_failed"] == 1
    assert pd.isna(m.loc["fan-2", "growth_mm_per_day"])  # no trend without a fault
    rate = m.loc["pump-1", "growth_mm_per_day"]
    assert rate == pytest.approx(RATE_DEG_PER_DAY * MM_PER_DEG, rel=0.15)
    assert m.loc["pump-1", "growth_mm_per_day_low"] < rate < m.loc[
        "pump-1", "growth_mm_per_day_high"]
    assert m.loc["pump-1", "status"] in ("growing", "limit reached")
    first = pd.Timestamp(m.loc["pump-1", "first_timestamp"])
    truth = first + pd.Timedelta(days=(9.0 / MM_PER_DEG - 12.0) / RATE_DEG_PER_DAY)
    assert abs(pd.Timestamp(m.loc["pump-1", "limit_date"]) - truth) < pd.Timedelta(days=2)
    # the CSVs hold the same tables; the folder holds what the docs say
    csv = pd.read_csv(out / "results.csv")
    assert np.array_equal(csv["extent_mm"].to_numpy(), df["extent_mm"].to_numpy(float),
                          equal_nan=True)
    assert sorted(p.name for p in out.iterdir()) == [
        "fleet.json", "machines.csv", "machines.parquet", "records", "report.html",
        "results.csv", "results.parquet"]
    assert len(list((out / "records").glob("*.json"))) == 9
    assert_bit_identical(pd.read_parquet(out / "results.parquet"), df)


def test_worker_killed_mid_batch(cluster, fleet, serial, tmp_path):
    from dask.distributed import Client

    with Client(cluster.scheduler_address) as client:
        victim = sorted(client.run(os.getpid).values())[0]
        killed = []

        def kill_one(state):
            # after the first saved record both workers are busy with the next ones
            if state.computed == 1 and not killed:
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)

        df = run_fleet(fleet / "fleet.csv", out_dir=tmp_path / "out", limit_mm=9.0,
                       scheduler=cluster.scheduler_address, progress=kill_one)
        assert killed
        client.wait_for_workers(2, timeout=60)  # the nanny restarts it
        assert victim not in client.run(os.getpid).values()
    assert (df["status"] != "worker_died").all()
    assert_bit_identical(df, serial[1])


class _Stop(Exception):
    pass


def test_interrupted_run_resumes_to_the_same_results(cluster, fleet, serial, tmp_path):
    address = cluster.scheduler_address
    out = tmp_path / "out"

    def stop_after_three(state):
        if state.computed == 3:
            raise _Stop

    with pytest.raises(_Stop):
        run_fleet(fleet / "fleet.csv", out_dir=out, scheduler=address, progress=stop_after_three)
    assert len(list((out / "records").glob("*.json"))) == 3
    assert not (out / "results.parquet").exists()
    with pytest.raises(FleetError, match="already holds a fleet run; pass --resume"):
        run_fleet(fleet / "fleet.csv", out_dir=out, scheduler=address)
    states = []
    df = run_fleet(fleet / "fleet.csv", out_dir=out, scheduler=address, resume=True,
                   limit_mm=9.0, progress=states.append)
    assert states[0].done == 3 and states[-1].computed == 6 and states[-1].done == 9
    assert_bit_identical(df, serial[1])
    for name in ("machines.parquet", "report.html"):
        assert (out / name).read_bytes() == (serial[0] / name).read_bytes(), name
    # a resume with nothing missing starts no cluster and computes nothing
    states.clear()
    again = run_fleet(fleet / "fleet.csv", out_dir=out, resume=True, limit_mm=9.0,
                      scheduler="tcp://127.0.0.1:1", progress=states.append)
    assert states == [type(states[0])(9, 9, 0, 0, None)]
    assert_bit_identical(again, serial[1])


def test_new_rows_and_relabelled_rows_cost_nothing_but_the_new(fleet, serial, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(serial[0], out)
    manifest = tmp_path / "fleet.csv"
    lines = (fleet / "fleet.csv").read_text().splitlines()
    # relabel the healthy machine, and add one record of the pump (a copy under a new name)
    lines = [ln.replace(",fan-2,", ",fan-2b,") for ln in lines]
    lines = [ln.replace("data/", f"{fleet}/data/").replace("cases/", f"{fleet}/cases/")
             for ln in lines]
    src = next((fleet / "data" / "pump-1").glob("*.npz"))
    shutil.copy(src, tmp_path / "extra.npz")
    lines.append(f"extra.npz,pump-1,2025-02-03T08:00:00,{fleet}/cases/pump-1.toml")
    manifest.write_text("\n".join(lines) + "\n")
    states = []
    df = run_fleet(manifest, out_dir=out, resume=True, scheduler="synchronous",
                   progress=states.append)
    assert states[-1].computed == 1 and len(df) == 10
    assert set(df["machine"]) == {"fan-2b", "pump-1"}


def _cli(*args: str, **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "spallkit", *args], capture_output=True,
                          text=True, env=env, timeout=300, **kw)


def test_cli_workers_1_and_2_are_bit_identical(fleet, serial, tmp_path):
    for n in (1, 2):
        r = _cli("fleet", str(fleet / "fleet.csv"), "--out", str(tmp_path / f"w{n}"),
                 "--workers", str(n), "--limit-mm", "9")
        assert r.returncode == 0, r.stderr
        assert "9 records (1 failed), 9 computed" in r.stdout and "pump-1" in r.stdout
        assert_bit_identical(pd.read_parquet(tmp_path / f"w{n}" / "results.parquet"),
                             serial[1])


def test_cli_ctrl_c_exits_130_with_one_line_and_resume_finishes(fleet, serial, tmp_path):
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
    # a terminal's Ctrl-C: SIGINT to the whole process group (the workers too)
    proc = subprocess.Popen(
        [sys.executable, "-m", "spallkit", "fleet", str(fleet / "fleet.csv"), "--out",
         str(out), "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=env, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 240
    while not any((out / "records").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert stderr.count("\n") == 1 and stderr.startswith("interrupted; "), stderr
    assert f"records are saved in {out}; rerun the same command with --resume" in stderr
    saved = len(list((out / "records").glob("*.json")))
    assert 1 <= saved < 9
    r = _cli("fleet", str(fleet / "fleet.csv"), "--out", str(out), "--resume", "--workers",
             "1", "--limit-mm", "9")
    assert r.returncode == 0, r.stderr
    assert f"{9 - saved} computed" in r.stdout
    assert_bit_identical(pd.read_parquet(out / "results.parquet"), serial[1])


def test_cli_bad_manifest_lists_every_bad_row_and_starts_nothing(fleet, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("path,machine,timestamp,case\n"
                   f"{fleet}/data/broken.csv,m,2025-01-01,{fleet}/cases/fan-2.toml\n"
                   f"{fleet}/nope.npz,m,2025-01-02,{fleet}/cases/fan-2.toml\n"
                   f"{fleet}/data/broken.csv,m,yesterday,{fleet}/cases/fan-2.toml\n")
    r = _cli("fleet", str(bad), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 2 and all(ln.startswith("error: bad.csv row ") for ln in lines)
    assert "row 2 (line 3), column path: no such file" in lines[0]
    assert "row 3 (line 4), column timestamp: 'yesterday' is not an ISO 8601" in lines[1]
    assert not (tmp_path / "out").exists()


def test_destinations_are_checked_before_any_work(fleet, tmp_path):
    (tmp_path / "file").write_text("x")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    for out, needle in ((tmp_path / "file", "is a file; give a folder"),
                        (tmp_path / "other", "is not empty and holds no fleet.json")):
        r = _cli("fleet", str(fleet / "fleet.csv"), "--out", str(out), "--workers", "1")
        assert r.returncode == 2 and r.stderr.count("\n") == 1
        assert r.stderr.startswith("error: --out ") and needle in r.stderr
    assert sorted(p.name for p in (tmp_path / "other").iterdir()) == ["notes.txt"]
    r = _cli("fleet", str(fleet / "fleet.csv"), "--out", str(tmp_path / "x"), "--limit-mm",
             "-1")
    assert r.returncode == 2 and "--limit-mm -1: give a positive size in mm" in r.stderr
    assert not (tmp_path / "x").exists()
    with pytest.raises(ManifestError):
        run_fleet(tmp_path / "none.csv", out_dir=tmp_path / "y")
    assert not (tmp_path / "y").exists()


def _older(serial_out: Path, dest: Path, version: int) -> Path:
    """A copy of a finished run, as an older spallkit would have left it."""
    import json

    shutil.copytree(serial_out, dest)
    meta = json.loads((dest / "fleet.json").read_text())
    (dest / "fleet.json").write_text(json.dumps({**meta, "format": version}))
    return dest


@pytest.mark.parametrize("version", [1, 2])
def test_an_older_results_store_is_refused_and_force_starts_it_over(fleet, serial, tmp_path,
                                                                    version):
    """Issue 21: the results' columns were renamed (format 3); a store of format 1 or 2
    is refused in one line, resumed or not, before any work, and left as it was;
    --force starts it over and gives the same results as a new folder."""
    out = _older(serial[0], tmp_path / "out", version)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    want = (f"results store {out} was written by an older spallkit (format {version}, this "
            f"one writes {FORMAT}); write to a new folder, or rerun with --force to start it "
            "over")
    for resume in (False, True):
        with pytest.raises(StoreFormatError) as info:
            run_fleet(fleet / "fleet.csv", out_dir=out, scheduler="synchronous",
                      resume=resume)
        assert str(info.value) == want
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    with pytest.raises(FleetError, match="--resume continues the run in --out and --force "
                       "starts it over; pass one of them"):
        run_fleet(fleet / "fleet.csv", out_dir=out, scheduler="synchronous", resume=True,
                  force=True)
    (out / "records" / "stale.json").write_text("{}")  # an older record: must not survive
    states = []
    df = run_fleet(fleet / "fleet.csv", out_dir=out, scheduler="synchronous", force=True,
                   limit_mm=9.0, progress=states.append)
    assert states[-1].computed == 9
    assert_bit_identical(df, serial[1])
    assert len(list((out / "records").glob("*.json"))) == 9
    for name in ("machines.parquet", "report.html"):
        assert (out / name).read_bytes() == (serial[0] / name).read_bytes(), name
    # now of this format: resumed with nothing to compute
    states.clear()
    run_fleet(fleet / "fleet.csv", out_dir=out, scheduler="synchronous", resume=True,
              progress=states.append)
    assert states[-1].computed == 0


def test_force_restarts_a_current_run_but_never_a_folder_it_did_not_write(fleet, serial,
                                                                         tmp_path):
    out = tmp_path / "out"
    shutil.copytree(serial[0], out)
    with pytest.raises(FleetError, match="already holds a fleet run; pass --resume"):
        run_fleet(fleet / "fleet.csv", out_dir=out, scheduler="synchronous")
    states = []
    run_fleet(fleet / "fleet.csv", out_dir=out, scheduler="synchronous", force=True,
              progress=states.append)
    assert states[-1].computed == 9
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(FleetError, match="is not empty and holds no fleet.json"):
        run_fleet(fleet / "fleet.csv", out_dir=other, scheduler="synchronous", force=True)
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]


def test_cli_older_store_is_one_error_line(fleet, serial, tmp_path):
    out = _older(serial[0], tmp_path / "out", 2)
    for extra in ((), ("--resume",)):
        r = _cli("fleet", str(fleet / "fleet.csv"), "--out", str(out), "--workers", "1",
                 *extra)
        assert r.returncode == 2 and r.stdout == "" and r.stderr.count("\n") == 1, r.stderr
        assert r.stderr.startswith(f"error: results store {out} was written by an older "
                                   "spallkit (format 2, ")
        assert r.stderr.rstrip().endswith("rerun with --force to start it over")


def test_an_inner_race_spall_is_named_by_its_race_and_never_healthy(tmp_path):
    """A machine with a growing inner-race spall (spallkit's own simulation, the defect
    turning with the shaft): every record carries the race "inner" and is sized on the
    inner raceway; the machine's trend is its inner race's, it is not "healthy", and no
    fleet message calls its fault an outer-race one."""
    write_fleet(tmp_path / "f", [MachineSpec("gear-1", linear(30.0, 1.0), race="inner")],
                days=DAYS, duration_s=0.5)
    df = run_fleet(tmp_path / "f" / "fleet.csv", out_dir=tmp_path / "out",
                   scheduler="synchronous")
    assert (df["status"] == "ok").all() and (df["race"] == "inner").all()
    assert (df["fault_type"] == "inner race").all()
    machines = pd.read_parquet(tmp_path / "out" / "machines.parquet")
    (row,) = machines.to_dict("records")
    assert row["status"] != "healthy" and "outer" not in row["message"]
    assert row["race"] == "inner" and df["extent_mm"].notna().sum() >= len(df) // 2
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert "outer-race" not in page.split("<h2>")[0]  # the overview
