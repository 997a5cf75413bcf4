"""Speed profiles and tacholess speed tracking against known shaft motions."""

import numpy as np
import pytest

from spallkit.signal import SpeedProfile, track_speed

FS = 51200.0
T = 4.0
T_S = np.arange(int(FS * T)) / FS
F0 = 25.0


def ramp():
    """25 % over the record: speed and revolutions."""
    return (lambda t: F0 * (1 + 0.25 * t / T)), F0 * (T_S + 0.125 * T_S ** 2 / T)


def wobble(a=0.1, fm=0.5):
    """10 % sinusoidal speed fluctuation, two cycles in the record."""
    revs = F0 * (T_S + a * (1 - np.cos(2 * np.pi * fm * T_S)) / (2 * np.pi * fm))
    return (lambda t: F0 * (1 + a * np.sin(2 * np.pi * fm * t))), revs


def shaft_signal(revs, orders, seed, noise=2.0):
    rng = np.random.default_rng(seed)
    x = sum(a * np.sin(2 * np.pi * k * revs + rng.uniform(0, 2 * np.pi))
            for k, a in zip(orders, (1.0, 0.7, 0.5, 0.4, 0.3), strict=False))
    # broadband noise of twice the harmonics' RMS
    return x + noise * rng.normal(size=revs.size)


def check(profile, speed, *, median_rel, mean_rel):
    assert profile.source == "signal"
    err = profile.speed_hz / speed(profile.time_s) - 1
    assert np.median(np.abs(err)) < median_rel
    t = np.linspace(profile.time_s[0], profile.time_s[-1], 20001)
    assert profile.mean_hz == pytest.approx(np.mean(speed(t)), rel=mean_rel)


@pytest.mark.parametrize("motion, nominal, fraction", [(ramp, 28.125, 0.12),
                                                       (wobble, 25.0, 0.12)])
@pytest.mark.parametrize("orders", [(1, 2, 3, 4, 5), (1,)])
def test_tracked_speed_follows_the_shaft(motion, nominal, fraction, orders):
    speed, revs = motion()
    x = shaft_signal(revs, orders, seed=len(orders))
    prof = track_speed(x, FS, nominal_hz=nominal, orders=orders, search_fraction=fraction)
    # the whole record is covered (the ends carried along the track's slope)
    assert prof.time_s[0] == 0 and prof.time_s[-1] == pytest.approx(T)
    check(prof, speed, median_rel=0.005, mean_rel=0.002)
    # and the mean over the record is the record's: total revolutions over its duration
    assert prof.mean_hz == pytest.approx((revs[-1] - revs[0]) / (T_S[-1] - T_S[0]), rel=1e-3)


def test_a_fractional_order_is_tracked():
    # e.g. a fault order in a squared envelope
    speed, revs = ramp()
    x = shaft_signal(revs, (3.2,), seed=7)
    prof = track_speed(x, FS, nominal_hz=28.125, orders=(3.2,), search_fraction=0.12)
    check(prof, speed, median_rel=0.005, mean_rel=0.002)


def test_several_orders_outvote_a_steady_tone():
    speed, revs = ramp()
    x = shaft_signal(revs, (1, 2, 3, 4, 5), seed=3, noise=0.5)
    x = x + 1.5 * np.sin(2 * np.pi * 26.0 * T_S)  # hum, stronger than the first harmonic
    one = track_speed(x, FS, nominal_hz=28.125, orders=(1,), search_fraction=0.12)
    # one order follows the tone (within its frames' resolution, 3 Hz), not the shaft
    assert np.median(np.abs(one.speed_hz - 26.0)) < 0.5
    assert np.median(np.abs(one.speed_hz / speed(one.time_s) - 1)) > 0.05
    five = track_speed(x, FS, nominal_hz=28.125, orders=(1, 2, 3, 4, 5),
                       search_fraction=0.12)
    # the tone still pulls order 1's share of the summed score a little (about 0.2 %)
    check(five, speed, median_rel=0.005, mean_rel=0.003)


@pytest.mark.parametrize("kwargs, match", [
    ({"orders": (1, 2000)}, "Nyquist"), ({"orders": (0,)}, "positive"),
    ({"search_fraction": 0.6}, "search_fraction"), ({"frame_s": 10.0}, "shorter"),
    ({"nominal_hz": -1.0}, "positive"), ({"x": np.full(T_S.size, np.nan)}, "NaN")])
def test_track_speed_refuses_bad_input(kwargs, match):
    args = {"x": np.zeros(T_S.size), "nominal_hz": 25.0} | kwargs
    with pytest.raises(ValueError, match=match):
        track_speed(args.pop("x"), FS, **args)


def test_profile_revolutions_integrate_the_piecewise_linear_speed():
    t = np.array([0.0, 1.0, 1.5, 3.0])
    v = np.array([10.0, 20.0, 15.0, 15.0])
    prof = SpeedProfile(t, v, "tacho")
    fine = np.linspace(-1.0, 4.0, 500001)
    numeric = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(fine) * (
        prof.speed_at(fine[1:]) + prof.speed_at(fine[:-1])))])
    numeric -= np.interp(0.0, fine, numeric)
    np.testing.assert_allclose(prof.revolutions_at(fine), numeric, atol=1e-8)
    assert prof.mean_hz == pytest.approx((15.0 + 8.75 + 22.5) / 3.0)
    assert (prof.min_hz, prof.max_hz) == (10.0, 20.0)
    d = prof.to_dict()
    assert d["source"] == "tacho" and d["speed_hz"] == v.tolist()
    ax = prof.plot()
    assert ax.get_ylabel() == "shaft speed [Hz]"


@pytest.mark.parametrize("t, v, source, match", [
    ([0.0, 1.0], [1.0], "tacho", "matching"), ([0.0, 0.0], [1.0, 1.0], "tacho", "increasing"),
    ([0.0, 1.0], [1.0, -1.0], "tacho", "positive"), ([0.0, 1.0], [1.0, 1.0], "x", "source")])
def test_profile_refuses_bad_input(t, v, source, match):
    with pytest.raises(ValueError, match=match):
        SpeedProfile(np.array(t), np.array(v), source)
