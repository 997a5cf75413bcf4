"""Compiled quasi-static Newton solve of Eq. (15) (paper Section 3.1).

It runs at hundreds of cage angles per analysis and thousands of times per sweep, on arrays
of only ``N_b`` elements, where interpreted numpy spends its time on dispatch. The
plain-numpy twin is :func:`spallkit.model.quasistatic._newton` (selected by
``load_distribution(..., compiled=False)``); the tests hold the two equal. ``cache=True`` and
no fastmath, so results are bit-reproducible across runs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Near the solution the potential's predicted decrease falls below its rounding error
#: (the terms ``F.q`` and ``K d^2.5 / 2.5`` cancel), and an Armijo test on it rejects even
#: the exact Newton step, so the search stalls a hair short of the force tolerance (found by
#: hypothesis: 14 balls, preload, a 28 deg defect). Where the predicted decrease is below
#: this fraction of the load terms ``|F_x q_x| + |F_y q_y|`` (a margin of ~1e7 roundings
#: of them, so the switch comes early rather than late), a step is accepted when it lowers
#: the residual norm instead: the usual switch of merit function of a globalised Newton
#: method (Nocedal & Wright, Numerical Optimization, 2nd ed., Sec. 11.2).
RESOLVED = 1e-8

#: The residual of Eq. (15) cannot be computed finer than the rounding of the ball loads
#: it sums: under a preload far above the load, ``1e-12 F`` lies below that floor and
#: Newton could never converge. The tolerance is therefore at least this many roundings
#: of ``sum_j Q_j``.
LOAD_ROUNDINGS = 32.0 * 2.220446049250313e-16


@njit(cache=True)
def _balance(cos, sin, gap, K, qx, qy, fx, fy):
    """Residual of Eq. (15), tangent stiffness (Eq. 17), potential and ``sum_j Q_j`` at one
    cage angle."""
    rx = -fx
    ry = -fy
    kxx = 0.0
    kxy = 0.0
    kyy = 0.0
    qsum = 0.0
    pot = -fx * qx - fy * qy
    for j in range(cos.size):
        d = qx * cos[j] + qy * sin[j] - gap[j]
        if d > 0.0:
            s = math.sqrt(d)
            Q = K * d * s
            rx += Q * cos[j]
            ry += Q * sin[j]
            qsum += Q
            k = 1.5 * K * s
            kxx += k * cos[j] * cos[j]
            kxy += k * cos[j] * sin[j]
            kyy += k * sin[j] * sin[j]
            pot += (K / 2.5) * d * d * s
    return rx, ry, kxx, kxy, kyy, pot, qsum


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

    Twin of :func:`spallkit.model.quasistatic._newton`. Returns ``q (n, 2)``, the largest
    iteration count over rows, and a per-row convergence flag.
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
            rx, ry, kxx, kxy, kyy, pot, qsum = _balance(c, s, g, K, qx, qy, fx, fy)
            r = math.hypot(rx, ry)
            if r <= max(rtol * scale, LOAD_ROUNDINGS * qsum):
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
            size = abs(fx * qx) + abs(fy * qy)  # magnitude of the load terms
            t = 1.0
            for _ in range(40):
                trial = _potential(c, s, g, K, qx + t * sx, qy + t * sy, fx, fy)
                if trial <= pot + 1e-4 * t * slope + 1e-15 * abs(pot):
                    break
                if -t * slope <= RESOLVED * size:  # see RESOLVED: the residual decides
                    tr = _balance(c, s, g, K, qx + t * sx, qy + t * sy, fx, fy)
                    if math.hypot(tr[0], tr[1]) < r:
                        break
                t *= 0.5
            qx += t * sx
            qy += t * sy
        q[i, 0] = qx
        q[i, 1] = qy
        if it > worst:
            worst = it
    return q, worst, ok
