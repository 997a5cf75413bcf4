"""Quasi-static load distribution, Eqs. (15) and (16)."""

import math

import numpy as np
import pytest

from spallkit.errors import NoEquilibriumError
from spallkit.model.bearing import Bearing
from spallkit.model.quasistatic import load_distribution

from ..conftest import DEG, square

PHI = np.linspace(0, 40 * DEG, 90, endpoint=False)


def solve(bearing, defect=None, fx=0.0, fy=-400.0, phi=PHI, **kw):
    return load_distribution(bearing, load_x_N=fx, load_y_N=fy, cage_angle_rad=phi,
                             defect=defect, **kw)


@pytest.mark.parametrize("extent", [None, 20.0, 60.0, 100.0])
@pytest.mark.parametrize("fx,fy", [(0.0, -400.0), (150.0, -600.0), (-50.0, 300.0)])
def test_force_balance_eq15(paper, extent, fx, fy):
    defect = None if extent is None else square(extent, center_deg=math.degrees(
        math.atan2(fy, fx)))
    s = solve(paper.bearing, defect, fx, fy)
    assert np.allclose(s.force_x_N.sum(1), fx, rtol=0, atol=1e-9 * math.hypot(fx, fy))
    assert np.allclose(s.force_y_N.sum(1), fy, rtol=0, atol=1e-9 * math.hypot(fx, fy))


@pytest.mark.parametrize("n_balls", [9, 12, 16, 24])
def test_stribeck_zero_clearance(n_balls):
    # Stribeck: Q_max ~ 4.37 F / N_b for zero clearance with a ball on the load line. The
    # constant is the large-N_b limit of 1 / sum(cos^2.5); for N_b = 9 the exact value is
    # 4.385, so 1 % covers the finite-N_b deviation.
    b = Bearing(n_balls, 3.97e-3, 19.66e-3 * max(1.0, n_balls / 9), 0.0, 0.0, 7.93e9)
    s = solve(b, phi=np.array([270 * DEG]))
    assert s.load_N.max() * n_balls / 400.0 == pytest.approx(4.37, rel=0.01)


def test_clearance_narrows_the_load_zone(paper):
    b0 = paper.bearing
    b1 = Bearing(9, b0.ball_radius_m, b0.pitch_radius_m, 5e-6, 0.0, b0.load_deflection_factor)
    s0, s1 = (solve(b, phi=np.array([270 * DEG])) for b in (b0, b1))
    assert np.count_nonzero(s1.load_N) < np.count_nonzero(s0.load_N)
    # Harris: with typical clearance Q_max ~ 5 F / N_b, above Stribeck's 4.37
    assert s1.load_N.max() > s0.load_N.max()


def test_compiled_kernel_matches_numpy_twin(paper):
    for extent in (20.0, 60.0):
        a = solve(paper.bearing, square(extent))
        b = solve(paper.bearing, square(extent), compiled=False)
        assert np.allclose(a.delta_x_m, b.delta_x_m, rtol=0, atol=1e-15)
        assert np.allclose(a.delta_y_m, b.delta_y_m, rtol=0, atol=1e-15)
        assert np.allclose(a.load_N, b.load_N, rtol=1e-10, atol=1e-9)


def test_balls_in_defect_as_stated_in_section_4_2(paper):
    fine = np.linspace(0, 40 * DEG, 720, endpoint=False)
    n20 = solve(paper.bearing, square(20.0), phi=fine).balls_in_defect
    n60 = solve(paper.bearing, square(60.0), phi=fine).balls_in_defect
    assert set(np.unique(n20)) == {0, 1}
    assert set(np.unique(n60)) == {1, 2}


def test_balls_in_a_deep_defect_carry_nothing(paper):
    s = solve(paper.bearing, square(60.0))
    fully_in = s.defect_depth_m >= 50e-6
    assert np.all(s.load_N[fully_in] == 0.0)


def test_load_redistributes_to_balls_outside(paper):
    # Section 4.2: losing balls in the defect raises the load on the remaining balls.
    free = solve(paper.bearing).load_N.max(1)
    d60 = solve(paper.bearing, square(60.0)).load_N.max(1)
    assert np.all(d60 > free)


def test_no_equilibrium_names_the_cage_angle(paper):
    with pytest.raises(NoEquilibriumError, match=r"cage angle [0-9.]+ deg.*cannot carry"):
        solve(paper.bearing, square(200.0))


def test_warm_start_is_accepted(paper):
    s = solve(paper.bearing, square(20.0))
    t = solve(paper.bearing, square(20.0), initial_q_m=[s.delta_x_m[0], s.delta_y_m[0]])
    assert np.allclose(s.delta_y_m, t.delta_y_m, rtol=0, atol=1e-16)
    assert t.iterations <= s.iterations


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("clearance_m, load_N", [(-5e-6, 0.014), (-100e-6, 1.4), (-2e-6, 400.0)])
def test_preload_far_above_the_load_converges(compiled, clearance_m, load_N):
    """A preload (negative clearance) much larger than the load: the start is the
    zero-clearance one, and the force tolerance never asks for less than the rounding of
    the ball loads it sums (it did: no equilibrium was found)."""
    b = Bearing(14, 0.00695, 0.0625, clearance_m, 0.0, 1.13e10)
    fx, fy = load_N / 2 ** 0.5, -load_N / 2 ** 0.5
    phi = np.linspace(0.0, b.ball_spacing_rad, 16, endpoint=False)
    s = load_distribution(b, load_x_N=fx, load_y_N=fy, cage_angle_rad=phi, compiled=compiled)
    floor = 64 * np.finfo(float).eps * s.load_N.sum(axis=1)
    assert np.all(np.abs(s.force_y_N.sum(axis=1) - fy) <= np.maximum(1e-12 * load_N, floor))
    assert s.iterations <= 20
