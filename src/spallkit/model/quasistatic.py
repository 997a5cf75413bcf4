"""Quasi-static load distribution (paper Section 3.1, Eqs. 15 and 16).

At each cage angle the relative displacement ``q = [delta_x, delta_y]`` (Eq. 16) solves the
force balance of Eq. (15), ``F = sum_j Q_j [cos phi_j, sin phi_j]``, with ``Q_j`` from
Eqs. (7) and (8). The balance is the gradient of the convex potential
``V(q) = sum_j K (delta_j^+)^2.5 / 2.5``, so Newton-Raphson with a backtracking line search
on ``V(q) - F.q`` converges from any start; its Jacobian is the stiffness ``K_b`` of Eq. (17).
All cage angles are solved at once (vectorised), warm-started from the defect-free solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import NoEquilibriumError
from ._numba.newton import LOAD_ROUNDINGS, RESOLVED, quasi_static_newton
from .bearing import Bearing, ball_angles
from .contact import contact_force, reference_deflection
from .defect import Defect, depth_profile

if TYPE_CHECKING:  # xarray costs a quarter of a second: imported where used
    import xarray as xr

#: Convergence: the force residual must fall below this fraction of the applied load.
FORCE_RTOL = 1e-12


@dataclass(frozen=True)
class LoadDistribution:
    """Solution of Eq. (15) at ``n`` cage angles (arrays shaped ``(n,)`` or ``(n, N_b)``)."""

    cage_angle_rad: np.ndarray
    ball_angle_rad: np.ndarray
    delta_x_m: np.ndarray
    delta_y_m: np.ndarray
    defect_depth_m: np.ndarray
    deformation_m: np.ndarray
    load_N: np.ndarray
    iterations: int

    @property
    def cos(self) -> np.ndarray:
        return np.cos(self.ball_angle_rad)

    @property
    def sin(self) -> np.ndarray:
        return np.sin(self.ball_angle_rad)

    @property
    def force_x_N(self) -> np.ndarray:
        """``F_xj = Q_j cos phi_j`` (Eq. 15)."""
        return self.load_N * np.cos(self.ball_angle_rad)

    @property
    def force_y_N(self) -> np.ndarray:
        """``F_yj = Q_j sin phi_j`` (Eq. 15)."""
        return self.load_N * np.sin(self.ball_angle_rad)

    @property
    def balls_in_defect(self) -> np.ndarray:
        """Number of balls over the defect (``d(phi_j) > 0``) at each cage angle."""
        return np.count_nonzero(self.defect_depth_m > 0.0, axis=-1)

    def variables(self) -> dict[str, tuple]:
        """``xarray`` variables as ``name: (dims, data, attrs)``, with units."""
        cage, both = ("cage_angle_rad",), ("cage_angle_rad", "ball")
        return {
            "delta_x_m": (cage, self.delta_x_m, {"units": "m", "equation": "Eq. (16)"}),
            "delta_y_m": (cage, self.delta_y_m, {"units": "m", "equation": "Eq. (16)"}),
            "ball_angle_rad": (both, self.ball_angle_rad, {"units": "rad", "equation": "Eq. (3)"}),
            "defect_depth_m": (both, self.defect_depth_m, {"units": "m", "equation": "Eq. (5)"}),
            "deformation_m": (both, self.deformation_m, {"units": "m", "equation": "Eq. (7)"}),
            "Q_N": (both, self.load_N, {"units": "N", "equation": "Eq. (8)"}),
            "F_x_N": (both, self.force_x_N, {"units": "N", "equation": "Eq. (15)"}),
            "F_y_N": (both, self.force_y_N, {"units": "N", "equation": "Eq. (15)"}),
            "balls_in_defect": (cage, self.balls_in_defect, {"units": "1"}),
        }

    def coords(self) -> dict[str, tuple]:
        ball = np.arange(1, self.ball_angle_rad.shape[-1] + 1)
        return {"cage_angle_rad": ("cage_angle_rad", self.cage_angle_rad, {"units": "rad"}),
                "ball": ("ball", ball, {"long_name": "ball index j of Eq. (3)"})}

    def to_xarray(self) -> xr.Dataset:
        import xarray as xr

        return xr.Dataset(self.variables(), coords=self.coords(),
                          attrs={"newton_iterations": self.iterations})


def _start(bearing: Bearing, load_x_N: float, load_y_N: float) -> np.ndarray:
    """Stribeck-based start: the most loaded ball carries ``5 F / N_b`` (an over-estimate,
    so the start is on the compressed side where Newton converges monotonically). A
    preload (negative clearance) only stiffens the bearing, so the start stays the
    zero-clearance one then; with a clearance, the rings first close it."""
    f = math.hypot(load_x_N, load_y_N)
    d0 = max(bearing.clearance_m, 0.0) + reference_deflection(f, bearing.n_balls,
                                                              bearing.load_deflection_factor)
    return np.array([d0 * load_x_N / f, d0 * load_y_N / f])


def _newton(cos, sin, gap, stiffness_K, load, q0, max_iter):
    """Damped Newton on ``V(q) - F.q`` for all rows at once. Returns ``(q, iterations, ok)``.

    Twin of :func:`spallkit.model._numba.newton.quasi_static_newton`, with the same line
    search (Armijo on the potential, the residual norm where the potential cannot resolve
    the decrease: :data:`~spallkit.model._numba.newton.RESOLVED`)."""
    n = cos.shape[0]
    q = np.broadcast_to(q0, (n, 2)).copy()
    fx, fy = load
    scale = max(math.hypot(fx, fy), 1e-300)
    K = stiffness_K

    def balance(qq, rows):
        """Residual ``(rx, ry)``, the contact terms ``max(delta, 0)`` and their square roots,
        and the potential, at the given rows."""
        delta = qq[:, :1] * cos[rows] + qq[:, 1:] * sin[rows] - gap[rows]
        dp = np.maximum(delta, 0.0)
        sq = np.sqrt(dp)
        Q = K * dp * sq
        rx = np.sum(Q * cos[rows], axis=1) - fx
        ry = np.sum(Q * sin[rows], axis=1) - fy
        pot = (K / 2.5) * np.sum(dp * dp * sq, axis=1) - fx * qq[:, 0] - fy * qq[:, 1]
        return rx, ry, sq, pot, np.sum(Q, axis=1)

    d_ref = (scale / K) ** (2.0 / 3.0)
    every = np.arange(n)
    for it in range(1, max_iter + 1):
        rx, ry, sq, phi0, qsum = balance(q, every)
        r0 = np.hypot(rx, ry)
        done = r0 <= np.maximum(FORCE_RTOL * scale, LOAD_ROUNDINGS * qsum)
        if done.all():
            return q, it - 1, done
        k = 1.5 * K * sq
        kc = k * cos
        kxx = np.sum(kc * cos, axis=1)
        kxy = np.sum(kc * sin, axis=1)
        kyy = np.sum(k * sin * sin, axis=1)
        # Levenberg term keeps the step finite when fewer than two balls touch; it scales
        # with the residual, so it vanishes at the solution and convergence stays quadratic.
        mu = 1e-10 * (kxx + kyy) + r0 / d_ref
        kxx = kxx + mu
        kyy = kyy + mu
        det = kxx * kyy - kxy * kxy
        step = np.stack([-(kyy * rx - kxy * ry) / det, -(kxx * ry - kxy * rx) / det], axis=1)
        step[done] = 0.0
        slope = np.sum(np.stack([rx, ry], axis=1) * step, axis=1)
        size = np.abs(fx * q[:, 0]) + np.abs(fy * q[:, 1])  # magnitude of the load terms
        t = np.ones(n)
        trial = q + step

        rows = every
        for halvings in range(41):
            trx, try_, _, pot, _ = balance(trial[rows], rows)
            worse = pot > phi0[rows] + 1e-4 * t[rows] * slope[rows] + 1e-15 * np.abs(phi0[rows])
            unresolved = -t[rows] * slope[rows] <= RESOLVED * size[rows]
            rows = rows[worse & ~(unresolved & (np.hypot(trx, try_) < r0[rows]))]
            if rows.size == 0 or halvings == 40:
                break
            t[rows] *= 0.5
            trial[rows] = q[rows] + t[rows, None] * step[rows]
        q = trial
    rx, ry, _, _, qsum = balance(q, every)
    return q, max_iter, np.hypot(rx, ry) <= np.maximum(FORCE_RTOL * scale, LOAD_ROUNDINGS * qsum)


def load_distribution(
    bearing: Bearing,
    *,
    load_x_N: float,
    load_y_N: float,
    cage_angle_rad: np.ndarray | float,
    defect: Defect | None = None,
    initial_q_m: np.ndarray | None = None,
    max_iter: int = 100,
    compiled: bool = True,
) -> LoadDistribution:
    """Solve Eq. (15) at every cage angle.

    Parameters
    ----------
    bearing : Bearing
    load_x_N, load_y_N : float
        Static load ``F`` of Eq. (1) on the inner ring, in N.
    cage_angle_rad : array_like, shape (n,)
        Cage angles ``phi_c`` (Eq. 3) in rad.
    defect : SquareDefect or TabulatedDefect, optional
        ``None`` solves the defect-free bearing (``d = 0``).
    initial_q_m : array_like, shape (2,), optional
        Start for ``[delta_x, delta_y]`` in m at the first angle; default the defect-free
        solution. The compiled solver warm-starts each angle from the previous one.
    max_iter : int
        Newton iterations allowed per cage angle.
    compiled : bool
        Use the numba kernel (default) or its plain-numpy twin (all angles at once).

    Returns
    -------
    LoadDistribution
        ``delta_x_m``, ``delta_y_m`` ``(n,)`` in m (``q_bar`` of Eq. 16); ``ball_angle_rad``
        (Eq. 3), ``defect_depth_m`` (Eq. 5), ``deformation_m`` (Eq. 7) and ``load_N``
        (``Q_j``, Eq. 8), each ``(n, N_b)``; ``.to_xarray()`` gives them labelled.

    Raises
    ------
    NoEquilibriumError
        When Newton does not converge, or when every loaded ball rests on the floor of the
        defect, i.e. the balls outside the defect cannot carry the load.

    Examples
    --------
    >>> from spallkit.casefile import paper_case
    >>> case = paper_case()  # 400 N down, 20 deg defect at 270 deg
    >>> sol = load_distribution(case.bearing, load_x_N=0.0, load_y_N=-400.0,
    ...                         cage_angle_rad=np.radians([0.0, 10.0, 20.0]), defect=case.defect)
    >>> sol.load_N.shape, sol.balls_in_defect.tolist()
    ((3, 9), [1, 0, 0])
    >>> bool(np.allclose(sol.force_y_N.sum(axis=1), -400.0))  # the balance of Eq. (15)
    True
    """
    phi_c = np.atleast_1d(np.asarray(cage_angle_rad, dtype=float))
    phi = ball_angles(bearing, phi_c)
    cos, sin = np.cos(phi), np.sin(phi)
    depth = depth_profile(defect, bearing, phi, phi_c)
    gap = bearing.clearance_m + depth
    K = bearing.load_deflection_factor
    load = (float(load_x_N), float(load_y_N))
    if initial_q_m is None:
        q0 = _start(bearing, *load)
        if defect is not None:  # defect-free solution at one angle, then warm-start
            free = np.full((1, bearing.n_balls), bearing.clearance_m)
            q0 = quasi_static_newton(cos[:1], sin[:1], free, K, load[0], load[1],
                                     float(q0[0]), float(q0[1]), FORCE_RTOL, max_iter)[0][0]
    else:
        q0 = np.asarray(initial_q_m, dtype=float)
    if compiled:
        q, iterations, ok = quasi_static_newton(
            cos, sin, gap, K, load[0], load[1], float(q0[0]), float(q0[1]), FORCE_RTOL, max_iter)
    else:
        q, iterations, ok = _newton(cos, sin, gap, K, load, q0, max_iter)
    deformation = q[:, :1] * cos + q[:, 1:] * sin - gap
    Q = contact_force(deformation, K)
    if defect is not None:
        floor = depth >= (1.0 - 1e-9) * defect.max_depth_m
        carried_off_floor = np.any((Q > 0.0) & ~floor, axis=1)
        ok = ok & carried_off_floor
    if not ok.all():
        bad = np.flatnonzero(~ok)
        where = np.degrees(phi_c[bad[0]])
        if defect is not None:
            why = (f"the balls outside the defect cannot carry the load of "
                   f"{math.hypot(*load):.4g} N; use a smaller defect or check the load")
        else:
            why = (f"Newton's method did not converge for the load of {math.hypot(*load):.4g} N "
                   "and clearance of the case; check the load, clearance and load-deflection "
                   "factor")
        raise NoEquilibriumError(
            f"no quasi-static equilibrium at cage angle {where:.2f} deg "
            f"({bad.size} of {phi_c.size} angles): {why}")
    return LoadDistribution(
        cage_angle_rad=phi_c,
        ball_angle_rad=phi,
        delta_x_m=q[:, 0],
        delta_y_m=q[:, 1],
        defect_depth_m=depth,
        deformation_m=deformation,
        load_N=Q,
        iterations=iterations,
    )
