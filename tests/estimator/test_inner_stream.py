"""The record generator of the inner-race benchmark (``benchmarks/bench_inner.py``).

An inner-race spall passes the balls at ``BPFI = N_b (f_s - f_c)`` and, turning with the
shaft through the load zone once a revolution, modulates its impacts at ``f_s`` (the
sidebands ``BPFI +- f_s``; Randall & Antoni, MSSP 25 (2011) 485, Sec. 2.2). So the envelope
of a generated record must show its strongest fault series at the BPFI of the speed it was
simulated at (not of the nominal speed the estimator is told), with shaft-speed sidebands;
the same draws with an outer-race defect must show BPFO instead.
"""

from __future__ import annotations

import numpy as np
import pytest
from benchmarks.bench_inner import inner_record

from spallkit.casefile import paper_case
from spallkit.model.bearing import characteristic_frequencies
from spallkit.signal import combined_envelope
from spallkit.signal.spectra import envelope_spectrum

#: the window of a fault line: 1 % slip moves the balls, the lines stay within it
WIDTH = 0.01
SPEED_ERROR = 0.02


def _line(freq, psd, f0):
    """Strongest bin within ``f0 (1 +- WIDTH)``: (frequency, power)."""
    band = (freq >= f0 * (1 - WIDTH)) & (freq <= f0 * (1 + WIDTH))
    i = int(np.argmax(psd[band]))
    return float(freq[band][i]), float(psd[band][i])


def _envelope_spectrum(signal):
    # the paper case's rigid-body modes ring near 2.5-4 kHz at each impact; the band
    # starts well above the fault orders and stops short of the integrator's output rate
    _, env = combined_envelope(signal.channels, signal.sample_rate_hz, (1000.0, 12000.0))
    es = envelope_spectrum(env, signal.sample_rate_hz, padding=8)  # 1/8 Hz bins for 1 s
    return es.frequency_hz, es.psd


def _families(freq, psd, f):
    """The strongest of the first two harmonics of each fault series: (frequency of its
    fundamental, power). Higher harmonics are left out: 3 BPFO lies within 0.4 % of 2 BPFI
    on the paper's bearing."""
    out = {}
    for name, f0 in (("BPFI", f.bpfi_hz), ("BPFO", f.bpfo_hz), ("2xBSF", 2 * f.ball_spin_hz)):
        (f1, p1), (f2, p2) = _line(freq, psd, f0), _line(freq, psd, 2 * f0)
        out[name] = (f1, p1) if p1 >= p2 else (f2 / 2, p2)
    return out


@pytest.mark.parametrize("index", [0, 1, 2])
def test_the_envelope_shows_bpfi_at_the_true_speed_with_shaft_sidebands(index):
    base = paper_case()
    signal, case, truth = inner_record(np.random.default_rng([7, index]), base,
                                       speed_error=SPEED_ERROR)
    true = characteristic_frequencies(base.bearing, truth["shaft_speed_hz"])
    nominal = characteristic_frequencies(base.bearing, case.operating.shaft_speed_hz)
    freq, psd = _envelope_spectrum(signal)
    fam = _families(freq, psd, true)
    assert max(fam, key=lambda k: fam[k][1]) == "BPFI", fam
    f_found = fam["BPFI"][0]
    assert abs(f_found / true.bpfi_hz - 1) < WIDTH
    # the nominal BPFI is 2 % away: the record was simulated at the true speed
    assert abs(f_found - true.bpfi_hz) < abs(f_found - nominal.bpfi_hz)
    floor = np.median(psd[(freq > 0.3 * true.bpfo_hz) & (freq < 6 * true.bpfi_hz)])
    assert 10 * np.log10(fam["BPFI"][1] / floor) > 15.0  # a line, not a noise bin (below)
    sidebands = [_line(freq, psd, n * true.bpfi_hz + sign * true.shaft_hz)[1]
                 for n in (1, 2) for sign in (-1, 1)]
    # the bins of a noise envelope spectrum are exponential, the median ln 2 times the mean:
    # one exceeds 15 dB over the median (21.9 times the mean) with probability 3e-10
    assert 10 * np.log10(max(sidebands) / floor) > 15.0, 10 * np.log10(max(sidebands) / floor)


def test_the_same_draws_on_the_outer_race_show_bpfo():
    base = paper_case()
    signal, _, truth = inner_record(np.random.default_rng([7, 0]), base,
                                    speed_error=SPEED_ERROR, race="outer")
    assert truth["race"] == "outer"
    fam = _families(*_envelope_spectrum(signal),
                    characteristic_frequencies(base.bearing, truth["shaft_speed_hz"]))
    assert max(fam, key=lambda k: fam[k][1]) == "BPFO", fam


def test_the_estimator_is_given_the_nominal_speed_and_no_defect():
    base = paper_case()
    signal, case, truth = inner_record(np.random.default_rng([7, 3]), base, duration_s=0.2,
                                       speed_error=SPEED_ERROR)
    assert case.operating.shaft_speed_hz == truth["nominal_shaft_speed_hz"]
    assert truth["shaft_speed_hz"] == pytest.approx(
        (1 + SPEED_ERROR) * truth["nominal_shaft_speed_hz"], rel=1e-12)
    assert case.defect is None
    assert case.operating.load_y_N == truth["load_y_N"] < 0.0
    assert case.operating.slip_percent == 1.0
    assert truth["race"] == "inner"
    assert 10.0 <= truth["extent_deg"] <= 100.0 and 30.0 <= truth["depth_um"] <= 100.0
    assert signal.n_samples == round(0.2 * signal.sample_rate_hz)


def _draw(seed, index):
    signal, _, truth = inner_record(np.random.default_rng([seed, index]), paper_case(),
                                    duration_s=0.2)
    present = [x for x in signal.channels if x is not None]
    return np.concatenate(present), truth


def test_a_seed_reproduces_its_records_and_other_seeds_differ():
    a, truth_a = _draw(11, 0)
    b, truth_b = _draw(11, 0)
    np.testing.assert_array_equal(a, b)
    assert truth_a == truth_b
    for other in ((12, 0), (11, 1)):
        c, truth_c = _draw(*other)
        assert truth_c["extent_deg"] != truth_a["extent_deg"]
        assert c.shape != a.shape or not np.array_equal(c, a)
