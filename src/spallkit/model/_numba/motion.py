"""Compiled equations of motion (paper Section 2.5, Eqs. 7 to 14) and their parameter vector.

The optional roughness force (:mod:`spallkit.model.roughness`) is added between the rings
of Eq. (9); with ``par[P_ROUGH] == 0`` it costs one test per call and changes nothing.

The right-hand side is evaluated hundreds of thousands of times per simulated second, for
only ``N_b`` balls, so interpreted numpy would spend its time on dispatch. Its plain-numpy
twin is :func:`spallkit.model.dynamics.equations.equations_of_motion`; the tests hold the two
equal. ``cache=True`` and no fastmath, so results are bit-reproducible across runs.

Parameter vector ``par``
------------------------
All constants travel in one float64 vector: the scalars at the indices ``P_*`` below, then
the arrays at the offsets returned by :func:`layout`. This module is the one definition of
that layout: the kernels read ``par`` through these names and
:func:`spallkit.model.dynamics.system.build_system` writes it through them. One array, not
eight: every array argument of a non-inlined numba call is passed as a seven-word struct,
and with eight of them the call overhead was larger than the physics.

State vector ``y``
------------------
Eq. (10) plus velocities, with the optional resonator (ERRATA note 15) last::

    y = [x_i, y_i, x_o, y_o, vx_i, vy_i, vx_o, vy_o(, x_r, y_r, vx_r, vy_r)]
"""

from __future__ import annotations

import math

from numba import njit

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
N_PAR = 35  # number of scalars; the arrays of layout() follow them


@njit(cache=True, inline="always")
def layout(n_balls, n_knots, n_table, n_rough):
    """Offsets of the arrays packed after the ``N_PAR`` scalars of ``par``.

    Returns ``(cos_off, sin_off, knot_speed, knot_angle, table_offset, table_depth, rough,
    end)``:
    ``cos`` and ``sin`` of the ball offsets ``j 2 pi / N_b`` (``n_balls`` each, Eq. 3), the
    cage-speed knots in rad/s and the cage angles at them in rad (``n_knots`` each, slip),
    the tabulated defect's angles in rad and depths in m (``n_table`` each), the roughness
    force's B-spline coefficients in N (``n_rough`` pairs ``(c_x, c_y)``, interleaved), and
    the total length of ``par``. The counts are stored in ``par[P_NB]``, ``par[P_NK]``,
    ``par[P_NT]``, ``par[P_NR]``.
    """
    cb = N_PAR
    sb = cb + n_balls
    ks = sb + n_balls
    ka = ks + n_knots
    to = ka + n_knots
    td = to + n_table
    ro = td + n_table
    return cb, sb, ks, ka, to, td, ro, ro + 2 * n_rough


@njit(cache=True, inline="always")
def _cage(t, par):
    """Cage angle and speed from the piecewise-linear speed knots (SlipModel)."""
    nk = int(par[P_NK])
    _, _, ks, ka, _, _, _, _ = layout(int(par[P_NB]), nk, int(par[P_NT]), int(par[P_NR]))
    dt = par[P_KNOT_DT]
    k = min(max(int(t * par[P_INV_KNOT_DT]), 0), nk - 2)
    tau = t - k * dt
    w0 = par[ks + k]
    acc = (par[ks + k + 1] - w0) * par[P_INV_KNOT_DT]
    return par[ka + k] + w0 * tau + 0.5 * acc * tau * tau, w0 + acc * tau


@njit(cache=True, inline="always")
def _roughness(t, par, ro):
    """Roughness force ``(F_x, F_y)`` in N at ``t``: the quintic B-spline of
    :class:`spallkit.model.roughness.RoughnessForce` (its ``force_N`` is the twin).

    Knot ``j`` sits at ``t = (j - margin) dt``; on ``[k, k + 1)`` in knot units the six
    coefficients ``k - 2 .. k + 3`` are weighted by the uniform quintic B-spline basis
    (times 120).
    """
    s = t * par[P_INV_ROUGH_DT] + par[P_ROUGH_MARGIN]
    # the knots cover the record with a margin; the clamp only guards memory if a caller
    # integrates past the duration the system was built for
    k = min(max(int(s), 2), int(par[P_NR]) - 4)
    u = s - k
    v = 1.0 - u
    u2 = u * u
    v2 = v * v
    w0 = v2 * v2 * v
    w1 = 26.0 + u * (-50.0 + u * (20.0 + u * (20.0 + u * (-20.0 + 5.0 * u))))
    w2 = 66.0 + u2 * (-60.0 + u2 * (30.0 - 10.0 * u))
    w3 = 26.0 + u * (50.0 + u * (20.0 + u * (-20.0 + u * (-20.0 + 10.0 * u))))
    w4 = 1.0 + u * (5.0 + u * (10.0 + u * (10.0 + u * (5.0 - 5.0 * u))))
    w5 = u2 * u2 * u
    j = ro + 2 * (k - 2)
    fx = (w0 * par[j] + w1 * par[j + 2] + w2 * par[j + 4] + w3 * par[j + 6]
          + w4 * par[j + 8] + w5 * par[j + 10])
    fy = (w0 * par[j + 1] + w1 * par[j + 3] + w2 * par[j + 5] + w3 * par[j + 7]
          + w4 * par[j + 9] + w5 * par[j + 11])
    return fx * (1.0 / 120.0), fy * (1.0 / 120.0)


@njit(cache=True)
def _table_depth(psi, par, to, td, n):
    """Linear interpolation of a tabulated profile (``n`` offsets at ``par[to:]``, depths at
    ``par[td:]``) and its slope d(depth)/d(psi)."""
    if psi <= par[to] or psi >= par[to + n - 1]:
        return 0.0, 0.0
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if par[to + mid] <= psi:
            lo = mid
        else:
            hi = mid
    slope = (par[td + hi] - par[td + lo]) / (par[to + hi] - par[to + lo])
    return par[td + lo] + slope * (psi - par[to + lo]), slope


@njit(cache=True)
def equations_of_motion(t, y, par, dydt, q_out):
    """Right-hand side of Eq. (9) in first-order form; also writes ``Q_j`` (Eq. 8) to q_out.

    Twin of :func:`spallkit.model.dynamics.equations.equations_of_motion`. Ball angles advance
    together (Eq. 3): ``cos phi_j, sin phi_j`` are the cage angle's rotated by the fixed
    offsets, so only one sine and one cosine are evaluated per call; the defect profile
    (Eq. 5) is only evaluated for balls over the defect.
    """
    nb = int(par[P_NB])
    nt = int(par[P_NT])
    cb, sb, _, _, to, td, ro, _ = layout(nb, int(par[P_NK]), nt, int(par[P_NR]))
    phic, wc = _cage(t, par)
    c0 = math.cos(phic)
    s0 = math.sin(phic)
    dx = y[0] - y[2]
    dy = y[1] - y[3]
    dvx = y[4] - y[6]
    dvy = y[5] - y[7]
    kind = int(par[P_DEFECT])
    total = par[P_TOTAL_RATE] != 0.0
    K = par[P_K]
    clear = par[P_CLEAR]
    cd = par[P_CDAMP]
    spacing = par[P_SPACING]
    psi0 = 0.0
    wrel = wc
    if kind != 0:
        rel = phic - par[P_CENTER]
        if par[P_INNER] != 0.0:
            rel -= par[P_WSHAFT] * t
            wrel = wc - par[P_WSHAFT]
        psi0 = rel - 2.0 * math.pi * math.floor((rel + math.pi) / (2.0 * math.pi))
    half = par[P_HALF]
    h = par[P_DEPTH]
    rr = 0.5 * par[P_RRACE]
    rb = par[P_RBALL]
    fx = 0.0
    fy = 0.0
    for j in range(nb):
        cj = c0 * par[cb + j] - s0 * par[sb + j]
        sj = s0 * par[cb + j] + c0 * par[sb + j]
        depth = 0.0
        slope = 0.0
        if kind != 0:
            psi = psi0 + j * spacing
            if psi >= math.pi:
                psi -= 2.0 * math.pi
            if kind == 1:
                apsi = abs(psi)
                if apsi < half:
                    x = rr * (half - apsi)  # Eq. (5) with ERRATA note 1
                    arg = rb * rb - x * x
                    if arg > 0.0:
                        root = math.sqrt(arg)
                        drop = x * x / (rb + root)
                        if drop < h:
                            depth = drop
                            slope = -x / root * rr * (1.0 if psi > 0.0 else -1.0)
                        else:
                            depth = h
                    else:
                        depth = h
            else:
                depth, slope = _table_depth(psi, par, to, td, nt)
        delta = dx * cj + dy * sj - clear - depth  # Eq. (7)
        if delta > 0.0:
            root = math.sqrt(delta)
            q = K * delta * root  # Eqs. (8), (11): k_j delta_j = K delta_j^1.5
            rate = dvx * cj + dvy * sj
            if total:
                rate += (dy * cj - dx * sj) * wc - slope * wrel
            f = q + cd * rate  # damping only while in contact (ERRATA note 6)
            fx += f * cj
            fy += f * sj
            q_out[j] = q
        else:
            q_out[j] = 0.0
    for i in range(4):
        dydt[i] = y[i + 4]
    # Eqs. (9), (12) to (14); the load F acts on the inner ring (ERRATA note 5), the
    # roughness force between the rings (+ on the inner, - on the outer).
    lx = par[P_FX]
    ly = par[P_FY]
    ox = fx
    oy = fy
    if par[P_ROUGH] != 0.0:
        rfx, rfy = _roughness(t, par, ro)
        lx += rfx
        ly += rfy
        ox -= rfx
        oy -= rfy
    dydt[4] = (lx - fx) / par[P_MI]
    dydt[5] = (ly - fy) / par[P_MI]
    rx = 0.0
    ry = 0.0
    if par[P_RES] != 0.0:
        rx = par[P_KR] * (y[8] - y[2]) + par[P_CR] * (y[10] - y[6])
        ry = par[P_KR] * (y[9] - y[3]) + par[P_CR] * (y[11] - y[7])
        dydt[8] = y[10]
        dydt[9] = y[11]
        dydt[10] = -rx / par[P_MR]
        dydt[11] = -ry / par[P_MR]
    dydt[6] = (ox - par[P_KOX] * y[2] - par[P_COX] * y[6] + rx) / par[P_MO]
    dydt[7] = (oy - par[P_KOY] * y[3] - par[P_COY] * y[7] + ry) / par[P_MO]
