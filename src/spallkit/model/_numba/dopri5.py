"""Compiled Dormand-Prince 5(4) integrator of Eq. (9) with dense output (paper Section 2.5).

:func:`~spallkit.model.dynamics.simulate` uses :mod:`.dop853` instead, which locates the
right-hand side's discontinuities; this one steps over them under error control and is kept
for callers that drive it directly and as a second method in the tests.

:func:`integrate_dopri5` advances the state of :mod:`spallkit.model._numba.motion` with the
compiled right-hand side and writes the state, accelerations and contact forces at given
output times; its statuses are the ``STATUS_*`` codes below. ``cache=True`` and no fastmath,
so results are bit-reproducible across runs.

The integrator compiles :func:`~spallkit.model._numba.motion.equations_of_motion` into
itself, which numba's cache does not track; the package drops stale caches on import (see
:mod:`spallkit.model._numba`), and ``tests/test_dynamics.py`` checks that the integrators'
accelerations equal the right-hand side at their own output states, which a stale cache
would fail.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .motion import P_DIVERGE, P_NB, equations_of_motion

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

# Outcome of integrate_dopri5, in stats[3].
STATUS_OK = 0
STATUS_NONFINITE = 1  # the state or the error estimate became NaN or inf
STATUS_STEP_UNDERFLOW = 2  # the step fell below the floating-point resolution of t
STATUS_MAX_STEPS = 3  # max_steps steps were taken before reaching t_out[-1]
STATUS_DIVERGED = 4  # the rings moved apart by more than par[P_DIVERGE]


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
    # h0: the caller's first step, or h_next of the chunk this call continues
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
