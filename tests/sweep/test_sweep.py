"""Sweeps on dask.distributed: validation, labelled results, worker loss, resume, CLI."""

from __future__ import annotations

import json
import os
import signal
import tomllib
from pathlib import Path

import numpy as np
import pytest
import typer
import xarray as xr
from typer.testing import CliRunner

from spallkit import __version__
from spallkit.casefile import case_hash, paper_case_text, parse_case
from spallkit.errors import SpallkitError
from spallkit.model.dynamics import simulate_batch
from spallkit.model.modes import modal_analysis
from spallkit.sweep import (
    SYNCHRONOUS,
    SweepError,
    flatten,
    load_sweep,
    plan_sweep,
    run_sweep,
)
from spallkit.sweep.features import simulation_features

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def cluster():
    """One real two-process cluster shared by the tests that pass its address."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as c:
        yield c


@pytest.fixture
def folder(tmp_path) -> Path:
    (tmp_path / "paper.toml").write_text(paper_case_text(), encoding="utf-8")
    return tmp_path


def write(folder: Path, body: str, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text('base = "paper.toml"\n' + body, encoding="utf-8")
    return path


def case_at(**values):
    """The paper case with ``table.key`` values set, as the sweep builds it."""
    data = tomllib.loads(paper_case_text())
    for key, value in values.items():
        table, name = key.split("__")
        data[table][name] = value
    return parse_case(data)


def test_grid_matches_serial_api(cluster, folder):
    path = write(folder, 'compute = "modes"\ncage_steps = 36\nchunk_size = 4\n[axes]\n'
                 '"defect.extent_deg" = { start = 10.0, stop = 60.0, num = 2 }\n'
                 '"defect.depth_um" = [50.0]\n'
                 '"operating.load_y_N" = [-300.0, -600.0, -1000.0]\n'
                 '"defect.center_deg" = [270.0]\n')
    out = folder / "out"
    ds = run_sweep(path, out_dir=out, scheduler=cluster.scheduler_address)
    assert ds.sizes == {"defect.extent_deg": 2, "defect.depth_um": 1,
                        "operating.load_y_N": 3, "defect.center_deg": 1}
    assert ds["defect.extent_deg"].attrs["units"] == "degree"
    assert ds["operating.load_y_N"].attrs["units"] == "N"
    assert ds["k_xx_N_per_m_mean"].attrs["units"] == "N/m"
    assert ds["modes_x2_f_mean_hz"].attrs["units"] == "Hz"
    for extent in (10.0, 60.0):
        for load in (-300.0, -600.0, -1000.0):
            case = case_at(defect__extent_deg=extent, operating__load_y_N=load)
            want = flatten(modal_analysis(case, cage_steps=36).summary())
            got = ds.sel({"defect.extent_deg": extent, "operating.load_y_N": load}).squeeze()
            assert int(got["status"]) == 0 and str(got["message"].item()) == ""
            for name, value in want.items():
                assert float(got[name]) == value, name  # bit-identical to the serial API
    assert set(want) <= set(ds.data_vars)
    assert {"k_xx_N_per_m_mean", "modes_x1_f_mean_hz", "balls_in_defect_max"} <= set(want)
    raw = (folder / "paper.toml").read_bytes()
    assert ds.attrs["case_sha256"] == case_hash(raw)
    assert ds.attrs["spallkit_version"] == __version__
    assert ds.attrs["sweep_toml"] == path.read_text()
    assert json.loads(ds.attrs["sweep_spec"])["axis_order"][0] == "defect.extent_deg"
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["case_sha256"] == ds.attrs["case_sha256"]
    chunks = sorted((out / "chunks").glob("chunk-*.nc"))
    assert [c.name for c in chunks] == ["chunk-00000.nc", "chunk-00001.nc"]
    with xr.open_dataset(chunks[1]) as chunk:
        assert chunk.attrs["spec_sha256"] == manifest["spec_sha256"]
    xr.testing.assert_identical(xr.load_dataset(out / "sweep.nc"), ds)


def test_no_equilibrium_is_nan_with_status(folder):
    path = write(folder, 'cage_steps = 16\n[axes]\n"defect.extent_deg" = [20.0, 200.0]\n')
    ds = run_sweep(path, out_dir=folder / "out", scheduler=SYNCHRONOUS)
    bad = ds.sel({"defect.extent_deg": 200.0})
    assert int(bad["status"]) == 1 and "equilibrium" in str(bad["message"].item())
    assert np.isnan(float(bad["k_yy_N_per_m_mean"]))
    assert ds["status"].attrs["flag_meanings"].split()[1] == "no_equilibrium"
    assert ds.attrs["n_failed"] == 1
    assert np.isfinite(float(ds.sel({"defect.extent_deg": 20.0})["k_yy_N_per_m_mean"]))


def test_random_simulate_sweep_with_signals(cluster, folder):
    path = write(folder, 'compute = "simulate"\nduration_s = 0.02\nstore_signals = true\n'
                 "[axes]\n"
                 '"defect.extent_deg" = { random = "uniform", low = 5.0, high = 60.0, '
                 "num = 2, seed = 1 }\n"
                 '"operating.load_y_N" = [-300.0, -600.0]\n')
    ds = run_sweep(path, out_dir=folder / "out", scheduler=cluster.scheduler_address)
    assert ds["ax"].dims == ("point", "time_s") and ds.sizes["point"] == 4
    assert ds["defect.extent_deg"].dims == ("point",)
    # grid axes slowest, the random draw fastest: the same two extents at each load
    ext = ds["defect.extent_deg"].values
    assert ext[0] == ext[2] and ext[1] == ext[3] and ext[0] != ext[1]
    assert list(ds["operating.load_y_N"].values) == [-300.0, -300.0, -600.0, -600.0]
    case = case_at(defect__extent_deg=float(ext[3]), operating__load_y_N=-600.0)
    res = simulate_batch([case], duration_s=0.02)[0]
    for name, value in simulation_features(res).items():
        assert float(ds[name][3]) == value, name
    np.testing.assert_array_equal(ds["ay"][3].values, res.sensor_acceleration[:, 1])
    assert (ds["status"].values == 0).all()
    # the draw is reproducible from the seed
    again = plan_sweep(load_sweep(path)).points
    np.testing.assert_array_equal(again[:, 0], ext)


def test_worker_killed_mid_sweep(cluster, folder):
    from dask.distributed import Client

    path = write(folder, "chunk_size = 25\n[axes]\n"
                 '"defect.extent_deg" = { start = 5.0, stop = 100.0, num = 200 }\n')
    with Client(cluster.scheduler_address) as client:
        pids = client.run(os.getpid)
        victim = sorted(pids.values())[0]
        killed = []

        def kill_one(state):
            # After the first saved chunk both workers are busy with the next ones.
            if state.computed_chunks == 1 and not killed:
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)

        ds = run_sweep(path, out_dir=folder / "out", scheduler=cluster.scheduler_address,
                       progress=kill_one)
        assert killed
        client.wait_for_workers(2, timeout=60)  # the nanny restarts it
        assert victim not in client.run(os.getpid).values()
    assert (ds["status"].values == 0).all()
    assert np.isfinite(ds["modes_y2_f_mean_hz"].values).all()
    assert len(list((folder / "out" / "chunks").glob("chunk-*.nc"))) == 8
    serial = run_sweep(path, out_dir=folder / "serial", scheduler=SYNCHRONOUS)
    xr.testing.assert_identical(ds, serial)


class _Stop(Exception):
    pass


def test_interrupted_sweep_resumes_to_the_same_dataset(cluster, folder):
    path = write(folder, "cage_steps = 36\nchunk_size = 2\n[axes]\n"
                 '"defect.extent_deg" = { start = 10.0, stop = 120.0, num = 12 }\n')
    address = cluster.scheduler_address
    full = run_sweep(path, out_dir=folder / "full", scheduler=address)
    out = folder / "out"

    def stop_after_two(state):
        if state.computed_chunks == 2:
            raise _Stop

    with pytest.raises(_Stop):
        run_sweep(path, out_dir=out, scheduler=address, progress=stop_after_two)
    assert len(list((out / "chunks").glob("chunk-*.nc"))) == 2
    assert not (out / "sweep.nc").exists()
    with pytest.raises(SweepError, match="already holds a sweep.*--resume"):
        run_sweep(path, out_dir=out, scheduler=address)
    states = []
    resumed = run_sweep(path, out_dir=out, scheduler=address, resume=True,
                        progress=states.append)
    assert states[0].done_chunks == 2 and states[-1].computed_chunks == 4
    xr.testing.assert_identical(resumed, full)
    # lose one chunk: only that one is recomputed, the others are not rewritten
    chunks = sorted((out / "chunks").glob("chunk-*.nc"))
    mtimes = {c: c.stat().st_mtime_ns for c in chunks}
    chunks[3].unlink()
    states.clear()
    again = run_sweep(path, out_dir=out, scheduler=SYNCHRONOUS, resume=True,
                      progress=states.append)
    assert states[-1].computed_chunks == 1
    assert all(c.stat().st_mtime_ns == t for c, t in mtimes.items() if c != chunks[3])
    xr.testing.assert_identical(again, full)
    # a different sweep, or a changed base case, must not resume into this folder
    other = write(folder, "cage_steps = 36\nchunk_size = 2\n[axes]\n"
                  '"defect.extent_deg" = { start = 10.0, stop = 110.0, num = 12 }\n', "b.toml")
    with pytest.raises(SweepError, match="different sweep"):
        run_sweep(other, out_dir=out, resume=True)
    (folder / "paper.toml").write_text(paper_case_text().replace("seed = 0", "seed = 1"))
    with pytest.raises(SweepError, match="base case file"):
        run_sweep(path, out_dir=out, resume=True)


AXIS = '"defect.extent_deg" = [10.0, 20.0]\n'


@pytest.mark.parametrize("body,needle", [
    ("chunksize = 4\n[axes]\n" + AXIS, "unknown key 'chunksize' (did you mean 'chunk_size'?)"),
    ('[axes]\n"defect.extent" = [10.0]\n', "axis 'defect.extent' is not a numeric case key; "
     "did you mean 'defect.extent_deg'?"),
    ('[axes]\n"defect.extent_deg" = []\n', "axis 'defect.extent_deg' values = []: the list "
     "is empty"),
    ('[axes]\n"defect.extent_deg" = { start = 1.0, stop = 5.0, num = 0 }\n',
     "axis 'defect.extent_deg' num = 0: num = 0 makes an empty axis"),
    ("[axes]\n", "[axes] is empty"),
    ('[axes]\n"defect.extent_deg" = [10.0, 400.0]\n', "axis 'defect.extent_deg' = 400.0: "
     "[defect] extent_deg = 400.0: input should be less than 360; allowed range [0.01, 360)"),
    ('[axes]\n"defect.extent_deg" = { random = "uniform", low = 5.0, high = 400.0, num = 50 }'
     "\n", "axis 'defect.extent_deg' = 3"),
    ('[axes]\n"bearing.n_balls" = [9, 2]\n', "axis 'bearing.n_balls' = 2: [bearing] n_balls"),
    ('[axes]\n"defect.extent_deg" = { start = 1.0, stop = 5.0, num = 3, step = 1 }\n',
     "axis 'defect.extent_deg': unknown key 'step'"),
    ('duration_s = 1.0\n[axes]\n' + AXIS, 'duration_s applies to compute = "simulate"'),
    ('compute = "simulation"\n[axes]\n' + AXIS, "compute = 'simulation': input should be"),
])
def test_bad_sweep_file_is_one_line_before_any_work(folder, body, needle):
    path = write(folder, body)
    with pytest.raises(SweepError) as info:
        load_sweep(path)
    message = str(info.value)
    assert needle in message and "\n" not in message
    assert message.startswith(str(path))
    out = folder / "out"
    with pytest.raises(SpallkitError):
        run_sweep(path, out_dir=out)
    assert not out.exists()  # nothing was started or written


def test_missing_base_file(folder):
    path = folder / "s.toml"
    path.write_text('base = "nope.toml"\n[axes]\n' + AXIS)
    with pytest.raises(SweepError, match="base = '.*nope.toml': no such case file"):
        load_sweep(path)


def _app() -> typer.Typer:
    from spallkit.cli import app

    return app


def test_cli_workers_1_and_2_are_bit_identical(folder):
    path = write(folder, "cage_steps = 90\nchunk_size = 4\n[axes]\n"
                 '"defect.extent_deg" = { start = 10.0, stop = 80.0, num = 8 }\n'
                 '"operating.load_y_N" = [-400.0, -800.0]\n')
    runner = CliRunner()
    results = {}
    for n in (1, 2):
        out = folder / f"w{n}"
        r = runner.invoke(_app(), ["sweep", str(path), "--workers", str(n), "--out", str(out)])
        assert r.exit_code == 0, r.output
        assert "16 points (0 failed), 4 of 4 chunks computed" in r.stdout
        results[n] = xr.load_dataset(out / "sweep.nc")
    xr.testing.assert_identical(results[1], results[2])
    for name in results[1].data_vars:
        a, b = results[1][name].values, results[2][name].values
        if a.dtype.kind == "f":
            assert a.tobytes() == b.tobytes(), name


def test_cli_bad_file_and_resume_of_a_finished_sweep(folder):
    bad = write(folder, '[axes]\n"defect.extent_deg" = [400.0]\n', "bad.toml")
    r = CliRunner().invoke(_app(), ["sweep", str(bad), "--out", str(folder / "x")])
    assert r.exit_code != 0 and isinstance(r.exception, SpallkitError)
    assert "axis 'defect.extent_deg' = 400.0" in str(r.exception)
    assert not (folder / "x").exists()
    good = write(folder, "cage_steps = 16\n[axes]\n" + AXIS, "good.toml")
    out = folder / "y"
    run_sweep(good, out_dir=out, scheduler=SYNCHRONOUS)
    # everything on disk already: no cluster is started, the dataset is rebuilt
    r = CliRunner().invoke(_app(), ["sweep", str(good), "--out", str(out), "--resume"])
    assert r.exit_code == 0, r.output
    assert "0 of 2 chunks computed" in r.stdout


def test_importing_the_package_loads_no_dask_and_no_terminal_ui():
    import subprocess
    import sys

    # workers import the package to unpickle their tasks; the terminal UI is command.py's
    code = ("import sys, spallkit.sweep; print(sorted(m for m in "
            "('dask', 'distributed', 'rich', 'typer') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert out.stdout.strip() == "[]"
