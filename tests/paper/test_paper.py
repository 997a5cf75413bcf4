"""`spallkit paper`: the paper's case study (Section 4, Figs. 2 to 5), checked on the data
behind the figures (results.nc, summary.json), not on pixels. One --quick run serves all
tests (0.3 s records, about 20 entry-exit events per defect, 2 deg cage grid)."""

from __future__ import annotations

import base64
import copy
import json
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import typer
import xarray as xr
from typer.testing import CliRunner

from spallkit.casefile import paper_case
from spallkit.errors import SpallkitError
from spallkit.paper import run_paper
from spallkit.paper.claims import (
    PAPER_DELTA_T_S,
    PEAK_BAND_HZ,
    evaluate_claims,
    fundamental_period_steps,
)
from spallkit.paper.report import case_rows, render_report
from spallkit.paper.run import MARKER, OUTPUT_FILES, prepare_out_dir

_RUNS: dict[str, tuple[Path, dict]] = {}
_CALLS: dict[str, list] = {"progress": [], "estimator": []}


def _estimator(case, signals):
    """Stand-in for the defect-size estimator: records what it was given."""
    _CALLS["estimator"].append((case, signals))
    return {"extent_deg": 42.0, "confidence": 0.5}


def quick_run(tmp_path_factory) -> tuple[Path, dict]:
    """One quick run per session, shared with test_report_browser."""
    if "quick" not in _RUNS:
        out = tmp_path_factory.mktemp("paper") / "quick"
        summary = run_paper(out, quick=True, estimator=_estimator,
                            progress=lambda f, text: _CALLS["progress"].append((f, text)))
        _RUNS["quick"] = (out, summary)
    return _RUNS["quick"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return quick_run(tmp_path_factory)


@pytest.fixture(scope="module")
def results(run):
    with xr.open_dataset(run[0] / "results.nc") as ds:
        yield ds.load()


def _events(ds, name):
    k = list(ds["defect"].values).index(name)
    return ds.isel(event=np.nonzero(ds["event_defect_index"].values == k)[0])


def test_every_file_is_written(run):
    out, summary = run
    for name in (*OUTPUT_FILES, MARKER):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    for fig in ("fig2", "fig3", "fig4", "fig5"):
        assert (out / f"{fig}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert ET.parse(out / f"{fig}.svg").getroot().tag.endswith("svg")
    assert not list(out.glob("*.part")), "a temporary file was left behind"
    assert json.loads((out / "summary.json").read_text())["claims"] == summary["claims"]
    assert set(summary["files"]) == set(OUTPUT_FILES)


def test_results_are_labelled_with_units(results):
    for name, var in {**results.data_vars, **results.coords}.items():
        if var.dtype.kind in "fiu":
            assert "units" in var.attrs, name
    assert set(results["bearing"].values) == {"defect-free", "20 deg", "60 deg"}
    assert list(results["mode"].values) == ["x1", "x2", "y1", "y2"]
    assert results.attrs["case_sha256"] and "[bearing]" in results.attrs["case_toml"]


def test_spectral_peaks_shift_up_in_x_and_down_in_y(results):
    # Section 4.5, Fig. 5: the largest PSD line of the low-frequency events (1 to 5 kHz)
    f = results["frequency_hz"].values
    band = (f >= PEAK_BAND_HZ[0]) & (f <= PEAK_BAND_HZ[1])
    peak = {(ch, name): f[band][np.argmax(results[f"psd_{ch}"].sel(defect=name).values[band])]
            for ch in ("ax", "ay") for name in ("20 deg", "60 deg")}
    assert peak["ax", "60 deg"] > peak["ax", "20 deg"]
    assert peak["ay", "60 deg"] < peak["ay", "20 deg"]
    # and each peak lies in its defect's mode band of Fig. 3(b, d)
    for ch, mode in (("ax", "x2"), ("ay", "y2")):
        for name in ("20 deg", "60 deg"):
            lo = float(results["mode_f_min_hz"].sel(bearing=name, mode=mode))
            hi = float(results["mode_f_max_hz"].sel(bearing=name, mode=mode))
            res = results.attrs["resolution_hz"]
            assert lo - res <= peak[ch, name] <= hi + res


def test_delta_t_is_the_same_0007_s_for_both_defects(results):
    # Section 4.4 with ERRATA note 11: Delta t = mod(extent, 40 deg) / w_c = 0.007 s.
    fs = results.attrs["sample_rate_hz"]
    f_c = 20.0 / 2.0 * (1.0 - 3.97 / 19.66)  # Eq. (2), paper case
    formula = math.radians(20.0) / (2.0 * math.pi * f_c)
    assert round(formula, 3) == PAPER_DELTA_T_S
    medians = {}
    for name in ("20 deg", "60 deg"):
        ev = _events(results, name)
        assert ev.sizes["event"] >= 10
        static = ev["event_delta_t_static_s"].values
        dynamic = ev["event_delta_t_s"].values
        ramp = float(np.median(ev["event_destress_ramp_s"].values))
        # static solution: onset and end each located to one sample -> 2 samples
        assert np.all(np.abs(static - formula) <= 2.0 / fs + 1e-12)
        # dynamic forces ring at the rigid-body modes after the exit; the event's own width,
        # the destressing ramp (0.6 to 0.8 ms), bounds the shift of the measured ends
        assert np.all(np.abs(dynamic - formula) <= ramp)
        # and it rounds to the printed 0.007 s
        assert abs(np.median(dynamic) - PAPER_DELTA_T_S) <= 0.0005
        medians[name] = float(np.median(dynamic))
    # timing alone cannot tell the defects apart: equal to two samples
    assert abs(medians["20 deg"] - medians["60 deg"]) <= 2.0 / fs + 1e-12


def test_fig4_balls_are_the_papers(results):
    # Fig. 4(e): one ball (j = 9) enters and exits the 20 deg defect; (f): j = 9 enters the
    # 60 deg defect and j = 10 = 1 exits (ERRATA note 13)
    assert int(results["fig4_entering_ball"].sel(defect="20 deg")) == 9
    assert int(results["fig4_exiting_ball"].sel(defect="20 deg")) == 9
    assert int(results["fig4_entering_ball"].sel(defect="60 deg")) == 9
    assert int(results["fig4_exiting_ball"].sel(defect="60 deg")) == 1
    for name in ("20 deg", "60 deg"):
        one = results.sel(defect=name)
        t = one["seg_time_s"].values
        assert t[0] < float(one["fig4_entry_time_s"]) < float(one["fig4_exit_time_s"]) < t[-1]
        # the entering ball loses its load inside the segment, the exiting one regains it
        assert one["seg_Q_entering_N"].values.min() == 0.0
        assert one["seg_Q_exiting_N"].values[-1] > 0.0


def test_balls_in_defect(results):
    # Section 4.2
    n = results["balls_in_defect"]
    assert (int(n.sel(bearing="defect-free").max())) == 0
    assert (int(n.sel(bearing="20 deg").min()), int(n.sel(bearing="20 deg").max())) == (0, 1)
    assert (int(n.sel(bearing="60 deg").min()), int(n.sel(bearing="60 deg").max())) == (1, 2)


def test_stiffness_period_is_40_deg(results):
    # Section 4.3: period of the ball spacing, 40 deg; checked on the full revolution
    step = 360.0 / results.sizes["cage_angle_rad"]
    shift = int(round(40.0 / step))
    for name in ("defect-free", "20 deg", "60 deg"):
        for var in ("k_xx_N_per_m", "k_yy_N_per_m", "k_xy_N_per_m"):
            v = results[var].sel(bearing=name).values
            np.testing.assert_allclose(np.roll(v, -shift), v, rtol=1e-9, atol=1e-6 * np.ptp(v))
            assert fundamental_period_steps(v) * step == pytest.approx(40.0)
        f = results["natural_frequency_hz"].sel(bearing=name, mode="y2").values
        assert fundamental_period_steps(f) * step == pytest.approx(40.0)


def test_fundamental_period_helper():
    x = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    assert fundamental_period_steps(np.sin(9 * x)) == 40
    assert fundamental_period_steps(np.sin(9 * x) + 0.1 * np.sin(x)) == 360
    assert fundamental_period_steps(np.ones(360)) is None


def test_claims_are_all_reproduced_for_the_paper_case(run):
    claims = run[1]["claims"]
    assert len(claims) >= 8
    assert [c["id"] for c in claims if not c["reproduced"]] == []
    assert {"delta_t", "spectrum_shift", "mode_shift", "stiffness_shift", "period",
            "balls_in_defect", "coupling", "frequencies"} <= {c["id"] for c in claims}


def test_claims_follow_the_numbers(run):
    # verdicts are computed, not fixed: contradict the numbers and they flip
    s = copy.deepcopy(run[1])
    d = s["defects"]
    d["20 deg"]["spectrum"], d["60 deg"]["spectrum"] = d["60 deg"]["spectrum"], \
        d["20 deg"]["spectrum"]
    d["60 deg"]["delta_t_s"]["dynamic"]["median"] = 0.0090
    s["bearings"]["60 deg"]["balls_in_defect"] = {"min": 0, "max": 1}
    verdict = {c["id"]: c["reproduced"] for c in evaluate_claims(s)}
    assert not verdict["spectrum_shift"] and not verdict["delta_t"]
    assert not verdict["balls_in_defect"] and verdict["mode_shift"]


def test_report_is_self_contained(run):
    out, summary = run
    html = (out / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//|file:)""", html)
    images = re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    assert len(images) == 4 == html.count("<img ")
    assert all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in images)
    for needle in ("Table 1", "Figure 2", "Figure 3", "Figure 4", "Figure 5", "Estimator",
                   summary["provenance"]["case_sha256"], summary["provenance"]["spallkit_version"],
                   "&Delta;t", "run time"):
        assert needle.lower() in html.lower(), needle
    assert html.count(">reproduced<") == len(summary["claims"])


def test_progress_and_estimator_hooks(run):
    fractions = [f for f, _ in _CALLS["progress"]]
    assert len(fractions) > 10 and fractions[-1] == 1.0
    assert all(b >= a for a, b in zip(fractions, fractions[1:], strict=False))
    assert len(_CALLS["estimator"]) == 2
    for case, signals in _CALLS["estimator"]:
        assert case.defect is None  # the estimator must not see the answer
        assert {"ax_m_per_s2", "ay_m_per_s2"} <= set(signals.data_vars)
        assert signals.attrs["sample_rate_hz"] == 32768.0
    estimates = run[1]["estimates"]
    assert [e["true_extent_deg"] for e in estimates] == [20.0, 60.0]
    html = (run[0] / "report.html").read_text(encoding="utf-8")
    assert "42" in html[html.index('id="estimator"'):]


def test_report_estimator_section(run):
    out, summary = run
    pngs = {f: (out / f"{f}.png").read_bytes() for f in ("fig2", "fig3", "fig4", "fig5")}
    est = [{"true_extent_deg": 20.0, "extent_deg": 21.5, "confidence": 0.9},
           {"true_extent_deg": 60.0, "extent_deg": 57.0, "confidence": 0.7}]
    html = render_report(summary, pngs, case_rows(paper_case()), estimates=est)
    section = html[html.index('id="estimator"'):]
    assert "21.5" in section and "57" in section and "confidence" in section
    assert "Not run" not in section
    # readable headers, not the dictionary keys
    assert "true extent (deg)" in section and "true_extent_deg" not in section


def test_refuses_a_foreign_non_empty_folder(tmp_path):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(SpallkitError, match="not empty") as info:
        run_paper(foreign, quick=True)
    assert "\n" not in str(info.value) and "--force" in str(info.value)
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    prepare_out_dir(foreign, force=True)  # --force: accepted, marker left, nothing deleted
    assert (foreign / MARKER).is_file() and (foreign / "notes.txt").read_text() == "keep me"
    prepare_out_dir(foreign, force=False)  # now it is ours
    a_file = tmp_path / "file"
    a_file.write_text("x")
    with pytest.raises(SpallkitError, match="is a file"):
        prepare_out_dir(a_file, force=True)


def _app() -> typer.Typer:
    from spallkit.cli import app

    return app


def test_command_writes_report_and_prints_summary(tmp_path, paper_file):
    out = tmp_path / "report"
    result = CliRunner().invoke(_app(), ["paper", "--quick", "--out", str(out), "--case",
                                         str(paper_file)])
    assert result.exit_code == 0, result.output
    assert "Delta t" in result.stdout
    assert re.search(r"claims reproduced: (\d+) of \1\b", result.stdout), result.stdout
    assert (out / "report.html").is_file() and (out / MARKER).is_file()
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "Not run" not in html[html.index('id="estimator"'):]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["provenance"]["case_file"] == str(paper_file)
    # the command applies the estimator to both simulated signals and tells them apart
    est = {round(e["true_extent_deg"]): e for e in summary["estimates"]}
    assert est[20]["branch_k"] == 0 and est[60]["branch_k"] == 1
    assert abs(est[20]["extent_deg"] - 20.0) < 1.0 and abs(est[60]["extent_deg"] - 60.0) < 1.0
    # issue 13, item 19: both of the paper's defects recovered confidently, no caveat
    for e in est.values():
        assert e["confidence"] > 0.9 and e["size_class"] == "sized", e
        lo, hi = e["extent_interval_deg"]
        assert lo < e["true_extent_deg"] < hi
    section = html[html.index('id="estimator"'):]
    assert "no candidate reproduces" not in section and "0.50" not in section
    assert "estimated extent (deg)" in section and "90 % interval (deg)" in section


def test_command_refuses_foreign_folder(tmp_path):
    (tmp_path / "x.txt").write_text("x")
    result = CliRunner().invoke(_app(), ["paper", "--quick", "--out", str(tmp_path)])
    assert isinstance(result.exception, SpallkitError)
    assert "--force" in str(result.exception)
    help_text = CliRunner().invoke(_app(), ["paper", "--help"]).stdout
    for option in ("--out", "--case", "--quick", "--force"):
        assert option in help_text
