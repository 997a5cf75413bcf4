"""Compiled (numba) kernels for spallkit's hot loops.

Why they exist: the quasi-static solve runs at hundreds of cage angles per analysis and
thousands of times per sweep; the equations of motion are evaluated hundreds of thousands
of times per simulated second. Interpreted numpy spends most of that time on dispatch
overhead for arrays of only ``N_b`` elements. Each kernel here has a plain-numpy twin in the
module that owns its equation (e.g. :func:`spallkit.model.quasistatic._newton`), and the tests
check that both give the same numbers. All kernels use ``cache=True`` and no fastmath, so
results are bit-reproducible across runs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _balance(cos, sin, gap, K, qx, qy, fx, fy):
    """Residual of Eq. (15), tangent stiffness (Eq. 17) and potential at one cage angle."""
    rx = -fx
    ry = -fy
    kxx = 0.0
    kxy = 0.0
    kyy = 0.0
    pot = -fx * qx - fy * qy
    for j in range(cos.size):
        d = qx * cos[j] + qy * sin[j] - gap[j]
        if d > 0.0:
            s = math.sqrt(d)
            Q = K * d * s
            rx += Q * cos[j]
            ry += Q * sin[j]
            k = 1.5 * K * s
            kxx += k * cos[j] * cos[j]
            kxy += k * cos[j] * sin[j]
            kyy += k * sin[j] * sin[j]
            pot += (K / 2.5) * d * d * s
    return rx, ry, kxx, kxy, kyy, pot


@njit(cache=True)
def _potential(cos, sin, gap, K, qx, qy, fx, fy):
    pot = -fx * qx - fy * qy
    for j in range(cos.size):
        d = qx * cos[j] + qy * sin[j] - gap[j]
        if d > 0.0:
            pot += (K / 2.5) * d * d * math.sqrt(d)
    return pot


@njit(cache=True)
def quasi_static_newton(cos, sin, gap, K, fx, fy, q0x, q0y, rtol, max_iter):
    """Damped Newton solve of Eq. (15) at each row (cage angle), warm-started row to row.

    Twin of :func:`spallkit.model.quasistatic._newton`. Returns ``q (n, 2)``, the largest iteration
    count over rows, and a per-row convergence flag.
    """
    n = cos.shape[0]
    q = np.empty((n, 2))
    ok = np.zeros(n, dtype=np.bool_)
    scale = max(math.hypot(fx, fy), 1e-300)
    d_ref = (scale / K) ** (2.0 / 3.0)
    qx, qy = q0x, q0y
    worst = 0
    for i in range(n):
        c = cos[i]
        s = sin[i]
        g = gap[i]
        it = 0
        while True:
            rx, ry, kxx, kxy, kyy, pot = _balance(c, s, g, K, qx, qy, fx, fy)
            r = math.hypot(rx, ry)
            if r <= rtol * scale:
                ok[i] = True
                break
            if it == max_iter:
                break
            it += 1
            mu = 1e-10 * (kxx + kyy) + r / d_ref
            axx = kxx + mu
            ayy = kyy + mu
            det = axx * ayy - kxy * kxy
            sx = -(ayy * rx - kxy * ry) / det
            sy = -(axx * ry - kxy * rx) / det
            slope = rx * sx + ry * sy
            t = 1.0
            for _ in range(40):
                trial = _potential(c, s, g, K, qx + t * sx, qy + t * sy, fx, fy)
                if trial <= pot + 1e-4 * t * slope + 1e-15 * abs(pot):
                    break
                t *= 0.5
            qx += t * sx
            qy += t * sy
        q[i, 0] = qx
        q[i, 1] = qy
        if it > worst:
            worst = it
    return q, worst, ok


# ---------------------------------------------------------------------------------------
# Equations of motion (Eqs. 7 to 14) and the Dormand-Prince 5(4) integrator.
#
# All constants travel in one float64 vector ``par`` (built by
# spallkit.model.dynamics.system.build_system): the scalars at the indices below, then the arrays
# (ball offsets, slip knots, tabulated profile) at the offsets stored in it. One array, not
# eight: every array argument of a non-inlined numba call is passed as a seven-word struct,
# and with eight of them the call overhead was larger than the physics.
# State layout, Eq. (10) plus velocities:
#   y = [x_i, y_i, x_o, y_o, vx_i, vy_i, vx_o, vy_o(, x_r, y_r, vx_r, vy_r)]
# ---------------------------------------------------------------------------------------
P_K = 0  # load-deflection factor, N/m^1.5
P_CLEAR = 1  # radial clearance c, m
P_CDAMP = 2  # contact damping constant, N s/m
P_MI = 3
P_MO = 4
P_KOX = 5
P_KOY = 6
P_COX = 7
P_COY = 8
P_FX = 9
P_FY = 10
P_SPACING = 11  # ball spacing, rad
P_KNOT_DT = 12  # cage-speed knot interval, s
P_DEFECT = 13  # 0 none, 1 square, 2 tabulated
P_INNER = 14  # 1 for an inner-race defect
P_CENTER = 15  # phi_f(0), rad
P_HALF = 16  # half extent, rad (square)
P_DEPTH = 17  # h, m (square)
P_RRACE = 18  # radius of the defective race, m
P_RBALL = 19
P_WSHAFT = 20  # shaft speed, rad/s (inner-race defect rotation)
P_TOTAL_RATE = 21  # 1: dashpot sees the total d(delta_j)/dt, 0: ring velocities only
P_RES = 22  # 1 with resonator
P_MR = 23
P_KR = 24
P_CR = 25
P_DIVERGE = 26  # |delta| beyond which the state is declared diverged, m
P_NB = 27  # number of balls
P_NK = 28  # number of slip knots
P_NT = 29  # number of table points
P_INV_KNOT_DT = 30
N_PAR = 31  # then: cos offsets (N_b), sin offsets (N_b), knot speeds, knot angles, table


def layout(n_balls, n_knots, n_table):
    """Offsets of the packed arrays in ``par``: (cb, sb, kspeed, kangle, toff, tdep)."""
    cb = N_PAR
    sb = cb + n_balls
    ks = sb + n_balls
    ka = ks + n_knots
    to = ka + n_knots
    td = to + n_table
    return cb, sb, ks, ka, to, td, td + n_table


@njit(cache=True, inline="always")
def _cage(t, par):
    """Cage angle and speed from the piecewise-linear speed knots (SlipModel)."""
    nb = int(par[P_NB])
    nk = int(par[P_NK])
    ks = N_PAR + 2 * nb
    ka = ks + nk
    dt = par[P_KNOT_DT]
    k = min(max(int(t * par[P_INV_KNOT_DT]), 0), nk - 2)
    tau = t - k * dt
    w0 = par[ks + k]
    acc = (par[ks + k + 1] - w0) * par[P_INV_KNOT_DT]
    return par[ka + k] + w0 * tau + 0.5 * acc * tau * tau, w0 + acc * tau


@njit(cache=True)
def _table_depth(psi, par, to, n):
    """Linear interpolation of a tabulated profile (offsets at ``par[to:to+n]``, depths
    after them) and its slope d(depth)/d(psi)."""
    td = to + n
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
    cb = N_PAR
    sb = N_PAR + nb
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
                nt = int(par[P_NT])
                depth, slope = _table_depth(psi, par, N_PAR + 2 * nb + 2 * int(par[P_NK]), nt)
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
    # Eqs. (9), (12) to (14); the load F acts on the inner ring (ERRATA note 5).
    dydt[4] = (par[P_FX] - fx) / par[P_MI]
    dydt[5] = (par[P_FY] - fy) / par[P_MI]
    rx = 0.0
    ry = 0.0
    if par[P_RES] != 0.0:
        rx = par[P_KR] * (y[8] - y[2]) + par[P_CR] * (y[10] - y[6])
        ry = par[P_KR] * (y[9] - y[3]) + par[P_CR] * (y[11] - y[7])
        dydt[8] = y[10]
        dydt[9] = y[11]
        dydt[10] = -rx / par[P_MR]
        dydt[11] = -ry / par[P_MR]
    dydt[6] = (fx - par[P_KOX] * y[2] - par[P_COX] * y[6] + rx) / par[P_MO]
    dydt[7] = (fy - par[P_KOY] * y[3] - par[P_COY] * y[7] + ry) / par[P_MO]


# Dormand-Prince 5(4) coefficients (Dormand & Prince 1980; dense output of Hairer et al.,
# Solving ODEs I, contd5).
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0
A64, A65 = 49.0 / 176.0, -5103.0 / 18656.0
A71, A73, A74 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0
A75, A76 = -2187.0 / 6784.0, 11.0 / 84.0
C2, C3, C4, C5 = 0.2, 0.3, 0.8, 8.0 / 9.0
E1, E3, E4 = 71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0
E5, E6, E7 = -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0
D1, D3 = -12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0
D4, D5 = -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0
D6, D7 = -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_STEP_UNDERFLOW = 2
STATUS_MAX_STEPS = 3
STATUS_DIVERGED = 4


@njit(cache=True, nogil=True, inline="always")
def _emit(t, y, par, dydt, q, row_y, row_acc, row_q):
    """Write one output sample: the state, the accelerations and Q_j from Eq. (9) at it."""
    equations_of_motion(t, y, par, dydt, q)
    n = y.size
    for i in range(n):
        row_y[i] = y[i]
    for i in range(n // 2):
        row_acc[i] = dydt[n // 2 + i]
    for j in range(q.size):
        row_q[j] = q[j]


@njit(cache=True, nogil=True)
def integrate_dopri5(par, y0, y_ref, t_out, rtol, atol,
                     h0, h_max, max_steps, out_y, out_acc, out_q):
    """Adaptive Dormand-Prince 5(4) integration of Eq. (9) with dense output at ``t_out``.

    Step control: error norm ``sqrt(mean((err / (atol + rtol max|y - y_ref|))^2))`` and the
    PI controller of Hairer's DOPRI5 (beta = 0.04). ``y_ref`` is the static equilibrium:
    the rings sit ~1e-4 m off centre under load while they vibrate by ~1e-8 m, so a
    tolerance relative to the absolute position would be blind to the vibration.
    ``h_max`` bounds the step so that no ball crosses more than a fraction of the narrowest
    defect feature in one step, which keeps the error estimator from stepping over a defect
    edge. At each output time the state is interpolated (contd5) and the right-hand side
    evaluated, giving accelerations and contact forces consistent with the state.

    Returns ``stats = [steps, rejected, rhs_evals, status, t_status, h_next]``; the
    integration can be continued from ``out_y[-1]`` with ``h0 = h_next``.
    """
    n = y0.size
    nb = int(par[P_NB])
    y = y0.copy()
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    k7 = np.empty(n)
    yt = np.empty(n)
    ynew = np.empty(n)
    r2 = np.empty(n)
    r3 = np.empty(n)
    r4 = np.empty(n)
    r5 = np.empty(n)
    dydt = np.empty(n)
    q = np.empty(nb)
    stats = np.zeros(6)
    t = t_out[0]
    t_end = t_out[t_out.size - 1]
    equations_of_motion(t, y, par, k1, q)
    nfev = 1
    # initial step: a small fraction of the fastest scale the right-hand side shows
    h = min(h_max, h0)
    i_out = 0
    steps = 0
    rejected = 0
    err_old = 1e-4
    status = STATUS_OK
    reject_last = False
    while i_out < t_out.size:
        # outputs that lie at the current time (the first sample)
        while i_out < t_out.size and t_out[i_out] <= t:
            _emit(t_out[i_out], y, par, dydt, q, out_y[i_out], out_acc[i_out], out_q[i_out])
            nfev += 1
            i_out += 1
        if i_out >= t_out.size:
            break
        if steps >= max_steps:
            status = STATUS_MAX_STEPS
            break
        if h > h_max:
            h = h_max
        h_used = h
        if t + 1.01 * h >= t_end:  # land on t_end, never leave a sliver of a step
            h = t_end - t
        if h < 1e-15 + 4.0 * 2.220446049250313e-16 * abs(t):
            status = STATUS_STEP_UNDERFLOW
            break
        for i in range(n):
            yt[i] = y[i] + h * A21 * k1[i]
        equations_of_motion(t + C2 * h, yt, par, k2, q)
        for i in range(n):
            yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i])
        equations_of_motion(t + C3 * h, yt, par, k3, q)
        for i in range(n):
            yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i])
        equations_of_motion(t + C4 * h, yt, par, k4, q)
        for i in range(n):
            yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i])
        equations_of_motion(t + C5 * h, yt, par, k5, q)
        for i in range(n):
            yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i]
                                + A65 * k5[i])
        equations_of_motion(t + h, yt, par, k6, q)
        for i in range(n):
            ynew[i] = y[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i]
                                  + A76 * k6[i])
        equations_of_motion(t + h, ynew, par, k7, q)
        nfev += 6
        steps += 1
        err = 0.0
        finite = True
        for i in range(n):
            e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i]
                     + E7 * k7[i])
            sc = atol[i] + rtol * max(abs(y[i] - y_ref[i]), abs(ynew[i] - y_ref[i]))
            err += (e / sc) ** 2
            if not math.isfinite(ynew[i]):
                finite = False
        err = math.sqrt(err / n)
        if not finite or not math.isfinite(err):
            if h < 1e-12:
                status = STATUS_NONFINITE
                break
            h *= 0.1
            rejected += 1
            reject_last = True
            continue
        if err <= 1.0:
            # dense output coefficients for this step (contd5)
            for i in range(n):
                ydiff = ynew[i] - y[i]
                bspl = h * k1[i] - ydiff
                r2[i] = ydiff
                r3[i] = bspl
                r4[i] = ydiff - h * k7[i] - bspl
                r5[i] = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i]
                             + D7 * k7[i])
            t_new = t + h
            while i_out < t_out.size and t_out[i_out] <= t_new:
                th = (t_out[i_out] - t) / h
                th1 = 1.0 - th
                for i in range(n):
                    yt[i] = y[i] + th * (r2[i] + th1 * (r3[i] + th * (r4[i] + th1 * r5[i])))
                _emit(t_out[i_out], yt, par, dydt, q, out_y[i_out], out_acc[i_out],
                      out_q[i_out])
                nfev += 1
                i_out += 1
            t = t_new
            for i in range(n):
                y[i] = ynew[i]
                k1[i] = k7[i]  # first same as last
            ddx = y[0] - y[2]
            ddy = y[1] - y[3]
            if math.hypot(ddx, ddy) > par[P_DIVERGE]:
                status = STATUS_DIVERGED
                break
            fac = 0.9 * max(err, 1e-10) ** -0.17 * err_old**0.04  # PI control, 0.2 - 0.75 beta
            fac = min(10.0, max(0.2, fac))
            if reject_last:
                fac = min(1.0, fac)
            err_old = max(err, 1e-4)
            reject_last = False
            # a step shortened to land on t_end says nothing new about the next one
            h = h * fac if h >= h_used else h_used
        else:
            rejected += 1
            reject_last = True
            h *= max(0.2, 0.9 * err**-0.2)
    stats[0] = steps
    stats[1] = rejected
    stats[2] = nfev
    stats[3] = status
    stats[4] = t
    stats[5] = h
    return stats
