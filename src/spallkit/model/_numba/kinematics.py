"""Compiled kinematics of Eq. (9): the cage angle (Eq. 3, with slip), the defect-relative
angle (Eq. 5) and their sines and cosines, for one time or for all stages of a step.

Everything here depends on time alone, not on the state: :mod:`.motion` takes it as input,
and the integrator (:mod:`.dop853`) evaluates it for a whole step at once
(:func:`stage_terms`), where the evaluations overlap. Compiled as :mod:`.motion` is.
"""

from __future__ import annotations

import math

from numba import njit

from .layout import (
    P_CENTER,
    P_INNER,
    P_INV_KNOT_DT,
    P_KNOT_DT,
    P_NK,
    P_WSHAFT,
    offsets,
)

TWO_PI = 2.0 * math.pi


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
