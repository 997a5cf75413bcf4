"""Defect depth profile, Eq. (5) with ERRATA notes 1 and 2."""

import math

import numpy as np
import pytest

from spallkit.model.defect import TabulatedDefect, actual_square_profile, depth_profile

from ..conftest import DEG, square


def test_profile_bounds_and_support(paper):
    d = square(20.0)
    phi = np.linspace(0, 2 * math.pi, 20001)
    depth = depth_profile(d, paper.bearing, phi)
    assert depth.min() >= 0.0 and depth.max() == pytest.approx(50e-6, rel=1e-15)
    inside = np.abs((phi - 270 * DEG + math.pi) % (2 * math.pi) - math.pi) < 10 * DEG
    assert np.all(depth[~inside] == 0.0)
    assert np.all(depth[inside] > 0.0)


def test_edge_follows_ball_centre_drop(paper):
    # ERRATA note 1: drop = R_b - sqrt(R_b^2 - 0.25 R_o^2 u^2), u measured from the edge.
    b = paper.bearing
    d = square(20.0)
    u = np.array([0.1, 0.5, 1.0, 2.0]) * DEG
    entry = 260 * DEG + u
    exit_ = 280 * DEG - u
    r_b, r_o = b.ball_radius_m, b.outer_race_radius_m
    expected = r_b - np.sqrt(r_b**2 - 0.25 * r_o**2 * u**2)
    assert np.allclose(depth_profile(d, b, entry), expected, rtol=1e-12)
    assert np.allclose(depth_profile(d, b, exit_), expected, rtol=1e-12)  # symmetric
    # Full depth is reached where the drop equals h: u = 2 sqrt(2 R_b h - h^2) / R_o.
    h = 50e-6
    u_full = 2 * math.sqrt(2 * b.ball_radius_m * h - h * h) / b.outer_race_radius_m
    assert depth_profile(d, b, 260 * DEG + 1.001 * u_full) == pytest.approx(h)
    assert depth_profile(d, b, 260 * DEG + 0.999 * u_full) < h


def test_profile_wraps_around_zero(paper):
    d = square(20.0, center_deg=0.0)
    depth = depth_profile(d, paper.bearing, np.array([355, 5, 15, 345, 180]) * DEG)
    assert depth[0] > 0 and depth[1] > 0 and depth[1] == pytest.approx(depth[0])
    assert depth[2] == 0 and depth[3] == 0 and depth[4] == 0


def test_inner_race_defect_rotates_with_the_shaft(paper):
    b = paper.bearing
    d = square(20.0, center_deg=270.0, race="inner")
    phi_c = 0.3
    centre = 270 * DEG + phi_c / b.cage_ratio  # phi_f(t) = phi_f(0) + w_s t, t = phi_c / w_c
    assert depth_profile(d, b, np.array([centre]), phi_c)[0] == pytest.approx(50e-6)
    assert depth_profile(d, b, np.array([270 * DEG]), phi_c)[0] == 0.0
    # vectorised: (n,) cage angles against (n, N_b) ball angles
    phis = np.linspace(0, 1, 5)
    grid = np.tile(np.linspace(0, 2 * math.pi, 9, endpoint=False), (5, 1))
    assert depth_profile(d, b, grid, phis).shape == (5, 9)


def test_tabulated_profile_interpolates_and_is_zero_outside(paper):
    t = TabulatedDefect(offset_rad=(-0.1, 0.0, 0.1), depth_m=(0.0, 30e-6, 0.0),
                        center_rad=math.pi)
    depth = depth_profile(t, paper.bearing, np.array([math.pi, math.pi + 0.05, math.pi + 0.2]))
    assert depth == pytest.approx([30e-6, 15e-6, 0.0])
    assert t.extent_rad == pytest.approx(0.2) and t.max_depth_m == 30e-6


def test_actual_profile_is_the_rectangle():
    d = square(60.0)
    assert actual_square_profile(d, np.array([240.5, 270, 299.5, 301]) * DEG) == pytest.approx(
        [50e-6, 50e-6, 50e-6, 0.0])


@pytest.mark.parametrize("kwargs", [dict(extent_rad=0.0), dict(extent_rad=7.0),
                                    dict(depth_m=0.0)])
def test_square_defect_rejects_impossible_values(kwargs):
    from spallkit.model.defect import SquareDefect

    base = dict(extent_rad=0.3, depth_m=5e-5, center_rad=0.0)
    with pytest.raises(ValueError):
        SquareDefect(**(base | kwargs))
