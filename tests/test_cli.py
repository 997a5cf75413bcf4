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
