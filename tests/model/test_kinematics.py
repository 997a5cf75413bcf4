"""Tier 1 (analytical) and tier 2 (paper): kinematics of Eqs. (2) to (4) and slip."""

import math

import numpy as np

from spallkit.model.bearing import ball_angles, characteristic_frequencies, slip_model


def test_paper_cage_and_ball_pass_frequencies(paper):
    # Section 4.1 / ERRATA note 11: f_c = 7.98 Hz, f_bpo = 71.8 Hz at f_s = 20 Hz. The paper
    # quotes three significant figures, hence half a unit in the last digit as tolerance.
    f = characteristic_frequencies(paper.bearing, 20.0)
    assert abs(f.cage_hz - 7.98) <= 0.005
    assert abs(f.bpfo_hz - 71.8) <= 0.05


def test_defect_frequency_identities(paper):
    b = paper.bearing
    f = characteristic_frequencies(b, 23.0)
    # BPFO + BPFI = N_b f_s, exactly, for any geometry.
    assert math.isclose(f.bpfo_hz + f.bpfi_hz, b.n_balls * 23.0, rel_tol=1e-14)
    # Eq. (2) closed form
    assert math.isclose(f.cage_hz, 11.5 * (1 - b.ball_radius_m / b.pitch_radius_m), rel_tol=1e-14)
    # Ball spin: (R_p / 2 R_b) f_s (1 - (R_b / R_p)^2)
    r = b.ball_radius_m / b.pitch_radius_m
    assert math.isclose(f.ball_spin_hz, 23.0 / (2 * r) * (1 - r * r), rel_tol=1e-14)


def test_ball_angles_eq3(paper):
    phi = ball_angles(paper.bearing, np.array([0.0, 0.1]))
    assert phi.shape == (2, 9)
    assert np.allclose(np.diff(phi, axis=1), 2 * math.pi / 9)
    assert phi[1, 0] == 0.1  # ball 1 coincides with the cage angle


def test_zero_slip_is_exactly_nominal(paper):
    s = slip_model(paper.bearing, shaft_speed_hz=20.0, duration_s=0.5, slip_percent=0.0, seed=3)
    t = np.linspace(0, 0.5, 101)
    w_c = 2 * math.pi * characteristic_frequencies(paper.bearing, 20.0).cage_hz
    assert np.allclose(s.cage_angle(t), w_c * t, rtol=0, atol=1e-12)


def test_slip_is_seeded_smooth_and_of_the_requested_size(paper):
    kw = dict(shaft_speed_hz=20.0, duration_s=20.0, slip_percent=1.5)
    a = slip_model(paper.bearing, seed=7, **kw)
    b = slip_model(paper.bearing, seed=7, **kw)
    c = slip_model(paper.bearing, seed=8, **kw)
    assert np.array_equal(a.speed_rad_s, b.speed_rad_s)
    assert not np.array_equal(a.speed_rad_s, c.speed_rad_s)
    w_c = 2 * math.pi * characteristic_frequencies(paper.bearing, 20.0).cage_hz
    rel = a.speed_rad_s / w_c - 1
    # ~1400 knots: the sample standard deviation is within 10 % of 1.5 % (chi distribution).
    assert abs(rel.std() - 0.015) < 0.0015
    # the cage angle is continuous and its derivative is the speed (C1 at the knots)
    t = np.linspace(0.0, 19.9, 4001)
    h = 1e-6
    deriv = (a.cage_angle(t + h) - a.cage_angle(t - h)) / (2 * h)
    assert np.allclose(deriv, a.cage_speed(t), rtol=1e-6)
    knots = a.knot_interval_s * np.arange(1, 50)
    assert np.allclose(a.cage_angle(knots - 1e-12), a.cage_angle(knots + 1e-12), atol=1e-9)
