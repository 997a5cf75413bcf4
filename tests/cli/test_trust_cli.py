"""Issue 13 through the real command line: help texts (item 11), start-up (item 17), the
checks before work (items 3, 4, 13), case template/check (item 18) and netCDF outputs
(items 14, 22)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spallkit.casefile import paper_case_text, parse_case

SRC = Path(__file__).resolve().parents[2] / "src"
ENV = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def run(*args, cwd=None, timeout=300, python=()):
    return subprocess.run([sys.executable, *python, "-m", "spallkit", *map(str, args)],
                          capture_output=True, text=True, env=ENV, cwd=cwd, timeout=timeout)


@pytest.fixture
def case(tmp_path) -> Path:
    p = tmp_path / "paper.toml"
    p.write_text(paper_case_text(), encoding="utf-8")
    return p


def test_help_keeps_literal_brackets_and_has_no_stray_spaces():
    est = run("estimate", "--help")
    assert est.returncode == 0 and "[defect]" in est.stdout
    sweep = run("sweep", "--help")
    text = " ".join(sweep.stdout.split())
    assert "[default: start a local cluster]" in text and "[default: one per core]" in text
    for stray in (" .", " ;", " ,"):
        assert stray not in text, stray


def test_help_imports_neither_numpy_nor_pydantic():
    r = run("--help", python=("-X", "importtime"))
    assert r.returncode == 0
    imported = {line.split("|")[-1].strip() for line in r.stderr.splitlines()}
    assert not {"numpy", "pydantic", "xarray", "numba", "spallkit.sweep"} & imported


def test_help_is_fast():
    run("--help")  # warm the file cache
    t0 = time.perf_counter()
    r = run("--help")
    took = time.perf_counter() - t0
    assert r.returncode == 0 and took < 1.0, took  # target 0.3 s; generous on a busy CI


def test_simulate_destination_checked_before_any_work(case, tmp_path):
    if os.access("/sys", os.W_OK) and Path("/sys/x.csv").parent.is_dir():
        try:
            Path("/sys/.probe").touch()
            Path("/sys/.probe").unlink()
            pytest.skip("/sys is writable here")
        except OSError:
            pass
    t0 = time.perf_counter()
    r = run("simulate", case, "--duration", "3000", "--out", "/sys/x.csv")
    assert r.returncode == 2 and "not writable" in r.stderr
    assert time.perf_counter() - t0 < 30  # 3000 s of signal would take minutes


def test_sweep_refuses_foreign_outputs_then_force_replaces_them(case, tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'base = "{case}"\ncompute = "modes"\ncage_steps = 16\n[axes]\n'
                     '"operating.load_y_N" = [-300.0, -600.0]\n')
    out = tmp_path / "res"
    out.mkdir()
    (out / "sweep.nc").write_text("my own results")
    r = run("sweep", sweep, "--out", out, "--scheduler", "synchronous")
    assert r.returncode == 2 and "--force" in r.stderr
    assert (out / "sweep.nc").read_text() == "my own results"
    r = run("sweep", sweep, "--out", out, "--scheduler", "synchronous", "--force")
    assert r.returncode == 0, r.stderr
    import xarray as xr

    with xr.open_dataset(out / "sweep.nc") as ds:
        assert ds.sizes["operating.load_y_N"] == 2
        for name in [*ds.data_vars, *ds.coords]:  # item 22: CF attributes
            assert ds[name].attrs.get("long_name"), name
        assert ds.attrs["Conventions"].startswith("CF-")
    # a rerun of the same sweep is ours now: refused only for want of --resume
    r = run("sweep", sweep, "--out", out, "--scheduler", "synchronous")
    assert r.returncode == 2 and "--resume" in r.stderr


def test_simulated_netcdf_is_cf_labelled_and_compact(case, tmp_path):
    out = tmp_path / "sig.nc"
    r = run("simulate", case, "--duration", "0.5", "--out", out)
    assert r.returncode == 0, r.stderr
    import xarray as xr

    with xr.open_dataset(out) as ds:
        for name in [*ds.data_vars, *ds.coords]:
            assert ds[name].attrs.get("long_name") and ds[name].attrs.get("units"), name
        assert ds["time_s"].attrs["standard_name"] == "time"
        assert ds["ay"].attrs["long_name"].startswith("housing acceleration")
        raw = sum(v.nbytes for v in ds.data_vars.values())
        # compressed and kept to 10 significant digits (as the CSV): a third smaller at least
        assert out.stat().st_size < 0.5 * raw
        res = ds["ay"].values
    from spallkit.casefile import load_case
    from spallkit.model.dynamics import simulate

    want = simulate(load_case(case), duration_s=0.5).sensor_acceleration[:, 1]
    assert np.allclose(res, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_case_template_is_a_valid_annotated_case():
    r = run("case", "template")
    assert r.returncode == 0
    case = parse_case(tomllib.loads(r.stdout))
    assert case.bearing.n_balls == 9 and case.defect is not None
    from spallkit.casefile import CaseFile

    for table, field in CaseFile.model_fields.items():
        if table == "calibration":
            continue
        model = [a for a in getattr(field.annotation, "__args__", (field.annotation,))
                 if a is not type(None)][0]
        assert f"[{table}]" in r.stdout, table
        for key in model.model_fields:
            assert f"{key} =" in r.stdout, (table, key)
    assert "ball_diameter_mm" in r.stdout and "range" in r.stdout


def test_case_check_prints_what_a_case_implies(case, tmp_path):
    diam = tmp_path / "diameters.toml"
    diam.write_text(case.read_text().replace("ball_radius_mm = 3.97", "ball_diameter_mm = 7.94")
                    .replace("pitch_radius_mm = 19.66", "pitch_diameter_mm = 39.32"))
    r = run("case", "check", diam, "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    f = rep["frequencies_hz"]
    assert f["cage (FTF)"] == pytest.approx(7.98, abs=0.01)
    assert f["BPFO"] == pytest.approx(71.8, abs=0.1) and f["BPFI"] > f["BPFO"]
    assert f["BSF (ball spin)"] > 0
    st = rep["static_load"]
    assert sum(q * np.sin(np.radians(a)) for q, a in zip(st["load_N"], st["ball_angle_deg"],
                                                           strict=True)) == pytest.approx(-400)
    assert rep["balls_in_defect"] == {"min": 0, "max": 1}
    text = run("case", "check", case)
    assert text.returncode == 0 and "BPFO 71.83 Hz" in text.stdout and "Q_max" in text.stdout
    # diameters are the same bearing as radii
    from spallkit.casefile import load_case

    assert load_case(diam).bearing == load_case(case).bearing


def test_long_records_stream_to_disk_in_pieces(case, tmp_path, monkeypatch):
    """Item 14: the command writes a record in pieces as it is computed, so its length is
    bounded by the disk, not by memory; the file is the one the whole record would give."""
    import xarray as xr

    from spallkit import casetools
    from spallkit.casefile import load_case
    from spallkit.cli import _provenance
    from spallkit.io.writers import write_csv, write_netcdf
    from spallkit.model.dynamics import simulate

    whole = simulate(load_case(case), duration_s=0.2)
    a = whole.sensor_acceleration
    write_csv(tmp_path / "whole.csv", {"t": whole.time_s, "ax": a[:, 0], "ay": a[:, 1]})
    write_netcdf(tmp_path / "whole.nc", whole.to_xarray().assign_attrs(_provenance(case)))
    # pieces of ~0.03 s: seven of them, the last one short
    monkeypatch.setattr(casetools, "segment_samples", lambda *a, **k: 1000)
    from typer.testing import CliRunner

    from spallkit.cli import app

    for name in ("piece.csv", "piece.nc"):
        r = CliRunner().invoke(app, ["simulate", str(case), "--duration", "0.2", "--out",
                                     str(tmp_path / name)])
        assert r.exit_code == 0, r.output
    assert (tmp_path / "piece.csv").read_text() == (tmp_path / "whole.csv").read_text()
    with xr.open_dataset(tmp_path / "piece.nc") as got, \
            xr.open_dataset(tmp_path / "whole.nc") as want:
        assert set(got.variables) == set(want.variables)
        for name in want.variables:
            assert np.array_equal(got[name].values, want[name].values), name
            assert got[name].attrs == want[name].attrs, name
        skip = {"wall_time_s"}
        assert ({k: v for k, v in got.attrs.items() if k not in skip}
                == {k: v for k, v in want.attrs.items() if k not in skip})


def test_a_record_the_disk_cannot_hold_is_refused_before_work(case, tmp_path):
    r = run("simulate", case, "--duration", "3600", "--sample-rate", "1e7", "--out",
            tmp_path / "big.nc")
    assert r.returncode == 2 and "free" in r.stderr and not list(tmp_path.glob("*big*"))


def test_netcdf_pieces_must_continue_the_record(tmp_path):
    """A piece with other variables or sizes, or one past the end, is refused in one line
    and leaves nothing behind."""
    import xarray as xr

    from spallkit.errors import SpallkitError
    from spallkit.io.writers import write_netcdf_pieces

    def piece(t0, n, extra=False, balls=3):
        t = np.arange(t0, t0 + n) / 10.0
        v = {"ax": (("time_s",), np.sin(t)), "q_N": (("time_s", "ball"), np.ones((n, balls)))}
        if extra:
            v["ay"] = (("time_s",), np.cos(t))
        return xr.Dataset(v, coords={"time_s": t, "ball": np.arange(balls)})

    out = tmp_path / "p.nc"
    write_netcdf_pieces(out, [piece(0, 4), piece(4, 3)], n=7, dim="time_s")
    with xr.open_dataset(out) as ds:
        assert ds.sizes["time_s"] == 7 and np.allclose(ds.ax, np.sin(np.arange(7) / 10.0))
    for bad in ([piece(0, 4), piece(4, 3, extra=True)], [piece(0, 4), piece(4, 3, balls=2)],
                [piece(0, 4), piece(4, 5)], [piece(0, 4)]):
        with pytest.raises(SpallkitError):
            write_netcdf_pieces(tmp_path / "bad.nc", bad, n=7, dim="time_s")
        assert not list(tmp_path.glob("*bad.nc*"))
