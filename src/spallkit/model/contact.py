"""Hertzian contact deformations and forces (paper Section 2.4, Eqs. 6 to 8 and 11).

Array convention (used throughout spallkit): the last axis indexes the balls ``j = 1..N_b``;
leading axes index cage angles or time samples.
"""

from __future__ import annotations

import numpy as np


def contact_deformation(
    delta_x_m: np.ndarray | float,
    delta_y_m: np.ndarray | float,
    ball_angle_rad: np.ndarray,
    clearance_m: float,
    depth_m: np.ndarray | float,
) -> np.ndarray:
    """Contact deformation ``delta_j`` of Eq. (7), in metres (negative: no contact).

    ``delta_x_m`` and ``delta_y_m`` are the relative inner-outer displacements of Eq. (6),
    shaped like the leading axes of ``ball_angle_rad``.
    """
    dx = np.asarray(delta_x_m, dtype=float)[..., None]
    dy = np.asarray(delta_y_m, dtype=float)[..., None]
    return dx * np.cos(ball_angle_rad) + dy * np.sin(ball_angle_rad) - clearance_m - depth_m


def contact_force(deformation_m: np.ndarray, load_deflection_factor: float) -> np.ndarray:
    """Hertzian contact force ``Q_j = K (delta_j^+)^1.5`` in N (Eq. 8)."""
    dp = np.maximum(deformation_m, 0.0)
    return load_deflection_factor * dp * np.sqrt(dp)


def contact_stiffness(deformation_m: np.ndarray, load_deflection_factor: float) -> np.ndarray:
    """Secant contact stiffness ``k_j = K sqrt(delta_j^+)`` in N/m (Eq. 11).

    ``k_j delta_j^+`` is the force of Eq. (8); the tangent stiffness is ``1.5 k_j`` (Eq. 17).
    """
    return load_deflection_factor * np.sqrt(np.maximum(deformation_m, 0.0))


def hertz_deflection(force_N: np.ndarray | float, load_deflection_factor: float) -> np.ndarray:
    """Inverse of Eq. (8): the deformation that carries ``force_N``, ``(Q / K)^(2/3)``."""
    return (np.asarray(force_N, dtype=float) / load_deflection_factor) ** (2.0 / 3.0)


def reference_deflection(
    load_N: float, n_balls: int, load_deflection_factor: float, *, stribeck: float = 5.0
) -> float:
    """Hertz deflection (m) of the most loaded ball by Stribeck's estimate.

    Stribeck's estimate of the largest ball load is ``Q_max = S F / N_b`` with ``S = 4.37``
    for zero clearance and ``S ~ 5`` for a typical clearance (Harris and Kotzalas, *Rolling
    Bearing Analysis*, 5th ed., Sec. 7.2). spallkit uses it as a scale, never as a result:
    for Newton starts, tolerances and depth bounds. The deflection is the inverse of
    Eq. (8).

    Examples
    --------
    >>> round(reference_deflection(500.0, 9, 7.93e9) * 1e6, 2)  # micrometres, 500 N, 9 balls
    10.71
    """
    return float(hertz_deflection(stribeck * abs(load_N) / n_balls, load_deflection_factor))
