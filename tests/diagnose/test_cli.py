"""``spallkit diagnose`` through the command line: the shipped examples, the outputs, the
tachometer, and one ``error:`` line with exit code 2 for each mistake."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.io.wavfile

from spallkit.testing.bearing_signals import GEOMETRIES, textbook_record
from spallkit.testing.examples import EXAMPLES, example_record
from tests.clirun import run_cli

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "outer_race_fault.wav"
CASE = ROOT / "examples" / "mfpt_nice.toml"


run = run_cli


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_shipped_examples_are_the_generator_s(name):
    rate, data = scipy.io.wavfile.read(ROOT / "examples" / name)
    rec = example_record(name)
    assert rate == rec.sample_rate_hz
    np.testing.assert_array_equal(data, rec.accel_m_per_s2.astype(np.float32))


def test_json_contract_on_the_shipped_example(capsys):
    code, out, _ = run(["diagnose", EXAMPLE, "--case", CASE, "--json"], capsys)
    assert code == 0
    d = json.loads(out)
    truth = example_record("outer_race_fault.wav").truth
    assert d["fault"] == "outer race"
    assert d["fault_frequency_hz"] == pytest.approx(truth.fault_frequency_hz, rel=5e-3)
    assert d["fault_order"] == pytest.approx(truth.fault_order, rel=5e-3)
    sp = d["shaft_speed_hz"]
    assert set(sp) >= {"mean", "min", "max", "source"} and sp["source"] in ("signal", "tacho",
                                                                              "case")
    assert sp["mean"] == pytest.approx(truth.mean_shaft_speed_hz, rel=2e-3)
    assert d["band_hz"]["low"] < d["band_hz"]["high"] and d["band_hz"]["method"]
    assert set(d["components"]) == {"BPFO", "BPFI", "BSF", "FTF"}
    c = d["components"]["BPFO"]
    assert c["significant"] and c["p_value"] < d["false_alarm_rate"]
    assert all({"label", "frequency_hz", "order", "level_db"} <= set(ln) for ln in c["lines"])
    assert "outer race" in d["message"]


def test_inner_race_example_and_text_output(capsys):
    code, out, _ = run(["diagnose", ROOT / "examples" / "inner_race_fault.wav", "--case", CASE],
                       capsys)
    assert code == 0 and out.startswith("inner race fault")
    assert "BPFI" in out and "significant" in out


def test_report_and_plot_are_written_and_not_overwritten(tmp_path, capsys):
    report, plot = tmp_path / "d.html", tmp_path / "d.png"
    code, _, err = run(["diagnose", EXAMPLE, "--case", CASE, "--report", report,
                        "--plot", plot], capsys)
    assert code == 0, err
    page = report.read_text(encoding="utf-8")
    assert "<svg" in page and "outer race" in page and "kurtogram" in page
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = run(["diagnose", EXAMPLE, "--case", CASE, "--report", report], capsys)
    assert code == 2 and "--force" in err


def _tacho_csv(tmp_path, *, pulses=True):
    rec = textbook_record(np.random.default_rng(21), fault="inner race", sample_rate_hz=20000.0,
                          duration_s=3.0, shaft_speed_hz=25.0, geometry=GEOMETRIES["mfpt_nice"],
                          speed_profile="ramp", speed_change_percent=20.0, snr_db=3.0,
                          pulses_per_rev=2)
    t = np.arange(rec.accel_m_per_s2.size) / rec.sample_rate_hz
    tacho = rec.tacho if pulses else np.zeros_like(rec.tacho)
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.column_stack([t, rec.accel_m_per_s2, tacho]), delimiter=",",
               header="time_s,vib [m/s^2],tacho [V]", comments="", fmt="%.9g")
    return path, rec


def test_tachometer_column_gives_the_speed(tmp_path, capsys):
    path, rec = _tacho_csv(tmp_path)
    code, out, err = run(["diagnose", path, "--case", CASE, "--channel", "vib", "--tacho",
                          "tacho", "--pulses-per-rev", "2", "--json"], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["shaft_speed_hz"]["source"] == "tacho" and d["order_tracked"]
    assert d["fault"] == "inner race"
    assert d["fault_order"] == pytest.approx(rec.truth.fault_order, rel=5e-3)


def _bad_case(tmp_path):
    p = tmp_path / "nogeometry.toml"
    p.write_text("[operating]\nshaft_speed_hz = 25.0\n")
    return p


@pytest.mark.parametrize("kind", ["no geometry", "no pulses", "unknown channel", "too short",
                                  "rate too low", "no file"])
def test_mistakes_are_one_line_and_exit_2(kind, tmp_path, capsys):
    args = ["diagnose", EXAMPLE, "--case", CASE]
    if kind == "no geometry":
        args[3] = _bad_case(tmp_path)
        want = "bearing"
    elif kind == "no pulses":
        path, _ = _tacho_csv(tmp_path, pulses=False)
        args = ["diagnose", path, "--case", CASE, "--channel", "vib", "--tacho", "tacho"]
        want = "tachometer"
    elif kind == "unknown channel":
        args += ["--channel", "nosuch"]
        want = "nosuch"
    elif kind in ("too short", "rate too low"):
        fs, n = (20000.0, 1000) if kind == "too short" else (600.0, 6000)
        path = tmp_path / "x.wav"
        scipy.io.wavfile.write(path, int(fs), np.random.default_rng(0).normal(
            size=n).astype(np.float32))
        args[1] = path
        want = "too short" if kind == "too short" else "too low"
    else:
        args[1] = tmp_path / "missing.wav"
        want = "no such file"
    code, out, err = run(args, capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and want in lines[0], err
    assert not re.search(r"Traceback", err)
