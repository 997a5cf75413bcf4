"""Bearing stiffness (Eq. 17) and damping (Eq. 20) matrices."""

import numpy as np
import pytest

from spallkit.model.params import ContactDamping
from spallkit.model.quasistatic import load_distribution
from spallkit.model.stiffness import bearing_damping, bearing_stiffness, contact_damping_constant

from ..conftest import DEG, square


def _forces(bearing, defect, phi_c, dx, dy):
    from spallkit.model.bearing import ball_angles
    from spallkit.model.contact import contact_deformation, contact_force
    from spallkit.model.defect import depth_profile

    phi = ball_angles(bearing, phi_c)
    d = contact_deformation(dx, dy, phi, bearing.clearance_m, depth_profile(defect, bearing, phi))
    q = contact_force(d, bearing.load_deflection_factor)
    return (q * np.cos(phi)).sum(-1), (q * np.sin(phi)).sum(-1)


@pytest.mark.parametrize("extent", [None, 20.0, 60.0])
def test_kb_equals_finite_difference_jacobian(paper, extent):
    b = paper.bearing
    defect = None if extent is None else square(extent)
    phi_c = np.linspace(0, 40 * DEG, 17, endpoint=False)
    s = load_distribution(b, load_x_N=0.0, load_y_N=-400.0, cage_angle_rad=phi_c, defect=defect)
    kb = bearing_stiffness(s, b.load_deflection_factor)
    h = 1e-10  # m; deformations are ~1e-5 m, so central differences are good to ~1e-8
    for col, (ex, ey) in enumerate(((h, 0.0), (0.0, h))):
        fp = _forces(b, defect, phi_c, s.delta_x_m + ex, s.delta_y_m + ey)
        fm = _forces(b, defect, phi_c, s.delta_x_m - ex, s.delta_y_m - ey)
        for row in range(2):
            fd = (fp[row] - fm[row]) / (2 * h)
            assert np.allclose(kb[:, row, col], fd, rtol=1e-6, atol=1e-6 * kb[:, 1, 1].max())


def test_kb_symmetric_positive_semidefinite(paper):
    s = load_distribution(paper.bearing, load_x_N=30.0, load_y_N=-400.0,
                          cage_angle_rad=np.linspace(0, 1, 50), defect=square(60.0))
    kb = bearing_stiffness(s, paper.bearing.load_deflection_factor)
    assert np.array_equal(kb, np.swapaxes(kb, 1, 2))
    assert np.all(np.linalg.eigvalsh(kb) >= 0.0)


def test_cb_is_isotropic_for_equally_spaced_balls(paper):
    # Eq. (20) sums over all balls: sum cos^2 = sum sin^2 = N_b / 2, sum cos sin = 0.
    phi = np.linspace(0, 2 * np.pi, 9, endpoint=False)[None] + np.array([[0.0], [0.3]])
    cb = bearing_damping(phi, 100.0)
    assert np.allclose(cb, 450.0 * np.eye(2), rtol=1e-14, atol=1e-11)


def test_damping_calibration_matches_the_case_file(paper):
    # paper.toml quotes 158.1 N s/m as the constant equivalent to ratio 1e-5 (ERRATA note 7).
    c = contact_damping_constant(paper.bearing, ContactDamping(ratio=1e-5),
                                 load_x_N=0.0, load_y_N=-400.0)
    assert c == pytest.approx(158.1, abs=0.05)
    assert contact_damping_constant(paper.bearing, ContactDamping(None, 12.5),
                                    load_x_N=0.0, load_y_N=-400.0) == 12.5
