"""Dense output and event location of the Dormand-Prince 8(5,3) integrator (:mod:`.dop853`).

:func:`dense_coefficients` builds the 7th-order interpolant of a step (Hairer's contd8) and
:func:`interpolate` evaluates it; :func:`piece_event` and :func:`contact_event` find where
in a step a ball crosses a defect-piece boundary or changes contact, as fractions of the
step. Compiled as :mod:`.motion` is.
"""

from __future__ import annotations

import math

from numba import njit

from .dop853_tableau import D
from .motion import (
    P_NB,
    P_NBND,
    P_SPACING,
    TWO_PI,
    _piece,
    ball_psi,
    deflection,
    offsets,
    relative_angle,
    wrap,
)


@njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def dense_coefficients(h, y, ynew, k, f):
    """Coefficients ``f`` (7 rows) of the 7th-order dense output of a step from its 16
    stages (Hairer's contd8). Apart from the integrator so that its loops vectorise."""
    n = y.size
    for i in range(n):
        dy = ynew[i] - y[i]
        f[0, i] = dy
        f[1, i] = h * k[0, i] - dy
        f[2, i] = 2.0 * dy - h * (k[12, i] + k[0, i])
    for i in range(n):
        f[3, i] = h * (D[0, 0] * k[0, i] + D[0, 5] * k[5, i] + D[0, 6] * k[6, i]
                + D[0, 7] * k[7, i] + D[0, 8] * k[8, i] + D[0, 9] * k[9, i]
                + D[0, 10] * k[10, i] + D[0, 11] * k[11, i] + D[0, 12] * k[12, i]
                + D[0, 13] * k[13, i] + D[0, 14] * k[14, i] + D[0, 15] * k[15, i])
    for i in range(n):
        f[4, i] = h * (D[1, 0] * k[0, i] + D[1, 5] * k[5, i] + D[1, 6] * k[6, i]
                + D[1, 7] * k[7, i] + D[1, 8] * k[8, i] + D[1, 9] * k[9, i]
                + D[1, 10] * k[10, i] + D[1, 11] * k[11, i] + D[1, 12] * k[12, i]
                + D[1, 13] * k[13, i] + D[1, 14] * k[14, i] + D[1, 15] * k[15, i])
    for i in range(n):
        f[5, i] = h * (D[2, 0] * k[0, i] + D[2, 5] * k[5, i] + D[2, 6] * k[6, i]
                + D[2, 7] * k[7, i] + D[2, 8] * k[8, i] + D[2, 9] * k[9, i]
                + D[2, 10] * k[10, i] + D[2, 11] * k[11, i] + D[2, 12] * k[12, i]
                + D[2, 13] * k[13, i] + D[2, 14] * k[14, i] + D[2, 15] * k[15, i])
    for i in range(n):
        f[6, i] = h * (D[3, 0] * k[0, i] + D[3, 5] * k[5, i] + D[3, 6] * k[6, i]
                + D[3, 7] * k[7, i] + D[3, 8] * k[8, i] + D[3, 9] * k[9, i]
                + D[3, 10] * k[10, i] + D[3, 11] * k[11, i] + D[3, 12] * k[12, i]
                + D[3, 13] * k[13, i] + D[3, 14] * k[14, i] + D[3, 15] * k[15, i])


@njit(cache=True, nogil=True, inline="always", error_model="numpy", fastmath={"contract"})
def interpolate(f, y, i, x):
    """Component ``i`` of the dense output at ``x = (t - t_step) / h``."""
    x1 = 1.0 - x
    return y[i] + x * (f[0, i] + x1 * (f[1, i] + x * (f[2, i] + x1 * (
        f[3, i] + x * (f[4, i] + x1 * (f[5, i] + x * f[6, i]))))))


@njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def piece_event(t, h, par, mode, j):
    """Fraction of the step ``[t, t + h]`` at which ball ``j`` leaves its profile piece, and
    the piece it enters. Only called when the piece at ``t + h`` differs from ``mode``."""
    nb = int(par[P_NB])
    nbd = int(par[P_NBND])
    _, _, _, _, _, _, bo, _, _ = offsets(par)
    p = int(mode[nb + j])
    rel0, w0, _, _ = relative_angle(t, par)
    forward = w0 > 0.0  # the sense of travel never changes (|slip| << 100 %)
    if forward:
        b = par[bo] if p == 0 else par[bo + p]
        nxt = 1 if p == 0 else (p + 1 if p + 1 < nbd else 0)
    else:
        b = par[bo + nbd - 1] if p == 0 else par[bo + p - 1]
        nxt = nbd - 1 if p == 0 else p - 1
    # the ball's angle as the right-hand side and the piece tests compute it (the same
    # rounding: where another ball's event ended the last step as this one reaches its own
    # edge, an extent a whole number of ball spacings, the two must agree on its side)
    psi0 = ball_psi(wrap(rel0), j, par[P_SPACING])
    if _piece(psi0, par, bo, nbd) != p:
        return 0.0, nxt  # already a hair past the boundary: switch at once
    # the boundary ahead in the sense of travel, as an unwrapped angle change
    gap = b - psi0
    gap = gap - TWO_PI * math.floor(gap / TWO_PI) if forward else \
        gap + TWO_PI * math.floor(-gap / TWO_PI)
    target = rel0 + gap
    tc = t + gap / w0
    for _ in range(30):  # Newton on the cage angle (piecewise quadratic, C1)
        r, w, _, _ = relative_angle(tc, par)
        step = (r - target) / w
        tc -= step
        if abs(step) <= 1e-15 * (1.0 + abs(tc)):
            break
    return min(max((tc - t) / h, 0.0), 1.0), nxt


@njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def contact_event(t, h, y, f, par, mode, j, g_end):
    """Fraction of the step at which ball ``j`` changes contact: the root of ``delta_j`` on
    the dense output, by the Illinois method. Returns the first fraction found on the far
    side, so that at the switch ``delta_j`` already has the sign of the new state."""
    nb = int(par[P_NB])
    piece = int(mode[nb + j])
    a = 0.0
    fa = 1e-300 if mode[j] != 0.0 else -1e-300  # the held state's side at the step start
    b = 1.0
    fb = g_end
    side = 0
    for _ in range(60):
        x = (a * fb - b * fa) / (fb - fa)
        dx = interpolate(f, y, 0, x) - interpolate(f, y, 2, x)
        dy = interpolate(f, y, 1, x) - interpolate(f, y, 3, x)
        fx = deflection(t + x * h, dx, dy, par, piece, j)
        if (fx > 0.0) == (fb > 0.0):
            b = x
            fb = fx
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a = x
            fa = fx
            if side == 1:
                fb *= 0.5
            side = 1
        if b - a <= 1e-12:
            break
    return b
