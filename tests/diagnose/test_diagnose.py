"""The diagnosis end to end on textbook records (spallkit.testing), and its refusals."""

import json

import numpy as np
import pytest

from spallkit import Signal
from spallkit.diagnose import BearingGeometry, diagnose
from spallkit.errors import SignalError
from spallkit.testing.bearing_signals import GEOMETRIES, textbook_record

MFPT = BearingGeometry(8, 0.235 * 0.0254, 1.245 * 0.0254)


def _geometry(g):
    return BearingGeometry(g.n_balls, g.ball_diameter_m, g.pitch_diameter_m,
                           g.contact_angle_rad)


def _record(seed, fault, **kw):
    args = dict(sample_rate_hz=25600.0, duration_s=4.0, shaft_speed_hz=25.0,
                geometry=GEOMETRIES["mfpt_nice"], snr_db=0.0, nominal_error_percent=1.5)
    args.update(kw)
    return textbook_record(np.random.default_rng(seed), fault=fault, **args)


@pytest.mark.parametrize("fault", ["outer race", "inner race", "ball", "cage"])
def test_each_fault_is_named_at_its_frequency(fault):
    rec = _record(1, fault)
    r = diagnose(rec.to_signal(), _geometry(rec.truth.geometry),
                 shaft_speed_hz=rec.truth.nominal_shaft_speed_hz)
    assert r.fault == fault
    # the fault frequency within 0.5 % of the truth (the target)
    assert r.fault_frequency_hz == pytest.approx(rec.truth.fault_frequency_hz, rel=5e-3)
    assert r.fault in r.message


def test_healthy_record_is_none_and_says_what_it_could_have_seen():
    rec = _record(2, "none")
    r = diagnose(rec.to_signal(), _geometry(rec.truth.geometry),
                 shaft_speed_hz=rec.truth.nominal_shaft_speed_hz)
    assert r.fault == "none" and r.fault_frequency_hz is None
    assert "would have been detected" in r.message
    d = r.to_dict()
    json.dumps(d)  # plain Python throughout
    assert set(d["components"]) == {"BPFO", "BPFI", "BSF", "FTF"}
    assert d["shaft_speed_hz"]["source"] in ("signal", "case")


def test_ramp_with_tachometer_is_order_tracked():
    rec = _record(3, "inner race", speed_profile="ramp", speed_change_percent=25.0,
                  pulses_per_rev=4)
    r = diagnose(rec.to_signal(), _geometry(rec.truth.geometry),
                 shaft_speed_hz=rec.truth.nominal_shaft_speed_hz, pulses_per_rev=4)
    assert r.fault == "inner race"
    assert r.shaft_speed.source == "tacho" and r.angular
    assert r.shaft_speed.max_hz / r.shaft_speed.min_hz > 1.2
    assert r.fault_order == pytest.approx(rec.truth.fault_order, rel=5e-3)


def test_ramp_without_tachometer_is_tracked_in_the_signal():
    rec = _record(4, "outer race", speed_profile="ramp", speed_change_percent=-25.0)
    r = diagnose(rec.to_signal(), _geometry(rec.truth.geometry),
                 shaft_speed_hz=rec.truth.nominal_shaft_speed_hz)
    assert r.fault == "outer race"
    assert r.shaft_speed.source == "signal"
    assert r.shaft_speed.mean_hz == pytest.approx(rec.truth.mean_shaft_speed_hz, rel=5e-3)


def test_result_plots_itself():
    rec = _record(5, "outer race")
    r = diagnose(rec.to_signal(), _geometry(rec.truth.geometry),
                 shaft_speed_hz=rec.truth.nominal_shaft_speed_hz)
    ax = r.plot()
    assert ax.get_xlabel().startswith("order")
    fig = r.plot_report()
    assert len(fig.axes) >= 4


def _sig(n=51200, fs=25600.0, seed=0):
    return Signal(fs, ay=np.random.default_rng(seed).normal(size=n))


def test_refusals():
    with pytest.raises(SignalError, match="too short for the lowest fault order"):
        diagnose(_sig(n=1280), MFPT, shaft_speed_hz=25.0)  # 0.05 s: no family has 10 cycles
    with pytest.raises(SignalError, match="sample rate .* too low"):
        diagnose(Signal(800.0, ay=np.random.default_rng(0).normal(size=8000)), MFPT,
                 shaft_speed_hz=25.0)
    with pytest.raises(SignalError, match="no channel ax"):
        diagnose(_sig(), MFPT, shaft_speed_hz=25.0, channel="ax")
    with pytest.raises(SignalError, match="constant"):
        diagnose(Signal(25600.0, ay=np.ones(51200)), MFPT, shaft_speed_hz=25.0)
    bad = np.random.default_rng(0).normal(size=51200)
    bad[7] = np.nan
    with pytest.raises(SignalError, match="NaN"):
        diagnose(Signal(25600.0, ay=bad), MFPT, shaft_speed_hz=25.0)
    flat = Signal(25600.0, ay=np.random.default_rng(0).normal(size=51200),
                  tacho=np.zeros(51200))
    with pytest.raises(SignalError, match="tachometer"):
        diagnose(flat, MFPT, shaft_speed_hz=25.0, pulses_per_rev=1)
