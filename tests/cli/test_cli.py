"""The command line: output of `spallkit modes` and the one-line error policy."""

import json
import subprocess
import sys

import pytest

KEYS = {"f_cage_hz", "f_bpo_hz", "k_xx_N_per_m", "k_yy_N_per_m", "k_xy_N_per_m",
        "balls_in_defect", "modes"}


def run(*args):
    return subprocess.run([sys.executable, "-m", "spallkit", *args], capture_output=True,
                          text=True, timeout=300)


def test_modes_json(paper_file):
    r = run("modes", str(paper_file), "--json", "--cage-steps", "90")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert KEYS <= set(out)
    assert set(out["modes"]) == {"x1", "x2", "y1", "y2"}
    for m in out["modes"].values():
        assert set(m) == {"f_min_hz", "f_max_hz", "f_mean_hz", "zeta_mean"}
        assert m["f_min_hz"] <= m["f_mean_hz"] <= m["f_max_hz"]
    assert out["balls_in_defect"] == {"min": 0, "max": 1}
    assert set(out["k_xx_N_per_m"]) == {"min", "max", "mean"}
    assert out["f_cage_hz"] == pytest.approx(7.98, abs=0.005)


def test_modes_table_and_defect_free(paper_file, tmp_path):
    r = run("modes", str(paper_file))
    assert r.returncode == 0 and "x2" in r.stdout and "k_yy" in r.stdout
    text = paper_file.read_text()
    free = tmp_path / "free.toml"
    free.write_text(text[: text.index("\n[defect]\n")] + text[text.index("\n[simulation]\n"):])
    r = run("modes", str(free), "--json")
    assert r.returncode == 0
    assert json.loads(r.stdout)["balls_in_defect"] == {"min": 0, "max": 0}


@pytest.mark.parametrize("args,needle", [
    (("modes", "nope.toml"), "no such file"),
    (("modes",), "Missing argument"),
    (("modes", "{case}", "--cage-steps", "2"), "--cage-steps"),
    (("modes", "{case}", "--bogus"), "No such option"),
])
def test_user_errors_exit_2_with_one_line(paper_file, args, needle):
    r = run(*(a.format(case=paper_file) for a in args))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0]
    assert "Traceback" not in r.stderr


def test_invalid_case_exits_2(paper_file, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(paper_file.read_text().replace("ball_radius_mm = 3.97",
                                                  "ball_radius_mm = 30.0"))
    r = run("modes", str(bad))
    assert r.returncode == 2 and r.stderr.startswith("error: ")
    assert "ball_radius_mm" in r.stderr


def test_simulate_csv_json_and_overwrite(paper_file, tmp_path):
    out = tmp_path / "sig.csv"
    r = run("simulate", str(paper_file), "--duration", "0.05", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert {"samples", "steps", "rejected_steps", "rhs_evaluations", "wall_time_s",
            "rms_ax_m_per_s2", "rms_ay_m_per_s2"} <= set(summary)
    lines = out.read_text().splitlines()
    assert lines[0] == "t,ax,ay" and len(lines) == 1 + summary["samples"]
    assert summary["samples"] == int(0.05 * 32768) + 1 or summary["samples"] == 1639
    r = run("simulate", str(paper_file), "--duration", "0.05", "--out", str(out))
    assert r.returncode == 2 and "--force" in r.stderr
    r = run("simulate", str(paper_file), "--duration", "0.05", "--out", str(out), "--force")
    assert r.returncode == 0
    assert not list(tmp_path.glob(".*.part"))  # no temporary left behind


def test_simulate_netcdf_carries_units_and_case(paper_file, tmp_path):
    import xarray as xr

    out = tmp_path / "sig.nc"
    r = run("simulate", str(paper_file), "--duration", "0.02", "--out", str(out))
    assert r.returncode == 0, r.stderr
    with xr.open_dataset(out) as ds:
        assert ds["ay"].attrs["units"] == "m/s^2"
        assert "[bearing]" in ds.attrs["case_toml"] and len(ds.attrs["case_sha256"]) == 64
        assert ds.sizes["ball"] == 9


def test_simulate_rejects_unknown_suffix(paper_file, tmp_path):
    r = run("simulate", str(paper_file), "--out", str(tmp_path / "x.txt"))
    assert r.returncode == 2 and "must be .csv or .nc" in r.stderr
