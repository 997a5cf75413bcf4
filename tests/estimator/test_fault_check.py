"""Stage 1 on records that spallkit's model did not make: the classic impulse model of a
localised fault (McFadden and Smith 1984; Randall and Antoni 2011, Section 2), single
channel, at rig sample rates. The estimator must confirm an outer-race fault and refuse
inner-race and healthy records, whatever model made them."""

import math

import numpy as np
import pytest

from spallkit.estimator.estimate import estimate_defect
from spallkit.estimator.stage1 import fault_check
from spallkit.io import Signal
from spallkit.model.bearing import characteristic_frequencies
from spallkit.signal import combined_envelope


def impulse_record(fs, f_fault, f_shaft, *, seconds=2.0, f_res=3000.0, zeta=0.05,
                   jitter=0.01, shaft_modulation=0.0, snr_db=5.0, seed=0):
    """Impulses at ``f_fault`` (1 % random jitter, as slip gives) exciting a resonance,
    amplitude-modulated at the shaft rate for an inner-race fault, plus shaft harmonics
    and white noise."""
    rng = np.random.default_rng(seed)
    n = int(seconds * fs)
    t = np.arange(n) / fs
    wn = 2 * math.pi * f_res
    th = np.arange(int(0.02 * fs)) / fs
    h = np.exp(-zeta * wn * th) * np.sin(wn * math.sqrt(1 - zeta ** 2) * th)
    x = np.zeros(n)
    tk = 0.0
    while tk < seconds:
        i = int(tk * fs)
        seg = h[: n - i] * (1.0 + shaft_modulation * math.cos(2 * math.pi * f_shaft * tk))
        x[i:i + seg.size] += seg
        tk += (1.0 + jitter * rng.normal()) / f_fault
    x += 0.3 * np.sin(2 * math.pi * f_shaft * t) + 0.1 * np.sin(4 * math.pi * f_shaft * t)
    return 50.0 * (x + rng.normal(0, x.std() / 10 ** (snr_db / 20), n))  # m/s^2


@pytest.mark.parametrize("fs", [12000.0, 48000.0])
def test_impulse_model_records_are_classified(paper, fs):
    case = paper.with_defect(None)
    f_shaft = case.operating.shaft_speed_hz
    fr = characteristic_frequencies(case.bearing, f_shaft)
    outer = estimate_defect(Signal(fs, ay=impulse_record(fs, fr.bpfo_hz, f_shaft)), case)
    assert outer.fault["detected"] and outer.extent_deg is not None
    assert outer.fault["frequency_hz"] == pytest.approx(fr.bpfo_hz, rel=0.02)
    inner = estimate_defect(Signal(fs, ay=impulse_record(
        fs, fr.bpfi_hz, f_shaft, shaft_modulation=0.9)), case)
    # the diagnosis names the race, and the passes are timed at f_bpi; an impulse a pass
    # has no entry and exit to tell apart, so no size beyond the timing's resolution
    assert inner.fault["detected"] and inner.race == "inner"
    assert inner.fault["type"] == "inner race"
    assert inner.fault["frequency_hz"] == pytest.approx(fr.bpfi_hz, rel=0.02)
    assert inner.size_class in ("below resolution", "branch uncertain")
    rng = np.random.default_rng(3)
    t = np.arange(int(2 * fs)) / fs
    healthy = 10 * np.sin(2 * math.pi * f_shaft * t) + rng.normal(0, 5.0, t.size)
    res = estimate_defect(Signal(fs, ay=healthy), case)
    assert not res.fault["detected"] and res.extent_deg is None


@pytest.mark.parametrize("seconds", [1.0, 10.0])
def test_noise_alone_does_not_make_a_fault(seconds):
    # The line threshold grows with the number of bins searched (longer records), so the
    # false-alarm rate stays near 1e-3 per record, whatever the record length: none in 40.
    fs = 16384.0
    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(40):
        _, env = combined_envelope([rng.normal(size=int(seconds * fs)), None], fs,
                                      (700.0, 6000.0))
        hits += fault_check(env, fs, fault_hz=71.8, other_hz=108.2).detected
    assert hits == 0
