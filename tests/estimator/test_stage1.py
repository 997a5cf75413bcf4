"""Stage 1 of the estimator on signals whose answer is known by construction."""

import math

import numpy as np
import pytest

from spallkit import Signal, paper_case
from spallkit.estimator.forward import ForwardModel
from spallkit.estimator.prepare import run_stage1
from spallkit.estimator.stage1 import (
    chance_db,
    fault_check,
    settled_start,
    tiled_envelope,
    time_events,
    track_passes,
)
from spallkit.signal import combined_envelope

FS = 32768.0
F_PASS = 71.8


def pulse_envelope(gap: float, *, seconds: float = 1.0, phase: float = 0.1, tau_s=4e-4,
                   ratio_b: float = 0.7, jitter: float = 0.0, seed: int = 0):
    """A squared envelope of two event trains per pass: a sharp rise then an exponential
    decay, the second ``gap`` of a pass after the first; a small noise floor."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * FS)) / FS
    env = 0.01 + 0.001 * rng.random(t.size)
    period = 1.0 / F_PASS
    for n in range(int(seconds * F_PASS) + 1):
        for offset, height in ((phase, 1.0), (phase + gap, ratio_b)):
            t0 = (n + offset) * period + jitter * rng.normal() * period
            on = t >= t0
            env[on] += height * np.exp(-(t[on] - t0) / tau_s)
    return env


@pytest.mark.parametrize("gap", [0.2, 0.45, 0.7])
def test_time_events_recovers_the_gap_of_two_pulse_trains(gap):
    # Tolerance: onsets are interpolated between samples; 456 samples per pass, so a
    # sample is 0.0022 of a pass; the median over ~70 passes is better than one sample.
    # A is the earlier event in the tracked phase, whose zero is arbitrary: g or 1 - g.
    env = pulse_envelope(gap)
    tm = time_events(env, FS, F_PASS)
    assert min(abs(tm.gap_fraction - gap), abs(tm.gap_fraction - (1 - gap))) < 0.0025
    assert tm.pass_period_s == pytest.approx(1 / F_PASS, rel=1e-3)
    assert tm.n_passes >= 65
    assert 0.6 < tm.separation <= 1.0  # the second train is 0.7 of the first


def test_time_events_with_jitter_reports_a_standard_error():
    # Timing jitter of 0.5 % of a pass per event: the gap's spread is 0.7 %, its median's
    # standard error ~ 1.25 * 0.007 / sqrt(70) ~ 0.001; allow a factor of 3 either way.
    env = pulse_envelope(0.3, jitter=0.005, seed=3)
    tm = time_events(env, FS, F_PASS)
    assert min(abs(tm.gap_fraction - 0.3), abs(tm.gap_fraction - 0.7)) < 0.004
    assert 0.0003 < tm.gap_std_error < 0.003


def test_track_passes_counts_one_cycle_per_pass():
    env = pulse_envelope(0.4)
    cycles = track_passes(env, FS, F_PASS)
    # away from the filter's edges, the count grows at the pass rate
    mid = slice(int(0.2 * FS), int(0.8 * FS))
    rate = np.polyfit(np.arange(env.size)[mid] / FS, cycles[mid], 1)[0]
    assert rate == pytest.approx(F_PASS, rel=2e-3)


def test_a_tiled_pass_is_tracked_as_the_middle_of_a_long_repetition():
    # One pass of a synthetic record, handled as a periodic steady state, against the same
    # pass tiled into a long record and analysed as a recording: the middle passes agree
    # (filter start-up long decayed; the tracking band's slowest pole, at 0.75 f_pass,
    # decays within a few passes), and the pass count turns once a pass.
    m = 456
    fs = F_PASS * m
    one = pulse_envelope(0.3, seconds=1.0 / F_PASS)[:m]
    period = [np.sin(2 * np.pi * 3000.0 * np.arange(m) / fs) * one, None]
    n = 60 * m
    chans, filtered, env, cycles = tiled_envelope(period, fs, (1000.0, 6000.0), n)
    assert chans[1] is None and filtered[1] is None and env.size == cycles.size == n
    long = np.tile(period[0], 60)
    filt_l, env_l = combined_envelope([long, None], fs, (1000.0, 6000.0))
    cyc_l = track_passes(env_l, fs, F_PASS)
    mid = slice(28 * m, 32 * m)
    np.testing.assert_array_equal(chans[0], long[:n])
    # the band-passed signal is local: the long record's filter edges have decayed here
    np.testing.assert_allclose(filtered[0][mid], filt_l[0][mid], rtol=0,
                               atol=1e-9 * np.abs(filt_l[0][mid]).max())
    # the long record's filter edges leak into its envelope through the Hilbert transform
    # (see tests/signal/test_filters_spectra.py): 1e-4 of the level at this length
    np.testing.assert_allclose(env[mid] / env[mid].mean(), env_l[mid] / env_l[mid].mean(),
                               rtol=0, atol=1e-4 * env[mid].max() / env[mid].mean())
    # the same leak moves the long record's tracked phase by ~3e-5 of a pass
    offset = cyc_l[mid] - cycles[mid]
    np.testing.assert_allclose(offset, np.round(offset[0]), atol=1e-4)
    np.testing.assert_allclose(np.diff(cycles[::m]), 1.0)


def test_fault_check_sees_a_pulse_train_and_not_noise():
    env = pulse_envelope(0.3)
    fc = fault_check(env, FS, fault_hz=F_PASS, other_hz=108.2)
    assert fc.detected and fc.frequency_hz == pytest.approx(F_PASS, rel=0.01)
    noise = np.random.default_rng(1).exponential(size=env.size)
    assert not fault_check(noise, FS, fault_hz=F_PASS, other_hz=108.2).detected


def test_chance_level_rises_with_the_bins_searched():
    # P(max of n exponential bins > T mean) = 1 - (1 - e^-T)^n: more bins, higher bar
    assert chance_db(10, 1e-3) < chance_db(100, 1e-3)
    t = 10 ** (chance_db(1, 0.01) / 10) * math.log(2.0)
    assert math.exp(-t) == pytest.approx(0.01, rel=1e-9)


def test_settled_start_skips_a_start_up_burst():
    rng = np.random.default_rng(2)
    t = np.arange(int(FS)) / FS
    x = rng.normal(size=t.size) + 30 * np.exp(-t / 0.05) * np.sin(2 * np.pi * 3000 * t)
    band = (1000.0, 6000.0)
    skip = settled_start([x, None], FS, band, F_PASS)
    # the burst's pass-averaged power falls below twice the median after ~0.17 s
    assert 0.12 < skip / FS < 0.25
    quiet = settled_start([rng.normal(size=t.size), None], FS, band, F_PASS)
    assert quiet == int(0.05 * FS)  # the minimum skip only


def test_run_stage1_on_noise_detects_nothing_and_times_nothing():
    model = ForwardModel(paper_case())
    rec = Signal(FS, None, np.random.default_rng(4).normal(size=int(FS)))
    s1 = run_stage1(rec, model)
    assert not s1.detected and s1.timing is None
    assert s1.band_hz == model.analysis_band(FS)
    assert s1.fault_info["expected_hz"] == pytest.approx(model.frequencies.bpfo_hz)


def test_run_stage1_decimates_fast_records():
    model = ForwardModel(paper_case())
    fs = 4 * FS
    rec = Signal(fs, None, np.random.default_rng(5).normal(size=int(fs)))
    s1 = run_stage1(rec, model)
    assert s1.sample_rate_hz < fs / 2  # analysed at a rate set by the band, not the file
    assert s1.band_hz[1] <= 0.45 * s1.sample_rate_hz


def _onsets_one_by_one(env, cycles, t, centers, half_win, onset_level, fs):
    """The definition, window by window (the loop the vectorised _onsets replaced)."""
    out = np.full(centers.shape, np.nan)
    for idx, c in np.ndenumerate(centers):
        i0, i1 = np.searchsorted(cycles, [c - half_win, c + half_win])
        if i1 - i0 < 3:
            continue
        seg = env[i0:i1]
        j = int(np.argmax(seg))
        thr = onset_level * (seg[j] + float(np.min(seg[:j + 1])))
        k = int(np.argmax(seg[:j + 1] >= thr))
        if k == 0:
            out[idx] = t[i0]
            continue
        frac = (thr - seg[k - 1]) / max(seg[k] - seg[k - 1], 1e-300)
        out[idx] = t[i0 + k] - (1.0 - frac) / fs
    return out


def test_vectorised_onsets_equal_the_window_by_window_definition():
    from spallkit.estimator.stage1 import _onsets

    rng = np.random.default_rng(3)
    fs = 32768.0
    for trial in range(20):
        n = int(rng.integers(200, 6000))
        t = np.arange(n) / fs
        f_pass = rng.uniform(40.0, 200.0)
        cycles = f_pass * t + 0.01 * np.sin(2 * np.pi * 3.0 * t) + rng.uniform(0, 1)
        if trial % 3 == 1:  # a tracking glitch: the pass count steps back for a while
            k = int(rng.integers(n // 4, n // 2))
            cycles[k:] -= rng.uniform(0.1, 0.6)
        # impulsive events with ring-down over noise; flat stretches too (ties)
        env = rng.exponential(0.2, n)
        env[rng.integers(0, n, 30)] += rng.uniform(1, 20, 30)
        if trial % 4 == 0:
            env[: n // 3] = 1.0
        pa, pb = np.sort(rng.uniform(0, 1, 2))
        bases = np.ceil(cycles[0]) + np.arange(max(int(cycles[-1] - cycles[0]) - 1, 0))
        centers = bases[:, None] + np.array([pa, pb])
        half = 0.5 * min(pb - pa, 1 - (pb - pa)) * 0.8
        got, _ = _onsets(env, cycles, t, centers, half, 0.5, fs)
        want = _onsets_one_by_one(env, cycles, t, centers, half, 0.5, fs)
        assert np.array_equal(got, want, equal_nan=True), trial
