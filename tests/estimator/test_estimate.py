"""The extended-defect size estimator (issue: estimator) on simulated records."""

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from spallkit.errors import SignalError
from spallkit.estimator.estimate import estimate_defect
from spallkit.io import Signal
from spallkit.model.dynamics import simulate

from ..conftest import square

FS = 32768.0


def record(paper, extent, *, snr_db=20.0, seed=5, duration=1.0, race="outer"):
    """A noisy 1 %-slip record of the paper bearing, as a test rig would give it."""
    op = replace(paper.operating, slip_percent=1.0, seed=seed)
    defect = None if extent is None else square(extent, race=race)
    a = simulate(replace(paper, operating=op).with_defect(defect),
                 duration_s=duration).sensor_acceleration.copy()
    rng = np.random.default_rng(seed)
    for ch in range(2):
        a[:, ch] += rng.normal(0.0, a[:, ch].std() / math.sqrt(10 ** (snr_db / 10)), len(a))
    return a


@pytest.fixture(scope="module")
def unknown(paper):
    return paper.with_defect(None)


@pytest.fixture(scope="module")
def records(paper):
    return {e: record(paper, e) for e in (20.0, 60.0)}


def test_tells_the_paper_defects_apart(records, unknown):
    # Section 4.4: same Delta t for 20 and 60 deg; the third feature separates them.
    out = {}
    for extent, a in records.items():
        res = estimate_defect(Signal(FS, a[:, 0], a[:, 1]), unknown)
        assert res.fault["detected"] and res.success
        out[extent] = res
        assert res.extent_deg == pytest.approx(extent, abs=1.0)
        assert res.confidence > 0.8
    assert out[20.0].order == 0 and out[60.0].order == 1
    # Delta t = mod(dphi, 40 deg) / w_c = 0.007 s for both (ERRATA note 11); measured between
    # de- and restressing; 0.2 ms (half a degree of cage travel) of tolerance.
    for res in out.values():
        assert res.delta_t_s == pytest.approx(0.007, abs=2e-4)
        assert res.delta_t_events_s < res.delta_t_s  # events lie inside the edges
    # every candidate it ruled out is reported with a score or a reason
    for res in out.values():
        assert len(res.candidates) >= 3
        assert all(c.note or math.isfinite(c.score) for c in res.candidates)


def test_invariant_to_a_time_shift(records, unknown):
    a = records[60.0]
    shift = int(0.0123 * FS)
    r1 = estimate_defect(Signal(FS, a[:, 0], a[:, 1]), unknown)
    r2 = estimate_defect(Signal(FS, a[shift:, 0], a[shift:, 1]), unknown)
    assert r1.order == r2.order
    assert r1.extent_deg == pytest.approx(r2.extent_deg, abs=0.5)


@pytest.mark.parametrize("channel", ["ax", "ay"])
def test_single_channel(records, unknown, channel):
    a = records[60.0]
    sig = Signal(FS, ax=a[:, 0]) if channel == "ax" else Signal(FS, ay=a[:, 1])
    res = estimate_defect(sig, unknown)
    assert res.order == 1 and res.extent_deg == pytest.approx(60.0, abs=1.5)


def test_healthy_record_is_refused(paper, unknown):
    a = record(paper, None)
    res = estimate_defect(Signal(FS, a[:, 0], a[:, 1]), unknown)
    assert res.fault["detected"] is False and res.extent_deg is None and res.race is None
    assert "no outer-race fault" in res.message


def test_bad_signals_are_refused_before_work(records, unknown):
    a = records[20.0]
    nan = a[:, 1].copy()
    nan[100] = np.nan
    cases = [
        (Signal(FS, ay=nan), "NaN"),
        (Signal(FS, ay=a[:3000, 1]), "ball passes"),
        (Signal(4000.0, ay=a[::8, 1]), "sample rate 4000 Hz is too low"),
        (Signal(FS, ay=np.full(len(a), 1.5)), "constant"),
        (Signal(FS, ay=np.clip(a[:, 1], -20, 20)), "clipped"),
    ]
    for sig, needle in cases:
        with pytest.raises(SignalError, match=needle):
            estimate_defect(sig, unknown)


def test_cli_estimate_json(records, paper_file, tmp_path):
    text = paper_file.read_text()
    case = tmp_path / "unknown.toml"
    case.write_text(text[: text.index("\n[defect]\n")] + text[text.index("\n[simulation]\n"):])
    a = records[60.0]
    sig = tmp_path / "rec.csv"
    t = np.arange(len(a)) / FS
    np.savetxt(sig, np.column_stack([t, a]), delimiter=",", header="t,ax,ay", comments="")
    r = subprocess.run([sys.executable, "-m", "spallkit", "estimate", str(sig), "--case",
                        str(case), "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("extent_deg", "extent_mm", "order", "delta_t_s", "confidence", "candidates",
                "fault"):
        assert key in out
    assert out["fault"]["detected"] is True and out["order"] == 1
    assert {"frequency_hz", "prominence_db"} <= set(out["fault"])
    assert all({"extent_deg", "score"} <= set(c) for c in out["candidates"])


def test_cli_estimate_plot_and_healthy_exit_code(records, paper, paper_file, tmp_path):
    text = paper_file.read_text()
    case = tmp_path / "unknown.toml"
    case.write_text(text[: text.index("\n[defect]\n")] + text[text.index("\n[simulation]\n"):])
    sig = tmp_path / "rec.npz"
    a = records[20.0]
    np.savez(sig, ax=a[:, 0], ay=a[:, 1], sample_rate_hz=np.array([FS]))
    png = tmp_path / "est.png"
    r = subprocess.run([sys.executable, "-m", "spallkit", "estimate", str(sig), "--case",
                        str(case), "--plot", str(png)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    printed = float(r.stdout.split(" deg", 1)[0].split()[-1])  # the headline extent
    assert printed == pytest.approx(20.0, abs=1.0) and png.stat().st_size > 10_000
    healthy = tmp_path / "healthy.npz"
    h = record(paper, None)
    np.savez(healthy, ax=h[:, 0], ay=h[:, 1], sample_rate_hz=np.array([FS]))
    r = subprocess.run([sys.executable, "-m", "spallkit", "estimate", str(healthy), "--case",
                        str(case), "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["fault"]["detected"] is False and out["extent_deg"] is None


@pytest.mark.parametrize("extent", [20.0, 60.0, 100.0])
def test_a_tiled_steady_pass_has_the_features_of_a_long_record(paper, unknown, extent):
    # The synthesizer's premise: without slip the response is periodic in the ball pass, so
    # one steady pass, tiled, gives the features of a whole simulated record. Tolerance: a
    # score of 0.03 is an RMS log-spectral difference of 17 % (the tiled record's events
    # fall on one sub-sample phase every pass, a long record's do not, and the ring-down
    # windows start at the steep onsets); wrong branches score > 1 (benchmark); the gap to
    # 0.1 deg, a tenth of the timing error budget.
    from spallkit.estimator.compare import compare, measure
    from spallkit.estimator.forward import ForwardModel

    model = ForwardModel(unknown)
    freqs = model.frequencies
    band = model.analysis_band(FS)
    case = replace(paper, operating=replace(paper.operating, slip_percent=0.0))
    a = simulate(case.with_defect(square(extent)), duration_s=0.65).sensor_acceleration
    skip = int(0.05 * FS)
    chans = [a[skip:, 0], a[skip:, 1]]
    long = measure(chans, FS, band, freqs.bpfo_hz)
    syn = model.synthesizer(sample_rate_hz=FS, band=band, channels=chans,
                            window_s=long.window_s)
    (one,) = syn.records([math.radians(extent)], [50e-6])
    tiled = measure(one, FS, band, syn.f_pass_read, window_s=long.window_s, tile=syn.n_tile)
    score, parts = compare(long, tiled)
    assert score < 0.03, parts
    s = 360.0 / paper.bearing.n_balls
    assert abs(tiled.timing.gap_fraction - long.timing.gap_fraction) * s < 0.1


def test_a_start_up_transient_is_skipped(records, unknown):
    # An implementation that starts from rest rings at the bearing modes for a while: a
    # decaying 3 kHz burst, ten times the record's level, for its first ~0.15 s.
    a = records[60.0].copy()
    t = np.arange(len(a)) / FS
    burst = 10 * a[:, 1].std() * np.exp(-t / 0.06) * np.sin(2 * np.pi * 3000.0 * t)
    a[:, 0] += burst
    a[:, 1] += burst
    res = estimate_defect(Signal(FS, a[:, 0], a[:, 1]), unknown)
    assert res.analysis_start_s > 0.1  # burst power below the record's after ~0.12 s
    assert res.order == 1 and res.extent_deg == pytest.approx(60.0, abs=1.0)


def test_a_synthesis_is_remembered_and_shared_by_searches_of_the_same_physics(unknown):
    """A candidate asked for again is not simulated again, and a second synthesizer of
    the same machine given the first's memo (the search of a contradicted calibration
    with its frequencies free) simulates nothing it already has; the results are the same
    objects, so the answers cannot differ."""
    from spallkit.estimator.forward import ForwardModel

    model = ForwardModel(unknown)
    band = model.analysis_band(FS)
    chans = [np.zeros(8192), np.zeros(8192)]
    syn = model.synthesizer(sample_rate_hz=FS, band=band, channels=chans, window_s=2e-3)
    e, d = [math.radians(30.0), math.radians(70.0), math.radians(30.0)], [50e-6] * 3
    first = syn.run(e, d)
    assert syn.runs == 2 and first[0] is first[2]
    other = model.synthesizer(sample_rate_hz=FS, band=band, channels=chans, window_s=2e-3,
                              memo=syn.memo)
    again = other.run(e[:2] + [math.radians(50.0)], d)
    assert other.runs == 1 and again[0] is first[0] and again[1] is first[1]
    fresh = model.synthesizer(sample_rate_hz=FS, band=band, channels=chans, window_s=2e-3)
    (alone,) = fresh.run([math.radians(70.0)], [50e-6])
    assert alone[1] == first[1][1]  # the same candidate, simulated anew: the same gap
