"""The parameter vector ``par`` of the compiled kernels: its scalars and array layout.

All constants of Eq. (9) travel in one float64 vector: the scalars at the indices ``P_*``
below, then the arrays at the offsets returned by :func:`layout`. This module is the one
definition of that layout: the kernels read ``par`` through these names and
:func:`spallkit.model.dynamics.system.build_system` writes it through them (they are also
importable from :mod:`.motion`). One array, not eight: every array argument of a
non-inlined numba call is passed as a seven-word struct, and with eight of them the call
overhead was larger than the physics.
"""

from __future__ import annotations

from numba import njit

__all__ = ["P_K", "P_CLEAR", "P_CDAMP", "P_MI", "P_MO", "P_KOX", "P_KOY", "P_COX", "P_COY",
           "P_FX", "P_FY", "P_SPACING", "P_KNOT_DT", "P_DEFECT", "P_INNER", "P_CENTER",
           "P_HALF", "P_DEPTH", "P_RRACE", "P_RBALL", "P_WSHAFT", "P_TOTAL_RATE", "P_RES",
           "P_MR", "P_KR", "P_CR", "P_DIVERGE", "P_NB", "P_NK", "P_NT", "P_INV_KNOT_DT",
           "P_ROUGH", "P_NR", "P_INV_ROUGH_DT", "P_ROUGH_MARGIN", "P_NBND", "N_PAR", "layout",
           "offsets"]

P_K = 0  # load-deflection factor, N/m^1.5
P_CLEAR = 1  # radial clearance c, m
P_CDAMP = 2  # contact damping constant, N s/m
P_MI = 3  # inner ring mass m_i, kg (Eq. 13)
P_MO = 4  # outer ring mass m_o, kg
P_KOX = 5  # support stiffness k_ox, N/m (Eq. 14)
P_KOY = 6  # support stiffness k_oy, N/m
P_COX = 7  # support damping c_ox, N s/m
P_COY = 8  # support damping c_oy, N s/m
P_FX = 9  # static load F_x on the inner ring, N (Eq. 1)
P_FY = 10  # static load F_y, N
P_SPACING = 11  # ball spacing, rad
P_KNOT_DT = 12  # cage-speed knot interval, s
P_DEFECT = 13  # 0 none, 1 square, 2 tabulated
P_INNER = 14  # 1 for an inner-race defect
P_CENTER = 15  # phi_f(0), rad
P_HALF = 16  # half extent, rad (square)
P_DEPTH = 17  # h, m (square)
P_RRACE = 18  # radius of the defective race, m
P_RBALL = 19  # ball radius R_b, m
P_WSHAFT = 20  # shaft speed, rad/s (inner-race defect rotation)
P_TOTAL_RATE = 21  # 1: dashpot sees the total d(delta_j)/dt, 0: ring velocities only
P_RES = 22  # 1 with resonator
P_MR = 23  # resonator mass, kg
P_KR = 24  # resonator stiffness, N/m
P_CR = 25  # resonator damping, N s/m
P_DIVERGE = 26  # |delta| beyond which the state is declared diverged, m
P_NB = 27  # number of balls
P_NK = 28  # number of slip knots
P_NT = 29  # number of table points
P_INV_KNOT_DT = 30  # 1 / P_KNOT_DT, 1/s: a multiply, not a divide, per call
P_ROUGH = 31  # 1 with the roughness force (spallkit.model.roughness)
P_NR = 32  # number of roughness knots
P_INV_ROUGH_DT = 33  # 1 / roughness knot interval, 1/s
P_ROUGH_MARGIN = 34  # roughness knots before t = 0
P_NBND = 35  # number of defect piece boundaries (see _piece)
N_PAR = 36  # number of scalars; the arrays of layout() follow them


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def layout(n_balls, n_knots, n_table, n_bounds, n_rough):
    """Offsets of the arrays packed after the ``N_PAR`` scalars of ``par``.

    Returns ``(cos_off, sin_off, knot_speed, knot_angle, table_offset, table_depth, bounds,
    rough, end)``: ``cos`` and ``sin`` of the ball offsets ``j 2 pi / N_b`` (``n_balls``
    each, Eq. 3), the cage-speed knots in rad/s and the cage angles at them in rad
    (``n_knots`` each, slip), the tabulated defect's angles in rad and depths in m
    (``n_table`` each), the defect's piece boundaries in rad (``n_bounds``, increasing, see
    :func:`.motion._piece`), the roughness force's B-spline coefficients in N (``n_rough`` pairs
    ``(c_x, c_y)``, interleaved), and the total length of ``par``. The counts are stored in
    ``par[P_NB]``, ``par[P_NK]``, ``par[P_NT]``, ``par[P_NBND]``, ``par[P_NR]``.
    """
    cb = N_PAR
    sb = cb + n_balls
    ks = sb + n_balls
    ka = ks + n_knots
    to = ka + n_knots
    td = to + n_table
    bo = td + n_table
    ro = bo + n_bounds
    return cb, sb, ks, ka, to, td, bo, ro, ro + 2 * n_rough


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def offsets(par):
    """:func:`layout` of this ``par``, from the counts stored in it."""
    return layout(int(par[P_NB]), int(par[P_NK]), int(par[P_NT]), int(par[P_NBND]),
                  int(par[P_NR]))
