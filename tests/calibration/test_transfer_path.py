"""The transfer path (model.transfer), its identification (calibration.transfer), its
case-file table, and records of one defect combined (estimator.combine)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace

import numpy as np
import pytest
import scipy.signal as ss

from spallkit import Signal, paper_case
from spallkit.calibrated_case import calibrated_case_text
from spallkit.calibration.fit import calibrate, poor_fit_words
from spallkit.casefile import paper_case_text, parse_case
from spallkit.cli import spread_option_values
from spallkit.errors import CalibrationError
from spallkit.estimator.combine import combine_estimates
from spallkit.estimator.result import EstimateResult
from spallkit.estimator.search import Candidate
from spallkit.model.dynamics import simulate
from spallkit.model.params import SimulationSettings
from spallkit.model.transfer import TransferPath


def test_path_gives_a_sine_its_response():
    """A sine through T comes out scaled by |T(f)| and shifted by arg T(f), with T the
    rational function 1 + g w0^2 / (w0^2 - w^2 + 2 i zeta w0 w) (scipy.signal.freqs)."""
    fs, n, f0, z, g = 32768.0, 32768, 1500.0, 0.02, 2.0
    tp = TransferPath((f0,), (z,), (g,))
    w0 = 2 * math.pi * f0
    den = [1.0, 2 * z * w0, w0 * w0]
    t = np.arange(n) / fs
    for f in (300.0, 1500.0, 4000.0):
        _, h = ss.freqs(np.polyadd(den, [g * w0 * w0]), den, worN=[2 * math.pi * f])
        y = tp.apply(np.sin(2 * math.pi * f * t), fs)
        expected = abs(h[0]) * np.sin(2 * math.pi * f * t + np.angle(h[0]))
        tail = slice(n // 2, None)  # after the mode's transient (tau = 5 ms)
        assert np.max(np.abs(y[tail] - expected[tail])) < 1e-3 * abs(h[0])
    assert abs(tp.response(np.array([0.0]))[0] - (1 + g)) < 1e-12


def test_periodic_filtering_is_a_circular_convolution():
    """One period filtered with ``periodic=True`` equals the steady state of a long
    repetition filtered as a record."""
    fs = 16384.0
    tp = TransferPath((900.0, 4000.0), (0.03, 0.02), (1.0, 0.5))
    one = np.random.default_rng(1).normal(size=410)
    long = np.tile(one, 60)
    steady = tp.apply(long, fs)[-one.size:]
    # the record's filter samples T on its finer FFT grid (T is not band-limited, so its
    # discrete impulse response differs a little from the harmonics' exact values): 0.2 %
    err = np.max(np.abs(tp.apply(one, fs, periodic=True) - steady))
    assert err < 5e-3 * np.std(steady)


def test_case_file_table_round_trip_and_template():
    from spallkit.casetools import case_template

    text = paper_case_text() + (
        "\n[transfer_path]\nfrequency_hz = [1000.0, 2500.0]\ndamping_ratio = [0.02, 0.03]\n"
        "gain = [1.5, 0.7]\nfrequency_hz_std = [2.0, 3.0]\nmethod = \"test\"\n")
    case = parse_case(tomllib.loads(text))
    assert case.transfer_path.frequency_hz == (1000.0, 2500.0)
    assert case.transfer_path.gain == (1.5, 0.7)
    assert "[transfer_path]" in case_template() and "damping_ratio_std" in case_template()
    from spallkit.errors import CaseFileError

    with pytest.raises(CaseFileError):  # one gain for two modes
        parse_case(tomllib.loads(paper_case_text() + "\n[transfer_path]\nfrequency_hz = "
                                 "[1000.0, 2000.0]\ndamping_ratio = [0.02, 0.02]\n"
                                 "gain = [1.0]\n"))


def _baseline(case, path, seconds=2.0, noise=0.05):
    sim = SimulationSettings(duration_s=seconds, sample_rate_hz=32768.0, rtol=1e-6)
    c = replace(case, operating=replace(case.operating, roughness_force_N=2.0),
                simulation=sim).with_defect(None)
    a = simulate(c).sensor_acceleration
    if path is not None:
        a = path.apply(a, 32768.0, axis=0)
    rng = np.random.default_rng(5)
    a = a + rng.normal(size=a.shape) * noise * a.std(axis=0)
    return Signal(32768.0, a[:, 0], a[:, 1])


def test_calibration_identifies_housing_modes_and_writes_them():
    """A housing mode the model lacks, far from the bearing modes, is found to 1 % in
    frequency and 25 % in damping, stored in [transfer_path], and loads back."""
    case = paper_case().with_defect(None)
    true = TransferPath((1200.0, 6000.0), (0.02, 0.015), (1.5, 1.0))
    res = calibrate([_baseline(case, true)], case, names=["baseline"])
    path = res.case.transfer_path
    assert path is not None and "housing mode" in res.message
    # what a baseline behind a housing cannot tell is held at the prior, in words
    assert "that the records inform less than the prior are held at the prior" in res.verdict
    for f0, z0 in zip(true.frequency_hz, true.damping_ratio, strict=True):
        i = int(np.argmin(np.abs(np.array(path.frequency_hz) - f0)))
        assert abs(path.frequency_hz[i] / f0 - 1) < 0.01
        assert abs(path.damping_ratio[i] / z0 - 1) < 0.25
        assert path.frequency_hz_std[i] > 0
    text = calibrated_case_text(tomllib.loads(paper_case_text()), res, source_name="p",
                                version="test")
    again = parse_case(tomllib.loads(text))
    assert again.transfer_path.frequency_hz == tuple(float(f"{f:.6g}")
                                                     for f in path.frequency_hz)
    assert again.transfer_path.records == ("baseline",)


def test_no_housing_no_transfer_path():
    """The model's own machine seen directly: calibration uses no transfer path, says
    so, and the mode-window fit is what it was without the option."""
    case = paper_case().with_defect(None)
    rec = _baseline(case, None)
    res = calibrate([rec], case, names=["b"])
    assert res.case.transfer_path is None and "no transfer path" in res.message
    old = calibrate([rec], case, names=["b"], transfer_path=False)
    assert [p.value for p in old.parameters] == [p.value for p in res.parameters]


def test_poor_fit_is_said():
    assert poor_fit_words(1.2, "") == ""
    words = poor_fit_words(40.0, "")
    assert "the fit is poor" in words and "40.0 times" in words and "sensor noise" in words


def _one(deg, std_deg=0.5, prob=1.0, other=None):
    cands = [Candidate(math.radians(deg), int(deg // 40), "direct", score=0.1,
                       probability=prob)]
    if other is not None:
        cands.append(Candidate(math.radians(other), int(other // 40), "direct", score=0.2,
                               probability=1 - prob))
    half = 1.645 * std_deg
    return EstimateResult(True, "", {"detected": True}, extent_rad=math.radians(deg),
                          candidates=tuple(cands), size_class="sized", mm_per_rad=30.0,
                          extent_std_rad=math.radians(std_deg),
                          extent_interval_rad=(math.radians(deg - half),
                                               math.radians(deg + half)))


def test_combined_records_agreeing_narrow_the_interval():
    """Two agreeing records of 1 deg each, 0.6 deg of it the model's common error: the
    records' own 0.8 deg averages to 0.8 / sqrt(2), the common part stays."""
    both = combine_estimates([_one(20.0, 1.0), _one(20.0, 1.0)],
                             spacing_rad=math.radians(40))
    lo, hi = (math.degrees(v) for v in both.extent_interval_rad)
    assert both.tempering == 1.0 and both.size_class == "sized"
    expected = 1.645 * math.hypot(0.8 / math.sqrt(2), 0.6)
    assert abs((hi - lo) / 2 - expected) < 0.03


def test_many_records_never_beat_the_model_error():
    """Ten agreeing records: the interval keeps the model's common 0.6 deg."""
    ten = combine_estimates([_one(20.0, 1.0)] * 10, spacing_rad=math.radians(40))
    lo, hi = (math.degrees(v) for v in ten.extent_interval_rad)
    assert (hi - lo) / 2 >= 1.645 * 0.6 * 0.99


def test_a_model_error_common_to_the_records_is_not_combined_away():
    """Records that carry a model error of their case (``EstimateResult.model_std_rad``,
    e.g. an inner race timed through a transfer path) keep it when combined."""
    one = replace(_one(60.0, 4.5), race="inner", model_std_rad=math.radians(4.0))
    ten = combine_estimates([one] * 10, spacing_rad=math.radians(40))
    lo, hi = (math.degrees(v) for v in ten.extent_interval_rad)
    assert (hi - lo) / 2 >= 1.645 * 4.0 * 0.99
    free = combine_estimates([replace(one, model_std_rad=0.0)] * 10,
                             spacing_rad=math.radians(40))
    assert np.ptp(free.extent_interval_rad) < np.ptp(ten.extent_interval_rad)


def test_combined_records_that_disagree_are_tempered():
    """Answers 3 deg apart with 0.5 deg each: the Birge ratio tempers the product, and
    the interval holds both answers."""
    both = combine_estimates([_one(20.0), _one(23.0)], spacing_rad=math.radians(40))
    lo, hi = (math.degrees(v) for v in both.extent_interval_rad)
    assert both.tempering > 10
    assert lo < 20.0 and hi > 23.0


def test_combined_size_near_a_multiple_of_the_spacing_is_not_sized():
    """Records that agree on 78.5 deg, 1.5 deg from two 40 deg spacings, where entry and
    exit overlap: however sure the product is of its branch, the combination says it
    cannot size it and why, as one record would; 20 deg records stay sized."""
    near = combine_estimates([_one(78.5, 1.0), _one(78.5, 1.0), _one(78.5, 1.0)],
                             spacing_rad=math.radians(40))
    assert near.branch_probabilities[1] > 0.9
    assert near.size_class == "branch uncertain"
    assert "overlap near a multiple of the ball spacing" in near.answer
    far = combine_estimates([_one(20.0, 1.0)] * 3, spacing_rad=math.radians(40))
    assert far.size_class == "sized"


def test_several_baselines_after_one_flag():
    argv = ["estimate", "r.csv", "--baseline", "a.csv", "b.csv", "--case", "m.toml"]
    assert spread_option_values(argv) == ["estimate", "r.csv", "--baseline", "a.csv",
                                          "--baseline", "b.csv", "--case", "m.toml"]
    assert spread_option_values(["calibrate", "--baseline", "a", "b"]) == [
        "calibrate", "--baseline", "a", "b"]


def test_fleet_combines_records_the_trend_says_are_one_size():
    """Daily records of a spall that does not grow: the latest size is the last records
    together (narrower than one record's interval); a fast-growing one is not combined."""
    import pandas as pd

    from spallkit.fleet.trend import trend

    def table(growth_mm_per_day):
        t = pd.date_range("2024-03-01", periods=8, freq="1D")
        size = 5.0 + growth_mm_per_day * np.arange(8) + np.tile([0.3, -0.3], 4)
        return pd.DataFrame({"machine": "pump-1", "time": t, "status": "ok",
                             "fault_detected": True, "size_class": "sized",
                             "extent_mm": size, "extent_deg": size / 0.343,
                             "extent_mm_low": size - 1.0, "extent_mm_high": size + 1.0,
                             "upper_bound_mm": np.nan})

    flat = trend(table(0.0)).iloc[0]
    assert "records together" in flat["message"]
    assert flat["latest_extent_mm_high"] - flat["latest_extent_mm_low"] < 2.0 * 0.9
    fast = trend(table(1.0)).iloc[0]
    assert "records together" not in fast["message"]
    assert fast["latest_extent_mm_high"] - fast["latest_extent_mm_low"] == pytest.approx(2.0)


def _cli(*args, cwd=None):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "spallkit", *args], capture_output=True,
                          text=True, timeout=600, cwd=cwd)


def test_cli_same_defect_and_several_baselines(tmp_path):
    """The README's calibrate example runs; two records with --same-defect give one
    answer; two baselines after one --baseline are both used; --help shows metavars."""
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    base, rec = tmp_path / "baseline.csv", tmp_path / "rec.csv"
    r = _cli("simulate", str(root / "examples" / "healthy_baseline.toml"), "--duration", "1",
             "--out", str(base))
    assert r.returncode == 0, r.stderr
    r = _cli("simulate", str(root / "src" / "spallkit" / "data" / "paper.toml"), "--duration",
             "0.6", "--out", str(rec))
    assert r.returncode == 0, r.stderr
    case = str(root / "examples" / "unknown_defect.toml")
    r = _cli("estimate", str(rec), str(rec), "--case", case)
    assert r.returncode == 2 and "--same-defect" in r.stderr
    r = _cli("estimate", str(rec), str(rec), "--same-defect", "--case", case, "--baseline",
             str(base), str(base), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert len(out["records"]) == 2 and all(x["used"] for x in out["records"])
    assert out["size_class"] == "sized" and 17.0 < out["extent_deg"] < 23.0
    assert "of 2 record(s)" in r.stderr  # both baselines calibrated on
    line = [x for x in _cli("estimate", "--help").stdout.splitlines() if "--baseline" in x]
    assert "HEALTHY..." in line[0] and "list[Path]" not in line[0]


def test_records_of_two_races_are_not_combined():
    """An outer- and an inner-race spall are two defects: no product of their likelihoods."""
    from dataclasses import replace as _replace

    both = combine_estimates([_one(20.0), _replace(_one(20.0), race="inner")],
                             spacing_rad=math.radians(40))
    assert both.extent_rad is None and both.size_class == "not sized"
    assert "different races" in both.answer and "record 2: inner" in both.answer


def test_the_housing_trials_stop_at_the_settings_budget(monkeypatch):
    """Each housing-only trial of a new mode is given
    ``transfer_max_trial_nfev_per_parameter`` evaluations per parameter, and no more."""
    import spallkit.calibration.transfer as transfer
    from spallkit.calibration.settings import CalibrationSettings

    seen = []
    real = transfer.least_squares

    def spy(fun, x0, **kw):
        out = real(fun, x0, **kw)
        if kw["args"][0] is not None:  # the assembly held: a housing-only trial
            seen.append((kw["max_nfev"], x0.size, out.nfev))
        return out

    monkeypatch.setattr(transfer, "least_squares", spy)
    case = paper_case().with_defect(None)
    rec = _baseline(case, TransferPath((1200.0,), (0.02,), (1.5,)), seconds=1.0)
    calibrate([rec], case, names=["b"],
              settings=CalibrationSettings(transfer_max_trial_nfev_per_parameter=3))
    assert seen and all(cap == 3 * n and nfev <= cap for cap, n, nfev in seen)


def test_a_doubt_about_the_model_is_not_combined_away():
    """Three records that agree, one of which says its calibrated case does not describe
    it: the doubt is the machine's, common to the records, so the combination names it
    and is not "sized" (without it, the same three are)."""
    from dataclasses import replace as _replace

    agree = [_one(20.0), _one(20.2), _one(19.9)]
    assert combine_estimates(agree, spacing_rad=math.radians(40)).size_class == "sized"
    doubted = _replace(agree[1], size_class="branch uncertain",
                       model_caveat="the calibrated case does not describe this record")
    both = combine_estimates([agree[0], doubted, agree[2]], spacing_rad=math.radians(40))
    assert both.size_class == "branch uncertain"
    assert "for some records the calibrated case does not describe this record" in both.answer
    lo, hi = both.extent_interval_rad
    assert math.radians(18.5) < lo < math.radians(20.0) < hi < math.radians(21.5)


def _fit_path(rec, case, limit, *, all_fixed=False):
    from spallkit.calibration.fit import transfer_band
    from spallkit.calibration.parameters import parameters_of, plan_fit
    from spallkit.calibration.settings import DEFAULT_SETTINGS
    from spallkit.calibration.transfer import fit_transfer_path

    st = replace(DEFAULT_SETTINGS, transfer_max_fitted_damping_ratio=limit)
    keys = [p.key for p in parameters_of(case)] if all_fixed else ()
    plan = plan_fit(case, fixed=keys, settings=st)
    return fit_transfer_path([rec], case, plan, [None], transfer_band(case, settings=st),
                             ["b"], settings=st)


@pytest.fixture(scope="module")
def two_mode_baseline():
    case = paper_case().with_defect(None)
    return case, _baseline(case, TransferPath((1200.0, 6000.0), (0.04, 0.01), (1.5, 1.0)))


@pytest.mark.parametrize("all_fixed", [False, True])
def test_a_mode_damped_beyond_the_limit_is_left_out(two_mode_baseline, all_fixed):
    """A housing mode is kept only while the fit leaves it damped like a structure: past
    ``transfer_max_fitted_damping_ratio`` it is left out (``TransferFit.left_out``) and
    the rest fitted again, with the assembly free or fixed. Here the limit is set between
    the housing's two dampings, 0.04 and 0.01 (each fitted to 25 %)."""
    case, rec = two_mode_baseline
    both = _fit_path(rec, case, 0.075, all_fixed=all_fixed)
    assert both.path.n_modes == 2 and both.left_out == ()
    one = _fit_path(rec, case, 0.025, all_fixed=all_fixed)
    (f_out, z_out), = one.left_out
    assert abs(f_out / 1200.0 - 1) < 0.01 and 0.025 < z_out < 0.05
    assert one.path is not None and one.path.n_modes == 1
    assert abs(one.path.frequency_hz[0] / 6000.0 - 1) < 0.01
    assert max(one.path.damping_ratio) <= 0.025


def test_every_mode_left_out_leaves_the_assembly_alone(two_mode_baseline):
    """Where every mode found is too broad, there is no path, the fit is the assembly's
    own (as if no mode had been tried) and the refusal names the modes left out."""
    from spallkit.calibration.settings import DEFAULT_SETTINGS

    case, rec = two_mode_baseline
    none = _fit_path(rec, case, 0.005)
    assert none.path is None and len(none.left_out) == 2
    assert none.chi2 == none.chi2_without
    assert "too broad for a housing mode" in none.note
    # without a path the modes behind this housing are not seen: refused, and why
    with pytest.raises(CalibrationError, match=r"left out of the path \(damped beyond "
                       r"0.005, too broad for a housing mode: taken for the model's "
                       r"misfit\): 1\d\d\d Hz \(zeta 0\.0\d\d\), 6\d\d\d Hz"):
        calibrate([rec], case, names=["b"], settings=replace(
            DEFAULT_SETTINGS, transfer_max_fitted_damping_ratio=0.005))
