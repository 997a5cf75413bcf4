"""Hertzian contact, Eqs. (7), (8) and (11)."""

import numpy as np
import pytest

from spallkit.model.contact import (
    contact_deformation,
    contact_force,
    contact_stiffness,
    hertz_deflection,
)

K = 7.93e9


def test_force_law_and_inverse():
    d = np.array([-1e-6, 0.0, 1e-6, 8e-6])
    q = contact_force(d, K)
    assert q[0] == 0 and q[1] == 0
    assert q[3] == pytest.approx(K * (8e-6) ** 1.5, rel=1e-14)
    assert hertz_deflection(q[2:], K) == pytest.approx(d[2:], rel=1e-12)


def test_tangent_stiffness_is_one_and_a_half_secant():
    # d Q / d delta = 1.5 K sqrt(delta) = 1.5 k_j (Eq. 11 is the secant stiffness)
    d, h = 5e-6, 1e-12
    tangent = (contact_force(np.array(d + h), K) - contact_force(np.array(d - h), K)) / (2 * h)
    assert tangent == pytest.approx(1.5 * contact_stiffness(np.array(d), K), rel=1e-6)
    assert contact_stiffness(np.array(-1.0), K) == 0.0


def test_deformation_eq7_with_clearance_and_depth():
    phi = np.array([[0.0, np.pi / 2, np.pi]])
    d = contact_deformation(np.array([2e-6]), np.array([1e-6]), phi, 0.5e-6, np.array([0, 0, 1e-6]))
    assert np.allclose(d, [[1.5e-6, 0.5e-6, -3.5e-6]], rtol=0, atol=1e-18)
