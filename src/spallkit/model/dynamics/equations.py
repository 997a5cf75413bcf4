"""Equations of motion (Eqs. 7 to 14): the plain-numpy reference and the compiled kernel.

:func:`equations_of_motion` is slow but written straight from the paper with spallkit's
library functions, so that the tests can check the compiled kernel
(:func:`compiled_equations_of_motion`, the one the integrator uses) against it and the
benchmarks can hand it to ``solve_ivp``. Both take the same arguments and return the same.
"""

from __future__ import annotations

import numpy as np

from .._numba import motion as mo
from ..bearing import ball_angles
from ..contact import contact_deformation, contact_force
from ..defect import depth_profile, depth_slope
from .system import DynamicSystem


def equations_of_motion(t: float, y: np.ndarray, system: DynamicSystem):
    """Right-hand side of Eq. (9) in first-order form, in plain numpy.

    With a roughness force (``system.roughness``), ``+F(t)`` acts on the inner ring and
    ``-F(t)`` on the outer, evaluated by scipy's B-spline (the compiled kernel's oracle).

    Parameters
    ----------
    t : float
        Time in s.
    y : numpy.ndarray, shape (8,) or (12,)
        State in m and m/s, layout of :mod:`spallkit.model._numba.motion` (Eq. 10, then
        velocities; the resonator last).
    system : DynamicSystem
        From :func:`~spallkit.model.dynamics.build_system`.

    Returns
    -------
    dydt : numpy.ndarray, shape like ``y``
        Velocities in m/s, then accelerations in m/s^2.
    q : numpy.ndarray, shape (N_b,)
        Contact forces ``Q_j`` of Eq. (8) in N (zero for balls out of contact).
    """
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
    # the roughness force acts between the rings: +F on the inner, -F on the outer
    fr = (0.0, 0.0) if system.roughness is None else system.roughness.force_N(float(t))
    out = np.empty_like(y)
    out[:4] = y[4:8]
    out[4] = (op.load_x_N + fr[0] - fx) / a.inner_mass_kg
    out[5] = (op.load_y_N + fr[1] - fy) / a.inner_mass_kg
    rx = ry = 0.0
    r = case.resonator
    if r is not None:
        rx = r.stiffness_N_per_m * (y[8] - y[2]) + r.damping_Ns_per_m * (y[10] - y[6])
        ry = r.stiffness_N_per_m * (y[9] - y[3]) + r.damping_Ns_per_m * (y[11] - y[7])
        out[8:10] = y[10:12]
        out[10] = -rx / r.mass_kg
        out[11] = -ry / r.mass_kg
    out[6] = (fx - fr[0] - a.support_stiffness_x_N_per_m * y[2]
              - a.support_damping_x_Ns_per_m * y[6] + rx) / a.outer_mass_kg
    out[7] = (fy - fr[1] - a.support_stiffness_y_N_per_m * y[3]
              - a.support_damping_y_Ns_per_m * y[7] + ry) / a.outer_mass_kg
    return out, q


def compiled_equations_of_motion(t: float, y: np.ndarray, system: DynamicSystem):
    """The compiled right-hand side that the integrator uses, called like
    :func:`equations_of_motion` (same arguments, same ``(dydt, q)``) for checks against it."""
    dydt = np.empty(np.shape(y))
    q = np.empty(system.case.bearing.n_balls)
    mo.equations_of_motion(float(t), np.asarray(y, dtype=float), system.par, dydt, q)
    return dydt, q
