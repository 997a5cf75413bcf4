"""Inner-race sizing (issue: inner race): the race named from the record, the defect turning
with the shaft (Section 2.3), ball and cage faults reported but not sized."""

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from spallkit.estimator.estimate import estimate_defect
from spallkit.estimator.forward import ForwardModel
from spallkit.estimator.prepare import race_to_size, sizing_speed
from spallkit.io import Signal
from spallkit.model.bearing import characteristic_frequencies
from spallkit.model.dynamics import simulate
from spallkit.model.params import ContactDamping
from spallkit.testing import textbook_record
from spallkit.testing.bearing_signals import BearingGeometry

from ..conftest import square

FS = 32768.0


def inner_record(paper, extent_deg, *, speed_hz=20.0, center_deg=123.0, seed=3, snr_db=25.0):
    """A 1 s, 1 %-slip record of an inner-race defect, simulated with the other reading of
    the contact dashpot (Eq. 9), so that the estimator does not meet its own simulator."""
    op = replace(paper.operating, shaft_speed_hz=speed_hz, slip_percent=1.0, seed=seed)
    truth = replace(paper, operating=op, damping=ContactDamping(ratio=1e-5, rate="relative"))
    defect = replace(square(extent_deg, race="inner"), center_rad=math.radians(center_deg))
    a = simulate(truth.with_defect(defect), duration_s=1.0).sensor_acceleration.copy()
    rng = np.random.default_rng(seed)
    for ch in range(2):
        a[:, ch] += rng.normal(0.0, a[:, ch].std() * 10 ** (-snr_db / 20), len(a))
    return Signal(FS, a[:, 0], a[:, 1])


@pytest.fixture(scope="module")
def inner_60(paper):
    return inner_record(paper, 60.0)


def test_an_inner_race_defect_beyond_the_spacing_is_sized_on_its_branch(paper, inner_60):
    # 60 deg = 20 deg + one 40 deg spacing: the timing alone cannot tell it from 20 deg
    res = estimate_defect(inner_60, paper.with_defect(None))
    assert res.success and res.race == "inner" and res.fault["type"] == "inner race"
    assert res.to_dict()["race"] == "inner"
    # within a branch the inner race's error is larger than the outer's (median 0.3 deg,
    # 95th percentile about 3 deg on the tuning stream): the synthesis averages few
    # revolutions of a defect that turns through the load zone
    assert res.order == 1 and res.extent_deg == pytest.approx(60.0, abs=3.0)
    lo, hi = np.degrees(res.extent_interval_rad)
    assert 40.0 < lo < hi < 80.0 and hi - lo < 6.0  # sized, on its branch
    # the arc is on the inner raceway
    r_i = paper.bearing.inner_race_radius_m
    assert res.extent_mm == pytest.approx(res.extent_rad * r_i * 1e3, rel=1e-12)
    assert res.message.startswith("inner-race defect:")
    # Delta t of refs. 1, 2 with the balls' speed over the inner race, w_s - w_c
    f = characteristic_frequencies(paper.bearing, 20.0)
    w_rel = 2 * math.pi * (f.shaft_hz - f.cage_hz)
    expect = (res.extent_rad % paper.bearing.ball_spacing_rad) / w_rel
    assert res.delta_t_s == pytest.approx(expect, rel=0.02)
    # the passes are timed at f_bpi (slip moves it by ~1 %)
    assert res.fault["frequency_hz"] == pytest.approx(f.bpfi_hz, rel=0.02)


def test_a_contradicting_hint_is_refused_with_the_evidence(paper, inner_60):
    res = estimate_defect(inner_60, paper)  # paper.toml: [defect] race = "outer"
    assert res.extent_rad is None and res.race is None and not res.success
    assert "contradicts the case file's [defect] race = \"outer\"" in res.message
    assert "inner race fault" in res.message  # the diagnosis quoted


def test_a_ball_fault_is_reported_and_not_sized(paper):
    geom = BearingGeometry(9, 2 * paper.bearing.ball_radius_m, 2 * paper.bearing.pitch_radius_m,
                           0.0, "paper")
    rec = textbook_record(np.random.default_rng(11), fault="ball", sample_rate_hz=FS,
                          duration_s=2.0, shaft_speed_hz=20.0, geometry=geom, snr_db=6.0,
                          nominal_error_percent=0.0, pulses_per_rev=None)
    res = estimate_defect(rec.to_signal(), paper.with_defect(None))
    assert res.extent_rad is None and res.race is None
    assert res.size_class == "not sized" and res.fault["detected"] is True
    assert res.message.startswith("ball fault: its size is not estimated")


def test_race_to_size_follows_the_diagnosis_and_the_hint():
    def d(fault):
        return SimpleNamespace(fault=fault, message=f"{fault} fault: evidence")

    assert race_to_size(d("outer race"), None) == ("outer", "")
    assert race_to_size(d("inner race"), "inner") == ("inner", "")
    assert race_to_size(d("none"), "inner") == ("inner", "")
    assert race_to_size(None, None) == ("outer", "")
    for fault in ("ball", "cage"):
        race, why = race_to_size(d(fault), None)
        assert race is None and why.startswith(f"{fault} fault: its size is not estimated")
    race, why = race_to_size(d("outer race"), "inner")
    assert race is None and "contradicts" in why and "outer race fault: evidence" in why


def test_the_measured_speed_replaces_the_nominal_only_where_it_differs():
    def d(source, hz):
        return SimpleNamespace(shaft_speed=SimpleNamespace(source=source, mean_hz=hz))

    assert sizing_speed(d("signal", 20.4), 20.0) == (20.4, "signal")
    assert sizing_speed(d("tacho", 20.01), 20.0) == (20.0, "tacho")  # within 0.2 %
    assert sizing_speed(None, 20.0) == (20.0, "case")

    # no speed measured: the fault's own line, a fixed order of the shaft speed, gives it
    def line(fault, hz):
        return SimpleNamespace(shaft_speed=SimpleNamespace(source="case", mean_hz=20.0),
                               fault=fault, fault_frequency_hz=hz,
                               orders=SimpleNamespace(fundamental=lambda fam: {
                                   "BPFO": 3.6, "BPFI": 5.4}[fam]))

    assert sizing_speed(line("inner race", 5.4 * 20.4), 20.0) == (
        pytest.approx(20.4), "fault line")
    assert sizing_speed(line("inner race", 5.4 * 20.1), 20.0) == (20.0, "case")  # slip
    assert sizing_speed(line("ball", 100.0), 20.0) == (20.0, "case")


def test_the_inner_race_forward_model(paper):
    outer = ForwardModel(paper)
    inner = ForwardModel(paper, race="inner")
    f = characteristic_frequencies(paper.bearing, 20.0)
    assert inner.fault_frequency_hz == f.bpfi_hz and outer.fault_frequency_hz == f.bpfo_hz
    # the de-/restressing offset is a cage angle on the race's own radius (Eq. 5)
    ratio = paper.bearing.outer_race_radius_m / paper.bearing.inner_race_radius_m
    assert inner.destress_offset_rad() == pytest.approx(outer.destress_offset_rad() * ratio)
    # the tracking band lies inside the shaft sidebands at f_bpi +- f_s
    assert inner.tracking_width() * f.bpfi_hz < f.shaft_hz and outer.tracking_width() is None
    # the loaded profile is Eq. 5 on the inner raceway, centred in the load zone
    e, h = math.radians(30.0), 50e-6
    held = inner.loaded_defect(e, h)
    assert held.race == "outer" and held.center_rad == paper.operating.load_angle_rad
    assert held.max_depth_m == pytest.approx(h) and held.extent_rad == pytest.approx(e)
    # a defect the load can be carried over, and one it cannot
    assert inner.infeasible(e, h) == ""
    assert inner.infeasible(math.radians(350.0), 1e-3) != ""


def test_the_result_plots_itself_without_the_record(paper, inner_60):
    from spallkit.estimator.plot import estimate_plot

    res = estimate_defect(inner_60, paper.with_defect(None))
    own = res.plot()
    given = estimate_plot(res, inner_60)
    # the events panel: the record's start and the events, the same from the excerpt
    a, b = own.axes[2].lines[0].get_xydata(), given.axes[2].lines[0].get_xydata()
    assert a.shape == b.shape and np.array_equal(a, b)
    assert own._suptitle.get_text().startswith("inner-race defect:")
    assert "(shaft - cage speed)" in " ".join(t.get_text() for t in own.axes[2].texts)
    with pytest.raises(ValueError, match="nothing to plot"):
        estimate_defect(Signal(FS, ay=np.random.default_rng(1).normal(size=32768)),
                        paper.with_defect(None)).plot()


def test_calibration_serves_the_inner_race_unchanged(paper, inner_60):
    """`calibrate` fits the machine, not the defect: a case calibrated on a healthy
    baseline sizes an inner-race record as the nominal one does (same branch)."""
    from spallkit.calibration.fit import calibrate

    from ..calibration.test_calibration import gaussian_record

    machine = paper.with_defect(None)
    cal = calibrate([gaussian_record(machine)], machine)
    assert cal.case.calibration is not None and cal.case.calibration.calibrated
    res = estimate_defect(inner_60, cal.case)
    assert res.race == "inner" and res.calibrated and res.order == 1
    assert res.extent_deg == pytest.approx(60.0, abs=3.0)


def test_an_inner_race_defect_through_a_transfer_path_is_not_sized(paper, inner_60):
    """Seen through a housing's transfer path, an inner-race defect is answered on its
    branch but never "sized" (the ring-down moves the timed events; the settings' switch
    sizes it as any other), and the doubt is carried for combinations."""
    from spallkit.estimator.settings import DEFAULT_SETTINGS
    from spallkit.model.transfer import TransferPath

    housed = replace(paper.with_defect(None),
                     transfer_path=TransferPath((9500.0,), (0.03,), (0.05,)))
    res = estimate_defect(inner_60, housed)
    assert res.race == "inner" and res.order == 1 and res.size_class == "branch uncertain"
    assert "transfer path" in res.model_caveat and "transfer path" in res.answer
    lo, hi = np.degrees(res.extent_interval_rad)
    assert lo < 60.0 < hi
    same = estimate_defect(inner_60, housed, settings=replace(
        DEFAULT_SETTINGS, inner_through_path_unsized=False))
    assert same.size_class == "sized" and same.model_caveat == ""
    # the timing's error through the path widens the interval, and is carried as the
    # model's own (common to combined records)
    assert res.model_std_rad == pytest.approx(math.hypot(
        DEFAULT_SETTINGS.inner_model_std_rad, DEFAULT_SETTINGS.inner_path_model_std_rad))
    narrow = estimate_defect(inner_60, housed, settings=replace(
        DEFAULT_SETTINGS, inner_path_model_std_rad=0.0))
    assert np.ptp(narrow.extent_interval_rad) < np.ptp(res.extent_interval_rad)


def test_the_model_error_of_an_inner_race_extent_grows_through_a_transfer_path(paper):
    """``ForwardModel.model_std_rad``: the inner race's own error, and through a case's
    transfer path the timing's as well, in quadrature; none on the outer race."""
    import math

    from spallkit.estimator.forward import ForwardModel
    from spallkit.estimator.settings import DEFAULT_SETTINGS as st
    from spallkit.model.transfer import TransferPath

    healthy = paper.with_defect(None)
    housed = replace(healthy, transfer_path=TransferPath((9500.0,), (0.03,), (0.05,)))
    assert ForwardModel(healthy, race="outer").model_std_rad() == 0.0
    assert ForwardModel(housed, race="outer").model_std_rad() == 0.0
    assert ForwardModel(healthy, race="inner").model_std_rad() == st.inner_model_std_rad
    assert ForwardModel(housed, race="inner").model_std_rad() == pytest.approx(math.hypot(
        st.inner_model_std_rad, st.inner_path_model_std_rad), rel=1e-12)
    assert st.inner_path_model_std_rad > st.inner_model_std_rad
