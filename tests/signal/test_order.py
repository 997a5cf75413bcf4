"""Tachometer pulses, shaft angle and angular resampling against known shaft motions."""

import numpy as np
import pytest

from spallkit.signal import SpeedProfile, TachoResult, angular_resample, tacho_pulses

FS = 10000.0
T = 4.0
F0 = 25.0  # shaft speed at t = 0, Hz; it ramps up 25 % over the record


def revs_of(t):
    """Revolutions of a shaft ramping from F0 to 1.25 F0 over T: the integral of
    F0 (1 + 0.25 t / T)."""
    return F0 * (t + 0.125 * t ** 2 / T)


def time_of_rev(r):
    """Inverse of :func:`revs_of` (the positive root of the quadratic)."""
    a = F0 * 0.125 / T
    return (-F0 + np.sqrt(F0 ** 2 + 4 * a * r)) / (2 * a)


T_S = np.arange(int(FS * T)) / FS
REVS = revs_of(T_S)


@pytest.mark.parametrize("ppr", [1, 4])
def test_edges_of_a_sine_tacho_are_timed_to_a_hundredth_of_a_sample(ppr):
    # a magnetic pick-up: its rising zero crossings at every 1/ppr revolution
    tacho = np.sin(2 * np.pi * ppr * REVS)
    res = tacho_pulses(tacho, FS, pulses_per_rev=ppr, threshold=0.0)
    assert isinstance(res, TachoResult) and res.pulses_per_rev == ppr
    assert res.n_missing == 0 and res.n_spurious == 0
    # t = 0 sits on a crossing with nothing below it before: the first edge is rev 1/ppr
    m = np.arange(1, res.pulse_times_s.size + 1)
    assert res.pulse_times_s.size == int(np.floor(REVS[-1] * ppr))
    truth = time_of_rev(m / ppr)
    assert np.max(np.abs(res.pulse_times_s - truth)) * FS < 0.01


def test_revolutions_and_speed_follow_the_shaft_between_pulses():
    res = tacho_pulses(np.sin(2 * np.pi * REVS), FS)  # default threshold and hysteresis
    inner = (T_S > res.pulse_times_s[0]) & (T_S < res.pulse_times_s[-1])
    # revolutions since the first pulse (rev 1): the monotone cubic through the pulses
    err = res.revolutions_at(T_S[inner]) - (REVS[inner] - 1.0)
    assert np.max(np.abs(err)) < 1e-3
    # linear beyond the pulses, with the end slopes
    ahead = res.revolutions_at(res.pulse_times_s[-1] + 0.01)
    assert ahead == pytest.approx(res.pulse_times_s.size - 1 + 0.01 * F0 * 1.25, rel=1e-3)
    prof = res.speed_profile()
    assert isinstance(prof, SpeedProfile) and prof.source == "tacho"
    # the mean speed over an interval of a linear ramp is the speed at its middle
    truth = F0 * (1 + 0.25 * prof.time_s / T)
    np.testing.assert_allclose(prof.speed_hz, truth, rtol=1e-5)
    assert prof.min_hz == pytest.approx(truth[0], rel=1e-5)
    assert prof.max_hz == pytest.approx(truth[-1], rel=1e-5)


def square_tacho(revs, duty=0.2):
    return np.where(np.mod(revs, 1.0) < duty, 5.0, 0.0)


def test_missing_and_spurious_pulses_are_found_and_repaired():
    clean = tacho_pulses(square_tacho(REVS), FS)
    tacho = square_tacho(REVS)
    tacho[(REVS > 10.0) & (REVS < 10.5)] = 0.0  # pulse 10 lost
    tacho[(REVS > 20.5) & (REVS < 20.503)] = 5.0  # a spike between pulses 20 and 21
    bounce = np.flatnonzero(REVS > 30.0)[0] + 3  # contact bounce just after pulse 30
    tacho[bounce:bounce + 2] = 0.0
    res = tacho_pulses(tacho, FS)
    assert res.n_missing == 1 and res.n_spurious == 2
    assert res.pulse_times_s.size == clean.pulse_times_s.size
    err = np.abs(res.pulse_times_s - clean.pulse_times_s)
    lost = 9  # rev 10 (the first edge found is rev 1)
    assert np.max(np.delete(err, lost)) == 0.0
    # the filled-in pulse: halfway in time across the gap, off by the ramp's curvature
    assert err[lost] < 0.002 / F0
    d = res.to_dict()
    assert d["n_missing"] == 1 and d["n_spurious"] == 2 and d["pulses_per_rev"] == 1


@pytest.mark.parametrize("tacho", [np.zeros(5000), np.r_[np.zeros(2000), 5 * np.ones(3000)],
                                   np.r_[np.zeros(1000), np.ones(1000), np.zeros(1000),
                                         np.ones(1000)]])
def test_a_channel_without_pulses_is_refused(tacho):
    with pytest.raises(ValueError, match="holds no pulses"):
        tacho_pulses(tacho, FS)


def order_fraction(x_angle, samples_per_rev, order):
    """Power fraction within one bin of ``order`` in the spectrum over whole revolutions."""
    n_rev = x_angle.size // samples_per_rev
    p = np.abs(np.fft.rfft(x_angle[:n_rev * samples_per_rev])) ** 2
    k = int(round(order * n_rev))
    return p[k - 1:k + 2].sum() / p[1:].sum()


def test_resampled_order_is_one_line_where_the_time_spectrum_is_smeared():
    rng = np.random.default_rng(0)
    x = np.sin(2 * np.pi * 7 * REVS + 0.4) + 0.1 * rng.normal(size=REVS.size)
    res = tacho_pulses(np.sin(2 * np.pi * REVS) + 0.01 * rng.normal(size=REVS.size), FS)
    x_angle, grid = angular_resample(x, FS, res.revolutions_at(T_S), samples_per_rev=64)
    np.testing.assert_allclose(np.diff(grid), 1 / 64)
    assert order_fraction(x_angle, 64, 7.0) > 0.9
    p = np.abs(np.fft.rfft(x)) ** 2
    k = int(np.argmax(p))
    assert p[k - 1:k + 2].sum() / p[1:].sum() < 0.1  # 175 to 219 Hz: many bins
    # a speed profile drives it as well (the tacho's, integrated)
    prof = res.speed_profile()
    x2, _ = angular_resample(x, FS, prof.revolutions_at(T_S), samples_per_rev=64)
    assert order_fraction(x2, 64, 7.0) > 0.9


def test_content_that_would_alias_in_angle_is_filtered_out():
    # 64 samples a revolution at 25 rev/s is 1600 a second: 3 kHz would fold to order ~10
    x = np.sin(2 * np.pi * 7 * REVS) + np.sin(2 * np.pi * 3000.0 * T_S)
    x_angle, _ = angular_resample(x, FS, REVS, samples_per_rev=64)
    assert order_fraction(x_angle[200:-200], 64, 7.0) > 0.99


@pytest.mark.parametrize("revs, spr, match", [
    (np.r_[REVS[:100], REVS[100:][::-1]][:REVS.size], 64, "increasing"),
    (REVS, 2, "samples_per_rev"), (REVS[:-1], 64, "one length")])
def test_angular_resample_refuses_bad_input(revs, spr, match):
    with pytest.raises(ValueError, match=match):
        angular_resample(np.zeros(REVS.size), FS, revs, samples_per_rev=spr)


def test_angular_resample_refuses_non_finite_samples():
    x = np.zeros(REVS.size)
    x[5] = np.inf
    with pytest.raises(ValueError, match="NaN"):
        angular_resample(x, FS, REVS, samples_per_rev=64)


@pytest.mark.parametrize("times, ppr, match", [([0.0, 1.0], 1, "at least 3"),
                                               ([0.0, 2.0, 1.0], 1, "increasing"),
                                               ([0.0, 1.0, 2.0], 0, "positive integer")])
def test_tacho_result_refuses_bad_pulses(times, ppr, match):
    with pytest.raises(ValueError, match=match):
        TachoResult(np.array(times), pulses_per_rev=ppr)
