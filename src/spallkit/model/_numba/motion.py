"""Compiled equations of motion (paper Section 2.5, Eqs. 7 to 14) and their parameter vector.

The optional roughness force (:mod:`spallkit.model.roughness`) is added between the rings
of Eq. (9); with ``par[P_ROUGH] == 0`` it costs one test per call and changes nothing.

The right-hand side is evaluated hundreds of thousands of times per simulated second, for
only ``N_b`` balls, so interpreted numpy would spend its time on dispatch. Its plain-numpy
twin is :func:`spallkit.model.dynamics.equations.equations_of_motion`; the tests hold the two
equal. ``cache=True``; of the fast-math flags only ``contract`` (a multiply and an add may
fuse into one FMA, as IEEE 754 allows; no reassociation, no finite-math assumptions), so
results are bit-reproducible across runs.

Two numba rules the kernels follow, each worth a large part of a call's time:
``error_model="numpy"`` (a division by zero gives inf, as in numpy, instead of raising), and
helpers inlined into a kernel take no arrays unless they are branch-free with one return.
Either a possible exception or such a helper makes numba keep the reference counting of
every array argument, several atomic operations per call.

The constants travel in one vector ``par`` laid out by :mod:`.layout` (its names are
re-exported here); the time-only part of Eq. (9), the cage and defect angles, is
:mod:`.kinematics`.

State vector ``y``
------------------
Eq. (10) plus velocities, with the optional resonator (ERRATA note 15) last::

    y = [x_i, y_i, x_o, y_o, vx_i, vy_i, vx_o, vy_o(, x_r, y_r, vx_r, vy_r)]
"""

from __future__ import annotations

import math

from numba import njit

from .kinematics import (  # noqa: F401  (re-exported: one import for the kernels' users)
    N_TERMS,
    TWO_PI,
    ball_psi,
    relative_angle,
    sincos,
    stage_terms,
    time_terms,
    wrap,
)
from .layout import *  # noqa: F403  (the P_* indices, layout, offsets)
from .layout import (
    P_CDAMP,
    P_CLEAR,
    P_COX,
    P_COY,
    P_CR,
    P_DEFECT,
    P_DEPTH,
    P_FX,
    P_FY,
    P_HALF,
    P_INV_ROUGH_DT,
    P_K,
    P_KOX,
    P_KOY,
    P_KR,
    P_MI,
    P_MO,
    P_MR,
    P_NB,
    P_NBND,
    P_NR,
    P_RBALL,
    P_RES,
    P_ROUGH,
    P_ROUGH_MARGIN,
    P_RRACE,
    P_SPACING,
    P_TOTAL_RATE,
    offsets,
)


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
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


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _piece(psi, par, bo, nbd):
    """Piece of the defect profile at ``psi``: 0 outside ``[b_0, b_last)``, else ``k`` for
    ``b_(k-1) <= psi < b_k`` (boundaries ``b`` at ``par[bo:bo + nbd]``).

    On each piece the profile of Eq. (5) is smooth; its slope (square defect: where the
    ball reaches the floor) or value (a table starting or ending above zero) may jump at a
    boundary. The integrator steps exactly onto boundaries (:mod:`.dop853`).
    """
    if psi < par[bo] or psi >= par[bo + nbd - 1]:
        return 0
    lo = 0
    hi = nbd - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if par[bo + mid] <= psi:
            lo = mid
        else:
            hi = mid
    return hi


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _profile(p, psi, par, to, td, nbd):
    """Depth in m and slope d(depth)/d(psi) in m/rad of piece ``p`` at ``psi``.

    Square defect (Eq. 5, ERRATA note 1): pieces ``1`` and ``nbd - 1`` are the ramps where
    the ball centre drops by ``R_b - sqrt(R_b^2 - x^2)``, ``x = R (half - |psi|) / 2`` (in
    the form ``x^2 / (R_b + root)``, free of cancellation); with four boundaries piece 2 is
    the floor at depth ``h``. Tabulated defect: piece ``p`` interpolates linearly between
    points ``p - 1`` and ``p``. Each formula continues smoothly past its piece, which is
    what the integrator evaluates while it locates the crossing.
    """
    if p == 0:
        return 0.0, 0.0
    if par[P_DEFECT] == 1.0:
        if nbd == 4 and p == 2:
            return par[P_DEPTH], 0.0
        rr = 0.5 * par[P_RRACE]
        rb = par[P_RBALL]
        half = par[P_HALF]
        left = p == 1
        x = rr * (half + psi) if left else rr * (half - psi)
        arg = rb * rb - x * x
        # beyond x = R_b (deeper than a ball radius) the drop is capped: only reached by
        # the continuation past the floor boundary
        root = math.sqrt(arg) if arg > 1e-30 * rb * rb else 1e-15 * rb
        slope = x / root * rr
        return x * x / (rb + root), slope if left else -slope
    o0 = par[to + p - 1]
    d0 = par[td + p - 1]
    slope = (par[td + p] - d0) / (par[to + p] - o0)
    return d0 + slope * (psi - o0), slope


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def _core(t, y, par, s0, c0, wc, psi0, wrel, mode, frozen, deltas, dydt, q_out, d_out):
    """Eq. (9) in first-order form, given the :func:`time_terms`. ``frozen`` and ``deltas``
    are compile-time constants at every call site. ``frozen`` selects where each ball's
    contact state and profile piece come from: the state itself (the physics), or ``mode``
    (``mode[j]`` 1 in contact, ``mode[N_b + j]`` the piece), which the integrator holds
    fixed over a step so that the right-hand side it sees is smooth; then, with ``deltas``,
    ``d_out[j]`` receives ``delta_j``; without, balls held out of contact are skipped (no
    force, and the integrator only needs their ``delta_j`` at the end of a step).
    """
    nb = int(par[P_NB])
    nbd = int(par[P_NBND])
    cb, sb, _, _, to, td, bo, ro, _ = offsets(par)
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
    fx = 0.0
    fy = 0.0
    for j in range(nb):
        if frozen and not deltas and mode[j] == 0.0:
            q_out[j] = 0.0
            continue
        cj = c0 * par[cb + j] - s0 * par[sb + j]
        sj = s0 * par[cb + j] + c0 * par[sb + j]
        depth = 0.0
        slope = 0.0
        if kind != 0:
            if frozen:
                p = int(mode[nb + j])
                if p != 0:
                    depth, slope = _profile(p, ball_psi(psi0, j, spacing), par, to, td, nbd)
            else:
                psi = ball_psi(psi0, j, spacing)
                if par[bo] <= psi < par[bo + nbd - 1]:  # over the defect
                    depth, slope = _profile(_piece(psi, par, bo, nbd), psi, par, to, td, nbd)
        delta = dx * cj + dy * sj - clear - depth  # Eq. (7)
        if frozen:
            if deltas:
                d_out[j] = delta
            contact = mode[j] != 0.0
            if delta < 0.0:  # continued past contact loss: the dashpot alone
                delta = 0.0
        else:
            contact = delta > 0.0
        if contact:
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


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def equations_of_motion(t, y, par, dydt, q_out):
    """Right-hand side of Eq. (9) in first-order form; also writes ``Q_j`` (Eq. 8) to q_out.

    Twin of :func:`spallkit.model.dynamics.equations.equations_of_motion`. Ball angles advance
    together (Eq. 3): ``cos phi_j, sin phi_j`` are the cage angle's rotated by the fixed
    offsets, so only one sine and one cosine are evaluated per call; the defect profile
    (Eq. 5) is only evaluated for balls over the defect.
    """
    s0, c0, wc, psi0, wrel = time_terms(t, par)
    # q_out stands in for the unused mode and d_out: frozen=False never touches them
    _core(t, y, par, s0, c0, wc, psi0, wrel, q_out, False, True, dydt, q_out, q_out)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def frozen_equations_of_motion(t, y, par, mode, dydt, q_out, d_out):
    """:func:`equations_of_motion` with each ball's contact state and defect piece held at
    ``mode`` (float64, ``2 N_b``), and ``delta_j`` written to ``d_out``.

    A ball held in contact is pushed by its dashpot, and by ``K max(delta, 0)^1.5``, even
    where ``delta_j < 0``; one held out of contact carries no force. With ``mode`` equal to
    :func:`current_mode` of the state it is :func:`equations_of_motion` exactly.
    """
    s0, c0, wc, psi0, wrel = time_terms(t, par)
    _core(t, y, par, s0, c0, wc, psi0, wrel, mode, True, True, dydt, q_out, d_out)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def staged_equations_of_motion(terms, s, y, par, mode, dydt, q_out, d_out):
    """:func:`frozen_equations_of_motion` at the time of stage ``s`` of
    :func:`stage_terms`."""
    b = N_TERMS * s
    _core(terms[b], y, par, terms[b + 1], terms[b + 2], terms[b + 3], terms[b + 4],
          terms[b + 5], mode, True, True, dydt, q_out, d_out)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def staged_forces(terms, s, y, par, mode, dydt, q_out):
    """:func:`staged_equations_of_motion` without ``delta_j``: what the integrator needs at
    the stages inside a step, where balls held out of contact cost nothing."""
    b = N_TERMS * s
    _core(terms[b], y, par, terms[b + 1], terms[b + 2], terms[b + 3], terms[b + 4],
          terms[b + 5], mode, True, False, dydt, q_out, q_out)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def current_mode(t, y, par, mode):
    """Write the contact states and profile pieces of the state ``(t, y)`` to ``mode``."""
    nb = int(par[P_NB])
    nbd = int(par[P_NBND])
    cb, sb, _, _, to, td, bo, _, _ = offsets(par)
    rel, _, phic, _ = relative_angle(t, par)
    s0, c0 = sincos(phic)
    kind = int(par[P_DEFECT])
    spacing = par[P_SPACING]
    psi0 = wrap(rel) if kind != 0 else 0.0
    for j in range(nb):
        cj = c0 * par[cb + j] - s0 * par[sb + j]
        sj = s0 * par[cb + j] + c0 * par[sb + j]
        p = 0
        depth = 0.0
        if kind != 0:
            psi = ball_psi(psi0, j, spacing)
            p = _piece(psi, par, bo, nbd)
            depth, _ = _profile(p, psi, par, to, td, nbd)
        delta = (y[0] - y[2]) * cj + (y[1] - y[3]) * sj - par[P_CLEAR] - depth
        mode[j] = 1.0 if delta > 0.0 else 0.0
        mode[nb + j] = p


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def deflection(t, dx, dy, par, piece, j):
    """``delta_j`` of Eq. (7) at time ``t`` for the relative displacement ``(dx, dy)`` in m,
    with ball ``j`` on profile piece ``piece`` (the integrator's event function)."""
    cb, sb, _, _, to, td, _, _, _ = offsets(par)
    rel, _, phic, _ = relative_angle(t, par)
    s0, c0 = sincos(phic)
    cj = c0 * par[cb + j] - s0 * par[sb + j]
    sj = s0 * par[cb + j] + c0 * par[sb + j]
    depth = 0.0
    if piece != 0:
        psi = ball_psi(wrap(rel), j, par[P_SPACING])
        depth, _ = _profile(piece, psi, par, to, td, int(par[P_NBND]))
    return dx * cj + dy * sj - par[P_CLEAR] - depth
