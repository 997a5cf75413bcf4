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
P_NBND = 35  # number of defect piece boundaries (see _piece)
N_PAR = 36  # number of scalars; the arrays of layout() follow them

TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def layout(n_balls, n_knots, n_table, n_bounds, n_rough):
    """Offsets of the arrays packed after the ``N_PAR`` scalars of ``par``.

    Returns ``(cos_off, sin_off, knot_speed, knot_angle, table_offset, table_depth, bounds,
    rough, end)``: ``cos`` and ``sin`` of the ball offsets ``j 2 pi / N_b`` (``n_balls``
    each, Eq. 3), the cage-speed knots in rad/s and the cage angles at them in rad
    (``n_knots`` each, slip), the tabulated defect's angles in rad and depths in m
    (``n_table`` each), the defect's piece boundaries in rad (``n_bounds``, increasing, see
    :func:`_piece`), the roughness force's B-spline coefficients in N (``n_rough`` pairs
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


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def _cage(t, par):
    """Cage angle and speed from the piecewise-linear speed knots (SlipModel)."""
    nk = int(par[P_NK])
    _, _, ks, ka, _, _, _, _, _ = offsets(par)
    dt = par[P_KNOT_DT]
    k = min(max(int(t * par[P_INV_KNOT_DT]), 0), nk - 2)
    tau = t - k * dt
    w0 = par[ks + k]
    acc = (par[ks + k + 1] - w0) * par[P_INV_KNOT_DT]
    return par[ka + k] + w0 * tau + 0.5 * acc * tau * tau, w0 + acc * tau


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


# fdlibm's split of pi/2 (33 + 53 bits; k pi/2 exact for |k| < 2^20, i.e. any cage angle of a
# record up to hours long) and its minimax kernels for sin and cos on [-pi/4, pi/4]
_PIO2_1 = 1.57079632673412561417e00
_PIO2_1T = 6.07710050650619224932e-11
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def sincos(x):
    """``(sin x, cos x)`` to about one ulp (fdlibm's kernels after Cody-Waite reduction).

    Why not ``math.sin`` and ``math.cos``: the libm calls were a quarter of the right-hand
    side's time; these polynomials are inlined and pipelined with the ball loop.
    """
    k = math.floor(x * 0.63661977236758134308 + 0.5)  # nearest multiple of pi/2
    r = (x - k * _PIO2_1) - k * _PIO2_1T
    z = r * r
    v = z * r
    sn = r + v * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    cs = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (
        _C4 + z * (_C5 + z * _C6))))))
    # the quadrant's swap and signs as exact multiplications by 0 and +-1, not branches: a
    # branch in an inlined helper stops numba from pruning its reference counting
    quadrant = int(k) & 3
    swap = float(quadrant & 1)
    keep = 1.0 - swap
    sign_s = 1.0 - 2.0 * float(quadrant >> 1)
    sign_c = 1.0 - 2.0 * float(((quadrant + 1) >> 1) & 1)
    return sign_s * (sn * keep + cs * swap), sign_c * (cs * keep + sn * swap)


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def relative_angle(t, par):
    """Defect-relative angle of ball 1 and the rates (Eqs. 3 and 5).

    Returns ``(rel, w_rel, phi_c, w_c)``: ``rel = phi_c - phi_f(t)`` unwrapped in rad (for an
    inner-race defect ``phi_f`` turns with the shaft), its rate ``w_rel`` in rad/s, the cage
    angle and the cage speed. Ball ``j`` (0-based) sits at ``wrap(rel + j spacing)``.
    """
    phic, wc = _cage(t, par)
    # branch-free (P_INNER is 0 or 1, exact either way): a branch here would stop numba
    # from pruning the reference counting of par in every caller
    w_f = par[P_INNER] * par[P_WSHAFT]
    return phic - par[P_CENTER] - w_f * t, wc - w_f, phic, wc


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def wrap(a):
    """``a`` wrapped to ``[-pi, pi)`` (ERRATA note 2)."""
    return a - TWO_PI * math.floor((a + math.pi) / TWO_PI)


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def ball_psi(psi0, j, spacing):
    """``psi`` of ball ``j`` from ball 1's wrapped ``psi0``, itself in ``[-pi, pi)``."""
    psi = psi0 + j * spacing
    if psi >= math.pi:
        psi -= TWO_PI
    return psi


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
def time_terms(t, par):
    """The cage's part of Eq. (9), which depends on time alone: ``(sin phi_c, cos phi_c,
    w_c, psi_1, w_rel)``, the cage angle's sine and cosine and its speed (Eq. 3), and ball
    1's defect-relative angle wrapped to ``[-pi, pi)`` and its rate (Eq. 5).

    Why apart: it is most of the latency of a right-hand side call and none of it depends
    on the state, so the integrator evaluates it for all stages of a step at once
    (:func:`stage_terms`), where the evaluations overlap, instead of one after the other.
    """
    rel, wrel, phic, wc = relative_angle(t, par)
    s0, c0 = sincos(phic)
    return s0, c0, wc, wrap(rel), wrel


#: Entries per stage in the array of :func:`stage_terms`: the time, then :func:`time_terms`.
N_TERMS = 6


# Taylor coefficients (-1)^k / n! of sin and cos
_T3, _T5, _T7, _T9 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
_T4, _T6, _T8, _T10 = 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0, -1.0 / 3628800.0


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def stage_terms(t, h, c, first, last, par, terms):
    """The time ``t + c[s] h`` and its :func:`time_terms` for ``s`` in ``[first, last)``,
    into ``terms[N_TERMS s:N_TERMS (s + 1)]``.

    The stage angles are the angle at ``t`` turned by the small increments ``d`` of a step:
    ``sin(phi + d) = sin phi cos d + cos phi sin d`` with ``sin d``, ``cos d`` from their
    series (to 1e-22 for ``|d| < 0.05``), a few multiplications instead of a reduction
    and two kernels per stage; within an ulp or two of :func:`time_terms`.
    """
    rel0, _, phic0, _ = relative_angle(t, par)
    sin0, cos0 = sincos(phic0)
    psi00 = wrap(rel0)
    # within one slip-knot segment the cage angle is a quadratic in time (SlipModel)
    nk = int(par[P_NK])
    inv = par[P_INV_KNOT_DT]
    k0 = min(max(int(t * inv), 0), nk - 2)
    same_segment = min(max(int((t + h) * inv), 0), nk - 2) == k0
    _, _, ks, _, _, _, _, _, _ = offsets(par)
    tau0 = t - k0 * par[P_KNOT_DT]
    acc = (par[ks + k0 + 1] - par[ks + k0]) * inv
    w_t = par[ks + k0] + acc * tau0
    w_f = par[P_INNER] * par[P_WSHAFT]
    for s in range(first, last):
        tau = c[s] * h
        ts = t + tau
        if same_segment:
            d = tau * (w_t + 0.5 * acc * tau)
            wc = w_t + acc * tau
            wrel = wc - w_f
            rel = rel0 + (d - w_f * tau)
        else:
            rel, wrel, phic, wc = relative_angle(ts, par)
            d = phic - phic0
        if abs(d) < 0.05:
            z = d * d
            sd = d + d * z * (_T3 + z * (_T5 + z * (_T7 + z * _T9)))
            cd = 1.0 + z * (-0.5 + z * (_T4 + z * (_T6 + z * (_T8 + z * _T10))))
            s0 = sin0 * cd + cos0 * sd
            c0 = cos0 * cd - sin0 * sd
        else:
            s0, c0 = sincos(phic0 + d)
        psi0 = psi00 + (rel - rel0)
        if psi0 >= math.pi:
            psi0 -= TWO_PI
        elif psi0 < -math.pi:
            psi0 += TWO_PI
        b = N_TERMS * s
        terms[b] = ts
        terms[b + 1] = s0
        terms[b + 2] = c0
        terms[b + 3] = wc
        terms[b + 4] = psi0
        terms[b + 5] = wrel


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
