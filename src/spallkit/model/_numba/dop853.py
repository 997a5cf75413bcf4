"""Compiled Dormand-Prince 8(5,3) integrator of Eq. (9) with dense output and event location.

:func:`integrate_dop853` is what :func:`spallkit.model.dynamics.simulate` uses. Its statuses
are the ``STATUS_*`` codes below; compiled as :mod:`.motion` is (only the
``contract`` fast-math flag), so results are bit-reproducible across runs. It compiles the
right-hand side of :mod:`.motion` into itself: see the cache note of :mod:`spallkit.model._numba`.

Why an 8th-order method with event location
-------------------------------------------
Eq. (9) is smooth between events and not across them: a ball's dashpot switches on and off
with its contact (``c d(delta_j)/dt`` jumps, ERRATA note 6), ``K delta^1.5`` has no second
derivative at ``delta = 0``, and the square defect's slope jumps where the ball reaches the
floor (Eq. 5). An error-controlled step straddling such a point is rejected until it is a
few nanoseconds long; on the paper case that was about a sixth of the 5th-order method's
work, and a third of an 8th-order method's. Here the right-hand side is held on one side of
every event for a whole step (:func:`.motion.frozen_equations_of_motion`: each ball's
contact state and defect piece are fixed), which keeps it smooth, and the step is cut at
the first event inside it: defect-piece boundaries are crossed at times found from the
cage angle alone (Newton on ``phi_c(t)``), contact changes at the root of ``delta_j`` on
the 7th-order dense output (Illinois). Then the ball's state is switched and the
integration restarts there. With the events out of the way the 8th-order pair takes steps
about 3.5 times as long as the 5th-order one at the same tolerance (paper case, rtol 5e-7:
3,700 accepted steps against 12,900 per 0.2 s) and is an order of magnitude more accurate.
Method and dense output: E. Hairer, S. P. Norsett and G. Wanner, *Solving Ordinary
Differential Equations I*, Sec. II.5 and II.6 (dense output, discontinuities); locating the
switching points of a discontinuous right-hand side: L. F. Shampine and S. Thompson, "Event
location for ordinary differential equations", Comput. Math. Appl. 39 (2000).

Error norm
----------
``err_i / (atol_i + rtol max|y_i - y_ref,i|)`` (Hairer's, with ``y_ref`` the start), except: the
resonator's coordinates enter relative to the outer ring's (what the sensor reads; its
motion is ~1e-6 of the rings'), and no component is asked for less than the rounding of
the coordinate itself (``ROUNDING``; for the resonator's velocity, the rounding of its
position difference over a step), so that rtol down to 1e-13 stays attainable.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .dop853_tableau import E3, E5, A, B, C
from .events import contact_event, dense_coefficients, interpolate, piece_event
from .motion import (
    N_TERMS,
    P_DEFECT,
    P_DIVERGE,
    P_KR,
    P_MR,
    P_NB,
    P_NBND,
    P_RES,
    P_SPACING,
    TWO_PI,
    current_mode,
    offsets,
    relative_angle,
    stage_terms,
    wrap,
)
from .motion import _piece as piece_of
from .motion import frozen_equations_of_motion as rhs
from .motion import staged_equations_of_motion as staged
from .motion import staged_forces as forces

__all__ = ["STATUS_DIVERGED", "STATUS_MAX_STEPS", "STATUS_NONFINITE", "STATUS_OK",
           "STATUS_STEP_UNDERFLOW", "integrate_dop853"]

# Outcome of integrate_dop853, in stats[3].
STATUS_OK = 0
STATUS_NONFINITE = 1  # the state or the error estimate became NaN or inf
STATUS_STEP_UNDERFLOW = 2  # the step fell below the floating-point resolution of t
STATUS_MAX_STEPS = 3  # max_steps steps were taken before reaching t_out[-1]
STATUS_DIVERGED = 4  # the rings moved apart by more than par[P_DIVERGE]

SAFETY = 0.9  # step-size controller: Hairer's DOP853 safety factor and bounds
FAC_MIN = 1.0 / 3.0
FAC_MAX = 6.0
EXPO = 1.0 / 8.0  # 1 / (order + 1) of the error estimate: the elementary controller
# Accepted steps are controlled by Soderlind's H211b digital filter (b = 4): the error of a
# step oscillates with the rings' vibration, and the elementary or PI controller followed it
# (a near-zero error grew the step, the next one was rejected: a fifth of all steps on the
# paper case). The filter low-passes the step-size sequence: a third as many rejections and
# 12 % fewer right-hand sides at equal accuracy (paper case and 800 N load, 0.3 s).
# G. Soderlind, "Digital filters in adaptive time-stepping", ACM TOMS 29 (2003), Eq. (24).
FILTER_B = 4.0
ONSET_FAC = 0.5
EPS = 2.220446049250313e-16
OUT_BATCH = 16  # output samples whose time terms are computed together
ROUNDING = 100.0 * EPS  # error scale floor relative to a coordinate (see the error norm)


@njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def integrate_dop853(par, y0, y_ref, t_out, rtol, atol, h0, h_max, max_steps, mode,
                     out_y, out_acc, out_q):
    """Adaptive Dormand-Prince 8(5,3) integration of Eq. (9) with dense output at ``t_out``.

    Error norm and tolerances as in the module's notes (``sc = atol + rtol
    max|y - y_ref|`` per component), combined from the 5th- and 3rd-order estimators as in
    Hairer's DOP853; step control by a digital filter (H211b, see ``FILTER_B``). ``mode``
    (float64, ``2 N_b``) holds each ball's contact state and defect piece between calls;
    pass ``mode[0] = -1`` to start from the state's own (:func:`.motion.current_mode`).
    Outputs are written from the right-hand side each step integrated, at the interpolated
    states (:func:`.motion.staged_forces`: each ball's contact state and defect piece held
    over the step), so accelerations and contact forces are consistent with them; it is
    :func:`.motion.equations_of_motion` but within the event location's tolerance of a
    switch, and for sines and cosines within an ulp or two.

    Returns ``stats = [steps, rejected, rhs_evals, status, t_status, h_next, events]``
    (steps counts attempts, rejected ones included); the integration can be continued from
    ``out_y[-1]`` with ``h0 = h_next`` and the same ``mode``.
    """
    n = y0.size
    nb = int(par[P_NB])
    nbd = int(par[P_NBND])
    has_defect = par[P_DEFECT] != 0.0
    _, _, _, _, _, _, bo, _, _ = offsets(par)
    b_first = par[bo] if has_defect else 0.0
    b_last = par[bo + nbd - 1] if has_defect else 0.0
    spacing = par[P_SPACING]
    w_r2 = par[P_KR] / par[P_MR] if par[P_RES] != 0.0 else 0.0  # resonator's w^2, 1/s^2
    k = np.empty((16, n))
    # the right-hand side writes here and the stage is copied into k: passing a row k[s]
    # would make a view, and its reference counting cost more than the copy
    kd = np.empty(n)
    pn = np.empty(n)  # partial stage combination
    e5v = np.empty(n)
    e3v = np.empty(n)
    terms = np.empty(16 * N_TERMS)  # time terms of the stages (motion.stage_terms)
    xs = np.empty(OUT_BATCH)  # fractions of the step at its outputs
    out_terms = np.empty(OUT_BATCH * N_TERMS)  # and their time terms
    f = np.empty((7, n))
    y = y0.copy()
    yt = np.empty(n)
    ynew = np.empty(n)
    dydt = np.empty(n)
    q = np.empty(nb)
    dl = np.empty(nb)
    d_end = np.empty(nb)
    stats = np.zeros(7)
    t = t_out[0]
    t_end = t_out[t_out.size - 1]
    if mode[0] < 0.0:
        current_mode(t, y, par, mode)
    rhs(t, y, par, mode, kd, q, dl)
    for i in range(n):
        k[0, i] = kd[i]
    nfev = 1
    h = min(h_max, h0)
    i_out = 0
    steps = 0
    rejected = 0
    events = 0
    log_err_old = 0.0
    h_old = 0.0  # the previous accepted step (0: none yet, no filter history)
    status = STATUS_OK
    reject_last = False
    while i_out < t_out.size:
        # outputs at the current time (within rounding: an event may end a step a hair
        # before an output time, which no step could then reach)
        while i_out < t_out.size and t_out[i_out] <= t + 4.0 * EPS * abs(t) + 1e-15:
            # the held right-hand side, as at every output (its terms at a fraction 0 of
            # a step are time_terms(t) exactly)
            xs[0] = 0.0
            stage_terms(t, h, xs, np.int64(0), np.int64(1), par, out_terms)
            forces(out_terms, np.int64(0), y, par, mode, dydt, q)
            nfev += 1
            for i in range(n):
                out_y[i_out, i] = y[i]
            for i in range(n // 2):
                out_acc[i_out, i] = dydt[n // 2 + i]
            for j in range(nb):
                out_q[i_out, j] = q[j]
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
        if h < 1e-15 + 4.0 * EPS * abs(t):
            status = STATUS_STEP_UNDERFLOW
            break
        # stage indices go to the callees as int64 values, not literals: numba compiles a
        # callee once per literal argument (it did: fifteen copies of the right-hand side,
        # half of a first run's compile time)
        stage_terms(t, h, C, np.int64(1), np.int64(13), par, terms)
        # each stage's combination is summed, but for the newest stage, while the previous
        # right-hand side runs: only one multiply-add then waits for it (the calls are the
        # critical path of a step)
        for i in range(n):
            yt[i] = y[i] + h * (A[1, 0] * k[0, i])
        for i in range(n):
            pn[i] = (A[2, 0] * k[0, i])
        forces(terms, np.int64(1), yt, par, mode, kd, q)
        for i in range(n):
            k[1, i] = kd[i]
            yt[i] = y[i] + h * (pn[i] + A[2, 1] * kd[i])
        for i in range(n):
            pn[i] = (A[3, 0] * k[0, i])
        forces(terms, np.int64(2), yt, par, mode, kd, q)
        for i in range(n):
            k[2, i] = kd[i]
            yt[i] = y[i] + h * (pn[i] + A[3, 2] * kd[i])
        for i in range(n):
            pn[i] = (A[4, 0] * k[0, i] + A[4, 2] * k[2, i])
        forces(terms, np.int64(3), yt, par, mode, kd, q)
        for i in range(n):
            k[3, i] = kd[i]
            yt[i] = y[i] + h * (pn[i] + A[4, 3] * kd[i])
        for i in range(n):
            pn[i] = (A[5, 0] * k[0, i] + A[5, 3] * k[3, i])
        forces(terms, np.int64(4), yt, par, mode, kd, q)
        for i in range(n):
            k[4, i] = kd[i]
            yt[i] = y[i] + h * (pn[i] + A[5, 4] * kd[i])
        for i in range(n):
            pn[i] = (A[6, 0] * k[0, i] + A[6, 3] * k[3, i] + A[6, 4] * k[4, i])
        forces(terms, np.int64(5), yt, par, mode, kd, q)
        for i in range(n):
            k[5, i] = kd[i]
            yt[i] = y[i] + h * (pn[i] + A[6, 5] * kd[i])
        for i in range(n):
            pn[i] = (A[7, 0] * k[0, i] + A[7, 3] * k[3, i] + A[7, 4] * k[4, i] + A[7, 5] * k[5, i])
        forces(terms, np.int64(6), yt, par, mode, kd, q)
        for i in range(n):
            k[6, i] = kd[i]
            yt[i] = y[i] + h * (pn[i] + A[7, 6] * kd[i])
        for i in range(n):
            pn[i] = (A[8, 0] * k[0, i] + A[8, 3] * k[3, i] + A[8, 4] * k[4, i] + A[8, 5] * k[5, i]
                + A[8, 6] * k[6, i])
        forces(terms, np.int64(7), yt, par, mode, kd, q)
        for i in range(n):
            k[7, i] = kd[i]
            yt[i] = y[i] + h * (pn[i] + A[8, 7] * kd[i])
        for i in range(n):
            pn[i] = (A[9, 0] * k[0, i] + A[9, 3] * k[3, i] + A[9, 4] * k[4, i] + A[9, 5] * k[5, i]
                + A[9, 6] * k[6, i] + A[9, 7] * k[7, i])
        forces(terms, np.int64(8), yt, par, mode, kd, q)
        for i in range(n):
            k[8, i] = kd[i]
            yt[i] = y[i] + h * (pn[i] + A[9, 8] * kd[i])
        for i in range(n):
            pn[i] = (A[10, 0] * k[0, i] + A[10, 3] * k[3, i] + A[10, 4] * k[4, i]
                + A[10, 5] * k[5, i] + A[10, 6] * k[6, i] + A[10, 7] * k[7, i]
                + A[10, 8] * k[8, i])
        forces(terms, np.int64(9), yt, par, mode, kd, q)
        for i in range(n):
            k[9, i] = kd[i]
            yt[i] = y[i] + h * (pn[i] + A[10, 9] * kd[i])
        for i in range(n):
            pn[i] = (A[11, 0] * k[0, i] + A[11, 3] * k[3, i] + A[11, 4] * k[4, i]
                + A[11, 5] * k[5, i] + A[11, 6] * k[6, i] + A[11, 7] * k[7, i]
                + A[11, 8] * k[8, i] + A[11, 9] * k[9, i])
        forces(terms, np.int64(10), yt, par, mode, kd, q)
        for i in range(n):
            k[10, i] = kd[i]
            yt[i] = y[i] + h * (pn[i] + A[11, 10] * kd[i])
        for i in range(n):
            pn[i] = (B[0] * k[0, i] + B[5] * k[5, i] + B[6] * k[6, i] + B[7] * k[7, i]
                + B[8] * k[8, i] + B[9] * k[9, i] + B[10] * k[10, i])
        forces(terms, np.int64(11), yt, par, mode, kd, q)
        for i in range(n):
            k[11, i] = kd[i]
            ynew[i] = y[i] + h * (pn[i] + B[11] * kd[i])
        # also the next step's first stage
        staged(terms, np.int64(12), ynew, par, mode, kd, q, d_end)
        for i in range(n):
            k[12, i] = kd[i]
        nfev += 12
        steps += 1
        s5 = 0.0
        s3 = 0.0
        finite = True
        for i in range(n):
            e5v[i] = (E5[0] * k[0, i] + E5[5] * k[5, i] + E5[6] * k[6, i] + E5[7] * k[7, i]
                + E5[8] * k[8, i] + E5[9] * k[9, i] + E5[10] * k[10, i] + E5[11] * k[11, i])
            e3v[i] = (E3[0] * k[0, i] + E3[5] * k[5, i] + E3[6] * k[6, i] + E3[7] * k[7, i]
                + E3[8] * k[8, i] + E3[9] * k[9, i] + E3[10] * k[10, i] + E3[11] * k[11, i])
        for i in range(n):
            e5 = e5v[i]
            e3 = e3v[i]
            d0 = y[i] - y_ref[i]
            d1 = ynew[i] - y_ref[i]
            # no tolerance finer than the rounding of the coordinate itself (rtol near 1e-13)
            floor = ROUNDING * max(abs(y[i]), abs(ynew[i]))
            if i >= 8:
                # the resonator relative to the outer ring: the sensor reads that motion,
                # which is small next to the outer ring's own (ERRATA note 15)
                p = i - 6 if i < 10 else i - 4
                e5 -= e5v[p]
                e3 -= e3v[p]
                d0 = y[i] - y[p]
                d1 = ynew[i] - ynew[p]
                if i >= 10:
                    # its acceleration is k_r / m_r times a small difference of large
                    # positions: over a step that rounding becomes velocity
                    floor = ROUNDING * h * w_r2 * max(abs(y[i - 2]), abs(ynew[i - 2]))
            inv = 1.0 / (atol[i] + rtol * max(abs(d0), abs(d1)) + floor)
            s5 += (e5 * inv) * (e5 * inv)
            s3 += (e3 * inv) * (e3 * inv)
            if not math.isfinite(ynew[i]):
                finite = False
        den = s5 + 0.01 * s3
        err = h * s5 / math.sqrt(den * n) if den > 0.0 else 0.0
        if not finite or not math.isfinite(err):
            if h < 1e-12:
                status = STATUS_NONFINITE
                break
            h *= 0.1
            rejected += 1
            reject_last = True
            continue
        if err > 1.0:
            rejected += 1
            reject_last = True
            h *= max(FAC_MIN, SAFETY * err ** -EXPO)
            continue
        # accepted: the first event inside the step, if any
        x_ev = 2.0
        j_ev = -1
        new_state = 0.0
        if has_defect:
            rel1, _, _, _ = relative_angle(t + h, par)
            psi1 = wrap(rel1)
            for j in range(nb):
                psi = psi1 + j * spacing
                if psi >= math.pi:
                    psi -= TWO_PI
                p = int(mode[nb + j])
                if p == 0 and (psi < b_first or psi >= b_last):
                    continue  # outside the defect and staying so: most balls, most steps
                if piece_of(psi, par, bo, nbd) != p:
                    x, nxt = piece_event(t, h, par, mode, j)
                    if x < x_ev:
                        x_ev, j_ev, new_state = x, nb + j, float(nxt)
        mismatch = False
        for j in range(nb):
            if (d_end[j] > 0.0) != (mode[j] != 0.0):
                mismatch = True
        if mismatch or x_ev < 1.0 or (i_out < t_out.size and t_out[i_out] <= t + h):
            # dense output of the step (Hairer's contd8): three more stages. Written out
            # here, not called: a call with a dozen arrays costs its reference counting
            stage_terms(t, h, C, np.int64(13), np.int64(16), par, terms)
            for i in range(n):
                yt[i] = y[i] + h * (A[13, 0] * k[0, i] + A[13, 6] * k[6, i] + A[13, 7] * k[7, i]
                    + A[13, 8] * k[8, i] + A[13, 9] * k[9, i] + A[13, 10] * k[10, i]
                    + A[13, 11] * k[11, i] + A[13, 12] * k[12, i])
            for i in range(n):
                pn[i] = (A[14, 0] * k[0, i] + A[14, 5] * k[5, i] + A[14, 6] * k[6, i]
                    + A[14, 7] * k[7, i] + A[14, 10] * k[10, i] + A[14, 11] * k[11, i]
                    + A[14, 12] * k[12, i])
            forces(terms, np.int64(13), yt, par, mode, kd, q)
            for i in range(n):
                k[13, i] = kd[i]
                yt[i] = y[i] + h * (pn[i] + A[14, 13] * kd[i])
            for i in range(n):
                pn[i] = (A[15, 0] * k[0, i] + A[15, 5] * k[5, i] + A[15, 6] * k[6, i]
                    + A[15, 7] * k[7, i] + A[15, 8] * k[8, i] + A[15, 12] * k[12, i]
                    + A[15, 13] * k[13, i])
            forces(terms, np.int64(14), yt, par, mode, kd, q)
            for i in range(n):
                k[14, i] = kd[i]
                yt[i] = y[i] + h * (pn[i] + A[15, 14] * kd[i])
            forces(terms, np.int64(15), yt, par, mode, kd, q)
            for i in range(n):
                k[15, i] = kd[i]
            dense_coefficients(h, y, ynew, k, f)
            nfev += 3
        if mismatch:
            for j in range(nb):
                if (d_end[j] > 0.0) != (mode[j] != 0.0):
                    x = contact_event(t, h, y, f, par, mode, j, d_end[j])
                    if x < x_ev:
                        x_ev, j_ev, new_state = x, j, 1.0 - mode[j]
        cut = j_ev >= 0
        if cut and x_ev < 1.0 - 1e-9:
            for i in range(n):
                ynew[i] = interpolate(f, y, i, x_ev)
            t_new = t + x_ev * h
        else:
            x_ev = 1.0
            t_new = t + h
        while i_out < t_out.size and t_out[i_out] <= t_new:
            # the outputs in the step, up to OUT_BATCH at a time, from the right-hand side
            # the step integrated (each ball's contact and piece held): their time terms
            # turned from the step's start as the stages' are, and balls held out of
            # contact skipped (the physical right-hand side afresh at each sample was a
            # tenth of an integration at 32 kHz)
            k_out = 0
            while (k_out < OUT_BATCH and i_out + k_out < t_out.size
                   and t_out[i_out + k_out] <= t_new):
                xs[k_out] = (t_out[i_out + k_out] - t) / h
                k_out += 1
            stage_terms(t, h, xs, np.int64(0), k_out, par, out_terms)
            for s in range(k_out):
                x = xs[s]
                for i in range(n):
                    yt[i] = interpolate(f, y, i, x)
                forces(out_terms, s, yt, par, mode, dydt, q)
                for i in range(n):
                    out_y[i_out, i] = yt[i]
                for i in range(n // 2):
                    out_acc[i_out, i] = dydt[n // 2 + i]
                for j in range(nb):
                    out_q[i_out, j] = q[j]
                i_out += 1
            nfev += k_out
        t = t_new
        for i in range(n):
            y[i] = ynew[i]
        if cut:
            # switch the ball and restart: the old first-same-as-last stage is stale
            mode[j_ev] = new_state
            events += 1
            rhs(t, y, par, mode, kd, q, dl)
            for i in range(n):
                k[0, i] = kd[i]
            nfev += 1
        else:
            for i in range(n):
                k[0, i] = k[12, i]
        if (y[0] - y[2]) ** 2 + (y[1] - y[3]) ** 2 > par[P_DIVERGE] ** 2:
            status = STATUS_DIVERGED
            break
        if cut:
            # the step was fine for the held right-hand side; keep its size, but after a
            # contact onset: K delta^1.5 is only C1 there, which the error estimate of the
            # next step (an 8th-order pair assumes smoothness) can miss
            if j_ev < nb and new_state != 0.0:
                h *= ONSET_FAC
            reject_last = False
            continue
        log_err = math.log(max(err, 1e-10))
        if h_old > 0.0:
            # H211b: h_new = h (1/err)^(1/4k) (1/err_old)^(1/4k) (h / h_old)^(-1/4), k = 8
            fac = SAFETY * math.exp(-EXPO / FILTER_B * (log_err + log_err_old)
                                    - math.log(h / h_old) / FILTER_B)
        else:
            fac = SAFETY * math.exp(-EXPO * log_err)  # no history yet: elementary control
        fac = min(FAC_MAX, max(FAC_MIN, fac))
        if reject_last:
            fac = min(1.0, fac)
        log_err_old = log_err
        h_old = h
        reject_last = False
        # a step shortened to land on t_end says nothing new about the next one
        h = h * fac if h >= h_used else h_used
    stats[0] = steps
    stats[1] = rejected
    stats[2] = nfev
    stats[3] = status
    stats[4] = t
    stats[5] = h
    stats[6] = events
    return stats
