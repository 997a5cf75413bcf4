"""Pack a :class:`~spallkit.model.params.Case` into what the compiled integrator reads.

The parameter vector's layout (the ``P_*`` indices and :func:`layout`) is defined in
:mod:`spallkit.model._numba.motion`, next to the kernel that reads it; this module only
writes it through those names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .._numba import motion as mo
from ..bearing import SlipModel, slip_model
from ..defect import SquareDefect, TabulatedDefect, race_radius
from ..params import Case
from ..quasistatic import load_distribution
from ..roughness import MARGIN_KNOTS, RoughnessForce, roughness_force
from ..stiffness import contact_damping_constant


@dataclass(frozen=True)
class DynamicSystem:
    """Everything Eq. (9) needs for one record, in SI units (built once per simulation)."""

    case: Case
    par: np.ndarray  # packed constants, layout of spallkit.model._numba.motion
    slip: SlipModel
    table_offset_rad: np.ndarray  # tabulated profile (empty otherwise)
    contact_damping_Ns_per_m: float
    roughness: RoughnessForce | None = None  # None when roughness_force_N is 0

    @property
    def n_state(self) -> int:
        """Length of the state vector: 8 (Eq. 10 plus velocities), 12 with the resonator."""
        return 12 if self.case.resonator is not None else 8

    def max_step_s(self) -> float:
        """Bound on the step: a ball may cross at most a quarter of the narrowest defect
        feature (the edge ramp, the extent, a table segment) in one step, and a step spans
        at most one roughness knot interval (the force's shortest feature)."""
        cap = 1e-3
        if self.roughness is not None:
            cap = min(cap, self.roughness.knot_interval_s)
        d = self.case.defect
        if d is None:
            return cap
        b = self.case.bearing
        w_rel = abs(self.slip.speed_rad_s).max()
        if d.race == "inner":
            w_rel = abs(w_rel - self.par[mo.P_WSHAFT])
        if isinstance(d, SquareDefect):
            # Eq. (5): the drop reaches h where R u / 2 = sqrt(2 R_b h - h^2)
            h = min(d.depth_m, b.ball_radius_m)
            full = 2.0 * math.sqrt(2.0 * b.ball_radius_m * h - h * h) / race_radius(b, d.race)
            feature = min(d.extent_rad, full)
        else:
            feature = float(np.diff(self.table_offset_rad).min())
        return min(cap, 0.25 * feature / w_rel)


def build_system(case: Case, *, duration_s: float) -> DynamicSystem:
    """Pack ``case`` for a record of ``duration_s`` seconds (the slip knots cover it)."""
    b, a, op = case.bearing, case.assembly, case.operating
    c_contact = contact_damping_constant(b, case.damping, load_x_N=op.load_x_N,
                                         load_y_N=op.load_y_N)
    slip = slip_model(b, shaft_speed_hz=op.shaft_speed_hz, duration_s=duration_s,
                      slip_percent=op.slip_percent, seed=op.seed,
                      initial_cage_angle_rad=case.simulation.initial_cage_angle_rad)
    d = case.defect
    toff = tdep = np.zeros(0)
    if isinstance(d, TabulatedDefect):
        toff = np.asarray(d.offset_rad, dtype=float)
        tdep = np.asarray(d.depth_m, dtype=float)
    rough = None
    if op.roughness_force_N > 0.0:
        rough = roughness_force(op.roughness_force_N, op.roughness_bandwidth_hz,
                                duration_s=duration_s, seed=op.seed)
    n_rough = 0 if rough is None else rough.coefficient_N.shape[0]
    n_knots = slip.speed_rad_s.size
    bounds = _piece_bounds(case)
    cb, sb, ks, ka, to, td, bo, ro, end = mo.layout(b.n_balls, n_knots, toff.size, bounds.size,
                                                    n_rough)
    par = np.zeros(end)
    par[mo.P_NB] = b.n_balls
    par[mo.P_NK] = n_knots
    par[mo.P_NT] = toff.size
    par[mo.P_NBND] = bounds.size
    par[mo.P_NR] = n_rough
    offsets = b.ball_spacing_rad * np.arange(b.n_balls)
    par[cb:sb] = np.cos(offsets)
    par[sb:ks] = np.sin(offsets)
    par[ks:ka] = slip.speed_rad_s
    par[ka:to] = slip.angle_rad
    par[to:td] = toff
    par[td:bo] = tdep
    par[bo:ro] = bounds
    if rough is not None:
        par[ro:end] = rough.coefficient_N.ravel()  # (c_x, c_y) interleaved
        par[mo.P_ROUGH] = 1.0
        par[mo.P_INV_ROUGH_DT] = 1.0 / rough.knot_interval_s
        par[mo.P_ROUGH_MARGIN] = MARGIN_KNOTS
    par[mo.P_INV_KNOT_DT] = 1.0 / slip.knot_interval_s
    par[mo.P_K] = b.load_deflection_factor
    par[mo.P_CLEAR] = b.clearance_m
    par[mo.P_CDAMP] = c_contact
    par[mo.P_MI] = a.inner_mass_kg
    par[mo.P_MO] = a.outer_mass_kg
    par[mo.P_KOX] = a.support_stiffness_x_N_per_m
    par[mo.P_KOY] = a.support_stiffness_y_N_per_m
    par[mo.P_COX] = a.support_damping_x_Ns_per_m
    par[mo.P_COY] = a.support_damping_y_Ns_per_m
    par[mo.P_FX] = op.load_x_N
    par[mo.P_FY] = op.load_y_N
    par[mo.P_SPACING] = b.ball_spacing_rad
    par[mo.P_KNOT_DT] = slip.knot_interval_s
    par[mo.P_RBALL] = b.ball_radius_m
    par[mo.P_WSHAFT] = op.shaft_speed_rad_s
    par[mo.P_TOTAL_RATE] = 1.0 if case.damping.rate == "total" else 0.0
    # a relative displacement of a ball radius means the model has left its validity
    par[mo.P_DIVERGE] = b.ball_radius_m
    if d is not None:
        par[mo.P_INNER] = 1.0 if d.race == "inner" else 0.0
        par[mo.P_CENTER] = d.center_rad
        par[mo.P_RRACE] = race_radius(b, d.race)
        if isinstance(d, SquareDefect):
            par[mo.P_DEFECT] = 1.0
            par[mo.P_HALF] = 0.5 * d.extent_rad
            par[mo.P_DEPTH] = d.depth_m
        elif isinstance(d, TabulatedDefect):
            par[mo.P_DEFECT] = 2.0
    r = case.resonator
    if r is not None:
        par[mo.P_RES] = 1.0
        par[mo.P_MR] = r.mass_kg
        par[mo.P_KR] = r.stiffness_N_per_m
        par[mo.P_CR] = r.damping_Ns_per_m
    return DynamicSystem(case=case, par=par, slip=slip, table_offset_rad=toff,
                         contact_damping_Ns_per_m=c_contact, roughness=rough)


def _piece_bounds(case: Case) -> np.ndarray:
    """Boundaries of the smooth pieces of the defect profile in ``psi`` (rad), increasing.

    Square defect (Eq. 5): the edges ``-+ half``, and where the ball centre reaches the floor,
    ``|psi| = half - x_f / (R / 2)`` with ``R_b - sqrt(R_b^2 - x_f^2) = min(h, R_b)``; if it
    never does (a defect narrower than the ball's drop) the two ramps meet at ``psi = 0``.
    Tabulated defect: its points. No defect: none.
    """
    d, b = case.defect, case.bearing
    if isinstance(d, TabulatedDefect):
        return np.asarray(d.offset_rad, dtype=float)
    if not isinstance(d, SquareDefect):
        return np.zeros(0)
    half = 0.5 * d.extent_rad
    h = min(d.depth_m, b.ball_radius_m)
    w = math.sqrt(2.0 * b.ball_radius_m * h - h * h) / (0.5 * race_radius(b, d.race))
    if w < half:
        return np.array([-half, -half + w, half - w, half])
    return np.array([-half, 0.0, half])


def initial_state(system: DynamicSystem) -> np.ndarray:
    """State at ``t = 0``: the quasi-static solution at ``phi_c(0)``, at rest (Section 4.1).

    Parameters
    ----------
    system : DynamicSystem
        From :func:`build_system`; ``phi_c(0)`` is
        ``system.case.simulation.initial_cage_angle_rad``.

    Returns
    -------
    numpy.ndarray, shape (8,) or (12,)
        ``[x_i, y_i, x_o, y_o, vx_i, vy_i, vx_o, vy_o]`` in m and m/s (Eq. 10), then
        ``[x_r, y_r, vx_r, vy_r]`` with the resonator. The outer ring sits at
        ``F / k_o`` on its support (Section 3.3), the inner ring at that plus the
        relative displacement of Eq. (16); all velocities are zero.
    """
    case = system.case
    op, a = case.operating, case.assembly
    phi0 = case.simulation.initial_cage_angle_rad
    defect = case.defect
    if defect is not None and defect.race == "inner":  # phi_f(0) is the given centre
        defect = replace(defect, center_rad=defect.center_rad - phi0 / case.bearing.cage_ratio)
    sol = load_distribution(case.bearing, load_x_N=op.load_x_N, load_y_N=op.load_y_N,
                            cage_angle_rad=[phi0], defect=defect)
    xo = op.load_x_N / a.support_stiffness_x_N_per_m  # Section 3.3
    yo = op.load_y_N / a.support_stiffness_y_N_per_m
    pos = [xo + sol.delta_x_m[0], yo + sol.delta_y_m[0], xo, yo]
    if case.resonator is not None:
        return np.array(pos + [0.0] * 4 + [xo, yo, 0.0, 0.0])
    return np.array(pos + [0.0] * 4)
