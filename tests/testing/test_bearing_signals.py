"""The textbook record generator: its impacts, spectra, levels, tachometer and streams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spallkit.signal import bandpass, envelope_spectrum, squared_envelope
from spallkit.testing import (
    EVALUATION_SEED,
    GEOMETRIES,
    TUNING_SEED,
    RecordSpecError,
    Resonance,
    stream,
    textbook_record,
)
from spallkit.testing.bearing_signals import _ring


def test_fault_orders_match_published_values():
    # MFPT NICE bearing at 25 Hz (the data set's metadata): BPFO 81.125 Hz, BPFI 118.875 Hz,
    # BSF 63.91 Hz (the ball's spin, given to 0.1 %: a ball defect strikes at twice it)
    nice = GEOMETRIES["mfpt_nice"].fault_orders()
    assert 25.0 * nice["outer race"] == pytest.approx(81.125, abs=0.01)
    assert 25.0 * nice["inner race"] == pytest.approx(118.875, abs=0.01)
    assert 25.0 * nice["ball"] == pytest.approx(2 * 63.91, rel=1e-3)
    # CWRU 6205-2RS drive end, per shaft Hz: inner ring 5.4152, outer ring 3.5848, cage
    # 0.39828, rolling element 4.7135 (twice the spin), all given to 5 digits
    cwru = GEOMETRIES["cwru_6205"].fault_orders()
    assert cwru["outer race"] == pytest.approx(3.5848, abs=2e-4)
    assert cwru["inner race"] == pytest.approx(5.4152, abs=2e-4)
    assert cwru["ball"] == pytest.approx(4.7135, abs=2e-4)
    assert cwru["cage"] == pytest.approx(0.39828, abs=5e-5)


def test_ring_equals_direct_evaluation_at_subsample_times():
    # the recursion of _ring against the decaying sinusoids summed directly
    rng = np.random.default_rng(3)
    fs, n = 10000.0, 3000
    times = np.sort(rng.uniform(0.0, 0.25, 12))
    amps = rng.uniform(0.5, 2.0, 12)
    res = (Resonance(2345.6, 0.05, 1.0), Resonance(1234.5, 0.03, 0.4))
    t = np.arange(n) / fs
    direct = np.zeros(n)
    for tk, a in zip(times, amps, strict=True):
        tau = t - tk
        on = tau >= 0
        for r in res:
            w = 2 * np.pi * r.frequency_hz
            direct[on] += (r.relative_amplitude * a * np.exp(-r.damping_ratio * w * tau[on])
                           * np.sin(w * math.sqrt(1 - r.damping_ratio ** 2) * tau[on]))
    assert np.allclose(_ring(times, amps, fs, n, res), direct, atol=1e-9)


@pytest.mark.parametrize("fault", ["outer race", "inner race", "ball", "cage"])
def test_constant_speed_impacts_sit_at_the_fault_period(fault):
    rec = textbook_record(np.random.default_rng(11), fault=fault, sample_rate_hz=20000.0,
                          duration_s=6.0, shaft_speed_hz=40.0,
                          geometry=GEOMETRIES["cwru_6205"], slip_percent=1.0)
    tr = rec.truth
    period = 1.0 / tr.fault_frequency_hz
    gaps = np.diff(tr.impact_times_s)
    # each gap is period x (1 + 1 % N(0, 1)): the mean within 4 standard errors, the spread
    # within 25 % of 1 % (at least 20 gaps: sampling error of a std below 16 %)
    assert gaps.size >= 20
    assert abs(gaps.mean() - period) < 4 * 0.01 * period / math.sqrt(gaps.size)
    assert gaps.std() / period == pytest.approx(0.01, rel=0.25)
    assert tr.fault_frequency_hz == pytest.approx(tr.fault_order * 40.0, rel=1e-12)


@pytest.mark.parametrize("profile", ["ramp", "fluctuating"])
def test_impacts_keep_the_fault_order_when_the_speed_varies(profile):
    rec = textbook_record(np.random.default_rng(5), fault="outer race", sample_rate_hz=25600.0,
                          duration_s=4.0, shaft_speed_hz=20.0, speed_profile=profile,
                          geometry=GEOMETRIES["mfpt_nice"], pulses_per_rev=1)
    tr = rec.truth
    revolutions = tr.mean_shaft_speed_hz * rec.duration_s
    # one strike per 1/order revolution; the slip walk moves the last by well under one
    assert abs(tr.impact_times_s.size - tr.fault_order * revolutions) <= 2
    assert tr.mean_shaft_speed_hz == pytest.approx(20.0, rel=2e-3)
    assert abs(tr.nominal_shaft_speed_hz / tr.mean_shaft_speed_hz - 1) <= 0.02 + 1e-12
    # the strikes follow the speed: more of them per second where the shaft turns faster
    # (ramp: about 10-25 % more in the last quarter than in the first, or fewer)
    if profile == "ramp":
        first = np.sum(tr.impact_times_s < 1.0)
        last = np.sum(tr.impact_times_s > 3.0)
        change = tr.speed_change_percent / 100.0
        assert last / first == pytest.approx((1 + 0.375 * change) / (1 - 0.375 * change),
                                             abs=0.04)


def _envelope_peak(rec, low_hz, high_hz, band):
    env = squared_envelope(bandpass(rec.accel_m_per_s2, rec.sample_rate_hz, *band))
    es = envelope_spectrum(env, rec.sample_rate_hz)
    f, p = es.frequency_hz, es.psd
    sel = (f >= low_hz) & (f <= high_hz)
    return float(f[sel][np.argmax(p[sel])]), f, p


@pytest.mark.parametrize("name", list(GEOMETRIES))
def test_envelope_spectrum_of_a_clean_outer_race_record_peaks_at_bpfo(name):
    res = (Resonance(3000.0, 0.04, 1.0),)
    rec = textbook_record(np.random.default_rng(2), fault="outer race", sample_rate_hz=20000.0,
                          duration_s=4.0, shaft_speed_hz=25.0, geometry=GEOMETRIES[name],
                          snr_db=math.inf, resonances=res, n_transients=0)
    bpfo = rec.truth.fault_frequency_hz
    peak, f, _ = _envelope_peak(rec, 0.5 * bpfo, 4.5 * bpfo, (2000.0, 4000.0))
    assert abs(peak - bpfo) <= 1.5 * (f[1] - f[0])


def test_envelope_spectrum_of_an_inner_race_record_has_shaft_sidebands():
    rec = textbook_record(np.random.default_rng(4), fault="inner race", sample_rate_hz=20000.0,
                          duration_s=4.0, shaft_speed_hz=30.0, geometry=GEOMETRIES["cwru_6205"],
                          snr_db=6.0, resonances=(Resonance(4000.0, 0.03, 1.0),),
                          machine_to_bearing_db=10.0, n_transients=0)
    bpfi = rec.truth.fault_frequency_hz
    peak, f, p = _envelope_peak(rec, 0.8 * bpfi, 1.2 * bpfi, (3000.0, 5000.0))
    df = f[1] - f[0]
    assert abs(peak - bpfi) <= 1.5 * df
    # the load zone modulates at the shaft speed: lines at BPFI +- 30 Hz stand out of the
    # median level around them
    floor = np.median(p[(f > 0.5 * bpfi) & (f < 1.5 * bpfi)])
    for side in (bpfi - 30.0, bpfi + 30.0):
        near = np.abs(f - side) <= 1.5 * df
        assert p[near].max() > 10 * floor


@pytest.mark.parametrize(("fault", "name"), [("ball", "cwru_6205"), ("cage", "mfpt_nice"),
                                             ("ball", "angular_15deg")])
def test_envelope_spectrum_has_a_line_at_the_ball_and_cage_fault_frequencies(fault, name):
    rec = textbook_record(np.random.default_rng(7), fault=fault, sample_rate_hz=25600.0,
                          duration_s=4.0, shaft_speed_hz=30.0, geometry=GEOMETRIES[name],
                          snr_db=6.0, resonances=(Resonance(5000.0, 0.04, 1.0),),
                          machine_to_bearing_db=10.0, n_transients=0)
    f_fault = rec.truth.fault_frequency_hz
    _, f, p = _envelope_peak(rec, 1.0, 2.0, (4000.0, 6000.0))
    df = f[1] - f[0]
    near = np.abs(f - f_fault) <= 1.5 * df
    around = (np.abs(f - f_fault) > 3 * df) & (np.abs(f - f_fault) < 0.3 * f_fault)
    assert p[near].max() > 10 * np.median(p[around])
    if fault == "ball":  # modulated at the cage speed: FTF lines too
        ftf = rec.truth.geometry.fault_orders()["cage"] * rec.truth.mean_shaft_speed_hz
        assert p[np.abs(f - ftf) <= 1.5 * df].max() > 10 * np.median(p[around])


def test_snr_and_machine_level_are_as_stated_and_parts_add_up():
    rec = textbook_record(np.random.default_rng(8), fault="ball", sample_rate_hz=12000.0,
                          duration_s=2.0, shaft_speed_hz=15.0, geometry=GEOMETRIES["cwru_6203"],
                          speed_profile="fluctuating", keep_parts=True)
    parts, tr = rec.parts, rec.truth
    assert -6.0 <= tr.snr_db <= 6.0 and 5.0 <= tr.machine_to_bearing_db <= 30.0

    def power(x):
        return float(np.mean(x ** 2))

    assert 10 * math.log10(power(parts["bearing"]) / power(parts["noise"])) == pytest.approx(
        tr.snr_db, abs=1e-9)
    assert 10 * math.log10(power(parts["machine"]) / power(parts["bearing"])) == pytest.approx(
        tr.machine_to_bearing_db, abs=1e-9)
    assert np.allclose(sum(parts.values()), rec.accel_m_per_s2, rtol=0, atol=1e-12)


def test_healthy_record_has_no_strikes_but_the_rest():
    rec = textbook_record(np.random.default_rng(9), fault="none", sample_rate_hz=12000.0,
                          duration_s=2.0, shaft_speed_hz=15.0, geometry=GEOMETRIES["mfpt_nice"],
                          keep_parts=True)
    tr = rec.truth
    assert tr.fault_order is None and tr.fault_frequency_hz is None and tr.snr_db is None
    assert tr.impact_times_s.size == 0 and not rec.parts["bearing"].any()
    assert rec.parts["machine"].std() > 0 and rec.parts["noise"].std() > 0


@pytest.mark.parametrize(("profile", "ppr", "missing"),
                         [("constant", 1, 0), ("ramp", 60, 3), ("fluctuating", 7, 1)])
def test_tacho_pulse_count_matches_revolutions(profile, ppr, missing):
    rec = textbook_record(np.random.default_rng(6), fault="cage", sample_rate_hz=48000.0,
                          duration_s=3.0, shaft_speed_hz=35.0, geometry=GEOMETRIES["cwru_6205"],
                          speed_profile=profile, pulses_per_rev=ppr, missing_pulses=missing)
    high = rec.tacho > 0.5 * 5.0
    rising = int(np.count_nonzero(high[1:] & ~high[:-1]))
    expected = rec.truth.mean_shaft_speed_hz * rec.duration_s * ppr - missing
    assert abs(rising - expected) <= 1.0
    assert len(rec.truth.missing_pulses) == missing and rec.pulses_per_rev == ppr
    sig = rec.to_signal()
    assert sig.tacho is rec.tacho and sig.ay is rec.accel_m_per_s2


def test_too_many_pulses_for_the_rate_is_refused():
    with pytest.raises(RecordSpecError, match="pulses per revolution"):
        textbook_record(np.random.default_rng(0), fault="none", sample_rate_hz=12000.0,
                        duration_s=1.0, shaft_speed_hz=50.0, geometry=GEOMETRIES["mfpt_nice"],
                        pulses_per_rev=60)
    with pytest.raises(RecordSpecError, match="fault"):
        textbook_record(np.random.default_rng(0), fault="outer", sample_rate_hz=12000.0,
                        duration_s=1.0, shaft_speed_hz=50.0, geometry=GEOMETRIES["mfpt_nice"])


def test_streams_are_reproducible_and_seeds_differ():
    short = {"duration_s": (1.0, 1.5), "sample_rates_hz": (12000.0, 20000.0)}
    a, b = stream(TUNING_SEED, 4, **short), stream(TUNING_SEED, 6, **short)
    for i in range(4):
        ra, rb = a[i], b[i]  # a record does not depend on the stream's length
        assert np.array_equal(ra.accel_m_per_s2, rb.accel_m_per_s2)
        assert ra.to_dict() == rb.to_dict()
    assert TUNING_SEED != EVALUATION_SEED
    other = stream(EVALUATION_SEED, 4, **short)
    for i in range(4):
        assert not np.array_equal(a[i].accel_m_per_s2[:100], other[i].accel_m_per_s2[:100])
    assert len(list(a)) == 4 and len(a[1:3]) == 2


def test_stream_draws_from_the_given_ranges():
    s = stream(1, 30, faults=("outer race", "none"), speed_profiles=("ramp",),
               geometries=("cwru_6205",), duration_s=(1.0, 1.0), sample_rates_hz=(12000.0,),
               tacho_probability=1.0)
    recs = list(s)
    assert {r.truth.fault for r in recs} == {"outer race", "none"}
    assert all(r.truth.speed_profile == "ramp" and r.tacho is not None for r in recs)
    assert all(10.0 <= abs(r.truth.speed_change_percent) <= 25.0 for r in recs)
    assert all(r.truth.geometry.name == "cwru_6205" for r in recs)
    with pytest.raises(RecordSpecError, match="no range named"):
        stream(1, 3, fault=("ball",))
