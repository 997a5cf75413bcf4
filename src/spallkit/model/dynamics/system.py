"""Pack a :class:`~spallkit.model.params.Case` into the arrays the compiled kernels read."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._numba import kernels as kn
from ..bearing import SlipModel, slip_model
from ..defect import SquareDefect, TabulatedDefect, race_radius
from ..params import Case
from ..stiffness import contact_damping_constant


@dataclass(frozen=True)
class DynamicSystem:
    """Everything Eq. (9) needs for one record, in SI units (built once per simulation)."""

    case: Case
    par: np.ndarray  # packed constants, layout P_* and kernels.layout()
    slip: SlipModel
    table_offset_rad: np.ndarray  # tabulated profile (empty otherwise)
    contact_damping_Ns_per_m: float

    @property
    def n_state(self) -> int:
        return 12 if self.case.resonator is not None else 8

    def max_step_s(self) -> float:
        """Bound on the step: a ball may cross at most a quarter of the narrowest defect
        feature (the edge ramp, the extent, a table segment) in one step."""
        d = self.case.defect
        if d is None:
            return 1e-3
        b = self.case.bearing
        w_rel = abs(self.slip.speed_rad_s).max()
        if d.race == "inner":
            w_rel = abs(w_rel - self.par[kn.P_WSHAFT])
        if isinstance(d, SquareDefect):
            # Eq. (5): the drop reaches h where R u / 2 = sqrt(2 R_b h - h^2)
            h = min(d.depth_m, b.ball_radius_m)
            full = 2.0 * math.sqrt(2.0 * b.ball_radius_m * h - h * h) / race_radius(b, d.race)
            feature = min(d.extent_rad, full)
        else:
            feature = float(np.diff(self.table_offset_rad).min())
        return min(1e-3, 0.25 * feature / w_rel)


def build_system(case: Case, *, duration_s: float) -> DynamicSystem:
    b, a, op = case.bearing, case.assembly, case.operating
    c_contact = contact_damping_constant(b, case.damping, load_x_N=op.load_x_N,
                                         load_y_N=op.load_y_N)
    slip = slip_model(b, shaft_speed_hz=op.shaft_speed_hz, duration_s=duration_s,
                      slip_percent=op.slip_percent, seed=op.seed,
                      initial_cage_angle_rad=case.simulation.initial_cage_angle_rad)
    par = np.zeros(kn.N_PAR)
    par[kn.P_INV_KNOT_DT] = 1.0 / slip.knot_interval_s
    par[kn.P_K] = b.load_deflection_factor
    par[kn.P_CLEAR] = b.clearance_m
    par[kn.P_CDAMP] = c_contact
    par[kn.P_MI] = a.inner_mass_kg
    par[kn.P_MO] = a.outer_mass_kg
    par[kn.P_KOX] = a.support_stiffness_x_N_per_m
    par[kn.P_KOY] = a.support_stiffness_y_N_per_m
    par[kn.P_COX] = a.support_damping_x_Ns_per_m
    par[kn.P_COY] = a.support_damping_y_Ns_per_m
    par[kn.P_FX] = op.load_x_N
    par[kn.P_FY] = op.load_y_N
    par[kn.P_SPACING] = b.ball_spacing_rad
    par[kn.P_KNOT_DT] = slip.knot_interval_s
    par[kn.P_RBALL] = b.ball_radius_m
    par[kn.P_WSHAFT] = op.shaft_speed_rad_s
    par[kn.P_TOTAL_RATE] = 1.0 if case.damping.rate == "total" else 0.0
    # a relative displacement of a ball radius means the model has left its validity
    par[kn.P_DIVERGE] = b.ball_radius_m
    toff = np.zeros(0)
    tdep = np.zeros(0)
    d = case.defect
    if d is not None:
        par[kn.P_INNER] = 1.0 if d.race == "inner" else 0.0
        par[kn.P_CENTER] = d.center_rad
        par[kn.P_RRACE] = race_radius(b, d.race)
        if isinstance(d, SquareDefect):
            par[kn.P_DEFECT] = 1.0
            par[kn.P_HALF] = 0.5 * d.extent_rad
            par[kn.P_DEPTH] = d.depth_m
        elif isinstance(d, TabulatedDefect):
            par[kn.P_DEFECT] = 2.0
            toff = np.asarray(d.offset_rad, dtype=float)
            tdep = np.asarray(d.depth_m, dtype=float)
    r = case.resonator
    if r is not None:
        par[kn.P_RES] = 1.0
        par[kn.P_MR] = r.mass_kg
        par[kn.P_KR] = r.stiffness_N_per_m
        par[kn.P_CR] = r.damping_Ns_per_m
    offsets = b.ball_spacing_rad * np.arange(b.n_balls)
    par[kn.P_NB] = b.n_balls
    par[kn.P_NK] = slip.speed_rad_s.size
    par[kn.P_NT] = toff.size
    packed = np.concatenate([par, np.cos(offsets), np.sin(offsets), slip.speed_rad_s,
                             slip.angle_rad, toff, tdep])
    assert packed.size == kn.layout(b.n_balls, slip.speed_rad_s.size, toff.size)[-1]
    return DynamicSystem(case=case, par=packed, slip=slip, table_offset_rad=toff,
                         contact_damping_Ns_per_m=c_contact)
