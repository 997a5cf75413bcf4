"""Plain-numpy equations of motion (Eqs. 7 to 14): the reference twin of the compiled kernel.

Slow but written straight from the paper with spallkit's library functions, so that the
tests can check the kernel against it and the benchmarks can hand it to ``solve_ivp``.
"""

from __future__ import annotations

import numpy as np

from ..bearing import ball_angles
from ..contact import contact_deformation, contact_force
from ..defect import depth_profile, depth_slope
from .system import DynamicSystem


def equations_of_motion(t: float, y: np.ndarray, system: DynamicSystem):
    """Return ``(dy/dt, Q_j)`` for the state ``y``.

The state layout is that of :mod:`spallkit.model._numba.kernels`."""
    case = system.case
    b, a, op = case.bearing, case.assembly, case.operating
    phi_c = float(system.slip.cage_angle(t))
    w_c = float(system.slip.cage_speed(t))
    phi = ball_angles(b, phi_c)  # Eq. (3)
    # Eq. (5) at the defect's current position: pass the cage angle that reproduces
    # phi_f(t) = phi_f(0) + w_s t for inner-race defects.
    phi_c_defect = op.shaft_speed_rad_s * t * b.cage_ratio
    depth = depth_profile(case.defect, b, phi, phi_c_defect)
    c, s = np.cos(phi), np.sin(phi)
    dx, dy = y[0] - y[2], y[1] - y[3]  # Eq. (6)
    dvx, dvy = y[4] - y[6], y[5] - y[7]
    delta = contact_deformation(dx, dy, phi, b.clearance_m, depth)  # Eq. (7)
    q = contact_force(delta, b.load_deflection_factor)  # Eqs. (8), (11)
    rate = dvx * c + dvy * s
    if case.damping.rate == "total":
        w_f = op.shaft_speed_rad_s if (case.defect is not None and case.defect.race == "inner") \
            else 0.0
        rate = rate + (dy * c - dx * s) * w_c - depth_slope(
            case.defect, b, phi, phi_c_defect) * (w_c - w_f)
    force = np.where(delta > 0.0, q + system.contact_damping_Ns_per_m * rate, 0.0)
    fx, fy = np.sum(force * c), np.sum(force * s)  # sum over j of [...] R_j, Eq. (12)
    out = np.empty_like(y)
    out[:4] = y[4:8]
    out[4] = (op.load_x_N - fx) / a.inner_mass_kg
    out[5] = (op.load_y_N - fy) / a.inner_mass_kg
    rx = ry = 0.0
    r = case.resonator
    if r is not None:
        rx = r.stiffness_N_per_m * (y[8] - y[2]) + r.damping_Ns_per_m * (y[10] - y[6])
        ry = r.stiffness_N_per_m * (y[9] - y[3]) + r.damping_Ns_per_m * (y[11] - y[7])
        out[8:10] = y[10:12]
        out[10] = -rx / r.mass_kg
        out[11] = -ry / r.mass_kg
    out[6] = (fx - a.support_stiffness_x_N_per_m * y[2] - a.support_damping_x_Ns_per_m * y[6]
              + rx) / a.outer_mass_kg
    out[7] = (fy - a.support_stiffness_y_N_per_m * y[3] - a.support_damping_y_Ns_per_m * y[7]
              + ry) / a.outer_mass_kg
    return out, q
