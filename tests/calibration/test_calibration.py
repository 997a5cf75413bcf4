"""Calibration: identification of modes, the fit of the assembly, options and refusals."""

import json
import math
import subprocess
import sys
import tomllib
from dataclasses import replace

import numpy as np
import pytest
import scipy.signal as ss

from spallkit import Signal, load_case, paper_case
from spallkit.calibration.fit import calibrate, mean_modes
from spallkit.calibration.identify import identify_modes
from spallkit.errors import CalibrationError
from spallkit.model.response import roughness_response_psd

FS = 32768.0


def gaussian_record(case, *, seconds=2.0, seed=0, noise=0.05):
    """A stationary Gaussian record whose PSD is the linearised assembly's response to
    roughness (random phases, exact spectrum), plus white sensor noise."""
    n = int(FS * seconds)
    f = np.fft.rfftfreq(n, 1 / FS)
    psd = roughness_response_psd(case, np.maximum(f, 1.0), damped_balls="loaded")
    rng = np.random.default_rng(seed)
    out = []
    for ch in range(2):
        amp = np.sqrt(psd[:, ch] * FS * n / 2)
        spec = amp * (rng.normal(size=f.size) + 1j * rng.normal(size=f.size)) / math.sqrt(2)
        spec[0] = 0.0
        x = np.fft.irfft(spec, n)
        out.append(x + rng.normal(size=n) * x.std() * noise)
    return Signal(FS, out[0], out[1])


def sdof_record(f_n, zeta, *, seconds=2.0, seed=1):
    """Acceleration of a resonator under white force (exact discrete simulation)."""
    w = 2 * np.pi * f_n
    system = ss.lti([-w * w, 0, 0], [1, 2 * zeta * w, w * w])
    t = np.arange(int(FS * seconds)) / FS
    _, y, _ = ss.lsim(system, np.random.default_rng(seed).normal(size=t.size), t)
    return y


@pytest.fixture(scope="module")
def nominal():
    return paper_case().with_defect(None)


@pytest.fixture(scope="module")
def perturbed(nominal):
    # a machine off its case file by factors within 0.5-2
    return replace(nominal, assembly=replace(nominal.assembly, outer_mass_kg=0.45,
                                             inner_mass_kg=0.22),
                   bearing=replace(nominal.bearing, load_deflection_factor=0.7 * 7.93e9),
                   damping=replace(nominal.damping, ratio=1.6e-5))


@pytest.mark.parametrize("f_n, zeta", [(600.0, 0.02), (3000.0, 0.1), (180.0, 0.04)])
def test_identification_recovers_a_known_resonance(f_n, zeta):
    # A 2 s record gives >= 8 averages; the log-PSD scatter of n averages is 1/sqrt(n)
    # (Bendat and Piersol), so f_n is found to well under its half-power bandwidth: allow
    # 3 standard errors plus 1 % of the bandwidth, and 25 % on zeta.
    y = sdof_record(f_n, zeta)
    (m,) = identify_modes([None, y], FS, {"y2": (f_n / 2.5, min(f_n * 2.5, 0.45 * FS))}).modes
    assert m.visible, m.note
    assert abs(m.frequency_hz - f_n) < 3 * m.frequency_std_hz + 0.01 * 2 * zeta * f_n
    assert m.damping_ratio == pytest.approx(zeta, rel=0.25)
    assert 0 < m.frequency_std_hz < 0.05 * f_n


def test_identification_refuses_white_noise():
    x = np.random.default_rng(3).normal(size=int(2 * FS))
    (m,) = identify_modes([x, None], FS, {"x2": (1000.0, 6000.0)}).modes
    assert not m.visible and m.note


def test_fit_recovers_the_bearing_modes_of_a_perturbed_machine(nominal, perturbed):
    res = calibrate([gaussian_record(perturbed)], nominal)
    truth = mean_modes(perturbed)
    # the fitted model's bearing modes match the machine's to 1 % (nominal: 20 % off)
    for label in ("x2", "y2"):
        f_true = truth[label]["frequency_hz"]
        assert res.model_modes[label]["frequency_hz"] == pytest.approx(f_true, rel=0.01)
        assert abs(res.nominal_modes[label]["frequency_hz"] / f_true - 1) > 0.1
    # the contact damping follows from the damping ratios of those modes
    damping = {p.key: p for p in res.parameters}["contact_damping_ratio"]
    assert damping.verdict == "determined"
    assert abs(damping.value - 1.6e-5) < 3 * damping.std + 0.05 * 1.6e-5
    # residual at the noise level; the scale of masses and stiffnesses is not determined
    assert 0.8 < res.residual_rms < 1.3
    assert "trade off" in res.verdict
    # the calibrated case carries its uncertainty for the estimator
    log_std = dict(res.case.calibration.log_std) if res.case.calibration else {}
    assert res.case.assembly.outer_mass_kg != nominal.assembly.outer_mass_kg or log_std


def test_fixed_parameters_stay_and_priors_are_honoured(nominal, perturbed):
    rec = gaussian_record(perturbed, seed=4)
    res = calibrate([rec], nominal, fixed=["inner_mass_kg", "outer_mass_kg"],
                    priors={"load_deflection_factor": [2e9, 2e10]})
    p = {q.key: q for q in res.parameters}
    assert not p["inner_mass_kg"].fitted and p["inner_mass_kg"].value == 0.3
    assert p["outer_mass_kg"].verdict == "fixed"
    # with the masses known, the frequencies fix the load-deflection factor
    assert p["load_deflection_factor"].verdict == "determined"
    # a weighed mass sets the common scale: the verdict does not call it undetermined
    assert "trade off" not in res.verdict
    # the true stiffness for the nominal masses: f2^2 ~ K^(2/3) (1/m_i + 1/m_o)
    for label in ("x2", "y2"):
        assert res.model_modes[label]["frequency_hz"] == pytest.approx(
            mean_modes(perturbed)[label]["frequency_hz"], rel=0.02)
    with pytest.raises(CalibrationError, match="unknown parameter 'outer_mass'"):
        calibrate([rec], nominal, fixed=["outer_mass"])
    with pytest.raises(CalibrationError, match="either fixed or given a prior"):
        calibrate([rec], nominal, fixed=["inner_mass_kg"], priors={"inner_mass_kg": [0.1, 1]})


def test_a_record_with_no_visible_mode_is_refused(nominal):
    quiet = np.random.default_rng(5).normal(size=int(2 * FS)) * 1e-3
    with pytest.raises(CalibrationError, match="no rigid-body mode is visible"):
        calibrate([Signal(FS, quiet, quiet.copy())], nominal)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "spallkit", *args], capture_output=True,
                          text=True, timeout=300)


def test_cli_writes_a_calibrated_case_that_loads_again(tmp_path, nominal,
                                                               perturbed):
    rec = gaussian_record(perturbed, seed=6)
    sig = tmp_path / "baseline.csv"
    t = np.arange(rec.ay.size) / FS
    np.savetxt(sig, np.column_stack([t, rec.ax, rec.ay]), delimiter=",", header="t,ax,ay",
               comments="")
    case = tmp_path / "machine.toml"
    case.write_text(paper_case_text_without_defect()
                     + '\n[calibration]\nfixed = ["support_damping_x_Ns_per_m"]\n')
    out = tmp_path / "calibrated.toml"
    r = _cli("calibrate", str(sig), "--case", str(case), "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    params = {p["key"]: p for p in data["parameters"]}
    assert params["support_damping_x_Ns_per_m"]["fitted"] is False
    assert {"value", "unit", "nominal", "std", "fitted"} <= set(params["outer_mass_kg"])
    assert data["identifiability"] and data["measured_modes"] and data["model_modes"]
    text = out.read_text()
    assert text.startswith("# Calibrated by spallkit")
    doc = tomllib.loads(text)
    assert doc["calibration"]["calibrated"] is True
    assert doc["calibration"]["fixed"] == ["support_damping_x_Ns_per_m"]
    assert set(doc["calibration"]["uncertainty"]) == set(doc["calibration"]["fitted"])
    calibrated = load_case(out)
    assert calibrated.calibration is not None and calibrated.calibration.calibrated
    # the destination is checked before any work: an existing output needs --force
    r = _cli("calibrate", str(sig), "--case", str(case), "--out", str(out))
    assert r.returncode == 2 and "exists" in r.stderr and len(r.stderr.splitlines()) == 1


def test_cli_refuses_a_record_without_modes(tmp_path):
    sig = tmp_path / "quiet.csv"
    x = np.random.default_rng(8).normal(size=int(FS)) * 1e-3
    np.savetxt(sig, np.column_stack([np.arange(x.size) / FS, x, x]), delimiter=",",
               header="t,ax,ay", comments="")
    case = tmp_path / "machine.toml"
    case.write_text(paper_case_text_without_defect())
    r = _cli("calibrate", str(sig), "--case", str(case), "--out", str(tmp_path / "c.toml"))
    assert r.returncode == 2
    assert r.stderr.startswith("error: no rigid-body mode is visible")
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "c.toml").exists()


def paper_case_text_without_defect() -> str:
    from spallkit.casefile import paper_case_text

    text = paper_case_text()
    start = text.index("\n[defect]\n")
    end = text.index("\n[simulation]\n")
    return text[:start] + text[end:]


def test_cli_estimate_with_a_baseline_calibrates_first_and_says_so(tmp_path, perturbed):
    from spallkit import simulate
    from spallkit.model.defect import SquareDefect

    base = gaussian_record(perturbed, seed=9)
    healthy = tmp_path / "healthy.csv"
    t = np.arange(base.ay.size) / FS
    np.savetxt(healthy, np.column_stack([t, base.ax, base.ay]), delimiter=",",
               header="t,ax,ay", comments="")
    op = replace(perturbed.operating, slip_percent=1.0, seed=3)
    faulty = replace(perturbed, operating=op).with_defect(
        SquareDefect(math.radians(60.0), 60e-6, math.radians(270.0)))
    a = simulate(faulty, duration_s=1.0).sensor_acceleration
    rec = tmp_path / "rec.csv"
    np.savetxt(rec, np.column_stack([np.arange(len(a)) / FS, a[:, 0], a[:, 1]]),
               delimiter=",", header="t,ax,ay", comments="")
    case = tmp_path / "machine.toml"
    case.write_text(paper_case_text_without_defect())
    r = _cli("estimate", str(rec), "--case", str(case), "--baseline", str(healthy), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["calibrated"] is True and "calibrated on" in d["assembly"]
    # the 60 deg branch, on a machine up to 50 % off its case file; within the 2 deg of
    # the machines benchmark's 95th percentile (1.6 deg)
    assert d["order"] == 1 and abs(d["extent_deg"] - 60.0) < 2.0
    lo, hi = d["extent_interval_deg"]
    assert lo <= d["extent_deg"] <= hi
