"""Bearing stiffness and damping matrices (paper Section 3.2 and 3.3, Eqs. 17 and 20).

Array convention: matrices are returned as ``(..., 2, 2)`` stacks over cage angles.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .bearing import DEFAULT_CAGE_STEPS, Bearing
from .params import ContactDamping
from .quasistatic import LoadDistribution, load_distribution


def bearing_stiffness(solution: LoadDistribution, load_deflection_factor: float) -> np.ndarray:
    """``K_b = 1.5 K sum_j sqrt(delta_j^+) u_j u_j^T`` at each cage angle (Eq. 17), N/m.

    ``u_j = [cos phi_j, sin phi_j]``. Shape ``(n, 2, 2)``, symmetric positive semi-definite.
    """
    k = 1.5 * load_deflection_factor * np.sqrt(np.maximum(solution.deformation_m, 0.0))
    return _outer_sum(k, solution.ball_angle_rad)


def bearing_damping(ball_angle_rad: np.ndarray, contact_damping_Ns_per_m: float, *,
                    deformation_m: np.ndarray | None = None) -> np.ndarray:
    """``C_b = c sum_j u_j u_j^T`` over all balls, as printed in Eq. (20) (ERRATA note 6).

    With ``deformation_m`` (the ``delta_j`` of Eq. 7, same shape as ``ball_angle_rad``) the
    sum runs over the balls in contact only, ``delta_j > 0``: the linearisation of the
    time-domain model, whose dashpot acts only in contact (ERRATA note 6's default).
    """
    weight = np.full(ball_angle_rad.shape, float(contact_damping_Ns_per_m))
    if deformation_m is not None:
        weight = np.where(np.asarray(deformation_m) > 0.0, weight, 0.0)
    return _outer_sum(weight, ball_angle_rad)


def _outer_sum(weight: np.ndarray, phi: np.ndarray) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    wc = weight * c
    out = np.empty(phi.shape[:-1] + (2, 2))
    out[..., 0, 0] = np.sum(wc * c, axis=-1)
    out[..., 0, 1] = out[..., 1, 0] = np.sum(wc * s, axis=-1)
    out[..., 1, 1] = np.sum(weight * s * s, axis=-1)
    return out


@lru_cache(maxsize=256)  # pure function of frozen inputs; sweeps call it per point
def contact_damping_constant(
    bearing: Bearing,
    damping: ContactDamping,
    *,
    load_x_N: float,
    load_y_N: float,
    n_angles: int = DEFAULT_CAGE_STEPS,
) -> float:
    """Viscous contact damping constant ``c`` in N s/m (Section 3.3, ERRATA note 7).

    With a ratio, ``c`` is chosen so that the defect-free ``c_yy`` of Eq. (20) equals
    ``ratio`` times the defect-free ``k_yy`` of Eq. (17), both averaged over one ball spacing.
    """
    if damping.constant_Ns_per_m is not None:
        return float(damping.constant_Ns_per_m)
    phi_c = np.linspace(0.0, bearing.ball_spacing_rad, n_angles, endpoint=False)
    free = load_distribution(bearing, load_x_N=load_x_N, load_y_N=load_y_N, cage_angle_rad=phi_c)
    k_yy = bearing_stiffness(free, bearing.load_deflection_factor)[:, 1, 1].mean()
    c_yy_per_unit = bearing_damping(free.ball_angle_rad, 1.0)[:, 1, 1].mean()
    return float(damping.ratio * k_yy / c_yy_per_unit)
